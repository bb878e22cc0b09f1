"""A loaded scenario as plain dataclasses: its simulation and analysis settings, its
systems (road, vehicle and controller, wired), the thesis's reference values and the
claims to check. Each study kind's own spec lives with its kind (orchestrator.study.kinds).
These hold data only; orchestrator.study.load builds them from a TOML file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.fmi.system import Component, Connection, System

__all__ = ["CRITERIA", "UNITS", "HALF_CAR_ENDS", "criteria_outputs", "CRITERIA_OUTPUTS", "WIRINGS", "ANALYSIS_KINDS",
           "Thesis", "Simulation", "Analysis", "ResponseClaim", "SystemSpec", "Claim", "Target", "Comparison",
           "Scenario"]

#: The criteria and their units.
CRITERIA = ("ACC", "DTL", "SWS")
UNITS = {"ACC": "m/s^2", "DTL": "kN", "SWS": "m"}

#: The ends of a half car; a quarter car has one end, "".
HALF_CAR_ENDS = ("front", "rear")


def criteria_outputs(end: str = "") -> dict[str, str]:
    """The vehicle output each criterion is computed from, at one end of a half car
    ("front", "rear") or of a quarter car ("")."""
    prefix = f"car.{end}_" if end else "car."
    return {"ACC": f"{prefix}body_acceleration", "DTL": f"{prefix}tyre_load", "SWS": f"{prefix}suspension_deflection"}


CRITERIA_OUTPUTS = criteria_outputs()

#: Named standard wirings. quarter_car: the road under a single (front) wheel.
#: half_car: the road's front and rear tracks under the two wheels (the rear
#: exactly delayed by wheelbase / V; the loader sets the road's wheelbase to
#: the car's a + b). controlled_*: that, and a controller `ctrl` whose inputs
#: are fed by the car's outputs of the same names (its road_height by the
#: road) and whose outputs feed the car's inputs of the same names
#: (force_demand, damping_demand, ...): see `controller_connections`.
_QUARTER_CAR_ROAD = [("road.front_height", "car.road_height"), ("road.front_velocity", "car.road_velocity")]

_HALF_CAR_ROAD = [("road.front_height", "car.front_road_height"), ("road.front_velocity", "car.front_road_velocity"),
                  ("road.rear_height", "car.rear_road_height"), ("road.rear_velocity", "car.rear_road_velocity")]

WIRINGS = {
    "quarter_car": _QUARTER_CAR_ROAD,
    "controlled_quarter_car": _QUARTER_CAR_ROAD,
    "half_car": _HALF_CAR_ROAD,
    "controlled_half_car": _HALF_CAR_ROAD,
}


@dataclass(frozen=True)
class Thesis:
    """Reference values quoted from the thesis: ACC m/s^2, DTL kN, SWS m."""

    source: str
    values: dict[str, float]
    conditions: str = ""
    key: str = ""  # the thesis_tables.toml entry, when referred to by key


@dataclass(frozen=True)
class Simulation:
    duration: float  # recorded seconds per seed
    warmup: float    # discarded seconds before the record
    step: float      # communication step, s
    seeds: tuple[int, ...]
    mode: str

    @property
    def stop_time(self) -> float:
        return self.warmup + self.duration

    @property
    def samples(self) -> int:
        """Samples in one record (the row at the stop time would repeat the first)."""
        return round(self.duration / self.step)


@dataclass(frozen=True)
class Analysis:
    weighting: str
    band: tuple[float, float]
    ci: str
    batches: int
    confidence: float
    kind: str = "spectra"            # ANALYSIS_KINDS
    signals: tuple[str, ...] = ()    # response: the recorded time histories, "car.output"


#: spectra: criteria with intervals from random-road records; response: the
#: time histories `signals` after a deterministic event (a step in the road),
#: plotted with time measured from the front wheel's contact.
ANALYSIS_KINDS = ("spectra", "response")


@dataclass(frozen=True)
class ResponseClaim:
    """A thesis claim about a response: over `window` (s after the front wheel meets
    the step) the subject's largest excursion of each signal is at least `ratio`
    times the reference's."""
    text: str
    subject: str
    reference: str
    signals: tuple[str, ...]
    window: tuple[float, float]
    ratio: float


@dataclass
class SystemSpec:
    """One system of a scenario: the road and the vehicle, wired."""

    name: str
    vehicle: str
    vehicle_fmu: Path
    road_fmu: Path
    vehicle_parameters: dict   # as set on the vehicle FMU (enumeration names resolved)
    road_parameters: dict      # as set on the Road FMU, without the seed
    vehicle_values: dict       # every vehicle parameter: FMU defaults updated with the above
    road_values: dict          # every road parameter, likewise
    connections: list[Connection]
    periodic: bool             # the record is exactly one period of a generated road
    thesis: Thesis | None = None
    adjustments: list[str] = field(default_factory=list)  # what the loader changed, for the report
    controller: str | None = None          # the controller FMU's name, instantiated as `ctrl`
    controller_fmu: Path | None = None
    controller_parameters: dict = field(default_factory=dict)
    controller_values: dict = field(default_factory=dict)  # FMU defaults updated with the above
    ends: tuple[str, ...] = ("",)          # the vehicle's ends whose criteria are reported (HALF_CAR_ENDS or "")
    unconnected: frozenset[str] = frozenset()  # inputs left at their start values on purpose (System.unconnected)

    def at(self, end: str) -> "SystemSpec":
        """The system as reported at one of its ends: a half car's result at its
        rear is named `name-rear`; a quarter car's one end "" is the system itself."""
        return self if end == "" else dataclasses.replace(self, name=f"{self.name}-{end}", ends=(end,))

    @property
    def result_names(self) -> list[str]:
        """The names its results go by in reports and claims."""
        return [self.at(end).name for end in self.ends]

    def build(self, seed: int) -> System:
        components = [Component("road", self.road_fmu, {**self.road_parameters, "seed": seed}),
                      Component("car", self.vehicle_fmu, dict(self.vehicle_parameters))]
        if self.controller_fmu is not None:
            components.append(Component("ctrl", self.controller_fmu, dict(self.controller_parameters)))
        return System(components=components, connections=list(self.connections), unconnected=self.unconnected)


@dataclass(frozen=True)
class Claim:
    """A claim of the thesis about a sweep, and the check (SWEEP_CLAIMS) that tests it."""

    check: str
    text: str
    expected_gap: tuple[float, float] | None = None  # five_gain_lowest: range of its largest ACC gap, fraction


@dataclass(frozen=True)
class Target:
    """What a comparison refers to: one system (a point), several systems (a
    curve through their points, in the order given) or one curve of a sweep."""

    label: str                  # as written in the scenario
    systems: tuple[str, ...] = ()
    sweep: str | None = None
    curve: str | None = None    # an equal_workspace sweep's law; None for the one curve of other sweeps

    @property
    def is_point(self) -> bool:
        return len(self.systems) == 1


@dataclass(frozen=True)
class Comparison:
    """A thesis claim comparing a subject with a reference: the expected relative
    change of ACC (at equal DTL where either is a curve) and of DTL (two systems only),
    each as a range of fractions."""

    text: str
    subject: Target
    reference: Target
    acc: tuple[float, float] | None
    dtl: tuple[float, float] | None


@dataclass
class Scenario:
    path: Path
    title: str
    notes: list[str]
    road: dict                 # the scenario-wide [road] table as given
    simulation: Simulation
    analysis: Analysis
    timeseries: bool
    systems: list[SystemSpec]
    overrides: list[str] = field(default_factory=list)  # the --set arguments applied
    sweeps: list = field(default_factory=list)
    reference: str | None = None  # [report] reference: the system every PSD plot is overlaid with
    claims: list[Comparison] = field(default_factory=list)

    def without_sweeps(self) -> "Scenario":
        """The scenario as a worker's task carries it: unpickling a sweep's spec would make the
        worker import the module of its kind, and so scipy and matplotlib."""
        return dataclasses.replace(self, sweeps=[])
