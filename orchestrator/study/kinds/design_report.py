"""Files and report sections of grid, list and contour sweeps (``design_sweep``): ``<name>.csv`` (every point: its parameters, acc m/s^2, dtl kN,
sws m, how evaluated, status, reason), ``<name>-lines.csv`` (a contour's lines of
constant solved value), and ``<name>.png``: for a grid or list the criteria against
the curve parameter (one line per curve, Fig 3.2's style) and ACC against DTL; for a
contour ACC against DTL at equal SWS with lines of constant parameters (Figs 3.3, 3.5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import contour
from orchestrator.figures import new_figure  # off-screen, never through pyplot: a user's backend is left alone
from orchestrator.report.markdown import table
from orchestrator.study.kinds.common import short, unstable_count
from orchestrator.study.kinds.design_spec import DERIVED, DesignSweepResult

__all__ = ["write", "markdown"]

UNITS = {"acc": "ACC, m/s$^2$", "dtl": "DTL, kN", "sws": "SWS, m"}
#: Shown in thesis units on the plots (the CSV stays SI).
DISPLAY = {"Ks": (1e-3, "kN/m"), "Cs": (1e-3, "kNs/m"), "C_hard": (1e-3, "kNs/m"), "C_soft": (1e-3, "kNs/m"),
           "C_min": (1e-3, "kNs/m"), "C_max": (1e-3, "kNs/m"), "T_valve": (1e3, "ms"), "T_threshold": (1e3, "ms")}


def _shown(path: str, value: float) -> str:
    name = short(path)
    scale, unit = DISPLAY.get(name, (1.0, ""))
    return f"{name} = {value * scale:.3g}{' ' + unit if unit else ''}"


def _columns(result: DesignSweepResult) -> list[str]:
    spec = result.spec
    paths = list(spec.axes) + (["target", spec.solve] if spec.kind == "contour" else [])
    derived = [c for c in ("parameters.Cs", "controller_parameters.C_soft") if c in result.points]
    extra = [c for c in result.points.columns if c.startswith("ctrl.")] + \
        [c for c in ("converged", "evaluations") if c in result.points]
    return paths + derived + ["curve", "acc", "dtl", "sws", "evaluated", "status", "reason"] + extra + ["key"]


def write(result: DesignSweepResult, folder: Path) -> list[str]:
    name = result.spec.name
    points = result.points
    points[[c for c in _columns(result) if c in points]].to_csv(folder / f"{name}.csv", index=False,
                                                                 float_format="%.9g")
    files = [f"{name}.csv"]
    if result.lines is not None:
        result.lines.to_csv(folder / f"{name}-lines.csv", index=False, float_format="%.9g")
        files.append(f"{name}-lines.csv")
    if result.spec.kind == "contour":
        _plot_contour(result, folder / f"{name}.png")
    else:
        _plot_grid(result, folder / f"{name}.png")
    return [f"{name}.png"] + files


def _log(values) -> bool:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return len(v) > 1 and v.min() > 0 and v.max() / v.min() > 4


def _scale(path):
    return DISPLAY.get(short(path), (1.0, ""))


def _plot_grid(result: DesignSweepResult, path: Path) -> None:
    spec = result.spec
    x_path = spec.curve or next(iter(spec.axes))
    scale, unit = _scale(x_path)
    curves = result.curve_frames()
    fig = new_figure(figsize=(11, 8.5), constrained_layout=True)
    axes = fig.subplots(2, 2)
    for ax, c in zip(axes.flat[:3], ("sws", "acc", "dtl")):
        for label, frame in curves.items():
            ax.plot(frame[x_path] * scale, frame[c], ".-", lw=1, label=label[len(spec.name) + 1:] if label.startswith(spec.name + ".") else spec.name)
        ax.set_xlabel(f"{short(x_path)}{', ' + unit if unit else ''}")
        ax.set_ylabel(UNITS[c])
        if _log(result.points[x_path]):
            ax.set_xscale("log")
        ax.grid(True, which="both", lw=0.3)
    ax = axes.flat[3]
    for label, frame in curves.items():
        ax.plot(frame["dtl"], frame["acc"], ".-", lw=1, label=label[len(spec.name) + 1:] if label.startswith(spec.name + ".") else spec.name)
        if len(frame):
            ax.annotate(_shown(x_path, frame[x_path].iloc[0]), (frame["dtl"].iloc[0], frame["acc"].iloc[0]),
                        fontsize=6, color="0.4")
    ax.set_xlabel(UNITS["dtl"])
    ax.set_ylabel(UNITS["acc"])
    ax.grid(True, lw=0.3)
    if len(curves) <= 16:
        axes.flat[0].legend(fontsize=7, title=", ".join(map(short, spec.label_paths)) or None, title_fontsize=7)
    left_out = int((result.points["reason"] != "").sum())
    fig.suptitle(f"sweep {spec.name}: {len(result.points)} points ({left_out} not used)", fontsize=10)
    fig.savefig(path, dpi=120)


def _plot_contour(result: DesignSweepResult, path: Path) -> None:
    spec = result.spec
    axis, solve = spec.curve, spec.solve
    a_scale, a_unit = _scale(axis)
    s_scale, s_unit = _scale(solve)
    usable = result.usable
    curves = result.curve_frames()
    fig = new_figure(figsize=(13, 5.8), constrained_layout=True)
    (ax, side) = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    if result.lines is not None and len(result.lines):
        lines = result.lines[result.lines["reason"] == ""]
        for label, frame in lines.groupby("curve", sort=False):  # constant solved value, across the axis
            frame = frame.sort_values(axis)
            ax.plot(frame["dtl"], frame["acc"], ":", color="0.55", lw=0.9)
            ax.annotate(label.replace("=", " = "), (frame["dtl"].iloc[-1], frame["acc"].iloc[-1]), fontsize=7,
                        color="0.4", xytext=(3, 0), textcoords="offset points")
        others = [p for p in spec.axes if p != axis]
        for key, frame in lines.groupby([axis] + others, sort=False):  # constant axis values, across solve
            frame = frame.sort_values(solve)
            ax.plot(frame["dtl"], frame["acc"], "--", color="0.75", lw=0.8)
            value = key[0] if isinstance(key, tuple) else key
            ax.annotate(_shown(axis, value), (frame["dtl"].iloc[0], frame["acc"].iloc[0]), fontsize=7, color="0.4",
                        xytext=(0, -9), textcoords="offset points")
    for label, frame in curves.items():
        name = label[len(spec.name) + 1:] if label.startswith(spec.name + ".") else f"SWS = {spec.targets[0]:g} m"
        line, = ax.plot(frame["dtl"], frame["acc"], "o-", ms=2.5, lw=1.4, label=name)
        best = contour.pareto(frame["acc"], frame["dtl"])
        ax.plot(frame["dtl"][best], frame["acc"][best], "o", ms=5, mfc="none", color=line.get_color())
        step = max(1, len(frame) // 8)
        if len(curves) <= 3:
            for i in range(0, len(frame), step):
                ax.annotate(f"{frame[axis].iloc[i] * a_scale:.3g}", (frame["dtl"].iloc[i], frame["acc"].iloc[i]),
                            fontsize=6, color=line.get_color(), xytext=(2, 3), textcoords="offset points")
        side.plot(frame[axis] * a_scale, frame[solve] * s_scale, ".-", lw=1, color=line.get_color(), label=name)
        side.plot(frame[axis][best] * a_scale, frame[solve][best] * s_scale, "o", ms=5, mfc="none",
                  color=line.get_color())
    for finding in result.findings:
        if finding.claim.check == "on_contour" and len(finding.numbers):
            row = finding.numbers.iloc[0]
            ax.plot(row["DTL (kN)"], row["ACC (m/s^2)"], "ks", ms=6, mfc="none")
            ax.annotate("P" if "P" in finding.claim.text.split() else "design", (row["DTL (kN)"], row["ACC (m/s^2)"]),
                        xytext=(4, -10), textcoords="offset points", fontsize=8)
    ax.set_xlabel(UNITS["dtl"])
    ax.set_ylabel(UNITS["acc"])
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, title=f"equal SWS (numbers: {short(axis)}{', ' + a_unit if a_unit else ''}); "
                                "open circles: non-dominated", title_fontsize=7)
    ax.set_title(f"{spec.name}: ACC against DTL at equal working space", fontsize=10)
    side.set_xlabel(f"{short(axis)}{', ' + a_unit if a_unit else ''}")
    side.set_ylabel(f"{short(solve)} solved{', ' + s_unit if s_unit else ''}")
    if _log(result.points[axis]):
        side.set_xscale("log")
    if _log(usable[solve]) and usable[solve].max() / usable[solve].min() > 20:
        side.set_yscale("log")
    side.grid(True, which="both", lw=0.3)
    side.set_title("the member of each family with the target SWS", fontsize=10)
    fig.savefig(path, dpi=120)


def markdown(result: DesignSweepResult) -> list[str]:
    spec = result.spec
    what = {"grid": "grid", "list": "list of cases", "contour": "equal-workspace contour"}[spec.kind]
    axes = "; ".join(f"`{p}` " + (f"{len(v)} values {min(v):.4g} ... {max(v):.4g}" if len(v) > 3 else
                                  ", ".join(f"{x:g}" for x in v)) for p, v in spec.axes.items())
    lines = [f"## Sweep `{spec.name}`: {what} of system `{spec.system.name}`", "",
             f"- Parameters: {axes}" + (f"; along each curve: `{spec.curve}`" if spec.curve else "") + "."]
    derived = [f"`{p}`: {DERIVED[p]}" for p in [*spec.axes, spec.solve] if p in DERIVED]
    if derived:
        lines.append("- Derived: " + "; ".join(derived) + ".")
    if spec.kind == "contour":
        lines.append(f"- For each point and each target SWS ({', '.join(f'{t:g}' for t in spec.targets)} m), "
                     f"`{spec.solve}` is solved within {spec.solve_range[0]:g} ... {spec.solve_range[1]:g} (log "
                     "scale): exactly in the frequency domain for a linear system (vectorised regula falsi), else "
                     "by Brent's method on co-simulations of the first seed; a root whose SWS misses the target by "
                     f"more than {100 * contour.SWS_RTOL:g} % is not used."
                     + (f" Lines of constant `{spec.solve}`: {', '.join(f'{v:g}' for v in spec.lines)}."
                        if spec.lines else ""))
    if spec.design:
        lines.append(f"- The controller is redesigned at each point (design `{spec.design}`, fixed weights "
                     + ", ".join(f"{k} = {v:g}" for k, v in spec.weights.items()) + f", alpha = {spec.alpha:g}).")
    if spec.sws_limit is not None:
        lines.append(f"- A curve ends where its SWS exceeds its first point's by more than {100 * spec.sws_limit:g} %.")
    points = result.points
    failed = int((points["status"] == "failed").sum())
    how = ", ".join(f"{n} {k}" for k, n in points["evaluated"].replace("", "none").value_counts().items())
    unstable = unstable_count(points["reason"])
    aside = " (infeasible: no criteria, on no curve)" if unstable else ""
    lines.append(f"- {len(points)} points ({how}): {result.from_store} from the point store, {result.ran} run now"
                 + (f" (store `{result.store}`)" if result.store else "") + f"; {failed} failed, "
                 f"{unstable} with an unstable closed loop{aside}, "
                 f"{int((points['reason'] != '').sum())} not used in all.")
    lines += [f"- {n}" for n in result.notes]
    lines += ["", f"![{spec.name}]({spec.name}.png)", ""]
    if result.findings:
        lines += ["| thesis | check | verdict | why |", "|---|---|---|---|"]
        lines += [f"| {f.claim.text} | `{f.claim.check}` | **{f.verdict}** | {f.why} |" for f in result.findings]
        for f in result.findings:
            if len(f.numbers):
                lines += ["", f"Numbers behind `{f.claim.check}` ({f.claim.text[:60]}...):" if len(f.claim.text) > 60
                          else f"Numbers behind `{f.claim.check}` ({f.claim.text}):", "", *table(_trim(f.numbers))]
        lines.append("")
    shown = points[[c for c in _columns(result) if c in points and c not in ("key", "status")]]
    shown = shown.rename(columns={c: short(c) for c in shown.columns if "." in c})
    lines += [f"Points (all {len(points)} in `{spec.name}.csv`):" if len(points) > 40 else "Points:", "",
              *table(_trim(shown.rename(columns={"acc": "ACC (m/s^2)", "dtl": "DTL (kN)", "sws": "SWS (m)"})))]
    return lines


def _trim(frame: pd.DataFrame, n: int = 40) -> pd.DataFrame:
    if len(frame) <= n:
        return frame
    rows = np.unique(np.linspace(0, len(frame) - 1, n).round().astype(int))
    return frame.iloc[rows]
