"""Build one FMI 2.0 FMU (Co-Simulation and Model Exchange in one archive) from a model folder.

A model folder holds `variables.toml` (the declarative variable table) and
`model.c` (the physics). A declaration several models share is written once, in
a common table models/common/<table>.toml that the model's table includes (see
"includes" below). From the table this script generates the C variable table
(`variables.h`), the amalgamated translation unit (`fmu.c`) and
`modelDescription.xml` (with lxml), compiles the binary with gcc and packs the
FMU with its sources, so `fmpy compile` can rebuild it.

An output (or local) may carry `limit = "<parameter>"`: after every
communication step the runtime fails the step when |value| exceeds that Real
parameter (fmu_check_limits, models/runtime), so a diverging response stops
inside the FMU, in every importer.

`model.may_rest` names the last states, which the model's states_rest hook may
say rest for the current parameters (their derivatives are then +0.0): a step
integrates only the others (FMU_N_MOVING_STATES of them).

Each variable's `depends` (an output's inputs) also tells the runtime which
outputs setting an input outdates (FmuVariable.inputs): it must be complete.

The continuous states (`model.states`) are exposed for Model Exchange without
being declared twice: each state `s` becomes a local Real variable `s` (value
reference STATE_VR + k) and its derivative a local `der(s)` (DERIVATIVE_VR + k)
with the standard's `derivative` attribute, appended after the declared
variables so their indices and C slots do not move; the runtime fills both
from the states and the derivatives hook. `model.event_indicators` names the
model's state-event indicators (C enum Z_<name>), their count being
numberOfEventIndicators.

Every Enumeration variable also appears as an Integer alias `<name>_code` (same
value reference, listed after all declared variables, so the declared ones keep
their indices): FMI 2.0 makes Integer and Enumeration one base type for value
references, and importers that skip Enumerations (libcosim, ecos) can set or read
the alias with fmi2SetInteger/fmi2GetInteger. Nothing is declared twice: the
alias is derived here from the enumeration's declaration.

    python models/fmu_build.py models/QuarterCarPassive --out fmus
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tomllib
import uuid
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from lxml import etree

RUNTIME = Path(__file__).resolve().parent / "runtime"
# fmu_runtime.c includes its parts, fmu_model.h is the contract with the model: ship them all
RUNTIME_SOURCES = sorted(p.name for p in RUNTIME.glob("*.[ch]"))
# -O3: faster stepping, results bit-identical to -O2 (no -ffast-math, no -march: no FMA contraction on x86-64;
# tests/test_native_core.py and the scenario comparisons check the bits)
CFLAGS = ["-std=c99", "-O3", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"]
GUID_NAMESPACE = uuid.UUID("8a1f4c52-6e0b-4d55-9a43-3c1d2b7e9f10")
LOG_CATEGORIES = {
    "logStatusError": "Errors: refused calls, bad parameters, failed steps",
    "logStatusWarning": "Warnings",
    "logStatusDiscard": "Status queries that have no answer",
    "logCalls": "A trace of every FMI call (only with debug logging on)",
}

# SI units used at the interfaces: base-unit exponents and the display unit
# the thesis reports in (display value = factor * value).
UNITS = {
    "kg": ({"kg": 1}, ("t", 1e-3)),
    "m": ({"m": 1}, None),
    "s": ({"s": 1}, None),
    "m/s": ({"m": 1, "s": -1}, None),
    "m/s2": ({"m": 1, "s": -2}, None),
    "N": ({"kg": 1, "m": 1, "s": -2}, ("kN", 1e-3)),
    "N/m": ({"kg": 1, "s": -2}, ("kN/m", 1e-3)),
    "N.s/m": ({"kg": 1, "s": -1}, ("kNs/m", 1e-3)),
    "1/m": ({"m": -1}, None),
    "m3": ({"m": 3}, None),
    "Hz": ({"s": -1}, None),
    "kg.m2": ({"kg": 1, "m": 2}, ("t.m2", 1e-3)),
    "rad": ({"rad": 1}, None),
    "rad/s2": ({"rad": 1, "s": -2}, None),
}

BASIC_TYPES = {"Real", "Integer", "Boolean", "String"}
CAUSALITIES = {"parameter", "calculatedParameter", "input", "output", "local"}
VARIABILITIES = {"constant", "fixed", "tunable", "discrete", "continuous"}
VARIABLE_KEYS = {"name", "vr", "type", "causality", "variability", "start", "unit", "min", "max",
                 "description", "depends", "limit"}
MODEL_KEYS = {"name", "description", "states", "discrete", "event_indicators", "can_interpolate_inputs",
              "max_output_derivative_order", "sources", "experiment", "may_rest"}
C_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# Value references of the generated state and derivative variables (state k: STATE_VR + k);
# a declared variable's vr stays below STATE_VR.
STATE_VR, DERIVATIVE_VR = 1000, 2000
# Part of the GUID: the interfaces the archive's description and binary offer.
INTERFACES = ["CoSimulation", "ModelExchange"]


class TableError(Exception):
    """A mistake in a variables.toml: one line naming the file, the key and what is allowed."""


@dataclass
class Variable:
    name: str
    vr: int
    type: str            # Real, Integer, Boolean, String, or an enumeration type name
    causality: str
    variability: str
    start: object
    unit: str | None
    min: float | None
    max: float | None
    description: str
    depends: list[str]
    limit: str | None = None  # a Real parameter bounding |value| after every step (fmu_check_limits)
    derivative_of: str | None = None  # a generated der(s): the name of the state variable s
    c_name: str = ""     # its name in the C enums (R_<c_name>): the name, or state_s / der_s when generated
    index: int = 0       # 1-based position in ModelVariables
    slot: int = 0        # index in the C array of its basic type

    @property
    def basic_type(self) -> str:
        return self.type if self.type in BASIC_TYPES else "Integer"

    @property
    def initial(self) -> str | None:
        if self.causality in ("parameter",):
            return "exact"
        if self.causality in ("output", "local", "calculatedParameter"):
            return "calculated"
        return None


@dataclass
class Model:
    name: str
    description: str
    folder: Path
    states: list[str]
    may_rest: list[str]              # the last states, which the states_rest hook may say rest
    discrete: list[str]
    event_indicators: list[str]
    can_interpolate_inputs: bool
    max_output_derivative_order: int
    sources: list[str]
    experiment: dict
    types: dict                      # enumeration name -> {description, items}
    variables: list[Variable] = field(default_factory=list)
    guid: str = ""


def _require(cond: bool, where: str, message: str) -> None:
    if not cond:
        raise TableError(f"{where}: {message}")


def _read_toml(path: Path, missing: str) -> dict:
    """A TOML file's data; `missing` is the whole error message when there is no such file."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TableError(missing) from None
    except tomllib.TOMLDecodeError as exc:
        raise TableError(f"{path}: not valid TOML: {exc}") from None


def load_model(folder: Path) -> Model:
    """Read and check a model's variables.toml, with the common tables it includes."""
    path = folder / "variables.toml"
    data = _read_toml(path, f"{path}: file not found (every model folder needs a variables.toml)")
    where = str(path)
    _require(set(data) <= {"model", "types", "variables"}, where,
             f"unknown top-level key(s) {sorted(set(data) - {'model', 'types', 'variables'})}; "
             "allowed: model, types, variables")
    head = data.get("model", {})
    _require(set(head) <= MODEL_KEYS, where, f"model: unknown key(s) {sorted(set(head) - MODEL_KEYS)}; "
             f"allowed: {', '.join(sorted(MODEL_KEYS))}")
    _require(isinstance(head.get("name"), str) and C_NAME.match(head["name"]), where,
             "model.name must be a C identifier")
    _require(head["name"] == folder.name, where,
             f"model.name = '{head['name']}' must equal the folder name '{folder.name}'")
    declarations, types = resolve_includes(data, where, folder.parent / "common")
    model = Model(
        name=head["name"],
        description=head.get("description", ""),
        folder=folder,
        states=list(head.get("states", [])),
        may_rest=list(head.get("may_rest", [])),
        discrete=list(head.get("discrete", [])),
        event_indicators=list(head.get("event_indicators", [])),
        can_interpolate_inputs=bool(head.get("can_interpolate_inputs", False)),
        max_output_derivative_order=int(head.get("max_output_derivative_order", 0)),
        sources=list(head.get("sources", [])),
        experiment=dict(head.get("experiment", {})),
        types={tname: t for tname, (t, _) in types.items()},
    )
    for name in model.states + model.discrete + model.event_indicators:
        _require(isinstance(name, str) and bool(C_NAME.match(name)), where,
                 f"model.states/discrete/event_indicators: '{name}' must be a C identifier")
    _require(not model.may_rest or model.states[len(model.states) - len(model.may_rest):] == model.may_rest, where,
             f"model.may_rest = {model.may_rest} must be the last states of model.states, in their order")
    for tname, (t, declared_in) in types.items():
        _require(C_NAME.match(tname) is not None and tname not in BASIC_TYPES, declared_in,
                 f"types.{tname}: the name must be a C identifier other than a basic type")
        items = t.get("items", [])
        _require(len(items) > 0, declared_in, f"types.{tname}.items must list at least one item")
        for item in items:
            _require(set(item) <= {"name", "value", "description"} and C_NAME.match(str(item.get("name", ""))) is not None
                     and isinstance(item.get("value"), int), declared_in,
                     f"types.{tname}.items: each item needs a C-identifier name and an integer value")
    _parse_variables(model, declarations, where)
    # The GUID hashes the table as if every include were written out where it stands: moving a
    # declaration into a common table keeps it, editing the declaration there changes it.
    resolved = dict(data)
    if "variables" in data:
        resolved["variables"] = [d.row for d in declarations]
    if model.types:
        resolved["types"] = model.types
    resolved["interfaces"] = INTERFACES
    model.guid = "{" + str(uuid.uuid5(GUID_NAMESPACE, json.dumps(resolved, sort_keys=True))) + "}"
    return model


# ---------------------------------------------------------------- includes
# A declaration shared by several models lives once in a common table,
# models/common/<table>.toml (keys `types` and `variables`, as in a model's table).
# A model takes it with an include row in its own [[variables]] list:
#
#     [[variables]]
#     from = "half_car"
#     include = ["Mb", "Ib"]
#
# The named declarations replace the include row where it stands, in the listed
# order, so a model's variable order (and with it the ModelVariables index and
# the C slot of each variable) is what it reads in its own table. An enumeration
# type comes along with the first included variable of that type, after the
# model's own types. A common table may include from another one.

COMMON_KEYS = {"types", "variables"}
INCLUDE_KEYS = {"from", "include"}


@dataclass
class Declaration:
    """One variable row and where it is written, for error messages."""
    row: dict
    where: str           # the file declaring it
    at: str              # its place in that file, e.g. variables[3]
    via: str = ""        # the include row that brought it into the model, if one did


def _place(d: Declaration) -> str:
    return f"{d.where} {d.at}" + (f" (included by {d.via})" if d.via else "")


def resolve_includes(data: dict, where: str, common: Path,
                     chain: tuple[str, ...] = ()) -> tuple[list[Declaration], dict[str, tuple[dict, str]]]:
    """A table's declarations with every include row resolved, and its enumeration types
    (name -> (definition, the file declaring it)). `chain` lists the common tables being
    resolved, to refuse a cycle."""
    types = {tname: (t, where) for tname, t in data.get("types", {}).items()}
    declarations = []
    for k, row in enumerate(data.get("variables", [])):
        at = f"variables[{k}]"
        if not INCLUDE_KEYS & set(row):
            declarations.append(Declaration(row, where, at))
            continue
        for d, typed in _included(row, where, at, common, chain):
            declarations.append(d)
            if typed is not None:
                tname = d.row["type"]
                known = types.setdefault(tname, typed)
                _require(known[1] == typed[1], where, f"{at}: the type '{tname}' of '{d.row['name']}' is declared "
                         f"in both {known[1]} and {typed[1]}")
    return declarations, types


def _included(row: dict, where: str, at: str, common: Path,
              chain: tuple[str, ...]) -> list[tuple[Declaration, tuple[dict, str] | None]]:
    """The declarations an include row names, each with its enumeration type (None for a basic type)."""
    _require(set(row) == INCLUDE_KEYS, where, f"{at}: an include row has exactly the keys 'from' (a table in "
             f"{common}) and 'include' (the names to take from it), not {sorted(set(row))}")
    source, names = row["from"], row["include"]
    _require(isinstance(source, str) and C_NAME.match(source) is not None, where,
             f"{at}.from must name a table in {common}, e.g. 'half_car' for half_car.toml")
    _require(isinstance(names, list) and len(names) > 0 and all(isinstance(n, str) for n in names), where,
             f"{at}.include must list the names of the variables to take from '{source}'")
    _require(source not in chain, where, f"{at}.from = '{source}' closes an include cycle: "
             + " -> ".join(chain + (source,)))
    path = common / f"{source}.toml"
    data = _read_toml(path, f"{where}: {at}.from = '{source}': there is no common table {path}")
    _require(set(data) <= COMMON_KEYS, str(path), f"unknown top-level key(s) {sorted(set(data) - COMMON_KEYS)}; "
             "allowed in a common table: types, variables")
    declarations, types = resolve_includes(data, str(path), common, chain + (source,))
    by_name = {}
    for d in declarations:
        name = d.row.get("name")
        if name in by_name:
            raise TableError(f"{path}: variable '{name}' is declared twice: {_place(by_name[name])} and {_place(d)}")
        by_name[name] = d
    for name in names:
        _require(name in by_name, where, f"{at}.include names '{name}', which {path} does not declare")
    return [(replace(by_name[name], via=f"{where} {at}"), types.get(by_name[name].row.get("type")))
            for name in names]


def _parse_variables(model: Model, declarations: list[Declaration], table: str) -> None:
    """Check each declaration against the file that declares it, then the table as a whole."""
    first_with_name, first_with_vr = {}, {}
    slots = {t: 0 for t in BASIC_TYPES}
    for d in declarations:
        row, where, at = d.row, d.where, d.at
        _require(set(row) <= VARIABLE_KEYS, where,
                 f"{at}: unknown key(s) {sorted(set(row) - VARIABLE_KEYS)}; allowed: {', '.join(sorted(VARIABLE_KEYS))}")
        name = row.get("name")
        _require(isinstance(name, str) and C_NAME.match(name) is not None, where, f"{at}.name must be a C identifier")
        at = f"{d.at} ('{name}')"
        if name in first_with_name:
            raise TableError(f"{table}: variable '{name}' is declared twice: {_place(first_with_name[name])} "
                             f"and {_place(d)}")
        vr = row.get("vr")
        _require(isinstance(vr, int) and 0 <= vr < STATE_VR, where,
                 f"{at}.vr must be an integer in 0..{STATE_VR - 1} (the states' variables take {STATE_VR} on)")
        if vr in first_with_vr:
            raise TableError(f"{table}: variable '{name}': vr = {vr} is already used by {_place(first_with_vr[vr])}")
        vtype = row.get("type", "Real")
        _require(vtype in BASIC_TYPES or vtype in model.types, where,
                 f"{at}.type = '{vtype}' is not one of {sorted(BASIC_TYPES | set(model.types))}")
        causality = row.get("causality")
        _require(causality in CAUSALITIES, where, f"{at}.causality = '{causality}' is not one of {sorted(CAUSALITIES)}")
        continuous = vtype == "Real"
        default_variability = {"parameter": "fixed", "calculatedParameter": "fixed"}.get(
            causality, "continuous" if continuous else "discrete")
        variability = row.get("variability", default_variability)
        _require(variability in VARIABILITIES, where,
                 f"{at}.variability = '{variability}' is not one of {sorted(VARIABILITIES)}")
        _require(variability != "continuous" or continuous, where, f"{at}: only Real variables can be continuous")
        if causality in ("parameter", "calculatedParameter"):
            _require(variability in ("fixed", "tunable"), where, f"{at}: a parameter must be fixed or tunable")
        needs_start = causality in ("parameter", "input")
        _require(needs_start == ("start" in row), where,
                 f"{at}.start is {'required' if needs_start else 'not allowed'} for causality '{causality}'")
        unit = row.get("unit")
        _require(unit is None or (vtype == "Real" and unit in UNITS), where,
                 f"{at}.unit = '{unit}' is not one of {sorted(UNITS)} (Real variables only)")
        for bound in ("min", "max"):
            _require(bound not in row or (vtype in ("Real", "Integer") and isinstance(row[bound], (int, float))),
                     where, f"{at}.{bound} must be a number (Real and Integer only)")
        depends = list(row.get("depends", []))
        _require(not depends or causality == "output", where, f"{at}.depends is only for outputs")
        lo, hi = row.get("min"), row.get("max")
        if vtype in model.types:
            values = [item["value"] for item in model.types[vtype]["items"]]
            lo, hi = min(values), max(values)
        start = row.get("start")
        if start is not None:
            if vtype == "Real":
                _require(isinstance(start, (int, float)) and not isinstance(start, bool), where, f"{at}.start must be a number")
            elif vtype == "Boolean":
                _require(isinstance(start, bool), where, f"{at}.start must be true or false")
            elif vtype == "String":
                _require(isinstance(start, str), where, f"{at}.start must be a string")
            else:
                _require(isinstance(start, int) and not isinstance(start, bool), where, f"{at}.start must be an integer")
            if isinstance(start, (int, float)) and not isinstance(start, bool):
                _require((lo is None or start >= lo) and (hi is None or start <= hi), where,
                         f"{at}.start = {start} is outside [{lo}, {hi}]")
        limit = row.get("limit")
        _require(limit is None or (isinstance(limit, str) and vtype == "Real" and causality in ("output", "local")),
                 where, f"{at}.limit must name a parameter, and is only for Real outputs and locals")
        var = Variable(name=name, vr=vr, type=vtype, causality=causality, variability=variability, start=start,
                       unit=unit, min=lo, max=hi, description=row.get("description", ""), depends=depends,
                       limit=limit, c_name=name)
        var.index = len(model.variables) + 1
        var.slot = slots[var.basic_type]
        slots[var.basic_type] += 1
        first_with_name[name] = first_with_vr[vr] = d
        model.variables.append(var)
    by_name = {v.name: v for v in model.variables}
    for v in model.variables:
        for dep in v.depends:
            _require(dep in by_name and by_name[dep].causality == "input", table,
                     f"variable '{v.name}': depends names '{dep}', which is not an input")
        if v.limit is not None:
            bound = by_name.get(v.limit)
            _require(bound is not None and bound.type == "Real" and bound.causality == "parameter"
                     and bound.min is not None and bound.min > 0, table,
                     f"variable '{v.name}': limit names '{v.limit}', which is not a Real parameter with min > 0")
    for alias, v in integer_aliases(model):
        _require(alias not in by_name, table, f"variable '{alias}' takes the name of the Integer alias of "
                 f"the enumeration '{v.name}' (see integer_aliases); rename it")
    if model.states:
        step = by_name.get("integrator_step")
        _require(step is not None and step.type == "Real" and step.causality == "parameter", table,
                 "a model with states needs a Real parameter 'integrator_step'")
    _add_state_variables(model, by_name, table, slots)


def _add_state_variables(model: Model, by_name: dict, table: str, slots: dict) -> None:
    """Each continuous state and its derivative as local Reals after the declared variables."""
    generated = []
    for k, s in enumerate(model.states):
        _require(s not in by_name, table, f"model.states: '{s}' is also a declared variable's name; "
                 "a state's variable takes the state's name")
        generated.append(Variable(name=s, vr=STATE_VR + k, type="Real", causality="local",
                                  variability="continuous", start=None, unit=None, min=None, max=None,
                                  description=f"Continuous state {s} (Model Exchange)", depends=[]))
    for k, s in enumerate(model.states):
        generated.append(Variable(name=f"der({s})", vr=DERIVATIVE_VR + k, type="Real", causality="local",
                                  variability="continuous", start=None, unit=None, min=None, max=None,
                                  description=f"Time derivative of the state {s}", depends=[], derivative_of=s))
    for var in generated:
        var.c_name = f"der_{var.derivative_of}" if var.derivative_of else f"state_{var.name}"
        _require(var.c_name not in by_name, table, f"variable '{var.c_name}' has the C name of the generated "
                 f"variable '{var.name}'; rename it")
        var.index = len(model.variables) + 1
        var.slot = slots["Real"]
        slots["Real"] += 1
        model.variables.append(var)


#: What an enumeration's Integer alias is called: `<variable name><ALIAS_SUFFIX>`.
ALIAS_SUFFIX = "_code"


def integer_aliases(model: Model) -> list[tuple[str, Variable]]:
    """(alias name, its enumeration variable) for every Enumeration variable, in table order."""
    return [(v.name + ALIAS_SUFFIX, v) for v in model.variables if v.type not in BASIC_TYPES]


def _alias_description(model: Model, v: Variable) -> str:
    items = ", ".join(f"{item['value']} = {item['name']}" for item in model.types[v.type]["items"])
    return f"{v.name} as an Integer, for importers without Enumeration support: {items}"


# ---------------------------------------------------------------- C code

C_TYPE = {"Real": "FMU_REAL", "Integer": "FMU_INTEGER", "Boolean": "FMU_BOOLEAN", "String": "FMU_STRING"}
C_CAUSALITY = {"parameter": "FMU_PARAMETER", "calculatedParameter": "FMU_CALCULATED_PARAMETER",
               "input": "FMU_INPUT", "output": "FMU_OUTPUT", "local": "FMU_LOCAL"}
C_VARIABILITY = {"constant": "FMU_CONSTANT", "fixed": "FMU_FIXED", "tunable": "FMU_TUNABLE",
                 "discrete": "FMU_DISCRETE", "continuous": "FMU_CONTINUOUS"}
SLOT_PREFIX = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}


def _c_double(value) -> str:
    return repr(float(value)) if value is not None else "0.0"


def _c_string(text: str) -> str:
    return json.dumps(text)  # a JSON string literal is a valid C string literal for our ASCII names


def variables_header(model: Model) -> str:
    out = [f"/* Generated from {model.name}/variables.toml by fmu_build.py: do not edit. */",
           "#ifndef VARIABLES_H", "#define VARIABLES_H", '#include "fmu_model.h"', ""]
    for basic in ("Real", "Integer", "Boolean", "String"):
        members = [f"{SLOT_PREFIX[basic]}_{v.c_name} = {v.slot}" for v in model.variables if v.basic_type == basic]
        out.append("enum { " + ", ".join(members + [f"FMU_N_{basic.upper()} = {len(members)}"]) + " };")
    out.append("enum { " + ", ".join([f"X_{s} = {k}" for k, s in enumerate(model.states)]
                                    + [f"FMU_N_STATES = {len(model.states)}",
                                       f"FMU_N_MOVING_STATES = {len(model.states) - len(model.may_rest)}"]) + " };")
    out.append("enum { " + ", ".join([f"D_{s} = {k}" for k, s in enumerate(model.discrete)]
                                    + [f"FMU_N_DISCRETE = {len(model.discrete)}"]) + " };")
    out.append("enum { " + ", ".join([f"Z_{s} = {k}" for k, s in enumerate(model.event_indicators)]
                                    + [f"FMU_N_EVENT_INDICATORS = {len(model.event_indicators)}"]) + " };")
    for tname, t in model.types.items():
        out.append("enum { " + ", ".join(f"{tname}_{item['name']} = {item['value']}" for item in t["items"]) + " };")
    out += ["", "static const FmuVariable FMU_VARIABLES[] = {"]
    masks = input_masks(model)
    for v in model.variables:
        start = v.start if v.basic_type != "String" else None
        if isinstance(start, bool):
            start = float(start)
        text = _c_string(v.start) if v.basic_type == "String" and v.start is not None else "NULL"
        out.append(f"    {{{_c_string(v.name)}, {v.vr}u, {C_TYPE[v.basic_type]}, {v.slot}, {C_CAUSALITY[v.causality]}, "
                   f"{C_VARIABILITY[v.variability]}, {_c_double(start)}, {text}, {int(v.min is not None)}, "
                   f"{int(v.max is not None)}, {_c_double(v.min)}, {_c_double(v.max)}, {masks[v.name]:#x}u}},")
    out.append("};")
    index = [-1] * (max(v.vr for v in model.variables) + 1)
    for k, v in enumerate(model.variables):
        index[v.vr] = k
    out.append("static const int FMU_VR_INDEX[] = {" + ", ".join(map(str, index)) + "};")
    out.append("static const FmuAccess FMU_ACCESS[] = {" + ", ".join(
        _c_access(model, model.variables[k], masks) if k >= 0 else "{0, 0, 0u}" for k in index) + "};")
    position = {v.name: k for k, v in enumerate(model.variables)}
    limits = [f"{{{k}, {position[v.limit]}}}" for k, v in enumerate(model.variables) if v.limit]
    out.append(f"enum {{ FMU_N_LIMITS = {len(limits)} }};")
    out.append(f"enum {{ FMU_N_INPUTS = {sum(v.causality == 'input' for v in model.variables)} }};")
    if limits:  # C has no empty arrays: without limits the model points nowhere
        out.append("static const FmuLimit FMU_LIMITS[] = {" + ", ".join(limits) + "};")
    # every computed Real the runtime checks for NaN and Inf after computing the outputs (the generated
    # state and derivative variables are checked when they are filled, on demand)
    results = [str(v.slot) for v in model.variables if _is_result(model, v)]
    out.append(f"enum {{ FMU_N_RESULTS = {len(results)} }};")
    if results:
        out.append("static const int FMU_RESULTS[] = {" + ", ".join(results) + "};")
    # the Real slots of the inputs that can have derivatives (fmi2SetRealInputDerivatives), cleared after each step
    continuous = [str(v.slot) for v in model.variables if _is_continuous_input(v)]
    out.append(f"enum {{ FMU_N_CONTINUOUS_INPUTS = {len(continuous)} }};")
    if continuous:
        out.append("static const int FMU_CONTINUOUS_INPUTS[] = {" + ", ".join(continuous) + "};")
    if model.states:  # the Real slots of each state's variable and of its derivative's
        real = {v.name: v.slot for v in model.variables}
        out.append("static const int FMU_STATE_SLOTS[] = {" + ", ".join(str(real[s]) for s in model.states) + "};")
        out.append("static const int FMU_DERIVATIVE_SLOTS[] = {"
                   + ", ".join(str(real[f"der({s})"]) for s in model.states) + "};")
    out += ["", "#endif", ""]
    return "\n".join(out)


def _c_access(model: Model, v: Variable, masks: dict[str, int]) -> str:
    """FMU_ACCESS's entry of a variable: what the value calls check of it (FmuAccess in fmu_model.h)."""
    flags = [f"FMU_ACCESS_TYPE({C_TYPE[v.basic_type]})"]
    if v.causality not in ("parameter", "input"):
        flags.append("FMU_ACCESS_COMPUTED")
    if v.causality == "output":
        flags.append("FMU_ACCESS_OUTPUT")
        if not masks[v.name]:
            flags.append("FMU_ACCESS_NO_INPUTS")
    if _is_generated(model, v):
        flags.append("FMU_ACCESS_STATE")
    if _is_result(model, v):
        flags.append("FMU_ACCESS_RESULT")
    if _is_continuous_input(v):
        flags.append("FMU_ACCESS_CONTINUOUS_INPUT")
    return f"{{{' | '.join(flags)}, {v.slot}, {masks[v.name]:#x}u}}"


def input_masks(model: Model) -> dict[str, int]:
    """FmuVariable.inputs of each variable: an input's bit (the 64th shared by the 64th input on), an
    output's the OR of the inputs it `depends` on, every bit for a local or calculated parameter the
    model computes (they declare no dependencies), 0 for the rest."""
    inputs = [v for v in model.variables if v.causality == "input"]
    bit = {v.name: 1 << min(k, 63) for k, v in enumerate(inputs)}
    masks = {}
    for v in model.variables:
        if v.causality == "input":
            masks[v.name] = bit[v.name]
        elif v.causality == "output":
            masks[v.name] = sum({bit[d] for d in v.depends})
        elif v.causality in ("local", "calculatedParameter") and not _is_generated(model, v):
            masks[v.name] = (1 << 64) - 1
        else:
            masks[v.name] = 0
    return masks


def _is_result(model: Model, v: Variable) -> bool:
    """A Real the model computes (output, local, calculated parameter) other than a generated state or
    derivative variable."""
    return (v.basic_type == "Real" and v.causality in ("output", "local", "calculatedParameter")
            and not _is_generated(model, v))


def _is_generated(model: Model, v: Variable) -> bool:
    """A generated state or derivative variable (filled from the states when read)."""
    return v.derivative_of is not None or (v.name in model.states and v.vr >= STATE_VR)


def _is_continuous_input(v: Variable) -> bool:
    return v.basic_type == "Real" and v.causality == "input" and v.variability == "continuous"


def amalgamation(model: Model) -> str:
    step = next((v.slot for v in model.variables if v.name == "integrator_step"), -1) if model.states else -1
    includes = "\n".join(f'#include "{Path(s).name}"' for s in model.sources if s.endswith(".c"))
    return f"""/* Generated by fmu_build.py: the whole FMU as one translation unit, so that
   nothing but the fmi2 functions has external linkage. */
#include "variables.h"
{includes}
#include "model.c"

static const FmuModel fmu_model = {{
    {_c_string(model.name)}, {_c_string(model.guid)},
    FMU_VARIABLES, sizeof FMU_VARIABLES / sizeof FMU_VARIABLES[0],
    FMU_VR_INDEX, FMU_ACCESS, sizeof FMU_VR_INDEX / sizeof FMU_VR_INDEX[0],
    FMU_N_REAL, FMU_N_INTEGER, FMU_N_BOOLEAN, FMU_N_STRING,
    FMU_N_STATES, FMU_N_DISCRETE, {step},
    {"FMU_STATE_SLOTS, FMU_DERIVATIVE_SLOTS" if model.states else "NULL, NULL"}, FMU_N_EVENT_INDICATORS,
    {model.max_output_derivative_order},
    {"FMU_LIMITS" if any(v.limit for v in model.variables) else "NULL"}, FMU_N_LIMITS,
    {"FMU_RESULTS" if any(_is_result(model, v) for v in model.variables) else "NULL"}, FMU_N_RESULTS,
    {"FMU_CONTINUOUS_INPUTS" if any(_is_continuous_input(v) for v in model.variables) else "NULL"},
    FMU_N_CONTINUOUS_INPUTS,
}};

static const FmuModel *fmu_the_model(void) {{ return &fmu_model; }}

#include "fmu_runtime.c"
"""


# ---------------------------------------------------------------- XML

def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def model_description(model: Model) -> bytes:
    used_units = sorted({v.unit for v in model.variables if v.unit})
    root = etree.Element("fmiModelDescription", fmiVersion="2.0", modelName=model.name, guid=model.guid,
                         description=model.description, generationTool="suspension-cosim fmu_build.py",
                         variableNamingConvention="structured",
                         numberOfEventIndicators=str(len(model.event_indicators)))
    # The same binary serves both interfaces (modelIdentifier is its file name); ME comes first in the XSD.
    me = etree.SubElement(root, "ModelExchange", modelIdentifier=model.name, needsExecutionTool="false",
                          completedIntegratorStepNotNeeded="false", canBeInstantiatedOnlyOncePerProcess="false",
                          canNotUseMemoryManagementFunctions="false", canGetAndSetFMUstate="true",
                          canSerializeFMUstate="true", providesDirectionalDerivative="false")
    etree.SubElement(etree.SubElement(me, "SourceFiles"), "File", name="fmu.c")
    cs = etree.SubElement(root, "CoSimulation", modelIdentifier=model.name, needsExecutionTool="false",
                          canHandleVariableCommunicationStepSize="true",
                          canInterpolateInputs=_fmt(model.can_interpolate_inputs),
                          maxOutputDerivativeOrder=str(model.max_output_derivative_order),
                          canRunAsynchronuously="false", canBeInstantiatedOnlyOncePerProcess="false",
                          canNotUseMemoryManagementFunctions="false", canGetAndSetFMUstate="true",
                          canSerializeFMUstate="true", providesDirectionalDerivative="false")
    files = etree.SubElement(cs, "SourceFiles")
    etree.SubElement(files, "File", name="fmu.c")
    if used_units:
        units = etree.SubElement(root, "UnitDefinitions")
        for name in used_units:
            base, display = UNITS[name]
            u = etree.SubElement(units, "Unit", name=name)
            etree.SubElement(u, "BaseUnit", {k: str(e) for k, e in base.items()})
            if display:
                etree.SubElement(u, "DisplayUnit", name=display[0], factor=_fmt(display[1]))
    if model.types:
        types = etree.SubElement(root, "TypeDefinitions")
        for tname, t in model.types.items():
            st = etree.SubElement(types, "SimpleType", name=tname, description=t.get("description", ""))
            en = etree.SubElement(st, "Enumeration")
            for item in t["items"]:
                etree.SubElement(en, "Item", name=item["name"], value=str(item["value"]),
                                 description=item.get("description", ""))
    cats = etree.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        etree.SubElement(cats, "Category", name=name, description=text)
    if model.experiment:
        etree.SubElement(root, "DefaultExperiment", {
            "startTime": _fmt(float(model.experiment.get("start", 0.0))),
            "stopTime": _fmt(float(model.experiment.get("stop", 1.0))),
            "stepSize": _fmt(float(model.experiment.get("step", 1e-3)))})
    # each Integer alias as a Variable of its own, at its own index (after every declared variable)
    aliases = [replace(v, name=name, type="Integer", description=_alias_description(model, v),
                       index=len(model.variables) + k + 1) for k, (name, v) in enumerate(integer_aliases(model))]
    described = model.variables + aliases
    mv = etree.SubElement(root, "ModelVariables")
    by_name = {v.name: v for v in model.variables}
    for v in described:
        attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial and v.causality != "input":
            attrs["initial"] = v.initial
        sv = etree.SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        element = v.type if v.type in BASIC_TYPES else "Enumeration"
        if element == "Enumeration":
            tattrs["declaredType"] = v.type
        if v.unit:
            tattrs["unit"] = v.unit
            if UNITS[v.unit][1]:
                tattrs["displayUnit"] = UNITS[v.unit][1][0]
        if element in ("Real", "Integer"):
            if v.min is not None:
                tattrs["min"] = _fmt(v.min)
            if v.max is not None:
                tattrs["max"] = _fmt(v.max)
        if v.start is not None:
            tattrs["start"] = _fmt(v.start)
        if v.derivative_of is not None:
            tattrs["derivative"] = str(by_name[v.derivative_of].index)
        etree.SubElement(sv, element, tattrs)
    ms = etree.SubElement(root, "ModelStructure")
    outputs = [v for v in described if v.causality == "output"]
    states = [by_name[s].index for s in model.states]
    derivatives = [by_name[f"der({s})"] for s in model.states]
    if outputs:  # an output depends on the states (for Model Exchange) and on its declared inputs
        out_el = etree.SubElement(ms, "Outputs")
        for v in outputs:
            deps = sorted(set(states) | {by_name[d].index for d in v.depends})
            etree.SubElement(out_el, "Unknown", index=str(v.index), dependencies=" ".join(map(str, deps)))
    if derivatives:  # no dependencies attribute: each may depend on every state and input
        der_el = etree.SubElement(ms, "Derivatives")
        for v in derivatives:
            etree.SubElement(der_el, "Unknown", index=str(v.index))
    initial_unknowns = [v for v in described
                        if v.causality in ("output", "calculatedParameter") and v.initial == "calculated"]
    initial_unknowns += [by_name[s] for s in model.states] + derivatives
    if initial_unknowns:
        exact = [v.index for v in model.variables if v.causality == "parameter"]
        inputs = [v.index for v in model.variables if v.causality == "input"]
        iu = etree.SubElement(ms, "InitialUnknowns")
        for v in sorted(initial_unknowns, key=lambda v: v.index):
            # a state starts on the road, so it and its derivative depend on the inputs too
            known = inputs if v.name in model.states or v.derivative_of else []
            deps = sorted(set(exact) | set(known) | {by_name[d].index for d in v.depends})
            etree.SubElement(iu, "Unknown", index=str(v.index), dependencies=" ".join(map(str, deps)))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


# ---------------------------------------------------------------- build

def fmi_headers() -> Path:
    """The FMI 2.0 headers shipped with fmpy (not copied into this repository)."""
    import fmpy
    return Path(fmpy.__file__).resolve().parent / "c-code"


def platform_folder() -> str:
    import fmpy
    return fmpy.platform


def build(folder: Path, out_dir: Path, work_dir: Path) -> Path:
    model = load_model(folder)
    stage = work_dir / model.name
    if stage.exists():
        shutil.rmtree(stage)
    sources = stage / "sources"
    binaries = stage / "binaries" / platform_folder()
    sources.mkdir(parents=True)
    binaries.mkdir(parents=True)
    for name in RUNTIME_SOURCES:
        shutil.copy2(RUNTIME / name, sources / name)
    if not (folder / "model.c").exists():
        raise TableError(f"{folder / 'model.c'}: file not found (every model folder needs its physics in model.c)")
    shutil.copy2(folder / "model.c", sources / "model.c")
    for extra in model.sources:
        src = (folder / extra).resolve()
        if not src.exists():
            raise TableError(f"{folder / 'variables.toml'}: model.sources names '{extra}', which does not exist")
        shutil.copy2(src, sources / src.name)
        header = src.with_suffix(".h")
        if src.suffix == ".c" and header.exists():
            shutil.copy2(header, sources / header.name)
    (sources / "variables.h").write_text(variables_header(model))
    (sources / "fmu.c").write_text(amalgamation(model))
    (stage / "modelDescription.xml").write_bytes(model_description(model))
    library = binaries / f"{model.name}.so"
    cmd = ["gcc", *CFLAGS, f"-I{sources}", f"-I{fmi_headers()}", str(sources / "fmu.c"), "-o", str(library), "-lm"]
    subprocess.run(cmd, check=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{model.name}.fmu"
    tmp = fmu.with_suffix(".fmu.part")  # never leave a half-written FMU behind
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(p for p in stage.rglob("*") if p.is_file()):
            z.write(path, path.relative_to(stage).as_posix())
    tmp.replace(fmu)
    return fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path, help="model folder, e.g. models/QuarterCarPassive")
    parser.add_argument("--out", type=Path, default=Path("fmus"), help="where the .fmu goes")
    parser.add_argument("--work", type=Path, default=Path("build"), help="staging folder")
    args = parser.parse_args(argv)
    try:
        fmu = build(args.model.resolve(), args.out, args.work)
    except TableError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except subprocess.CalledProcessError as exc:
        print(f"error: compiling {args.model} failed (exit {exc.returncode})", file=sys.stderr)
        return 1
    print(f"built {fmu}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
