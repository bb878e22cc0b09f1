"""The native stepping core: the master loop in C (cosim_core.c), built with
the system's C compiler on first use and cached per source version.

`core()` returns the loaded library, or None (with a one-line notice on
stderr, once) when it cannot be built; the master then runs in Python. The
cache folder is kept private (0700, refused unless owned by this user) and a
library is loaded only if its sha256 is the one recorded when it was compiled:
anything else found at its path is compiled over. `plan()` compiles the
master's calls of one communication point into the flat list cosim_run makes.
"""

from __future__ import annotations

import ctypes
import os
import stat
import subprocess
import sys
import tempfile
from ctypes import POINTER, Structure, addressof, c_double, c_int, c_long, c_size_t, c_void_p, sizeof
from functools import lru_cache
from pathlib import Path

from orchestrator.files import sha256
from orchestrator.fmi.instance import GET, SET
from orchestrator.fmi.value_kinds import C_TYPE

SOURCE = Path(__file__).resolve().parent / "cosim_core.c"
#: -O3 as the FMUs (models/fmu_build.py): portable, and bit-identical (the core only copies values and scales
#: them by a factor, an IEEE operation at any level); the cache key is the source's digest, so a change here
#: needs a change of the source to be rebuilt
FLAGS = ("-O3",)


#: the FMI functions the core calls; CoreFailure.call is the index of the one that failed
FUNCTIONS = (*GET.values(), *SET.values(), "fmi2GetRealOutputDerivatives", "fmi2SetRealInputDerivatives",
             "fmi2DoStep")

#: CoreGather.how (cosim_core.c's GATHER_*)
GATHER_REALS, GATHER_INTEGERS, GATHER_SCALED_VALUES, GATHER_SCALED_RATES = range(4)


class CoreGather(Structure):
    _fields_ = [("how", c_int), ("n", c_int), ("sources", c_void_p), ("to", c_void_p), ("factor", c_void_p),
                ("offset", c_void_p)]


class CoreCall(Structure):
    _fields_ = [("function", c_void_p), ("component", c_void_p), ("vrs", c_void_p), ("n", c_size_t),
                ("values", c_void_p), ("orders", c_void_p), ("gather", c_void_p), ("fmu", c_int), ("code", c_int)]


class CoreStep(Structure):
    _fields_ = [("do_step", c_void_p), ("component", c_void_p), ("code", c_int)]


class CoreRecorded(Structure):
    """A CoreRecordedReal or a CoreRecordedInteger: they differ only in what `source` points to."""
    _fields_ = [("source", c_void_p), ("column", c_int)]


class CoreOp(Structure):
    """Room for cosim_run to link a call into: only its size matters here."""
    _fields_ = [("function", c_void_p), ("context", c_void_p), ("vrs", c_void_p), ("n", c_size_t),
                ("values", c_void_p)]


class CorePlan(Structure):
    _fields_ = [("calls", c_void_p), ("n_propagate", c_int), ("n_record", c_int), ("ops", c_void_p),
                ("reals", c_void_p), ("n_reals", c_int), ("integers", c_void_p), ("n_integers", c_int),
                ("steps", c_void_p), ("n_fmus", c_int)]


class CoreFailure(Structure):
    _fields_ = [("step", c_long), ("fmu", c_int), ("call", c_int), ("status", c_int)]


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
    lib.cosim_run.argtypes = [POINTER(CorePlan), c_double, c_double, c_long, c_long, c_long, c_long,
                              POINTER(c_double), c_int, POINTER(CoreFailure)]
    return lib


def _function(inst, name: str) -> int:
    return ctypes.cast(getattr(inst.slave.dll, name), c_void_p).value


def _address(data, i: int = 0) -> int | None:
    """The address of a ctypes object, or of item i of an array; None (NULL) for no object."""
    if data is None:
        return None
    return addressof(data) + (i * sizeof(data._type_) if i else 0)


def _array(kind, items: list):
    """A ctypes array of the items."""
    return (kind * len(items))(*items)


class _Compiler:
    """Compiles reads and writes into CoreCalls, holding every array they point into that no one else holds."""

    def __init__(self, instances: list, longest: int):
        self.position = {id(inst): k for k, inst in enumerate(instances)}
        self.ones = (c_int * longest)(*([1] * longest))  # the derivative orders of every derivatives call
        self.calls: list[CoreCall] = []
        self.arrays: list = [self.ones]

    def call(self, inst, name: str, vrs, values, rates: bool = False, gather: CoreGather | None = None) -> None:
        """name(vrs, values) of inst, with the orders before the values when it passes `rates`, after the gather."""
        if gather is not None:
            self.arrays.append(gather)
        self.calls.append(CoreCall(_function(inst, name), inst.c, _address(vrs), len(vrs), _address(values),
                                   _address(self.ones) if rates else None, _address(gather),
                                   self.position[id(inst)], FUNCTIONS.index(name)))

    def gather(self, how: int, arrays: list, index: list, to, factor=None, offset=None) -> CoreGather:
        """to[j] = arrays[j][index[j]], scaled as `how` says."""
        sources = _array(c_void_p, [_address(a, i) for a, i in zip(arrays, index)])
        self.arrays += [sources, to, factor, offset]
        return CoreGather(how, len(index), _address(sources), _address(to), _address(factor), _address(offset))

    def read(self, transfer, derivatives: bool) -> None:
        self.call(transfer.source, GET[transfer.kind], transfer.vrs, transfer.values)
        if derivatives and transfer.derivatives is not None:
            self.call(transfer.source, "fmi2GetRealOutputDerivatives", transfer.vrs, transfer.derivatives, rates=True)

    def write(self, write, derivatives: bool) -> None:
        m, first = len(write.index), write.sources[0]
        with_rates = derivatives and write.interpolates
        if write.scaling is None and all(t is first for t in write.sources) and write.index == list(range(m)):
            # the first m values of one transfer as they are: set from its own arrays
            self.call(write.instance, SET[write.kind], write.vrs, first.values)
            if with_rates:
                self.call(write.instance, "fmi2SetRealInputDerivatives", write.vrs, first.derivatives, rates=True)
            return
        values, factor, offset = (C_TYPE[write.kind] * m)(), None, None
        if write.scaling is None:
            how = GATHER_REALS if write.kind == "Real" else GATHER_INTEGERS
        else:
            how = GATHER_SCALED_VALUES
            factor, offset = ((c_double * m)(*scale) for scale in write.scaling)
        self.call(write.instance, SET[write.kind], write.vrs, values,
                  gather=self.gather(how, [t.values for t in write.sources], write.index, values, factor, offset))
        if with_rates:
            how = GATHER_REALS if write.scaling is None else GATHER_SCALED_RATES
            rates = (c_double * m)()
            self.call(write.instance, "fmi2SetRealInputDerivatives", write.vrs, rates, rates=True,
                      gather=self.gather(how, [t.derivatives for t in write.sources], write.index, rates, factor))


def plan(instances: list, transfers: list, calls: list, readers: list, derivatives: bool) -> CorePlan:
    """cosim_run's plan for the master's instances, transfers, calls (the reads and writes of one
    communication point, in order) and readers, passing output derivatives on when `derivatives`.

    The plan points into the master's own ctypes arrays and into arrays made
    here, which it holds (plan.arrays), so both live as long as the plan.
    """
    reads = {id(transfer) for transfer in transfers}  # a call is a read when it is one of the transfers
    compiler = _Compiler(instances, max((len(call.vrs) for call in calls), default=0))
    for call in calls:
        if id(call) in reads:
            compiler.read(call, derivatives)
        else:
            compiler.write(call, derivatives)
    n_propagate = len(compiler.calls)
    reals, integers = [], []
    for reader in readers:
        compiler.call(reader.instance, GET[reader.kind], reader.vrs, reader.values)
        (reals if reader.kind == "Real" else integers).extend(
            CoreRecorded(_address(reader.values, j), column) for j, column in enumerate(reader.columns))
    steps = [CoreStep(_function(inst, "fmi2DoStep"), inst.c, FUNCTIONS.index("fmi2DoStep")) for inst in instances]
    table, ops = _array(CoreCall, compiler.calls), (CoreOp * len(compiler.calls))()
    reals, integers, steps = _array(CoreRecorded, reals), _array(CoreRecorded, integers), _array(CoreStep, steps)
    core_plan = CorePlan(_address(table), n_propagate, len(table) - n_propagate, _address(ops), _address(reals),
                         len(reals), _address(integers), len(integers), _address(steps), len(steps))
    core_plan.arrays = [*compiler.arrays, table, ops, reals, integers, steps]
    return core_plan
