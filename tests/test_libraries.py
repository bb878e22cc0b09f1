"""orchestrator.fmi.libraries: an FMU is unpacked and its library loaded once per process,
and every later simulation instantiates in it; a rebuilt FMU is unpacked afresh, and a
library that returned fmi2Fatal is never handed out again."""

from __future__ import annotations

import zipfile

import numpy as np

from conftest import ROOT, fmu_path
from orchestrator.fmi import libraries
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import model_description
from orchestrator.study.load import load


def run() -> np.ndarray:
    """Two seconds of condB's passive car on its road."""
    spec = next(s for s in load(ROOT / "scenarios" / "condB.toml").systems if s.name == "passive")
    frame = simulate(spec.build(1), stop_time=2.0, step=1e-3, record=["car.body_acceleration"])
    return frame["car.body_acceleration"].to_numpy()


def test_a_second_simulation_instantiates_in_the_loaded_libraries_with_the_same_results():
    road = fmu_path("Road")
    first = run()
    md = model_description(road)
    taken = libraries.library(road.resolve(), md)  # the library the first run returned, loaded
    libraries.returned(taken)
    assert np.array_equal(run(), first)
    again = libraries.library(road.resolve(), md)
    assert again is taken  # the second run used it and gave it back
    libraries.returned(again)


def test_two_instances_at_once_get_two_libraries_of_one_folder():
    road = fmu_path("Road").resolve()
    md = model_description(road)
    a, b = libraries.library(road, md), libraries.library(road, md)
    assert a is not b and a.unzipDirectory == b.unzipDirectory
    libraries.returned(a)
    libraries.returned(b)


def test_a_rebuilt_fmu_at_the_same_path_is_unpacked_afresh(tmp_path):
    source, copy = fmu_path("Road"), tmp_path / "Road.fmu"
    copy.write_bytes(source.read_bytes())
    md = model_description(source)
    first = libraries.library(copy, md)
    libraries.returned(first)
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as new:
        for item in old.infolist():  # the same files, other bytes: as a rebuild gives
            new.writestr(item, old.read(item.filename))
        new.comment = b"rebuilt"
    rebuilt = libraries.library(copy, md)
    assert rebuilt.unzipDirectory != first.unzipDirectory
    libraries.returned(rebuilt)


def test_a_broken_library_is_never_handed_out_again():
    road = fmu_path("Road").resolve()
    md = model_description(road)
    fatal = libraries.library(road, md)
    libraries.broken(fatal.unzipDirectory)
    libraries.returned(fatal)  # e.g. another instance of it, freed after the fatal one: not taken back
    fresh = libraries.library(road, md)
    assert fresh is not fatal and fresh.unzipDirectory != fatal.unzipDirectory
    libraries.returned(fresh)
