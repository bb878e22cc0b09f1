"""Integer aliases of Enumeration variables.

FMI 2.0 gives Integer and Enumeration one value-reference space: an Integer
variable with an Enumeration's value reference is an alias of it, set and read
with fmi2SetInteger/fmi2GetInteger. Our FMUs declare one per Enumeration
(models/fmu_build.py, `<name>_code`) for importers that skip Enumerations
(libcosim, ecos). This module finds them in any FMU's model description, so
nothing here depends on how they are named.
"""

from __future__ import annotations

__all__ = ["integer_alias", "aliased_enumeration"]


def integer_alias(md, var):
    """The Integer variable aliasing the Enumeration variable `var`, or None."""
    return _partner(md, var, "Enumeration", "Integer")


def aliased_enumeration(md, var):
    """The Enumeration variable the Integer variable `var` aliases, or None."""
    return _partner(md, var, "Integer", "Enumeration")


def _partner(md, var, own: str, other: str):
    """The variable of type `other` sharing `var`'s value reference and causality, if `var` is of type `own`."""
    if var.type != own:
        return None
    return next((v for v in md.modelVariables if v.type == other and v.valueReference == var.valueReference
                 and v.causality == var.causality), None)
