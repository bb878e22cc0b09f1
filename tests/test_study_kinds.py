"""The study kinds behind one registry and one executor (issue 16): every kind the loader
takes is a registered module with the kind interface, and every kind's points go through
the executor, so a rerun with the same point store takes them from it, and they run on a
Dask cluster with the results they have in this process."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.study import load as loader
from orchestrator.study.execute import Executor, Options
from orchestrator.study.kinds import registry

ROOT = Path(__file__).resolve().parents[1]

#: One cheap sweep of each kind from the shipped scenarios: (scenario, sweep, what its spec is given).
SWEEPS = {
    "equal_workspace": ("ch4", "fig43", {"points": 3, "laws": ("thompson",), "claims": []}),
    "passive_workspace": ("ch5", "passive-d", {"points": 4}),
    "weights": ("condB", "active-weights", {"points": 3}),
}
# grid, list and contour resume and run on Dask in tests/test_sweeps.py
INTERFACE = ("KINDS", "ON_ACC_DTL", "parse", "run", "curves", "write", "markdown")


def one_sweep(kind: str):
    """The scenario with only the named sweep (and no claims on other sweeps), and that sweep."""
    name, sweep, given = SWEEPS[kind]
    sc = loader.load(ROOT / "scenarios" / f"{name}.toml")
    spec = next(s for s in sc.sweeps if s.name == sweep)
    spec = dataclasses.replace(spec, **given) if given else spec
    return dataclasses.replace(sc, sweeps=[spec], claims=[]), spec


def curves(result) -> dict[str, pd.DataFrame]:
    return registry.of(result).curves(result)


def test_every_kind_the_loader_takes_is_a_registered_module_with_the_kind_interface():
    assert set(registry.KINDS) == {"equal_workspace", "passive_workspace", "weights", "preview_designs", "grid",
                                   "list", "contour"}
    assert set(loader.SCHEMA["sweeps"][0]) >= {key for keys in registry.KINDS.values() for key in keys}
    for kind in registry.KINDS:
        module = registry.module(kind)
        missing = [name for name in INTERFACE if not hasattr(module, name)]
        assert not missing, f"{module.__name__} lacks {missing}"
        assert kind in module.KINDS


@pytest.mark.parametrize("kind", sorted(SWEEPS))
def test_every_kind_resumes_from_its_point_store(tmp_path, kind):
    sc, spec = one_sweep(kind)
    said: list[str] = []
    executor = Executor(Options(store=tmp_path / "store", status=said.append))
    first = registry.module(kind).run(spec, sc, executor)
    assert len(list((tmp_path / "store" / spec.name).glob("*.jsonl"))) == 1
    assert not any("points from" in line for line in said)
    said.clear()
    again = registry.module(kind).run(spec, sc, executor)
    stored = [line for line in said if "points from" in line]
    assert len(stored) == 1 and stored[0].startswith(f"sweep {spec.name}: ")
    done, _, total = stored[0].split(": ", 1)[1].partition(" of ")
    assert done == total.split(" ")[0]  # every point from the store, none run again
    assert curves(first).keys() == curves(again).keys()
    for name, frame in curves(first).items():
        pd.testing.assert_frame_equal(frame, curves(again)[name])


def test_a_kind_other_than_grid_runs_on_dask_with_the_in_process_results():
    distributed = pytest.importorskip("distributed")
    sc, spec = one_sweep("passive_workspace")
    here = registry.module(spec.kind).run(spec, sc, Executor())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, protocol="tcp") as cluster:
        on_dask = registry.module(spec.kind).run(spec, sc, Executor(Options(scheduler=cluster.scheduler_address)))
    pd.testing.assert_frame_equal(here.points, on_dask.points)
    assert (here.points["reason"] == "").all() and len(here.points) == 4
