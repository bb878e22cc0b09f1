"""The record a study takes of a generated road: exactly one period of the profile."""

from __future__ import annotations

import math

__all__ = ["one_period", "ROAD_SET_BY_STUDY"]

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
