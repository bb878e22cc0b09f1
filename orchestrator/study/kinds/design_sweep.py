"""Design studies at scale: grids, lists and equal-workspace contours over any
parameter of a scenario's system, run in parallel and stored point by point.

Study kinds grid, list and contour (see the README's "Sweeps" section):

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

Points of a linear system on a generated road (and no redesign) are evaluated exactly in
the frequency domain, all at once in this process (vectorised) and stored; any other
point is a task on the study's executor (orchestrator.study.execute), recorded as failed
if it raises, stored as it finishes. A co-simulated point runs the scenario's first seed.
Its parts: design_spec (specs and result), design_parse, design_points (a point
evaluated), design_checks (its claims), design_report (its files and report section).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import contour, linear
from orchestrator.files import sha256
from orchestrator.study.execute import Executor, Task
from orchestrator.study.points import PointStore, point_key
from orchestrator.study.kinds import design_checks, design_parse, design_report
from orchestrator.study.kinds.common import short
from orchestrator.study.kinds.design_points import derived_values, evaluate_point, exact_batch, is_exact, solve_point
from orchestrator.study.kinds.design_spec import DesignSweepResult, DesignSweepSpec, value_text

__all__ = ["KINDS", "parse", "run", "described", "curves", "write", "markdown"]

KINDS = {
    "grid": ("name", "kind", "system", "axes", "curve", "design", "weights", "alpha", "sws_limit", "claims"),
    "list": ("name", "kind", "system", "cases", "design", "weights", "alpha", "claims"),
    "contour": ("name", "kind", "system", "axes", "curve", "solve", "range", "sws", "lines", "design", "weights",
                "alpha", "claims"),
}
ON_ACC_DTL = True   # a sweep of it calls for the study's ACC-DTL plot
parse = design_parse.parse


def described(spec: DesignSweepSpec, scenario) -> dict:
    """What every point's value depends on, bar the point (the point store's digest)."""
    base = spec.system
    fmus = [base.road_fmu, base.vehicle_fmu] + ([base.controller_fmu] if base.controller_fmu else [])
    sim, an = scenario.simulation, scenario.analysis
    return {
        "kind": spec.kind,
        "vehicle": base.vehicle, "controller": base.controller,
        "vehicle_values": base.vehicle_values, "controller_values": base.controller_values,
        "road_values": base.road_values, "connections": [(c.source, c.target) for c in base.connections],
        "design": spec.design, "weights": spec.weights, "alpha": spec.alpha,
        "solve": spec.solve, "solve_range": list(spec.solve_range),
        "simulation": [sim.duration, sim.warmup, sim.step, sim.seeds[0], sim.mode],
        "analysis": [an.weighting, list(an.band)],
        "fmus": {Path(p).name: sha256(p) for p in fmus},
        "solver": [contour.SOLVE_XTOL, contour.SWS_RTOL, contour.COSIM_SWS_RTOL, contour.SOLVER],
    }


def run(spec: DesignSweepSpec, scenario, executor: Executor) -> DesignSweepResult:
    """Run a grid, list or contour sweep (see the module doc) and check its claims."""
    store = executor.store(spec.name, described(spec, scenario))
    try:
        if spec.kind == "contour":
            frame, lines = _run_contour(spec, scenario, store, executor)
        else:
            frame, lines = _run_grid(spec, scenario, store, executor), None
    finally:
        store.close()
    keys = set(frame["key"]) | (set(lines["key"]) if lines is not None else set())
    ran = len(store.added)
    result = DesignSweepResult(spec=spec, points=frame, lines=lines, store=str(store.path or ""),
                               from_store=len(keys) - ran, ran=ran, notes=[store.note] if store.note else [])
    result.findings = [design_checks.check(claim, result, scenario) for claim in spec.claims]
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
            row.update(derived_values(spec, values, scenario))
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
    values, rightmost = exact_batch(spec, [p for p, _ in todo], scenario)
    seconds = (time.perf_counter() - start) / len(todo)
    store.add([{"key": k, "label": k, "status": "done", "seconds": seconds,
                "result": {"acc": float(v[0]), "dtl": float(v[1]), "sws": float(v[2]), "evaluated": "exact",
                           "reason": linear.unstable_reason(e) if linear.unstable(e) else ""}}
               for (_, k), v, e in zip(todo, values, rightmost)])


def _run_grid(spec, scenario, store: PointStore, executor: Executor) -> pd.DataFrame:
    points = spec.cases
    keys = [point_key(p) for p in points]
    if is_exact(spec, points, scenario):
        executor.say(f"sweep {spec.name}: {len(points)} points, exact in the frequency domain")
        _exact_records(spec, points, keys, scenario, store)
    else:
        tasks = [Task(k, _label(p), evaluate_point, (spec, p, scenario)) for p, k in zip(points, keys)]
        executor.run(spec.name, tasks, store)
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
    return ", ".join(f"{short(p)} = {value_text(v)}" for p, v in point.items())


def _run_contour(spec, scenario, store: PointStore, executor: Executor):
    targets = [(case, t) for t in spec.targets for case in spec.cases]
    keyed = [({**case, "target": t}, point_key({**case, "sws": t})) for case, t in targets]
    line_points = [{**case, spec.solve: v} for v in spec.lines for case in spec.cases]
    line_keys = [point_key(p) for p in line_points]
    low, high = spec.solve_range
    if is_exact(spec, [{**c, spec.solve: low} for c in spec.cases], scenario):
        executor.say(f"sweep {spec.name}: {len(keyed)} contour points, solved exactly in the frequency domain")
        todo = [(i, k) for i, (_, k) in enumerate(keyed) if k not in store.records]
        if todo:
            start = time.perf_counter()
            cases = [targets[i][0] for i, _ in todo]
            goal = np.array([targets[i][1] for i, _ in todo])

            unstable_at: dict[int, tuple[float, complex]] = {}  # member -> where its search met an unstable loop

            def evaluate(x, index):
                crit, rightmost = exact_batch(spec, [{**cases[j], spec.solve: float(v)} for j, v in zip(index, x)],
                                               scenario)
                for j, v, e in zip(index, x, rightmost):
                    if linear.unstable(e):
                        unstable_at.setdefault(int(j), (float(v), e))
                return crit

            x, crit = contour.solve_batch(evaluate, goal, low, high)
            seconds = (time.perf_counter() - start) / len(todo)
            records = []
            for j, ((i, key), xi, c, t) in enumerate(zip(todo, x, crit, goal)):
                reason = "" if np.isfinite(xi) else (f"no {short(spec.solve)} in [{low:g}, {high:g}] gives "
                                                     f"SWS = {t:g} m")
                if not np.isfinite(xi) and j in unstable_at:
                    at, e = unstable_at[j]
                    reason = f"at {short(spec.solve)} = {at:.6g}: {linear.unstable_reason(e)}"
                records.append({"key": key, "label": key, "status": "done", "seconds": seconds, "result": {
                    spec.solve: float(xi), "acc": float(c[0]), "dtl": float(c[1]), "sws": float(c[2]),
                    "evaluated": "exact" if not reason else "", "reason": reason}})
            store.add(records)
        _exact_records(spec, line_points, line_keys, scenario, store)
    else:
        tasks = [Task(k, _label(p), solve_point, (spec, {q: v for q, v in p.items() if q != "target"}, p["target"],
                                                  scenario)) for p, k in keyed]
        tasks += [Task(k, _label(p), evaluate_point, (spec, p, scenario)) for p, k in zip(line_points, line_keys)]
        executor.run(spec.name, tasks, store)
    frame = pd.DataFrame(_rows(spec, keyed, store.records, scenario,
                               [{"curve": spec.curve_label(case, t)} for case, t in targets]))
    if spec.solve not in frame:
        frame[spec.solve] = math.nan
    lines = None
    if line_points:
        lines = pd.DataFrame(_rows(spec, list(zip(line_points, line_keys)), store.records, scenario,
                                   [{"curve": f"{short(spec.solve)}={value_text(p[spec.solve])}"} for p in line_points]))
    return frame, lines


def curves(result: DesignSweepResult) -> dict[str, pd.DataFrame]:
    """Usable points by curve name (the sweep's name, or name.curve where it has several)."""
    return result.curve_frames()


def write(result: DesignSweepResult, folder: Path, metrics: pd.DataFrame) -> list[str]:
    return design_report.write(result, folder)


def markdown(result: DesignSweepResult, study) -> list[str]:
    return design_report.markdown(result)
