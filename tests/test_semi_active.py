"""The semi-active quarter car's valve (threshold delay, first-order lag,
limits) and the three damper controllers, through fmpy's low-level API."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import Instance, fmu_path
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System

H = 1e-3


@pytest.fixture
def make(unpack):
    made = []

    def factory(model: str, **values):
        folder, md = unpack(model)
        inst = Instance(folder, md, name=f"{model}{len(made)}")
        made.append(inst)
        inst.initialize(**values)
        return inst

    yield factory
    for inst in made:
        inst.free()


def drive_demand(car: Instance, demands: list[float]) -> np.ndarray:
    """Set a demand at each communication point; return (accepted, actual coefficient) at each."""
    rows = []
    vr = car.vr["damping_demand"]
    for k, demand in enumerate(demands):
        car.slave.setReal([vr], [demand])
        rows.append(car.get("accepted_demand", "damping_coefficient"))
        car.slave.doStep(k * H, H)
    return np.array(rows)


def test_always_hard_ideal_semi_active_equals_the_passive_car():
    road = Component("road", fmu_path("Road"), {"V": 20.0, "seed": 4})
    both = System([road, Component("passive", fmu_path("QuarterCarPassive"), {"Cs": 1500.0, "Ks": 22000.0}),
                   Component("semi", fmu_path("QuarterCarSemiActive"), {"Ks": 22000.0})],
                  [Connection("road.front_height", "passive.road_height"),
                   Connection("road.front_velocity", "passive.road_velocity"),
                   Connection("road.front_height", "semi.road_height"),
                   Connection("road.front_velocity", "semi.road_velocity")],
                  unconnected=frozenset({"semi.damping_demand"}))  # left at its start value: always hard
    names = ["body_acceleration", "tyre_load", "suspension_deflection", "damper_force", "wheel_velocity"]
    frame = simulate(both, 5.0, 2e-3, [f"{c}.{n}" for c in ("passive", "semi") for n in names])
    for n in names:
        np.testing.assert_allclose(frame[f"semi.{n}"], frame[f"passive.{n}"], rtol=0, atol=1e-9, err_msg=n)


def test_threshold_delay_ignores_short_demands_and_accepts_persistent_ones(make):
    car = make("QuarterCarSemiActive", T_threshold=0.010, damping_demand=1000.0)
    demands = [1000.0] * 10 + [2000.0] * 5 + [1000.0] * 20 + [2000.0] * 30
    accepted = drive_demand(car, demands)[:, 0]
    assert np.all(accepted[:35] == 1000.0)  # the 5 ms pulse is ignored
    assert np.all(accepted[35:45] == 1000.0) and accepted[45] == 2000.0  # accepted 10 ms after it was set


def test_first_order_lag_of_the_actual_coefficient(make):
    T = 0.010
    car = make("QuarterCarSemiActive", T_valve=T, damping_demand=500.0, integrator_step=1e-5)
    rows = drive_demand(car, [2500.0] * 40)
    t = np.arange(40) * H
    expected = 2500.0 - 2000.0 * np.exp(-t / T)
    np.testing.assert_allclose(rows[:, 1], expected, rtol=1e-6)


def test_limits_clamp_the_demand(make):
    car = make("QuarterCarSemiActive", C_min=300.0, C_max=2500.0)
    accepted = drive_demand(car, [0.0, 5000.0, 1200.0, -10.0])[:, 0]
    assert list(accepted) == [300.0, 2500.0, 1200.0, 300.0]


def test_clipped_optimal_passes_only_dissipative_demands(make):
    ctrl = make("ClippedOptimal")
    K2, K3, K4 = 8659.0, -147.0, 1536.0
    for deflection, v1, v2 in [(0.01, 0.3, -0.1), (-0.02, 0.1, 0.4), (0.0, -0.2, 0.2), (0.005, 0.0, 0.0)]:
        ctrl.set(suspension_deflection=deflection, wheel_velocity=v1, body_velocity=v2)
        u = -(K2 * deflection + K3 * v1 + K4 * v2)
        demand, force = ctrl.get("damping_demand", "demanded_force")
        assert force == pytest.approx(u)
        v = v1 - v2
        assert demand == pytest.approx(u / v if u * v > 0 else 0.0)


def test_karnopp_switches_on_the_sign_of_body_times_relative_velocity(make):
    ctrl = make("Karnopp", C_hard=2500.0, C_soft=750.0)
    for v1, v2, expected in [(0.1, 0.3, 2500.0), (0.5, 0.3, 750.0), (0.1, -0.3, 2500.0), (-0.5, -0.3, 750.0)]:
        ctrl.set(wheel_velocity=v1, body_velocity=v2)
        assert ctrl.get("damping_demand") == [expected]


def test_adaptive_rises_at_once_holds_and_falls_after_the_hold(make):
    ctrl = make("Adaptive", V=22.35)
    soft, hard = 0.025, 0.068  # the 50 mph limits
    assert ctrl.get("soft_limit", "hard_limit") == pytest.approx([soft, hard])
    h = 0.01
    demands = []
    profile = [0.0] * 10 + [0.03] + [0.0] * 80 + [0.08] + [0.0] * 80
    for k, d in enumerate(profile):
        ctrl.set(suspension_deflection=d)
        demands.append(ctrl.get("damping_demand")[0])
        ctrl.slave.doStep(k * h, h)
    demands = np.array(demands)
    assert np.all(demands[:10] == 1000.0)
    assert np.all(demands[10:60] == 1500.0)  # risen at once, held 0.5 s
    assert np.all(demands[60:91] == 1000.0)  # fallen when the hold expired
    assert np.all(demands[91:141] == 2000.0) and np.all(demands[141:] == 1000.0)


def test_adaptive_limits_interpolate_between_the_table_speeds(make):
    ctrl = make("Adaptive", V=(17.9 + 22.35) / 2)
    assert ctrl.get("soft_limit", "hard_limit") == pytest.approx([(0.031 + 0.025) / 2, (0.071 + 0.068) / 2])
    fast = make("Adaptive", V=40.0)
    assert fast.get("soft_limit", "hard_limit") == pytest.approx([0.020, 0.058])


def test_semi_active_loop_runs_with_each_controller():
    for controller in ("ClippedOptimal", "Karnopp", "Adaptive"):
        ctrl = fmu_path(controller)
        from fmpy import read_model_description
        inputs = [v.name for v in read_model_description(str(ctrl)).modelVariables if v.causality == "input"]
        system = System([Component("road", fmu_path("Road"), {"V": 20.0}),
                         Component("car", fmu_path("QuarterCarSemiActive"),
                                   {"C_min": 300.0, "C_max": 2500.0, "T_valve": 0.01, "T_threshold": 0.01}),
                         Component("ctrl", ctrl)],
                        [Connection("road.front_height", "car.road_height"),
                         Connection("road.front_velocity", "car.road_velocity"),
                         Connection("ctrl.damping_demand", "car.damping_demand")]
                        + [Connection(f"car.{i}", f"ctrl.{i}") for i in inputs])
        frame = simulate(system, 2.0, H, ["car.damping_coefficient", "car.body_acceleration"])
        assert frame["car.damping_coefficient"].between(300.0, 2500.0).all(), controller
        assert math.isfinite(frame["car.body_acceleration"].abs().max())
