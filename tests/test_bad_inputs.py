"""A catalogue of bad inputs, across the FMUs and the orchestrator, each with the error it gets.

FMU: the call returns fmi2Error (fmpy raises) and the FMU logs a line naming the call
or the variable and what is allowed. Orchestrator: one line on stderr naming the file,
key or argument, the value and what is allowed, and exit status 2.
"""

from __future__ import annotations

import math
import shutil

import pytest
from fmpy.fmi1 import FMICallException

from conftest import ROOT, Instance
from orchestrator.cli import main
from orchestrator.study import document
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.run import run as run_study

NAN, INF = math.nan, math.inf


def _refused(unpack, model, action) -> str:
    """Run action(instance) on a fresh instance of model; it must be refused; return the FMU's log."""
    folder, md = unpack(model)
    inst = Instance(folder, md, name="bad")
    try:
        with pytest.raises(FMICallException):
            action(inst)
        return inst.errors()
    finally:
        inst.free()


def _at_initialisation(**values):
    def action(inst):
        inst.slave.setupExperiment(startTime=0.0, stopTime=1.0)
        inst.set(**values)
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
    return action


def _initialised(then, **values):
    def action(inst):
        inst.initialize(stop=1.0, **values)
        then(inst)
    return action


FMU_CASES = {
    # id: (model, action, what the log says)
    "negative body mass": ("HalfCarPassive", _at_initialisation(Mb=-690.0), "variable 'Mb' = -690 is below its minimum"),
    "NaN pitch inertia": ("HalfCarActive", _at_initialisation(Ib=NAN), "variable 'Ib' = nan is not a finite number"),
    "infinite tyre stiffness": ("QuarterCarPassive", _at_initialisation(Kt=INF), "'Kt' = inf is not a finite number"),
    "thesis Pade set of order 5": ("HalfCarSemiActive", _at_initialisation(pade_kind=2, pade_order=5),
                                   "'pade_order' = 5 is not allowed with pade_kind = thesis"),
    "Pade order 11": ("HalfCarPassive", _at_initialisation(pade_order=11), "'pade_order' = 11 is above its maximum"),
    "zero speed": ("HalfCarActive", _at_initialisation(V=0.0), "'V' = 0 is below its minimum"),
    "negative valve lag": ("QuarterCarSemiActive", _at_initialisation(T_valve=-0.01), "'T_valve' = -0.01 is below"),
    "zero integrator step": ("QuarterCarActive", _at_initialisation(integrator_step=0.0),
                             "'integrator_step' = 0 is below its minimum"),
    "huge road roughness": ("Road", _at_initialisation(G=1e9), "'G' = 1000000000 is above its maximum 1"),
    "NaN gain": ("HalfCarLimitedState", _at_initialisation(Kf_front_deflection=NAN),
                 "'Kf_front_deflection' = nan is not a finite number"),
    "step before initialisation": ("Karnopp", lambda inst: inst.slave.doStep(0.0, 1e-3),
                                   "fmi2DoStep is not allowed in state Instantiated"),
    "negative step size": ("StateFeedback", _initialised(lambda inst: inst.slave.doStep(0.0, -1e-3)), "fmi2DoStep"),
    "wrong communication point": ("ClippedOptimal", _initialised(lambda inst: inst.slave.doStep(0.5, 1e-3)),
                                  "fmi2DoStep"),
    "step past the stop time": ("Adaptive", _initialised(lambda inst: inst.slave.doStep(0.0, 2.0)),
                                "passes the stopTime"),
    "setting an output": ("HalfCarPassive", lambda inst: inst.set(rear_tyre_load=1.0),
                          "'rear_tyre_load' cannot be set"),
    "truncated FMU state": ("HalfCarSemiActive",
                            _initialised(lambda inst: inst.slave.deSerializeFMUstate(
                                bytes(inst.slave.serializeFMUstate(inst.slave.getFMUstate()))[:-5])),
                            "fmi2DeSerializeFMUstate"),
    "NaN road input": ("HalfCarActive", _initialised(lambda inst: (inst.set(front_road_height=NAN),
                                                                   inst.slave.doStep(0.0, 1e-3))),
                       "front_road_height"),
}


@pytest.mark.parametrize("case", FMU_CASES)
def test_fmu_refuses(unpack, case):
    model, action, expect = FMU_CASES[case]
    log = _refused(unpack, model, action)
    assert expect in log, log


CH7 = ROOT / "scenarios" / "ch7.toml"
STEP = ROOT / "scenarios" / "ch7-step.toml"
CH3 = ROOT / "scenarios" / "ch3.toml"

CLI_CASES = {
    # id: (arguments, what the one error line says)
    "no such scenario": (["run", "scenarios/nope.toml"], "no such scenario file"),
    "unknown scenario key": (["run", CH3, "--set", "simulation.speed=3"], "simulation.speed"),
    "unknown vehicle parameter": (["run", CH7, "--set", "systems[0].parameters.Mbody=700"], "Mbody"),
    "vehicle parameter out of bounds": (["run", CH7, "--set", "systems[0].parameters.Mb=-1"], "Mb"),
    "quarter-car wiring on a half car": (["run", CH7, "--set", "systems[0].wiring=quarter_car"],
                                         "is a half car"),
    "road wheelbase not the car's": (["run", CH7, "--set", "road.wheelbase=3.0"], "must equal the car's a + b"),
    "car speed not the road's": (["run", CH7, "--set", "systems[0].parameters.V=25.0"],
                                 "must equal the road's V"),
    "unknown Pade model of a design sweep": (["run", CH7, "--set", "sweeps[0].pade=[\"thesis-6\"]"], "thesis-6"),
    "response signal the car lacks": (["run", STEP, "--set", "analysis.signals=[\"car.rear_tyre_force\"]"],
                                      "rear_tyre_force"),
    "response claim window reversed": (["run", STEP, "--set", "claims[0].window=[0.13, 0.0]"], "low < high"),
    "batches shorter than the band": (["run", CH3, "--set", "analysis.batches=100"], "two periods"),
    "band above Nyquist": (["run", CH3, "--set", "analysis.band=[0.15, 400.0]"], "Nyquist"),
    "claim naming no system": (["run", CH7, "--set", "claims[0].subject=AC-middle"], "AC-middle"),
    "design with a negative weight": (["design", "--law", "limited", "--q1", "-1", "--q2", "75"], "--q1"),
    "half-car design on an unknown Pade set": (["design-half-car", "--q-tyre", "1", "--q-suspension", "1",
                                                "--road", "pade", "--pade", "thesis-2"], "thesis-2"),
    "half-car design into a StateFeedback system": (["design-half-car", "--q-tyre", "1", "--q-suspension", "1",
                                                     "--into", ROOT / "scenarios" / "ch4.toml", "--system",
                                                     "active-table9-1"], "HalfCarLimitedState parameters"),
    "unknown command": (["simulate", CH3], "invalid choice"),
    "identify-road without a speed": (["identify-road", ROOT / "README.md"], "--speed"),
}


def _cli(capsys, args) -> tuple[int, list[str]]:
    try:
        status = main([str(a) for a in args])
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, err.strip().splitlines()


@pytest.mark.parametrize("case", CLI_CASES)
def test_cli_mistake_is_one_line_with_status_2(capsys, case):
    args, expect = CLI_CASES[case]
    status, err = _cli(capsys, args)
    assert status == 2 and len(err) == 1 and err[0].startswith("error: "), (status, err)
    assert expect in err[0], err[0]


def test_results_folder_that_is_a_file_is_refused(capsys, tmp_path):
    target = tmp_path / "results"
    target.write_text("not results")
    status, err = _cli(capsys, ["run", STEP, "--out", target])
    assert status == 2 and "is a file, not a results folder" in err[0]
    assert target.read_text() == "not results"


def test_measurement_file_mistakes(capsys, tmp_path):
    bad = {
        "missing column": "time,body_acceleration,arm_acceleration\n0,0,0\n0.01,0,0\n",
        "time going back": "time,body_acceleration,arm_acceleration,suspension_displacement\n"
                           + "".join(f"{0.005 if k == 80 else k * 0.01:g},0,0,0\n" for k in range(200)),
        "not a number": "time,body_acceleration,arm_acceleration,suspension_displacement\n"
                        + "".join(f"{k * 0.01:g},{'x' if k == 50 else 0},0,0\n" for k in range(200)),
    }
    expected = {"missing column": "suspension_displacement", "time going back": "line 82",
                "not a number": 'line 52, column body_acceleration = "x"'}
    for name, text in bad.items():
        path = tmp_path / f"{name.replace(' ', '_')}.csv"
        path.write_text(text)
        status, err = _cli(capsys, ["identify-road", path, "--speed", "20"])
        assert status == 2 and len(err) == 1 and expected[name] in err[0], (name, err)


def test_ssp_mistakes(capsys, tmp_path):
    status, err = _cli(capsys, ["run-ssp", tmp_path / "nothing.ssp", "--out", tmp_path / "o"])
    assert status == 2 and len(err) == 1 and "nothing.ssp" in err[0], err
    broken = tmp_path / "broken.ssp"
    broken.write_bytes(b"not a zip")
    status, err = _cli(capsys, ["run-ssp", broken, "--out", tmp_path / "o"])
    assert status == 2 and len(err) == 1 and "broken.ssp" in err[0], err


def test_an_interrupted_run_leaves_no_result_that_looks_complete(tmp_path, monkeypatch):
    """A crash while the report is being written leaves the earlier folder untouched
    and no partial folder behind."""

    loaded = loader.load(STEP)
    loaded.systems = loaded.systems[:1]
    loaded.claims = []
    result = run_study(loaded, Executor(Options(jobs=1)))
    out = tmp_path / "out"
    document.write(result, out)
    before = sorted(p.name for p in out.iterdir())

    def crash(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(document.response, "plot", crash)
    with pytest.raises(KeyboardInterrupt):
        document.write(result, out)
    assert sorted(p.name for p in out.iterdir()) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    shutil.rmtree(out)


def test_the_catalogue_has_at_least_30_distinct_bad_inputs():
    assert len(FMU_CASES) + len(CLI_CASES) + 3 + 2 + 1 >= 30
