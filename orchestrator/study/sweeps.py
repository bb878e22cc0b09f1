"""Design studies at scale: grids, lists and equal-workspace contours over any
parameter of a scenario's system, run in parallel and stored point by point.

Sweep kinds (parsed in ``scenario``; see the README's "Sweeps" section):

- ``grid``: the Cartesian product of ``axes``, each a list of values or a range;
- ``list``: explicit ``cases``, each a table of values;
- ``contour``: for each point of ``axes`` and each target SWS, the value of the
  ``solve`` parameter within ``range`` that gives that SWS (``orchestrator.analysis.contour``).

A parameter is named by where it goes: ``parameters.Ks`` (the vehicle),
``controller_parameters.C_soft``, ``road.V``, ``weights.q1`` (a design weight:
the controller is redesigned, ``design`` as in a weights sweep), or one of the
derived parameters of ``DERIVED``: ``parameters.d``, the damping ratio of eq 3.2
(Cs = 2 d sqrt(Ks Mb)), and ``controller_parameters.soft_ratio``
(C_soft = soft_ratio x C_hard).

Execution
---------
Points of a linear system on a generated road (and no redesign) are evaluated
exactly in the frequency domain, all at once in this process (vectorised). Any
other point is a task: on a local process pool (``jobs`` workers; 1 runs them
here), or on a Dask cluster when ``Options.scheduler`` names a scheduler
(dask.distributed: its workers must import this package and see the same FMU
paths). A task that raises is recorded as failed, with its error, and the others go
on. A co-simulated point runs the scenario's first seed.

The point store
---------------
Each finished point (done or failed) is appended, as one JSON line, to
``<store>/<sweep>.jsonl`` as soon as it completes (flushed and fsync'ed), in
the main process only. The file's first line holds a digest of everything a
point's value depends on except the point itself (the system, the simulation
and analysis settings, the design settings, the FMU files' sha256, this
module's format version); each record holds its point's key (its parameter
values as canonical JSON). A run whose digest matches takes every stored point
as it is and runs only the others, so an interrupted sweep resumes where it
stopped and a finished one is re-reported without running anything; a
different digest (or ``Options.restart``) starts the file afresh. The results
folder that ``report.write`` writes atomically is derived from the store:
the store (``results/.sweeps/<out name>/`` by default from the CLI) lives beside
it, so replacing the results folder never loses a point.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from orchestrator.analysis import contour, linear

__all__ = ["DesignSweepSpec", "SweepCheck", "DesignSweepResult", "Options", "using", "options", "run",
           "PointStore", "execute", "system_at", "SECTIONS", "DERIVED", "SWEEP_CHECKS", "STORE_VERSION"]

#: Bumped whenever stored records would no longer mean what they did (2: unstable exact points
#: are infeasible, no longer stored with criteria).
STORE_VERSION = 2
#: Where a parameter goes: the system's vehicle, controller, road, or the design weights.
SECTIONS = ("parameters", "controller_parameters", "road", "weights")
#: Derived parameters: what each sets, and from what.
DERIVED = {
    "parameters.d": "Cs = 2 d sqrt(Ks Mb) (the damping ratio of eq 3.2)",
    "controller_parameters.soft_ratio": "C_soft = soft_ratio x C_hard",
}
#: Checks of a sweep's thesis claims, and the sweep kinds each applies to.
SWEEP_CHECKS = {
    "change": ("grid", "list", "contour"),
    "monotone": ("grid", "list", "contour"),
    "largest_gain": ("grid", "list"),
    "pareto_within": ("contour",),
    "on_contour": ("contour",),
    "select": ("contour",),
}
#: ACC differences below this fraction count as ties (a monotone check's resolution).
TIE = 0.002


# ------------------------------------------------------------------ specs

@dataclass(frozen=True)
class SweepCheck:
    """A thesis claim about a grid, list or contour sweep and the check (SWEEP_CHECKS) that tests it."""

    check: str
    text: str
    at: dict = field(default_factory=dict)          # path -> value: the points the claim is about
    reference: dict = field(default_factory=dict)   # change: what differs in the reference point
    acc: tuple | None = None                        # expected relative change (change), fractions
    dtl: tuple | None = None
    mode: str = "all"                               # change: "all" points or "any" point
    ranges: dict = field(default_factory=dict)      # pareto_within: path -> (low, high); select: candidates
    rtol: float | None = None                       # on_contour, select
    parameter: str | None = None                    # monotone, largest_gain
    sense: str = "increasing"                       # monotone: criterion against parameter
    criterion: str = "acc"
    rule: str = "least_acc"                         # select
    curve: str | None = None                        # pareto_within, select: which curve (default: each)
    thesis: dict = field(default_factory=dict)      # select: ACC, DTL, SWS and source
    target: float | None = None                     # on_contour: the SWS (default: the sweep's first target)
    best: str = ""                                  # largest_gain: the curve-naming path the gain is ordered by


@dataclass
class DesignSweepSpec:
    """A grid, list or contour sweep over a system's parameters (see the module doc)."""

    name: str
    kind: str                          # "grid", "list" or "contour"
    system: object                     # scenario.SystemSpec: the base system
    axes: dict                         # path -> tuple of values (grid, contour); list: path -> values by case
    cases: list                        # every point (contour: every axis point), path -> value, in order
    curve: str | None = None           # the path along each curve; the other axes (and sws) name the curves
    design: str | None = None          # scenario.DESIGNS key, when weights are swept or solved
    weights: dict = field(default_factory=dict)  # fixed design weights
    alpha: float = 0.005
    sws_limit: float | None = None     # grid: a curve ends where SWS exceeds its first point's by this fraction
    solve: str | None = None           # contour: the path solved for
    solve_range: tuple = ()            # contour: (low, high), searched on a log scale
    targets: tuple = ()                # contour: target SWS values, m
    lines: tuple = ()                  # contour: values of `solve` drawn as lines of constant value
    claims: list = field(default_factory=list)

    @property
    def label_paths(self) -> list[str]:
        """The paths whose values name a curve (every axis but `curve`)."""
        return [p for p in self.axes if p != self.curve and len(set(self.axes[p])) > 1] if self.kind != "list" else []

    def curve_label(self, point: dict, target: float | None = None) -> str:
        parts = [f"{_short(p)}={_value(point[p])}" for p in self.label_paths]
        if target is not None and len(self.targets) > 1:
            parts.append(f"sws={target:g}")
        return ",".join(parts)

    @property
    def curve_names(self) -> tuple[str, ...]:
        """Names of the sweep's curves (empty when it has one), as claims refer to them: sweep.name."""
        if self.kind == "contour":
            names = [self.curve_label(c, t) for t in self.targets for c in self.cases]
        else:
            names = [self.curve_label(c) for c in self.cases]
        names = list(dict.fromkeys(names))
        return tuple(names) if len(names) > 1 else ()


def _short(path: str) -> str:
    return path.split(".", 1)[-1]


def _value(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


# ---------------------------------------------------------------- options

@dataclass
class Options:
    """How sweeps run: where points are stored, on what, and whether a bar shows progress."""

    store: Path | None = None          # folder of the point stores; None keeps points in memory only
    scheduler: str | None = None       # a dask.distributed scheduler address, e.g. tcp://127.0.0.1:8786
    restart: bool = False              # discard stored points
    progress: bool = False             # a tqdm bar: points done, failed and the rate


options = Options()


@contextlib.contextmanager
def using(new: Options):
    """Run the sweeps of the enclosed study.run with these options."""
    global options
    old, options = options, new
    try:
        yield new
    finally:
        options = old


# ------------------------------------------------------------------ store

def point_key(point: dict) -> str:
    """A point's identity: its values as canonical JSON (floats in full precision)."""
    return json.dumps({k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
                       for k, v in sorted(point.items())}, sort_keys=True)


class PointStore:
    """The append-only record of a sweep's finished points (see the module doc)."""

    def __init__(self, path: Path | None, digest: str, restart: bool = False):
        self.path, self.digest, self.records = path, digest, {}
        self.note = ""
        self._file = None
        if path is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        matched = False
        if path.exists() and not restart:
            matched = self._load(path)
        elif restart and path.exists():
            self.note = "restarted: the stored points were discarded"
        if not matched:
            temporary = path.with_name(f".{path.name}.new-{os.getpid()}")
            temporary.write_text(json.dumps({"digest": digest, "version": STORE_VERSION}) + "\n", encoding="utf-8")
            os.replace(temporary, path)
            self.records = {}
        self._file = open(path, "a", encoding="utf-8")

    def _load(self, path: Path) -> bool:
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):  # a line cut short by a kill: drop it
            data = data[:data.rfind(b"\n") + 1]
            with open(path, "r+b") as out:
                out.truncate(len(data))
        lines = data.decode("utf-8", errors="replace").splitlines()
        try:
            header = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            header = {}
        if header.get("digest") != self.digest:
            self.note = ("the stored points were made under other settings (system, simulation, FMUs or "
                         "code): starting afresh")
            return False
        for line in lines[1:]:
            try:
                record = json.loads(line)
                self.records[record["key"]] = record
            except (json.JSONDecodeError, KeyError, TypeError):
                continue
        return True

    def add(self, records: list[dict]) -> None:
        for record in records:
            self.records[record["key"]] = record
        if self._file is not None:
            self._file.write("".join(json.dumps(r) + "\n" for r in records))
            self._file.flush()
            os.fsync(self._file.fileno())

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def digest(spec: DesignSweepSpec, scenario) -> str:
    """What every point's value depends on, bar the point: a hex digest."""
    base = spec.system
    fmus = [base.road_fmu, base.vehicle_fmu] + ([base.controller_fmu] if base.controller_fmu else [])
    sim, an = scenario.simulation, scenario.analysis
    described = {
        "version": STORE_VERSION, "kind": spec.kind,
        "vehicle": base.vehicle, "controller": base.controller,
        "vehicle_values": base.vehicle_values, "controller_values": base.controller_values,
        "road_values": base.road_values, "connections": [(c.source, c.target) for c in base.connections],
        "design": spec.design, "weights": spec.weights, "alpha": spec.alpha,
        "solve": spec.solve, "solve_range": list(spec.solve_range),
        "simulation": [sim.duration, sim.warmup, sim.step, sim.seeds[0], sim.mode],
        "analysis": [an.weighting, list(an.band)],
        "fmus": {Path(p).name: _sha256(p) for p in fmus},
        "solver": [contour.SOLVE_XTOL, contour.SWS_RTOL, contour.COSIM_SWS_RTOL, contour.SOLVER],
    }
    return hashlib.sha256(json.dumps(described, sort_keys=True, default=str).encode()).hexdigest()[:32]


# -------------------------------------------------------------- execution

@dataclass
class Task:
    key: str
    label: str
    function: Callable
    args: tuple


def _call(function, args) -> dict:
    """Run one task, its failure returned as data (so it reaches the store like a result)."""
    start = time.perf_counter()
    try:
        result = function(*args)
        return {"status": "done", "result": result, "seconds": time.perf_counter() - start}
    except Exception as exc:  # noqa: BLE001 - any failure of a point is recorded, not raised
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        return {"status": "failed", "error": text, "seconds": time.perf_counter() - start}


def execute(name: str, tasks: list[Task], store: PointStore, jobs: int, status=None,
            opts: Options | None = None) -> dict[str, dict]:
    """Run the tasks not already in the store, appending each record as it completes;
    returns every task's record by key."""
    opts = opts or options
    pending = [t for t in tasks if t.key not in store.records]
    from_store = len(tasks) - len(pending)
    if from_store and status:
        status(f"sweep {name}: {from_store} of {len(tasks)} points from {store.path}")
    bar = _bar(name, len(tasks), from_store, sum(store.records[t.key]["status"] == "failed"
                                                for t in tasks if t.key in store.records), opts)
    try:
        def finished(task: Task, record: dict):
            store.add([{"key": task.key, "label": task.label, **record}])
            bar.done(record["status"] == "failed")
            if status and not opts.progress:
                status(f"[{bar.count}/{len(tasks)}] sweep {name}: {task.label} {record['status']}"
                       + (f" ({record['error']})" if record["status"] == "failed" else ""))

        if not pending:
            pass
        elif opts.scheduler:
            _on_dask(pending, opts.scheduler, finished)
        elif jobs <= 1 or len(pending) == 1:
            for task in pending:
                finished(task, _call(task.function, task.args))
        else:
            _on_pool(pending, jobs, finished)
    finally:
        bar.close()
    return {t.key: store.records[t.key] for t in tasks}


def _on_pool(tasks: list[Task], jobs: int, finished) -> None:
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    executor = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)))
    try:
        futures = {executor.submit(_call, t.function, t.args): t for t in tasks}
        for future in as_completed(futures):
            try:
                record = future.result()
            except BrokenProcessPool as exc:
                record = {"status": "failed", "error": f"worker process died: {exc}", "seconds": 0.0}
            finished(futures[future], record)
    finally:
        executor.shutdown(wait=True, cancel_futures=True)


def _on_dask(tasks: list[Task], address: str, finished) -> None:
    from orchestrator.errors import ConfigError
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - a dependency of the package
        raise ConfigError(f"--scheduler {address}: dask.distributed is not installed "
                          "(pip install 'dask[distributed]')") from None
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot reach the Dask scheduler "
                          f"({' '.join(str(exc).split())})") from None
    try:
        futures = {client.submit(_call, t.function, t.args, pure=False): t for t in tasks}
        with client.as_current():  # as_completed finds the client this way, not as the process default
            for future, record in as_completed(list(futures), with_results=True, raise_errors=False):
                if isinstance(record, BaseException):
                    record = {"status": "failed", "error": " ".join(f"{type(record).__name__}: {record}".split()),
                              "seconds": 0.0}
                finished(futures[future], record)
    finally:
        client.close()


class _bar:
    """tqdm's bar when progress is asked for (points done, failed, rate), else a counter."""

    def __init__(self, name, total, initial, failed, opts):
        self.count, self.failed, self.tqdm = initial, failed, None
        if opts.progress and total:
            from tqdm import tqdm
            self.tqdm = tqdm(total=total, initial=initial, desc=f"sweep {name}", unit="pt", file=sys.stderr,
                             dynamic_ncols=True, smoothing=0.1)
            self.tqdm.set_postfix(failed=failed, refresh=False)

    def done(self, failed: bool):
        self.count += 1
        self.failed += failed
        if self.tqdm is not None:
            self.tqdm.set_postfix(failed=self.failed, refresh=False)
            self.tqdm.update(1)

    def close(self):
        if self.tqdm is not None:
            self.tqdm.close()


# ---------------------------------------------------------- point values

def system_at(spec: DesignSweepSpec, point: dict, scenario):
    """The base system with the point's values applied, and the design weights: (SystemSpec, weights)."""
    from orchestrator.study.scenario import one_period
    from orchestrator.study.values import Context

    base = spec.system
    values = {section: {} for section in SECTIONS}
    for path, value in point.items():
        section, name = path.split(".", 1)
        if path not in DERIVED:
            values[section][name] = value
    vehicle = {**base.vehicle_parameters, **values["parameters"]}
    vehicle_values = {**base.vehicle_values, **values["parameters"]}
    controller = {**base.controller_parameters, **values["controller_parameters"]}
    controller_values = {**base.controller_values, **values["controller_parameters"]}
    if "parameters.d" in point:
        cs = 2.0 * point["parameters.d"] * math.sqrt(vehicle_values["Ks"] * vehicle_values["Mb"])
        vehicle["Cs"] = vehicle_values["Cs"] = cs
    if "controller_parameters.soft_ratio" in point:
        c_soft = point["controller_parameters.soft_ratio"] * controller_values["C_hard"]
        controller["C_soft"] = controller_values["C_soft"] = c_soft
    road, road_values = dict(base.road_parameters), dict(base.road_values)
    if values["road"]:
        road.update(values["road"])
        road_values.update(values["road"])
        if base.periodic:
            road["ds"], road["length"] = one_period(Context(str(scenario.path)), scenario.simulation,
                                                     road_values, "road", [])
            road_values.update(road)
    system = dataclasses.replace(base, vehicle_parameters=vehicle, vehicle_values=vehicle_values,
                                 controller_parameters=controller, controller_values=controller_values,
                                 road_parameters=road, road_values=road_values)
    weights = {**spec.weights, **values["weights"]}
    return system, weights


def _derived_values(spec: DesignSweepSpec, point: dict, scenario) -> dict:
    """What the derived parameters of a point set, for the table (e.g. parameters.Cs)."""
    if not any(p in DERIVED for p in point):
        return {}
    system, _ = system_at(spec, point, scenario)
    out = {}
    if "parameters.d" in point:
        out["parameters.Cs"] = system.vehicle_values["Cs"]
    if "controller_parameters.soft_ratio" in point:
        out["controller_parameters.C_soft"] = system.controller_values["C_soft"]
    return out


def evaluate_point(spec: DesignSweepSpec, point: dict, scenario) -> dict:
    """One point's criteria (a pool task): exact where the system is linear, else by
    co-simulating the first seed; with a design, the controller redesigned first."""
    from orchestrator.study import run as study

    system, weights = system_at(spec, point, scenario)
    try:
        if spec.design is not None:
            wspec = _weight_spec(spec, system, weights)
            design, parameters, c, how = study._design_and_evaluate(wspec, weights, scenario)
            extra = {"converged": bool(design.converged), **{f"ctrl.{k}": float(v) for k, v in parameters.items()}}
            reason = design.failure
        else:
            c, how = study._evaluate(system, scenario)
            extra, reason = {}, ""
    except study._Unusable as exc:
        raise RuntimeError(str(exc)) from None
    except linear.UnstableClosedLoop as exc:  # evaluated, and infeasible: no criteria
        return {"acc": math.nan, "dtl": math.nan, "sws": math.nan, "evaluated": "exact", "reason": str(exc)}
    return {"acc": float(c.acc), "dtl": float(c.dtl), "sws": float(c.sws), "evaluated": how, "reason": reason,
            **extra}


def _weight_spec(spec: DesignSweepSpec, system, weights: dict):
    from orchestrator.study.scenario import WeightSweepSpec
    return WeightSweepSpec(name=spec.name, kind="weights", system=system, design=spec.design,
                           weights=dict(weights), vary="", values=(0.0, 0.0), points=0, sws=None, alpha=spec.alpha)


def solve_point(spec: DesignSweepSpec, point: dict, target: float, scenario) -> dict:
    """One contour point (a pool task): the `solve` value giving SWS = target, by Brent's
    method on co-simulated (or redesigned) evaluations, and the criteria there."""
    low, high = spec.solve_range
    evaluations = []

    def sws(x: float) -> float:
        row = evaluate_point(spec, {**point, spec.solve: x}, scenario)
        evaluations.append(row)
        if row["reason"]:
            raise RuntimeError(f"at {spec.solve} = {x:.6g}: {row['reason']}")
        return row["sws"]

    x = contour.solve_scalar(sws, target, low, high)
    if x is None:
        return {spec.solve: math.nan, "acc": math.nan, "dtl": math.nan, "sws": math.nan, "evaluated": "",
                "reason": f"no {_short(spec.solve)} in [{low:g}, {high:g}] gives SWS = {target:g} m",
                "evaluations": len(evaluations)}
    row = evaluate_point(spec, {**point, spec.solve: x}, scenario)
    reason = row["reason"]
    rtol = contour.SWS_RTOL if row["evaluated"] == "exact" else contour.COSIM_SWS_RTOL
    if not reason and abs(row["sws"] / target - 1.0) > rtol:
        reason = f"SWS jumps across the target (SWS = {row['sws']:.4g} m at the root)"
    return {**row, spec.solve: x, "reason": reason, "evaluations": len(evaluations) + 1}


def _exact(spec: DesignSweepSpec, points: list[dict], scenario) -> bool:
    """Whether every point is a linear system on a generated road with nothing redesigned."""
    from orchestrator.study import run as study
    if spec.design is not None or not points:
        return False
    for point in points:
        system, _ = system_at(spec, point, scenario)
        if study.linear_model(system) is None or study.road_psd(system) is None:
            return False
    return True


def _exact_batch(spec: DesignSweepSpec, points: list[dict], scenario) -> tuple[np.ndarray, np.ndarray]:
    """Exact criteria (P, 3) of the points, batched by road (NaN where the closed loop is
    unstable), and the rightmost eigenvalue of each point's closed loop (P,)."""
    from orchestrator.study import run as study
    a = scenario.analysis
    systems = [system_at(spec, p, scenario)[0] for p in points]
    models = [study.linear_model(s) for s in systems]
    rightmost = contour.rightmost_eigenvalues(models)
    out = np.empty((len(points), 3))
    groups: dict = {}
    for i, s in enumerate(systems):
        road = study.road_psd(s)
        groups.setdefault(repr(road), (road, []))[1].append(i)
    for road, members in groups.values():
        out[members] = contour.batch_criteria([models[i] for i in members], road,
                                              [systems[i].road_values["V"] for i in members],
                                              band=a.band, weighting=a.weighting, rightmost=rightmost[members])
    return out, rightmost


# --------------------------------------------------------------- results

@dataclass
class DesignSweepResult:
    """A grid, list or contour sweep: one row per point with its parameters, acc (m/s^2),
    dtl (kN), sws (m), how it was evaluated, its status and why it is not used ('' if it is)."""

    spec: DesignSweepSpec
    points: pd.DataFrame
    findings: list = field(default_factory=list)
    lines: pd.DataFrame | None = None   # contour: the grid of constant-`solve` lines
    store: str = ""                     # the point store's file, if any
    from_store: int = 0                 # points taken from the store
    ran: int = 0                        # points run now
    notes: list = field(default_factory=list)

    @property
    def usable(self) -> pd.DataFrame:
        return self.points[self.points["reason"] == ""].reset_index(drop=True)

    def curve_frames(self, usable: bool = True) -> dict[str, pd.DataFrame]:
        """Each curve's points in the order of its `curve` axis, by name (the sweep's name,
        or name.curve when it has several)."""
        several = bool(self.spec.curve_names)
        out = {}
        for label, group in self.points.groupby("curve", sort=False):  # every curve, even one with no usable point
            if usable:
                group = group[group["reason"] == ""]
            out[f"{self.spec.name}.{label}" if several else self.spec.name] = group.reset_index(drop=True)
        return out


def run(spec: DesignSweepSpec, scenario, jobs: int = 1, status=None, opts: Options | None = None) -> DesignSweepResult:
    """Run a grid, list or contour sweep (see the module doc) and check its claims."""
    opts = opts or options
    store_path = None if opts.store is None else Path(opts.store) / f"{spec.name}.jsonl"
    store = PointStore(store_path, digest(spec, scenario), restart=opts.restart)
    if store.note and status:
        status(f"sweep {spec.name}: {store.path}: {store.note}")
    try:
        before = len(store.records)
        if spec.kind == "contour":
            frame, lines = _run_contour(spec, scenario, store, jobs, status, opts)
        else:
            frame, lines = _run_grid(spec, scenario, store, jobs, status, opts), None
    finally:
        store.close()
    keys = set(frame["key"]) | (set(lines["key"]) if lines is not None else set())
    ran = len(store.records) - before
    result = DesignSweepResult(spec=spec, points=frame, lines=lines, store=str(store_path or ""),
                               from_store=len(keys) - ran, ran=ran, notes=[store.note] if store.note else [])
    from orchestrator.study import sweep_checks
    result.findings = [sweep_checks.check(claim, result, scenario) for claim in spec.claims]
    return result


def _rows(spec, points, records, scenario, extra=None) -> list[dict]:
    rows = []
    for k, (point, key) in enumerate(points):
        record = records[key]
        row = dict(point)
        if record["status"] == "done":
            row.update(record["result"])
            row["status"] = "done"
        else:
            row.update({"acc": math.nan, "dtl": math.nan, "sws": math.nan, "evaluated": "", "status": "failed",
                        "reason": f"failed: {record['error']}"})
        params = [p for p in point if p != "target"] + ([spec.solve] if spec.solve and spec.solve not in point else [])
        values = {p: row.get(p, math.nan) for p in params}
        if all(isinstance(v, str) or np.isfinite(v) for v in values.values()):
            row.update(_derived_values(spec, values, scenario))
        row["key"] = key
        if extra:
            row.update(extra[k])
        rows.append(row)
    return rows


def _exact_records(spec, points: list[dict], keys: list[str], scenario, store: PointStore) -> None:
    """Evaluate the points not yet stored exactly, in one batch, and store them."""
    todo = [(p, k) for p, k in zip(points, keys) if k not in store.records]
    if not todo:
        return
    start = time.perf_counter()
    values, rightmost = _exact_batch(spec, [p for p, _ in todo], scenario)
    seconds = (time.perf_counter() - start) / len(todo)
    store.add([{"key": k, "label": k, "status": "done", "seconds": seconds,
                "result": {"acc": float(v[0]), "dtl": float(v[1]), "sws": float(v[2]), "evaluated": "exact",
                           "reason": linear.unstable_reason(e) if linear.unstable(e) else ""}}
               for (_, k), v, e in zip(todo, values, rightmost)])


def _run_grid(spec, scenario, store, jobs, status, opts) -> pd.DataFrame:
    points = spec.cases
    keys = [point_key(p) for p in points]
    if _exact(spec, points, scenario):
        if status:
            status(f"sweep {spec.name}: {len(points)} points, exact in the frequency domain")
        _exact_records(spec, points, keys, scenario, store)
    else:
        tasks = [Task(k, _label(p), evaluate_point, (spec, p, scenario)) for p, k in zip(points, keys)]
        execute(spec.name, tasks, store, jobs, status, opts)
    frame = pd.DataFrame(_rows(spec, list(zip(points, keys)), store.records, scenario,
                               [{"curve": spec.curve_label(p)} for p in points]))
    if spec.sws_limit is not None:
        frame = _limit_sws(frame, spec.sws_limit)
    return frame


def _limit_sws(frame: pd.DataFrame, limit: float) -> pd.DataFrame:
    """Along each curve (in the order of its axis values as given), the points after the first
    whose SWS exceeds the first point's by more than `limit` are set aside (Figs 5.9, 6.9)."""
    frame = frame.copy()
    for _, group in frame.groupby("curve", sort=False):
        first = group["sws"].iloc[0]
        over = False
        for i in group.index:
            over = over or (np.isfinite(first) and frame.at[i, "sws"] > first * (1.0 + limit))
            if over and frame.at[i, "reason"] == "":
                frame.at[i, "reason"] = (f"SWS more than {100 * limit:g} % above the curve's first point "
                                         f"({first:.4g} m)")
    return frame


def _label(point: dict) -> str:
    return ", ".join(f"{_short(p)} = {_value(v)}" for p, v in point.items())


def _run_contour(spec, scenario, store, jobs, status, opts):
    targets = [(case, t) for t in spec.targets for case in spec.cases]
    keyed = [({**case, "target": t}, point_key({**case, "sws": t})) for case, t in targets]
    line_points = [{**case, spec.solve: v} for v in spec.lines for case in spec.cases]
    line_keys = [point_key(p) for p in line_points]
    low, high = spec.solve_range
    if _exact(spec, [{**c, spec.solve: low} for c in spec.cases], scenario):
        if status:
            status(f"sweep {spec.name}: {len(keyed)} contour points, solved exactly in the frequency domain")
        todo = [(i, k) for i, (_, k) in enumerate(keyed) if k not in store.records]
        if todo:
            start = time.perf_counter()
            cases = [targets[i][0] for i, _ in todo]
            goal = np.array([targets[i][1] for i, _ in todo])

            unstable_at: dict[int, tuple[float, complex]] = {}  # member -> where its search met an unstable loop

            def evaluate(x, index):
                crit, rightmost = _exact_batch(spec, [{**cases[j], spec.solve: float(v)} for j, v in zip(index, x)],
                                               scenario)
                for j, v, e in zip(index, x, rightmost):
                    if linear.unstable(e):
                        unstable_at.setdefault(int(j), (float(v), e))
                return crit

            x, crit = contour.solve_batch(evaluate, goal, low, high)
            seconds = (time.perf_counter() - start) / len(todo)
            records = []
            for j, ((i, key), xi, c, t) in enumerate(zip(todo, x, crit, goal)):
                reason = "" if np.isfinite(xi) else (f"no {_short(spec.solve)} in [{low:g}, {high:g}] gives "
                                                     f"SWS = {t:g} m")
                if not np.isfinite(xi) and j in unstable_at:
                    at, e = unstable_at[j]
                    reason = f"at {_short(spec.solve)} = {at:.6g}: {linear.unstable_reason(e)}"
                records.append({"key": key, "label": key, "status": "done", "seconds": seconds, "result": {
                    spec.solve: float(xi), "acc": float(c[0]), "dtl": float(c[1]), "sws": float(c[2]),
                    "evaluated": "exact" if not reason else "", "reason": reason}})
            store.add(records)
        _exact_records(spec, line_points, line_keys, scenario, store)
    else:
        tasks = [Task(k, _label(p), solve_point, (spec, {q: v for q, v in p.items() if q != "target"}, p["target"],
                                                  scenario)) for p, k in keyed]
        tasks += [Task(k, _label(p), evaluate_point, (spec, p, scenario)) for p, k in zip(line_points, line_keys)]
        execute(spec.name, tasks, store, jobs, status, opts)
    frame = pd.DataFrame(_rows(spec, keyed, store.records, scenario,
                               [{"curve": spec.curve_label(case, t)} for case, t in targets]))
    if spec.solve not in frame:
        frame[spec.solve] = math.nan
    lines = None
    if line_points:
        lines = pd.DataFrame(_rows(spec, list(zip(line_points, line_keys)), store.records, scenario,
                                   [{"curve": f"{_short(spec.solve)}={_value(p[spec.solve])}"} for p in line_points]))
    return frame, lines
