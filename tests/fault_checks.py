"""What the fault tests (tests/test_faults*.py) check after each fault they inject, and the
tally of it that the test run prints at its end (see conftest.pytest_terminal_summary):
how many faults were injected, how many results were lost, how many tracebacks were shown.

Every command a fault test runs goes through `orchestrator` (a subprocess) or `in_process`,
so every error output is read for a traceback; every previous result a test kept is
compared through `kept`. A failed check fails its test too: the tally says how often."""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

from conftest import ROOT, folder_bytes, one_error_line, run_cli

__all__ = ["TALLY", "orchestrator", "in_process", "read", "one_error_line", "kept", "every_point_once"]


@dataclass
class Tally:
    faults: int = 0      # fault tests run (each injects its fault; a parametrised case counts once)
    outputs: int = 0     # error outputs read
    tracebacks: int = 0  # of those, the ones showing a traceback
    results: int = 0     # results checked after a fault: previous results folders and point stores
    lost: int = 0        # of those, a folder not kept byte for byte, a store missing a point or holding one twice

    def line(self) -> str:
        return (f"faults injected: {self.faults}, results lost: {self.lost} of {self.results} checked, "
                f"tracebacks shown: {self.tracebacks} of {self.outputs} error outputs")


TALLY = Tally()


def read(stderr: str) -> str:
    """An error output a fault test has read (it counts, and any traceback in it)."""
    TALLY.outputs += 1
    TALLY.tracebacks += "Traceback (most recent call last)" in stderr
    return stderr


def orchestrator(*args, cwd=ROOT, env=None, clean_env=False, timeout=300) -> subprocess.CompletedProcess:
    """The command line in a subprocess (conftest.run_cli), its error output read; `clean_env`
    gives it only PATH, HOME and PYTHONPATH (= cwd), as a user's copy of the package would
    run, else this environment plus `env`."""
    if clean_env:
        env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(cwd), "HOME": str(cwd), **(env or {})}
    else:
        env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    done = run_cli(*args, cwd=cwd, env=env, timeout=timeout)
    read(done.stderr)
    return done


def in_process(capsys, *args) -> subprocess.CompletedProcess:
    """The command line run in this process (so a test can inject a fault with monkeypatch)."""
    from orchestrator import cli

    status = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(args, status, captured.out, read(captured.err))


def kept(folder: Path, before: dict[str, bytes]) -> bool:
    """Whether the result in `folder` is still, byte for byte, the `before` a fault followed."""
    TALLY.results += 1
    same = Path(folder).is_dir() and folder_bytes(folder) == before
    TALLY.lost += not same
    return same


def every_point_once(store: Path, total: int) -> bool:
    """Whether the point store `store` holds `total` points, each done and each once."""
    import json

    TALLY.results += 1
    records = [json.loads(line) for line in Path(store).read_text().splitlines()[1:]]
    whole = len(records) == total == len({r["key"] for r in records}) and all(r["status"] == "done" for r in records)
    TALLY.lost += not whole
    return whole
