"""Run an SSP with this master (``run-ssp``): its default experiment, with what the
caller gives in place of what it says, and the recorded variables as CSV."""

from __future__ import annotations

from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.files import replaced_whole
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import System, model_description
from orchestrator.ssp.load import default_experiment, load_ssp
from orchestrator.ssp.schema import EXPERIMENT_ANNOTATION

__all__ = ["real_outputs", "run_ssp"]


def real_outputs(system: System) -> list[str]:
    """Every Real output of every component, `component.variable` (what the master can record)."""
    return [f"{c.name}.{v.name}" for c in system.components for v in model_description(c.fmu).modelVariables
            if v.causality == "output" and v.type == "Real"]


def run_ssp(ssp_path, out_csv, stop_time: float | None = None, step: float | None = None, mode: str | None = None,
            record=None) -> Path:
    """Run an SSP with the master and write the recorded variables (default: every
    Real output) as CSV. Arguments not given come from the SSP's default experiment:
    the record runs from its startTime to stopTime, after the warm-up of our
    annotation (the simulation starts warm-up seconds before startTime)."""
    system = load_ssp(ssp_path)
    experiment = default_experiment(ssp_path)
    start = experiment.start_time or 0.0
    warm_up = experiment.warm_up or 0.0
    stop = stop_time if stop_time is not None else experiment.stop_time
    step = step if step is not None else experiment.step
    mode = mode or experiment.mode or "ordered"
    if stop is None:
        raise ConfigError(f"{ssp_path}: its DefaultExperiment has no stopTime; give --stop-time")
    if not stop > start:
        raise ConfigError(f"--stop-time {stop!r}: the record of {ssp_path} starts at its startTime {start!r} "
                          f"(after a {warm_up!r} s warm-up); give a later stop time")
    if step is None:
        raise ConfigError(f"{ssp_path}: it gives no communication step (annotation {EXPERIMENT_ANNOTATION}); "
                          "give --step")
    frame = simulate(system, stop_time=stop, step=step, record=list(record) if record else real_outputs(system),
                     start_time=start - warm_up, record_from=start, mode=mode)
    out = Path(out_csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    with replaced_whole(out, "w", encoding="utf-8", newline="") as f:
        frame.to_csv(f, index=False, float_format="%.17g")
    return out
