"""The readers of the scenario parsers (orchestrator.study.load and the study kinds' parse):
each takes the error context, the value and its key path, and returns the value checked
or raises one ConfigError line, ``WHERE: key.path = value: what is allowed``."""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.fmi.system import did_you_mean

__all__ = ["toml_file", "REQUIRED", "Context", "show", "keys", "join", "get", "number", "integer", "string", "positive",
           "value_range", "points", "choice", "multiple", "file_name"]

REQUIRED = object()


def toml_file(path: Path, what: str) -> dict:
    """The TOML file's tables; a missing, unreadable or invalid file is one ConfigError line
    naming it (`what` says what it should be, e.g. "scenario file")."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))  # a byte-order mark is no content
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


# --------------------------------------------------------------- error context

def show(value) -> str:
    """A value as it would be written in TOML, shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value)
    elif isinstance(value, list):
        text = "[" + ", ".join(show(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{ " + ", ".join(f"{k} = {show(v)}" for k, v in value.items()) + " }"
    else:
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class Context:
    """Says where a key came from (the file or --set) and formats the error line."""

    def __init__(self, file: str, overridden=()):
        self.file = file
        self.overridden = set(overridden)

    def error(self, path: str, value=REQUIRED, allowed: str = "") -> ConfigError:
        from_set = any(path == o or path.startswith((o + ".", o + "[")) for o in self.overridden)
        shown = path if value is REQUIRED else f"{path} = {show(value)}"
        return ConfigError(f"{'--set' if from_set else self.file}: {shown}: {allowed}")


# ------------------------------------------------------------- value readers

def keys(ctx, table, schema, path):
    """Refuse a non-table or a key the schema does not have."""
    if not isinstance(table, dict):
        raise ctx.error(path, table, "a table is required")
    for key, value in table.items():
        if key not in schema:
            raise ctx.error(join(path, key), value,
                            f"unknown key{did_you_mean(key, schema)}; allowed keys: {', '.join(schema)}")


def join(path, key):
    return f"{path}.{key}" if path else key


def get(ctx, table, key, path, default=REQUIRED, what=""):
    if key in table:
        return table[key]
    if default is REQUIRED:
        raise ctx.error(join(path, key), allowed=f"missing; required: {what}")
    return default


def number(ctx, value, path, what="a number"):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ctx.error(path, value, f"{what} is required")
    return float(value)


def integer(ctx, value, path, what="an integer"):
    if isinstance(value, bool) or not isinstance(value, int):
        raise ctx.error(path, value, f"{what} is required")
    return value


def string(ctx, value, path, what="a string"):
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(path, value, f"{what} is required")
    return value


def strings(ctx, value, path, what="an array of strings"):
    if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
        raise ctx.error(path, value, f"{what} is required")
    return value


def positive(ctx, value, path, what):
    """A number > 0; `what` says what it is, e.g. "a working space in m"."""
    x = number(ctx, value, path, f"{what} > 0")
    if x <= 0:
        raise ctx.error(path, value, f"{what} > 0 is required")
    return x


def value_range(ctx, value, path, what, positive=True):
    """[low, high] with 0 < low < high (or just low < high); `what` is said after the rule."""
    lowest = 0 if positive else -math.inf
    if (not isinstance(value, list) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in value)
            or not lowest < value[0] < value[1]):
        rule = "0 < low < high" if positive else "low < high"
        raise ctx.error(path, value, f"[low, high] with {rule} is required ({what})")
    return float(value[0]), float(value[1])


def points(ctx, raw, path, default):
    points = integer(ctx, raw.get("points", default), f"{path}.points", "an integer >= 2")
    if points < 2:
        raise ctx.error(f"{path}.points", points, "an integer >= 2 is required")
    return points


def choice(ctx, value, path, choices):
    if value not in choices:
        raise ctx.error(path, value, f"allowed: {', '.join(map(json.dumps, choices))}{did_you_mean(str(value), choices)}")
    return value


def multiple(ctx, value, step, path, what):
    """Refuse a time that is not a whole number of communication steps."""
    n = round(value / step)
    if abs(n * step - value) > 1e-9 * max(1.0, value):
        raise ctx.error(path, value, f"{what} must be a whole number of steps (step = {step:g} s)")
    return n


def file_name(ctx, raw, path, names, what):
    """A unique name that can name files."""
    name = string(ctx, get(ctx, raw, "name", path, what=what), f"{path}.name")
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ctx.error(f"{path}.name", name, "letters, digits, '_' and '-' only (it names files)")
    if name in names:
        raise ctx.error(f"{path}.name", name, "each name at most once")
    return name
