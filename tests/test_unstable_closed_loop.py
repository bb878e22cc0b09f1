"""No exact value, and no ranking, for an unstable closed loop: the chapter-4
StateFeedback law with the sign of K_body_velocity flipped (and a half-car law
likewise) is refused by the frequency-domain criteria, reported as an unstable
closed loop with its rightmost eigenvalue, and set aside as infeasible by exact
sweeps and contours. The flipped system is co-simulated only for 0.32 s (its
response grows, but stays small), so nothing here depends on divergence detection."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import fmu_path
from orchestrator.analysis import contour, half_car, linear, road_spectra
from orchestrator.identify import fit as identify
from orchestrator.errors import ConfigError
from orchestrator.data import thesis_tables
from orchestrator.study import document
from orchestrator.study import evaluate
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.kinds import design_report
from orchestrator.study.kinds import design_sweep
from orchestrator.study.run import run as run_study

ROAD = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
V = 20.0
#: Table 9.1's limited-state law (scenarios/ch4.toml), SI.
DESIGN = {"K_deflection": -7239.39, "K_body_road": 0.0, "K_road": 0.0, "K_wheel_velocity": -444.433,
          "K_body_velocity": 2355.64}
FLIPPED = {**DESIGN, "K_body_velocity": -2355.64}

HEAD = """
title = "unstable closed loop"
[road]
G = 5e-6
p = 2.5
n_co = 0.005
V = 20.0
[simulation]
duration = 0.32
warmup = 0.0
step = 0.002
seeds = [1, 2]
mode = "ordered"
[analysis]
ci = "seeds"
band = [1.0, 15.0]
[[systems]]
name = "{name}"
vehicle = "QuarterCarActive"
controller = "StateFeedback"
wiring = "controlled_quarter_car"
parameters = {{ Ks = 0.0, Cs = 0.0, T_actuator = 0.0 }}
controller_parameters = {{ {gains} }}
"""


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarActive", "StateFeedback"):
        fmu_path(name)


def write(tmp_path: Path, body: str = "", name: str = "flipped", gains: dict = FLIPPED) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(HEAD.format(name=name, gains=", ".join(f"{k} = {v!r}" for k, v in gains.items())) + body)
    return path


def closed_loop(gains: dict) -> linear.StateSpace:
    car = linear.quarter_car_active()
    return linear.close_loop(car, {"suspension_deflection": gains["K_deflection"],
                                   "wheel_velocity": gains["K_wheel_velocity"],
                                   "body_velocity": gains["K_body_velocity"]})


def rightmost(A) -> complex:
    """The rightmost eigenvalue, straight from numpy (of a pair, the one with positive imaginary part)."""
    lam = np.linalg.eigvals(A)
    top = lam[lam.real == lam.real.max()]
    return complex(top[np.argmax(top.imag)])


# ------------------------------------------------------------ linear level

def test_flipped_law_is_refused_by_the_quarter_car_criteria():
    model = closed_loop(FLIPPED)
    expected = rightmost(model.A)
    assert expected.real > 3.0  # the premise: the flipped law is unstable
    for criterion in (lambda: linear.criteria(model, ROAD, V), lambda: linear.rms(model, ROAD, V, "body_acc"),
                     lambda: linear.band_mean_square(model, ROAD, V, "tyre_load")):
        with pytest.raises(linear.UnstableClosedLoop) as info:
            criterion()
        assert info.value.eigenvalue == pytest.approx(expected, rel=1e-12)
        assert isinstance(info.value, ArithmeticError)
        assert str(info.value) == f"unstable closed loop (rightmost eigenvalue {expected:+.3g} 1/s)"
    # the design's law is stable and still evaluated
    good = closed_loop(DESIGN)
    assert linear.require_stable(good) == pytest.approx(rightmost(good.A), rel=1e-12)
    assert linear.require_stable(good).real < 0
    assert all(np.isfinite(linear.criteria(good, ROAD, V)))


def test_stability_verdict_edges():
    assert linear.unstable(0j) and linear.unstable(complex(np.nan, 0.0)) and not linear.unstable(-1e-9 + 5j)
    broken = np.eye(2)
    broken[0, 1] = np.inf
    assert np.isnan(linear.rightmost_eigenvalue(broken))
    assert "non-finite" in linear.unstable_reason(linear.rightmost_eigenvalue(broken))
    # a stack: one verdict per matrix, as for one matrix alone
    stack = np.stack([closed_loop(DESIGN).A, closed_loop(FLIPPED).A, broken.repeat(2, 0).repeat(2, 1)])
    values = linear.rightmost_eigenvalue(stack)
    assert values[0] == pytest.approx(rightmost(stack[0])) and values[1] == pytest.approx(rightmost(stack[1]))
    assert list(linear.unstable(values)) == [False, True, True]


def test_batch_criteria_gives_no_row_for_an_unstable_model():
    models = [closed_loop(DESIGN), closed_loop(FLIPPED), closed_loop({**DESIGN, "K_body_velocity": 1000.0})]
    got = contour.batch_criteria(models, ROAD, V)
    assert np.isnan(got[1]).all()
    for k in (0, 2):
        assert got[k] == pytest.approx(tuple(linear.criteria(models[k], ROAD, V)), rel=1e-10)


def test_a_destabilising_half_car_law_is_refused():
    K = np.array(thesis_tables()["eq7.48.K_AU"]["K"])
    stable = half_car.close_loop(half_car.half_car_active(), half_car.controller_parameters(K))
    assert all(np.isfinite(half_car.criteria(stable, ROAD, V).rear))
    flipped = K.copy()
    flipped[0, 3], flipped[1, 5] = -K[0, 3], -K[1, 5]  # each end's body-velocity gain, sign flipped
    model = half_car.close_loop(half_car.half_car_active(), half_car.controller_parameters(flipped))
    expected = rightmost(model.A)
    assert expected.real > 0
    with pytest.raises(linear.UnstableClosedLoop) as info:
        half_car.criteria(model, ROAD, V)
    assert info.value.eigenvalue == pytest.approx(expected, rel=1e-12)
    with pytest.raises(linear.UnstableClosedLoop):  # with the FMU's Pade rear road too
        half_car.criteria(half_car.pade_rear_road(model, V), ROAD, V)


# ------------------------------------------------------------- study level

def test_study_and_report_say_unstable_closed_loop_never_a_number(tmp_path):
    sc = loader.load(write(tmp_path))
    spec = sc.systems[0]
    expected = rightmost(evaluate.linear_model(spec).A)
    with pytest.raises(linear.UnstableClosedLoop):
        evaluate.exact_criteria(spec, np.linspace(0.0, 20.0, 11), sc.analysis)
    result = run_study(sc, Executor(Options(jobs=1)))
    flipped = result.systems[0]
    assert flipped.exact is None and flipped.exact_spectra is None
    assert flipped.unstable == pytest.approx(expected, rel=1e-12)

    out = tmp_path / "out"
    document.write(result, out)
    verdict = f"unstable closed loop (rightmost eigenvalue {expected:+.3g} 1/s)"
    rows = [line for line in (out / "report.md").read_text().splitlines()
            if line.startswith(("| flipped | ACC", "| flipped | DTL", "| flipped | SWS"))]
    assert len(rows) == 3
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert verdict in cells[4]                # the exact column
        assert cells[5] == "" and cells[6] == "n/a"  # no comparison, and never "yes"
    metrics = pd.read_csv(out / "metrics.csv")
    for c in ("ACC", "DTL", "SWS"):
        assert metrics[f"exact_{c}"].dtype == float and metrics[f"exact_{c}"].isna().all()
        assert np.isfinite(metrics[c]).all()      # the simulated columns stay numbers
    assert metrics["exact_note"].tolist() == [verdict]


def test_a_stable_system_has_no_note(tmp_path):
    result = run_study(loader.load(write(tmp_path, name="design", gains=DESIGN)), Executor(Options(jobs=1)))
    assert result.systems[0].unstable is None and result.systems[0].exact is not None
    table = document.metrics_table(result)
    assert "exact_note" not in table and np.isfinite(table["exact_ACC"]).all()


# ------------------------------------------------------------------ sweeps

GRID = """
[[sweeps]]
name = "kbv"
kind = "grid"
system = "flipped"
[sweeps.axes]
"controller_parameters.K_body_velocity" = [-2355.64, -1000.0, -500.0, 500.0, 1000.0, 2355.64]
"controller_parameters.K_wheel_velocity" = [-444.433, -200.0]
[[sweeps.claims]]
check = "largest_gain"
text = "The curve of the softer wheel-velocity gain gains most."
parameter = "controller_parameters.K_wheel_velocity"
"""


def test_exact_sweep_sets_unstable_points_aside_and_ranks_only_stable_ones(tmp_path):
    sc = loader.load(write(tmp_path, GRID))
    result = design_sweep.run(sc.sweeps[0], sc, Executor())
    points = result.points
    assert len(points) == 12 and (points["evaluated"] == "exact").all() and (points["status"] == "done").all()
    kbv, kwv = "controller_parameters.K_body_velocity", "controller_parameters.K_wheel_velocity"
    for _, row in points.iterrows():
        model = closed_loop({**DESIGN, "K_body_velocity": row[kbv], "K_wheel_velocity": row[kwv]})
        e = rightmost(model.A)
        if e.real >= 0:
            assert row["reason"] == f"unstable closed loop (rightmost eigenvalue {e:+.3g} 1/s)", row.to_dict()
            assert np.isnan([row["acc"], row["dtl"], row["sws"]]).all()
        else:
            assert row["reason"] == ""
            assert (row["acc"], row["dtl"], row["sws"]) == pytest.approx(tuple(linear.criteria(
                model, ROAD, V, f_band=(1.0, 15.0))), rel=1e-10)
    unstable = points[points["reason"] != ""]
    assert set(unstable[kbv]) == {-2355.64, -1000.0, -500.0}  # every negative gain, on both curves
    # never on a curve, never ranked: the least ACC of each curve is that of its stable points
    for name, frame in result.curve_frames().items():
        assert len(frame) == 3 and (frame[kbv] > 0).all(), name
    table = result.findings[0].numbers
    stable = points[points["reason"] == ""]
    for _, row in table.iterrows():
        own = stable[stable[kwv] == row["K_wheel_velocity"]]
        assert row["least ACC (m/s^2)"] == pytest.approx(own["acc"].min())
        assert row["first ACC (m/s^2)"] == pytest.approx(own.sort_values(kbv)["acc"].iloc[0])
    text = "\n".join(design_report.markdown(result))
    assert "6 with an unstable closed loop" in text and "6 not used in all" in text
    design_report.write(result, tmp_path)
    written = pd.read_csv(tmp_path / "kbv.csv")
    assert written["acc"].isna().sum() == 6 and written["reason"].str.startswith("unstable closed loop").sum() == 6


def test_stored_unstable_points_keep_their_reason(tmp_path):
    sc = loader.load(write(tmp_path, GRID))
    stored = Executor(Options(store=tmp_path / "store"))
    first = design_sweep.run(sc.sweeps[0], sc, stored)
    again = design_sweep.run(sc.sweeps[0], sc, stored)
    assert again.from_store == 12 and again.ran == 0
    assert again.points["reason"].str.startswith("unstable closed loop").sum() == 6
    pd.testing.assert_frame_equal(first.points, again.points)


CONTOUR = """
[[sweeps]]
name = "contour"
kind = "contour"
system = "flipped"
axes = { "controller_parameters.K_wheel_velocity" = [-444.433, -200.0, 500.0, 1000.0] }
solve = "controller_parameters.K_body_velocity"
range = [300.0, 3000.0]
sws = 0.026
lines = [300.0, 2000.0]
[[sweeps.claims]]
check = "select"
text = "The least ACC at SWS 0.026 m."
rule = "least_acc"
thesis = { ACC = 0.95, DTL = 2.1, source = "not the thesis: a number to compare with" }
rtol = 0.5
[[sweeps.claims]]
check = "on_contour"
text = "A design off the stable range."
at = { "controller_parameters.K_wheel_velocity" = 500.0, "controller_parameters.K_body_velocity" = 1000.0 }
rtol = 0.01
"""


def test_exact_contour_solves_only_stable_members(tmp_path):
    sc = loader.load(write(tmp_path, CONTOUR))
    result = design_sweep.run(sc.sweeps[0], sc, Executor())
    kwv, kbv = "controller_parameters.K_wheel_velocity", "controller_parameters.K_body_velocity"
    points = result.points.set_index(kwv)
    for value in (500.0, 1000.0):  # unstable over the whole range: the search meets it at once
        e = rightmost(closed_loop({**DESIGN, "K_wheel_velocity": value, "K_body_velocity": 300.0}).A)
        assert points.loc[value, "reason"] == (f"at K_body_velocity = 300: unstable closed loop "
                                               f"(rightmost eigenvalue {e:+.3g} 1/s)")
        assert np.isnan(points.loc[value, ["acc", "dtl", "sws", kbv]].to_numpy(dtype=float)).all()
    for value in (-444.433, -200.0):
        assert points.loc[value, "reason"] == "" and points.loc[value, "sws"] == pytest.approx(0.026, rel=1e-3)
    lines = result.lines
    assert (lines[lines[kwv] > 0]["reason"].str.startswith("unstable closed loop")).all()
    assert (lines[lines[kwv] < 0]["reason"] == "").all()
    chosen = result.findings[0].numbers
    assert set(chosen["K_wheel_velocity"]) <= {-444.433, -200.0}
    off = result.findings[1]
    assert off.verdict == "not reproduced" and "unstable closed loop (rightmost eigenvalue" in off.why
    assert "2 with an unstable closed loop" in "\n".join(design_report.markdown(result))


# --------------------------------------------------------------- identify

def test_identify_refuses_a_car_with_no_spring_in_one_line():
    car = identify.parse_vehicle(["Ks=0"])
    with pytest.raises(ConfigError) as info:
        identify.rms_model(car, 1e-6, 2.5, 20.0)
    message = str(info.value)
    assert "\n" not in message and "Ks = 0" in message and "unstable closed loop" in message
