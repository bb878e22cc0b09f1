"""Equal-workspace contours: along a one-parameter family of designs (the
damping ratio d at each spring Ks, q2 at each q1, ...), the member whose rms
suspension working space equals a target, and its ACC and DTL.

Linear systems are solved exactly in the frequency domain, all members at
once: every model is evaluated on one quadrature grid (that of
``linear.band_mean_square``) through its modal form, so a batch of P models
costs a few array operations of size P x frequencies, and the root of each
is found by a vectorised Illinois (regula falsi) iteration on the log of the
solved parameter. Anything else (a clipped or switched damper, a redesigned
controller) is solved one point at a time by Brent's method on co-simulated
evaluations (``solve_scalar``), which the sweep engine runs on its pool.

Units: ACC m/s^2, DTL kN, SWS m (as ``linear.criteria``).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from orchestrator.analysis import linear
from orchestrator.analysis.weighting import psd_weight

__all__ = ["batch_criteria", "rightmost_eigenvalues", "solve_batch", "solve_scalar", "walk_and_solve", "pareto",
           "SOLVE_XTOL", "SWS_RTOL"]

#: Tolerance on log10 of the solved parameter (a relative change of about 2e-6).
SOLVE_XTOL = 1e-6
#: A solved point whose SWS misses the target by more than this fraction is not used (exact).
SWS_RTOL = 1e-3
#: The same for a co-simulated point: its SWS may jump as the design or the switching changes
#: (and one record's own scatter is about 1 %), so a root within 0.5 % is used.
COSIM_SWS_RTOL = 5e-3
#: Names the root-finding method, so that stored contour points are not reused across a change of it.
SOLVER = "illinois-1/walk-brent-1"
#: Models evaluated per array operation (bounds the memory: P x 2 x frequencies x states complex).
CHUNK = 256
#: Outputs the criteria need, in the order acc, dtl, sws.
_OUTPUTS = ("body_acc", "tyre_load", "suspension_deflection")


def _responses(models: list, f: np.ndarray) -> np.ndarray:
    """|H(j 2 pi f)| of body_acc, tyre_load, suspension_deflection to road displacement, for
    same-shaped models: shape (P, 3, K). Through each model's eigen-decomposition
    (H = C V diag(1/(s - lambda)) V^-1 B + D), with a direct solve for a model whose
    eigenvectors are ill-conditioned."""
    first = models[0]
    rows = [first.output_index(name) for name in _OUTPUTS]
    cols = [first.input_index(linear.ROAD_DISPLACEMENT)]
    velocity = linear.ROAD_VELOCITY in first.inputs
    if velocity:
        cols.append(first.input_index(linear.ROAD_VELOCITY))
    A = np.stack([m.A for m in models])
    B = np.stack([m.B[:, cols] for m in models])
    C = np.stack([m.C[rows] for m in models])
    D = np.stack([m.D[rows][:, cols] for m in models])
    s = 2j * np.pi * f
    lam, V = np.linalg.eig(A)                                  # (P, n), (P, n, n)
    good = np.linalg.cond(V) < 1e8
    out = np.empty((len(models), len(rows), len(f)))
    if good.any():
        Vg = V[good]
        left = C[good] @ Vg                                    # (P, 3, n)
        right = np.linalg.solve(Vg, B[good].astype(complex))   # (P, n, m)
        poles = 1.0 / (s[None, None, :] - lam[good][:, :, None])  # (P, n, K)
        # G[p, o, i, k] = sum_n left[p,o,n] right[p,n,i] poles[p,n,k] + D[p,o,i]
        G = np.einsum("pon,pni,pnk->poik", left, right, poles) + D[good][..., None]
        H = G[:, :, 0, :] + (s * G[:, :, 1, :] if velocity else 0.0)
        out[good] = np.abs(H)
    for p in np.flatnonzero(~good):  # repeated eigenvalues: solve directly
        M = s[:, None, None] * np.eye(A.shape[1]) - A[p]
        X = np.linalg.solve(M, np.broadcast_to(B[p].astype(complex), (len(f),) + B[p].shape))
        G = C[p] @ X + D[p]                                    # (K, 3, m)
        H = G[:, :, 0] + (s[:, None] * G[:, :, 1] if velocity else 0.0)
        out[p] = np.abs(H).T
    return out


def batch_criteria(models: list, road, V, band=(0.15, 15.0), weighting="table2.2", rightmost=None) -> np.ndarray:
    """Exact ACC (m/s^2), DTL (kN), SWS (m) of many linear models on one road: shape (P, 3).

    Parameters
    ----------
    models : list of linear.StateSpace
        Each with the outputs body_acc, tyre_load, suspension_deflection; models of
        different shapes are grouped.
    road : road_spectra PSD object
    V : float or array_like (P,)
        Speed of each model, m/s.
    rightmost : array_like (P,), optional
        The models' ``rightmost_eigenvalues`` where the caller has them already.

    The quadrature is ``linear.band_mean_square``'s, so each row equals
    ``linear.criteria`` of that model to rounding. The row of a model that is not
    asymptotically stable (``linear.unstable``) is NaN: it has no criteria.
    """
    P = len(models)
    out = np.empty((P, 3))
    if not P:
        return out
    V = np.broadcast_to(np.asarray(V, dtype=float), (P,))
    f, w = linear.band_quadrature(band)
    weight = w * psd_weight(f, weighting)
    bad = linear.unstable(rightmost_eigenvalues(models) if rightmost is None else np.asarray(rightmost))
    out[bad] = np.nan
    groups: dict = {}
    for p in np.flatnonzero(~bad):
        m = models[p]
        groups.setdefault((m.A.shape, m.B.shape, m.C.shape, m.inputs), []).append(p)
    speeds = {v: road.psd_frequency(f, v) for v in np.unique(V)}
    for members in groups.values():
        for start in range(0, len(members), CHUNK):
            chunk = members[start:start + CHUNK]
            H2 = _responses([models[p] for p in chunk], f) ** 2            # (c, 3, K)
            S = np.stack([speeds[v] for v in V[chunk]])[:, None, :]        # (c, 1, K)
            ms = np.sum(H2 * S * np.stack([weight, w, w])[None], axis=-1)  # (c, 3)
            out[chunk] = np.sqrt(ms) * np.array([1.0, 1e-3, 1.0])
    return out


def rightmost_eigenvalues(models: list) -> np.ndarray:
    """``linear.rightmost_eigenvalue`` of each model's state matrix, shape (P,), computed
    for same-shaped models at once."""
    out = np.empty(len(models), dtype=complex)
    shapes: dict = {}
    for p, m in enumerate(models):
        shapes.setdefault(m.A.shape, []).append(p)
    for members in shapes.values():
        out[members] = linear.rightmost_eigenvalue(np.stack([models[p].A for p in members]))
    return out


def solve_batch(evaluate: Callable[[np.ndarray], np.ndarray], targets: np.ndarray, low: float, high: float,
                iterations: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """For each of P members, x in [low, high] (searched on log10 x) with SWS(x) = target.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(x, index)`` -> criteria of shape (len(index), 3) for the members ``index``
        at parameter values x (shape (len(index),)).
    targets : ndarray (P,)
        Target SWS of each member, m.

    Returns
    -------
    x : ndarray (P,)
        The solved values, NaN where SWS - target keeps its sign over [low, high], or where
        an evaluation is not finite (an unstable member: ``batch_criteria`` gives NaN).
    criteria : ndarray (P, 3)
        ACC, DTL, SWS at x (NaN where there is none).
    """
    P = len(targets)
    index = np.arange(P)
    a, b = np.full(P, math.log10(low)), np.full(P, math.log10(high))
    ga = np.log(evaluate(10.0 ** a, index)[:, 2] / targets)
    gb = np.log(evaluate(10.0 ** b, index)[:, 2] / targets)
    x = np.full(P, np.nan)
    crit = np.full((P, 3), np.nan)
    active = np.isfinite(ga) & np.isfinite(gb) & (np.sign(ga) != np.sign(gb))
    side = np.zeros(P, dtype=int)  # Illinois: which end was kept last time
    for _ in range(iterations):
        k = np.flatnonzero(active)
        if not len(k):
            break
        c = (a[k] * gb[k] - b[k] * ga[k]) / (gb[k] - ga[k])
        # fall back to bisection where the secant leaves the bracket (it cannot, bar rounding)
        bad = ~((c > np.minimum(a[k], b[k])) & (c < np.maximum(a[k], b[k])))
        c[bad] = 0.5 * (a[k] + b[k])[bad]
        values = evaluate(10.0 ** c, k)
        gc = np.log(values[:, 2] / targets[k])
        active[k[~np.isfinite(gc)]] = False  # no SWS there: the member is not solved
        same = np.sign(gc) == np.sign(ga[k])
        # replace the end with the same sign as c; halve the other end's value if it is kept twice
        keep_b = same
        a_new, ga_new = np.where(keep_b, c, a[k]), np.where(keep_b, gc, ga[k])
        b_new, gb_new = np.where(keep_b, b[k], c), np.where(keep_b, gb[k], gc)
        ga_new = np.where(~keep_b & (side[k] == -1), ga_new * 0.5, ga_new)
        gb_new = np.where(keep_b & (side[k] == 1), gb_new * 0.5, gb_new)
        side[k] = np.where(keep_b, 1, -1)
        a[k], ga[k], b[k], gb[k] = a_new, ga_new, b_new, gb_new
        done = np.isfinite(gc) & ((np.abs(b[k] - a[k]) < SOLVE_XTOL) | (gc == 0.0) | (np.abs(gc) < 1e-11))
        x[k[done]] = c[done]
        crit[k[done]] = values[done]
        active[k[done]] = False
    return 10.0 ** x, crit


def solve_scalar(evaluate: Callable[[float], float], target: float, low: float, high: float) -> float | None:
    """x in [low, high] with evaluate(x) = target (an SWS, m), for an SWS that falls as x
    rises (more damping, more weight on the deflection): from the middle of the range (on
    log10 x) walk a decade at a time, up while SWS is above the target and down while it is
    below, until SWS - target changes sign, then Brent's method on log10 x and
    log(SWS / target); None if the walk reaches an end of the range first. Each
    evaluation is made once (a co-simulation is costly)."""
    memo: dict[float, float] = {}

    def gap(log_x: float) -> float:
        if log_x not in memo:
            memo[log_x] = math.log(evaluate(10.0 ** log_x) / target)
        return memo[log_x]

    lo, hi = math.log10(low), math.log10(high)
    log_x = walk_and_solve(gap, 0.5 * (lo + hi), lo, hi, xtol=SOLVE_XTOL * 10, rtol=1e-10)
    return None if log_x is None else 10.0 ** log_x


def walk_and_solve(gap: Callable[[float], float], start: float, lowest: float, highest: float,
                   xtol: float = 1e-6, rtol: float = 4 * np.finfo(float).eps, stride: float = 1.0) -> float | None:
    """u in [lowest, highest] with gap(u) = 0 for a gap that falls as u rises (u a log10):
    walk `stride` at a time from start, up while gap > 0 and down while it is not, until gap
    changes sign, then Brent's method; None if the walk reaches an end first."""
    from scipy import optimize  # imported where used: the batch criteria need none of it

    a, g_a = start, gap(start)
    step = stride if g_a > 0.0 else -stride
    while True:
        b = min(max(a + step, lowest), highest)
        if b == a:
            return None
        g_b = gap(b)
        if np.sign(g_b) != np.sign(g_a):
            return optimize.brentq(gap, min(a, b), max(a, b), xtol=xtol, rtol=rtol)
        a, g_a = b, g_b


def pareto(acc: np.ndarray, dtl: np.ndarray) -> np.ndarray:
    """Mask of the non-dominated points: none other has both a lower ACC and a lower DTL
    (NaNs are never in it)."""
    acc, dtl = np.asarray(acc, dtype=float), np.asarray(dtl, dtype=float)
    ok = np.isfinite(acc) & np.isfinite(dtl)
    mask = np.zeros(len(acc), dtype=bool)
    for i in np.flatnonzero(ok):
        others = ok & (acc <= acc[i]) & (dtl <= dtl[i]) & ((acc < acc[i]) | (dtl < dtl[i]))
        mask[i] = not others.any()
    return mask
