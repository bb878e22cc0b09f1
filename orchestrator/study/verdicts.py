"""What a checked thesis claim comes to: a Verdict, why, and the numbers behind it."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import pandas as pd

__all__ = ["Verdict", "Finding", "not_checked", "TIE"]

#: ACC differences below this fraction count as ties. Where two laws' designs
#: merge their curves coincide to within it; the q2 search, and the
#: interpolation between a curve's points on Fig 4.3's grid (25 points over
#: five decades of q1), are good to about 0.02 % (a grid of 9: 0.1 %).
TIE = 0.002


class Verdict(enum.StrEnum):
    """A claim's verdict; its value is the word the reports print."""

    REPRODUCED = "reproduced"
    PARTLY = "partly"
    NOT_REPRODUCED = "not reproduced"
    NOT_CHECKED = "not checked"

    @classmethod
    def of(cls, *held: bool) -> "Verdict":
        """Reproduced if every condition held, partly if some did, else not reproduced."""
        return cls.REPRODUCED if all(held) else cls.PARTLY if any(held) else cls.NOT_REPRODUCED


@dataclass
class Finding:
    """A thesis claim about a sweep, a response or a comparison, checked."""

    claim: object              # the claim as its study kind or the scenario's [[claims]] states it
    verdict: Verdict
    why: str
    numbers: pd.DataFrame


def not_checked(claim, why: str, numbers: pd.DataFrame | None = None) -> Finding:
    return Finding(claim, Verdict.NOT_CHECKED, why, pd.DataFrame() if numbers is None else numbers)
