"""`python -m orchestrator run`: exit status and one-line errors, outputs that
are either complete or absent, and one short end-to-end run checked against
the exact frequency-domain values."""

from __future__ import annotations


import pandas as pd
import pytest

from conftest import ROOT, earlier_result, fmu_path, folder_bytes, one_error_line, run_cli

MINIMAL = ROOT / "tests" / "scenarios" / "minimal.toml"
COLUMNS = ["system", "ACC", "ACC_lo", "ACC_hi", "DTL", "DTL_lo", "DTL_hi", "SWS", "SWS_lo", "SWS_hi",
           "exact_ACC", "exact_DTL", "exact_SWS", "thesis_ACC", "thesis_DTL", "thesis_SWS"]


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarPassive")


def orchestrator(*args, cwd=ROOT):
    return run_cli(*args, cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One short run of the minimal scenario (two systems, two seeds, 41 s each)."""
    out = tmp_path_factory.mktemp("run") / "minimal"
    proc = orchestrator("run", MINIMAL, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "" and proc.stderr == ""
    return out


def test_run_writes_complete_results(finished):
    names = sorted(p.name for p in finished.iterdir())
    assert names == [".suspension-cosim-results", "metrics.csv", "psd_asymmetric.png", "psd_passive.png",
                     "report.md", "timeseries.csv"]
    assert not list(finished.parent.glob(".*partial*"))


def test_metrics_columns_and_values(finished):
    metrics = pd.read_csv(finished / "metrics.csv")
    assert list(metrics.columns) == COLUMNS
    passive, asym = metrics.iloc[0], metrics.iloc[1]
    assert passive.system == "passive" and asym.system == "asymmetric"
    for c in ("ACC", "DTL", "SWS"):
        assert passive[c] == pytest.approx(passive[f"exact_{c}"], rel=0.02)
        assert passive[f"{c}_lo"] <= passive[f"exact_{c}"] <= passive[f"{c}_hi"]
        assert asym[f"{c}_lo"] <= asym[c] <= asym[f"{c}_hi"]
    assert pd.isna(asym.exact_ACC)  # the asymmetric damper is not linear
    assert (passive.thesis_ACC, passive.thesis_DTL, passive.thesis_SWS) == (2.20, 1.29, 0.0289)
    assert (asym.thesis_ACC, asym.thesis_DTL, asym.thesis_SWS) == (2.18, 1.30, 0.0290)


def test_report_names_sources_and_plots(finished):
    text = (finished / "report.md").read_text()
    assert text.startswith("# test: two passive quarter cars")
    assert "Table 3.2 (linearised)" in text and 'Table 3.2, "Actual" column' in text
    assert "![passive](psd_passive.png)" in text and "short records for the tests" in text
    assert "| passive | ACC (m/s^2) |" in text


def test_timeseries_is_the_first_seed_record(finished):
    series = pd.read_csv(finished / "timeseries.csv")
    assert len(series) == 20480 and series.time.iloc[0] == pytest.approx(1.0)
    assert "passive/car.body_acceleration" in series.columns and "asymmetric/road.front_height" in series.columns


def test_config_error_is_one_line_exit_2(tmp_path):
    line = one_error_line(orchestrator("run", MINIMAL, "--out", tmp_path / "out",
                                       "--set", "simulation.durration=20"), 2)
    assert line.startswith("error: --set: simulation.durration = 20: unknown key (did you mean duration?)")
    assert not (tmp_path / "out").exists()


def test_missing_scenario_exit_2(tmp_path):
    line = one_error_line(orchestrator("run", tmp_path / "none.toml", "--out", tmp_path / "out"), 2)
    assert line.endswith("none.toml: no such scenario file")


def test_bad_arguments_exit_2():
    assert orchestrator("run").returncode == 2
    assert orchestrator("walk", MINIMAL).returncode == 2


def test_fmu_failure_exit_1_with_its_log_and_the_earlier_result_kept(tmp_path):
    out = tmp_path / "out"
    before = earlier_result(out)
    line = one_error_line(orchestrator("run", MINIMAL, "--out", out, "--quiet", "--set", "road.source=file",
                                       "--set", "road.file=/no/such/road.csv"), 1)
    assert "system 'passive', seed 1" in line and "/no/such/road.csv" in line
    assert folder_bytes(out) == before, "a failed run must leave the earlier result as it was"
    assert not list(tmp_path.glob(".*partial*"))


def test_refuses_to_replace_a_folder_that_is_not_results(tmp_path):
    (tmp_path / "notes.txt").write_text("precious\n")
    line = one_error_line(orchestrator("run", MINIMAL, "--out", tmp_path), 2)
    assert "not a results folder" in line
    assert (tmp_path / "notes.txt").read_text() == "precious\n"


def test_default_out_is_results_slash_stem(tmp_path):
    # A mistake in the scenario stops before anything is touched: nothing is lost.
    stale = tmp_path / "results" / "minimal"
    before = earlier_result(stale, ["report.md"])
    one_error_line(orchestrator("run", MINIMAL, "--set", "simulation.step=-1", cwd=tmp_path), 2)
    assert folder_bytes(stale) == before
    # A valid run replaces it, in results/<scenario stem> by default.
    done = orchestrator("run", MINIMAL, "--quiet", "--set", "simulation.seeds=[1]", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (stale / "metrics.csv").exists() and (stale / "report.md").read_bytes() != before["report.md"]
