"""The thesis's claims about grid, list and contour sweeps (``design_spec.CHECKS``),
checked against a finished sweep: each gives a ``verdicts.Finding`` with its
Verdict, why, and the numbers behind it.

- change: the points selected by ``at`` against their reference points (the
  same values but for those in ``reference``), relative ACC and DTL change
  within the expected ranges, at every selected point (``mode = "all"``) or at
  one at least (``"any"``);
- monotone: along each curve the criterion rises (``sense = "increasing"``) or
  falls with ``parameter`` (ties within TIE);
- largest_gain: each curve's largest ACC reduction below its first point grows
  with the curve-naming parameter ``parameter`` (Fig 5.9: harder settings gain most);
- pareto_within: the non-dominated designs of a contour (none other on it has both
  a lower ACC and a lower DTL) lie within ``ranges`` (Fig 3.3);
- on_contour: the design ``at`` has the contour's SWS within ``rtol`` (point P);
- select: the best design of each curve by ``rule`` among the candidates within
  ``ranges``, against the thesis's ACC and DTL within ``rtol`` (Table 3.3's adaptive columns).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from orchestrator.analysis import contour
from orchestrator.analysis.criteria import describe_change_range
from orchestrator.study.kinds.common import short
from orchestrator.study.kinds.design_points import evaluate_point
from orchestrator.study.kinds.design_spec import DesignSweepResult, SweepCheck
from orchestrator.study.verdicts import TIE, Finding, Verdict

__all__ = ["check"]


def check(claim: SweepCheck, result: DesignSweepResult, scenario):
    verdict, why, numbers = CHECKS[claim.check](claim, result, scenario)
    return Finding(claim, verdict, why, numbers)


def _verdict(held: list[str]) -> Verdict:
    if held and all(h == "all" for h in held):
        return Verdict.REPRODUCED
    if not held or all(h == "none" for h in held):
        return Verdict.NOT_REPRODUCED
    return Verdict.PARTLY


def _match(frame: pd.DataFrame, at: dict) -> np.ndarray:
    mask = np.ones(len(frame), dtype=bool)
    for path, value in at.items():
        if path not in frame:
            return np.zeros(len(frame), dtype=bool)
        column = frame[path].to_numpy(dtype=float)
        mask &= np.isclose(column, value, rtol=1e-9, atol=0.0)
    return mask


def _paths(result: DesignSweepResult) -> list[str]:
    spec = result.spec
    return list(spec.axes) + (["target"] if spec.kind == "contour" else [])


def _pct(x) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:+.1f} %"


def _change(claim: SweepCheck, result: DesignSweepResult, scenario):
    # the sweep's usable points; if none of them is a subject, every point that ran (a point set aside
    # by the sweep's SWS limit is then compared, and said to be)
    frame = result.usable
    if not _match(frame, claim.at).any():
        frame = result.points[result.points["status"] == "done"].reset_index(drop=True)
        frame = frame[np.isfinite(frame["acc"].to_numpy(dtype=float))].reset_index(drop=True)
    subjects = frame[_match(frame, claim.at)]
    if not len(subjects):
        return Verdict.NOT_CHECKED, f"no point that ran has {_where(claim.at)}", pd.DataFrame()
    paths = _paths(result)
    rows = []
    for _, s in subjects.iterrows():
        ref_at = {p: s[p] for p in paths if p not in claim.reference} | claim.reference
        ref = frame[_match(frame, ref_at)]
        row = {**{short(p) if p != "target" else "SWS target": s[p] for p in paths},
               "ACC (m/s^2)": s["acc"], "DTL (kN)": s["dtl"], "SWS (m)": s["sws"], "set aside": s["reason"]}
        if not len(ref):
            row.update({"reference ACC (m/s^2)": math.nan, "reference DTL (kN)": math.nan})
        else:
            r = ref.iloc[0]
            row.update({"reference ACC (m/s^2)": r["acc"], "reference DTL (kN)": r["dtl"]})
        row["ACC change (%)"] = 100 * (row["ACC (m/s^2)"] / row["reference ACC (m/s^2)"] - 1.0)
        row["DTL change (%)"] = 100 * (row["DTL (kN)"] / row["reference DTL (kN)"] - 1.0)
        rows.append(row)
    table = pd.DataFrame(rows)
    compared = table[np.isfinite(table["reference ACC (m/s^2)"])]
    if not len(compared):
        return Verdict.NOT_CHECKED, f"no usable reference point ({_where(claim.reference)}) for {_where(claim.at)}", table
    inside = {}
    for name, limits in (("ACC", claim.acc), ("DTL", claim.dtl)):
        if limits is not None:
            change = compared[f"{name} change (%)"].to_numpy() / 100
            inside[name] = (change >= limits[0]) & (change <= limits[1])
    every = np.logical_and.reduce(list(inside.values()))
    parts = []
    for name, ok in inside.items():
        change = compared[f"{name} change (%)"].to_numpy() / 100
        shown = _pct(change[0]) if len(change) == 1 else f"{_pct(change.min())} ... {_pct(change.max())}"
        parts.append(f"{name} {shown} (expected {describe_change_range(claim.acc if name == 'ACC' else claim.dtl)}; "
                     f"{np.count_nonzero(ok)} of {len(ok)} inside)")
    why = (f"{len(compared)} point(s) with {_where(claim.at)} against the same with {_where(claim.reference)}: "
           + "; ".join(parts) + ".")
    aside = compared["set aside"].to_numpy() != ""
    if aside.any():
        why += (f" {np.count_nonzero(aside)} of these point(s) lie beyond the sweep's limit and are not on its "
                f"curves: {compared['set aside'][aside].iloc[0]}.")
    if claim.mode == "any":
        verdict = (Verdict.REPRODUCED if every.any() else
                   Verdict.PARTLY if any(ok.any() for ok in inside.values()) else Verdict.NOT_REPRODUCED)
        if every.any():
            why += f" {np.count_nonzero(every)} point(s) meet every range."
    else:
        verdict = _verdict(["all" if ok.all() else "some" if ok.any() else "none" for ok in inside.values()])
    if verdict == Verdict.REPRODUCED and (aside[every].all() if claim.mode == "any" else aside.any()):
        verdict = Verdict.PARTLY  # the numbers hold only where the sweep's own rule (the SWS limit) sets them aside
    return verdict, why, table


def _where(at: dict) -> str:
    return ", ".join(f"{short(p)} = {v:g}" for p, v in at.items()) or "(any)"


def _monotone(claim: SweepCheck, result: DesignSweepResult, scenario):
    curves = result.curve_frames()
    column, criterion = claim.parameter, claim.criterion
    rows, held = [], []
    for name, frame in curves.items():
        if len(frame) < 2:
            continue
        frame = frame.sort_values(column)
        y = frame[criterion].to_numpy()
        steps = np.diff(y) / y[:-1]
        wrong = steps < -TIE if claim.sense == "increasing" else steps > TIE
        held.append("all" if not wrong.any() else "none" if wrong.all() else "some")
        rows.append({"curve": name, "points": len(frame), f"{criterion.upper()} range": f"{y.min():.4g}-{y.max():.4g}",
                     "steps against the claim": int(np.count_nonzero(wrong)),
                     "largest such step (%)": 100 * float(np.max(np.abs(steps[wrong]))) if wrong.any() else 0.0})
    if not rows:
        return Verdict.NOT_CHECKED, "no curve has two usable points", pd.DataFrame()
    table = pd.DataFrame(rows)
    bad = int((table["steps against the claim"] > 0).sum())
    why = (f"{criterion.upper()} {'rises' if claim.sense == 'increasing' else 'falls'} with {short(column)} along "
           f"{len(rows) - bad} of {len(rows)} curves (steps within {100 * TIE:g} % count as ties)")
    if bad:
        worst = table.loc[table["largest such step (%)"].idxmax()]
        why += f"; against it on {bad}, at most {worst['largest such step (%)']:.2f} % ({worst['curve']})"
    verdict = Verdict.REPRODUCED if not bad else Verdict.NOT_REPRODUCED if bad == len(rows) else Verdict.PARTLY
    return verdict, why + ".", table


def _largest_gain(claim: SweepCheck, result: DesignSweepResult, scenario):
    rows = []
    for name, frame in result.curve_frames().items():
        if len(frame) < 2:
            continue
        first = frame.iloc[0]
        k = int(frame["acc"].to_numpy().argmin())
        best = frame.iloc[k]
        rows.append({"curve": name, short(claim.parameter): first[claim.parameter],
                     "first ACC (m/s^2)": first["acc"], "least ACC (m/s^2)": best["acc"],
                     "gain (%)": 100 * (1.0 - best["acc"] / first["acc"]),
                     "DTL change there (%)": 100 * (best["dtl"] / first["dtl"] - 1.0)})
    if len(rows) < 2:
        return Verdict.NOT_CHECKED, "fewer than two curves with two usable points", pd.DataFrame(rows)
    table = pd.DataFrame(rows).sort_values(short(claim.parameter)).reset_index(drop=True)
    gains = table["gain (%)"].to_numpy()
    ordered = bool(np.all(np.diff(gains) > 0))
    ends = gains[-1] > gains[0]
    why = ("largest ACC reduction below each curve's first point, by " + short(claim.parameter) + ": "
           + ", ".join(f"{v:g}: {g:.1f} %" for v, g in zip(table[short(claim.parameter)], gains))
           + (" - it grows with it" if ordered else " - it does not grow steadily with it") + ".")
    return (Verdict.REPRODUCED if ordered else Verdict.PARTLY if ends else Verdict.NOT_REPRODUCED), why, table


def _curves_for(claim: SweepCheck, result: DesignSweepResult) -> dict:
    curves = result.curve_frames()
    if claim.curve is None:
        return curves
    key = f"{result.spec.name}.{claim.curve}" if result.spec.curve_names else result.spec.name
    return {key: curves[key]} if key in curves else {}


def _pareto_within(claim: SweepCheck, result: DesignSweepResult, scenario):
    curves = _curves_for(claim, result)
    held, parts, tables = [], [], []
    for name, frame in curves.items():
        if len(frame) < 2:
            continue
        mask = contour.pareto(frame["acc"], frame["dtl"])
        best = frame[mask]
        table = best[[*claim.ranges, "acc", "dtl", "sws"]].copy()
        table.insert(0, "curve", name)
        tables.append(table)
        spans = []
        for path, (lo, hi) in claim.ranges.items():
            v = best[path].to_numpy()
            inside = (v >= lo) & (v <= hi)
            held.append("all" if inside.all() else "some" if inside.any() else "none")
            spans.append(f"{short(path)} {v.min():.4g}-{v.max():.4g} (expected {lo:g}-{hi:g}"
                         f"{'' if inside.all() else f', {np.count_nonzero(~inside)} outside'})")
        i_acc, i_dtl = int(frame["acc"].to_numpy().argmin()), int(frame["dtl"].to_numpy().argmin())
        ends = ", ".join(f"least {c} {frame[c].iloc[i]:.4g} at " +
                         ", ".join(f"{short(p)} = {frame[p].iloc[i]:.4g}" for p in claim.ranges)
                         for c, i in (("acc", i_acc), ("dtl", i_dtl)))
        parts.append(f"{name}: {len(best)} of {len(frame)} designs are non-dominated, with " + "; ".join(spans)
                     + f" ({ends})")
    if not tables:
        return Verdict.NOT_CHECKED, "no curve has two usable points", pd.DataFrame()
    return _verdict(held), "; ".join(parts) + ".", pd.concat(tables, ignore_index=True)


def _on_contour(claim: SweepCheck, result: DesignSweepResult, scenario):
    spec = result.spec
    target = claim.target if claim.target is not None else spec.targets[0]
    row = evaluate_point(spec, dict(claim.at), scenario)
    miss = row["sws"] / target - 1.0
    table = {**{short(p): v for p, v in claim.at.items()}, "ACC (m/s^2)": row["acc"], "DTL (kN)": row["dtl"],
             "SWS (m)": row["sws"], "target SWS (m)": target, "SWS vs target (%)": 100 * miss}
    if row["reason"]:  # e.g. an unstable closed loop: no SWS to compare
        return Verdict.NOT_REPRODUCED, f"the design {_where(claim.at)}: {row['reason']}.", pd.DataFrame([table])
    why = (f"the design {_where(claim.at)} has SWS {row['sws']:.5g} m ({row['evaluated']}), {_pct(miss)} from the "
           f"contour's {target:g} m (allowed +-{100 * claim.rtol:g} %)")
    # the contour's own member at the design's axis values (interpolated along the curve axis)
    axis = spec.curve
    frame = result.usable[np.isclose(result.usable["target"], target)]
    others = {p: v for p, v in claim.at.items() if p not in (axis, spec.solve)}
    frame = frame[_match(frame, others)].sort_values(axis) if axis in claim.at else frame.iloc[0:0]
    if len(frame) >= 2 and frame[axis].min() <= claim.at[axis] <= frame[axis].max():
        solved = float(np.exp(np.interp(np.log(claim.at[axis]), np.log(frame[axis]), np.log(frame[spec.solve]))))
        table[f"contour {short(spec.solve)} there"] = solved
        why += (f"; the contour passes {short(axis)} = {claim.at[axis]:g} at {short(spec.solve)} = {solved:.4g} "
                f"(the design's {claim.at[spec.solve]:g})")
    verdict = Verdict.REPRODUCED if abs(miss) <= claim.rtol else Verdict.NOT_REPRODUCED
    return verdict, why + ".", pd.DataFrame([table])


def _select(claim: SweepCheck, result: DesignSweepResult, scenario):
    curves = _curves_for(claim, result)
    if not curves:
        return Verdict.NOT_CHECKED, f"no usable curve {claim.curve}", pd.DataFrame()
    criterion = {"least_acc": "acc", "least_dtl": "dtl"}[claim.rule]
    rows, held = [], []
    for name, frame in curves.items():
        candidates = frame[np.logical_and.reduce([(frame[p] >= lo - 1e-9 * abs(lo)) & (frame[p] <= hi + 1e-9 * abs(hi))
                                                  for p, (lo, hi) in claim.ranges.items()])] \
            if claim.ranges else frame
        if not len(candidates):
            continue
        for label, pool in (("selected", candidates), ("unrestricted", frame)):
            best = pool.iloc[int(pool[criterion].to_numpy().argmin())]
            row = {"curve": name, "which": label,
                   **{short(p): best[p] for p in [*result.spec.axes, result.spec.solve] if p in best},
                   "ACC (m/s^2)": best["acc"], "DTL (kN)": best["dtl"], "SWS (m)": best["sws"]}
            for c in ("ACC", "DTL", "SWS"):
                if c in claim.thesis:
                    row[f"thesis {c}"] = claim.thesis[c]
                    row[f"vs thesis {c} (%)"] = 100 * (best[c.lower()] / claim.thesis[c] - 1.0)
            rows.append(row)
    if not rows:
        return Verdict.NOT_CHECKED, "no candidate design within the ranges", pd.DataFrame()
    table = pd.DataFrame(rows)
    chosen = table[table["which"] == "selected"]
    for c in ("ACC", "DTL"):
        if f"thesis {c}" in table:
            off = np.abs(chosen[f"vs thesis {c} (%)"].to_numpy()) / 100
            held.append("all" if (off <= claim.rtol).all() else "some" if (off <= claim.rtol).any() else "none")
    s = chosen.iloc[0]
    restriction = (" among " + ", ".join(f"{short(p)} {lo:g}-{hi:g}" for p, (lo, hi) in claim.ranges.items())
                   if claim.ranges else "")
    why = (f"{claim.rule.replace('_', ' ')} on {s['curve']}{restriction}: "
           + ", ".join(f"{k} = {s[k]:.4g}" for k in s.index if k not in ("curve", "which") and not k.startswith(
               ("thesis", "vs thesis")) and isinstance(s[k], float))
           + "; against the thesis: " + ", ".join(f"{c} {s[f'vs thesis {c} (%)']:+.1f} %" for c in ("ACC", "DTL")
                                                  if f"thesis {c}" in s) + f" (allowed +-{100 * claim.rtol:g} %)")
    free = table[table["which"] == "unrestricted"].iloc[0]
    if claim.ranges:
        why += (f"; without the restriction the least {criterion.upper()} is {free[criterion.upper() + (' (m/s^2)' if criterion == 'acc' else ' (kN)')]:.4g}"
                f" at " + ", ".join(f"{short(p)} = {free[short(p)]:.4g}" for p in claim.ranges))
    return _verdict(held) if held else Verdict.NOT_CHECKED, why + ".", table


CHECKS = {
    "change": _change,
    "monotone": _monotone,
    "largest_gain": _largest_gain,
    "pareto_within": _pareto_within,
    "on_contour": _on_contour,
    "select": _select,
}
