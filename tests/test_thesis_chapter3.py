"""Issue 2's acceptance: the passive FMU driven by the Road FMU at G = 5e-6,
p = 2.5, V = 20 m/s reproduces the thesis's Table 3.2 (within 3%) and the
exact frequency-domain values (within 1%).

The record is one full period of the generated road (2^16 samples of 0.05 m
= 163.84 s at 20 m/s) after a 10 s warm-up, analysed with a boxcar
periodogram: with the thesis's deterministic amplitudes that is the exact
band power of the simulated response."""

from __future__ import annotations

import tomllib

import pytest

from conftest import ROOT, fmu_path
from orchestrator.analysis import criteria, linear
from orchestrator.fmi.master import simulate
from orchestrator.analysis.road_spectra import SingleSlope
from orchestrator.fmi.system import Component, Connection, System

THESIS = tomllib.loads((ROOT / "orchestrator" / "data" / "thesis_tables.toml").read_text())
H = 2e-3
PERIOD = 2**16 * 0.05
V = 20.0
WARMUP = 10.0
RECORD = ["car.body_acceleration", "car.tyre_load", "car.suspension_deflection"]


def simulated_criteria(car_parameters: dict, seed: int = 1) -> criteria.Criteria:
    system = System(
        [Component("road", fmu_path("Road"), {"G": 5e-6, "p": 2.5, "n_co": 0.005, "V": V, "length": PERIOD,
                                              "seed": seed}),
         Component("car", fmu_path("QuarterCarPassive"), car_parameters)],
        [Connection("road.front_height", "car.road_height"), Connection("road.front_velocity", "car.road_velocity")])
    duration = PERIOD / V
    frame = simulate(system, WARMUP + duration, H, RECORD, record_from=WARMUP).iloc[:-1]  # exactly one period
    assert len(frame) == round(duration / H)
    return criteria.criteria(*(frame[name].to_numpy() for name in RECORD), 1 / H,
                             method="periodogram", window="boxcar")


def assert_close(measured: criteria.Criteria, expected: dict, rel: float):
    assert measured.acc == pytest.approx(expected["ACC"], rel=rel)
    assert measured.dtl == pytest.approx(expected["DTL"], rel=rel)
    assert measured.sws == pytest.approx(expected["SWS"], rel=rel)


def test_linear_damper_reproduces_table_3_2_and_the_exact_values():
    measured = simulated_criteria({})
    assert_close(measured, THESIS["table3.2.linearised"], rel=0.03)
    exact = linear.criteria(linear.quarter_car_passive(), SingleSlope(G=5e-6, p=2.5, n_co=0.005), V)
    assert_close(measured, {"ACC": exact.acc, "DTL": exact.dtl, "SWS": exact.sws}, rel=0.01)


def test_asymmetric_damper_reproduces_table_3_2_actual():
    measured = simulated_criteria({"damper": 2, "Cs_compression": 1000.0, "Cs_rebound": 2000.0})
    assert_close(measured, THESIS["table3.2.actual"], rel=0.03)
