"""Markdown for the reports: tables from DataFrames, numbers and changes formatted one
way everywhere, and a road described by its Road FMU parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.files import sha256
from orchestrator.fmi.system import model_description
from orchestrator.fmi.variables import enum_name

__all__ = ["table", "fmt", "pct", "short_sha256", "road_description", "enum_or_value"]


def pct(a, b) -> str:
    """The change from b to a in percent, signed."""
    return f"{100.0 * (a - b) / b:+.2f} %"


def fmt(v) -> str:
    """Four significant digits."""
    return f"{v:#.4g}"


def short_sha256(path: Path) -> str:
    """A file's sha256, its first 16 hex digits (enough to tell FMU builds apart in a report)."""
    return sha256(path)[:16]


def road_description(values: dict, fmu: Path, sampled: bool = True) -> str:
    """The road as its Road FMU parameters give it (with its sample spacing if `sampled`)."""
    source = enum_name(fmu, "source", values["source"])
    keys = {"single_slope": ("G", "p", "n_co"), "two_slope": ("G", "n0", "p1", "p2", "n_co"),
            "iso8608": ("iso_class", "n_co"), "file": ("file",), "step": ("step_height", "step_time")}[source]
    parts = []
    for k in keys:
        v = enum_name(fmu, k, values[k]) if k == "iso_class" else values[k]
        parts.append(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}")
    return (f"{source}: " + ", ".join(parts) + f"; V = {values['V']:g} m/s"
            + (f", ds = {values['ds']:.6g} m" if sampled else ""))


def enum_or_value(fmu: Path, name: str, value):
    """An enumeration parameter by its item name, anything else as it is."""
    var = next((v for v in model_description(fmu).modelVariables if v.name == name), None)
    if var is not None and var.type == "Enumeration":
        return enum_name(fmu, name, value)
    return value


def table(frame: pd.DataFrame) -> list[str]:
    """A DataFrame as a markdown table: 4 significant digits, percentages to 0.01, NaN blank."""
    def cell(column, v):
        if isinstance(v, str):
            return v
        if v is None or not np.isfinite(v):
            return ""
        return f"{v:+.2f}" if "(%)" in column else f"{v:.4g}"

    rows = [f"| {' | '.join(frame.columns)} |", "|" + "---|" * len(frame.columns)]
    rows += ["| " + " | ".join(cell(c, v) for c, v in zip(frame.columns, row)) + " |"
             for row in frame.itertuples(index=False)]
    return rows
