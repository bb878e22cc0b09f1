"""What a study returns: each system's criteria with intervals, exact values and spectra,
each study kind's result, and the findings of the scenario's claims."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from orchestrator.analysis.criteria import Interval
from orchestrator.study.response import ResponseResult
from orchestrator.study.spec import Scenario, SystemSpec
from orchestrator.study.verdicts import Finding

__all__ = ["SystemResult", "CurveResult", "StudyResult"]


@dataclass
class SystemResult:
    spec: SystemSpec
    metrics: dict[str, Interval]           # criterion -> (estimate, lo, hi), units m/s^2, kN, m
    per_seed: dict[str, list[float]]       # criterion -> one full-record value per seed
    exact: dict[str, float] | None         # criterion -> frequency-domain value, linear systems only
    frequency: np.ndarray                  # Hz, grid of the spectra below: the plotted bins (seeds.plotted)
    spectra: dict[str, np.ndarray]         # "ACC": weighted body acc (m/s^2)^2/Hz, "DTL": tyre load kN^2/Hz
    exact_spectra: dict[str, np.ndarray] | None
    first_record: pd.DataFrame | None      # the first seed's time histories that the report uses (seeds._kept_record)
    batch_ms: dict[str, np.ndarray] | None = None  # criterion -> band mean square of every batch, seed by seed
    unstable: complex | None = None        # a linear system whose closed loop is unstable: its rightmost


@dataclass
class CurveResult:
    """A passive_workspace or weights sweep: one row per requested point with its
    parameters, acc (m/s^2), dtl (kN), sws (m) and why it is not used ('' if it is)."""

    spec: object                # a passive_workspace or weights sweep's spec
    points: pd.DataFrame

    @property
    def usable(self) -> pd.DataFrame:
        return self.points[self.points["reason"] == ""].reset_index(drop=True)


@dataclass
class StudyResult:
    scenario: Scenario
    systems: list[SystemResult]
    sweeps: list = field(default_factory=list)  # each study kind's result, in the scenario's order
    findings: list[Finding] = field(default_factory=list)  # the scenario's [[claims]], checked
    responses: list[ResponseResult] = field(default_factory=list)  # analysis kind "response"
