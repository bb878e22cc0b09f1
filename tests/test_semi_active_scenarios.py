"""The shipped semi-active scenarios on reduced runs: condition (B) of Table
9.1 within 10 % for the passive and semi-active rows, Table 6.1's trends with
the threshold delay, the new scenario keys (sweeps of weights, comparisons,
the report's reference) with their one-line mistakes, and the process pool
giving the same numbers as the in-process run. `make scenario NAME=condB`
(and ch6-delays, ch5) run them in full."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, fmu_path, scenario_error
from orchestrator.study import seeds
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.run import run as run_study

SCENARIOS = ROOT / "scenarios"
#: 2 seeds of 20 s instead of 5 of 100 s: the interval from the seeds, since
#: 20 s cannot hold batches of two periods of the band's 0.15 Hz edge.
REDUCED = ["simulation.seeds=[1, 2]", "simulation.duration=20.0", "analysis.ci=seeds"]


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarPassive", "QuarterCarActive", "QuarterCarSemiActive", "StateFeedback",
                 "ClippedOptimal", "Karnopp", "Adaptive"):
        fmu_path(name)


def only(loaded, names, sweeps=()):
    """The scenario with only the named systems and sweeps."""
    return dataclasses.replace(loaded, systems=[s for s in loaded.systems if s.name in names],
                               sweeps=[s for s in loaded.sweeps if s.name in sweeps], claims=[])


# ------------------------------------------------------------ Table 9.1, (B)

def test_condition_b_within_10_percent_of_table_9_1():
    """Passive and semi-active rows; the active row is the thesis's inconsistency (see condB's notes)."""
    loaded = loader.load(SCENARIOS / "condB.toml", REDUCED)
    names = ["passive", "cont-variable", "switchable-1", "switchable-2", "adaptive"]
    result = run_study(only(loaded, names), Executor(Options(jobs=1)))
    assert [s.spec.name for s in result.systems] == names
    for system in result.systems:
        for c in ("ACC", "DTL", "SWS"):
            assert system.metrics[c].value == pytest.approx(system.spec.thesis.values[c], rel=0.10), \
                (system.spec.name, c)


# ------------------------------------------------------------ Table 6.1

def test_threshold_delay_trends_of_table_6_1():
    loaded = loader.load(SCENARIOS / "ch6-delays.toml",
                           ["simulation.seeds=[1]", "simulation.duration=40.96", "analysis.batches=2"])
    names = [f"threshold{t}ms-ratio0_2" for t in (0, 8, 16)]
    result = {s.spec.name: s.metrics for s in run_study(only(loaded, names), Executor(Options(jobs=1))).systems}
    acc = [result[n]["ACC"].value for n in names]
    assert acc[0] < acc[1] < acc[2]  # ACC rises with T_th at C_soft/C_hard = 0.2
    assert result[names[2]]["SWS"].value > result[names[0]]["SWS"].value


def test_always_hard_switchable_damper_is_the_passive_car():
    """ch5's switchable damper at C_soft = C_hard with an ideal valve gives P's numbers."""
    loaded = loader.load(SCENARIOS / "ch5.toml",
                           ["simulation.seeds=[1]", "simulation.duration=40.96", "analysis.batches=2"])
    passive, hard = run_study(only(loaded, ["passive", "switchable-1_0"]), Executor(Options(jobs=1))).systems
    for c in ("ACC", "DTL", "SWS"):
        assert hard.metrics[c].value == pytest.approx(passive.metrics[c].value, rel=1e-9), c


# ------------------------------------------------------------ the pool

def test_process_pool_gives_the_in_process_results():
    loaded = loader.load(SCENARIOS / "condB.toml", REDUCED + ["sweeps.cv-weights.points=2"])
    small = only(loaded, ["passive", "cont-variable", "switchable-1"], sweeps=["cv-weights"])
    serial, pooled = run_study(small, Executor(Options(jobs=1))), run_study(small, Executor(Options(jobs=2)))
    for a, b in zip(serial.systems, pooled.systems):
        assert a.spec.name == b.spec.name
        assert a.metrics == b.metrics and a.per_seed == b.per_seed
        if a.first_record is None or b.first_record is None:
            assert a.first_record is b.first_record, a.spec.name
        else:
            pd.testing.assert_frame_equal(a.first_record, b.first_record, check_exact=True)
    pd.testing.assert_frame_equal(serial.sweeps[0].points, pooled.sweeps[0].points, check_exact=True)
    assert set(seeds.PLOT_VARIABLES["ClippedOptimal"]) <= set(serial.systems[1].first_record.columns)
    assert serial.systems[0].first_record is None  # the passive car has no damper plot: nothing is kept


# ------------------------------------------------------------ sweeps and claims

def test_ch5_loads_its_curves_and_claims():
    loaded = loader.load(SCENARIOS / "ch5.toml")
    kinds = {s.name: s.kind for s in loaded.sweeps}
    assert kinds == {"passive-d": "passive_workspace", "active": "equal_workspace", "cv-spring": "weights",
                     "cv-spring-q3-1": "weights", "cv-active-minus-spring": "weights"}
    assert loaded.reference == "passive" and len(loaded.claims) == 6
    cv = next(s for s in loaded.sweeps if s.name == "cv-spring")
    assert (cv.design, cv.vary, cv.sws, cv.weights) == ("spring", "q1", 0.029, {"q3": 0.1, "rho": 1.0})
    ideal = {s.name: s for s in loaded.systems}["cont-variable"].vehicle_values
    assert ideal["T_valve"] == ideal["T_threshold"] == 0.0  # chapter 5: ideal dampers


def test_weights_sweep_solves_q2_for_the_workspace(tmp_path):
    """An exact curve (the active law) with q2 solved: every point at the target SWS, as designed."""
    edited = tmp_path / "condB-sws.toml"
    edited.write_text((SCENARIOS / "condB.toml").read_text().replace("q2 = 75.0\n", "sws = 0.017\n"))
    loaded = loader.load(edited, REDUCED + ["sweeps.active-weights.q1=[100, 1000]",
                                              "sweeps.active-weights.points=2"])
    (curve,) = run_study(only(loaded, ["active"], sweeps=["active-weights"]), Executor(Options(jobs=1))).sweeps
    assert list(curve.points["reason"]) == ["", ""]
    assert curve.points["evaluated"].eq("exact").all()
    np.testing.assert_allclose(curve.points["sws"], 0.017, rtol=1e-3)


@pytest.mark.parametrize("override, message", [
    ("sweeps.cv-weights.design=passive", 'sweeps[1].design = "passive": allowed: "active", "spring"'),
    ("sweeps.cv-weights.system=passive", "gives gains to a ClippedOptimal controller; this system's controller is"),
    ("sweeps.cv-weights.q1=[1, 10]", "exactly one of q1, q2, q3, rho must be a range"),
    ("sweeps.cv-weights.q3=[1, 0.1]", "sweeps[1].q3 = [1, 0.1]: [low, high] with 0 < low < high"),
    ("sweeps.active-weights.sws=0.01", "sweeps[0].q2 = 75.0: q2 is solved for the sws target"),
    ("sweeps.active-weights.q3=0.1", "q3 belongs to design = \"spring\""),
    ("sweeps.active-weights.laws=[\"limited\"]", 'sweeps[0].laws = ["limited"]: not a key of kind = "weights"'),
    ("sweeps.active-weights.name=passive", "taken by a system"),
    ("report.reference=pasive", 'report.reference = "pasive": the name of a system is required (did you mean passive'),
])
def test_new_keys_mistakes_are_one_line(override, message):
    assert message in scenario_error(SCENARIOS / "condB.toml", [override])


@pytest.mark.parametrize("override, message", [
    ("claims[0].subject=cv-sping", 'claims[0].subject = "cv-sping": no system or sweep of that name'),
    ('claims[0].subject=["passive"]', "an array of two or more system names"),
    ("claims[0].acc=[0.1, -0.1]", "[low, high] with low < high is required"),
    ("claims[1].dtl=[0, 1]", "a DTL change compares two systems"),
    ("claims[0].reference=active.thompson", 'sweep active has no curve "thompson"; its curves: limited'),
])
def test_claim_mistakes_are_one_line(override, message):
    assert message in scenario_error(SCENARIOS / "ch5.toml", [override])
