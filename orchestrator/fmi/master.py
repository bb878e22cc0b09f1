"""The fixed-step co-simulation master.

At each communication point the master reads outputs and sets the inputs
they feed in the order the FMUs' declared dependencies (ModelStructure)
give, so an output that depends directly on an input sees the value set at
the same instant: a controller's force reaches the plant with no hidden
one-step delay. Where the source FMU provides output derivatives and the
target can interpolate inputs, the derivatives are passed on. Then the
chosen variables are recorded and every FMU steps.

`mode="jacobi"` is the plain scheme other masters use: every input is taken
from the outputs as they were before any input was set at this point.

A cycle of direct dependencies (an algebraic loop) is refused, naming the
variables in it.
"""

from __future__ import annotations

import shutil
import tempfile
from ctypes import POINTER, byref, c_double, c_int, c_uint
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from fmpy import extract

from orchestrator.fmi import native
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.instance import FmuInstance
from orchestrator.fmi.system import System, model_description, split_name

MODES = ("ordered", "jacobi")


def _reals(values) -> "c_double * n":
    return (c_double * len(values))(*values)


def _refs(values) -> "c_uint * n":
    return (c_uint * len(values))(*values)


@dataclass
class _Target:
    """The inputs of one instance fed by a transfer: values[index[j]] goes to vrs[j],
    as factor[j] * value + offset[j] where `scaling` = (factor, offset) is given."""

    instance: FmuInstance
    vrs: object              # c_uint array
    index: list
    interpolates: bool       # pass output derivatives on
    scaling: tuple | None


@dataclass
class _Transfer:
    """Read some Real outputs of one instance and pass them to connected inputs."""

    source: FmuInstance
    vrs: object              # c_uint array of the outputs
    values: object           # c_double array they are read into
    orders: object | None    # derivative orders (all 1) when derivatives are passed
    derivatives: object | None
    targets: list            # of _Target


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


def _plan(system: System, instances: dict[str, FmuInstance], order: list[str]) -> list[_Transfer]:
    """Group the ordered sources into transfers: consecutive outputs of one instance are read together."""
    groups: list[tuple[str, list[str]]] = []
    for src in order:
        comp, var = split_name(src)
        if groups and groups[-1][0] == comp:
            groups[-1][1].append(var)
        else:
            groups.append((comp, [var]))
    plan = []
    for comp, names in groups:
        inst = instances[comp]
        vrs = [inst.variables[n].valueReference for n in names]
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
        with_derivatives = inst.output_derivative_order >= 1
        plan.append(_Transfer(
            source=inst, vrs=_refs(vrs), values=(c_double * len(vrs))(),
            orders=(c_int * len(vrs))(*([1] * len(vrs))) if with_derivatives else None,
            derivatives=(c_double * len(vrs))() if with_derivatives else None,
            targets=[_Target(instances[t], _refs(refs), idx, with_derivatives and instances[t].can_interpolate,
                             # identity connections keep the plain copy, so their values pass bit-for-bit
                             None if all(f == 1.0 and o == 0.0 for f, o in zip(factor, offset)) else (factor, offset))
                     for t, (refs, idx, factor, offset) in targets.items()]))
    return plan


def _read(transfer: _Transfer, derivatives: bool) -> None:
    src = transfer.source
    n = len(transfer.values)
    src.call("fmi2GetReal", src.slave.fmi2GetReal, src.c, transfer.vrs, n, transfer.values)
    if derivatives and transfer.derivatives is not None:
        src.call("fmi2GetRealOutputDerivatives", src.slave.fmi2GetRealOutputDerivatives, src.c, transfer.vrs, n,
                 transfer.orders, transfer.derivatives)


def _write(transfer: _Transfer, derivatives: bool) -> None:
    for g in transfer.targets:
        m = len(g.index)
        values = [transfer.values[i] for i in g.index]
        if g.scaling is not None:
            factor, offset = g.scaling
            values = [f * v + o for f, v, o in zip(factor, values, offset)]
        target = g.instance
        target.call("fmi2SetReal", target.slave.fmi2SetReal, target.c, g.vrs, m, _reals(values))
        if derivatives and g.interpolates:
            rates = [transfer.derivatives[i] for i in g.index]
            if g.scaling is not None:
                rates = [f * d for f, d in zip(g.scaling[0], rates)]
            target.call("fmi2SetRealInputDerivatives", target.slave.fmi2SetRealInputDerivatives, target.c, g.vrs, m,
                        (c_int * m)(*([1] * m)), _reals(rates))


def _propagate(plan: list[_Transfer], mode: str, derivatives: bool = True) -> None:
    """Pass outputs to inputs; output derivatives only exist after initialisation."""
    if mode == "ordered":
        for transfer in plan:
            _read(transfer, derivatives)
            _write(transfer, derivatives)
    else:  # jacobi: every output as it was before any input changed
        for transfer in plan:
            _read(transfer, derivatives)
        for transfer in plan:
            _write(transfer, derivatives)


ENGINES = ("auto", "native", "python")


def simulate(system: System, stop_time: float, step: float, record: list[str], start_time: float = 0.0,
             record_from: float = 0.0, mode: str = "ordered", progress: bool = False,
             input_derivatives: bool = True, engine: str = "auto") -> pd.DataFrame:
    """Run the system from start_time to stop_time with a fixed communication step.

    Returns a DataFrame with a `time` column and one column per recorded
    `component.variable`, with rows at communication points t >= record_from.
    Times are t = start_time + k*step, never accumulated.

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
    if not (step > 0):
        raise ConfigError(f"step = {step} must be positive")
    n_steps = int(round((stop_time - start_time) / step))
    if n_steps < 1 or abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ConfigError(f"the step {step} s must divide the interval {start_time}..{stop_time} s")
    system.check()
    for name in record:
        system.variable(name)
    order = transfer_order(system)
    lib = native.core() if engine != "python" else None
    if engine == "native" and lib is None:
        raise ConfigError("engine = 'native': the native core could not be built (see the notice above)")
    workdir = Path(tempfile.mkdtemp(prefix="cosim-"))
    instances: dict[str, FmuInstance] = {}
    try:
        unpacked: dict[Path, str] = {}
        for comp in system.components:
            fmu = Path(comp.fmu).resolve()
            if fmu not in unpacked:
                unpacked[fmu] = extract(str(fmu), unzipdir=str(workdir / f"{len(unpacked)}-{fmu.stem}"))
            instances[comp.name] = FmuInstance(comp.name, model_description(comp.fmu), unpacked[fmu])
        plan = _plan(system, instances, order)
        for comp in system.components:
            inst = instances[comp.name]
            inst.time = start_time
            inst.call("fmi2SetupExperiment", inst.slave.setupExperiment, startTime=start_time, stopTime=stop_time)
            inst.set_values(comp.parameters)
        for inst in instances.values():
            inst.call("fmi2EnterInitializationMode", inst.slave.enterInitializationMode)
        _propagate(plan, "ordered", derivatives=False)  # initial values flow in dependency order in either mode
        for inst in instances.values():
            inst.call("fmi2ExitInitializationMode", inst.slave.exitInitializationMode)
        run = _Run(instances, plan, _readers(system, instances, record), start_time, step, n_steps,
                   max(0, int(np.ceil((record_from - start_time) / step - 1e-9))), mode, input_derivatives,
                   len(record))
        data = run.native(lib, progress) if lib is not None else run.python(progress)
        frame = pd.DataFrame(data, columns=record)
        frame.insert(0, "time", start_time + step * np.arange(run.first, n_steps + 1))
        return frame
    finally:
        for inst in instances.values():
            inst.free()
        shutil.rmtree(workdir, ignore_errors=True)


def _readers(system: System, instances: dict[str, FmuInstance], record: list[str]) -> list:
    """(instance, vr array, value array, columns) for the recorded outputs of each instance."""
    readers = []
    for comp in system.components:
        names = [r for r in record if split_name(r)[0] == comp.name]
        if names:
            inst = instances[comp.name]
            vrs = [inst.variables[split_name(r)[1]].valueReference for r in names]
            readers.append((inst, _refs(vrs), (c_double * len(vrs))(), [record.index(r) for r in names]))
    return readers


@dataclass
class _Run:
    """The stepping loop after initialisation, in Python or in the native core."""

    instances: dict
    plan: list
    readers: list
    t0: float
    h: float
    n_steps: int
    first: int           # first recorded communication point
    mode: str
    derivatives: bool
    n_columns: int

    CHUNK = 20000        # native steps between progress updates

    def _bar(self, progress):
        if not progress:
            return None
        from tqdm import tqdm
        return tqdm(total=self.n_steps, unit="step", unit_scale=True, leave=False, disable=None)  # off off-terminal

    def python(self, progress: bool) -> np.ndarray:
        data = np.empty((self.n_steps + 1 - self.first, self.n_columns))
        bar = self._bar(progress)
        try:
            for k in range(self.n_steps + 1):
                t = self.t0 + k * self.h
                for inst in self.instances.values():
                    inst.time = t
                _propagate(self.plan, self.mode, self.derivatives)
                if k >= self.first:
                    row = data[k - self.first]
                    for inst, vrs, values, cols in self.readers:
                        inst.call("fmi2GetReal", inst.slave.fmi2GetReal, inst.c, vrs, len(cols), values)
                        row[cols] = values[:]
                if k == self.n_steps:
                    break
                for inst in self.instances.values():
                    inst.call("fmi2DoStep", inst.slave.fmi2DoStep, inst.c, t, self.h, 1)
                if bar is not None and k % 1000 == 999:
                    bar.update(1000)
        finally:
            if bar is not None:
                bar.close()
        return data

    def native(self, lib, progress: bool) -> np.ndarray:
        data = np.empty((self.n_steps + 1 - self.first, self.n_columns))
        args = native.arguments(list(self.instances.values()), self.plan, self.readers)
        failure = native.CoreFailure()
        out = data.ctypes.data_as(POINTER(c_double))
        bar = self._bar(progress)
        try:
            for k0 in range(0, self.n_steps + 1, self.CHUNK):
                k1 = min(k0 + self.CHUNK, self.n_steps + 1)
                if lib.cosim_run(*args, int(self.mode == "jacobi"), int(self.derivatives), self.t0, self.h,
                                 self.n_steps, self.first, k0, k1, out, self.n_columns, byref(failure)):
                    inst = list(self.instances.values())[failure.fmu]
                    t = self.t0 + failure.step * self.h
                    detail = "; ".join(inst.error_lines()[-3:]) or f"status {failure.status}"
                    raise SimulationError(f"component '{inst.name}' ({inst.md.modelName}): "
                                          f"{native.CALLS[failure.call]} at t = {t:.9g} s failed: {detail}")
                if bar is not None:
                    bar.update(min(k1, self.n_steps) - min(k0, self.n_steps))
        finally:
            if bar is not None:
                bar.close()
        return data
