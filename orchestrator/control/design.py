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
    for Wc and Wo, the analytic gradient, BFGS with every unstable trial
    gain rejected.

The machinery is not specific to the quarter car: ``quadratic_index`` is
(4.33-4.34) for any gain matrix K (several inputs) and ``gradient_search``
minimises any index of a gain matrix, optionally holding chosen gains fixed;
the half car of chapter 7 (``orchestrator.control.half_car``) uses both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize

from .models import DesignModel, design_coordinates

__all__ = ["Design", "Search", "lqr", "lyap", "quadratic_index", "gradient_search", "performance_index",
           "lqr_full_state", "limited_state"]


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
        Gradient-search iterations (0 for a Riccati solution).
    converged : bool
    eigenvalues : ndarray
        Closed-loop eigenvalues in the design coordinates, 1/s.
    q1, q2, rho : float
        Weights of the index.
    P : ndarray or None
        Riccati solution (full-state designs only).
    q3 : float
        Weight on body acceleration (semi-active design model only).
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


def lyap(A, Q):
    """Solution X of ``A X + X A^T + Q = 0`` (note the sign, as in 4.30-4.31)."""
    return linalg.solve_continuous_lyapunov(A, -Q)


def _weights(dc, q1, q2, q3, rho):
    """State weight D^T Q D and input weight R in design coordinates."""
    q = [q1, q2, q3][:dc.D.shape[0]]
    if dc.D.shape[0] == 2 and q3 != 0.0:
        raise ValueError("q3 weights body acceleration, an output of the semi-active design model only")
    return dc.D.T @ np.diag(q) @ dc.D, np.atleast_2d(float(rho))


def quadratic_index(A, B, W, Qx, R, Md, K):
    """J (4.33), dJ/dK (4.34) and closed-loop eigenvalues of ``u = -K Md x``.

    ``x' = A x + B u + noise`` with noise covariance (intensity) matrix W,
    ``J = E[x^T Qx x + u^T R u]`` in the steady state.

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
    J : float
        ``inf`` when the closed loop is unstable.
    grad : ndarray (m, nm)
        dJ/dK (NaN when unstable).
    eig : ndarray (n,)
        Closed-loop eigenvalues.
    """
    A_cl = A - B @ K @ Md                            # (4.32)
    if not np.all(np.isfinite(A_cl)):                # a trial step of a search can overflow
        return np.inf, np.full(K.shape, np.nan), np.full(A.shape[0], np.nan)
    eig = np.linalg.eigvals(A_cl)
    if np.max(eig.real) >= 0.0:
        return np.inf, np.full(K.shape, np.nan), eig
    Q_cl = Qx + Md.T @ K.T @ R @ K @ Md
    Wc = lyap(A_cl, W)                               # (4.30)
    Wo = lyap(A_cl.T, Q_cl)                          # (4.31)
    J = float(np.trace(Wc @ Q_cl))
    grad = 2.0 * (R @ K @ Md @ Wc @ Md.T - B.T @ Wo @ Wc @ Md.T)
    return J, grad, eig


def _index(dc, Md, Qx, R, V, K):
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
    J, grad, _ = _index(dc, dc.measurements(M), Qx, R, intensity * dc.Bw @ dc.Bw.T, K)
    return J, grad.ravel()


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
    J, grad, _ = _index(dc, Md, Qx, R, intensity * dc.Bw @ dc.Bw.T, K)
    law = "thompson" if model.road == "integrated" else "full"
    return Design(law=law, gains=K.ravel(), K=(K @ dc.T).ravel(), J=J, grad_norm=float(np.linalg.norm(grad)),
                  iterations=0, converged=True, eigenvalues=eig, q1=q1, q2=q2, rho=rho, P=P, q3=q3)


def limited_state(model: DesignModel, M="limited", q1=750.0, q2=75.0, rho=1.0, K0=None, intensity=1.0,
                  gtol=1e-5, max_iter=500, max_restarts=20, q3=0.0):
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
        Start.  Default: the full-state Riccati gains fitted to the
        measurements by least squares (``K_L M ~= K``).
    intensity : float
        White-noise intensity, only scales ``J``.
    gtol : float
        Converged when every ``|dJ/dK_i| |K_i| / J`` is below ``gtol``.  The
        search itself goes on as far as the precision of J allows (about
        1e-13 relative, a floor of 1e-7..1e-6 on that measure).
    max_iter : int
        BFGS iterations in all.
    max_restarts : int
        Fresh BFGS runs from where the last one stopped short.

    Returns
    -------
    Design
        ``converged`` is False if BFGS stopped short of ``gtol`` (the best
        stable iterate is still returned).

    Raises
    ------
    ValueError
        If the start gains do not stabilise the closed loop.
    """
    dc = design_coordinates(model)
    Md = dc.measurements(M)
    Qx, R = _weights(dc, q1, q2, q3, rho)
    V = intensity * dc.Bw @ dc.Bw.T
    if K0 is None:
        K_full, _, _ = lqr(dc.A, dc.B, Qx, R)
        K0 = K_full @ np.linalg.pinv(Md)
    k0 = np.asarray(K0, dtype=float).ravel()
    J0, _, eig0 = _index(dc, Md, Qx, R, V, k0[None, :])
    if not np.isfinite(J0):
        raise ValueError(f"start gains {k0} do not stabilise the closed loop "
                         f"(eigenvalue {eig0[np.argmax(eig0.real)]:.4g}); give a stabilising K0")
    res = gradient_search(lambda K: _index(dc, Md, Qx, R, V, K), k0[None, :], gtol=gtol, max_iter=max_iter,
                          max_restarts=max_restarts)
    k = res.K.ravel()
    law = M if isinstance(M, str) else "custom"
    return Design(law=law, gains=k, K=(k @ Md @ dc.T).ravel(), J=res.J, grad_norm=res.grad_norm,
                  iterations=res.iterations, converged=res.converged, eigenvalues=res.eigenvalues, q1=q1, q2=q2,
                  rho=rho, q3=q3)


@dataclass(frozen=True)
class Search:
    """Result of ``gradient_search``.

    Attributes
    ----------
    K : ndarray (m, nm)
        Gains at the end of the search (held gains as given).
    J : float
        Index there.
    grad : ndarray (m, nm)
        dJ/dK there (held gains included; they are not searched).
    grad_norm : float
        2-norm of the gradient over the free gains.
    iterations : int
        BFGS iterations in all.
    converged : bool
        Every free gain's ``|dJ/dK_i| max(|K_i|, 1e-3 max|K|) / J`` is below gtol.
    eigenvalues : ndarray
        Closed-loop eigenvalues from the index function.
    """

    K: np.ndarray
    J: float
    grad: np.ndarray
    grad_norm: float
    iterations: int
    converged: bool
    eigenvalues: np.ndarray


def gradient_search(index, K0, free=None, gtol=1e-5, max_iter=500, max_restarts=20, newton=0):
    """Minimise an index of a gain matrix over its free gains by BFGS.

    Parameters
    ----------
    index : callable
        ``index(K) -> (J, dJ/dK, eigenvalues)`` for a gain matrix K of K0's
        shape; ``J = inf`` marks an unstable (rejected) trial point.
    K0 : array_like (m, nm)
        Stabilising start gains.
    free : array_like of bool (m, nm), optional
        Gains to search; the others are held at their K0 values (e.g. 0).
        Default all.
    gtol : float
        Converged when every free ``|dJ/dK_i| s_i / J`` is below ``gtol``,
        ``s_i = max(|K_i|, 1e-3 max|K|)`` (the relative change of J per
        relative change of a gain).  The search itself goes on as far as the
        precision of J allows.
    max_iter : int
        BFGS iterations in all.
    max_restarts : int
        Fresh BFGS runs from where the last one stopped short.
    newton : int
        Newton steps after BFGS (0: none), on a Hessian from central
        differences of the analytic gradient (2 evaluations per free gain),
        each step halved until J decreases (or, within J's rounding, the
        gradient halves).  For ill-conditioned indices
        (the half car's nearly decoupled cross gains), where BFGS stalls
        along flat directions well short of the minimum.

    Returns
    -------
    Search

    Raises
    ------
    ValueError
        If K0 does not stabilise the closed loop.
    """
    K0 = np.atleast_2d(np.asarray(K0, dtype=float))
    free = np.ones(K0.shape, dtype=bool) if free is None else np.broadcast_to(np.asarray(free, dtype=bool), K0.shape)
    if not free.any():
        raise ValueError("no free gains to search")

    def full(k):
        K = K0.copy()
        K[free] = k
        return K

    k = K0[free]
    J, _, eig = index(K0)
    if not np.isfinite(J):
        raise ValueError(f"start gains do not stabilise the closed loop "
                         f"(eigenvalue {eig[np.argmax(eig.real)]:.4g}); give stabilising start gains")
    iterations = 0
    for _ in range(max_restarts + 1):
        # BFGS stops early when a line search fails (e.g. on unstable trial
        # points far from the start) or when a gain starts near zero; a
        # fresh, rescaled run from where it stopped carries on.
        k, nit = _bfgs(lambda kk: index(full(kk)), free, k, J, gtol, max_iter - iterations)
        iterations += nit
        J_run, grad, eig = index(full(k))
        g = grad[free]
        s = np.maximum(np.abs(k), 1e-3 * np.max(np.abs(k)))
        converged = bool(np.max(np.abs(g * s)) <= gtol * J_run)
        stalled = J_run >= J * (1.0 - 1e-14)
        J = J_run
        if converged or stalled or iterations >= max_iter:
            break
    for _ in range(newton):
        if converged:
            break
        step = _newton_step(lambda kk: index(full(kk))[1][free], k, g)
        if step is None:
            break
        for _ in range(20):
            J_new, grad_new, eig_new = index(full(k - step))
            # Near the minimum J changes by less than its rounding (~1e-13
            # relative): there a step that shrinks the (analytic) gradient
            # without raising J beyond rounding is taken too.
            if J_new < J or (J_new <= J * (1.0 + 1e-12)
                             and np.linalg.norm(grad_new[free]) < 0.5 * np.linalg.norm(g)):
                break
            step = step / 2.0
        else:
            break
        k, J, grad, eig = k - step, J_new, grad_new, eig_new
        iterations += 1
        g = grad[free]
        s = np.maximum(np.abs(k), 1e-3 * np.max(np.abs(k)))
        converged = bool(np.max(np.abs(g * s)) <= gtol * J)
    return Search(K=full(k), J=J, grad=grad, grad_norm=float(np.linalg.norm(g)), iterations=iterations,
                  converged=converged, eigenvalues=eig)


def _newton_step(gradient, k, g):
    """Newton step ``H^-1 g`` with H from central differences of ``gradient`` at k.

    Directions of negative or zero curvature (far from a minimum) are
    replaced by a gradient step scaled by the largest curvature. None where
    the differences reach an unstable closed loop (k is at the stability edge).
    """
    s = np.maximum(np.abs(k), 1e-3 * np.max(np.abs(k)))
    H = np.empty((k.size, k.size))
    for i in range(k.size):
        e = np.zeros(k.size)
        e[i] = 1e-5 * s[i]
        H[:, i] = (gradient(k + e) - gradient(k - e)) / (2.0 * e[i])
    if not np.all(np.isfinite(H)):
        return None
    lam, U = np.linalg.eigh((H + H.T) / 2.0)
    lam = np.where(lam > 1e-12 * lam.max(), lam, lam.max())
    return U @ ((U.T @ g) / lam)


def _bfgs(index, free, k0, J0, gtol, max_iter):
    """One BFGS run from the stable free gains k0 (index J0); returns (k, iterations).

    The search runs on gains scaled by the start's magnitudes with J
    normalised by J0, so the gradient is dimensionless (relative change of
    J per relative change of each gain) and gtol means the same for any
    weights and units.  It goes on as far as the precision of J allows.
    """
    scale = np.maximum(np.abs(k0), 1e-3 * np.max(np.abs(k0)))

    def fun(z):
        # An unstable trial point has J = inf: the line search backs off
        # (and, if it cannot, BFGS stops at the last stable iterate).
        J, grad, _ = index(z * scale)
        return J / J0, grad[free] * scale / J0

    res = optimize.minimize(fun, k0 / scale, jac=True, method="BFGS",
                            options={"gtol": 1e-3 * gtol, "maxiter": max(max_iter, 1)})
    return res.x * scale, int(res.nit)
