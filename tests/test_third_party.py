"""The FMUs and the orchestrator against third-party tools.

- `fmpy simulate` (its command line) runs each FMU alone and must give the
  orchestrator's results: the Road, which has no inputs, against the
  orchestrator running it alone; every other FMU fed, from a CSV file, the
  inputs it received inside an orchestrator run of a condB system, against
  that run. fmpy records outputs after each step, before it sets the next
  inputs, so an output that depends directly on an input shows the previous
  point's input: such an output is compared where the orchestrator, in Jacobi
  mode, passes that very value on through a connection; one that feeds
  nothing cannot be compared (the states and the outputs computed from them
  alone always are).
- ecos runs the exported SSP archives of condB's passive, semi-active
  (Karnopp) and active systems, against the orchestrator in Jacobi mode.

Neither tool sends input derivatives, so the orchestrator's references run
with input_derivatives=False: a vehicle then holds its road input over each
step as it does under fmpy and ecos.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.ssp import ecos
from orchestrator.ssp.ecos import CSV_RESOLUTION, run_ecos
from orchestrator.errors import ConfigError
from orchestrator.fmi.master import simulate
from orchestrator.ssp.export import export_ssp
from orchestrator.ssp.run import real_outputs
from orchestrator.fmi.system import System, model_description
from orchestrator.study import load as loader

from conftest import MODEL_NAMES, ROOT

STEP = 0.001
STOP = 1.0
RTOL = 1e-6
#: The condB system (and its component) whose run feeds each FMU in the fmpy checks.
DRIVERS = {
    "QuarterCarPassive": ("passive", "car"),
    "QuarterCarActive": ("active", "car"),
    "StateFeedback": ("active", "ctrl"),
    "QuarterCarSemiActive": ("switchable-1", "car"),
    "Karnopp": ("switchable-1", "ctrl"),
    "ClippedOptimal": ("cont-variable", "ctrl"),
    "Adaptive": ("adaptive", "ctrl"),
    # condB has no half car: these systems are tests/scenarios/half_cars.toml's
    "HalfCarPassive": ("half-passive", "car"),
    "HalfCarActive": ("half-active", "car"),
    "HalfCarSemiActive": ("half-semi-active-pade", "car"),
    "HalfCarLimitedState": ("half-active", "ctrl"),
}


@pytest.fixture(scope="module")
def cond_b():
    # The record length sets the road's period and so its profile: pin it, so these
    # runs do not change when condB's own duration does.
    pinned = ["simulation.duration=100.0", "analysis.batches=4"]
    systems = {spec.name: spec for spec in loader.load(ROOT / "scenarios" / "condB.toml", pinned).systems}
    systems.update({spec.name: spec for spec in loader.load(ROOT / "tests" / "scenarios" / "half_cars.toml").systems})
    return systems


def relative_difference(ours: pd.Series, theirs: pd.Series) -> float:
    """Largest difference relative to the signal's amplitude (pointwise ratios mean nothing near zero)."""
    scale = max(float(np.abs(ours).max()), 1e-300)
    return float(np.abs(ours.to_numpy() - theirs.to_numpy()).max()) / scale


def fmpy_simulate(fmu: Path, parameters: dict, work: Path, inputs: pd.DataFrame | None = None) -> pd.DataFrame:
    """Run an FMU with the `fmpy simulate` command line; its results CSV as a DataFrame."""
    command = [str(Path(sys.executable).parent / "fmpy"), "simulate", str(fmu), "--stop-time", repr(STOP),
               "--output-interval", repr(STEP), "--output-file", str(work / "result.csv")]
    values = []
    for name, value in parameters.items():
        values += [name, ("true" if value else "false") if isinstance(value, bool) else repr(value)]
    if values:
        command += ["--start-values", *values]
    if inputs is not None:
        inputs.to_csv(work / "inputs.csv", index=False, float_format="%.17g")
        command += ["--input-file", str(work / "inputs.csv")]
    done = subprocess.run(command, capture_output=True, text=True, cwd=work)
    assert done.returncode == 0, done.stderr
    return pd.read_csv(work / "result.csv")


def test_every_fmu_is_checked_with_fmpy():
    assert sorted(["Road", *DRIVERS]) == MODEL_NAMES, "add the new FMU to DRIVERS (or the Road check)"


def test_road_alone_in_fmpy_equals_the_orchestrator(cond_b, tmp_path):
    road = cond_b["passive"].build(seed=3).component("road")
    ours = simulate(System([road]), STOP, STEP, real_outputs(System([road])))
    theirs = fmpy_simulate(road.fmu, road.parameters, tmp_path)
    assert np.array_equal(theirs["time"], ours["time"])
    for column in ours.columns[1:]:
        name = column.split(".", 1)[1]
        assert relative_difference(ours[column], theirs[name]) <= RTOL, column
    assert np.abs(ours["road.front_height"]).max() > 1e-3  # a real road, not zeros


def comparable_outputs(system: System, name: str) -> dict[str, str]:
    """The component's Real outputs fmpy's record can be compared on -> the orchestrator
    column that shows each as fmpy records it (see the module's docstring)."""
    md = model_description(system.component(name).fmu)
    passed_to = {}
    for conn in system.connections:
        passed_to.setdefault(conn.source, conn.target)
    columns = {}
    for output in md.outputs:
        var, depends = output.variable, output.dependencies
        if var.type != "Real":
            continue
        if depends is not None and not any(d.causality == "input" for d in depends):
            columns[var.name] = f"{name}.{var.name}"
        elif f"{name}.{var.name}" in passed_to:
            columns[var.name] = passed_to[f"{name}.{var.name}"]
    return columns


@pytest.mark.parametrize("model", sorted(DRIVERS))
def test_fmu_fed_its_inputs_in_fmpy_equals_the_orchestrator(model, cond_b, tmp_path):
    system_name, name = DRIVERS[model]
    system = cond_b[system_name].build(seed=1)
    component = system.component(name)
    inputs = [f"{name}.{v.name}" for v in model_description(component.fmu).modelVariables if v.causality == "input"]
    compared = comparable_outputs(system, name)
    ours = simulate(system, STOP, STEP, inputs + sorted(set(compared.values()) - set(inputs)), mode="jacobi",
                    input_derivatives=False)
    fed = ours[["time", *inputs]].rename(columns=lambda c: c.split(".", 1)[-1])
    theirs = fmpy_simulate(component.fmu, component.parameters, tmp_path, fed)
    assert np.array_equal(theirs["time"], ours["time"])
    assert compared, f"{model}: no output to compare"
    for output, column in compared.items():
        assert relative_difference(ours[column], theirs[output]) <= RTOL, f"{output} (ours: {column})"
    assert any(np.ptp(ours[c]) > 0 for c in compared.values())  # it was driven, not left at rest


ECOS_SYSTEMS = ("passive", "switchable-1", "active")


@pytest.fixture(scope="module")
def ecos_runs(cond_b, tmp_path_factory):
    """Each ECOS_SYSTEMS system exported and run in ecos: name -> (system, ecos frame)."""
    out = tmp_path_factory.mktemp("ecos")
    runs = {}
    for name in ECOS_SYSTEMS:
        system = cond_b[name].build(seed=1)
        archive = export_ssp(system, out / f"{name}.ssp", stop_time=STOP, step=STEP, mode="jacobi", name=name)
        runs[name] = (system, run_ecos(archive, STOP, STEP))
    return runs


@pytest.mark.parametrize("name", ECOS_SYSTEMS)
def test_exported_ssp_in_ecos_equals_the_orchestrator_in_jacobi_mode(name, ecos_runs):
    system, theirs = ecos_runs[name]
    outputs = real_outputs(system)
    ours = simulate(system, STOP, STEP, outputs, mode="jacobi", input_derivatives=False)
    assert np.allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    # ecos prints six decimals: besides 1e-6 of the amplitude, half a unit of its last digit
    for column in outputs:
        allowed = RTOL * np.abs(ours[column]).max() + CSV_RESOLUTION / 2 * (1 + 1e-6)
        assert np.abs(theirs[column] - ours[column]).max() <= allowed, column
    # and the parameter set was applied
    for component in system.components:
        for parameter, value in component.parameters.items():
            column = f"{component.name}.{parameter}"
            assert abs(theirs[column].iloc[0] - value) <= RTOL * abs(value) + CSV_RESOLUTION / 2, column


@pytest.mark.parametrize("name, settings", [("passive", {"mode": "jacobi"}),
                                            ("active", {"mode": "ordered", "input_derivatives": False})])
def test_the_ecos_comparison_is_not_blind(name, settings, ecos_runs):
    """With the Road's derivatives passed, or in the ordered scheme, the same comparison fails by far."""
    system, theirs = ecos_runs[name]
    ours = simulate(system, STOP, STEP, ["car.body_acceleration"], **settings)
    assert np.abs(theirs["car.body_acceleration"] - ours["car.body_acceleration"]).max() > 100 * CSV_RESOLUTION


def test_a_missing_ecos_or_tbb_is_named(monkeypatch):
    real_run = subprocess.run

    def without_tbb(command, **kwargs):
        if command[1:] == ["--version"]:
            return subprocess.CompletedProcess(command, 127, "", f"{command[0]}: error while loading shared "
                                               "libraries: libtbb.so.12: cannot open shared object file")
        return real_run(command, **kwargs)

    monkeypatch.setattr(ecos.subprocess, "run", without_tbb)
    with pytest.raises(ecos.EcosUnavailable, match=r"libtbb\.so\.12 is missing .*apt-get install libtbb12"):
        ecos.ecos_executable()
    monkeypatch.setattr(ecos.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ecos.EcosUnavailable, match=r"ecos is not installed: .*pip install ecospy"):
        ecos.ecos_executable()


def test_ecos_runs_too_short_to_survive_are_refused(tmp_path, cond_b):
    archive = export_ssp(cond_b["passive"].build(seed=1), tmp_path / "p.ssp")
    with pytest.raises(ConfigError, match=r"stop_time = 0.009: ecos needs at least 10 steps \(this run has 9"):
        run_ecos(archive, 0.009, STEP)
