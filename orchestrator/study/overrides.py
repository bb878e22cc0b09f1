"""`--set key.path=value` overrides of a scenario: parsed (the value as TOML) and applied to
the raw tables before they are checked, each key path walked against the loader's schema."""

from __future__ import annotations

import re
import tomllib

from orchestrator.errors import ConfigError
from orchestrator.fmi.system import did_you_mean
from orchestrator.study import values as read

__all__ = ["parse_override", "apply_override", "PARAMETERS"]

#: In a schema, a table of FMU parameters (its keys are checked against the FMU, not the schema).
PARAMETERS = "parameters"


def parse_override(text: str) -> tuple[str, object]:
    """'simulation.duration=20.48' -> ('simulation.duration', 20.48): the value
    is read as a TOML value (number, boolean, array, inline table), else kept
    as a string."""
    key, eq, raw = text.partition("=")
    if not eq or not key.strip():
        raise ConfigError(f"--set {text}: expected key.path=value, e.g. simulation.duration=20.48")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip(), value


def _tokens(path: str) -> list:
    tokens = []
    for part in path.split("."):
        match = re.fullmatch(r"([^\[\]]*)((?:\[\d+\])*)", part)
        if not match or not (match.group(1) or match.group(2)):
            raise ConfigError(f"--set: {path}: not a key path (write e.g. systems.passive.parameters.Cs)")
        if match.group(1):
            tokens.append(match.group(1))
        tokens += [int(i) for i in re.findall(r"\[(\d+)\]", match.group(2))]
    return tokens


def apply_override(raw: dict, path: str, value, schema: dict) -> str:
    """Set one dotted key in the raw scenario; returns its canonical path."""
    def fail(at, allowed):
        return ConfigError(f"--set: {at} = {read.show(value)}: {allowed}")

    node, canonical = raw, ""
    tokens = _tokens(path)
    for i, token in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(schema, list):  # an array of tables (systems, sweeps): by index or by name
            entry = str(tokens[i - 1]).removesuffix("s")
            names = [str(s.get("name")) for s in node if isinstance(s, dict)]
            if isinstance(token, int) or str(token).isdigit():
                index = int(token)
            else:
                index = names.index(token) if token in names else None
            if index is None or not 0 <= index < len(node):
                raise fail(f"{canonical}.{token}" if canonical else token,
                           f"no such {entry}{did_you_mean(str(token), names)}; {entry}s: {', '.join(names)}")
            canonical += f"[{index}]"
            if last:
                raise fail(canonical, f"a whole {entry} cannot be set; set one of its keys")
            node, schema = node[index], schema[0]
            continue
        key_path = read.join(canonical, str(token))
        if schema is None:
            raise fail(key_path, f"{canonical} is a value, not a table")
        if not isinstance(node, dict):
            raise fail(key_path, f"{canonical} is {read.show(node)}, not a table; set {canonical} itself")
        if schema is not PARAMETERS and token not in schema:
            raise fail(key_path, f"unknown key{did_you_mean(str(token), schema)}; allowed keys: {', '.join(schema)}")
        child = None if schema is PARAMETERS else schema[token]
        if last:
            if isinstance(child, list):
                raise fail(key_path, f"the {token} cannot be replaced; set one key of one entry")
            node[token] = value
            return key_path
        if token not in node:
            if isinstance(child, list):
                raise fail(key_path, f"the scenario has no {token}")
            node[token] = {}
        node, schema, canonical = node[token], child, key_path
    return canonical
