"""SSP 1.0 export and import (orchestrator.ssp: export, load, run): archives valid against the
XSDs fmpy ships, a round trip scenario -> SSP -> orchestrator with identical
results, and a one-line refusal of every malformed or unsupported SSP."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from lxml import etree

from orchestrator.ssp import load as ssp_load
from orchestrator.errors import ConfigError
from orchestrator.fmi.master import simulate
from orchestrator.ssp.export import export_scenario, export_ssp
from orchestrator.ssp.load import default_experiment, load_ssp
from orchestrator.ssp.names import identifiers
from orchestrator.ssp.run import real_outputs, run_ssp
from orchestrator.ssp.schema import SSD_NAME, Experiment, validate
from orchestrator.fmi.system import Component, Connection, System
from orchestrator.study import load as loader

from conftest import ROOT, fmu_path

CH3 = ROOT / "scenarios" / "ch3.toml"
COND_B = ROOT / "scenarios" / "condB.toml"
STOP, STEP = 0.5, 0.001


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    """Unpack archives into a folder of the test session's, not the user's cache."""
    folder = tmp_path_factory.getbasetemp() / "ssp-cache"
    monkeypatch.setattr(ssp_load, "cache_dir", lambda: folder)


@pytest.fixture(scope="module")
def cond_b():
    return {spec.name: spec for spec in loader.load(COND_B).systems}


@pytest.fixture
def semi_active(cond_b, tmp_path) -> tuple[System, Path]:
    """condB's Karnopp system and its archive."""
    system = cond_b["switchable-1"].build(seed=2)
    return system, export_ssp(system, tmp_path / "semi.ssp", stop_time=STOP, step=STEP, mode="ordered", name="semi")


@pytest.fixture
def folder(semi_active, tmp_path) -> Path:
    """The Karnopp archive unpacked, to be edited into malformed variants."""
    out = tmp_path / "unpacked"
    with zipfile.ZipFile(semi_active[1]) as archive:
        archive.extractall(out)
    return out


def edited(folder: Path, old: str, new: str, member: str = SSD_NAME) -> Path:
    """`folder` with one text replacement in one of its files (which must occur)."""
    file = folder / member
    text = file.read_text(encoding="utf-8")
    assert old in text, old
    file.write_text(text.replace(old, new, 1), encoding="utf-8")
    return folder


def refusal(path) -> str:
    with pytest.raises(ConfigError) as caught:
        load_ssp(path)
    message = str(caught.value)
    assert "\n" not in message
    return message


# --------------------------------------------------------------------- export

def test_export_is_valid_ssp_1_0_with_the_fmus_and_a_parameter_set(semi_active):
    system, archive = semi_active
    with zipfile.ZipFile(archive) as z:
        names = z.namelist()
        assert names[0] == SSD_NAME
        assert sorted(names[1:]) == sorted(["resources/Road.fmu", "resources/QuarterCarSemiActive.fmu",
                                            "resources/Karnopp.fmu", "resources/road.ssv", "resources/car.ssv",
                                            "resources/ctrl.ssv"])
        for comp in system.components:
            assert z.read(f"resources/{Path(comp.fmu).name}") == Path(comp.fmu).read_bytes()
        ssd = etree.fromstring(z.read(SSD_NAME))
        assert validate(ssd, "ssd") == []
        for member in names:
            if member.endswith(".ssv"):
                ssv = etree.fromstring(z.read(member))
                assert validate(ssv, "ssv") == []
                assert ssv.get("name") == "parameters"
    # the literal prefixes ecos needs
    assert ssd.prefix == "ssd" and ssd.nsmap["ssc"].endswith("SystemStructureCommon")


def test_the_schema_check_sees_a_mistake(semi_active):
    with zipfile.ZipFile(semi_active[1]) as z:
        ssd = etree.fromstring(z.read(SSD_NAME))
    ssd.find(".//{*}Connection").set("startConector", "x")
    errors = validate(ssd, "ssd")
    assert errors and "startConector" in errors[0]


def test_same_system_gives_the_same_archive_bytes(semi_active, tmp_path):
    system, archive = semi_active
    again = export_ssp(system, tmp_path / "again.ssp", stop_time=STOP, step=STEP, mode="ordered", name="semi")
    assert again.read_bytes() == archive.read_bytes()


def test_export_refuses_a_bad_name_and_leaves_nothing(cond_b, tmp_path):
    system = cond_b["passive"].build(seed=1)
    with pytest.raises(ConfigError, match=r"must end in \.ssp"):
        export_ssp(system, tmp_path / "out.zip")
    broken = System(system.components, [Connection("road.front_height", "car.no_such_input")])
    with pytest.raises(ConfigError, match="no_such_input"):
        export_ssp(broken, tmp_path / "out.ssp")
    assert list(tmp_path.iterdir()) == []


def test_export_replaces_an_archive_whole(cond_b, tmp_path):
    target = tmp_path / "system.ssp"
    target.write_bytes(b"old")
    export_ssp(cond_b["passive"].build(seed=1), target)
    assert zipfile.is_zipfile(target)
    assert [p.name for p in tmp_path.iterdir()] == ["system.ssp"]


# ---------------------------------------------------------------- round trip

@pytest.mark.parametrize("path, name", [(CH3, "passive-asymmetric"), (COND_B, "switchable-1"), (COND_B, "active"),
                                        (COND_B, "adaptive")])
def test_round_trip_scenario_ssp_orchestrator_gives_identical_results(path, name, tmp_path):
    spec = next(s for s in loader.load(path).systems if s.name == name)
    system = spec.build(seed=4)
    archive = export_scenario(path, tmp_path / f"{name}.ssp", system_name=name, seed=4)
    loaded = load_ssp(archive)
    assert [(c.name, c.parameters) for c in loaded.components] == [(c.name, c.parameters) for c in system.components]
    assert loaded.connections == system.connections
    record = real_outputs(system)
    for mode in ("ordered", "jacobi"):
        pd.testing.assert_frame_equal(simulate(loaded, STOP, STEP, record, mode=mode),
                                      simulate(system, STOP, STEP, record, mode=mode), check_exact=True)


def test_default_experiment_is_the_recorded_interval_with_the_warm_up_in_our_annotation(tmp_path):
    archive = export_scenario(COND_B, tmp_path / "b.ssp", system_name="passive")
    sim = loader.load(COND_B).simulation
    assert sim.warmup > 0
    assert default_experiment(archive) == Experiment(sim.warmup, sim.warmup + sim.duration, sim.step, sim.mode,
                                                     sim.warmup)


def test_an_enumeration_parameter_is_written_as_an_integer_under_its_alias_and_read_back_by_name(tmp_path):
    archive = export_scenario(CH3, tmp_path / "a.ssp", system_name="passive-asymmetric")
    with zipfile.ZipFile(archive) as z:
        text = z.read("resources/car.ssv").decode()
    assert '<ssv:Parameter name="damper_code">\n      <ssv:Integer value="2"/>' in text
    assert "Enumeration" not in text
    assert load_ssp(archive).component("car").parameters["damper"] == 2


def test_an_enumeration_output_is_a_connector_of_its_integer_alias(cond_b, tmp_path):
    system = cond_b["adaptive"].build(seed=1)
    archive = export_ssp(system, tmp_path / "adaptive.ssp", step=STEP)
    with zipfile.ZipFile(archive) as z:
        ssd = etree.fromstring(z.read(SSD_NAME))
    ctrl = ssd.find(".//ssd:Component[@name='ctrl']", {"ssd": ssd.nsmap["ssd"]})
    connectors = {c.get("name"): etree.QName(c[0]).localname for c in ctrl.iterfind("{*}Connectors/{*}Connector")}
    assert connectors["setting_code"] == "Integer" and "setting" not in connectors
    assert not ssd.xpath("//*[local-name()='Enumeration']")  # libcosim stops at any ssc:Enumeration


def test_an_integer_may_give_an_enumeration_by_its_own_name(folder):
    (folder / "resources" / "road.ssv").write_text(
        (folder / "resources" / "road.ssv").read_text(encoding="utf-8").replace(
            "</ssv:Parameters>", '<ssv:Parameter name="iso_class"><ssv:Integer value="4"/></ssv:Parameter>'
                                 "</ssv:Parameters>"), encoding="utf-8")
    assert load_ssp(folder).component("road").parameters["iso_class"] == 4


def test_names_that_are_not_identifiers_are_mapped_and_read_back(cond_b, tmp_path):
    built = cond_b["switchable-1"].build(seed=2)
    # the master takes Python identifiers; OMSimulator and others only ASCII ones starting with a letter
    renamed = {"road": "_road", "car": "car", "ctrl": "régulateur"}

    def qualified(name):
        comp, variable = name.split(".", 1)
        return f"{renamed[comp]}.{variable}"

    system = System([Component(renamed[c.name], c.fmu, c.parameters) for c in built.components],
                    [Connection(qualified(c.source), qualified(c.target), c.factor, c.offset)
                     for c in built.connections])
    archive = export_ssp(system, tmp_path / "names.ssp", step=STEP, name="switchable-1")
    with zipfile.ZipFile(archive) as z:
        ssd = etree.fromstring(z.read(SSD_NAME))
    assert validate(ssd, "ssd") == []
    given = [e.get("name") for e in ssd.iterfind(".//{*}Component")]
    assert given == ["x_road", "car", "r_gulateur"]
    assert [e.get("description") for e in ssd.iterfind(".//{*}Component")] == ["_road", None, "régulateur"]
    assert ssd.get("name") == ssd.find("{*}System").get("name") == "switchable_1"
    assert ssd.find("{*}System").get("description") == "switchable-1"
    loaded = load_ssp(archive)
    assert [c.name for c in loaded.components] == ["_road", "car", "régulateur"]
    assert loaded.connections == system.connections
    record = ["car.body_acceleration", "régulateur.damping_demand"]
    pd.testing.assert_frame_equal(simulate(loaded, 0.05, STEP, record), simulate(system, 0.05, STEP, record),
                                  check_exact=True)
    # run-ssp's results keep the scenario's names
    written = pd.read_csv(run_ssp(archive, tmp_path / "names.csv", stop_time=0.05))
    assert "régulateur.damping_demand" in written.columns and "_road.front_height" in written.columns


def test_identifiers_are_deterministic_and_distinct():
    assert identifiers(["a-1", "a_1", "b", "a.1", "", "9"]) == {"a-1": "a_1_2", "a_1": "a_1", "b": "b",
                                                               "a.1": "a_1_3", "": "x", "9": "x9"}


def test_the_master_is_given_to_omsimulator_and_libcosim(semi_active):
    with zipfile.ZipFile(semi_active[1]) as z:
        ssd = etree.fromstring(z.read(SSD_NAME))
    ns = {"ssd": ssd.nsmap["ssd"], "ssc": ssd.nsmap["ssc"], "oms": ssd.nsmap["oms"], "osp": ssd.nsmap["osp"]}
    # OMSimulator reads the first ssc:Annotation of the System only
    first = ssd.find("ssd:System/ssd:Annotations/ssc:Annotation", ns)
    assert first.get("type") == "org.openmodelica"
    master = first.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", ns)
    assert master.get("description") == "oms-ma" and float(master.get("stepSize")) == STEP
    algorithm = ssd.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
                         "/osp:Algorithm", ns)
    assert float(algorithm.find("osp:FixedStepAlgorithm", ns).get("baseStepSize")) == STEP
    assert not algorithm.attrib and not dict(algorithm.nsmap.items() - ssd.nsmap.items())  # see export._ssd


def test_run_ssp_records_after_the_warm_up(cond_b, tmp_path):
    system = cond_b["passive"].build(seed=1)
    archive = export_ssp(system, tmp_path / "w.ssp", start_time=0.05, stop_time=0.1, step=STEP, warm_up=0.05)
    written = pd.read_csv(run_ssp(archive, tmp_path / "w.csv", record=["car.body_acceleration"]))
    expected = simulate(system, 0.1, STEP, ["car.body_acceleration"], record_from=0.05)
    assert written["time"].iloc[0] == pytest.approx(0.05)
    np.testing.assert_array_equal(written.to_numpy(), expected.to_numpy())
    with pytest.raises(ConfigError, match=r"--stop-time 0.05: the record of .* starts at its startTime 0.05"):
        run_ssp(archive, tmp_path / "x.csv", stop_time=0.05)


def test_a_folder_loads_as_the_archive_does(semi_active, folder):
    from_archive, from_folder = load_ssp(semi_active[1]), load_ssp(folder)
    assert from_folder.connections == from_archive.connections
    assert [c.parameters for c in from_folder.components] == [c.parameters for c in from_archive.components]
    assert all(Path(c.fmu).parent == folder.resolve() / "resources" for c in from_folder.components)


def test_an_archive_is_unpacked_once_into_the_cache_and_outlives_the_file(semi_active, tmp_path):
    system, archive = semi_active
    first = load_ssp(archive)
    copy = tmp_path / "copy.ssp"
    shutil.copy(archive, copy)
    archive.unlink()
    second = load_ssp(copy)
    assert [c.fmu for c in second.components] == [c.fmu for c in first.components]
    assert all(Path(c.fmu).is_file() and Path(c.fmu).is_relative_to(ssp_load.cache_dir()) for c in first.components)
    assert not [p for p in ssp_load.cache_dir().iterdir() if p.name.startswith(".")]  # no half-unpacked folder left
    simulate(first, 0.02, STEP, ["car.body_acceleration"])


def test_inline_parameter_values_are_read(semi_active, folder):
    ssv = (folder / "resources" / "car.ssv").read_text(encoding="utf-8").split("?>", 1)[1]
    inline = f"<ssd:ParameterBinding><ssd:ParameterValues>{ssv}</ssd:ParameterValues></ssd:ParameterBinding>"
    edited(folder, '<ssd:ParameterBinding source="resources/car.ssv"/>', inline)
    (folder / "resources" / "car.ssv").unlink()
    assert load_ssp(folder).component("car").parameters == semi_active[0].component("car").parameters


def test_later_bindings_override_earlier_ones_and_an_integer_may_give_a_real(folder):
    (folder / "resources" / "more.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
        'name="more"><ssv:Parameters><ssv:Parameter name="Ks"><ssv:Integer value="25000"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>', encoding="utf-8")
    edited(folder, '<ssd:ParameterBinding source="resources/car.ssv"/>',
           '<ssd:ParameterBinding source="resources/car.ssv"/><ssd:ParameterBinding source="resources/more.ssv"/>')
    assert load_ssp(folder).component("car").parameters["Ks"] == 25000.0


def test_an_identity_linear_transformation_is_accepted(folder):
    edited(folder, 'endConnector="road_height"/>',
           'endConnector="road_height"><ssc:LinearTransformation factor="1" offset="0"/></ssd:Connection>')
    assert Connection("road.front_height", "car.road_height") in load_ssp(folder).connections


def test_a_linear_transformation_is_read_and_written_back(folder, tmp_path):
    edited(folder, 'endConnector="road_height"/>',
           'endConnector="road_height"><ssc:LinearTransformation factor="2" offset="0.1"/></ssd:Connection>')
    system = load_ssp(folder)
    assert Connection("road.front_height", "car.road_height", 2.0, 0.1) in system.connections
    again = load_ssp(export_ssp(system, tmp_path / "again.ssp"))
    assert again.connections == system.connections


def test_other_imports_keep_their_own_prefixes(folder):
    text = (folder / SSD_NAME).read_text(encoding="utf-8")
    (folder / SSD_NAME).write_text(text.replace("ssd:", "d:").replace("xmlns:ssd=", "xmlns:d="), encoding="utf-8")
    assert len(load_ssp(folder).components) == 3


def test_run_ssp_writes_the_masters_results(semi_active, tmp_path):
    system, archive = semi_active
    out = run_ssp(archive, tmp_path / "out" / "result.csv", stop_time=0.05,
                          record=["car.body_acceleration", "ctrl.damping_demand"])
    written = pd.read_csv(out)
    expected = simulate(system, 0.05, STEP, ["car.body_acceleration", "ctrl.damping_demand"])
    np.testing.assert_array_equal(written.to_numpy(), expected.to_numpy())


def test_run_ssp_needs_a_stop_time(cond_b, tmp_path):
    archive = export_ssp(cond_b["passive"].build(seed=1), tmp_path / "p.ssp", step=STEP)
    with pytest.raises(ConfigError, match="no stopTime; give --stop-time"):
        run_ssp(archive, tmp_path / "r.csv")
    assert not (tmp_path / "r.csv").exists()


# ------------------------------------------------------------ export command

def test_export_scenario_needs_a_system_name_when_there_are_several(tmp_path):
    with pytest.raises(ConfigError, match="has 2 systems; choose one with --system: passive, passive-asymmetric"):
        export_scenario(CH3, tmp_path / "x.ssp")
    with pytest.raises(ConfigError, match="--system pasive: .* no such system .did you mean passive"):
        export_scenario(CH3, tmp_path / "x.ssp", system_name="pasive")
    with pytest.raises(ConfigError, match=r"--seed -1: .*seed"):
        export_scenario(CH3, tmp_path / "x.ssp", system_name="passive", seed=-1)
    assert list(tmp_path.iterdir()) == []


def test_export_scenario_takes_the_seed_and_overrides(tmp_path):
    archive = export_scenario(CH3, tmp_path / "x.ssp", system_name="passive", seed=7,
                             overrides=["systems.passive.parameters.Cs=2000"])
    loaded = load_ssp(archive)
    assert loaded.component("road").parameters["seed"] == 7
    assert loaded.component("car").parameters["Cs"] == 2000.0


# ------------------------------------------------------------------ refusals

def test_a_missing_connector_is_refused(folder):
    edited(folder, '<ssd:Connector name="road_height" kind="input">\n            <ssc:Real unit="m"/>\n'
                   '          </ssd:Connector>', "")
    message = refusal(folder)
    assert "SystemStructure.ssd line" in message
    assert 'endConnector = "road_height": component \'car\' declares no such connector' in message


def test_a_connection_to_an_unknown_connector_name_is_refused(folder):
    edited(folder, 'endConnector="road_height"', 'endConnector="road_heigth"')
    assert "no such connector (did you mean road_height" in refusal(folder)


def test_a_connector_the_fmu_does_not_have_is_refused(folder):
    edited(folder, 'name="road_height" kind="input"', 'name="road_heigth" kind="input"')
    assert "QuarterCarSemiActive has no variable 'road_heigth' (did you mean road_height" in refusal(folder)


def test_a_connector_of_the_wrong_kind_is_refused(folder):
    edited(folder, 'name="road_height" kind="input"', 'name="road_height" kind="output"')
    assert 'kind = "output" but QuarterCarSemiActive.road_height has causality input' in refusal(folder)


def test_an_unknown_fmu_is_refused(folder):
    edited(folder, 'source="resources/Karnopp.fmu"', 'source="resources/Karnop.fmu"')
    message = refusal(folder)
    assert '<ssd:Component name="ctrl" source="resources/Karnop.fmu">' in message
    assert "no such file in the SSP (did you mean resources/Karnopp.fmu" in message


def test_a_file_that_is_not_an_fmu_is_refused(folder):
    (folder / "resources" / "Karnopp.fmu").write_bytes(b"not a zip")
    assert "Karnopp.fmu is not a readable FMU" in refusal(folder)


def test_a_source_outside_the_ssp_or_with_a_scheme_is_refused(folder):
    edited(folder, 'source="resources/Karnopp.fmu"', f'source="../../{fmu_path("Karnopp").name}"')
    assert "points outside the SSP" in refusal(folder)
    edited(folder, f'source="../../{fmu_path("Karnopp").name}"', 'source="https://example.org/Karnopp.fmu"')
    assert "only a relative path to a file inside the SSP is supported" in refusal(folder)


def test_bad_xml_is_refused(folder):
    edited(folder, "</ssd:Connections>", "</ssd:Connection>")
    message = refusal(folder)
    assert message.startswith(f"{folder / SSD_NAME}: not well-formed XML: ")


def test_xml_the_schema_refuses_is_refused(folder):
    edited(folder, 'startConnector="front_height"', 'startConector="front_height"')
    message = refusal(folder)
    assert "SystemStructure.ssd line" in message and "startConector" in message
    assert message.endswith("(not valid against the SSP 1.0 schema)")


def test_an_other_version_is_refused(folder):
    edited(folder, 'version="1.0" name="semi"', 'version="2.0" name="semi"')
    assert "version = '2.0': only SSP version 1.0 is supported" in refusal(folder)


def test_a_bad_parameter_set_is_refused(folder):
    edited(folder, 'name="Ks"', 'name="Kss"', "resources/car.ssv")
    message = refusal(folder)
    assert "resources/car.ssv line" in message
    assert "QuarterCarSemiActive has no parameter 'Kss' (did you mean Ks" in message


def test_a_parameter_outside_its_bounds_is_refused(folder):
    edited(folder, '<ssv:Real value="22000.0"/>', '<ssv:Real value="-1.0"/>', "resources/car.ssv")
    assert "QuarterCarSemiActive.Ks = -1.0 is outside the declared range" in refusal(folder)


def test_a_parameter_of_the_wrong_type_or_unit_is_refused(folder):
    edited(folder, '<ssv:Real value="22000.0"/>', '<ssv:Boolean value="true"/>', "resources/car.ssv")
    assert "ssv:Boolean value = 'true' but QuarterCarSemiActive.Ks is Real" in refusal(folder)
    edited(folder, '<ssv:Boolean value="true"/>', '<ssv:Real value="22.0" unit="kN/m"/>', "resources/car.ssv")
    assert 'unit = "kN/m" but QuarterCarSemiActive.Ks is in "N/m" (unit conversion is not supported)' in refusal(folder)


def test_archive_errors_name_the_member(semi_active, tmp_path):
    with zipfile.ZipFile(semi_active[1]) as src, zipfile.ZipFile(tmp_path / "bad.ssp", "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            dst.writestr(info, data.replace(b'name="Ks"', b'name="Kx"') if info.filename.endswith("car.ssv") else data)
    assert refusal(tmp_path / "bad.ssp").startswith(f"{tmp_path / 'bad.ssp'}!resources/car.ssv line ")


def test_not_an_archive_or_no_ssd_is_refused(tmp_path):
    (tmp_path / "junk.ssp").write_bytes(b"junk")
    assert "not an SSP archive (an SSP is a zip file)" in refusal(tmp_path / "junk.ssp")
    with zipfile.ZipFile(tmp_path / "empty.ssp", "w") as z:
        z.writestr("readme.txt", "nothing")
    assert f"has no {SSD_NAME} at its top level" in refusal(tmp_path / "empty.ssp")
    assert "no such SSP archive or folder" in refusal(tmp_path / "missing.ssp")


@pytest.mark.parametrize("old, new, named", [
    ('endConnector="road_height"/>',
     'endConnector="road_height"><ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
     '</ssc:BooleanMappingTransformation></ssd:Connection>',
     "ssc:BooleanMappingTransformation is not supported"),
    ('<ssd:ParameterBinding source="resources/car.ssv"/>',
     '<ssd:ParameterBinding source="resources/car.ssv"><ssd:ParameterMapping source="m.ssm"/></ssd:ParameterBinding>',
     "ssd:ParameterMapping is not supported"),
    ('<ssd:ParameterBinding source="resources/car.ssv"/>',
     '<ssd:ParameterBinding source="resources/car.ssv" prefix="car."/>', 'prefix = "car.": name prefixes'),
    ('implementation="CoSimulation">\n        <ssd:Connectors>\n          <ssd:Connector name="wheel_velocity"',
     'implementation="ModelExchange">\n        <ssd:Connectors>\n          <ssd:Connector name="wheel_velocity"',
     'implementation = "ModelExchange": only Co-Simulation is supported'),
    ("</ssd:Elements>", '<ssd:System name="inner"/></ssd:Elements>', "nested systems are not supported"),
    ("</ssd:Connections>", "</ssd:Connections><ssd:SignalDictionaries><ssd:SignalDictionary name=\"d\"/>"
                           "</ssd:SignalDictionaries>", "signal dictionaries are not supported"),
    ('startElement="road" startConnector="front_height" ', 'startConnector="front_height" ',
     "no startElement: connections to the system's own connectors are not supported"),
])
def test_unsupported_features_are_refused_by_name(folder, old, new, named):
    edited(folder, old, new)
    assert named in refusal(folder)


def test_comments_are_ignored(folder):
    edited(folder, '<ssv:Real value="22000.0"/>', '<!-- N/m --><ssv:Real value="22000.0"/>', "resources/car.ssv")
    edited(folder, 'endConnector="road_height"/>', 'endConnector="road_height"><!-- m --></ssd:Connection>')
    edited(folder, '<ssc:Real unit="m"/>', '<!-- m --><ssc:Real unit="m"/>')
    assert load_ssp(folder).component("car").parameters["Ks"] == 22000.0


def test_cli_exports_a_scenario_system_and_runs_it_back(tmp_path):
    import subprocess
    import sys
    root = Path(__file__).resolve().parent.parent
    archive, result = tmp_path / "sw1.ssp", tmp_path / "sw1.csv"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], capture_output=True, text=True,
                              cwd=root)

    done = cli("export-ssp", root / "scenarios" / "condB.toml", archive, "--system", "switchable-1",
               "--set", "simulation.warmup=0.1")
    assert done.returncode == 0, done.stderr
    done = cli("run-ssp", archive, "--out", result, "--stop-time", "0.5", "--record", "car.body_acceleration")
    assert done.returncode == 0, done.stderr
    expected = simulate(load_ssp(archive), 0.5, 1e-3, ["car.body_acceleration"], record_from=0.1)
    np.testing.assert_allclose(pd.read_csv(result)["car.body_acceleration"], expected["car.body_acceleration"],
                               rtol=1e-12, atol=1e-12)
    several = cli("export-ssp", root / "scenarios" / "condB.toml", archive)
    assert several.returncode == 2 and several.stderr.count("\n") == 1 and "choose one with --system" in several.stderr


def test_several_unconnected_inputs_stay_valid_ssp_and_are_read_back(tmp_path):
    # an ssc:Annotation holds one element: the inputs are listed inside one
    system = System([Component("car", fmu_path("QuarterCarPassive"))],
                    unconnected=frozenset({"car.road_height", "car.road_velocity"}))
    archive = export_ssp(system, tmp_path / "car.ssp")
    assert load_ssp(archive).unconnected == {"car.road_height", "car.road_velocity"}


def test_a_scenario_sets_an_enumeration_by_its_own_name_not_its_integer_alias():
    from conftest import scenario_error
    message = scenario_error(CH3, ["systems.passive-asymmetric.parameters.damper_code=1"])
    assert "damper_code is the Integer alias of damper for tools without enumerations" in message
    assert "set systems[1].parameters.damper (by item name or number) instead" in message
    spec = next(s for s in loader.load(CH3).systems if s.name == "passive-asymmetric")
    assert spec.build(1).component("car").parameters["damper"] == 2  # damper = "asymmetric" as before


def test_a_names_annotation_without_both_names_or_giving_one_name_twice_is_refused(folder):
    names = ('<ssc:Annotation type="suspension-cosim.names"><sc:Names>{}</sc:Names></ssc:Annotation>'
             "</ssd:Annotations>\n  </ssd:System>")
    edited(folder, "</ssd:Annotations>\n  </ssd:System>", names.format('<sc:Name element="car"/>'))
    assert "needs the attributes element (the SSD's name) and name (the original)" in refusal(folder)
    edited(folder, '<sc:Name element="car"/>', '<sc:Name element="car" name="road"/>')
    assert "component name 'road' is used twice (annotation suspension-cosim.names)" in refusal(folder)
