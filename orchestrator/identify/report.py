"""The identified road as files (orchestrator.identify.fit's results): the results folder
with estimates, measured-against-modelled PSDs and a report, and a scenario with the
identified road that `python -m orchestrator run` accepts."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from orchestrator.report import folders as results
from orchestrator.errors import ConfigError, EnvironmentFault
from orchestrator.figures import new_figure
from orchestrator.identify.fit import CLUSTER_BINS, TABLE_3_1, VEHICLE_UNITS, PsdFit, RmsFit, model_psd
from orchestrator.identify.measurements import SIGNALS

__all__ = ["scenario_text", "write_scenario", "psd_scenario", "rms_scenario", "write_psd_results",
           "write_rms_results", "psd_summary", "rms_summary"]

# ------------------------------------------------------------------ scenario

def _toml_value(value) -> str:
    if isinstance(value, str):
        import json
        return json.dumps(value)
    return repr(float(value))


def _table(values: dict) -> str:
    return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in values.items()) + " }"


def scenario_text(title: str, notes: list, systems: list, road: dict) -> str:
    """A scenario (the format orchestrator.study.load reads) running each (name, car, road) system:
    Table 3.2's analysis, one road period of 163.84 s after 10 s, three seeds."""
    lines = ["# Written by `python -m orchestrator identify-road`: the identified road as a scenario.",
             "#   python -m orchestrator run THIS_FILE", "",
             f"title = {_toml_value(title)}", "notes = ["]
    lines += [f"  {_toml_value(n)}," for n in notes]
    lines += ["]", "", "[road]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in road.items()]
    lines += ["", "[simulation]", "duration = 163.84", "warmup = 10.0", "step = 0.002", "seeds = [1, 2, 3]",
              'mode = "ordered"', "", "[analysis]", 'weighting = "table2.2"', "band = [0.15, 15.0]",
              'ci = "batch_means"', "batches = 8"]
    for name, car, system_road in systems:
        lines += ["", "[[systems]]", f"name = {_toml_value(name)}", 'vehicle = "QuarterCarPassive"',
                  'wiring = "quarter_car"', f"parameters = {_table({'damper': 'linear', **car})}"]
        if system_road:
            lines.append(f"road = {_table(system_road)}")
    return "\n".join(lines) + "\n"


def write_scenario(path, text: str) -> Path:
    """Write a scenario file atomically, after checking that the scenario loader accepts it."""
    from orchestrator.study.load import load

    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"--write-scenario {path}: is a folder; a .toml file path is required")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".toml")
    except OSError as exc:
        raise EnvironmentFault.writing(path, exc) from exc
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            out.write(text)
        try:
            load(temporary)
        except ConfigError as exc:
            raise ConfigError(f"--write-scenario {path}: the scenario would not load: {exc}") from None
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except OSError as exc:
        raise EnvironmentFault.writing(path, exc) from exc
    finally:
        Path(temporary).unlink(missing_ok=True)
    return path


def _g(value) -> str:
    return f"{value:.3g}"


def psd_scenario(result: PsdFit) -> str:
    e = result.estimates
    notes = [f"Road identified from {result.file} at V = {result.V:g} m/s over {result.band[0]:g}-{result.band[1]:g} Hz "
             f"(signals: {', '.join(result.signals)}): G = {_g(e['G'].value)} ({_g(e['G'].lo)}-{_g(e['G'].hi)}), "
             f"p = {e['p'].value:.3f} ({e['p'].lo:.3f}-{e['p'].hi:.3f}), {result.confidence:.0%} intervals; "
             f"rms log-PSD residual {result.residual:.3f}.",
             "Vehicle: the car the road was identified with "
             + ", ".join(f"{k} = {v:.6g} {VEHICLE_UNITS[k]}" for k, v in result.vehicle.items())
             + (f" (fitted: {', '.join(n for n in result.fit if n in TABLE_3_1)})"
                if any(n in TABLE_3_1 for n in result.fit) else "") + "."]
    road = {"G": e["G"].value, "p": e["p"].value, "n_co": result.n_co, "V": result.V}
    return scenario_text(f"Identified road: {Path(result.file).name}", notes,
                         [("identified", dict(result.vehicle), {})], road)


def rms_scenario(result: RmsFit) -> str:
    notes = [f"Roads identified from the rms values of {result.data.path} ({result.data.source}), over "
             f"{result.data.band[0]:g}-{result.data.band[1]:g} Hz; each system is one run on its road."]
    systems = []
    for road in result.roads:
        e = road.estimates
        notes.append(f"Road {road.road.name} ({road.road.description}): G = {_g(e['G'].value)} "
                     f"({_g(e['G'].lo)}-{_g(e['G'].hi)}), p = {e['p'].value:.3f} "
                     f"({e['p'].lo:.3f}-{e['p'].hi:.3f}), V = {road.road.V:g} m/s; rms log residual "
                     f"{road.residual:.3f}.")
        for run, car in zip(road.road.runs, road.vehicles):
            systems.append((f"{road.road.name}-{run.name}", dict(car),
                            {"G": e["G"].value, "p": e["p"].value, "V": road.road.V}))
    return scenario_text(f"Identified roads: {result.data.path.name}", notes, systems, {"n_co": result.data.n_co})


# ------------------------------------------------------------------- summary

def psd_summary(result: PsdFit) -> list[str]:
    """The estimates of a PSD fit as one line: G, p, the residual, then each fitted car parameter."""
    e = result.estimates
    return [f"G = {e['G'].value:.4g} ({e['G'].lo:.4g} - {e['G'].hi:.4g}), p = {e['p'].value:.4f} "
            + (f"({e['p'].lo:.4f} - {e['p'].hi:.4f})" if e['p'].fitted else "(fixed)")
            + f", residual {result.residual:.4f}"
            + "".join(f", {n} = {e[n].value:.4g} ({e[n].lo:.4g} - {e[n].hi:.4g}) {e[n].unit}"
                      for n in result.fit if n not in ("G", "p"))]


def rms_summary(result: RmsFit) -> list[str]:
    """The estimates of an rms fit, one line per road, with the thesis's G and p where it gives them."""
    lines = []
    for road in result.roads:
        e = road.estimates
        lines.append(f"road {road.road.name}: G = {e['G'].value:.3g} ({e['G'].lo:.3g} - {e['G'].hi:.3g}), "
                     f"p = {e['p'].value:.3f} "
                     + (f"({e['p'].lo:.3f} - {e['p'].hi:.3f})" if e['p'].fitted else "(fixed)")
                     + f", residual {road.residual:.3f}"
                     + (f"; thesis G = {road.road.thesis['G']:g}, p = {road.road.thesis['p']:g}, residual "
                        f"{road.thesis_residual:.3f}" if road.thesis_residual is not None else ""))
    return lines


# -------------------------------------------------------------------- output

_LABELS = {"body_acceleration": ("body acceleration", "(m/s$^2$)$^2$/Hz"),
           "arm_acceleration": ("suspension arm acceleration", "(m/s$^2$)$^2$/Hz"),
           "suspension_displacement": ("suspension displacement", "m$^2$/Hz")}


def _estimate_rows(estimates: dict) -> list[str]:
    rows = ["| parameter | estimate | interval | unit | |", "|---|---|---|---|---|"]
    for e in estimates.values():
        interval = f"{e.lo:.4g} - {e.hi:.4g}" if e.fitted else "(fixed)"
        rows.append(f"| {e.name} | {e.value:.4g} | {interval} | {e.unit} | {'fitted' if e.fitted else ''} |")
    return rows


def write_psd_results(result: PsdFit, out: Path) -> list[str]:
    """estimates.csv, psd.csv, psd.png (measured against modelled PSDs, as Figs 8.5-8.10), report.md."""
    def write(folder: Path) -> list[str]:
        with open(folder / "estimates.csv", "w", encoding="utf-8") as fh:
            fh.write("parameter,value,lo,hi,unit,fitted\n")
            for e in result.estimates.values():
                fh.write(f"{e.name},{e.value:.8g},{e.lo:.8g},{e.hi:.8g},{e.unit},{str(e.fitted).lower()}\n")
        with open(folder / "psd.csv", "w", encoding="utf-8") as fh:
            fh.write("f," + ",".join(f"measured_{s},model_{s}" for s in result.signals) + "\n")
            for k, fk in enumerate(result.f_all):
                fh.write(f"{fk:.8g}," + ",".join(f"{result.measured[s][k]:.8g},{result.modelled[s][k]:.8g}"
                                                 for s in result.signals) + "\n")
        fig = new_figure(figsize=(7, 3.0 * len(result.signals)), constrained_layout=True)
        axes = fig.subplots(len(result.signals), 1, squeeze=False)
        e = result.estimates
        for ax, s in zip(axes[:, 0], result.signals):
            keep = (result.f_all > 0) & (result.f_all <= max(20.0, result.band[1]))
            ax.semilogy(result.f_all[keep], result.measured[s][keep], color="0.3", lw=1.0, label="measured")
            ax.semilogy(result.f_all[keep], result.modelled[s][keep], color="tab:red", lw=1.2,
                        label=f"model: G = {e['G'].value:.3g}, p = {e['p'].value:.2f}")
            ax.axvspan(*result.band, color="tab:blue", alpha=0.06, label="fitted band")
            ax.set_title(f"{_LABELS[s][0]} (log residual {result.residual_by_signal[s]:.2f})", fontsize=10)
            ax.set_ylabel(_LABELS[s][1])
            ax.set_xlim(0, keep.sum() and result.f_all[keep][-1])
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        axes[-1, 0].set_xlabel("frequency (Hz)")
        fig.suptitle(f"{Path(result.file).name} at {result.V:g} m/s: measured and modelled PSDs", fontsize=11)
        fig.savefig(folder / "psd.png", dpi=110)
        lines = [f"# Road identified from {Path(result.file).name}", "",
                 f"- measurements: `{result.file}`, {result.duration:g} s at {result.fs:g} Hz; "
                 f"signals fitted: {', '.join(result.signals)}",
                 f"- speed V = {result.V:g} m/s; arm sensor {result.arm_position:.4g} of the way from body to wheel; "
                 f"road S(n) = G n^-p, flat below n_co = {result.n_co:g} cycles/m",
                 f"- least squares on the log PSDs over {result.band[0]:g}-{result.band[1]:g} Hz: "
                 f"{result.f.size} bins per signal of {result.fs / result.nperseg:.4g} Hz (Welch, Hann, "
                 f"{result.nperseg} samples, {result.segments} half-overlapping segments, "
                 f"{result.edof:.1f} equivalent degrees of freedom); log bias {result.bias:.4f} removed from "
                 "ln G (smearing factor)",
                 f"- {result.confidence:.0%} intervals: cluster-robust covariance from the Jacobian, "
                 f"{result.clusters} clusters of {CLUSTER_BINS} adjacent bins, t with {result.dof} dof",
                 f"- fit residual (rms of ln S_measured - ln S_model): {result.residual:.4f} "
                 f"({10 / math.log(10) * result.residual:.2f} dB); by signal: "
                 + ", ".join(f"{s} {v:.4f}" for s, v in result.residual_by_signal.items()),
                 f"- condition number of J^T J: {result.condition:.3g}", "",
                 *_estimate_rows(result.estimates), "", "![measured and modelled PSDs](psd.png)", ""]
        (folder / "report.md").write_text("\n".join(lines), encoding="utf-8")
        return ["estimates.csv", "psd.csv", "psd.png", "report.md"]

    return results.write_folder(out, write)


def write_rms_results(result: RmsFit, out: Path) -> list[str]:
    """estimates.csv (per road, with the thesis's), rms.csv (measured, fitted, at the thesis's
    estimates), psd_<road>.png (the model's PSDs at the estimates, as Figs 8.8-8.10), report.md."""
    data = result.data

    def write(folder: Path) -> list[str]:
        files = ["estimates.csv", "rms.csv"]
        with open(folder / "estimates.csv", "w", encoding="utf-8") as fh:
            fh.write("fit,parameter,value,lo,hi,unit,thesis,residual,thesis_residual\n")
            for road in result.roads:
                for label, fitted in ((road.road.name, road), (f"{road.road.name} (thesis p)", road.at_thesis_p)):
                    if fitted is None:
                        continue
                    for e in fitted.estimates.values():
                        thesis = road.road.thesis.get(e.name, "")
                        tr = "" if road.thesis_residual is None else f"{road.thesis_residual:.6g}"
                        fh.write(f"{label},{e.name},{e.value:.8g},{e.lo:.8g},{e.hi:.8g},{e.unit},{thesis},"
                                 f"{fitted.residual:.6g},{tr}\n")
        with open(folder / "rms.csv", "w", encoding="utf-8") as fh:
            fh.write("road,run,signal,unit,measured,fitted,residual,at_thesis\n")
            for road in result.roads:
                for k, run in enumerate(road.road.runs):
                    for s, value in run.values.items():
                        at = "" if road.at_thesis is None else f"{road.at_thesis[k][s]:.6g}"
                        fh.write(f"{road.road.name},{run.name},{s},{SIGNALS[s][0]},{value:.6g},"
                                 f"{road.fitted[k][s]:.6g},{road.residuals[k][s]:.6g},{at}\n")
        f = np.linspace(0.05, 20.0, 800)
        for road in result.roads:
            shown = [s for s in ("body_acceleration", "arm_acceleration")]
            fig = new_figure(figsize=(11, 4), constrained_layout=True)
            axes = fig.subplots(1, len(shown), squeeze=False)
            for ax, s in zip(axes[0], shown):
                for k, (run, car) in enumerate(zip(road.road.runs, road.vehicles)):
                    color = f"C{k}"
                    S = model_psd(car, road.G, road.p, road.road.V, f, data.arm_position, data.n_co, (s,))[s]
                    ax.plot(f, S, color=color, label=f"{run.name} (Cs = {car['Cs'] / 1e3:g} kNs/m)")
                    if road.at_thesis is not None:
                        S = model_psd(run.vehicle, road.road.thesis["G"], road.road.thesis["p"], road.road.V, f,
                                      data.arm_position, data.n_co, (s,))[s]
                        ax.plot(f, S, color=color, ls="--", lw=0.9, label=f"{run.name}, thesis's G, p")
                ax.set_title(_LABELS[s][0], fontsize=10)
                ax.set_xlabel("frequency (Hz)")
                ax.set_ylabel(_LABELS[s][1])
                ax.grid(True, alpha=0.3)
                ax.legend(fontsize=8)
            fig.suptitle(f"Road {road.road.name}: model PSDs at G = {road.G:.3g}, p = {road.p:.2f}, "
                         f"V = {road.road.V:g} m/s (unweighted, cf. Figs 8.8-8.10)", fontsize=11)
            name = f"psd_{road.road.name}.png"
            fig.savefig(folder / name, dpi=110)
            files.append(name)
        lines = [f"# Roads identified from rms values: {data.path.name}", "",
                 f"- source: {data.source}",
                 f"- rms values over {data.band[0]:g}-{data.band[1]:g} Hz; arm sensor {data.arm_position:.4g} of "
                 f"the way from body to wheel; road S(n) = G n^-p flat below n_co = {data.n_co:g} cycles/m",
                 "- car: " + ", ".join(f"{k} = {v:g} {VEHICLE_UNITS[k]}" for k, v in data.vehicle.items())
                 + " (each run's own values below)",
                 f"- fitted per road: {', '.join(result.fit)}; least squares on ln rms; {result.confidence:.0%} "
                 "intervals from s^2 (J^T J)^-1 with t on (values - parameters) dof",
                 *[f"- note: {n}" for n in data.notes], "",
                 "## Estimates beside the thesis's", "",
                 "| road | V (m/s) | G | G interval | thesis G | p | p interval | thesis p | residual | "
                 "residual at thesis's G, p |", "|---|---|---|---|---|---|---|---|---|---|"]
        for road in result.roads:
            e, th = road.estimates, road.road.thesis
            lines.append(f"| {road.road.name} | {road.road.V:g} | {e['G'].value:.3g} | {e['G'].lo:.3g} - "
                         f"{e['G'].hi:.3g} | {th.get('G', '')} | {e['p'].value:.3f} | {e['p'].lo:.2f} - "
                         f"{e['p'].hi:.2f} | {th.get('p', '')} | {road.residual:.3f} | "
                         f"{'' if road.thesis_residual is None else f'{road.thesis_residual:.3f}'} |")
            for n in result.fit:
                if n not in ("G", "p"):
                    lines.append(f"|  | {n} | {e[n].value:.4g} {e[n].unit} | {e[n].lo:.4g} - {e[n].hi:.4g} | "
                                 f"| | | | | |")
            fixed = road.at_thesis_p
            if fixed is not None:
                f_ = fixed.estimates
                lines.append(f"| {road.road.name}, p held at the thesis's | {road.road.V:g} | {f_['G'].value:.3g} | "
                             f"{f_['G'].lo:.3g} - {f_['G'].hi:.3g} | {th.get('G', '')} | {f_['p'].value:.3f} | "
                             f"(fixed) | {th.get('p', '')} | {fixed.residual:.3f} | "
                             f"{'' if road.thesis_residual is None else f'{road.thesis_residual:.3f}'} |")
        lines += ["", "Residuals are rms of ln(measured / model) over the road's values (0.1 is about 10 %). "
                  "G is in m^(3-p): estimates at different p are not comparable, hence the rows with p held "
                  "at the thesis's value.", "",
                  "## Rms values", "",
                  "| road | run | signal | measured | fitted model | residual | model at thesis's G, p |",
                  "|---|---|---|---|---|---|---|"]
        for road in result.roads:
            for k, run in enumerate(road.road.runs):
                for s, value in run.values.items():
                    at = "" if road.at_thesis is None else f"{road.at_thesis[k][s]:.4g}"
                    lines.append(f"| {road.road.name} | {run.name} | {s} ({SIGNALS[s][0]}) | {value:.4g} | "
                                 f"{road.fitted[k][s]:.4g} | {road.residuals[k][s]:+.3f} | {at} |")
        lines += [""] + [f"![road {r.road.name}](psd_{r.road.name}.png)" for r in result.roads] + [""]
        (folder / "report.md").write_text("\n".join(lines), encoding="utf-8")
        return files + ["report.md"]

    return results.write_folder(out, write)
