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

from orchestrator.fmi.value_kinds import C_TYPE

SOURCE = Path(__file__).resolve().parent / "cosim_core.c"


#: the functions of CoreFmu, in its order after the component
FUNCTIONS = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
             "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep")


class CoreFmu(Structure):
    _fields_ = [("component", c_void_p)] + [(name, c_void_p) for name in FUNCTIONS]


#: value_kinds.KIND's kinds as cosim_core.c numbers them
KIND_CODES = {"Real": 0, "Integer": 1, "Boolean": 2}


class CoreTarget(Structure):
    _fields_ = [("fmu", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("index", POINTER(c_int)),
                ("with_derivatives", c_int), ("values", c_void_p), ("derivatives", POINTER(c_double)),
                ("orders", POINTER(c_int)), ("factor", POINTER(c_double)), ("offset", POINTER(c_double))]


class CoreTransfer(Structure):
    _fields_ = [("fmu", c_int), ("kind", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("values", c_void_p),
                ("derivatives", POINTER(c_double)), ("orders", POINTER(c_int)), ("n_targets", c_int),
                ("targets", POINTER(CoreTarget))]


class CoreReader(Structure):
    _fields_ = [("fmu", c_int), ("kind", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("columns", POINTER(c_int)),
                ("values", c_void_p)]


class CoreFailure(Structure):
    _fields_ = [("step", c_long), ("fmu", c_int), ("call", c_int), ("status", c_int)]


#: CoreFailure.call: 1 + the called function's index in FUNCTIONS
CALLS = {1 + k: name for k, name in enumerate(FUNCTIONS)}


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


def _untyped(array) -> c_void_p:
    """A void pointer to a value array of any kind; stored in a structure, it keeps the array alive."""
    return ctypes.cast(array, c_void_p)


def arguments(instances: list, plan: list, readers: list) -> tuple:
    """The first six arguments of cosim_run for the master's instances, plan and readers.

    The ctypes arrays the structures point into are the master's own (and
    arrays made here are referenced by the structures), so they live as long
    as the returned tuple.
    """
    position = {id(inst): k for k, inst in enumerate(instances)}
    fmus = (CoreFmu * len(instances))(*[
        CoreFmu(inst.c, *[_function(inst, name) for name in FUNCTIONS]) for inst in instances])
    transfers = (CoreTransfer * len(plan))()
    for t, transfer in zip(transfers, plan):
        n = len(transfer.values)
        targets = (CoreTarget * len(transfer.targets))()
        for g, target in zip(targets, transfer.targets):
            m = len(target.index)
            g.fmu, g.n, g.vrs = position[id(target.instance)], m, target.vrs
            g.index = (c_int * m)(*target.index)
            g.with_derivatives = int(bool(target.interpolates))
            g.values, g.derivatives = _untyped((C_TYPE[transfer.kind] * m)()), (c_double * m)()
            g.orders = (c_int * m)(*([1] * m))
            if target.scaling is not None:  # NULL pointers mean identity: values are copied unchanged
                g.factor, g.offset = (c_double * m)(*target.scaling[0]), (c_double * m)(*target.scaling[1])
        t.fmu, t.kind, t.n, t.vrs = position[id(transfer.source)], KIND_CODES[transfer.kind], n, transfer.vrs
        t.values = _untyped(transfer.values)
        if transfer.derivatives is not None:
            t.derivatives, t.orders = transfer.derivatives, transfer.orders
        t.n_targets, t.targets = len(transfer.targets), targets
    records = (CoreReader * len(readers))()
    for r, reader in zip(records, readers):
        r.fmu, r.kind, r.n = position[id(reader.instance)], KIND_CODES[reader.kind], len(reader.columns)
        r.vrs, r.values = reader.vrs, _untyped(reader.values)
        r.columns = (c_int * len(reader.columns))(*reader.columns)
    return fmus, len(instances), transfers, len(plan), records, len(readers)
