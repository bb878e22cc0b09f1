"""What the study kinds share: the scope a [[sweeps]] table is parsed in, the design
settings of the kinds that redesign a controller, the base system a sweep varies, and
curve interpolation at equal DTL."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import linear
from orchestrator.fmi.system import did_you_mean
from orchestrator.study import values as read
from orchestrator.study.spec import SystemSpec

__all__ = ["Scope", "DESIGNS", "WEIGHTS", "CONTROLLER_FMU", "CLAIM_KEYS", "base_system", "check_design", "branch", "acc_at",
           "acc_on_curve", "pick", "dtl_range", "short", "unstable_count"]


@dataclass(frozen=True)
class Scope:
    """What a [[sweeps]] table may refer to: the scenario's systems and road, and the FMUs."""

    systems: list[SystemSpec]
    road_fmu: Path
    road: dict                  # the scenario's [road] table, checked
    fmu_dir: Path


#: Designs of a weights sweep and the controller each gives gains to:
#: "active" the limited-state law of the chapter-4 active car (eq 4.29),
#: "spring" the continuously variable damper's law designed with its spring
#: (eqs 5.4-5.10), "active_minus_spring" the active law less the spring (eq 5.11).
DESIGNS = {"active": "StateFeedback", "spring": "ClippedOptimal", "active_minus_spring": "ClippedOptimal"}

#: Weights of the designs' index (thesis units, eqs 4.11 and 5.8) and their defaults.
WEIGHTS = {"q1": 0.0, "q2": 0.0, "q3": 0.0, "rho": 1.0}

#: The controller whose parameter bounds decide whether a swept design is realisable.
CONTROLLER_FMU = "StateFeedback"


#: The keys of a sweep's [[sweeps.claims]] tables (each kind checks which it takes).
CLAIM_KEYS = ("check", "text", "expected_gap")


def base_system(ctx, raw, path, systems, what) -> SystemSpec:
    """The system a sweep varies, named by its `system` key."""
    name = read.string(ctx, read.get(ctx, raw, "system", path, what=what), f"{path}.system")
    by_name = {s.name: s for s in systems}
    if name not in by_name:
        raise ctx.error(f"{path}.system", name, f"no such system{did_you_mean(name, by_name)}; "
                                                f"systems: {', '.join(by_name)}")
    return by_name[name]


def check_design(ctx, path: str, base: SystemSpec, design: str) -> None:
    """A design gives gains to one controller (DESIGNS): the system must have it, and the active
    design's model is the chapter-4 car, with no spring or damper."""
    if base.controller != DESIGNS[design]:
        raise ctx.error(f"{path}.system", base.name, f"design = {json.dumps(design)} gives gains to a "
                                                     f"{DESIGNS[design]} controller; this system's controller is "
                                                     f"{base.controller or 'none'}")
    if design == "active" and (base.vehicle_values.get("Ks") or base.vehicle_values.get("Cs")):
        raise ctx.error(f"{path}.system", base.name, "the active design model is the chapter-4 car with no "
                                                     "spring or damper: its Ks and Cs must be 0")

def branch(frame: pd.DataFrame) -> pd.DataFrame:
    """A curve's points from its comfort end (smallest q1) to its lowest DTL,
    where ACC is a function of DTL (the sub-optimal curve turns back beyond)."""
    dtl = frame["dtl"].to_numpy()
    n = 1
    while n < len(dtl) and dtl[n] < dtl[n - 1]:
        n += 1
    return frame.iloc[:n]


def acc_at(frame: pd.DataFrame, dtl) -> np.ndarray:
    """ACC of a law's curve at equal DTL (monotone cubic through its branch), NaN where it does not reach."""
    comfort_end = branch(frame).iloc[::-1]
    x, y = comfort_end["dtl"].to_numpy(), comfort_end["acc"].to_numpy()
    dtl = np.asarray(dtl, dtype=float)
    out = np.full(dtl.shape, np.nan)
    if len(x) >= 2:
        inside = (dtl >= x[0]) & (dtl <= x[-1])
        from scipy import interpolate  # here: a worker running a sweep's points needs none of it (nor scipy.optimize)

        out[inside] = interpolate.PchipInterpolator(x, y)(dtl[inside])
    return out


def acc_on_curve(frame: pd.DataFrame, dtl) -> np.ndarray:
    """ACC along a curve at the given DTL values (NaN where it does not reach), from its end of highest DTL."""
    if len(frame) and frame["dtl"].iloc[0] < frame["dtl"].iloc[-1]:
        frame = frame.iloc[::-1]
    return acc_at(frame.reset_index(drop=True), dtl)


def pick(table: pd.DataFrame, also=(), n=7) -> pd.DataFrame:
    """About n rows spread along the table (in its order), and the rows `also`, for the report."""
    rows = set(np.linspace(0, len(table) - 1, min(n, len(table))).round().astype(int)) | set(also)
    return table.iloc[sorted(rows)].reset_index(drop=True)


def dtl_range(dtl) -> str:
    return f"{np.min(dtl):.4g}-{np.max(dtl):.4g} kN" if len(dtl) > 1 else f"{dtl[0]:.4g} kN"


def short(path: str) -> str:
    return path.split(".", 1)[-1]


def unstable_count(reasons) -> int:
    """How many of a sweep's points were set aside for an unstable closed loop (their reason says so)."""
    return int(pd.Series(reasons, dtype=object).astype(str).str.contains(linear.UNSTABLE, regex=False).sum())
