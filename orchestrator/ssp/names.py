"""Element and system names every SSP importer accepts.

OMSimulator (before 2026) and other tools take only identifiers
``[A-Za-z][A-Za-z0-9_]*``, while scenario names may hold ``-`` and more. Each
name is mapped deterministically: every other character becomes ``_``, a name
not starting with a letter gets an ``x`` in front, and a name that would equal
one taken earlier gets ``_2``, ``_3``... The export records each original name
(schema.NAMES_ANNOTATION) so that reading the archive back restores it.
"""

from __future__ import annotations

import re

__all__ = ["IDENTIFIER", "identifiers"]

IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def _identifier(name: str) -> str:
    text = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return text if IDENTIFIER.fullmatch(text) else "x" + text


def identifiers(names) -> dict[str, str]:
    """Each of `names` (distinct) -> its identifier, distinct too, in the given order."""
    taken: set[str] = set()
    out: dict[str, str] = {}
    valid = [n for n in names if IDENTIFIER.fullmatch(n)]
    taken.update(valid)  # a name valid as it stands keeps it; the others make way
    for name in names:
        if name in valid:
            out[name] = name
            continue
        base = candidate = _identifier(name)
        n = 1
        while candidate in taken:
            n += 1
            candidate = f"{base}_{n}"
        taken.add(candidate)
        out[name] = candidate
    return out
