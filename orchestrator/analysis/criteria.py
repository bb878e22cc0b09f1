"""The three performance criteria from time histories, with 95 % intervals.

Criteria (thesis units), all rms values over 0.15-15 Hz obtained by
integrating a one-sided PSD estimate:

* ACC - weighted rms body acceleration, m/s^2 (Table 2.2 weighting by default);
* DTL - rms dynamic tyre load, kN (input in N);
* SWS - rms suspension working space (deflection z1 - z2), m.

Uncertainty:

* ``confidence_interval`` - Student-t interval on the mean of values from
  independent runs (e.g. different road seeds);
* ``batch_means`` - one long record cut into contiguous batches; the
  t-interval is formed on the batch *mean squares* (these average linearly)
  and reported as rms.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from orchestrator.analysis.spectra import DEFAULT_BAND, band_mean_square, psd

__all__ = [
    "Criteria",
    "Interval",
    "acc",
    "dtl",
    "sws",
    "criteria",
    "criteria_from_spectra",
    "confidence_interval",
    "student_quantile",
    "batch_means",
    "batch_mean_squares",
    "mean_square_interval",
    "change_interval",
    "describe_change_range",
]


class Criteria(NamedTuple):
    """ACC in m/s^2, DTL in kN, SWS in m."""

    acc: float
    dtl: float
    sws: float


class Interval(NamedTuple):
    """Point estimate with lower and upper confidence bounds (same unit)."""

    value: float
    lo: float
    hi: float


#: Factor from each criterion's recorded unit to the reported one (DTL: N -> kN).
SCALE = {"ACC": 1.0, "DTL": 1e-3, "SWS": 1.0}


def _band_ms(x, fs, band, weighting, psd_kwargs):
    f, S = psd(x, fs, **psd_kwargs)
    return band_mean_square(f, S, band=band, weight=weighting)


def _rms(f, S, band, weighting=None, scale=1.0):
    """Band rms of a PSD estimate on grid f, times scale: every criterion is this."""
    return float(np.sqrt(band_mean_square(f, S, band=band, weight=weighting))) * scale


def acc(body_acc, fs, weighting="table2.2", band=DEFAULT_BAND, **psd_kwargs):
    """Weighted rms body acceleration, m/s^2.

    Parameters
    ----------
    body_acc : array_like
        Body vertical acceleration z2'', m/s^2, sampled at ``fs``.
    fs : float
        Sample rate, Hz.
    weighting : {"table2.2", "wk", None} or callable
        PSD multiplier (see ``orchestrator.analysis.weighting``).
    band : (float, float)
        Integration band, Hz.
    **psd_kwargs
        Passed to ``spectra.psd`` (``method``, ``nperseg``, ``window``...).
    """
    return _rms(*psd(body_acc, fs, **psd_kwargs), band, weighting)


def dtl(tyre_load, fs, band=DEFAULT_BAND, **psd_kwargs):
    """Rms dynamic tyre load, kN, from the dynamic tyre load in N.

    The mean (static) part is removed by the PSD's detrending, and the band
    starts at 0.15 Hz anyway.
    """
    return _rms(*psd(tyre_load, fs, **psd_kwargs), band, scale=SCALE["DTL"])


def sws(deflection, fs, band=DEFAULT_BAND, **psd_kwargs):
    """Rms suspension working space, m, from the deflection z1 - z2 in m."""
    return _rms(*psd(deflection, fs, **psd_kwargs), band)


def criteria(body_acc, tyre_load, deflection, fs, weighting="table2.2",
             band=DEFAULT_BAND, **psd_kwargs):
    """All three criteria from time histories; see ``acc``, ``dtl``, ``sws``.

    Returns
    -------
    Criteria
        ``(acc [m/s^2], dtl [kN], sws [m])``.
    """
    f, acc_psd = psd(body_acc, fs, **psd_kwargs)
    return criteria_from_spectra(f, acc_psd, psd(tyre_load, fs, **psd_kwargs)[1],
                                 psd(deflection, fs, **psd_kwargs)[1], weighting=weighting, band=band)


def criteria_from_spectra(f, acc_psd, load_psd, deflection_psd, weighting="table2.2", band=DEFAULT_BAND):
    """The three criteria from one-sided PSDs already estimated on the grid f
    (body acceleration, tyre load in N, deflection), as ``criteria`` computes
    them: for callers that need the spectra too and should not estimate them twice."""
    return Criteria(_rms(f, acc_psd, band, weighting), _rms(f, load_psd, band, scale=SCALE["DTL"]),
                    _rms(f, deflection_psd, band))


def confidence_interval(values, confidence=0.95):
    """Student-t confidence interval on the mean of independent values.

    Parameters
    ----------
    values : array_like
        One value per independent run (e.g. ACC for each road seed), n >= 2.
    confidence : float
        Two-sided confidence level.

    Returns
    -------
    Interval
        ``(mean, mean - t s/sqrt(n), mean + t s/sqrt(n))`` with ``s`` the
        sample standard deviation and ``t`` the Student quantile, n-1 dof.
    """
    v = np.asarray(values, dtype=float).ravel()
    n = v.size
    if n < 2:
        raise ValueError("need at least two values for a confidence interval")
    mean = v.mean()
    half = student_quantile(0.5 + confidence / 2.0, n - 1) * v.std(ddof=1) / np.sqrt(n)
    return Interval(float(mean), float(mean - half), float(mean + half))


def student_quantile(p: float, dof: int) -> float:
    """The Student t quantile, the value scipy.stats.t.ppf(p, dof) gives for 0 < p < 1 (it is
    scipy.special.stdtrit, which t.ppf calls), without importing scipy.stats: ~0.6 s and ~45 MB."""
    from scipy import special

    return float(special.stdtrit(dof, p))


def batch_means(x, fs, n_batches=10, weighting=None, band=DEFAULT_BAND, scale=1.0,
                confidence=0.95, **psd_kwargs):
    """Batch-means confidence interval for a band rms from one long record.

    The record is split into ``n_batches`` contiguous batches of equal length
    (trailing samples dropped); the band mean square of each batch is
    computed from its own PSD.  Batches long compared with the system's
    correlation time are nearly independent, so a t-interval on the mean of
    the batch mean squares is valid; its square root gives the rms interval
    (the lower bound is clipped at zero).

    Parameters
    ----------
    x : array_like, 1-D
        Signal, unit u, sampled at ``fs`` Hz.
    n_batches : int
        Number of batches B (>= 2); each should span at least a few Welch
        segments (default segments are ~20 s).
    weighting : {None, "table2.2", "wk"} or callable
        PSD multiplier, as in ``acc``.
    scale : float
        Factor applied to the reported rms, e.g. 1e-3 for N -> kN.
    confidence : float
        Two-sided confidence level.
    **psd_kwargs
        Passed to ``spectra.psd``.

    Returns
    -------
    Interval
        ``(rms, lo, hi)`` in unit u times ``scale``.
    """
    ms = batch_mean_squares(x, fs, n_batches=n_batches, weighting=weighting, band=band, **psd_kwargs)
    return mean_square_interval(ms, scale=scale, confidence=confidence)


def batch_mean_squares(x, fs, n_batches=10, weighting=None, band=DEFAULT_BAND, **psd_kwargs):
    """The band mean square of each of ``n_batches`` contiguous batches of one record
    (trailing samples dropped), in unit u^2: the sample ``batch_means`` takes its
    interval on, so batches of several records can be pooled."""
    x = np.asarray(x, dtype=float).ravel()
    if n_batches < 2:
        raise ValueError("need at least two batches")
    m = x.size // n_batches
    if m < 2:
        raise ValueError("record too short for that many batches")
    batches = x[: m * n_batches].reshape(n_batches, m)
    return _band_ms(batches, fs, band, weighting, psd_kwargs)  # one PSD per row


def mean_square_interval(ms, scale=1.0, confidence=0.95):
    """t-interval on the mean of band mean squares, reported as rms times ``scale``."""
    mean, lo, hi = confidence_interval(ms, confidence=confidence)
    return Interval(scale * np.sqrt(mean), scale * np.sqrt(max(lo, 0.0)), scale * np.sqrt(hi))


def change_interval(subject_ms, reference_ms, confidence=0.95):
    """Relative change of an rms value from a reference system to a subject run on the
    same roads, batch by batch (paired batches): ``sqrt(sum s / sum r) - 1`` with a
    t-interval from the ratio estimator's linearised variance, in which the road both
    systems share largely cancels (two separate intervals would overlap far sooner)."""
    s, r = np.asarray(subject_ms, dtype=float), np.asarray(reference_ms, dtype=float)
    if s.shape != r.shape or s.size < 2:
        raise ValueError("paired batches of equal number (at least two) are required")
    R = s.sum() / r.sum()
    se = np.sqrt(np.var(s - R * r, ddof=1) / s.size) / r.mean()
    t = student_quantile(0.5 + confidence / 2.0, s.size - 1)
    return Interval(np.sqrt(R) - 1.0, np.sqrt(max(R - t * se, 0.0)) - 1.0, np.sqrt(R + t * se) - 1.0)


def describe_change_range(limits) -> str:
    """An expected relative change (low, high), as fractions, in words: "-25 ... -15 %",
    "at most +0 %" (low = -inf), "at least -15 %" (high = inf)."""
    lo, hi = limits
    if np.isinf(lo):
        return f"at most {100 * hi:+.0f} %"
    if np.isinf(hi):
        return f"at least {100 * lo:+.0f} %"
    return f"{100 * lo:+.0f} ... {100 * hi:+.0f} %"
