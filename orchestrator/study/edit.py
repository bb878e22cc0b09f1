"""Edit a scenario file in place: one system's controller_parameters line, with every
other line and comment kept (``python -m orchestrator design --into``).

``controlled_system`` finds the system a law is for (before the law is designed),
``car_differences`` says where its car is not the design model's, and
``write_law`` writes the law and keeps the edit only if the scenario still loads.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import tomllib
from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.files import replaced_whole
from orchestrator.fmi.system import did_you_mean
from orchestrator.study.load import load

__all__ = ["controlled_system", "car_differences", "write_law", "write_controller_parameters"]

#: A table header line, [name] or [[name]], with an optional comment.
_HEADER = re.compile(r'\s*\[\[?\s*[A-Za-z0-9_."-]+(\s*\.\s*[A-Za-z0-9_."-]+)*\s*\]\]?\s*(#.*)?$')
_SYSTEMS_HEADER = re.compile(r"\s*\[\[\s*systems\s*\]\]\s*(#.*)?$")
_CONTROLLER_PARAMETERS = re.compile(r"(\s*)controller_parameters\s*=")
_CONTROLLER = re.compile(r"(\s*)controller\s*=")


def controlled_system(path, system: str, controller: str):
    """The SystemSpec `system` of the scenario `path` (which must load as it is), whose
    controller must be `controller` (errors name them as --into and --system)."""
    loaded = load(path)
    spec = next((s for s in loaded.systems if s.name == system), None)
    if spec is None:
        names = [s.name for s in loaded.systems]
        raise ConfigError(f"--system {system}: no such system in {path}; systems: {', '.join(names)}")
    if spec.controller != controller:
        raise ConfigError(f"--system {system}: its controller is {spec.controller or 'none'} in {path}; "
                          f"the gains are {controller} parameters (controller = \"{controller}\")")
    return spec


def car_differences(spec, car: dict) -> list[str]:
    """Where the system's car differs from a design model's `car` (the plant FMU's
    parameter names, SI), as "Mb = 317.5 (design 400)"; a different car is allowed
    (robustness studies) but worth saying."""
    return [f"{k} = {spec.vehicle_values[k]:g} (design {v:g})" for k, v in car.items()
            if k in spec.vehicle_values and not math.isclose(spec.vehicle_values[k], v, rel_tol=1e-9)]


def write_law(path, system: str, parameters: dict) -> None:
    """Write the parameters into the system's controller_parameters line and check the
    scenario loads as edited (else undo the edit)."""
    path = Path(path)
    before = path.read_bytes()
    write_controller_parameters(path, system, parameters)
    try:
        load(path)
    except ConfigError as exc:
        path.write_bytes(before)
        raise ConfigError(f"{exc} (the edit is undone)") from None


def write_controller_parameters(path, system: str, values: dict) -> None:
    """Set one system's ``controller_parameters`` table in a scenario file by
    editing that one line of the file (or adding it after ``controller = ...``),
    so every other line and comment stays as it is.

    The edited text is parsed back and must differ from the original in that
    table only; if the file's layout does not allow such an edit (the system not
    written as a ``[[systems]]`` block, its parameters as a sub-table, ...),
    ConfigError says so and the file is left untouched. The file is replaced
    atomically. Values are written in full precision (they read back equal).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        raw = tomllib.loads(text)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such scenario file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: cannot be read as TOML ({exc})") from None
    systems = raw.get("systems", [])
    names = [s.get("name") for s in systems if isinstance(s, dict)]
    if system not in names:
        raise ConfigError(f"{path}: no system named {json.dumps(system)}{did_you_mean(system, map(str, names))}; "
                          f"systems: {', '.join(map(str, names))}")
    k = names.index(system)

    def refuse(why):
        return ConfigError(f"{path}: systems[{k}] ({system}): cannot set controller_parameters safely: {why}; "
                           f"write it as one line `controller_parameters = {{ ... }}` in its [[systems]] block")

    lines = text.splitlines(keepends=True)
    headers = [i for i, line in enumerate(lines) if _HEADER.match(line)]
    starts = [i for i in headers if _SYSTEMS_HEADER.match(lines[i])]
    if len(starts) != len(systems):
        raise refuse("the systems are not all written as [[systems]] blocks")
    start = starts[k]
    end = next((i for i in headers if i > start), len(lines))
    table = "{ " + ", ".join(f"{name} = {float(v)!r}" for name, v in values.items()) + " }"
    found = [i for i in range(start + 1, end) if _CONTROLLER_PARAMETERS.match(lines[i])]
    if found:
        i = found[0]
        indent, comment = _CONTROLLER_PARAMETERS.match(lines[i]).group(1), _trailing_comment(lines[i])
        newline = lines[i][len(lines[i].rstrip("\r\n")):]
        lines[i] = f"{indent}controller_parameters = {table}{'  ' + comment if comment else ''}{newline}"
    else:
        after = [i for i in range(start + 1, end) if _CONTROLLER.match(lines[i])]
        if not after:
            raise refuse("its block has no `controller = ...` line")
        i = after[0]
        newline = lines[i][len(lines[i].rstrip("\r\n")):] or "\n"
        lines[i] = lines[i].rstrip("\r\n") + newline
        lines.insert(i + 1, f"{_CONTROLLER.match(lines[i]).group(1)}controller_parameters = {table}{newline}")
    edited = "".join(lines)

    expected = copy.deepcopy(raw)
    expected["systems"][k]["controller_parameters"] = {name: float(v) for name, v in values.items()}
    try:
        same = tomllib.loads(edited) == expected
    except tomllib.TOMLDecodeError:
        same = False
    if not same:
        raise refuse("the edited file would not read back with only that table changed")
    with replaced_whole(path, "w", encoding="utf-8", newline="") as out:
        out.write(edited)
        os.fchmod(out.fileno(), path.stat().st_mode)  # mkstemp's file is private; keep the scenario's mode


def _trailing_comment(line: str) -> str:
    """The comment after a `key = value` line's value, '' if none (found by parsing, not by guessing quotes)."""
    for match in re.finditer("#", line):
        try:
            tomllib.loads(line[:match.start()])
        except tomllib.TOMLDecodeError:
            continue
        return line[match.start():].rstrip("\r\n")
    return ""
