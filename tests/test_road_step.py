"""The Road FMU's step profile (source = step, section 7.4's 0.1 m step): exact
heights at every communication point, the front wheel reaching the step at
step_time and the rear at step_time + wheelbase / V, zero velocities and
output derivatives (the step's derivative is a Dirac impulse, not sampled), and
a half car driven by it through the master."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import Instance, fmu_path
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System, model_description

STEP = 5


@pytest.fixture
def road(unpack):
    folder, md = unpack("Road")
    made = []

    def factory(**values) -> Instance:
        inst = Instance(folder, md, name=f"road{len(made)}")
        made.append(inst)
        inst.initialize(stop=values.pop("stop", None), **values)
        return inst

    yield factory
    for inst in made:
        inst.free()


def test_step_is_an_item_of_the_source_enumeration():
    md = model_description(fmu_path("Road"))
    source = next(v for v in md.modelVariables if v.name == "source")
    items = {item.name: int(item.value) for item in source.declaredType.items}
    assert items["step"] == STEP
    assert items == {"single_slope": 1, "two_slope": 2, "iso8608": 3, "file": 4, "step": 5}
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["step_height"]) == 0.1 and float(start["step_time"]) == 0.0


@pytest.mark.parametrize("h, step_time, wheelbase, V, height", [
    (1e-3, 0.3, 2.76, 20.0, 0.1),       # the thesis's case, but the front reaching the step at 0.3 s
    (2e-3, 0.0, 2.76, 20.0, 0.1),       # at t = 0, as in section 7.4 (the rear at 0.138 s)
    (1e-3, 0.25, 0.0, 10.0, -0.05),     # a pot-hole, no wheelbase: both at once
    (0.01, 0.5, 1.0, 3.0, 0.2),
])
def test_heights_are_exact_and_the_rear_follows_by_the_wheelbase(road, h, step_time, wheelbase, V, height):
    inst = road(source=STEP, step_height=height, step_time=step_time, wheelbase=wheelbase, V=V, stop=2.0)
    n = int(round(2.0 / h))
    rows = []
    for k in range(n + 1):
        rows.append(inst.get("front_height", "rear_height", "front_velocity", "rear_velocity", "distance"))
        if k < n:
            inst.slave.doStep(k * h, h)
    data = np.array(rows)
    t = h * np.arange(n + 1)
    rear_time = step_time + wheelbase / V
    eps = 1e-9
    # exactly 0 before, exactly the step height from the communication point at (or just after) the time on
    assert np.array_equal(data[:, 0], np.where(t >= step_time - eps, height, 0.0))
    assert np.array_equal(data[:, 1], np.where(t >= rear_time - eps, height, 0.0))
    assert set(data[:, 0]) == {0.0, height} or step_time == 0.0
    assert np.all(data[:, 2] == 0.0) and np.all(data[:, 3] == 0.0)
    np.testing.assert_allclose(data[:, 4], V * t, rtol=1e-15)
    first_front = t[np.argmax(data[:, 0] != 0.0)]
    first_rear = t[np.argmax(data[:, 1] != 0.0)]
    assert first_front == pytest.approx(step_time, abs=1e-12)
    assert first_rear - first_front == pytest.approx(wheelbase / V, abs=h)  # to the communication step


def test_output_derivatives_are_zero_but_distance_moves(road):
    inst = road(source=STEP, step_time=0.01, wheelbase=2.76)
    names = ["front_height", "front_velocity", "rear_height", "rear_velocity", "distance"]
    for k in range(30):
        values = inst.slave.getRealOutputDerivatives([inst.vr[n] for n in names], [1] * len(names))
        assert list(values) == [0.0, 0.0, 0.0, 0.0, 20.0]
        inst.slave.doStep(k * 1e-3, 1e-3)


def test_step_needs_no_stop_time_and_no_profile(road):
    inst = road(source=STEP, step_time=1000.0, step_height=0.1)  # no stopTime: nothing to generate
    assert inst.get("front_height") == [0.0]
    inst.slave.doStep(0.0, 1000.0)
    assert inst.get("front_height", "rear_height") == [0.1, 0.1]  # wheelbase 0 by default: rear at 1000 too
    inst2 = road(source=STEP, step_time=1000.0, step_height=0.1)
    inst2.slave.doStep(0.0, 999.999)
    assert inst2.get("front_height") == [0.0]


def test_a_half_car_on_the_step_sees_it_front_then_rear():
    """Passive half car on the 0.1 m step at 20 m/s, rear road exactly delayed (the Road's rear outputs):
    the rear tyre is compressed by the step only from step_time + l/V on; before that the rear
    responds only through the body's pitch, far less."""
    l, V, t0 = 2.76, 20.0, 0.2
    system = System([Component("road", fmu_path("Road"), {"source": STEP, "step_time": t0, "wheelbase": l, "V": V}),
                     Component("car", fmu_path("HalfCarPassive"), {"V": V})],
                    [Connection("road.front_height", "car.front_road_height"),
                     Connection("road.front_velocity", "car.front_road_velocity"),
                     Connection("road.rear_height", "car.rear_road_height"),
                     Connection("road.rear_velocity", "car.rear_road_velocity")])
    frame = simulate(system, 3.0, 1e-3, ["car.front_tyre_load", "car.rear_tyre_load", "car.rear_input_height",
                                         "car.front_body_displacement", "car.rear_body_displacement"])
    t = frame["time"].to_numpy()
    front, rear = frame["car.front_tyre_load"].to_numpy(), frame["car.rear_tyre_load"].to_numpy()
    rear_time = t0 + l / V
    assert np.all(front[t < t0 - 1e-9] == 0.0)
    assert front[np.searchsorted(t, t0)] == pytest.approx(192000.0 * 0.1)   # the tyre meets the step's full height
    before = (t > t0) & (t < rear_time - 1e-9)
    assert np.abs(rear[before]).max() < 0.05 * 192000.0 * 0.1
    assert rear[np.searchsorted(t, rear_time - 1e-9)] > 0.5 * 192000.0 * 0.1
    assert np.array_equal(frame["car.rear_input_height"].to_numpy(), np.where(t >= rear_time - 1e-9, 0.1, 0.0))
    # and both ends settle on top of the step
    assert frame["car.front_body_displacement"].iloc[-1] == pytest.approx(0.1, abs=0.01)
    assert frame["car.rear_body_displacement"].iloc[-1] == pytest.approx(0.1, abs=0.01)
