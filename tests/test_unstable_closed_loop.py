"""No exact value for an unstable closed loop: the chapter-4 StateFeedback law with
the sign of K_body_velocity flipped (and a half-car law likewise) is refused by the
frequency-domain criteria, with its rightmost eigenvalue."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator import contour, half_car, identify, linear, road_spectra
from orchestrator.errors import ConfigError
from orchestrator.scenario import thesis_tables

ROAD = road_spectra.SingleSlope(G=5e-6, p=2.5, n_co=0.005)
V = 20.0
#: Table 9.1's limited-state law (scenarios/ch4.toml), SI.
DESIGN = {"K_deflection": -7239.39, "K_body_road": 0.0, "K_road": 0.0, "K_wheel_velocity": -444.433,
          "K_body_velocity": 2355.64}
FLIPPED = {**DESIGN, "K_body_velocity": -2355.64}


def closed_loop(gains: dict) -> linear.StateSpace:
    car = linear.quarter_car_active()
    return linear.close_loop(car, {"suspension_deflection": gains["K_deflection"],
                                   "wheel_velocity": gains["K_wheel_velocity"],
                                   "body_velocity": gains["K_body_velocity"]})


def rightmost(A) -> complex:
    """The rightmost eigenvalue, straight from numpy (of a pair, the one with positive imaginary part)."""
    lam = np.linalg.eigvals(A)
    top = lam[lam.real == lam.real.max()]
    return complex(top[np.argmax(top.imag)])


# ------------------------------------------------------------ linear level

def test_flipped_law_is_refused_by_the_quarter_car_criteria():
    model = closed_loop(FLIPPED)
    expected = rightmost(model.A)
    assert expected.real > 3.0  # the premise: the flipped law is unstable
    for evaluate in (lambda: linear.criteria(model, ROAD, V), lambda: linear.rms(model, ROAD, V, "body_acc"),
                     lambda: linear.band_mean_square(model, ROAD, V, "tyre_load")):
        with pytest.raises(linear.UnstableClosedLoop) as info:
            evaluate()
        assert info.value.eigenvalue == pytest.approx(expected, rel=1e-12)
        assert isinstance(info.value, ArithmeticError)
        assert str(info.value) == f"unstable closed loop (rightmost eigenvalue {expected:+.3g} 1/s)"
    # the design's law is stable and still evaluated
    good = closed_loop(DESIGN)
    assert linear.require_stable(good) == pytest.approx(rightmost(good.A), rel=1e-12)
    assert linear.require_stable(good).real < 0
    assert all(np.isfinite(linear.criteria(good, ROAD, V)))


def test_stability_verdict_edges():
    assert linear.unstable(0j) and linear.unstable(complex(np.nan, 0.0)) and not linear.unstable(-1e-9 + 5j)
    broken = np.eye(2)
    broken[0, 1] = np.inf
    assert np.isnan(linear.rightmost_eigenvalue(broken))
    assert "non-finite" in linear.unstable_reason(linear.rightmost_eigenvalue(broken))
    # a stack: one verdict per matrix, as for one matrix alone
    stack = np.stack([closed_loop(DESIGN).A, closed_loop(FLIPPED).A, broken.repeat(2, 0).repeat(2, 1)])
    values = linear.rightmost_eigenvalue(stack)
    assert values[0] == pytest.approx(rightmost(stack[0])) and values[1] == pytest.approx(rightmost(stack[1]))
    assert list(linear.unstable(values)) == [False, True, True]


def test_batch_criteria_gives_no_row_for_an_unstable_model():
    models = [closed_loop(DESIGN), closed_loop(FLIPPED), closed_loop({**DESIGN, "K_body_velocity": 1000.0})]
    got = contour.batch_criteria(models, ROAD, V)
    assert np.isnan(got[1]).all()
    for k in (0, 2):
        assert got[k] == pytest.approx(tuple(linear.criteria(models[k], ROAD, V)), rel=1e-10)


def test_a_destabilising_half_car_law_is_refused():
    K = np.array(thesis_tables()["eq7.48.K_AU"]["K"])
    stable = half_car.close_loop(half_car.half_car_active(), half_car.controller_parameters(K))
    assert all(np.isfinite(half_car.criteria(stable, ROAD, V).rear))
    flipped = K.copy()
    flipped[0, 3], flipped[1, 5] = -K[0, 3], -K[1, 5]  # each end's body-velocity gain, sign flipped
    model = half_car.close_loop(half_car.half_car_active(), half_car.controller_parameters(flipped))
    expected = rightmost(model.A)
    assert expected.real > 0
    with pytest.raises(linear.UnstableClosedLoop) as info:
        half_car.criteria(model, ROAD, V)
    assert info.value.eigenvalue == pytest.approx(expected, rel=1e-12)
    with pytest.raises(linear.UnstableClosedLoop):  # with the FMU's Pade rear road too
        half_car.criteria(half_car.pade_rear_road(model, V), ROAD, V)


# --------------------------------------------------------------- identify

def test_identify_refuses_a_car_with_no_spring_in_one_line():
    car = identify.parse_vehicle(["Ks=0"])
    with pytest.raises(ConfigError) as info:
        identify.rms_model(car, 1e-6, 2.5, 20.0)
    message = str(info.value)
    assert "\n" not in message and "Ks = 0" in message and "unstable closed loop" in message
