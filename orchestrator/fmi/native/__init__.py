"""The native stepping core: the master loop in C (cosim_core.c), built with
the system's C compiler on first use and cached per source version.

`core()` returns the loaded library, or None (with a one-line notice on
stderr, once) when it cannot be built; the master then runs in Python. The
cache folder is kept private (0700, refused unless owned by this user) and a
library is loaded only if its sha256 is the one recorded when it was compiled:
anything else found at its path is compiled over.
"""

from __future__ import annotations

import ctypes
import os
import stat
import subprocess
import sys
import tempfile
from ctypes import POINTER, Structure, c_double, c_int, c_long, c_uint, c_void_p
from functools import lru_cache
from pathlib import Path

from orchestrator.files import sha256
from orchestrator.fmi.value_kinds import C_TYPE

SOURCE = Path(__file__).resolve().parent / "cosim_core.c"
#: -O3 as the FMUs (models/fmu_build.py): portable, and bit-identical (the core only copies values and scales
#: them by a factor, an IEEE operation at any level); the cache key is the source's digest, so a change here
#: needs a change of the source to be rebuilt
FLAGS = ("-O3",)


#: the functions of CoreFmu, in its order after the component
FUNCTIONS = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
             "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep")


class CoreFmu(Structure):
    _fields_ = [("component", c_void_p)] + [(name, c_void_p) for name in FUNCTIONS]


#: value_kinds.KIND's kinds as cosim_core.c numbers them
KIND_CODES = {"Real": 0, "Integer": 1, "Boolean": 2}


class CoreTransfer(Structure):
    _fields_ = [("fmu", c_int), ("kind", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("values", c_void_p),
                ("derivatives", POINTER(c_double)), ("orders", POINTER(c_int))]


class CoreWrite(Structure):
    _fields_ = [("fmu", c_int), ("kind", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("whole", c_int),
                ("source", POINTER(c_int)), ("index", POINTER(c_int)), ("with_derivatives", c_int),
                ("values", c_void_p), ("derivatives", POINTER(c_double)), ("orders", POINTER(c_int)),
                ("factor", POINTER(c_double)), ("offset", POINTER(c_double))]


class CoreReader(Structure):
    _fields_ = [("fmu", c_int), ("kind", c_int), ("n", c_int), ("vrs", POINTER(c_uint)), ("columns", POINTER(c_int)),
                ("values", c_void_p)]


class CoreFailure(Structure):
    _fields_ = [("step", c_long), ("fmu", c_int), ("call", c_int), ("status", c_int)]


#: CoreFailure.call: 1 + the called function's index in FUNCTIONS
CALLS = {1 + k: name for k, name in enumerate(FUNCTIONS)}


def _cache_dir() -> Path:
    """The cache folder, private to this user: a library another user could write there is not loaded."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    folder = Path(base) / "suspension-cosim"
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    found = folder.lstat()
    if not stat.S_ISDIR(found.st_mode) or found.st_uid != os.getuid():
        raise OSError(f"{folder} is not a folder of your own")
    if stat.S_IMODE(found.st_mode) != 0o700:  # others may have written into it: its library is checked below
        os.chmod(folder, 0o700)
    return folder


def _build(target: Path) -> None:
    """Compile the core into target, with the sha256 of what was compiled beside it (target + .sha256)."""
    import fmpy
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:  # never leave a half-written library
        part = Path(tmp) / target.name
        subprocess.run(["gcc", *FLAGS, "-shared", "-fPIC", "-std=c99", "-Wall", "-Wextra", "-Werror",
                        "-fvisibility=hidden", f"-I{headers}", str(SOURCE), "-o", str(part)],
                       check=True, capture_output=True, text=True)
        _digest_file(target).write_text(sha256(part))
        os.replace(part, target)


def _digest_file(target: Path) -> Path:
    return target.with_name(target.name + ".sha256")


def _is_ours(target: Path) -> bool:
    """Whether target is the library _build compiled: a plain file whose sha256 is the one recorded."""
    digest = _digest_file(target)
    return (target.is_file() and not target.is_symlink() and digest.is_file()
            and digest.read_text().strip() == sha256(target))


@lru_cache(maxsize=1)
def core():
    """The loaded core library, or None when it cannot be built here."""
    try:
        target = _cache_dir() / f"cosim_core-{sha256(SOURCE)[:16]}.so"
        if not _is_ours(target):  # absent, half-written or planted: compiled over (os.replace)
            _build(target)
        lib = ctypes.CDLL(str(target))
    except (OSError, subprocess.CalledProcessError) as exc:
        reason = exc.stderr.strip().splitlines()[-1] if getattr(exc, "stderr", None) else str(exc)
        print(f"notice: the native co-simulation core is not available ({reason}); using the Python master",
              file=sys.stderr)
        return None
    lib.cosim_run.restype = c_int
    lib.cosim_run.argtypes = [POINTER(CoreFmu), c_int, POINTER(CoreTransfer), POINTER(CoreWrite),
                              POINTER(c_int), c_int, POINTER(CoreReader), c_int, c_int, c_double, c_double, c_long,
                              c_long, c_long, c_long, POINTER(c_double), c_int, POINTER(CoreFailure)]
    return lib


def _function(inst, name: str) -> int:
    return ctypes.cast(getattr(inst.slave.dll, name), c_void_p).value


def _untyped(array) -> c_void_p:
    """A void pointer to a value array of any kind; stored in a structure, it keeps the array alive."""
    return ctypes.cast(array, c_void_p)


def arguments(instances: list, transfers: list, calls: list, readers: list) -> tuple:
    """The first eight arguments of cosim_run for the master's instances, transfers, calls (the reads
    and writes of one communication point, in order) and readers.

    The ctypes arrays the structures point into are the master's own (and
    arrays made here are referenced by the structures), so they live as long
    as the returned tuple.
    """
    position = {id(inst): k for k, inst in enumerate(instances)}
    which = {id(transfer): k for k, transfer in enumerate(transfers)}
    fmus = (CoreFmu * len(instances))(*[
        CoreFmu(inst.c, *[_function(inst, name) for name in FUNCTIONS]) for inst in instances])
    reads = (CoreTransfer * len(transfers))()
    for t, transfer in zip(reads, transfers):
        t.fmu, t.kind, t.vrs = position[id(transfer.source)], KIND_CODES[transfer.kind], transfer.vrs
        t.n, t.values = len(transfer.values), _untyped(transfer.values)
        if transfer.derivatives is not None:
            t.derivatives, t.orders = transfer.derivatives, transfer.orders
    writes = [call for call in calls if id(call) not in which]  # a call is a read when it is one of the transfers
    sets = (CoreWrite * len(writes))()
    for g, write in zip(sets, writes):
        m = len(write.index)
        g.fmu, g.kind, g.n, g.vrs = position[id(write.instance)], KIND_CODES[write.kind], m, write.vrs
        g.with_derivatives = int(bool(write.interpolates))
        g.orders = (c_int * m)(*([1] * m))
        source = [which[id(t)] for t in write.sources]
        if write.scaling is None and len(set(source)) == 1 and write.index == list(range(m)):
            g.whole = source[0]  # the first m values of one transfer as they are: set from its own arrays
            continue
        g.whole = -1
        g.source, g.index = (c_int * m)(*source), (c_int * m)(*write.index)
        g.values, g.derivatives = _untyped((C_TYPE[write.kind] * m)()), (c_double * m)()
        if write.scaling is not None:  # NULL pointers mean identity: values are copied unchanged
            g.factor, g.offset = (c_double * m)(*write.scaling[0]), (c_double * m)(*write.scaling[1])
    # a read is its transfer's number, a write -1 - its number among the writes
    numbers = iter(range(len(writes)))
    sequence = [which[id(call)] if id(call) in which else -1 - next(numbers) for call in calls]
    records = (CoreReader * len(readers))()
    for r, reader in zip(records, readers):
        r.fmu, r.kind, r.n = position[id(reader.instance)], KIND_CODES[reader.kind], len(reader.columns)
        r.vrs, r.values = reader.vrs, _untyped(reader.values)
        r.columns = (c_int * len(reader.columns))(*reader.columns)
    return fmus, len(instances), reads, sets, (c_int * len(sequence))(*sequence), len(sequence), records, len(readers)
