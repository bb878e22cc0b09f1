"""Frequency weightings of vertical (body) acceleration.

Two weightings are offered, both as *PSD multipliers* (power form) so that a
weighted rms is ``sqrt(integral W(f) S(f) df)``:

``"table2.2"``
    The thesis's Table 2.2 piecewise weighting.  It is already in power form:
    it multiplies the acceleration PSD as it stands.  Squaring it (treating it
    as an amplitude weighting) is a misreading that lowers ACC from 2.20 to
    1.81 m/s^2 for the default vehicle.
``"wk"``
    ISO 2631-1:1997 Wk (vertical, seated), the product of a band-limiting
    Butterworth high-pass (0.4 Hz) and low-pass (100 Hz), an
    acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and an
    upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91).  Its PSD
    multiplier is ``|Hk(j 2 pi f)|^2``.

The Wk filter is also available for sampled signals (``wk_sos``,
``wk_filter``), discretised section by section with a pre-warped bilinear
transform (``wk_filter`` oversamples so it stays accurate up to fs/4).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "table22_weight",
    "wk_analog",
    "wk_response",
    "wk_magnitude",
    "wk_weight",
    "wk_sos",
    "wk_filter",
    "psd_weight",
    "WEIGHTINGS",
]

# ISO 2631-1:1997 Annex A parameters for Wk (Hz and quality factors).
WK_F1, WK_F2 = 0.4, 100.0  # band limits
WK_Q1 = 1.0 / np.sqrt(2.0)  # Butterworth
WK_F3, WK_F4, WK_Q4 = 12.5, 12.5, 0.63  # acceleration-velocity transition
WK_F5, WK_Q5, WK_F6, WK_Q6 = 2.37, 0.91, 3.35, 0.91  # upward step


def table22_weight(f):
    """Thesis Table 2.2 weighting, a PSD multiplier (dimensionless).

    ``W = 1/4`` below 1 Hz, ``f/4`` for 1-4 Hz, ``1`` for 4-8 Hz and
    ``64/f^2`` above 8 Hz; continuous at 1, 4 and 8 Hz.

    Parameters
    ----------
    f : array_like
        Frequency, Hz (the sign is ignored).
    """
    f = np.abs(np.asarray(f, dtype=float))
    f_safe = np.where(f > 8.0, f, 8.0)  # avoid 1/0 in the unused branch
    return np.select([f < 1.0, f < 4.0, f <= 8.0], [0.25, f / 4.0, 1.0], default=64.0 / f_safe**2)


def _wk_sections():
    """Wk as a list of analogue second-order sections ``(b, a, f_warp)``.

    Coefficients are in descending powers of s (s in rad/s).  ``f_warp`` is
    the frequency (Hz) at which that section's discretisation is pre-warped.
    """
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (WK_F1, WK_F2, WK_F3, WK_F4, WK_F5, WK_F6))
    sections = [
        # High-pass  1 / (1 + sqrt2 w1/s + (w1/s)^2)
        ([1.0, 0.0, 0.0], [1.0, w1 / WK_Q1, w1**2], WK_F1),
        # Low-pass  1 / (1 + sqrt2 s/w2 + (s/w2)^2)
        ([0.0, 0.0, w2**2], [1.0, w2 / WK_Q1, w2**2], WK_F2),
        # Transition  (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)
        ([0.0, w4**2 / w3, w4**2], [1.0, w4 / WK_Q4, w4**2], WK_F4),
        # Upward step, unity gain at high frequency, (f5/f6)^2 at DC
        ([1.0, w5 / WK_Q5, w5**2], [1.0, w6 / WK_Q6, w6**2], np.sqrt(WK_F5 * WK_F6)),
    ]
    return sections


def wk_analog():
    """Analogue Wk transfer function ``(b, a)`` in descending powers of s (rad/s)."""
    b, a = np.array([1.0]), np.array([1.0])
    for bs, as_, _ in _wk_sections():
        b, a = np.polymul(b, bs), np.polymul(a, as_)
    return np.trim_zeros(b, "f"), a


def wk_response(f):
    """Complex frequency response ``Hk(j 2 pi f)`` of the Wk filter.

    Parameters
    ----------
    f : array_like
        Frequency, Hz.
    """
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    # Section by section: better conditioned than the 8th-order polynomial.
    for b, a, _ in _wk_sections():
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return h


def wk_magnitude(f):
    """Amplitude weighting ``|Hk|`` (dimensionless) at ``f`` Hz."""
    return np.abs(wk_response(f))


def wk_weight(f):
    """Wk as a PSD multiplier, ``|Hk|^2`` (dimensionless) at ``f`` Hz."""
    return np.abs(wk_response(f)) ** 2


def wk_sos(fs):
    """Digital Wk filter as second-order sections for ``scipy.signal.sosfilt``.

    Each analogue section is discretised by the bilinear transform pre-warped
    at its own characteristic frequency, so each corner lands where it should.
    A corner at or above fs/4 (e.g. the 100 Hz band limit at low sample
    rates) is pre-warped at fs/4 instead.  Away from the corners the bilinear
    transform compresses frequency (digital f matches analogue
    ``fs/pi tan(pi f/fs)``), so the magnitude error grows roughly as
    ``(pi f/fs)^2``: below 1 % up to 80 Hz at fs >= 2 kHz, but ~17 % at fs/4
    when fs = 100 Hz.  ``wk_filter`` oversamples to avoid this.

    Parameters
    ----------
    fs : float
        Sample rate, Hz.
    """
    from scipy import signal  # imported where used: the PSD weights need none of it

    rows = []
    for b, a, f_c in _wk_sections():
        f_w = min(f_c, fs / 4.0)
        w_w = 2 * np.pi * f_w
        # bilinear() with this "sample rate" maps analogue w_w exactly onto
        # digital w_w, i.e. s = w_w / tan(w_w T/2) * (z-1)/(z+1).
        fs_eff = w_w / (2.0 * np.tan(w_w / (2.0 * fs)))
        bz, az = signal.bilinear(b, a, fs=fs_eff)
        bz = np.concatenate([np.zeros(3 - len(bz)), bz])
        rows.append(np.concatenate([bz / az[0], az / az[0]]))
    return np.array(rows)


def wk_filter(x, fs, oversample=None, axis=-1):
    """Apply the Wk weighting to a sampled acceleration signal.

    The signal is upsampled by an integer factor, filtered with ``wk_sos`` at
    the higher rate (where the bilinear frequency compression is negligible)
    and brought back to ``fs``.  The resampling FIR is zero-phase, so the
    result is aligned with ``x``; the IIR part is causal.

    Parameters
    ----------
    x : array_like
        Acceleration samples, m/s^2.
    fs : float
        Sample rate, Hz.
    oversample : int or None
        Upsampling factor; ``None`` picks ``max(8, ceil(4000/fs))``, which
        keeps the magnitude within ~1 % of the analogue Wk up to fs/4.
        ``1`` filters directly with ``wk_sos(fs)``.
    axis : int
        Time axis.

    Returns
    -------
    ndarray
        Wk-weighted acceleration, m/s^2, same shape as ``x``.
    """
    from scipy import signal  # as in wk_sos

    x = np.asarray(x, dtype=float)
    r = int(oversample) if oversample is not None else max(8, int(np.ceil(4000.0 / fs)))
    if r < 1:
        raise ValueError("oversample must be >= 1")
    if r == 1:
        return signal.sosfilt(wk_sos(fs), x, axis=axis)
    xu = signal.resample_poly(x, r, 1, axis=axis)
    yu = signal.sosfilt(wk_sos(fs * r), xu, axis=axis)
    return signal.resample_poly(yu, 1, r, axis=axis)


#: Named PSD multipliers accepted by ``psd_weight`` and the criteria.
WEIGHTINGS = {"table2.2": table22_weight, "wk": wk_weight}


def psd_weight(f, weighting="table2.2"):
    """PSD multiplier for ``weighting`` at ``f`` Hz.

    Parameters
    ----------
    f : array_like
        Frequency, Hz.
    weighting : {"table2.2", "wk", None} or callable
        ``None`` gives ones; a callable is called as ``weighting(f)`` and must
        return the power (PSD) weighting.
    """
    f = np.asarray(f, dtype=float)
    if weighting is None:
        return np.ones_like(f)
    if callable(weighting):
        return np.asarray(weighting(f), dtype=float)
    try:
        return WEIGHTINGS[weighting.lower()](f)
    except (KeyError, AttributeError):
        raise ValueError(
            f"unknown weighting {weighting!r}; use one of {sorted(WEIGHTINGS)} or None"
        ) from None
