"""The master on FMUs of another exporter: pythonfmu (PyPI, in the test extras)
packs the Python classes of tests/models/pythonfmu/ as FMI 2.0 Co-Simulation
FMUs. Their binary takes the CPython API from the process that loads it, here
the master's own interpreter, so both engines run them: the native core calls
their fmi2 functions from C, and each call takes the interpreter's lock itself.

- Two Counters joined by an Integer and a Boolean connection give the counts
  a closed form gives, in both engines alike.
- The Adaptive FMU's Enumeration output `setting` feeds a Counter's Integer input.
- SwitchingLaw (Karnopp's law written in Python) drives our
  QuarterCarSemiActive.fmu exactly as our Karnopp.fmu does, and its Integer
  output says which state it chose.
- A failing fmi2GetInteger is reported alike by both engines.
- The refusals of System.check that need Integer, Boolean or String inputs.
"""

from __future__ import annotations

import gc
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, fmu_path
from orchestrator.errors import ConfigError, SimulationError
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System
from orchestrator.study.fmus import controller_connections

SOURCES = ROOT / "tests" / "models" / "pythonfmu"
ENGINES = ["python", "native"]


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """Every class of tests/models/pythonfmu/ built into an FMU by `python -m pythonfmu build`."""
    out = tmp_path_factory.mktemp("pythonfmu")
    for source in sorted(SOURCES.glob("*.py")):
        done = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(source), "-d", str(out)],
                              capture_output=True, text=True,
                              env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})  # it imports the source
        assert done.returncode == 0, f"pythonfmu could not build {source.name}: {done.stderr.strip()}"
    return {path.stem: path for path in out.glob("*.fmu")}


def both_engines(system: System, *args, **kwargs):
    """The frame of the Python master, after checking that the native core gives the same."""
    python, native = (simulate(system, *args, engine=engine, **kwargs) for engine in ENGINES)
    assert python.equals(native)
    return python


def test_integer_and_boolean_connections_between_counters(built):
    """a counts its steps: at point k, a.count = k and a.odd = k is odd. b adds a.count at each step
    unless a.odd pauses it: b.count at point k is the sum of the even j < k."""
    counter = built["Counter"]
    system = System([Component("a", counter), Component("b", counter)],
                    [Connection("a.count", "b.increment"), Connection("a.odd", "b.pause")],
                    unconnected=frozenset({"a.increment", "a.pause", "a.tag", "b.tag"}))
    frame = both_engines(system, 1.0, 0.01, ["a.count", "a.odd", "a.half", "b.count"])
    k = np.arange(101)
    assert {name: str(dtype) for name, dtype in frame.dtypes.items()} == {
        "time": "float64", "a.count": "int64", "a.odd": "bool", "a.half": "float64", "b.count": "int64"}
    np.testing.assert_array_equal(frame["a.count"], k)
    np.testing.assert_array_equal(frame["a.odd"], k % 2 == 1)
    np.testing.assert_array_equal(frame["a.half"], k / 2)
    np.testing.assert_array_equal(frame["b.count"], np.r_[0, np.cumsum(np.where(k % 2 == 0, k, 0))[:-1]])


def adaptive_or_switching(controller: Path, parameters: dict) -> System:
    car = fmu_path("QuarterCarSemiActive")
    return System([Component("road", fmu_path("Road"), {"V": 22.35, "seed": 4}),
                   Component("car", car, {"T_valve": 0.01, "T_threshold": 0.01}),
                   Component("ctrl", controller, parameters)],
                  [Connection("road.front_height", "car.road_height"),
                   Connection("road.front_velocity", "car.road_velocity")]
                  + [Connection(a, b) for a, b in controller_connections(car, controller)])


def test_an_enumeration_output_feeds_an_integer_input_of_another_exporter(built):
    """A Counter adds the Adaptive FMU's setting (0, 1, 2) at each step: its count is the running sum."""
    system = adaptive_or_switching(fmu_path("Adaptive"), {})
    system.components.append(Component("n", built["Counter"]))
    system.connections.append(Connection("ctrl.setting", "n.increment"))
    system.unconnected = frozenset({"n.pause", "n.tag"})
    frame = both_engines(system, 3.0, 1e-3, ["ctrl.setting", "n.count"])
    assert frame["ctrl.setting"].nunique() >= 2
    np.testing.assert_array_equal(frame["n.count"], np.r_[0, np.cumsum(frame["ctrl.setting"])[:-1]])


@pytest.mark.parametrize("mode", ["ordered", "jacobi"])
def test_a_python_switching_law_drives_our_semi_active_car_as_our_karnopp_fmu_does(built, mode):
    law = {"C_hard": 2000.0, "C_soft": 600.0}
    record = ["car.body_acceleration", "car.tyre_load", "car.body_velocity", "car.wheel_velocity",
              "ctrl.damping_demand"]
    ours = simulate(adaptive_or_switching(fmu_path("Karnopp"), law), 2.0, 1e-3, record, mode=mode)
    theirs = both_engines(adaptive_or_switching(built["SwitchingLaw"], law), 2.0, 1e-3, record + ["ctrl.hard"],
                          mode=mode)
    assert theirs[["time"] + record].equals(ours)
    if mode == "ordered":  # the law sees the velocities recorded at the same point
        body, wheel = theirs["car.body_velocity"], theirs["car.wheel_velocity"]
        hard = (body * (body - wheel) > 0.0).to_numpy()
        assert 0 < hard.sum() < len(hard)
        np.testing.assert_array_equal(theirs["ctrl.hard"], hard.astype(np.int64))
        np.testing.assert_array_equal(theirs["ctrl.damping_demand"], np.where(hard, 2000.0, 600.0))


@pytest.mark.parametrize("record,connections", [(["n.count"], []), ([], [Connection("n.count", "m.increment")])])
def test_a_failing_integer_read_is_reported_alike_by_both_engines(built, record, connections):
    """Reading Counter.count beyond its limit fails (pythonfmu returns fmi2Fatal and logs nothing):
    recorded or passed on, both engines name the call, the time and the status. The master then
    calls the FMU no more (freeing such an instance corrupted the interpreter's memory: a crash
    a few runs and a garbage collection later)."""
    fed = {c.target for c in connections}
    unconnected = frozenset(f"{c}.{i}" for c in "nm" for i in ("increment", "pause", "tag")) - fed
    system = System([Component("n", built["Counter"], {"limit": 5}), Component("m", built["Counter"])], connections,
                    unconnected)
    for _ in range(3):
        for engine in ENGINES:
            with pytest.raises(SimulationError) as info:
                simulate(system, 0.1, 0.01, record, engine=engine)
            assert str(info.value) == "component 'n' (Counter): fmi2GetInteger at t = 0.06 s failed: status 4 (Fatal)"
            gc.collect()


@pytest.mark.parametrize("connection,message", [
    (Connection("road.front_height", "n.increment"), "connection road.front_height -> n.increment: types differ "
     "(Real -> Integer); an output feeds an input of its own type, or an Enumeration an Integer"),
    (Connection("n.odd", "m.increment"), "connection n.odd -> m.increment: types differ (Boolean -> Integer); an "
     "output feeds an input of its own type, or an Enumeration an Integer"),
    (Connection("n.parity", "m.tag"), "connection n.parity -> m.tag: String -> String: String variables cannot be "
     "connected (the master passes Real, Integer, Enumeration and Boolean values)"),
    (Connection("n.count", "m.increment", factor=2.0), "connection n.count -> m.increment: a factor or offset needs "
     "Real variables, not Integer"),
    (Connection("n.count", "m.count"), "connection n.count -> m.count: 'm.count' is not an input (causality output)"),
])
def test_typed_connections_the_master_cannot_make_are_refused(built, connection, message):
    system = System([Component("road", fmu_path("Road")), Component("n", built["Counter"]),
                     Component("m", built["Counter"])], [connection])
    with pytest.raises(ConfigError) as info:
        simulate(system, 1.0, 0.01, [])
    assert str(info.value) == message


def test_an_invalid_model_description_is_a_config_error(built, tmp_path):
    """pythonfmu writes what it is given: an Integer left `continuous` breaks FMI 2.0's rules."""
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(built["Counter"]) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data, replaced = re.subn(rb'(name="count"[^>]*) variability="discrete"', rb"\1", data)
                assert replaced == 1
            target.writestr(item, data)
    with pytest.raises(ConfigError) as info:
        simulate(System([Component("n", broken)]), 1.0, 0.01, [])
    assert str(info.value).startswith(f"FMU '{broken}': invalid modelDescription.xml: ")
    assert 'The variable "count"' in str(info.value) and "\n" not in str(info.value)
