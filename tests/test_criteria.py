import numpy as np
import pytest
from scipy import signal, stats

from orchestrator.analysis import criteria as C
from orchestrator.analysis import linear
from orchestrator.analysis.road_spectra import SingleSlope
from orchestrator.analysis.weighting import wk_magnitude

FS = 200.0
T = np.arange(int(200 * FS)) / FS


def _sine(amplitude, f):
    return amplitude * np.sin(2 * np.pi * f * T)


def test_acc_table22_on_sines():
    # W = 1 at 5 Hz, 0.5 at 2 Hz (power form): rms^2 scales by W.
    assert C.acc(_sine(1.0, 5.0), FS) == pytest.approx(1 / np.sqrt(2), rel=0.01)
    assert C.acc(_sine(1.0, 2.0), FS) == pytest.approx(np.sqrt(0.5 / 2), rel=0.01)
    assert C.acc(_sine(1.0, 2.0), FS, weighting=None) == pytest.approx(1 / np.sqrt(2), rel=0.01)


def test_acc_wk_on_sine():
    assert C.acc(_sine(1.0, 2.0), FS, weighting="wk") == pytest.approx(
        wk_magnitude(2.0) / np.sqrt(2), rel=0.01)


def test_dtl_in_kN_and_sws_in_m():
    assert C.dtl(5000.0 + _sine(1000.0, 3.0), FS) == pytest.approx(1 / np.sqrt(2), rel=0.01)
    assert C.sws(_sine(0.02, 1.5), FS) == pytest.approx(0.02 / np.sqrt(2), rel=0.01)
    # out-of-band content is excluded
    assert C.sws(_sine(0.02, 25.0), FS) < 1e-4


def test_time_domain_matches_exact_linear_criteria():
    # Quarter car (with tyre damping, so the road-velocity input matters)
    # simulated on a road synthesised with the exact PSD amplitudes and
    # random phases; the time-history criteria must agree with linear.py.
    # fs = 400 Hz because lsim treats the input as piecewise linear, which
    # at 100 Hz already attenuates the ~11 Hz wheel hop by a few per cent.
    sysm = linear.quarter_car_passive(ct=100.0)
    road = SingleSlope(G=5e-6, p=2.5, n_co=0.005)
    V, fs, n = 20.0, 400.0, 2**16
    f = np.fft.rfftfreq(n, 1 / fs)
    amp = np.sqrt(2 * road.psd_frequency(f, V) * (fs / n)) * n / 2  # cosine amplitude -> rfft bin
    amp[0] = 0.0
    rng = np.random.default_rng(7)
    X = amp * np.exp(2j * np.pi * rng.random(f.size))
    x0 = np.fft.irfft(X, n)
    v0 = np.fft.irfft(2j * np.pi * f * X, n)
    # Simulate two periods of the periodic road and keep the second
    # (steady state, no start-up transient).
    u = np.column_stack([np.tile(x0, 2), np.tile(v0, 2)])
    _, y, _ = signal.lsim(sysm.to_scipy(), u, np.arange(2 * n) / fs)
    out = {name: y[n:, i] for i, name in enumerate(sysm.outputs)}
    hist = (out["body_acc"], out["tyre_load"], out["suspension_deflection"], fs)
    exact = linear.criteria(sysm, road, V)
    np.testing.assert_allclose(C.criteria(*hist), exact, rtol=0.02)
    # The boxcar periodogram of a periodic record sees the exact line spectrum.
    np.testing.assert_allclose(C.criteria(*hist, method="periodogram", window="boxcar"),
                               exact, rtol=3e-3)


def test_confidence_interval_matches_t_formula():
    v = np.array([2.1, 2.3, 2.2, 2.05, 2.25])
    ci = C.confidence_interval(v)
    lo, hi = stats.t.interval(0.95, v.size - 1, loc=v.mean(), scale=stats.sem(v))
    assert ci.value == pytest.approx(v.mean())
    assert (ci.lo, ci.hi) == pytest.approx((lo, hi))
    with pytest.raises(ValueError):
        C.confidence_interval([1.0])


def test_student_quantile_is_scipy_stats_t_ppf():
    """The intervals take the quantile from scipy.special without importing scipy.stats: the same value."""
    for dof in (1, 2, 4, 9, 29, 299):
        for p in (0.5, 0.9, 0.95, 0.975, 0.995):
            assert C.student_quantile(p, dof) == stats.t.ppf(p, dof)


def _ar2(fs, f_res=1.2, r=0.97):
    """AR(2) resonator coefficients (a resonance like a body mode)."""
    return [1.0], [1.0, -2 * r * np.cos(2 * np.pi * f_res / fs), r**2]


def test_batch_means_coverage():
    # The true band mean square of filtered white noise is known from its
    # transfer function: S(f) = 2/fs |H(e^jw)|^2 for unit-variance input.
    fs, band = 50.0, (0.15, 15.0)
    b, a = _ar2(fs)
    f = np.linspace(band[0], band[1], 20001)
    _, h = signal.freqz(b, a, worN=f, fs=fs)
    true_rms = np.sqrt(np.trapezoid(2 / fs * np.abs(h) ** 2, f))

    rng = np.random.default_rng(2024)
    n_batches, batch_s, trials = 10, 100.0, 100
    n = int(n_batches * batch_s * fs)
    covered = 0
    for _ in range(trials):
        x = signal.lfilter(b, a, rng.standard_normal(n + 2000))[2000:]  # drop start-up
        ci = C.batch_means(x, fs, n_batches=n_batches, band=band)
        assert ci.lo <= ci.value <= ci.hi
        covered += ci.lo <= true_rms <= ci.hi
    # Nominal 95 %: too narrow an interval under-covers, too wide (e.g. s
    # instead of s/sqrt(B)) would cover every time.
    assert 85 <= covered <= 99


def test_batch_means_scale_and_weighting():
    x = 1000.0 * np.sin(2 * np.pi * 3.0 * T)
    ci = C.batch_means(x, FS, n_batches=5, scale=1e-3)
    assert ci.value == pytest.approx(1 / np.sqrt(2), rel=0.01)
    ci_w = C.batch_means(x / 1000.0, FS, n_batches=5, weighting="table2.2")
    assert ci_w.value == pytest.approx(np.sqrt(0.75 / 2), rel=0.01)  # W(3 Hz) = 3/4
    with pytest.raises(ValueError):
        C.batch_means(x, FS, n_batches=1)


def test_change_interval_of_paired_batches():
    from orchestrator.analysis.criteria import change_interval

    rng = np.random.default_rng(3)
    road = rng.chisquare(8, size=40)                  # batch mean squares of a reference system
    exact = change_interval(0.81 * road, road)        # a subject with exactly 0.81 x the mean square
    assert exact.value == pytest.approx(-0.1) and exact.hi - exact.lo < 1e-12
    # with noise of its own: the interval covers the true change about 95 % of the time
    covered = 0
    for _ in range(400):
        road = rng.chisquare(8, size=40)
        subject = 0.81 * road * rng.lognormal(0.0, 0.05, size=40)
        ci = change_interval(subject, road)
        true = np.sqrt(0.81 * np.exp(0.05 ** 2 / 2)) - 1.0
        covered += ci.lo <= true <= ci.hi
    assert 0.90 <= covered / 400 <= 0.99
    with pytest.raises(ValueError):
        change_interval([1.0, 2.0], [1.0])
