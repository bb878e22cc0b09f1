"""What a run records and from when, decided once from the System and the
record list and consumed alike by the Python master and the native core:
each recorded `component.variable` with its type, the fmi2Get calls that read
them (one per component and kind), and the first communication point kept.

Both engines write every value into one float64 array, which holds an
fmi2Integer (32 bits) or a Boolean's 0 or 1 exactly; `frame` then gives each
column the dtype of its type: int64 for Integer and Enumeration (pandas's own
integer type, which a CSV of the frame also reads back as), bool for Boolean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from orchestrator.errors import ConfigError
from orchestrator.fmi.system import System, split_name
from orchestrator.fmi.value_kinds import KIND, PASSED_TYPES

DTYPE = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64, "Boolean": np.bool_}
#: Copies of the record a run holds at its peak: the engines' array, the DataFrame and its time column.
_COPIES = 2


def _free_memory() -> float | None:
    """Bytes of memory free for a new allocation (Linux: MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return None


@dataclass(frozen=True)
class Read:
    """Recorded variables of one component read by one fmi2Get<kind> call:
    value_references[j] goes to column columns[j]."""

    component: str
    kind: str
    value_references: tuple[int, ...]
    columns: tuple[int, ...]


@dataclass(frozen=True)
class Recording:
    names: tuple[str, ...]   # the columns after `time`, each `component.variable`
    types: tuple[str, ...]   # each column's variable type
    reads: tuple[Read, ...]  # components in the system's order, then kinds in KIND's
    start_time: float
    step: float
    first: int               # the first communication point recorded, t = start_time + first * step

    @classmethod
    def of(cls, system: System, record: list[str], start_time: float, step: float,
           record_from: float) -> Recording:
        """Refuses (ConfigError) an unknown variable or a String one."""
        variables = [system.variable(name) for name in record]
        for name, var in zip(record, variables):
            if var.type not in KIND:
                raise ConfigError(f"'{name}': a {var.type} variable cannot be recorded (the master records "
                                  f"{PASSED_TYPES} variables)")
        reads = []
        for comp in system.components:
            for kind in dict.fromkeys(KIND.values()):
                columns = [j for j, (name, var) in enumerate(zip(record, variables))
                           if split_name(name)[0] == comp.name and KIND[var.type] == kind]
                if columns:
                    reads.append(Read(comp.name, kind, tuple(variables[j].valueReference for j in columns),
                                      tuple(columns)))
        first = max(0, int(np.ceil((record_from - start_time) / step - 1e-9)))
        return cls(tuple(record), tuple(var.type for var in variables), tuple(reads), start_time, step, first)

    def empty_data(self, n_steps: int) -> np.ndarray:
        """The array both engines fill: a row per recorded point of a run of n_steps steps.
        Refuses (ConfigError) a record that would not fit in the memory free here."""
        shape = (n_steps + 1 - self.first, len(self.names))
        needed = _COPIES * 8.0 * shape[0] * (shape[1] + 1)
        free = _free_memory()
        if free is not None and needed > free:
            raise ConfigError(f"recording {shape[0]:,} points of {shape[1]} variables (a run of {n_steps:,} steps "
                              f"of {self.step:g} s) needs about {needed / 2**30:.3g} GiB, more than the "
                              f"{free / 2**30:.3g} GiB of memory free here: record fewer variables, a shorter "
                              "interval or with a longer step")
        return np.full(shape, np.nan)  # a row left NaN was not written

    def frame(self, data: np.ndarray) -> pd.DataFrame:
        """The filled array as a DataFrame: `time`, then each column with its type's dtype."""
        frame = pd.DataFrame(data, columns=list(self.names), copy=False)  # data is the frame's alone: no second copy
        for j, type_ in enumerate(self.types):
            if type_ != "Real":
                frame.isetitem(j, data[:, j].astype(DTYPE[type_]))
        frame.insert(0, "time", self.start_time + self.step * np.arange(self.first, self.first + len(data)))
        return frame
