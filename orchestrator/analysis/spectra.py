"""PSD estimation and band rms from sampled time histories.

All PSDs are one-sided densities: for a real signal in unit u sampled at fs
Hz, ``S`` is in u^2/Hz and ``integral_0^{fs/2} S df`` is the variance.
"""

from __future__ import annotations

import functools

import numpy as np

from orchestrator.analysis.weighting import psd_weight

__all__ = ["psd", "band_mean_square", "band_rms", "DEFAULT_BAND"]

#: Band over which all criteria are evaluated, Hz.
DEFAULT_BAND = (0.15, 15.0)

#: Default Welch segment length, s: gives ~0.05 Hz resolution, fine enough
#: to resolve the 0.15 Hz band edge and the ~1 Hz body resonance.
_SEGMENT_SECONDS = 20.0


def psd(x, fs, method="welch", nperseg=None, window="hann", detrend="constant",
        noverlap=None, axis=-1):
    """One-sided power spectral density of a real signal.

    Parameters
    ----------
    x : array_like
        Samples (any unit u).
    fs : float
        Sample rate, Hz.
    method : {"welch", "periodogram"}
        ``"welch"`` averages windowed segments (low variance); the
        ``"periodogram"`` of the whole record has the finest resolution and is
        suited to long records that are smoothed or integrated afterwards.
    nperseg : int, optional
        Welch segment length in samples.  Default: the smallest power of
        two covering 20 s of data, capped at the record length.
    window : str or tuple or array_like
        Window, as for ``scipy.signal.get_window``.  Default Hann for both
        methods.
    detrend : str or False
        Detrending of each segment (``"constant"`` removes the mean).
    noverlap : int, optional
        Welch overlap in samples; default half a segment.
    axis : int
        Time axis.

    Returns
    -------
    f : ndarray
        Frequencies, Hz, from 0 to fs/2.
    S : ndarray
        PSD, u^2/Hz.
    """
    x = np.asarray(x, dtype=float)
    if method == "periodogram" and window in _FFT_WINDOWS and detrend in ("constant", False):
        return _periodogram(x, fs, window, detrend, axis)
    from scipy import signal  # imported where used: the exact (linear) criteria need none of it

    n = x.shape[axis]
    if method == "welch":
        if nperseg is None:
            nperseg = int(2 ** np.ceil(np.log2(_SEGMENT_SECONDS * fs)))
        nperseg = min(int(nperseg), n)
        return signal.welch(x, fs=fs, window=window, nperseg=nperseg,
                            noverlap=noverlap, detrend=detrend,
                            return_onesided=True, scaling="density", axis=axis)
    if method == "periodogram":
        return signal.periodogram(x, fs=fs, window=window, detrend=detrend,
                                  return_onesided=True, scaling="density", axis=axis)
    raise ValueError(f"unknown method {method!r}; use 'welch' or 'periodogram'")


#: Windows the periodogram computes itself: scipy's periodogram (through its STFT machinery) costs
#: several times the FFT on the records of a study, analysed once per seed and batch.
_FFT_WINDOWS = ("boxcar", "hann")


def _periodogram(x, fs, window, detrend, axis):
    """scipy.signal.periodogram's one-sided density (the same scaling, scipy's periodic Hann),
    computed with one real FFT."""
    x = np.moveaxis(x, axis, -1)
    n = x.shape[-1]
    own = detrend == "constant"  # x is then a new array, windowed in place
    if own:
        x = x - x.mean(axis=-1, keepdims=True)
    if window == "hann":
        w, power = _hann(n)
        x = np.multiply(x, w, out=x if own else None)
    else:
        power = float(n)
    spectrum = np.fft.rfft(x, axis=-1)
    del x  # its memory back before the squares take theirs
    S = spectrum.real ** 2  # the same operations as |X|^2 = re^2 + im^2, in place
    S += spectrum.imag ** 2
    S /= fs * power
    S[..., 1:n - n // 2] *= 2.0  # one-sided: every bin but DC and (n even) Nyquist counted twice
    return np.fft.rfftfreq(n, 1.0 / fs), np.moveaxis(S, -1, axis)


@functools.lru_cache(maxsize=4)
def _hann(n: int) -> tuple[np.ndarray, float]:
    """scipy's periodic Hann window of n samples (one sample: 1) and its power sum w.w, kept:
    every seed's record and batch has the same length."""
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n) if n > 1 else np.ones(n)
    w.flags.writeable = False
    return w, float(np.sum(w * w))


def band_mean_square(f, S, band=DEFAULT_BAND, weight=None):
    """Integral of ``weight(f) * S(f)`` over ``band`` (the band mean square).

    The trapezoid rule is used on the estimate's own frequency grid.  At
    each band edge the weighted PSD is linearly interpolated, so a band edge
    falling between bins contributes just the partial interval.

    Parameters
    ----------
    f : array_like, shape (m,)
        Increasing frequencies, Hz.
    S : array_like, shape (..., m)
        One-sided PSD, u^2/Hz (the last axis runs along ``f``).
    band : (float, float)
        Lower and upper frequency, Hz; must lie within ``f``'s range.
    weight : {None, "table2.2", "wk"} or callable or array_like
        PSD multiplier (power form, not amplitude).  A callable is called as
        ``weight(f)``; an array must match ``f``.

    Returns
    -------
    float or ndarray
        Mean square in the band, u^2.
    """
    f = np.asarray(f, dtype=float)
    S = np.asarray(S, dtype=float)
    lo, hi = map(float, band)
    if not (lo < hi):
        raise ValueError("band must be (low, high) with low < high")
    if lo < f[0] or hi > f[-1]:
        raise ValueError(f"band {band} is outside the PSD's range [{f[0]}, {f[-1]}] Hz")
    w = np.asarray(weight, dtype=float) if _is_array(weight) else psd_weight(f, weight)
    y = w * S

    inside = (f > lo) & (f < hi)
    grid = np.concatenate([[lo], f[inside], [hi]])
    edges = np.stack([_interp_last(lo, f, y), _interp_last(hi, f, y)], axis=-1)
    vals = np.concatenate([edges[..., :1], y[..., inside], edges[..., 1:]], axis=-1)
    return np.trapezoid(vals, grid, axis=-1)


def band_rms(f, S, band=DEFAULT_BAND, weight=None):
    """Rms in ``band``: ``sqrt(band_mean_square(f, S, band, weight))``, unit u.

    See ``band_mean_square`` for the parameters.
    """
    return np.sqrt(band_mean_square(f, S, band=band, weight=weight))


def _is_array(weight):
    return weight is not None and not isinstance(weight, str) and not callable(weight)


def _interp_last(x0, f, y):
    """Linear interpolation of ``y`` (last axis along ``f``) at scalar ``x0``."""
    i = int(np.clip(np.searchsorted(f, x0) - 1, 0, len(f) - 2))
    t = (x0 - f[i]) / (f[i + 1] - f[i])
    return (1.0 - t) * y[..., i] + t * y[..., i + 1]
