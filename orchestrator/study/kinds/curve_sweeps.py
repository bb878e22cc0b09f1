"""Study kinds passive_workspace and weights: one curve each, a point per swept value.

- passive_workspace: a passive car's curve at equal workspace (Fig 5.5's passive curve):
  Ks swept, Cs solved so that the exact SWS is the target; ACC and DTL exact.
- weights: a system's controller redesigned for each value of one design weight (Figs 5.5
  and 9.2), evaluated exactly where its loop is linear, else by co-simulating the
  scenario's first seed (a clipped damper is not linear); with an SWS target, q2 is solved
  by a root-find on those evaluations. Every design search starts from the Table 3.1
  passive car's law, which is stable for any weights, so that each evaluation is a
  function of the weights alone.

Each point is a task on the study's executor, stored as it finishes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import contour, linear
from orchestrator.control import models as control_models
from orchestrator.errors import ConfigError
from orchestrator.fmi.system import bounds, check_parameter, model_description
from orchestrator.fmi.variables import enum_name
from orchestrator.report.markdown import table
from orchestrator.study import values as read
from orchestrator.study.evaluate import Unusable, design_and_evaluate, road_psd
from orchestrator.study.execute import Executor, Task
from orchestrator.study.points import point_key
from orchestrator.study.kinds.common import DESIGNS, WEIGHTS, base_system, check_design, unstable_count
from orchestrator.study.results import CurveResult
from orchestrator.study.spec import Scenario, SystemSpec

__all__ = ["KINDS", "PassiveSweepSpec", "WeightSweepSpec", "parse", "run", "curves", "write", "markdown"]

KINDS = {
    "passive_workspace": ("name", "kind", "system", "ks", "points", "sws"),
    "weights": ("name", "kind", "system", "design", "q1", "q2", "q3", "rho", "points", "sws", "alpha"),
}
ON_ACC_DTL = True   # a sweep of it calls for the study's ACC-DTL plot

_MAX_DECADES = 8        # how far from its start a solved quantity's search walks
_SWS_RTOL = 1e-3        # a solved point whose SWS misses the target by more is not used


@dataclass
class PassiveSweepSpec:
    """A passive car's curve at equal workspace (Fig 5.5): its spring Ks
    log-spaced over `ks`, its damper Cs solved so that the exact SWS is `sws`
    (SWS falls as Cs rises); ACC and DTL exact in the frequency domain."""

    name: str
    kind: str
    system: SystemSpec          # the linear passive car whose Ks and Cs are changed
    ks: tuple[float, float]     # N/m
    points: int
    sws: float                  # m

    curve_names = ()            # one curve, named by the sweep


@dataclass
class WeightSweepSpec:
    """A system whose controller is redesigned (DESIGNS) for each of `points`
    log-spaced values of one weight over `values`, the others fixed; with `sws`,
    q2 is solved for each point so that the system's SWS is `sws`."""

    name: str
    kind: str
    system: SystemSpec          # the base system: its car, valve and road; its controller gets the gains
    design: str                 # a key of DESIGNS
    weights: dict[str, float]   # the fixed weights, thesis units (q2 absent when it is solved)
    vary: str                   # the weight swept
    values: tuple[float, float]
    points: int
    sws: float | None           # m, or None: no SWS target
    alpha: float                # filter coefficient of the filtered white-noise design road, cycles/m

    curve_names = ()            # one curve, named by the sweep


def parse(ctx, raw, path: str, name: str, kind: str, scope) -> PassiveSweepSpec | WeightSweepSpec:
    """A passive_workspace or weights [[sweeps]] table, checked (its keys are checked by the loader)."""
    if kind == "passive_workspace":
        return _passive_sweep(ctx, raw, path, name, scope.systems)
    return _weight_sweep(ctx, raw, path, name, scope.systems)


def _passive_sweep(ctx, raw, path, name, systems) -> PassiveSweepSpec:
    base = base_system(ctx, raw, path, systems, "the passive system whose spring is swept")
    if (base.vehicle != "QuarterCarPassive" or base.controller is not None
            or enum_name(base.vehicle_fmu, "damper", base.vehicle_values["damper"]) != "linear"):
        raise ctx.error(f"{path}.system", base.name, "a QuarterCarPassive system with the linear damper and no "
                                                     "controller is required (the curve is exact)")
    if not base.periodic:
        raise ctx.error(f"{path}.system", base.name, "its road is a measured profile, which has no spectrum "
                                                     "for the exact curve")
    ks = read.value_range(ctx, read.get(ctx, raw, "ks", path, what="[low, high], the spring range in N/m"), f"{path}.ks",
                "N/m, swept log-evenly")
    for value in ks:
        try:
            check_parameter(model_description(base.vehicle_fmu), "Ks", value)
        except ConfigError as exc:
            raise ctx.error(f"{path}.ks", raw["ks"], str(exc)) from None
    sws = read.positive(ctx, read.get(ctx, raw, "sws", path, what="the target rms working space in m"), f"{path}.sws",
                    "a working space in m")
    return PassiveSweepSpec(name=name, kind="passive_workspace", system=base, ks=ks,
                            points=read.points(ctx, raw, path, 9), sws=sws)


def _weight_sweep(ctx, raw, path, name, systems) -> WeightSweepSpec:
    design = read.choice(ctx, read.get(ctx, raw, "design", path, what=f"one of {', '.join(DESIGNS)}"), f"{path}.design",
                     tuple(DESIGNS))
    base = base_system(ctx, raw, path, systems, f"the system whose {DESIGNS[design]} controller gets the gains")
    check_design(ctx, path, base, design)
    sws = None
    if "sws" in raw:
        sws = read.positive(ctx, raw["sws"], f"{path}.sws", "a working space in m")
        if "q2" in raw:
            raise ctx.error(f"{path}.q2", raw["q2"], "q2 is solved for the sws target: give sws or q2, not both")

    weights, swept = {}, []
    for weight, default in WEIGHTS.items():
        key = f"{path}.{weight}"
        value = raw.get(weight, default)
        if isinstance(value, list):
            swept.append((weight, read.value_range(ctx, value, key, "the weight swept, log-evenly")))
            continue
        value = read.number(ctx, value, key, "a weight (a number, or [low, high] for the weight swept)")
        if value < 0 or (weight == "rho" and value == 0):
            raise ctx.error(key, value, "a weight >= 0 is required" if weight != "rho" else "rho > 0 is required")
        weights[weight] = value
    if len(swept) != 1:
        raise ctx.error(path, {w: raw.get(w) for w in WEIGHTS if w in raw},
                        "exactly one of q1, q2, q3, rho must be a range [low, high] (the weight swept)")
    vary, values = swept[0]
    if sws is not None:
        weights.pop("q2")
    if design != "spring":
        if vary == "q3" or weights["q3"] != 0:
            raise ctx.error(f"{path}.q3", raw["q3"], "the body-acceleration weight q3 belongs to "
                                                     "design = \"spring\" (eqs 5.4-5.10) only")
        weights.pop("q3")
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")
    return WeightSweepSpec(name=name, kind="weights", system=base, design=design, weights=weights, vary=vary,
                           values=values, points=read.points(ctx, raw, path, 5), sws=sws, alpha=alpha)


def run(spec: PassiveSweepSpec | WeightSweepSpec, scenario, executor: Executor) -> CurveResult:
    """Every point of the curve, as a task on the executor (stored, resumed, on Dask if asked)."""
    a = scenario.analysis
    if spec.kind == "passive_workspace":
        values = np.geomspace(*spec.ks, spec.points)
        tasks = [Task(point_key({"Ks": float(v)}), f"Ks = {v:.4g}", _passive_point, (spec, float(v), a.band,
                                                                                     a.weighting)) for v in values]
        names = ["Ks"]
    else:
        values = np.geomspace(*spec.values, spec.points)
        tasks = [Task(point_key({spec.vary: float(v)}), f"{spec.vary} = {v:.4g}", _weight_point,
                      (spec, float(v), scenario)) for v in values]
        names = [spec.vary]
    sim = scenario.simulation
    described = {"spec": asdict(spec), "analysis": [a.weighting, list(a.band)],
                 "simulation": [sim.duration, sim.warmup, sim.step, sim.seeds[0], sim.mode]}
    records = executor.points(spec.name, described, tasks)
    rows = []
    for task, value in zip(tasks, values):
        record = records[task.key]
        if record["status"] == "done":
            rows.append(record["result"])
        else:
            rows.append({names[0]: float(value), "acc": np.nan, "dtl": np.nan, "sws": np.nan,
                         "reason": f"failed: {record['error']}"})
    return CurveResult(spec=spec, points=pd.DataFrame(rows))


def _passive_point(spec: PassiveSweepSpec, ks: float, band, weighting) -> dict:
    """For one Ks, the Cs giving the exact SWS, and the exact criteria there (a task)."""
    base = spec.system
    v, road, V = base.vehicle_values, road_psd(base), base.road_values["V"]
    md = model_description(base.vehicle_fmu)
    low, high = bounds(md, next(var for var in md.modelVariables if var.name == "Cs"))

    def car(cs):
        return linear.quarter_car_passive(mb=v["Mb"], mw=v["Mw"], ks=ks, cs=cs, kt=v["Kt"], ct=v["Ct"])

    def gap(log_cs):
        return np.log(linear.rms(car(10.0**log_cs), road, V, "suspension_deflection", band=band) / spec.sws)

    x = contour.walk_and_solve(gap, np.log10(v["Cs"]), np.log10(max(low or 0.0, 1.0)), np.log10(high))
    if x is None:
        return {"Ks": ks, "Cs": np.nan, "acc": np.nan, "dtl": np.nan, "sws": np.nan,
                "reason": f"no Cs in the FMU's range gives SWS = {spec.sws:g} m"}
    c = linear.criteria(car(10.0**x), road, V, f_band=band, weighting=weighting)
    return {"Ks": ks, "Cs": 10.0**x, "acc": c.acc, "dtl": c.dtl, "sws": c.sws, "reason": ""}


def _weight_point(spec: WeightSweepSpec, value: float, scenario: Scenario) -> dict:
    """One point of a weights sweep (a pool task): design, evaluate, and with an
    SWS target first solve q2 so that the evaluated SWS meets it."""
    weights = {**spec.weights, spec.vary: value}
    row = {spec.vary: value}
    try:
        if spec.sws is not None:
            def gap(log_q2):
                return np.log(design_and_evaluate(spec.system, spec.design, spec.alpha, {**weights, "q2": 10.0**log_q2}, scenario)[2].sws / spec.sws)

            start = np.log10(100.0)
            x = contour.walk_and_solve(gap, start, start - _MAX_DECADES, start + _MAX_DECADES)
            if x is None:
                raise Unusable(f"no q2 gives SWS = {spec.sws:g} m")
            weights["q2"] = 10.0**x
        design, parameters, c, how = design_and_evaluate(spec.system, spec.design, spec.alpha, weights, scenario)
    except (Unusable, linear.UnstableClosedLoop) as exc:
        return {**row, "acc": np.nan, "dtl": np.nan, "sws": np.nan, "reason": str(exc)}
    reason = ""
    if not design.converged:
        reason = design.failure
    elif spec.sws is not None and abs(c.sws / spec.sws - 1.0) > _SWS_RTOL:
        reason = f"SWS jumps across the target (SWS = {c.sws:.4g} m at the root)"
    row.update({"q2": weights["q2"], "acc": c.acc, "dtl": c.dtl, "sws": c.sws, "evaluated": how,
                "converged": design.converged, **dict(zip(control_models.LAWS["limited"], design.gains)),
                **parameters, "reason": reason})
    return row


def curves(result: CurveResult) -> dict[str, pd.DataFrame]:
    """Its one curve's usable points, by the sweep's name."""
    return {result.spec.name: result.usable}


def write(result: CurveResult, folder: Path, metrics: pd.DataFrame) -> list[str]:
    """Every point (name.csv)."""
    name = result.spec.name
    result.points.to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
    return [f"{name}.csv"]


def markdown(sweep: CurveResult, result) -> list[str]:
    """The sweep's section of the study's report."""
    spec = sweep.spec
    sim = result.scenario.simulation
    if spec.kind == "passive_workspace":
        lines = [f"## Sweep `{spec.name}`: passive car at equal workspace", "",
                 f"- The car of system `{spec.system.name}` with Ks log-spaced over {spec.ks[0]:g}-{spec.ks[1]:g} N/m "
                 f"({spec.points} points) and, for each, the Cs giving an exact SWS of {spec.sws:g} m; ACC and DTL "
                 "exact in the frequency domain."]
        columns = ["Ks", "Cs", "acc", "dtl", "sws", "reason"]
    else:
        fixed = ", ".join(f"{k} = {v:g}" for k, v in spec.weights.items())
        lines = [f"## Sweep `{spec.name}`: {spec.system.controller} of `{spec.system.name}` redesigned by weight", "",
                 f"- Design `{spec.design}`: {DESIGN_TEXT[spec.design]}; {spec.vary} log-spaced over "
                 f"{spec.values[0]:g}-{spec.values[1]:g} ({spec.points} points), {fixed}"
                 + (f", q2 solved so that the system's SWS is {spec.sws:g} m." if spec.sws else "."),
                 f"- Each design's search starts from the Table 3.1 passive car's law; the filtered white-noise design "
                 f"road has alpha = {spec.alpha:g} cycles/m at V = {spec.system.road_values['V']:g} m/s.",
                 f"- Evaluated exactly where the loop is linear, else by co-simulating seed {sim.seeds[0]} "
                 f"({sim.duration:g} s after {sim.warmup:g} s) with the system's car, valve and road.",
                 f"- K2, K3, K4: the design's gains (kN/m, kNs/m); the controller's parameters (SI) are in "
                 f"`{spec.name}.csv`."]
        columns = [spec.vary, "q2", "K2", "K3", "K4", "acc", "dtl", "sws", "evaluated", "reason"]
    unstable = unstable_count(sweep.points["reason"])
    if unstable:
        lines.append(f"- {unstable} of the {len(sweep.points)} points have an unstable closed loop: infeasible, with "
                     "no criteria, and on no curve.")
    points = sweep.points[[c for c in dict.fromkeys(columns) if c in sweep.points.columns]]
    lines += ["", *table(points.rename(columns={"acc": "ACC (m/s^2)", "dtl": "DTL (kN)", "sws": "SWS (m)"}))]
    return lines


#: How each design of a weights sweep is made, for the report.
DESIGN_TEXT = {
    "active": "the limited-state law of the chapter-4 active car (eq 4.29)",
    "spring": "the limited-state law designed with the car's spring and the body-acceleration weight q3 "
              "(eqs 5.4-5.10), clipped by the damper (eq 5.12)",
    "active_minus_spring": "the limited-state active law less the car's spring (eq 5.11), clipped by the damper "
                           "(eq 5.12)",
}
