"""Pade approximations of the wheelbase delay (thesis 7.34-7.41) and their phase errors."""

from __future__ import annotations

from math import factorial

import numpy as np
import pytest

from orchestrator.analysis import linear, pade

V, WHEELBASE = 20.0, 2.76
TAU = WHEELBASE / V  # 0.138 s


@pytest.mark.parametrize("N", range(1, 11))
def test_standard_coefficients_are_the_closed_form(N):
    tau = 0.14
    expected = [factorial(2 * N - k) / (factorial(k) * factorial(N - k)) * tau ** (k - N) for k in range(N + 1)]
    np.testing.assert_allclose(pade.coefficients(N, tau), expected, rtol=1e-14)


def test_printed_coefficients():
    tau = 0.138
    np.testing.assert_allclose(pade.coefficients(2, tau), [12 / tau**2, 6 / tau, 1.0], rtol=1e-14)        # (7.36)
    np.testing.assert_allclose(pade.coefficients(4, tau), [1680 / tau**4, 840 / tau**3, 180 / tau**2, 20 / tau, 1],
                               rtol=1e-14)
    np.testing.assert_allclose(pade.coefficients(4, tau, "thesis"),
                               [1072 / tau**4, 536 / tau**3, 120 / tau**2, 13.55 / tau, 1], rtol=1e-14)  # (7.37)
    with pytest.raises(ValueError, match="order 4 only"):
        pade.coefficients(2, tau, "thesis")
    with pytest.raises(ValueError, match="unknown approximation"):
        pade.coefficients(4, tau, "best")


@pytest.mark.parametrize("N", [1, 2, 3, 4, 5])
def test_standard_approximant_matches_the_delay_to_order_2n(N):
    """The [N/N] Pade approximant's error is O((w tau)^(2N+1)): halving w divides it by ~2^(2N+1)."""
    x = np.array([0.2, 0.1]) * N / (2 * np.pi)  # w tau = 0.2 N and 0.1 N at tau = 1
    err = np.abs(pade.frequency_response(N, 1.0, x) - np.exp(-2j * np.pi * x))
    assert err[0] / err[1] == pytest.approx(2.0 ** (2 * N + 1), rel=0.05)


@pytest.mark.parametrize("kind, N", [("standard", n) for n in range(1, 11)] + [("thesis", 4)])
def test_realisation_is_the_rational_function(kind, N):
    """The cascade realisation has transfer function Q(-s)/Q(s), evaluated here from the
    coefficients directly (not the roots), well conditioned up to N = 10 at tau = 0.14 s."""
    tau = 0.14
    ss = pade.realisation(N, tau, kind)
    f = np.linspace(0.0, 40.0, 81)
    s = 2j * np.pi * f
    alpha = pade.coefficients(N, tau, kind)
    exact = np.polyval(alpha[::-1], -s) / np.polyval(alpha[::-1], s)
    G = linear.transfer_matrix(ss, f)[:, 0, 0]
    np.testing.assert_allclose(G, exact, rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.abs(G), 1.0, atol=1e-12)                      # all-pass
    assert ss.D[0, 0] == (-1.0) ** N                                            # relative degree 0
    assert np.max(np.linalg.eigvals(ss.A).real) < 0
    # entries of the order of the poles, not of alpha_0 (~1e20 at N = 10)
    assert np.max(np.abs(ss.A)) < 10.0 * np.max(np.abs(pade.poles(N, tau, kind)))
    # the DC slope of the exact delay: d(phase)/dw = -tau at w = 0
    w = 1e-3
    assert np.angle(pade.frequency_response(N, tau, w / (2 * np.pi), kind)) / w == pytest.approx(-tau, rel=1e-5)


def test_phase_is_continuous_and_equals_the_unwrapped_angle():
    f = np.linspace(0.0, 30.0, 3001)
    for kind, N in [("standard", 4), ("thesis", 4), ("standard", 9)]:
        unwrapped = np.degrees(np.unwrap(np.angle(pade.frequency_response(N, TAU, f, kind))))
        np.testing.assert_allclose(pade.phase(N, TAU, f, kind), unwrapped, atol=1e-9)


@pytest.mark.parametrize("f", [2.0, 5.0, 8.0, 10.0, 15.0])
def test_standard_phase_error_decreases_with_order(f):
    errors = [abs(float(pade.phase_error(N, TAU, f))) for N in range(1, 11)]
    resolved = [e for e in errors if e > 1e-9]  # below that, rounding (the phases are ~100 degrees)
    assert len(resolved) >= 6 and all(b < a for a, b in zip(resolved, resolved[1:])), errors


def test_thesis_set_phase_error():
    """Eq 7.37's set stays within 1.39 degrees of the exact delay up to w tau = 7.43 (an
    equiripple-like fit: -1.39 at 2.9, +0.91 at 5.4); at w tau = 7.5 it is 1.70 degrees off,
    so "within ~1.4 degrees up to w tau = 7.5" holds to 7.43 only.  The standard [4/4] is
    16.8 degrees off at 8 Hz (tau = 0.138 s) where the thesis set is 0.2."""
    x = np.linspace(0.0, 7.43, 20001)
    err = pade.phase_error(4, 1.0, x / (2 * np.pi), "thesis")
    assert np.max(np.abs(err)) < 1.40
    assert float(pade.phase_error(4, 1.0, 7.5 / (2 * np.pi), "thesis")) == pytest.approx(1.695, abs=0.005)
    assert abs(float(pade.phase_error(4, TAU, 8.0, "thesis"))) < 0.3
    assert float(pade.phase_error(4, TAU, 8.0)) == pytest.approx(16.8, abs=0.1)


def test_phase_error_table_and_plot(tmp_path):
    table = pade.phase_error_table(V=V, wheelbase=WHEELBASE)
    assert list(table["approximation"]) == ["Pade [2/2]", "Pade [4/4]", "thesis eq 7.37 (N = 4)", "Pade [6/6]",
                                            "Pade [8/8]", "Pade [10/10]"]
    for f in pade.TABLE_FREQUENCIES:
        np.testing.assert_allclose(table[f"error_deg_at_{f:g}Hz"],
                                   [float(pade.phase_error(n, TAU, f, k)) for k, n in pade.DEFAULT_APPROXIMATIONS])
    assert np.all(table["max_abs_error_deg"] >= table["error_deg_at_15Hz"].abs() - 1e-12)
    path = pade.plot_phase_error(tmp_path / "phase.png")
    assert path.stat().st_size > 1000

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    assert pade.plot_phase_error(ax) is ax
    assert len(ax.get_lines()) == len(pade.DEFAULT_APPROXIMATIONS) + 1
    plt.close(fig)
