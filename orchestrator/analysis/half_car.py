"""Linear half-car models (thesis chapter 7) in SI, and their exact criteria.

The half car (thesis Fig 7.1, eqs 7.1-7.17) is a rigid body of mass ``mb`` and
pitch inertia ``ib`` on a front and a rear suspension, at distances ``a`` and
``b`` from the centre of gravity, over a front and a rear wheel.  With ``z1``,
``z3`` the front and rear wheel and ``z2``, ``z4`` the body above them (all
upward from static equilibrium) and small pitch,

    mwf z1'' = ktf (x0f - z1) + ctf (x0f' - z1') - Ff                 (7.7)
    z2''     = s1 Ff + s2 Fr                                         (7.8)
    mwr z3'' = ktr (x0r - z3) + ctr (x0r' - z3') - Fr                 (7.9)
    z4''     = s2 Ff + s3 Fr                                         (7.10)

    s1 = 1/mb + a^2/ib,  s2 = 1/mb - a b/ib,  s3 = 1/mb + b^2/ib     (7.14)

(``s2`` with the minus sign that follows from 7.8: the thesis prints ``+``.)
The suspension forces are ``Ff = ksf (z1 - z2) + csf (z1' - z2') + u_f`` and
likewise at the rear, where ``u_f``, ``u_r`` are actuator (or controlled
damper) forces pushing the body up and the wheel down.  Bounce ``zb`` and
pitch ``theta`` follow from ``z2 = zb - a theta``, ``z4 = zb + b theta`` (7.5-7.6):
positive pitch lowers the front.

The rear road is the front road delayed by the wheelbase time
``tau = (a + b) / V``.  A model either keeps the rear road as inputs and the
delay is applied exactly in the frequency domain,
``H = H_front + e^(-j w tau) H_rear`` (``frequency_response``, ``criteria``), or
has it generated from the front road by a Pade approximation
(``pade_rear_road``), as an FMU that delays the road internally does.

Units: kg, kg m^2, N/m, N.s/m, m, s; outputs in m, m/s, m/s^2, N, rad, rad/s^2.
Gains are converted from the thesis's units (kN/m, kNs/m) by
``controller_parameters``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from orchestrator.analysis import linear, pade
from orchestrator.analysis.criteria import SCALE, Criteria
from orchestrator.analysis.linear import StateSpace
from orchestrator.analysis.spectra import DEFAULT_BAND
from orchestrator.analysis.weighting import psd_weight

__all__ = [
    "ENDS", "STATES", "ROAD_INPUTS", "FORCE_INPUTS", "CONTROLLER_SIGNALS", "CONTROLLER_PARAMETERS",
    "WHEELBASE", "HalfCarCriteria", "half_car_passive", "half_car_active", "wheelbase_delay",
    "pade_rear_road", "controller_parameters", "active_minus_spring", "close_loop", "frequency_response",
    "output_psd", "criteria",
]

ENDS = ("front", "rear")

#: States, in the thesis's order x1..x8 = z1, z2, z3, z4, z1', z2', z3', z4'.
STATES = ("front_wheel_displacement", "front_body_displacement", "rear_wheel_displacement",
          "rear_body_displacement", "front_wheel_velocity", "front_body_velocity", "rear_wheel_velocity",
          "rear_body_velocity")

ROAD_INPUTS = ("front_road_displacement", "front_road_velocity", "rear_road_displacement", "rear_road_velocity")
FORCE_INPUTS = ("front_force", "rear_force")

#: Table 7.1 wheelbase a + b, m.
WHEELBASE = 2.76

#: Controller signal (the suffix of its gain parameters) -> the half-car output it measures,
#: in the column order of the thesis's 2x6 gain matrices (7.32-7.33, 7.48-7.51).
CONTROLLER_SIGNALS = {
    "front_deflection": "front_suspension_deflection",   # x1 - x2
    "rear_deflection": "rear_suspension_deflection",     # x3 - x4
    "front_wheel_velocity": "front_wheel_velocity",      # x5
    "front_body_velocity": "front_body_velocity",        # x6
    "rear_wheel_velocity": "rear_wheel_velocity",        # x7
    "rear_body_velocity": "rear_body_velocity",          # x8
}

#: The controller FMU's gain parameters: row 1 (front force) ``Kf_*``, row 2 (rear force) ``Kr_*``.
CONTROLLER_PARAMETERS = tuple(f"K{row}_{signal}" for row in "fr" for signal in CONTROLLER_SIGNALS)

_KILO = 1e3  # kN/m -> N/m, kNs/m -> N.s/m


class HalfCarCriteria(NamedTuple):
    """ACC (m/s^2), DTL (kN) and SWS (m) at each end."""

    front: Criteria
    rear: Criteria


def _half_car(mb, ib, mwf, mwr, ktf, ktr, ctf, ctr, ksf, ksr, csf, csr, a, b):
    """The full model: inputs ROAD_INPUTS + FORCE_INPUTS, every output."""
    s1, s2, s3 = 1.0 / mb + a * a / ib, 1.0 / mb - a * b / ib, 1.0 / mb + b * b / ib
    l = a + b
    z = np.zeros(8)
    e = np.eye(8)
    ei = np.eye(6)  # over inputs x0f, x0f', x0r, x0r', u_f, u_r
    # Each signal as (row over the 8 states, row over the 6 inputs).
    Ff = (ksf * (e[0] - e[1]) + csf * (e[4] - e[5]), ei[4])
    Fr = (ksr * (e[2] - e[3]) + csr * (e[6] - e[7]), ei[5])
    Tf = (-ktf * e[0] - ctf * e[4], ktf * ei[0] + ctf * ei[1])
    Tr = (-ktr * e[2] - ctr * e[6], ktr * ei[2] + ctr * ei[3])

    def comb(*terms):
        return (sum(c * t[0] for c, t in terms), sum(c * t[1] for c, t in terms))

    acc = {
        "front_wheel": comb((1.0 / mwf, Tf), (-1.0 / mwf, Ff)),
        "front_body": comb((s1, Ff), (s2, Fr)),
        "rear_wheel": comb((1.0 / mwr, Tr), (-1.0 / mwr, Fr)),
        "rear_body": comb((s2, Ff), (s3, Fr)),
    }
    A = np.vstack([np.hstack([np.zeros((4, 4)), np.eye(4)])] + [acc[k][0] for k in acc])
    B = np.vstack([np.zeros((4, 6))] + [acc[k][1] for k in acc])
    state = {name: (e[i], ei[0] * 0.0) for i, name in enumerate(STATES)}
    rows = {}
    for end, (w, bd, tyre) in {"front": (0, 1, Tf), "rear": (2, 3, Tr)}.items():
        rows[f"{end}_wheel_displacement"] = state[STATES[w]]
        rows[f"{end}_body_displacement"] = state[STATES[bd]]
        rows[f"{end}_wheel_velocity"] = state[STATES[w + 4]]
        rows[f"{end}_body_velocity"] = state[STATES[bd + 4]]
        rows[f"{end}_wheel_acceleration"] = acc[f"{end}_wheel"]
        rows[f"{end}_body_acceleration"] = acc[f"{end}_body"]
        rows[f"{end}_suspension_deflection"] = (e[w] - e[bd], z[:6])
        rows[f"{end}_suspension_velocity"] = (e[w + 4] - e[bd + 4], z[:6])
        rows[f"{end}_tyre_load"] = tyre
    rows["bounce"] = ((b * e[1] + a * e[3]) / l, z[:6])
    rows["pitch"] = ((e[3] - e[1]) / l, z[:6])
    rows["pitch_acceleration"] = comb((1.0 / l, acc["rear_body"]), (-1.0 / l, acc["front_body"]))
    rows["front_actuator_force"] = (z, ei[4])
    rows["rear_actuator_force"] = (z, ei[5])
    return StateSpace(A=A, B=B, C=np.array([r[0] for r in rows.values()]),
                      D=np.array([r[1] for r in rows.values()]), states=STATES,
                      inputs=ROAD_INPUTS + FORCE_INPUTS, outputs=tuple(rows))


def _select(system, inputs, outputs):
    """The sub-model with the given inputs and outputs (names, in that order)."""
    ji = [system.input_index(n) for n in inputs]
    jo = [system.output_index(n) for n in outputs]
    return StateSpace(A=system.A, B=system.B[:, ji], C=system.C[jo], D=system.D[np.ix_(jo, ji)],
                      states=system.states, inputs=tuple(inputs), outputs=tuple(outputs))


def half_car_passive(mb=690.0, ib=1222.0, mwf=40.5, mwr=45.4, ktf=192000.0, ktr=192000.0, ctf=0.0, ctr=0.0,
                     ksf=17000.0, ksr=22000.0, csf=1500.0, csr=1500.0, a=1.25, b=1.51):
    """Passive half car (7.11-7.14), default thesis Table 7.1.

    Parameters
    ----------
    mb : float
        Body mass M_bh, kg.
    ib : float
        Body pitch inertia about the centre of gravity, kg m^2.
    mwf, mwr : float
        Front and rear wheel masses, kg.
    ktf, ktr, ctf, ctr : float
        Tyre stiffnesses N/m and dampings N.s/m.
    ksf, ksr, csf, csr : float
        Suspension springs N/m and dampers N.s/m.
    a, b : float
        Centre of gravity to the front and rear wheel stations, m.

    Returns
    -------
    linear.StateSpace
        States ``STATES``; inputs ``ROAD_INPUTS`` (front and rear road
        displacement, m, and velocity, m/s); outputs, for the prefixes
        ``front_`` and ``rear_``: ``wheel_displacement``,
        ``body_displacement`` (m), ``wheel_velocity``, ``body_velocity``
        (m/s), ``wheel_acceleration``, ``body_acceleration`` (m/s^2),
        ``suspension_deflection`` (z1 - z2 / z3 - z4, m),
        ``suspension_velocity`` (m/s), ``tyre_load`` (dynamic, N); and
        ``bounce`` (m), ``pitch`` (rad), ``pitch_acceleration`` (rad/s^2).
    """
    full = _half_car(mb, ib, mwf, mwr, ktf, ktr, ctf, ctr, ksf, ksr, csf, csr, a, b)
    return _select(full, ROAD_INPUTS, [o for o in full.outputs if not o.endswith("_actuator_force")])


def half_car_active(mb=690.0, ib=1222.0, mwf=40.5, mwr=45.4, ktf=192000.0, ktr=192000.0, ctf=0.0, ctr=0.0,
                    ksf=0.0, ksr=0.0, csf=0.0, csr=0.0, a=1.25, b=1.51):
    """Active half car (7.15-7.17): front and rear actuator forces, N.

    Chapter 7's fully active car has no passive suspension elements (the
    defaults); ``ksf``, ``ksr`` (and ``csf``, ``csr``) put a spring (damper)
    in parallel, as for the continuously variable damper with its spring
    (7.18), whose controlled damper force is then the "actuator" force.

    Parameters
    ----------
    As for ``half_car_passive``.

    Returns
    -------
    linear.StateSpace
        As ``half_car_passive`` with the inputs ``front_force`` and
        ``rear_force`` (u_f, u_r, N; each pushes its end of the body up and
        its wheel down) and the outputs ``front_actuator_force``,
        ``rear_actuator_force`` (N).
    """
    return _half_car(mb, ib, mwf, mwr, ktf, ktr, ctf, ctr, ksf, ksr, csf, csr, a, b)


def wheelbase_delay(V, wheelbase=WHEELBASE):
    """Time between the front and the rear wheel passing a point, ``tau = l / V`` (s)."""
    if V <= 0:
        raise ValueError("speed V must be positive")
    return float(wheelbase) / float(V)


def pade_rear_road(system, V, order=4, kind="standard", wheelbase=WHEELBASE):
    """The model with its rear road generated from the front road by a Pade delay.

    The delay states eta follow ``eta' = A_p eta + B_p x0f`` and give
    ``x0r = C_p eta + D_p x0f`` and, differentiating,
    ``x0r' = C_p A_p eta + C_p B_p x0f + D_p x0f'`` (``pade.realisation``).

    Parameters
    ----------
    system : linear.StateSpace
        A half car with the inputs ``ROAD_INPUTS``.
    V : float
        Speed, m/s.
    order, kind
        The approximation, as for ``pade.realisation``.
    wheelbase : float
        a + b, m.

    Returns
    -------
    linear.StateSpace
        States ``system.states`` then ``pade_1..pade_N``; the rear road
        inputs removed; outputs unchanged.
    """
    p = pade.realisation(order, wheelbase_delay(V, wheelbase), kind)
    Ap, Bp, Cp, Dp = p.A, p.B[:, 0], p.C[0], p.D[0, 0]
    j = {name: system.input_index(name) for name in ROAD_INPUTS}
    keep = [i for i, name in enumerate(system.inputs) if name not in ROAD_INPUTS[2:]]
    # Rear road [x0r, x0r'] = Cr eta + Dr [x0f, x0f'].
    Cr = np.vstack([Cp, Cp @ Ap])
    Dr = np.array([[Dp, 0.0], [Cp @ Bp, Dp]])
    rear = [j["rear_road_displacement"], j["rear_road_velocity"]]
    front = [j["front_road_displacement"], j["front_road_velocity"]]
    n, N = system.A.shape[0], Ap.shape[0]
    A = np.block([[system.A, system.B[:, rear] @ Cr], [np.zeros((N, n)), Ap]])
    B = np.vstack([system.B.copy(), np.zeros((N, system.B.shape[1]))])
    B[:n, front] += system.B[:, rear] @ Dr
    B[n:, front[0]] = Bp
    C = np.hstack([system.C, system.D[:, rear] @ Cr])
    D = system.D.copy()
    D[:, front] += system.D[:, rear] @ Dr
    return StateSpace(A=A, B=B[:, keep], C=C, D=D[:, keep], states=system.states + p.states,
                      inputs=tuple(system.inputs[i] for i in keep), outputs=system.outputs)


def controller_parameters(K):
    """Controller FMU gain parameters (SI) for a 2x6 thesis-unit gain matrix.

    ``u_f = -(Kf_front_deflection (z1 - z2) + Kf_rear_deflection (z3 - z4)
    + Kf_front_wheel_velocity z1' + Kf_front_body_velocity z2'
    + Kf_rear_wheel_velocity z3' + Kf_rear_body_velocity z4')`` and ``u_r``
    likewise with ``Kr_*`` (7.32-7.33).

    Parameters
    ----------
    K : array_like (2, 6)
        Rows front and rear force; columns as ``CONTROLLER_SIGNALS``;
        kN/m on the deflections, kNs/m on the velocities.

    Returns
    -------
    dict
        ``CONTROLLER_PARAMETERS`` -> gain, N/m and N.s/m.
    """
    K = np.asarray(K, dtype=float)
    if K.shape != (2, 6):
        raise ValueError(f"the gain matrix must be 2x6 (front, rear force x {', '.join(CONTROLLER_SIGNALS)}), "
                         f"got shape {K.shape}")
    return dict(zip(CONTROLLER_PARAMETERS, (K * _KILO).ravel().tolist()))


def active_minus_spring(K, ksf=17.0, ksr=22.0):
    """Damper-force gains of the "active gains minus spring" method (eq 7.51's note).

    An active law ``u = -K y`` designed without springs gives the force the
    spring plus damper must make; the springs already give ``Ksf (z1 - z2)``
    and ``Ksr (z3 - z4)``, so the damper demand is ``-(K + Ks) y`` with Ksf
    added to row 1's front-deflection gain and Ksr to row 2's rear-deflection
    gain.

    Parameters
    ----------
    K : array_like (2, 6)
        Active gains, thesis units (kN/m, kNs/m).
    ksf, ksr : float
        Front and rear spring stiffness, kN/m (Table 7.1: 17, 22).

    Returns
    -------
    ndarray (2, 6)
    """
    K = np.array(K, dtype=float)
    if K.shape != (2, 6):
        raise ValueError(f"the gain matrix must be 2x6, got shape {K.shape}")
    K[0, 0] += ksf
    K[1, 1] += ksr
    return K


def close_loop(system, parameters):
    """Closed loop of an active half car under the limited-state law (7.32-7.33).

    Parameters
    ----------
    system : linear.StateSpace
        ``half_car_active`` (possibly with ``pade_rear_road``).
    parameters : mapping
        ``CONTROLLER_PARAMETERS`` -> SI gain (as ``controller_parameters``
        returns); missing ones are zero.

    Returns
    -------
    linear.StateSpace
        The force inputs removed; same states and outputs.
    """
    unknown = set(parameters) - set(CONTROLLER_PARAMETERS)
    if unknown:
        raise ValueError(f"unknown controller parameters {sorted(unknown)}; "
                         f"use {', '.join(CONTROLLER_PARAMETERS)}")
    for row, force in (("f", "front_force"), ("r", "rear_force")):
        gains = {output: float(parameters.get(f"K{row}_{signal}", 0.0))
                 for signal, output in CONTROLLER_SIGNALS.items()}
        # The measured signals have no feedthrough from either force, so
        # closing the two loops one after the other is exact.
        system = linear.close_loop(system, gains, input=force)
    return system


def frequency_response(system, f, delay=None, outputs=None):
    """Response of each output to the front road displacement x0f.

    The road-velocity columns are folded in as ``jw`` times their response;
    rear-road columns, if the model has them, as ``e^(-j w delay)`` times
    theirs (the exactly delayed front road).

    Parameters
    ----------
    system : linear.StateSpace
        A half car with the inputs ``ROAD_INPUTS`` (exact delay) or with the
        rear road generated inside (``pade_rear_road``); other inputs
        (forces) are ignored.
    f : array_like
        Frequencies, Hz.
    delay : float, optional
        Wheelbase delay tau, s; required when the model has rear-road inputs.
    outputs : sequence of str, optional
        Default all.

    Returns
    -------
    dict of str -> complex ndarray
        Output unit per m of front road displacement.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    jw = 2j * np.pi * f
    G = linear.transfer_matrix(system, f)

    def column(name):
        return G[:, :, system.input_index(name)] if name in system.inputs else 0.0

    H = column("front_road_displacement") + jw[:, None] * column("front_road_velocity")
    if "rear_road_displacement" in system.inputs or "rear_road_velocity" in system.inputs:
        if delay is None:
            raise ValueError("the model has rear-road inputs: give the wheelbase delay (s)")
        H = H + np.exp(-jw * delay)[:, None] * (column("rear_road_displacement")
                                                 + jw[:, None] * column("rear_road_velocity"))
    names = system.outputs if outputs is None else outputs
    return {name: H[:, system.output_index(name)] for name in names}


def output_psd(system, road, V, f, wheelbase=WHEELBASE, outputs=None):
    """One-sided output PSDs ``|H|^2 S_road(f, V)`` with the rear road delayed by ``wheelbase / V``.

    ``road`` is a road_spectra PSD (``psd_frequency(f, V)`` in m^2/Hz);
    returns a dict of (output unit)^2/Hz.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    S = road.psd_frequency(f, V)
    H = frequency_response(system, f, delay=wheelbase_delay(V, wheelbase), outputs=outputs)
    return {name: np.abs(h) ** 2 * S for name, h in H.items()}


def criteria(system, road, V, wheelbase=WHEELBASE, f_band=DEFAULT_BAND, weighting="table2.2", per_decade=50):
    """Exact front and rear ACC, DTL and SWS of a half car on a random road.

    As ``linear.criteria`` (same quadrature and weighting), with ACC from
    ``<end>_body_acceleration``, DTL from ``<end>_tyre_load`` and SWS from
    ``<end>_suspension_deflection``; the rear road is the front road delayed
    exactly by ``wheelbase / V`` (or by the model's own Pade states).

    Parameters
    ----------
    system : linear.StateSpace
    road : road_spectra PSD object
    V : float
        Speed, m/s.
    wheelbase : float
        a + b of the model, m (Table 7.1: 2.76).
    f_band : (float, float)
        Band, Hz.
    weighting : {"table2.2", "wk", None} or callable
        Body-acceleration weighting for ACC.

    Returns
    -------
    HalfCarCriteria
        ``(front, rear)``, each ``Criteria(acc [m/s^2], dtl [kN], sws [m])``.

    Raises
    ------
    linear.UnstableClosedLoop
        If the model (the car's states, and any Pade states) is not asymptotically stable.
    """
    linear.require_stable(system)
    kinds = ("body_acceleration", "tyre_load", "suspension_deflection")
    names = [f"{end}_{k}" for end in ENDS for k in kinds]

    def psd(f):
        S = output_psd(system, road, V, f, wheelbase=wheelbase, outputs=names)
        W = psd_weight(f, weighting)
        return np.array([S[n] * (W if n.endswith("body_acceleration") else 1.0) for n in names])

    ms = linear.band_integral(psd, band=f_band, weighting=None, per_decade=per_decade)
    scale = [SCALE[c] for c in ("ACC", "DTL", "SWS")]
    return HalfCarCriteria(*(Criteria(*(float(k * np.sqrt(m)) for k, m in zip(scale, ms[3 * i:3 * i + 3])))
                             for i in range(len(ENDS))))
