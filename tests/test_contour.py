"""Equal-workspace contours (orchestrator.analysis.contour) and the shipped design-study
scenarios: the batched frequency-domain evaluation equals linear.criteria, the
vectorised root-find meets its target, and ch3-contour reproduces Fig 3.3's
finding, ch3-adaptive Table 3.3's adaptive columns; ch5-switchable and
ch6-valves load and run reduced (their full runs are `make scenario` targets)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import ROOT, fmu_path
from orchestrator.analysis import contour, linear, road_spectra
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.kinds import design_sweep
from orchestrator.study.run import run as run_study

ROAD = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
MB = 317.5


def findings(result, sweep):
    found = next(s for s in result.sweeps if s.spec.name == sweep)
    return {f.claim.check if f.claim.check != "select" else f.claim.curve: f for f in found.findings}, found


def test_batch_criteria_equals_linear_criteria():
    rng = np.random.default_rng(3)
    models = [linear.quarter_car_passive(ks=k, cs=c, ct=ct) for k, c, ct in
              zip(rng.uniform(2e3, 4e4, 6), rng.uniform(200, 5000, 6), [0, 0, 100, 0, 50, 0])]
    active = linear.close_loop(linear.quarter_car_active(), {"suspension_deflection": -7239.39,
                                                            "wheel_velocity": -444.433, "body_velocity": 2355.64})
    models.append(active)
    speeds = [20.0, 10.0, 30.0, 20.0, 15.0, 20.0, 20.0]
    got = contour.batch_criteria(models, ROAD, speeds)
    for row, model, V in zip(got, models, speeds):
        assert row == pytest.approx(tuple(linear.criteria(model, ROAD, V)), rel=1e-10)
    wk = contour.batch_criteria(models[:2], ROAD, 20.0, band=(0.5, 10.0), weighting="wk")
    assert wk[1] == pytest.approx(tuple(linear.criteria(models[1], ROAD, 20.0, f_band=(0.5, 10.0), weighting="wk")),
                                  rel=1e-10)


def test_solve_batch_meets_the_target_or_says_none():
    ks = np.array([4e3, 22e3, 40e3, 22e3])
    targets = np.array([0.029, 0.029, 0.029, 0.5])  # no damping ratio in range gives 0.5 m

    def evaluate(d, index):
        return contour.batch_criteria([linear.quarter_car_passive(ks=ks[i], cs=2 * x * np.sqrt(ks[i] * MB))
                                       for i, x in zip(index, d)], ROAD, 20.0)

    d, crit = contour.solve_batch(evaluate, targets, 0.02, 5.0)
    assert np.isnan(d[3]) and np.isnan(crit[3]).all()
    assert crit[:3, 2] == pytest.approx(targets[:3], rel=1e-6)
    assert d[1] == pytest.approx(0.2778, abs=2e-4)  # P's spring: d = 0.28 gives SWS 0.029 m
    x = contour.solve_scalar(lambda v: evaluate(np.array([v]), [1])[0, 2], 0.029, 0.02, 5.0)
    assert x == pytest.approx(d[1], rel=1e-4)


def test_pareto_mask():
    acc = np.array([3.0, 2.0, 2.5, 1.0, np.nan, 1.5])
    dtl = np.array([1.0, 2.0, 1.5, 3.0, 0.5, 3.0])
    assert contour.pareto(acc, dtl).tolist() == [True, True, True, True, False, False]


def test_ch3_contour_reproduces_fig_3_3():
    """At SWS = 0.029 m the best passive designs have Ks 4-12 kN/m and d 0.4-0.8, and P lies on the contour."""
    sc = loader.load(ROOT / "scenarios" / "ch3-contour.toml")
    fmu_path("QuarterCarPassive")
    result = run_study(sc, Executor(Options(jobs=1)))
    found, fig33 = findings(result, "fig33")
    assert (fig33.points["evaluated"] == "exact").all() and fig33.points["reason"].eq("").all()
    assert fig33.points["sws"].to_numpy() == pytest.approx(0.029, rel=1e-5)
    best = found["pareto_within"]
    assert best.verdict == "reproduced", best.why
    ks, d = best.numbers["parameters.Ks"], best.numbers["parameters.d"]
    assert 4000 <= ks.min() and ks.max() <= 12000 and 0.4 <= d.min() and d.max() <= 0.8
    p = found["on_contour"]
    assert p.verdict == "reproduced", p.why
    assert p.numbers["SWS (m)"].iloc[0] == pytest.approx(0.029, rel=0.02)
    assert p.numbers["contour d there"].iloc[0] == pytest.approx(0.28, rel=0.02)
    # Fig 3.2: SWS falls as d rises at every spring; Fig 3.5: every contour point on its target
    _, fig32 = findings(result, "fig32")
    for _, curve in fig32.points.groupby("parameters.Ks"):
        assert np.all(np.diff(curve.sort_values("parameters.d")["sws"]) < 0)
    _, fig35 = findings(result, "fig35")
    used = fig35.usable
    assert len(used) >= 25 and np.allclose(used["sws"], used["target"], rtol=1e-5)
    assert used["parameters.d"].between(0.15, 0.40).all() and len(fig35.lines) == 9 * 6


def test_ch3_adaptive_reproduces_table_3_3_adaptive_columns():
    result = run_study(loader.load(ROOT / "scenarios" / "ch3-adaptive.toml"), Executor(Options(jobs=1)))
    found, _ = findings(result, "adaptive")
    thesis = {"V=10": (0.83, 1.06), "V=20": (1.99, 1.24), "V=30": (3.61, 1.72)}
    for curve, (acc, dtl) in thesis.items():
        f = found[curve]
        assert f.verdict == "reproduced", f.why
        chosen = f.numbers[f.numbers["which"] == "selected"].iloc[0]
        assert chosen["ACC (m/s^2)"] == pytest.approx(acc, rel=0.03)
        assert chosen["DTL (kN)"] == pytest.approx(dtl, rel=0.03)
        assert 10000 * (1 - 1e-9) <= chosen["Ks"] <= 30000


def test_ch5_switchable_reduced():
    """Fig 5.9's claim at C_hard = 2.38 kNs/m, C_soft/C_hard = 0.4: the ACC and DTL change is as the thesis
    says, but the point's SWS is more than 1 % above the passive car's, which the thesis's curves keep to."""
    sc = loader.load(ROOT / "scenarios" / "ch5-switchable.toml", [
        'sweeps.fig59.axes={ "controller_parameters.soft_ratio" = [1.0, 0.8, 0.4], '
        '"controller_parameters.C_hard" = [1320.0, 2380.0] }',
        'sweeps.fig510.axes={ "controller_parameters.soft_ratio" = [1.0, 0.5], "parameters.Ks" = [10000.0, 30000.0], '
        '"controller_parameters.C_hard" = [1850.0] }'])
    spec = sc.sweeps[0]
    result = design_sweep.run(spec, sc, Executor(Options(jobs=2)))
    assert (result.points["evaluated"] == "co-simulated").all() and (result.points["status"] == "done").all()
    change = next(f for f in result.findings if f.claim.check == "change")
    row = change.numbers.iloc[0]
    assert -0.22 <= row["ACC change (%)"] / 100 <= -0.12 and row["DTL change (%)"] / 100 <= 0.02
    assert row["set aside"].startswith("SWS more than 1 %") and change.verdict == "partly"
    monotone = next(f for f in result.findings if f.claim.check == "monotone")
    assert monotone.verdict == "reproduced", monotone.why


def test_ch6_valves_loads_and_solves_a_contour_point_by_cosimulation():
    sc = loader.load(ROOT / "scenarios" / "ch6-valves.toml", ["simulation.duration=40.96", "analysis.batches=2"])
    assert [s.curve_names for s in sc.sweeps][0] == ("T_valve=0", "T_valve=0.005", "T_valve=0.01", "T_valve=0.015")
    assert {c.subject.sweep for c in sc.claims} == {"fig67", "fig611", "fig612"}
    spec = sc.sweeps[0]
    one = dataclasses.replace(spec, axes={"weights.q1": (300.0,), "parameters.T_valve": (0.005,)},
                              cases=[{"weights.q1": 300.0, "parameters.T_valve": 0.005}], claims=[])
    result = design_sweep.run(one, sc, Executor(Options(jobs=1)))
    row = result.points.iloc[0]
    assert row["status"] == "done" and row["evaluated"] == "co-simulated" and row["reason"] == "", row["reason"]
    assert row["sws"] == pytest.approx(0.029, rel=contour.COSIM_SWS_RTOL)
    assert 10 < row["weights.q2"] < 1e4 and row["evaluations"] >= 4
