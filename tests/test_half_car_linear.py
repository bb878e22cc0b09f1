"""SI half-car models (thesis 7.7-7.17): matrices, decoupling, the delayed rear road,
closed loops under the 2x6 limited-state law, and exact criteria."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.analysis import half_car as hc
from orchestrator.analysis import linear, road_spectra

THESIS = tomllib.loads((Path(__file__).resolve().parents[1] / "orchestrator" / "data"
                        / "thesis_tables.toml").read_text())
T71 = THESIS["table7.1"]
ROAD = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
V = 20.0

FMU_OUTPUTS = [f"{end}_{name}" for end in ("front", "rear") for name in (
    "wheel_displacement", "body_displacement", "wheel_velocity", "body_velocity", "wheel_acceleration",
    "body_acceleration", "suspension_deflection", "suspension_velocity", "tyre_load")] + [
    "bounce", "pitch", "pitch_acceleration"]


def test_defaults_are_table_7_1():
    kw = dict(mb=690.0, ib=1222.0, mwf=40.5, mwr=45.4, ktf=192e3, ktr=192e3, ksf=17e3, ksr=22e3, csf=1500.0,
              csr=1500.0, a=1.25, b=1.51)
    assert kw == pytest.approx(dict(mb=T71["Mbh"] * 1e3, ib=T71["Ib"] * 1e3, mwf=T71["Mwf"] * 1e3, mwr=T71["Mwr"] * 1e3,
                      ktf=T71["Ktf"] * 1e3, ktr=T71["Ktr"] * 1e3, ksf=T71["Ksf"] * 1e3, ksr=T71["Ksr"] * 1e3,
                      csf=T71["Csf"] * 1e3, csr=T71["Csr"] * 1e3, a=T71["a"], b=T71["b"]), rel=1e-14)
    default = hc.half_car_passive()
    explicit = hc.half_car_passive(**kw)
    np.testing.assert_array_equal(default.A, explicit.A)
    assert hc.WHEELBASE == T71["l"] == pytest.approx(T71["a"] + T71["b"])


def test_names():
    passive, active = hc.half_car_passive(), hc.half_car_active()
    assert passive.outputs == tuple(FMU_OUTPUTS)
    assert active.outputs == tuple(FMU_OUTPUTS) + ("front_actuator_force", "rear_actuator_force")
    assert passive.inputs == ("front_road_displacement", "front_road_velocity", "rear_road_displacement",
                              "rear_road_velocity")
    assert active.inputs == passive.inputs + ("front_force", "rear_force")


def _eq_7_13(mb=690.0, ib=1222.0, mwf=40.5, mwr=45.4, ktf=192e3, ktr=192e3, ksf=17e3, ksr=22e3, csf=1500.0,
             csr=1500.0, a=1.25, b=1.51):
    """MX_hp and MXD_hp of eq 7.13 with the corrected s2 = 1/M_bh - a b / I_b."""
    s1, s2, s3 = 1 / mb + a * a / ib, 1 / mb - a * b / ib, 1 / mb + b * b / ib
    MX = np.array([[(ktf + ksf) / mwf, -ksf / mwf, 0, 0],
                   [-ksf * s1, ksf * s1, -ksr * s2, ksr * s2],
                   [0, 0, (ktr + ksr) / mwr, -ksr / mwr],
                   [-ksf * s2, ksf * s2, -ksr * s3, ksr * s3]])
    MXD = np.array([[csf / mwf, -csf / mwf, 0, 0],
                    [-csf * s1, csf * s1, -csr * s2, csr * s2],
                    [0, 0, csr / mwr, -csr / mwr],
                    [-csf * s2, csf * s2, -csr * s3, csr * s3]])
    return MX, MXD, (s1, s2, s3)


def test_passive_matrices_are_eq_7_13():
    car = hc.half_car_passive()
    MX, MXD, (s1, s2, s3) = _eq_7_13()
    # x' = [[0, I], [-MX, -MXD]] x + ... (2.11 -> 2.19 with MXDD = I)
    np.testing.assert_allclose(car.A[:4], np.hstack([np.zeros((4, 4)), np.eye(4)]))
    np.testing.assert_allclose(car.A[4:, :4], -MX, rtol=1e-14)
    np.testing.assert_allclose(car.A[4:, 4:], -MXD, rtol=1e-14)
    # the road enters the wheels only, by Kt/Mw (MU of 7.13 shows the pattern, the coefficient is in 2.11's MX)
    B = car.B[:, [car.input_index("front_road_displacement"), car.input_index("rear_road_displacement")]]
    np.testing.assert_allclose(B, np.array([[0, 0]] * 4 + [[192e3 / 40.5, 0], [0, 0], [0, 192e3 / 45.4], [0, 0]]))
    # the corrected coupling term is small and negative: the car is nearly decoupled (I_b ~ M_bh a b)
    assert s2 == pytest.approx(-0.0953e-3, abs=1e-7) and abs(s2) < 0.07 * s1  # -0.0953 1/t


def test_active_matrices_are_eq_7_16_and_7_17():
    car = hc.half_car_active()
    _, _, (s1, s2, s3) = _eq_7_13()
    MX_ha = np.diag([192e3 / 40.5, 0, 192e3 / 45.4, 0])
    np.testing.assert_allclose(car.A[4:, :4], -MX_ha)
    np.testing.assert_allclose(car.A[4:, 4:], 0.0)
    MF = np.array([[-1 / 40.5, 0], [s1, s2], [0, -1 / 45.4], [s2, s3]])  # 7.17 with 1/Mw on the wheel rows
    np.testing.assert_allclose(car.B[4:, [car.input_index("front_force"), car.input_index("rear_force")]], MF,
                               rtol=1e-14)


def test_bounce_and_pitch():
    car = hc.half_car_passive()
    a, b = 1.25, 1.51
    C = {name: car.C[car.output_index(name)] for name in ("bounce", "pitch", "front_body_displacement",
                                                          "rear_body_displacement")}
    # z2 = zb - a theta, z4 = zb + b theta (7.5-7.6)
    np.testing.assert_allclose(C["bounce"] - a * C["pitch"], C["front_body_displacement"], atol=1e-15)
    np.testing.assert_allclose(C["bounce"] + b * C["pitch"], C["rear_body_displacement"], atol=1e-15)
    # 7.3-7.4 from the accelerations: Mb zb'' = Ff + Fr, Ib theta'' = -a Ff + b Fr
    act = hc.half_car_active()
    i = act.output_index("pitch_acceleration")
    uf, ur = act.input_index("front_force"), act.input_index("rear_force")
    assert act.D[i, uf] == pytest.approx(-a / 1222.0) and act.D[i, ur] == pytest.approx(b / 1222.0)


@pytest.fixture(scope="module")
def decoupled():
    mb, a, b = 690.0, 1.25, 1.51
    car = hc.half_car_passive(ib=mb * a * b)
    front = linear.quarter_car_passive(mb=mb * b / (a + b), mw=40.5, ks=17e3, cs=1500.0)
    rear = linear.quarter_car_passive(mb=mb * a / (a + b), mw=45.4, ks=22e3, cs=1500.0)
    return car, front, rear


def test_decoupled_half_car_is_two_quarter_cars(decoupled):
    """With I_b = M_bh a b (s2 = 0) each end is a quarter car of body mass M_bh b/l (front)
    or M_bh a/l (rear), whatever the other road does."""
    car, front, rear = decoupled
    f = np.geomspace(0.1, 30.0, 60)
    G = linear.transfer_matrix(car, f)
    names = {"body_acc": "body_acceleration", "tyre_load": "tyre_load",
             "suspension_deflection": "suspension_deflection", "wheel_acc": "wheel_acceleration"}
    for end, quarter, own, other in (("front", front, 0, 2), ("rear", rear, 2, 0)):
        Hq = linear.transfer_matrix(quarter, f)
        for q_name, h_name in names.items():
            i, iq = car.output_index(f"{end}_{h_name}"), quarter.output_index(q_name)
            np.testing.assert_allclose(G[:, i, own], Hq[:, iq, 0], rtol=1e-10, atol=1e-12 * np.abs(Hq[:, iq, 0]).max())
            np.testing.assert_allclose(G[:, i, other], 0.0, atol=1e-12 * np.abs(Hq[:, iq, 0]).max())
    crit = hc.criteria(car, ROAD, V)
    for end, quarter in (("front", front), ("rear", rear)):
        np.testing.assert_allclose(getattr(crit, end), linear.criteria(quarter, ROAD, V), rtol=1e-10)


@pytest.mark.parametrize("ct", [0.0, 100.0])
def test_exact_delay_and_high_order_pade_agree_at_low_frequency(ct):
    """The cascaded Pade [10/10] rear road matches the exactly delayed one to ~1e-9 below
    5 Hz (also with tyre damping, which needs the delayed road velocity x0r' too); the
    order-4 sets to about their phase error there (0.7 and 1.4 degrees, 0.012 and 0.024 rad)."""
    car = hc.half_car_passive(ctf=ct, ctr=ct)
    tau = hc.wheelbase_delay(V)
    f = np.linspace(0.1, 5.0, 50)
    exact = hc.frequency_response(car, f, delay=tau)
    for order, kind, tol in ((10, "standard", 1e-9), (4, "standard", 1.5e-2), (4, "thesis", 3e-2)):
        pade_car = hc.pade_rear_road(car, V, order=order, kind=kind)
        assert pade_car.inputs == ("front_road_displacement", "front_road_velocity")
        assert pade_car.states[-order:] == tuple(f"pade_{k + 1}" for k in range(order))
        approx = hc.frequency_response(pade_car, f)
        for name in ("rear_body_acceleration", "rear_tyre_load", "rear_suspension_deflection", "pitch"):
            scale = np.abs(exact[name]).max()
            np.testing.assert_allclose(approx[name], exact[name], rtol=0, atol=tol * scale, err_msg=f"{kind} {name}")
        # the front end sees the rear road only through the body: agreement there too
        np.testing.assert_allclose(approx["front_tyre_load"], exact["front_tyre_load"], rtol=tol)
    with pytest.raises(ValueError, match="wheelbase delay"):
        hc.frequency_response(car, f)


def test_criteria_exact_vs_pade_rear_road():
    car = hc.half_car_passive()
    exact = hc.criteria(car, ROAD, V)
    pade10 = hc.criteria(hc.pade_rear_road(car, V, order=10), ROAD, V)
    for end in ("front", "rear"):
        np.testing.assert_allclose(getattr(pade10, end), getattr(exact, end), rtol=1e-6)
    # the passive half car's rear end is close to the Table 3.1 quarter car (same rear data):
    # ACC 2.20, DTL 1.31, SWS 0.029 at 20 m/s
    assert exact.rear.acc == pytest.approx(2.33, abs=0.01) and exact.rear.dtl == pytest.approx(1.315, abs=0.005)
    assert exact.rear.sws == pytest.approx(0.0288, abs=0.0005)


def test_controller_parameters_and_active_minus_spring():
    K = np.arange(12.0).reshape(2, 6) - 5.0
    p = hc.controller_parameters(K)
    assert list(p) == ["Kf_front_deflection", "Kf_rear_deflection", "Kf_front_wheel_velocity",
                       "Kf_front_body_velocity", "Kf_rear_wheel_velocity", "Kf_rear_body_velocity",
                       "Kr_front_deflection", "Kr_rear_deflection", "Kr_front_wheel_velocity",
                       "Kr_front_body_velocity", "Kr_rear_wheel_velocity", "Kr_rear_body_velocity"]
    assert list(p.values()) == pytest.approx(list(K.ravel() * 1e3))
    K_SC = np.array(THESIS["eq7.51.K_SC"]["K"])
    damper = hc.active_minus_spring(K_SC)
    np.testing.assert_allclose(damper - K_SC, [[17.0, 0, 0, 0, 0, 0], [0, 22.0, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match="2x6"):
        hc.controller_parameters(np.zeros(6))


def test_a_passive_law_closes_to_the_passive_car():
    """u = -K y with K the springs and dampers (u_f = Ksf (z1 - z2) + Csf (z1' - z2'), ...) on the
    bare active car is the passive car."""
    K = np.array([[-17.0, 0.0, -1.5, 1.5, 0.0, 0.0], [0.0, -22.0, 0.0, 0.0, -1.5, 1.5]])
    loop = hc.close_loop(hc.half_car_active(), hc.controller_parameters(K))
    passive = hc.half_car_passive()
    rows = [loop.output_index(name) for name in passive.outputs]
    np.testing.assert_allclose(loop.A, passive.A, rtol=1e-12)
    np.testing.assert_allclose(loop.B, passive.B, rtol=1e-12)
    np.testing.assert_allclose(loop.C[rows], passive.C, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(loop.D[rows], passive.D, rtol=1e-12, atol=1e-9)
    assert loop.inputs == passive.inputs
    # the actuator-force outputs are the law itself
    force = loop.C[loop.output_index("front_actuator_force")]
    np.testing.assert_allclose(force, 17e3 * (np.eye(8)[0] - np.eye(8)[1]) + 1.5e3 * (np.eye(8)[4] - np.eye(8)[5]))
    with pytest.raises(ValueError, match="unknown controller parameters"):
        hc.close_loop(hc.half_car_active(), {"K_deflection": 1.0})


def test_semi_active_law_on_the_sprung_car_equals_the_active_law():
    """The active-minus-spring gains on the car with its springs give the same closed loop as the
    active gains on the bare car (eq 7.51's note)."""
    K_SC = np.array(THESIS["eq7.51.K_SC"]["K"])
    active = hc.close_loop(hc.half_car_active(), hc.controller_parameters(K_SC))
    semi = hc.close_loop(hc.half_car_active(ksf=17e3, ksr=22e3), hc.controller_parameters(hc.active_minus_spring(K_SC)))
    np.testing.assert_allclose(semi.A, active.A, rtol=1e-12, atol=1e-9)
