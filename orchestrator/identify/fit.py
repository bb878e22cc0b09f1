"""Road identification from measurements (thesis chapter 8).

The thesis measured the body acceleration, the suspension-arm (wishbone)
acceleration and the suspension displacement of a passive car on three roads
and estimated the road's ``S(n) = G n^-p`` (eq 2.2) by adjusting the input of a
quarter-car model (Table 3.1 with 0.1 kNs/m tyre damping and a 340 kg body) until
its PSDs and rms values matched the measured ones. Here that matching is a least
squares fit, in two forms:

``fit_psd``
    From time histories (``orchestrator.identify.measurements``): the Welch PSD of each
    measured signal against the model's ``|H(j 2 pi f)|^2 S_road(f, V)`` on the
    log scale over a band, every PSD bin one residual
    ``ln S_measured - ln S_model``.
``fit_rms``
    From rms values alone (as Table 8.1 gives them), each road fitted on its
    runs (e.g. two damper settings): residuals ``ln rms_measured - ln rms_model``
    with the model's rms exact over the band (``orchestrator.analysis.linear``).

Both fit ``ln G`` and ``p`` and optionally any of the car's parameters
(``Mb, Mw, Ks, Cs, Kt, Ct``, as ``ln`` of each).

The arm sensor: the thesis's accelerometer was "mounted one third of the way from
the body to the wheel", so that "the ratio of body acceleration to wheel
acceleration is 2:1". With ``r`` the fraction of the way from body to wheel
(``arm_position``, default 1/3) the arm acceleration is modelled as the rigid-arm
interpolation ``(1 - r) z2'' + r z1''``.

Road: ``S(n) = G n^-p``, flat below the cut-off ``n_co`` (0.005 cycles/m, as the
Road FMU and chapters 2-7; chapter 8 does not restate it).

Confidence intervals (``confidence``, default 95 %), from the Jacobian of the
fit at the solution:

* PSD fit: a cluster-robust (sandwich) covariance, the clusters being runs of
  ``CLUSTER_BINS`` adjacent PSD bins of all the signals together. The residuals
  of neighbouring bins are correlated (the window's leakage) and so are those of
  the signals at one frequency (they see the same road), which an ordinary
  ``s^2 (J^T J)^-1`` would count as independent; residual model error is
  included since the spread is the residuals' own. Student t with
  (clusters - parameters) degrees of freedom.
* rms fit: ``s^2 (J^T J)^-1`` with ``s^2`` the residual variance, Student t with
  (values - parameters) degrees of freedom: with six values and two parameters
  (Table 8.1) the intervals are wide, as they should be.

The log of a PSD estimate is biased low, ``E[ln S_hat] < ln E[S_hat]`` (for a
chi-square estimate with 20 degrees of freedom by 0.05, i.e. 5 % on G, but less
for the Road FMU's deterministic-amplitude profiles): G, the scale of every
model PSD, is corrected after the log fit by the smearing factor
``mean(S_hat / S_model)`` (Duan 1983), which needs no assumption about the
estimate's distribution.

The model PSD is the continuous one: a signal sampled without an anti-aliasing
filter carries aliased power the model does not have (co-simulated records at
a 5 ms step give G about 5-10 % high; at 2 ms the bias is gone).

Long because the PSD and the rms fit are one method in two forms: they share the
inputs' checks, the parameterisation (ln G, p, ln car parameters), the solver and
the covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, signal

from orchestrator.analysis import linear
from orchestrator.analysis.criteria import student_quantile
from orchestrator.study import values as read
from orchestrator.errors import ConfigError
from orchestrator.identify.measurements import SIGNALS, Measurements
from orchestrator.analysis.road_spectra import SingleSlope

__all__ = [
    "TABLE_3_1", "VEHICLE_UNITS", "FITTABLE", "ARM_POSITION", "N_CO", "PSD_BAND", "RMS_BAND", "MIN_PERIODS",
    "CLUSTER_BINS", "Estimate", "PsdFit", "RmsRun", "RmsRoad", "RmsData", "RmsFit",
    "parse_vehicle", "parse_fit", "model", "welch_plan", "fit_psd", "fit_rms", "read_rms", "rms_model",
    "TABLE8_1",
]

#: The Table 3.1 car in SI, named as the QuarterCarPassive FMU's parameters (no tyre damping).
TABLE_3_1 = {"Mb": 317.5, "Mw": 45.4, "Ks": 22000.0, "Cs": 1500.0, "Kt": 192000.0, "Ct": 0.0}
VEHICLE_UNITS = {"Mb": "kg", "Mw": "kg", "Ks": "N/m", "Cs": "N.s/m", "Kt": "N/m", "Ct": "N.s/m"}
#: Car parameters that must be > 0 (the others may be 0).
_POSITIVE = ("Mb", "Mw", "Kt")
#: Where a fitted car parameter that is 0 starts (ln-parameterised): chapter 8's tyre damping.
_FIT_START = {**TABLE_3_1, "Ct": 100.0}
FITTABLE = ("G", "p", *TABLE_3_1)
UNITS = {"G": "m^(3-p)", "p": "-", **VEHICLE_UNITS}
#: The thesis's arm accelerometer: one third of the way from the body to the wheel.
ARM_POSITION = 1.0 / 3.0
#: Road cut-off wavenumber, cycles/m (Road FMU default).
N_CO = 0.005
#: Default band of a PSD fit, Hz: above the low-frequency end where a 41 s record
#: (the thesis's 4096 samples at 100 Hz) has few PSD bins, up to the rms band's top.
PSD_BAND = (0.5, 15.0)
#: The band of the thesis's rms values, Hz (section 2.4.2).
RMS_BAND = (0.15, 15.0)
#: A record must hold at least this many periods of the band's lowest frequency.
MIN_PERIODS = 10
#: Adjacent PSD bins per cluster of the robust covariance.
CLUSTER_BINS = 4
#: The model output of each measured signal.
OUTPUTS = {"body_acceleration": "body_acc", "arm_acceleration": "arm_acc",
           "suspension_displacement": "suspension_deflection"}
#: The Table 8.1 data shipped with the package.
TABLE8_1 = Path(__file__).resolve().parents[1] / "data" / "table8_1.toml"


# --------------------------------------------------------------------- inputs

def parse_vehicle(pairs, where="--vehicle", base=None) -> dict:
    """``["Mb=340", "Ct=100,Cs=800"]`` -> the full car (SI), Table 3.1 (or `base`) updated."""
    vehicle = dict(TABLE_3_1 if base is None else base)
    for text in pairs:
        for item in filter(None, (s.strip() for s in str(text).split(","))):
            key, eq, raw = item.partition("=")
            key = key.strip()
            if not eq:
                raise ConfigError(f"{where} {item}: KEY=VALUE is required, e.g. {where} Mb=340 "
                                  f"(keys: {', '.join(TABLE_3_1)}, SI units)")
            try:
                value = float(raw)
            except ValueError:
                value = math.nan
            vehicle[check_vehicle_value(key, value, f"{where} {key}={raw.strip()}")] = value
    return vehicle


def check_vehicle_value(key, value, where) -> str:
    if key not in TABLE_3_1:
        raise ConfigError(f"{where}: unknown car parameter; allowed: "
                          f"{', '.join(f'{k} ({u})' for k, u in VEHICLE_UNITS.items())}")
    positive = key in _POSITIVE
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (positive and value == 0):
        raise ConfigError(f"{where}: a finite number {'> 0' if positive else '>= 0'} in "
                          f"{VEHICLE_UNITS[key]} is required")
    return key


def parse_fit(text: str) -> tuple[str, ...]:
    """``"G,p,Ct"`` -> ("G", "p", "Ct"): G always, each name once."""
    names = tuple(s.strip() for s in str(text).split(",") if s.strip())
    for name in names:
        if name not in FITTABLE:
            raise ConfigError(f"--fit {text}: {name} cannot be fitted; allowed: {', '.join(FITTABLE)} "
                              f"(G always)")
    if "G" not in names or len(set(names)) != len(names):
        raise ConfigError(f"--fit {text}: G, each name at most once, is required (e.g. --fit G,p,Ct,Mb)")
    return names


def check_speed(value, where="--speed") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not 0.01 <= value <= 200.0:
        raise ConfigError(f"{where} {value}: a speed in m/s between 0.01 and 200 is required "
                          f"(the Road FMU's range)")
    return float(value)


def check_arm_position(value, where="--arm-position") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise ConfigError(f"{where} {value}: a fraction of the way from the body to the wheel, 0 to 1, is "
                          "required (the thesis's: 1/3)")
    return float(value)


def check_n_co(value, where="--n-co") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 10.0:
        raise ConfigError(f"{where} {value}: a cut-off wavenumber in cycles/m, 0 to 10, is required")
    return float(value)


def check_p(value, where="--p") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value <= 6.0:
        raise ConfigError(f"{where} {value}: a slope 0 < p <= 6 is required")
    return float(value)


# ---------------------------------------------------------------------- model

def model(vehicle: dict, arm_position: float = ARM_POSITION) -> linear.StateSpace:
    """The passive quarter car (eqs 2.9-2.10 with tyre damping) with one more output,
    ``arm_acc = (1 - r) body_acc + r wheel_acc`` at the arm sensor's position r."""
    car = linear.quarter_car_passive(mb=vehicle["Mb"], mw=vehicle["Mw"], ks=vehicle["Ks"], cs=vehicle["Cs"],
                                     kt=vehicle["Kt"], ct=vehicle["Ct"])
    b, w, r = car.output_index("body_acc"), car.output_index("wheel_acc"), arm_position
    return linear.StateSpace(A=car.A, B=car.B, C=np.vstack([car.C, (1 - r) * car.C[b] + r * car.C[w]]),
                             D=np.vstack([car.D, (1 - r) * car.D[b] + r * car.D[w]]), states=car.states,
                             inputs=car.inputs, outputs=car.outputs + ("arm_acc",))


def rms_model(vehicle, G, p, V, band=RMS_BAND, arm_position=ARM_POSITION, n_co=N_CO, signals=tuple(SIGNALS)):
    """Exact band rms of each signal of the model (signal name -> value in its unit)."""
    system, road = model(vehicle, arm_position), SingleSlope(G, p, n_co or None)
    try:
        return {s: linear.rms(system, road, V, OUTPUTS[s], band=band) for s in signals}
    except linear.UnstableClosedLoop as exc:  # e.g. Ks = 0: the body height has no restoring force
        raise ConfigError(f"the car ({', '.join(f'{k} = {v:g}' for k, v in vehicle.items())}) has no exact rms: "
                          f"{exc}") from None


def model_psd(vehicle, G, p, V, f, arm_position=ARM_POSITION, n_co=N_CO, signals=tuple(SIGNALS)):
    """The model's one-sided PSD of each signal at frequencies f (unit^2/Hz)."""
    psd = linear.output_psd(model(vehicle, arm_position), SingleSlope(G, p, n_co or None), V, f,
                            outputs=[OUTPUTS[s] for s in signals])
    return {s: psd[OUTPUTS[s]] for s in signals}


# ------------------------------------------------------------------- results

@dataclass(frozen=True)
class Estimate:
    """A parameter's value with its confidence interval (lo == hi == value when it was not fitted)."""

    name: str
    value: float
    lo: float
    hi: float
    fitted: bool

    @property
    def unit(self) -> str:
        return UNITS[self.name]


@dataclass
class _Solution:
    estimates: dict
    vehicle: dict
    G: float
    p: float
    residuals: np.ndarray
    dof: int
    cost_rms: float  # rms of the residuals (natural log)
    condition: float  # of J^T J (ill-conditioned: parameters not separately identifiable)


@dataclass
class PsdFit:
    """A PSD fit: the estimates, the measured and modelled PSDs and the residuals."""

    file: str
    V: float
    band: tuple
    signals: tuple
    arm_position: float
    n_co: float
    fit: tuple
    confidence: float
    estimates: dict
    vehicle: dict
    f: np.ndarray             # PSD frequencies in the band, Hz
    f_all: np.ndarray         # every Welch frequency, Hz
    measured: dict            # signal -> Welch PSD on f_all
    modelled: dict            # signal -> model PSD on f_all
    residual: float           # rms of all log residuals (natural log)
    residual_by_signal: dict  # signal -> rms log residual
    nperseg: int
    segments: int
    edof: float               # equivalent degrees of freedom of each Welch bin
    bias: float               # ln of the smearing factor's inverse: E[ln S_hat] - ln E[S_hat], as estimated
    clusters: int
    dof: int
    condition: float
    duration: float
    fs: float

    @property
    def G(self) -> float:
        return self.estimates["G"].value

    @property
    def p(self) -> float:
        return self.estimates["p"].value


@dataclass(frozen=True)
class RmsRun:
    name: str
    vehicle: dict
    values: dict              # signal -> measured rms


@dataclass(frozen=True)
class RmsRoad:
    name: str
    description: str
    V: float
    runs: tuple
    thesis: dict              # {"G": .., "p": .., "source": ..} or {}


@dataclass(frozen=True)
class RmsData:
    path: Path
    source: str
    notes: tuple
    band: tuple
    arm_position: float
    n_co: float
    vehicle: dict
    roads: tuple


@dataclass
class RmsRoadFit:
    road: RmsRoad
    estimates: dict
    vehicles: list            # each run's car as fitted
    fitted: list              # per run: signal -> model rms at the estimates
    at_thesis: list | None    # per run: signal -> model rms at the thesis's G, p (else None)
    residuals: list           # per run: signal -> ln(measured / model)
    residual: float           # rms of the log residuals
    thesis_residual: float | None
    dof: int
    condition: float
    at_thesis_p: "RmsRoadFit | None" = None  # G (and car parameters) fitted with p held at the thesis's

    @property
    def G(self) -> float:
        return self.estimates["G"].value

    @property
    def p(self) -> float:
        return self.estimates["p"].value


@dataclass
class RmsFit:
    data: RmsData
    fit: tuple
    confidence: float
    roads: list = field(default_factory=list)


# ---------------------------------------------------------------- least squares

def _pack(names, G, p, vehicle):
    """Start vector: ln G, p, ln of each fitted car parameter."""
    x = []
    for name in names:
        if name == "G":
            x.append(math.log(G))
        elif name == "p":
            x.append(p)
        else:
            x.append(math.log(vehicle[name] if vehicle[name] > 0 else _FIT_START[name]))
    return np.array(x)


def _unpack(names, x, G, p, vehicle):
    vehicle = dict(vehicle)
    for name, value in zip(names, x):
        if name == "G":
            G = math.exp(value)
        elif name == "p":
            p = float(value)
        else:
            vehicle[name] = math.exp(value)
    return G, p, vehicle


def _bounds(names, x0):
    """p within the Road FMU's (0, 6]; a car parameter within a factor 1000 of its start."""
    lo = [0.05 if n == "p" else -np.inf if n == "G" else x0[k] - math.log(1e3) for k, n in enumerate(names)]
    hi = [6.0 if n == "p" else np.inf if n == "G" else x0[k] + math.log(1e3) for k, n in enumerate(names)]
    return lo, hi


def _estimates(names, x, cov, t, G, p, vehicle, all_vehicle=True):
    """Estimates with intervals x +- t sd (exp of it for ln-parameters)."""
    out = {}
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for k, name in enumerate(names):
        lo, hi = x[k] - t * sd[k], x[k] + t * sd[k]
        if name == "p":
            out[name] = Estimate(name, float(x[k]), float(lo), float(hi), True)
        else:
            with np.errstate(over="ignore"):
                out[name] = Estimate(name, math.exp(x[k]), float(np.exp(lo)), float(np.exp(hi)), True)
    if "p" not in out:
        out["p"] = Estimate("p", p, p, p, False)
    if all_vehicle:
        for name, value in vehicle.items():
            if name not in out:
                out[name] = Estimate(name, value, value, value, False)
    order = ["G", "p", *TABLE_3_1]
    return {name: out[name] for name in order if name in out}


def _solve(names, residual, x0):
    lo, hi = _bounds(names, x0)
    x0 = np.clip(x0, np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    with np.errstate(all="ignore"):
        result = optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf", x_scale="jac",
                                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    if not result.success or not np.all(np.isfinite(result.fun)):
        raise ConfigError(f"the least-squares fit of {', '.join(names)} did not converge ({result.message})")
    return result


def _covariance(J, meat=None, scale=1.0):
    """``scale (J^T J)^-1 [meat] (J^T J)^-1`` (the sandwich when `meat` is given); a parameter
    the residuals do not depend on (a zero column, e.g. a tyre damping fitted down to nothing)
    gets an infinite variance rather than the pseudo-inverse's zero."""
    norms = np.linalg.norm(J, axis=0)
    dead = norms <= 1e-9 * max(norms.max(), 1e-300)
    bread = np.linalg.pinv(J.T @ J)
    cov = scale * (bread if meat is None else bread @ meat @ bread)
    for k in np.flatnonzero(dead):
        cov[k, k] = np.inf
    return cov


def _jacobian(residual, x, names):
    """Central-difference Jacobian of the residual vector at x."""
    J = np.empty((residual(x).size, x.size))
    for k in range(x.size):
        h = 1e-5 * max(1.0, abs(x[k]))
        e = np.zeros_like(x)
        e[k] = h
        J[:, k] = (residual(x + e) - residual(x - e)) / (2 * h)
    return J


# ------------------------------------------------------------------- PSD fit

def welch_plan(m: Measurements, band) -> tuple[int, int]:
    """Welch segment length and count for a band: a power of two covering 4 periods of
    the band's lower edge, at most half the record (so at least three half-overlapping segments)."""
    n = m.time.size
    want = 2 ** math.ceil(math.log2(4.0 / band[0] * m.fs))
    most = 2 ** math.floor(math.log2(n / 2))
    nperseg = int(min(want, most))
    step = nperseg - nperseg // 2
    return nperseg, (n - nperseg) // step + 1


def _edof(nperseg, segments):
    """Equivalent degrees of freedom of a Hann, half-overlapping Welch estimate (Percival & Walden)."""
    w = signal.get_window("hann", nperseg)
    w = w / np.sqrt(np.sum(w**2))
    shift = nperseg - nperseg // 2
    total = 0.0
    for m in range(1, segments):
        if m * shift >= nperseg:
            break
        total += (1 - m / segments) * np.sum(w[: nperseg - m * shift] * w[m * shift:]) ** 2
    return 2.0 * segments / (1.0 + 2.0 * total)


def check_band(band, m: Measurements, where="--band"):
    lo, hi = band
    file = str(m.path)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ConfigError(f"{where} {lo:g} {hi:g}: LOW HIGH in Hz with 0 < LOW < HIGH is required")
    nyquist = m.fs / 2
    if hi > nyquist:
        raise ConfigError(f"{where} {lo:g} {hi:g}: the upper edge is above the Nyquist frequency {nyquist:g} Hz "
                          f"of {file} (sampled at {m.fs:g} Hz); a band within 0 < f <= {nyquist:g} Hz is required")
    needed = MIN_PERIODS / lo
    if m.duration < needed:
        raise ConfigError(f"{file}: the record is {m.duration:g} s long, too short for {where} {lo:g} {hi:g}: "
                          f"{MIN_PERIODS} periods of the lower edge ({needed:g} s) are required; "
                          f"raise the lower edge to at least {MIN_PERIODS / m.duration:.3g} Hz or give a longer record")


def fit_psd(m: Measurements, V: float, vehicle: dict | None = None, band=PSD_BAND, fit=("G", "p"),
            arm_position=ARM_POSITION, n_co=N_CO, p=2.5, confidence=0.95) -> PsdFit:
    """Fit G, p (and any car parameters named in `fit`) to the PSDs of the measured signals.

    `p` is the slope's start (and its value if p is not fitted); `vehicle` the car (default
    Table 3.1), its values the starts of fitted parameters.
    """
    vehicle = dict(TABLE_3_1 if vehicle is None else vehicle)
    band = (float(band[0]), float(band[1]))
    check_band(band, m)
    signals = tuple(m.signals)
    nperseg, segments = welch_plan(m, band)
    measured = {}
    for s in signals:
        f_all, S = signal.welch(m.signals[s], fs=m.fs, window="hann", nperseg=nperseg, detrend="constant")
        measured[s] = S
    inside = (f_all >= band[0]) & (f_all <= band[1])
    f = f_all[inside]
    clusters = f.size // CLUSTER_BINS
    if clusters < len(fit) + 3:
        raise ConfigError(f"--band {band[0]:g} {band[1]:g}: holds {f.size} PSD bins of {m.fs / nperseg:.3g} Hz, "
                          f"too few to fit {len(fit)} parameters with intervals; "
                          f"at least {(len(fit) + 3) * CLUSTER_BINS} bins (a wider band or a longer record) are required")
    for s in signals:
        if not np.all(measured[s][inside] > 0):
            raise ConfigError(f"{m.path}: column {s}: no power in part of the band {band[0]:g}-{band[1]:g} Hz "
                              "(a constant signal?); a measured signal is required")
    edof = _edof(nperseg, segments)
    logS = np.concatenate([np.log(measured[s][inside]) for s in signals])

    # Start: with the car fixed, ln S - ln|H|^2 = ln G + (p - 1) ln V - p ln f (above the cut-off).
    base = model_psd(vehicle, 1.0, 0.0, V, f, arm_position, 0.0, signals)  # |H|^2 / V
    y = np.concatenate([np.log(measured[s][inside]) - np.log(base[s] * V) for s in signals])
    lnf = np.tile(np.log(f), len(signals))
    if "p" in fit:
        slope, icept = np.polyfit(lnf, y, 1)
        p0 = float(np.clip(-slope, 0.5, 5.5))
        G0 = math.exp(icept - (p0 - 1) * math.log(V))
    else:
        p0 = p
        G0 = math.exp(np.mean(y + p0 * lnf) - (p0 - 1) * math.log(V))

    def residual(x):
        G_, p_, car = _unpack(fit, x, G0, p0, vehicle)
        S = model_psd(car, G_, p_, V, f, arm_position, n_co, signals)
        with np.errstate(divide="ignore"):
            return logS - np.concatenate([np.log(S[s]) for s in signals])

    result = _solve(fit, residual, _pack(fit, G0, p0, vehicle))
    x = result.x
    # The log of a PSD estimate is biased low (E[ln S_hat] < ln E[S_hat]); G scales every
    # model PSD, so it is corrected by the smearing factor mean(S_hat / S_model) (Duan 1983).
    bias = -float(np.log(np.mean(np.exp(residual(x)))))
    x[list(fit).index("G")] -= bias
    r = residual(x)
    J = _jacobian(residual, x, fit)
    # Cluster-robust covariance: clusters of CLUSTER_BINS adjacent bins, all signals together.
    nbin = f.size
    labels = np.tile(np.minimum(np.arange(nbin) // CLUSTER_BINS, clusters - 1), len(signals))
    meat = np.zeros((len(fit), len(fit)))
    for g in range(clusters):
        score = J[labels == g].T @ r[labels == g]
        meat += np.outer(score, score)
    cov = _covariance(J, meat, clusters / (clusters - len(fit)))
    dof = clusters - len(fit)
    t = student_quantile(0.5 + confidence / 2, dof)
    G, p_fit, car = _unpack(fit, x, G0, p0, vehicle)
    estimates = _estimates(fit, x, cov, t, G, p_fit, car)
    modelled = model_psd(car, G, p_fit, V, np.maximum(f_all, 1e-6), arm_position, n_co, signals)
    per = {s: float(np.sqrt(np.mean(r[k * nbin:(k + 1) * nbin] ** 2))) for k, s in enumerate(signals)}
    return PsdFit(file=str(m.path), V=V, band=band, signals=signals, arm_position=arm_position, n_co=n_co,
                  fit=tuple(fit), confidence=confidence, estimates=estimates, vehicle=car, f=f, f_all=f_all,
                  measured=measured, modelled=modelled, residual=float(np.sqrt(np.mean(r**2))),
                  residual_by_signal=per, nperseg=nperseg, segments=segments, edof=edof, bias=bias,
                  clusters=clusters, dof=dof, condition=float(np.linalg.cond(J.T @ J)), duration=m.duration,
                  fs=m.fs)


# ------------------------------------------------------------------- rms fit

_RMS_KEYS = ("source", "notes", "band", "arm_position", "n_co", "vehicle", "roads")
_ROAD_KEYS = ("name", "description", "speed", "thesis", "runs")
_RUN_KEYS = ("name", "vehicle", *SIGNALS)


def read_rms(path, vehicle_pairs=(), arm_position=None, n_co=None) -> RmsData:
    """Read an rms-values file (TOML, see orchestrator/data/table8_1.toml); `vehicle_pairs`
    (``--vehicle``) override the file's car, a run's own ``vehicle`` overrides both."""
    path = Path(path)
    file = str(path)
    raw = read.toml_file(path, "rms-values file")

    def fail(key, value, allowed):
        shown = f" = {value!r}" if value is not None else ""
        return ConfigError(f"{file}: {key}{shown}: {allowed}")

    def keys(table, allowed, where):
        if not isinstance(table, dict):
            raise fail(where, table, "a table is required")
        for key in table:
            if key not in allowed:
                raise fail(f"{where}.{key}" if where else key, table[key],
                           f"unknown key; allowed keys: {', '.join(allowed)}")

    def number(value, where, what, low=0.0, strict=True):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or value < low or (strict and value == low):
            raise fail(where, value, f"{what} is required")
        return float(value)

    def car(table, where, base):
        if not isinstance(table, dict):
            raise fail(where, table, f"a table of car parameters ({', '.join(TABLE_3_1)}, SI) is required")
        out = dict(base)
        for key, value in table.items():
            try:
                check_vehicle_value(key, value, f"{file}: {where}.{key} = {value!r}")
            except ConfigError as exc:
                raise ConfigError(str(exc)) from None
            out[key] = float(value)
        return out

    keys(raw, _RMS_KEYS, "")
    source = raw.get("source")
    if not isinstance(source, str) or not source.strip():
        raise fail("source", source, "a string naming where the values come from is required")
    notes = raw.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise fail("notes", notes, "an array of strings is required")
    band = raw.get("band", list(RMS_BAND))
    if (not isinstance(band, list) or len(band) != 2
            or any(isinstance(b, bool) or not isinstance(b, (int, float)) or not math.isfinite(b) for b in band)
            or not 0 < band[0] < band[1]):
        raise fail("band", band, "[low, high] in Hz with 0 < low < high is required (the band of the rms values)")
    arm = check_arm_position(raw.get("arm_position", ARM_POSITION), f"{file}: arm_position =") \
        if arm_position is None else arm_position
    cut = check_n_co(raw.get("n_co", N_CO), f"{file}: n_co =") if n_co is None else n_co
    common = parse_vehicle(vehicle_pairs, base=car(raw.get("vehicle", {}), "vehicle", TABLE_3_1))
    roads_raw = raw.get("roads")
    if not isinstance(roads_raw, list) or not roads_raw:
        raise fail("roads", roads_raw, "at least one [[roads]] table is required")
    roads, names = [], []
    for i, entry in enumerate(roads_raw):
        where = f"roads[{i}]"
        keys(entry, _ROAD_KEYS, where)
        name = entry.get("name")
        if not isinstance(name, str) or not name.strip() or name in names:
            raise fail(f"{where}.name", name, "a road name, unique in the file, is required")
        names.append(name)
        description = entry.get("description", "")
        if not isinstance(description, str):
            raise fail(f"{where}.description", description, "a string is required")
        V = entry.get("speed")
        if V is None:
            raise fail(f"{where}.speed", None, "missing; the run's speed in m/s is required")
        try:
            V = check_speed(V, f"{file}: {where}.speed =")
        except ConfigError as exc:
            raise ConfigError(str(exc)) from None
        thesis = entry.get("thesis", {})
        keys(thesis, ("G", "p", "source"), f"{where}.thesis")
        thesis = dict(thesis)
        for key in ("G", "p"):
            if key in thesis:
                thesis[key] = number(thesis[key], f"{where}.thesis.{key}", "a number > 0")
        runs_raw = entry.get("runs")
        if not isinstance(runs_raw, list) or not runs_raw:
            raise fail(f"{where}.runs", runs_raw, "at least one [[roads.runs]] table is required")
        runs, run_names = [], []
        for j, run in enumerate(runs_raw):
            at = f"{where}.runs[{j}]"
            keys(run, _RUN_KEYS, at)
            run_name = run.get("name")
            if not isinstance(run_name, str) or not run_name.strip() or run_name in run_names:
                raise fail(f"{at}.name", run_name, "a run name, unique within the road, is required")
            run_names.append(run_name)
            values = {s: number(run[s], f"{at}.{s}", f"an rms value > 0 in {SIGNALS[s][0]}")
                      for s in SIGNALS if s in run}
            if not values:
                raise fail(at, None, f"give at least one rms value: {', '.join(SIGNALS)}")
            runs.append(RmsRun(run_name, car(run.get("vehicle", {}), f"{at}.vehicle", common), values))
        roads.append(RmsRoad(name, description, V, tuple(runs), thesis))
    return RmsData(path=path, source=source, notes=tuple(notes), band=(float(band[0]), float(band[1])),
                   arm_position=arm, n_co=cut, vehicle=common, roads=tuple(roads))


def fit_rms(data: RmsData, fit=("G", "p"), p=3.0, confidence=0.95) -> RmsFit:
    """Fit each road's G, p (and any car parameters in `fit`, shared by its runs) to its rms values;
    where p is fitted and the road has the thesis's p, also G alone at the thesis's p (G's unit,
    m^(3-p), depends on p, so G is comparable only at equal p)."""
    out = RmsFit(data=data, fit=tuple(fit), confidence=confidence)
    for road in data.roads:
        result = _fit_road(data, road, tuple(fit), p, confidence)
        if "p" in fit and "p" in road.thesis:
            result.at_thesis_p = _fit_road(data, road, tuple(n for n in fit if n != "p"), road.thesis["p"],
                                           confidence)
        out.roads.append(result)
    return out


def _fit_road(data: RmsData, road: RmsRoad, fit, p, confidence) -> "RmsRoadFit":
    pairs = [(k, s) for k, run in enumerate(road.runs) for s in run.values]
    measured = np.log([road.runs[k].values[s] for k, s in pairs])
    if len(pairs) <= len(fit):
        raise ConfigError(f"{data.path}: road {road.name}: {len(pairs)} rms values cannot fit "
                          f"{len(fit)} parameters ({', '.join(fit)}) with an interval; more values than "
                          "parameters are required")
    cars = [run.vehicle for run in road.runs]

    def cars_at(x):
        changed = {n: math.exp(v) for n, v in zip(fit, x) if n not in ("G", "p")}
        return [{**c, **changed} for c in cars]

    def modelled(G_, p_, runs_cars):
        values = []
        for k, s in pairs:
            values.append(rms_model(runs_cars[k], G_, p_, road.V, data.band, data.arm_position, data.n_co,
                                    (s,))[s])
        return np.log(values)

    def residual(x):
        G_, p_, _ = _unpack(fit, x, 1.0, p0, cars[0])
        return measured - modelled(G_, p_, cars_at(x))

    p0 = p
    G0 = math.exp(2 * np.mean(measured - modelled(1.0, p0, cars)))  # rms is proportional to sqrt(G)
    x0 = _pack(fit, G0, p0, cars[0])
    for n in fit:  # each fitted car parameter starts from the first run's value
        if n not in ("G", "p"):
            x0[list(fit).index(n)] = math.log(cars[0][n] if cars[0][n] > 0 else _FIT_START[n])
    result = _solve(fit, residual, x0)
    x = result.x
    r = residual(x)
    J = _jacobian(residual, x, fit)
    dof = len(pairs) - len(fit)
    s2 = float(r @ r) / dof
    t = student_quantile(0.5 + confidence / 2, dof)
    G, p_fit, _ = _unpack(fit, x, 1.0, p0, cars[0])
    fitted_cars = cars_at(x)
    estimates = _estimates(fit, x, _covariance(J, scale=s2), t, G, p_fit, fitted_cars[0], all_vehicle=False)
    for n in fit:
        if n not in ("G", "p"):
            estimates[n] = estimates.pop(n)  # keep after G, p
    model_values = np.exp(modelled(G, p_fit, fitted_cars))
    fitted = [dict() for _ in road.runs]
    residuals = [dict() for _ in road.runs]
    for (k, s), value, res in zip(pairs, model_values, r):
        fitted[k][s] = float(value)
        residuals[k][s] = float(res)
    at_thesis, thesis_residual = None, None
    if "G" in road.thesis and "p" in road.thesis:
        thesis_values = np.exp(modelled(road.thesis["G"], road.thesis["p"], cars))
        at_thesis = [dict() for _ in road.runs]
        for (k, s), value in zip(pairs, thesis_values):
            at_thesis[k][s] = float(value)
        thesis_residual = float(np.sqrt(np.mean((measured - np.log(thesis_values)) ** 2)))
    return RmsRoadFit(road=road, estimates=estimates, vehicles=fitted_cars, fitted=fitted,
                                at_thesis=at_thesis, residuals=residuals,
                                residual=float(np.sqrt(np.mean(r**2))), thesis_residual=thesis_residual,
                      dof=dof, condition=float(np.linalg.cond(J.T @ J)))
