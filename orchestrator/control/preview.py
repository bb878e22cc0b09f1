"""Chapter 7's wheelbase-preview laws, designed and compared with the exact delay.

The thesis designed its correlated laws on a Pade model of the wheelbase delay
and never evaluated them with the delay itself. Here every law is evaluated
the same way, with the rear road exactly the front road delayed by l / V: its
exact-delay index J_exact (``control.half_car.exact_delay_index``, at the
correlated weights, so that all rows compare) and its front and rear ACC, DTL
and SWS on the scenario's road (``half_car.criteria``). The rows:

- the thesis's printed K_AU (eq 7.48) and K_AC (eq 7.49), each with the index
  of the model it was designed on (uncorrelated; the thesis's Pade set);
- the uncorrelated design at K_AU's weights;
- a correlated design on each requested Pade model at K_AC's weights, with the
  front gains on rear measurements held at zero as in eq 7.49;
- the design optimised against the exact-delay index itself (no Pade states).

A lower index on a Pade model is not a better suspension: the optimiser can
exploit the approximation's phase error near wheel hop, which only the
exact-delay evaluation shows.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from orchestrator.analysis import half_car, pade
from orchestrator.analysis.pade import parse_approximation
from orchestrator.control import half_car as design
from orchestrator.data import thesis_tables

__all__ = ["NO_OPTIMUM", "WHEELBASE", "CURVE_LAWS", "compare_designs",
           "gain_columns", "phase_errors", "plot_phase_errors", "equal_workspace_point"]

#: Table 7.1's wheelbase a + b, m: the design models' (delay (a + b) / V).
WHEELBASE = design.VEHICLE["a"] + design.VEHICLE["b"]

#: What a table says of a design whose index has no stabilising optimum.
NO_OPTIMUM = "no stabilising optimum"


def gain_columns() -> list[str]:
    """Names of the 12 gains (thesis units) in a design table: the controller FMU's parameter names."""
    return list(half_car.CONTROLLER_PARAMETERS)


def _label(kind: str, order: int) -> str:
    return "Pade, thesis eq 7.37 (N = 4)" if kind == "thesis" else f"Pade [{order}/{order}]"


def _row(name, model_name, K, own, road, V, q_correlated, alpha, band, weighting):
    """One design's table row: its own-model figures, then the exact-delay evaluation."""
    ev = design.evaluate(K, road, V=V, q_tyre=q_correlated[0], q_suspension=q_correlated[1], alpha=alpha,
                         f_band=band, weighting=weighting)
    row = {"design": name, "designed on": model_name, **own, "J_exact": ev.J_exact}
    for end in ("rear", "front"):
        c = getattr(ev, end)
        row.update({f"{end}_ACC": c.acc, f"{end}_DTL": c.dtl, f"{end}_SWS": c.sws})
    row.update(dict(zip(gain_columns(), np.asarray(K, dtype=float).ravel())))
    return row


def compare_designs(road, V, q_uncorrelated=(4700.0, 300.0), q_correlated=(5000.0, 400.0),
                    approximations=("standard-4", "thesis-4"), alpha=0.005, band=(0.15, 15.0),
                    weighting="table2.2") -> pd.DataFrame:
    """Design and evaluate chapter 7's active laws; one row per law.

    Parameters
    ----------
    road : road_spectra PSD object
        The road of the criteria (e.g. G = 5e-6, p = 2.5).
    V : float
        Speed, m/s; the delay is (a + b) / V.
    q_uncorrelated, q_correlated : (float, float)
        (tyre, suspension) deflection weights of the uncorrelated and the
        correlated designs, rho = 1 (thesis: 4700/300 and 5000/400).
    approximations : sequence of str
        Pade models of the correlated designs (``APPROXIMATIONS``).
    alpha : float
        Filtered white-noise coefficient of the design road, cycles/m.
    band, weighting
        Of the criteria.

    Returns
    -------
    pandas.DataFrame
        ``design``, ``designed on``, ``J_model`` (the index minimised, on the
        model designed on), ``grad_norm``, ``converged``, ``iterations``,
        ``J_exact`` (exact-delay index at q_correlated), ``rear_ACC``,
        ``rear_DTL``, ``rear_SWS``, ``front_*`` (m/s^2, kN, m) and the 12
        gains (kN/m, kNs/m) under the controller FMU's parameter names;
        ``verdict`` (``NO_OPTIMUM`` for a design whose index has no stabilising
        optimum: its figures and gains are then NaN) and ``evidence`` (the
        search's own account of why).
    """
    tables = thesis_tables()
    common = dict(road=road, V=V, q_correlated=q_correlated, alpha=alpha, band=band, weighting=weighting)
    unc = design.design_model("active", "uncorrelated", V=V, alpha=alpha)
    q_unc = dict(q_tyre=q_uncorrelated[0], q_suspension=q_uncorrelated[1])
    q_cor = dict(q_tyre=q_correlated[0], q_suspension=q_correlated[1])
    rows = []

    def printed(key, model, model_name, q, held):
        K = np.array(tables[key]["K"], dtype=float)
        J, grad = design.performance_index(model, K, **q)
        # the gradient over the gains the thesis's search was free to change
        own = {"J_model": J, "grad_norm": float(np.linalg.norm(grad[~held])), "converged": None, "iterations": None,
               "verdict": "", "evidence": ""}
        rows.append(_row(f"{key.split('.')[-1]} (thesis, as printed)", model_name, K, own, **common))

    def designed(name, model_name, d):
        if not d.converged:  # no law to evaluate: the best stable point of the search is not an optimum
            rows.append({"design": name, "designed on": model_name, "converged": False, "iterations": d.iterations,
                         "verdict": NO_OPTIMUM, "evidence": d.failure})
            return
        own = {"J_model": d.J, "grad_norm": d.grad_norm, "converged": d.converged, "iterations": d.iterations,
               "verdict": "", "evidence": ""}
        rows.append(_row(name, model_name, d.K, own, **common))

    printed("eq7.48.K_AU", unc, "uncorrelated roads", q_unc, np.zeros((2, 6), dtype=bool))
    designed("uncorrelated design", "uncorrelated roads", design.limited_state(unc, **q_unc))
    thesis_set = design.design_model("active", "pade", V=V, alpha=alpha, order=4, approximation="thesis")
    printed("eq7.49.K_AC", thesis_set, _label("thesis", 4), q_cor, design.FRONT_ON_REAR)
    for text in approximations:
        kind, order = parse_approximation(text)
        model = design.design_model("active", "pade", V=V, alpha=alpha, order=order, approximation=kind)
        designed(f"correlated design, {_label(kind, order)}", _label(kind, order),
                 design.limited_state(model, held=design.FRONT_ON_REAR, **q_cor))
    designed("exact-delay design", "exact delay (frequency domain)",
             design.exact_delay_design(V=V, alpha=alpha, **q_cor))
    return pd.DataFrame(rows)


def phase_errors(V, approximations) -> pd.DataFrame:
    """``pade.phase_error_table`` at speed V on Table 7.1's wheelbase, for the approximations
    named as in ``APPROXIMATIONS``."""
    return pade.phase_error_table(V=V, wheelbase=WHEELBASE,
                                  approximations=[parse_approximation(a) for a in approximations])


def plot_phase_errors(path, V, approximations) -> None:
    """``pade.plot_phase_error`` of the named approximations into a file."""
    pade.plot_phase_error(path, V=V, wheelbase=WHEELBASE,
                          approximations=[parse_approximation(a) for a in approximations])


# --- Fig 7.2: the active laws at equal rear working space --------------------------------

#: The laws of Fig 7.2's active curves: uncorrelated; correlated as the thesis designed them
#: (on its Pade set, front gains on rear measurements held at zero); correlated against the
#: exact delay (likewise held).
CURVE_LAWS = ("uncorrelated", "pade-thesis", "exact")

#: q_suspension is searched over 10^0 .. 10^SEARCH_DECADES (thesis units), from 10^SEARCH_START.
SEARCH_DECADES, SEARCH_START = 4.5, 2.5


def _curve_law(law: str, q_tyre: float, q_suspension: float, V: float, alpha: float):
    if law == "uncorrelated":
        model = design.design_model("active", "uncorrelated", V=V, alpha=alpha)
        return design.limited_state(model, q_tyre=q_tyre, q_suspension=q_suspension)
    if law == "pade-thesis":
        model = design.design_model("active", "pade", V=V, alpha=alpha, order=4, approximation="thesis")
        return design.limited_state(model, q_tyre=q_tyre, q_suspension=q_suspension, held=design.FRONT_ON_REAR)
    if law == "exact":
        return design.exact_delay_design(q_tyre=q_tyre, q_suspension=q_suspension, V=V, alpha=alpha)
    raise ValueError(f"unknown law {law!r}; use one of {', '.join(CURVE_LAWS)}")


def equal_workspace_point(law: str, q_tyre: float, sws: float, road, V: float, alpha: float = 0.005,
                          band=(0.15, 15.0), weighting="table2.2") -> dict:
    """The law designed at q_tyre with q_suspension solved so that the exact-delay rear SWS is
    `sws`; its rear and front criteria. The search walks from q_suspension = 10^SEARCH_START
    a quarter decade at a time (SWS falls as the weight rises) until SWS passes the target,
    then Brent on log q_suspension: from the middle, where the roots lie, in short strides,
    because toward either end of the range the limited-state index can lose its stabilising
    optimum (the gains grow without bound, or J falls toward the edge of the stabilising
    set). A point with no root in the range, or where the search meets a design with no
    stabilising optimum, says why in ``reason``."""
    from orchestrator.analysis.contour import walk_and_solve

    def evaluate(log_q):
        d = _curve_law(law, q_tyre, 10.0 ** log_q, V, alpha)
        if not d.converged:
            raise ArithmeticError(f"at q_suspension = {10.0 ** log_q:.4g}: {d.failure}")
        return d, design.evaluate(d.K, road, V=V, alpha=alpha, f_band=band, weighting=weighting)

    row = {"law": law, "q_tyre": q_tyre, "q_suspension": np.nan, "acc": np.nan, "dtl": np.nan, "sws": np.nan,
           "front_ACC": np.nan, "front_DTL": np.nan, "front_SWS": np.nan, "converged": False, "reason": ""}
    try:
        log_q = walk_and_solve(lambda log_q: evaluate(log_q)[1].rear.sws - sws, SEARCH_START, 0.0,
                               SEARCH_DECADES, xtol=1e-4, stride=0.25)
        if log_q is None:
            row["reason"] = f"no q_suspension in 1 .. 10^{SEARCH_DECADES:g} gives rear SWS = {sws:g} m"
            return row
        d, ev = evaluate(log_q)
    except (ValueError, ArithmeticError) as exc:  # no stabilising start, or no stabilising optimum
        row["reason"] = f"design failed: {exc}"
        return row
    row.update({"q_suspension": 10.0 ** log_q, "acc": ev.rear.acc, "dtl": ev.rear.dtl, "sws": ev.rear.sws,
                "front_ACC": ev.front.acc, "front_DTL": ev.front.dtl, "front_SWS": ev.front.sws,
                "converged": True})
    return row
