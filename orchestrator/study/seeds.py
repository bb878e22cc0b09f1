"""One seed of one system simulated and analysed where it ran: its criteria, the band mean
squares of its batches and its periodograms (what a pool worker computes and sends back).

This module imports only what a seed needs (numpy, pandas, the FMI master and the
criteria: no scipy, no matplotlib), so a worker that imports nothing else, e.g. on Dask,
stays small; the seeds are combined, and the exact values computed, in
orchestrator.study.evaluate.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from orchestrator.analysis.criteria import batch_mean_squares, criteria, criteria_from_spectra
from orchestrator.analysis.spectra import psd
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.master import simulate
from orchestrator.study.spec import CRITERIA, Scenario, SystemSpec, criteria_outputs

__all__ = ["PLOT_VARIABLES", "PLOTTED_SPAN", "PLOTTED_MARGIN", "plotted", "within_span", "SeedResult", "simulate_seed", "simulate_system", "plot_variables", "records",
           "psd_options", "record_criteria"]


#: Time histories the report's plot for a controller needs (force-velocity of
#: the continuously variable damper, Figs 5.2 and 6.5; switching of the
#: switchable damper, Figs 6.3 and 6.4), recorded for the first seed only.
PLOT_VARIABLES = {
    "ClippedOptimal": ("car.suspension_velocity", "car.damper_force"),
    "Karnopp": ("car.body_velocity", "car.wheel_velocity", "ctrl.damping_demand", "car.damping_coefficient"),
}

#: Seconds from its start of the record a controller's plot shows, where it shows less than all
#: of it: the switching plot's first second (only that part is kept and travels back).
PLOTTED_SPAN = {"Karnopp": 1.0}


#: A system's result keeps its spectra (drawn in its PSD plot, nothing else reads them) over the
#: criteria band widened by this factor each way: a few percent of the periodogram's bins.
PLOTTED_MARGIN = 1.5


def plotted(f: np.ndarray, band) -> np.ndarray:
    """Which frequencies of a spectrum its PSD plot shows."""
    return (f >= band[0] / PLOTTED_MARGIN) & (f <= band[1] * PLOTTED_MARGIN)


def records(frame: pd.DataFrame, samples: int, end: str = "") -> dict[str, np.ndarray]:
    """One period of each criterion's signal at one end of the car (the master
    also returns the row at the stop time, which would repeat the first)."""
    return {name: frame[column].to_numpy()[:samples] for name, column in criteria_outputs(end).items()}


def psd_options(spec: SystemSpec) -> dict:
    return {"method": "periodogram", "window": "boxcar" if spec.periodic else "hann"}


def record_criteria(rec: dict[str, np.ndarray], spec: SystemSpec, scenario: Scenario):
    """ACC, DTL, SWS of one seed's record."""
    a = scenario.analysis
    return criteria(rec["ACC"], rec["DTL"], rec["SWS"], 1.0 / scenario.simulation.step, weighting=a.weighting,
                    band=a.band, **psd_options(spec))


@dataclass
class SeedResult:
    """What one seed's record contributes to its system's result (computed where it ran,
    so the record itself need not travel back)."""

    values: tuple                       # ACC, DTL, SWS of the whole record
    batch_ms: dict | None               # criterion -> band mean square of each batch (batch-means intervals)
    frequency: np.ndarray               # Hz, the periodogram's bins that the PSD plot shows (plotted)
    periodograms: dict                  # "ACC", "DTL": the record's unweighted PSDs at those bins
    record: pd.DataFrame | None         # the time histories the report uses (_kept_record), first seed only


def _analyse_seed(spec: SystemSpec, frame: pd.DataFrame, scenario: Scenario, keep: bool) -> list[SeedResult]:
    """The seed's contribution at each end of the car (spec.ends)."""
    return [_analyse_end(spec, frame, end, scenario, keep) for end in spec.ends]


def _analyse_end(spec: SystemSpec, frame: pd.DataFrame, end: str, scenario: Scenario, keep: bool) -> SeedResult:
    sim, a = scenario.simulation, scenario.analysis
    fs, options = 1.0 / sim.step, psd_options(spec)
    rec = records(frame, sim.samples, end)
    batch_ms = None
    if a.ci == "batch_means":
        usable = len(rec["ACC"]) - len(rec["ACC"]) % a.batches  # equal batches, none straddling two seeds
        batch_ms = {name: batch_mean_squares(rec[name][:usable], fs, n_batches=a.batches,
                                             weighting=a.weighting if name == "ACC" else None, band=a.band,
                                             **options) for name in CRITERIA}
    f, acc = psd(rec["ACC"], fs, **options)
    _, load = psd(rec["DTL"], fs, **options)
    _, deflection = psd(rec["SWS"], fs, **options)
    values = criteria_from_spectra(f, acc, load, deflection, weighting=a.weighting, band=a.band)
    shown = plotted(f, a.band)
    return SeedResult(values=tuple(values), batch_ms=batch_ms, frequency=f[shown],
                      periodograms={"ACC": acc[shown], "DTL": load[shown]},
                      record=_kept_record(frame, spec, scenario) if keep else None)


def _kept_record(frame: pd.DataFrame, spec: SystemSpec, scenario: Scenario) -> pd.DataFrame | None:
    """The time histories the report uses: every one for timeseries.csv, else the time and the
    variables of the controller's plot over the span it shows, None without a plot (the rest
    would only travel back and stay in memory)."""
    if scenario.timeseries:
        return frame
    plotted_variables = [v for v in PLOT_VARIABLES.get(spec.controller, ()) if v in frame.columns]
    if not plotted_variables:
        return None
    return within_span(frame[["time", *plotted_variables]], spec.controller)


def within_span(frame: pd.DataFrame, controller: str | None) -> pd.DataFrame:
    """The rows of a record that the controller's plot shows (PLOTTED_SPAN), all where it shows all."""
    span = PLOTTED_SPAN.get(controller)
    return frame if span is None else frame[frame["time"] < frame["time"].iloc[0] + span]


def simulate_seed(spec: SystemSpec, k: int, scenario: Scenario, record: list[str], step_bar=None) -> list[SeedResult]:
    """One seed of one system, simulated and analysed (a pool task)."""
    frame = simulate_system(spec, scenario.simulation.seeds[k], scenario.simulation, record, step_bar)
    return _analyse_seed(spec, frame, scenario, keep=k == 0)


def plot_variables(spec: SystemSpec) -> list[str]:
    """The variables PLOT_VARIABLES names for the system's controller, if the system has them all."""
    names = list(PLOT_VARIABLES.get(spec.controller, ()))
    system = spec.build(0)
    try:
        for name in names:
            system.variable(name)
    except ConfigError:
        return []
    return names


def simulate_system(spec: SystemSpec, seed: int, sim, record: list[str], step_bar=None) -> pd.DataFrame:
    """One seed of one system (a pool task); `step_bar`: a context manager yielding the master's
    progress callback (Options.step_bar), or None."""
    try:
        with step_bar() if step_bar else contextlib.nullcontext() as progress:
            return simulate(spec.build(seed), stop_time=sim.stop_time, step=sim.step, record=record,
                            record_from=sim.warmup, mode=sim.mode, progress=progress)
    except SimulationError as exc:
        raise SimulationError(f"system '{spec.name}', seed {seed}: {exc}") from None
