"""The native stepping core: the master loop in C (cosim_core.c), built with
the system's C compiler on first use and cached per source version.

`core()` returns the loaded library, or None (with a one-line notice on
stderr, once) when it cannot be built; the master then runs in Python.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import sys
import tempfile
from ctypes import POINTER, Structure, c_double, c_int, c_long, c_uint, c_void_p
from functools import lru_cache
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "cosim_core.c"


class CoreFmu(Structure):
    _fields_ = [("component", c_void_p), ("get_real", c_void_p), ("set_real", c_void_p),
                ("set_input_derivatives", c_void_p), ("get_output_derivatives", c_void_p), ("do_step", c_void_p)]


class CoreTarget(Structure):
    _fields_ = [("fmu", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("index", POINTER(c_int)),
                ("with_derivatives", c_int), ("values", POINTER(c_double)), ("derivatives", POINTER(c_double)),
                ("orders", POINTER(c_int)), ("factor", POINTER(c_double)), ("offset", POINTER(c_double))]


class CoreTransfer(Structure):
    _fields_ = [("fmu", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("values", POINTER(c_double)),
                ("derivatives", POINTER(c_double)), ("orders", POINTER(c_int)), ("n_targets", c_int),
                ("targets", POINTER(CoreTarget))]


class CoreReader(Structure):
    _fields_ = [("fmu", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("columns", POINTER(c_int)),
                ("values", POINTER(c_double))]


class CoreFailure(Structure):
    _fields_ = [("step", c_long), ("fmu", c_int), ("call", c_int), ("status", c_int)]


CALLS = {1: "fmi2GetReal", 2: "fmi2GetRealOutputDerivatives", 3: "fmi2SetReal", 4: "fmi2SetRealInputDerivatives",
         5: "fmi2DoStep"}


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "suspension-cosim"


def _build(target: Path) -> None:
    import fmpy
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:  # never leave a half-written library
        part = Path(tmp) / target.name
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-std=c99", "-Wall", "-Wextra", "-Werror",
                        "-fvisibility=hidden", f"-I{headers}", str(SOURCE), "-o", str(part)],
                       check=True, capture_output=True, text=True)
        os.replace(part, target)


@lru_cache(maxsize=1)
def core():
    """The loaded core library, or None when it cannot be built here."""
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    target = _cache_dir() / f"cosim_core-{digest}.so"
    try:
        if not target.exists():
            _build(target)
        lib = ctypes.CDLL(str(target))
    except (OSError, subprocess.CalledProcessError) as exc:
        reason = exc.stderr.strip().splitlines()[-1] if getattr(exc, "stderr", None) else str(exc)
        print(f"notice: the native co-simulation core is not available ({reason}); using the Python master",
              file=sys.stderr)
        return None
    lib.cosim_run.restype = c_int
    lib.cosim_run.argtypes = [POINTER(CoreFmu), c_int, POINTER(CoreTransfer), c_int, POINTER(CoreReader), c_int,
                              c_int, c_int, c_double, c_double, c_long, c_long, c_long, c_long, POINTER(c_double),
                              c_int, POINTER(CoreFailure)]
    return lib


def _function(inst, name: str) -> int:
    return ctypes.cast(getattr(inst.slave.dll, name), c_void_p).value


def arguments(instances: list, plan: list, readers: list) -> tuple:
    """The first six arguments of cosim_run for the master's instances, plan and readers.

    The ctypes arrays the structures point into are the master's own (and
    arrays made here are referenced by the structures), so they live as long
    as the returned tuple.
    """
    position = {id(inst): k for k, inst in enumerate(instances)}
    fmus = (CoreFmu * len(instances))(*[
        CoreFmu(inst.c, _function(inst, "fmi2GetReal"), _function(inst, "fmi2SetReal"),
                _function(inst, "fmi2SetRealInputDerivatives"), _function(inst, "fmi2GetRealOutputDerivatives"),
                _function(inst, "fmi2DoStep")) for inst in instances])
    transfers = (CoreTransfer * len(plan))()
    for t, transfer in zip(transfers, plan):
        n = len(transfer.values)
        targets = (CoreTarget * len(transfer.targets))()
        for g, target in zip(targets, transfer.targets):
            m = len(target.index)
            g.fmu, g.n, g.vrs = position[id(target.instance)], m, target.vrs
            g.index = (c_int * m)(*target.index)
            g.with_derivatives = int(bool(target.interpolates))
            g.values, g.derivatives = (c_double * m)(), (c_double * m)()
            g.orders = (c_int * m)(*([1] * m))
            if target.scaling is not None:  # NULL pointers mean identity: values are copied unchanged
                g.factor, g.offset = (c_double * m)(*target.scaling[0]), (c_double * m)(*target.scaling[1])
        t.fmu, t.n, t.vrs, t.values = position[id(transfer.source)], n, transfer.vrs, transfer.values
        if transfer.derivatives is not None:
            t.derivatives, t.orders = transfer.derivatives, transfer.orders
        t.n_targets, t.targets = len(transfer.targets), targets
    records = (CoreReader * len(readers))()
    for r, (inst, vrs, values, columns) in zip(records, readers):
        r.fmu, r.n, r.vrs, r.values = position[id(inst)], len(columns), vrs, values
        r.columns = (c_int * len(columns))(*columns)
    return fmus, len(instances), transfers, len(plan), records, len(readers)
