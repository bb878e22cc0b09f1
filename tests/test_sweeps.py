"""The sweep engine (orchestrator.study.kinds.design_sweep): grid, list and contour sweeps in
scenarios, their mistakes as one line, the point store (a run resumes from it,
a killed run loses no point and runs none twice), failed points recorded, and
the same results on a dask.distributed LocalCluster as on the process pool."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, fmu_path, scenario_error
from orchestrator.analysis import linear, road_spectra
from orchestrator.study import claims
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.points import digest, point_key
from orchestrator.study.kinds import design_spec
from orchestrator.study.kinds import design_sweep
from orchestrator.study.run import run as run_study

HEAD = """
title = "test sweeps"
[road]
G = 5e-6
p = 2.5
n_co = 0.005
V = 20.0
[simulation]
duration = {duration}
warmup = 1.0
step = {step}
seeds = [1]
[analysis]
batches = 2
band = [0.3, 15.0]
[[systems]]
name = "passive"
vehicle = "QuarterCarPassive"
parameters = {{ Ks = 22000.0, Cs = 1500.0 }}
[[systems]]
name = "switchable"
vehicle = "QuarterCarSemiActive"
controller = "Karnopp"
parameters = {{ Ks = 22000.0 }}
controller_parameters = {{ C_hard = 1500.0, C_soft = 1500.0 }}
"""

SWITCHABLE_GRID = """
[[sweeps]]
name = "grid"
kind = "grid"
system = "switchable"
axes = {{ "controller_parameters.soft_ratio" = {ratios}, "controller_parameters.C_hard" = [1320.0, 2380.0] }}
"""


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarPassive", "QuarterCarSemiActive", "Karnopp"):
        fmu_path(name)


def write(tmp_path: Path, body: str, duration=20.48, step=0.002, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_text(HEAD.format(duration=duration, step=step) + body)
    return path


# ------------------------------------------------------------------ schema

@pytest.mark.parametrize("sweep, expected", [
    ('kind = "grid"\nsystem = "passive"\naxes = { "vehicle.Ks" = [1.0] }', "a parameter path"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.Kss" = [1.0] }', "not a parameter"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.Ks" = [-5.0] }', "parameters.Ks"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "controller_parameters.soft_ratio" = [0.5] }', "no controller"),
    ('kind = "grid"\nsystem = "switchable"\naxes = { "controller_parameters.soft_ratio" = [1.5] }', "(0, 1]"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "weights.q1" = [1.0] }', "needs the sweep's design"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.d" = [0.3], "parameters.Cs" = [1.0] }',
     "sweep one of them"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.Ks" = { from = 1.0, to = 2.0 } }', "points"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.Ks" = [1000.0, 1000.0] }', "each value at most once"),
    ('kind = "grid"\nsystem = "nobody"\naxes = { "parameters.Ks" = [1000.0] }', "no such system"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "road.seed" = [3] }', "not allowed here"),
    ('kind = "contour"\nsystem = "passive"\naxes = { "parameters.Ks" = [1e4] }\nsolve = "parameters.Ks"\n'
     'range = [0.1, 1.0]\nsws = 0.029', "cannot also be an axis"),
    ('kind = "contour"\nsystem = "passive"\naxes = { "parameters.Ks" = [1e4] }\nsolve = "parameters.d"\n'
     'range = [1.0, 0.1]\nsws = 0.029', "0 < low < high"),
    ('kind = "list"\nsystem = "passive"\ncases = [{ "parameters.Ks" = 1e4 }, { "parameters.Cs" = 1e3 }]',
     "the same parameters"),
    ('kind = "grid"\nsystem = "passive"\naxes = { "parameters.Ks" = [1e4] }\n[[sweeps.claims]]\ncheck = "select"\n'
     'text = "x"', "allowed:"),
    ('kind = "contour"\nsystem = "passive"\naxes = { "parameters.Ks" = [1e4] }\nsolve = "parameters.d"\n'
     'range = [0.1, 1.0]\nsws = 0.029\n[[sweeps.claims]]\ncheck = "on_contour"\ntext = "x"\n'
     'at = { "parameters.Ks" = 1e4 }\nrtol = 0.01', "give parameters.d too"),
])
def test_sweep_mistakes_are_one_line(tmp_path, sweep, expected):
    message = scenario_error(write(tmp_path, f'\n[[sweeps]]\nname = "s"\n{sweep}\n'))
    assert message.startswith(str(tmp_path / "s.toml")) and "sweeps[0]" in message, message
    assert expected in message, message


def test_set_overrides_a_sweep_and_claims_name_its_curves(tmp_path):
    path = write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0, 0.5]") + """
[[claims]]
text = "x"
subject = "grid.C_hard=2380"
reference = "grid.C_hard=1320"
acc = [-1.0, 1.0]
""")
    sc = loader.load(path, ['sweeps.grid.axes={ "controller_parameters.soft_ratio" = [1.0, 0.6, 0.3], '
                              '"controller_parameters.C_hard" = [1320.0, 2380.0] }'])
    spec = sc.sweeps[0]
    assert len(spec.cases) == 6 and spec.curve_names == ("C_hard=1320", "C_hard=2380")
    bad = path.read_text().replace('subject = "grid.C_hard=2380"', 'subject = "grid.C_hard=99"')
    path.write_text(bad)
    assert "its curves: C_hard=1320, C_hard=2380" in scenario_error(path)


# ---------------------------------------------------------- evaluations

def test_exact_grid_matches_linear_criteria(tmp_path):
    sc = loader.load(write(tmp_path, """
[[sweeps]]
name = "g"
kind = "grid"
system = "passive"
axes = { "parameters.Ks" = [5000.0, 22000.0], "parameters.d" = [0.2, 0.6], "road.V" = [10.0, 30.0] }
"""))
    result = design_sweep.run(sc.sweeps[0], sc, Executor())
    assert (result.points["evaluated"] == "exact").all() and len(result.points) == 8
    road = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
    for _, row in result.points.iterrows():
        cs = 2 * row["parameters.d"] * np.sqrt(row["parameters.Ks"] * 317.5)
        assert row["parameters.Cs"] == pytest.approx(cs)
        c = linear.criteria(linear.quarter_car_passive(ks=row["parameters.Ks"], cs=cs), road, row["road.V"],
                            f_band=(0.3, 15.0))
        assert (row["acc"], row["dtl"], row["sws"]) == pytest.approx(tuple(c), rel=1e-10)


def test_store_resumes_and_failed_points_are_recorded(tmp_path, monkeypatch):
    sc = loader.load(write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0, 0.5, 0.2]")))
    spec = sc.sweeps[0]
    real = design_sweep.evaluate_point

    def flaky(spec, point, scenario):
        if point["controller_parameters.soft_ratio"] == 0.5 and point["controller_parameters.C_hard"] == 2380.0:
            raise RuntimeError("valve\nstuck")
        return real(spec, point, scenario)

    monkeypatch.setattr(design_sweep, "evaluate_point", flaky)
    stored = Executor(Options(jobs=1, store=tmp_path / "store"))
    first = design_sweep.run(spec, sc, stored)
    failed = first.points[first.points["status"] == "failed"]
    assert len(failed) == 1 and failed["reason"].iloc[0] == "failed: RuntimeError: valve stuck"
    assert first.ran == 6 and first.from_store == 0 and len(first.usable) == 5
    assert first.points["evaluated"].eq("co-simulated").sum() == 5

    # a resume runs the failed point again (a fault, not a mistake in the input), and no other
    failing = first.points[first.points["status"] == "failed"]["key"].iloc[0]
    monkeypatch.setattr(design_sweep, "evaluate_point", lambda spec, point, scenario: real(spec, point, scenario)
                        if point_key(point) == failing else pytest.fail("a stored point ran again"))
    again = design_sweep.run(spec, sc, stored)
    assert again.ran == 1 and again.from_store == 5 and (again.points["status"] == "done").all()
    settings = digest(design_sweep.described(spec, sc))
    lines = (tmp_path / "store" / "grid" / f"{settings}.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["digest"] == settings and len(lines) == 8

    # other settings: a store of their own, beside the first
    changed = loader.load(write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0, 0.5, 0.2]"), duration=40.96))
    monkeypatch.setattr(design_sweep, "evaluate_point", real)
    fresh = design_sweep.run(changed.sweeps[0], changed, stored)
    assert fresh.ran == 6 and not fresh.notes and len(list((tmp_path / "store" / "grid").iterdir())) == 2


def test_a_killed_sweep_resumes_with_no_point_lost_or_run_twice(tmp_path):
    ratios = "[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1]"
    path = write(tmp_path, SWITCHABLE_GRID.format(ratios=ratios), duration=81.92, step=0.001)
    sc = loader.load(path)
    out = tmp_path / "out"
    store = tmp_path / ".sweeps" / "out" / "grid" / f"{digest(design_sweep.described(sc.sweeps[0], sc))}.jsonl"
    command = [sys.executable, "-m", "orchestrator", "run", str(path), "--out", str(out), "--jobs", "1", "--quiet"]
    process = subprocess.Popen(command, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        if store.exists() and len(store.read_text().splitlines()) >= 1 + 4:
            break
        time.sleep(0.02)
    assert process.poll() is None, "the sweep finished before it could be killed"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=10)
    done_before = len(store.read_text().splitlines()) - 1
    assert 4 <= done_before < 20 and not out.exists()

    rerun = subprocess.run(command[:-1], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"sweep grid: {done_before} of 20 points from {store}" in rerun.stderr
    records = [json.loads(line) for line in store.read_text().splitlines()[1:]]
    keys = [r["key"] for r in records]
    assert len(keys) == 20 and len(set(keys)) == 20  # every point once: none lost, none run twice
    assert all(r["status"] == "done" for r in records)
    table = pd.read_csv(out / "grid.csv")
    assert len(table) == 20 and table["acc"].notna().all()
    assert f"{done_before} from the point store, {20 - done_before} run now" in (out / "report.md").read_text()


def test_dask_local_cluster_gives_the_process_pool_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    sc = loader.load(write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0, 0.3]")))
    spec = sc.sweeps[0]
    pool = design_sweep.run(spec, sc, Executor(Options(jobs=2)))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, protocol="tcp") as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        on_dask = design_sweep.run(spec, sc, Executor(Options(jobs=2, scheduler=cluster.scheduler_address)))
    columns = ["controller_parameters.soft_ratio", "controller_parameters.C_hard", "acc", "dtl", "sws", "status"]
    assert (on_dask.points["status"] == "done").all()
    pd.testing.assert_frame_equal(pool.points[columns], on_dask.points[columns])


# -------------------------------------------------------------------- CLI

def test_cli_scheduler_mistakes_are_one_line(tmp_path, capsys):
    from orchestrator import cli

    path = write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0]"))
    for address in ("127.0.0.1:8786", "http://host:80", "tcp://"):
        assert cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--scheduler", address]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--scheduler" in err and "tcp://127.0.0.1:8786" in err, err
    bad = write(tmp_path, '\n[[sweeps]]\nname = "g"\nkind = "grid"\nsystem = "passive"\n'
                          'axes = { "parameters.Ks" = [0.5e9] }\n', name="bad.toml")
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "out2")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweeps[0].axes.parameters.Ks" in err, err


def test_study_run_dispatches_grid_sweeps(tmp_path):
    sc = loader.load(write(tmp_path, """
[[sweeps]]
name = "g"
kind = "list"
system = "passive"
cases = [{ "parameters.Ks" = 10000.0, "parameters.d" = 0.5 }, { "parameters.Ks" = 22000.0, "parameters.d" = 0.28 }]
"""))
    result = run_study(sc, Executor(Options(jobs=1)))
    assert isinstance(result.sweeps[0], design_spec.DesignSweepResult)
    assert list(claims.curves(result)) == ["g"] and len(claims.curve_table(result)) == 2
