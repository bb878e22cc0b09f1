"""Measured time histories of a passive car (thesis chapter 8) read from a CSV file.

The file has a header row naming its columns; the ones read are

==========================  =======  ==========================================================
column                      unit     what
==========================  =======  ==========================================================
``time``                    s        sample time, strictly increasing, uniformly spaced
``body_acceleration``       m/s^2    vertical body acceleration above the wheel (z2'')
``arm_acceleration``        m/s^2    vertical acceleration of the suspension arm (wishbone)
                                     at a point between body and wheel (see ``identify``)
``suspension_displacement`` m        suspension displacement, body to wheel (LVDT; its sign
                                     and mean do not matter: only its PSD is used)
==========================  =======  ==========================================================

Other columns are ignored, as are blank lines and lines starting with ``#``
(e.g. a note naming the source of the data). Each mistake is one ConfigError
line naming the file, the line and column, the value and what is allowed.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orchestrator.errors import ConfigError

__all__ = ["TIME", "SIGNALS", "Measurements", "read_csv", "MIN_ROWS", "UNIFORM_TOLERANCE"]

TIME = "time"
#: The measured signals: column name -> (unit, what it is).
SIGNALS = {
    "body_acceleration": ("m/s^2", "vertical body acceleration above the wheel"),
    "arm_acceleration": ("m/s^2", "vertical suspension-arm (wishbone) acceleration"),
    "suspension_displacement": ("m", "suspension displacement"),
}
#: Fewest samples a record may have.
MIN_ROWS = 64
#: Largest allowed departure of one time step from the record's (median) step, as a fraction of it
#: (room for times printed to a few digits; a dropped or repeated sample is far beyond it).
UNIFORM_TOLERANCE = 0.01


@dataclass(frozen=True)
class Measurements:
    """Uniformly sampled records of one run: ``signals`` maps column name to samples."""

    path: Path
    time: np.ndarray
    signals: dict

    @property
    def step(self) -> float:
        """Sample interval, s (the mean of the record's steps)."""
        return float((self.time[-1] - self.time[0]) / (self.time.size - 1))

    @property
    def fs(self) -> float:
        """Sample rate, Hz."""
        return 1.0 / self.step

    @property
    def duration(self) -> float:
        """Record length, s: samples times the sample interval."""
        return self.time.size * self.step


def _columns_text(columns) -> str:
    return ", ".join(f"{c} ({SIGNALS[c][0] if c in SIGNALS else 's'})" for c in columns)


def read_csv(path, signals=tuple(SIGNALS)) -> Measurements:
    """Read the time column and the named signal columns of a measurements CSV file.

    Raises ConfigError (one line) on a missing file or column, a value that is not
    a finite number, a time that does not increase or is not uniformly spaced, or
    fewer than MIN_ROWS samples.
    """
    path = Path(path)
    file = str(path)
    wanted = (TIME, *signals)
    try:
        handle = path.open(newline="", encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{file}: no such measurements file") from None
    except OSError as exc:
        raise ConfigError(f"{file}: cannot be read ({exc.strerror or exc})") from None
    with handle:
        lines = ((number, line) for number, line in enumerate(handle, start=1)
                 if line.strip() and not line.lstrip().startswith("#"))
        try:
            numbered = list(lines)
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{file}: not a text CSV file (byte {exc.object[exc.start]:#04x} at offset "
                              f"{exc.start} of a line is not UTF-8)") from None
    if not numbered:
        raise ConfigError(f"{file}: empty; a header row with the columns {_columns_text(wanted)} is required")
    try:
        rows = list(csv.reader(line for _, line in numbered))
    except (csv.Error, UnicodeDecodeError) as exc:
        raise ConfigError(f"{file}: not a CSV file ({exc})") from None
    header = [name.strip() for name in rows[0]]
    index = {}
    for name in wanted:
        if name not in header:
            raise ConfigError(f"{file}: column {name}: missing; the header has {', '.join(header) or 'nothing'}; "
                              f"required: {_columns_text(wanted)}")
        index[name] = header.index(name)
    body = rows[1:]
    if len(body) < MIN_ROWS:
        raise ConfigError(f"{file}: {len(body)} data rows: at least {MIN_ROWS} samples are required")
    values = np.empty((len(body), len(wanted)))
    for r, row in enumerate(body):
        line = numbered[r + 1][0]
        for c, name in enumerate(wanted):
            text = row[index[name]].strip() if index[name] < len(row) else ""
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                unit = SIGNALS[name][0] if name in SIGNALS else "s"
                shown = f'"{text}"' if text else "(empty)"
                raise ConfigError(f"{file}: line {line}, column {name} = {shown}: not a finite number; "
                                  f"a number in {unit} is required")
            values[r, c] = value
    time = values[:, 0]
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ConfigError(f"{file}: line {numbered[k + 1][0]}, column {TIME} = {time[k]:g}: does not increase "
                          f"(the row before has {time[k - 1]:g}); strictly increasing times are required")
    step = float(np.median(steps))
    off = np.flatnonzero(np.abs(steps - step) > UNIFORM_TOLERANCE * step)
    if off.size:
        k = int(off[0]) + 1
        raise ConfigError(f"{file}: line {numbered[k + 1][0]}, column {TIME} = {time[k]:g}: a step of "
                          f"{steps[k - 1]:g} s from the row before, where the record's step is {step:g} s; "
                          f"uniformly sampled times are required (within {UNIFORM_TOLERANCE:.0%})")
    for c, name in enumerate(signals):
        _check_spectrum(file, name, values[:, c + 1])
    return Measurements(path=path, time=time, signals={name: values[:, c + 1] for c, name in enumerate(signals)})


def _check_spectrum(file: str, name: str, x: np.ndarray) -> None:
    """A signal must have a spectrum to fit: not constant, and not so large that its square overflows."""
    with np.errstate(over="ignore"):
        power = float(np.mean(np.square(x - x.mean())))
    if not math.isfinite(power):
        raise ConfigError(f"{file}: column {name}: values up to {np.max(np.abs(x)):g} are too large for a spectrum "
                          f"(their squares overflow); values in {SIGNALS[name][0]} are required")
    if power == 0.0:
        raise ConfigError(f"{file}: column {name}: constant ({x[0]:g}), so it has no spectrum to fit")
