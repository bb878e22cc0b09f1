"""A point of a grid, list or contour sweep evaluated: the base system with the point's
values applied (derived parameters too), its criteria exact where the system is linear,
else co-simulated, with a design redesigned first; a contour point solved for its SWS."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from orchestrator.analysis import contour, linear
from orchestrator.study.evaluate import Unusable, design_and_evaluate, evaluate, linear_model, road_psd
from orchestrator.study.kinds.common import short
from orchestrator.study.kinds.design_spec import DERIVED, SECTIONS, DesignSweepSpec
from orchestrator.study.roads import one_period
from orchestrator.study.values import Context

__all__ = ["system_at", "derived_values", "evaluate_point", "solve_point", "is_exact", "exact_batch"]


def system_at(spec: DesignSweepSpec, point: dict, scenario):
    """The base system with the point's values applied, and the design weights: (SystemSpec, weights)."""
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


def derived_values(spec: DesignSweepSpec, point: dict, scenario) -> dict:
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
    system, weights = system_at(spec, point, scenario)
    try:
        if spec.design is not None:
            design, parameters, c, how = design_and_evaluate(system, spec.design, spec.alpha, weights, scenario)
            extra = {"converged": bool(design.converged), **{f"ctrl.{k}": float(v) for k, v in parameters.items()}}
            reason = design.failure
        else:
            c, how = evaluate(system, scenario)
            extra, reason = {}, ""
    except Unusable as exc:
        raise RuntimeError(str(exc)) from None
    except linear.UnstableClosedLoop as exc:  # evaluated, and infeasible: no criteria
        return {"acc": math.nan, "dtl": math.nan, "sws": math.nan, "evaluated": "exact", "reason": str(exc)}
    return {"acc": float(c.acc), "dtl": float(c.dtl), "sws": float(c.sws), "evaluated": how, "reason": reason,
            **extra}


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
                "reason": f"no {short(spec.solve)} in [{low:g}, {high:g}] gives SWS = {target:g} m",
                "evaluations": len(evaluations)}
    row = evaluate_point(spec, {**point, spec.solve: x}, scenario)
    reason = row["reason"]
    rtol = contour.SWS_RTOL if row["evaluated"] == "exact" else contour.COSIM_SWS_RTOL
    if not reason and abs(row["sws"] / target - 1.0) > rtol:
        reason = f"SWS jumps across the target (SWS = {row['sws']:.4g} m at the root)"
    return {**row, spec.solve: x, "reason": reason, "evaluations": len(evaluations) + 1}


def is_exact(spec: DesignSweepSpec, points: list[dict], scenario) -> bool:
    """Whether every point is a linear system on a generated road with nothing redesigned."""
    if spec.design is not None or not points:
        return False
    for point in points:
        system, _ = system_at(spec, point, scenario)
        if linear_model(system) is None or road_psd(system) is None:
            return False
    return True


def exact_batch(spec: DesignSweepSpec, points: list[dict], scenario) -> tuple[np.ndarray, np.ndarray]:
    """Exact criteria (P, 3) of the points, batched by road (NaN where the closed loop is
    unstable), and the rightmost eigenvalue of each point's closed loop (P,)."""
    a = scenario.analysis
    systems = [system_at(spec, p, scenario)[0] for p in points]
    models = [linear_model(s) for s in systems]
    rightmost = contour.rightmost_eigenvalues(models)
    out = np.empty((len(points), 3))
    groups: dict = {}
    for i, s in enumerate(systems):
        road = road_psd(s)
        groups.setdefault(repr(road), (road, []))[1].append(i)
    for road, members in groups.values():
        out[members] = contour.batch_criteria([models[i] for i in members], road,
                                              [systems[i].road_values["V"] for i in members],
                                              band=a.band, weighting=a.weighting, rightmost=rightmost[members])
    return out, rightmost
