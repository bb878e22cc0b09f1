"""Study kind preview_designs: chapter 7's active half-car laws (orchestrator.control.preview),
the thesis's K_AU and K_AC, an uncorrelated design, correlated designs on Pade models and
the exact-delay design, all evaluated with the exact delay on the scenario's road; with
`sws`, Fig 7.2's curves at that rear working space, a point per (law, q_tyre), each a task
on the study's executor.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import linear, pade
from orchestrator.control import preview
from orchestrator.errors import SimulationError
from orchestrator.fmi.variables import enum_name, parameter_defaults
from orchestrator.report.markdown import pct, table
from orchestrator.report.plots import acc_dtl_figure
from orchestrator.study import values as read
from orchestrator.study.evaluate import road_psd
from orchestrator.study.execute import Executor, Task
from orchestrator.study.points import point_key

__all__ = ["KINDS", "PreviewDesignSpec", "DesignTable", "parse", "run", "curves", "write", "markdown"]

KINDS = {"preview_designs": ("name", "kind", "uncorrelated", "correlated", "pade", "alpha", "sws", "q_tyre", "points",
                             "curves")}
ON_ACC_DTL = False  # its curves are of the rear end only: drawn on their own (Fig 7.2)


@dataclass
class PreviewDesignSpec:
    """Chapter 7's active half-car laws (orchestrator.control.preview): the thesis's K_AU and K_AC,
    an uncorrelated design, correlated designs on Pade models and the exact-delay design,
    all evaluated with the exact delay on the scenario's road."""
    name: str
    kind: str
    uncorrelated: tuple[float, float]   # (tyre, suspension) weights, thesis units, rho = 1
    correlated: tuple[float, float]
    pade: tuple[str, ...]               # pade.APPROXIMATIONS
    alpha: float                        # cycles/m, filtered white-noise design road
    road_fmu: Path
    road_values: dict
    sws: float | None = None            # m: Fig 7.2's curves at this rear working space (None: no curves)
    q_tyre: tuple[float, float] = (1000.0, 20000.0)   # their tyre weights, log-spaced over `points`
    points: int = 6
    curves: tuple[str, ...] = ()        # preview.CURVE_LAWS drawn

    @property
    def laws(self) -> tuple[str, ...]:
        """The curves a claim can name (sweep.law)."""
        return self.curves if self.sws is not None else ()

    @property
    def curve_names(self) -> tuple[str, ...]:
        return self.laws


@dataclass
class DesignTable:
    """A preview_designs sweep: one row per law (preview.compare_designs) and the
    phase error of each Pade approximation against the exact delay."""

    spec: PreviewDesignSpec
    designs: pd.DataFrame
    phase_errors: pd.DataFrame
    curves: pd.DataFrame | None = None  # Fig 7.2: one row per (law, q_tyre) at the spec's rear SWS

    @property
    def usable(self) -> dict[str, pd.DataFrame]:
        """Each law's curve: its points with a design, in q_tyre order (acc, dtl, sws at the rear)."""
        if self.curves is None:
            return {}
        good = self.curves[self.curves["reason"] == ""]
        return {law: good[good["law"] == law].sort_values("q_tyre").reset_index(drop=True)
                for law in self.spec.curves}


def parse(ctx, raw, path: str, name: str, kind: str, scope) -> PreviewDesignSpec:
    """A preview_designs [[sweeps]] table, checked (its keys are checked by the loader)."""
    road_fmu, road = scope.road_fmu, scope.road

    def weights(key, default):
        value = raw.get(key, list(default))
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 for v in value)):
            raise ctx.error(f"{path}.{key}", value, "[q_tyre, q_suspension], two weights > 0 (thesis units, rho = 1)")
        return float(value[0]), float(value[1])

    approximations = raw.get("pade", ["standard-4", "thesis-4"])
    if not isinstance(approximations, list) or not approximations:
        raise ctx.error(f"{path}.pade", approximations, "a non-empty array of delay approximations, e.g. "
                                                        '["standard-4", "thesis-4"]')
    for j, text in enumerate(approximations):
        read.choice(ctx, text, f"{path}.pade[{j}]", pade.APPROXIMATIONS)
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")
    road_values = {**parameter_defaults(road_fmu), **road}
    if enum_name(road_fmu, "source", road_values["source"]) in ("file", "step"):
        raise ctx.error("road.source", enum_name(road_fmu, "source", road_values["source"]),
                        f"{path} evaluates the laws on a road spectrum: single_slope, two_slope or iso8608")
    curve_keys = [key for key in ("q_tyre", "points", "curves") if key in raw]
    if "sws" not in raw and curve_keys:
        raise ctx.error(f"{path}.{curve_keys[0]}", raw[curve_keys[0]], "goes with sws (the rear working space of "
                                                                        "the curves)")
    sws, q_tyre, points, curves = None, (1000.0, 20000.0), 6, ()
    if "sws" in raw:
        sws = read.positive(ctx, raw["sws"], f"{path}.sws", "a working space in m")
        q_tyre = read.value_range(ctx, raw.get("q_tyre", list(q_tyre)), f"{path}.q_tyre", "tyre-deflection weights, rho = 1")
        points = read.points(ctx, raw, path, points)
        curves = raw.get("curves", list(preview.CURVE_LAWS))
        if not isinstance(curves, list) or not curves or len(set(curves)) != len(curves):
            raise ctx.error(f"{path}.curves", curves, f"a non-empty array of distinct laws ({', '.join(preview.CURVE_LAWS)})")
        for j, law in enumerate(curves):
            read.choice(ctx, law, f"{path}.curves[{j}]", preview.CURVE_LAWS)
    return PreviewDesignSpec(name=name, kind="preview_designs", uncorrelated=weights("uncorrelated", (4700, 300)),
                             correlated=weights("correlated", (5000, 400)), pade=tuple(approximations), alpha=alpha,
                             road_fmu=road_fmu, road_values=road_values, sws=sws, q_tyre=q_tyre, points=points,
                             curves=tuple(curves))


def run(spec: PreviewDesignSpec, scenario, executor: Executor) -> DesignTable:
    """The designs compared (in this process: a few seconds), then each curve point as a task."""
    executor.say(f"sweep {spec.name}: chapter-7 designs, evaluated with the exact delay")
    a, V, road = scenario.analysis, spec.road_values["V"], road_psd(spec)
    try:
        designs = preview.compare_designs(road, V, spec.uncorrelated, spec.correlated, spec.pade,
                                          alpha=spec.alpha, band=a.band, weighting=a.weighting)
    except (ValueError, linear.UnstableClosedLoop) as exc:
        raise SimulationError(f"sweep '{spec.name}': {exc}") from None
    curves = None
    if spec.sws is not None:
        tasks = [Task(point_key({"law": law, "q_tyre": float(q)}), f"{law} at q_tyre = {q:.4g}",
                      preview.equal_workspace_point, (law, float(q), spec.sws, road, V, spec.alpha, a.band, a.weighting))
                 for law in spec.curves for q in np.geomspace(*spec.q_tyre, spec.points)]
        described = {"spec": asdict(spec), "analysis": [a.weighting, list(a.band)]}
        records = executor.points(spec.name, described, tasks)
        failed = [r for r in records.values() if r["status"] == "failed"]
        if failed:  # a curve point's search reports no solution as a row; anything else is a fault
            raise SimulationError(f"sweep '{spec.name}': {failed[0]['label']}: {failed[0]['error']}")
        curves = pd.DataFrame([records[t.key]["result"] for t in tasks])
    return DesignTable(spec=spec, designs=designs, phase_errors=preview.phase_errors(V, spec.pade), curves=curves)


def curves(result: DesignTable) -> dict[str, pd.DataFrame]:
    """Fig 7.2's curves by sweep.law (none without sws)."""
    return {f"{result.spec.name}.{law}": frame for law, frame in result.usable.items()}


def write(result: DesignTable, folder: Path, metrics: pd.DataFrame) -> list[str]:
    """The designs (name.csv), the approximations' phase errors (table and plot), Fig 7.2's curves."""
    name, spec = result.spec.name, result.spec
    result.designs.to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
    result.phase_errors.to_csv(folder / f"{name}_phase.csv", index=False, float_format="%.6g")
    preview.plot_phase_errors(folder / f"{name}_phase.png", spec.road_values["V"], spec.pade)
    files = [f"{name}.csv", f"{name}_phase.csv", f"{name}_phase.png"]
    if result.curves is not None:
        result.curves.to_csv(folder / f"{name}_curves.csv", index=False, float_format="%.9g")
        _plot_fig72(result, metrics, folder / f"{name}_fig72.png")
        files += [f"{name}_curves.csv", f"{name}_fig72.png"]
    return files


def _plot_fig72(sweep: DesignTable, metrics: pd.DataFrame, path: Path) -> None:
    """Fig 7.2: the active laws' curves at equal rear SWS, and every system's rear point (its own SWS)."""
    frames = [pd.DataFrame({"curve": law, "acc": frame["acc"], "dtl": frame["dtl"]})
              for law, frame in sweep.usable.items() if len(frame)]
    curves = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["curve", "acc", "dtl"])
    acc_dtl_figure(metrics[metrics["system"].str.endswith("-rear")], curves,
                   f"rear of the vehicle: active laws at rear SWS = {sweep.spec.sws:g} m (exact delay); "
                   "systems co-simulated at their own SWS", path)


def markdown(sweep: DesignTable, study) -> list[str]:
    """The sweep's section of the study's report."""
    spec, t = sweep.spec, sweep.designs
    name = spec.name
    by = dict(zip(t["design"], t.itertuples(index=False)))
    printed_ac, exact = by["K_AC (thesis, as printed)"], by["exact-delay design"]
    printed_au = by["K_AU (thesis, as printed)"]
    shown = t[["design", "designed on", "J_model", "grad_norm", "J_exact", "rear_ACC", "rear_DTL", "rear_SWS",
               "front_ACC", "front_DTL", "front_SWS", "verdict"]]
    without = t[t["verdict"] != ""]
    lines = [
        f"## Sweep `{name}`: wheelbase-preview laws evaluated with the exact delay", "",
        f"- Active half car (Table 7.1), limited-state law 7.32-7.33, designed on filtered white noise "
        f"(alpha = {spec.alpha:g} cycles/m) at V = {spec.road_values['V']:g} m/s: uncorrelated at q = "
        f"{spec.uncorrelated[0]:g} / {spec.uncorrelated[1]:g} (tyre / suspension), correlated at "
        f"{spec.correlated[0]:g} / {spec.correlated[1]:g}, front gains on rear measurements held at zero; rho = 1.",
        "- J_model: the index each law minimises, on the model it was designed on (a printed matrix: that "
        "model's index at its gains, and the gradient over the gains its search was free to change). J_exact: "
        "the same index with the rear road exactly delayed, at the correlated weights for every row. "
        "Criteria: exact frequency domain, rear road e^(-j w l/V) times the front, on the scenario's road.",
        (f"- The exact-delay design: **{exact.verdict}** at these weights (below the table)." if exact.verdict else
         f"- The exact-delay design reaches J_exact = {exact.J_exact:.6g} against K_AC's {printed_ac.J_exact:.6g} "
         f"({pct(exact.J_exact, printed_ac.J_exact)}): "
         + ("at or below it." if exact.J_exact <= printed_ac.J_exact else "**above it**.")),
        f"- K_AC against K_AU, rear: ACC {pct(printed_ac.rear_ACC, printed_au.rear_ACC)}, DTL "
        f"{pct(printed_ac.rear_DTL, printed_au.rear_DTL)}, SWS {pct(printed_ac.rear_SWS, printed_au.rear_SWS)}.",
        "", *table(shown), "",
        *[f"- {row.design}: {row.evidence}." for row in without.itertuples(index=False)],
        *([""] if len(without) else []),
        f"Gains (kN/m, kNs/m; `Kf_*` front force, `Kr_*` rear force) in `{name}.csv`.", "",
        "Phase error of each delay approximation against the exact delay (degrees):", "",
        *table(sweep.phase_errors.drop(columns=["kind", "order"])), "",
        f"![{name}_phase]({name}_phase.png)",
    ]
    if sweep.curves is not None:
        c = sweep.curves
        lines += ["", f"Fig 7.2's active curves: each law designed at q_tyre from {spec.q_tyre[0]:g} to "
                      f"{spec.q_tyre[1]:g} with q_suspension solved so that the rear SWS (exact delay) is "
                      f"{spec.sws:g} m; `uncorrelated` as K_AU, `pade-thesis` as K_AC (the thesis's Pade set, front "
                      "gains on rear measurements held at zero), `exact` against the exact-delay index "
                      f"(`{name}_curves.csv`).", "",
                  *table(c[["law", "q_tyre", "q_suspension", "acc", "dtl", "sws", "front_ACC", "front_DTL",
                             "front_SWS", "reason"]].rename(columns={"acc": "rear_ACC", "dtl": "rear_DTL",
                                                                     "sws": "rear_SWS"})),
                  "", f"![{name}_fig72]({name}_fig72.png)"]
    return lines
