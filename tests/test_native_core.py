"""The native stepping core gives the same results as the Python master, to
the last bit: both make the same FMI calls in the same order."""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import fmu_path
from orchestrator.fmi import native
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.master import simulate
from orchestrator.study.fmus import controller_connections
from orchestrator.fmi.system import Component, Connection, System

ROAD = [Connection("road.front_height", "car.road_height"), Connection("road.front_velocity", "car.road_velocity")]


def controlled(vehicle: str, controller: str, car=None, ctrl=None) -> System:
    pairs = controller_connections(fmu_path(vehicle), fmu_path(controller))
    return System([Component("road", fmu_path("Road"), {"V": 20.0, "seed": 3}),
                   Component("car", fmu_path(vehicle), car or {}), Component("ctrl", fmu_path(controller), ctrl or {})],
                  ROAD + [Connection(a, b) for a, b in pairs])


SYSTEMS = {
    "passive": lambda: System([Component("road", fmu_path("Road"), {"V": 20.0}),
                               Component("car", fmu_path("QuarterCarPassive"), {"damper": 2})], ROAD),
    "active": lambda: controlled("QuarterCarActive", "StateFeedback"),
    "switchable": lambda: controlled("QuarterCarSemiActive", "Karnopp", {"T_valve": 0.01, "T_threshold": 0.01}),
    "adaptive": lambda: controlled("QuarterCarSemiActive", "Adaptive", {"T_valve": 0.01, "T_threshold": 0.01}),
}
RECORD = ["car.body_acceleration", "car.tyre_load", "car.suspension_deflection", "road.front_height"]


@pytest.mark.parametrize("mode", ["ordered", "jacobi"])
@pytest.mark.parametrize("name", SYSTEMS)
def test_native_core_equals_the_python_master_bit_for_bit(name, mode):
    assert native.core() is not None, "the native core should build on this machine"
    kwargs = dict(stop_time=3.0, step=1e-3, record=RECORD, record_from=0.5, mode=mode)
    a = simulate(SYSTEMS[name](), engine="python", **kwargs)
    b = simulate(SYSTEMS[name](), engine="native", **kwargs)
    assert a.equals(b)


@pytest.mark.parametrize("mode", ["ordered", "jacobi"])
def test_the_adaptive_setting_is_recorded_alike_in_both_engines(mode):
    """ctrl.setting, the Adaptive FMU's Enumeration output, is recorded by both engines as the same
    int64 values, and the demand the car receives is the coefficient of that setting."""
    kwargs = dict(stop_time=3.0, step=1e-3, record=["ctrl.setting", "ctrl.damping_demand", "car.body_acceleration"],
                  record_from=0.5, mode=mode)
    a = simulate(SYSTEMS["adaptive"](), engine="python", **kwargs)
    b = simulate(SYSTEMS["adaptive"](), engine="native", **kwargs)
    assert a.equals(b)
    setting = a["ctrl.setting"]
    assert setting.dtype == np.int64 and set(setting) <= {0, 1, 2} and setting.nunique() >= 2
    coefficient = np.array([1000.0, 1500.0, 2000.0])  # Adaptive's defaults: C_soft, C_intermediate, C_hard
    np.testing.assert_array_equal(a["ctrl.damping_demand"], coefficient[setting])


def scaled_controller_inputs(system: System, which: set[str]) -> System:
    """The system with the connections into ctrl in `which` (by source) scaled by 2 and offset by 1."""
    return System(system.components, [Connection(c.source, c.target, factor=2.0, offset=1.0)
                                      if c.target.startswith("ctrl.") and c.source in which else c
                                      for c in system.connections])


def test_sets_to_one_fmu_with_no_read_of_it_between_are_one_call(monkeypatch):
    """StateFeedback's inputs come from the road (its height) and from the car, read after the road:
    with no read of the controller between them they are set by one fmi2SetReal per point (and at
    the initialisation), in either engine with the same results; scaled inputs join scaled ones
    only, so that an identity input still passes bit for bit."""
    from orchestrator.fmi.instance import FmuInstance
    sets = []
    set_array = FmuInstance.set_array

    def counted(self, kind, vrs, values):
        sets.append((self.name, len(vrs)))
        set_array(self, kind, vrs, values)

    monkeypatch.setattr(FmuInstance, "set_array", counted)
    car = {"car.suspension_deflection", "car.body_road_displacement", "car.wheel_velocity", "car.body_velocity"}
    points = 1 + 11  # the initialisation, then the 11 points of 10 steps
    for scaled, calls in ((set(), [5]), (car | {"road.front_height"}, [5]), (car, [1, 4])):
        system = scaled_controller_inputs(SYSTEMS["active"](), scaled)
        sets.clear()
        simulate(system, 0.01, 1e-3, RECORD, engine="python")
        assert [n for name, n in sets if name == "ctrl"] == calls * points
        for mode in ("ordered", "jacobi"):
            kwargs = dict(stop_time=1.0, step=1e-3, record=RECORD, mode=mode)
            assert simulate(system, engine="python", **kwargs).equals(simulate(system, engine="native", **kwargs))


def test_native_core_without_input_derivatives_equals_the_python_master():
    kwargs = dict(stop_time=1.0, step=2e-3, record=RECORD, input_derivatives=False)
    assert simulate(SYSTEMS["passive"](), engine="python", **kwargs).equals(
        simulate(SYSTEMS["passive"](), engine="native", **kwargs))


def test_a_failing_step_is_reported_with_its_logged_reason():
    """An integrator step far beyond RK4's stability limit makes the states overflow
    within one long communication step (200 internal steps, before the deflection
    limit can be checked): the FMU refuses the step, and both engines say which,
    when and why, naming an output the overflow reached."""
    system = System([Component("road", fmu_path("Road"), {"V": 20.0}),
                     Component("car", fmu_path("QuarterCarPassive"), {"integrator_step": 0.1})], ROAD)
    messages = []
    for engine in ("python", "native"):
        with pytest.raises(SimulationError) as info:
            simulate(system, 60.0, 20.0, ["car.tyre_load"], engine=engine)
        messages.append(str(info.value))
        assert "component 'car' (QuarterCarPassive): fmi2DoStep at t = 0 s failed" in messages[-1]
        assert "the states became non-finite in the step from t = 0 ('" in messages[-1]
        assert re.search(r"\('\w+' = -?(nan|inf) at t = 20 s\)", messages[-1]), messages[-1]
    assert messages[0] == messages[1]


def test_falls_back_to_python_when_the_core_cannot_be_built(monkeypatch):
    monkeypatch.setattr(native, "core", lambda: None)
    frame = simulate(SYSTEMS["passive"](), 0.5, 1e-3, RECORD)  # auto: Python master
    assert np.isfinite(frame.to_numpy()).all()
    with pytest.raises(ConfigError, match="native core could not be built"):
        simulate(SYSTEMS["passive"](), 0.5, 1e-3, RECORD, engine="native")
