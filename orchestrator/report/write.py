"""Write a study's results: metrics.csv, report.md, one PSD plot per system
(overlaid with the scenario's reference system, if it names one), for a
continuously variable damper its force-velocity plot (fv_<name>.png), for a
switchable one a second of its switching (switching_<name>.png), for each
sweep its points (<name>.csv, and Fig 4.3's plot for an equal_workspace
sweep), with sweeps curves.csv and acc_dtl.png (every system as a point and
every curve), and, if asked, timeseries.csv. `fig92` draws the ACC-DTL chart
of several results folders side by side (Fig 9.2).

Everything is written into a hidden sibling folder holding an INCOMPLETE
marker and renamed into place only once complete, so an interrupted run never
leaves a result that looks finished; `clear_previous` removes the outputs of
an earlier run before a new one starts.
"""

from __future__ import annotations

import hashlib
import os
from datetime import datetime, timezone
from pathlib import Path

# figures are drawn on matplotlib.figure.Figure, never through pyplot, so a user's backend is left alone
from matplotlib.figure import Figure
import numpy as np
import pandas as pd

from orchestrator.analysis import linear
from orchestrator.control import preview
from orchestrator.study import response
from orchestrator.report import folders as results
from orchestrator.report.folders import MARKER  # noqa: F401 (part of this module's interface)
from orchestrator.control.sweep import plot_fig43
from orchestrator.errors import ConfigError
from orchestrator.study.scenario import CRITERIA, enum_name
from orchestrator.study.run import (
    PLOT_VARIABLES,
    TIE,
    CurveResult,
    DesignTable,
    StudyResult,
    SweepResult,
    SystemResult,
    curve_table,
)
from orchestrator.fmi.system import model_description
from orchestrator.report import sweeps as sweep_report
from orchestrator.study.sweeps import DesignSweepResult

__all__ = ["clear_previous", "write", "metrics_table", "plot_acc_dtl", "fig92", "MARKER"]

#: Files that identify a folder as results of an earlier run (safe to replace).
RESULT_FILES = ("metrics.csv", "report.md")
UNITS = {"ACC": "m/s^2", "DTL": "kN", "SWS": "m"}
NAMES = {"ACC": "weighted rms body acceleration", "DTL": "rms dynamic tyre load",
         "SWS": "rms suspension working space"}


# ------------------------------------------------------------------- folders

def clear_previous(out: Path) -> None:
    """Remove an earlier run's results so none outlive a failed new run (results.clear_previous)."""
    results.clear_previous(out, RESULT_FILES)


def write(result: StudyResult, out: Path) -> list[str]:
    """Write all outputs to `out` (replaced whole, results.write_folder); returns the file names."""
    return results.write_folder(out, lambda folder: _write_all(result, folder), RESULT_FILES)


def _write_all(result: StudyResult, folder: Path) -> list[str]:
    if result.responses:
        return _write_responses(result, folder)
    files = ["metrics.csv"]
    metrics = metrics_table(result)
    metrics.to_csv(folder / "metrics.csv", index=False, float_format="%.6g")
    reference = next((s for s in result.systems if s.spec.name == result.scenario.reference), None)
    for system in result.systems:
        name = f"psd_{system.spec.name}.png"
        _plot(system, result, folder / name, None if system is reference else reference)
        files.append(name)
    for system in result.systems:
        files += _damper_plots(system, folder)
    if result.scenario.timeseries:
        _timeseries(result).to_csv(folder / "timeseries.csv", index=False, float_format="%.9g")
        files.append("timeseries.csv")
    for sweep in result.sweeps:
        name = sweep.spec.name
        if isinstance(sweep, DesignTable):
            sweep.designs.to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
            sweep.phase_errors.to_csv(folder / f"{name}_phase.csv", index=False, float_format="%.6g")
            preview.plot_phase_errors(folder / f"{name}_phase.png", sweep.spec.road_values["V"], sweep.spec.pade)
            files += [f"{name}.csv", f"{name}_phase.csv", f"{name}_phase.png"]
            if sweep.curves is not None:
                sweep.curves.to_csv(folder / f"{name}_curves.csv", index=False, float_format="%.9g")
                _plot_fig72(sweep, metrics, folder / f"{name}_fig72.png")
                files += [f"{name}_curves.csv", f"{name}_fig72.png"]
            continue
        if isinstance(sweep, DesignSweepResult):  # grid, list, contour (orchestrator.report.sweeps)
            files += sweep_report.write(sweep, folder)
            continue
        if isinstance(sweep, CurveResult):
            sweep.points.to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
            files.append(f"{name}.csv")
            continue
        plot_fig43(sweep.usable, folder / f"{name}.png", sws=sweep.spec.sws)
        _sweep_points(sweep).to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
        files += [f"{name}.png", f"{name}.csv"]
    if any(not isinstance(sweep, DesignTable) for sweep in result.sweeps):
        curves = curve_table(result)
        curves.to_csv(folder / "curves.csv", index=False, float_format="%.9g")
        fig = Figure(figsize=(7.5, 5.5), constrained_layout=True)
        ax = fig.subplots()
        plot_acc_dtl(ax, metrics, curves)
        ax.set_title(result.scenario.title, fontsize=9)
        fig.savefig(folder / "acc_dtl.png", dpi=120)
        files += ["curves.csv", "acc_dtl.png"]
    (folder / "report.md").write_text(_markdown(result, files), encoding="utf-8")
    return ["report.md"] + files


def _write_responses(result: StudyResult, folder: Path) -> list[str]:
    """A response study: the time histories (responses.csv), one plot of them and report.md."""
    sc = result.scenario
    response.table(result.responses).to_csv(folder / "responses.csv", index=False, float_format="%.9g")
    response.plot(result.responses, sc.analysis.signals, folder / "responses.png", title=sc.title)
    files = ["responses.csv", "responses.png"]
    (folder / "report.md").write_text(_response_markdown(result, files), encoding="utf-8")
    return ["report.md"] + files


def _response_markdown(result: StudyResult, files: list[str]) -> str:
    sc, sim = result.scenario, result.scenario.simulation
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    first = result.responses[0]
    lines = [f"# {sc.title}", "", f"Scenario `{sc.path}`, run {stamp}.", "",
             "## Conditions", "",
             f"- Simulation: {sim.stop_time:g} s, communication step {sim.step:g} s, master mode `{sim.mode}`; "
             f"time is measured from the front wheel's contact with the step (simulation time "
             f"{response.front_contact(first.spec):g} s); the rear wheel meets it {first.rear_contact:.4g} s later "
             "(wheelbase / V).", "",
             "| system | vehicle | vehicle parameters set | road |", "|---|---|---|---|"]
    lines += _systems_rows([r.spec for r in result.responses])
    lines += ["", "## Largest excursions", "",
              "Largest |value| of each signal (SI: m/s^2, N, m) before the rear wheel's contact and after it.", "",
              *_table(_excursion_table(result.responses, sim.step))]
    if result.findings:
        lines += ["", "## Claims", "", "| thesis | subject | reference | verdict | why |", "|---|---|---|---|---|"]
        lines += [f"| {f.claim.text} | {f.claim.subject} | {f.claim.reference} | **{f.verdict}** | {f.why} |"
                  for f in result.findings]
        for k, f in enumerate(result.findings):
            lines += ["", f"Numbers behind claim {k + 1}:", "", *_table(f.numbers)]
    if sc.notes:
        lines += ["", "## Notes", "", *[f"- {n}" for n in sc.notes]]
    lines += ["", "## Responses", "", "![responses](responses.png)", "",
              "## Files", "", *[f"- [{f}]({f})" for f in files], ""]
    return "\n".join(lines)


def _excursion_table(responses, step: float) -> pd.DataFrame:
    rows = []
    for r in responses:
        end = float(r.record["time"].iloc[-1])
        # the rear wheel meets the step at the first communication point at or after its contact time
        before = response.excursions(r, (0.0, r.rear_contact - 0.5 * step))
        after = response.excursions(r, (r.rear_contact - 0.5 * step, end))
        rows += [{"system": r.spec.name, "signal": name, "before rear contact": before[name],
                  "after rear contact": after[name]} for name in before]
    return pd.DataFrame(rows)


# ------------------------------------------------------------------- tables

def metrics_table(result: StudyResult) -> pd.DataFrame:
    """One row per system: estimates and intervals, then exact and thesis
    values where any system has them (ACC m/s^2, DTL kN, SWS m). A linear
    system with an unstable closed loop has NaN exact values, and exact_note
    (a column only then) says so with its rightmost eigenvalue."""
    rows = []
    for s in result.systems:
        row = {"system": s.spec.name}
        for c in CRITERIA:
            m = s.metrics[c]
            row.update({c: m.value, f"{c}_lo": m.lo, f"{c}_hi": m.hi})
        rows.append(row)
    table = pd.DataFrame(rows)
    if any(s.exact or s.unstable is not None for s in result.systems):
        for c in CRITERIA:
            table[f"exact_{c}"] = [s.exact[c] if s.exact else np.nan for s in result.systems]
    if any(s.unstable is not None for s in result.systems):
        table["exact_note"] = [linear.unstable_reason(s.unstable) if s.unstable is not None else ""
                               for s in result.systems]
    if any(s.spec.thesis for s in result.systems):
        for c in CRITERIA:
            table[f"thesis_{c}"] = [s.spec.thesis.values.get(c, np.nan) if s.spec.thesis else np.nan
                                    for s in result.systems]
    return table


def _timeseries(result: StudyResult) -> pd.DataFrame:
    """The analysed record of the first seed of every system, on one time axis."""
    samples = result.scenario.simulation.samples
    first = result.systems[0].first_record.iloc[:samples]
    table = pd.DataFrame({"time": first["time"].to_numpy()})
    for s in result.systems:
        frame = s.first_record.iloc[:samples]
        for column in frame.columns.drop("time"):
            table[f"{s.spec.name}/{column}"] = frame[column].to_numpy()
    return table


def _sweep_points(sweep: SweepResult) -> pd.DataFrame:
    """Every point a sweep found, law by law, with why it is left out of the plot and the findings, if it is."""
    reasons = {(r.law, r.q1): r.reason for r in sweep.omitted.itertuples()}
    frames = []
    for law, frame in sweep.curves.items():
        frame = frame.copy()
        frame.insert(0, "law", law)
        frame["left_out"] = [reasons.get((law, q), "") for q in frame.get("q1", [])]
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


# -------------------------------------------------------------------- plots

SCATTER_POINTS = 20000  # most points a force-velocity scatter draws

def _plot(system: SystemResult, result: StudyResult, path: Path, reference: SystemResult | None = None) -> None:
    """Weighted body-acceleration PSD and tyre-load PSD, band shaded, exact and the reference system overlaid."""
    lo, hi = result.scenario.analysis.band
    f = system.frequency
    shown = (f >= lo / 1.5) & (f <= hi * 1.5)
    seeds = len(result.scenario.simulation.seeds)
    fig = Figure(figsize=(11, 4.2), constrained_layout=True)
    axes = fig.subplots(1, 2)
    panels = [("ACC", f"weighted body acceleration ({result.scenario.analysis.weighting}), (m/s$^2$)$^2$/Hz"),
              ("DTL", "dynamic tyre load, kN$^2$/Hz")]
    for ax, (c, label) in zip(axes, panels):
        ax.loglog(f[shown], system.spectra[c][shown], lw=0.8,
                  label=f"simulated (periodogram, mean of {seeds} seed{'s' if seeds > 1 else ''})")
        if system.exact_spectra is not None:
            ax.loglog(f[shown], system.exact_spectra[c][shown], "k--", lw=1.0, label="exact (frequency domain)")
        if reference is not None:
            g = reference.frequency
            near = (g >= lo / 1.5) & (g <= hi * 1.5)
            ax.loglog(g[near], reference.spectra[c][near], color="0.45", lw=0.8,
                      label=f"{reference.spec.name} (reference), {c} = {reference.metrics[c].value:#.4g}")
        ax.axvspan(lo, hi, color="0.92", zorder=0, label=f"criteria band {lo:g}-{hi:g} Hz")
        ax.set_xlim(lo / 1.5, hi * 1.5)
        ax.set_xlabel("frequency, Hz")
        ax.set_ylabel(label)
        m = system.metrics[c]
        ax.set_title(f"{c} = {m.value:#.4g} {UNITS[c].replace('^2', '²')}" +
                     (f" (exact {system.exact[c]:#.4g})" if system.exact else
                      f" ({linear.UNSTABLE}: no exact value)" if system.unstable is not None else ""))
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{system.spec.name}: {result.scenario.title}", fontsize=10)
    fig.savefig(path, dpi=120)


def _damper_plots(system: SystemResult, folder: Path) -> list[str]:
    """The plot of the system's controller (PLOT_VARIABLES), if its first record has the variables."""
    controller = system.spec.controller
    if controller not in DAMPER_PLOTS or not set(PLOT_VARIABLES[controller]) <= set(system.first_record.columns):
        return []
    prefix, plot = DAMPER_PLOTS[controller]
    name = f"{prefix}_{system.spec.name}.png"
    plot(system, folder / name)
    return [name]


def _plot_force_velocity(system: SystemResult, path: Path) -> None:
    """Damper force against suspension velocity over the first seed's record, with the valve's limits
    (Figs 5.2, 6.5)."""
    frame, car = system.first_record, system.spec.vehicle_values
    v, force = frame["car.suspension_velocity"].to_numpy(), frame["car.damper_force"].to_numpy() / 1e3
    stride = max(1, len(v) // SCATTER_POINTS)  # drawing more points than the figure resolves only costs time
    fig = Figure(figsize=(6.5, 4.8), constrained_layout=True)
    ax = fig.subplots()
    ax.scatter(v[::stride], force[::stride], s=1, alpha=0.3, lw=0, rasterized=True,
               label="first seed, every communication step" if stride == 1 else f"first seed, every {stride}th step")
    edge, top = 1.05 * np.max(np.abs(v)), 1.1 * np.max(np.abs(force))
    for key, style in (("C_min", ":"), ("C_max", "--")):
        ax.plot([-edge, edge], [-edge * car[key] / 1e3, edge * car[key] / 1e3], "k" + style, lw=0.8,
                label=f"{key} = {car[key] / 1e3:g} kNs/m")
    ax.set_xlim(-edge, edge)
    ax.set_ylim(-top, top)
    ax.axhline(0.0, color="0.7", lw=0.5)
    ax.axvline(0.0, color="0.7", lw=0.5)
    ax.set_xlabel("suspension velocity z1' - z2', m/s")
    ax.set_ylabel("damper force, kN (positive in compression)")
    ax.set_title(f"{system.spec.name}: force against velocity", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", markerscale=8)
    fig.savefig(path, dpi=120)


def _plot_switching(system: SystemResult, path: Path) -> None:
    """The first second of the record: body and relative velocity, demanded and actual coefficient (Figs 6.3, 6.4)."""
    frame = system.first_record
    frame = frame[frame["time"] < frame["time"].iloc[0] + 1.0]
    t = frame["time"].to_numpy()
    body, wheel = frame["car.body_velocity"].to_numpy(), frame["car.wheel_velocity"].to_numpy()
    fig = Figure(figsize=(8, 5.5), constrained_layout=True)
    (top, bottom) = fig.subplots(2, 1, sharex=True)
    top.plot(t, body, lw=1.0, label="body velocity z2'")
    top.plot(t, body - wheel, lw=1.0, label="relative velocity z2' - z1'")
    top.axhline(0.0, color="0.7", lw=0.5)
    top.set_ylabel("m/s")
    top.legend(fontsize=8)
    bottom.plot(t, frame["ctrl.damping_demand"] / 1e3, drawstyle="steps-post", lw=2.5, alpha=0.45,
                label="demanded")
    bottom.plot(t, frame["car.damping_coefficient"] / 1e3, lw=1.0, label="actual (after the valve)")
    bottom.set_ylabel("damping coefficient, kNs/m")
    bottom.set_xlabel("time, s")
    bottom.legend(fontsize=8)
    top.set_title(f"{system.spec.name}: one second of switching", fontsize=10)
    fig.savefig(path, dpi=120)


#: File prefix and plot for each controller in PLOT_VARIABLES.
DAMPER_PLOTS = {"ClippedOptimal": ("fv", _plot_force_velocity), "Karnopp": ("switching", _plot_switching)}


def plot_acc_dtl(ax, points: pd.DataFrame, curves: pd.DataFrame) -> None:
    """ACC against DTL: systems (metrics.csv rows: system, ACC, DTL) as labelled
    points and curves (curves.csv rows: curve, acc, dtl) as lines."""
    for name, frame in curves.groupby("curve", sort=False):
        ax.plot(frame["dtl"], frame["acc"], marker=".", lw=1.0, label=name)
    ax.scatter(points["DTL"], points["ACC"], marker="o", s=18, color="k", zorder=3, label="systems")
    if {"thesis_ACC", "thesis_DTL"} <= set(points.columns):
        ax.scatter(points["thesis_DTL"], points["thesis_ACC"], marker="s", s=22, facecolors="none",
                   edgecolors="C3", zorder=3, label="the thesis's values")
    for row in points.itertuples():
        ax.annotate(row.system, (row.DTL, row.ACC), xytext=(3, 3), textcoords="offset points", fontsize=7)
    ax.set_xlabel("DTL, rms dynamic tyre load (kN)")
    ax.set_ylabel("ACC, weighted rms body acceleration (m/s$^2$)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def _plot_fig72(sweep: DesignTable, metrics: pd.DataFrame, path: Path) -> None:
    """Fig 7.2: the active laws' curves at equal rear SWS, and every system's rear point (its own SWS)."""
    frames = [pd.DataFrame({"curve": law, "acc": frame["acc"], "dtl": frame["dtl"]})
              for law, frame in sweep.usable.items() if len(frame)]
    curves = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["curve", "acc", "dtl"])
    fig = Figure(figsize=(7.5, 5.5), constrained_layout=True)
    ax = fig.subplots()
    plot_acc_dtl(ax, metrics[metrics["system"].str.endswith("-rear")], curves)
    ax.set_title(f"rear of the vehicle: active laws at rear SWS = {sweep.spec.sws:g} m (exact delay); "
                 "systems co-simulated at their own SWS", fontsize=9)
    fig.savefig(path, dpi=120)


def fig92(folders: list[Path], out: Path) -> Path:
    """Fig 9.2: the ACC-DTL chart of each results folder (its metrics.csv and,
    if it has one, curves.csv) side by side, written to `out` (PNG) whole or not at all."""
    panels = []
    for folder in map(Path, folders):
        metrics, curves = folder / "metrics.csv", folder / "curves.csv"
        if not metrics.is_file():
            raise ConfigError(f"{folder}: no metrics.csv, so not a finished results folder "
                              f"(run its scenario first, e.g. make scenario NAME={folder.name})")
        table = _read_csv(metrics, ("system", "ACC", "DTL"))
        panels.append((folder.name, table, _read_csv(curves, ("curve", "acc", "dtl")) if curves.is_file()
                       else pd.DataFrame(columns=["curve", "acc", "dtl"])))
    if not panels:
        raise ConfigError("fig92: give at least one results folder")
    fig = Figure(figsize=(5.5 * len(panels), 4.8), constrained_layout=True)
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (name, table, curves) in zip(axes[0], panels):
        plot_acc_dtl(ax, table, curves)
        ax.set_title(name if len(curves) else f"{name} (no curves.csv: systems only)", fontsize=10)
    out = Path(out)
    partial = out.with_name(f".{out.name}.partial-{os.getpid()}.png")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(partial, dpi=120)
        os.replace(partial, out)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot be written ({exc.strerror or exc})") from None
    finally:
        partial.unlink(missing_ok=True)
    return out


def _read_csv(path: Path, columns) -> pd.DataFrame:
    """A results CSV with the columns a chart needs, or one ConfigError line."""
    try:
        table = pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ConfigError(f"{path}: cannot be read as CSV ({exc})") from None
    if not set(columns) <= set(table.columns):
        raise ConfigError(f"{path}: columns {', '.join(columns)} are required; it has {', '.join(table.columns)}")
    return table


# ----------------------------------------------------------------- markdown

def _pct(a, b) -> str:
    return f"{100.0 * (a - b) / b:+.2f} %"


def _fmt(v) -> str:
    return f"{v:#.4g}"


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _road_description(values: dict, fmu: Path, sampled: bool = True) -> str:
    source = enum_name(fmu, "source", values["source"])
    keys = {"single_slope": ("G", "p", "n_co"), "two_slope": ("G", "n0", "p1", "p2", "n_co"),
            "iso8608": ("iso_class", "n_co"), "file": ("file",), "step": ("step_height", "step_time")}[source]
    parts = []
    for k in keys:
        v = enum_name(fmu, k, values[k]) if k == "iso_class" else values[k]
        parts.append(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}")
    return (f"{source}: " + ", ".join(parts) + f"; V = {values['V']:g} m/s"
            + (f", ds = {values['ds']:.6g} m" if sampled else ""))


def _systems_rows(specs) -> list[str]:
    """Rows of the conditions table: each system's vehicle, the parameters it sets and its road."""
    rows = []
    for spec in specs:
        params = ", ".join(f"{k} = {_enum_or_value(spec.vehicle_fmu, k, v)}"
                           for k, v in spec.vehicle_parameters.items()) or "(defaults)"
        vehicle = spec.vehicle
        if spec.controller:
            vehicle += f" + {spec.controller}"
            params += "; controller: " + (", ".join(f"{k} = {v:.6g}" for k, v in spec.controller_parameters.items())
                                          or "(defaults)")
        rows.append(f"| {spec.name} | {vehicle} | {params} | {_road_description(spec.road_values, spec.road_fmu)} |")
    return rows


def _enum_or_value(fmu: Path, name: str, value):
    """An enumeration parameter by its item name, anything else as it is."""
    var = next((v for v in model_description(fmu).modelVariables if v.name == name), None)
    if var is not None and var.type == "Enumeration":
        return enum_name(fmu, name, value)
    return value


def _markdown(result: StudyResult, files: list[str]) -> str:
    sc, sim, an = result.scenario, result.scenario.simulation, result.scenario.analysis
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"# {sc.title}", "", f"Scenario `{sc.path}`, run {stamp}.", ""]
    if sc.overrides:
        lines += ["> **Overridden on the command line** (these results are not those of the file as it stands): "
                  + ", ".join(f"`{o}`" for o in sc.overrides), ""]

    n_batches = an.batches * len(sim.seeds)
    interval = (f"batch means: {an.batches} batches of {sim.duration / an.batches:g} s per seed, "
                f"{n_batches} in all" if an.ci == "batch_means"
                else f"Student t across the {len(sim.seeds)} seeds")
    lines += [
        "## Conditions", "",
        f"- Simulation: {sim.duration:g} s recorded per seed after a {sim.warmup:g} s warm-up, "
        f"communication step {sim.step:g} s, master mode `{sim.mode}`, road seeds {', '.join(map(str, sim.seeds))}.",
        f"- Criteria: rms over {an.band[0]:g}-{an.band[1]:g} Hz from the one-sided PSD; ACC with the "
        f"`{an.weighting}` weighting. Units: ACC m/s^2, DTL kN, SWS m.",
        "- Estimate: periodogram of each seed's whole record, mean over the seeds; "
        + ("rectangular window, as each record is exactly one period of the generated road."
           if all(s.spec.periodic for s in result.systems) else
           "rectangular window where the record is one period of a generated road, Hann for a measured profile."),
        f"- {an.confidence:.0%} interval: {interval}.",
        "- Exact: frequency-domain integral of |H|^2 S_road over the band (`orchestrator.analysis.linear`), for linear "
        "systems only (a StateFeedback-controlled active car: its closed loop, ideal actuator only), and only "
        "stable ones: a closed loop with an eigenvalue of real part >= 0 has no steady response to the road, so "
        "no exact value.",
        "",
        "| system | vehicle | vehicle parameters set | road |",
        "|---|---|---|---|",
    ]
    lines += _systems_rows([s.spec for s in result.systems])
    adjustments = [f"- {s.spec.name}: {a}" for s in result.systems for a in s.spec.adjustments]
    if adjustments:
        lines += ["", "Adjusted by the loader:", "", *adjustments]
    fmus = sorted({s.spec.road_fmu for s in result.systems} | {s.spec.vehicle_fmu for s in result.systems}
                  | {s.spec.controller_fmu for s in result.systems if s.spec.controller_fmu})
    lines += ["", "FMUs: " + "; ".join(f"`{p.name}` (GUID {model_description(p).guid}, sha256 {_sha256(p)})"
                                       for p in fmus), ""]

    lines += ["## Results", "",
              "| system | criterion | simulated | interval | exact | sim vs exact | exact in interval "
              "| thesis | sim vs thesis | exact vs thesis |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for s in result.systems:
        thesis = s.spec.thesis.values if s.spec.thesis else {}
        for c in CRITERIA:
            m = s.metrics[c]
            exact = s.exact[c] if s.exact else None
            t = thesis.get(c)
            inside = "" if exact is None else ("yes" if m.lo <= exact <= m.hi else "**no**")
            shown = "" if exact is None else _fmt(exact)
            if s.unstable is not None:
                shown, inside = f"**{linear.unstable_reason(s.unstable)}**", "n/a"
            lines.append(" | ".join([
                f"| {s.spec.name}", f"{c} ({UNITS[c]})", _fmt(m.value), f"{_fmt(m.lo)} - {_fmt(m.hi)}",
                shown, "" if exact is None else _pct(m.value, exact), inside,
                "" if t is None else f"{t:g}", "" if t is None else _pct(m.value, t),
                "" if t is None or exact is None else _pct(exact, t)]) + " |")
    unstable = [s.spec.name for s in result.systems if s.unstable is not None]
    if unstable:
        lines += ["", f"{', '.join(f'`{n}`' for n in unstable)}: the linear closed loop is unstable, so there is no "
                      "exact value (NaN in metrics.csv's exact_* columns, the rightmost eigenvalue in its exact_note "
                      "column), and the simulated values estimate no steady response either."]
    sources = [f"- {s.spec.name}: {s.spec.thesis.source}" + (f" ({s.spec.thesis.conditions})"
                                                              if s.spec.thesis.conditions else "")
               for s in result.systems if s.spec.thesis]
    if sources:
        lines += ["", "Thesis values are quoted as printed, from:", "", *sources]

    lines += ["", "Per-seed estimates:", "", "| system | seed | ACC | DTL | SWS |", "|---|---|---|---|---|"]
    for s in result.systems:
        for k, seed in enumerate(sim.seeds):
            lines.append(f"| {s.spec.name} | {seed} | " + " | ".join(_fmt(s.per_seed[c][k]) for c in CRITERIA) + " |")

    for sweep in result.sweeps:
        lines += ["", *(_design_markdown(sweep) if isinstance(sweep, DesignTable) else
                        sweep_report.markdown(sweep) if isinstance(sweep, DesignSweepResult) else
                        _curve_markdown(sweep, result) if isinstance(sweep, CurveResult) else _sweep_markdown(sweep))]
    if any(not isinstance(sweep, DesignTable) for sweep in result.sweeps):
        lines += ["", "## ACC against DTL", "",
                  "Every system as a point (at its own SWS) and every sweep's usable points as a curve "
                  "(`curves.csv`).", "", "![acc_dtl](acc_dtl.png)"]
    if result.findings:
        lines += ["", *_findings_markdown(result)]
    if sc.notes:
        lines += ["", "## Notes", "", *[f"- {n}" for n in sc.notes]]
    lines += ["", "## Spectra", ""]
    if sc.reference:
        lines += [f"Each system's spectra are overlaid with those of `{sc.reference}` (grey).", ""]
    for s in result.systems:
        name = f"psd_{s.spec.name}.png"
        lines += [f"![{s.spec.name}]({name})", ""]
    damper = [f for f in files if f.startswith(("fv_", "switching_"))]
    if damper:
        lines += ["## Dampers", "",
                  "First seed: force against velocity of each continuously variable damper (`fv_*`), one second "
                  "of each switchable damper's switching (`switching_*`).", ""]
        lines += [f"![{f[:-4]}]({f})\n" for f in damper]
    lines += ["## Files", "", *[f"- [{f}]({f})" for f in files], ""]
    return "\n".join(lines)


def _design_markdown(sweep: DesignTable) -> list[str]:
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
         f"({_pct(exact.J_exact, printed_ac.J_exact)}): "
         + ("at or below it." if exact.J_exact <= printed_ac.J_exact else "**above it**.")),
        f"- K_AC against K_AU, rear: ACC {_pct(printed_ac.rear_ACC, printed_au.rear_ACC)}, DTL "
        f"{_pct(printed_ac.rear_DTL, printed_au.rear_DTL)}, SWS {_pct(printed_ac.rear_SWS, printed_au.rear_SWS)}.",
        "", *_table(shown), "",
        *[f"- {row.design}: {row.evidence}." for row in without.itertuples(index=False)],
        *([""] if len(without) else []),
        f"Gains (kN/m, kNs/m; `Kf_*` front force, `Kr_*` rear force) in `{name}.csv`.", "",
        "Phase error of each delay approximation against the exact delay (degrees):", "",
        *_table(sweep.phase_errors.drop(columns=["kind", "order"])), "",
        f"![{name}_phase]({name}_phase.png)",
    ]
    if sweep.curves is not None:
        c = sweep.curves
        lines += ["", f"Fig 7.2's active curves: each law designed at q_tyre from {spec.q_tyre[0]:g} to "
                      f"{spec.q_tyre[1]:g} with q_suspension solved so that the rear SWS (exact delay) is "
                      f"{spec.sws:g} m; `uncorrelated` as K_AU, `pade-thesis` as K_AC (the thesis's Pade set, front "
                      "gains on rear measurements held at zero), `exact` against the exact-delay index "
                      f"(`{name}_curves.csv`).", "",
                  *_table(c[["law", "q_tyre", "q_suspension", "acc", "dtl", "sws", "front_ACC", "front_DTL",
                             "front_SWS", "reason"]].rename(columns={"acc": "rear_ACC", "dtl": "rear_DTL",
                                                                     "sws": "rear_SWS"})),
                  "", f"![{name}_fig72]({name}_fig72.png)"]
    return lines


def _sweep_markdown(sweep: SweepResult) -> list[str]:
    spec = sweep.spec
    lines = [
        f"## Sweep `{spec.name}`: control laws at equal workspace", "",
        f"- Laws: {', '.join(spec.laws)}; designed as in `orchestrator.control.sweep` (Thompson and sub-optimal "
        f"on integrated white noise, limited-state and five-gain on filtered white noise, alpha = "
        f"{spec.alpha:g} cycles/m).",
        f"- {spec.points} values of q1 from {spec.q1[0]:g} to {spec.q1[1]:g} (log-spaced, rho = 1), each with the "
        f"q2 that gives the design an exact SWS of {spec.sws:g} m; ACC and DTL exact in the frequency domain on "
        f"{_road_description(spec.road_values, spec.road_fmu, sampled=False)}.",
        f"- At equal DTL a curve's ACC is interpolated (monotone cubic) between its points; ACC differences "
        f"below {100 * TIE:g} % count as ties.",
        "", f"![{spec.name}]({spec.name}.png)", "",
    ]
    if sweep.findings:
        lines += ["| thesis | check | verdict | why |", "|---|---|---|---|"]
        lines += [f"| {f.claim.text} | `{f.claim.check}` | **{f.verdict}** | {f.why} |" for f in sweep.findings]
        for f in sweep.findings:
            if len(f.numbers):
                lines += ["", f"Numbers behind `{f.claim.check}`:", "", *_table(f.numbers)]
    if len(sweep.omitted):
        lines += ["", "Points left out of the plot and the findings:", "", *_table(sweep.omitted)]
    else:
        lines += ["", "Every requested point gave a usable design."]
    return lines


def _curve_markdown(sweep: CurveResult, result: StudyResult) -> list[str]:
    spec = sweep.spec
    sim = result.scenario.simulation
    if spec.kind == "passive_workspace":
        lines = [f"## Sweep `{spec.name}`: passive car at equal workspace", "",
                 f"- The car of system `{spec.system.name}` with Ks log-spaced over {spec.ks[0]:g}-{spec.ks[1]:g} N/m "
                 f"({spec.points} points) and, for each, the Cs giving an exact SWS of {spec.sws:g} m; ACC and DTL "
                 "exact in the frequency domain."]
        columns = ["Ks", "Cs", "acc", "dtl", "sws", "reason"]
    else:
        fixed = ", ".join(f"{k} = {v:g}" for k, v in spec.weights.items())
        lines = [f"## Sweep `{spec.name}`: {spec.system.controller} of `{spec.system.name}` redesigned by weight", "",
                 f"- Design `{spec.design}`: {DESIGN_TEXT[spec.design]}; {spec.vary} log-spaced over "
                 f"{spec.values[0]:g}-{spec.values[1]:g} ({spec.points} points), {fixed}"
                 + (f", q2 solved so that the system's SWS is {spec.sws:g} m." if spec.sws else "."),
                 f"- Each design's search starts from the Table 3.1 passive car's law; the filtered white-noise design "
                 f"road has alpha = {spec.alpha:g} cycles/m at V = {spec.system.road_values['V']:g} m/s.",
                 f"- Evaluated exactly where the loop is linear, else by co-simulating seed {sim.seeds[0]} "
                 f"({sim.duration:g} s after {sim.warmup:g} s) with the system's car, valve and road.",
                 f"- K2, K3, K4: the design's gains (kN/m, kNs/m); the controller's parameters (SI) are in "
                 f"`{spec.name}.csv`."]
        columns = [spec.vary, "q2", "K2", "K3", "K4", "acc", "dtl", "sws", "evaluated", "reason"]
    unstable = sweep_report.unstable_count(sweep.points["reason"])
    if unstable:
        lines.append(f"- {unstable} of the {len(sweep.points)} points have an unstable closed loop: infeasible, with "
                     "no criteria, and on no curve.")
    points = sweep.points[[c for c in dict.fromkeys(columns) if c in sweep.points.columns]]
    lines += ["", *_table(points.rename(columns={"acc": "ACC (m/s^2)", "dtl": "DTL (kN)", "sws": "SWS (m)"}))]
    return lines


#: How each design of a weights sweep is made, for the report.
DESIGN_TEXT = {
    "active": "the limited-state law of the chapter-4 active car (eq 4.29)",
    "spring": "the limited-state law designed with the car's spring and the body-acceleration weight q3 "
              "(eqs 5.4-5.10), clipped by the damper (eq 5.12)",
    "active_minus_spring": "the limited-state active law less the car's spring (eq 5.11), clipped by the damper "
                           "(eq 5.12)",
}


def _findings_markdown(result: StudyResult) -> list[str]:
    lines = ["## Claims", "",
             "Changes are relative to the reference; a curve is compared at equal DTL (interpolated between its "
             "points, never beyond them).", "",
             "| thesis | subject | reference | verdict | why |", "|---|---|---|---|---|"]
    lines += [f"| {f.claim.text} | {f.claim.subject.label} | {f.claim.reference.label} | **{f.verdict}** | {f.why} |"
              for f in result.findings]
    for k, f in enumerate(result.findings):
        if len(f.numbers):
            lines += ["", f"Numbers behind claim {k + 1}:", "", *_table(f.numbers)]
    return lines


def _table(frame: pd.DataFrame) -> list[str]:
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
