"""The project's strongest check: two independent routes to every linear
result agree. The C co-simulation (Road FMU -> passive quarter-car FMU) and
the Python frequency-domain solution give the same ACC, DTL and SWS for
randomly drawn vehicles and speeds."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import fmu_path
from orchestrator.analysis import criteria, linear
from orchestrator.fmi.master import simulate
from orchestrator.analysis.road_spectra import SingleSlope
from orchestrator.fmi.system import Component, Connection, System

DRAWS = 20
H = 2e-3
PERIOD = 2**15 * 0.05  # one period of the generated road is the record: exact band powers
ROAD = {"G": 5e-6, "p": 2.5, "n_co": 0.005}
RECORD = ["car.body_acceleration", "car.tyre_load", "car.suspension_deflection"]


def draw(rng: np.random.Generator) -> tuple[dict, float]:
    mb = rng.uniform(200.0, 500.0)
    ks = rng.uniform(10e3, 40e3)
    vehicle = {"Mb": mb, "Mw": rng.uniform(25.0, 70.0), "Ks": ks,
               "Cs": rng.uniform(0.15, 0.6) * 2 * np.sqrt(ks * mb),  # damping ratio d of eq 3.2
               "Kt": rng.uniform(120e3, 300e3), "Ct": rng.choice([0.0, rng.uniform(0.0, 200.0)])}
    return vehicle, float(rng.uniform(10.0, 30.0))


CASES = [draw(np.random.default_rng(seed)) for seed in range(DRAWS)]


@pytest.mark.parametrize("vehicle,V", CASES, ids=[f"draw{k}" for k in range(DRAWS)])
def test_cosimulation_matches_the_frequency_domain(vehicle, V):
    system = System(
        [Component("road", fmu_path("Road"), {**ROAD, "V": V, "length": PERIOD, "seed": 11}),
         Component("car", fmu_path("QuarterCarPassive"), vehicle)],
        [Connection("road.front_height", "car.road_height"), Connection("road.front_velocity", "car.road_velocity")])
    duration = PERIOD / V
    steps = int(round(duration / H))
    warmup = 10.0
    frame = simulate(system, warmup + steps * H, H, RECORD, record_from=warmup).iloc[:-1]
    measured = criteria.criteria(*(frame[n].to_numpy() for n in RECORD), 1 / H, method="periodogram", window="boxcar")
    exact = linear.criteria(linear.quarter_car_passive(mb=vehicle["Mb"], mw=vehicle["Mw"], ks=vehicle["Ks"],
                                                       cs=vehicle["Cs"], kt=vehicle["Kt"], ct=vehicle["Ct"]),
                            SingleSlope(**ROAD), V)
    assert measured.acc == pytest.approx(exact.acc, rel=0.03)
    assert measured.dtl == pytest.approx(exact.dtl, rel=0.03)
    assert measured.sws == pytest.approx(exact.sws, rel=0.03)
