"""The fixed-step co-simulation master.

At each communication point the master reads outputs and sets the inputs
they feed (Real, Integer, Boolean and Enumeration values, each with the
fmi2Get/Set functions of its kind) in the order the FMUs' declared
dependencies (ModelStructure) give, so an output that depends directly on an
input sees the value set at the same instant: a controller's force reaches
the plant with no hidden one-step delay. Where the source FMU provides output derivatives and the
target can interpolate inputs, the derivatives are passed on. Two sets of
inputs of one kind of one FMU with no read of that FMU between them are made
as one call (_calls). Then the variables of the Recording are recorded and
every FMU steps.

`mode="jacobi"` is the plain scheme other masters use: every input is taken
from the outputs as they were before any input was set at this point.

A cycle of direct dependencies (an algebraic loop) is refused, naming the
variables in it.
"""

from __future__ import annotations

from collections.abc import Callable
from ctypes import POINTER, byref, c_double, c_int, c_uint
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.fmi import libraries, native
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.instance import FmuInstance
from orchestrator.fmi.recording import Recording
from orchestrator.fmi.system import System, model_description, split_name
from orchestrator.fmi.value_kinds import C_TYPE, KIND

MODES = ("ordered", "jacobi")

#: progress(steps done, total steps): called with 0 before the first step, then as steps complete
Progress = Callable[[int, int], None]


def _array(kind: str, values):
    """A ctypes array of the kind's C type holding values."""
    return (C_TYPE[kind] * len(values))(*values)


def _refs(values) -> "c_uint * n":
    return (c_uint * len(values))(*values)


@dataclass
class _Transfer:
    """Read some outputs of one kind of one instance (with their derivatives where they are passed on)."""

    source: FmuInstance
    kind: str                # of value_kinds.KIND: which fmi2Get/Set functions carry them
    vrs: object              # c_uint array of the outputs
    values: object           # array of the kind's C type they are read into
    orders: object | None    # derivative orders (all 1) when derivatives are passed
    derivatives: object | None


@dataclass
class _Write:
    """Set some inputs of one kind of one instance: vrs[j] takes sources[j].values[index[j]],
    as factor[j] * value + offset[j] where `scaling` = (factor, offset) is given (Real only),
    and its derivative where the input interpolates."""

    instance: FmuInstance
    kind: str
    vrs: object              # c_uint array
    sources: list            # of _Transfer, one per input
    index: list
    interpolates: bool       # pass output derivatives on
    scaling: tuple | None

    def joined(self, later: _Write) -> _Write:
        """This write and a later one to the same instance as one call."""
        scaling = None if self.scaling is None else tuple(a + b for a, b in zip(self.scaling, later.scaling))
        return _Write(self.instance, self.kind, _refs([*self.vrs, *later.vrs]), self.sources + later.sources,
                      self.index + later.index, self.interpolates, scaling)

    def joins(self, later: _Write) -> bool:
        # identity and scaled inputs stay apart: an identity input is copied bit for bit, 1 * v + 0 is not (-0.0)
        return (later.instance is self.instance and later.kind == self.kind and later.interpolates == self.interpolates
                and (later.scaling is None) == (self.scaling is None))


def _direct_dependencies(md) -> dict[str, set[str] | None]:
    """For each output, the inputs it depends on directly (None: all of them)."""
    deps = {}
    for unknown in md.outputs:
        d = unknown.dependencies
        deps[unknown.variable.name] = None if d is None else {v.name for v in d if v.causality == "input"}
    return deps


def transfer_order(system: System) -> list[str]:
    """Connection sources ordered so that each is read after every input it
    depends on has been set. Raises ConfigError on an algebraic loop."""
    sources = []
    for conn in system.connections:
        if conn.source not in sources:
            sources.append(conn.source)
    feeds = {conn.target: conn.source for conn in system.connections}
    before: dict[str, list[str]] = {}
    for src in sources:
        comp, var = split_name(src)
        md = model_description(system.component(comp).fmu)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        deps = _direct_dependencies(md).get(var)
        needed = inputs if deps is None else sorted(deps)
        before[src] = [feeds[f"{comp}.{i}"] for i in needed if f"{comp}.{i}" in feeds]
    order, state = [], {}

    def visit(node: str, path: list[str]):
        if state.get(node) == "done":
            return
        if state.get(node) == "visiting":
            loop = path[path.index(node):] + [node]
            raise ConfigError("algebraic loop between FMUs: " + " -> ".join(loop)
                              + " (each output depends directly on the input fed by the one before)")
        state[node] = "visiting"
        for dep in before[node]:
            visit(dep, path + [node])
        state[node] = "done"
        order.append(node)

    for src in sources:
        visit(src, [])
    return order


def _plan(system: System, instances: dict[str, FmuInstance], order: list[str]) -> list[tuple[_Transfer, list[_Write]]]:
    """Group the ordered sources into transfers (consecutive outputs of one kind of one instance are read
    together), each with the writes of the inputs it feeds, one per target instance."""
    groups: list[tuple[str, str, list[str]]] = []
    for src in order:
        comp, var = split_name(src)
        kind = KIND[instances[comp].variables[var].type]
        if groups and groups[-1][:2] == (comp, kind):
            groups[-1][2].append(var)
        else:
            groups.append((comp, kind, [var]))
    plan = []
    for comp, kind, names in groups:
        inst = instances[comp]
        vrs = [inst.variables[n].valueReference for n in names]
        with_derivatives = kind == "Real" and inst.output_derivative_order >= 1
        transfer = _Transfer(
            source=inst, kind=kind, vrs=_refs(vrs), values=(C_TYPE[kind] * len(vrs))(),
            orders=(c_int * len(vrs))(*([1] * len(vrs))) if with_derivatives else None,
            derivatives=(c_double * len(vrs))() if with_derivatives else None)
        targets: dict[str, tuple[list[int], list[int], list[float], list[float]]] = {}
        for k, n in enumerate(names):
            for conn in system.connections:
                if conn.source == f"{comp}.{n}":
                    tcomp, tvar = split_name(conn.target)
                    refs, idx, factor, offset = targets.setdefault(tcomp, ([], [], [], []))
                    refs.append(instances[tcomp].variables[tvar].valueReference)
                    idx.append(k)
                    factor.append(conn.factor)
                    offset.append(conn.offset)
        plan.append((transfer, [
            _Write(instances[t], kind, _refs(refs), [transfer] * len(refs), idx,
                   with_derivatives and instances[t].can_interpolate,
                   # identity connections keep the plain copy, so their values pass bit-for-bit
                   None if all(f == 1.0 and o == 0.0 for f, o in zip(factor, offset)) else (factor, offset))
            for t, (refs, idx, factor, offset) in targets.items()]))
    return plan


def _calls(plan: list[tuple[_Transfer, list[_Write]]], mode: str) -> list:
    """The reads (_Transfer) and writes (_Write) of one communication point, in the order they are made:
    ordered, each transfer read then written on; Jacobi, every read first. A write joins the next
    write of its kind to the same instance when no read of that instance comes between them (the
    inputs an FMU holds matter only when it is read or stepped): one fmi2Set call instead of two."""
    if mode == "ordered":
        sequence = [call for transfer, writes in plan for call in [transfer, *writes]]
    else:
        sequence = [transfer for transfer, _ in plan] + [w for _, writes in plan for w in writes]
    calls: list = []
    for call in sequence:
        if isinstance(call, _Write):
            for j in range(len(calls) - 1, -1, -1):
                earlier = calls[j]
                if isinstance(earlier, _Transfer) and earlier.source is call.instance:
                    break
                if isinstance(earlier, _Write) and earlier.joins(call):
                    call = calls.pop(j).joined(call)
                    break
        calls.append(call)
    return calls


def _read(transfer: _Transfer, derivatives: bool) -> None:
    src = transfer.source
    src.get_array(transfer.kind, transfer.vrs, transfer.values)
    if derivatives and transfer.derivatives is not None:
        src.call("fmi2GetRealOutputDerivatives", src.slave.fmi2GetRealOutputDerivatives, src.c, transfer.vrs,
                 len(transfer.values), transfer.orders, transfer.derivatives)


def _write(write: _Write, derivatives: bool) -> None:
    m = len(write.vrs)
    values = [t.values[i] for t, i in zip(write.sources, write.index)]
    if write.scaling is not None:
        factor, offset = write.scaling
        values = [f * v + o for f, v, o in zip(factor, values, offset)]
    target = write.instance
    target.set_array(write.kind, write.vrs, _array(write.kind, values))
    if derivatives and write.interpolates:
        rates = [t.derivatives[i] for t, i in zip(write.sources, write.index)]
        if write.scaling is not None:
            rates = [f * d for f, d in zip(write.scaling[0], rates)]
        target.call("fmi2SetRealInputDerivatives", target.slave.fmi2SetRealInputDerivatives, target.c,
                    write.vrs, m, (c_int * m)(*([1] * m)), _array("Real", rates))


def _propagate(calls: list, derivatives: bool = True) -> None:
    """Pass outputs to inputs; output derivatives only exist after initialisation."""
    for call in calls:
        if isinstance(call, _Transfer):
            _read(call, derivatives)
        else:
            _write(call, derivatives)


ENGINES = ("auto", "native", "python")


def simulate(system: System, stop_time: float, step: float, record: list[str], start_time: float = 0.0,
             record_from: float = 0.0, mode: str = "ordered", progress: Progress | None = None,
             input_derivatives: bool = True, engine: str = "auto") -> pd.DataFrame:
    """Run the system from start_time to stop_time with a fixed communication step.

    Returns a DataFrame with a `time` column and one column per recorded
    `component.variable` (float64 for a Real, int64 for an Integer or an
    Enumeration, bool for a Boolean), with rows at communication points
    t >= record_from. Times are t = start_time + k*step, never accumulated.

    progress : called as progress(steps done, total steps): with 0 before the
        first step, then every so often, last with the total (the master itself
        prints nothing).
    input_derivatives : pass output derivatives on to inputs that interpolate
        (off to compare with masters that send none).
    engine : "native" runs the stepping loop in C (orchestrator.fmi.native),
        "python" in this module, "auto" the native one where it can be built.
        Both make the same calls in the same order: the results are identical.
    """
    if mode not in MODES:
        raise ConfigError(f"mode = '{mode}' is not one of {', '.join(MODES)}")
    if engine not in ENGINES:
        raise ConfigError(f"engine = '{engine}' is not one of {', '.join(ENGINES)}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress = {progress!r}: a callable progress(done, total) or None is required")
    if not (step > 0):
        raise ConfigError(f"step = {step} must be positive")
    n_steps = int(round((stop_time - start_time) / step))
    if n_steps < 1 or abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ConfigError(f"the step {step} s must divide the interval {start_time}..{stop_time} s")
    system.check()
    recording = Recording.of(system, record, start_time, step, record_from)
    order = transfer_order(system)
    lib = native.core() if engine != "python" else None
    if engine == "native" and lib is None:
        raise ConfigError("engine = 'native': the native core could not be built (see the notice above)")
    instances: dict[str, FmuInstance] = {}
    try:
        for comp in system.components:
            md = model_description(comp.fmu)
            instances[comp.name] = FmuInstance(comp.name, md, library=libraries.library(Path(comp.fmu).resolve(), md))
        plan = _plan(system, instances, order)
        for comp in system.components:
            inst = instances[comp.name]
            inst.time = start_time
            inst.call("fmi2SetupExperiment", inst.slave.setupExperiment, startTime=start_time, stopTime=stop_time)
            inst.set_values(comp.parameters)
        for inst in instances.values():
            inst.call("fmi2EnterInitializationMode", inst.slave.enterInitializationMode)
        _propagate(_calls(plan, "ordered"), derivatives=False)  # initial values flow in dependency order in either mode
        for inst in instances.values():
            inst.call("fmi2ExitInitializationMode", inst.slave.exitInitializationMode)
        run = _Run(instances, _calls(plan, mode), _readers(instances, recording), recording, n_steps,
                   input_derivatives, progress or (lambda done, total: None))
        data = run.native(lib) if lib is not None else run.python()
        if np.isnan(data).all(axis=1).any():  # a row no engine wrote (empty_data fills them with NaN)
            raise SimulationError(f"engine '{'native' if lib is not None else 'python'}' returned no data for "
                                  f"{int(np.isnan(data).all(axis=1).sum())} of {len(data)} recorded points")
        return recording.frame(data)
    finally:
        # after fmi2Fatal no instance of that FMU may be called, not even freed (pythonfmu's
        # FMUs corrupt the interpreter's memory if they are): they are left as they are
        broken = {inst.unzipdir for inst in instances.values() if inst.fatal}
        for folder in broken:
            libraries.broken(folder)
        for inst in instances.values():
            if inst.unzipdir not in broken:
                inst.free()


@dataclass
class _Reader:
    """The ctypes arrays of one Read of the Recording."""

    instance: FmuInstance
    kind: str
    vrs: object              # c_uint array
    values: object           # array of the kind's C type the values are read into
    columns: list


def _readers(instances: dict[str, FmuInstance], recording: Recording) -> list[_Reader]:
    return [_Reader(instances[r.component], r.kind, _refs(r.value_references),
                    (C_TYPE[r.kind] * len(r.columns))(), list(r.columns)) for r in recording.reads]


@dataclass
class _Run:
    """The stepping loop after initialisation, in Python or in the native core."""

    instances: dict
    calls: list              # of one communication point, in order (_calls)
    readers: list
    recording: Recording
    n_steps: int
    derivatives: bool
    progress: Progress

    CHUNK = 20000        # native steps between progress reports
    EVERY = 1000         # Python steps between progress reports

    def python(self) -> np.ndarray:
        data = self.recording.empty_data(self.n_steps)
        t0, h, first = self.recording.start_time, self.recording.step, self.recording.first
        self.progress(0, self.n_steps)
        for k in range(self.n_steps + 1):
            t = t0 + k * h
            for inst in self.instances.values():
                inst.time = t
            _propagate(self.calls, self.derivatives)
            if k >= first:
                row = data[k - first]
                for r in self.readers:
                    r.instance.get_array(r.kind, r.vrs, r.values)
                    row[r.columns] = r.values[:]
            if k == self.n_steps:
                break
            for inst in self.instances.values():
                inst.call("fmi2DoStep", inst.slave.fmi2DoStep, inst.c, t, h, 1)
            if (k + 1) % self.EVERY == 0 or k + 1 == self.n_steps:
                self.progress(k + 1, self.n_steps)
        return data

    def native(self, lib) -> np.ndarray:
        data = self.recording.empty_data(self.n_steps)
        t0, h, first = self.recording.start_time, self.recording.step, self.recording.first
        transfers = [call for call in self.calls if isinstance(call, _Transfer)]  # each read once, in plan order
        plan = native.plan(list(self.instances.values()), transfers, self.calls, self.readers, self.derivatives)
        failure = native.CoreFailure()
        out = data.ctypes.data_as(POINTER(c_double))
        self.progress(0, self.n_steps)
        for k0 in range(0, self.n_steps + 1, self.CHUNK):
            k1 = min(k0 + self.CHUNK, self.n_steps + 1)
            if lib.cosim_run(byref(plan), t0, h, self.n_steps, first, k0, k1, out, data.shape[1], byref(failure)):
                inst = list(self.instances.values())[failure.fmu]
                inst.time = t0 + failure.step * h
                raise inst.failure(native.FUNCTIONS[failure.call], failure.status)
            self.progress(min(k1, self.n_steps), self.n_steps)
        return data
