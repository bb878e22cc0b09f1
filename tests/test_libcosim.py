"""The FMUs and the exported SSP archives in libcosim (Open Simulation Platform,
PyPI's libcosimpy) and ecos, against the orchestrator.

- Every FMU alone, with its defaults, for 5 s: libcosim and the orchestrator
  give the same outputs (the inputs stay at their start values, so when an
  output is read does not matter).
- every system of condB, ch3 (one with an enumeration parameter) and ch7 (half
  cars with the Pade delay: enumeration parameters), exported with
  `export_scenario` and loaded unchanged by libcosim's SSP loader
  (`CosimExecution.from_ssp_file`, its master and step from the archive's
  annotation) and by ecos, against the orchestrator in Jacobi mode without
  input derivatives (neither tool sends any).

libcosim's observer reads the outputs right after fmi2DoStep, before the new
inputs are set. States and outputs that depend on no input are therefore the
orchestrator's (within 1e-9 of each signal's rms). An output that depends
directly on an input shows the input of the previous point: the quarter car's
tyre load at t is Kt (x0(t-h) - z1(t)) + Ct (dx0/dt(t-h) - dz1/dt(t)) with the
orchestrator's road x0 and wheel z1; an output that feeds a connection is the
value the orchestrator's Jacobi master passes on at t (its recorded target
input); any other is the FMU's output under `fmpy simulate`, which reads the
same way, fed the inputs the orchestrator gave it.
"""

from __future__ import annotations

import zipfile

import fmpy
import numpy as np
import pandas as pd
import pytest
from lxml import etree

libcosim = pytest.importorskip("libcosimpy", reason="libcosimpy (PyPI) is not installed")
from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from orchestrator.fmi.master import simulate  # noqa: E402
from orchestrator.fmi.system import Component, System, model_description  # noqa: E402
from orchestrator.ssp import load as ssp_load  # noqa: E402
from orchestrator.ssp.ecos import CSV_RESOLUTION, run_ecos  # noqa: E402
from orchestrator.ssp.export import export_scenario  # noqa: E402
from orchestrator.ssp.load import default_experiment, load_ssp  # noqa: E402
from orchestrator.ssp.run import real_outputs  # noqa: E402
from orchestrator.study import load as loader  # noqa: E402

from conftest import MODEL_NAMES, ROOT, fmu_path  # noqa: E402

STEP = 0.001
STOP = 1.0
ALONE_STOP = 5.0
RMS_TOLERANCE = 1e-9  # of each signal's rms
NANOSECONDS = 1e9     # libcosim's time unit
COND_B = ROOT / "scenarios" / "condB.toml"
#: No warm-up, so that the archive's recorded interval starts at 0 as the reference run does.
OVERRIDES = ["simulation.warmup=0.0"]
#: "scenario/system" -> (scenario, system): every system of condB, ch3 and ch7
SYSTEMS = {f"{path.stem}/{spec.name}": (path, spec.name)
           for path in (COND_B, ROOT / "scenarios" / "ch3.toml", ROOT / "scenarios" / "ch7.toml")
           for spec in loader.load(path, OVERRIDES).systems}

#: Defaults that depend on what libcosim does not pass: the Road's profile length
#: follows the stop time, which libcosim leaves undefined; both are given one.
PINNED = {"Road": {"length": 1000.0}}

log_output_level(CosimLogLevel.ERROR)


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    folder = tmp_path_factory.getbasetemp() / "ssp-cache"
    monkeypatch.setattr(ssp_load, "cache_dir", lambda: folder)


def observed(execution: CosimExecution, stop: float, step: float) -> pd.DataFrame:
    """Step the execution (whose step is `step`) to `stop`, reading every Real output of
    every slave after each step: `time` and `instance.variable` columns, one row per step."""
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slaves = {s.index: s.name.decode() for s in execution.slave_infos()}
    outputs = {index: [(v.name.decode(), v.reference) for v in execution.slave_variables(index)
                       if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value] for index in slaves}
    rows = []
    for k in range(1, round(stop / step) + 1):
        assert execution.step(1), f"libcosim failed at step {k}"
        row = {"time": k * step}
        for index, variables in outputs.items():
            values = observer.last_real_values(index, [ref for _, ref in variables])
            row.update({f"{slaves[index]}.{name}": value for (name, _), value in zip(variables, values)})
        rows.append(row)
    return pd.DataFrame(rows)


def within_rms(ours: pd.Series, theirs: pd.Series) -> float:
    """Largest difference in units of the orchestrator signal's rms (0 for two zero signals)."""
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    rms = float(np.sqrt(np.mean(ours ** 2)))
    difference = float(np.abs(ours - theirs).max())
    return difference / rms if rms > 0 else (0.0 if difference == 0 else np.inf)


# ------------------------------------------------------------- FMUs alone

@pytest.mark.parametrize("model", MODEL_NAMES)
def test_every_fmu_alone_with_its_defaults_in_libcosim_equals_the_orchestrator(model):
    fmu = fmu_path(model)
    md = model_description(fmu)
    execution = CosimExecution.from_step_size(round(STEP * NANOSECONDS))
    slave = execution.add_local_slave(CosimLocalSlave(str(fmu), "fmu"))
    assert slave == 0
    references = {v.name: v.valueReference for v in md.modelVariables}
    for name, value in PINNED.get(model, {}).items():
        assert execution.real_initial_value(slave, references[name], value)
    theirs = observed(execution, ALONE_STOP, STEP)
    inputs = frozenset(f"fmu.{v.name}" for v in md.modelVariables if v.causality == "input")
    system = System([Component("fmu", fmu, PINNED.get(model, {}))], unconnected=inputs)
    ours = simulate(system, ALONE_STOP, STEP, real_outputs(system), mode="jacobi", input_derivatives=False).iloc[1:]
    assert len(theirs) == len(ours) == round(ALONE_STOP / STEP)
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-9)
    assert sorted(theirs.columns[1:]) == sorted(ours.columns[1:])
    for column in ours.columns[1:]:
        assert within_rms(ours[column], theirs[column]) <= RMS_TOLERANCE, column


# ---------------------------------------------------- exported systems

@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    out = tmp_path_factory.mktemp("libcosim")
    return {key: export_scenario(path, out / f"{key.replace('/', '-')}.ssp", system_name=name, seed=1,
                                 overrides=OVERRIDES)
            for key, (path, name) in SYSTEMS.items()}


def reference(archive) -> tuple[System, pd.DataFrame, float]:
    """The archive's system in the orchestrator, Jacobi, no input derivatives, at the
    archive's step: every Real output and every input, from t = 0; and the step."""
    system = load_ssp(archive)
    step = default_experiment(archive).step
    inputs = [f"{c.name}.{v.name}" for c in system.components for v in model_description(c.fmu).modelVariables
              if v.causality == "input" and v.type == "Real"]
    frame = simulate(system, STOP, step, real_outputs(system) + inputs, mode="jacobi", input_derivatives=False)
    return system, frame, step


def feedthrough(md) -> dict[str, list[str]]:
    """Each Real output that depends directly on inputs -> those inputs."""
    return {o.variable.name: [d.name for d in o.dependencies if d.causality == "input"]
            for o in md.outputs if o.variable.type == "Real" and any(d.causality == "input" for d in o.dependencies)}


def fmpy_replay(component: Component, ours: pd.DataFrame, step: float) -> np.ndarray:
    """The component alone in fmpy, fed the inputs the orchestrator gave it: fmpy too
    reads the outputs after each step, before it sets the next inputs."""
    md = model_description(component.fmu)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    fed = np.array(list(zip(ours["time"], *(ours[f"{component.name}.{n}"] for n in inputs))),
                   dtype=[("time", float)] + [(n, float) for n in inputs])
    return fmpy.simulate_fmu(str(component.fmu), stop_time=STOP, output_interval=step, step_size=step,
                             start_values=dict(component.parameters), input=fed,
                             output=[v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"])


def tyre_load_read_before_set(ours: pd.DataFrame, car: Component) -> np.ndarray:
    """Kt (x0(t-h) - z1(t)) + Ct (dx0/dt(t-h) - dz1/dt(t)) at t = h, 2h, ... (the quarter car's law)."""
    parameters = {v.name: float(v.start) for v in model_description(car.fmu).modelVariables
                  if v.causality == "parameter" and v.type == "Real"} | car.parameters
    road_height, road_velocity = (ours[f"car.{n}"].to_numpy()[:-1] for n in ("road_height", "road_velocity"))
    wheel, wheel_velocity = (ours[f"car.{n}"].to_numpy()[1:] for n in ("wheel_displacement", "wheel_velocity"))
    return parameters["Kt"] * (road_height - wheel) + parameters["Ct"] * (road_velocity - wheel_velocity)


@pytest.mark.parametrize("name", SYSTEMS)
def test_exported_ssp_in_libcosim_equals_the_orchestrator_in_jacobi_mode(name, archives, tmp_path):
    archive = archives[name]
    system, ours, step = reference(archive)
    execution = CosimExecution.from_ssp_file(str(archive))  # master and step from the archive
    theirs = observed(execution, STOP, step)
    after_step = ours.iloc[1:].reset_index(drop=True)
    assert np.allclose(theirs["time"], after_step["time"], rtol=0, atol=1e-9)
    fed_by = {c.source: c.target for c in system.connections if not c.transforms}
    compared = {"states": 0, "connected": 0, "tyre law": 0, "fmpy": 0}
    for component in system.components:
        md = model_description(component.fmu)
        direct = feedthrough(md)
        replayed = None
        for var in (v for v in md.modelVariables if v.causality == "output" and v.type == "Real"):
            column = f"{component.name}.{var.name}"
            if var.name not in direct:
                expected, kind = after_step[column], "states"
            elif column in fed_by:
                expected, kind = after_step[fed_by[column]], "connected"
            elif var.name == "tyre_load" and f"{component.name}.road_height" in ours:
                expected, kind = tyre_load_read_before_set(ours, component), "tyre law"
            else:
                if replayed is None:
                    replayed = fmpy_replay(component, ours, step)
                expected, kind = replayed[var.name][1:], "fmpy"
            assert within_rms(expected, theirs[column]) <= RMS_TOLERANCE, f"{column} ({kind})"
            compared[kind] += 1
    assert compared["states"] > 0
    if name == "condB/passive":
        assert compared["tyre law"] == 1  # the law above was checked, not skipped
    # the comparison is not blind: the orchestrator's own feedthrough values, read after
    # the new inputs are set, differ from libcosim's by far more
    if "car.tyre_load" in ours:
        assert within_rms(after_step["car.tyre_load"], theirs["car.tyre_load"]) > 1e3 * RMS_TOLERANCE


@pytest.mark.parametrize("name", SYSTEMS)
def test_exported_ssp_in_ecos_equals_the_orchestrator_in_jacobi_mode(name, archives):
    archive = archives[name]
    system, ours, step = reference(archive)
    theirs = run_ecos(archive, STOP, step)
    assert np.allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    # ecos prints six decimals: besides 1e-6 of the amplitude, half a unit of its last digit
    for column in real_outputs(system):
        allowed = 1e-6 * np.abs(ours[column]).max() + CSV_RESOLUTION / 2 * (1 + 1e-6)
        assert np.abs(theirs[column] - ours[column]).max() <= allowed, column
    # every parameter applied, enumerations through their Integer aliases
    with zipfile.ZipFile(archive) as z:
        for component in system.components:
            member = f"resources/{component.name}.ssv"
            if member not in z.namelist():
                continue
            for parameter in etree.fromstring(z.read(member)).iterfind("{*}Parameters/{*}Parameter"):
                column, value = f"{component.name}.{parameter.get('name')}", float(parameter[0].get("value"))
                if column in theirs:  # ecos logs numbers only, not the road's file name
                    assert abs(theirs[column].iloc[0] - value) <= 1e-6 * abs(value) + CSV_RESOLUTION / 2, column


def test_the_enumerations_of_the_ch7_system_are_set_through_their_aliases(archives):
    """A libcosim user can choose the rear input and the Pade kind: the archive sets them."""
    execution = CosimExecution.from_ssp_file(str(archives["ch7/AC-in-pade"]))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.step(1)
    car = next(s.index for s in execution.slave_infos() if s.name.decode() == "car")
    references = {v.name.decode(): v.reference for v in execution.slave_variables(car)}
    values = dict(zip(("rear_input_code", "pade_kind_code"),
                      observer.last_integer_values(car, [references["rear_input_code"], references["pade_kind_code"]])))
    expected = load_ssp(archives["ch7/AC-in-pade"]).component("car").parameters
    assert values == {"rear_input_code": expected["rear_input"], "pade_kind_code": expected["pade_kind"]}
    assert values["rear_input_code"] != 1  # pade, not the default
