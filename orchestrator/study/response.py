"""Responses to a deterministic event: a step in the road (chapter 7's 0.1 m
step, Figs 7.4 and 7.6), for scenarios with ``[analysis] kind = "response"``.

Each system is simulated once (the road has nothing random) and the
analysis's signals are kept as time histories, with time measured from the
moment the front wheel meets the step; the rear wheel meets it wheelbase / V
later. A claim compares two systems' largest excursion of each signal over a
window of that time, e.g. before the rear wheel's contact, where only a law
with wheelbase preview can act.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from orchestrator.errors import SimulationError
from orchestrator.fmi.master import simulate as simulate_system
from orchestrator.fmi.variables import enum_name
from orchestrator.study.spec import ResponseClaim, Scenario, SystemSpec
from orchestrator.study.verdicts import Verdict

__all__ = ["ResponseResult", "front_contact", "rear_contact", "simulate", "excursions", "check", "plot", "table"]


@dataclass
class ResponseResult:
    spec: SystemSpec
    record: pd.DataFrame     # "time" (s after the front wheel's contact) and each signal
    rear_contact: float      # s after the front wheel's contact


def front_contact(spec: SystemSpec) -> float:
    """Simulation time at which the front wheel meets the step (0 for a road without one)."""
    r = spec.road_values
    return float(r["step_time"]) if enum_name(spec.road_fmu, "source", r["source"]) == "step" else 0.0


def rear_contact(spec: SystemSpec) -> float:
    """Time from the front wheel's contact to the rear wheel's: wheelbase / V."""
    return float(spec.road_values["wheelbase"]) / float(spec.road_values["V"])


def simulate(spec: SystemSpec, scenario: Scenario) -> ResponseResult:
    """One system's response (a pool task)."""
    sim = scenario.simulation
    try:
        frame = simulate_system(spec.build(sim.seeds[0]), stop_time=sim.stop_time, step=sim.step,
                                record=list(scenario.analysis.signals), record_from=sim.warmup, mode=sim.mode)
    except SimulationError as exc:
        raise SimulationError(f"system '{spec.name}': {exc}") from None
    frame["time"] = frame["time"] - front_contact(spec)
    return ResponseResult(spec=spec, record=frame, rear_contact=rear_contact(spec))


def excursions(result: ResponseResult, window: tuple[float, float]) -> dict[str, float]:
    """Largest |signal| of each recorded signal over the window (s after the front contact);
    every signal is a departure from static equilibrium, where the car starts."""
    t = result.record["time"].to_numpy()
    inside = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if not inside.any():
        raise SimulationError(f"system '{result.spec.name}': no recorded time in the window "
                              f"{window[0]:g} ... {window[1]:g} s after the front wheel's contact")
    return {name: float(np.max(np.abs(result.record[name].to_numpy()[inside])))
            for name in result.record.columns if name != "time"}


def check(claim: ResponseClaim, results: list[ResponseResult]) -> tuple[str, str, pd.DataFrame]:
    """The Verdict, why, and the numbers behind it."""
    by_name = {r.spec.name: r for r in results}
    subject = excursions(by_name[claim.subject], claim.window)
    reference = excursions(by_name[claim.reference], claim.window)
    rows = [{"signal": s, f"{claim.subject} largest |value|": subject[s],
             f"{claim.reference} largest |value|": reference[s],
             "ratio": subject[s] / reference[s] if reference[s] > 0 else np.inf} for s in claim.signals]
    numbers = pd.DataFrame(rows)
    held = numbers["ratio"].to_numpy() >= claim.ratio
    verdict = Verdict.REPRODUCED if held.all() else Verdict.NOT_REPRODUCED if not held.any() else Verdict.PARTLY
    shown = "; ".join(f"{r['signal']} x{r['ratio']:.3g}" for r in rows)
    why = (f"largest excursion of {claim.subject} against {claim.reference} from {claim.window[0]:g} to "
           f"{claim.window[1]:g} s after the front wheel's contact: {shown} (at least x{claim.ratio:g} expected).")
    return verdict, why, numbers


def table(results: list[ResponseResult]) -> pd.DataFrame:
    """Every system's signals on one time axis (s after the front wheel's contact)."""
    out = pd.DataFrame({"time": results[0].record["time"].to_numpy()})
    for r in results:
        for name in r.record.columns.drop("time"):
            out[f"{r.spec.name}/{name}"] = r.record[name].to_numpy()
    return out


#: Display scale and unit of a signal, by the end of its name (SI -> the thesis's units).
_DISPLAY = (("acceleration", 1.0, "m/s$^2$"), ("tyre_load", 1e-3, "kN"), ("force", 1e-3, "kN"),
            ("deflection", 1.0, "m"), ("displacement", 1.0, "m"), ("height", 1.0, "m"), ("velocity", 1.0, "m/s"))


def _display(signal: str) -> tuple[float, str]:
    return next(((scale, unit) for end, scale, unit in _DISPLAY if signal.endswith(end)), (1.0, ""))


def plot(results: list[ResponseResult], signals: tuple[str, ...], path, title: str = "") -> None:
    """One panel per signal, every system overlaid; the rear wheel's contact marked."""
    # imported here: a worker that imports this module for its results need not load matplotlib;
    from orchestrator.figures import new_figure  # off-screen, never through pyplot: a user's backend is left alone

    fig = new_figure(figsize=(8, 2.6 * len(signals)), constrained_layout=True)
    axes = fig.subplots(len(signals), 1, sharex=True)
    axes = np.atleast_1d(axes)
    for ax, signal in zip(axes, signals):
        scale, unit = _display(signal)
        for r in results:
            ax.plot(r.record["time"], r.record[signal] * scale, lw=1.0, label=r.spec.name)
        contact = results[0].rear_contact
        ax.axvline(0.0, color="0.5", lw=0.7, ls=":")
        ax.axvline(contact, color="0.3", lw=0.8, ls="--")
        ax.set_ylabel(f"{signal.split('.', 1)[-1].replace('_', ' ')}" + (f", {unit}" if unit else ""), fontsize=8)
        ax.grid(True, lw=0.3)
    axes[0].legend(fontsize=8, ncol=len(results))
    axes[0].set_title((title + "\n" if title else "") + f"front wheel meets the step at t = 0 (dotted), "
                      f"the rear at {results[0].rear_contact:.3g} s (dashed)", fontsize=9)
    axes[-1].set_xlabel("time after the front wheel meets the step, s")
    fig.savefig(path, dpi=120)
