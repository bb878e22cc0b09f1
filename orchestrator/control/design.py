"""Optimal active-suspension laws of chapter 4: Riccati and gradient search.

Thesis units throughout (t, kN, m, s): gains in kN/m and kNs/m.  The
performance index (4.11/4.14) is

    J = E[ q1 (x0 - x1)^2 + q2 (x1 - x2)^2 + rho u^2 ],

the steady-state mean of the integrand under white noise w of the given
intensity; J scales with the intensity and the optimal gains do not.

``lqr_full_state``
    Full-state law from the algebraic Riccati equation (4.15-4.25): for an
    integrated white-noise road on Thompson's transformed states (giving
    K1..K4 of 4.24), for a filtered road on all five states (K0..K4, 4.36).
``limited_state``
    ``u = -K_L M x_a`` by gradient search (4.27-4.34): Lyapunov equations
    for Wc and Wo, the analytic gradient, and the stabilising trust-region
    Newton search of ``orchestrator.control.search``.

The machinery is not specific to the quarter car: ``quadratic_index`` is
(4.33-4.34) for any gain matrix K (several inputs) and
``search.stable_search`` minimises any index of a gain matrix, optionally
holding chosen gains fixed; the half car of chapter 7
(``orchestrator.control.half_car``) uses both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.linalg import lapack

from orchestrator.control.models import DesignModel, design_coordinates
from orchestrator.control.search import IndexValue, refuse_unstable, stable_search

__all__ = ["Design", "lqr", "lyap", "quadratic_index", "performance_index", "lqr_full_state", "riccati_start",
           "limited_state"]


@dataclass(frozen=True)
class Design:
    """A designed law ``u = -gains @ M x_a`` (thesis units).

    Attributes
    ----------
    law : str
        ``"thompson"``, ``"full"``, ``"limited"`` (measurement-set name) or
        ``"custom"`` for a user matrix M.
    gains : ndarray (nm,)
        K_L, kN/m on displacements and kNs/m on velocities.
    K : ndarray (5,)
        The same law on ``x_a = [x0..x4]``: ``u = -K x_a``.
    J : float
        Performance index at the given noise intensity.
    grad_norm : float
        2-norm of dJ/dK_L at ``gains`` (eq 4.34), in J per gain unit.
    iterations : int
        Search iterations (0 for a Riccati solution).
    converged : bool
        The search reached a stabilising minimum (always for a Riccati solution).
    eigenvalues : ndarray
        Closed-loop eigenvalues in the design coordinates, 1/s.
    q1, q2, rho : float
        Weights of the index.
    P : ndarray or None
        Riccati solution (full-state designs only).
    q3 : float
        Weight on body acceleration (semi-active design model only).
    failure : str
        Why no stabilising optimum was found, with the evidence (``""`` when converged).
    """

    law: str
    gains: np.ndarray
    K: np.ndarray
    J: float
    grad_norm: float
    iterations: int
    converged: bool
    eigenvalues: np.ndarray
    q1: float
    q2: float
    rho: float
    P: np.ndarray | None = None
    q3: float = 0.0
    failure: str = ""


def lqr(A, B, Q, R):
    """Continuous LQR: ``K = R^-1 B^T P`` with P from the CARE (4.16-4.17).

    Returns
    -------
    K : ndarray (m, n)
    P : ndarray (n, n)
        Stabilising solution of ``A^T P + P A + Q - P B R^-1 B^T P = 0``.
    E : ndarray (n,)
        Closed-loop eigenvalues of ``A - B K``.
    """
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    Q, R = np.atleast_2d(Q), np.atleast_2d(R)
    P = linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    return K, P, np.linalg.eigvals(A - B @ K)


class _Lyapunov:
    """``A X + X A^T + C = 0`` (and the adjoint ``A^T X + X A + C = 0``) for one stable A
    and many C, from one real Schur form of A (Bartels-Stewart): the index, its
    gradient and every column of its Hessian share it."""

    def __init__(self, A):
        self.T, self.U = linalg.schur(np.asarray(A, dtype=float), output="real")

    def solve(self, C, adjoint=False):
        U = self.U
        trana, tranb = ("T", "N") if adjoint else ("N", "T")
        Y, scale, info = lapack.dtrsyl(self.T, self.T, -(U.T @ C @ U), trana=trana, tranb=tranb)
        if info < 0:
            raise ArithmeticError(f"dtrsyl: argument {-info} is illegal")
        X = U @ (Y / scale) @ U.T
        return (X + X.T) / 2.0


def lyap(A, Q):
    """Solution X of ``A X + X A^T + Q = 0`` (note the sign, as in 4.30-4.31)."""
    return _Lyapunov(A).solve(np.asarray(Q, dtype=float))


def _weights(dc, q1, q2, q3, rho):
    """State weight D^T Q D and input weight R in design coordinates."""
    q = [q1, q2, q3][:dc.D.shape[0]]
    if dc.D.shape[0] == 2 and q3 != 0.0:
        raise ValueError("q3 weights body acceleration, an output of the semi-active design model only")
    return dc.D.T @ np.diag(q) @ dc.D, np.atleast_2d(float(rho))


def quadratic_index(A, B, W, Qx, R, Md, K) -> IndexValue:
    """J (4.33), dJ/dK (4.34), closed-loop eigenvalues and the Hessian of ``u = -K Md x``.

    ``x' = A x + B u + noise`` with noise covariance (intensity) matrix W,
    ``J = E[x^T Qx x + u^T R u]`` in the steady state.  Along a direction dK the
    gradient changes by the derivative of 4.34 with ``dWc``, ``dWo`` from the
    differentiated Lyapunov equations 4.30-4.31 (two more solves).

    Parameters
    ----------
    A, B : ndarray (n, n), (n, m)
    W : ndarray (n, n)
        ``Bw diag(intensity) Bw^T``.
    Qx, R : ndarray (n, n), (m, m)
    Md : ndarray (nm, n)
        Measurements.
    K : ndarray (m, nm)
        Gains.

    Returns
    -------
    IndexValue
        ``J`` is ``inf`` (grad NaN, no curvature) when the closed loop is unstable.
    """
    A_cl = A - B @ K @ Md                            # (4.32)
    eig, refused = refuse_unstable(A_cl, K.shape)
    if refused is not None:
        return refused
    Q_cl = Qx + Md.T @ K.T @ R @ K @ Md
    lyapunov = _Lyapunov(A_cl)
    Wc = lyapunov.solve(W)                           # (4.30)
    Wo = lyapunov.solve(Q_cl, adjoint=True)          # (4.31)
    J = float(np.trace(Wc @ Q_cl))
    grad = 2.0 * (R @ K @ Md @ Wc @ Md.T - B.T @ Wo @ Wc @ Md.T)

    def along(dK):
        dA = -B @ dK @ Md
        dQ = Md.T @ (dK.T @ R @ K + K.T @ R @ dK) @ Md
        dWc = lyapunov.solve(dA @ Wc + Wc @ dA.T)
        dWo = lyapunov.solve(dA.T @ Wo + Wo @ dA + dQ, adjoint=True)
        return 2.0 * (R @ (dK @ Md @ Wc + K @ Md @ dWc) @ Md.T - B.T @ (dWo @ Wc + Wo @ dWc) @ Md.T)

    def curvature(dK):
        dK = np.asarray(dK, dtype=float)
        return np.reshape([along(d) for d in dK.reshape(-1, *K.shape)], dK.shape)

    return IndexValue(J, grad, eig, curvature)


def _index(dc, Md, Qx, R, V, K) -> IndexValue:
    """``quadratic_index`` of the model in design coordinates."""
    return quadratic_index(dc.A, dc.B, V, Qx, R, Md, K)


def performance_index(model: DesignModel, gains, M="limited", q1=750.0, q2=75.0, rho=1.0, intensity=1.0,
                      q3=0.0):
    """J and its analytic gradient (4.33-4.34) for ``u = -gains @ M x_a``.

    Parameters
    ----------
    model : DesignModel
    gains : array_like (nm,)
        K_L, thesis units.
    M : str or array_like (nm, 5)
    q1, q2 : float
        Weights on tyre deflection (1/m^2 per J unit) and suspension deflection.
    rho : float
        Weight on the actuator force (per kN^2).
    intensity : float
        White-noise intensity of w, m^2/s.

    Returns
    -------
    J : float
        ``inf`` when the closed loop is unstable.
    grad : ndarray (nm,)
    """
    dc = design_coordinates(model)
    Qx, R = _weights(dc, q1, q2, q3, rho)
    K = np.atleast_2d(np.asarray(gains, dtype=float))
    at = _index(dc, dc.measurements(M), Qx, R, intensity * dc.Bw @ dc.Bw.T, K)
    return at.J, at.grad.ravel()


def lqr_full_state(model: DesignModel, q1, q2, rho=1.0, intensity=1.0, q3=0.0):
    """Full-state optimal law from the Riccati equation.

    Integrated road: Thompson's law (4.24-4.25), gains K1..K4 on
    ``x1 - x0, x2 - x0, x3, x4``, ``law = "thompson"``.  Filtered road: the
    five-gain law (4.36), gains K0..K4 on ``x0..x4``, ``law = "full"``.

    Parameters
    ----------
    model : DesignModel
    q1, q2, rho : float
        Weights of the index (thesis units).
    intensity : float
        White-noise intensity, only scales ``J``.

    Returns
    -------
    Design
    """
    dc = design_coordinates(model)
    Qx, R = _weights(dc, q1, q2, q3, rho)
    K, P, eig = lqr(dc.A, dc.B, Qx, R)
    Md = np.eye(dc.A.shape[0])
    at = _index(dc, Md, Qx, R, intensity * dc.Bw @ dc.Bw.T, K)
    law = "thompson" if model.road == "integrated" else "full"
    return Design(law=law, gains=K.ravel(), K=(K @ dc.T).ravel(), J=at.J, grad_norm=float(np.linalg.norm(at.grad)),
                  iterations=0, converged=True, eigenvalues=eig, q1=q1, q2=q2, rho=rho, P=P, q3=q3)


def riccati_start(model: DesignModel, M="limited", q1=750.0, q2=75.0, rho=1.0, q3=0.0):
    """The default start of ``limited_state``: the full-state Riccati gains fitted to the
    measurements by least squares (``K_L M ~= K``), shape (nm,)."""
    dc = design_coordinates(model)
    Qx, R = _weights(dc, q1, q2, q3, rho)
    K_full, _, _ = lqr(dc.A, dc.B, Qx, R)
    return (K_full @ np.linalg.pinv(dc.measurements(M))).ravel()


def limited_state(model: DesignModel, M="limited", q1=750.0, q2=75.0, rho=1.0, K0=None, intensity=1.0,
                  xtol=1e-7, max_iter=100, q3=0.0):
    """Limited-state law ``u = -K_L M x_a`` by gradient search (4.27-4.34).

    Parameters
    ----------
    model : DesignModel
        An integrated road is handled with Thompson's transformation (M must
        then use relative displacements only).
    M : str or array_like (nm, 5)
        Measurements: ``"limited"`` (4.28), ``"thompson"`` (4.35), ``"full"``
        (identity) or a matrix.
    q1, q2, rho : float
        Weights of the index (thesis units).
    K0 : array_like (nm,), optional
        Start.  Default: ``riccati_start``, the full-state Riccati gains
        fitted to the measurements by least squares (``K_L M ~= K``).
    intensity : float
        White-noise intensity, only scales ``J``.
    xtol, max_iter
        As for ``search.stable_search``: converged when the Newton step is
        below ``xtol`` relative to the gains.

    Returns
    -------
    Design
        ``converged`` is False where no stabilising minimum was found
        (``failure`` says why; the best stable point is still returned).

    Raises
    ------
    ValueError
        If the start gains do not stabilise the closed loop.
    """
    dc = design_coordinates(model)
    Md = dc.measurements(M)
    Qx, R = _weights(dc, q1, q2, q3, rho)
    V = intensity * dc.Bw @ dc.Bw.T
    k0 = np.asarray(riccati_start(model, M, q1, q2, rho, q3) if K0 is None else K0, dtype=float).ravel()
    res = stable_search(lambda K: _index(dc, Md, Qx, R, V, K), k0[None, :], xtol=xtol, max_iter=max_iter)
    k = res.K.ravel()
    law = M if isinstance(M, str) else "custom"
    return Design(law=law, gains=k, K=(k @ Md @ dc.T).ravel(), J=res.J, grad_norm=res.grad_norm,
                  iterations=res.iterations, converged=res.converged, eigenvalues=res.eigenvalues, q1=q1, q2=q2,
                  rho=rho, q3=q3, failure=res.failure)
