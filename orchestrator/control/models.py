"""Design models of chapter 4: the active quarter car with the road as a state.

Everything here is in the thesis's units: tonne, kN, m, s (so stiffness and
displacement gains are kN/m, damping and velocity gains kNs/m).  The FMU and
``orchestrator.analysis.linear`` work in SI; ``to_state_feedback`` and
``closed_loop_model`` convert at that boundary.

State order is the thesis's ``x_a = [x0, x1, x2, x3, x4]`` =
[road, wheel z1, body z2, wheel velocity z1', body velocity z2'] (x0 first,
as in its matrices S, D and M).  The active quarter car is

    Mw z1'' = Kt (x0 - z1) - u,    Mb z2'' = u                 (4.1-4.2)

and the road is white noise w shaped by ``x0' = f_w x0 + w`` with
``f_w = 0`` (integrated white noise, eq 4.5) or ``f_w = -2 pi V alpha``
(filtered white noise, eq 4.7).

Control laws ``u = -K_L M x_a`` are named by their measurement matrix:

``"limited"``   (4.28) x1 - x2, x3, x4               -> gains K2, K3, K4 (4.29)
``"thompson"``  (4.35) x1 - x0, x2 - x0, x3, x4      -> gains K1..K4 (4.24/4.25)
``"full"``      identity                              -> gains K0..K4 (4.36)

plus ``"suboptimal"`` (4.26): Thompson's gains K1..K4 with the body-to-wheel
displacement x2 - x1 measured in place of body-to-road x2 - x0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orchestrator.analysis import linear

__all__ = [
    "MB", "MW", "KT", "STATES", "PERFORMANCE_D", "MEASUREMENTS", "THOMPSON_S", "LAWS",
    "FMU_SIGNALS", "DesignModel", "road_pole", "active_quarter_car", "semi_active_quarter_car", "active_minus_spring",
    "measurement_matrix",
    "design_coordinates", "feedback_row", "to_state_feedback", "closed_loop_model",
]

#: Table 3.1 in thesis units: body and wheel mass (t), tyre stiffness (kN/m).
MB, MW, KT = 0.3175, 0.0454, 192.0

STATES = ("x0", "x1", "x2", "x3", "x4")

#: Performance outputs y = D x_a (4.13): tyre deflection x0 - x1, suspension deflection x1 - x2.
PERFORMANCE_D = np.array([[1.0, -1.0, 0.0, 0.0, 0.0],
                          [0.0, 1.0, -1.0, 0.0, 0.0]])

#: Measurement matrices by law name.
MEASUREMENTS = {
    "limited": np.array([[0.0, 1.0, -1.0, 0.0, 0.0],    # (4.28)
                         [0.0, 0.0, 0.0, 1.0, 0.0],
                         [0.0, 0.0, 0.0, 0.0, 1.0]]),
    "thompson": np.array([[-1.0, 1.0, 0.0, 0.0, 0.0],   # (4.35)
                          [-1.0, 0.0, 1.0, 0.0, 0.0],
                          [0.0, 0.0, 0.0, 1.0, 0.0],
                          [0.0, 0.0, 0.0, 0.0, 1.0]]),
    "full": np.eye(5),                                  # (4.36)
}

#: Thompson's transformation x_hat = S x_a = [x0, x1 - x0, x2 - x0, x3, x4] (4.19).
THOMPSON_S = np.array([[1.0, 0.0, 0.0, 0.0, 0.0],
                       [-1.0, 1.0, 0.0, 0.0, 0.0],
                       [-1.0, 0.0, 1.0, 0.0, 0.0],
                       [0.0, 0.0, 0.0, 1.0, 0.0],
                       [0.0, 0.0, 0.0, 0.0, 1.0]])

#: Names of each law's gains, in the thesis's notation.
LAWS = {
    "thompson": ("K1", "K2", "K3", "K4"),
    "suboptimal": ("K1", "K2", "K3", "K4"),
    "limited": ("K2", "K3", "K4"),
    "full": ("K0", "K1", "K2", "K3", "K4"),
}

#: StateFeedback FMU parameter -> the ``linear.quarter_car_active`` output it multiplies.
FMU_SIGNALS = {
    "K_deflection": "suspension_deflection",      # x1 - x2
    "K_body_road": "body_road_displacement",      # x2 - x0
    "K_road": "road_displacement",                # x0
    "K_wheel_velocity": "wheel_velocity",         # x3
    "K_body_velocity": "body_velocity",           # x4
}

_KILO = 1e3  # kN/m -> N/m and kNs/m -> N.s/m


@dataclass(frozen=True)
class DesignModel:
    """``x_a' = A x_a + B u + Bw w`` in thesis units (t, kN, m, s).

    Attributes
    ----------
    A : ndarray (5, 5)
    B : ndarray (5, 1)
        Actuator force u, kN.
    Bw : ndarray (5, 1)
        White-noise road input w, m/s.
    road : {"integrated", "filtered"}
    f_w : float
        Road-filter pole, 1/s (0 for integrated white noise).
    D : ndarray (ny, n)
        Performance outputs y = D x_a weighted by q1, q2 (, q3) in the index.
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    road: str
    f_w: float
    D: np.ndarray


def road_pole(V, alpha):
    """Pole of the filtered white-noise road, ``f_w = -2 pi V alpha`` (1/s).

    V in m/s, alpha in cycles/m (0.005 matches the cut-off n_co).
    """
    return -2.0 * np.pi * V * alpha


def active_quarter_car(mb=MB, mw=MW, kt=KT, road="filtered", V=20.0, alpha=0.005):
    """Augmented active quarter car (4.9-4.10), states ``[x0, x1, x2, x3, x4]``.

    Parameters
    ----------
    mb, mw : float
        Body and wheel mass, t.
    kt : float
        Tyre stiffness, kN/m.
    road : {"filtered", "integrated"}
        Filtered white noise (4.7) or integrated white noise (4.5).
    V : float
        Speed, m/s (filtered road only).
    alpha : float
        Filter coefficient, cycles/m (filtered road only).

    Returns
    -------
    DesignModel
    """
    if road == "filtered":
        f_w = road_pole(V, alpha)
    elif road == "integrated":
        f_w = 0.0
    else:
        raise ValueError(f"road must be 'filtered' or 'integrated', not {road!r}")
    A = np.zeros((5, 5))
    A[0, 0] = f_w
    A[1, 3] = A[2, 4] = 1.0
    A[3, 0], A[3, 1] = kt / mw, -kt / mw
    B = np.array([[0.0], [0.0], [0.0], [-1.0 / mw], [1.0 / mb]])
    Bw = np.array([[1.0], [0.0], [0.0], [0.0], [0.0]])
    return DesignModel(A=A, B=B, Bw=Bw, road=road, f_w=f_w, D=PERFORMANCE_D)


def semi_active_quarter_car(mb=MB, mw=MW, kt=KT, ks=22.0, Tu=0.001, V=20.0, alpha=0.005):
    """Design model of the continuously variable damper with its spring (5.4-5.10).

    States ``[x0, x1, x2, x3, x4, xu]``: the active car's plus the damper
    force xu, a state only through the design artefact ``Tu xu' + xu = u``
    (5.4) so that body acceleration ``(Ks (x1 - x2) + xu) / Mb`` (5.7) can be
    weighted. Performance outputs: tyre deflection, suspension deflection and
    body acceleration, weighted q1, q2, q3 (5.8). Filtered white-noise road.

    Parameters
    ----------
    mb, mw : float
        Body and wheel mass, t.
    kt, ks : float
        Tyre and spring stiffness, kN/m.
    Tu : float
        Time constant of the artefact (s); the thesis uses 0.001.
    V, alpha : float
        Speed (m/s) and road filter coefficient (cycles/m).
    """
    A = np.zeros((6, 6))
    A[0, 0] = road_pole(V, alpha)
    A[1, 3] = A[2, 4] = 1.0
    A[3, :] = [kt / mw, -(kt + ks) / mw, ks / mw, 0.0, 0.0, -1.0 / mw]
    A[4, :] = [0.0, ks / mb, -ks / mb, 0.0, 0.0, 1.0 / mb]
    A[5, 5] = -1.0 / Tu
    B = np.zeros((6, 1))
    B[5, 0] = 1.0 / Tu
    Bw = np.zeros((6, 1))
    Bw[0, 0] = 1.0
    D = np.array([[1.0, -1.0, 0.0, 0.0, 0.0, 0.0],
                  [0.0, 1.0, -1.0, 0.0, 0.0, 0.0],
                  A[4]])
    return DesignModel(A=A, B=B, Bw=Bw, road="filtered", f_w=A[0, 0], D=D)


def active_minus_spring(gains, ks=22.0):
    """Limited-state gains of the "fully active gains minus spring" method (5.11).

    The active law ``u = -[K2 (x1 - x2) + K3 x3 + K4 x4]``, designed without
    the spring, less the spring force ``Ks (x1 - x2)`` the parallel spring
    already gives: ``[K2 + Ks, K3, K4]`` (kN/m, kNs/m).
    """
    k2, k3, k4 = (float(k) for k in gains)
    return np.array([k2 + ks, k3, k4])


def measurement_matrix(M, n=5):
    """Measurement matrix by name (``"limited"``, ``"thompson"``, ``"full"``) or as given,
    for a model of n states (named sets measure x0..x4 only: zero columns beyond)."""
    if isinstance(M, str):
        try:
            named = MEASUREMENTS[M]
        except KeyError:
            raise ValueError(f"unknown measurement set {M!r}; use one of {', '.join(MEASUREMENTS)}") from None
        return np.hstack([named, np.zeros((named.shape[0], n - 5))])
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.shape[1] != n:
        raise ValueError(f"measurement matrix must have {n} columns, got shape {M.shape}")
    return M


@dataclass(frozen=True)
class DesignCoordinates:
    """The model in the coordinates the design is solved in, ``xd = T x_a``.

    For a filtered road these are the original states (T = I).  For an
    integrated road they are Thompson's x_hat1..x_hat4 (T = S without its
    first row): x_hat0 = x0 is a random walk that is neither controllable nor
    observable after the transformation, so it is dropped.
    """

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    D: np.ndarray
    T: np.ndarray

    def measurements(self, M):
        """``Md`` with ``M x_a = Md xd``; raises if M needs the dropped state."""
        M = measurement_matrix(M, self.T.shape[1])
        Md = M @ np.linalg.pinv(self.T)
        if not np.allclose(Md @ self.T, M, atol=1e-12):
            raise ValueError("the measurements depend on the absolute road height x0, which is unbounded "
                             "for integrated white noise; use a filtered road or relative displacements")
        return Md


def design_coordinates(model):
    """``DesignCoordinates`` for a ``DesignModel`` (Thompson's transformation if integrated)."""
    if model.road == "filtered":
        return DesignCoordinates(model.A, model.B, model.Bw, model.D, np.eye(model.A.shape[0]))
    if model.A.shape[0] != 5:
        raise ValueError("Thompson's transformation is defined for the five-state active car only")
    S, S_inv = THOMPSON_S, np.linalg.inv(THOMPSON_S)
    A, B, Bw, D = S @ model.A @ S_inv, S @ model.B, S @ model.Bw, model.D @ S_inv
    # x_hat0 drives nothing and nothing drives it (4.23): keep the lower partition.
    assert np.allclose(A[1:, 0], 0.0) and np.allclose(D[:, 0], 0.0)
    return DesignCoordinates(A[1:, 1:], B[1:], Bw[1:], D[:, 1:], S[1:])


def feedback_row(law, gains):
    """The law as ``u = -K_a x_a``: the row ``K_a`` (5,) in thesis units.

    Parameters
    ----------
    law : {"thompson", "suboptimal", "limited", "full"}
    gains : array_like
        The law's gains in the order of ``LAWS[law]`` (kN/m on displacements,
        kNs/m on velocities).
    """
    if law not in LAWS:
        raise ValueError(f"unknown law {law!r}; use one of {', '.join(LAWS)}")
    g = np.asarray(gains, dtype=float).ravel()
    if g.size != len(LAWS[law]):
        raise ValueError(f"law {law!r} has {len(LAWS[law])} gains {LAWS[law]}, got {g.size}")
    if law == "suboptimal":
        # (4.26) collapses to -[-K2 (x1 - x2) + K3 x3 + K4 x4]: K1 cancels.
        k1, k2, k3, k4 = g
        return np.array([0.0, -k2, k2, k3, k4])
    return g @ MEASUREMENTS[law]


def to_state_feedback(law, gains):
    """StateFeedback FMU parameters (SI) for a law and its thesis-unit gains.

    ``u = -(K_deflection (x1 - x2) + K_body_road (x2 - x0) + K_road x0
    + K_wheel_velocity x3 + K_body_velocity x4)``.

    Parameters
    ----------
    law : {"thompson", "suboptimal", "limited", "full"}
    gains : array_like
        As for ``feedback_row``, kN/m and kNs/m.

    Returns
    -------
    dict
        ``K_deflection``, ``K_body_road``, ``K_road`` in N/m and
        ``K_wheel_velocity``, ``K_body_velocity`` in N.s/m.
    """
    k0, k1, k2, k3, k4 = (float(k) for k in feedback_row(law, gains) * _KILO)
    return {
        "K_deflection": k1,
        "K_body_road": k1 + k2,
        "K_road": k0 + k1 + k2,
        "K_wheel_velocity": k3,
        "K_body_velocity": k4,
    }


def closed_loop_model(law, gains, mb=MB, mw=MW, kt=KT, ct=0.0):
    """The SI ``linear`` model of the active quarter car under a law.

    Parameters
    ----------
    law, gains
        As for ``to_state_feedback`` (thesis units).
    mb, mw : float
        Body and wheel mass, t.
    kt, ct : float
        Tyre stiffness kN/m and damping kNs/m.

    Returns
    -------
    linear.StateSpace
        Closed loop in SI, inputs road displacement and velocity, ready for
        ``linear.criteria``.
    """
    car = linear.quarter_car_active(mb=mb * _KILO, mw=mw * _KILO, kt=kt * _KILO, ct=ct * _KILO)
    parameters = to_state_feedback(law, gains)
    return linear.close_loop(car, {FMU_SIGNALS[name]: value for name, value in parameters.items()})
