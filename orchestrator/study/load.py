"""Scenario files: read a TOML scenario, apply `--set` overrides, check every
key against the schema and the FMUs, and return plain dataclasses.

Every mistake is one ConfigError line, ``WHERE: key.path = value: what is
allowed``, where WHERE is the scenario file or ``--set`` when the value came
from an override. Key paths are written as in the file, with systems by
index: ``systems[1].parameters.Cs_rebound``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from orchestrator.analysis.spectra import DEFAULT_BAND
from orchestrator.analysis.weighting import WEIGHTINGS
from orchestrator.errors import ConfigError
from orchestrator.fmi.master import MODES
from orchestrator.fmi.system import Connection, check_parameter, did_you_mean, model_description
from orchestrator.fmi.variables import enum_name, parameter_defaults
from orchestrator.study.kinds import registry as kinds
from orchestrator.study import values as read
from orchestrator.study.fmus import FMU_DIR, ROAD_FMU, controller_connections, fmu_names, fmu_parameters, vehicle_ends
from orchestrator.study.kinds.common import CLAIM_KEYS, Scope
from orchestrator.study.overrides import PARAMETERS, apply_override, parse_override
from orchestrator.study.roads import ROAD_SET_BY_STUDY, deflection_limit, one_period, vehicle_speed, wheelbase
from orchestrator.study.spec import (
    ANALYSIS_KINDS,
    CRITERIA_OUTPUTS,
    HALF_CAR_ENDS,
    WIRINGS,
    Analysis,
    Comparison,
    ResponseClaim,
    Scenario,
    Simulation,
    SystemSpec,
    Target,
)
from orchestrator.study.thesis import THESIS_KEYS, thesis_reference

__all__ = ["load", "SCHEMA", "RESERVED_NAMES"]


CI_METHODS = ("batch_means", "seeds")

#: File names the report writes itself, so a sweep (whose name names its files) must not take them.
RESERVED_NAMES = ("metrics", "report", "timeseries", "curves", "acc_dtl")

# The schema: a dict is a table with exactly these keys, None a value, PARAMETERS
# a table of FMU parameters (its keys are checked against the FMU), a one-item
# list an array of such tables. Both validation and `--set` walk it.

SCHEMA = {
    "title": None,
    "notes": None,
    "road": PARAMETERS,
    "simulation": dict.fromkeys(("duration", "warmup", "step", "seeds", "mode")),
    "analysis": dict.fromkeys(("kind", "weighting", "band", "ci", "batches", "confidence", "signals")),
    "report": dict.fromkeys(("timeseries", "reference")),
    "systems": [{
        "name": None, "vehicle": None, "controller": None, "wiring": None, "connections": None, "unconnected": None,
        "parameters": PARAMETERS, "controller_parameters": PARAMETERS, "road": PARAMETERS,
        "thesis": dict.fromkeys(THESIS_KEYS),
    }],
    "sweeps": [{
        **dict.fromkeys(key for keys in kinds.KINDS.values() for key in keys if key != "claims"),
        "claims": [dict.fromkeys(CLAIM_KEYS)],
    }],
    "claims": [dict.fromkeys(("text", "subject", "reference", "acc", "dtl", "signals", "window", "ratio"))],
}


def _sweep(ctx, raw, k, names, scope: Scope):
    """A [[sweeps]] table: its name and kind checked here, the rest by its kind (orchestrator.study.kinds)."""
    systems = scope.systems
    path = f"sweeps[{k}]"
    read.keys(ctx, raw, SCHEMA["sweeps"][0], path)
    name = read.file_name(ctx, raw, path, names, "a name for the sweep (it names its plot)")
    if name in RESERVED_NAMES or name.startswith(("psd_", "fv_", "switching_")):
        raise ctx.error(f"{path}.name", name, f"taken by the report's own files ({', '.join(RESERVED_NAMES)}, "
                                              "psd_*, fv_*, switching_*)")
    if name in [n for s in systems for n in s.result_names]:
        raise ctx.error(f"{path}.name", name, "taken by a system (claims refer to both by name)")
    kind = read.choice(ctx, read.get(ctx, raw, "kind", path, what=f"one of {', '.join(tuple(kinds.KINDS))}"),
                   f"{path}.kind", tuple(kinds.KINDS))
    for key, value in raw.items():
        if key not in kinds.KINDS[kind]:
            raise ctx.error(f"{path}.{key}", value, f"not a key of kind = {json.dumps(kind)}; "
                                                    f"its keys: {', '.join(kinds.KINDS[kind])}")
    return kinds.module(kind).parse(ctx, raw, path, name, kind, scope)


def _simulation(ctx, raw, road_fmu) -> Simulation:
    path = "simulation"
    table = read.get(ctx, raw, path, "", what="a [simulation] table (duration, warmup, step, seeds)")
    read.keys(ctx, table, SCHEMA[path], path)

    def positive(key, what):
        value = read.number(ctx, read.get(ctx, table, key, path, what=what), f"{path}.{key}", what)
        if value <= 0:
            raise ctx.error(f"{path}.{key}", value, f"{what} is required")
        return value

    duration = positive("duration", "a duration in seconds > 0")
    step = positive("step", "a communication step in seconds > 0")
    warmup = read.number(ctx, read.get(ctx, table, "warmup", path, what="seconds discarded before the record, >= 0"),
                     f"{path}.warmup", "a number of seconds >= 0")
    if warmup < 0:
        raise ctx.error(f"{path}.warmup", warmup, "a number of seconds >= 0 is required")
    read.multiple(ctx, duration, step, f"{path}.duration", "the duration")
    read.multiple(ctx, warmup, step, f"{path}.warmup", "the warm-up")

    seeds = read.get(ctx, table, "seeds", path, what="a non-empty array of integer road seeds")
    if not isinstance(seeds, list) or not seeds:
        raise ctx.error(f"{path}.seeds", seeds, "a non-empty array of integers is required")
    for k, seed in enumerate(seeds):
        read.integer(ctx, seed, f"{path}.seeds[{k}]")
        try:
            check_parameter(model_description(road_fmu), "seed", seed)
        except ConfigError as exc:
            raise ctx.error(f"{path}.seeds[{k}]", seed, str(exc)) from None
    if len(set(seeds)) != len(seeds):
        raise ctx.error(f"{path}.seeds", seeds, "each seed at most once (a repeated seed is not an independent run)")

    mode = read.choice(ctx, table.get("mode", "ordered"), f"{path}.mode", MODES)
    return Simulation(duration, warmup, step, tuple(seeds), mode)


def _analysis(ctx, raw, sim: Simulation) -> Analysis:
    path = "analysis"
    table = raw.get(path, {})
    read.keys(ctx, table, SCHEMA[path], path)
    kind = read.choice(ctx, table.get("kind", "spectra"), f"{path}.kind", ANALYSIS_KINDS)
    if kind == "response":
        return _response_analysis(ctx, table, path)
    if "signals" in table:
        raise ctx.error(f"{path}.signals", table["signals"], 'allowed only with kind = "response"')
    weighting = read.choice(ctx, table.get("weighting", "table2.2"), f"{path}.weighting", tuple(WEIGHTINGS))

    band = table.get("band", list(DEFAULT_BAND))
    nyquist = 0.5 / sim.step
    if (not isinstance(band, list) or len(band) != 2
            or any(isinstance(b, bool) or not isinstance(b, (int, float)) for b in band)
            or not 0 < band[0] < band[1]):
        raise ctx.error(f"{path}.band", band, "[low, high] in Hz with 0 < low < high is required")
    if band[1] >= nyquist:
        raise ctx.error(f"{path}.band", band,
                        f"the upper edge must be below the Nyquist frequency {nyquist:g} Hz of step = {sim.step:g} s")

    ci = read.choice(ctx, table.get("ci", "batch_means"), f"{path}.ci", CI_METHODS)
    batches = read.integer(ctx, table.get("batches", 8), f"{path}.batches", "an integer >= 2")
    if batches < 2:
        raise ctx.error(f"{path}.batches", batches, "an integer >= 2 is required")
    confidence = read.number(ctx, table.get("confidence", 0.95), f"{path}.confidence", "a number between 0 and 1")
    if not 0 < confidence < 1:
        raise ctx.error(f"{path}.confidence", confidence, "a number between 0 and 1 (exclusive) is required")

    if ci == "seeds" and len(sim.seeds) < 2:
        raise ctx.error(f"{path}.ci", ci, "needs at least two entries in simulation.seeds; "
                                          "use \"batch_means\" for a single seed")
    if ci == "batch_means":
        # A batch much shorter than the slowest band frequency cannot resolve it.
        batch, needed = sim.duration / batches, 2.0 / band[0]
        if batch < needed:
            raise ctx.error(f"{path}.batches", batches,
                            f"each batch is {batch:g} s (simulation.duration / batches) but must span "
                            f"two periods of the band's lower edge ({needed:g} s): use fewer batches "
                            f"or a longer duration")
    return Analysis(weighting, (float(band[0]), float(band[1])), ci, batches, confidence)


def _response_analysis(ctx, table, path) -> Analysis:
    for key in ("weighting", "band", "ci", "batches", "confidence"):
        if key in table:
            raise ctx.error(f"{path}.{key}", table[key], 'not used by kind = "response" (it records time histories)')
    signals = read.get(ctx, table, "signals", path, what='the time histories to record, e.g. ["car.rear_tyre_load"]')
    if (not isinstance(signals, list) or not signals or not all(isinstance(v, str) for v in signals)
            or len(set(signals)) != len(signals)):
        raise ctx.error(f"{path}.signals", signals, 'a non-empty array of distinct "component.variable" names')
    return Analysis("table2.2", DEFAULT_BAND, "seeds", 2, 0.95, kind="response", signals=tuple(signals))


def _response_claim(ctx, raw, k, systems, analysis) -> ResponseClaim:
    path = f"claims[{k}]"
    for key in ("acc", "dtl"):
        if key in raw:
            raise ctx.error(f"{path}.{key}", raw[key], 'a response claim compares signals: give signals, window, ratio')
    text = read.string(ctx, read.get(ctx, raw, "text", path, what="the thesis's claim, as a sentence"), f"{path}.text")
    names = tuple(s.name for s in systems)
    subject, reference = (read.choice(ctx, read.get(ctx, raw, key, path, what="a system name"), f"{path}.{key}", names)
                          for key in ("subject", "reference"))
    signals = read.get(ctx, raw, "signals", path, what="an array of the analysis's signals")
    if not isinstance(signals, list) or not signals or not all(v in analysis.signals for v in signals):
        raise ctx.error(f"{path}.signals", signals, f"an array of analysis.signals ({', '.join(analysis.signals)})")
    window = read.value_range(ctx, read.get(ctx, raw, "window", path, what="[from, to] in s after the front wheel's contact"),
                    f"{path}.window", "seconds after the front wheel meets the step", positive=False)
    ratio = read.positive(ctx, read.get(ctx, raw, "ratio", path, what="the least ratio of the excursions"), f"{path}.ratio",
                      "a ratio > 0")
    return ResponseClaim(text, subject, reference, tuple(signals), window, ratio)


def _connections(ctx, spec, path):
    if not isinstance(spec, list) or not all(
            isinstance(c, list) and len(c) == 2 and all(isinstance(s, str) for s in c) for c in spec):
        raise ctx.error(path, spec, 'an array of ["component.output", "component.input"] pairs is required '
                                    "(components: road, car)")
    return [Connection(src, dst) for src, dst in spec]


def _system(ctx, raw, k, sim, fmu_dir, names, scenario_road) -> SystemSpec:
    path = f"systems[{k}]"
    read.keys(ctx, raw, SCHEMA["systems"][0], path)
    name = read.file_name(ctx, raw, path, names, "a name for the system")

    vehicle = read.string(ctx, read.get(ctx, raw, "vehicle", path, what="the vehicle FMU's name"), f"{path}.vehicle")
    available = fmu_names(fmu_dir)
    vehicles = [n for n in available if n != ROAD_FMU]
    listed = ", ".join(vehicles) or "none (run `make fmus`)"
    if vehicle == ROAD_FMU:
        raise ctx.error(f"{path}.vehicle", vehicle, f"{ROAD_FMU} is the road, set by the [road] table, not a "
                                                    f"vehicle; vehicles: {listed}")
    if vehicle not in vehicles:
        raise ctx.error(f"{path}.vehicle", vehicle, f"no such vehicle FMU in {fmu_dir}{did_you_mean(vehicle, vehicles)}; "
                                                    f"available: {listed}")
    vehicle_fmu, road_fmu = fmu_dir / f"{vehicle}.fmu", fmu_dir / f"{ROAD_FMU}.fmu"

    parameters = fmu_parameters(ctx, raw.get("parameters", {}), vehicle_fmu, f"{path}.parameters")
    controller = controller_fmu = None
    controller_parameters = {}
    if "controller" in raw:
        controller = read.string(ctx, raw["controller"], f"{path}.controller")
        if controller in (ROAD_FMU, vehicle):
            raise ctx.error(f"{path}.controller", controller, f"{controller} is the system's "
                                                              f"{'road' if controller == ROAD_FMU else 'vehicle'}, "
                                                              "not a controller")
        if controller not in available:
            raise ctx.error(f"{path}.controller", controller,
                            f"no such controller FMU in {fmu_dir}{did_you_mean(controller, vehicles)}")
        controller_fmu = fmu_dir / f"{controller}.fmu"
        controller_parameters = fmu_parameters(ctx, raw.get("controller_parameters", {}), controller_fmu,
                                                f"{path}.controller_parameters")
    elif "controller_parameters" in raw:
        raise ctx.error(f"{path}.controller_parameters", raw["controller_parameters"],
                        "allowed only with a controller")
    # Per-system road keys override the scenario's [road] table.
    road = fmu_parameters(ctx, raw.get("road", {}), road_fmu, f"{path}.road", ROAD_SET_BY_STUDY)
    road = {**scenario_road, **road}
    road_values = {**parameter_defaults(road_fmu), **road}

    adjustments = []
    source = enum_name(road_fmu, "source", road_values["source"])
    periodic = source not in ("file", "step")
    if periodic:
        road_path = f"{path}.road" if "V" in raw.get("road", {}) else "road"
        road["ds"], road["length"] = one_period(ctx, sim, road_values, road_path, adjustments)
        road_values.update(road)
    elif source == "file":
        adjustments.append("the road is a measured profile (not periodic): the record is Hann-windowed")

    if "wiring" in raw and "connections" in raw:
        raise ctx.error(f"{path}.connections", raw["connections"], "give either wiring or connections, not both")
    ends = vehicle_ends(vehicle_fmu)
    if "connections" in raw:
        connections = _connections(ctx, raw["connections"], f"{path}.connections")
        where = f"{path}.connections"
    else:
        family = "half_car" if ends == HALF_CAR_ENDS else "quarter_car"
        default = f"controlled_{family}" if controller_fmu is not None else family
        wiring = read.choice(ctx, raw.get("wiring", default), f"{path}.wiring", tuple(WIRINGS))
        if not wiring.endswith(family):
            raise ctx.error(f"{path}.wiring", wiring, f"{vehicle} is a {family.replace('_', ' ')}: use "
                                                      f"{json.dumps(family)} or {json.dumps('controlled_' + family)}")
        pairs = WIRINGS[wiring]
        if wiring.startswith("controlled_"):
            if controller_fmu is None:
                raise ctx.error(f"{path}.wiring", wiring, "needs a controller")
            pairs = pairs + controller_connections(vehicle_fmu, controller_fmu)
        connections = [Connection(src, dst) for src, dst in pairs]
        where = f"{path}.wiring"
    vehicle_values = {**parameter_defaults(vehicle_fmu), **parameters}
    if any(c.source.startswith("road.rear_") for c in connections):
        wheelbase(ctx, raw, path, vehicle_values, road, road_values, adjustments)
    if ends == HALF_CAR_ENDS and "V" in vehicle_values:
        vehicle_speed(ctx, path, parameters, vehicle_values, road_values, adjustments)
    if "deflection_limit" in vehicle_values and "deflection_limit" not in parameters:
        deflection_limit(road_fmu, road_values, source, parameters, vehicle_values, adjustments)

    thesis = thesis_reference(ctx, raw["thesis"], f"{path}.thesis") if "thesis" in raw else None
    spec = SystemSpec(name=name, vehicle=vehicle, vehicle_fmu=vehicle_fmu, road_fmu=road_fmu,
                      vehicle_parameters=parameters, road_parameters=road,
                      vehicle_values=vehicle_values, road_values=road_values,
                      connections=connections, periodic=periodic, thesis=thesis, adjustments=adjustments,
                      controller=controller, controller_fmu=controller_fmu,
                      controller_parameters=controller_parameters,
                      controller_values={**parameter_defaults(controller_fmu), **controller_parameters}
                      if controller_fmu else {}, ends=ends,
                      unconnected=frozenset(read.strings(ctx, raw.get("unconnected", []), f"{path}.unconnected")))
    # Connections and recorded outputs are checked by the master's own rules.
    system = spec.build(sim.seeds[0])
    try:
        system.check()
    except ConfigError as exc:
        raise ctx.error(where, raw.get("connections", raw.get("wiring", "quarter_car")), str(exc)) from None
    for output in CRITERIA_OUTPUTS.values() if ends == ("",) else ():
        try:
            system.variable(output)
        except ConfigError:
            raise ctx.error(f"{path}.vehicle", vehicle,
                            f"the criteria need the output {output} and {vehicle} has none") from None
    return spec


def _comparison(ctx, raw, k, systems, sweeps) -> Comparison:
    path = f"claims[{k}]"
    read.keys(ctx, raw, SCHEMA["claims"][0], path)
    text = read.string(ctx, read.get(ctx, raw, "text", path, what="the thesis's claim, as a sentence"), f"{path}.text")
    what = "a system, a sweep (sweep.law for one of several laws) or an array of systems"
    subject = _target(ctx, read.get(ctx, raw, "subject", path, what=what), f"{path}.subject", systems, sweeps)
    reference = _target(ctx, read.get(ctx, raw, "reference", path, what=what), f"{path}.reference", systems, sweeps)
    changes = {}
    for key in ("acc", "dtl"):
        if key not in raw:
            continue
        value = raw[key]
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) for v in value)
                or not value[0] < value[1]):
            raise ctx.error(f"{path}.{key}", value, "[low, high] with low < high is required: the expected change "
                                                    "as fractions, e.g. [-0.20, -0.10] for about 15 % lower "
                                                    "(inf allowed)")
        changes[key] = (float(value[0]), float(value[1]))
    if not changes:
        raise ctx.error(path, allowed="give acc and/or dtl, the expected change as [low, high] fractions")
    if "dtl" in changes and not (subject.is_point and reference.is_point):
        raise ctx.error(f"{path}.dtl", raw["dtl"], "a DTL change compares two systems; a curve is compared at "
                                                   "equal DTL (give acc only)")
    return Comparison(text=text, subject=subject, reference=reference, acc=changes.get("acc"),
                      dtl=changes.get("dtl"))


def _target(ctx, value, path, systems, sweeps) -> Target:
    names = [n for s in systems for n in s.result_names]
    if isinstance(value, list):
        if len(value) < 2 or not all(isinstance(v, str) for v in value):
            raise ctx.error(path, value, "an array of two or more system names (a curve through their points)")
        for j, item in enumerate(value):
            if item not in names:
                raise ctx.error(f"{path}[{j}]", item, f"no such system{did_you_mean(item, names)}")
        return Target(label=", ".join(value), systems=tuple(value))
    read.string(ctx, value, path, "a system or sweep name")
    if value in names:
        return Target(label=value, systems=(value,))
    sweep_name, _, curve = value.partition(".")
    by_name = {s.name: s for s in sweeps}
    if sweep_name not in by_name:
        raise ctx.error(path, value, f"no system or sweep of that name{did_you_mean(value, names + list(by_name))}; "
                                     f"systems: {', '.join(names)}; sweeps: {', '.join(by_name) or 'none'}")
    laws = by_name[sweep_name].curve_names  # every kind's spec names the curves a claim can refer to
    if curve and curve not in laws:
        raise ctx.error(path, value, f"sweep {sweep_name} has no curve {json.dumps(curve)}" +
                        (f"; its curves: {', '.join(laws)}" if laws else " (it has one: name the sweep)"))
    if not curve and len(laws) > 1:
        raise ctx.error(path, value, f"sweep {sweep_name} has one curve per law ({', '.join(laws)}): "
                                     f"name one, e.g. {sweep_name}.{laws[0]}")
    return Target(label=value, sweep=sweep_name, curve=curve or (laws[0] if laws else None))


# ------------------------------------------------------------------------ load

def load(path, overrides=(), fmu_dir: Path = FMU_DIR) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML scenario.
    overrides : sequence of str
        ``key.path=value`` strings, as given to ``--set``.
    fmu_dir : Path
        Folder holding the FMUs (``Road.fmu`` and the vehicles).

    Raises
    ------
    ConfigError
        On the first mistake, with a one-line message.
    """
    path = Path(path)
    file = str(path)
    raw = read.toml_file(path, "scenario file")

    applied = [apply_override(raw, *parse_override(text), SCHEMA) for text in overrides]
    ctx = read.Context(file, applied)

    read.keys(ctx, raw, SCHEMA, "")
    title = read.string(ctx, read.get(ctx, raw, "title", "", what="a title string"), "title")
    notes = raw.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise ctx.error("notes", notes, "an array of strings is required")

    road_fmu = fmu_dir / f"{ROAD_FMU}.fmu"
    if not road_fmu.exists():
        raise ConfigError(f"{file}: the Road FMU {road_fmu} is missing (run `make fmus`)")
    sim = _simulation(ctx, raw, road_fmu)
    analysis = _analysis(ctx, raw, sim)
    report = raw.get("report", {})
    read.keys(ctx, report, SCHEMA["report"], "report")
    timeseries = report.get("timeseries", False)
    if not isinstance(timeseries, bool):
        raise ctx.error("report.timeseries", timeseries, "true or false is required")

    road = fmu_parameters(ctx, raw.get("road", {}), road_fmu, "road", ROAD_SET_BY_STUDY)

    systems_raw = read.get(ctx, raw, "systems", "", what="at least one [[systems]] table")
    if not isinstance(systems_raw, list) or not systems_raw:
        raise ctx.error("systems", systems_raw, "at least one [[systems]] table is required")
    systems = []
    for k, entry in enumerate(systems_raw):
        systems.append(_system(ctx, entry, k, sim, fmu_dir, [n for s in systems for n in s.result_names], road))
        taken = [n for s in systems[:-1] for n in s.result_names]
        for name in systems[-1].result_names:
            if name in taken:
                raise ctx.error(f"systems[{k}].name", systems[-1].name,
                                f"its result {name} clashes with another system's (a half car's are name-front, "
                                "name-rear)")

    sweeps_raw = raw.get("sweeps", [])
    if not isinstance(sweeps_raw, list):
        raise ctx.error("sweeps", sweeps_raw, "an array of [[sweeps]] tables is required")
    sweeps, scope = [], Scope(systems=systems, road_fmu=road_fmu, road=road, fmu_dir=fmu_dir)
    for k, entry in enumerate(sweeps_raw):
        sweeps.append(_sweep(ctx, entry, k, [s.name for s in sweeps], scope))

    reference, names = report.get("reference"), [n for s in systems for n in s.result_names]
    if reference is not None and reference not in names:
        raise ctx.error("report.reference", reference, f"the name of a system is required"
                                                       f"{did_you_mean(str(reference), names)}; "
                                                       f"systems: {', '.join(names)}")
    for k, spec in enumerate(systems if analysis.kind == "response" else ()):
        system = spec.build(sim.seeds[0])
        for j, signal in enumerate(analysis.signals):
            try:
                system.variable(signal)
            except ConfigError as exc:
                raise ctx.error(f"analysis.signals[{j}]", signal, f"systems[{k}] ({spec.name}): {exc}") from None
    claims_raw = raw.get("claims", [])
    if not isinstance(claims_raw, list):
        raise ctx.error("claims", claims_raw, "an array of [[claims]] tables is required")
    claims = [_response_claim(ctx, entry, k, systems, analysis) if analysis.kind == "response" else
              _comparison(ctx, entry, k, systems, sweeps) for k, entry in enumerate(claims_raw)]
    return Scenario(path=path, title=title, notes=notes, road=road, simulation=sim, analysis=analysis,
                    timeseries=timeseries, systems=systems, overrides=list(overrides), sweeps=sweeps,
                    reference=reference, claims=claims)
