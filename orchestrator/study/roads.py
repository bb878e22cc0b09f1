"""A system's road as the loader sets it: the record exactly one period of the generated
profile, the parameters the study sets itself, and what the road decides for the vehicle
(its speed, its wheelbase on the road, the deflection limit that tells a diverging response)."""

from __future__ import annotations

import math

from orchestrator.analysis import road_spectra
from orchestrator.fmi.variables import enum_name

__all__ = ["one_period", "ROAD_SET_BY_STUDY", "DEFLECTION_MARGIN", "vehicle_speed", "deflection_limit", "wheelbase"]

#: Road parameters the study sets itself, so a scenario must not.
ROAD_SET_BY_STUDY = {
    "seed": "set from simulation.seeds",
    "length": "set by the study to V x simulation.duration, so the record is exactly one profile period",
}


def one_period(ctx, sim, values, path, adjustments):
    """Road `ds` and `length` for a record that is exactly one period of the
    generated profile: its N = length / ds must be a power of two, so ds is
    lowered (never raised) to the nearest value that makes it so."""
    distance = values["V"] * sim.duration
    requested = values["ds"]
    exponent = max(2, math.ceil(math.log2(distance / requested) - 1e-9))
    ds = distance / 2 ** exponent
    if exponent > 26:
        raise ctx.error(f"{path}.V", values["V"],
                        f"V x simulation.duration = {distance:g} m needs 2^{exponent} road samples of "
                        f"{requested:g} m; the Road FMU allows 2^26: shorten the duration or raise road.ds")
    if abs(ds - requested) > 1e-12 * requested:
        adjustments.append(f"road ds = {ds:.6g} m (requested {requested:g} m) so that the record, "
                           f"V x duration = {values['V']:g} m/s x {sim.duration:g} s = {distance:g} m, "
                           f"is exactly one period of the profile (2^{exponent} samples)")
    return ds, distance


#: A vehicle FMU stops the run when a deflection passes its deflection_limit (a diverging response);
#: where the road makes its 10 m default too tight, the loader sets it to this many times the road's
#: amplitude: a stable car's deflection stays within a few amplitudes, and a diverging one passes any
#: bound within a few e-folding times.
DEFLECTION_MARGIN = 10.0


def vehicle_speed(ctx, path, parameters, vehicle_values, road_values, adjustments):
    """A half car that delays its rear road itself (pade mode) needs the road's speed."""
    V = road_values["V"]
    if "V" not in parameters:
        parameters["V"] = vehicle_values["V"] = V
        adjustments.append(f"vehicle V = {V:g} m/s, the road's (its Pade delay is wheelbase / V)")
    elif abs(parameters["V"] - V) > 1e-9 * V:
        raise ctx.error(f"{path}.parameters.V", parameters["V"], f"must equal the road's V = {V:g} m/s "
                                                                 "(or be left out: it is then set to it)")


def deflection_limit(road_fmu, road_values, source, parameters, vehicle_values, adjustments):
    """The vehicle's deflection_limit from the road's amplitude, where DEFLECTION_MARGIN times that
    amplitude exceeds the FMU's default: a step's height, or 4 x the rms height of a generated
    profile. A measured profile is a real road, on which the default is beyond any car."""
    if source == "step":
        amplitude, what = abs(road_values["step_height"]), "the step's height"
    else:
        iso_class = enum_name(road_fmu, "iso_class", road_values["iso_class"])
        psd = road_spectra.from_parameters(source, road_values, iso_class)
        if psd is None:
            return
        amplitude = 4.0 * psd.profile_rms(road_values["length"], road_values["ds"])
        what = "4 x the profile's rms height"
    limit = DEFLECTION_MARGIN * amplitude
    if limit > vehicle_values["deflection_limit"]:
        parameters["deflection_limit"] = vehicle_values["deflection_limit"] = limit
        adjustments.append(f"vehicle deflection_limit = {limit:.3g} m, {DEFLECTION_MARGIN:g} x the road's amplitude "
                           f"({what}, {amplitude:.3g} m): a deflection beyond it stops the run as diverging")


def wheelbase(ctx, raw, path, vehicle_values, road, road_values, adjustments):
    """The road's rear track must lag the front by the car's own wheelbase a + b."""
    if not {"a", "b"} <= set(vehicle_values):
        return
    wheelbase = vehicle_values["a"] + vehicle_values["b"]
    given = raw.get("road", {}).get("wheelbase", road.get("wheelbase"))
    if given is None:
        road["wheelbase"] = road_values["wheelbase"] = wheelbase
        adjustments.append(f"road wheelbase = a + b = {wheelbase:g} m, the car's, so the rear wheel meets "
                           f"the front wheel's road {wheelbase:g} m / V later")
    elif abs(given - wheelbase) > 1e-9 * wheelbase:
        where = f"{path}.road.wheelbase" if "wheelbase" in raw.get("road", {}) else "road.wheelbase"
        raise ctx.error(where, given, f"must equal the car's a + b = {wheelbase:g} m (or be left out: "
                                      "it is then set to a + b)")
