"""Chapter 7 designs: uncorrelated, Pade-correlated and exact-delay limited-state laws of the
half car, and their evaluation with the exactly delayed rear road.

Conditions throughout (the issue's acceptance criteria): filtered white-noise design road
alpha = 0.005, V = 20 m/s, rho = 1; criteria on G = 5e-6, p = 2.5 (n_co = 0.005), 0.15-15 Hz."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import interpolate, linalg

from orchestrator.analysis import road_spectra
from orchestrator.control import design as qdesign
from orchestrator.control import half_car as ch
from orchestrator.control.search import stable_search

THESIS = tomllib.loads((Path(__file__).resolve().parents[1] / "orchestrator" / "data"
                        / "thesis_tables.toml").read_text())
K_AU = np.array(THESIS["eq7.48.K_AU"]["K"])
K_AC = np.array(THESIS["eq7.49.K_AC"]["K"])
K_SU = np.array(THESIS["eq7.50.K_SU"]["K"])
ROAD = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
V = 20.0
AC_WEIGHTS = dict(q_tyre=THESIS["eq7.49.K_AC"]["q_tyre"], q_suspension=THESIS["eq7.49.K_AC"]["q_suspension"])


@pytest.fixture(scope="module")
def uncorrelated():
    return ch.design_model("active", "uncorrelated", V=V, alpha=0.005)


@pytest.fixture(scope="module")
def exact():
    return ch.design_model("active", "exact", V=V, alpha=0.005)


@pytest.fixture(scope="module")
def au(uncorrelated):
    w = THESIS["eq7.48.K_AU"]
    return ch.limited_state(uncorrelated, q_tyre=w["q_tyre"], q_suspension=w["q_suspension"], rho=w["rho"])


# --- design models --------------------------------------------------------------

def test_uncorrelated_model_is_eq_7_28(uncorrelated):
    m = uncorrelated
    s1, s2, s3 = 1 / 0.69 + 1.25**2 / 1.222, 1 / 0.69 - 1.25 * 1.51 / 1.222, 1 / 0.69 + 1.51**2 / 1.222
    A = np.zeros((10, 10))
    A[:4, 4:8] = np.eye(4)
    A[4, 0], A[6, 2] = -192 / 0.0405, -192 / 0.0454       # -MX_ha (7.16)
    A[4, 8], A[6, 9] = 192 / 0.0405, 192 / 0.0454         # B1 (the road)
    A[8, 8] = A[9, 9] = -2 * np.pi * V * 0.005            # F_w (7.27)
    B = np.zeros((10, 2))
    B[4:8] = [[-1 / 0.0405, 0], [s1, s2], [0, -1 / 0.0454], [s2, s3]]   # MF_ha (7.17)
    np.testing.assert_allclose(m.A, A, rtol=1e-14)
    np.testing.assert_allclose(m.B, B, rtol=1e-14)
    np.testing.assert_array_equal(m.Bw[8:], np.eye(2))
    D = np.zeros((4, 10))
    D[0, [0, 8]] = [-1, 1]
    D[1, [0, 1]] = [1, -1]
    D[2, [2, 9]] = [-1, 1]
    D[3, [2, 3]] = [1, -1]
    np.testing.assert_array_equal(m.D, D)                  # (7.29)


def test_semi_active_and_pade_models():
    semi = ch.design_model("semi_active", "uncorrelated")
    assert semi.states[8:] == ("front_damper_force", "rear_damper_force", "front_road", "rear_road")
    np.testing.assert_allclose(semi.A[8:10, 8:10], -np.eye(2) / 0.001)
    # body-acceleration rows of D (7.31): z2'' = s1 (Ksf (z1 - z2) + xuf) + s2 (Ksr (z3 - z4) + xur)
    s1, s2 = 1 / 0.69 + 1.25**2 / 1.222, 1 / 0.69 - 1.25 * 1.51 / 1.222
    np.testing.assert_allclose(semi.D[2, [0, 1, 2, 3, 8, 9]], [17 * s1, -17 * s1, 22 * s2, -22 * s2, s1, s2])
    pade = ch.design_model("active", "pade", order=4, approximation="thesis")
    assert pade.A.shape == (14, 14) and pade.Bw.shape == (14, 1)
    # with no feedback the rear road's transfer from the front noise is the Pade delay times the front road's
    tau, fw = pade.tau, pade.f_w
    assert tau == pytest.approx(2.76 / V)
    s = 2j * np.pi * 3.0
    x = np.linalg.solve(s * np.eye(14) - pade.A, pade.Bw[:, 0])
    alpha = np.array([1072 / tau**4, 536 / tau**3, 120 / tau**2, 13.55 / tau, 1])[::-1]
    assert x[9] / x[8] == pytest.approx(np.polyval(alpha, -s) / np.polyval(alpha, s), rel=1e-10)
    assert x[8] == pytest.approx(1 / (s - fw), rel=1e-12)


# --- the index and its gradient -----------------------------------------------------

def _fd(f, K, h=1e-5):
    g = np.zeros_like(K)
    for i in range(K.shape[0]):
        for j in range(K.shape[1]):
            e = np.zeros_like(K)
            e[i, j] = h * max(abs(K[i, j]), 0.5)  # not too small on the zero gains: J has ~13 digits
            g[i, j] = (f(K + e) - f(K - e)) / (2 * e[i, j])
    return g


@pytest.mark.parametrize("road", ["uncorrelated", "pade", "exact"])
def test_analytic_gradient_matches_finite_differences(road):
    model = ch.design_model("active", road)
    J, grad = ch.performance_index(model, K_AC, **AC_WEIGHTS)
    fd = _fd(lambda K: ch.performance_index(model, K, **AC_WEIGHTS)[0], K_AC)
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6 * J)


def test_exact_delay_index_is_the_closed_form(exact):
    """The frequency-domain quadrature against an independent closed form: with v_r(t) = v_f(t - tau),
    J = b_f' Wo b_f + b_r' Wo b_r + 2 b_f' expm(A_cl' tau) Wo b_r (Wo the observability Gramian of Q_cl)."""
    q = ch.weights(exact, **AC_WEIGHTS)
    for K in (K_AU, K_AC):
        J = ch.exact_delay_index(exact, K, q=q).J
        A = exact.A - exact.B @ K @ exact.M
        Q = exact.D.T @ np.diag(q) @ exact.D + exact.M.T @ K.T @ K @ exact.M
        Wo = qdesign.lyap(A.T, Q)
        b_f, b_r = exact.Bw[:, 0], exact.Bw_rear
        closed = b_f @ Wo @ b_f + b_r @ Wo @ b_r + 2 * b_f @ linalg.expm(A.T * exact.tau) @ Wo @ b_r
        assert J == pytest.approx(closed, rel=1e-6)
    # and the Pade-model index tends to it as the order grows
    J = ch.exact_delay_index(exact, K_AC, q=q)[0]
    errors = [abs(ch.performance_index(ch.design_model("active", "pade", order=N), K_AC, **AC_WEIGHTS)[0] - J)
              for N in (2, 4, 8, 12)]
    assert all(b < a for a, b in zip(errors, errors[1:])) and errors[-1] < 1e-6 * J


# --- K_AU (7.48) and K_SU (7.50) ---------------------------------------------------------

@pytest.mark.xfail(strict=True, reason="K_AU[1, 3] (rear force on front body velocity) of the converged design "
                                       "is 0.0567, printed 0.05; the other 11 gains match (see the next test)")
def test_k_au_reproduced_to_the_printed_digits(au):
    np.testing.assert_array_equal(np.round(au.K, 2) + 0.0, K_AU)


def test_k_au_design(au, uncorrelated):
    """The converged uncorrelated design at q = 4700 (tyre), 300 (suspension), rho = 1 gives
    11 of K_AU's 12 printed gains; the twelfth, K[1, 3] = 0.0567 (printed 0.05), lies along the
    index's flattest direction (the cross gains of the nearly decoupled car): holding it at
    0.0549 (the largest value printed as 0.05) and re-optimising the rest raises J by ~1e-9
    relative, so it is not determined to two decimals by the index."""
    assert au.converged and au.grad_norm < 1e-6 * au.J
    assert np.all(au.eigenvalues.real < 0)
    match = np.round(au.K, 2) + 0.0 == K_AU
    assert match.sum() == 11 and not match[1, 3]
    assert au.K[1, 3] == pytest.approx(0.0567, abs=5e-4)
    Qx = uncorrelated.D.T @ np.diag(au.q) @ uncorrelated.D
    W = uncorrelated.Bw @ uncorrelated.Bw.T
    K0 = au.K.copy()
    K0[1, 3] = 0.0549
    free = np.ones((2, 6), dtype=bool)
    free[1, 3] = False
    held = stable_search(lambda K: qdesign.quadratic_index(uncorrelated.A, uncorrelated.B, W, Qx, np.eye(2),
                                                           uncorrelated.M, K), K0, free=free)
    assert held.converged
    assert 0 < held.J / au.J - 1 < 1e-8
    # the printed K_AU itself is within 1e-5 of the optimum
    assert 0 < ch.performance_index(uncorrelated, K_AU, 4700, 300)[0] / au.J - 1 < 1e-5


def test_k_su_reproduced_to_the_printed_digits():
    """The uncorrelated semi-active design (springs and damper-force states in the model, 7.31)
    at q = 5750 (tyre), 50 (suspension), 0.1 (body acceleration), rho = 1 gives eq 7.50."""
    w = THESIS["eq7.50.K_SU"]
    d = ch.limited_state(ch.design_model("semi_active", "uncorrelated"), q_tyre=w["q_tyre"],
                         q_suspension=w["q_suspension"], q_body=w["q_body"], rho=1.0)
    assert d.converged
    np.testing.assert_array_equal(np.round(d.K, 2) + 0.0, K_SU)


def test_decoupled_start_is_two_quarter_cars():
    K0 = ch.decoupled_start()
    assert np.all(K0[0, [1, 4, 5]] == 0) and np.all(K0[1, [0, 2, 3]] == 0)
    np.testing.assert_allclose(K0, K_AU * (np.abs(K_AU) > 0.5), atol=0.25)


# --- K_AC (7.49) with the exact delay -----------------------------------------------------

@pytest.fixture(scope="module")
def evaluations():
    return {"AU": ch.evaluate(K_AU, ROAD, V, **AC_WEIGHTS), "AC": ch.evaluate(K_AC, ROAD, V, **AC_WEIGHTS)}


@pytest.fixture(scope="module")
def family(uncorrelated):
    """Uncorrelated designs through K_AU: q_tyre varied, q_suspension = 300, rear criteria
    with the exact delay (the family Fig 7.2's uncorrelated curve is drawn from)."""
    rows = []
    for q_tyre in (4000.0, 4400.0, 4700.0, 5000.0, 5500.0):
        d = ch.limited_state(uncorrelated, q_tyre=q_tyre, q_suspension=300.0)
        assert d.converged
        rows.append((q_tyre, ch.evaluate(d.K, ROAD, V).rear))
    return rows


def test_k_ac_against_k_au_at_equal_rear_dtl(evaluations, family):
    """K_AC: rear ACC 1.344, DTL 1.390, SWS 0.0282; K_AU: 1.634, 1.399, 0.0291 (exact delay).
    Directly, K_AC has 17.8 % less rear ACC at 0.7 % less rear DTL; on the uncorrelated
    family through K_AU, interpolated to K_AC's rear DTL, 18.7 % less: "about 18 %" holds
    to within a point either way."""
    au, ac = evaluations["AU"].rear, evaluations["AC"].rear
    assert ac.dtl == pytest.approx(1.39, abs=0.005)                      # the notes' 1.39 kN
    assert ac.dtl == pytest.approx(au.dtl, rel=0.01)                      # "similar tyre load" (section 7.4)
    direct = 1 - ac.acc / au.acc
    dtl = np.array([c.dtl for _, c in family])
    acc = np.array([c.acc for _, c in family])
    order = np.argsort(dtl)
    acc_at = float(interpolate.PchipInterpolator(dtl[order], acc[order])(ac.dtl))
    # K_AU as printed lies on the family (0.1 % below it: its gains are rounded)
    assert float(interpolate.PchipInterpolator(dtl[order], acc[order])(au.dtl)) == pytest.approx(au.acc, rel=2e-3)
    at_equal_dtl = 1 - ac.acc / acc_at
    assert direct == pytest.approx(0.18, abs=0.01)
    assert at_equal_dtl == pytest.approx(0.18, abs=0.01)
    assert at_equal_dtl == pytest.approx(0.187, abs=0.002) and direct == pytest.approx(0.178, abs=0.002)


@pytest.fixture(scope="module")
def exact_design():
    return ch.exact_delay_design(V=V, alpha=0.005, **AC_WEIGHTS)


@pytest.fixture(scope="module")
def pade_designs():
    out = {}
    for kind in ("standard", "thesis"):
        model = ch.design_model("active", "pade", order=4, approximation=kind)
        out[kind] = (model, ch.limited_state(model, held=ch.FRONT_ON_REAR, **AC_WEIGHTS))
    return out


def test_exact_delay_design_reaches_k_ac(exact_design, evaluations):
    """Optimised against the exact-delay index (q = 5000, 400, front gains on rear measurements
    held at zero as in 7.49): J_exact 480.6 against K_AC's 494.5 (K_AC is 2.9 % above)."""
    d = exact_design
    assert d.converged and d.road == "exact"
    assert d.grad_norm < 1e-6 * d.J
    assert np.all(d.K[ch.FRONT_ON_REAR] == 0)
    J_ac = evaluations["AC"].J_exact
    assert d.J <= J_ac
    assert J_ac / d.J - 1 == pytest.approx(0.029, abs=0.005)             # "within about 3 %"
    assert ch.evaluate(d.K, ROAD, V, **AC_WEIGHTS).J_exact == pytest.approx(d.J, rel=1e-12)


def test_pade_designs_with_the_exact_delay(pade_designs, exact_design, evaluations):
    """Converged Pade-model designs (same weights, zero front-on-rear gains) beat K_AC on their
    own index but not with the exact delay: the standard [4/4] design's rear DTL is 3.8 kN
    (J_exact 1273), the thesis set's 1.59 kN (J_exact 523), against K_AC's 1.39 kN (494.5) and
    the exact-delay design's 1.29 kN (480.6)."""
    J_ac = evaluations["AC"].J_exact
    results = {}
    for kind, (model, d) in pade_designs.items():
        assert d.converged and np.all(d.K[ch.FRONT_ON_REAR] == 0)
        assert d.J < ch.performance_index(model, K_AC, **AC_WEIGHTS)[0]  # K_AC is not a minimum of its Pade index
        results[kind] = ch.evaluate(d.K, ROAD, V, **AC_WEIGHTS)
        assert results[kind].J_exact > J_ac > exact_design.J
    assert results["standard"].rear.dtl == pytest.approx(3.8, abs=0.1)
    assert results["thesis"].rear.dtl == pytest.approx(1.59, abs=0.02)
    assert results["thesis"].J_exact < results["standard"].J_exact
    rear = ch.evaluate(exact_design.K, ROAD, V, **AC_WEIGHTS).rear
    assert rear.dtl < evaluations["AC"].rear.dtl


def test_held_gains_and_errors(uncorrelated):
    d = ch.limited_state(uncorrelated, held=ch.FRONT_ON_REAR)
    assert d.converged and np.all(d.K[ch.FRONT_ON_REAR] == 0) and np.all(d.held == ch.FRONT_ON_REAR)
    with pytest.raises(ValueError, match="q_body"):
        ch.weights(uncorrelated, q_body=0.1)
    with pytest.raises(ValueError, match="own delay"):
        ch.exact_delay_index(ch.design_model("active", "pade"), K_AC)
    with pytest.raises(ValueError, match="do not stabilise"):
        ch.limited_state(uncorrelated, K0=-K_AU)


def test_design_closed_loop_equals_the_si_closed_loop(uncorrelated):
    """The design model under K and the SI half car under the controller parameters of K
    are the same closed loop (entries in 1/s and 1/s^2 are unit-free)."""
    A_cl = uncorrelated.A - uncorrelated.B @ K_AC @ uncorrelated.M
    si = ch.closed_loop_model(K_AC)
    np.testing.assert_allclose(si.A, A_cl[:8, :8], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(si.B[:, si.input_index("front_road_displacement")], A_cl[:8, 8], atol=1e-9)
