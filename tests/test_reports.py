"""The report's plots for the semi-active systems and the Fig 9.2 command, on
a tiny scenario run through the command line: every plot is written and
non-empty, and `fig92` refuses a folder that holds no results."""

from __future__ import annotations


import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, fmu_path, run_cli

TINY = """
title = "test: one of each damper plot, short records"
[road]
G = 5e-6
p = 2.5
n_co = 0.005
V = 20.0
[simulation]
duration = 40.96
warmup = 1.0
step = 0.002
seeds = [1]
[analysis]
batches = 2
[report]
reference = "passive"
[[systems]]
name = "passive"
vehicle = "QuarterCarPassive"
[[systems]]
name = "cv"
vehicle = "QuarterCarSemiActive"
controller = "ClippedOptimal"
wiring = "controlled_quarter_car"
parameters = { C_min = 300.0, C_max = 2500.0, T_valve = 0.01 }
[[systems]]
name = "switchable"
vehicle = "QuarterCarSemiActive"
controller = "Karnopp"
wiring = "controlled_quarter_car"
parameters = { T_valve = 0.01, T_threshold = 0.01 }
[[systems]]
name = "active"
vehicle = "QuarterCarActive"
controller = "StateFeedback"
wiring = "controlled_quarter_car"
controller_parameters = { K_deflection = -7239.39, K_wheel_velocity = -444.433, K_body_velocity = 2355.64 }
[[sweeps]]
name = "passive-d"
kind = "passive_workspace"
system = "passive"
ks = [10000.0, 30000.0]
points = 2
sws = 0.029
[[sweeps]]
name = "active-weights"
kind = "weights"
system = "active"
design = "active"
q1 = [100.0, 1000.0]
q2 = 75.0
points = 2
[[claims]]
text = "The switchable damper is more comfortable than the passive car."
subject = "switchable"
reference = "passive"
acc = [-1.0, 0.0]
"""


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarPassive", "QuarterCarActive", "QuarterCarSemiActive", "StateFeedback",
                 "ClippedOptimal", "Karnopp"):
        fmu_path(name)


def orchestrator(*args):
    return run_cli(*args, timeout=120)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reports")
    (folder / "tiny.toml").write_text(TINY)
    proc = orchestrator("run", folder / "tiny.toml", "--out", folder / "tiny", "--quiet", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    return folder / "tiny"


def test_every_plot_is_written(finished):
    plots = ["psd_passive.png", "psd_cv.png", "psd_switchable.png", "psd_active.png", "fv_cv.png",
             "switching_switchable.png", "acc_dtl.png"]
    for name in plots:
        assert (finished / name).stat().st_size > 10_000, name
    assert not (finished / "fv_switchable.png").exists() and not (finished / "switching_cv.png").exists()


def test_report_names_the_plots_curves_and_claims(finished):
    text = (finished / "report.md").read_text()
    assert "overlaid with those of `passive`" in text
    for name in ("fv_cv.png", "switching_switchable.png", "acc_dtl.png"):
        assert f"]({name})" in text
    assert "## Sweep `passive-d`" in text and "## Sweep `active-weights`" in text
    assert "The switchable damper is more comfortable than the passive car." in text
    curves = pd.read_csv(finished / "curves.csv")
    assert list(curves.columns) == ["curve", "acc", "dtl", "sws"]
    assert set(curves.curve) == {"passive-d", "active-weights"} and len(curves) == 4
    np.testing.assert_allclose(pd.read_csv(finished / "passive-d.csv")["sws"], 0.029, rtol=1e-6)


def test_fig92_draws_the_folders(finished, tmp_path):
    out = tmp_path / "fig92.png"
    proc = orchestrator("fig92", finished, finished, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 10_000


def test_fig92_refuses_a_folder_without_metrics(finished, tmp_path):
    empty = tmp_path / "condX"
    empty.mkdir()
    out = tmp_path / "fig92.png"
    proc = orchestrator("fig92", finished, empty, "--out", out)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {empty}: no metrics.csv"), proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".fig92*"))


def test_jobs_below_one_is_refused(tmp_path):
    proc = orchestrator("run", ROOT / "scenarios" / "ch5.toml", "--out", tmp_path / "x", "--jobs", "0")
    assert proc.returncode == 2 and proc.stderr.strip() == (
        "error: --jobs 0: a number of worker processes >= 1 is required")
    assert not (tmp_path / "x").exists()


def test_plots_drawn_as_systems_finish_are_those_of_the_finished_result(tmp_path):
    """system_plots.Drawing, the run's each_system hook, draws each system's plots as soon as it and
    the reference system are in (here the reference is the last system, so the others wait for it):
    the same PNG bytes as system_figures drawn from the finished result. The first seed's record
    is kept only over the span its plot shows (the switching plot's first second), and not at all
    for a system without a damper plot."""
    from orchestrator.study.load import load
    from orchestrator.study.run import run
    from orchestrator.study.seeds import PLOTTED_SPAN
    from orchestrator.study.system_plots import Drawing, draw, system_figures

    path = tmp_path / "tiny.toml"
    path.write_text(TINY.replace('reference = "passive"', 'reference = "active"'))
    scenario = load(path)
    with Drawing(scenario) as drawing:
        result = run(scenario, each_system=drawing)
    figures = system_figures(result)
    assert sorted(drawing.drawn) == sorted(name for name, _, _ in figures)
    for name, plot, arguments in figures:
        assert drawing.drawn[name] == draw(plot, arguments), name
    records = {s.spec.name: None if s.first_record is None else s.first_record["time"].to_numpy()
               for s in result.systems}
    assert records["switchable"][-1] - records["switchable"][0] < PLOTTED_SPAN["Karnopp"]
    assert records["cv"][-1] - records["cv"][0] > 30.0
    assert records["passive"] is None and records["active"] is None  # no damper plot: nothing kept


def test_log_axes_label_their_decades_as_plain_text_and_titles_sit_where_matplotlib_would_put_them():
    """figures.decade_labels: 10⁻², 10⁰, 10³ for the decades (no mathtext to parse), the plain
    number elsewhere. figures.title places a title at the axes' top, which is where matplotlib's
    own placement leaves it when no tick label reaches above the axes: the same pixels."""
    import io

    from orchestrator.figures import decade_labels, fixed_figure, title

    fig = fixed_figure((3, 2), left=0.2, right=0.95, bottom=0.2, top=0.8)
    ax = fig.subplots()
    decade_labels(ax.xaxis)
    label = ax.xaxis.get_major_formatter()
    assert [label(v, 0) for v in (0.01, 1.0, 1000.0, 20.0, 0.5)] == ["10⁻²", "10⁰", "10³", "20", "0.5"]

    def png(placed: bool) -> bytes:
        fig = fixed_figure((3, 2), left=0.2, right=0.95, bottom=0.2, top=0.8)
        ax = fig.subplots()
        ax.loglog([0.1, 10.0], [1e-3, 1.0])
        (title(ax, "ACC = 0.52 m/s²") if placed else ax.set_title("ACC = 0.52 m/s²"))
        out = io.BytesIO()
        fig.savefig(out, format="png", dpi=60)
        return out.getvalue()

    assert png(placed=True) == png(placed=False)
