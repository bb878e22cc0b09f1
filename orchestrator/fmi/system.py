"""A co-simulation system: named component instances of FMUs with their
parameter values, and connections from outputs to inputs.

`System.check()` refuses what cannot run before anything is instantiated:
unknown components or variables, a connection the master cannot make (not
output to input, String variables, types it cannot pass from one to the
other), an input fed twice, unknown parameters or values outside the bounds
an FMU declares.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from fmpy import read_model_description
from fmpy.model_description import ValidationError

from orchestrator.errors import ConfigError
from orchestrator.fmi.loadable import check_loadable
from orchestrator.fmi.value_kinds import KIND, PASSED_TYPES


@dataclass
class Component:
    """One FMU instance: a name unique in its system, the .fmu file and parameter values."""

    name: str
    fmu: Path
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)


@dataclass
class Connection:
    """An output feeding an input, each written `component.variable`; the
    input receives factor * output + offset (SSP's LinearTransformation)."""

    source: str
    target: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def transforms(self) -> bool:
        return (self.factor, self.offset) != (1.0, 0.0)


@lru_cache(maxsize=None)
def model_description(fmu: Path):
    """The parsed modelDescription.xml of an FMU (read once per file), once its
    binary is known to load: every use of an FMU starts here."""
    if not Path(fmu).exists():
        raise ConfigError(f"FMU '{fmu}' does not exist (run `make fmus`?)")
    try:
        md = read_model_description(str(fmu))
    except ValidationError as exc:  # another exporter's FMU may break the standard's rules
        raise ConfigError(f"FMU '{fmu}': invalid modelDescription.xml: {'; '.join(exc.problems)}") from None
    except Exception as exc:  # a truncated zip, malformed XML, a missing entry: the file is damaged
        raise ConfigError(f"FMU '{fmu}' is damaged: {type(exc).__name__}: {' '.join(str(exc).split())}") from None
    if md.coSimulation is not None:  # System.check refuses the others
        check_loadable(fmu, md)
    return md


def connectable(source_type: str, target_type: str) -> bool:
    """Whether the master can pass an output of one type to an input of the other: the same
    type, or an Enumeration's value into an Integer (the reverse could give an enumeration
    a value it has no item for)."""
    return source_type in KIND and (source_type == target_type
                                    or (source_type, target_type) == ("Enumeration", "Integer"))


def split_name(qualified: str) -> tuple[str, str]:
    """'car.tyre_load' -> ('car', 'tyre_load')."""
    component, dot, variable = qualified.partition(".")
    if not dot or not component or not variable:
        raise ConfigError(f"'{qualified}' is not of the form component.variable")
    return component, variable


def did_you_mean(name: str, candidates) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=3)
    return f" (did you mean {', '.join(close)}?)" if close else ""


def bounds(md, var) -> tuple[float | None, float | None]:
    """Declared min/max of a variable, from its own attributes or its enumeration type."""
    lo, hi = var.min, var.max
    if var.type == "Enumeration" and var.declaredType is not None:
        values = [int(item.value) for item in var.declaredType.items]
        lo = min(values) if lo is None else lo
        hi = max(values) if hi is None else hi
    return (None if lo is None else float(lo)), (None if hi is None else float(hi))


def check_parameter(md, name: str, value) -> None:
    """Refuse an unknown parameter, a value of the wrong type or one outside the declared bounds."""
    variables = {v.name: v for v in md.modelVariables}
    var = variables.get(name)
    if var is None or var.causality != "parameter":
        params = [v.name for v in md.modelVariables if v.causality == "parameter"]
        raise ConfigError(f"'{name}' is not a parameter of {md.modelName}{did_you_mean(name, params)}; "
                          f"parameters: {', '.join(params)}")
    if var.type == "String":
        if not isinstance(value, str):
            raise ConfigError(f"{md.modelName}.{name} = {value!r}: a string is required")
        return
    if var.type == "Boolean":
        if not isinstance(value, bool):
            raise ConfigError(f"{md.modelName}.{name} = {value!r}: true or false is required")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{md.modelName}.{name} = {value!r}: a number is required")
    if var.type in ("Integer", "Enumeration") and value != int(value):
        raise ConfigError(f"{md.modelName}.{name} = {value!r}: an integer is required")
    if not math.isfinite(value):
        raise ConfigError(f"{md.modelName}.{name} = {value!r}: a finite number is required")
    lo, hi = bounds(md, var)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        allowed = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ConfigError(f"{md.modelName}.{name} = {value!r} is outside the declared range {allowed}")


@dataclass
class System:
    components: list[Component]
    connections: list[Connection] = field(default_factory=list)
    # inputs no connection feeds, left at their start values on purpose ("car.road_velocity");
    # any other unfed input is refused: it would run silently with a wrong value
    unconnected: frozenset[str] = frozenset()

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise ConfigError(f"unknown component '{name}'{did_you_mean(name, [c.name for c in self.components])}; "
                          f"components: {', '.join(c.name for c in self.components)}")

    def variable(self, qualified: str):
        """The fmpy ScalarVariable behind 'component.variable'."""
        comp_name, var_name = split_name(qualified)
        md = model_description(self.component(comp_name).fmu)
        for v in md.modelVariables:
            if v.name == var_name:
                return v
        names = [v.name for v in md.modelVariables]
        raise ConfigError(f"'{qualified}': {md.modelName} has no variable '{var_name}'{did_you_mean(var_name, names)}")

    def check(self) -> None:
        names = [c.name for c in self.components]
        for name in names:
            if names.count(name) > 1:
                raise ConfigError(f"component name '{name}' is used twice")
            if not name.isidentifier():
                raise ConfigError(f"component name '{name}' must be an identifier (letters, digits, _)")
        for c in self.components:
            md = model_description(c.fmu)
            if md.coSimulation is None:
                raise ConfigError(f"'{c.fmu}' is not a Co-Simulation FMU")
            for pname, value in c.parameters.items():
                try:
                    check_parameter(md, pname, value)
                except ConfigError as exc:
                    raise ConfigError(f"component '{c.name}': {exc}") from None
        fed = {}
        for conn in self.connections:
            src, dst = self.variable(conn.source), self.variable(conn.target)
            if src.causality != "output":
                raise ConfigError(f"connection {conn.source} -> {conn.target}: '{conn.source}' is not an output "
                                  f"(causality {src.causality})")
            if dst.causality != "input":
                raise ConfigError(f"connection {conn.source} -> {conn.target}: '{conn.target}' is not an input "
                                  f"(causality {dst.causality})")
            if "String" in (src.type, dst.type):
                raise ConfigError(f"connection {conn.source} -> {conn.target}: {src.type} -> {dst.type}: String "
                                  f"variables cannot be connected (the master passes {PASSED_TYPES} values)")
            if not connectable(src.type, dst.type):
                raise ConfigError(f"connection {conn.source} -> {conn.target}: types differ ({src.type} -> "
                                  f"{dst.type}); an output feeds an input of its own type, or an Enumeration an "
                                  f"Integer")
            if conn.transforms:
                if src.type != "Real":
                    raise ConfigError(f"connection {conn.source} -> {conn.target}: a factor or offset needs Real "
                                      f"variables, not {src.type}")
                if not (math.isfinite(conn.factor) and math.isfinite(conn.offset)):
                    raise ConfigError(f"connection {conn.source} -> {conn.target}: factor = {conn.factor}, "
                                      f"offset = {conn.offset}: finite numbers are required")
            elif src.unit and dst.unit and src.unit != dst.unit:  # a transformation may convert units
                raise ConfigError(f"connection {conn.source} -> {conn.target}: units differ ({src.unit} -> {dst.unit})")
            if conn.target in fed:
                raise ConfigError(f"input '{conn.target}' is fed twice, by {fed[conn.target]} and {conn.source}")
            fed[conn.target] = conn.source
        self._check_unconnected(fed)

    def _check_unconnected(self, fed: dict) -> None:
        """Refuse an unfed input not listed in `unconnected`, and a listed name that is not an unfed input."""
        for name in sorted(self.unconnected):
            var = self.variable(name)
            if var.causality != "input":
                raise ConfigError(f"'{name}' is listed as unconnected but is not an input (causality {var.causality})")
            if name in fed:
                raise ConfigError(f"'{name}' is listed as unconnected but {fed[name]} feeds it")
        inputs = [f"{c.name}.{v.name}" for c in self.components for v in model_description(c.fmu).modelVariables
                  if v.causality == "input"]
        missing = [name for name in inputs if name not in fed and name not in self.unconnected]
        if missing:
            raise ConfigError(f"inputs fed by no connection: {', '.join(missing)}; connect each, or list it in "
                              f"unconnected to leave it at its start value on purpose")
