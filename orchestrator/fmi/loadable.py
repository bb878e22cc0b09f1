"""Whether an FMU's binary can be loaded at all, found out before a run.

A damaged shared library (truncated, wrong architecture) can kill the process
that loads it with a signal, leaving no message. So each FMU is loaded,
instantiated and freed once in a forked child; a child that dies by a signal
or fails is turned into one ConfigError naming the file. The verdict is kept
per file content for the life of the process: one fork per distinct FMU.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import zipfile
from pathlib import Path

from fmpy import extract, platform, sharedLibraryExtension

from orchestrator.errors import ConfigError
from orchestrator.files import sha256
from orchestrator.fmi.instance import FmuInstance

_verdicts: dict[str, str | None] = {}  # sha256 of the .fmu -> the defect, or None when sound


def check_loadable(fmu: Path, md) -> None:
    """Refuse an FMU whose binary for this platform is missing, fails to load or crashes when loaded."""
    digest = sha256(fmu)
    if digest not in _verdicts:
        _verdicts[digest] = _defect(Path(fmu), md)
    if _verdicts[digest] is not None:
        raise ConfigError(f"FMU '{fmu}': {_verdicts[digest]}")


def _defect(fmu: Path, md) -> str | None:
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    with zipfile.ZipFile(fmu) as z:
        if binary not in z.namelist():
            return f"it has no binary for this platform ({binary}); rebuild it for {platform}"
    workdir = tempfile.mkdtemp(prefix="cosim-check-")
    try:
        return _trial_in_child(fmu, md, workdir)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _trial_in_child(fmu: Path, md, workdir: str) -> str | None:
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: its only way out is os._exit, whatever happens
        os.close(read_end)
        try:
            _instantiate_once(fmu, md, workdir)
            os._exit(0)
        except BaseException as exc:
            os.write(write_end, " ".join(str(exc).split()).encode()[:500] or type(exc).__name__.encode())
            os._exit(1)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        reason = pipe.read().decode(errors="replace")
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        name = signal.Signals(os.WTERMSIG(status)).name
        return f"its binary crashed when loaded ({name}): the FMU is damaged; rebuild it (make fmus)"
    if os.WEXITSTATUS(status) != 0:
        return f"its binary cannot be loaded and instantiated: {reason}"
    return None


def _instantiate_once(fmu: Path, md, workdir: str) -> None:
    instance = FmuInstance("check", md, extract(str(fmu), unzipdir=workdir))
    instance.free()
