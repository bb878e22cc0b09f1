"""The thesis's reference values a system is compared with: given in the scenario, or
named by their key in the package's thesis tables (orchestrator/data/thesis_tables.toml)."""

from __future__ import annotations

import json

from orchestrator.data import thesis_tables
from orchestrator.fmi.system import did_you_mean
from orchestrator.study import values as read
from orchestrator.study.spec import CRITERIA, Thesis

__all__ = ["THESIS_KEYS", "thesis_reference"]

THESIS_KEYS = ("ACC", "DTL", "SWS", "source", "conditions")


def thesis_reference(ctx, value, path) -> Thesis:
    key = ""
    if isinstance(value, str):
        tables = thesis_tables()
        if value not in tables:
            raise ctx.error(path, value, f"no such thesis table entry{did_you_mean(value, tables)}; "
                                         f"entries: {', '.join(tables)}")
        key, value = value, tables[value]
        ctx = read.Context("orchestrator/data/thesis_tables.toml")
        path = json.dumps(key)
    if not isinstance(value, dict):
        raise ctx.error(path, value, "a table { ACC, DTL, SWS, source } or the key of a thesis table entry "
                                     f"({', '.join(thesis_tables())}) is required")
    read.keys(ctx, value, dict.fromkeys(THESIS_KEYS), path)
    values = {}
    for name in CRITERIA:
        if name in value:
            values[name] = read.number(ctx, value[name], read.join(path, name), "a number > 0")
            if values[name] <= 0:
                raise ctx.error(read.join(path, name), value[name], "a number > 0 is required")
    if not values:
        raise ctx.error(path, value, f"give at least one of {', '.join(CRITERIA)} (units m/s^2, kN, m)")
    source = read.string(ctx, read.get(ctx, value, "source", path, what="the thesis table it comes from"),
                     read.join(path, "source"))
    conditions = value.get("conditions", "")
    if not isinstance(conditions, str):
        raise ctx.error(read.join(path, "conditions"), conditions, "a string is required")
    return Thesis(source=source, values=values, conditions=conditions, key=key)
