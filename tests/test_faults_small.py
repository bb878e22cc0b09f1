"""Issue 17's smaller faults (item 9), each with its one line and exit status 2, or fixed:
a scenario with a byte-order mark, the road FMU named as a vehicle or a controller,
`design --into` a symlinked scenario, identify-road on binary garbage, on values whose
squares overflow and on a constant signal, run-ssp asked for a record larger than the
memory, fig92 on a metrics.csv holding NaN, a point store holding malformed records."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import stat

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, earlier_result, fmu_path
from fault_checks import every_point_once, in_process, kept, one_error_line, orchestrator
from orchestrator import cli
from orchestrator.errors import ConfigError
from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study import points
from orchestrator.study.kinds import registry
from test_sweeps import HEAD

MINIMAL = ROOT / "tests" / "scenarios" / "minimal.toml"
CH4 = ROOT / "scenarios" / "ch4.toml"
ACTIVE = "active-table9-1"
SWEEP_HEAD = HEAD.format(duration=20.48, step=0.002)


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarPassive"), fmu_path("StateFeedback"), fmu_path("QuarterCarActive")


def test_a_scenario_with_a_byte_order_mark_loads_as_without(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + MINIMAL.read_bytes())
    assert loader.load(path).systems == loader.load(MINIMAL).systems


@pytest.mark.parametrize("key, message", [
    ("vehicle", "Road is the road, set by the [road] table, not a vehicle; vehicles: "),
    ("controller", "Road is the system's road, not a controller"),
])
def test_the_road_fmu_named_as_a_vehicle_or_controller_says_what_it_is(tmp_path, key, message):
    text = MINIMAL.read_text()
    text = text.replace('vehicle = "QuarterCarPassive"', 'vehicle = "Road"', 1) if key == "vehicle" else \
        text.replace('vehicle = "QuarterCarPassive"', 'vehicle = "QuarterCarPassive"\ncontroller = "Road"', 1)
    path = tmp_path / "road.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        loader.load(path)
    assert message in str(info.value) and "did you mean" not in str(info.value)


def test_design_into_a_symlinked_scenario_keeps_the_link_and_the_mode(tmp_path):
    target = tmp_path / "real.toml"
    target.write_text(CH4.read_text())
    os.chmod(target, 0o640)
    link = tmp_path / "link.toml"
    link.symlink_to(target)
    done = orchestrator("design", "--law", "limited", "--q1", 750, "--q2", 75, "--into", link, "--system", ACTIVE)
    assert done.returncode == 0, done.stderr
    assert link.is_symlink() and link.resolve() == target
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert next(s for s in loader.load(target).systems if s.name == ACTIVE).controller_parameters


def measurements(path, body, n=4096):
    """A measurements CSV whose body acceleration column is `body` (the others random)."""
    rng = np.random.default_rng(1)
    t = np.arange(n) * 0.005
    with open(path, "w") as out:
        out.write("time,body_acceleration,arm_acceleration,suspension_displacement\n")
        for k in range(n):
            out.write(f"{t[k]:.3f},{body[k]:.6g},{rng.normal():.6g},{0.01 * rng.normal():.6g}\n")
    return path


@pytest.mark.parametrize("what, message", [
    ("garbage", "not a text CSV file (byte "),
    ("huge", "column body_acceleration: values up to "),
    ("constant", "column body_acceleration: constant (0.5), so it has no spectrum to fit"),
])
def test_identify_road_on_bad_measurements_is_one_line(tmp_path, what, message):
    path = tmp_path / f"{what}.csv"
    if what == "garbage":
        path.write_bytes(bytes(np.random.default_rng(2).integers(128, 256, 3000, dtype=np.uint8)))
    else:
        n = 4096
        body = np.full(n, 0.5) if what == "constant" else 1e200 * np.random.default_rng(3).normal(size=n)
        measurements(path, body, n)
    line = one_error_line(orchestrator("identify-road", path, "--speed", 20, "--out", tmp_path / "out"))
    assert str(path) in line and message in line
    assert not (tmp_path / "out").exists()


def test_run_ssp_refuses_a_record_larger_than_the_memory(tmp_path):
    ssp = tmp_path / "passive.ssp"
    exported = orchestrator("export-ssp", MINIMAL, ssp, "--system", "passive")
    assert exported.returncode == 0, exported.stderr
    line = one_error_line(orchestrator("run-ssp", ssp, "--out", tmp_path / "out.csv", "--stop-time", "1e6"))
    assert "GiB of memory free here" in line and not (tmp_path / "out.csv").exists()


def test_fig92_refuses_a_metrics_table_holding_nan(tmp_path):
    folder = tmp_path / "cond"
    folder.mkdir()
    (folder / "metrics.csv").write_text("system,ACC,DTL\npassive,1.2,0.8\nactive,1.0,nan\n")
    line = one_error_line(orchestrator("fig92", folder, "--out", tmp_path / "fig.png"))
    assert line.endswith("metrics.csv: line 3 (active), column DTL = nan: not a finite number; a chart needs "
                         "finite values")
    assert not (tmp_path / "fig.png").exists()


def test_a_point_store_with_malformed_records_runs_their_points_again(tmp_path):
    sc = loader.load(ROOT / "scenarios" / "ch5.toml")
    spec = dataclasses.replace(next(s for s in sc.sweeps if s.name == "passive-d"), points=3)
    first = registry.module(spec.kind).run(spec, sc, Executor(Options(store=tmp_path)))
    (store,) = (tmp_path / spec.name).glob("*.jsonl")
    lines = store.read_text().splitlines()
    broken = json.loads(lines[1])
    del broken["result"]
    store.write_text("\n".join([lines[0], json.dumps(broken), *lines[2:], '{"key": "x"}', "[1, 2]", "{}", ""]))
    said: list[str] = []
    again = registry.module(spec.kind).run(spec, sc, Executor(Options(store=tmp_path, status=said.append)))
    assert any("4 stored record(s) not readable as points were ignored" in line for line in said), said
    assert any("2 of 3 points from" in line for line in said), said
    pd.testing.assert_frame_equal(first.points, again.points)


def test_each_setting_keeps_its_own_point_store_so_switching_back_runs_nothing(tmp_path):
    chosen = ["sweeps.passive-d.points=3"]
    said: list[str] = []
    for overrides in (chosen, [*chosen, "sweeps.passive-d.sws=0.031"], chosen):
        sc = loader.load(ROOT / "scenarios" / "ch5.toml", overrides)
        spec = next(s for s in sc.sweeps if s.name == "passive-d")
        registry.module(spec.kind).run(spec, sc, Executor(Options(store=tmp_path, status=said.append)))
    stored = [line for line in said if "points from" in line]
    assert len(stored) == 1 and "3 of 3 points from" in stored[0], said  # the third run: the first's store
    assert len(list((tmp_path / "passive-d").glob("*.jsonl"))) == 2


def test_a_store_of_the_earlier_layout_is_moved_into_its_sweeps_folder_and_used(tmp_path):
    sc = loader.load(ROOT / "scenarios" / "ch5.toml", ["sweeps.passive-d.points=3"])
    spec = next(s for s in sc.sweeps if s.name == "passive-d")
    registry.module(spec.kind).run(spec, sc, Executor(Options(store=tmp_path)))
    (store,) = (tmp_path / "passive-d").glob("*.jsonl")
    store.rename(tmp_path / "passive-d.jsonl")  # where a store was kept before one store per setting
    said: list[str] = []
    registry.module(spec.kind).run(spec, sc, Executor(Options(store=tmp_path, status=said.append)))
    assert any("3 of 3 points from" in line for line in said), said
    assert not (tmp_path / "passive-d.jsonl").exists() and store.is_file()


def test_a_sweeps_oldest_stores_past_the_kept_number_are_removed(tmp_path, monkeypatch):
    monkeypatch.setattr(points, "KEPT", 2)
    for k in range(3):
        points.open_store(tmp_path, "s", f"d{k}").close()
        os.utime(tmp_path / "s" / f"d{k}.jsonl", (1e9 + k, 1e9 + k))  # used in this order
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["d1.jsonl", "d2.jsonl"]


class FullAfter:
    """A point store's file whose disk fills after `records` more records, the next one cut short."""

    def __init__(self, file, records: int):
        self.file, self.records = file, records

    def write(self, text: str) -> int:
        if self.records == 0:
            self.file.write(text[:len(text) // 2])
            self.file.flush()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.records -= 1
        return self.file.write(text)

    def __getattr__(self, name):
        return getattr(self.file, name)


def test_a_full_disk_under_the_point_store_mid_sweep_is_one_line_and_loses_no_point(tmp_path, monkeypatch, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP_HEAD + '[[sweeps]]\nname = "cs"\nkind = "grid"\nsystem = "switchable"\n'  # co-simulated, point by point
                    'axes = { "controller_parameters.C_hard" = [1500.0, 2000.0, 2500.0, 3000.0] }\n')
    out = tmp_path / "out"
    before = earlier_result(out)
    monkeypatch.setattr(points, "open", lambda path, mode, **kwargs: FullAfter(open(path, mode, **kwargs), 2)
                        if mode == "a" else open(path, mode, **kwargs), raising=False)  # the store's appends
    line = one_error_line(in_process(capsys, "run", path, "--out", out, "--quiet"), 3)
    (store,) = (tmp_path / ".sweeps" / "out" / "cs").glob("*.jsonl")
    assert line == f"error: {store}: cannot be written (No space left on device)"
    assert kept(out, before)
    monkeypatch.undo()

    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 0  # room again: resumed
    assert cli.main(["run", str(path), "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    assert every_point_once(store, 4)
    pd.testing.assert_frame_equal(pd.read_csv(out / "cs.csv"), pd.read_csv(tmp_path / "whole" / "cs.csv"))
