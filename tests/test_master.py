"""The co-simulation master: dependency-ordered evaluation converges to the
monolithic solution of the closed loop as the step shrinks; the Jacobi mode
shows its one-step delay; algebraic loops and bad wiring are refused."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tqdm
from scipy import signal

from conftest import ROOT, fmu_path
from orchestrator.errors import ConfigError
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System
from orchestrator.progress import step_bar

# Table 9.1's limited-state law (the StateFeedback defaults), SI units.
K_DEFLECTION, K_WHEEL, K_BODY = -7239.0, -444.0, 2356.0
MB, MW, KT = 317.5, 45.4, 192000.0
DURATION = 4.0


def active_loop() -> System:
    return System(
        [Component("road", fmu_path("Road"), {"V": 20.0, "seed": 5}),
         Component("car", fmu_path("QuarterCarActive"), {"integrator_step": 1e-4}),
         Component("ctrl", fmu_path("StateFeedback"), {})],
        [Connection("road.front_height", "car.road_height"),
         Connection("road.front_velocity", "car.road_velocity"),
         Connection("car.suspension_deflection", "ctrl.suspension_deflection"),
         Connection("car.wheel_velocity", "ctrl.wheel_velocity"),
         Connection("car.body_velocity", "ctrl.body_velocity"),
         Connection("ctrl.force_demand", "car.force_demand")],
        unconnected=frozenset({"ctrl.body_road_displacement", "ctrl.road_height"}))  # not used by this controller


RECORD = ["car.body_displacement", "car.suspension_deflection", "car.wheel_velocity", "car.body_velocity",
          "ctrl.force_demand", "car.actuator_force", "road.front_height", "road.front_velocity"]


@pytest.fixture(scope="module")
def monolithic():
    """The closed loop as one linear system, written here independently of the C code,
    driven by the road sampled every 0.1 ms."""
    road = simulate(System([Component("road", fmu_path("Road"), {"V": 20.0, "seed": 5})]), DURATION, 1e-4,
                    ["road.front_height", "road.front_velocity"])
    x0 = road["road.front_height"].to_numpy()
    # states z1, z2, z1', z2'; u = -(Kd (z1 - z2) + Kw z1' + Kb z2')
    k = np.array([K_DEFLECTION, -K_DEFLECTION, K_WHEEL, K_BODY])
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], np.r_[-KT / MW, 0, 0, 0] + k / MW, -k / MB])
    B = np.array([[0], [0], [KT / MW], [0]])
    C = np.array([[0, 1, 0, 0]])
    v0 = road["road.front_velocity"].iloc[0]
    _, y, _ = signal.lsim((A, B, C, np.zeros((1, 1))), x0, road["time"].to_numpy(), X0=[x0[0], x0[0], v0, v0])
    return road["time"].to_numpy(), y


def error_against(monolithic, h: float, mode: str) -> float:
    t, z2 = monolithic
    frame = simulate(active_loop(), DURATION, h, RECORD, mode=mode)
    reference = np.interp(frame["time"], t, z2)
    return float(np.max(np.abs(frame["car.body_displacement"] - reference)))


def test_ordered_master_converges_to_the_monolithic_solution(monolithic):
    ordered = {h: error_against(monolithic, h, "ordered") for h in (4e-3, 2e-3, 1e-3)}
    jacobi = {h: error_against(monolithic, h, "jacobi") for h in (4e-3, 2e-3, 1e-3)}
    assert ordered[2e-3] < 0.7 * ordered[4e-3] and ordered[1e-3] < 0.7 * ordered[2e-3]
    for h in ordered:
        assert ordered[h] < jacobi[h]


def test_jacobi_uses_the_previous_communication_point():
    h = 2e-3
    ordered = simulate(active_loop(), 1.0, h, RECORD, mode="ordered")
    jacobi = simulate(active_loop(), 1.0, h, RECORD, mode="jacobi")

    def law(frame):
        return -(K_DEFLECTION * frame["car.suspension_deflection"] + K_WHEEL * frame["car.wheel_velocity"]
                 + K_BODY * frame["car.body_velocity"]).to_numpy()

    # the force the car applies: ordered, the law at this instant; Jacobi, at the previous point
    np.testing.assert_allclose(ordered["car.actuator_force"], law(ordered), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(jacobi["car.actuator_force"].to_numpy()[1:], law(jacobi)[:-1], rtol=1e-12, atol=1e-9)
    assert not np.allclose(jacobi["car.actuator_force"].to_numpy()[1:], law(jacobi)[1:], rtol=1e-3)


@pytest.fixture(scope="module")
def gain_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gain")
    subprocess.run([sys.executable, str(ROOT / "models" / "fmu_build.py"), str(ROOT / "tests" / "models" / "Gain"),
                    "--out", str(out), "--work", str(out / "build")], check=True, capture_output=True)
    return out / "Gain.fmu"


def test_algebraic_loop_is_refused_naming_its_variables(gain_fmu):
    system = System([Component("a", gain_fmu), Component("b", gain_fmu)],
                    [Connection("a.y", "b.u"), Connection("b.y", "a.u")])
    with pytest.raises(ConfigError, match=r"algebraic loop between FMUs: (a\.y -> b\.y -> a\.y|b\.y -> a\.y -> b\.y)"):
        simulate(system, 1.0, 0.1, ["a.y"])


def test_a_feedthrough_chain_is_evaluated_in_order(gain_fmu):
    """road -> a -> b -> c, each y = 2u: ordered, c sees the road at the same instant;
    Jacobi, a and b read what was set at the previous point (c is recorded after its input is set)."""
    system = System([Component("road", fmu_path("Road")), Component("c", gain_fmu, {"k": 2.0}),
                     Component("b", gain_fmu, {"k": 2.0}), Component("a", gain_fmu, {"k": 2.0})],
                    [Connection("b.y", "c.u"), Connection("a.y", "b.u"), Connection("road.front_height", "a.u")])
    frame = simulate(system, 0.1, 0.01, ["c.y", "road.front_height"])
    np.testing.assert_allclose(frame["c.y"], 8.0 * frame["road.front_height"], rtol=1e-14)
    jacobi = simulate(system, 0.1, 0.01, ["c.y", "road.front_height"], mode="jacobi")
    # each stage reads the one before as it was at the previous point: two points for a
    np.testing.assert_allclose(jacobi["c.y"].to_numpy()[2:], 8.0 * jacobi["road.front_height"].to_numpy()[:-2],
                               rtol=1e-14)


def test_a_connection_scales_and_offsets_values_and_derivatives():
    """factor * output + offset reaches the input (SSP's LinearTransformation), in both engines alike;
    its derivative is scaled too, so the car sees the same road as with G four times larger."""
    road = {"V": 20.0, "seed": 2}
    scaled = System([Component("road", fmu_path("Road"), road), Component("car", fmu_path("QuarterCarPassive"))],
                    [Connection("road.front_height", "car.road_height", factor=2.0, offset=0.1),
                     Connection("road.front_velocity", "car.road_velocity", factor=2.0)])
    record = ["road.front_height", "car.road_height", "car.suspension_deflection"]
    python = simulate(scaled, 1.0, 1e-3, record, engine="python")
    assert python.equals(simulate(scaled, 1.0, 1e-3, record, engine="native"))
    np.testing.assert_array_equal(python["car.road_height"], 2.0 * python["road.front_height"] + 0.1)
    plain = System([Component("road", fmu_path("Road"), {**road, "G": 4 * 5e-6}),
                    Component("car", fmu_path("QuarterCarPassive"))],
                   [Connection("road.front_height", "car.road_height"),
                    Connection("road.front_velocity", "car.road_velocity")])
    reference = simulate(plain, 1.0, 1e-3, record)  # sqrt(4) = 2: the same heights, doubled
    np.testing.assert_allclose(python["car.suspension_deflection"], reference["car.suspension_deflection"],
                               rtol=1e-9, atol=1e-12)


def test_a_transformation_needs_real_finite_values():
    system = System([Component("road", fmu_path("Road")), Component("car", fmu_path("QuarterCarPassive"))],
                    [Connection("road.front_height", "car.road_height", factor=float("nan"))])
    with pytest.raises(ConfigError, match="finite numbers are required"):
        simulate(system, 1.0, 0.01, [])


@pytest.mark.parametrize("connection,message", [
    (("road.front_height", "car.tyre_load"), "is not an input"),
    (("car.road_height", "road.front_height"), "is not an output"),
    (("road.front_velocity", "car.road_height"), "units differ"),
    (("road.nonexistent", "car.road_height"), "has no variable 'nonexistent'"),
    (("rood.front_height", "car.road_height"), "unknown component 'rood' (did you mean road?)"),
])
def test_bad_connections_are_refused(connection, message):
    system = System([Component("road", fmu_path("Road")), Component("car", fmu_path("QuarterCarPassive"))],
                    [Connection(*connection)])
    with pytest.raises(ConfigError) as info:
        simulate(system, 1.0, 0.01, [])
    assert message in str(info.value)


@pytest.mark.parametrize("connection,message", [
    (("ctrl.setting", "car.damping_demand"), "connection ctrl.setting -> car.damping_demand: types differ "
     "(Enumeration -> Real); an output feeds an input of its own type, or an Enumeration an Integer"),
    (("road.file", "car.road_height"), "connection road.file -> car.road_height: 'road.file' is not an output "
     "(causality parameter)"),
    (("road.front_height", "ctrl.V"), "connection road.front_height -> ctrl.V: 'ctrl.V' is not an input "
     "(causality parameter)"),
])
def test_connections_the_master_cannot_pass_are_refused_naming_both_types(connection, message):
    system = System([Component("road", fmu_path("Road")), Component("car", fmu_path("QuarterCarSemiActive")),
                     Component("ctrl", fmu_path("Adaptive"))], [Connection(*connection)])
    with pytest.raises(ConfigError) as info:
        simulate(system, 1.0, 0.01, [])
    assert str(info.value) == message


def test_a_string_variable_cannot_be_recorded():
    with pytest.raises(ConfigError) as info:
        simulate(System([Component("road", fmu_path("Road"))]), 1.0, 0.01, ["road.front_height", "road.file"])
    assert str(info.value) == ("'road.file': a String variable cannot be recorded (the master records Real, Integer, "
                               "Enumeration and Boolean variables)")


@pytest.mark.parametrize("engine", ["python", "native"])
def test_progress_is_reported_to_a_callback(engine):
    calls = []
    simulate(System([Component("road", fmu_path("Road"))]), 50.0, 1e-3, ["road.front_height"], engine=engine,
             progress=lambda done, total: calls.append((done, total)))
    done = [d for d, _ in calls]
    assert calls[0] == (0, 50000) and calls[-1] == (50000, 50000) and len(calls) > 2
    assert done == sorted(done) and {total for _, total in calls} == {50000}


def test_step_bar_drives_a_tqdm_bar_of_steps_and_closes_it(monkeypatch):
    bars = []

    class Bar:  # records what step_bar asks of tqdm
        def __init__(self, **options):
            self.options, self.n, self.closed = options, 0, False
            bars.append(self)

        def update(self, n):
            self.n += n

        def close(self):
            self.closed = True

    monkeypatch.setattr(tqdm, "tqdm", Bar)
    with step_bar(False) as progress:
        assert progress is None
    with step_bar() as progress:
        simulate(System([Component("road", fmu_path("Road"))]), 1.0, 1e-3, ["road.front_height"], progress=progress)
    [bar] = bars
    assert bar.options["total"] == 1000 and bar.options["unit"] == "step" and bar.n == 1000 and bar.closed


def test_progress_must_be_a_callable():
    with pytest.raises(TypeError, match="a callable progress"):
        simulate(System([Component("road", fmu_path("Road"))]), 1.0, 1e-3, [], progress=True)


@pytest.mark.parametrize("parameters,message", [
    ({"Kss": 1.0}, "'Kss' is not a parameter of QuarterCarPassive (did you mean Ks"),
    ({"Ks": -1.0}, "QuarterCarPassive.Ks = -1.0 is outside the declared range [0, 1e+07]"),
    ({"damper": 3}, "QuarterCarPassive.damper = 3 is outside the declared range [1, 2]"),
    ({"Ks": "stiff"}, "a number is required"),
])
def test_bad_parameters_are_refused(parameters, message):
    system = System([Component("car", fmu_path("QuarterCarPassive"), parameters)])
    with pytest.raises(ConfigError) as info:
        simulate(system, 1.0, 0.01, [])
    assert message in str(info.value)


def test_step_must_divide_the_interval():
    with pytest.raises(ConfigError, match="must divide"):
        simulate(System([Component("road", fmu_path("Road"))]), 1.0, 0.3, [])
