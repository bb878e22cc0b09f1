"""One road identification as ``identify-road`` asks for it: the options checked, the
fit (from a CSV of measured time histories, or from rms values as Table 8.1 gives
them), and its results folder written.

Errors name the options as the command line spells them (``--speed``, ``--band``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from orchestrator.errors import ConfigError
from orchestrator.identify import fit as fitting, measurements, report
from orchestrator.report import folders

__all__ = ["Identification", "identify_road"]


@dataclass(frozen=True)
class Identification:
    """What an identification wrote and what the command prints of it."""

    summary: list[str]    # the estimates, one line per road
    out: Path             # the results folder written
    files: list[str]      # its files
    scenario: str | None  # the identified road(s) as a scenario's text, when asked for


def identify_road(csv=None, rms=None, *, speed=None, vehicle=(), band=None, signals=None, fit="G,p", p=None,
                  arm_position=None, n_co=None, confidence=0.95, out=None, scenario=False,
                  progress=None) -> Identification:
    """Identify a road from `csv` (time histories, needs `speed`) or from `rms` (a TOML
    of rms values, which gives each road's speed, band and signals).

    `vehicle` is KEY=VALUE texts (``fit.parse_vehicle``), `fit` the fitted names
    ("G,p,Ct"), `signals` the CSV columns to fit ("body_acceleration,..."; default
    all); None elsewhere means the default of ``orchestrator.identify.fit``. `out`
    defaults to results/identify-<file name>; `scenario` asks for the scenario text;
    `progress(bytes read, size)` is called as the CSV is read (measurements.read_csv).
    """
    if (csv is None) == (rms is None):
        raise ConfigError("identify-road: give either MEASUREMENTS.csv (with --speed) or --rms VALUES.toml")
    if not 0 < confidence < 1:
        raise ConfigError(f"--confidence {confidence:g}: a level between 0 and 1 is required")
    names = fitting.parse_fit(fit)
    arm = None if arm_position is None else fitting.check_arm_position(arm_position)
    n_co = None if n_co is None else fitting.check_n_co(n_co)
    p = None if p is None else fitting.check_p(p)
    if rms is not None:
        for option, value in (("--speed", speed), ("--band", band), ("--signals", signals)):
            if value is not None:
                raise ConfigError(f"{option}: not used with --rms (the file gives each road's speed, the band "
                                  "of its values and which values there are)")
        data = fitting.read_rms(rms, vehicle, arm, n_co)
        out = out or Path("results") / f"identify-{Path(rms).stem}"
        folders.prepare(out)  # refused before the fit, not after
        result = fitting.fit_rms(data, names, p=3.0 if p is None else p, confidence=confidence)
        files = report.write_rms_results(result, out)
        return Identification(report.rms_summary(result), out, files,
                              report.rms_scenario(result) if scenario else None)
    if speed is None:
        raise ConfigError("--speed: missing; the run's speed in m/s is required with MEASUREMENTS.csv")
    speed = fitting.check_speed(speed)
    car = fitting.parse_vehicle(vehicle)
    band = fitting.PSD_BAND if band is None else tuple(band)
    measured = measurements.read_csv(csv, _signals(signals), progress)
    out = out or Path("results") / f"identify-{Path(csv).stem}"
    folders.prepare(out)  # refused before the fit, not after
    result = fitting.fit_psd(measured, speed, car, band, names, fitting.ARM_POSITION if arm is None else arm,
                             fitting.N_CO if n_co is None else n_co, 2.5 if p is None else p, confidence)
    files = report.write_psd_results(result, out)
    return Identification(report.psd_summary(result), out, files, report.psd_scenario(result) if scenario else None)


def _signals(text: str | None) -> tuple[str, ...]:
    """``"body_acceleration,arm_acceleration"`` -> the columns to fit, each once (None: all)."""
    if text is None:
        return tuple(measurements.SIGNALS)
    signals = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in signals if s not in measurements.SIGNALS]
    if bad or not signals or len(set(signals)) != len(signals):
        raise ConfigError(f"--signals {text}: one or more of {', '.join(measurements.SIGNALS)}, "
                          "each once, is required")
    return signals
