"""Faults in the inputs (issue 17, items 5-8): damaged FMUs, unconnected inputs,
hostile or edited SSP archives and a planted native core each get one line on
stderr naming the file and the defect, with exit status 2 (no traceback, no
bare signal)."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import stat
import subprocess
import zipfile

import pytest

from conftest import ROOT, fmu_path
from fault_checks import one_error_line, orchestrator

# the minimal test scenario's road, simulation and analysis, with one system of our own
SCENARIO = (ROOT / "tests" / "scenarios" / "minimal.toml").read_text().split("[[systems]]")[0] + """
[[systems]]
name = "passive"
vehicle = "{vehicle}"
{wiring}
"""


def cli_tree(tmp_path, damage=None, wiring='wiring = "quarter_car"'):
    """A copy of the package beside an fmus/ folder whose QuarterCarPassive.fmu is
    damaged by damage(path), and a scenario using it: the CLI run as a user would."""
    shutil.copytree(ROOT / "orchestrator", tmp_path / "orchestrator",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "fmus").mkdir()
    for name in ("Road", "QuarterCarPassive"):
        shutil.copy(fmu_path(name), tmp_path / "fmus")
    if damage is not None:
        damage(tmp_path / "fmus" / "QuarterCarPassive.fmu")
    (tmp_path / "s.toml").write_text(SCENARIO.format(vehicle="QuarterCarPassive", wiring=wiring))
    return tmp_path


def run_cli(tree, *args):
    return orchestrator(*args, cwd=tree, clean_env=True)


def rewrite(fmu, md=None, drop=(), binary=None):
    """Rewrite the FMU with md(text) for its modelDescription.xml, binary(bytes) for its .so,
    the entries `drop` left out."""
    with zipfile.ZipFile(fmu) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist()]
    with zipfile.ZipFile(fmu, "w") as z:
        for info, data in entries:
            if info.filename in drop:
                continue
            if md is not None and info.filename == "modelDescription.xml":
                data = md(data.decode()).encode()
            if binary is not None and info.filename.endswith(".so"):
                data = binary(data)
            z.writestr(info, data)


def _truncate_file(fmu):
    fmu.write_bytes(fmu.read_bytes()[:4000])


DAMAGES = {
    # id: (damage, what the line says)
    "truncated zip": (_truncate_file, "is damaged: BadZipFile"),
    "no modelDescription.xml": (lambda f: rewrite(f, drop=("modelDescription.xml",)),
                                "no item named 'modelDescription.xml'"),
    "malformed modelDescription.xml": (lambda f: rewrite(f, md=lambda s: s[:len(s) // 2]), "XMLSyntaxError"),
    "a variable with no valueReference": (
        lambda f: rewrite(f, md=lambda s: re.sub(r' valueReference="\d+"', "", s, count=1)),
        "'valueReference' is required"),
    "no guid": (lambda f: rewrite(f, md=lambda s: re.sub(r' guid="[^"]*"', "", s, count=1)), "'guid' is required"),
    "no binary for this platform": (lambda f: rewrite(f, drop=("binaries/linux64/QuarterCarPassive.so",)),
                                    "no binary for this platform"),
    "truncated shared library": (lambda f: rewrite(f, binary=lambda b: b[:len(b) // 3]),
                                 "its binary crashed when loaded (SIGBUS)"),
}


@pytest.mark.parametrize("jobs", ["1", "2"])
@pytest.mark.parametrize("case", DAMAGES)
def test_damaged_fmu_is_one_line_naming_it(tmp_path, case, jobs):
    damage, expect = DAMAGES[case]
    tree = cli_tree(tmp_path, damage)
    line = one_error_line(run_cli(tree, "run", "s.toml", "--out", "out", "--quiet", "--jobs", jobs))
    assert "QuarterCarPassive.fmu" in line and expect in line, line
    assert not (tree / "out").exists()


def test_sound_fmus_are_checked_once_per_content(tmp_path, monkeypatch):
    from orchestrator.fmi import loadable
    from orchestrator.fmi.system import model_description
    forks = []
    real_fork = loadable.os.fork
    monkeypatch.setattr(loadable, "_verdicts", {})
    monkeypatch.setattr(loadable.os, "fork", lambda: forks.append(1) or real_fork())
    copies = [tmp_path / f"Road{k}.fmu" for k in range(3)]
    for copy in copies:
        shutil.copy(fmu_path("Road"), copy)
        model_description(copy)
    assert len(forks) == 1


ONE_WIRE = 'connections = [["road.front_height", "car.road_height"]]'
UNCONNECTED = {
    # id: (the system's wiring keys, status, what the line says)
    "no connections": ("connections = []", 2, "inputs fed by no connection: car.road_height, car.road_velocity"),
    "road velocity not wired": (ONE_WIRE, 2, "inputs fed by no connection: car.road_velocity;"),
    "listed name is not an input": (ONE_WIRE + '\nunconnected = ["car.body_acceleration"]', 2,
                                    "'car.body_acceleration' is listed as unconnected but is not an input"),
    "listed input is connected": (ONE_WIRE + '\nunconnected = ["car.road_height", "car.road_velocity"]', 2,
                                  "'car.road_height' is listed as unconnected but road.front_height feeds it"),
    "listed name is unknown": (ONE_WIRE + '\nunconnected = ["car.nothing"]', 2, "has no variable 'nothing'"),
    "not a list": (ONE_WIRE + '\nunconnected = "car.road_velocity"', 2, "systems[0].unconnected = \"car.road_velocity\": an array of strings is required"),
}


@pytest.mark.parametrize("case", UNCONNECTED)
def test_unconnected_input_is_refused(tmp_path, case):
    wiring, status, expect = UNCONNECTED[case]
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(vehicle="QuarterCarPassive", wiring=wiring))
    proc = orchestrator("run", path, "--out", tmp_path / "out", "--quiet")
    assert expect in one_error_line(proc, status)


def test_listed_unconnected_input_is_left_at_its_start_value(tmp_path):
    from orchestrator.study.load import load
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(vehicle="QuarterCarPassive", wiring=ONE_WIRE + '\nunconnected = ["car.road_velocity"]'))
    system = load(path).systems[0]
    assert system.unconnected == {"car.road_velocity"}
    assert system.build(1).unconnected == {"car.road_velocity"}


def test_an_exported_system_keeps_its_unconnected_inputs(tmp_path):
    from orchestrator.fmi.system import Component, Connection, System
    from orchestrator.ssp.export import export_ssp
    from orchestrator.ssp.load import load_ssp
    system = System([Component("road", fmu_path("Road")), Component("car", fmu_path("QuarterCarPassive"))],
                    [Connection("road.front_height", "car.road_height")], unconnected=frozenset({"car.road_velocity"}))
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(export_ssp(system, tmp_path / "s.ssp")) as z:
        z.extractall(folder)
    assert load_ssp(folder).unconnected == {"car.road_velocity"}
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(re.sub(r"<ssd:Annotations>.*?</ssd:Annotations>", "", ssd.read_text(), flags=re.S))
    with pytest.raises(Exception, match="inputs fed by no connection: car.road_velocity"):
        load_ssp(folder)


def exported(tmp_path, name="road.ssp", seed=1):
    """A small SSP archive of one Road component."""
    from orchestrator.fmi.system import Component, System
    from orchestrator.ssp.export import export_ssp
    return export_ssp(System([Component("road", fmu_path("Road"), {"seed": seed})]), tmp_path / name,
                      stop_time=1.0, step=0.01)


def test_a_zip_bomb_is_refused_before_it_is_unpacked(tmp_path):
    bomb = tmp_path / "bomb.ssp"
    shutil.copy(exported(tmp_path), bomb)
    with zipfile.ZipFile(bomb, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("resources/zeros.bin", bytes(64 << 20))  # 64 MiB in about 64 kB
    cache = tmp_path / "cache"
    proc = orchestrator("run-ssp", bomb, "--out", tmp_path / "r.csv", clean_env=True,
                        env={"XDG_CACHE_HOME": str(cache), "HOME": str(tmp_path)})
    line = one_error_line(proc)
    assert "bomb.ssp: entry 'resources/zeros.bin' unpacks" in line and "a zip bomb" in line, line
    assert sum(p.stat().st_size for p in cache.rglob("*") if p.is_file()) < 1 << 20


def test_too_many_entries_or_bytes_are_refused(tmp_path, monkeypatch):
    from orchestrator.errors import ConfigError
    from orchestrator.ssp import load as ssp_load
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    archive = exported(tmp_path)
    monkeypatch.setattr(ssp_load, "MAX_ENTRIES", 2)
    with pytest.raises(ConfigError, match=r"road.ssp: 3 entries; an SSP may hold at most 2"):
        ssp_load.load_ssp(archive)
    monkeypatch.setattr(ssp_load, "MAX_ENTRIES", 1000)
    monkeypatch.setattr(ssp_load, "MAX_UNPACKED", 1000)
    with pytest.raises(ConfigError, match=r"road.ssp: unpacks to \d+ bytes; an SSP may unpack to at most 1000"):
        ssp_load.load_ssp(archive)
    assert not list((tmp_path / "cache").rglob("*.fmu"))


def test_a_cache_through_a_symlink_or_a_relative_path_works(tmp_path, monkeypatch):
    from orchestrator.ssp.load import load_ssp
    archive = exported(tmp_path)
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "link"))
    assert [c.name for c in load_ssp(archive).components] == ["road"]
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_CACHE_HOME", "link/relative")
    assert [c.name for c in load_ssp(archive).components] == ["road"]


def test_an_edited_cache_folder_is_unpacked_again(tmp_path, monkeypatch):
    from orchestrator.ssp.load import load_ssp
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    archive = exported(tmp_path)
    load_ssp(archive)
    ssv = next((tmp_path / "cache").rglob("road.ssv"))
    original = ssv.read_text()
    ssv.write_text(original.replace('value="1"', 'value="2"'))
    (ssv.parent / "planted.txt").write_text("not in the archive")
    assert load_ssp(archive).components[0].parameters == {"seed": 1}
    assert ssv.read_text() == original and not (ssv.parent / "planted.txt").exists()


def test_the_cache_keeps_the_most_recently_used_archives(tmp_path, monkeypatch):
    from orchestrator.ssp import load as ssp_load
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(ssp_load, "KEEP", 2)
    archives = [exported(tmp_path, f"road{seed}.ssp", seed) for seed in (1, 2, 3)]
    for archive in archives:
        ssp_load.load_ssp(archive)
    kept = [p for p in ssp_load.cache_dir().iterdir() if not p.name.startswith(".")]
    assert len(kept) == 2
    assert ssp_load.load_ssp(archives[-1]).components[0].parameters == {"seed": 3}


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """native.core() with $XDG_CACHE_HOME in tmp_path: (the core's folder, the library's path)."""
    from orchestrator.fmi import native
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    native.core.cache_clear()
    digest = hashlib.sha256(native.SOURCE.read_bytes()).hexdigest()[:16]
    folder = tmp_path / "cache" / "suspension-cosim"
    yield folder, folder / f"cosim_core-{digest}.so"
    native.core.cache_clear()  # the next user loads the real cache's core


def test_a_planted_core_library_is_compiled_over_not_loaded(own_cache, tmp_path):
    from orchestrator.fmi import native
    folder, library = own_cache
    marker = tmp_path / "planted-was-loaded"
    source = tmp_path / "planted.c"
    source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted(void) '
                      f'{{ fopen("{marker}", "w"); }}\nint cosim_run(void) {{ return 0; }}\n')
    folder.mkdir(parents=True)
    subprocess.run(["gcc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    assert native.core() is not None
    assert not marker.exists()
    assert (folder / (library.name + ".sha256")).read_text() == hashlib.sha256(library.read_bytes()).hexdigest()


def test_a_file_with_the_core_name_and_the_wrong_hash_is_compiled_over(own_cache):
    from orchestrator.fmi import native
    folder, library = own_cache
    folder.mkdir(parents=True)
    library.write_bytes(b"not a library")
    (folder / (library.name + ".sha256")).write_text(hashlib.sha256(b"something else").hexdigest())
    assert native.core() is not None and library.read_bytes()[:4] == b"\x7fELF"


def test_a_world_writable_core_folder_is_made_private(own_cache):
    from orchestrator.fmi import native
    folder, library = own_cache
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    assert native.core() is not None
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700


@pytest.mark.skipif(os.getuid() != 0, reason="giving the folder to another user needs root")
def test_a_core_folder_of_another_user_is_not_used(own_cache, capsys):
    from orchestrator.fmi import native
    folder, library = own_cache
    folder.mkdir(parents=True)
    os.chown(folder, 12345, 12345)
    assert native.core() is None
    assert "suspension-cosim is not a folder of your own); using the Python master" in capsys.readouterr().err
    assert not library.exists()


def test_an_engine_that_returns_no_data_is_an_error(monkeypatch):
    from orchestrator.errors import SimulationError
    from orchestrator.fmi import native
    from orchestrator.fmi.master import simulate
    from orchestrator.fmi.system import Component, System

    class Silent:  # a core that reports success and writes nothing
        @staticmethod
        def cosim_run(*args):
            return 0

    monkeypatch.setattr(native, "core", lambda: Silent)
    with pytest.raises(SimulationError, match=r"engine 'native' returned no data for 101 of 101 recorded points"):
        simulate(System([Component("road", fmu_path("Road"))]), 1.0, 0.01, ["road.front_height"], engine="native")
