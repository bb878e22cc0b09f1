"""The scenario's [[claims]]: a system or curve compared with another, ACC at equal DTL
(interpolated along a curve, never beyond it) and, between two systems, DTL, each against
the range the claim expects; and every sweep's curves, by name, as claims refer to them."""

from __future__ import annotations

import numpy as np
import pandas as pd

from orchestrator.analysis.criteria import Interval, change_interval, describe_change_range
from orchestrator.study.kinds import registry as kinds
from orchestrator.study.kinds.common import acc_on_curve, dtl_range
from orchestrator.study.results import StudyResult
from orchestrator.study.spec import Comparison, Target
from orchestrator.study.verdicts import Finding, Verdict, not_checked

__all__ = ["curves", "curve_table", "compare"]


def curves(result: StudyResult) -> dict[str, pd.DataFrame]:
    """Every sweep's usable points by curve name (the sweep's name, or sweep.curve where it
    has several), in the sweep's order."""
    out = {}
    for sweep in result.sweeps:
        out.update(kinds.of(sweep).curves(sweep))
    return out


def curve_table(result: StudyResult) -> pd.DataFrame:
    """curves() as one table: curve, acc (m/s^2), dtl (kN), sws (m)."""
    frames = [pd.DataFrame({"curve": name, "acc": frame["acc"], "dtl": frame["dtl"], "sws": frame["sws"]})
              for name, frame in curves(result).items() if len(frame)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["curve", "acc", "dtl", "sws"])


def _target_points(target: Target, result: StudyResult) -> pd.DataFrame:
    """A target's points: label, acc, dtl."""
    if target.systems:
        by_name = {s.spec.name: s for s in result.systems}
        return pd.DataFrame({"label": list(target.systems),
                             "acc": [by_name[n].metrics["ACC"].value for n in target.systems],
                             "dtl": [by_name[n].metrics["DTL"].value for n in target.systems]})
    found = curves(result)  # keyed by sweep, or sweep.law where an equal_workspace sweep has several laws
    frame = found.get(f"{target.sweep}.{target.curve}", found.get(target.sweep))
    return pd.DataFrame({"label": [f"{target.label} point {i + 1}" for i in range(len(frame))],
                         "acc": frame["acc"].to_numpy(), "dtl": frame["dtl"].to_numpy()})


def _paired_changes(claim: Comparison, result: StudyResult, names) -> dict[str, Interval]:
    """Intervals on the changes from one system to another run on the same roads with the
    same batches (criteria.change_interval), where both are points with batch means."""
    if not (claim.subject.is_point and claim.reference.is_point):
        return {}
    by_name = {s.spec.name: s for s in result.systems}
    s, r = by_name[claim.subject.systems[0]], by_name[claim.reference.systems[0]]
    if s.batch_ms is None or r.batch_ms is None or s.spec.road_values != r.spec.road_values:
        return {}
    return {name: change_interval(s.batch_ms[name], r.batch_ms[name], result.scenario.analysis.confidence)
            for name in names}


def compare(claim: Comparison, result: StudyResult) -> Finding:
    """Check a [[claims]] comparison: point against point (ACC, DTL), a curve against a
    point (its ACC at the point's DTL), anything against a curve (each point against the
    curve's ACC at its DTL)."""
    subject, reference = _target_points(claim.subject, result), _target_points(claim.reference, result)
    if not len(subject) or not len(reference):
        return not_checked(claim, "a curve compared has no usable points")
    if claim.reference.is_point:
        r = reference.iloc[0]
        if claim.subject.is_point:
            s = subject.iloc[0]
            table = pd.DataFrame([{"subject": s.label, "DTL (kN)": s.dtl, "ACC (m/s^2)": s.acc,
                                   "reference DTL (kN)": r.dtl, "reference ACC (m/s^2)": r.acc}])
        else:
            table = pd.DataFrame([{"subject": claim.subject.label, "DTL (kN)": r.dtl,
                                   "ACC (m/s^2)": acc_on_curve(subject, [r.dtl])[0], "reference ACC (m/s^2)": r.acc}])
    else:
        table = pd.DataFrame({"subject": subject.label, "DTL (kN)": subject.dtl, "ACC (m/s^2)": subject.acc,
                              "reference ACC (m/s^2)": acc_on_curve(reference, subject.dtl)})
    changes = {"ACC": table["ACC (m/s^2)"] / table["reference ACC (m/s^2)"] - 1.0}
    if claim.dtl is not None:
        changes["DTL"] = table["DTL (kN)"] / table["reference DTL (kN)"] - 1.0
    for name, change in changes.items():
        table[f"{name} change (%)"] = 100.0 * change
    paired = _paired_changes(claim, result, list(changes))
    for name, interval in paired.items():
        table[f"{name} change {result.scenario.analysis.confidence:.0%} interval (%)"] = \
            f"{100 * interval.lo:+.2f} ... {100 * interval.hi:+.2f}"
    expected = {"ACC": claim.acc, "DTL": claim.dtl}
    equal_dtl = "" if claim.subject.is_point and claim.reference.is_point else " at equal DTL"
    held, parts = [], []
    for name, change in changes.items():
        limits = expected[name]
        if limits is None:
            continue
        values = change.to_numpy(dtype=float)
        finite = values[np.isfinite(values)]
        if not len(finite):
            return not_checked(claim, f"no DTL in common: {claim.subject.label} spans DTL "
                                       f"{dtl_range(subject.dtl.to_numpy())}, {claim.reference.label} "
                                       f"{dtl_range(reference.dtl.to_numpy())}")
        inside = (finite >= limits[0]) & (finite <= limits[1])
        held.append("all" if inside.all() else "some" if inside.any() else "none")
        if name in paired:
            shown_interval = f" ({100 * paired[name].lo:+.1f} ... {100 * paired[name].hi:+.1f} %)"
        else:
            shown_interval = ""
        shown = (f"{100 * finite[0]:+.1f} %{shown_interval}" if len(finite) == 1 else
                 f"{100 * finite.min():+.1f} ... {100 * finite.max():+.1f} % ({np.count_nonzero(inside)} of "
                 f"{len(finite)} points inside)")
        parts.append(f"{name}{equal_dtl if name == 'ACC' else ''} {shown}, expected {describe_change_range(limits)}")
    left_out = np.count_nonzero(~np.isfinite(changes["ACC"].to_numpy(dtype=float)))
    why = f"{claim.subject.label} against {claim.reference.label}: " + "; ".join(parts) + "."
    if left_out:
        why += f" {left_out} point(s) lie outside the reference curve's DTL range and are not compared."
    verdict = (Verdict.REPRODUCED if all(h == "all" for h in held) else
               Verdict.NOT_REPRODUCED if all(h == "none" for h in held) else Verdict.PARTLY)
    return Finding(claim, verdict, why, table)
