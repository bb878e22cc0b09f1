"""Road displacement power spectral densities (one-sided).

Wavenumber ``n`` is in cycles/m and spatial PSDs ``S(n)`` are in m^2/(cycles/m)
= m^3.  At a constant forward speed ``V`` (m/s) a spatial PSD maps to a
temporal one, in m^2/Hz, by ``S(f) = S(n = f/V) / V`` with ``f`` in Hz.

Forms
-----
``SingleSlope``
    ``S(n) = G n^-p``, held constant at ``G n_co^-p`` below the cut-off
    wavenumber ``n_co`` (a pure power law has infinite variance at n -> 0).
``TwoSlope``
    ``S(n) = G (n/n0)^-p1`` for n <= n0 and ``G (n/n0)^-p2`` for n >= n0,
    optionally with the same kind of low-wavenumber cut-off.
``iso8608(road_class)``
    ISO 8608 classes A..H, ``Gd(n) = Gd(n0) (n/n0)^-2`` with n0 = 0.1 cycles/m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SingleSlope", "TwoSlope", "iso8608", "from_parameters", "ISO8608_GD0", "ISO8608_N0"]

#: ISO 8608 reference wavenumber, cycles/m.
ISO8608_N0 = 0.1

#: ISO 8608 ``Gd(n0)`` in m^3: the geometric mean of each class (classes
#: are a factor 4 apart).
ISO8608_GD0 = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}


def _clip_cutoff(n, n_co):
    """Wavenumbers below the cut-off take the value at the cut-off."""
    n = np.asarray(n, dtype=float)
    if n_co is None:
        return n
    return np.maximum(n, n_co)


class _RoadPSD:
    """Common temporal mapping; subclasses define ``psd_wavenumber``."""

    def psd_wavenumber(self, n):  # pragma: no cover - abstract
        raise NotImplementedError

    def psd_frequency(self, f, V):
        """Temporal one-sided PSD of road displacement, m^2/Hz.

        Parameters
        ----------
        f : array_like
            Frequency, Hz.
        V : float or array_like
            Forward speed, m/s (must be > 0); broadcast against ``f``.
        """
        V = np.asarray(V, dtype=float)
        if np.any(V <= 0):
            raise ValueError("speed V must be positive")
        f = np.asarray(f, dtype=float)
        return self.psd_wavenumber(np.abs(f) / V) / V

    def profile_rms(self, length: float, ds: float) -> float:
        """Rms height, m, of the profile the Road FMU generates with period ``length`` and spacing ``ds``
        (m): the harmonics n_k = k / length, k = 1 .. N/2 - 1 with N = length / ds, each of variance
        S(n_k) / length. The first 1024 are summed (a power law without cut-off is dominated by the
        first); the sum of the rest is, to the midpoint rule's accuracy, the integral of S from
        1024.5 / length to (N/2 - 0.5) / length, taken on a log grid: cheap for N up to 2^26."""
        dn, top = 1.0 / length, int(round(length / ds)) // 2 - 1
        k = np.arange(1, min(top, 1024) + 1)
        variance = float(np.sum(self.psd_wavenumber(k * dn))) * dn
        if top > 1024:
            n = np.geomspace(1024.5 * dn, (top + 0.5) * dn, 4001)
            variance += float(np.trapezoid(self.psd_wavenumber(n), n))
        return float(np.sqrt(variance))


@dataclass(frozen=True)
class SingleSlope(_RoadPSD):
    """``S(n) = G n^-p`` with optional cut-off ``n_co`` (cycles/m).

    Parameters
    ----------
    G : float
        Roughness coefficient, m^2 (cycles/m)^(p-1), so that S(n) is in m^3.
    p : float
        Slope (waviness), dimensionless; 2.5 in the thesis, 2 in ISO 8608.
    n_co : float or None
        Cut-off wavenumber, cycles/m; below it S is constant.  ``None`` gives
        the pure power law (infinite at n = 0).
    """

    G: float
    p: float
    n_co: float | None = None

    def psd_wavenumber(self, n):
        """Spatial one-sided PSD, m^3 (= m^2 per cycle/m), at ``n`` cycles/m."""
        n = _clip_cutoff(n, self.n_co)
        with np.errstate(divide="ignore"):
            return self.G * n ** (-self.p)


@dataclass(frozen=True)
class TwoSlope(_RoadPSD):
    """Two power laws joined at ``n0``: ``G (n/n0)^-p1`` below, ``^-p2`` above.

    Parameters
    ----------
    G : float
        PSD at the break wavenumber ``n0``, m^3.
    n0 : float
        Break wavenumber, cycles/m.
    p1, p2 : float
        Slopes below and above ``n0``.
    n_co : float or None
        Optional low-wavenumber cut-off, cycles/m.
    """

    G: float
    n0: float
    p1: float
    p2: float
    n_co: float | None = None

    def psd_wavenumber(self, n):
        """Spatial one-sided PSD, m^3, at ``n`` cycles/m."""
        r = _clip_cutoff(n, self.n_co) / self.n0
        with np.errstate(divide="ignore"):
            return self.G * np.where(r <= 1.0, r ** (-self.p1), r ** (-self.p2))


def iso8608(road_class: str, n_co: float | None = None) -> SingleSlope:
    """ISO 8608 road class ``"A"``..``"H"`` as a single-slope PSD (p = 2).

    ``Gd(n) = Gd(n0) (n/n0)^-2`` is rewritten as ``G n^-2`` with
    ``G = Gd(n0) n0^2`` (m^2 cycles/m).
    """
    try:
        gd0 = ISO8608_GD0[road_class.upper()]
    except KeyError:
        raise ValueError(f"unknown ISO 8608 class {road_class!r}; use A..H") from None
    return SingleSlope(G=gd0 * ISO8608_N0**2, p=2.0, n_co=n_co)


def from_parameters(source: str, values: dict, iso_class: str) -> SingleSlope | TwoSlope | None:
    """The form the Road FMU generates its profile from, given the FMU's parameter
    values (``source`` and ``iso_class`` by item name), or None for a measured
    profile or a step."""
    n_co = values["n_co"] if values["n_co"] > 0 else None  # the FMU's 0 means no cut-off
    if source == "single_slope":
        return SingleSlope(G=values["G"], p=values["p"], n_co=n_co)
    if source == "two_slope":
        return TwoSlope(G=values["G"], n0=values["n0"], p1=values["p1"], p2=values["p2"], n_co=n_co)
    if source == "iso8608":
        return iso8608(iso_class, n_co=n_co)
    return None
