"""Study kind equal_workspace: Fig 4.3's comparison of the chapter-4 control laws at
equal SWS. Each law is designed along an equal-workspace curve (orchestrator.control.sweep)
and evaluated exactly in the frequency domain; points whose design did not converge, or
whose gains the StateFeedback FMU would refuse, are set aside and listed. Each of the
sweep's thesis claims is then checked against the curves at equal DTL.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.analysis import linear
from orchestrator.control import sweep as control_sweep
from orchestrator.control.models import FMU_SIGNALS, LAWS
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.files import sha256
from orchestrator.fmi.system import check_parameter, model_description
from orchestrator.fmi.variables import enum_value, parameter_defaults
from orchestrator.report.markdown import road_description, table
from orchestrator.study import values as read
from orchestrator.study.evaluate import road_psd
from orchestrator.study.execute import Executor, Task
from orchestrator.study.kinds.common import CLAIM_KEYS, CONTROLLER_FMU, acc_at, dtl_range, pick
from orchestrator.study.verdicts import TIE, Finding, Verdict, not_checked

__all__ = ["KINDS", "CLAIMS", "Claim", "EqualWorkspaceSpec", "EqualWorkspaceResult", "parse", "run", "curves",
           "write", "markdown"]

KINDS = {"equal_workspace": ("name", "kind", "laws", "sws", "q1", "points", "alpha", "claims")}
ON_ACC_DTL = True   # a sweep of it calls for the study's ACC-DTL plot

#: The thesis claims this kind checks, and the laws each compares (they must be among the sweep's laws).
CLAIMS = {
    "five_gain_lowest": ("full", "thompson"),
    "suboptimal_meets_full_state": ("suboptimal", "thompson"),
    "limited_loses_less_than_suboptimal": ("limited", "suboptimal", "thompson"),
}


@dataclass(frozen=True)
class Claim:
    """A claim of the thesis about a sweep, and the check (CLAIMS) that tests it."""

    check: str
    text: str
    expected_gap: tuple[float, float] | None = None  # five_gain_lowest: range of its largest ACC gap, fraction


@dataclass
class EqualWorkspaceSpec:
    """An equal-workspace comparison of control laws (Fig 4.3), designed and
    evaluated in the frequency domain on the scenario's road."""

    name: str
    kind: str
    laws: tuple[str, ...]
    sws: float                  # target rms suspension working space, m
    q1: tuple[float, float]     # range of the tyre-deflection weight (rho = 1), swept log-evenly
    points: int
    alpha: float                # filter coefficient of the filtered white-noise design road, cycles/m
    road_fmu: Path
    road_values: dict           # every road parameter: the evaluation spectrum and V
    controller_fmu: Path        # StateFeedback: its bounds tell a realisable design
    claims: list[Claim]

    @property
    def curve_names(self) -> tuple[str, ...]:
        """The curves a claim can name (sweep.law)."""
        return self.laws


@dataclass
class EqualWorkspaceResult:
    spec: EqualWorkspaceSpec
    curves: dict[str, pd.DataFrame]   # law -> control.sweep.equal_workspace frame, every point found
    usable: dict[str, pd.DataFrame]   # law -> the points that are designs (converged, realisable)
    omitted: pd.DataFrame             # law, q1, q2, reason: the requested points with no usable design
    findings: list[Finding]


def _claim(ctx, raw, path, laws) -> Claim:
    read.keys(ctx, raw, dict.fromkeys(CLAIM_KEYS), path)
    check = read.choice(ctx, read.get(ctx, raw, "check", path, what=f"one of {', '.join(CLAIMS)}"),
                    f"{path}.check", tuple(CLAIMS))
    missing = [law for law in CLAIMS[check] if law not in laws]
    if missing:
        raise ctx.error(f"{path}.check", check, f"compares {', '.join(CLAIMS[check])}: add "
                                                f"{', '.join(map(json.dumps, missing))} to the sweep's laws")
    text = read.string(ctx, read.get(ctx, raw, "text", path, what="the thesis's claim, as a sentence"), f"{path}.text")
    gap = None
    if check == "five_gain_lowest":
        gap = read.get(ctx, raw, "expected_gap", path, what="[low, high], the range (a fraction, e.g. "
                                                         "[-0.06, -0.04]) the claim puts the largest gap in")
        if (not isinstance(gap, list) or len(gap) != 2
                or any(isinstance(g, bool) or not isinstance(g, (int, float)) for g in gap) or not gap[0] < gap[1]):
            raise ctx.error(f"{path}.expected_gap", gap, "[low, high] with low < high (fractions, e.g. "
                                                         "[-0.06, -0.04] for about 5 % below) is required")
        gap = (float(gap[0]), float(gap[1]))
    elif "expected_gap" in raw:
        raise ctx.error(f"{path}.expected_gap", raw["expected_gap"], "allowed only with check = \"five_gain_lowest\"")
    return Claim(check=check, text=text, expected_gap=gap)


def parse(ctx, raw, path: str, name: str, kind: str, scope) -> EqualWorkspaceSpec:
    """An equal_workspace [[sweeps]] table, checked (its keys are checked by the loader)."""
    road_fmu, road, fmu_dir = scope.road_fmu, scope.road, scope.fmu_dir
    laws = read.get(ctx, raw, "laws", path, what=f"an array of control laws ({', '.join(LAWS)})")
    if not isinstance(laws, list) or not laws:
        raise ctx.error(f"{path}.laws", laws, f"a non-empty array of laws ({', '.join(map(json.dumps, LAWS))})")
    for j, law in enumerate(laws):
        read.choice(ctx, law, f"{path}.laws[{j}]", tuple(LAWS))
    if len(set(laws)) != len(laws):
        raise ctx.error(f"{path}.laws", laws, "each law at most once")

    sws = read.positive(ctx, read.get(ctx, raw, "sws", path, what="the target rms working space in m"), f"{path}.sws",
                    "a working space in m")
    q1 = read.value_range(ctx, read.get(ctx, raw, "q1", path, what="[low, high], the range of the tyre-deflection weight"),
                f"{path}.q1", "rho = 1")
    points = read.points(ctx, raw, path, 25)
    alpha = read.positive(ctx, raw.get("alpha", 0.005), f"{path}.alpha", "a filter coefficient in cycles/m")

    road_values = {**parameter_defaults(road_fmu), **road}
    if road_values["source"] == enum_value(road_fmu, "source", "file"):
        raise ctx.error("road.source", "file", f"{path} evaluates the laws on a road spectrum: "
                                               "a measured profile has none")
    controller_fmu = fmu_dir / f"{CONTROLLER_FMU}.fmu"
    if not controller_fmu.exists():
        raise ConfigError(f"{ctx.file}: {path} needs {controller_fmu} (run `make fmus`)")

    claims_raw = raw.get("claims", [])
    if not isinstance(claims_raw, list):
        raise ctx.error(f"{path}.claims", claims_raw, "an array of [[sweeps.claims]] tables is required")
    claims = [_claim(ctx, c, f"{path}.claims[{j}]", laws) for j, c in enumerate(claims_raw)]
    return EqualWorkspaceSpec(name=name, kind=kind, laws=tuple(laws), sws=sws, q1=q1,
                     points=points, alpha=alpha, road_fmu=road_fmu, road_values=road_values,
                     controller_fmu=controller_fmu, claims=claims)


def run(spec: EqualWorkspaceSpec, scenario, executor: Executor) -> EqualWorkspaceResult:
    """Design every law along an equal-workspace curve (control.sweep) and check the scenario's claims.

    Raises
    ------
    SimulationError
        If a design computation fails, naming the sweep and the law.
    """
    road, V = road_psd(spec), spec.road_values["V"]
    q1 = np.geomspace(*spec.q1, spec.points)
    # each law's curve is one task (its designs along q1 start from their neighbours')
    tasks = [Task(law, f"{law}, {spec.points} designs at SWS = {spec.sws:g} m", _curve,
                  (law, q1, spec.sws, road, V, spec.alpha)) for law in spec.laws]
    described = {"kind": spec.kind, "laws": spec.laws, "sws": spec.sws, "q1": list(q1), "alpha": spec.alpha,
                 "road_values": spec.road_values, "controller": sha256(spec.controller_fmu)}
    records = executor.points(spec.name, described, tasks)
    curves = {}
    for law in spec.laws:
        record = records[law]
        if record["status"] == "failed":  # e.g. no stabilising start gains, no Riccati solution
            raise SimulationError(f"sweep '{spec.name}', law '{law}': {record['error']}")
        curves[law] = pd.DataFrame(record["result"])
    usable, omitted = {}, []
    for law, frame in curves.items():
        reasons = [_unusable(row, spec.controller_fmu) for _, row in frame.iterrows()]
        usable[law] = frame[[r is None for r in reasons]].sort_values("q1").reset_index(drop=True) \
            if len(frame) else frame
        found = frame["q1"].to_numpy() if len(frame) else np.array([])
        omitted += [(law, q, np.nan, "no q2 gives the target SWS (or SWS jumps across it)")
                    for q in q1 if q not in found]
        omitted += [(law, row.q1, row.q2, r) for (_, row), r in zip(frame.iterrows(), reasons) if r]
    omitted = pd.DataFrame(omitted, columns=["law", "q1", "q2", "reason"]).sort_values(["law", "q1"])
    findings = [CHECKS[claim.check](claim, spec, usable) for claim in spec.claims]
    return EqualWorkspaceResult(spec=spec, curves=curves, usable=usable, omitted=omitted.reset_index(drop=True),
                       findings=findings)


def _curve(law, q1, sws, road, V, alpha) -> dict:
    """One law's equal-workspace curve (a task), as columns of plain values (it is stored as JSON)."""
    try:
        frame = control_sweep.equal_workspace(law, q1, sws=sws, road=road, V=V, alpha=alpha)
    except (ValueError, linear.UnstableClosedLoop) as exc:  # a design whose evaluated loop is unstable
        raise SimulationError(str(exc)) from None
    return {column: frame[column].tolist() for column in frame.columns}


def _unusable(row, controller_fmu) -> str | None:
    """Why a swept point is no design, or None: its index has no stabilising optimum
    (weighted toward road holding the limited-state gains can grow without bound), or
    the StateFeedback FMU would refuse its gains."""
    if not row["converged"]:
        return row["failure"]
    md = model_description(controller_fmu)
    for name in FMU_SIGNALS:
        try:
            check_parameter(md, name, float(row[name]))
        except ConfigError as exc:
            return f"not realisable: {exc}"
    return None


def _five_gain_lowest(claim: Claim, spec: EqualWorkspaceSpec, usable) -> Finding:
    """Five-gain ACC against every other law's at equal DTL: at the five-gain
    points (the table) and at the other laws' points (so that no stretch of
    another curve between five-gain points is missed)."""
    five = usable["full"]
    if len(five) < 2:
        return not_checked(claim, "fewer than two usable five-gain designs")
    d = five["dtl"].to_numpy()
    table = pd.DataFrame({"q1": five["q1"], "DTL (kN)": d, "ACC full (m/s^2)": five["acc"]})
    gaps, above, margins = {}, [], {}
    for law in spec.laws:
        if law == "full":
            continue
        other = usable[law]
        gaps[law] = five["acc"].to_numpy() / acc_at(other, d) - 1.0
        table[f"full vs {law} (%)"] = 100.0 * gaps[law]
        at = np.concatenate([d, other["dtl"]]) if len(other) else d
        both = np.concatenate([gaps[law], acc_at(five, other["dtl"]) / other["acc"].to_numpy() - 1.0]) \
            if len(other) else gaps[law]
        above += [(law, at[i], both[i]) for i in np.flatnonzero(both > TIE)]
        if np.isfinite(both).any():
            margins[law] = np.nanmax(both)
    compared = np.isfinite(np.column_stack(list(gaps.values()))).any(axis=1)
    table = table[compared].reset_index(drop=True)
    d, gaps = d[compared], {law: g[compared] for law, g in gaps.items()}
    g = gaps["thompson"]
    if not np.isfinite(g).any():
        return not_checked(claim, "the five-gain and Thompson curves share no DTL")
    best = int(np.nanargmin(g))
    end = int(np.flatnonzero(np.isfinite(g))[-1])  # the road-holding end
    lo, hi = claim.expected_gap
    in_range = lo <= g[best] <= hi
    lowest = not above
    why = (f"largest gap to Thompson {100 * g[best]:+.2f} % at DTL {d[best]:.4g} kN (q1 = {table['q1'][best]:.4g}), "
           f"{'inside' if in_range else 'outside'} the expected {100 * lo:+.0f} ... {100 * hi:+.0f} %; "
           f"the gap closes to {100 * g[end]:+.2f} % at DTL {d[end]:.4g} kN toward road holding. ")
    closest = ", ".join(f"{law} {100 * m:+.2f} %" for law, m in margins.items())
    if lowest:
        why += (f"No other law is lower at any DTL compared (ties within {100 * TIE:g} %); its ACC against each "
                f"where closest: {closest}.")
    else:
        law, dtl, gap = max(above, key=lambda a: a[2])
        why += (f"Not the lowest at {len(above)} point(s): e.g. {law} is {100 * gap:.2f} % lower at "
                f"DTL {dtl:.4g} kN.")
    return Finding(claim, Verdict.of(lowest, in_range), why, pick(table, [best]))


def _suboptimal_meets_full_state(claim: Claim, spec: EqualWorkspaceSpec, usable) -> Finding:
    """Where the sub-optimal law equals Thompson's (K1 + K2 = 0, so that it
    needs no body-to-road height) its point lies on Thompson's curve; elsewhere
    the curves should part."""
    sub, thompson = usable["suboptimal"], usable["thompson"]
    if len(sub) < 2 or len(thompson) < 2:
        return not_checked(claim, "fewer than two usable sub-optimal or Thompson designs")
    k_sum = (sub["K1"] + sub["K2"]).to_numpy()
    table = pd.DataFrame({"point": "", "q1": sub["q1"], "q2": sub["q2"], "K1": sub["K1"], "K2": sub["K2"],
                          "K1 + K2": k_sum, "DTL (kN)": sub["dtl"], "ACC suboptimal (m/s^2)": sub["acc"]})
    table["ACC thompson (m/s^2)"] = acc_at(thompson, sub["dtl"])
    change = np.flatnonzero(np.sign(k_sum[:-1]) * np.sign(k_sum[1:]) < 0)
    if not len(change):
        table["gap (%)"] = 100.0 * (table["ACC suboptimal (m/s^2)"] / table["ACC thompson (m/s^2)"] - 1.0)
        return Finding(claim, Verdict.NOT_REPRODUCED,
                       f"K1 + K2 keeps its sign ({k_sum.min():.3g} ... {k_sum.max():.3g} kN/m) over q1 = "
                       f"{sub['q1'].iloc[0]:.3g} ... {sub['q1'].iloc[-1]:.3g}: the sub-optimal law never equals "
                       "Thompson's", pick(table))
    i = int(change[0])
    meet = _meeting(spec, sub.iloc[i], sub.iloc[i + 1])
    table = pd.concat([table.iloc[:i + 1], pd.DataFrame([{
        "point": "meeting", "q1": meet["q1"], "q2": meet["q2"], "K1": meet["K1"], "K2": meet["K2"],
        "K1 + K2": meet["K1"] + meet["K2"], "DTL (kN)": meet["dtl"], "ACC suboptimal (m/s^2)": meet["acc"],
        "ACC thompson (m/s^2)": acc_at(thompson, [meet["dtl"]])[0]}]), table.iloc[i + 1:]], ignore_index=True)
    gap = table["ACC suboptimal (m/s^2)"].to_numpy() / table["ACC thompson (m/s^2)"].to_numpy() - 1.0
    table["gap (%)"] = 100.0 * gap
    m = i + 1  # the meeting row
    meets = abs(gap[m]) <= TIE
    # Other crossings: the gap changes sign (ties aside) between points that do not bracket the meeting.
    signed = [(j, np.sign(x)) for j, x in enumerate(gap) if np.isfinite(x) and abs(x) > TIE]
    crossings = [(a, b) for (a, sa), (b, sb) in zip(signed, signed[1:]) if sa != sb and not a < m < b]
    finite = np.isfinite(gap)
    drift = np.nanmax(np.abs(gap)) > TIE
    why = (f"K1 = -K2 at q1 = {meet['q1']:.4g}, q2 = {meet['q2']:.4g} (K1 = {meet['K1']:.4g}, "
           f"K2 = {meet['K2']:.4g} kN/m), DTL {meet['dtl']:.4g} kN: there the sub-optimal point is "
           f"{100 * gap[m]:+.2f} % from Thompson's curve. Elsewhere the gap is "
           f"{100 * np.nanmin(gap[finite]):+.2f} ... {100 * np.nanmax(gap[finite]):+.2f} % "
           f"({100 * gap[finite][0]:+.2f} % at the comfort end, {100 * gap[finite][-1]:+.2f} % at the other).")
    for a, b in crossings:
        why += (f" The curves also cross between q1 = {table['q1'][a]:.4g} and {table['q1'][b]:.4g} "
                f"(DTL {table['DTL (kN)'][b]:.4g}-{table['DTL (kN)'][a]:.4g} kN), where K1 + K2 = "
                f"{table['K1 + K2'][b]:.3g} ... {table['K1 + K2'][a]:.3g} kN/m, not 0.")
    if not drift:
        why += f" The curves never part by more than {100 * TIE:g} %."
    extremes = [int(np.nanargmin(gap)), int(np.nanargmax(gap)), m]
    return Finding(claim, Verdict.of(meets, drift and not crossings), why, pick(table, extremes))


def _meeting(spec: EqualWorkspaceSpec, left, right) -> pd.Series:
    """The equal-workspace sub-optimal design with K1 + K2 = 0, between two points that bracket it."""
    road, V = road_psd(spec), spec.road_values["V"]

    def design(log_q1):
        frame = control_sweep.equal_workspace("suboptimal", [10.0**log_q1], sws=spec.sws, road=road, V=V,
                                              alpha=spec.alpha, q2_start=left["q2"])
        if frame.empty:
            raise SimulationError(f"sweep '{spec.name}': no sub-optimal design at q1 = {10.0**log_q1:.6g} "
                                  f"between q1 = {left['q1']:.6g} and {right['q1']:.6g}")
        return frame.iloc[0]

    def k_sum(log_q1):
        point = design(log_q1)
        return point["K1"] + point["K2"]

    from scipy import optimize  # here: loading a scenario, and the workers forked after it, need none of it

    return design(optimize.brentq(k_sum, np.log10(left["q1"]), np.log10(right["q1"]), xtol=1e-9))


def _limited_loses_less_than_suboptimal(claim: Claim, spec: EqualWorkspaceSpec, usable) -> Finding:
    """Each law's ACC loss against Thompson's full-state law at equal DTL, along the limited-state curve."""
    lim = usable["limited"]
    if len(lim) < 2 or len(usable["thompson"]) < 2:
        return not_checked(claim, "fewer than two usable limited-state or Thompson designs")
    d = lim["dtl"].to_numpy()
    reference = acc_at(usable["thompson"], d)
    loss_lim = lim["acc"].to_numpy() / reference - 1.0
    loss_sub = acc_at(usable["suboptimal"], d) / reference - 1.0
    both = np.isfinite(loss_lim) & np.isfinite(loss_sub)
    if not both.any():
        return not_checked(claim, "the limited-state and sub-optimal curves share no DTL")
    diff = loss_lim - loss_sub
    lim_less, sub_less = both & (diff < -TIE), both & (diff > TIE)
    only_lim = np.isfinite(loss_lim) & ~np.isfinite(loss_sub)
    less = np.select([lim_less, sub_less, both, only_lim], ["limited", "suboptimal", "tie", "limited only"], "")
    table = pd.DataFrame({"q1": lim["q1"], "q2": lim["q2"], "DTL (kN)": d, "ACC limited (m/s^2)": lim["acc"],
                          "ACC thompson (m/s^2)": reference, "loss limited (%)": 100.0 * loss_lim,
                          "loss suboptimal (%)": 100.0 * loss_sub, "loses less": less})
    parts = []
    if lim_less.any():
        k = int(np.nanargmin(np.where(lim_less, diff, np.nan)))
        parts.append(f"the limited-state law loses less at DTL {dtl_range(d[lim_less])} (by up to "
                     f"{-100 * diff[k]:.2f} points: {100 * loss_lim[k]:+.2f} % vs {100 * loss_sub[k]:+.2f} % "
                     f"at DTL {d[k]:.4g} kN)")
    if sub_less.any():
        k = int(np.nanargmax(np.where(sub_less, diff, np.nan)))
        parts.append(f"the sub-optimal law loses less at DTL {dtl_range(d[sub_less])} (by up to "
                     f"{100 * diff[k]:.2f} points: {100 * loss_sub[k]:+.2f} % vs {100 * loss_lim[k]:+.2f} % "
                     f"at DTL {d[k]:.4g} kN)")
    ties = both & ~lim_less & ~sub_less
    if ties.any():
        parts.append(f"they tie (within {100 * TIE:g} %) at the other {np.count_nonzero(ties)} of "
                     f"{np.count_nonzero(both)} DTL values compared")
    gain = both & (loss_lim < 0) & (loss_sub < 0)
    if gain.any():
        parts.append(f"both lie below Thompson's curve (negative losses) at DTL {dtl_range(d[gain])}")
    if only_lim.any():
        parts.append(f"at DTL {dtl_range(d[only_lim])} only the limited-state curve reaches "
                     "(the sub-optimal one turns back)")
    why = "Losses in ACC against Thompson's full-state law at equal DTL: " + "; ".join(parts) + "."
    extremes = [int(np.nanargmin(np.where(both, diff, np.nan))), int(np.nanargmax(np.where(both, diff, np.nan)))]
    verdict = (Verdict.NOT_REPRODUCED if not lim_less.any() else Verdict.PARTLY if sub_less.any()
               else Verdict.REPRODUCED)
    return Finding(claim, verdict, why, pick(table, extremes))


#: The check of each claim (CLAIMS names them and the laws they need).
CHECKS = {
    "five_gain_lowest": _five_gain_lowest,
    "suboptimal_meets_full_state": _suboptimal_meets_full_state,
    "limited_loses_less_than_suboptimal": _limited_loses_less_than_suboptimal,
}


def curves(result: EqualWorkspaceResult) -> dict[str, pd.DataFrame]:
    """Usable points by curve name: the sweep's name, or sweep.law where it has several laws."""
    several = len(result.spec.laws) > 1
    return {f"{result.spec.name}.{law}" if several else result.spec.name: frame for law, frame in result.usable.items()}


def write(result: EqualWorkspaceResult, folder: Path, metrics: pd.DataFrame) -> list[str]:
    """Its plot (Fig 4.3) and every point found (name.csv)."""
    name = result.spec.name
    control_sweep.plot_fig43(result.usable, folder / f"{name}.png", sws=result.spec.sws)
    _sweep_points(result).to_csv(folder / f"{name}.csv", index=False, float_format="%.9g")
    return [f"{name}.png", f"{name}.csv"]


def _sweep_points(sweep: EqualWorkspaceResult) -> pd.DataFrame:
    """Every point a sweep found, law by law, with why it is left out of the plot and the findings, if it is."""
    reasons = {(r.law, r.q1): r.reason for r in sweep.omitted.itertuples()}
    frames = []
    for law, frame in sweep.curves.items():
        frame = frame.copy()
        frame.insert(0, "law", law)
        frame["left_out"] = [reasons.get((law, q), "") for q in frame.get("q1", [])]
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def markdown(sweep: EqualWorkspaceResult, study) -> list[str]:
    """The sweep's section of the study's report."""
    spec = sweep.spec
    lines = [
        f"## Sweep `{spec.name}`: control laws at equal workspace", "",
        f"- Laws: {', '.join(spec.laws)}; designed as in `orchestrator.control.sweep` (Thompson and sub-optimal "
        f"on integrated white noise, limited-state and five-gain on filtered white noise, alpha = "
        f"{spec.alpha:g} cycles/m).",
        f"- {spec.points} values of q1 from {spec.q1[0]:g} to {spec.q1[1]:g} (log-spaced, rho = 1), each with the "
        f"q2 that gives the design an exact SWS of {spec.sws:g} m; ACC and DTL exact in the frequency domain on "
        f"{road_description(spec.road_values, spec.road_fmu, sampled=False)}.",
        f"- At equal DTL a curve's ACC is interpolated (monotone cubic) between its points; ACC differences "
        f"below {100 * TIE:g} % count as ties.",
        "", f"![{spec.name}]({spec.name}.png)", "",
    ]
    if sweep.findings:
        lines += ["| thesis | check | verdict | why |", "|---|---|---|---|"]
        lines += [f"| {f.claim.text} | `{f.claim.check}` | **{f.verdict}** | {f.why} |" for f in sweep.findings]
        for f in sweep.findings:
            if len(f.numbers):
                lines += ["", f"Numbers behind `{f.claim.check}`:", "", *table(f.numbers)]
    if len(sweep.omitted):
        lines += ["", "Points left out of the plot and the findings:", "", *table(sweep.omitted)]
    else:
        lines += ["", "Every requested point gave a usable design."]
    return lines
