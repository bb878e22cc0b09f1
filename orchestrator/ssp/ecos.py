"""Running an SSP archive in ecos, a third-party co-simulation engine, to
check the orchestrator against it.

ecos comes as binaries inside the `ecospy` package (`pip install ecospy`);
it needs Intel TBB's runtime (Debian/Ubuntu: `apt-get install libtbb12`).
`run_ecos` runs `ecos simulate` in a temporary folder (ecos writes its CSV into
the working directory) and returns that CSV as a DataFrame with the
orchestrator's column names.

What ecos does, and what that means for a comparison:
- its master is Jacobi: every FMU steps, then outputs go to inputs;
- it sends no input derivatives, so a vehicle holds its road input over a step;
- its CSV prints every Real with six decimals (C++ std::to_string): values
  agree to 5e-7 absolute at best;
- it stops one step short when the accumulated time lands just below stopTime,
  so it is given half a step more, and the step count is checked;
- a run of fewer than 10 steps crashes it, so such runs are refused here.
"""

from __future__ import annotations

import importlib.util
import os
import re
import stat
import subprocess
import tempfile
from pathlib import Path

import pandas as pd

from orchestrator.errors import ConfigError, SimulationError

__all__ = ["EcosUnavailable", "ecos_executable", "run_ecos", "CSV_RESOLUTION", "MIN_STEPS"]

#: Absolute resolution of the Reals in ecos's CSV (six decimals).
CSV_RESOLUTION = 1e-6
#: ecos crashes on shorter runs.
MIN_STEPS = 10
_COLUMN = re.compile(r"(?P<component>[^:]+)::(?P<variable>.+)\[(?P<type>REAL|INT|BOOL|STR)\]")


class EcosUnavailable(RuntimeError):
    """ecos cannot be run here; the message says what to install."""


def _binaries() -> Path:
    # find_spec, not import: importing ecospy loads its library, which fails without TBB
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        raise EcosUnavailable("ecos is not installed: install the Python package ecospy (pip install ecospy)")
    return Path(next(iter(spec.submodule_search_locations))) / "binaries"


def ecos_executable() -> Path:
    """The ecos program shipped in ecospy, made executable (a wheel may not keep
    the mode bits) and checked to start."""
    folder = _binaries()
    suffix = ".exe" if os.name == "nt" else ""
    exe = folder / f"ecos{suffix}"
    if not exe.is_file():
        raise EcosUnavailable(f"ecospy has no ecos program for this platform ({exe} is missing)")
    for program in (exe, folder / f"proxyfmu{suffix}"):  # ecos starts proxyfmu for remote FMUs
        if program.is_file() and not os.access(program, os.X_OK):
            try:
                program.chmod(program.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            except OSError as exc:
                raise EcosUnavailable(f"{program} is not executable and cannot be made so: {exc}") from None
    probe = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        missing = re.search(r"error while loading shared libraries: (\S+?):", probe.stderr)
        if missing and "tbb" in missing.group(1):
            raise EcosUnavailable(f"ecos cannot start: {missing.group(1)} is missing "
                                  "(Intel TBB runtime; Debian/Ubuntu: apt-get install libtbb12)")
        if missing:
            raise EcosUnavailable(f"ecos cannot start: the shared library {missing.group(1)} is missing")
        lines = (probe.stderr + probe.stdout).strip().splitlines()
        raise EcosUnavailable(f"ecos cannot start (exit status {probe.returncode}): "
                              f"{lines[-1] if lines else 'no message'}")
    return exe


def _frame(csv: Path, t0: float, h: float) -> pd.DataFrame:
    """ecos's CSV with `time` and `component.variable` columns. Time is
    t0 + iterations * h: ecos prints its accumulated time with six digits."""
    raw = pd.read_csv(csv, skipinitialspace=True)
    columns = {"time": "time"}
    for name in raw.columns[2:]:
        match = _COLUMN.fullmatch(name)
        if match is None:
            raise SimulationError(f"ecos wrote an unexpected CSV column '{name}'")
        columns[name] = f"{match['component']}.{match['variable']}"
    values = raw.drop(columns=["time", "iterations"]).rename(columns=columns)
    return pd.concat([pd.DataFrame({"time": t0 + h * raw["iterations"].to_numpy()}), values], axis=1)


def run_ecos(ssp, stop_time: float, step: float, start_time: float = 0.0,
             parameter_set: str | None = "parameters", timeout: float = 600) -> pd.DataFrame:
    """Run an SSP archive in ecos with a fixed step and return every variable
    it logs, one row per communication point from start_time to stop_time.

    parameter_set names the SSV parameter set to apply (ecos applies none
    unless named); None applies none.
    """
    ssp = Path(ssp).resolve()
    if not ssp.is_file():
        raise ConfigError(f"{ssp}: no such SSP archive")
    n_steps = round((stop_time - start_time) / step)
    if abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ConfigError(f"the step {step} s must divide the interval {start_time}..{stop_time} s")
    if n_steps < MIN_STEPS:
        raise ConfigError(f"stop_time = {stop_time}: ecos needs at least {MIN_STEPS} steps "
                          f"(this run has {n_steps} of {step} s)")
    exe = ecos_executable()
    command = [str(exe), "simulate", "--path", str(ssp), "--stepSize", repr(step), "--startTime", repr(start_time),
               "--stopTime", repr(stop_time + step / 2), "--logLevel", "warn"]  # half a step more: see above
    if parameter_set:
        command += ["--parameterSet", parameter_set]
    with tempfile.TemporaryDirectory(prefix="ecos-") as work:
        try:
            done = subprocess.run(command, cwd=work, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise SimulationError(f"ecos did not finish {ssp.name} within {timeout:g} s") from None
        if done.returncode != 0:
            lines = (done.stderr + done.stdout).strip().splitlines()
            raise SimulationError(f"ecos failed on {ssp.name} (exit status {done.returncode}): "
                                  f"{lines[-1] if lines else 'no message'}")
        written = sorted(Path(work).glob("*.csv"))
        if len(written) != 1:
            raise SimulationError(f"ecos wrote {len(written)} CSV files for {ssp.name}, expected one")
        frame = _frame(written[0], start_time, step)
    if len(frame) != n_steps + 1:
        raise SimulationError(f"ecos wrote {len(frame)} rows for {ssp.name}, expected {n_steps + 1} "
                              f"({n_steps} steps of {step} s)")
    return frame
