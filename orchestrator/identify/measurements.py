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
import os
from array import array
from collections.abc import Callable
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


def read_csv(path, signals=tuple(SIGNALS), progress: Callable[[int, int], None] | None = None) -> Measurements:
    """Read the time column and the named signal columns of a measurements CSV file;
    `progress(bytes read, file size)`, if given, is called as the file is read.

    Raises ConfigError (one line) on a missing file or column, a value that is not
    a finite number, a time that does not increase or is not uniformly spaced, or
    fewer than MIN_ROWS samples.

    The values are read by pandas' C parser, in chunks, into one array per column (memory
    near the size of the numbers read, whatever the file's size). A file it does not read
    as plain numbers (a note or a blank line among the rows, a value that is not a finite
    number, a row of another length, bytes that are not UTF-8) is read again line by line,
    which finds the first mistake and names its line, or reads what is valid there.
    """
    path = Path(path)
    file = str(path)
    wanted = (TIME, *signals)
    try:
        handle = path.open("rb")
    except FileNotFoundError:
        raise ConfigError(f"{file}: no such measurements file") from None
    except OSError as exc:
        raise ConfigError(f"{file}: cannot be read ({exc.strerror or exc})") from None
    with handle:
        header, header_line = _header(handle, file, wanted)
        index = {}
        for name in wanted:
            if name not in header:
                raise ConfigError(f"{file}: column {name}: missing; the header has {', '.join(header) or 'nothing'}; "
                                  f"required: {_columns_text(wanted)}")
            index[name] = header.index(name)
        body = handle.tell()
        size = os.fstat(handle.fileno()).st_size
        values = _read_numbers(handle, [index[name] for name in wanted], size, progress)
        if values is None:
            handle.seek(body)
            values, lines = _read_lines(handle, file, wanted, index, header_line)
        else:  # every line after the header was a row
            lines = header_line + 1 + np.arange(len(values[0]))
    if len(values[0]) < MIN_ROWS:
        raise ConfigError(f"{file}: {len(values[0])} data rows: at least {MIN_ROWS} samples are required")
    time = values[0]
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ConfigError(f"{file}: line {lines[k]}, column {TIME} = {time[k]:g}: does not increase "
                          f"(the row before has {time[k - 1]:g}); strictly increasing times are required")
    step = float(np.median(steps))
    off = np.flatnonzero(np.abs(steps - step) > UNIFORM_TOLERANCE * step)
    if off.size:
        k = int(off[0]) + 1
        raise ConfigError(f"{file}: line {lines[k]}, column {TIME} = {time[k]:g}: a step of "
                          f"{steps[k - 1]:g} s from the row before, where the record's step is {step:g} s; "
                          f"uniformly sampled times are required (within {UNIFORM_TOLERANCE:.0%})")
    del steps
    for name, x in zip(signals, values[1:]):
        _check_spectrum(file, name, x)
    return Measurements(path=path, time=time, signals=dict(zip(signals, values[1:])))


def _text(raw: bytes, file: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{file}: not a text CSV file (byte {exc.object[exc.start]:#04x} at offset "
                          f"{exc.start} of a line is not UTF-8)") from None


def _is_row(line: str) -> bool:
    """Whether a line holds a row: blank lines and notes (starting with #) do not."""
    return bool(line.strip()) and not line.lstrip().startswith("#")


def _fields(line: str, file: str) -> list[str]:
    try:
        return next(csv.reader([line]), [])
    except csv.Error as exc:
        raise ConfigError(f"{file}: not a CSV file ({exc})") from None


def _header(handle, file: str, wanted) -> tuple[list[str], int]:
    """The column names of the header row (the first line that is a row) and its line number;
    leaves `handle` at the start of the next line."""
    for number, raw in enumerate(iter(handle.readline, b""), start=1):
        line = _text(raw, file)
        if _is_row(line):
            return [name.strip() for name in _fields(line, file)], number
    raise ConfigError(f"{file}: empty; a header row with the columns {_columns_text(wanted)} is required")


#: Rows read by the C parser at once: a few tens of MB of text, so memory stays near the numbers kept.
CHUNK_ROWS = 1 << 20


def _read_numbers(handle, columns: list[int], size: int, progress) -> list[np.ndarray] | None:
    """The columns (by position) of the rows after the header as float64 arrays, read by pandas'
    C parser; None if any line is not a row of finite numbers (the line-by-line reading decides)."""
    import pandas as pd  # imported where used: the rms identification reads no CSV

    reader = _Watched(handle, size, progress)
    chunks: list[np.ndarray] = []
    # each number exactly as float() reads it: pandas 3's default parser is, pandas 2's needs asking
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    try:
        with pd.read_csv(reader, header=None, usecols=columns, dtype=np.float64, skip_blank_lines=False,
                         engine="c", encoding="utf-8", na_filter=False, chunksize=CHUNK_ROWS, **exact) as parts:
            for part in parts:
                numbers = part[columns].to_numpy()
                if not np.isfinite(numbers).all():
                    return None
                chunks.append(numbers)
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError):
        return None  # not plain numbers (pandas' own errors derive from ValueError, but not all)
    if not chunks:
        return [np.empty(0) for _ in columns]
    values = []
    for c in range(len(columns)):  # one column at a time: the chunks and one column at most
        values.append(np.concatenate([chunk[:, c] for chunk in chunks]))
    return values


class _Watched:
    """A binary file read through, reporting each read's position to `progress`."""

    def __init__(self, handle, size: int, progress):
        self.handle, self.size, self.progress = handle, size, progress

    def read(self, n: int = -1) -> bytes:
        data = self.handle.read(n)
        if self.progress is not None:
            self.progress(self.handle.tell(), self.size)
        return data

    def __iter__(self):  # pandas' C parser only reads; iteration is for the type checks of read_csv
        return iter(self.handle)


def _read_lines(handle, file: str, wanted, index: dict, header_line: int) -> tuple[list[np.ndarray], np.ndarray]:
    """The rows after the header read one line at a time: the first value that is not a finite
    number is a ConfigError naming its line; returns the columns and each row's line number."""
    columns = [array("d") for _ in wanted]
    lines = array("q")
    for number, raw in enumerate(iter(handle.readline, b""), start=header_line + 1):
        line = _text(raw, file)
        if not _is_row(line):
            continue
        row = _fields(line, file)
        for c, name in enumerate(wanted):
            text = row[index[name]].strip() if index[name] < len(row) else ""
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                unit = SIGNALS[name][0] if name in SIGNALS else "s"
                shown = f'"{text}"' if text else "(empty)"
                raise ConfigError(f"{file}: line {number}, column {name} = {shown}: not a finite number; "
                                  f"a number in {unit} is required")
            columns[c].append(value)
        lines.append(number)
    return [np.frombuffer(column, dtype=float) if len(column) else np.empty(0) for column in columns], \
        np.frombuffer(lines, dtype=np.int64) if len(lines) else np.empty(0, dtype=np.int64)


def _check_spectrum(file: str, name: str, x: np.ndarray) -> None:
    """A signal must have a spectrum to fit: not constant, and not so large that its square overflows."""
    with np.errstate(over="ignore"):
        power = float(np.mean(np.square(x - x.mean())))
    if not math.isfinite(power):
        raise ConfigError(f"{file}: column {name}: values up to {np.max(np.abs(x)):g} are too large for a spectrum "
                          f"(their squares overflow); values in {SIGNALS[name][0]} are required")
    if power == 0.0:
        raise ConfigError(f"{file}: column {name}: constant ({x[0]:g}), so it has no spectrum to fit")
