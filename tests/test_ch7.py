"""Chapter 7's scenarios: the half car with wheelbase preview, co-simulated with the
road's exactly delayed rear track, against the exact frequency-domain values; the
project's exact-delay designs as the scenario carries them; the step response."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.analysis import half_car
from orchestrator.control import preview
from orchestrator.control import half_car as design
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.kinds import preview_designs
from orchestrator.study.run import run as run_study

ROOT = Path(__file__).resolve().parent.parent
CH7, CH7_STEP = ROOT / "scenarios" / "ch7.toml", ROOT / "scenarios" / "ch7-step.toml"


def only(loaded, names):
    loaded.systems = [s for s in loaded.systems if s.name in names]
    loaded.sweeps, loaded.claims = [], []
    return loaded


@pytest.fixture(scope="module")
def active():
    """AU and AC on one seed of 81.92 s (four batches)."""
    loaded = loader.load(CH7, ["simulation.duration=81.92", "simulation.seeds=[1]", "analysis.batches=4"])
    return {r.spec.name: r for r in run_study(only(loaded, {"AU", "AC"}), Executor(Options(jobs=2))).systems}


def test_half_car_cosimulation_agrees_with_the_exact_delay_model(active):
    for name, result in active.items():
        assert result.exact is not None, name
        for c, m in result.metrics.items():
            assert m.lo <= result.exact[c] <= m.hi, (name, c, m, result.exact[c])
            assert m.value == pytest.approx(result.exact[c], rel=0.02), (name, c)


def test_correlated_law_has_about_18_percent_less_rear_acc_at_equal_dtl(active):
    """K_AC against K_AU with the exact delay (the notes: about 18 %, the thesis about 20 %):
    in the frequency domain, and in co-simulation within the intervals."""
    au, ac = active["AU-rear"], active["AC-rear"]
    exact_change = ac.exact["ACC"] / au.exact["ACC"] - 1.0
    assert -0.19 < exact_change < -0.17
    assert abs(ac.exact["DTL"] / au.exact["DTL"] - 1.0) < 0.01          # equal rear DTL
    simulated = ac.metrics["ACC"].value / au.metrics["ACC"].value - 1.0
    assert simulated == pytest.approx(exact_change, abs=0.01)
    # the change is far outside what the two intervals allow by chance
    assert ac.metrics["ACC"].hi < au.metrics["ACC"].lo


def _parameters(spec):
    return {k: v for k, v in spec.controller_parameters.items() if k in half_car.CONTROLLER_PARAMETERS}


def test_scenario_carries_the_exact_delay_designs():
    """AC-exact and SC-exact are this project's designs: the scenario's digits are theirs."""
    systems = {s.name: s for s in loader.load(CH7).systems}
    ac = design.exact_delay_design(q_tyre=5000.0, q_suspension=400.0)
    sc = design.exact_delay_design(q_tyre=1500.0, q_suspension=100.0)
    for name, K in (("AC-exact", ac.K), ("SC-exact", half_car.active_minus_spring(sc.K))):
        expected = half_car.controller_parameters(K)
        got = _parameters(systems[name])
        for key, value in expected.items():
            assert got[key] == pytest.approx(value, rel=1e-5, abs=1e-2), (name, key)
    assert ac.converged and sc.converged


def test_preview_design_table_meets_the_issue():
    """The exact-delay design reaches an exact-delay index at or below K_AC's."""
    loaded = loader.load(CH7)
    sweep = next(s for s in loaded.sweeps if s.kind == "preview_designs")
    sweep.sws = None  # the table only (the curves: test_equal_workspace_curves_meet_their_target_sws)
    result = preview_designs.run(sweep, loaded, Executor())
    t = result.designs.set_index("design")
    exact, printed = t.loc["exact-delay design"], t.loc["K_AC (thesis, as printed)"]
    assert exact["converged"] and exact["J_exact"] <= printed["J_exact"]
    # every Pade design reported with its exact-delay figures beside it
    assert {f"correlated design, Pade [{n}/{n}]" for n in (2, 4, 6, 8)} <= set(t.index)
    # on the [2/2] model the index falls toward the edge of the stabilising set: no design to show
    two = t.loc["correlated design, Pade [2/2]"]
    assert two["verdict"] == preview.NO_OPTIMUM and not two["converged"]
    assert two["evidence"].startswith("no stabilising optimum found in ") and "spectral abscissa" in two["evidence"]
    assert np.all(np.isnan(two[["J_model", "J_exact", "rear_ACC", "Kr_front_deflection"]].to_numpy(dtype=float)))
    rest = t.drop(index="correlated design, Pade [2/2]")
    assert np.all(rest["verdict"] == "") and np.all(np.isfinite(rest["J_exact"]))
    assert all(rest.loc[[n for n in rest.index if "(thesis, as printed)" not in n], "converged"])
    # a Pade design's own index is no guide: the [4/4] design beats K_AC on its model
    # and is far worse with the exact delay
    assert t.loc["correlated design, Pade [4/4]", "J_model"] < printed["J_model"]
    assert t.loc["correlated design, Pade [4/4]", "J_exact"] > 2 * printed["J_exact"]
    assert list(result.phase_errors["approximation"])[0] == "Pade [2/2]"


def test_step_response_shows_the_correlated_law_acting_before_the_rear_wheel_meets_the_step():
    loaded = loader.load(CH7_STEP)
    loaded.systems = [s for s in loaded.systems if s.name in ("AU", "AC")]
    loaded.claims = [c for c in loaded.claims if {c.subject, c.reference} <= {"AU", "AC"}]
    result = run_study(loaded, Executor(Options(jobs=1)))
    assert [f.verdict for f in result.findings] == ["reproduced"] * len(loaded.claims) == ["reproduced"] * 2
    au, ac = (next(r for r in result.responses if r.spec.name == n) for n in ("AU", "AC"))
    assert au.rear_contact == pytest.approx(2.76 / 20.0)
    # before the front wheel meets the step nothing moves
    t = ac.record["time"].to_numpy()
    assert np.all(ac.record.loc[t < 0, "car.rear_suspension_deflection"].abs() < 1e-12)


def test_equal_workspace_curves_meet_their_target_sws():
    """Fig 7.2's curve machinery on cheap points: each point's rear SWS is the target; a point
    whose search meets a design with no stabilising optimum is no point of the curve, and says so."""
    loaded = loader.load(CH7, ["sweeps[0].points=3", "sweeps[0].q_tyre=[100.0, 12000.0]",
                                 "sweeps[0].pade=[\"standard-4\"]"])
    loaded.sweeps[0].curves = ("uncorrelated", "pade-thesis")
    sweep = loaded.sweeps[0]
    result = preview_designs.run(sweep, loaded, Executor())
    curve = result.usable["uncorrelated"]
    assert list(curve["q_tyre"]) == pytest.approx([100.0, 1095.445, 12000.0])
    assert np.allclose(curve["sws"], sweep.sws, rtol=1e-3)
    # more weight on the tyre: less tyre load, more body acceleration, at the same working space
    assert np.all(np.diff(curve["dtl"]) < 0) and np.all(np.diff(curve["acc"]) > 0)
    # on the thesis's Pade model at q_tyre = 12000 the index has no stabilising optimum on the
    # way to the root (J falls toward the edge of the stabilising set): no number is made up
    pade = result.curves[result.curves["law"] == "pade-thesis"].set_index("q_tyre")
    assert list(result.usable["pade-thesis"]["q_tyre"]) == pytest.approx([100.0, 1095.445])
    last = pade.loc[12000.0]
    assert last["reason"].startswith("design failed: at q_suspension = ")
    assert "no stabilising optimum found in " in last["reason"] and "edge of the stabilising set" in last["reason"]
    assert np.isnan(last["acc"]) and not last["converged"]
