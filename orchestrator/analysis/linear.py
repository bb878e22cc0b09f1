"""Linear state-space vehicle models and exact frequency-domain criteria.

A model is a continuous-time ``StateSpace`` ``x' = A x + B u, y = C x + D u``
with named states, inputs and outputs.  The road enters through two input
columns, ``"road_displacement"`` (x0, m) and ``"road_velocity"`` (x0', m/s):
a tyre damper Ct makes the tyre load respond to x0' directly, which a proper
state-space model driven by x0 alone cannot represent.  For a road
displacement spectrum the two columns are combined as
``H_x0(jw) = G_x0(jw) + jw G_x0'(jw)`` because x0' is the derivative of x0.
Other inputs (e.g. an actuator force for active models, or front/rear road
inputs of a half car) can be added as further named columns.

The criteria are computed with no simulation: the output PSD is
``|H(j 2 pi f)|^2 S_road(f, V)`` and its (weighted) integral over the band is
evaluated by composite Gauss-Legendre quadrature on log-spaced
sub-intervals, split at the Table 2.2 break frequencies (1, 4, 8 Hz) where
the weighting has kinks. Only an asymptotically stable model has such a
response: the criteria functions refuse any other with ``UnstableClosedLoop``.

Long because the models, their stability screen and the exact criteria are one
chain (a model is built, screened, then integrated) over one ``StateSpace``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orchestrator.analysis.criteria import SCALE, Criteria
from orchestrator.analysis.spectra import DEFAULT_BAND
from orchestrator.analysis.weighting import psd_weight

__all__ = [
    "StateSpace",
    "ROAD_DISPLACEMENT",
    "ROAD_VELOCITY",
    "quarter_car_passive",
    "transfer_matrix",
    "frequency_response",
    "output_psd",
    "band_quadrature",
    "band_mean_square",
    "band_integral",
    "rms",
    "criteria",
    "UnstableClosedLoop",
    "rightmost_eigenvalue",
    "unstable",
    "unstable_reason",
    "UNSTABLE",
    "require_stable",
]

ROAD_DISPLACEMENT = "road_displacement"
ROAD_VELOCITY = "road_velocity"

#: Frequencies (Hz) where the Table 2.2 weighting changes form.
_BREAKPOINTS = (1.0, 4.0, 8.0)


@dataclass(frozen=True)
class StateSpace:
    """Continuous-time model ``x' = A x + B u``, ``y = C x + D u`` (SI units).

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes (n, n), (n, m), (p, n), (p, m).
    states, inputs, outputs : tuple of str
        Names of the n states, m inputs and p outputs, in matrix order.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple
    inputs: tuple
    outputs: tuple

    def __post_init__(self):
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        for name, mat, shape in (("A", self.A, (n, n)), ("B", self.B, (n, m)),
                                 ("C", self.C, (p, n)), ("D", self.D, (p, m))):
            if np.shape(mat) != shape:
                raise ValueError(f"{name} has shape {np.shape(mat)}, expected {shape}")

    def output_index(self, name):
        """Row of output ``name`` in C and D."""
        return self.outputs.index(name)

    def input_index(self, name):
        """Column of input ``name`` in B and D."""
        return self.inputs.index(name)

    def to_scipy(self):
        """The same model as a ``scipy.signal.StateSpace`` (e.g. for ``lsim``)."""
        from scipy import signal

        return signal.StateSpace(self.A, self.B, self.C, self.D)


def quarter_car_passive(mb=317.5, mw=45.4, ks=22000.0, cs=1500.0, kt=192000.0, ct=0.0):
    """Passive quarter car (thesis eqs 2.9-2.10), default thesis Table 3.1.

    ``mw z1'' = kt (x0 - z1) + ct (x0' - z1') - ks (z1 - z2) - cs (z1' - z2')``
    ``mb z2'' = ks (z1 - z2) + cs (z1' - z2')``

    with z1 the wheel, z2 the body and x0 the road, all upward from static
    equilibrium (so every output is the dynamic part only).

    Parameters
    ----------
    mb, mw : float
        Body (sprung) and wheel (unsprung) mass, kg.
    ks, cs : float
        Suspension stiffness N/m and damping N.s/m.
    kt, ct : float
        Tyre stiffness N/m and damping N.s/m (chapter 8 uses ct = 100).

    Returns
    -------
    StateSpace
        States ``(z1, z2, z1', z2')`` named ``wheel_displacement``,
        ``body_displacement``, ``wheel_velocity``, ``body_velocity``; inputs
        ``(road_displacement, road_velocity)``; outputs
        ``body_acc`` (m/s^2), ``tyre_load`` (dynamic, kt (x0-z1) + ct (x0'-z1'), N),
        ``suspension_deflection`` (z1 - z2, m, positive in compression),
        ``body_displacement``, ``wheel_displacement`` (m), ``body_velocity``,
        ``wheel_velocity``, ``suspension_velocity`` (z1' - z2', m/s) and
        ``wheel_acc`` (m/s^2).
    """
    # Rows of A and B for the two accelerations (state order z1, z2, v1, v2).
    acc_w = np.array([-(kt + ks), ks, -(ct + cs), cs]) / mw
    acc_b = np.array([ks, -ks, cs, -cs]) / mb
    A = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], acc_w, acc_b])
    B = np.array([[0.0, 0.0], [0.0, 0.0], [kt / mw, ct / mw], [0.0, 0.0]])

    rows = {
        # name: (C row, D row)
        "body_acc": (acc_b, [0.0, 0.0]),
        "tyre_load": ([-kt, 0.0, -ct, 0.0], [kt, ct]),
        "suspension_deflection": ([1.0, -1.0, 0.0, 0.0], [0.0, 0.0]),
        "body_displacement": ([0.0, 1.0, 0.0, 0.0], [0.0, 0.0]),
        "wheel_displacement": ([1.0, 0.0, 0.0, 0.0], [0.0, 0.0]),
        "body_velocity": ([0.0, 0.0, 0.0, 1.0], [0.0, 0.0]),
        "wheel_velocity": ([0.0, 0.0, 1.0, 0.0], [0.0, 0.0]),
        "suspension_velocity": ([0.0, 0.0, 1.0, -1.0], [0.0, 0.0]),
        "wheel_acc": (acc_w, B[2]),
    }
    C = np.array([r[0] for r in rows.values()], dtype=float)
    D = np.array([r[1] for r in rows.values()], dtype=float)
    return StateSpace(
        A=A, B=B, C=C, D=D,
        states=("wheel_displacement", "body_displacement", "wheel_velocity", "body_velocity"),
        inputs=(ROAD_DISPLACEMENT, ROAD_VELOCITY),
        outputs=tuple(rows),
    )


# --- stability ----------------------------------------------------------------

#: How every output names an unstable model (and how its sweep points are counted).
UNSTABLE = "unstable closed loop"


class UnstableClosedLoop(ArithmeticError):
    """A model with no steady response to the road, so no exact criteria: an
    eigenvalue of its state matrix has real part >= 0 (or is not finite).

    Attributes
    ----------
    eigenvalue : complex
        The rightmost eigenvalue, 1/s (NaN if the matrix is not finite).
    """

    def __init__(self, eigenvalue):
        self.eigenvalue = complex(eigenvalue)
        super().__init__(unstable_reason(self.eigenvalue))


def rightmost_eigenvalue(A):
    """The eigenvalue of largest real part (of a complex pair, the one with positive
    imaginary part), 1/s: a complex for a state matrix (n, n), an array for a stack
    (..., n, n). NaN where a matrix or one of its eigenvalues is not finite."""
    A = np.asarray(A, dtype=float)
    out = np.full(A.shape[:-2], np.nan, dtype=complex)
    finite = np.isfinite(A).all(axis=(-2, -1))
    if finite.any():
        lam = np.linalg.eigvals(A[finite])
        last = np.lexsort((lam.imag, lam.real), axis=-1)[..., -1:]
        best = np.take_along_axis(lam, last, axis=-1)[..., 0]
        out[finite] = np.where(np.isfinite(lam).all(axis=-1), best, np.nan)
    return complex(out) if out.ndim == 0 else out


def unstable(eigenvalue):
    """Whether a rightmost eigenvalue (or each of an array) marks an unstable model:
    real part >= 0, or NaN."""
    verdict = np.logical_not(np.real(eigenvalue) < 0.0)
    return bool(verdict) if np.ndim(verdict) == 0 else verdict


def unstable_reason(eigenvalue) -> str:
    """What the report and a sweep's reason say of an unstable model."""
    eigenvalue = complex(eigenvalue)
    if not np.isfinite(eigenvalue):
        return f"{UNSTABLE} (non-finite state matrix or eigenvalues)"
    return f"{UNSTABLE} (rightmost eigenvalue {eigenvalue:+.3g} 1/s)"


def require_stable(system):
    """The rightmost eigenvalue of ``system.A``; raises UnstableClosedLoop if it is unstable."""
    eigenvalue = rightmost_eigenvalue(system.A)
    if unstable(eigenvalue):
        raise UnstableClosedLoop(eigenvalue)
    return eigenvalue


def transfer_matrix(system, f):
    """Complex transfer matrix ``G(j 2 pi f) = C (sI - A)^-1 B + D``.

    Parameters
    ----------
    system : StateSpace
    f : array_like, shape (k,)
        Frequencies, Hz.

    Returns
    -------
    ndarray, shape (k, p, m)
        One (outputs x inputs) matrix per frequency.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    s = 2j * np.pi * f
    n = system.A.shape[0]
    M = s[:, None, None] * np.eye(n) - system.A  # (k, n, n)
    X = np.linalg.solve(M, np.broadcast_to(system.B, (f.size,) + system.B.shape))
    return system.C @ X + system.D


def frequency_response(system, f, outputs=None):
    """Response of each output to road displacement x0, per output.

    The road-velocity input column (if any) is folded in as ``jw`` times
    its response, since x0' is the derivative of x0.

    Parameters
    ----------
    system : StateSpace
    f : array_like
        Frequencies, Hz.
    outputs : sequence of str, optional
        Output names; default all.

    Returns
    -------
    dict of str -> complex ndarray
        ``H(j 2 pi f)`` in output unit per m of road displacement.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    G = transfer_matrix(system, f)
    H = G[:, :, system.input_index(ROAD_DISPLACEMENT)]
    if ROAD_VELOCITY in system.inputs:
        H = H + (2j * np.pi * f)[:, None] * G[:, :, system.input_index(ROAD_VELOCITY)]
    names = system.outputs if outputs is None else outputs
    return {name: H[:, system.output_index(name)] for name in names}


def output_psd(system, road, V, f, outputs=None):
    """One-sided output PSDs ``|H(j 2 pi f)|^2 S_road(f, V)``.

    Parameters
    ----------
    system : StateSpace
    road : road_spectra PSD object
        Anything with ``psd_frequency(f, V)`` returning m^2/Hz.
    V : float
        Forward speed, m/s.
    f : array_like
        Frequencies, Hz.
    outputs : sequence of str, optional
        Output names; default all.

    Returns
    -------
    dict of str -> ndarray
        PSD in (output unit)^2/Hz.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    S_road = road.psd_frequency(f, V)
    H = frequency_response(system, f, outputs)
    return {name: np.abs(h) ** 2 * S_road for name, h in H.items()}


def band_quadrature(band, breakpoints=_BREAKPOINTS, per_decade=50, order=8):
    """Nodes and weights (Hz) for integrating over ``band``.

    Segments end at the band edges and the breakpoints inside the band; each
    segment is cut into log-spaced sub-intervals (``per_decade`` per decade,
    at least 4) with ``order``-point Gauss-Legendre rules.
    """
    lo, hi = map(float, band)
    if not 0.0 < lo < hi:
        raise ValueError("band must be (low, high) with 0 < low < high")
    cuts = np.unique([lo, hi, *[b for b in breakpoints if lo < b < hi]])
    x, w = np.polynomial.legendre.leggauss(order)
    nodes, weights = [], []
    for a, b in zip(cuts[:-1], cuts[1:]):
        k = max(4, int(np.ceil(per_decade * np.log10(b / a))))
        edges = np.geomspace(a, b, k + 1)
        mid, half = (edges[1:] + edges[:-1]) / 2, (edges[1:] - edges[:-1]) / 2
        nodes.append((mid[:, None] + half[:, None] * x).ravel())
        weights.append((half[:, None] * w).ravel())
    return np.concatenate(nodes), np.concatenate(weights)


def band_mean_square(system, road, V, output, band=DEFAULT_BAND, weighting=None,
                     per_decade=50):
    """Exact band mean square of one output, ``integral W |H|^2 S_road df``.

    Parameters
    ----------
    system : StateSpace
    road : road_spectra PSD object
    V : float
        Forward speed, m/s.
    output : str
        Output name.
    band : (float, float)
        Integration band, Hz.
    weighting : {None, "table2.2", "wk"} or callable
        PSD multiplier.
    per_decade : int
        Quadrature sub-intervals per decade (the default converges to ~1e-12).

    Returns
    -------
    float
        Mean square in (output unit)^2.

    Raises
    ------
    UnstableClosedLoop
        If the system is not asymptotically stable (its "response" has no meaning).
    """
    require_stable(system)
    return float(band_integral(lambda f: output_psd(system, road, V, f, outputs=[output])[output],
                               band=band, weighting=weighting, per_decade=per_decade))


def band_integral(psd, band=DEFAULT_BAND, weighting=None, per_decade=50):
    """``integral W(f) S(f) df`` over ``band`` for a PSD given as a function.

    The quadrature of ``band_mean_square``, for models whose spectra are
    not those of one ``StateSpace`` output (e.g. the half car's exactly
    delayed rear road, ``orchestrator.analysis.half_car``).

    Parameters
    ----------
    psd : callable
        ``psd(f)`` with f in Hz, shape (k,), returning the one-sided PSD
        (unit^2/Hz) of shape (..., k): several spectra may be stacked.
    band, weighting, per_decade
        As for ``band_mean_square``.

    Returns
    -------
    float or ndarray (...)
        Mean square(s) in unit^2.
    """
    f, w = band_quadrature(band, per_decade=per_decade)
    return np.sum(w * psd_weight(f, weighting) * np.asarray(psd(f)), axis=-1)


def rms(system, road, V, output, band=DEFAULT_BAND, weighting=None, per_decade=50):
    """Exact band rms of one output, in its own unit; see ``band_mean_square`` (and its UnstableClosedLoop)."""
    return float(np.sqrt(band_mean_square(system, road, V, output, band=band,
                                          weighting=weighting, per_decade=per_decade)))


def criteria(system, road, V, f_band=DEFAULT_BAND, weighting="table2.2", per_decade=50):
    """Exact ACC, DTL and SWS of a linear model on a random road.

    Parameters
    ----------
    system : StateSpace
        Must have outputs ``body_acc`` (m/s^2), ``tyre_load`` (N) and
        ``suspension_deflection`` (m).
    road : road_spectra PSD object
    V : float
        Forward speed, m/s.
    f_band : (float, float)
        Integration band, Hz.
    weighting : {"table2.2", "wk", None} or callable
        Weighting of the body acceleration PSD for ACC.

    Returns
    -------
    Criteria
        ``(acc [m/s^2], dtl [kN], sws [m])``.

    Raises
    ------
    UnstableClosedLoop
        If the system is not asymptotically stable.
    """
    kw = dict(band=f_band, per_decade=per_decade)
    return Criteria(
        rms(system, road, V, "body_acc", weighting=weighting, **kw),
        rms(system, road, V, "tyre_load", **kw) * SCALE["DTL"],
        rms(system, road, V, "suspension_deflection", **kw),
    )


# --- active quarter car and state feedback -----------------------------------

__all__ += ["FORCE", "quarter_car_active", "close_loop"]

FORCE = "force"


def quarter_car_active(mb=317.5, mw=45.4, kt=192000.0, ct=0.0, ks=0.0, cs=0.0):
    """Active quarter car (thesis eqs 4.1-4.2), default thesis Table 3.1.

    ``mw z1'' = kt (x0 - z1) + ct (x0' - z1') - ks (z1 - z2) - cs (z1' - z2') - u``
    ``mb z2'' = ks (z1 - z2) + cs (z1' - z2') + u``

    The actuator force u pushes the body up and the wheel down.  Chapter 4
    has no passive elements (``ks = cs = 0``); they are here for the
    controllable-damper and slow-active variants.

    Parameters
    ----------
    mb, mw : float
        Body and wheel mass, kg.
    kt, ct : float
        Tyre stiffness N/m and damping N.s/m.
    ks, cs : float
        Passive spring N/m and damper N.s/m in parallel with the actuator.

    Returns
    -------
    StateSpace
        As ``quarter_car_passive`` with a third input ``force`` (u, N) and
        three more outputs: ``actuator_force`` (u, N),
        ``body_road_displacement`` (z2 - x0, m) and ``road_displacement``
        (x0, m), so that every signal of the StateFeedback FMU is an output.
    """
    passive = quarter_car_passive(mb=mb, mw=mw, ks=ks, cs=cs, kt=kt, ct=ct)
    b_u = np.array([0.0, 0.0, -1.0 / mw, 1.0 / mb])
    # Column of D for u: it reaches the accelerations (and itself) directly.
    d_u = {"body_acc": 1.0 / mb, "wheel_acc": -1.0 / mw}
    extra = {
        # name: (C row, D row over (x0, x0', u))
        "actuator_force": ([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        "body_road_displacement": ([0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        "road_displacement": ([0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
    }
    D_u = np.array([d_u.get(name, 0.0) for name in passive.outputs])
    return StateSpace(
        A=passive.A,
        B=np.column_stack([passive.B, b_u]),
        C=np.vstack([passive.C, [r[0] for r in extra.values()]]),
        D=np.vstack([np.column_stack([passive.D, D_u]), [r[1] for r in extra.values()]]),
        states=passive.states,
        inputs=passive.inputs + (FORCE,),
        outputs=passive.outputs + tuple(extra),
    )


def close_loop(system, gains, input=FORCE):
    """Closed loop of ``system`` under the static feedback ``u = -sum_i K_i y_i``.

    Parameters
    ----------
    system : StateSpace
        Open-loop model with the input ``input``.
    gains : mapping of str -> float
        Gain per signal, named by output (preferred) or state, in
        (input unit) per (signal unit), e.g. N/m on ``suspension_deflection``.
    input : str
        The fed-back input, default ``"force"``.

    Returns
    -------
    StateSpace
        Same states and outputs, with ``input`` removed from the inputs.  An
        output with direct feedthrough from ``input`` (e.g. ``body_acc``) may
        be fed back: the algebraic loop is solved exactly.
    """
    j = system.input_index(input)
    keep = [i for i in range(len(system.inputs)) if i != j]
    n = len(system.states)
    rows_c, rows_d = [], []
    for name in gains:
        if name in system.outputs:
            i = system.output_index(name)
            rows_c.append(system.C[i])
            rows_d.append(system.D[i])
        elif name in system.states:
            rows_c.append(np.eye(n)[system.states.index(name)])
            rows_d.append(np.zeros(len(system.inputs)))
        else:
            raise ValueError(f"gain on {name!r}: not an output or state of the model; "
                             f"outputs are {', '.join(system.outputs)}")
    k = np.array(list(gains.values()), dtype=float)
    Cy, Dy = np.array(rows_c).reshape(-1, n), np.array(rows_d).reshape(-1, len(system.inputs))
    # u = -k (Cy x + Dy_r r + Dy_u u)  =>  u = Fx x + Fr r
    loop = 1.0 + k @ Dy[:, j]
    if abs(loop) < 1e-12:
        raise ValueError("the feedback makes the algebraic loop singular (1 + K D = 0)")
    Fx = -(k @ Cy) / loop
    Fr = -(k @ Dy[:, keep]) / loop
    b, d = system.B[:, j], system.D[:, j]
    return StateSpace(
        A=system.A + np.outer(b, Fx),
        B=system.B[:, keep] + np.outer(b, Fr),
        C=system.C + np.outer(d, Fx),
        D=system.D[:, keep] + np.outer(d, Fr),
        states=system.states,
        inputs=tuple(system.inputs[i] for i in keep),
        outputs=system.outputs,
    )
