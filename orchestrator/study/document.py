"""Write a study's results: metrics.csv, report.md, one PSD plot per system
(overlaid with the scenario's reference system, if it names one), for a
continuously variable damper its force-velocity plot (fv_<name>.png), for a
switchable one a second of its switching (switching_<name>.png), for each
sweep its points (<name>.csv, and Fig 4.3's plot for an equal_workspace
sweep), with sweeps curves.csv and acc_dtl.png (every system as a point and
every curve), and, if asked, timeseries.csv. Each sweep's files and section come from its
kind (orchestrator.study.kinds); the systems' plots from orchestrator.study.system_plots.

The folder is written whole or not at all, beside the previous result, which
it replaces only once complete (orchestrator.report.folders).
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import linear
from orchestrator.fmi.system import model_description
from orchestrator.report import folders
from orchestrator.report.markdown import enum_or_value, fmt, pct, road_description, short_sha256, table
from orchestrator.report.plots import acc_dtl_figure
from orchestrator.study import response
from orchestrator.study.kinds import registry as kinds
from orchestrator.study.claims import curve_table
from orchestrator.study.results import StudyResult
from orchestrator.study.spec import CRITERIA, UNITS
from orchestrator.study.execute import Executor
from orchestrator.study.system_plots import draw, system_figures

__all__ = ["write", "metrics_table"]


NAMES = {"ACC": "weighted rms body acceleration", "DTL": "rms dynamic tyre load",
         "SWS": "rms suspension working space"}


def write(result: StudyResult, out: Path, executor: Executor | None = None,
          drawn: dict[str, bytes] | None = None) -> list[str]:
    """Write all outputs to `out` (replaced whole, folders.write_folder); returns the file names.
    The plots are those `drawn` already (PNG bytes by file name, e.g. system_plots.Drawing's)
    and the others drawn on `executor` (default: in this process), in parallel on its workers."""
    return folders.write_folder(out, lambda folder: _write_all(result, folder, executor or Executor(), drawn or {}))


def _write_all(result: StudyResult, folder: Path, executor: Executor, drawn: dict[str, bytes]) -> list[str]:
    if result.responses:
        return _write_responses(result, folder)
    files = ["metrics.csv"]
    metrics = metrics_table(result)
    metrics.to_csv(folder / "metrics.csv", index=False, float_format="%.6g")
    figures = system_figures(result)
    files += [name for name, _, _ in figures]
    curves = curve_table(result) if _acc_dtl_plot(result) else None
    if curves is not None:  # drawn with the systems' plots not drawn yet
        figures.append(("acc_dtl.png", acc_dtl_figure, {"points": metrics, "curves": curves,
                                                        "title": result.scenario.title}))
    missing = [(name, plot, arguments) for name, plot, arguments in figures if name not in drawn]
    pngs = executor.map(draw, [(plot, arguments) for _, plot, arguments in missing],
                        [f"plot {name}" for name, _, _ in missing])
    drawn = {**drawn, **{name: png for (name, _, _), png in zip(missing, pngs)}}
    for name, _, _ in figures:
        (folder / name).write_bytes(drawn[name])  # here: a worker may not see this folder (Dask)
    if result.scenario.timeseries:
        _timeseries(result).to_csv(folder / "timeseries.csv", index=False, float_format="%.9g")
        files.append("timeseries.csv")
    for sweep in result.sweeps:
        files += kinds.of(sweep).write(sweep, folder, metrics)
    if curves is not None:
        curves.to_csv(folder / "curves.csv", index=False, float_format="%.9g")
        files += ["curves.csv", "acc_dtl.png"]
    (folder / "report.md").write_text(_markdown(result, files), encoding="utf-8")
    return ["report.md"] + files


def _acc_dtl_plot(result: StudyResult) -> bool:
    """Whether the study draws ACC against DTL (curves.csv, acc_dtl.png): a sweep of a kind that calls for it."""
    return any(kinds.of(sweep).ON_ACC_DTL for sweep in result.sweeps)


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
              *table(_excursiontable(result.responses, sim.step))]
    if result.findings:
        lines += ["", "## Claims", "", "| thesis | subject | reference | verdict | why |", "|---|---|---|---|---|"]
        lines += [f"| {f.claim.text} | {f.claim.subject} | {f.claim.reference} | **{f.verdict}** | {f.why} |"
                  for f in result.findings]
        for k, f in enumerate(result.findings):
            lines += ["", f"Numbers behind claim {k + 1}:", "", *table(f.numbers)]
    if sc.notes:
        lines += ["", "## Notes", "", *[f"- {n}" for n in sc.notes]]
    lines += ["", "## Responses", "", "![responses](responses.png)", "",
              "## Files", "", *[f"- [{f}]({f})" for f in files], ""]
    return "\n".join(lines)


def _excursiontable(responses, step: float) -> pd.DataFrame:
    rows = []
    for r in responses:
        end = float(r.record["time"].iloc[-1])
        # the rear wheel meets the step at the first communication point at or after its contact time
        before = response.excursions(r, (0.0, r.rear_contact - 0.5 * step))
        after = response.excursions(r, (r.rear_contact - 0.5 * step, end))
        rows += [{"system": r.spec.name, "signal": name, "before rear contact": before[name],
                  "after rear contact": after[name]} for name in before]
    return pd.DataFrame(rows)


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


def _systems_rows(specs) -> list[str]:
    """Rows of the conditions table: each system's vehicle, the parameters it sets and its road."""
    rows = []
    for spec in specs:
        params = ", ".join(f"{k} = {enum_or_value(spec.vehicle_fmu, k, v)}"
                           for k, v in spec.vehicle_parameters.items()) or "(defaults)"
        vehicle = spec.vehicle
        if spec.controller:
            vehicle += f" + {spec.controller}"
            params += "; controller: " + (", ".join(f"{k} = {v:.6g}" for k, v in spec.controller_parameters.items())
                                          or "(defaults)")
        rows.append(f"| {spec.name} | {vehicle} | {params} | {road_description(spec.road_values, spec.road_fmu)} |")
    return rows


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
    lines += ["", "FMUs: " + "; ".join(f"`{p.name}` (GUID {model_description(p).guid}, sha256 {short_sha256(p)})"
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
            shown = "" if exact is None else fmt(exact)
            if s.unstable is not None:
                shown, inside = f"**{linear.unstable_reason(s.unstable)}**", "n/a"
            lines.append(" | ".join([
                f"| {s.spec.name}", f"{c} ({UNITS[c]})", fmt(m.value), f"{fmt(m.lo)} - {fmt(m.hi)}",
                shown, "" if exact is None else pct(m.value, exact), inside,
                "" if t is None else f"{t:g}", "" if t is None else pct(m.value, t),
                "" if t is None or exact is None else pct(exact, t)]) + " |")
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
            lines.append(f"| {s.spec.name} | {seed} | " + " | ".join(fmt(s.per_seed[c][k]) for c in CRITERIA) + " |")

    for sweep in result.sweeps:
        lines += ["", *kinds.of(sweep).markdown(sweep, result)]
    if _acc_dtl_plot(result):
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


def _findings_markdown(result: StudyResult) -> list[str]:
    lines = ["## Claims", "",
             "Changes are relative to the reference; a curve is compared at equal DTL (interpolated between its "
             "points, never beyond them).", "",
             "| thesis | subject | reference | verdict | why |", "|---|---|---|---|---|"]
    lines += [f"| {f.claim.text} | {f.claim.subject.label} | {f.claim.reference.label} | **{f.verdict}** | {f.why} |"
              for f in result.findings]
    for k, f in enumerate(result.findings):
        if len(f.numbers):
            lines += ["", f"Numbers behind claim {k + 1}:", "", *table(f.numbers)]
    return lines
