"""The registry of study kinds (see the package doc): kind name -> its module."""

from __future__ import annotations

from types import ModuleType

from orchestrator.study.kinds import curve_sweeps, design_sweep, equal_workspace, preview_designs

__all__ = ["KINDS", "module", "of"]

_MODULES = (equal_workspace, curve_sweeps, preview_designs, design_sweep)

#: kind name -> the keys its [[sweeps]] table takes
KINDS = {kind: keys for m in _MODULES for kind, keys in m.KINDS.items()}
_BY_KIND = {kind: m for m in _MODULES for kind in m.KINDS}


def module(kind: str) -> ModuleType:
    """The module that runs a kind."""
    return _BY_KIND[kind]


def of(result) -> ModuleType:
    """The module of a kind's spec or result."""
    return _BY_KIND[getattr(result, "spec", result).kind]
