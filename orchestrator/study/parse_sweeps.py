"""The [[sweeps]] tables of a scenario (orchestrator.study.scenario.load calls parse_sweep):
each kind's keys checked against the schema, the FMUs and the scenario's systems, and
returned as the kind's spec. Every mistake is one ConfigError line, as in
orchestrator.study.scenario."""

from __future__ import annotations

import json
import math

from orchestrator.study import values as read
from orchestrator.control.models import LAWS
from orchestrator.errors import ConfigError
from orchestrator.study.scenario import (
    DESIGNS,
    RESERVED_NAMES,
    ROAD_SET_BY_STUDY,
    SCHEMA,
    SWEEP_CLAIMS,
    SWEEP_CONTROLLER_FMU,
    SWEEP_KEYS,
    SWEEP_KINDS,
    WEIGHTS,
    Claim,
    PassiveSweepSpec,
    PreviewDesignSpec,
    SweepSpec,
    SystemSpec,
    WeightSweepSpec,
    enum_name,
    enum_value,
    fmu_parameters,
    parameter_defaults,
    thesis_reference,
)
from orchestrator.study.sweeps import (
    DERIVED,
    SECTIONS as SWEEP_SECTIONS,
    SWEEP_CHECKS,
    DesignSweepSpec,
    SweepCheck,
)
from orchestrator.fmi.system import check_parameter, did_you_mean, model_description

__all__ = ["parse_sweep"]


def _claim(ctx, raw, path, laws) -> Claim:
    read.keys(ctx, raw, SCHEMA["sweeps"][0]["claims"][0], path)
    check = read.choice(ctx, read.get(ctx, raw, "check", path, what=f"one of {', '.join(SWEEP_CLAIMS)}"),
                    f"{path}.check", tuple(SWEEP_CLAIMS))
    missing = [law for law in SWEEP_CLAIMS[check] if law not in laws]
    if missing:
        raise ctx.error(f"{path}.check", check, f"compares {', '.join(SWEEP_CLAIMS[check])}: add "
                                                f"{', '.join(map(json.dumps, missing))} to the sweep's laws")
    text = read.string(ctx, read.get(ctx, raw, "text", path, what="the thesis's claim, as a sentence"), f"{path}.text")
    gap = None
    if check == "five_gain_lowest":
        gap = read.get(ctx, raw, "expected_gap", path, what="[low, high], the range (a fraction, e.g. "
                                                         "[-0.06, -0.04]) the claim puts the largest gap in")
        if (not isinstance(gap, list) or len(gap) != 2
                or any(isinstance(g, bool) or not isinstance(g, (int, float)) for g in gap) or not gap[0] < gap[1]):
            raise ctx.error(f"{path}.expected_gap", gap, "[low, high] with low < high (fractions, e.g. "
                                                         "[-0.06, -0.04] for about 5 % below) is required")
        gap = (float(gap[0]), float(gap[1]))
    elif "expected_gap" in raw:
        raise ctx.error(f"{path}.expected_gap", raw["expected_gap"], "allowed only with check = \"five_gain_lowest\"")
    return Claim(check=check, text=text, expected_gap=gap)


def parse_sweep(ctx, raw, k, names, fmu_dir, road_fmu, road, systems):
    path = f"sweeps[{k}]"
    read.keys(ctx, raw, SCHEMA["sweeps"][0], path)
    name = read.file_name(ctx, raw, path, names, "a name for the sweep (it names its plot)")
    if name in RESERVED_NAMES or name.startswith(("psd_", "fv_", "switching_")):
        raise ctx.error(f"{path}.name", name, f"taken by the report's own files ({', '.join(RESERVED_NAMES)}, "
                                              "psd_*, fv_*, switching_*)")
    if name in [n for s in systems for n in s.result_names]:
        raise ctx.error(f"{path}.name", name, "taken by a system (claims refer to both by name)")
    kind = read.choice(ctx, read.get(ctx, raw, "kind", path, what=f"one of {', '.join(SWEEP_KINDS)}"),
                   f"{path}.kind", SWEEP_KINDS)
    for key, value in raw.items():
        if key not in SWEEP_KEYS[kind]:
            raise ctx.error(f"{path}.{key}", value, f"not a key of kind = {json.dumps(kind)}; "
                                                    f"its keys: {', '.join(SWEEP_KEYS[kind])}")
    if kind == "passive_workspace":
        return _passive_sweep(ctx, raw, path, name, systems)
    if kind == "weights":
        return _weight_sweep(ctx, raw, path, name, systems)
    if kind == "preview_designs":
        return _preview_designs(ctx, raw, path, name, road_fmu, road)
    if kind in ("grid", "list", "contour"):
        return _design_sweep(ctx, raw, path, name, kind, systems, road_fmu)

    laws = read.get(ctx, raw, "laws", path, what=f"an array of control laws ({', '.join(LAWS)})")
    if not isinstance(laws, list) or not laws:
        raise ctx.error(f"{path}.laws", laws, f"a non-empty array of laws ({', '.join(map(json.dumps, LAWS))})")
    for j, law in enumerate(laws):
        read.choice(ctx, law, f"{path}.laws[{j}]", tuple(LAWS))
    if len(set(laws)) != len(laws):
        raise ctx.error(f"{path}.laws", laws, "each law at most once")

    sws = read.positive(ctx, read.get(ctx, raw, "sws", path, what="the target rms working space in m"), f"{path}.sws",
                    "a working space in m")
    q1 = read.value_range(ctx, read.get(ctx, raw, "q1", path, what="[low, high], the range of the tyre-deflection weight"),
                f"{path}.q1", "rho = 1")
    points = read.points(ctx, raw, path, 25)
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")

    road_values = {**parameter_defaults(road_fmu), **road}
    if road_values["source"] == enum_value(road_fmu, "source", "file"):
        raise ctx.error("road.source", "file", f"{path} evaluates the laws on a road spectrum: "
                                               "a measured profile has none")
    controller_fmu = fmu_dir / f"{SWEEP_CONTROLLER_FMU}.fmu"
    if not controller_fmu.exists():
        raise ConfigError(f"{ctx.file}: {path} needs {controller_fmu} (run `make fmus`)")

    claims_raw = raw.get("claims", [])
    if not isinstance(claims_raw, list):
        raise ctx.error(f"{path}.claims", claims_raw, "an array of [[sweeps.claims]] tables is required")
    claims = [_claim(ctx, c, f"{path}.claims[{j}]", laws) for j, c in enumerate(claims_raw)]
    return SweepSpec(name=name, kind=kind, laws=tuple(laws), sws=sws, q1=q1,
                     points=points, alpha=alpha, road_fmu=road_fmu, road_values=road_values,
                     controller_fmu=controller_fmu, claims=claims)


def _preview_designs(ctx, raw, path, name, road_fmu, road) -> PreviewDesignSpec:
    from orchestrator.control.preview import APPROXIMATIONS, CURVE_LAWS  # noqa: PLC0415 (preview imports this module)

    def weights(key, default):
        value = raw.get(key, list(default))
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 for v in value)):
            raise ctx.error(f"{path}.{key}", value, "[q_tyre, q_suspension], two weights > 0 (thesis units, rho = 1)")
        return float(value[0]), float(value[1])

    approximations = raw.get("pade", ["standard-4", "thesis-4"])
    if not isinstance(approximations, list) or not approximations:
        raise ctx.error(f"{path}.pade", approximations, "a non-empty array of delay approximations, e.g. "
                                                        '["standard-4", "thesis-4"]')
    for j, text in enumerate(approximations):
        read.choice(ctx, text, f"{path}.pade[{j}]", APPROXIMATIONS)
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")
    road_values = {**parameter_defaults(road_fmu), **road}
    if enum_name(road_fmu, "source", road_values["source"]) in ("file", "step"):
        raise ctx.error("road.source", enum_name(road_fmu, "source", road_values["source"]),
                        f"{path} evaluates the laws on a road spectrum: single_slope, two_slope or iso8608")
    curve_keys = [key for key in ("q_tyre", "points", "curves") if key in raw]
    if "sws" not in raw and curve_keys:
        raise ctx.error(f"{path}.{curve_keys[0]}", raw[curve_keys[0]], "goes with sws (the rear working space of "
                                                                        "the curves)")
    sws, q_tyre, points, curves = None, (1000.0, 20000.0), 6, ()
    if "sws" in raw:
        sws = read.positive(ctx, raw["sws"], f"{path}.sws", "a working space in m")
        q_tyre = read.value_range(ctx, raw.get("q_tyre", list(q_tyre)), f"{path}.q_tyre", "tyre-deflection weights, rho = 1")
        points = read.points(ctx, raw, path, points)
        curves = raw.get("curves", list(CURVE_LAWS))
        if not isinstance(curves, list) or not curves or len(set(curves)) != len(curves):
            raise ctx.error(f"{path}.curves", curves, f"a non-empty array of distinct laws ({', '.join(CURVE_LAWS)})")
        for j, law in enumerate(curves):
            read.choice(ctx, law, f"{path}.curves[{j}]", CURVE_LAWS)
    return PreviewDesignSpec(name=name, kind="preview_designs", uncorrelated=weights("uncorrelated", (4700, 300)),
                             correlated=weights("correlated", (5000, 400)), pade=tuple(approximations), alpha=alpha,
                             road_fmu=road_fmu, road_values=road_values, sws=sws, q_tyre=q_tyre, points=points,
                             curves=tuple(curves))


def _base_system(ctx, raw, path, systems, what) -> SystemSpec:
    """The system a sweep varies, named by its `system` key."""
    name = read.string(ctx, read.get(ctx, raw, "system", path, what=what), f"{path}.system")
    by_name = {s.name: s for s in systems}
    if name not in by_name:
        raise ctx.error(f"{path}.system", name, f"no such system{did_you_mean(name, by_name)}; "
                                                f"systems: {', '.join(by_name)}")
    return by_name[name]


def _passive_sweep(ctx, raw, path, name, systems) -> PassiveSweepSpec:
    base = _base_system(ctx, raw, path, systems, "the passive system whose spring is swept")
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
    base = _base_system(ctx, raw, path, systems, f"the system whose {DESIGNS[design]} controller gets the gains")
    if base.controller != DESIGNS[design]:
        raise ctx.error(f"{path}.system", base.name, f"design = {json.dumps(design)} gives gains to a "
                                                     f"{DESIGNS[design]} controller; this system's controller is "
                                                     f"{base.controller or 'none'}")
    if design == "active" and (base.vehicle_values.get("Ks") or base.vehicle_values.get("Cs")):
        raise ctx.error(f"{path}.system", base.name, "the active design model is the chapter-4 car with no "
                                                     "spring or damper: its Ks and Cs must be 0")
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


# ------------------------------------- grid, list and contour sweeps (orchestrator.study.sweeps)

#: Keys of a grid/list/contour sweep's [[sweeps.claims]] and the checks (sweeps.SWEEP_CHECKS) that take each.
DESIGN_CLAIM_KEYS = {
    "check": (), "text": (), "at": ("change", "on_contour"), "reference": ("change",), "acc": ("change",),
    "dtl": ("change",), "mode": ("change",), "ranges": ("pareto_within", "select"), "rtol": ("on_contour", "select"),
    "parameter": ("monotone", "largest_gain"), "sense": ("monotone",), "criterion": ("monotone",),
    "rule": ("select",), "curve": ("pareto_within", "select"), "thesis": ("select",), "sws": ("on_contour",),
}


def _design_sweep(ctx, raw, path, name, kind, systems, road_fmu) -> DesignSweepSpec:
    """A grid (axes, Cartesian), list (cases) or contour (axes, solve, range, sws) sweep of one system."""
    import itertools

    base = _base_system(ctx, raw, path, systems, "the system whose parameters are swept")
    if base.ends != ("",):
        raise ctx.error(f"{path}.system", base.name, "a quarter car is required (a half car has two ends' criteria)")
    design = None
    if "design" in raw:
        design = read.choice(ctx, raw["design"], f"{path}.design", tuple(DESIGNS))
        if base.controller != DESIGNS[design]:
            raise ctx.error(f"{path}.system", base.name, f"design = {json.dumps(design)} gives gains to a "
                                                         f"{DESIGNS[design]} controller; this system's controller "
                                                         f"is {base.controller or 'none'}")
        if design == "active" and (base.vehicle_values.get("Ks") or base.vehicle_values.get("Cs")):
            raise ctx.error(f"{path}.system", base.name, "the active design model is the chapter-4 car with no "
                                                         "spring or damper: its Ks and Cs must be 0")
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
    if not isinstance(parameter, str) or "." not in parameter or parameter.split(".", 1)[0] not in SWEEP_SECTIONS:
        raise ctx.error(where, parameter, f"a parameter path: {', '.join(s + '.NAME' for s in SWEEP_SECTIONS)} "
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
    read.keys(ctx, raw, DESIGN_CLAIM_KEYS, path)
    kinds = [c for c, k in SWEEP_CHECKS.items() if spec.kind in k]
    check = read.choice(ctx, read.get(ctx, raw, "check", path, what=f"one of {', '.join(kinds)}"), f"{path}.check",
                    tuple(kinds))
    for key, value in raw.items():
        if DESIGN_CLAIM_KEYS[key] and check not in DESIGN_CLAIM_KEYS[key]:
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
