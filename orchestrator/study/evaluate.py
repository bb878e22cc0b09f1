"""Evaluating one system: its linear model where it has one, one seed simulated and
analysed (criteria, batch means, periodograms), the seeds combined into estimates with
intervals, and the exact frequency-domain values; and a controller redesigned for a set
of weights and evaluated (exactly where the loop is linear, else co-simulated).

Each record is exactly one period of the generated road (see ``load.one_period``), so
its periodogram with a rectangular window has no leakage: that is the point estimate,
one per seed, and the reported value is their mean. The interval is either across seeds
(Student t on the per-seed values) or from batch means: every seed's record is cut into
``analysis.batches`` batches and all batches of all seeds form one sample. Batches use
the same rectangular window, so the mean of their band mean squares equals the full
record's up to band-edge leakage and the interval is centred on the point estimate
(Hann-windowed batches weight each batch's middle, and their mean wandered by +-2 % from
the full record's). A measured (non-periodic) road is Hann-windowed throughout.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from orchestrator.analysis import half_car, linear, road_spectra
from orchestrator.analysis.criteria import (
    SCALE,
    Interval,
    confidence_interval,
    mean_square_interval,
)
from orchestrator.analysis.weighting import psd_weight
from orchestrator.control import models as control_models
from orchestrator.control.design import limited_state
from orchestrator.control.models import FMU_SIGNALS
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.variables import enum_name
from orchestrator.study.fmus import controller_connections
from orchestrator.study.results import SystemResult
from orchestrator.study.seeds import SeedResult, record_criteria, records, simulate_system
from orchestrator.study.spec import CRITERIA, CRITERIA_OUTPUTS, WIRINGS, Scenario, SystemSpec

__all__ = ["linear_model", "road_psd", "combine_seeds", "exact_criteria", "evaluate", "design_and_evaluate", "Unusable",
           "KILO"]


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


def road_psd(spec):
    """The road_spectra form the Road FMU generates from, or None for a measured profile
    (`spec`: anything with road_fmu and road_values, a system or a sweep)."""
    r = spec.road_values
    return road_spectra.from_parameters(enum_name(spec.road_fmu, "source", r["source"]), r,
                                        enum_name(spec.road_fmu, "iso_class", r["iso_class"]))


def combine_seeds(spec: SystemSpec, seeds: list[SeedResult], scenario: Scenario) -> SystemResult:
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
        exact, exact_spectra = exact_criteria(spec, f, a)
        unstable = None
    except linear.UnstableClosedLoop as exc:
        exact, exact_spectra, unstable = None, None, exc.eigenvalue
    return SystemResult(spec=spec, metrics=metrics, per_seed=per_seed, exact=exact, frequency=f,
                        spectra=spectra, exact_spectra=exact_spectra, first_record=seeds[0].record, batch_ms=batch_ms,
                        unstable=unstable)


def exact_criteria(spec: SystemSpec, f: np.ndarray, a) -> tuple[dict | None, dict | None]:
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


KILO = 1e3             # thesis units (t, kN/m, kNs/m) <-> SI

#: Start of every design search: the Table 3.1 passive car's law (22 kN/m,
#: 1.5 kNs/m), stable for any weights. The spring design's model has the
#: spring, so its law is only the damper's.
ACTIVE_START = (-22.0, -1.5, 1.5)

SPRING_START = (0.0, -1.5, 1.5)


class Unusable(Exception):
    """A sweep point that gives no usable design; the message says why."""


def design_and_evaluate(base: SystemSpec, design_kind: str, alpha: float, weights: dict, scenario: Scenario):
    """(design, controller parameters, criteria, "exact" or "co-simulated") of the system `base`, its
    controller redesigned for one set of weights: `design_kind` "active", "spring" or
    "active_minus_spring" (load.DESIGNS); `alpha`, the design road's filter coefficient, cycles/m."""
    v = base.vehicle_values
    car = {"mb": v["Mb"] / KILO, "mw": v["Mw"] / KILO, "kt": v["Kt"] / KILO}
    V = base.road_values["V"]
    index = {"q1": weights["q1"], "q2": weights["q2"], "rho": weights["rho"]}
    try:
        if design_kind == "spring":
            model = control_models.semi_active_quarter_car(**car, ks=v["Ks"] / KILO, V=V, alpha=alpha)
            design = limited_state(model, "limited", **index, q3=weights["q3"], K0=SPRING_START)
        else:
            model = control_models.active_quarter_car(**car, road="filtered", V=V, alpha=alpha)
            design = limited_state(model, "limited", **index, K0=ACTIVE_START)
    except (ValueError, ArithmeticError) as exc:
        raise Unusable(f"no design: {exc}") from None
    if design_kind == "active":
        parameters = control_models.to_state_feedback("limited", design.gains)
    else:
        gains = design.gains if design_kind == "spring" else control_models.active_minus_spring(design.gains,
                                                                                                v["Ks"] / KILO)
        parameters = dict(zip(("K_deflection", "K_wheel_velocity", "K_body_velocity"), map(float, gains * KILO)))
    system = dataclasses.replace(base, controller_parameters={**base.controller_parameters, **parameters},
                                 controller_values={**base.controller_values, **parameters})
    c, how = evaluate(system, scenario)
    return design, parameters, c, how


def evaluate(spec: SystemSpec, scenario: Scenario):
    """Criteria of a system: exact where it is linear on a generated road (linear.UnstableClosedLoop if its
    loop is unstable), else from co-simulating the first seed."""
    model, road = linear_model(spec), road_psd(spec)
    a, sim = scenario.analysis, scenario.simulation
    if model is not None and road is not None:
        return linear.criteria(model, road, spec.road_values["V"], f_band=a.band, weighting=a.weighting), "exact"
    try:
        spec.build(sim.seeds[0]).check()
    except ConfigError as exc:
        raise Unusable(f"not realisable: {exc}") from None
    try:
        frame = simulate_system(spec, sim.seeds[0], sim, list(CRITERIA_OUTPUTS.values()))
    except SimulationError as exc:
        raise Unusable(f"simulation failed: {exc}") from None
    return record_criteria(records(frame, sim.samples), spec, scenario), "co-simulated"
