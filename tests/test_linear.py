import numpy as np
import pytest
from scipy import integrate

from orchestrator.analysis import linear
from orchestrator.analysis import road_spectra as rs
from orchestrator.analysis.weighting import psd_weight, table22_weight

ROAD = rs.SingleSlope(G=5e-6, p=2.5, n_co=0.005)


@pytest.fixture(scope="module")
def car():
    return linear.quarter_car_passive()


# --- road spectra -----------------------------------------------------------

def test_single_slope_temporal_form():
    f = np.array([0.2, 1.0, 7.0])
    V = 20.0
    np.testing.assert_allclose(ROAD.psd_frequency(f, V), 5e-6 * V**1.5 / f**2.5, rtol=1e-12)


def test_cutoff_holds_psd_constant():
    n = np.array([1e-4, 1e-3, 0.005])
    np.testing.assert_allclose(ROAD.psd_wavenumber(n), 5e-6 * 0.005**-2.5)
    assert np.isinf(rs.SingleSlope(1e-6, 2.0).psd_wavenumber(0.0))


def test_two_slope():
    r = rs.TwoSlope(G=1e-5, n0=0.1, p1=2.0, p2=3.0)
    assert r.psd_wavenumber(0.1) == pytest.approx(1e-5)
    assert r.psd_wavenumber(0.05) == pytest.approx(1e-5 * 4)
    assert r.psd_wavenumber(0.2) == pytest.approx(1e-5 / 8)
    same = rs.TwoSlope(G=1e-5, n0=0.1, p1=2.5, p2=2.5, n_co=0.01)
    single = rs.SingleSlope(G=1e-5 * 0.1**2.5, p=2.5, n_co=0.01)
    n = np.geomspace(1e-3, 10, 30)
    np.testing.assert_allclose(same.psd_wavenumber(n), single.psd_wavenumber(n), rtol=1e-12)


def test_iso8608_classes():
    assert rs.iso8608("A").psd_wavenumber(0.1) == pytest.approx(16e-6)
    assert rs.iso8608("h").psd_wavenumber(0.1) == pytest.approx(262144e-6)
    ratio = rs.iso8608("C").psd_wavenumber(1.0) / rs.iso8608("B").psd_wavenumber(1.0)
    assert ratio == pytest.approx(4.0)
    # temporal mapping S(f) = S(n=f/V)/V
    assert rs.iso8608("B").psd_frequency(1.0, 10.0) == pytest.approx(64e-6 / 10.0)
    with pytest.raises(ValueError):
        rs.iso8608("Z")


# --- model --------------------------------------------------------------------

def _hand_response(f, mb=317.5, mw=45.4, ks=22000.0, cs=1500.0, kt=192000.0, ct=0.0):
    """Quarter-car responses to x0 by Cramer's rule on the Laplace equations."""
    s = 2j * np.pi * f
    a11 = mw * s**2 + (cs + ct) * s + ks + kt
    a12 = -(cs * s + ks)
    a22 = mb * s**2 + cs * s + ks
    det = a11 * a22 - a12**2
    rhs = ct * s + kt
    z1 = rhs * a22 / det
    z2 = -a12 * rhs / det
    return {"body_acc": s**2 * z2, "tyre_load": rhs * (1 - z1),
            "suspension_deflection": z1 - z2, "body_displacement": z2,
            "wheel_displacement": z1, "suspension_velocity": s * (z1 - z2),
            "wheel_acc": s**2 * z1}


@pytest.mark.parametrize("ct", [0.0, 100.0])
def test_frequency_response_matches_hand_derivation(ct):
    f = np.geomspace(0.05, 50, 200)
    H = linear.frequency_response(linear.quarter_car_passive(ct=ct), f)
    for name, h in _hand_response(f, ct=ct).items():
        np.testing.assert_allclose(H[name], h, rtol=1e-9, err_msg=name)


def test_low_frequency_limits(car):
    # The car follows a very slow road: body and wheel move with it.
    H = linear.frequency_response(car, [1e-4])
    assert abs(H["body_displacement"][0]) == pytest.approx(1.0, rel=1e-6)
    assert abs(H["suspension_deflection"][0]) < 1e-6
    assert abs(H["tyre_load"][0]) < 1e-2  # N per m


def test_model_structure(car):
    assert car.states == ("wheel_displacement", "body_displacement", "wheel_velocity", "body_velocity")
    assert car.inputs == (linear.ROAD_DISPLACEMENT, linear.ROAD_VELOCITY)
    for name in ("body_acc", "tyre_load", "suspension_deflection"):
        assert name in car.outputs
    assert np.all(np.linalg.eigvals(car.A).real < 0)
    assert car.to_scipy().A.shape == (4, 4)
    with pytest.raises(ValueError):
        linear.StateSpace(car.A, car.B, car.C[:2], car.D, car.states, car.inputs, car.outputs)


def test_output_psd_is_gain_squared_times_road(car):
    f = np.array([0.5, 1.2, 11.0])
    P = linear.output_psd(car, ROAD, 20.0, f, outputs=["body_acc"])
    H = linear.frequency_response(car, f, outputs=["body_acc"])
    np.testing.assert_allclose(P["body_acc"], np.abs(H["body_acc"]) ** 2 * ROAD.psd_frequency(f, 20.0))


# --- exact criteria -----------------------------------------------------------

def test_reference_values_20ms(car):
    c = linear.criteria(car, ROAD, 20.0)
    assert c.acc == pytest.approx(2.203, rel=5e-3)
    assert c.sws == pytest.approx(0.0287, rel=5e-3)
    assert c.dtl == pytest.approx(1.308, rel=5e-3)


def test_speed_scaling(car):
    # rms ~ sqrt(G V^(p-1)) while the cut-off (n_co V <= 0.15 Hz) stays
    # below the band.
    c20 = np.array(linear.criteria(car, ROAD, 20.0))
    for V, acc in [(10.0, 1.31), (30.0, 2.985)]:
        c = np.array(linear.criteria(car, ROAD, V))
        np.testing.assert_allclose(c / c20, np.sqrt((V / 20.0) ** 1.5), rtol=1e-9)
        assert c[0] == pytest.approx(acc, rel=5e-3)
    c30 = linear.criteria(car, ROAD, 30.0)
    assert c30.sws == pytest.approx(0.0389, rel=5e-3)
    assert c30.dtl == pytest.approx(1.773, rel=5e-3)


def test_squaring_table22_is_the_wrong_reading(car):
    # Treating Table 2.2 as an amplitude weighting (W^2 on the PSD) gives
    # ~1.81 m/s^2 instead of 2.20: W multiplies the PSD as printed.
    wrong = linear.rms(car, ROAD, 20.0, "body_acc", weighting=lambda f: table22_weight(f) ** 2)
    assert wrong == pytest.approx(1.81, abs=0.01)


def test_weighting_options(car):
    plain = linear.criteria(car, ROAD, 20.0, weighting=None).acc
    wk = linear.criteria(car, ROAD, 20.0, weighting="wk").acc
    t22 = linear.criteria(car, ROAD, 20.0).acc
    assert t22 < plain and wk < plain
    assert wk == pytest.approx(2.2425, rel=1e-3)


def test_quadrature_converged(car):
    coarse = np.array(linear.criteria(car, ROAD, 20.0, per_decade=10))
    fine = np.array(linear.criteria(car, ROAD, 20.0, per_decade=400))
    np.testing.assert_allclose(coarse, fine, rtol=1e-9)
    # independent adaptive integration on the same breakpoints
    def integrand(f):
        return (linear.output_psd(car, ROAD, 20.0, [f], ["body_acc"])["body_acc"][0]
                * psd_weight(f, "table2.2"))
    edges = [0.15, 1.0, 4.0, 8.0, 15.0]
    ms = sum(integrate.quad(integrand, a, b, epsrel=1e-11, limit=200)[0]
             for a, b in zip(edges[:-1], edges[1:]))
    assert fine[0] == pytest.approx(np.sqrt(ms), rel=1e-9)


def test_tyre_damping_changes_results():
    c0 = linear.criteria(linear.quarter_car_passive(), ROAD, 20.0)
    c1 = linear.criteria(linear.quarter_car_passive(ct=100.0), ROAD, 20.0)
    assert c1.dtl != pytest.approx(c0.dtl, rel=1e-3)
