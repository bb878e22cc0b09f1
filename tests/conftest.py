"""Shared helpers for the tests: where the built FMUs are, and FMI instances
with a logger that records what the FMU says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from orchestrator.errors import ConfigError
from orchestrator.fmi.instance import FmuInstance
from orchestrator.study import load as loader

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "fmus"
MODEL_NAMES = sorted(p.parent.name for p in (ROOT / "models").glob("*/variables.toml"))


def scenario_error(path, overrides=()) -> str:
    """The one-line ConfigError message loading the scenario (with --set overrides) must give."""

    with pytest.raises(ConfigError) as info:
        loader.load(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


def earlier_result(out: Path, files=("metrics.csv", "report.md")) -> dict[str, bytes]:
    """Write a results folder as an earlier run of this tool would (its marker included),
    each file holding its own name; returns every file's bytes, to check it is kept."""
    from orchestrator.report import folders

    def write(folder: Path) -> list[str]:
        for name in files:
            (folder / name).write_text(f"{name} of an earlier run\n")
        return list(files)

    folders.write_folder(out, write)
    return folder_bytes(out)


def folder_bytes(folder: Path) -> dict[str, bytes]:
    """Every file of `folder` (not below it) by name, as bytes."""
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir()) if p.is_file()}


def run_cli(*args, cwd=ROOT, env=None, timeout=300) -> subprocess.CompletedProcess:
    """`python -m orchestrator ARGS` in a subprocess from `cwd` (env: the whole environment, or None
    for this one), its output captured as text."""
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def one_error_line(done: subprocess.CompletedProcess, status: int = 2) -> str:
    """The one line a refused or failed command printed, after checking its exit status."""
    assert done.returncode == status, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    return lines[0]


def fmu_path(name: str) -> Path:
    path = FMU_DIR / f"{name}.fmu"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make fmus` first")
    return path


_unpacked: dict[str, tuple[Path, object]] = {}


def unpacked(name: str, tmp_root: Path) -> tuple[Path, object]:
    """Extract an FMU once per test session; return (folder, model description)."""
    if name not in _unpacked:
        folder = Path(extract(str(fmu_path(name)), unzipdir=str(tmp_root / name)))
        _unpacked[name] = (folder, read_model_description(str(folder)))
    return _unpacked[name]


@pytest.fixture(scope="session")
def unpack(tmp_path_factory):
    root = tmp_path_factory.mktemp("fmus")
    return lambda name: unpacked(name, root)


class Instance(FmuInstance):
    """One FMU instance for tests, with shortcuts; raises fmpy's FMICallException on failed calls."""

    def __init__(self, folder: Path, md, name: str = "instance", logging_on: bool = False, guid: str | None = None):
        super().__init__(name, md, str(folder), logging_on=logging_on, guid=guid)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}

    def call(self, what, fn, *args, **kwargs):
        if what == "fmi2Instantiate":
            return super().call(what, fn, *args, **kwargs)
        return fn(*args, **kwargs)

    def errors(self) -> str:
        return "\n".join(self.error_lines())

    def set(self, **values):
        self.set_values(values)

    def get(self, *names) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in names])

    def initialize(self, start=0.0, stop=None, **values):
        self.slave.setupExperiment(startTime=start, stopTime=stop)
        self.set(**values)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def free(self):
        self.slave.freeInstance()


# The fault tests' tally (tests/fault_checks.py), printed at the end of every run that ran them.

def pytest_runtest_logreport(report):
    if report.when == "call" and Path(report.fspath).name.startswith("test_faults"):
        from fault_checks import TALLY

        TALLY.faults += 1


def pytest_terminal_summary(terminalreporter):
    from fault_checks import TALLY

    if TALLY.faults:
        terminalreporter.write_line(TALLY.line())
