"""A co-simulation whose response diverges stops, with one line naming the
system, the variable and the time, and exit status 1.

The check lives in the vehicle FMUs (models/runtime, fmu_check_limits): after
every communication step a deflection beyond the FMU's `deflection_limit`,
or a non-finite state, fails the step with fmi2Error and a log line, which
the master turns into SimulationError. The scenario loader raises the limit
where the road's amplitude makes the FMU's 10 m default too tight."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys

import pytest
from fmpy.fmi1 import FMICallException

from conftest import ROOT, Instance, earlier_result, fmu_path, folder_bytes
from orchestrator.errors import SimulationError
from orchestrator.fmi.master import simulate
from orchestrator.study import load as loader

FLIPPED = """
title = "Table 9.1's limited-state law with the sign of K_body_velocity flipped: an unstable closed loop"
road = { G = 5e-6, p = 2.5, n_co = 0.005, V = 20.0 }
simulation = { duration = 5.12, warmup = 0.0, step = 0.002, seeds = [1, 2] }
analysis = { band = [1.0, 15.0], ci = "batch_means", batches = 2 }
[[systems]]
name = "flipped"
vehicle = "QuarterCarActive"
controller = "StateFeedback"
controller_parameters = { K_deflection = -7239.39, K_wheel_velocity = -444.433, K_body_velocity = -2355.64 }
"""

LINE = re.compile(r"error: system 'flipped', seed 1: component 'car' \(QuarterCarActive\): "
                  r"fmi2DoStep at t = (?P<start>[0-9.]+) s failed: fmi2DoStep: 'suspension_deflection' = "
                  r"(?P<value>-?[0-9.]+) at t = (?P<end>[0-9.]+) s is beyond deflection_limit = 10: "
                  r"the response diverges \(.*\)")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "orchestrator", "run", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_a_diverging_system_stops_with_one_line_and_status_1_also_on_worker_processes(tmp_path):
    path = tmp_path / "flipped.toml"
    path.write_text(FLIPPED)
    lines = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        before = earlier_result(out)  # kept as it was by the failed run
        done = run_cli(str(path), "--out", str(out), "--jobs", jobs)
        assert done.returncode == 1, done.stderr
        assert done.stdout == ""
        assert len(done.stderr.splitlines()) == 1, done.stderr
        match = LINE.fullmatch(done.stderr.rstrip("\n"))
        assert match, done.stderr
        start, end, value = float(match["start"]), float(match["end"]), float(match["value"])
        assert end == pytest.approx(start + 0.002) and 0.5 < end < 5.12
        assert 10.0 < abs(value) < 11.0  # stopped at the first step beyond the bound, not at 1e64
        assert folder_bytes(out) == before, "the earlier result was changed"
        assert not list(tmp_path.glob(".*partial*")), "a partial result was left behind"
        lines[jobs] = done.stderr
    assert lines["1"] == lines["2"]


def test_the_design_sign_runs_to_the_end(tmp_path):
    """The same law with the design's sign is stable: it runs through, with sane values."""
    path = tmp_path / "design.toml"
    path.write_text(FLIPPED.replace("K_body_velocity = -2355.64", "K_body_velocity = 2355.64")
                    .replace("flipped", "design"))
    done = run_cli(str(path), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet")
    assert done.returncode == 0, done.stderr
    metrics = (tmp_path / "out" / "metrics.csv").read_text().splitlines()
    row = dict(zip(metrics[0].split(","), metrics[1].split(",")))
    assert row["system"] == "design" and 0.5 < float(row["ACC"]) < 2.0 and float(row["SWS"]) < 0.1


def closed_loop_step(inst: Instance, t: float, h: float, gains: dict) -> None:
    """One step of the StateFeedback law u = -K y around the car (none if no gains), on a 1.3 Hz road."""
    x0, v0 = 0.01 * math.sin(2 * math.pi * 1.3 * t), 0.01 * 2 * math.pi * 1.3 * math.cos(2 * math.pi * 1.3 * t)
    inst.set(road_height=x0, road_velocity=v0)
    if gains:
        y = dict(zip(gains, inst.get(*gains)))
        inst.set(force_demand=-sum(k * y[name] for name, k in gains.items()))
    inst.slave.doStep(t, h)


def test_the_fmu_fails_the_step_that_diverges_with_one_log_line(unpack):
    """Driven by fmpy alone, with the flipped law computed here: fmi2Error, one error
    line naming the variable, its value, the time and the bound, and the Error state."""
    folder, md = unpack("QuarterCarActive")
    inst = Instance(folder, md)
    try:
        inst.initialize(Ks=0.0, Cs=0.0)
        gains = {"suspension_deflection": -7239.39, "wheel_velocity": -444.433, "body_velocity": -2355.64}
        h = 0.002
        with pytest.raises(FMICallException) as info:
            for k in range(5000):
                last = inst.get("suspension_deflection", "body_road_displacement")
                closed_loop_step(inst, k * h, h, gains)
        assert info.value.status == 3  # fmi2Error
        assert max(map(abs, last)) <= 10.0  # the step before was within the bound
        [line] = inst.error_lines()
        match = re.fullmatch(r"fmi2DoStep: '(suspension_deflection|body_road_displacement)' = (-?[0-9.]+) at "
                             r"t = ([0-9.]+) s is beyond deflection_limit = 10: the response diverges .*", line)
        assert match, line
        assert abs(float(match[2])) > 10.0 and float(match[3]) == pytest.approx((k + 1) * h)
        with pytest.raises(FMICallException):
            inst.slave.doStep((k + 1) * h, h)
        assert "fmi2DoStep is not allowed in state Error" in inst.error_lines()[-1]
    finally:
        inst.free()


def test_the_bound_is_the_parameter(unpack):
    """A stable passive car with a 5 mm bound on a 10 mm road stops at the first step
    that ends beyond it; with the default it does not."""
    folder, md = unpack("QuarterCarPassive")
    for limit, stops in ((0.005, True), (None, False)):
        inst = Instance(folder, md)
        try:
            inst.initialize(**({} if limit is None else {"deflection_limit": limit}))
            deflections = []
            try:
                for k in range(3000):
                    closed_loop_step(inst, k * 1e-3, 1e-3, {})
                    deflections.append(inst.get("suspension_deflection")[0])
                stopped = False
            except FMICallException:
                stopped = True
            assert stopped == stops
            if stops:
                assert max(map(abs, deflections)) <= limit < abs(inst.get("suspension_deflection")[0])
                assert "is beyond deflection_limit = 0.005" in inst.error_lines()[-1]
            else:
                assert len(deflections) == 3000 and max(map(abs, deflections)) > 0.005
        finally:
            inst.free()


def test_an_integrator_step_too_long_is_stopped_as_a_divergence_by_both_engines():
    """RK4 beyond its stability limit (integrator_step 0.1 s on a 65 rad/s wheel)
    diverges step by step: the bound stops it long before the states overflow."""
    from orchestrator.fmi.system import Component, Connection, System
    system = System([Component("road", fmu_path("Road"), {"V": 20.0}),
                     Component("car", fmu_path("QuarterCarPassive"), {"integrator_step": 0.1})],
                    [Connection("road.front_height", "car.road_height"),
                     Connection("road.front_velocity", "car.road_velocity")])
    messages = []
    for engine in ("python", "native"):
        with pytest.raises(SimulationError) as info:
            simulate(system, 60.0, 0.1, ["car.tyre_load"], engine=engine)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    assert re.search(r"'suspension_deflection' = -?[0-9.]+ at t = [0-9.]+ s is beyond deflection_limit = 10",
                     messages[0]), messages[0]


def build_edited(model: str, tmp_path, edit) -> subprocess.CompletedProcess:
    """fmu_build.py run on a copy of the model whose variables.toml went through `edit`
    (the FMU lands in tmp_path / "fmus")."""
    models = tmp_path / "models"
    shutil.copytree(ROOT / "models" / model, models / model)
    shutil.copytree(ROOT / "models" / "common", models / "common")
    table = models / model / "variables.toml"
    table.write_text(edit(table.read_text()))
    return subprocess.run([sys.executable, str(ROOT / "models" / "fmu_build.py"), str(models / model),
                           "--out", str(tmp_path / "fmus"), "--work", str(tmp_path / "build")],
                          capture_output=True, text=True)


def without_limits(text: str) -> str:
    """The table as it was before the deflection limits were declared."""
    text = text.replace('limit = "deflection_limit"\n', "")
    text = re.sub(r'\[\[variables\]\]\nname = "deflection_limit"\n.*?\n\n', "", text, flags=re.S)
    assert "deflection_limit" not in text
    return text


def test_a_limit_that_names_no_positive_parameter_is_a_table_mistake(tmp_path):
    done = build_edited("QuarterCarPassive", tmp_path,
                        lambda text: text.replace('limit = "deflection_limit"', 'limit = "road_height"'))
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == [
        f"error: {tmp_path}/models/QuarterCarPassive/variables.toml: variable 'suspension_deflection': limit names "
        "'road_height', which is not a Real parameter with min > 0"]


def test_a_stable_system_gives_bit_identical_results_with_and_without_the_limits(tmp_path):
    loaded = loader.load(ROOT / "scenarios" / "ch4.toml")
    spec = next(s for s in loaded.systems if s.name == "active-table9-1")
    record = ["car.body_acceleration", "car.tyre_load", "car.suspension_deflection", "car.body_road_displacement",
              "ctrl.force_demand"]
    with_limits = spec.build(2)
    without = spec.build(2)
    car = next(c for c in without.components if c.name == "car")
    assert build_edited("QuarterCarActive", tmp_path, without_limits).returncode == 0
    car.fmu = tmp_path / "fmus" / "QuarterCarActive.fmu"
    kwargs = dict(stop_time=30.0, step=0.002, record=record, record_from=10.0)
    a, b = simulate(with_limits, **kwargs), simulate(without, **kwargs)
    assert len(a) == 10001 and a.equals(b)


STEP_ROAD = """
title = "a passive car over a step"
[road]
source = "step"
step_height = {height}
step_time = 0.5
V = 20.0
[simulation]
duration = 2.5
warmup = 0.0
step = 0.001
seeds = [1]
[analysis]
kind = "response"
signals = ["car.suspension_deflection"]
[[systems]]
name = "passive"
vehicle = "QuarterCarPassive"
"""


def test_a_road_whose_amplitude_makes_10_m_physical_raises_the_limit(tmp_path):
    """A 10 m step takes the passive car's deflection to 11.9 m: physical for that road,
    so the loader sets the limit to 10 x the step; set back to 10 m, the FMU stops it."""
    path = tmp_path / "step.toml"
    path.write_text(STEP_ROAD.format(height=10.0))
    spec = loader.load(path).systems[0]
    assert spec.vehicle_parameters["deflection_limit"] == 100.0
    assert any(a.startswith("vehicle deflection_limit = 100 m, 10 x the road's amplitude (the step's height, 10 m)")
               for a in spec.adjustments), spec.adjustments
    frame = simulate(spec.build(1), 2.5, 1e-3, ["car.suspension_deflection"])
    assert 11.0 < frame["car.suspension_deflection"].abs().max() < 100.0
    tight = loader.load(path, ["systems.passive.parameters.deflection_limit=10.0"]).systems[0]
    assert tight.vehicle_parameters["deflection_limit"] == 10.0
    assert not any("deflection_limit" in a for a in tight.adjustments)
    with pytest.raises(SimulationError, match="'suspension_deflection' = -?1[01][.][0-9]+ at t = 0[.]5"):
        simulate(tight.build(1), 2.5, 1e-3, ["car.suspension_deflection"])


def test_an_ordinary_road_keeps_the_fmu_default(tmp_path):
    """The shipped roads (and a 0.1 m step) are far from 10 m: nothing is set or reported."""
    path = tmp_path / "step.toml"
    path.write_text(STEP_ROAD.format(height=0.1))
    specs = loader.load(path).systems + loader.load(ROOT / "scenarios" / "ch7.toml").systems
    for spec in specs:
        assert "deflection_limit" in spec.vehicle_values and "deflection_limit" not in spec.vehicle_parameters
        assert not any("deflection_limit" in a for a in spec.adjustments)


def test_a_rough_generated_road_raises_the_limit_by_its_rms_height():
    """G = 0.05 (10^4 times the chapter-3 road): rms height 100 x 0.152 m = 15.2 m."""
    spec = loader.load(ROOT / "scenarios" / "ch3.toml", ["road.G=0.05"]).systems[0]
    assert spec.vehicle_parameters["deflection_limit"] == pytest.approx(10 * 4 * 15.21, rel=1e-3)
