"""What a scenario needs to know of the FMUs it names: where they are, which are there,
a vehicle's ends, a table of parameters checked against an FMU, and how a controller is
wired to a car by variable names."""

from __future__ import annotations

from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.fmi.aliases import aliased_enumeration
from orchestrator.fmi.system import check_parameter, did_you_mean, model_description
from orchestrator.fmi.variables import enum_items
from orchestrator.study import values as read
from orchestrator.study.spec import HALF_CAR_ENDS, criteria_outputs

__all__ = ["FMU_DIR", "ROAD_FMU", "fmu_parameters", "vehicle_ends", "controller_connections", "fmu_names"]

#: Where `make fmus` puts the FMUs.
FMU_DIR = Path(__file__).resolve().parents[2] / "fmus"

ROAD_FMU = "Road"


def vehicle_ends(vehicle_fmu: Path) -> tuple[str, ...]:
    """("front", "rear") for a half car (it has both ends' criteria outputs), else ("",)."""
    outputs = {v.name for v in model_description(vehicle_fmu).modelVariables if v.causality == "output"}
    half = all(out.removeprefix("car.") in outputs for end in HALF_CAR_ENDS for out in criteria_outputs(end).values())
    return HALF_CAR_ENDS if half else ("",)


def controller_connections(vehicle_fmu: Path, controller_fmu: Path) -> list[tuple[str, str]]:
    """Connect a controller to a car by variable names: car outputs to the controller's
    inputs of the same name, the controller's outputs to the car's inputs of the same name."""
    car = {v.name: v.causality for v in model_description(vehicle_fmu).modelVariables}
    pairs = []
    for v in model_description(controller_fmu).modelVariables:
        if v.causality == "input":
            source = "road.front_height" if v.name == "road_height" else f"car.{v.name}"
            pairs.append((source, f"ctrl.{v.name}"))
        elif v.causality == "output" and car.get(v.name) == "input":
            pairs.append((f"ctrl.{v.name}", f"car.{v.name}"))
    return pairs


def fmu_parameters(ctx, table, fmu, path, reserved=None) -> dict:
    """Check a table of FMU parameters; enumeration items may be given by name."""
    if not isinstance(table, dict):
        raise ctx.error(path, table, f"a table of {fmu.stem} FMU parameters is required")
    md = model_description(fmu)
    variables = {v.name: v for v in md.modelVariables}
    checked = {}
    for name, value in table.items():
        key = read.join(path, name)
        if reserved and name in reserved:
            raise ctx.error(key, value, f"not allowed here: {reserved[name]}")
        var = variables.get(name)
        enumeration = None if var is None else aliased_enumeration(md, var)
        if enumeration is not None:  # one value under two names: the study reads the enumeration's
            raise ctx.error(key, value, f"{name} is the Integer alias of {enumeration.name} for tools without "
                                        f"enumerations; set {read.join(path, enumeration.name)} (by item name "
                                        f"or number) instead")
        if var is not None and var.type == "Enumeration" and isinstance(value, str):
            items = enum_items(fmu, name)
            if value not in items:
                raise ctx.error(key, value, f"allowed: {', '.join(f'{n!r} ({v})' for n, v in items.items())}"
                                            f"{did_you_mean(value, items)}")
            value = items[value]
        try:
            check_parameter(md, name, value)
        except ConfigError as exc:
            raise ctx.error(key, value, str(exc)) from None
        checked[name] = value
    return checked


def fmu_names(fmu_dir: Path) -> list[str]:
    return sorted(p.stem for p in fmu_dir.glob("*.fmu"))
