"""The specs and result of the grid, list and contour study kinds (design_sweep): what a
sweep varies and how, the claims it checks, and its points once run."""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from orchestrator.study.kinds.common import short

__all__ = ["SECTIONS", "DERIVED", "CHECKS", "SweepCheck", "DesignSweepSpec", "DesignSweepResult", "value_text"]

#: Where a parameter goes: the system's vehicle, controller, road, or the design weights.
SECTIONS = ("parameters", "controller_parameters", "road", "weights")

#: Derived parameters: what each sets, and from what.
DERIVED = {
    "parameters.d": "Cs = 2 d sqrt(Ks Mb) (the damping ratio of eq 3.2)",
    "controller_parameters.soft_ratio": "C_soft = soft_ratio x C_hard",
}

#: Checks of a sweep's thesis claims, and the sweep kinds each applies to.
CHECKS = {
    "change": ("grid", "list", "contour"),
    "monotone": ("grid", "list", "contour"),
    "largest_gain": ("grid", "list"),
    "pareto_within": ("contour",),
    "on_contour": ("contour",),
    "select": ("contour",),
}


@dataclass(frozen=True)
class SweepCheck:
    """A thesis claim about a grid, list or contour sweep and the check (CHECKS) that tests it."""

    check: str
    text: str
    at: dict = field(default_factory=dict)          # path -> value: the points the claim is about
    reference: dict = field(default_factory=dict)   # change: what differs in the reference point
    acc: tuple | None = None                        # expected relative change (change), fractions
    dtl: tuple | None = None
    mode: str = "all"                               # change: "all" points or "any" point
    ranges: dict = field(default_factory=dict)      # pareto_within: path -> (low, high); select: candidates
    rtol: float | None = None                       # on_contour, select
    parameter: str | None = None                    # monotone, largest_gain
    sense: str = "increasing"                       # monotone: criterion against parameter
    criterion: str = "acc"
    rule: str = "least_acc"                         # select
    curve: str | None = None                        # pareto_within, select: which curve (default: each)
    thesis: dict = field(default_factory=dict)      # select: ACC, DTL, SWS and source
    target: float | None = None                     # on_contour: the SWS (default: the sweep's first target)
    best: str = ""                                  # largest_gain: the curve-naming path the gain is ordered by


@dataclass
class DesignSweepSpec:
    """A grid, list or contour sweep over a system's parameters (see the module doc)."""

    name: str
    kind: str                          # "grid", "list" or "contour"
    system: object                     # spec.SystemSpec: the base system
    axes: dict                         # path -> tuple of values (grid, contour); list: path -> values by case
    cases: list                        # every point (contour: every axis point), path -> value, in order
    curve: str | None = None           # the path along each curve; the other axes (and sws) name the curves
    design: str | None = None          # kinds.common.DESIGNS key, when weights are swept or solved
    weights: dict = field(default_factory=dict)  # fixed design weights
    alpha: float = 0.005
    sws_limit: float | None = None     # grid: a curve ends where SWS exceeds its first point's by this fraction
    solve: str | None = None           # contour: the path solved for
    solve_range: tuple = ()            # contour: (low, high), searched on a log scale
    targets: tuple = ()                # contour: target SWS values, m
    lines: tuple = ()                  # contour: values of `solve` drawn as lines of constant value
    claims: list = field(default_factory=list)

    @property
    def label_paths(self) -> list[str]:
        """The paths whose values name a curve (every axis but `curve`)."""
        return [p for p in self.axes if p != self.curve and len(set(self.axes[p])) > 1] if self.kind != "list" else []

    def curve_label(self, point: dict, target: float | None = None) -> str:
        parts = [f"{short(p)}={value_text(point[p])}" for p in self.label_paths]
        if target is not None and len(self.targets) > 1:
            parts.append(f"sws={target:g}")
        return ",".join(parts)

    @property
    def curve_names(self) -> tuple[str, ...]:
        """Names of the sweep's curves (empty when it has one), as claims refer to them: sweep.name."""
        if self.kind == "contour":
            names = [self.curve_label(c, t) for t in self.targets for c in self.cases]
        else:
            names = [self.curve_label(c) for c in self.cases]
        names = list(dict.fromkeys(names))
        return tuple(names) if len(names) > 1 else ()


def value_text(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


@dataclass
class DesignSweepResult:
    """A grid, list or contour sweep: one row per point with its parameters, acc (m/s^2),
    dtl (kN), sws (m), how it was evaluated, its status and why it is not used ('' if it is)."""

    spec: DesignSweepSpec
    points: pd.DataFrame
    findings: list = field(default_factory=list)
    lines: pd.DataFrame | None = None   # contour: the grid of constant-`solve` lines
    store: str = ""                     # the point store's file, if any
    from_store: int = 0                 # points taken from the store
    ran: int = 0                        # points run now
    notes: list = field(default_factory=list)

    @property
    def usable(self) -> pd.DataFrame:
        return self.points[self.points["reason"] == ""].reset_index(drop=True)

    def curve_frames(self, usable: bool = True) -> dict[str, pd.DataFrame]:
        """Each curve's points in the order of its `curve` axis, by name (the sweep's name,
        or name.curve when it has several)."""
        several = bool(self.spec.curve_names)
        out = {}
        for label, group in self.points.groupby("curve", sort=False):  # every curve, even one with no usable point
            if usable:
                group = group[group["reason"] == ""]
            out[f"{self.spec.name}.{label}" if several else self.spec.name] = group.reset_index(drop=True)
        return out
