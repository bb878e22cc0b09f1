"""The shipped chapter-4 scenario: the co-simulated active car under Table
9.1's law within 3 % of its exact frequency-domain criteria over a long run
(one road period, 163.84 s), exact values only where the closed-loop model
is exact, and the Fig 4.3 sweep with its findings in the report. One seed
and a coarse sweep keep this short; `make scenario NAME=ch4` runs it all."""

from __future__ import annotations

import dataclasses

import pytest

from conftest import ROOT, fmu_path
from orchestrator.analysis import linear
from orchestrator.control import models
from orchestrator.errors import ConfigError
from orchestrator.study import document
from orchestrator.study import evaluate
from orchestrator.study import fmus
from orchestrator.study import load as loader
from orchestrator.study import spec
from orchestrator.study import verdicts
from orchestrator.study.kinds import equal_workspace
from orchestrator.study.run import run as run_study

CH4 = ROOT / "scenarios" / "ch4.toml"
ACTIVE = "active-table9-1"
VERDICTS = {"reproduced", "partly", "not reproduced", "not checked"}


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarPassive", "QuarterCarActive", "StateFeedback"):
        fmu_path(name)


def load(*overrides):
    return loader.load(CH4, list(overrides))


def system(loaded, name=ACTIVE):
    return next(s for s in loaded.systems if s.name == name)


@pytest.fixture(scope="module")
def result():
    """The active car, one seed, and the Fig 4.3 sweep on 9 points instead of 25."""
    loaded = loader.load(CH4, ["simulation.seeds=[1]", "sweeps.fig43.points=9"])
    return run_study(dataclasses.replace(loaded, systems=[system(loaded)]))


# ----------------------------------------------------------------- scenario

def test_ch4_loads_with_the_designed_gains():
    loaded = load()
    assert [s.name for s in loaded.systems] == ["passive", ACTIVE]
    assert loaded.simulation.duration == 163.84 and len(loaded.simulation.seeds) >= 3
    design = models.to_state_feedback("limited", [-7.23939009, -0.44443301, 2.35563561])  # test_control's design
    assert system(loaded).controller_parameters == {k: float(f"{v:.6g}") for k, v in design.items()}
    (sweep,) = loaded.sweeps
    assert sweep.laws == ("thompson", "suboptimal", "limited", "full") and sweep.points == 25
    assert [c.check for c in sweep.claims] == list(equal_workspace.CLAIMS)
    assert set(equal_workspace.CHECKS) == set(equal_workspace.CLAIMS)


@pytest.mark.parametrize("override, message", [
    ('sweeps.fig43.laws=["thompson", "full"]', 'compares suboptimal, thompson: add "suboptimal"'),
    ('sweeps.fig43.laws=["thompson", "lqg"]', 'sweeps[0].laws[1] = "lqg": allowed:'),
    ("sweeps.fig43.q1=[1e5, 1]", "[low, high] with 0 < low < high"),
    ("sweeps.fig43.kind=pareto", 'sweeps[0].kind = "pareto": allowed: "equal_workspace"'),
    ("sweeps.fig43.name=metrics", "taken by the report's own files"),
    ("sweeps.fig43.claims[1].expected_gap=[0, 1]", 'allowed only with check = "five_gain_lowest"'),
    ("sweeps.fig43.claims[0].check=best", "sweeps[0].claims[0].check"),
    ("sweeps.fig4.points=3", "no such sweep (did you mean fig43?)"),
])
def test_sweep_mistakes_are_one_line(override, message):
    with pytest.raises(ConfigError) as info:
        load(override)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_exact_only_for_the_modelled_closed_loop(tmp_path):
    assert evaluate.linear_model(system(load())) is not None
    assert evaluate.linear_model(system(load(f"systems.{ACTIVE}.parameters.T_actuator=0.01"))) is None
    # Wired by hand: as the standard wiring (modelled), or with the body velocity
    # fed to the controller's wheel-velocity input (not modelled).
    standard = spec.WIRINGS["controlled_quarter_car"] + fmus.controller_connections(
        fmus.FMU_DIR / "QuarterCarActive.fmu", fmus.FMU_DIR / "StateFeedback.fmu")
    swapped = [(s.replace("car.wheel_velocity", "car.body_velocity"), t) for s, t in standard]
    for pairs, modelled in ((standard[::-1], True), (swapped, False)):
        path = tmp_path / "wired.toml"
        path.write_text(CH4.read_text().replace('wiring = "controlled_quarter_car"',
                                                "connections = " + str([list(p) for p in pairs]).replace("'", '"')))
        assert (evaluate.linear_model(system(loader.load(path))) is not None) == modelled


# ----------------------------------------------------- co-simulation vs exact

def test_active_car_matches_its_exact_criteria(result):
    (active,) = result.systems
    assert active.exact is not None
    for name in ("ACC", "DTL", "SWS"):
        value, lo, hi = active.metrics[name]
        assert value == pytest.approx(active.exact[name], rel=0.03), name
        assert lo <= active.exact[name] <= hi, name


def test_exact_values_are_the_design_models(result):
    """study's closed loop (SI, from the FMU parameters) = control's (thesis units, from the law)."""
    (active,) = result.systems
    gains = active.spec.controller_values
    law = [gains["K_deflection"] / 1e3, gains["K_wheel_velocity"] / 1e3, gains["K_body_velocity"] / 1e3]
    exact = linear.criteria(models.closed_loop_model("limited", law), evaluate.road_psd(active.spec), 20.0)
    assert (active.exact["ACC"], active.exact["DTL"], active.exact["SWS"]) == pytest.approx(tuple(exact), rel=1e-9)


# ----------------------------------------------------------------- Fig 4.3

def test_sweep_findings(result):
    (sweep,) = result.sweeps
    findings = {f.claim.check: f for f in sweep.findings}
    assert set(findings) == set(equal_workspace.CLAIMS)
    assert all(f.verdict in VERDICTS and f.why for f in findings.values())
    meeting = findings["suboptimal_meets_full_state"].numbers.set_index("point").loc["meeting"]
    assert meeting["q1"] == pytest.approx(3549.0, rel=1e-3)  # where K1 = -K2, whatever the grid
    assert meeting["K1"] == pytest.approx(-meeting["K2"], rel=1e-6)
    assert abs(meeting["gap (%)"]) < 100 * verdicts.TIE
    # the limited-state search runs off toward road holding: listed, not plotted
    left_out = sweep.omitted[sweep.omitted.law == "limited"]
    assert len(left_out) and (left_out.q1 > 2e4).all()
    assert not set(left_out.q1) & set(sweep.usable["limited"].q1)


def test_report_writes_the_plot_and_the_findings(result, tmp_path):
    out = tmp_path / "ch4"
    files = document.write(result, out)
    assert {"fig43.png", "fig43.csv", "report.md"} <= set(files)
    assert (out / "fig43.png").stat().st_size > 1000
    text = (out / "report.md").read_text()
    assert "## Sweep `fig43`" in text and "![fig43](fig43.png)" in text
    for claim in result.scenario.sweeps[0].claims:
        assert claim.text in text and f"`{claim.check}`" in text
    assert "Points left out of the plot and the findings:" in text
    assert "QuarterCarActive + StateFeedback" in text and "StateFeedback.fmu" in text
