"""Design models and limited-state laws of the half car (thesis chapter 7).

Thesis units throughout (tonne, kN, m, s): gains in kN/m and kNs/m.  The
equations of motion are those of ``orchestrator.analysis.half_car`` (which is
unit-agnostic), taken here with Table 7.1 in thesis units.

States, in the thesis's order (7.23-7.30, 7.44-7.47):

``x1..x8``   z1, z2, z3, z4, z1', z2', z3', z4' (front wheel, front body,
             rear wheel, rear body, then their velocities)
``xu``       front and rear damper force (semi-active only, ``Tu xu' + xu = u``, 7.24)
``x0``       front and rear road (filtered white noise, ``x0' = f_w x0 + w``, 7.26-7.27)
``eta``      Pade delay states (correlated models only, 7.38)

(Eq 7.31 prints the road before the damper forces; the order has no effect.)

Road models:

``"uncorrelated"``  independent white noises at the front and the rear (7.26)
``"pade"``          one white noise ``v_f``; the rear noise is ``v_f`` through a
                    Pade delay of ``tau = l / V`` (7.34-7.43), standard [N/N]
                    or the thesis's set of 7.37 (``orchestrator.analysis.pade``)
``"exact"``         the rear road exactly delayed: no delay states; the index
                    is an integral over frequency (``exact_delay_index``)

The law is ``u = -K y`` with ``y = M x = [z1 - z2, z3 - z4, z1', z2', z3', z4']``
(7.32-7.33), K 2x6 (rows front, rear force).  The index is

    J = E[ y_p^T Q y_p + rho u^T u ],  y_p = D x   (4.13)

with ``y_p`` = [front tyre deflection, front suspension deflection, rear tyre,
rear suspension] (7.29) for the active car, and [front tyre, front
suspension, front body acceleration, rear tyre, rear suspension, rear body
acceleration] (7.31) for the semi-active one.

Long because the design model, its two indices (the Lyapunov one on Pade or
uncorrelated states, the exact-delay frequency integral) and the searches on
them share the state order and the weights, and change together.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from orchestrator.analysis import half_car as hc
from orchestrator.analysis import pade
from orchestrator.analysis.criteria import Criteria
from orchestrator.control import design as _design
from orchestrator.control import models as _models
from orchestrator.control.search import IndexValue, refuse_unstable, stable_search

__all__ = [
    "VEHICLE", "SYSTEMS", "ROADS", "MEASURED", "FRONT_ON_REAR", "HalfCarModel", "HalfCarDesign", "Evaluation",
    "design_model", "weights", "performance_index", "limited_state", "decoupled_start", "exact_delay_index",
    "exact_delay_design", "default_starts", "evaluate", "closed_loop_model",
]

#: Table 7.1 in thesis units: t, t m^2, kN/m, m (Ksf, Ksr for the semi-active car only).
VEHICLE = dict(mb=0.690, ib=1.222, mwf=0.0405, mwr=0.0454, ktf=192.0, ktr=192.0, ksf=17.0, ksr=22.0,
               a=1.25, b=1.51)

SYSTEMS = ("active", "semi_active")
ROADS = ("uncorrelated", "pade", "exact")

#: Measured signals, the columns of K (7.32-7.33), as in ``half_car.CONTROLLER_SIGNALS``.
MEASURED = tuple(hc.CONTROLLER_SIGNALS)

#: Gains held at zero in 7.49 and 7.51: the front force on the rear measurements.
FRONT_ON_REAR = np.array([[False, True, False, False, True, True],
                          [False, False, False, False, False, False]])


@dataclass(frozen=True)
class HalfCarModel:
    """``x' = A x + B u + Bw w`` of a half car in thesis units.

    Attributes
    ----------
    A : ndarray (n, n)
    B : ndarray (n, 2)
        Front and rear force demand u, kN.
    Bw : ndarray (n, 2) or (n, 1)
        White noise: front and rear (uncorrelated) or front only (pade, exact).
    D : ndarray (4 or 6, n)
        Performance outputs (7.29 or 7.31).
    M : ndarray (6, n)
        Measurements (7.32-7.33).
    states : tuple of str
    system : {"active", "semi_active"}
    road : {"uncorrelated", "pade", "exact"}
    V : float
        Speed, m/s.
    alpha : float
        Road filter coefficient, cycles/m.
    f_w : float
        Road-filter pole ``-2 pi V alpha``, 1/s.
    tau : float
        Wheelbase delay ``l / V``, s.
    approximation : (str, int) or None
        Pade kind and order (pade road only).
    Bw_rear : ndarray (n,) or None
        Exact road only: the column the delayed noise enters by (the rear
        road filter); ``Bw`` is then the front column.
    vehicle : dict
        The vehicle data used (``VEHICLE`` with any overrides), thesis units.
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    D: np.ndarray
    M: np.ndarray
    states: tuple
    system: str
    road: str
    V: float
    alpha: float
    f_w: float
    tau: float
    approximation: tuple | None = None
    Bw_rear: np.ndarray | None = None
    vehicle: dict = field(default_factory=lambda: dict(VEHICLE))


@dataclass(frozen=True)
class HalfCarDesign:
    """A designed 2x6 law ``u = -K y`` (thesis units).

    Attributes
    ----------
    K : ndarray (2, 6)
        Rows front, rear force; columns ``MEASURED``; kN/m and kNs/m.
    J : float
        The index minimised (that of the design model's road: uncorrelated,
        Pade or exact), at the given noise intensity.
    grad_norm : float
        2-norm of dJ/dK over the free gains.
    iterations : int
    converged : bool
    eigenvalues : ndarray
        Closed-loop eigenvalues of the design model, 1/s.
    system, road : str
    approximation : (str, int) or None
    q : ndarray
        Weights of the performance outputs, in the order of ``D``.
    rho : float
    held : ndarray of bool (2, 6)
        Gains held at zero.
    failure : str
        Why no stabilising optimum was found, with the evidence (``""`` when converged).
    """

    K: np.ndarray
    J: float
    grad_norm: float
    iterations: int
    converged: bool
    eigenvalues: np.ndarray
    system: str
    road: str
    approximation: tuple | None
    q: np.ndarray
    rho: float
    held: np.ndarray
    failure: str = ""

    @property
    def parameters(self):
        """Controller FMU parameters (SI), ``half_car.controller_parameters(K)``."""
        return hc.controller_parameters(self.K)


class Evaluation(NamedTuple):
    """A law evaluated with the exactly delayed rear road."""

    J_exact: float
    front: Criteria
    rear: Criteria


def design_model(system="active", road="uncorrelated", V=20.0, alpha=0.005, order=4, approximation="standard",
                 Tu=0.001, vehicle=None):
    """Half-car design model (7.23-7.47) in thesis units.

    Parameters
    ----------
    system : {"active", "semi_active"}
        Fully active (7.15-7.17, no passive elements) or the continuously
        variable damper with its spring, the damper force a state through
        ``Tu xu' + xu = u`` (7.24-7.25).
    road : {"uncorrelated", "pade", "exact"}
        See the module docstring.
    V : float
        Speed, m/s.
    alpha : float
        Road filter coefficient, cycles/m (``f_w = -2 pi V alpha``).
    order, approximation
        The Pade delay (pade road): order N and ``"standard"`` or ``"thesis"``.
    Tu : float
        Damper-force time constant, s (semi-active; the thesis uses 0.001).
    vehicle : dict, optional
        Overrides of ``VEHICLE`` (thesis units).

    Returns
    -------
    HalfCarModel
    """
    if system not in SYSTEMS:
        raise ValueError(f"system must be one of {', '.join(SYSTEMS)}, not {system!r}")
    if road not in ROADS:
        raise ValueError(f"road must be one of {', '.join(ROADS)}, not {road!r}")
    veh = {**VEHICLE, **(vehicle or {})}
    semi = system == "semi_active"
    springs = dict(ksf=veh["ksf"], ksr=veh["ksr"]) if semi else dict(ksf=0.0, ksr=0.0)
    car = hc.half_car_active(mb=veh["mb"], ib=veh["ib"], mwf=veh["mwf"], mwr=veh["mwr"], ktf=veh["ktf"],
                             ktr=veh["ktr"], a=veh["a"], b=veh["b"], **springs)
    cols = {name: car.input_index(name) for name in car.inputs}
    f_w = _models.road_pole(V, alpha)
    tau = hc.wheelbase_delay(V, veh["a"] + veh["b"])

    n_u = 2 if semi else 0
    i_u, i_0 = 8, 8 + n_u                      # first damper-force state, first road state
    n = i_0 + 2
    A = np.zeros((n, n))
    A[:8, :8] = car.A
    forces = car.B[:, [cols["front_force"], cols["rear_force"]]]
    A[:8, i_0] = car.B[:, cols["front_road_displacement"]]
    A[:8, i_0 + 1] = car.B[:, cols["rear_road_displacement"]]
    A[i_0:, i_0:] = f_w * np.eye(2)
    B = np.zeros((n, 2))
    if semi:
        A[:8, i_u:i_u + 2] = forces
        A[i_u:i_u + 2, i_u:i_u + 2] = -np.eye(2) / Tu
        B[i_u:i_u + 2] = np.eye(2) / Tu
    else:
        B[:8] = forces
    states = hc.STATES + (("front_damper_force", "rear_damper_force") if semi else ()) + (
        "front_road", "rear_road")

    e = np.eye(n)
    tyre_f, tyre_r = e[i_0] - e[0], e[i_0 + 1] - e[2]
    susp_f, susp_r = e[0] - e[1], e[2] - e[3]
    if semi:
        def body(end):
            r = np.zeros(n)
            i = car.output_index(f"{end}_body_acceleration")
            r[:8] = car.C[i]
            r[i_u:i_u + 2] = car.D[i, [cols["front_force"], cols["rear_force"]]]
            return r
        D = np.array([tyre_f, susp_f, body("front"), tyre_r, susp_r, body("rear")])     # (7.31)
    else:
        D = np.array([tyre_f, susp_f, tyre_r, susp_r])                                # (7.29)
    M = np.array([susp_f, susp_r, e[4], e[5], e[6], e[7]])                            # (7.32-7.33)

    Bw = np.zeros((n, 2))
    Bw[i_0, 0] = Bw[i_0 + 1, 1] = 1.0
    if road == "uncorrelated":
        return HalfCarModel(A=A, B=B, Bw=Bw, D=D, M=M, states=states, system=system, road=road, V=V,
                            alpha=alpha, f_w=f_w, tau=tau, vehicle=veh)
    if road == "exact":
        return HalfCarModel(A=A, B=B, Bw=Bw[:, :1], D=D, M=M, states=states, system=system, road=road, V=V,
                            alpha=alpha, f_w=f_w, tau=tau, Bw_rear=Bw[:, 1], vehicle=veh)
    # Pade: v_r = C_p eta + D_p v_f, eta' = A_p eta + B_p v_f (7.38-7.39, 7.43-7.45).
    p = pade.realisation(order, tau, approximation)
    N = p.A.shape[0]
    Ad = np.zeros((n + N, n + N))
    Ad[:n, :n] = A
    Ad[i_0 + 1, n:] = p.C[0]
    Ad[n:, n:] = p.A
    Bw_d = np.zeros((n + N, 1))
    Bw_d[i_0, 0] = 1.0
    Bw_d[i_0 + 1, 0] = p.D[0, 0]
    Bw_d[n:, 0] = p.B[:, 0]
    pad = np.zeros((D.shape[0], N))
    return HalfCarModel(A=Ad, B=np.vstack([B, np.zeros((N, 2))]), Bw=Bw_d, D=np.hstack([D, pad]),
                        M=np.hstack([M, np.zeros((6, N))]), states=states + p.states, system=system, road=road,
                        V=V, alpha=alpha, f_w=f_w, tau=tau, approximation=(approximation, int(order)), vehicle=veh)


def weights(model, q_tyre=4700.0, q_suspension=300.0, q_body=0.0, q=None):
    """Weights of the performance outputs, in the order of ``model.D``.

    Parameters
    ----------
    model : HalfCarModel
    q_tyre, q_suspension : float
        Tyre and suspension deflection weights, the same front and rear
        (the thesis's q1 = q3 and q2 = q4 of 7.48-7.49, or q1 = q4, q2 = q5 of 7.50).
    q_body : float
        Body acceleration weight (semi-active only: q3 = q6 of 7.50).
    q : array_like, optional
        All the weights in the order of D, overriding the others.

    Returns
    -------
    ndarray (4,) or (6,)
    """
    if q is not None:
        q = np.asarray(q, dtype=float).ravel()
        if q.size != model.D.shape[0]:
            raise ValueError(f"q needs {model.D.shape[0]} weights (the rows of D), got {q.size}")
        return q
    if model.system == "semi_active":
        return np.array([q_tyre, q_suspension, q_body] * 2, dtype=float)
    if q_body != 0.0:
        raise ValueError("q_body weights body acceleration, an output of the semi-active design model only")
    return np.array([q_tyre, q_suspension] * 2, dtype=float)


def _lyapunov_index(model, q, rho, intensity):
    """``K -> IndexValue`` of a model with noise states (uncorrelated or Pade road)."""
    if model.road == "exact":
        raise ValueError("the exact-delay road has no state-space index: use exact_delay_index")
    Qx = model.D.T @ np.diag(q) @ model.D
    R = float(rho) * np.eye(2)
    W = float(intensity) * model.Bw @ model.Bw.T
    return lambda K: _design.quadratic_index(model.A, model.B, W, Qx, R, model.M, np.asarray(K, dtype=float))


def performance_index(model, K, q_tyre=4700.0, q_suspension=300.0, q_body=0.0, rho=1.0, q=None, intensity=1.0):
    """J and dJ/dK (4.33-4.34) of ``u = -K M x`` on a design model.

    Parameters
    ----------
    model : HalfCarModel
        Uncorrelated, Pade or exact road (the last by ``exact_delay_index``).
    K : array_like (2, 6)
        Gains, thesis units.
    q_tyre, q_suspension, q_body, q
        As for ``weights``.
    rho : float
        Weight on the force demands (per kN^2).
    intensity : float
        White-noise intensity of each road noise, m^2/s.

    Returns
    -------
    J : float
        ``inf`` when the closed loop is unstable.
    grad : ndarray (2, 6)
    """
    q = weights(model, q_tyre, q_suspension, q_body, q)
    if model.road == "exact":
        at = exact_delay_index(model, K, q=q, rho=rho, intensity=intensity)
    else:
        at = _lyapunov_index(model, q, rho, intensity)(np.asarray(K, dtype=float))
    return at.J, at.grad


# --- the exact delay, in the frequency domain ---------------------------------

@functools.lru_cache(maxsize=16)
def _omega_quadrature(tau, w_low=0.1, w_high=2.0 * np.pi * 300.0, per_decade=40, order=8):
    """Nodes and weights on w in (0, inf), rad/s.

    Gauss-Legendre on [0, w_low], on log-spaced panels from w_low to
    w_high refined to at most a quarter of the delay's period 2 pi / tau
    below 50 Hz, and on ``w = w_high / t``, t in (0, 1], for the tail (the
    tyre-deflection spectrum falls as 1/w^2, its mapped integrand is smooth).
    """
    x, g = np.polynomial.legendre.leggauss(order)

    def panels(edges):
        edges = np.asarray(edges, dtype=float)
        mid, half = (edges[1:] + edges[:-1]) / 2, (edges[1:] - edges[:-1]) / 2
        return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * g).ravel()

    k = int(np.ceil(per_decade * np.log10(w_high / w_low)))
    edges = np.geomspace(w_low, w_high, k + 1)
    w_lin = min(2.0 * np.pi * 50.0, w_high)
    edges = np.unique(np.concatenate([edges, np.arange(w_low, w_lin, np.pi / (2.0 * tau))]))
    w0, g0 = panels(np.linspace(0.0, w_low, 3))
    w1, g1 = panels(edges)
    t, gt = panels([0.0, 0.05, 0.2, 0.5, 1.0])
    return (np.concatenate([w0, w1, w_high / t]),
            np.concatenate([g0, g1, gt * w_high / t ** 2]))


class _Resolvent:
    """``(jw I - A)^-1`` and ``(jw I - A)^-H`` applied at every quadrature node w to a
    stack of vectors (one row per node, any leading dimensions): in modal form,
    O(n^2) per node, unless A is nearly defective; then by a solve per node."""

    def __init__(self, A, w):
        self.A, self.w = A, w
        lam, V = np.linalg.eig(A)
        self.modal = np.linalg.cond(V) < 1e6
        if self.modal:
            self.lam, self.V, self.V_inv = lam, V, np.linalg.inv(V)

    def solve(self, Z):
        if self.modal:
            return ((Z @ self.V_inv.T) / (1j * self.w[:, None] - self.lam)) @ self.V.T
        I = np.eye(self.A.shape[0])
        return np.linalg.solve(1j * self.w[:, None, None] * I - self.A, Z[..., None])[..., 0]

    def solve_adjoint(self, Z):
        if self.modal:
            return ((Z @ self.V) / (-1j * self.w[:, None] - self.lam)) @ self.V_inv
        I = np.eye(self.A.shape[0])
        return np.linalg.solve(-1j * self.w[:, None, None] * I - self.A.T, Z[..., None])[..., 0]


def exact_delay_index(model, K, q=None, rho=1.0, intensity=1.0, q_tyre=4700.0, q_suspension=300.0,
                      q_body=0.0) -> IndexValue:
    """The index with the rear road exactly delayed, its gradient and its Hessian.

    ``J = (intensity / pi) int_0^inf X^H Q_cl X dw`` with
    ``X = (jw I - A_cl)^-1 (b_f + e^(-j w tau) b_r)`` the closed-loop
    response to the front white noise (b_f, b_r the front and rear road
    filters' input columns), ``Q_cl = D^T Q D + rho M^T K^T K M``.  The
    gradient is the frequency-domain form of 4.34:
    ``dJ/dK = (2 intensity / pi) int_0^inf Re[rho K M X X^H M^T - B^T Y X^H M^T] dw``,
    ``Y = (jw I - A_cl)^-H Q_cl X``; its derivative along dK follows from
    ``dX = (jw I - A_cl)^-1 dA X`` and ``dY = (jw I - A_cl)^-H (dA^T Y + dQ X + Q_cl dX)``,
    ``dA = -B dK M``.

    Parameters
    ----------
    model : HalfCarModel
        Any road (an uncorrelated model's noise columns are used as b_f, b_r;
        a Pade model is refused).
    K : array_like (2, 6)
    q : array_like, optional
        Weights in the order of D; default from q_tyre, q_suspension, q_body.
    rho, intensity
        As for ``performance_index``.

    Returns
    -------
    IndexValue
        ``J`` is ``inf`` if the closed loop is unstable.
    """
    if model.road == "pade":
        raise ValueError("a Pade model has its own delay: build the model with road='exact' or 'uncorrelated'")
    b_f = model.Bw[:, 0]
    b_r = model.Bw_rear if model.road == "exact" else model.Bw[:, 1]
    q = weights(model, q_tyre, q_suspension, q_body, q)
    K = np.asarray(K, dtype=float)
    Md, B = model.M, model.B
    A_cl = model.A - B @ K @ Md
    eig, refused = refuse_unstable(A_cl, K.shape)
    if refused is not None:
        return refused
    Q_cl = model.D.T @ np.diag(q) @ model.D + rho * Md.T @ K.T @ K @ Md
    w, g = _omega_quadrature(model.tau)
    scale = 2.0 * intensity / np.pi
    resolvent = _Resolvent(A_cl, w)
    X = resolvent.solve(b_f[None, :] + np.exp(-1j * w * model.tau)[:, None] * b_r[None, :])   # (k, n)
    QX = X @ Q_cl                                    # Q_cl symmetric: the rows of Q_cl X
    Y = resolvent.solve_adjoint(QX)
    J = float(scale / 2.0 * (g @ np.sum(X.conj() * QX, axis=1).real))
    MX = X @ Md.T                                    # (k, 6)
    gMX = g[:, None] * MX.conj()
    YB = Y @ B
    XX = (MX.T @ gMX).real                           # int Re(M X X^H M^T)
    BYX = (YB.T @ gMX).real                          # int Re(B^T Y X^H M^T)
    grad = scale * (rho * K @ XX - BYX)

    def curvature(dK):
        # dA = -B dK M has rank 2: its products with X and Y go through M X and B^T Y.
        dK = np.asarray(dK, dtype=float)
        dX = resolvent.solve(-MX @ np.swapaxes(B @ dK, -1, -2))
        dY = resolvent.solve_adjoint(-YB @ (dK @ Md) + rho * MX @ (np.swapaxes(dK, -1, -2) @ K + K.T @ dK) @ Md
                                     + dX @ Q_cl)
        MdX = dX @ Md.T
        gMdX = g[:, None] * MdX.conj()
        dXX = (np.swapaxes(MdX, -1, -2) @ gMX + MX.T @ gMdX).real
        dBYX = (np.swapaxes(dY @ B, -1, -2) @ gMX + YB.T @ gMdX).real
        return scale * (rho * (dK @ XX + K @ dXX) - dBYX)

    return IndexValue(J, grad, eig, curvature)


# --- designs ------------------------------------------------------------------

def decoupled_start(system="active", q_tyre=4700.0, q_suspension=300.0, q_body=0.0, rho=1.0, V=20.0,
                    alpha=0.005, vehicle=None):
    """Start gains from two quarter cars (the thesis's initial guess, section 7.3.2).

    With ``Ib ~ Mb a b`` the ends decouple: each is a quarter car of body
    mass ``Mb b / l`` (front) or ``Mb a / l`` (rear).  Their limited-state
    laws (``control.design.limited_state``, same weights) fill the
    diagonal blocks; the cross gains are zero.

    Returns
    -------
    ndarray (2, 6)
    """
    veh = {**VEHICLE, **(vehicle or {})}
    l = veh["a"] + veh["b"]
    K = np.zeros((2, 6))
    for row, (mb, mw, kt, ks, cols) in enumerate(((veh["mb"] * veh["b"] / l, veh["mwf"], veh["ktf"], veh["ksf"],
                                                   [0, 2, 3]),
                                                  (veh["mb"] * veh["a"] / l, veh["mwr"], veh["ktr"], veh["ksr"],
                                                   [1, 4, 5]))):
        if system == "semi_active":
            quarter = _models.semi_active_quarter_car(mb=mb, mw=mw, kt=kt, ks=ks, V=V, alpha=alpha)
        else:
            quarter = _models.active_quarter_car(mb=mb, mw=mw, kt=kt, road="filtered", V=V, alpha=alpha)
        K[row, cols] = _design.limited_state(quarter, "limited", q1=q_tyre, q2=q_suspension, q3=q_body,
                                             rho=rho).gains
    return K


def _held(held):
    return np.zeros((2, 6), dtype=bool) if held is None else np.broadcast_to(np.asarray(held, dtype=bool), (2, 6))


def _search(index, model, K0, q, rho, held, xtol, max_iter):
    held = _held(held)
    K0 = np.where(held, 0.0, np.asarray(K0, dtype=float))
    res = stable_search(index, K0, free=~held, xtol=xtol, max_iter=max_iter)
    return HalfCarDesign(K=res.K, J=res.J, grad_norm=res.grad_norm, iterations=res.iterations,
                         converged=res.converged, eigenvalues=res.eigenvalues, system=model.system, road=model.road,
                         approximation=model.approximation, q=np.asarray(q), rho=float(rho), held=held.copy(),
                         failure=res.failure)


def limited_state(model, q_tyre=4700.0, q_suspension=300.0, q_body=0.0, rho=1.0, q=None, K0=None, held=None,
                  intensity=1.0, xtol=1e-7, max_iter=100):
    """Limited-state 2x6 law by gradient search (7.32-7.33 with 4.30-4.34).

    Parameters
    ----------
    model : HalfCarModel
        Uncorrelated or Pade road (for the exact delay see ``exact_delay_design``).
    q_tyre, q_suspension, q_body, q
        Weights, as for ``weights``.
    rho : float
        Weight on the force demands.
    K0 : array_like (2, 6), optional
        Start.  Default: ``decoupled_start`` for an uncorrelated road; for a
        Pade road the better of two starts (``default_starts``).
    held : array_like of bool (2, 6), optional
        Gains held at zero (e.g. ``FRONT_ON_REAR``, as in 7.49 and 7.51).
    intensity : float
        White-noise intensity, only scales J.
    xtol, max_iter
        As for ``control.search.stable_search``.  The Newton criterion matters
        here: the cross gains of the nearly decoupled car lie along directions
        where J changes by ~1e-9 relative per 0.01 kN/m, so no test on J or on
        its gradient alone fixes their second decimal.

    Returns
    -------
    HalfCarDesign
    """
    qv = weights(model, q_tyre, q_suspension, q_body, q)
    return _best(_lyapunov_index(model, qv, rho, intensity), model, K0, qv, rho, held, xtol, max_iter)


def _best(index, model, K0, q, rho, held, xtol, max_iter):
    """The search from K0, or from each default start: the converged design of least J."""
    if K0 is not None:
        return _search(index, model, K0, q, rho, held, xtol, max_iter)
    designs = []
    for start in default_starts(model, q, rho, held):
        try:
            designs.append(_search(index, model, start, q, rho, held, xtol, max_iter))
        except ValueError:      # a Riccati start that does not stabilise the loop with the gains held
            continue
    return min(designs, key=lambda d: (not d.converged, d.J))


def default_starts(model, q, rho, held):
    """Where a design starts when no K0 is given.

    Uncorrelated road: the decoupled quarter cars (the thesis's start, section
    7.3.2).  Correlated road (Pade or exact): the index has several local minima
    at some weights (at q = 182 / 238 the exact-delay index has one at J = 179.59
    near the uncorrelated law and one at 174.00 with large rear gains on the front
    measurements), so two starts, each searched to its minimum: the uncorrelated
    design at the same weights (the thesis's route, no preview) and the Riccati
    law of the Pade model (order 10 for the exact delay) fitted to the
    measurements by least squares (with preview, as the quarter car's default).
    """
    q_tyre, q_suspension = q[0], q[1]
    q_body = q[2] if model.system == "semi_active" else 0.0
    if not (np.allclose(q[: q.size // 2], q[q.size // 2:])):
        raise ValueError("the default start assumes equal front and rear weights: give K0")
    K0 = decoupled_start(model.system, q_tyre, q_suspension, q_body, rho, V=model.V, alpha=model.alpha,
                         vehicle=model.vehicle)
    if model.road == "uncorrelated":
        return [K0]
    unc = design_model(model.system, "uncorrelated", V=model.V, alpha=model.alpha, vehicle=model.vehicle)
    pade_model = model if model.road == "pade" else design_model(model.system, "pade", V=model.V, alpha=model.alpha,
                                                                 order=10, vehicle=model.vehicle)
    K_full, _, _ = _design.lqr(pade_model.A, pade_model.B, pade_model.D.T @ np.diag(q) @ pade_model.D,
                               float(rho) * np.eye(2))
    return [limited_state(unc, q=q, rho=rho, K0=K0, held=held).K, K_full @ np.linalg.pinv(pade_model.M)]


def exact_delay_design(model=None, q_tyre=5000.0, q_suspension=400.0, q_body=0.0, rho=1.0, q=None, K0=None,
                       held=FRONT_ON_REAR, intensity=1.0, xtol=1e-7, max_iter=100, V=20.0, alpha=0.005):
    """A law optimised against the exact-delay index (no Pade states).

    ``control.search.stable_search`` on ``exact_delay_index`` with its analytic gradient.

    Parameters
    ----------
    model : HalfCarModel, optional
        Default: the active car, exact road, at V and alpha.
    q_tyre, q_suspension, q_body, q, rho
        Weights (default those of K_AC, 7.49).
    K0 : array_like (2, 6), optional
        Start; default the better of two starts (``default_starts``): the
        uncorrelated design at the same weights and the Pade-[10/10] Riccati law.
    held : array_like of bool (2, 6)
        Gains held at zero; default ``FRONT_ON_REAR`` as in 7.49.
    intensity, xtol, max_iter
        As for ``limited_state``.

    Returns
    -------
    HalfCarDesign
        ``J`` is the exact-delay index.
    """
    if model is None:
        model = design_model("active", "exact", V=V, alpha=alpha)
    if model.road == "pade":
        raise ValueError("give a model with road='exact' (or 'uncorrelated')")
    qv = weights(model, q_tyre, q_suspension, q_body, q)

    def index(K):
        return exact_delay_index(model, K, q=qv, rho=rho, intensity=intensity)

    return replace(_best(index, model, K0, qv, rho, held, xtol, max_iter), road="exact")


# --- evaluation -----------------------------------------------------------------

def closed_loop_model(K, system="active", vehicle=None):
    """The SI ``half_car`` model under the law K (thesis units), exact-delay rear road inputs.

    ``system="semi_active"`` puts the Table 7.1 springs in parallel: K are
    then damper-force gains (e.g. ``half_car.active_minus_spring`` of an
    active law, or a semi-active design).
    """
    veh = {**VEHICLE, **(vehicle or {})}
    springs = dict(ksf=veh["ksf"] * 1e3, ksr=veh["ksr"] * 1e3) if system == "semi_active" else {}
    car = hc.half_car_active(mb=veh["mb"] * 1e3, ib=veh["ib"] * 1e3, mwf=veh["mwf"] * 1e3, mwr=veh["mwr"] * 1e3,
                             ktf=veh["ktf"] * 1e3, ktr=veh["ktr"] * 1e3, a=veh["a"], b=veh["b"], **springs)
    return hc.close_loop(car, hc.controller_parameters(K))


def evaluate(K, road, V=20.0, system="active", q_tyre=4700.0, q_suspension=300.0, q_body=0.0, rho=1.0, q=None,
             alpha=0.005, vehicle=None, f_band=None, weighting="table2.2"):
    """A law with the exactly delayed rear road: J_exact and the front and rear criteria.

    Parameters
    ----------
    K : array_like (2, 6)
        Gains, thesis units (damper-force gains for ``system="semi_active"``).
    road : road_spectra PSD object
        For the criteria (e.g. ``SingleSlope(G=5e-6, p=2.5, n_co=0.005)``).
    V : float
        Speed, m/s.
    system : {"active", "semi_active"}
    q_tyre, q_suspension, q_body, rho, q
        Weights of the index (thesis units).
    alpha : float
        Filtered white-noise coefficient of the index's road, cycles/m.
    vehicle : dict, optional
        Overrides of ``VEHICLE``.
    f_band, weighting
        As for ``half_car.criteria`` (default band 0.15-15 Hz).

    Returns
    -------
    Evaluation
        ``J_exact`` (unit intensity) and ``front``, ``rear`` Criteria
        (ACC m/s^2, DTL kN, SWS m).
    """
    model = design_model(system, "exact", V=V, alpha=alpha, vehicle=vehicle)
    J = exact_delay_index(model, K, q=weights(model, q_tyre, q_suspension, q_body, q), rho=rho).J
    veh = model.vehicle
    kw = {} if f_band is None else dict(f_band=f_band)
    c = hc.criteria(closed_loop_model(K, system, vehicle), road, V, wheelbase=veh["a"] + veh["b"],
                    weighting=weighting, **kw)
    return Evaluation(J, c.front, c.rear)
