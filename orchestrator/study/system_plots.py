"""The plots of one system's result: its spectra (weighted body acceleration and tyre load,
exact PSD overlaid, and a reference system's), a continuously variable damper's force
against velocity (Figs 5.2, 6.5), and a second of a switchable damper's switching (Figs
6.3, 6.4), from the first seed's record."""

from __future__ import annotations

import dataclasses
import gc
import io
from pathlib import Path
from typing import IO, Callable

import numpy as np

from orchestrator.analysis import linear
from orchestrator.figures import decade_labels, fixed_figure, title
from orchestrator.study.seeds import PLOT_VARIABLES, PLOTTED_MARGIN, plotted, within_span
from orchestrator.study.results import StudyResult, SystemResult
from orchestrator.study.spec import UNITS, Scenario

__all__ = ["system_figures", "Drawing", "draw", "plot_psd", "SCATTER_POINTS"]

SCATTER_POINTS = 20000  # most points a force-velocity scatter draws


def system_figures(result: StudyResult) -> list[tuple[str, Callable, dict]]:
    """Every plot of the study's systems as (file name, drawing function, its arguments but the
    path): each is drawn on its own, so they can be drawn in parallel. The PSD plots first, then
    the dampers'."""
    reference = next((s for s in result.systems if s.spec.name == result.scenario.reference), None)
    scenario = result.scenario.without_sweeps()
    # a PSD plot draws spectra: the first seed's record and the batches need not travel to its worker
    spectra = {id(s): dataclasses.replace(s, first_record=None, batch_ms=None) for s in result.systems}
    figures = [_psd_figure(spectra[id(s)], scenario, None if reference is None else spectra[id(reference)])
               for s in result.systems]
    return figures + [figure for s in result.systems for figure in _damper_figures(s)]


class Drawing:
    """Each system's plots drawn in this process as soon as its result and the reference system's
    are in (study.run's each_system), on a thread of their own: drawn while the workers simulate
    the other systems and run the sweeps, and the workers never load matplotlib. Used as a context
    manager around the run, whose end waits for the last plot (a failed plot raises there);
    `drawn`: PNG bytes by file name, for document.write. Meant for a process that ends with its
    run (the command line): it exempts what is alive after each plot from later collections."""

    def __init__(self, scenario: Scenario):
        from concurrent.futures import ThreadPoolExecutor

        names = {name for spec in scenario.systems for name in spec.result_names}
        self.drawn: dict[str, bytes] = {}
        self._scenario = scenario
        self._reference_name = scenario.reference if scenario.reference in names else None
        self._reference: SystemResult | None = None
        self._waiting: list[SystemResult] = []  # until the reference is in
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="plots")
        self._jobs = []

    def __enter__(self) -> "Drawing":
        return self

    def __exit__(self, exc_type, *_) -> None:
        self._thread.shutdown(wait=exc_type is None, cancel_futures=exc_type is not None)
        if exc_type is None:
            for job in self._jobs:
                job.result()  # a plot that failed raises its error here

    def __call__(self, systems: list[SystemResult]) -> None:
        self._waiting += systems
        self._reference = next((s for s in systems if s.spec.name == self._reference_name), self._reference)
        if self._reference_name is not None and self._reference is None:
            return
        self._jobs.append(self._thread.submit(self._draw, self._waiting, self._reference))
        self._waiting = []

    def _draw(self, systems: list[SystemResult], reference: SystemResult | None) -> None:
        for system in systems:
            for name, plot, arguments in [_psd_figure(system, self._scenario, reference), *_damper_figures(system)]:
                self.drawn[name] = draw(plot, arguments)
        # what is alive now (modules, matplotlib's caches, the results) lives to the end of the run: the
        # collection each later plot ends with need not scan it (a full one: ~75 ms of the ~300 of a plot)
        gc.freeze()


def _psd_figure(system: SystemResult, scenario: Scenario, reference: SystemResult | None) -> tuple:
    return (f"psd_{system.spec.name}.png", plot_psd,
            {"system": system, "scenario": scenario,
             "reference": None if reference is None or reference.spec.name == system.spec.name else reference})


def _damper_figures(system: SystemResult) -> list[tuple]:
    controller = system.spec.controller
    record = system.first_record
    if controller in DAMPER_PLOTS and record is not None and set(PLOT_VARIABLES[controller]) <= set(record.columns):
        prefix, plot = DAMPER_PLOTS[controller]
        return [(f"{prefix}_{system.spec.name}.png", plot, {"system": system})]
    return []


def draw(plot: Callable, arguments: dict) -> bytes:
    """One figure drawn by `plot(**arguments, path=...)` (an executor task, e.g. of system_figures):
    its PNG file's bytes."""
    png = io.BytesIO()
    plot(**arguments, path=png)
    gc.collect()  # a figure's artists refer to each other: its memory is freed now, not at the next collection
    return png.getvalue()


def plot_psd(system: SystemResult, scenario: Scenario, path: Path | IO[bytes], reference: SystemResult | None = None) -> None:
    """Weighted body-acceleration PSD and tyre-load PSD, band shaded, exact and the reference system overlaid."""
    from matplotlib.ticker import LogLocator

    lo, hi = scenario.analysis.band
    f = system.frequency
    shown = plotted(f, (lo, hi))
    seeds = len(scenario.simulation.seeds)
    fig = fixed_figure((11, 4.2), left=0.065, right=0.99, bottom=0.11, top=0.87, wspace=0.17)
    axes = fig.subplots(1, 2)
    panels = [("ACC", f"weighted body acceleration ({scenario.analysis.weighting}), (m/s²)²/Hz"),
              ("DTL", "dynamic tyre load, kN²/Hz")]
    for ax, (c, label) in zip(axes, panels):
        ax.loglog(f[shown], system.spectra[c][shown], lw=0.8,
                  label=f"simulated (periodogram, mean of {seeds} seed{'s' if seeds > 1 else ''})")
        if system.exact_spectra is not None:
            ax.loglog(f[shown], system.exact_spectra[c][shown], "k--", lw=1.0, label="exact (frequency domain)")
        if reference is not None:
            g = reference.frequency
            near = plotted(g, (lo, hi))
            ax.loglog(g[near], reference.spectra[c][near], color="0.45", lw=0.8,
                      label=f"{reference.spec.name} (reference), {c} = {reference.metrics[c].value:#.4g}")
        ax.axvspan(lo, hi, color="0.92", zorder=0, label=f"criteria band {lo:g}-{hi:g} Hz")
        ax.set_xlim(lo / PLOTTED_MARGIN, hi * PLOTTED_MARGIN)
        ax.set_xlabel("frequency, Hz")
        ax.set_ylabel(label)
        m = system.metrics[c]
        title(ax, f"{c} = {m.value:#.4g} {UNITS[c].replace('^2', '²')}" +
              (f" (exact {system.exact[c]:#.4g})" if system.exact else
               f" ({linear.UNSTABLE}: no exact value)" if system.unstable is not None else ""))
        for axis in (ax.xaxis, ax.yaxis):  # minor grid lines at 2 and 5 of each decade: 1-2-5, a quarter of
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # the ticks (and their cost) of all eight
            decade_labels(axis)
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(f"{system.spec.name}: {scenario.title}", fontsize=10)
    fig.savefig(path, dpi=120, format="png")


def _plot_force_velocity(system: SystemResult, path: Path | IO[bytes]) -> None:
    """Damper force against suspension velocity over the first seed's record, with the valve's limits
    (Figs 5.2, 6.5)."""
    frame, car = system.first_record, system.spec.vehicle_values
    v, force = frame["car.suspension_velocity"].to_numpy(), frame["car.damper_force"].to_numpy() / 1e3
    stride = max(1, len(v) // SCATTER_POINTS)  # drawing more points than the figure resolves only costs time
    fig = fixed_figure((6.5, 4.8), left=0.11, right=0.98, bottom=0.1, top=0.93)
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
    title(ax, f"{system.spec.name}: force against velocity", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", markerscale=8)
    fig.savefig(path, dpi=120, format="png")


def _plot_switching(system: SystemResult, path: Path | IO[bytes]) -> None:
    """The first second of the record: body and relative velocity, demanded and actual coefficient (Figs 6.3, 6.4)."""
    frame = within_span(system.first_record, system.spec.controller)  # as kept, unless timeseries.csv keeps all
    t = frame["time"].to_numpy()
    body, wheel = frame["car.body_velocity"].to_numpy(), frame["car.wheel_velocity"].to_numpy()
    fig = fixed_figure((8, 5.5), left=0.09, right=0.98, bottom=0.09, top=0.94, hspace=0.08)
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
    title(top, f"{system.spec.name}: one second of switching", fontsize=10)
    fig.savefig(path, dpi=120, format="png")


#: File prefix and plot for each controller in PLOT_VARIABLES.
DAMPER_PLOTS = {"ClippedOptimal": ("fv", _plot_force_velocity), "Karnopp": ("switching", _plot_switching)}
