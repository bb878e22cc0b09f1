"""Chapter 4 control design: Riccati and limited-state laws, their mapping to
the StateFeedback FMU, and the equal-workspace comparison of Fig 4.3."""

from __future__ import annotations


import numpy as np
import pytest
from scipy import interpolate, optimize

from orchestrator.analysis import linear
from orchestrator.control import design, models, sweep

ROAD = sweep.FIG43_ROAD  # G = 5e-6, p = 2.5, n_co = 0.005
V = 20.0
TABLE_9_1 = np.array([-7.239, -0.444, 2.356])  # K2 kN/m, K3 kNs/m, K4 kNs/m


@pytest.fixture(scope="module")
def filtered():
    return models.active_quarter_car(road="filtered", V=V, alpha=0.005)


@pytest.fixture(scope="module")
def integrated():
    return models.active_quarter_car(road="integrated")


# --- designs ------------------------------------------------------------------

def test_table_9_1_gains(filtered):
    result = design.limited_state(filtered, "limited", q1=750.0, q2=75.0, rho=1.0)
    assert result.converged
    np.testing.assert_allclose(result.gains, TABLE_9_1, rtol=1e-3)
    np.testing.assert_array_equal(np.round(result.gains, 3), TABLE_9_1)  # the printed digits
    assert np.all(result.eigenvalues.real < 0)  # its time is measured by `make bench`, not here


@pytest.mark.parametrize("road", ["integrated", "filtered"])
def test_lqr_solves_the_riccati_equation(road):
    model = models.active_quarter_car(road=road)
    result = design.lqr_full_state(model, q1=750.0, q2=75.0)
    dc = models.design_coordinates(model)
    Q = dc.D.T @ np.diag([750.0, 75.0]) @ dc.D
    P, A, B = result.P, dc.A, dc.B
    residual = A.T @ P + P @ A + Q - P @ B @ B.T @ P
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(Q))
    assert np.all(result.eigenvalues.real < 0)
    assert result.grad_norm < 1e-6 * result.J  # the Riccati law is stationary for 4.34
    assert result.law == {"integrated": "thompson", "filtered": "full"}[road]


def test_thompson_transformation_decouples_the_road(integrated):
    S = models.THOMPSON_S
    A_hat = S @ integrated.A @ np.linalg.inv(S)
    # (4.23): x_hat0 neither drives nor is driven, and leaves the index
    assert np.allclose(A_hat[:, 0], 0) and np.allclose(A_hat[0], 0)
    np.testing.assert_allclose(models.PERFORMANCE_D @ np.linalg.inv(S),
                               [[0, -1, 0, 0, 0], [0, 1, -1, 0, 0]], atol=1e-15)
    # (the thesis prints both rows of D S^-1 with the opposite sign; they only enter squared)


@pytest.mark.parametrize("road, M", [("filtered", "limited"), ("integrated", "limited"),
                                     ("integrated", "thompson"), ("filtered", "full")])
def test_analytic_gradient_matches_finite_differences(road, M):
    model = models.active_quarter_car(road=road)
    start = {"limited": TABLE_9_1, "thompson": [-5.0, 8.0, -0.4, 2.0], "full": [-2.0, -5.0, 8.0, -0.4, 2.0]}[M]
    k = np.asarray(start) * 1.1
    J, grad = design.performance_index(model, k, M, q1=750.0, q2=75.0)
    fd = []
    for i in range(k.size):
        h = 1e-6 * abs(k[i])
        e = np.zeros_like(k)
        e[i] = h
        fd.append((design.performance_index(model, k + e, M, 750.0, 75.0)[0]
                   - design.performance_index(model, k - e, M, 750.0, 75.0)[0]) / (2 * h))
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7 * J)


def test_unstable_gains_have_infinite_index(filtered):
    J, _ = design.performance_index(filtered, [7.0, 0.0, 0.0], "limited")  # negative spring
    assert J == np.inf
    with pytest.raises(ValueError, match="do not stabilise"):
        design.limited_state(filtered, "limited", K0=[7.0, 0.0, 0.0])


def test_gradient_search_with_m_4_35_returns_riccati_gains_for_integrated_road(integrated):
    riccati = design.lqr_full_state(integrated, q1=750.0, q2=75.0)
    searched = design.limited_state(integrated, "thompson", q1=750.0, q2=75.0, K0=1.3 * riccati.gains)
    assert searched.converged and searched.iterations > 0
    np.testing.assert_allclose(searched.gains, riccati.gains, rtol=1e-5)


def test_gradient_search_with_m_identity_returns_riccati_gains_for_filtered_road(filtered):
    riccati = design.lqr_full_state(filtered, q1=750.0, q2=75.0)
    searched = design.limited_state(filtered, "full", q1=750.0, q2=75.0, K0=1.2 * riccati.gains)
    assert searched.converged
    np.testing.assert_allclose(searched.gains, riccati.gains, rtol=1e-5)


def test_m_4_35_on_filtered_road_is_a_constrained_law(filtered, integrated):
    """With a filtered road, 4.35 forces the road gain K0 = -(K1 + K2): the
    search then finds neither the five-gain Riccati law nor Thompson's gains."""
    searched = design.limited_state(filtered, "thompson", q1=750.0, q2=75.0)
    assert searched.converged
    thompson = design.lqr_full_state(integrated, q1=750.0, q2=75.0).gains
    five = design.lqr_full_state(filtered, q1=750.0, q2=75.0).gains
    assert np.max(np.abs(searched.gains / thompson - 1)) > 0.05
    # the five-gain law's plant gains equal Thompson's: only K0 differs
    np.testing.assert_allclose(five[1:], thompson, rtol=1e-9)
    assert abs(five[0] + five[1] + five[2]) > 0.5


def test_integrated_road_rejects_absolute_road_measurement(integrated):
    with pytest.raises(ValueError, match="absolute road height"):
        design.limited_state(integrated, "full")


# --- laws on the FMU and in the frequency domain -----------------------------

def test_to_state_feedback_for_each_law():
    assert models.to_state_feedback("limited", TABLE_9_1) == pytest.approx(
        {"K_deflection": -7239.0, "K_body_road": 0.0, "K_road": 0.0,
         "K_wheel_velocity": -444.0, "K_body_velocity": 2356.0})
    k1, k2, k3, k4 = -5.0, 8.0, -0.4, 2.0
    assert models.to_state_feedback("thompson", [k1, k2, k3, k4]) == pytest.approx(
        {"K_deflection": 1e3 * k1, "K_body_road": 1e3 * (k1 + k2), "K_road": 0.0,
         "K_wheel_velocity": 1e3 * k3, "K_body_velocity": 1e3 * k4})
    assert models.to_state_feedback("suboptimal", [k1, k2, k3, k4]) == pytest.approx(
        {"K_deflection": -1e3 * k2, "K_body_road": 0.0, "K_road": 0.0,
         "K_wheel_velocity": 1e3 * k3, "K_body_velocity": 1e3 * k4})
    k0 = -2.0
    assert models.to_state_feedback("full", [k0, k1, k2, k3, k4]) == pytest.approx(
        {"K_deflection": 1e3 * k1, "K_body_road": 1e3 * (k1 + k2), "K_road": 1e3 * (k0 + k1 + k2),
         "K_wheel_velocity": 1e3 * k3, "K_body_velocity": 1e3 * k4})


@pytest.mark.parametrize("law, gains", [("limited", TABLE_9_1), ("thompson", [-5.0, 8.0, -0.4, 2.0]),
                                        ("suboptimal", [-5.0, 8.0, -0.4, 2.0]),
                                        ("full", [-2.0, -5.0, 8.0, -0.4, 2.0])])
def test_si_closed_loop_equals_design_closed_loop(filtered, law, gains):
    """The FMU-parameter route (SI, linear.close_loop) and the thesis-unit
    design model give the same closed loop (1/s and 1/s^2 entries are unit-free)."""
    A_cl = filtered.A - filtered.B @ models.feedback_row(law, gains)[None, :]
    cl = models.closed_loop_model(law, gains)
    np.testing.assert_allclose(cl.A, A_cl[1:, 1:], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(cl.B[:, cl.input_index(linear.ROAD_DISPLACEMENT)], A_cl[1:, 0], atol=1e-9)


def test_close_loop_of_a_passive_law_is_the_passive_car():
    ks, cs = 22000.0, 1500.0
    active = linear.quarter_car_active()
    loop = linear.close_loop(active, {"suspension_deflection": -ks, "suspension_velocity": -cs})
    passive = linear.quarter_car_passive(ks=ks, cs=cs)
    rows = [loop.output_index(name) for name in passive.outputs]
    np.testing.assert_allclose(loop.A, passive.A)
    np.testing.assert_allclose(loop.B, passive.B)
    np.testing.assert_allclose(loop.C[rows], passive.C)
    np.testing.assert_allclose(loop.D[rows], passive.D)
    assert loop.inputs == passive.inputs


def test_close_loop_solves_the_algebraic_loop():
    # u = -m z2'' feeds back an output with direct feedthrough from u
    m, mb = 100.0, 317.5
    active = linear.quarter_car_active(ks=22000.0, cs=1500.0)
    loop = linear.close_loop(active, {"body_acc": m})
    acc, force = loop.output_index("body_acc"), loop.output_index("actuator_force")
    # the loop equation holds for the closed-loop outputs ...
    np.testing.assert_allclose(loop.C[force], -m * loop.C[acc])
    np.testing.assert_allclose(loop.D[force], -m * loop.D[acc], atol=1e-12)
    # ... and the body moves as if its mass were mb + m
    passive = linear.quarter_car_passive(ks=22000.0, cs=1500.0)
    np.testing.assert_allclose(loop.C[acc], passive.C[passive.output_index("body_acc")] * mb / (mb + m))
    with pytest.raises(ValueError, match="not an output or state"):
        linear.close_loop(active, {"nonsense": 1.0})


def test_table_9_1_law_beats_passive_at_equal_workspace():
    active = linear.criteria(models.closed_loop_model("limited", TABLE_9_1), ROAD, V)
    assert all(np.isfinite(active))
    # a passive car with the Table 3.1 spring, damper tuned to the same SWS
    cs = np.exp(optimize.brentq(
        lambda lc: linear.rms(linear.quarter_car_passive(cs=np.exp(lc)), ROAD, V, "suspension_deflection")
        - active.sws, np.log(100.0), np.log(5000.0)))
    passive = linear.criteria(linear.quarter_car_passive(cs=cs), ROAD, V)
    assert passive.sws == pytest.approx(active.sws, rel=1e-6)
    assert active.acc < 0.5 * passive.acc


# --- Fig 4.3 --------------------------------------------------------------------

@pytest.fixture(scope="module")
def curves():
    return {"thompson": sweep.equal_workspace("thompson", np.logspace(0, 5, 21)),
            "full": sweep.equal_workspace("full", [200.0, 1e3, 3e3, 1e4, 3e4])}


def test_equal_workspace_points_hit_the_target(curves):
    assert len(curves["thompson"]) == 21 and len(curves["full"]) == 5
    for frame in curves.values():
        np.testing.assert_allclose(frame["sws"], 0.029, rtol=1e-3)


def test_limited_state_point_hits_the_target():
    frame = sweep.equal_workspace("limited", [300.0])
    assert frame["converged"].all()
    np.testing.assert_allclose(frame["sws"], 0.029, rtol=1e-3)


def test_five_gain_curve_lies_below_thompson(curves):
    """Five-gain ACC at equal DTL: about 5 % below Thompson's when weighted
    toward comfort, the gap closing toward road holding; from q1 = 3e4 on the
    two coincide to within 0.1 % (the five-gain law is not below there)."""
    thompson, five = curves["thompson"], curves["full"]
    order = np.argsort(thompson["dtl"].to_numpy())
    acc_thompson = interpolate.PchipInterpolator(thompson["dtl"].to_numpy()[order],
                                                 thompson["acc"].to_numpy()[order])
    ratio = five["acc"].to_numpy() / acc_thompson(five["dtl"].to_numpy()) - 1.0
    comfort = five["q1"].to_numpy() <= 1e4
    assert np.all(ratio[comfort] < -0.01)
    assert ratio.min() < -0.04
    assert np.all(ratio < 0.002)


def test_plot_fig43_writes_png(curves, tmp_path):
    path = sweep.plot_fig43(curves, tmp_path / "fig43.png")
    assert path.stat().st_size > 1000
