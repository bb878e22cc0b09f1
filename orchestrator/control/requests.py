"""The laws the ``design`` and ``design-half-car`` commands ask for: the options
checked, the law designed, and all that the command prints and writes as one result.

A request holds a command's options as given (the quarter car's car in SI, the
weights in thesis units). A mistake in them is a ConfigError that names the
option as the command line spells it (``--q1 -1: ...``), and a law with no
stabilising optimum a NoSolutionError giving the search's evidence. Nothing
here prints or touches a scenario file (``study.edit`` writes a law into one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from orchestrator.analysis import half_car as hc
from orchestrator.analysis.pade import parse_approximation
from orchestrator.control import half_car, models
from orchestrator.control.design import limited_state, lqr_full_state, performance_index
from orchestrator.control.laws import DESIGN_ROADS
from orchestrator.errors import ConfigError, NoSolutionError

__all__ = ["Law", "QuarterCarRequest", "HalfCarRequest"]

_KILO = 1e3  # SI (kg, N/m) -> thesis units (t, kN/m)


@dataclass(frozen=True)
class Law:
    """A designed law as a design command reports it."""

    summary: dict     # every figure the command prints, in print order (JSON-ready)
    parameters: dict  # the controller FMU's parameters (SI): what ``--into`` writes
    car: dict         # the design model's car as the plant FMU's parameters (SI), for comparing a scenario's car
                      # with; {} when there is none to compare


def _check_positive(options: dict) -> None:
    """Each option given (not None) must be a finite number > 0."""
    for option, value in options.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{option} {value:g}: a finite number > 0 is required")


@dataclass(frozen=True)
class QuarterCarRequest:
    """A chapter-4 law (``design``): the weights q1, q2, rho of J (thesis units), the
    design road (default: the law's first in ``DESIGN_ROADS``) at speed V (m/s) with
    filter coefficient alpha (cycles/m), and the car in SI (default: Table 3.1)."""

    controller: ClassVar[str] = "StateFeedback"

    law: str
    q1: float
    q2: float
    rho: float = 1.0
    V: float = 20.0
    road: str | None = None
    alpha: float = 0.005
    mb: float | None = None
    mw: float | None = None
    kt: float | None = None

    def __post_init__(self):
        if self.law not in DESIGN_ROADS:
            raise ConfigError(f"--law {self.law}: allowed: {', '.join(DESIGN_ROADS)}")
        _check_positive({"--q1": self.q1, "--q2": self.q2, "--rho": self.rho, "--V": self.V,
                         "--alpha": self.alpha, "--mb": self.mb, "--mw": self.mw, "--kt": self.kt})
        roads = DESIGN_ROADS[self.law]
        if self.road is not None and self.road not in roads:
            raise ConfigError(f"--road {self.road}: the {self.law} law is designed on {' or '.join(roads)} white noise"
                              + (" (on a filtered road the full-state law is --law full)"
                                 if self.law in ("thompson", "suboptimal") else
                                 " (the integrated road's absolute height is unbounded)"))

    def design(self) -> Law:
        road = self.road or DESIGN_ROADS[self.law][0]
        vehicle = {"mb": models.MB if self.mb is None else self.mb / _KILO,
                   "mw": models.MW if self.mw is None else self.mw / _KILO,
                   "kt": models.KT if self.kt is None else self.kt / _KILO}
        model = models.active_quarter_car(**vehicle, road=road, V=self.V, alpha=self.alpha)
        weights = f"--law {self.law} --q1 {self.q1:g} --q2 {self.q2:g} --rho {self.rho:g}"
        try:
            if self.law == "limited":
                result = limited_state(model, "limited", self.q1, self.q2, self.rho)
            else:
                result = lqr_full_state(model, self.q1, self.q2, self.rho)
        except (ValueError, ArithmeticError) as exc:  # no stabilising start, or no Riccati solution
            raise ConfigError(f"{weights}: no design ({exc})") from None
        J, grad_norm = result.J, result.grad_norm
        if self.law == "suboptimal":
            # Thompson's gains applied as (4.26): its own index, on x1 - x2, x3, x4 with gains -K2, K3, K4.
            _, k2, k3, k4 = result.gains
            J, grad = performance_index(model, [-k2, k3, k4], "limited", self.q1, self.q2, self.rho)
            grad_norm = float(math.hypot(*grad)) if math.isfinite(J) else math.nan
        where = f"{weights} --road {road}"
        if not result.converged:
            raise NoSolutionError(f"{where}: {result.failure}; no gains written")
        if not math.isfinite(J) or max(e.real for e in result.eigenvalues) >= 0:
            raise NoSolutionError(f"{where}: the closed loop is unstable; no gains written")
        state_feedback = models.to_state_feedback(self.law, result.gains)
        car = _si(vehicle)
        summary = {
            "law": self.law, "q1": self.q1, "q2": self.q2, "rho": self.rho, "V": self.V, "road": road,
            "alpha": self.alpha, "vehicle": car,
            "gains": dict(zip(models.LAWS[self.law], map(float, result.gains))), "J": J, "grad_norm": grad_norm,
            "converged": result.converged, "iterations": result.iterations, "state_feedback": state_feedback,
        }
        # the design model has no passive spring or damper, no tyre damping and no actuator lag
        return Law(summary, state_feedback, {**car, "Ks": 0.0, "Cs": 0.0, "Ct": 0.0, "T_actuator": 0.0})


def _si(vehicle: dict) -> dict:
    """The design model's car in SI (kg, N/m), to 12 digits so Table 3.1's 45.4 kg does not show as 45.400000000000006."""
    return {name: float(f"{vehicle[key] * _KILO:.12g}") for name, key in (("Mb", "mb"), ("Mw", "mw"), ("Kt", "kt"))}


@dataclass(frozen=True)
class HalfCarRequest:
    """A chapter-7 limited-state law (``design-half-car``) of the Table 7.1 half car:
    the weights (thesis units), the car ("active" or "semi_active"), the design road
    ("uncorrelated", "pade" on the approximation ``pade`` as named in
    ``pade.APPROXIMATIONS``, or "exact"), the road's speed V and filter alpha, whether
    the front law's gains on rear measurements are held at zero (eqs 7.49, 7.51), and
    whether the springs are taken from an active law (``minus_spring``)."""

    controller: ClassVar[str] = "HalfCarLimitedState"

    q_tyre: float
    q_suspension: float
    car: str = "active"
    road: str = "uncorrelated"
    pade: str = "thesis-4"
    q_body: float = 0.0
    rho: float = 1.0
    V: float = 20.0
    alpha: float = 0.005
    hold_front_on_rear: bool = False
    minus_spring: bool = False

    def __post_init__(self):
        _check_positive({"--q-tyre": self.q_tyre, "--q-suspension": self.q_suspension, "--rho": self.rho,
                         "--V": self.V, "--alpha": self.alpha})
        if not (math.isfinite(self.q_body) and self.q_body >= 0):
            raise ConfigError(f"--q-body {self.q_body:g}: a finite number >= 0 is required")
        if self.q_body and self.car != "semi_active":
            raise ConfigError(f"--q-body {self.q_body:g}: body acceleration is an output of the semi-active "
                              "design model only (--car semi_active)")
        if self.minus_spring and self.car != "active":
            raise ConfigError("--minus-spring: subtracts the springs from an active law (--car active); a "
                              "semi-active design already has them")
        try:
            parse_approximation(self.pade)
        except ValueError as exc:
            raise ConfigError(f"--pade {self.pade}: {exc}") from None

    def design(self) -> Law:
        kind, order = parse_approximation(self.pade)
        model = half_car.design_model(self.car, self.road, V=self.V, alpha=self.alpha, order=order,
                                      approximation=kind)
        weights = dict(q_tyre=self.q_tyre, q_suspension=self.q_suspension, q_body=self.q_body, rho=self.rho)
        where = (f"--car {self.car} --road {self.road}{f' --pade {self.pade}' if self.road == 'pade' else ''} "
                 f"--q-tyre {self.q_tyre:g} --q-suspension {self.q_suspension:g}")
        try:
            if self.road == "exact":  # its default holds FRONT_ON_REAR; all False holds nothing
                result = half_car.exact_delay_design(model, held=half_car.FRONT_ON_REAR & self.hold_front_on_rear,
                                                     **weights)
            else:
                result = half_car.limited_state(
                    model, held=half_car.FRONT_ON_REAR if self.hold_front_on_rear else None, **weights)
        except (ValueError, ArithmeticError) as exc:
            raise ConfigError(f"{where}: no design ({exc})") from None
        if not result.converged:
            hint = ("; eq 7.49 holds the front law's gains on rear measurements at zero (--hold-front-on-rear)"
                    if self.road != "uncorrelated" and not self.hold_front_on_rear else "")
            raise NoSolutionError(f"{where}: {result.failure}; no gains written{hint}")
        exact = half_car.design_model(self.car, "exact", V=self.V, alpha=self.alpha)
        J_exact = half_car.exact_delay_index(exact, result.K, rho=self.rho,
                                             q=half_car.weights(exact, self.q_tyre, self.q_suspension,
                                                                self.q_body)).J
        K = hc.active_minus_spring(result.K) if self.minus_spring else result.K
        parameters = hc.controller_parameters(K)
        summary = {
            "car": self.car, "road": self.road, "pade": self.pade if self.road == "pade" else None,
            "q_tyre": self.q_tyre, "q_suspension": self.q_suspension, "q_body": self.q_body, "rho": self.rho,
            "V": self.V, "alpha": self.alpha, "hold_front_on_rear": self.hold_front_on_rear,
            "minus_spring": self.minus_spring, "K": K.tolist(), "J": result.J, "grad_norm": result.grad_norm,
            "converged": result.converged, "iterations": result.iterations, "J_exact": J_exact,
            "controller_parameters": parameters,
        }
        return Law(summary, parameters, {})
