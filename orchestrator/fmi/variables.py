"""An FMU's parameters as its modelDescription.xml declares them: their start values, and
enumeration items by name and by value."""

from __future__ import annotations

from pathlib import Path

from orchestrator.fmi.system import model_description

__all__ = ["parameter_defaults", "enum_items", "enum_value", "enum_name"]


def _typed(var, text):
    if var.type == "Real":
        return float(text)
    if var.type in ("Integer", "Enumeration"):
        return int(text)
    if var.type == "Boolean":
        return text in ("true", "1", True)
    return "" if text is None else str(text)


def parameter_defaults(fmu: Path) -> dict:
    """Every parameter of an FMU with its declared start value."""
    md = model_description(fmu)
    return {v.name: _typed(v, v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.start is not None}


def enum_items(fmu, name) -> dict[str, int]:
    """Enumeration variable `name`'s items: name -> value."""
    var = next(v for v in model_description(fmu).modelVariables if v.name == name)
    return {i.name: int(i.value) for i in var.declaredType.items}


def enum_value(fmu, name, item) -> int:
    """The integer value of enumeration item `item` of parameter `name`."""
    return enum_items(fmu, name)[item]


def enum_name(fmu, name, value) -> str:
    """The item name of enumeration parameter `name`'s integer `value`."""
    return {v: n for n, v in enum_items(fmu, name).items()}[value]
