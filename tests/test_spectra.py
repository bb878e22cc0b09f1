import numpy as np
import pytest

from orchestrator.analysis import spectra
from orchestrator.analysis.weighting import table22_weight


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def test_white_noise_level(rng):
    # White noise of variance s^2 sampled at fs: one-sided PSD 2 s^2 / fs.
    fs, sigma = 100.0, 0.7
    x = sigma * rng.standard_normal(int(600 * fs))
    f, S = spectra.psd(x, fs)
    band = (f > 1) & (f < 45)
    assert S[band].mean() == pytest.approx(2 * sigma**2 / fs, rel=0.02)


@pytest.mark.parametrize("method", ["welch", "periodogram"])
def test_sine_band_rms(method):
    fs, A = 200.0, 0.3
    t = np.arange(int(300 * fs)) / fs
    x = A * np.sin(2 * np.pi * 5.0 * t + 0.4)
    f, S = spectra.psd(x, fs, method=method)
    assert spectra.band_rms(f, S) == pytest.approx(A / np.sqrt(2), rel=0.01)
    # Outside the band the sine contributes (almost) nothing.
    assert spectra.band_rms(f, S, band=(8.0, 15.0)) < 0.01 * A


@pytest.mark.parametrize("method, rtol", [("welch", 0.01), ("periodogram", 1e-3)])
def test_parseval_full_band(rng, method, rtol):
    fs = 50.0
    # Coloured (moving-average) noise, so the check is not just white noise.
    e = rng.standard_normal(int(400 * fs) + 4)
    x = np.convolve(e, [1.0, 0.8, 0.3, -0.2, 0.1], mode="valid")
    f, S = spectra.psd(x, fs, method=method, window="boxcar" if method == "periodogram" else "hann")
    assert spectra.band_rms(f, S, band=(0.0, fs / 2)) == pytest.approx(x.std(), rel=rtol)


def test_band_edges_between_bins_are_exact_for_linear_psd():
    # Trapezoid with interpolated edges integrates a linear PSD exactly,
    # whatever the band edges are relative to the grid.
    f = np.linspace(0.0, 20.0, 81)  # 0.25 Hz spacing
    S = 2.0 + 0.5 * f
    lo, hi = 0.15, 14.9
    exact = 2.0 * (hi - lo) + 0.25 * (hi**2 - lo**2)
    assert spectra.band_mean_square(f, S, band=(lo, hi)) == pytest.approx(exact, rel=1e-12)
    # band edge exactly on a bin
    assert spectra.band_mean_square(f, np.ones_like(f), band=(1.0, 2.0)) == pytest.approx(1.0)


def test_weight_forms_agree():
    f = np.linspace(0.0, 25.0, 1001)
    S = np.exp(-f / 5)
    ms_name = spectra.band_mean_square(f, S, weight="table2.2")
    ms_call = spectra.band_mean_square(f, S, weight=table22_weight)
    ms_arr = spectra.band_mean_square(f, S, weight=table22_weight(f))
    assert ms_name == pytest.approx(ms_call) == pytest.approx(ms_arr)
    assert ms_name < spectra.band_mean_square(f, S)  # W <= 1 everywhere


def test_multichannel():
    fs = 100.0
    t = np.arange(int(100 * fs)) / fs
    x = np.vstack([np.sin(2 * np.pi * 2 * t), 2 * np.sin(2 * np.pi * 3 * t)])
    f, S = spectra.psd(x, fs)
    np.testing.assert_allclose(spectra.band_rms(f, S), [1 / np.sqrt(2), np.sqrt(2)], rtol=0.01)


def test_errors():
    f = np.linspace(0, 10, 11)
    S = np.ones_like(f)
    with pytest.raises(ValueError):
        spectra.band_rms(f, S, band=(0.15, 15.0))  # beyond Nyquist of this grid
    with pytest.raises(ValueError):
        spectra.band_rms(f, S, band=(5.0, 1.0))
    with pytest.raises(ValueError):
        spectra.psd(np.zeros(10), 10.0, method="fft")


@pytest.mark.parametrize("shape,axis", [((3000,), -1), ((3001,), -1), ((4, 500), -1), ((31, 3), 0), ((1,), -1)])
@pytest.mark.parametrize("window", ["boxcar", "hann"])
@pytest.mark.parametrize("detrend", ["constant", False])
def test_periodogram_is_scipys(rng, shape, axis, window, detrend):
    # the periodogram computed with one FFT has scipy's frequencies, scaling and window
    from scipy import signal

    x = rng.standard_normal(shape) + 2.0
    f, S = spectra.psd(x, 50.0, method="periodogram", window=window, detrend=detrend, axis=axis)
    f0, S0 = signal.periodogram(x, fs=50.0, window=window, detrend=detrend, axis=axis)
    np.testing.assert_allclose(f, f0, rtol=1e-15, atol=0)
    np.testing.assert_allclose(S, S0, rtol=1e-10, atol=1e-14 * np.abs(S0).max())
