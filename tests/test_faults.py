"""Nothing lost under faults (issue 17): each fault is injected and the tests
assert that the previous result is intact, nothing outside the tool's own
folders is removed, and the error is one line on stderr with the exit status
the README documents (cli.EXIT_STATUS)."""

from __future__ import annotations

import errno
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, earlier_result, fmu_path, folder_bytes
from fault_checks import in_process, kept, one_error_line, orchestrator
from orchestrator import cli
from orchestrator.report import folders

MINIMAL = ROOT / "tests" / "scenarios" / "minimal.toml"
QUICK = ("--quiet", "--jobs", "1", "--set", "simulation.seeds=[1]")  # one seed of the minimal scenario: ~3 s


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarPassive")


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every path below `folder` with its bytes (None for a folder)."""
    return {str(p.relative_to(folder)): None if p.is_dir() else p.read_bytes()
            for p in sorted(folder.rglob("*"))}


def complete(folder: Path) -> bool:
    """Whether `folder` is a whole result: its marker lists exactly the files it holds."""
    listed = json.loads((folder / folders.MARKER).read_text())["files"]
    return sorted(listed) == sorted(set(folder_bytes(folder)) - {folders.MARKER}) and len(listed) > 2


# --- results folders and environment errors

@pytest.mark.parametrize("out, why", [(".", "is the current folder"), ("..", "is the current folder"),
                                      ("/", "is the current folder"),
                                      ("mine", "is not a results folder of this tool"),
                                      ("legacy", "is not a results folder of this tool"),
                                      ("forged", "is not a results folder of this tool"),
                                      ("extra", "holds notes.txt, which this tool did not write"),
                                      ("file.txt", "is a file, not a results folder"),
                                      ("file.txt/out", "file.txt is a file, not a folder")])
def test_an_out_that_is_not_this_tools_results_is_refused_and_untouched(tmp_path, out, why):
    work = tmp_path / "work"
    work.mkdir()
    (work / "keep.txt").write_text("precious\n")
    (work / "mine").mkdir()
    (work / "mine" / "data.csv").write_text("a user's data\n")
    (work / "legacy").mkdir()  # looks like results, but no marker: not known to be the tool's
    (work / "legacy" / "report.md").write_text("# results of some other tool\n")
    (work / "forged").mkdir()  # a marker that is not this tool's JSON
    (work / "forged" / folders.MARKER).write_text("[1, 2]\n")
    earlier_result(work / "extra")
    (work / "extra" / "notes.txt").write_text("the user's notes, added later\n")
    (work / "file.txt").write_text("a file\n")
    before = tree(tmp_path)
    done = orchestrator("run", MINIMAL, "--out", out, *QUICK, cwd=work)
    line = one_error_line(done, 2)
    assert line.startswith(f"error: --out {out}: ") and why in line, line
    assert tree(tmp_path) == before


def test_a_results_folder_of_this_tool_is_replaced_and_only_its_files_removed(tmp_path):
    out = tmp_path / "out"
    earlier_result(out, ["metrics.csv", "old_plot.png"])
    done = orchestrator("run", MINIMAL, "--out", out, *QUICK)
    assert done.returncode == 0, done.stderr
    assert "old_plot.png" not in folder_bytes(out) and "timeseries.csv" in folder_bytes(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing aside, no partial folder


def test_a_failing_run_leaves_the_previous_result_intact(tmp_path):
    out = tmp_path / "out"
    before = earlier_result(out)
    done = orchestrator("run", MINIMAL, "--out", out, *QUICK, "--set", "road.source=file",
                        "--set", "road.file=/no/such/road.csv")
    one_error_line(done, 1)
    assert kept(out, before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("fault, status", [(KeyboardInterrupt, 130), (RuntimeError, None)])
def test_a_run_that_breaks_while_writing_leaves_the_previous_result_intact(capsys, monkeypatch, tmp_path,
                                                                          fault, status):
    """An interrupt is one line and 130; a programming error is not swallowed (its traceback
    shows) but loses nothing either."""
    from orchestrator.study import document

    out = tmp_path / "out"
    before = earlier_result(out)

    def breaks(result, folder, *_):
        (folder / "metrics.csv").write_text("half written")
        raise fault("injected")

    monkeypatch.setattr(document, "_write_all", breaks)
    if status is None:
        with pytest.raises(fault):
            cli.main(["run", str(MINIMAL), "--out", str(out), *QUICK])
    else:
        one_error_line(in_process(capsys, "run", MINIMAL, "--out", out, *QUICK), status)
    assert kept(out, before)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_sigkill_of_the_run_keeps_the_previous_result_and_the_next_run_cleans_up(tmp_path):
    out = tmp_path / "out"
    before = earlier_result(out)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # killed at a random moment of the run
    run = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", str(MINIMAL), "--out", str(out), *QUICK],
                           cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(random.uniform(0.5, 3.0))
    run.send_signal(signal.SIGKILL)
    run.wait(timeout=30)
    now = folder_bytes(out)
    assert now == before or complete(out), "killed after its swap, the run may have put its complete result in"
    before = now
    # killed while its new result is half written: the hidden partial folder stays behind
    writer = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from orchestrator.report import folders\n"
        "def write(folder):\n"
        "    (folder / 'metrics.csv').write_text('half')\n"
        "    print('writing', flush=True); time.sleep(60)\n"
        f"folders.write_folder(Path({str(out)!r}), write)\n")], cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
    assert writer.stdout.readline() == "writing\n"
    writer.send_signal(signal.SIGKILL)
    writer.wait(timeout=30)
    assert (tmp_path / f".out.partial-{writer.pid}" / "metrics.csv").exists()
    assert kept(out, before)
    done = orchestrator("run", MINIMAL, "--out", out, *QUICK)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"], "the killed run's partial folder is left"
    assert "timeseries.csv" in folder_bytes(out)


def test_a_previous_result_moved_aside_by_a_run_killed_mid_swap_is_put_back(tmp_path):
    out = tmp_path / "out"
    before = earlier_result(out)
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    out.rename(tmp_path / f".out.previous-{int(gone.stdout)}")  # as a run killed between its two renames
    folders.prepare(out)
    assert kept(out, before) and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("error", [errno.EACCES, errno.EROFS, errno.ENOSPC])
def test_a_refused_write_is_one_line_with_status_3_and_the_debug_flag_shows_it(capsys, monkeypatch, tmp_path,
                                                                               error):
    out = tmp_path / "out"
    before = earlier_result(out)

    def refused(self, *args, **kwargs):
        raise OSError(error, os.strerror(error), str(self))

    monkeypatch.setattr(Path, "mkdir", refused)
    line = one_error_line(in_process(capsys, "run", MINIMAL, "--out", out, *QUICK), 3)
    assert line == f"error: {out}: cannot be written ({os.strerror(error)})"
    with pytest.raises(cli.EnvironmentFault):
        cli.main(["--debug", "run", str(MINIMAL), "--out", str(out), *QUICK])
    assert kept(out, before)


def test_a_full_disk_while_the_results_are_written_keeps_the_previous_result(capsys, monkeypatch, tmp_path):
    import pandas as pd

    out = tmp_path / "out"
    before = earlier_result(out)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pd.DataFrame, "to_csv", full)
    line = one_error_line(in_process(capsys, "run", MINIMAL, "--out", out, *QUICK), 3)
    assert line == f"error: {out}: cannot be written (No space left on device)"
    assert kept(out, before) and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs (mounting needs root; skipped without it), unmounted at the end."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=True)


def fill(disk: Path) -> None:
    """Fill `disk` to its last byte."""
    with open(disk / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def commands(tmp_path: Path, disk: Path) -> dict[str, list]:
    """Every command that writes, writing into `disk` (their inputs elsewhere)."""
    results = tmp_path / "results"
    results.mkdir()
    (results / "metrics.csv").write_text("system,ACC,DTL\npassive,2.2,1.3\n")
    ssp = tmp_path / "passive.ssp"
    done = orchestrator("export-ssp", MINIMAL, ssp, "--system", "passive")
    assert done.returncode == 0, done.stderr
    shutil.copy(ROOT / "scenarios" / "ch4.toml", disk / "ch4.toml")
    return {"run": ["run", MINIMAL, "--out", disk / "out", *QUICK],
            "fig92": ["fig92", results, "--out", disk / "fig92.png"],
            "identify-road": ["identify-road", "--rms", ROOT / "orchestrator" / "data" / "table8_1.toml",
                              "--out", disk / "identified"],
            "export-ssp": ["export-ssp", MINIMAL, disk / "passive.ssp", "--system", "passive"],
            "run-ssp": ["run-ssp", ssp, "--out", disk / "result.csv", "--stop-time", "1.5"],  # recorded after the 1 s warm-up
            "design --into": ["design", "--law", "full", "--q1", 750, "--q2", 75, "--into", disk / "ch4.toml",
                              "--system", "active-table9-1"]}


def test_every_command_on_a_full_disk_is_one_line_with_status_3(tmp_path, small_disk):
    runs = commands(tmp_path, small_disk)
    earlier = small_disk / "earlier"
    before = earlier_result(earlier)
    scenario = (small_disk / "ch4.toml").read_bytes()
    fill(small_disk)
    env = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
    for name, args in runs.items():
        done = orchestrator(*args, env=env)
        line = one_error_line(done, 3)
        assert line.endswith(": cannot be written (No space left on device)"), (name, line)
    done = orchestrator("run", MINIMAL, "--out", earlier, *QUICK)
    one_error_line(done, 3)
    assert kept(earlier, before) and (small_disk / "ch4.toml").read_bytes() == scenario
    assert sorted(p.name for p in small_disk.iterdir()) == ["ch4.toml", "earlier", "filler"]


def test_every_command_into_a_read_only_folder_is_one_line_with_status_3(tmp_path, small_disk):
    runs = commands(tmp_path, small_disk)
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    for name, args in runs.items():
        done = orchestrator(*args, env={"XDG_CACHE_HOME": str(tmp_path / "cache")})
        line = one_error_line(done, 3)
        assert line.endswith(": cannot be written (Read-only file system)"), (name, line)
