"""Run a loaded scenario: simulate every system for every seed, compute the
criteria with their confidence intervals, and, for systems that are linear,
the exact frequency-domain values to compare with.

Estimates
---------
Each record is exactly one period of the generated road (see
``scenario.one_period``), so its periodogram with a rectangular window has
no leakage: that is the point estimate, one per seed, and the reported value
is their mean. The interval is either across seeds (Student t on the per-seed
values) or from batch means: every seed's record is cut into
``analysis.batches`` batches and all batches of all seeds form one sample.
Batches use the same rectangular window, so the mean of their band mean
squares equals the full record's up to band-edge leakage and the interval is
centred on the point estimate (Hann-windowed batches weight each batch's
middle, and their mean wandered by +-2 % from the full record's).
A measured (non-periodic) road is Hann-windowed throughout.

Parallel runs
-------------
The (system, seed) simulations, and the points of co-simulated sweeps, run
on a local process pool (``jobs`` workers; ``jobs = 1`` runs them in this
process). Each task is the same computation either way and results are put
back in task order, so the numbers do not depend on ``jobs``.

Sweeps
------
An equal_workspace sweep needs no simulation: each law is designed along an
equal-workspace curve and evaluated exactly in the frequency domain
(``control.sweep``). Points whose design did not converge, or whose gains the
StateFeedback FMU would refuse, are set aside and listed. Each of the
sweep's thesis claims is then checked against the curves at equal DTL and
given a verdict with the numbers behind it.

A passive_workspace sweep is exact too: Ks swept, Cs solved for the SWS. A
weights sweep redesigns a system's controller for each value of one weight
and evaluates the system exactly where its loop is linear, else by
co-simulating the scenario's first seed (a clipped damper is not linear);
with an SWS target, q2 is solved by a root-find on those evaluations. Every
design search starts from the Table 3.1 passive car's law, which is stable
for any weights, so that each evaluation is a function of the weights alone.

Comparisons
-----------
The scenario's [[claims]] compare a system or curve with another: ACC at equal
DTL (interpolated along a curve) and, between two systems, DTL, each against
the range the claim expects.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd
from scipy import interpolate, optimize

from orchestrator.analysis import contour, half_car, linear, road_spectra
from orchestrator.study import preview, response, sweeps
from orchestrator.control import models as control_models
from orchestrator.control import sweep as control_sweep
from orchestrator.control.design import limited_state
from orchestrator.control.models import FMU_SIGNALS
from orchestrator.analysis.criteria import (
    SCALE,
    Interval,
    batch_mean_squares,
    change_interval,
    confidence_interval,
    criteria,
    criteria_from_spectra,
    describe_change_range,
    mean_square_interval,
)
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.master import simulate
from orchestrator.progress import step_bar
from orchestrator.study.scenario import (
    CRITERIA,
    CRITERIA_OUTPUTS,
    WIRINGS,
    Claim,
    Comparison,
    PassiveSweepSpec,
    PreviewDesignSpec,
    Scenario,
    SweepSpec,
    SystemSpec,
    Target,
    WeightSweepSpec,
    controller_connections,
    criteria_outputs,
    enum_name,
)
from orchestrator.analysis.spectra import psd
from orchestrator.fmi.system import bounds, check_parameter, model_description
from orchestrator.analysis.weighting import psd_weight

__all__ = ["SystemResult", "StudyResult", "SweepResult", "CurveResult", "DesignTable", "Finding", "run", "linear_model",
           "road_psd", "run_sweep", "curves", "curve_table", "plot_variables", "PLOT_VARIABLES", "TIE"]


#: The linear model's output for each criterion.
LINEAR_OUTPUTS = {"ACC": "body_acc", "DTL": "tyre_load", "SWS": "suspension_deflection"}

#: Time histories the report's plot for a controller needs (force-velocity of
#: the continuously variable damper, Figs 5.2 and 6.5; switching of the
#: switchable damper, Figs 6.3 and 6.4), recorded for the first seed only.
PLOT_VARIABLES = {
    "ClippedOptimal": ("car.suspension_velocity", "car.damper_force"),
    "Karnopp": ("car.body_velocity", "car.wheel_velocity", "ctrl.damping_demand", "car.damping_coefficient"),
}


@dataclass
class SystemResult:
    spec: SystemSpec
    metrics: dict[str, Interval]           # criterion -> (estimate, lo, hi), units m/s^2, kN, m
    per_seed: dict[str, list[float]]       # criterion -> one full-record value per seed
    exact: dict[str, float] | None         # criterion -> frequency-domain value, linear systems only
    frequency: np.ndarray                  # Hz, grid of the spectra below
    spectra: dict[str, np.ndarray]         # "ACC": weighted body acc (m/s^2)^2/Hz, "DTL": tyre load kN^2/Hz
    exact_spectra: dict[str, np.ndarray] | None
    first_record: pd.DataFrame             # the recorded time histories of the first seed
    batch_ms: dict[str, np.ndarray] | None = None  # criterion -> band mean square of every batch, seed by seed
    unstable: complex | None = None        # a linear system whose closed loop is unstable: its rightmost
                                           # eigenvalue, 1/s (exact is then None: it has no exact values)


@dataclass
class Finding:
    """A thesis claim about a sweep or a comparison, checked: the verdict, why, and the numbers behind it."""

    claim: Claim | Comparison
    verdict: str               # "reproduced", "partly", "not reproduced" or "not checked"
    why: str
    numbers: pd.DataFrame


@dataclass
class SweepResult:
    spec: SweepSpec
    curves: dict[str, pd.DataFrame]   # law -> control.sweep.equal_workspace frame, every point found
    usable: dict[str, pd.DataFrame]   # law -> the points that are designs (converged, realisable)
    omitted: pd.DataFrame             # law, q1, q2, reason: the requested points with no usable design
    findings: list[Finding]


@dataclass
class CurveResult:
    """A passive_workspace or weights sweep: one row per requested point with its
    parameters, acc (m/s^2), dtl (kN), sws (m) and why it is not used ('' if it is)."""

    spec: PassiveSweepSpec | WeightSweepSpec
    points: pd.DataFrame

    @property
    def usable(self) -> pd.DataFrame:
        return self.points[self.points["reason"] == ""].reset_index(drop=True)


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


@dataclass
class StudyResult:
    scenario: Scenario
    systems: list[SystemResult]
    sweeps: list[SweepResult | CurveResult] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)  # the scenario's [[claims]], checked
    responses: list[response.ResponseResult] = field(default_factory=list)  # analysis kind "response"


# ------------------------------------------------------------- linear models

#: Half-car FMU parameter -> ``half_car`` model argument.
HALF_CAR_PARAMETERS = {"Mb": "mb", "Ib": "ib", "Mwf": "mwf", "Mwr": "mwr", "Ktf": "ktf", "Ktr": "ktr", "Ctf": "ctf",
                       "Ctr": "ctr", "Ksf": "ksf", "Ksr": "ksr", "Csf": "csf", "Csr": "csr", "a": "a", "b": "b"}


def linear_model(spec: SystemSpec) -> linear.StateSpace | None:
    """The exact linear model of a system's vehicle (closed loop if controlled), or None if it is not linear."""
    v = spec.vehicle_values
    if spec.ends != ("",):
        return _half_car_model(spec)
    if spec.controller is None:
        if spec.vehicle == "QuarterCarPassive" and enum_name(spec.vehicle_fmu, "damper", v["damper"]) == "linear":
            return linear.quarter_car_passive(mb=v["Mb"], mw=v["Mw"], ks=v["Ks"], cs=v["Cs"], kt=v["Kt"], ct=v["Ct"])
        return None
    if spec.vehicle == "QuarterCarActive" and spec.controller == "StateFeedback" and _standard_wiring(spec):
        gains = spec.controller_values
        # Exact only for the ideal actuator, and only if the law is just these
        # five gains (a parameter added to the FMU would not be modelled here).
        if v["T_actuator"] == 0 and set(gains) == set(FMU_SIGNALS):
            car = linear.quarter_car_active(mb=v["Mb"], mw=v["Mw"], kt=v["Kt"], ct=v["Ct"], ks=v["Ks"], cs=v["Cs"])
            return linear.close_loop(car, {signal: gains[name] for name, signal in FMU_SIGNALS.items()})
    return None


def _half_car_model(spec: SystemSpec) -> linear.StateSpace | None:
    """A half car's exact model: passive, or active under HalfCarLimitedState with an ideal actuator;
    its rear road the exactly delayed road input or, in pade mode, the FMU's own approximation."""
    v = spec.vehicle_values
    if not set(HALF_CAR_PARAMETERS) <= set(v):
        return None
    car = {arg: v[name] for name, arg in HALF_CAR_PARAMETERS.items()}
    if spec.vehicle == "HalfCarPassive" and spec.controller is None:
        model = half_car.half_car_passive(**car)
    elif (spec.vehicle == "HalfCarActive" and spec.controller == "HalfCarLimitedState" and v["T_actuator"] == 0
          and _standard_wiring(spec, "controlled_half_car")):
        gains = {name: spec.controller_values[name] for name in half_car.CONTROLLER_PARAMETERS}
        model = half_car.close_loop(half_car.half_car_active(**car), gains)
    else:
        return None
    if enum_name(spec.vehicle_fmu, "rear_input", v["rear_input"]) == "pade":
        model = half_car.pade_rear_road(model, v["V"], order=v["pade_order"],
                                        kind=enum_name(spec.vehicle_fmu, "pade_kind", v["pade_kind"]),
                                        wheelbase=v["a"] + v["b"])
    return model


def _standard_wiring(spec: SystemSpec, wiring: str = "controlled_quarter_car") -> bool:
    """Whether the controller sees the signals the closed-loop model feeds back (the standard controlled wiring)."""
    pairs = WIRINGS[wiring] + controller_connections(spec.vehicle_fmu, spec.controller_fmu)
    return sorted((c.source, c.target) for c in spec.connections) == sorted(pairs)


def road_psd(spec: SystemSpec | SweepSpec):
    """The road_spectra form the Road FMU generates from, or None for a measured profile."""
    r = spec.road_values
    return road_spectra.from_parameters(enum_name(spec.road_fmu, "source", r["source"]), r,
                                        enum_name(spec.road_fmu, "iso_class", r["iso_class"]))


# ------------------------------------------------------------------ analysis

def _records(frame: pd.DataFrame, samples: int, end: str = "") -> dict[str, np.ndarray]:
    """One period of each criterion's signal at one end of the car (the master
    also returns the row at the stop time, which would repeat the first)."""
    return {name: frame[column].to_numpy()[:samples] for name, column in criteria_outputs(end).items()}


def _psd_options(spec: SystemSpec) -> dict:
    return {"method": "periodogram", "window": "boxcar" if spec.periodic else "hann"}


def _record_criteria(rec: dict[str, np.ndarray], spec: SystemSpec, scenario: Scenario):
    """ACC, DTL, SWS of one seed's record."""
    a = scenario.analysis
    return criteria(rec["ACC"], rec["DTL"], rec["SWS"], 1.0 / scenario.simulation.step, weighting=a.weighting,
                    band=a.band, **_psd_options(spec))


@dataclass
class _SeedResult:
    """What one seed's record contributes to its system's result (computed where it ran,
    so the record itself need not travel back)."""

    values: tuple                       # ACC, DTL, SWS of the whole record
    batch_ms: dict | None               # criterion -> band mean square of each batch (batch-means intervals)
    frequency: np.ndarray
    periodograms: dict                  # "ACC", "DTL": the record's unweighted PSDs
    record: pd.DataFrame | None         # the time histories, first seed only


def _analyse_seed(spec: SystemSpec, frame: pd.DataFrame, scenario: Scenario, keep: bool) -> list[_SeedResult]:
    """The seed's contribution at each end of the car (spec.ends)."""
    return [_analyse_end(spec, frame, end, scenario, keep) for end in spec.ends]


def _analyse_end(spec: SystemSpec, frame: pd.DataFrame, end: str, scenario: Scenario, keep: bool) -> _SeedResult:
    sim, a = scenario.simulation, scenario.analysis
    fs, options = 1.0 / sim.step, _psd_options(spec)
    rec = _records(frame, sim.samples, end)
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
    return _SeedResult(values=tuple(values), batch_ms=batch_ms, frequency=f,
                       periodograms={"ACC": acc, "DTL": load}, record=frame if keep else None)


def _simulate_and_analyse(spec: SystemSpec, k: int, scenario: Scenario, record: list[str],
                          progress: bool) -> list[_SeedResult]:
    """One seed of one system, simulated and analysed (a pool task)."""
    frame = _simulate(spec, scenario.simulation.seeds[k], scenario.simulation, record, progress)
    return _analyse_seed(spec, frame, scenario, keep=k == 0)


def _combine(spec: SystemSpec, seeds: list[_SeedResult], scenario: Scenario) -> SystemResult:
    """A system's result from its seeds: point estimates are the mean over seeds; the
    interval across seeds or on the pooled batches of all seeds."""
    a = scenario.analysis
    per_seed = {name: [s.values[k] for s in seeds] for k, name in enumerate(CRITERIA)}
    metrics = {}
    batch_ms = ({name: np.concatenate([s.batch_ms[name] for s in seeds]) for name in CRITERIA}
                if a.ci == "batch_means" else None)
    for name in CRITERIA:
        estimate = float(np.mean(per_seed[name]))
        if a.ci == "seeds":
            _, lo, hi = confidence_interval(per_seed[name], confidence=a.confidence)
        else:
            _, lo, hi = mean_square_interval(batch_ms[name], scale=SCALE[name], confidence=a.confidence)
        metrics[name] = Interval(estimate, float(lo), float(hi))

    # Spectra for the plots: the same periodograms the estimates integrate, averaged over seeds.
    f = seeds[0].frequency
    acc = np.mean(np.stack([s.periodograms["ACC"] for s in seeds]), axis=0)
    load = np.mean(np.stack([s.periodograms["DTL"] for s in seeds]), axis=0)
    spectra = {"ACC": acc * psd_weight(f, a.weighting), "DTL": load * SCALE["DTL"] ** 2}

    try:
        exact, exact_spectra = _exact(spec, f, a)
        unstable = None
    except linear.UnstableClosedLoop as exc:
        exact, exact_spectra, unstable = None, None, exc.eigenvalue
    return SystemResult(spec=spec, metrics=metrics, per_seed=per_seed, exact=exact, frequency=f,
                        spectra=spectra, exact_spectra=exact_spectra, first_record=seeds[0].record, batch_ms=batch_ms,
                        unstable=unstable)


def _exact(spec: SystemSpec, f: np.ndarray, a) -> tuple[dict | None, dict | None]:
    """Exact criteria and spectra (on the grid f) of a linear system on a generated road, else (None, None).
    A half car's are at the end its result is about, with the rear road exactly delayed. Raises
    linear.UnstableClosedLoop for a linear system that is unstable."""
    model, road = linear_model(spec), road_psd(spec)
    if model is None or road is None:
        return None, None
    V, end = spec.road_values["V"], spec.ends[0]
    positive = f > 0
    if end:
        wheelbase = spec.vehicle_values["a"] + spec.vehicle_values["b"]
        values = getattr(half_car.criteria(model, road, V, wheelbase=wheelbase, f_band=a.band,
                                           weighting=a.weighting), end)
        names = {"ACC": f"{end}_body_acceleration", "DTL": f"{end}_tyre_load"}
        S = half_car.output_psd(model, road, V, f[positive], wheelbase=wheelbase, outputs=list(names.values()))
    else:
        values = linear.criteria(model, road, V, f_band=a.band, weighting=a.weighting)
        names = {"ACC": "body_acc", "DTL": "tyre_load"}
        S = linear.output_psd(model, road, V, f[positive], outputs=list(names.values()))
    exact = dict(zip(CRITERIA, map(float, values)))
    exact_spectra = {"ACC": np.full(f.shape, np.nan), "DTL": np.full(f.shape, np.nan)}
    exact_spectra["ACC"][positive] = S[names["ACC"]] * psd_weight(f[positive], a.weighting)
    exact_spectra["DTL"][positive] = S[names["DTL"]] * SCALE["DTL"] ** 2
    return exact, exact_spectra


# ----------------------------------------------------------------------- run

def run(scenario: Scenario, progress: bool = False, status: Callable[[str], None] | None = None,
        jobs: int | None = None) -> StudyResult:
    """Simulate and analyse every system of the scenario, run its sweeps and check its claims.

    Parameters
    ----------
    progress : bool
        Show the master's progress bar for each simulation (in-process runs only).
    status : callable, optional
        Called with a short line as each simulation or sweep point is done.
    jobs : int, optional
        Worker processes (default ``os.cpu_count()``); 1 runs everything in this process.

    Raises
    ------
    SimulationError
        Naming the system and seed whose simulation failed.
    """
    sim = scenario.simulation
    jobs = jobs or os.cpu_count() or 1
    if scenario.analysis.kind == "response":
        return _run_responses(scenario, jobs, status)
    tasks, labels = [], []
    for spec in scenario.systems:
        for k, seed in enumerate(sim.seeds):
            record = [out for end in spec.ends for out in criteria_outputs(end).values()]
            if k == 0:  # only the first seed's time histories are kept
                record += (["road.front_height"] if scenario.timeseries else []) + plot_variables(spec)
            tasks.append((spec, k, scenario, record, progress and jobs == 1))
            labels.append(f"{spec.name}, seed {seed}")
    with _Pool(jobs, status) as pool:
        # each seed is analysed where it ran, in parallel; the seeds are combined here
        seeds = pool.map(_simulate_and_analyse, tasks, labels)
        n = len(sim.seeds)
        results = [_combine(spec.at(end), [per_end[j] for per_end in seeds[i * n:(i + 1) * n]], scenario)
                   for i, spec in enumerate(scenario.systems) for j, end in enumerate(spec.ends)]
        sweeps = [_run_any_sweep(spec, scenario, pool, status) for spec in scenario.sweeps]
    result = StudyResult(scenario=scenario, systems=results, sweeps=sweeps)
    result.findings = [_compare(claim, result) for claim in scenario.claims]
    return result


def _run_responses(scenario: Scenario, jobs: int, status) -> StudyResult:
    """Each system's response to the road's event, and the scenario's response claims checked."""
    with _Pool(jobs, status) as pool:
        responses = pool.map(response.simulate, [(spec, scenario) for spec in scenario.systems],
                             [spec.name for spec in scenario.systems])
    findings = [Finding(claim, *response.check(claim, responses)) for claim in scenario.claims]
    return StudyResult(scenario=scenario, systems=[], findings=findings, responses=responses)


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


def _simulate(spec: SystemSpec, seed: int, sim, record: list[str], progress: bool) -> pd.DataFrame:
    """One seed of one system (a pool task)."""
    try:
        with step_bar(progress) as report:
            return simulate(spec.build(seed), stop_time=sim.stop_time, step=sim.step, record=record,
                            record_from=sim.warmup, mode=sim.mode, progress=report)
    except SimulationError as exc:
        raise SimulationError(f"system '{spec.name}', seed {seed}: {exc}") from None


class _Pool:
    """Runs tasks in this process (jobs = 1) or on a local process pool, and
    returns their results in task order whichever finishes first."""

    def __init__(self, jobs: int, status: Callable[[str], None] | None):
        self.jobs, self.status, self.executor = jobs, status, None

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        if self.executor is not None:
            self.executor.shutdown(cancel_futures=True)

    def map(self, function, tasks: list[tuple], labels: list[str]) -> list:
        results = [None] * len(tasks)
        if self.jobs == 1:
            for k, task in enumerate(tasks):
                results[k] = function(*task)
                self._done(k + 1, len(tasks), labels[k])
            return results
        if self.executor is None:
            self.executor = ProcessPoolExecutor(max_workers=self.jobs)
        futures = [self.executor.submit(function, *task) for task in tasks]
        index = {future: k for k, future in enumerate(futures)}
        try:
            for done, future in enumerate(as_completed(futures), 1):
                if future.exception() is not None:
                    for other in futures:
                        other.cancel()
                    # Raise what the in-process run would: the first failure in task order (every
                    # task before it has started, as the pool starts them in order, and runs to its end).
                    raise next(other.exception() for other in futures
                               if not other.cancelled() and other.exception() is not None)
                results[index[future]] = future.result()
                self._done(done, len(tasks), labels[index[future]])
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        return results

    def _done(self, done, total, label):
        if self.status:
            self.status(f"[{done}/{total}] {label} done")


def _run_any_sweep(spec, scenario: Scenario, pool: _Pool, status) -> SweepResult | CurveResult | DesignTable:
    if isinstance(spec, PreviewDesignSpec):
        return _preview_designs(spec, scenario, pool, status)
    if isinstance(spec, sweeps.DesignSweepSpec):  # grid, list, contour: pool or Dask, stored point by point
        return sweeps.run(spec, scenario, jobs=pool.jobs, status=status)
    if isinstance(spec, PassiveSweepSpec):
        return _passive_curve(spec, scenario)
    if isinstance(spec, WeightSweepSpec):
        values = np.geomspace(*spec.values, spec.points)
        rows = pool.map(_weight_point, [(spec, float(v), scenario) for v in values],
                        [f"sweep {spec.name}: {spec.vary} = {v:.4g}" for v in values])
        return CurveResult(spec=spec, points=pd.DataFrame(rows))
    return run_sweep(spec, status)


# -------------------------------------------------------------------- sweeps

def _preview_designs(spec: PreviewDesignSpec, scenario: Scenario, pool, status) -> DesignTable:
    if status:
        status(f"sweep {spec.name}: chapter-7 designs, evaluated with the exact delay")
    a, V, road = scenario.analysis, spec.road_values["V"], road_psd(spec)
    try:
        designs = preview.compare_designs(road, V, spec.uncorrelated, spec.correlated, spec.pade,
                                          alpha=spec.alpha, band=a.band, weighting=a.weighting)
    except (ValueError, linear.UnstableClosedLoop) as exc:
        raise SimulationError(f"sweep '{spec.name}': {exc}") from None
    curves = None
    if spec.sws is not None:
        tasks = [(law, float(q), spec.sws, road, V, spec.alpha, a.band, a.weighting)
                 for law in spec.curves for q in np.geomspace(*spec.q_tyre, spec.points)]
        rows = pool.map(preview.equal_workspace_point, tasks,
                        [f"sweep {spec.name}: {t[0]} at q_tyre = {t[1]:.4g}" for t in tasks])
        curves = pd.DataFrame(rows)
    return DesignTable(spec=spec, designs=designs, phase_errors=preview.phase_errors(V, spec.pade), curves=curves)


#: ACC differences below this fraction count as ties. Where two laws' designs
#: merge their curves coincide to within it; the q2 search, and the
#: interpolation between a curve's points on Fig 4.3's grid (25 points over
#: five decades of q1), are good to about 0.02 % (a grid of 9: 0.1 %).
TIE = 0.002


def run_sweep(spec: SweepSpec, status: Callable[[str], None] | None = None) -> SweepResult:
    """Design every law along an equal-workspace curve (control.sweep) and check the scenario's claims.

    Raises
    ------
    SimulationError
        If a design computation fails, naming the sweep and the law.
    """
    road, V = road_psd(spec), spec.road_values["V"]
    q1 = np.geomspace(*spec.q1, spec.points)
    curves = {}
    for law in spec.laws:
        if status:
            status(f"sweep {spec.name}: {law}, {spec.points} designs at SWS = {spec.sws:g} m")
        try:
            curves[law] = control_sweep.equal_workspace(law, q1, sws=spec.sws, road=road, V=V, alpha=spec.alpha)
        except (ValueError, linear.UnstableClosedLoop) as exc:  # e.g. no stabilising start gains, no Riccati
            # solution (LinAlgError), a design whose evaluated loop is unstable
            raise SimulationError(f"sweep '{spec.name}', law '{law}': {exc}") from None
    usable, omitted = {}, []
    for law, frame in curves.items():
        reasons = [_unusable(row, spec.controller_fmu) for _, row in frame.iterrows()]
        usable[law] = frame[[r is None for r in reasons]].sort_values("q1").reset_index(drop=True) \
            if len(frame) else frame
        found = frame["q1"].to_numpy() if len(frame) else np.array([])
        omitted += [(law, q, np.nan, "no q2 gives the target SWS (or SWS jumps across it)")
                    for q in q1 if q not in found]
        omitted += [(law, row.q1, row.q2, r) for (_, row), r in zip(frame.iterrows(), reasons) if r]
    omitted = pd.DataFrame(omitted, columns=["law", "q1", "q2", "reason"]).sort_values(["law", "q1"])
    findings = [CHECKS[claim.check](claim, spec, usable) for claim in spec.claims]
    return SweepResult(spec=spec, curves=curves, usable=usable, omitted=omitted.reset_index(drop=True),
                       findings=findings)


def _unusable(row, controller_fmu) -> str | None:
    """Why a swept point is no design, or None: its index has no stabilising optimum
    (weighted toward road holding the limited-state gains can grow without bound), or
    the StateFeedback FMU would refuse its gains."""
    if not row["converged"]:
        return row["failure"]
    md = model_description(controller_fmu)
    for name in FMU_SIGNALS:
        try:
            check_parameter(md, name, float(row[name]))
        except ConfigError as exc:
            return f"not realisable: {exc}"
    return None


def _branch(frame: pd.DataFrame) -> pd.DataFrame:
    """A curve's points from its comfort end (smallest q1) to its lowest DTL,
    where ACC is a function of DTL (the sub-optimal curve turns back beyond)."""
    dtl = frame["dtl"].to_numpy()
    n = 1
    while n < len(dtl) and dtl[n] < dtl[n - 1]:
        n += 1
    return frame.iloc[:n]


def _acc_at(frame: pd.DataFrame, dtl) -> np.ndarray:
    """ACC of a law's curve at equal DTL (monotone cubic through its branch), NaN where it does not reach."""
    branch = _branch(frame).iloc[::-1]
    x, y = branch["dtl"].to_numpy(), branch["acc"].to_numpy()
    dtl = np.asarray(dtl, dtype=float)
    out = np.full(dtl.shape, np.nan)
    if len(x) >= 2:
        inside = (dtl >= x[0]) & (dtl <= x[-1])
        out[inside] = interpolate.PchipInterpolator(x, y)(dtl[inside])
    return out


def _pick(table: pd.DataFrame, also=(), n=7) -> pd.DataFrame:
    """About n rows spread along the table (in its order), and the rows `also`, for the report."""
    rows = set(np.linspace(0, len(table) - 1, min(n, len(table))).round().astype(int)) | set(also)
    return table.iloc[sorted(rows)].reset_index(drop=True)


def _dtl_range(dtl) -> str:
    return f"{np.min(dtl):.4g}-{np.max(dtl):.4g} kN" if len(dtl) > 1 else f"{dtl[0]:.4g} kN"


def _not_checked(claim, why):
    return Finding(claim, "not checked", why, pd.DataFrame())


def _verdict(*conditions: bool) -> str:
    return "reproduced" if all(conditions) else "partly" if any(conditions) else "not reproduced"


def _five_gain_lowest(claim: Claim, spec: SweepSpec, usable) -> Finding:
    """Five-gain ACC against every other law's at equal DTL: at the five-gain
    points (the table) and at the other laws' points (so that no stretch of
    another curve between five-gain points is missed)."""
    five = usable["full"]
    if len(five) < 2:
        return _not_checked(claim, "fewer than two usable five-gain designs")
    d = five["dtl"].to_numpy()
    table = pd.DataFrame({"q1": five["q1"], "DTL (kN)": d, "ACC full (m/s^2)": five["acc"]})
    gaps, above, margins = {}, [], {}
    for law in spec.laws:
        if law == "full":
            continue
        other = usable[law]
        gaps[law] = five["acc"].to_numpy() / _acc_at(other, d) - 1.0
        table[f"full vs {law} (%)"] = 100.0 * gaps[law]
        at = np.concatenate([d, other["dtl"]]) if len(other) else d
        both = np.concatenate([gaps[law], _acc_at(five, other["dtl"]) / other["acc"].to_numpy() - 1.0]) \
            if len(other) else gaps[law]
        above += [(law, at[i], both[i]) for i in np.flatnonzero(both > TIE)]
        if np.isfinite(both).any():
            margins[law] = np.nanmax(both)
    compared = np.isfinite(np.column_stack(list(gaps.values()))).any(axis=1)
    table = table[compared].reset_index(drop=True)
    d, gaps = d[compared], {law: g[compared] for law, g in gaps.items()}
    g = gaps["thompson"]
    if not np.isfinite(g).any():
        return _not_checked(claim, "the five-gain and Thompson curves share no DTL")
    best = int(np.nanargmin(g))
    end = int(np.flatnonzero(np.isfinite(g))[-1])  # the road-holding end
    lo, hi = claim.expected_gap
    in_range = lo <= g[best] <= hi
    lowest = not above
    why = (f"largest gap to Thompson {100 * g[best]:+.2f} % at DTL {d[best]:.4g} kN (q1 = {table['q1'][best]:.4g}), "
           f"{'inside' if in_range else 'outside'} the expected {100 * lo:+.0f} ... {100 * hi:+.0f} %; "
           f"the gap closes to {100 * g[end]:+.2f} % at DTL {d[end]:.4g} kN toward road holding. ")
    closest = ", ".join(f"{law} {100 * m:+.2f} %" for law, m in margins.items())
    if lowest:
        why += (f"No other law is lower at any DTL compared (ties within {100 * TIE:g} %); its ACC against each "
                f"where closest: {closest}.")
    else:
        law, dtl, gap = max(above, key=lambda a: a[2])
        why += (f"Not the lowest at {len(above)} point(s): e.g. {law} is {100 * gap:.2f} % lower at "
                f"DTL {dtl:.4g} kN.")
    return Finding(claim, _verdict(lowest, in_range), why, _pick(table, [best]))


def _suboptimal_meets_full_state(claim: Claim, spec: SweepSpec, usable) -> Finding:
    """Where the sub-optimal law equals Thompson's (K1 + K2 = 0, so that it
    needs no body-to-road height) its point lies on Thompson's curve; elsewhere
    the curves should part."""
    sub, thompson = usable["suboptimal"], usable["thompson"]
    if len(sub) < 2 or len(thompson) < 2:
        return _not_checked(claim, "fewer than two usable sub-optimal or Thompson designs")
    k_sum = (sub["K1"] + sub["K2"]).to_numpy()
    table = pd.DataFrame({"point": "", "q1": sub["q1"], "q2": sub["q2"], "K1": sub["K1"], "K2": sub["K2"],
                          "K1 + K2": k_sum, "DTL (kN)": sub["dtl"], "ACC suboptimal (m/s^2)": sub["acc"]})
    table["ACC thompson (m/s^2)"] = _acc_at(thompson, sub["dtl"])
    change = np.flatnonzero(np.sign(k_sum[:-1]) * np.sign(k_sum[1:]) < 0)
    if not len(change):
        table["gap (%)"] = 100.0 * (table["ACC suboptimal (m/s^2)"] / table["ACC thompson (m/s^2)"] - 1.0)
        return Finding(claim, "not reproduced",
                       f"K1 + K2 keeps its sign ({k_sum.min():.3g} ... {k_sum.max():.3g} kN/m) over q1 = "
                       f"{sub['q1'].iloc[0]:.3g} ... {sub['q1'].iloc[-1]:.3g}: the sub-optimal law never equals "
                       "Thompson's", _pick(table))
    i = int(change[0])
    meet = _meeting(spec, sub.iloc[i], sub.iloc[i + 1])
    table = pd.concat([table.iloc[:i + 1], pd.DataFrame([{
        "point": "meeting", "q1": meet["q1"], "q2": meet["q2"], "K1": meet["K1"], "K2": meet["K2"],
        "K1 + K2": meet["K1"] + meet["K2"], "DTL (kN)": meet["dtl"], "ACC suboptimal (m/s^2)": meet["acc"],
        "ACC thompson (m/s^2)": _acc_at(thompson, [meet["dtl"]])[0]}]), table.iloc[i + 1:]], ignore_index=True)
    gap = table["ACC suboptimal (m/s^2)"].to_numpy() / table["ACC thompson (m/s^2)"].to_numpy() - 1.0
    table["gap (%)"] = 100.0 * gap
    m = i + 1  # the meeting row
    meets = abs(gap[m]) <= TIE
    # Other crossings: the gap changes sign (ties aside) between points that do not bracket the meeting.
    signed = [(j, np.sign(x)) for j, x in enumerate(gap) if np.isfinite(x) and abs(x) > TIE]
    crossings = [(a, b) for (a, sa), (b, sb) in zip(signed, signed[1:]) if sa != sb and not a < m < b]
    finite = np.isfinite(gap)
    drift = np.nanmax(np.abs(gap)) > TIE
    why = (f"K1 = -K2 at q1 = {meet['q1']:.4g}, q2 = {meet['q2']:.4g} (K1 = {meet['K1']:.4g}, "
           f"K2 = {meet['K2']:.4g} kN/m), DTL {meet['dtl']:.4g} kN: there the sub-optimal point is "
           f"{100 * gap[m]:+.2f} % from Thompson's curve. Elsewhere the gap is "
           f"{100 * np.nanmin(gap[finite]):+.2f} ... {100 * np.nanmax(gap[finite]):+.2f} % "
           f"({100 * gap[finite][0]:+.2f} % at the comfort end, {100 * gap[finite][-1]:+.2f} % at the other).")
    for a, b in crossings:
        why += (f" The curves also cross between q1 = {table['q1'][a]:.4g} and {table['q1'][b]:.4g} "
                f"(DTL {table['DTL (kN)'][b]:.4g}-{table['DTL (kN)'][a]:.4g} kN), where K1 + K2 = "
                f"{table['K1 + K2'][b]:.3g} ... {table['K1 + K2'][a]:.3g} kN/m, not 0.")
    if not drift:
        why += f" The curves never part by more than {100 * TIE:g} %."
    extremes = [int(np.nanargmin(gap)), int(np.nanargmax(gap)), m]
    return Finding(claim, _verdict(meets, drift and not crossings), why, _pick(table, extremes))


def _meeting(spec: SweepSpec, left, right) -> pd.Series:
    """The equal-workspace sub-optimal design with K1 + K2 = 0, between two points that bracket it."""
    road, V = road_psd(spec), spec.road_values["V"]

    def design(log_q1):
        frame = control_sweep.equal_workspace("suboptimal", [10.0**log_q1], sws=spec.sws, road=road, V=V,
                                              alpha=spec.alpha, q2_start=left["q2"])
        if frame.empty:
            raise SimulationError(f"sweep '{spec.name}': no sub-optimal design at q1 = {10.0**log_q1:.6g} "
                                  f"between q1 = {left['q1']:.6g} and {right['q1']:.6g}")
        return frame.iloc[0]

    def k_sum(log_q1):
        point = design(log_q1)
        return point["K1"] + point["K2"]

    return design(optimize.brentq(k_sum, np.log10(left["q1"]), np.log10(right["q1"]), xtol=1e-9))


def _limited_loses_less_than_suboptimal(claim: Claim, spec: SweepSpec, usable) -> Finding:
    """Each law's ACC loss against Thompson's full-state law at equal DTL, along the limited-state curve."""
    lim = usable["limited"]
    if len(lim) < 2 or len(usable["thompson"]) < 2:
        return _not_checked(claim, "fewer than two usable limited-state or Thompson designs")
    d = lim["dtl"].to_numpy()
    reference = _acc_at(usable["thompson"], d)
    loss_lim = lim["acc"].to_numpy() / reference - 1.0
    loss_sub = _acc_at(usable["suboptimal"], d) / reference - 1.0
    both = np.isfinite(loss_lim) & np.isfinite(loss_sub)
    if not both.any():
        return _not_checked(claim, "the limited-state and sub-optimal curves share no DTL")
    diff = loss_lim - loss_sub
    lim_less, sub_less = both & (diff < -TIE), both & (diff > TIE)
    only_lim = np.isfinite(loss_lim) & ~np.isfinite(loss_sub)
    less = np.select([lim_less, sub_less, both, only_lim], ["limited", "suboptimal", "tie", "limited only"], "")
    table = pd.DataFrame({"q1": lim["q1"], "q2": lim["q2"], "DTL (kN)": d, "ACC limited (m/s^2)": lim["acc"],
                          "ACC thompson (m/s^2)": reference, "loss limited (%)": 100.0 * loss_lim,
                          "loss suboptimal (%)": 100.0 * loss_sub, "loses less": less})
    parts = []
    if lim_less.any():
        k = int(np.nanargmin(np.where(lim_less, diff, np.nan)))
        parts.append(f"the limited-state law loses less at DTL {_dtl_range(d[lim_less])} (by up to "
                     f"{-100 * diff[k]:.2f} points: {100 * loss_lim[k]:+.2f} % vs {100 * loss_sub[k]:+.2f} % "
                     f"at DTL {d[k]:.4g} kN)")
    if sub_less.any():
        k = int(np.nanargmax(np.where(sub_less, diff, np.nan)))
        parts.append(f"the sub-optimal law loses less at DTL {_dtl_range(d[sub_less])} (by up to "
                     f"{100 * diff[k]:.2f} points: {100 * loss_sub[k]:+.2f} % vs {100 * loss_lim[k]:+.2f} % "
                     f"at DTL {d[k]:.4g} kN)")
    ties = both & ~lim_less & ~sub_less
    if ties.any():
        parts.append(f"they tie (within {100 * TIE:g} %) at the other {np.count_nonzero(ties)} of "
                     f"{np.count_nonzero(both)} DTL values compared")
    gain = both & (loss_lim < 0) & (loss_sub < 0)
    if gain.any():
        parts.append(f"both lie below Thompson's curve (negative losses) at DTL {_dtl_range(d[gain])}")
    if only_lim.any():
        parts.append(f"at DTL {_dtl_range(d[only_lim])} only the limited-state curve reaches "
                     "(the sub-optimal one turns back)")
    why = "Losses in ACC against Thompson's full-state law at equal DTL: " + "; ".join(parts) + "."
    extremes = [int(np.nanargmin(np.where(both, diff, np.nan))), int(np.nanargmax(np.where(both, diff, np.nan)))]
    verdict = ("not reproduced" if not lim_less.any() else "partly" if sub_less.any() else "reproduced")
    return Finding(claim, verdict, why, _pick(table, extremes))


#: The check of each claim (scenario.SWEEP_CLAIMS names them and the laws they need).
CHECKS = {
    "five_gain_lowest": _five_gain_lowest,
    "suboptimal_meets_full_state": _suboptimal_meets_full_state,
    "limited_loses_less_than_suboptimal": _limited_loses_less_than_suboptimal,
}


# ------------------------------------------------ passive and weights sweeps

_MAX_DECADES = 8        # how far from its start a solved quantity's search walks
_SWS_RTOL = 1e-3        # a solved point whose SWS misses the target by more is not used
_KILO = 1e3             # thesis units (t, kN/m, kNs/m) <-> SI
#: Start of every design search: the Table 3.1 passive car's law (22 kN/m,
#: 1.5 kNs/m), stable for any weights. The spring design's model has the
#: spring, so its law is only the damper's.
ACTIVE_START = (-22.0, -1.5, 1.5)
SPRING_START = (0.0, -1.5, 1.5)


class _Unusable(Exception):
    """A sweep point that gives no usable design; the message says why."""


def _passive_curve(spec: PassiveSweepSpec, scenario: Scenario) -> CurveResult:
    """For each Ks, the Cs giving the exact SWS, and the exact criteria there."""
    base, a = spec.system, scenario.analysis
    v, road, V = base.vehicle_values, road_psd(base), base.road_values["V"]
    md = model_description(base.vehicle_fmu)
    low, high = bounds(md, next(var for var in md.modelVariables if var.name == "Cs"))

    def car(ks, cs):
        return linear.quarter_car_passive(mb=v["Mb"], mw=v["Mw"], ks=ks, cs=cs, kt=v["Kt"], ct=v["Ct"])

    rows = []
    for ks in np.geomspace(*spec.ks, spec.points):
        def gap(log_cs):
            return np.log(linear.rms(car(ks, 10.0**log_cs), road, V, "suspension_deflection", band=a.band) / spec.sws)

        x = contour.walk_and_solve(gap, np.log10(v["Cs"]), np.log10(max(low or 0.0, 1.0)), np.log10(high))
        if x is None:
            rows.append({"Ks": ks, "Cs": np.nan, "acc": np.nan, "dtl": np.nan, "sws": np.nan,
                         "reason": f"no Cs in the FMU's range gives SWS = {spec.sws:g} m"})
            continue
        c = linear.criteria(car(ks, 10.0**x), road, V, f_band=a.band, weighting=a.weighting)
        rows.append({"Ks": ks, "Cs": 10.0**x, "acc": c.acc, "dtl": c.dtl, "sws": c.sws, "reason": ""})
    return CurveResult(spec=spec, points=pd.DataFrame(rows))


def _weight_point(spec: WeightSweepSpec, value: float, scenario: Scenario) -> dict:
    """One point of a weights sweep (a pool task): design, evaluate, and with an
    SWS target first solve q2 so that the evaluated SWS meets it."""
    weights = {**spec.weights, spec.vary: value}
    row = {spec.vary: value}
    try:
        if spec.sws is not None:
            def gap(log_q2):
                return np.log(_design_and_evaluate(spec, {**weights, "q2": 10.0**log_q2}, scenario)[2].sws / spec.sws)

            start = np.log10(100.0)
            x = contour.walk_and_solve(gap, start, start - _MAX_DECADES, start + _MAX_DECADES)
            if x is None:
                raise _Unusable(f"no q2 gives SWS = {spec.sws:g} m")
            weights["q2"] = 10.0**x
        design, parameters, c, how = _design_and_evaluate(spec, weights, scenario)
    except (_Unusable, linear.UnstableClosedLoop) as exc:
        return {**row, "acc": np.nan, "dtl": np.nan, "sws": np.nan, "reason": str(exc)}
    reason = ""
    if not design.converged:
        reason = design.failure
    elif spec.sws is not None and abs(c.sws / spec.sws - 1.0) > _SWS_RTOL:
        reason = f"SWS jumps across the target (SWS = {c.sws:.4g} m at the root)"
    row.update({"q2": weights["q2"], "acc": c.acc, "dtl": c.dtl, "sws": c.sws, "evaluated": how,
                "converged": design.converged, **dict(zip(control_models.LAWS["limited"], design.gains)),
                **parameters, "reason": reason})
    return row


def _design_and_evaluate(spec: WeightSweepSpec, weights: dict, scenario: Scenario):
    """(design, controller parameters, criteria, "exact" or "co-simulated") for one set of weights."""
    base = spec.system
    v = base.vehicle_values
    car = {"mb": v["Mb"] / _KILO, "mw": v["Mw"] / _KILO, "kt": v["Kt"] / _KILO}
    V = base.road_values["V"]
    index = {"q1": weights["q1"], "q2": weights["q2"], "rho": weights["rho"]}
    try:
        if spec.design == "spring":
            model = control_models.semi_active_quarter_car(**car, ks=v["Ks"] / _KILO, V=V, alpha=spec.alpha)
            design = limited_state(model, "limited", **index, q3=weights["q3"], K0=SPRING_START)
        else:
            model = control_models.active_quarter_car(**car, road="filtered", V=V, alpha=spec.alpha)
            design = limited_state(model, "limited", **index, K0=ACTIVE_START)
    except (ValueError, ArithmeticError) as exc:
        raise _Unusable(f"no design: {exc}") from None
    if spec.design == "active":
        parameters = control_models.to_state_feedback("limited", design.gains)
    else:
        gains = design.gains if spec.design == "spring" else control_models.active_minus_spring(design.gains,
                                                                                                v["Ks"] / _KILO)
        parameters = dict(zip(("K_deflection", "K_wheel_velocity", "K_body_velocity"), map(float, gains * _KILO)))
    system = dataclasses.replace(base, controller_parameters={**base.controller_parameters, **parameters},
                                 controller_values={**base.controller_values, **parameters})
    c, how = _evaluate(system, scenario)
    return design, parameters, c, how


def _evaluate(spec: SystemSpec, scenario: Scenario):
    """Criteria of a system: exact where it is linear on a generated road (linear.UnstableClosedLoop if its
    loop is unstable), else from co-simulating the first seed."""
    model, road = linear_model(spec), road_psd(spec)
    a, sim = scenario.analysis, scenario.simulation
    if model is not None and road is not None:
        return linear.criteria(model, road, spec.road_values["V"], f_band=a.band, weighting=a.weighting), "exact"
    try:
        spec.build(sim.seeds[0]).check()
    except ConfigError as exc:
        raise _Unusable(f"not realisable: {exc}") from None
    try:
        frame = _simulate(spec, sim.seeds[0], sim, list(CRITERIA_OUTPUTS.values()), False)
    except SimulationError as exc:
        raise _Unusable(f"simulation failed: {exc}") from None
    return _record_criteria(_records(frame, sim.samples), spec, scenario), "co-simulated"


# ---------------------------------------------------------------- curves

def curves(result: StudyResult) -> dict[str, pd.DataFrame]:
    """Every sweep's usable points by curve name (the sweep's name, or sweep.law
    for an equal_workspace sweep of several laws), in the sweep's order."""
    out = {}
    for sweep in result.sweeps:
        if isinstance(sweep, DesignTable):
            out.update({f"{sweep.spec.name}.{law}": frame for law, frame in sweep.usable.items()})
            continue
        if isinstance(sweep, sweeps.DesignSweepResult):
            out.update(sweep.curve_frames())
            continue
        if isinstance(sweep, CurveResult):
            out[sweep.spec.name] = sweep.usable
        else:
            for law, frame in sweep.usable.items():
                out[sweep.spec.name if len(sweep.spec.laws) == 1 else f"{sweep.spec.name}.{law}"] = frame
    return out


def curve_table(result: StudyResult) -> pd.DataFrame:
    """curves() as one table: curve, acc (m/s^2), dtl (kN), sws (m)."""
    frames = [pd.DataFrame({"curve": name, "acc": frame["acc"], "dtl": frame["dtl"], "sws": frame["sws"]})
              for name, frame in curves(result).items() if len(frame)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["curve", "acc", "dtl", "sws"])


def _acc_on_curve(frame: pd.DataFrame, dtl) -> np.ndarray:
    """ACC along a curve at the given DTL values (NaN where it does not reach), from its end of highest DTL."""
    if len(frame) and frame["dtl"].iloc[0] < frame["dtl"].iloc[-1]:
        frame = frame.iloc[::-1]
    return _acc_at(frame.reset_index(drop=True), dtl)


# ------------------------------------------------------------ comparisons

def _target_points(target: Target, result: StudyResult) -> pd.DataFrame:
    """A target's points: label, acc, dtl."""
    if target.systems:
        by_name = {s.spec.name: s for s in result.systems}
        return pd.DataFrame({"label": list(target.systems),
                             "acc": [by_name[n].metrics["ACC"].value for n in target.systems],
                             "dtl": [by_name[n].metrics["DTL"].value for n in target.systems]})
    found = curves(result)  # keyed by sweep, or sweep.law where an equal_workspace sweep has several laws
    frame = found.get(f"{target.sweep}.{target.curve}", found.get(target.sweep))
    return pd.DataFrame({"label": [f"{target.label} point {i + 1}" for i in range(len(frame))],
                         "acc": frame["acc"].to_numpy(), "dtl": frame["dtl"].to_numpy()})


def _paired_changes(claim: Comparison, result: StudyResult, names) -> dict[str, Interval]:
    """Intervals on the changes from one system to another run on the same roads with the
    same batches (criteria.change_interval), where both are points with batch means."""
    if not (claim.subject.is_point and claim.reference.is_point):
        return {}
    by_name = {s.spec.name: s for s in result.systems}
    s, r = by_name[claim.subject.systems[0]], by_name[claim.reference.systems[0]]
    if s.batch_ms is None or r.batch_ms is None or s.spec.road_values != r.spec.road_values:
        return {}
    return {name: change_interval(s.batch_ms[name], r.batch_ms[name], result.scenario.analysis.confidence)
            for name in names}


def _compare(claim: Comparison, result: StudyResult) -> Finding:
    """Check a [[claims]] comparison: point against point (ACC, DTL), a curve against a
    point (its ACC at the point's DTL), anything against a curve (each point against the
    curve's ACC at its DTL)."""
    subject, reference = _target_points(claim.subject, result), _target_points(claim.reference, result)
    if not len(subject) or not len(reference):
        return _not_checked(claim, "a curve compared has no usable points")
    if claim.reference.is_point:
        r = reference.iloc[0]
        if claim.subject.is_point:
            s = subject.iloc[0]
            table = pd.DataFrame([{"subject": s.label, "DTL (kN)": s.dtl, "ACC (m/s^2)": s.acc,
                                   "reference DTL (kN)": r.dtl, "reference ACC (m/s^2)": r.acc}])
        else:
            table = pd.DataFrame([{"subject": claim.subject.label, "DTL (kN)": r.dtl,
                                   "ACC (m/s^2)": _acc_on_curve(subject, [r.dtl])[0], "reference ACC (m/s^2)": r.acc}])
    else:
        table = pd.DataFrame({"subject": subject.label, "DTL (kN)": subject.dtl, "ACC (m/s^2)": subject.acc,
                              "reference ACC (m/s^2)": _acc_on_curve(reference, subject.dtl)})
    changes = {"ACC": table["ACC (m/s^2)"] / table["reference ACC (m/s^2)"] - 1.0}
    if claim.dtl is not None:
        changes["DTL"] = table["DTL (kN)"] / table["reference DTL (kN)"] - 1.0
    for name, change in changes.items():
        table[f"{name} change (%)"] = 100.0 * change
    paired = _paired_changes(claim, result, list(changes))
    for name, interval in paired.items():
        table[f"{name} change {result.scenario.analysis.confidence:.0%} interval (%)"] = \
            f"{100 * interval.lo:+.2f} ... {100 * interval.hi:+.2f}"
    expected = {"ACC": claim.acc, "DTL": claim.dtl}
    equal_dtl = "" if claim.subject.is_point and claim.reference.is_point else " at equal DTL"
    held, parts = [], []
    for name, change in changes.items():
        limits = expected[name]
        if limits is None:
            continue
        values = change.to_numpy(dtype=float)
        finite = values[np.isfinite(values)]
        if not len(finite):
            return _not_checked(claim, f"no DTL in common: {claim.subject.label} spans DTL "
                                       f"{_dtl_range(subject.dtl.to_numpy())}, {claim.reference.label} "
                                       f"{_dtl_range(reference.dtl.to_numpy())}")
        inside = (finite >= limits[0]) & (finite <= limits[1])
        held.append("all" if inside.all() else "some" if inside.any() else "none")
        if name in paired:
            shown_interval = f" ({100 * paired[name].lo:+.1f} ... {100 * paired[name].hi:+.1f} %)"
        else:
            shown_interval = ""
        shown = (f"{100 * finite[0]:+.1f} %{shown_interval}" if len(finite) == 1 else
                 f"{100 * finite.min():+.1f} ... {100 * finite.max():+.1f} % ({np.count_nonzero(inside)} of "
                 f"{len(finite)} points inside)")
        parts.append(f"{name}{equal_dtl if name == 'ACC' else ''} {shown}, expected {describe_change_range(limits)}")
    left_out = np.count_nonzero(~np.isfinite(changes["ACC"].to_numpy(dtype=float)))
    why = f"{claim.subject.label} against {claim.reference.label}: " + "; ".join(parts) + "."
    if left_out:
        why += f" {left_out} point(s) lie outside the reference curve's DTL range and are not compared."
    verdict = ("reproduced" if all(h == "all" for h in held) else
               "not reproduced" if all(h == "none" for h in held) else "partly")
    return Finding(claim, verdict, why, table)
