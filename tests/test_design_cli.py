"""`python -m orchestrator design`: the JSON it prints for each law, `--into`
writing the StateFeedback parameters into a scenario (that one line only),
and every mistake as one line with exit status 2 and nothing written."""

from __future__ import annotations

import json
import shutil

import pytest

from conftest import ROOT, fmu_path
from orchestrator.cli import main
from orchestrator.control import models
from orchestrator.study import load as loader

CH4 = ROOT / "scenarios" / "ch4.toml"
ACTIVE = "active-table9-1"
KEYS = {"law", "q1", "q2", "rho", "V", "road", "alpha", "vehicle", "gains", "J", "grad_norm", "converged",
        "iterations", "state_feedback"}


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarActive"), fmu_path("StateFeedback")


def design(capsys, *args):
    """Run the command in-process: (exit status, parsed stdout or None, stderr lines)."""
    try:
        status = main(["design", *map(str, args)])
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    out, err = capsys.readouterr()
    return status, (json.loads(out) if status == 0 else out), err.strip().splitlines()


def one_error_line(status, out, err):
    assert status == 2 and not out, (out, err)
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.fixture
def ch4(tmp_path):
    path = tmp_path / "ch4.toml"
    shutil.copy(CH4, path)
    return path


# --------------------------------------------------------------------- JSON

@pytest.mark.parametrize("law, road", [("limited", "filtered"), ("thompson", "integrated"),
                                       ("suboptimal", "integrated"), ("full", "filtered")])
def test_json_names_the_gains_of_each_law(capsys, law, road):
    status, result, err = design(capsys, "--law", law, "--q1", 750, "--q2", 75)
    assert status == 0 and err == []
    assert set(result) == KEYS
    assert result["law"] == law and result["road"] == road and result["converged"] is True
    assert list(result["gains"]) == list(models.LAWS[law])
    assert result["state_feedback"] == models.to_state_feedback(law, list(result["gains"].values()))
    assert result["J"] > 0 and result["vehicle"] == {"Mb": 317.5, "Mw": 45.4, "Kt": 192000.0}


def test_table_9_1_design(capsys):
    _, result, _ = design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--rho", 1, "--V", 20,
                          "--alpha", 0.005)
    assert result["gains"] == pytest.approx({"K2": -7.239, "K3": -0.444, "K4": 2.356}, rel=1e-3)
    assert result["iterations"] > 0 and result["grad_norm"] < 1e-5 * result["J"]


def test_si_vehicle_options(capsys):
    _, heavy, _ = design(capsys, "--law", "thompson", "--q1", 750, "--q2", 75, "--mb", 400, "--mw", 50,
                         "--kt", 2e5)
    _, default, _ = design(capsys, "--law", "thompson", "--q1", 750, "--q2", 75)
    assert heavy["vehicle"] == {"Mb": 400.0, "Mw": 50.0, "Kt": 200000.0}
    assert heavy["gains"] != default["gains"]


def test_suboptimal_equals_thompson_where_k2_is_minus_k1(capsys):
    weights = ("--q1", 3549.027263, "--q2", 374.741482)  # the meeting point of Fig 4.3's curves
    _, sub, _ = design(capsys, "--law", "suboptimal", *weights)
    _, thompson, _ = design(capsys, "--law", "thompson", *weights)
    assert sub["gains"]["K1"] == pytest.approx(-sub["gains"]["K2"], rel=1e-6)
    assert sub["J"] == pytest.approx(thompson["J"], rel=1e-6)
    _, elsewhere, _ = design(capsys, "--law", "suboptimal", "--q1", 750, "--q2", 75)
    _, optimal, _ = design(capsys, "--law", "thompson", "--q1", 750, "--q2", 75)
    assert elsewhere["J"] > optimal["J"] and elsewhere["grad_norm"] > 1e-3


# ------------------------------------------------------------------ --into

def test_into_writes_the_si_gains_and_nothing_else(capsys, ch4):
    before = ch4.read_text().splitlines()
    status, result, err = design(capsys, "--law", "full", "--q1", 750, "--q2", 75, "--into", ch4, "--system", ACTIVE)
    assert status == 0 and err[-1].startswith("wrote the law into")
    spec = next(s for s in loader.load(ch4).systems if s.name == ACTIVE)
    assert spec.controller_parameters == result["state_feedback"]  # equal, not approximately
    after = ch4.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(after) == len(before) and len(changed) == 1
    assert changed[0][1].startswith("controller_parameters = { K_deflection = ")


def test_into_adds_the_line_after_controller_and_keeps_comments(capsys, tmp_path):
    text = CH4.read_text()
    line = next(l for l in text.splitlines() if l.startswith("controller_parameters"))
    path = tmp_path / "bare.toml"
    path.write_text(text.replace(line + "\n", "").replace('controller = "StateFeedback"',
                                                          'controller = "StateFeedback"   # the law'))
    status, result, _ = design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--into", path,
                               "--system", ACTIVE)
    assert status == 0
    lines = path.read_text().splitlines()
    k = lines.index('controller = "StateFeedback"   # the law')
    assert lines[k + 1].startswith("controller_parameters = {")
    assert next(s for s in loader.load(path).systems if s.name == ACTIVE).controller_parameters \
        == result["state_feedback"]


def test_into_warns_when_the_car_is_not_the_design_model(capsys, ch4):
    status, _, err = design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--mb", 400,
                            "--into", ch4, "--system", ACTIVE)
    assert status == 0 and err[0].startswith("warning: ") and "Mb = 317.5 (design 400)" in err[0]


# ------------------------------------------------------------------ mistakes

@pytest.mark.parametrize("args, message", [
    (["--law", "limited", "--q1", "-1", "--q2", "75"], "error: --q1 -1: a finite number > 0 is required"),
    (["--law", "limited", "--q1", "750", "--q2", "75", "--rho", "0"], "error: --rho 0: a finite number > 0"),
    (["--law", "limited", "--q1", "nan", "--q2", "75"], "error: --q1 nan: a finite number > 0"),
    (["--law", "lqg", "--q1", "750", "--q2", "75"], "argument --law: invalid choice: 'lqg'"),
    (["--law", "limited", "--q2", "75"], "the following arguments are required: --q1"),
    (["--law", "full", "--q1", "750", "--q2", "75", "--road", "integrated"],
     "error: --road integrated: the full law is designed on filtered white noise"),
    (["--law", "thompson", "--q1", "750", "--q2", "75", "--road", "filtered"], "--law full"),
    (["--law", "limited", "--q1", "1e6", "--q2", "1"], "no design (start gains"),  # no stabilising start
    (["--law", "limited", "--q1", "750", "--q2", "75", "--system", ACTIVE], "error: --into and --system: give both"),
])
def test_bad_options_are_one_line_exit_2(capsys, args, message):
    line = one_error_line(*design(capsys, *args))
    assert message in line, line


def test_no_stabilising_optimum_is_said_with_its_evidence_exit_1(capsys):
    """Weighted this far toward road holding, the limited-state index falls on as the gains
    grow without bound: there is no optimum to print, and the line gives the evidence."""
    status, out, err = design(capsys, "--law", "limited", "--q1", "1e5", "--q2", "111.478")
    assert status == 1 and not out and len(err) == 1
    assert err[0].startswith("error: --law limited --q1 100000 --q2 111.478 --rho 1 --road filtered: "
                             "no stabilising optimum found in ")
    for evidence in ("best stable J = ", "|dJ/dK| = ", "spectral abscissa -", "times the start's"):
        assert evidence in err[0]


@pytest.mark.parametrize("system, message", [
    ("passive", "error: --system passive: its controller is none"),
    ("activ", "error: --system activ: no such system in"),
])
def test_into_a_wrong_system_writes_nothing(capsys, ch4, system, message):
    before = ch4.read_bytes()
    line = one_error_line(*design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--into", ch4,
                                  "--system", system))
    assert line.startswith(message), line
    assert ch4.read_bytes() == before


def test_into_refuses_a_layout_it_cannot_edit_safely(capsys, ch4):
    text = ch4.read_text()
    line = next(l for l in text.splitlines() if l.startswith("controller_parameters"))
    ch4.write_text(text.replace(line, "controller_parameters.K_deflection = -7239.39"))
    before = ch4.read_bytes()
    message = one_error_line(*design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--into", ch4,
                                     "--system", ACTIVE))
    assert "cannot set controller_parameters safely" in message
    assert ch4.read_bytes() == before and not list(ch4.parent.glob(".*.tmp"))


def test_into_a_scenario_that_does_not_load_writes_nothing(capsys, ch4):
    ch4.write_text(ch4.read_text().replace("duration = 163.84", "duration = -1"))
    before = ch4.read_bytes()
    message = one_error_line(*design(capsys, "--law", "limited", "--q1", 750, "--q2", 75, "--into", ch4,
                                     "--system", ACTIVE))
    assert "simulation.duration = -1" in message and ch4.read_bytes() == before


def test_no_design_no_write(capsys, ch4):
    before = ch4.read_bytes()
    one_error_line(*design(capsys, "--law", "limited", "--q1", "1e6", "--q2", "1", "--into", ch4, "--system", ACTIVE))
    assert ch4.read_bytes() == before


# --- design-half-car ------------------------------------------------------------

CH7 = ROOT / "scenarios" / "ch7.toml"


def half(capsys, *args):
    try:
        status = main(["design-half-car", *map(str, args)])
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, (json.loads(out) if status == 0 else out), err.strip().splitlines()


def test_half_car_design_prints_the_law_and_its_exact_delay_index(capsys):
    status, out, _ = half(capsys, "--q-tyre", 5000, "--q-suspension", 400, "--road", "pade", "--pade", "standard-8",
                          "--hold-front-on-rear")
    assert status == 0 and out["converged"] and out["grad_norm"] < 1e-6
    K = out["K"]
    assert K[0][1] == K[0][4] == K[0][5] == 0.0          # front gains on rear measurements held
    # an eighth-order Pade model is close to the exact delay: its index nearly equals the exact one
    assert out["J_exact"] == pytest.approx(out["J"], rel=1e-3)
    p = out["controller_parameters"]
    assert p["Kr_rear_body_velocity"] == pytest.approx(1e3 * K[1][5])


def test_half_car_design_minus_spring_and_into(capsys, tmp_path):
    target = tmp_path / "ch7.toml"
    shutil.copy(CH7, target)
    status, out, err = half(capsys, "--q-tyre", 1500, "--q-suspension", 100, "--road", "exact",
                            "--hold-front-on-rear", "--minus-spring", "--into", target, "--system", "SC-exact")
    assert status == 0 and err[-1].startswith("wrote the law into")
    loaded = {s.name: s for s in loader.load(target).systems}["SC-exact"].controller_parameters
    for key, value in out["controller_parameters"].items():
        assert loaded[key] == pytest.approx(value, rel=1e-5, abs=1e-2)     # written as printed


@pytest.mark.parametrize("args", [
    ("--q-tyre", 0, "--q-suspension", 300),
    ("--q-tyre", 4700, "--q-suspension", 300, "--q-body", 0.1),                  # active car: no body weight
    ("--q-tyre", 4700, "--q-suspension", 300, "--road", "pade", "--pade", "thesis-2"),
    ("--q-tyre", 4700, "--q-suspension", 300, "--car", "semi_active", "--minus-spring"),
    ("--q-tyre", 4700, "--q-suspension", 300, "--into", CH7),                     # --into without --system
    ("--q-tyre", 4700, "--q-suspension", 300, "--into", CH7, "--system", "SU-nope"),
    ("--q-tyre", 4700, "--q-suspension", 300, "--car", "sideways"),
])
def test_half_car_design_mistakes(capsys, args):
    before = CH7.read_bytes()
    one_error_line(*half(capsys, *args))
    assert CH7.read_bytes() == before
