"""The half-car FMUs of chapter 7 (HalfCarPassive, HalfCarActive,
HalfCarSemiActive) and their controller HalfCarLimitedState.

- Each car against a reference written here from the thesis's matrices
  (eq 7.13, s2 = 1/Mb - a b/Ib corrected; eqs 7.15-7.17; 7.18-7.22), its rear
  road from the inputs or from a Pade approximant obtained independently
  (scipy.interpolate.pade on e^-x's Taylor series, scipy.signal.tf2ss),
  integrated by scipy to a tolerance far below the FMUs' RK4 error.
- The active car under the limited-state law on a random road: the pade-mode
  rear response converges to the one with the exactly delayed road as the
  approximation's order grows.
- The delay approximations as the FMU realises them: all-pass, the phase of
  their rational functions, the DC delay exact, the thesis's eq 7.37 set
  against the standard [4/4].
- Bad parameters refused with a line naming them; the controller's law and
  clipping; its variable names match the cars'.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from scipy import linalg, signal
from scipy.integrate import solve_ivp
from scipy.interpolate import pade

from conftest import Instance, fmu_path
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System, model_description

CARS = ("HalfCarPassive", "HalfCarActive", "HalfCarSemiActive")
REAR_INPUT = {"road": 1, "pade": 2}
PADE_KIND = {"standard": 1, "thesis": 2}
# Table 7.1 in SI
P = dict(Mb=690.0, Ib=1222.0, Mwf=40.5, Mwr=45.4, Ktf=192000.0, Ktr=192000.0, a=1.25, b=1.51)
V = 20.0
TAU = (P["a"] + P["b"]) / V
THESIS_SET = (1072.0, 536.0, 120.0, 13.55, 1.0)  # eq 7.37: alpha_k tau^k, k = 0..4


# ---------------------------------------------------------------- helpers

@pytest.fixture
def instance(unpack):
    made = []

    def factory(model: str, logging_on: bool = False) -> Instance:
        folder, md = unpack(model)
        inst = Instance(folder, md, name=f"{model}{len(made)}", logging_on=logging_on)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()


def sine(amplitude: float, freq: float, phase: float = 0.0):
    """A signal and its first three derivatives: t -> (x, x', x'', x''')."""
    w = 2 * math.pi * freq

    def f(t):
        s, c = amplitude * math.sin(w * t + phase), amplitude * math.cos(w * t + phase)
        return (s, w * c, -w * w * s, -w ** 3 * c)
    return f


def constant(value: float):
    return lambda t: (value, 0.0, 0.0, 0.0)


def add(*signals):
    return lambda t: tuple(sum(parts) for parts in zip(*(s(t) for s in signals)))


def rate(sig):
    """The derivative of a signal, as a signal (x', x'', x''')."""
    return lambda t: sig(t)[1:]


def start(inst: Instance, inputs: dict, **params) -> None:
    """Initialise with the inputs at t = 0, so the car starts in equilibrium on them."""
    inst.initialize(**params, **{name: f(0.0)[0] for name, f in inputs.items()})


def drive(inst: Instance, inputs: dict, h: float, n: int, record: list[str], held: tuple = ()) -> dict:
    """Set each input (with its derivatives, except those `held`) at t_k, read `record`, step; n + 1 points."""
    names = list(inputs)
    vrs = [inst.vr[name] for name in names]
    smooth = [inst.vr[name] for name in names if name not in held]
    out = []
    for k in range(n + 1):
        t = k * h
        values = [inputs[name](t) for name in names]
        inst.slave.setReal(vrs, [v[0] for v in values])
        if smooth:
            first = [v[1] for name, v in zip(names, values) if name not in held]
            second = [v[2] for name, v in zip(names, values) if name not in held]
            inst.slave.setRealInputDerivatives(smooth, [1] * len(smooth), first)
            inst.slave.setRealInputDerivatives(smooth, [2] * len(smooth), second)
        out.append(inst.get(*record))
        if k < n:
            inst.slave.doStep(t, h)
    data = np.array(out)
    return {"time": h * np.arange(n + 1), **{name: data[:, j] for j, name in enumerate(record)}}


def exact_pade(order: int) -> tuple[np.ndarray, np.ndarray]:
    """The [N/N] Pade approximant of e^-x from its defining equations, solved in exact rational
    arithmetic (scipy.interpolate.pade's float solve loses digits by N = 10): the numerator and
    denominator coefficients, ascending, denominator's constant 1."""
    c = [Fraction((-1) ** k, math.factorial(k)) for k in range(2 * order + 1)]
    # sum_j q_j c_(k-j) = 0 for k = N+1..2N, q_0 = 1: N equations in q_1..q_N
    rows = [[c[k - j] for j in range(1, order + 1)] + [-c[k]] for k in range(order + 1, 2 * order + 1)]
    for i in range(order):  # Gauss-Jordan elimination
        pivot = next(r for r in range(i, order) if rows[r][i] != 0)
        rows[i], rows[pivot] = rows[pivot], rows[i]
        rows[i] = [v / rows[i][i] for v in rows[i]]
        for r in range(order):
            if r != i and rows[r][i] != 0:
                rows[r] = [a - rows[r][i] * b for a, b in zip(rows[r], rows[i])]
    q = [Fraction(1)] + [rows[i][-1] for i in range(order)]
    p = [sum(q[j] * c[k - j] for j in range(k + 1)) for k in range(order + 1)]
    return np.array([float(v) for v in p]), np.array([float(v) for v in q])


def pade_ss(kind: str, order: int, tau: float):
    """The delay approximant as a state space, built here independently of the C code:
    the standard [N/N] from scipy's Pade of e^-x's Taylor series, the thesis set from eq 7.37."""
    if kind == "standard":
        num, den = exact_pade(order)                             # ascending powers of sigma = tau s
    else:
        den = np.array(THESIS_SET)
        num = den * (-1.0) ** np.arange(5)
    scale = tau ** np.arange(len(den))                            # sigma^k = tau^k s^k
    num, den = num * scale, den * scale
    return signal.tf2ss((num / den[-1])[::-1], (den / den[-1])[::-1])


def pade_response(kind: str, order: int, tau: float, freq: np.ndarray) -> np.ndarray:
    a, b, c, d = pade_ss(kind, order, tau)
    return np.array([(c @ np.linalg.solve(2j * math.pi * f * np.eye(len(a)) - a, b) + d).item() for f in freq])


def reference(params: dict, front, rear=None, forces=None, damping=None, pade_set=None, times=None,
              lag: float = 0.0, valve_lag: float = 0.0, valve_limits=(0.0, 1e6)):
    """The half car of eqs 7.7-7.14 from the matrices of eq 7.13 (s2 corrected), integrated by scipy.

    z'' = -MXD z' - MX z + MU x0 + MUD x0' + MF f  with z = [z1 z2 z3 z4], x0 = [x0f x0r],
    f the actuator forces (eq 7.17) or, semi-active, the damper coefficients in MXD (eq 7.22).
    The rear road is `rear` or the front through `pade_set` = (A, B, C, D)."""
    p = {**P, "Ctf": 0.0, "Ctr": 0.0, "Ksf": 0.0, "Ksr": 0.0, "Csf": 0.0, "Csr": 0.0, **params}
    mb, ib, a, b = p["Mb"], p["Ib"], p["a"], p["b"]
    s1, s2, s3 = 1 / mb + a * a / ib, 1 / mb - a * b / ib, 1 / mb + b * b / ib
    mwf, mwr = p["Mwf"], p["Mwr"]

    def matrices(csf, csr):
        mxd = np.array([[csf / mwf, -csf / mwf, 0, 0], [-csf * s1, csf * s1, -csr * s2, csr * s2],
                        [0, 0, csr / mwr, -csr / mwr], [-csf * s2, csf * s2, -csr * s3, csr * s3]])
        mxd[0, 0] += p["Ctf"] / mwf
        mxd[2, 2] += p["Ctr"] / mwr
        ksf, ksr = p["Ksf"], p["Ksr"]
        mx = np.array([[(p["Ktf"] + ksf) / mwf, -ksf / mwf, 0, 0], [-ksf * s1, ksf * s1, -ksr * s2, ksr * s2],
                       [0, 0, (p["Ktr"] + ksr) / mwr, -ksr / mwr], [-ksf * s2, ksf * s2, -ksr * s3, ksr * s3]])
        return mxd, mx

    mu = np.array([[p["Ktf"] / mwf, 0], [0, 0], [0, p["Ktr"] / mwr], [0, 0]])
    mud = np.array([[p["Ctf"] / mwf, 0], [0, 0], [0, p["Ctr"] / mwr], [0, 0]])
    mf = np.array([[-1 / mwf, 0], [s1, s2], [0, -1 / mwr], [s2, s3]])  # eq 7.17 (its -1 rows per unit wheel mass)
    npade = 0 if pade_set is None else len(pade_set[0])
    if pade_set is not None:  # balanced, so its states are of the input's size (a generic similarity transform)
        pa, pb, pc, pd = pade_set
        pa, (scale, _) = linalg.matrix_balance(pa, permute=False, separate=True)
        pade_set = (pa, pb / scale[:, None], pc * scale[None, :], pd)

    def road(t, eta):
        xf, vf = front(t)[:2]
        if pade_set is None:
            xr, vr = rear(t)[:2]
            deta = np.zeros(0)
        else:
            pa, pb, pc, pd = pade_set
            deta = pa @ eta + pb[:, 0] * xf
            xr = (pc @ eta).item() + pd.item() * xf
            vr = (pc @ deta).item() + pd.item() * vf
        return np.array([xf, xr]), np.array([vf, vr]), deta

    def rhs(t, y, held=None):
        z, zd = y[:4], y[4:8]
        eta = y[8:8 + npade]
        x0, v0, deta = road(t, eta)
        extra = y[8 + npade:]
        csf, csr, f = p["Csf"], p["Csr"], np.zeros(2)
        dextra = np.zeros(len(extra))
        if forces is not None:
            demand = np.array([forces[0](t)[0], forces[1](t)[0]])
            if lag > 0:
                f = extra
                dextra = (demand - extra) / lag
            else:
                f = demand
        if damping is not None:
            accepted = held
            c = extra if valve_lag > 0 else accepted
            csf, csr = c
            dextra = (accepted - extra) / valve_lag if valve_lag > 0 else np.zeros(2)
        mxd, mx = matrices(csf, csr)
        zdd = -mxd @ zd - mx @ z + mu @ x0 + mud @ v0 + mf @ f
        return np.concatenate([zd, zdd, deta, dextra]), (z, zd, zdd, x0, v0, csf, csr, f)

    # start in equilibrium: the delay line steady for the front height, every point on its road
    eta0 = np.zeros(npade)
    if pade_set is not None:
        eta0 = -np.linalg.solve(pade_set[0], pade_set[1][:, 0] * front(0.0)[0])
    x0, v0, _ = road(0.0, eta0)
    y0 = np.concatenate([[x0[0], x0[0], x0[1], x0[1], v0[0], v0[0], v0[1], v0[1]], eta0])
    if forces is not None and lag > 0:
        y0 = np.concatenate([y0, [forces[0](0.0)[0], forces[1](0.0)[0]]])
    if damping is not None:
        y0 = np.concatenate([y0, np.clip([damping[0](0.0)[0], damping[1](0.0)[0]], *valve_limits)])
    tol = dict(method="DOP853", rtol=1e-12, atol=1e-14)
    if damping is None:
        sol = solve_ivp(lambda t, y: rhs(t, y)[0], (times[0], times[-1]), y0, t_eval=times, **tol)
        states = sol.y.T
        helds = [None] * len(times)
    else:
        # the valve takes the demand set at each communication point and holds it over the step
        states, helds, y = [y0], [], y0
        for k in range(len(times)):
            held = np.clip([damping[0](times[k])[0], damping[1](times[k])[0]], *valve_limits)
            helds.append(held)
            if k + 1 < len(times):
                y = solve_ivp(lambda t, y: rhs(t, y, held)[0], (times[k], times[k + 1]), y, **tol).y[:, -1]
                states.append(y)
        states = np.array(states)
    out = {name: [] for name in ("front_wheel_displacement", "front_body_displacement", "rear_wheel_displacement",
                                 "rear_body_displacement", "front_body_acceleration", "rear_body_acceleration",
                                 "front_wheel_acceleration", "rear_wheel_acceleration", "front_suspension_deflection",
                                 "rear_suspension_deflection", "front_tyre_load", "rear_tyre_load", "bounce",
                                 "pitch", "pitch_acceleration", "rear_input_height", "rear_input_velocity",
                                 "front_suspension_velocity", "rear_suspension_velocity",
                                 "front_force", "rear_force", "front_coefficient", "rear_coefficient")}
    l = a + b
    for t, y, held in zip(times, states, helds):
        _, (z, zd, zdd, x0, v0, csf, csr, f) = rhs(t, y, held)
        values = dict(front_wheel_displacement=z[0], front_body_displacement=z[1], rear_wheel_displacement=z[2],
                      rear_body_displacement=z[3], front_body_acceleration=zdd[1], rear_body_acceleration=zdd[3],
                      front_wheel_acceleration=zdd[0], rear_wheel_acceleration=zdd[2],
                      front_suspension_deflection=z[0] - z[1], rear_suspension_deflection=z[2] - z[3],
                      front_suspension_velocity=zd[0] - zd[1], rear_suspension_velocity=zd[2] - zd[3],
                      front_tyre_load=p["Ktf"] * (x0[0] - z[0]) + p["Ctf"] * (v0[0] - zd[0]),
                      rear_tyre_load=p["Ktr"] * (x0[1] - z[2]) + p["Ctr"] * (v0[1] - zd[2]),
                      bounce=(b * z[1] + a * z[3]) / l, pitch=(z[3] - z[1]) / l,
                      pitch_acceleration=(zdd[3] - zdd[1]) / l, rear_input_height=x0[1], rear_input_velocity=v0[1],
                      front_force=f[0], rear_force=f[1], front_coefficient=csf, rear_coefficient=csr)
        for name, value in values.items():
            out[name].append(value)
    return {name: np.array(v) for name, v in out.items()}


KINEMATIC = ["front_wheel_displacement", "front_body_displacement", "rear_wheel_displacement", "rear_body_displacement",
             "front_body_acceleration", "rear_body_acceleration", "front_wheel_acceleration", "rear_wheel_acceleration",
             "front_suspension_deflection", "rear_suspension_deflection", "front_suspension_velocity",
             "rear_suspension_velocity", "front_tyre_load", "rear_tyre_load",
             "bounce", "pitch", "pitch_acceleration", "rear_input_height", "rear_input_velocity"]


def worst_relative_error(ours: dict, theirs: dict, pairs: dict) -> tuple[float, str]:
    worst, where = 0.0, ""
    for name, ref in pairs.items():
        scale = max(np.abs(theirs[ref]).max(), 1e-300)
        err = np.abs(ours[name] - theirs[ref]).max() / scale
        if err > worst:
            worst, where = err, name
    return worst, where


FRONT = add(sine(0.01, 1.3, 0.4), sine(0.003, 7.0, 1.0))
REAR = add(sine(0.008, 1.1, -0.2), sine(0.002, 9.0))
# The FMUs extrapolate their inputs inside a communication step from the first two derivatives:
# that error, third order in the step, dominates the RK4 one (1e-5 of the 9 Hz term at 1 ms, 4e-8 at
# 0.1 ms), so a short step.
H = 1e-4
N_STEPS = 8000


# ---------------------------------------------------------------- (a) against the matrices

@pytest.mark.parametrize("rear_input, kind, order", [("road", "standard", 4), ("pade", "standard", 4),
                                                     ("pade", "thesis", 4), ("pade", "standard", 7)])
def test_passive_half_car_matches_eq_7_13(instance, rear_input, kind, order):
    params = dict(Ksf=17000.0, Ksr=22000.0, Csf=1500.0, Csr=1500.0, Ctf=150.0, Ctr=200.0)
    inst = instance("HalfCarPassive")
    inputs = {"front_road_height": FRONT, "rear_road_height": REAR, "front_road_velocity": rate(FRONT),
              "rear_road_velocity": rate(REAR)}
    start(inst, inputs, rear_input=REAR_INPUT[rear_input], pade_kind=PADE_KIND[kind], pade_order=order, V=V, **params)
    ours = drive(inst, inputs, H, N_STEPS, KINEMATIC)
    theirs = reference(params, FRONT, REAR, pade_set=pade_ss(kind, order, TAU) if rear_input == "pade" else None,
                       times=ours["time"])
    err, where = worst_relative_error(ours, theirs, {k: k for k in KINEMATIC})
    assert err < 2e-7, where
    assert np.ptp(theirs["rear_tyre_load"]) > 100.0  # driven
    if rear_input == "pade":  # driven by the delayed front, not by the rear inputs
        assert np.abs(ours["rear_input_height"] - np.array([REAR(t)[0] for t in ours["time"]])).max() > 1e-3


@pytest.mark.parametrize("lag, springs", [(0.0, {}), (0.02, dict(Ksf=5000.0, Ksr=6000.0, Csf=300.0, Csr=400.0))])
@pytest.mark.parametrize("rear_input", ["road", "pade"])
def test_active_half_car_matches_eqs_7_15_to_7_17(instance, lag, springs, rear_input):
    forces = (add(sine(300.0, 1.7), sine(80.0, 6.0, 0.5)), add(sine(250.0, 2.3, 1.0), sine(60.0, 8.0)))
    inst = instance("HalfCarActive")
    inputs = {"front_road_height": FRONT, "rear_road_height": REAR, "front_road_velocity": rate(FRONT),
              "rear_road_velocity": rate(REAR), "front_force_demand": forces[0], "rear_force_demand": forces[1]}
    start(inst, inputs, rear_input=REAR_INPUT[rear_input], T_actuator=lag, **springs)
    record = KINEMATIC + ["front_actuator_force", "rear_actuator_force"]
    ours = drive(inst, inputs, H, N_STEPS, record)
    theirs = reference(springs, FRONT, REAR, forces=forces, lag=lag, times=ours["time"],
                       pade_set=pade_ss("standard", 4, TAU) if rear_input == "pade" else None)
    err, where = worst_relative_error(ours, theirs, {**{k: k for k in KINEMATIC}, "front_actuator_force": "front_force",
                                                     "rear_actuator_force": "rear_force"})
    assert err < 2e-7, where


@pytest.mark.parametrize("valve_lag", [0.0, 0.01])
def test_semi_active_half_car_matches_eqs_7_18_to_7_22(instance, valve_lag):
    limits = (500.0, 2500.0)
    damping = (add(sine(1200.0, 3.0), constant(1500.0)), add(sine(1400.0, 2.0, 1.0), constant(1400.0)))
    params = dict(Ksf=17000.0, Ksr=22000.0)
    inst = instance("HalfCarSemiActive")
    front = add(sine(0.01, 1.3, 0.4), sine(0.002, 4.0, 1.0))  # the valve holds its demand over a step: no tiny step
    inputs = {"front_road_height": front, "front_road_velocity": rate(front), "front_damping_demand": damping[0],
              "rear_damping_demand": damping[1]}
    start(inst, inputs, rear_input=REAR_INPUT["pade"], pade_order=6, T_valve=valve_lag, C_min=limits[0],
          C_max=limits[1])
    h, n = 2.5e-4, 4000
    record = KINEMATIC + ["front_damping_coefficient", "rear_damping_coefficient", "front_damper_force",
                          "rear_accepted_demand"]
    ours = drive(inst, inputs, h, n, record, held=("front_damping_demand", "rear_damping_demand"))
    theirs = reference(params, front, damping=damping, valve_lag=valve_lag, valve_limits=limits, times=ours["time"],
                       pade_set=pade_ss("standard", 6, TAU))
    err, where = worst_relative_error(ours, theirs, {**{k: k for k in KINEMATIC},
                                                     "front_damping_coefficient": "front_coefficient",
                                                     "rear_damping_coefficient": "rear_coefficient"})
    assert err < 5e-7, where
    damper = theirs["front_coefficient"] * theirs["front_suspension_velocity"]
    assert np.abs(ours["front_damper_force"] - damper).max() < 1e-6 * np.abs(damper).max()
    accepted = np.clip([damping[1](t)[0] for t in ours["time"]], *limits)
    assert np.array_equal(ours["rear_accepted_demand"], accepted)
    assert ours["front_damping_coefficient"].min() == pytest.approx(limits[0]) or valve_lag > 0
    assert ours["rear_damping_coefficient"].max() <= limits[1]


def test_cars_start_in_equilibrium_on_the_road(instance):
    for model in CARS:
        for rear_input in ("road", "pade"):
            inst = instance(model)
            inst.initialize(rear_input=REAR_INPUT[rear_input], front_road_height=0.02, rear_road_height=-0.01)
            rear = -0.01 if rear_input == "road" else 0.02
            z1, z2, z3, z4, ff, fr, acc_f, acc_r, pitch = inst.get(
                "front_wheel_displacement", "front_body_displacement", "rear_wheel_displacement",
                "rear_body_displacement", "front_tyre_load", "rear_tyre_load", "front_body_acceleration",
                "rear_body_acceleration", "pitch")
            assert (z1, z2) == pytest.approx((0.02, 0.02), abs=1e-15)
            assert (z3, z4) == pytest.approx((rear, rear), abs=1e-15)
            assert abs(ff) < 1e-9 and abs(fr) < 1e-9 and abs(acc_f) < 1e-9 and abs(acc_r) < 1e-9
            assert pitch == pytest.approx((rear - 0.02) / 2.76, abs=1e-15)


# ---------------------------------------------------------------- (b) Pade mode against the exact delay

def rear_errors(orders=(2, 4, 6, 8)) -> dict:
    road = Component("road", fmu_path("Road"), {"V": V, "wheelbase": P["a"] + P["b"], "seed": 7})
    wiring = [Connection("road.front_height", "car.front_road_height"),
              Connection("road.front_velocity", "car.front_road_velocity"),
              Connection("road.rear_height", "car.rear_road_height"),
              Connection("road.rear_velocity", "car.rear_road_velocity")]
    ctrl_md = model_description(fmu_path("HalfCarLimitedState"))
    for v in ctrl_md.modelVariables:
        if v.causality == "input":
            wiring.append(Connection(f"car.{v.name}", f"ctrl.{v.name}"))
    wiring += [Connection("ctrl.front_force_demand", "car.front_force_demand"),
               Connection("ctrl.rear_force_demand", "car.rear_force_demand")]
    record = ["car.rear_body_acceleration", "car.rear_tyre_load", "car.rear_suspension_deflection",
              "car.rear_input_height"]

    def run(params):
        system = System([road, Component("car", fmu_path("HalfCarActive"), params),
                         Component("ctrl", fmu_path("HalfCarLimitedState"), {})], wiring)
        return simulate(system, 12.0, 1e-3, record, record_from=2.0)

    exact = run({"rear_input": REAR_INPUT["road"], "V": V})
    errors = {}
    for order in orders:
        approx = run({"rear_input": REAR_INPUT["pade"], "pade_order": order, "V": V})
        errors[order] = {name: float(np.sqrt(np.mean((approx[name] - exact[name]) ** 2) / np.mean(exact[name] ** 2)))
                         for name in record}
    return errors


def test_pade_mode_rear_response_converges_to_the_exact_delay_as_the_order_grows():
    """With the exactly delayed road as reference (Road's rear outputs), the pade-mode car's
    rear response (active car under K_AU, eq 7.48) converges as N grows."""
    errors = rear_errors()
    for name in ("car.rear_body_acceleration", "car.rear_tyre_load", "car.rear_suspension_deflection"):
        series = [errors[n][name] for n in (2, 4, 6, 8)]
        assert all(b < a for a, b in zip(series, series[1:])), (name, series)
        assert series[-1] < 0.5 * series[0], (name, series)
    assert errors[8]["car.rear_suspension_deflection"] < 0.05
    assert errors[2]["car.rear_body_acceleration"] > 0.05  # the comparison can tell the orders apart


# ---------------------------------------------------------------- (c) the delay approximations as realised

def measured_response(instance, kind: str, order: int, freqs) -> np.ndarray:
    """The FMU's rear_input_height / front input as a complex gain, from a least-squares sine fit."""
    gains = []
    for f in freqs:
        inst = instance("HalfCarPassive")
        wave = sine(0.01, f)
        inputs = {"front_road_height": wave, "front_road_velocity": rate(wave)}
        start(inst, inputs, rear_input=REAR_INPUT["pade"], pade_kind=PADE_KIND[kind], pade_order=order, V=V)
        data = drive(inst, inputs, 2.5e-4, 10000, ["rear_input_height", "rear_input_velocity"])
        t, y = data["time"], data["rear_input_height"]
        keep = t >= 1.5  # the delay line's start-up transient has decayed (slowest pole: 14.5 1/s, N = 1)
        w = 2 * math.pi * f
        basis = np.c_[np.sin(w * t[keep]), np.cos(w * t[keep])]
        (s, c), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
        gains.append(complex(s, c) / 0.01)
        # the rear velocity is the time derivative of the rear height
        (sv, cv), *_ = np.linalg.lstsq(basis, data["rear_input_velocity"][keep], rcond=None)
        assert complex(sv, cv) / 0.01 == pytest.approx(1j * w * gains[-1], rel=1e-5)
    return np.array(gains)


FREQS = np.array([0.5, 2.0, 5.0, 8.0, 12.0])


@pytest.mark.parametrize("kind, order", [("standard", 4), ("thesis", 4), ("standard", 1), ("standard", 10)])
def test_pade_realisation_is_the_rational_function(instance, kind, order):
    ours = measured_response(instance, kind, order, FREQS)
    theirs = pade_response(kind, order, TAU, FREQS)
    assert np.abs(ours) == pytest.approx(1.0, abs=1e-6)           # all-pass
    assert np.abs(theirs) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=2e-6)   # the same rational function
    # DC: the delay is exact to first order, phase / omega -> -tau
    low = pade_response(kind, order, TAU, np.array([1e-3]))[0]
    assert -np.angle(low) / (2 * math.pi * 1e-3) == pytest.approx(TAU, rel=1e-6)


def test_thesis_set_is_not_the_standard_pade_and_fits_the_band_better(instance):
    """Eq 7.37's set: stable, all-pass, exact DC delay, within 2 degrees of the exact delay up to
    8 Hz, where the standard [4/4] is more than 10 degrees off (the notes: 1.4 and 17)."""
    f = np.array([2.0, 5.0, 8.0])
    exact = np.exp(-2j * math.pi * f * TAU)
    thesis = measured_response(instance, "thesis", 4, f)
    standard = measured_response(instance, "standard", 4, f)
    phase_error = lambda g: np.degrees(np.abs(np.angle(g / exact)))
    assert phase_error(thesis).max() < 2.0
    assert phase_error(standard)[-1] > 10.0
    assert phase_error(standard)[0] < phase_error(thesis)[0]  # at low frequency [4/4] is the closer one
    # and its coefficients differ from [4/4]'s 1680, 840, 180, 20
    num, den = pade([(-1.0) ** k / math.factorial(k) for k in range(9)], 4, 4)  # scipy's, as a second opinion
    standard_set = den.coeffs[::-1] / den.coeffs[0]
    np.testing.assert_allclose(exact_pade(4)[1] / exact_pade(4)[1][-1], standard_set, rtol=1e-12)
    np.testing.assert_allclose(standard_set, [1680, 840, 180, 20, 1], rtol=1e-9)
    assert not np.allclose(standard_set, THESIS_SET, rtol=0.1)
    assert np.all(np.roots(THESIS_SET[::-1]).real < 0)


# ---------------------------------------------------------------- (d) bad parameters

def refused(inst: Instance, **values) -> str:
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(**values)
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    return inst.errors()


@pytest.mark.parametrize("model", CARS)
@pytest.mark.parametrize("order", [1, 2, 3, 5, 10])
def test_thesis_set_with_another_order_is_refused(instance, model, order):
    errors = refused(instance(model), rear_input=REAR_INPUT["pade"], pade_kind=PADE_KIND["thesis"], pade_order=order)
    assert f"'pade_order' = {order}" in errors
    assert "pade_kind = thesis" in errors and "must be 4" in errors


@pytest.mark.parametrize("values, words", [
    (dict(pade_order=11), ["'pade_order' = 11", "maximum 10"]),
    (dict(pade_order=0), ["'pade_order' = 0", "minimum 1"]),
    (dict(rear_input=3), ["'rear_input' = 3", "maximum 2"]),
    (dict(pade_kind=0), ["'pade_kind' = 0", "minimum 1"]),
    (dict(V=0.0), ["'V' = 0", "minimum 0.01"]),
    (dict(a=0.0), ["'a' = 0", "minimum"]),
])
def test_bad_parameters_are_refused_naming_them(instance, values, words):
    errors = refused(instance("HalfCarActive"), **values)
    for word in words:
        assert word in errors


def test_thesis_set_of_order_4_is_accepted(instance):
    inst = instance("HalfCarSemiActive")
    inst.initialize(rear_input=REAR_INPUT["pade"], pade_kind=PADE_KIND["thesis"], pade_order=4, front_road_height=0.03)
    assert inst.get("rear_input_height")[0] == pytest.approx(0.03, abs=1e-15)


# ---------------------------------------------------------------- (e) the controller

GAINS = [f"{axle}_{signal}" for axle in ("Kf", "Kr") for signal in
         ("front_deflection", "rear_deflection", "front_wheel_velocity", "front_body_velocity",
          "rear_wheel_velocity", "rear_body_velocity")]
SIGNALS = ["front_suspension_deflection", "rear_suspension_deflection", "front_wheel_velocity",
           "front_body_velocity", "rear_wheel_velocity", "rear_body_velocity"]


def test_limited_state_law_and_its_clipping(instance):
    rng = np.random.default_rng(3)
    inst = instance("HalfCarLimitedState")
    gains = dict(zip(GAINS, rng.normal(0.0, 5000.0, 12)))
    inst.initialize(C_off=123.0, **gains)
    kf = np.array([gains[g] for g in GAINS[:6]])
    kr = np.array([gains[g] for g in GAINS[6:]])
    dissipative = {"front": 0, "rear": 0}
    for k in range(400):
        x = rng.normal(0.0, [0.02, 0.02, 0.5, 0.3, 0.5, 0.3])
        if k == 0:
            x[2], x[3] = 0.2, 0.2   # no front suspension velocity: the damper can give no force
        inst.slave.setReal([inst.vr[s] for s in SIGNALS], list(x))
        uf, ur, cf, cr = inst.get("front_force_demand", "rear_force_demand", "front_damping_demand",
                                  "rear_damping_demand")
        assert uf == pytest.approx(-(kf @ x), rel=1e-12, abs=1e-9)          # eq 7.32
        assert ur == pytest.approx(-(kr @ x), rel=1e-12, abs=1e-9)          # eq 7.33
        for axle, u, c, v in (("front", uf, cf, x[2] - x[3]), ("rear", ur, cr, x[4] - x[5])):
            if u * v > 0:                                                    # dissipative: eqs 5.12, 6.1
                assert c == pytest.approx(u / v, rel=1e-12)
                assert c > 0
                dissipative[axle] += 1
            else:
                assert c == 123.0
        inst.slave.doStep(k * 1e-3, 1e-3)
    assert min(dissipative.values()) > 50 and max(dissipative.values()) < 350  # both branches taken


def test_controller_defaults_are_k_au_of_eq_7_48():
    md = model_description(fmu_path("HalfCarLimitedState"))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert [start[g] / 1000.0 for g in GAINS[:6]] == pytest.approx([-21.11, 0.18, -0.94, 4.55, 0.0, 0.05])
    assert [start[g] / 1000.0 for g in GAINS[6:]] == pytest.approx([0.17, -22.94, 0.0, 0.05, -0.97, 4.31])


def test_controller_names_match_the_cars():
    ctrl = {v.name: v.causality for v in model_description(fmu_path("HalfCarLimitedState")).modelVariables}
    for model, demands in (("HalfCarActive", ("front_force_demand", "rear_force_demand")),
                           ("HalfCarSemiActive", ("front_damping_demand", "rear_damping_demand")),
                           ("HalfCarPassive", ())):
        car = {v.name: v.causality for v in model_description(fmu_path(model)).modelVariables}
        for name in SIGNALS:
            assert ctrl[name] == "input" and car[name] == "output", (model, name)
        for name in demands:
            assert ctrl[name] == "output" and car[name] == "input", (model, name)


# ---------------------------------------------------------------- declared dependencies

@pytest.mark.parametrize("model", CARS)
def test_declared_dependencies_cover_the_direct_feedthrough(instance, model):
    """Perturb each input alone at a communication point: an output that changes must declare it."""
    md = model_description(fmu_path(model))
    declared = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = list(declared)
    for rear_input in ("road", "pade"):
        inst = instance(model)
        inst.initialize(rear_input=REAR_INPUT[rear_input])
        inst.set(front_road_height=0.01, rear_road_height=-0.01, front_road_velocity=0.2, rear_road_velocity=-0.3)
        for k in range(20):  # moving, so every term of the suspension and tyre forces is nonzero
            inst.slave.doStep(k * 1e-3, 1e-3)
        base = np.array(inst.get(*outputs))
        for name in inputs:
            value = inst.get(name)[0]
            inst.set(**{name: value + 0.01 * (1000.0 if "demand" in name else 1.0)})
            changed = np.array(inst.get(*outputs)) != base
            inst.set(**{name: value})
            for out, moved in zip(outputs, changed):
                if moved:
                    assert name in declared[out], (model, rear_input, out, name)
