import numpy as np
import pytest
from scipy import signal

from orchestrator.analysis import weighting as W


# --- Table 2.2 --------------------------------------------------------------

def test_table22_values():
    f = np.array([0.2, 0.99, 2.0, 3.0, 5.0, 7.9, 16.0, 32.0])
    expected = [0.25, 0.25, 0.5, 0.75, 1.0, 1.0, 0.25, 0.0625]
    np.testing.assert_allclose(W.table22_weight(f), expected)


@pytest.mark.parametrize("f_break", [1.0, 4.0, 8.0])
def test_table22_continuous_at_breaks(f_break):
    eps = 1e-9
    left, mid, right = W.table22_weight([f_break - eps, f_break, f_break + eps])
    assert left == pytest.approx(mid, abs=1e-8)
    assert right == pytest.approx(mid, abs=1e-8)


def test_table22_is_power_form_not_amplitude():
    # The thesis weighting multiplies the PSD: at 2 Hz a unit PSD is scaled
    # by 0.5 (an amplitude weighting would have to be 1/sqrt(2) here).
    assert W.psd_weight(2.0, "table2.2") == pytest.approx(0.5)


def test_psd_weight_options():
    f = np.array([0.5, 3.0, 10.0])
    np.testing.assert_array_equal(W.psd_weight(f, None), np.ones(3))
    np.testing.assert_allclose(W.psd_weight(f, "WK"), W.wk_weight(f))
    np.testing.assert_allclose(W.psd_weight(f, lambda x: 2 * x), 2 * f)
    with pytest.raises(ValueError):
        W.psd_weight(f, "wd")


# --- ISO 2631-1 Wk ------------------------------------------------------------

def _wk_reference(f):
    """ISO 2631-1 Annex A formulas written out independently (s in rad/s)."""
    s = 2j * np.pi * np.asarray(f, float)
    w = lambda fx: 2 * np.pi * fx  # noqa: E731
    w1, w2, w3, w4, w5, w6 = w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35)
    hh = 1 / (1 + np.sqrt(2) * w1 / s + (w1 / s) ** 2)
    hl = 1 / (1 + np.sqrt(2) * s / w2 + (s / w2) ** 2)
    ht = (1 + s / w3) / (1 + s / (0.63 * w4) + (s / w4) ** 2)
    hs = (1 + s / (0.91 * w5) + (s / w5) ** 2) / (1 + s / (0.91 * w6) + (s / w6) ** 2) * (w5 / w6) ** 2
    return hh * hl * ht * hs


def test_wk_matches_annex_formulas():
    f = np.geomspace(0.05, 400, 300)
    np.testing.assert_allclose(W.wk_response(f), _wk_reference(f), rtol=1e-12)
    np.testing.assert_allclose(W.wk_weight(f), np.abs(_wk_reference(f)) ** 2, rtol=1e-12)


@pytest.mark.parametrize(
    "f, wk",
    # ISO 2631-1:1997 Table 3 Wk factors (x1000 in the standard) at nominal
    # one-third-octave frequencies.
    [(0.5, 0.418), (1.0, 0.482), (2.0, 0.531), (4.0, 0.967), (6.3, 1.054),
     (8.0, 1.036), (16.0, 0.768)],
)
def test_wk_table_values(f, wk):
    assert W.wk_magnitude(f) == pytest.approx(wk, rel=3e-3)


def test_wk_shape():
    # Band-limited: ~0 at DC; the upward step gives (2.37/3.35)^2 ~ 0.50
    # on the 0.8-1.6 Hz shelf; ~1 on the 4-10 Hz plateau; ~1/f above 12.5 Hz.
    assert W.wk_magnitude(0.01) < 1e-3
    assert W.wk_magnitude(1.0) == pytest.approx((2.37 / 3.35) ** 2, rel=0.05)
    plateau = W.wk_magnitude(np.linspace(4, 10, 50))
    assert plateau.min() > 0.95 and plateau.max() < 1.06
    ratio = W.wk_magnitude(40.0) / W.wk_magnitude(20.0)
    assert ratio == pytest.approx(0.5, rel=0.1)


def test_wk_analog_polynomial_agrees():
    b, a = W.wk_analog()
    f = np.geomspace(0.1, 200, 50)
    s = 2j * np.pi * f
    np.testing.assert_allclose(np.polyval(b, s) / np.polyval(a, s), W.wk_response(f), rtol=1e-8)


def test_wk_sos_matches_analogue_at_high_rate():
    fs = 2000.0
    f = np.geomspace(0.2, 80.0, 200)
    _, h = signal.sosfreqz(W.wk_sos(fs), worN=f, fs=fs)
    np.testing.assert_allclose(np.abs(h), W.wk_magnitude(f), rtol=0.01)


@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_wk_filter_magnitude_up_to_quarter_rate(fs):
    # Steady-state sine gain of the (oversampled) digital filter.
    t = np.arange(int(40 * fs)) / fs
    keep = (t > 15) & (t < 38)
    for f in [0.5, 1.0, 2.0, 5.0, 12.5, 0.15 * fs, 0.25 * fs]:
        x = np.sin(2 * np.pi * f * t)
        y = W.wk_filter(x, fs)
        # least-squares amplitude of the response at frequency f
        basis = np.column_stack([np.sin(2 * np.pi * f * t[keep]), np.cos(2 * np.pi * f * t[keep])])
        coef, *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
        assert np.hypot(*coef) == pytest.approx(W.wk_magnitude(f), rel=0.02), f


def test_wk_filter_without_oversampling_is_plain_sosfilt():
    rng = np.random.default_rng(0)
    x = rng.standard_normal(1000)
    np.testing.assert_allclose(W.wk_filter(x, 500.0, oversample=1),
                               signal.sosfilt(W.wk_sos(500.0), x))
