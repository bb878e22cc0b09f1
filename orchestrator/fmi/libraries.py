"""FMUs unpacked, and their binaries loaded, once per process.

A study simulates the same few FMUs many times over (condB: 35 simulations of three FMUs),
and unzipping an FMU, loading its library and binding its functions (fmpy) each time cost
about 5 ms per FMU. `library(fmu, md)` hands out a loaded fmpy FMU2Slave with no live
instance, unpacked and loaded on first use; `returned(slave)` takes it back once its
instance is freed. An FMU is known by its file's content, so one rebuilt at the same path is
unpacked afresh. A library one of whose instances returned fmi2Fatal is `broken`: FMI allows
no further call into it, so it is left as it is and never handed out again (the next use
unpacks and loads a fresh copy, as before the first).

The folders are <tmp>/cosim-<pid>-fmus-*/, removed when this process exits normally; a
process that ends otherwise (killed, or a pool worker, which ends without exit handlers)
leaves them to the next executor's remove_leftovers, which removes those of ended processes.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import threading
from pathlib import Path

from fmpy import extract
from fmpy.fmi2 import FMU2Slave

from orchestrator.files import sha256

__all__ = ["library", "returned", "broken"]

_lock = threading.Lock()
_folders: dict[str, str] = {}           # sha256 of an .fmu -> the folder it is unpacked in
_idle: dict[str, list[FMU2Slave]] = {}  # folder -> its loaded libraries that hold no live instance
_broken: set[str] = set()               # folders whose library returned fmi2Fatal
_roots: dict[int, Path] = {}            # pid -> that process's folder of folders (a forked child makes its own)


def library(fmu: Path, md) -> FMU2Slave:
    """A loaded library of `fmu` (md: its model description) with no live instance."""
    digest = sha256(fmu)
    with _lock:
        folder = _folders.get(digest)
        if folder is None:
            # a folder of its own, never one that held another library: that one may still be loaded
            folder = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix=f"{Path(fmu).stem}-", dir=_root()))
            _folders[digest] = folder
        idle = _idle.get(folder)
        if idle:
            return idle.pop()
    return FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)


def returned(slave: FMU2Slave) -> None:
    """Take back a library of `library` whose instance is freed."""
    with _lock:
        if slave.unzipDirectory not in _broken:
            _idle.setdefault(slave.unzipDirectory, []).append(slave)


def broken(folder: str) -> None:
    """The library unpacked in `folder` returned fmi2Fatal: never hand it out again."""
    with _lock:
        _broken.add(folder)
        _idle.pop(folder, None)
        for digest in [d for d, f in _folders.items() if f == folder]:
            del _folders[digest]


def _root() -> Path:
    pid = os.getpid()
    if pid not in _roots:
        _roots[pid] = Path(tempfile.mkdtemp(prefix=f"cosim-{pid}-fmus-"))
        atexit.register(_remove, pid)
    return _roots[pid]


def _remove(pid: int) -> None:
    if os.getpid() == pid:  # not a forked child's copy of the handler
        shutil.rmtree(_roots[pid], ignore_errors=True)
