"""Equal-workspace comparison of active control laws (thesis Fig 4.3).

With rho = 1 (only the ratios of the weights matter), each point of a curve
fixes q1 and solves for the q2 that gives the design's own frequency-domain
SWS the target value (0.029 m in Fig 4.3); its ACC and DTL are then exact
frequency-domain values (``orchestrator.analysis.linear.criteria``) on the evaluation
road.  Sweeping q1 traces ACC against DTL.

Laws and the road model each is designed for:

``"thompson"``    Thompson's full-state law (4.25), Riccati, integrated white noise
``"suboptimal"``  the same gains with x2 - x1 for x2 - x0 (4.26)
``"limited"``     gradient search with measurements (4.28), filtered white noise
``"full"``        five-gain full-state law (4.36), Riccati, filtered white noise
                  (the gradient search with M = I returns the same gains)

Design quantities are in thesis units (t, kN, m, s); the criteria are ACC in
m/s^2, DTL in kN and SWS in m.
"""

from __future__ import annotations

import numpy as np

from orchestrator.analysis import linear
from orchestrator.analysis.road_spectra import SingleSlope
from orchestrator.control.design import limited_state, lqr_full_state
from orchestrator.control.models import LAWS, active_quarter_car, closed_loop_model, to_state_feedback
from orchestrator.figures import new_figure

__all__ = ["FIG43_ROAD", "FIG43_LAWS", "design_law", "equal_workspace", "fig43", "plot_fig43"]

#: Evaluation road of Fig 4.3: G = 5e-6, p = 2.5, n_co = 0.005 c/m (thesis eq 3.1).
FIG43_ROAD = SingleSlope(G=5e-6, p=2.5, n_co=0.005)

FIG43_LAWS = ("thompson", "suboptimal", "limited", "full")

_MAX_DECADES = 8  # how far from its start the q2 search walks
_SWS_RTOL = 1e-4  # a point whose SWS misses the target by more is dropped

_LABELS = {
    "thompson": "(a) Thompson full state (4.25)",
    "suboptimal": "(b) Thompson sub-optimal (4.26)",
    "limited": "(c) limited state (4.29)",
    "full": "(d) five-gain full state (4.36)",
}


def design_law(law, q1, q2, rho=1.0, V=20.0, alpha=0.005, K0=None):
    """Design of one law for weights q1, q2, rho (thesis units).

    ``V`` (m/s) and ``alpha`` (cycles/m) set the filtered road of the
    ``"limited"`` and ``"full"`` designs; ``K0`` starts the gradient search.

    Returns
    -------
    Design
        Its ``gains`` are in the order of ``LAWS[law]`` (for
        ``"suboptimal"``: Thompson's K1..K4).
    """
    if law in ("thompson", "suboptimal"):
        return lqr_full_state(active_quarter_car(road="integrated"), q1, q2, rho)
    filtered = active_quarter_car(road="filtered", V=V, alpha=alpha)
    if law == "full":
        return lqr_full_state(filtered, q1, q2, rho)
    if law == "limited":
        return limited_state(filtered, "limited", q1, q2, rho, K0=K0)
    raise ValueError(f"unknown law {law!r}; use one of {', '.join(LAWS)}")


def _sws(law, gains, road, V):
    return linear.rms(closed_loop_model(law, gains), road, V, "suspension_deflection")


def equal_workspace(law, q1_values, sws=0.029, road=FIG43_ROAD, V=20.0, rho=1.0, alpha=0.005,
                    q2_start=100.0):
    """One equal-workspace curve: for each q1, the q2 giving SWS = ``sws``.

    Parameters
    ----------
    law : {"thompson", "suboptimal", "limited", "full"}
    q1_values : array_like
        Tyre-deflection weights to sweep (thesis units, rho = 1).
    sws : float
        Target rms suspension working space, m.
    road : road_spectra PSD object
        Evaluation road (the design uses its own white-noise road model).
    V : float
        Speed, m/s (evaluation, and the filtered design road).
    rho, alpha : float
        Force weight; filter coefficient of the design road, cycles/m.
    q2_start : float
        Where the search for the first point's q2 starts; each later point
        starts from the previous one's q2 (continuation along the curve).

    Returns
    -------
    pandas.DataFrame
        One row per q1 for which the target is reachable: ``q1``, ``q2``,
        ``acc`` (m/s^2), ``dtl`` (kN), ``sws`` (m), ``converged`` and
        ``failure`` (of the design: why it has no stabilising optimum), the law's gains (thesis units) and the StateFeedback FMU
        parameters (SI).  A q1 is left out when no q2 reaches the target, or
        when SWS jumps across it (the limited-state optimum can run off to
        very large gains when weighted toward road holding).
    """
    rows, K0, log_q2 = [], None, np.log10(q2_start)
    for q1 in np.asarray(q1_values, dtype=float):
        found = _solve_q2(law, q1, log_q2, sws, road, V, rho, alpha, K0)
        if found is None:
            continue  # target SWS not reachable at this q1
        log_q2, design = found
        if law == "limited":
            K0 = design.gains
        c = linear.criteria(closed_loop_model(law, design.gains), road, V)
        if abs(c.sws / sws - 1.0) > _SWS_RTOL:
            continue  # SWS jumps across the target (the design changes branch)
        row = {"q1": q1, "q2": 10.0**log_q2, "acc": c.acc, "dtl": c.dtl, "sws": c.sws,
               "converged": design.converged, "failure": design.failure}
        row.update(zip(LAWS[law], design.gains))
        row.update(to_state_feedback(law, design.gains))
        rows.append(row)
    import pandas as pd  # imported where used: designing one law needs none of it

    return pd.DataFrame(rows)


def _solve_q2(law, q1, log_q2, sws, road, V, rho, alpha, K0):
    """``(log10 q2, Design)`` with the design's SWS equal to ``sws``, or None."""

    def gap(x):
        # Every search starts from the same K0 so that gap is a function of
        # q2 alone (the limited-state index can have more than one minimum).
        design = design_law(law, q1, 10.0**x, rho, V, alpha, K0=K0)
        return np.log(_sws(law, design.gains, road, V) / sws)

    # Walk a decade at a time from log_q2 until SWS crosses the target
    # (SWS falls as q2 rises), then refine with brentq on log q2.
    a, g_a = log_q2, gap(log_q2)
    step = 1.0 if g_a > 0.0 else -1.0
    b, g_b = a + step, gap(a + step)
    while np.sign(g_b) == np.sign(g_a) and abs(b - log_q2) < _MAX_DECADES:
        a, g_a = b, g_b
        b, g_b = b + step, gap(b + step)
    if np.sign(g_b) == np.sign(g_a):
        return None
    from scipy import optimize  # as pandas in equal_workspace

    x = optimize.brentq(gap, min(a, b), max(a, b), xtol=1e-8)
    return x, design_law(law, q1, 10.0**x, rho, V, alpha, K0=K0)


def fig43(q1_values=None, laws=FIG43_LAWS, **kwargs):
    """The curves of Fig 4.3: ``{law: DataFrame}`` from ``equal_workspace``.

    ``q1_values`` defaults to 25 values from 1 to 1e5; other keywords go to
    ``equal_workspace``.
    """
    if q1_values is None:
        q1_values = np.logspace(0, 5, 25)
    return {law: equal_workspace(law, q1_values, **kwargs) for law in laws}


def plot_fig43(curves, path, sws=0.029):
    """Plot ACC against DTL for each curve of ``fig43`` and write a PNG to ``path``.

    Points whose design did not converge are left out.  Returns ``path``.
    """
    fig = new_figure(figsize=(6.5, 4.5))
    ax = fig.subplots()
    for law, frame in curves.items():
        frame = frame[frame["converged"]]  # a search that ran off to huge gains is no design
        ax.plot(frame["dtl"], frame["acc"], marker=".", label=_LABELS.get(law, law))
    ax.set_xlabel("DTL, rms dynamic tyre load (kN)")
    ax.set_ylabel("ACC, weighted rms body acceleration (m/s$^2$)")
    ax.set_title(f"Active laws at equal workspace SWS = {sws} m")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    return path
