"""Faults of the worker processes (issue 17): a killed worker's point is retried on a fresh
pool and nothing else is lost, workers die with their parent, a resume reruns the failed
points that were not the input's fault, and a run with failed points exits non-zero."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

from conftest import ROOT, fmu_path
from fault_checks import every_point_once, read
from orchestrator import cli
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.study.execute import Executor, Options, Task, remove_leftovers
from orchestrator.study.points import PointStore
from orchestrator.study.kinds import design_sweep
from test_sweeps import SWITCHABLE_GRID, write

RATIOS = "[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1]"  # with two C_hard: 20 points


@pytest.fixture(autouse=True)
def fmus_built():
    for name in ("Road", "QuarterCarSemiActive", "Karnopp"):
        fmu_path(name)


# ------------------------------------------------------------- tasks run on workers

def square_or_die_once(marker: str, x: int) -> int:
    """x squared; the first time x is 2 (no marker yet) it SIGKILLs its own worker."""
    if x == 2 and not os.path.exists(marker):
        Path(marker).write_text("died once")
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def square_or_always_die(x: int) -> int:
    if x == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def counted(calls: str, x: int) -> int:
    """x squared, each call noted; x = 1 is a mistake in the input, x = 2 a fault."""
    with open(calls, "a") as out:
        out.write(f"{x}\n")
    if x == 1:
        raise ConfigError("a mistake in the input")
    if x == 2 and len(Path(calls).read_text().split()) < 4:
        raise RuntimeError("a valve stuck")
    return x * x


def test_a_point_whose_worker_died_is_retried_and_no_other_is_charged(tmp_path):
    tasks = [Task(str(x), f"x = {x}", square_or_die_once, (str(tmp_path / "died"), x)) for x in range(8)]
    store = PointStore(tmp_path / "s.jsonl", "d")
    with Executor(Options(jobs=2)) as executor:
        records = executor.run("s", tasks, store)
    assert (tmp_path / "died").exists()
    assert {k: (r["status"], r["result"]) for k, r in records.items()} == {str(x): ("done", x * x) for x in range(8)}
    lines = (tmp_path / "s.jsonl").read_text().splitlines()[1:]
    assert sorted(json.loads(line)["key"] for line in lines) == [str(x) for x in range(8)]  # each once
    assert executor.failed == 0


def test_a_point_that_always_kills_its_worker_is_failed_with_the_signal_named(tmp_path):
    tasks = [Task(str(x), f"x = {x}", square_or_always_die, (x,)) for x in range(6)]
    with Executor(Options(jobs=2)) as executor:
        records = executor.run("s", tasks, PointStore(None, "d"))
    assert records["2"]["status"] == "failed" and records["2"]["error_kind"] == "fault"
    assert records["2"]["error"] == "worker process killed by SIGKILL (tried 3 times)"
    assert all(records[str(x)] ["result"] == x * x for x in range(6) if x != 2)
    assert executor.failed == 1


def test_map_retries_a_task_whose_worker_died(tmp_path):
    with Executor(Options(jobs=2)) as executor:
        assert executor.map(square_or_die_once, [(str(tmp_path / "died"), x) for x in range(5)],
                            [str(x) for x in range(5)]) == [0, 1, 4, 9, 16]


def test_on_dask_a_point_whose_worker_died_is_run_again_then_failed_as_a_fault(tmp_path):
    import dask
    distributed = pytest.importorskip("distributed")

    tasks = [Task(str(x), f"x = {x}", square_or_die_once, (str(tmp_path / "died"), x)) for x in range(4)]
    always = [Task(str(x), f"x = {x}", square_or_always_die, (x,)) for x in range(4)]
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                     dashboard_address=None) as cluster:
        executor = Executor(Options(scheduler=cluster.scheduler_address))
        once = executor.run("s", tasks, PointStore(None, "d"))
        assert (tmp_path / "died").exists() and executor.failed == 0
        assert {k: r["result"] for k, r in once.items()} == {str(x): x * x for x in range(4)}
        records = executor.run("s", always, PointStore(None, "d"))
        with pytest.raises(SimulationError, match=r"^x = \d: KilledWorker: "):  # all or nothing: the first to fail
            executor.map(square_or_always_die, [(x,) for x in range(4)], [f"x = {x}" for x in range(4)])
    assert records["2"]["status"] == "failed" and "KilledWorker" in records["2"]["error"]
    # Dask also charges the tasks queued on a worker that died: those fail as faults too, which a resume reruns
    assert all(r.get("result") == int(k) ** 2 or (r["error_kind"] == "fault" and "KilledWorker" in r["error"])
               for k, r in records.items())


def test_resume_reruns_fault_failures_but_not_user_errors(tmp_path):
    calls = tmp_path / "calls"
    tasks = [Task(str(x), f"x = {x}", counted, (str(calls), x)) for x in range(3)]
    first = Executor().run("s", tasks, PointStore(tmp_path / "s.jsonl", "d"))
    assert [first[k]["error_kind"] for k in "12"] == ["user", "fault"]
    again = Executor()
    second = again.run("s", tasks, PointStore(tmp_path / "s.jsonl", "d"))
    assert calls.read_text().split() == ["0", "1", "2", "2"]  # only the fault ran again
    assert second["2"]["result"] == 4 and second["1"]["status"] == "failed" and again.failed == 1


def test_resume_reruns_failures_of_stores_without_an_error_kind(tmp_path):
    path = tmp_path / "s.jsonl"
    PointStore(path, "d").add([{"key": "3", "label": "x = 3", "status": "failed", "error": "worker process died"}])
    records = Executor().run("s", [Task("3", "x = 3", counted, (str(tmp_path / "calls"), 3))], PointStore(path, "d"))
    assert records["3"]["result"] == 9


def test_a_run_with_failed_points_exits_1_after_writing_its_results(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, SWITCHABLE_GRID.format(ratios="[1.0, 0.5]"))
    real = design_sweep.evaluate_point

    def flaky(spec, point, scenario):
        if point["controller_parameters.soft_ratio"] == 0.5:
            raise RuntimeError("valve stuck")
        return real(spec, point, scenario)

    monkeypatch.setattr(design_sweep, "evaluate_point", flaky)
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"]) == 1
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f"error: 2 sweep points failed (see {tmp_path / 'out'}/report.md)"
    assert "2 failed" in (tmp_path / "out" / "report.md").read_text()
    monkeypatch.setattr(design_sweep, "evaluate_point", real)  # the fault is gone: a rerun completes
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"]) == 0


# ------------------------------------------------------------ killed processes

def _command(path: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "orchestrator", "run", str(path), "--out", str(out), "--jobs", "2", "--quiet"]


def _environment(tmp: Path) -> dict:
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)}


def _when_stored(process, sweep: Path, count: int) -> Path:
    """Wait until the sweep's store (in its folder `sweep`) holds `count` points (the run is under way)."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and process.poll() is None:
        for store in sweep.glob("*.jsonl"):
            if len(store.read_text().splitlines()) >= 1 + count:
                return store
        time.sleep(0.02)
    pytest.fail("the sweep finished (or did not start) before it could be killed")


def _workers(pid: int) -> list[psutil.Process]:
    return psutil.Process(pid).children()


def _gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_a_sweep_with_a_worker_killed_then_resumed_gives_the_uninterrupted_csv(tmp_path):
    path = write(tmp_path, SWITCHABLE_GRID.format(ratios=RATIOS), duration=40.96, step=0.001)
    env = _environment(tmp_path / "tmp")
    whole = subprocess.run(_command(path, tmp_path / "whole"), cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=300)
    read(whole.stderr)
    assert whole.returncode == 0, whole.stderr

    out = tmp_path / "killed"
    process = subprocess.Popen(_command(path, out), cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    store = _when_stored(process, tmp_path / ".sweeps" / "killed" / "grid", random.randint(1, 12))  # a random moment
    victim = _workers(process.pid)[0]
    victim.kill()
    stderr = read(process.communicate(timeout=300)[1])
    assert process.returncode == 0, stderr  # the killed worker's point ran again on a fresh worker
    resumed = subprocess.run(_command(path, out)[:-1], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    read(resumed.stderr)
    assert resumed.returncode == 0, resumed.stderr
    assert f"sweep grid: 20 of 20 points from {store}" in resumed.stderr

    assert every_point_once(store, 20)
    pd.testing.assert_frame_equal(pd.read_csv(out / "grid.csv"), pd.read_csv(tmp_path / "whole" / "grid.csv"))
    assert not list((tmp_path / "tmp").glob(f"cosim-{victim.pid}-*"))  # removed when the pool was replaced


def test_workers_die_with_their_killed_parent_and_their_folders_are_cleaned(tmp_path, monkeypatch):
    path = write(tmp_path, SWITCHABLE_GRID.format(ratios=RATIOS), duration=40.96, step=0.001)
    tmp = tmp_path / "tmp"
    process = subprocess.Popen(_command(path, tmp_path / "out"), cwd=ROOT, env=_environment(tmp),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _when_stored(process, tmp_path / ".sweeps" / "out" / "grid", 2)
    workers = _workers(process.pid)
    assert len(workers) == 2
    os.kill(process.pid, signal.SIGKILL)  # the main process only
    process.wait(timeout=10)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not all(_gone(w.pid) for w in workers):
        time.sleep(0.05)
    assert all(_gone(w.pid) for w in workers), "a worker outlived its parent"

    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    remove_leftovers()  # as the next run starts
    assert not [f.name for f in tmp.glob("cosim-*")]
