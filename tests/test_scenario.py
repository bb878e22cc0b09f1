"""Scenario loading: every user mistake is one ConfigError line naming the
file (or --set), the key path, the value and what is allowed. Nothing here
simulates."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import ROOT, fmu_path, scenario_error
from orchestrator.study import load as loader
from orchestrator.study import overrides

MINIMAL = ROOT / "tests" / "scenarios" / "minimal.toml"


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarPassive")


def variant(tmp_path: Path, old: str, new: str) -> Path:
    """minimal.toml with one piece of text replaced (which must be there)."""
    text = MINIMAL.read_text()
    assert old in text, old
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


# --------------------------------------------------------------- valid files

def test_minimal_loads():
    sc = loader.load(MINIMAL)
    assert [s.name for s in sc.systems] == ["passive", "asymmetric"]
    assert sc.simulation.samples == 20480
    passive, asym = sc.systems
    assert passive.road_parameters["length"] == pytest.approx(819.2)
    assert passive.road_parameters["ds"] == 0.05 and not passive.adjustments
    assert asym.vehicle_parameters["damper"] == 2  # enumeration item by name
    assert asym.thesis.values == {"ACC": 2.18, "DTL": 1.30, "SWS": 0.0290}
    assert "Table 3.2" in asym.thesis.source
    assert passive.build(7).components[0].parameters["seed"] == 7


@pytest.mark.parametrize("name", ["ch3", "ch3-speeds"])
def test_shipped_scenarios_load(name):
    sc = loader.load(ROOT / "scenarios" / f"{name}.toml")
    assert all(s.thesis is not None for s in sc.systems)


def test_road_spacing_is_lowered_to_make_the_record_one_period():
    sc = loader.load(MINIMAL, ["systems.passive.road.V=30"])
    passive = sc.systems[0]
    n = passive.road_parameters["length"] / passive.road_parameters["ds"]
    assert passive.road_parameters["length"] == pytest.approx(30 * 40.96)
    assert n == 2 ** round(__import__("math").log2(n)) and passive.road_parameters["ds"] <= 0.05
    assert "one period" in passive.adjustments[0]


def test_overrides_by_name_and_index():
    sc = loader.load(MINIMAL, ["systems.passive.parameters.Cs=2000", "systems[1].road.V=10",
                                 "simulation.seeds=[4, 5, 6]", "analysis.weighting=wk", "report.timeseries=false"])
    assert sc.systems[0].vehicle_parameters["Cs"] == 2000
    assert sc.systems[1].road_values["V"] == 10
    assert sc.simulation.seeds == (4, 5, 6)
    assert sc.analysis.weighting == "wk" and sc.timeseries is False
    assert sc.overrides[0] == "systems.passive.parameters.Cs=2000"


@pytest.mark.parametrize("text, expected", [
    ("a.b=20.48", 20.48), ("a.b=[1, 2]", [1, 2]), ("a.b=true", True),
    ("a.b=jacobi", "jacobi"), ("a.b=Chapter 3 run", "Chapter 3 run"), ("a.b = 7", 7),
])
def test_override_values_are_toml_else_strings(text, expected):
    assert overrides.parse_override(text) == ("a.b", expected)


# ----------------------------------------------------------------- mistakes

@pytest.mark.parametrize("old, new, starts, mentions", [
    ('title = "test', 'titel = "test', "titel = ", "did you mean title?"),
    ("duration = 40.96", "durration = 40.96", "simulation.durration = 40.96", "allowed keys: duration, warmup"),
    ("step = 0.002\n", "", "simulation.step: missing", "communication step"),
    ("duration = 40.96", 'duration = "long"', 'simulation.duration = "long"', "> 0 is required"),
    ("duration = 40.96", "duration = -1.0", "simulation.duration = -1.0", "> 0"),
    ("step = 0.002", "step = 0.0", "simulation.step = 0.0", "> 0"),
    ("warmup = 1.0", "warmup = -1.0", "simulation.warmup = -1.0", ">= 0"),
    ("step = 0.002", "step = 0.003", "simulation.duration = 40.96", "whole number of steps"),
    ("seeds = [1, 2]", "seeds = []", "simulation.seeds = []", "non-empty array"),
    ("seeds = [1, 2]", "seeds = [1, 2.5]", "simulation.seeds[1] = 2.5", "integer"),
    ("seeds = [1, 2]", "seeds = [1, 1]", "simulation.seeds = [1, 1]", "at most once"),
    ("seeds = [1, 2]", "seeds = [1, -2]", "simulation.seeds[1] = -2", "outside the declared range"),
    ('mode = "ordered"', 'mode = "gauss"', 'simulation.mode = "gauss"', '"ordered", "jacobi"'),
    ('weighting = "table2.2"', 'weighting = "iso"', 'analysis.weighting = "iso"', '"table2.2", "wk"'),
    ('ci = "batch_means"', 'ci = "bootstrap"', 'analysis.ci = "bootstrap"', '"batch_means", "seeds"'),
    ("band = [0.15, 15.0]", "band = [15.0, 0.15]", "analysis.band = [15.0, 0.15]", "low < high"),
    ("band = [0.15, 15.0]", "band = [0.15, 300.0]", "analysis.band = [0.15, 300.0]", "Nyquist frequency 250 Hz"),
    ("batches = 2", "batches = 8", "analysis.batches = 8", "two periods of the band's lower edge"),
    ("timeseries = true", 'timeseries = "yes"', 'report.timeseries = "yes"', "true or false"),
    ('vehicle = "QuarterCarPassive"', 'vehicle = "QuarterCarPasive"', 'systems[0].vehicle = "QuarterCarPasive"',
     "did you mean QuarterCarPassive"),
    ("Cs = 1500.0", "Css = 1500.0", "systems[0].parameters.Css = 1500.0", "did you mean Cs"),
    ("Cs = 1500.0", "Cs = -1.0", "systems[0].parameters.Cs = -1.0", "outside the declared range [0, 1e+06]"),
    ("Cs = 1500.0", 'Cs = "soft"', 'systems[0].parameters.Cs = "soft"', "a number is required"),
    ('damper = "asymmetric"', 'damper = "progressive"', 'systems[1].parameters.damper = "progressive"',
     "'linear' (1), 'asymmetric' (2)"),
    ("G = 5e-6", "G = 5.0", "road.G = 5.0", "outside the declared range"),
    ("V = 20.0", "V = 20.0\nseed = 3", "road.seed = 3", "set from simulation.seeds"),
    ("V = 20.0", "V = 20.0\nlength = 100.0", "road.length = 100.0", "one profile period"),
    ('wiring = "quarter_car"', 'wiring = "half_car"', 'systems[0].wiring = "half_car"', '"quarter_car"'),
    ('"car.road_height"]', '"car.road_heigth"]', "systems[1].connections = ", "did you mean road_height"),
    ('["road.front_height", "car.road_height"]', '["car.tyre_load", "car.road_height"]',
     "systems[1].connections = ", "units differ (N -> m)"),
    ('["road.front_height", "car.road_height"]', '["road.front_height", "road.distance"]',
     "systems[1].connections = ", "is not an input"),
    ('connections = [[', 'wiring = "quarter_car"\nconnections = [[', "systems[1].connections = ", "not both"),
    ('connections = [["road.front_height", "car.road_height"], ', 'connections = [["road.front_height"], ',
     "systems[1].connections = ", "pairs is required"),
    ('name = "asymmetric"', 'name = "passive"', 'systems[1].name = "passive"', "at most once"),
    ('name = "asymmetric"', 'name = "a/b"', 'systems[1].name = "a/b"', "letters, digits"),
    ('name = "asymmetric"\n', "", "systems[1].name: missing", "a name"),
    ('source = "Table 3.2 (linearised)"', 'sauce = "x"', "systems[0].thesis.sauce", "did you mean source"),
    ('thesis = "table3.2.actual"', 'thesis = "table3.2.real"', 'systems[1].thesis = "table3.2.real"',
     "entries: table3.2.linearised"),
    ("DTL = 1.29, ", "DTL = -1.29, ", "systems[0].thesis.DTL = -1.29", "> 0"),
    ("[[systems]]", "[[system]]", "system = ", "did you mean systems"),
])
def test_mistake_in_file(tmp_path, old, new, starts, mentions):
    path = variant(tmp_path, old, new)
    message = scenario_error(path)
    assert message.startswith(f"{path}: {starts}"), message
    assert mentions in message, message


def test_seeds_interval_needs_two_seeds(tmp_path):
    message = scenario_error(variant(tmp_path, "seeds = [1, 2]", "seeds = [1]"), ["analysis.ci=seeds"])
    assert message.startswith('--set: analysis.ci = "seeds"') and "at least two" in message


def test_not_toml(tmp_path):
    path = variant(tmp_path, "duration = 40.96", "duration = ")
    assert scenario_error(path).startswith(f"{path}: not valid TOML: ")


def test_missing_file(tmp_path):
    assert scenario_error(tmp_path / "nope.toml") == f"{tmp_path / 'nope.toml'}: no such scenario file"


@pytest.mark.parametrize("override, starts, mentions", [
    ("simulation.durration=20", "--set: simulation.durration = 20", "allowed keys: duration, warmup, step"),
    ("systems.pasive.parameters.Cs=1", "--set: systems.pasive = 1", "did you mean passive"),
    ("systems[5].name=x", "--set: systems.5", "systems: passive, asymmetric"),
    ("systems.passive.colour=red", '--set: systems[0].colour = "red"', "allowed keys: name, vehicle"),
    ("simulation.seeds.first=1", "--set: simulation.seeds.first = 1", "is a value, not a table"),
    ("systems.asymmetric.thesis.ACC=2", "--set: systems[1].thesis.ACC = 2", "not a table"),
    ("duration", "--set duration: expected key.path=value", ""),
    ("simulation.duration=-5", "--set: simulation.duration = -5", "> 0"),
    ("systems.passive.parameters.Css=2", "--set: systems[0].parameters.Css = 2", "did you mean Cs"),
])
def test_mistake_in_override(override, starts, mentions):
    message = scenario_error(MINIMAL, [override])
    assert message.startswith(starts), message
    assert mentions in message, message
