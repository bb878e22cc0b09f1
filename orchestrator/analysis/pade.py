"""Rational approximations of the wheelbase delay ``e^(-tau s)`` (thesis 7.34-7.41).

Every approximation here is an all-pass ratio

    e^(-tau s) ~ Q(-s) / Q(s),   Q(s) = alpha_0 + alpha_1 s + ... + alpha_N s^N   (7.35)

with ``alpha_N = 1`` (the thesis's normalisation), so it has unit gain at every
frequency, the exact delay's DC slope and a phase that falls to ``-N pi``
instead of ``-omega tau``.  Two kinds:

``"standard"``
    The [N/N] Pade approximant of any order N >= 1, scaled to ``alpha_N = 1``:
    ``alpha_k = (2N-k)! / (k! (N-k)!) tau^(k-N)`` (N = 2 gives 12/tau^2, 6/tau, 1
    of eq 7.36; N = 4 gives 1680/tau^4, 840/tau^3, 180/tau^2, 20/tau).
``"thesis"``
    The N = 4 set printed as eq 7.37: 1072/tau^4, 536/tau^3, 120/tau^2,
    13.55/tau.  It is not the [4/4] Pade approximant but a band-optimised
    all-pass fit: phase within about 1.4 degrees of the exact delay up to
    ``omega tau = 7.5`` (8.6 Hz at 20 m/s on a 2.76 m wheelbase), where the
    standard [4/4] is 17 degrees off at 8 Hz.

The state-space realisation (``realisation``) is a cascade of first- and
second-order all-pass sections built from the roots of Q (found on the
dimensionless ``tau s``), each in scaled coordinates whose entries are of the
order of the section's natural frequency; it stays well conditioned where the
companion form of 7.41 does not (at N = 10, tau = 0.14 s the companion form's
alpha_0 is ~1e20).  Its feedthrough is ``(-1)^N``: relative degree 0, as in
7.39 (``v_r = D_eta eta + v_f``).

Phases and phase errors are in degrees; frequencies in Hz; tau in s.
"""

from __future__ import annotations

from math import factorial

import numpy as np

from orchestrator.analysis.linear import StateSpace
from orchestrator.figures import new_figure

__all__ = [
    "KINDS", "THESIS_ALPHA", "coefficients", "poles", "realisation", "frequency_response", "phase",
    "phase_error", "phase_error_table", "plot_phase_error", "DEFAULT_APPROXIMATIONS", "TABLE_FREQUENCIES",
    "APPROXIMATIONS", "parse_approximation",
]

KINDS = ("standard", "thesis")

#: The approximations a design can be made on, by name: "standard-N" (N = 1..10) or "thesis-4" (eq 7.37).
APPROXIMATIONS = tuple(f"standard-{n}" for n in range(1, 11)) + ("thesis-4",)

#: Eq 7.37 as printed, in powers of 1/tau: alpha_0 tau^4, alpha_1 tau^3, alpha_2 tau^2, alpha_3 tau, alpha_4.
THESIS_ALPHA = (1072.0, 536.0, 120.0, 13.55, 1.0)

#: Approximations the phase-error table and plot show by default, as (kind, order).
DEFAULT_APPROXIMATIONS = (("standard", 2), ("standard", 4), ("thesis", 4), ("standard", 6),
                          ("standard", 8), ("standard", 10))

#: Frequencies (Hz) of the phase-error table's columns.
TABLE_FREQUENCIES = (1.0, 2.0, 5.0, 8.0, 10.0, 15.0)


def parse_approximation(text: str) -> tuple[str, int]:
    """"standard-4" -> ("standard", 4); raises ValueError naming what is allowed."""
    if text not in APPROXIMATIONS:
        raise ValueError(f"{text!r} is not a delay approximation; allowed: standard-1 ... standard-10, thesis-4")
    kind, order = text.split("-")
    return kind, int(order)


def _normalised(order, kind):
    """Coefficients ``c_k`` of Q in the dimensionless ``x = tau s`` (ascending, c_N = 1)."""
    if kind not in KINDS:
        raise ValueError(f"unknown approximation {kind!r}; use one of {', '.join(KINDS)}")
    if kind == "thesis":
        if order != 4:
            raise ValueError(f"the thesis set (eq 7.37) is of order 4 only, not {order}")
        return np.array(THESIS_ALPHA)
    if int(order) != order or order < 1:
        raise ValueError(f"order must be an integer >= 1, not {order!r}")
    N = int(order)
    c = np.array([factorial(2 * N - k) / (factorial(k) * factorial(N - k)) for k in range(N + 1)], dtype=float)
    return c / c[-1]


def coefficients(order, tau, kind="standard"):
    """``alpha_0 .. alpha_N`` of eq 7.35 (ascending powers of s, ``alpha_N = 1``).

    Parameters
    ----------
    order : int
        N; the thesis set is order 4 only.
    tau : float
        Delay, s (wheelbase / speed).
    kind : {"standard", "thesis"}

    Returns
    -------
    ndarray (N + 1,)
        ``alpha_k`` in s^(k - N).
    """
    c = _normalised(order, kind)
    N = c.size - 1
    return c * float(tau) ** (np.arange(N + 1) - N)


def poles(order, tau, kind="standard"):
    """Roots of Q(s), 1/s (all in the left half plane; the zeros are their mirror images)."""
    c = _normalised(order, kind)
    return np.roots(c[::-1]) / float(tau)


def realisation(order, tau, kind="standard"):
    """State-space model of ``Q(-s)/Q(s)``, input ``delay_input``, output ``delay_output``.

    A cascade of all-pass sections, one per real root ``-a`` of Q,
    ``(a - s)/(s + a)``: ``xi' = -a xi + a u``, ``y = 2 xi - u``; and one per
    complex pair with ``s^2 + b s + w^2``, ``(s^2 - b s + w^2)/(s^2 + b s + w^2)``:
    ``xi1' = w xi2``, ``xi2' = -w xi1 - b xi2 + w u``, ``y = u - (2 b / w) xi2``.

    Parameters
    ----------
    order, tau, kind
        As for ``coefficients``.

    Returns
    -------
    linear.StateSpace
        States ``pade_1 .. pade_N`` (dimensionless delay states, in the unit
        of the input), feedthrough ``D = (-1)^N``.
    """
    p = poles(order, tau, kind)
    if np.max(p.real) >= 0.0:
        raise ValueError(f"the {kind} order-{order} approximation has unstable poles")
    real = np.sort(-p[np.abs(p.imag) <= 1e-9 * np.abs(p)].real)
    pairs = p[p.imag > 1e-9 * np.abs(p)]
    pairs = pairs[np.argsort(np.abs(pairs))]
    sections = []  # (A, B, C, D) of each section
    for a in real:
        sections.append((np.array([[-a]]), np.array([[a]]), np.array([[2.0]]), -1.0))
    for q in pairs:
        w, b = abs(q), -2.0 * q.real
        sections.append((np.array([[0.0, w], [-w, -b]]), np.array([[0.0], [w]]),
                         np.array([[0.0, -2.0 * b / w]]), 1.0))
    n = sum(s[0].shape[0] for s in sections)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n)), 1.0
    # Series connection: section k's input is the output of sections 0..k-1,
    # y_prev = C_prev x + D_prev u, so it sees C_prev x through its B.
    i = 0
    for Ak, Bk, Ck, Dk in sections:
        m = Ak.shape[0]
        A[i:i + m, i:i + m] = Ak
        A[i:i + m, :i] = Bk @ C[:, :i]
        B[i:i + m] = Bk * D
        C = np.hstack([Dk * C[:, :i], Ck, np.zeros((1, n - i - m))])
        D = Dk * D
        i += m
    return StateSpace(A=A, B=B, C=C, D=np.array([[D]]), states=tuple(f"pade_{k + 1}" for k in range(n)),
                      inputs=("delay_input",), outputs=("delay_output",))


def frequency_response(order, tau, f, kind="standard"):
    """``Q(-j w)/Q(j w)`` at ``w = 2 pi f`` (dimensionless, |.| = 1), evaluated from the roots."""
    x = 2j * np.pi * np.asarray(f, dtype=float)[..., None]
    p = poles(order, tau, kind)
    return np.prod((-x - p) / (x - p), axis=-1)


def phase(order, tau, f, kind="standard"):
    """Continuous phase of the approximation, degrees (``-2 sum arg(j w - p_i)``, no unwrapping)."""
    x = 2j * np.pi * np.asarray(f, dtype=float)[..., None]
    return np.degrees(-2.0 * np.sum(np.angle(x - poles(order, tau, kind)), axis=-1))


def phase_error(order, tau, f, kind="standard"):
    """Phase of the approximation minus that of ``e^(-j w tau)``, degrees (positive: too little lag)."""
    f = np.asarray(f, dtype=float)
    return phase(order, tau, f, kind) + np.degrees(2.0 * np.pi * f * float(tau))


def _label(kind, order):
    return f"thesis eq 7.37 (N = {order})" if kind == "thesis" else f"Pade [{order}/{order}]"


def phase_error_table(V=20.0, wheelbase=2.76, approximations=DEFAULT_APPROXIMATIONS, f_max=15.0,
                      frequencies=TABLE_FREQUENCIES, n=3001):
    """Each approximation's phase error over 0..f_max Hz at speed V on a wheelbase.

    Parameters
    ----------
    V : float
        Speed, m/s.
    wheelbase : float
        Wheelbase a + b, m (Table 7.1: 2.76); ``tau = wheelbase / V``.
    approximations : sequence of (kind, order)
    f_max : float
        Upper end of the band for the maximum, Hz.
    frequencies : sequence of float
        Frequencies (Hz) at which the error is tabulated.
    n : int
        Grid points for the maximum.

    Returns
    -------
    pandas.DataFrame
        One row per approximation: ``approximation``, ``kind``, ``order``,
        ``max_abs_error_deg`` (over 0..f_max), ``f_at_max_Hz`` and
        ``error_deg_at_<f>Hz`` for each tabulated frequency.
    """
    import pandas as pd

    tau = wheelbase / V
    grid = np.linspace(0.0, f_max, n)
    rows = []
    for kind, order in approximations:
        err = phase_error(order, tau, grid, kind)
        row = {"approximation": _label(kind, order), "kind": kind, "order": order,
               "max_abs_error_deg": float(np.max(np.abs(err))), "f_at_max_Hz": float(grid[np.argmax(np.abs(err))])}
        row.update({f"error_deg_at_{f:g}Hz": float(e)
                    for f, e in zip(frequencies, phase_error(order, tau, np.asarray(frequencies), kind))})
        rows.append(row)
    return pd.DataFrame(rows)


def plot_phase_error(target, V=20.0, wheelbase=2.76, approximations=DEFAULT_APPROXIMATIONS, f_max=15.0):
    """Phase error (degrees) vs frequency (Hz) of each approximation.

    Parameters
    ----------
    target : matplotlib Axes or path-like
        Draw on the Axes, or save a new figure to the path.
    V, wheelbase, approximations, f_max
        As for ``phase_error_table``.

    Returns
    -------
    Axes or pathlib.Path
        The Axes drawn on, or the path written.
    """
    from pathlib import Path

    tau = wheelbase / V
    f = np.linspace(0.0, f_max, 1501)
    if hasattr(target, "plot"):
        ax, fig = target, None
    else:
        fig = new_figure(figsize=(7.0, 4.5))
        ax = fig.subplots()
    for kind, order in approximations:
        ax.plot(f, phase_error(order, tau, f, kind), label=_label(kind, order),
                linestyle="--" if kind == "thesis" else "-")
    ax.axhline(0.0, color="0.5", linewidth=0.8)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("phase error vs exact delay (deg)")
    ax.set_title(f"Wheelbase delay tau = {wheelbase:g} m / {V:g} m/s = {1e3 * tau:.1f} ms")
    ax.set_xlim(0.0, f_max)
    lim = max(5.0, min(90.0, 1.1 * max(np.max(np.abs(phase_error(o, tau, f[f <= 10.0], k)))
                                        for k, o in approximations)))
    ax.set_ylim(-lim, lim)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if fig is None:
        return ax
    path = Path(target)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path
