"""The Road FMU: its spectrum matches the requested PSD, the rear output is
the front one delayed by wheelbase/V, seeds are reproducible, output
derivatives are consistent, and a measured profile is read from a CSV file
with clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from conftest import Instance
from orchestrator.analysis.road_spectra import SingleSlope, TwoSlope, iso8608
from orchestrator.analysis.spectra import band_mean_square, psd

MODEL = "Road"
SOURCE = {"single_slope": 1, "two_slope": 2, "iso8608": 3, "file": 4}


@pytest.fixture
def road(unpack):
    folder, md = unpack(MODEL)
    made = []

    def factory(**kwargs):
        inst = Instance(folder, md, name=f"road{len(made)}")
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()


def sample(inst: Instance, n: int, h: float, names=("front_height",)) -> np.ndarray:
    rows = []
    for k in range(n):
        rows.append(inst.get(*names))
        inst.slave.doStep(k * h, h)
    return np.array(rows)


@pytest.mark.parametrize("params,spectrum", [
    ({"source": 1, "G": 5e-6, "p": 2.5, "n_co": 0.005}, SingleSlope(G=5e-6, p=2.5, n_co=0.005)),
    ({"source": 2, "G": 2e-6, "n0": 0.159, "p1": 3.0, "p2": 2.25, "n_co": 0.01},
     TwoSlope(G=2e-6, n0=0.159, p1=3.0, p2=2.25, n_co=0.01)),
    ({"source": 3, "iso_class": 3, "n_co": 0.0}, iso8608("C")),
])
def test_spectrum_matches_the_requested_psd(road, params, spectrum):
    V, h = 20.0, 2e-3
    period = 2**16 * 0.05  # one period of the generated profile: exact band powers
    n = int(round(period / V / h))
    inst = road()
    inst.initialize(V=V, length=period, **params)
    x = sample(inst, n, h)[:, 0]
    f, S = psd(x, 1 / h, method="periodogram", window="boxcar")
    edges = 0.15 * 2.0 ** np.arange(0, 7.5, 1.0)  # octaves 0.15 .. 15 Hz
    fine = np.geomspace(0.1, 20, 20000)
    for lo, hi in zip(edges[:-1], edges[1:]):
        measured = band_mean_square(f, S, band=(lo, hi))
        exact = band_mean_square(fine, spectrum.psd_frequency(fine, V), band=(lo, hi))
        assert measured == pytest.approx(exact, rel=0.05), (lo, hi)


def test_rear_is_the_front_delayed_by_wheelbase_over_speed(road):
    inst = road()
    V, wheelbase, h = 20.0, 2.5, 1e-3
    inst.initialize(V=V, wheelbase=wheelbase)
    rows = sample(inst, 2000, h, names=("front_height", "rear_height", "front_velocity", "rear_velocity"))
    lag = int(round(wheelbase / V / h))
    np.testing.assert_allclose(rows[lag:, 1], rows[:-lag, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[lag:, 3], rows[:-lag, 2], rtol=0, atol=1e-9)


def test_same_seed_same_profile_other_seed_other_profile(road):
    a, b, c = road(), road(), road()
    a.initialize(seed=7)
    b.initialize(seed=7)
    c.initialize(seed=8)
    xa, xb, xc = (sample(i, 3000, 2e-3)[:, 0] for i in (a, b, c))
    assert np.array_equal(xa, xb)
    assert abs(np.corrcoef(np.diff(xa), np.diff(xc))[0, 1]) < 0.1


def test_output_derivatives_are_the_time_derivatives(road):
    inst = road()
    inst.initialize(V=15.0, wheelbase=1.3)
    vr = [inst.vr[n] for n in ("front_height", "front_velocity", "rear_height", "rear_velocity")]
    h = 1e-5
    values, derivs = [], []
    for k in range(3):  # central differences around t = h
        values.append(inst.slave.getReal(vr))
        derivs.append(inst.slave.getRealOutputDerivatives(vr, [1, 1, 1, 1]))
        inst.slave.doStep(k * h, h)
    values, deriv = np.array(values), np.array(derivs[1])
    np.testing.assert_allclose(deriv[[0, 2]], values[1, [1, 3]], rtol=1e-12)
    central = (values[2] - values[0]) / (2 * h)
    np.testing.assert_allclose(central, deriv, rtol=1e-3)


def test_measured_profile_from_csv(road, tmp_path):
    path = tmp_path / "profile.csv"
    s = np.linspace(0.0, 100.0, 2001)
    height = 0.01 * np.sin(2 * np.pi * s / 7.0)
    path.write_text("distance_m,height_m\n" + "".join(f"{a:.6f},{b:.9f}\n" for a, b in zip(s, height)))
    inst = road()
    inst.initialize(stop=4.0, source=SOURCE["file"], file=str(path), V=20.0, wheelbase=2.0)
    rows = sample(inst, 100, 0.04, names=("front_height", "rear_height"))
    t = 0.04 * np.arange(100)
    np.testing.assert_allclose(rows[:, 1], 0.01 * np.sin(2 * np.pi * 20.0 * t / 7.0), atol=2e-6)
    np.testing.assert_allclose(rows[:, 0], 0.01 * np.sin(2 * np.pi * (2.0 + 20.0 * t) / 7.0), atol=2e-6)


def refused_at_initialisation(inst: Instance, **values) -> str:
    inst.slave.setupExperiment(startTime=0.0, stopTime=values.pop("stop", None))
    inst.set(**values)
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    return inst.errors()


def test_missing_file_is_named_literally_even_with_percent_signs(road, tmp_path):
    missing = tmp_path / "no %s such %d file.csv"
    errors = refused_at_initialisation(road(), source=SOURCE["file"], file=str(missing))
    assert str(missing) in errors
    assert "No such file" in errors


def test_malformed_file_names_the_line(road, tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("0,0\n1,0.001\n2,abc\n3,0\n4,0\n")
    errors = refused_at_initialisation(road(), source=SOURCE["file"], file=str(path))
    assert str(path) in errors and "line 3" in errors


def test_experiment_longer_than_the_file_is_refused(road, tmp_path):
    path = tmp_path / "short.csv"
    path.write_text("".join(f"{d},{0.001 * d}\n" for d in range(11)))
    errors = refused_at_initialisation(road(), source=SOURCE["file"], file=str(path), V=10.0, stop=5.0)
    assert "covers 0..10 m" in errors and "needs 0..50 m" in errors


def test_empty_file_name_is_refused(road):
    errors = refused_at_initialisation(road(), source=SOURCE["file"])
    assert "variable 'file' is empty" in errors
