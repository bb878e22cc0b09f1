"""Reference data shipped with the package: the thesis's result tables (thesis_tables.toml)
and Table 8.1's rms values (table8_1.toml), each with its source named inside."""

from __future__ import annotations

import tomllib
from importlib import resources

__all__ = ["thesis_tables"]


def thesis_tables() -> dict:
    """The thesis reference values shipped with the package, by key."""
    text = resources.files("orchestrator.data").joinpath("thesis_tables.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)
