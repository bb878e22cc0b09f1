"""The [[sweeps]] tables of kind grid, list and contour: axes or cases over a system's
parameters (derived ones too), the design weights and SWS targets, and their claims,
each checked against the schema, the FMUs and the scenario's systems."""

from __future__ import annotations

import json
import math

from orchestrator.fmi.system import did_you_mean
from orchestrator.study import values as read
from orchestrator.study.fmus import fmu_parameters
from orchestrator.study.kinds.common import DESIGNS, WEIGHTS, base_system, check_design
from orchestrator.study.kinds.design_spec import CHECKS, DERIVED, SECTIONS, DesignSweepSpec, SweepCheck
from orchestrator.study.roads import ROAD_SET_BY_STUDY
from orchestrator.study.spec import SystemSpec
from orchestrator.study.thesis import thesis_reference

__all__ = ["parse", "CLAIM_KEYS"]

#: Keys of a grid/list/contour sweep's [[sweeps.claims]] and the checks (sweeps.CHECKS) that take each.
CLAIM_KEYS = {
    "check": (), "text": (), "at": ("change", "on_contour"), "reference": ("change",), "acc": ("change",),
    "dtl": ("change",), "mode": ("change",), "ranges": ("pareto_within", "select"), "rtol": ("on_contour", "select"),
    "parameter": ("monotone", "largest_gain"), "sense": ("monotone",), "criterion": ("monotone",),
    "rule": ("select",), "curve": ("pareto_within", "select"), "thesis": ("select",), "sws": ("on_contour",),
}


def parse(ctx, raw, path: str, name: str, kind: str, scope) -> DesignSweepSpec:
    """A grid (axes, Cartesian), list (cases) or contour (axes, solve, range, sws) sweep of one system."""
    import itertools

    systems = scope.systems
    base = base_system(ctx, raw, path, systems, "the system whose parameters are swept")
    if base.ends != ("",):
        raise ctx.error(f"{path}.system", base.name, "a quarter car is required (a half car has two ends' criteria)")
    design = None
    if "design" in raw:
        design = read.choice(ctx, raw["design"], f"{path}.design", tuple(DESIGNS))
        check_design(ctx, path, base, design)
    weights = {}
    if "weights" in raw:
        if design is None:
            raise ctx.error(f"{path}.weights", raw["weights"], "allowed only with a design (the weights are its)")
        table = raw["weights"]
        if not isinstance(table, dict):
            raise ctx.error(f"{path}.weights", table, f"a table of fixed design weights ({', '.join(WEIGHTS)})")
        for key, value in table.items():
            weights[key] = _design_weight(ctx, key, value, f"{path}.weights.{key}", design)
    if design is not None:
        weights = {k: v for k, v in {**WEIGHTS, **weights}.items() if k != "q3" or design == "spring"}

    if kind == "list":
        cases_raw = read.get(ctx, raw, "cases", path, what="an array of tables, each a point: { \"parameters.Ks\" = ... }")
        if not isinstance(cases_raw, list) or not cases_raw or not all(isinstance(c, dict) for c in cases_raw):
            raise ctx.error(f"{path}.cases", cases_raw, "a non-empty array of tables of parameter values is required")
        keys = list(cases_raw[0])
        cases = []
        for j, case in enumerate(cases_raw):
            if list(case) != keys or not keys:
                raise ctx.error(f"{path}.cases[{j}]", case, f"every case sets the same parameters, in the same order "
                                                            f"({', '.join(keys) or 'at least one'})")
            cases.append({p: _sweep_value(ctx, p, v, f"{path}.cases[{j}].{p}", base, design) for p, v in case.items()})
        axes = {p: tuple(c[p] for c in cases) for p in keys}
    else:
        axes_raw = read.get(ctx, raw, "axes", path, what="a table of parameters and their values, e.g. "
                                                     "axes = { \"parameters.Ks\" = [10000.0, 20000.0] }")
        if not isinstance(axes_raw, dict) or not axes_raw:
            raise ctx.error(f"{path}.axes", axes_raw, "a non-empty table: parameter path -> array of values or "
                                                      "{ from, to, points, spacing = \"log\" | \"linear\" }")
        axes = {}
        for p, spec in axes_raw.items():
            where = f"{path}.axes.{p}"
            axes[p] = tuple(_sweep_value(ctx, p, v, where, base, design) for v in _axis_values(ctx, spec, where))
        cases = [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]
    _derived_order(ctx, axes, path)

    curve = None
    if kind != "list":
        curve = raw.get("curve", next(iter(axes)))
        if curve not in axes:
            raise ctx.error(f"{path}.curve", curve, f"one of the axes ({', '.join(axes)}): the parameter along "
                                                    "each curve")
    elif "curve" in raw:
        raise ctx.error(f"{path}.curve", raw["curve"], "a list is one curve through its cases in order")
    sws_limit = None
    if "sws_limit" in raw:
        sws_limit = read.number(ctx, raw["sws_limit"], f"{path}.sws_limit", "a fraction >= 0, e.g. 0.01 for +1 %")
        if sws_limit < 0:
            raise ctx.error(f"{path}.sws_limit", raw["sws_limit"], "a fraction >= 0 is required, e.g. 0.01 for +1 %")
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")
    spec = DesignSweepSpec(name=name, kind=kind, system=base, axes=axes, cases=cases, curve=curve, design=design,
                           weights=weights, alpha=alpha, sws_limit=sws_limit)
    if kind == "contour":
        spec.solve = read.string(ctx, read.get(ctx, raw, "solve", path, what="the parameter solved for, e.g. "
                                                                      "\"parameters.d\""), f"{path}.solve")
        if spec.solve in axes:
            raise ctx.error(f"{path}.solve", spec.solve, "the solved parameter cannot also be an axis")
        low, high = read.value_range(ctx, read.get(ctx, raw, "range", path, what=f"[low, high], where {spec.solve} is searched "
                                                                     "(log scale)"), f"{path}.range",
                           f"where {spec.solve} is searched, on a log scale")
        for v in (low, high):
            _sweep_value(ctx, spec.solve, v, f"{path}.range", base, design)
        _derived_order(ctx, {**axes, spec.solve: ()}, path)
        spec.solve_range = (low, high)
        targets = read.get(ctx, raw, "sws", path, what="the target rms working space in m (or an array of them)")
        targets = targets if isinstance(targets, list) else [targets]
        if not targets:
            raise ctx.error(f"{path}.sws", targets, "a working space in m > 0 or a non-empty array of them")
        spec.targets = tuple(read.positive(ctx, t, f"{path}.sws", "a working space in m") for t in targets)
        lines = raw.get("lines", [])
        if not isinstance(lines, list):
            raise ctx.error(f"{path}.lines", lines, f"an array of values of {spec.solve} (lines of constant value)")
        spec.lines = tuple(_sweep_value(ctx, spec.solve, v, f"{path}.lines[{j}]", base, design)
                           for j, v in enumerate(lines))
    claims_raw = raw.get("claims", [])
    if not isinstance(claims_raw, list):
        raise ctx.error(f"{path}.claims", claims_raw, "an array of [[sweeps.claims]] tables is required")
    spec.claims = [_design_claim(ctx, c, f"{path}.claims[{j}]", spec) for j, c in enumerate(claims_raw)]
    return spec


def _axis_values(ctx, spec, where) -> list:
    """An axis: an array of values, or { from, to, points, spacing }."""
    if isinstance(spec, list):
        if not spec:
            raise ctx.error(where, spec, "a non-empty array of values is required")
        if len({json.dumps(v) for v in spec}) != len(spec):
            raise ctx.error(where, spec, "each value at most once")
        return spec
    if not isinstance(spec, dict):
        raise ctx.error(where, spec, "an array of values or { from, to, points, spacing = \"log\" | \"linear\" }")
    read.keys(ctx, spec, ("from", "to", "points", "spacing"), where)
    spacing = read.choice(ctx, spec.get("spacing", "log"), f"{where}.spacing", ("log", "linear"))
    start = read.number(ctx, read.get(ctx, spec, "from", where, what="the first value"), f"{where}.from")
    stop = read.number(ctx, read.get(ctx, spec, "to", where, what="the last value"), f"{where}.to")
    points = read.points(ctx, spec, where, None) if "points" in spec else read.get(ctx, spec, "points", where,
                                                                          what="the number of values, >= 2")
    if start == stop or (spacing == "log" and (start <= 0 or stop <= 0)):
        raise ctx.error(where, spec, "from != to, both > 0 for spacing = \"log\"")
    import numpy as np
    values = np.geomspace(start, stop, points) if spacing == "log" else np.linspace(start, stop, points)
    return [float(v) for v in values]


def _design_weight(ctx, key, value, where, design) -> float:
    if key not in WEIGHTS:
        raise ctx.error(where, value, f"unknown weight{did_you_mean(key, WEIGHTS)}; weights: {', '.join(WEIGHTS)}")
    value = read.number(ctx, value, where, "a weight >= 0 (rho > 0)")
    if value < 0 or (key == "rho" and value == 0):
        raise ctx.error(where, value, "a weight >= 0 is required" if key != "rho" else "rho > 0 is required")
    if key == "q3" and design != "spring" and value != 0:
        raise ctx.error(where, value, "the body-acceleration weight q3 belongs to design = \"spring\" only")
    return value


def _sweep_value(ctx, parameter, value, where, base: SystemSpec, design):
    """One value of a swept parameter, checked against what it sets (the FMU's bounds, a weight's rule)."""
    if not isinstance(parameter, str) or "." not in parameter or parameter.split(".", 1)[0] not in SECTIONS:
        raise ctx.error(where, parameter, f"a parameter path: {', '.join(s + '.NAME' for s in SECTIONS)} "
                                          f"or one of {', '.join(DERIVED)}")
    section, key = parameter.split(".", 1)
    if section == "controller_parameters" and base.controller_fmu is None:
        raise ctx.error(where, parameter, f"system {base.name} has no controller")
    if parameter in DERIVED:
        needs = {"parameters.d": (base.vehicle_values, ("Ks", "Mb", "Cs"), base.vehicle),
                 "controller_parameters.soft_ratio": (base.controller_values, ("C_soft", "C_hard"), base.controller)}
        values, names, fmu = needs[parameter]
        if not all(n in values for n in names):
            raise ctx.error(where, parameter, f"{DERIVED[parameter]}: system {base.name} ({fmu}) has no "
                                              f"{' / '.join(names)}")
        number = read.positive(ctx, value, where, f"{key} (sets {DERIVED[parameter].split(' (')[0]})")
        if parameter == "controller_parameters.soft_ratio" and number > 1:
            raise ctx.error(where, value, "a ratio C_soft / C_hard in (0, 1] is required")
        return number
    if section == "weights":
        if design is None:
            raise ctx.error(where, parameter, "a design weight needs the sweep's design (e.g. design = \"spring\")")
        return _design_weight(ctx, key, value, where, design)
    fmu = {"parameters": base.vehicle_fmu, "controller_parameters": base.controller_fmu,
           "road": base.road_fmu}[section]
    if fmu is None:
        raise ctx.error(where, parameter, f"system {base.name} has no controller")
    if section == "road" and key in ROAD_SET_BY_STUDY:
        raise ctx.error(where, parameter, f"not allowed here: {ROAD_SET_BY_STUDY[key]}")
    checked = fmu_parameters(ctx, {key: value}, fmu, where.rsplit(".", 1)[0] if where.endswith(key) else where)
    return checked[key]


def _derived_order(ctx, paths, where):
    """A derived parameter and what it sets cannot both be swept (which would win?)."""
    sets = {"parameters.d": "parameters.Cs", "controller_parameters.soft_ratio": "controller_parameters.C_soft"}
    for derived, target in sets.items():
        if derived in paths and target in paths:
            raise ctx.error(where, list(paths), f"{derived} sets {target}: sweep one of them, not both")


def _design_claim(ctx, raw, path, spec: DesignSweepSpec) -> SweepCheck:
    read.keys(ctx, raw, CLAIM_KEYS, path)
    kinds = [c for c, k in CHECKS.items() if spec.kind in k]
    check = read.choice(ctx, read.get(ctx, raw, "check", path, what=f"one of {', '.join(kinds)}"), f"{path}.check",
                    tuple(kinds))
    for key, value in raw.items():
        if CLAIM_KEYS[key] and check not in CLAIM_KEYS[key]:
            raise ctx.error(f"{path}.{key}", value, f"not a key of check = {json.dumps(check)}")
    text = read.string(ctx, read.get(ctx, raw, "text", path, what="the thesis's claim, as a sentence"), f"{path}.text")
    known = list(spec.axes) + ([spec.solve] if spec.solve else [])

    def path_of(value, where):
        if value not in known:
            raise ctx.error(where, value, f"one of the sweep's parameters ({', '.join(known)})")
        return value

    def point(key, required=True):
        table = raw.get(key) if not required else read.get(ctx, raw, key, path, what="a table of parameter values")
        if table is None:
            return {}
        if not isinstance(table, dict) or not table:
            raise ctx.error(f"{path}.{key}", table, "a non-empty table: parameter path -> value")
        return {path_of(p, f"{path}.{key}.{p}"): read.number(ctx, v, f"{path}.{key}.{p}") for p, v in table.items()}

    def change(key):
        if key not in raw:
            return None
        value = raw[key]
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) for v in value)
                or not value[0] < value[1]):
            raise ctx.error(f"{path}.{key}", value, "[low, high] with low < high: the expected relative change, "
                                                    "e.g. [-0.22, -0.12] (inf allowed)")
        return (float(value[0]), float(value[1]))

    def rtol():
        return read.positive(ctx, read.get(ctx, raw, "rtol", path, what="the allowed relative difference, e.g. 0.02"),
                         f"{path}.rtol", "a relative tolerance")

    def curve():
        if "curve" not in raw:
            return None
        names = spec.curve_names
        if raw["curve"] not in names:
            raise ctx.error(f"{path}.curve", raw["curve"], f"one of the sweep's curves ({', '.join(names)})"
                            if names else "the sweep has one curve: leave curve out")
        return raw["curve"]

    def ranges():
        table = raw.get("ranges", {})
        if not isinstance(table, dict):
            raise ctx.error(f"{path}.ranges", table, "a table: parameter path -> [low, high]")
        return {path_of(p, f"{path}.ranges.{p}"): read.value_range(ctx, r, f"{path}.ranges.{p}", "the parameter's range",
                                                         positive=False) for p, r in table.items()}

    claim = {"check": check, "text": text}
    if check == "change":
        claim.update(at=point("at"), reference=point("reference"), acc=change("acc"), dtl=change("dtl"),
                     mode=read.choice(ctx, raw.get("mode", "all"), f"{path}.mode", ("all", "any")))
        if claim["acc"] is None and claim["dtl"] is None:
            raise ctx.error(path, allowed="give acc and/or dtl, the expected change as [low, high] fractions")
    elif check in ("monotone", "largest_gain"):
        claim["parameter"] = path_of(read.get(ctx, raw, "parameter", path, what="one of the sweep's parameters"),
                                     f"{path}.parameter")
        if check == "monotone":
            claim["sense"] = read.choice(ctx, raw.get("sense", "increasing"), f"{path}.sense", ("increasing", "decreasing"))
            claim["criterion"] = read.choice(ctx, raw.get("criterion", "acc"), f"{path}.criterion", ("acc", "dtl", "sws"))
        elif claim["parameter"] not in spec.label_paths:
            raise ctx.error(f"{path}.parameter", claim["parameter"], f"one of the parameters that name the curves "
                                                                     f"({', '.join(spec.label_paths) or 'none'})")
    elif check == "pareto_within":
        claim.update(ranges=ranges(), curve=curve())
        if not claim["ranges"]:
            raise ctx.error(f"{path}.ranges", allowed="missing; required: parameter path -> [low, high]")
    elif check == "on_contour":
        claim.update(at=point("at"), rtol=rtol())
        missing = [p for p in known if p not in claim["at"]]
        if missing:
            raise ctx.error(f"{path}.at", raw["at"], f"a whole design: give {', '.join(missing)} too")
        if "sws" in raw:
            claim["target"] = read.positive(ctx, raw["sws"], f"{path}.sws", "a working space in m")
            if claim["target"] not in spec.targets:
                raise ctx.error(f"{path}.sws", raw["sws"], f"one of the sweep's targets ({', '.join(map(str, spec.targets))})")
    elif check == "select":
        claim.update(rule=read.choice(ctx, raw.get("rule", "least_acc"), f"{path}.rule", ("least_acc", "least_dtl")),
                     ranges=ranges(), curve=curve(), rtol=rtol())
        if claim["curve"] is None and spec.curve_names:
            raise ctx.error(f"{path}.curve", allowed=f"missing; required: one of the sweep's curves "
                                                     f"({', '.join(spec.curve_names)})")
        thesis = thesis_reference(ctx, read.get(ctx, raw, "thesis", path, what="a thesis_tables.toml key or { ACC, DTL, source }"),
                         f"{path}.thesis")
        claim["thesis"] = {**thesis.values, "source": thesis.source}
    return SweepCheck(**claim)
