"""The gain search of every limited-state and output-feedback design: a trust-region
Newton method that never leaves the set of stabilising gains.

Why this method.  The index of a fixed-structure law ``u = -K M x`` (thesis
4.30-4.34, or its exact-delay form in the frequency domain) is finite only on
the set of stabilising gains and grows without bound towards its edge, where a
closed-loop mode that the noise excites and the index sees becomes marginally
stable.  A descent method that starts inside, accepts only points that lower J
and refuses every unstable trial point therefore cannot leave: each sublevel set
of J is a compact part of the stabilising set (Toivonen and Makila's argument
for parametric LQ problems).  Of the classical solvers for this problem:

- BFGS with a Wolfe line search (what this project used before) treats an
  unstable trial point as a failed line search; where the start is far from the
  optimum it stops, restarts and takes a path that depends on the rounding of
  each step, so the result depended on the CPU's BLAS kernel;
- the Levine-Athans / Anderson-Moore fixed-point iteration converges only
  linearly, and slowly along the nearly flat directions of the half car's
  cross gains (J changes by ~1e-9 relative per 0.01 kN/m there);
- Newton's method with the Hessian of the analytic gradient converges
  quadratically, so the end point is fixed by the index itself (gradient zero)
  to the precision of the gradient, whatever path rounding took; in a trust
  region (the step the exact minimiser of the quadratic model within a radius,
  from the Hessian's eigenvalues, More and Sorensen) it is also globally
  convergent, handles negative curvature far from the optimum, and treats an
  unstable trial point as a step that failed: the radius shrinks and the iterate
  stays where it is.

So: trust-region Newton with the analytic Hessian (each index gives, beside
J and its gradient, the derivative of the gradient along any direction of the
gains: two more Lyapunov solves, or one more pass over the frequency grid, per
free gain).  Central differences of the gradient were tried first: where the
Hessian's condition number reaches 1e7 (the half car's flat directions), their
rounding turns its smallest eigenvalues negative and the search stalls.  The
step is taken on gains scaled by their current magnitudes, so the radius is a
relative change of the gains.  Converged means a minimum: the Hessian is
positive definite and the Newton step, the distance to the optimum to first
order, is below ``xtol`` relative to the gains.  Near the optimum J changes by
less than its rounding (~1e-13 relative); there a step is accepted when it
lowers the gradient instead.  Deterministic for given inputs up to
floating-point rounding, and the rounding does not move the end point beyond
``xtol``.

Where no stabilising minimum exists, the search stops with ``converged = False``
and the best stable point, its gradient, its closed-loop spectral abscissa and how
far the gains grew, for the caller to report (``Search.failure``): either the
index keeps falling as the gains grow without bound (weighted far toward road
holding), or it falls toward the edge of the stabilising set because the mode
that reaches the edge is one the noise does not excite (a Pade model's single
delayed noise), so J stays finite there and every further step is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from orchestrator.analysis import linear

__all__ = ["IndexValue", "Search", "stable_search", "refuse_unstable"]

#: Predicted decreases below this (relative to J) are within J's rounding.
_ROUNDING = 1e-12
#: The largest Newton step (relative to the gains) accepted as a minimum where J's rounding stops the search.
_FLOOR = 1e-4


class IndexValue(NamedTuple):
    """An index of a gain matrix K at one K: what ``stable_search`` needs of it.

    ``J`` is ``inf`` (and ``grad`` NaN, ``curvature`` None) where ``u = -K y``
    does not stabilise the loop.  ``curvature(dK)`` is the derivative of the
    gradient along the direction dK, the Hessian times dK, for one direction of
    K's shape or a stack of them (d, *K.shape).
    """

    J: float
    grad: np.ndarray
    eigenvalues: np.ndarray
    curvature: Callable[[np.ndarray], np.ndarray] | None


def refuse_unstable(A_cl: np.ndarray, shape: tuple) -> tuple[np.ndarray, IndexValue | None]:
    """The closed-loop eigenvalues, and the value every index takes where ``u = -K y`` does
    not stabilise the loop (``linear.unstable``; ``J = inf``, no gradient, no curvature), or
    None where it does. ``shape`` is K's."""
    if not np.all(np.isfinite(A_cl)):                # a trial step of a search can overflow
        eig = np.full(A_cl.shape[0], np.nan)
    else:
        eig = np.linalg.eigvals(A_cl)
        if not linear.unstable(np.max(eig.real)):
            return eig, None
    return eig, IndexValue(np.inf, np.full(shape, np.nan), eig, None)


@dataclass(frozen=True)
class Search:
    """Result of ``stable_search``.

    Attributes
    ----------
    K : ndarray (m, nm)
        Gains at the end of the search (held gains as given).
    J : float
        Index there (finite: every accepted point stabilises the loop).
    grad : ndarray (m, nm)
        dJ/dK there (held gains included; they are not searched).
    grad_norm : float
        2-norm of the gradient over the free gains.
    iterations : int
        Accepted trust-region steps.
    converged : bool
        The Hessian is positive definite and the Newton step is below ``xtol``
        (or, where J's rounding stops the search, below 1e-4: ``step`` says).
    eigenvalues : ndarray
        Closed-loop eigenvalues from the index function.
    step : float
        The last Newton step, max over free gains of ``|dK_i| / s_i`` (``s`` the
        gains' scale): how far the end point may be from the optimum (inf where
        the Hessian is not positive definite).
    growth : float
        ``max|K| / max|K0|``: gains that keep growing point to an infimum at
        infinite gains.
    edge : bool
        The search ended refusing an unstable trial point: J falls toward the
        edge of the stabilising set.
    """

    K: np.ndarray
    J: float
    grad: np.ndarray
    grad_norm: float
    iterations: int
    converged: bool
    eigenvalues: np.ndarray
    step: float
    growth: float
    edge: bool

    @property
    def spectral_abscissa(self) -> float:
        """Largest real part of the closed-loop eigenvalues, 1/s (negative: stable)."""
        return float(np.max(self.eigenvalues.real))

    @property
    def failure(self) -> str:
        """Why no stabilising optimum was found, with the evidence; ``""`` when converged."""
        if self.converged:
            return ""
        abscissa = self.spectral_abscissa
        # at the edge: a trial point there was unstable, or a mode is a millionth of the
        # spectrum's typical size from the imaginary axis
        if self.edge or abscissa > -1e-6 * np.median(np.abs(self.eigenvalues)):
            trend = "J falls toward the edge of the stabilising set, where every further step is refused"
        elif self.growth > 10.0:
            trend = "J falls as the gains grow without bound"
        elif not np.isfinite(self.step):
            trend = "the Hessian is not positive definite there"
        else:
            trend = f"J is nearly flat along a direction of the gains (Newton step {self.step:.2g} of them)"
        return (f"no stabilising optimum found in {self.iterations} steps: best stable J = {self.J:.8g}, "
                f"|dJ/dK| = {self.grad_norm:.3g}, spectral abscissa {abscissa:.4g} 1/s, gains {self.growth:.3g} "
                f"times the start's; {trend}")


def stable_search(index, K0, free=None, xtol=1e-7, max_iter=100) -> Search:
    """Minimise an index of a gain matrix over its free gains, inside the stabilising set.

    Parameters
    ----------
    index : callable
        ``index(K) -> IndexValue`` for a gain matrix K of K0's shape; an
        unstable K (``J = inf``) is never accepted.
    K0 : array_like (m, nm)
        Stabilising start gains.
    free : array_like of bool (m, nm), optional
        Gains to search; the others are held at their K0 values (e.g. 0).
        Default all.
    xtol : float
        Converged when the Newton step is below ``xtol`` relative to each gain's
        scale ``s_i = max(|K_i|, 1e-3 max|K|)``.
    max_iter : int
        Trust-region iterations (accepted or not) in all.

    Returns
    -------
    Search

    Raises
    ------
    ValueError
        If K0 does not stabilise the closed loop, or no gain is free.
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
    at = index(K0)
    if not np.isfinite(at.J):
        eig = at.eigenvalues
        raise ValueError(f"start gains {K0.ravel()} do not stabilise the closed loop "
                         f"(eigenvalue {eig[np.argmax(eig.real)]:.4g}); give stabilising start gains")
    radius, iterations, accepted, unstable_trial = 1.0, 0, 0, False
    model = _Quadratic(at, free, k)
    while iterations < max_iter and model.newton > xtol and radius > 1e-15:
        iterations += 1
        p, predicted = model.step(radius)
        trial = index(full(k + p * model.scale))
        unstable_trial = not np.isfinite(trial.J)
        if unstable_trial:
            radius = 0.25 * np.linalg.norm(p)          # an unstable trial point: stay, shrink
            continue
        if predicted <= _ROUNDING * at.J:
            # Within J's rounding: J cannot tell the step, the gradient can.
            take = (trial.J <= at.J * (1.0 + _ROUNDING)
                    and np.linalg.norm(trial.grad[free] * model.scale) < np.linalg.norm(model.g))
            ratio = 1.0 if take else 0.0
        else:
            ratio = (at.J - trial.J) / predicted
            take = ratio > 1e-4
        length = np.linalg.norm(p)
        if ratio < 0.25:
            radius = 0.25 * length
        elif ratio > 0.75 and length >= 0.99 * radius:
            radius = 2.0 * radius
        if take:
            k, at = k + p * model.scale, trial
            accepted += 1
            model = _Quadratic(at, free, k)
    newton = model.newton
    # Where J is ill-conditioned (a stiff closed loop) its rounding can stop the search
    # short of xtol at a minimum: every stable step is refused, the Hessian is positive
    # definite and the Newton step small. That is a minimum, known to `step`.
    at_floor = radius <= 1e-15 and not unstable_trial and newton <= _FLOOR
    return Search(K=full(k), J=float(at.J), grad=at.grad, grad_norm=float(np.linalg.norm(at.grad[free])),
                  iterations=accepted, converged=newton <= xtol or at_floor, eigenvalues=at.eigenvalues,
                  step=newton, growth=float(np.max(np.abs(k)) / max(np.max(np.abs(K0[free])), np.finfo(float).tiny)),
                  edge=unstable_trial)


class _Quadratic:
    """The quadratic model of J at the free gains k, in gains scaled by their magnitudes.

    ``g`` and the Hessian's eigen-decomposition ``lam``, ``U`` are with respect
    to ``z = k / scale``.
    """

    def __init__(self, at: IndexValue, free: np.ndarray, k: np.ndarray):
        self.scale = np.maximum(np.abs(k), 1e-3 * np.max(np.abs(k))) if np.any(k) else np.ones_like(k)
        self.g = at.grad[free] * self.scale
        directions = np.zeros((k.size, *free.shape))
        directions[(np.arange(k.size), *np.nonzero(free))] = self.scale    # one free gain each
        H = at.curvature(directions)[:, free] * self.scale                 # row i: H e_i
        self.lam, self.U = np.linalg.eigh((H + H.T) / 2.0)
        # max-norm of the Newton step -H^-1 g (inf where H is not positive definite)
        self.newton = (float(np.max(np.abs(self.U @ ((self.U.T @ self.g) / self.lam)))) if self.lam.min() > 0
                       else float("inf"))

    def step(self, radius: float) -> tuple[np.ndarray, float]:
        """The minimiser of ``g^T p + p^T H p / 2`` over ``|p| <= radius``, and its predicted decrease.

        The step is ``-(H + mu I)^-1 g`` with mu >= 0 the smallest value that
        makes ``H + mu I`` positive semi-definite and the step fit the radius
        (the secular equation, solved by bisection on mu); in the "hard case"
        (g orthogonal to the lowest eigenvector) a move along that eigenvector
        fills the radius.
        """
        lam, c = self.lam, self.U.T @ self.g

        def step(mu):
            return -(c / (lam + mu))

        low = max(0.0, -lam.min())
        if lam.min() > 0 and np.linalg.norm(step(0.0)) <= radius:
            q = step(0.0)
        else:
            tiny = max(abs(low), 1.0) * 1e-14
            if np.linalg.norm(step(low + tiny)) <= radius:        # the hard case
                q = step(low + tiny)
                q[np.argmin(lam)] += np.sqrt(max(radius**2 - np.dot(q, q), 0.0))
            else:
                a, b = low + tiny, low + np.linalg.norm(c) / radius + abs(lam).max()
                for _ in range(200):                               # |step(mu)| falls as mu rises
                    mid = (a + b) / 2.0
                    if np.linalg.norm(step(mid)) > radius:
                        a = mid
                    else:
                        b = mid
                    if b - a <= 1e-12 * b:
                        break
                q = step(b)
        predicted = -(c @ q + 0.5 * q @ (lam * q))
        return self.U @ q, float(predicted)
