"""The FMI 2.0 layer (models/runtime) exercised through a real importer (fmpy's
low-level API) on the passive quarter car: lifecycle, refusals with logged
reasons, independent instances, reset, FMU state save/restore/serialise,
drift-free time, input extrapolation and the RK4 order."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CallbackFunctions

from conftest import Instance

MODEL = "QuarterCarPassive"
OUTPUTS = ["wheel_displacement", "body_displacement", "body_acceleration", "tyre_load", "suspension_deflection"]
H = 1e-3


def road(t: float) -> tuple[float, float]:
    """A smooth test road: two sines (height m, velocity m/s)."""
    a = 0.01 * math.sin(2 * math.pi * 1.3 * t) + 0.004 * math.sin(2 * math.pi * 9.0 * t + 0.3)
    v = 0.01 * 2 * math.pi * 1.3 * math.cos(2 * math.pi * 1.3 * t) + 0.004 * 2 * math.pi * 9.0 * math.cos(
        2 * math.pi * 9.0 * t + 0.3)
    return a, v


def run(inst: Instance, n: int, k0: int = 0, h: float = H, t0: float = 0.0, derivatives: bool = False) -> np.ndarray:
    """Drive n communication steps from step k0; return the outputs after each."""
    rows = []
    vr_in = [inst.vr["road_height"], inst.vr["road_velocity"]]
    for k in range(k0, k0 + n):
        t = t0 + k * h
        x, v = road(t)
        inst.slave.setReal(vr_in, [x, v])
        if derivatives:
            a = -(0.01 * (2 * math.pi * 1.3) ** 2 * math.sin(2 * math.pi * 1.3 * t)
                  + 0.004 * (2 * math.pi * 9.0) ** 2 * math.sin(2 * math.pi * 9.0 * t + 0.3))
            inst.slave.setRealInputDerivatives(vr_in[:1], [1], [v])
            inst.slave.setRealInputDerivatives(vr_in[:1], [2], [a])
        inst.slave.doStep(t, h)
        rows.append(inst.get(*OUTPUTS))
    return np.array(rows)


@pytest.fixture
def make(unpack):
    folder, md = unpack(MODEL)
    made = []

    def factory(**kwargs):
        inst = Instance(folder, md, name=f"i{len(made)}", **kwargs)
        made.append(inst)
        return inst

    yield factory
    for inst in made:
        inst.free()


def test_several_instances_are_independent(make):
    alone = make()
    alone.initialize()
    reference = run(alone, 300)
    a, b = make(), make()
    a.initialize()
    b.initialize(Ks=30000.0)
    rows_a, rows_b = [], []
    for k in range(300):  # interleaved, one step each
        rows_a.append(run(a, 1, k0=k)[0])
        rows_b.append(run(b, 1, k0=k)[0])
    assert np.array_equal(np.array(rows_a), reference)
    assert not np.allclose(np.array(rows_b), reference)


def test_reset_returns_to_the_just_instantiated_state(make):
    inst = make()
    inst.initialize(Cs=900.0)
    first = run(inst, 200)
    inst.slave.reset()
    inst.initialize(Cs=900.0)
    assert np.array_equal(run(inst, 200), first)
    inst.slave.reset()  # start values are back: Cs is again 1500
    inst.initialize()
    fresh = make()
    fresh.initialize()
    assert np.array_equal(run(inst, 50), run(fresh, 50))


def test_fmu_state_restore_continues_bit_identically(make):
    inst = make()
    inst.initialize()
    run(inst, 100)
    state = inst.slave.getFMUstate()
    continued = run(inst, 100, k0=100)
    inst.slave.setFMUstate(state)
    assert np.array_equal(run(inst, 100, k0=100), continued)
    inst.slave.freeFMUstate(state)


def test_serialized_state_moves_to_another_instance(make):
    src = make()
    src.initialize(Ks=18000.0)
    run(src, 150)
    state = src.slave.getFMUstate()
    blob = src.slave.serializeFMUstate(state)
    continued = run(src, 100, k0=150)
    dst = make()
    dst.initialize()
    restored = dst.slave.deSerializeFMUstate(blob)
    dst.slave.setFMUstate(restored)
    assert np.array_equal(run(dst, 100, k0=150), continued)
    assert bytes(blob)[:4] == b"SFCS"[::-1] or bytes(blob)[:4] == b"SFCS"


@pytest.mark.parametrize("damage", ["truncate", "extend", "magic"])
def test_damaged_serialized_state_is_refused(make, damage):
    inst = make()
    inst.initialize()
    blob = bytearray(inst.slave.serializeFMUstate(inst.slave.getFMUstate()))
    if damage == "truncate":
        blob = blob[:-3]
    elif damage == "extend":
        blob += b"\0\0\0\0"
    else:
        blob[0] ^= 0xFF
    with pytest.raises(FMICallException):
        inst.slave.deSerializeFMUstate(bytes(blob))
    assert "fmi2DeSerializeFMUstate" in inst.errors()


def test_illegal_call_is_refused_with_a_logged_reason(make):
    inst = make()
    with pytest.raises(FMICallException):
        inst.slave.doStep(0.0, H)
    assert "fmi2DoStep is not allowed in state Instantiated" in inst.errors()


def test_output_cannot_be_set(make):
    inst = make()
    with pytest.raises(FMICallException):
        inst.set(tyre_load=1.0)
    assert "'tyre_load' cannot be set" in inst.errors()


def test_fixed_parameter_cannot_change_after_initialisation(make):
    inst = make()
    inst.initialize()
    with pytest.raises(FMICallException):
        inst.set(Ks=1.0)
    assert "'Ks' cannot be set after initialisation" in inst.errors()


@pytest.mark.parametrize("name,value,expect", [
    ("Ks", -5.0, "variable 'Ks' = -5 is below its minimum 0"),
    ("Mb", float("nan"), "variable 'Mb' = nan is not a finite number"),
    ("Kt", float("inf"), "variable 'Kt' = inf is not a finite number"),
    ("Mw", 2e4, "variable 'Mw' = 20000 is above its maximum 10000"),
    ("damper", 7, "variable 'damper' = 7 is above its maximum 2"),
])
def test_parameter_out_of_bounds_is_refused_at_initialisation(make, name, value, expect):
    inst = make()
    inst.slave.setupExperiment()
    inst.set(**{name: value})
    inst.slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    assert expect in inst.errors()


def test_stop_time_overrun_is_refused(make):
    inst = make()
    inst.initialize(stop=10 * H)
    run(inst, 10)
    with pytest.raises(FMICallException):
        run(inst, 1, k0=10)
    assert "passes the stopTime" in inst.errors()


def test_wrong_guid_is_refused(unpack):
    folder, md = unpack(MODEL)
    with pytest.raises(Exception, match="GUID does not match"):
        Instance(folder, md, guid="{00000000-0000-0000-0000-000000000000}")


def test_null_callbacks_are_refused(unpack):
    folder, md = unpack(MODEL)
    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / f"{MODEL}.so"))
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                    ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    assert lib.fmi2Instantiate(b"x", 1, md.guid.encode(), None, None, 0, 0) is None
    empty = fmi2CallbackFunctions()  # every callback NULL
    assert lib.fmi2Instantiate(b"x", 1, md.guid.encode(), None, ctypes.byref(empty), 0, 0) is None


def test_communication_point_matching_tolerates_rounding_only(make):
    inst = make()
    inst.initialize()
    t = 0.0
    for _ in range(1000):  # accumulated t drifts by rounding; the FMU accepts it
        inst.slave.doStep(t, 0.1 * H)
        t += 0.1 * H
    with pytest.raises(FMICallException):
        inst.slave.doStep(t + 1e-6, H)
    assert "does not match the FMU time" in inst.errors()


def test_time_does_not_drift(make):
    """After a million tiny steps sent as t = k*h, the FMU's time is exactly n*h."""
    inst = make()
    inst.initialize(integrator_step=1.0)
    h = 1e-6
    for k in range(100000):
        inst.slave.doStep(k * h, h)
    status_time = ctypes.c_double()
    inst.slave.fmi2GetRealStatus(inst.slave.component, 2, ctypes.byref(status_time))
    assert status_time.value == 100000 * h


def test_rk4_converges_at_fourth_order(make):
    """Halving the internal step cuts the error by about 16."""
    results = {}
    for step in (4e-3, 2e-3, 1e-3, 1e-4):
        inst = make()
        inst.initialize(integrator_step=step)
        results[step] = run(inst, 250, h=4e-3, derivatives=True)[:, 2]
    e1 = np.max(np.abs(results[4e-3] - results[1e-4]))
    e2 = np.max(np.abs(results[2e-3] - results[1e-4]))
    e3 = np.max(np.abs(results[1e-3] - results[1e-4]))
    assert 10 < e1 / e2 < 22 and 10 < e2 / e3 < 22


def test_input_derivatives_are_used_inside_a_step(make):
    """With input derivatives, a coarse communication step tracks a fine one far better
    than holding the input constant over the step."""
    fine = make()
    fine.initialize(integrator_step=1e-4)
    reference = run(fine, 2000, h=1e-4, derivatives=True)[9::10, 0]  # wheel displacement every 1 ms
    held, extrapolated = make(), make()
    held.initialize(integrator_step=1e-4)
    extrapolated.initialize(integrator_step=1e-4)
    e_held = np.max(np.abs(run(held, 200, h=1e-3)[:, 0] - reference))
    e_extr = np.max(np.abs(run(extrapolated, 200, h=1e-3, derivatives=True)[:, 0] - reference))
    assert e_extr < e_held / 20


def test_restored_second_input_derivative_is_used(make):
    """A state saved with a second input derivative set brings it back: the step after a
    restore extrapolates as the step after the save did (and the first-order-only fast path
    of a step is left for it)."""
    inst = make()
    inst.initialize()
    run(inst, 50)
    vr = inst.vr["road_height"]
    inst.slave.setReal([vr, inst.vr["road_velocity"]], [0.01, 0.2])
    inst.slave.setRealInputDerivatives([vr], [1], [0.2])
    inst.slave.setRealInputDerivatives([vr], [2], [-40.0])
    state = inst.slave.getFMUstate()
    inst.slave.doStep(50 * H, H)
    after_save = inst.get(*OUTPUTS)
    inst.slave.setFMUstate(state)
    inst.slave.doStep(50 * H, H)
    assert inst.get(*OUTPUTS) == after_save
    inst.slave.setFMUstate(state)
    inst.slave.setRealInputDerivatives([vr], [2], [0.0])
    inst.slave.doStep(50 * H, H)
    assert inst.get(*OUTPUTS) != after_save
    inst.slave.freeFMUstate(state)


def test_state_variables_follow_the_states_in_co_simulation(make):
    """The state and derivative variables Model Exchange declares are filled only when read (a step does not
    pay for them), so each read must see the states and inputs as they are then: in initialisation, after a
    step, and after an input changed the derivatives."""
    inst = make()
    inst.initialize(road_height=0.01, road_velocity=0.2)
    states = ["wheel_displacement", "body_displacement", "wheel_velocity", "body_velocity"]
    assert inst.get("z1", "z2", "z1_dot", "z2_dot") == inst.get(*states) == [0.01, 0.01, 0.2, 0.2]
    for k in range(5):
        x, v = road(k * H)
        inst.slave.setReal([inst.vr["road_height"], inst.vr["road_velocity"]], [x, v])
        inst.slave.doStep(k * H, H)
    outputs = inst.get(*states, "wheel_acceleration", "body_acceleration")
    assert inst.get("z1", "z2", "z1_dot", "z2_dot") == outputs[:4]
    assert inst.get("der(z1)", "der(z2)", "der(z1_dot)", "der(z2_dot)") == outputs[2:]
    inst.set(road_height=0.05)  # the tyre force, and with it the wheel's acceleration, change at once
    wheel = inst.get("der(z1_dot)")
    assert wheel != outputs[4:5] and wheel == inst.get("wheel_acceleration")


def test_setting_an_input_to_its_value_keeps_the_outputs(make):
    """A set that changes no value leaves the outputs as computed (they are not computed again), and one that
    changes a value has them computed again before the next read."""
    inst = make()
    inst.initialize(road_height=0.01, road_velocity=0.2)
    inst.slave.doStep(0.0, H)
    before = inst.get(*OUTPUTS)
    inst.set(road_height=0.01, road_velocity=0.2)
    assert inst.get(*OUTPUTS) == before
    inst.set(road_height=0.02)
    after = inst.get(*OUTPUTS)
    assert after[OUTPUTS.index("tyre_load")] != before[OUTPUTS.index("tyre_load")]
    inst.set(road_height=0.01)
    assert inst.get(*OUTPUTS) == before
