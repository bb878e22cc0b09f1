"""The one executor of a study: every task of every study kind runs here, in this process,
on a local process pool or on a Dask cluster, and finished points go to a point store.

Two ways to run tasks:

- ``Executor.map``: every task must succeed (a system's seeds): results come back in task
  order, and the first failure in task order is raised, as an in-process run would raise it;
  the tasks not yet started are cancelled.
- ``Executor.run``: points of a sweep: a task that raises is recorded as failed, with its
  error, and the others go on; each finished point (done or failed) is appended to the
  kind's ``PointStore`` as soon as it completes, in the main process only, so an
  interrupted sweep resumes where it stopped.

The point store
---------------
``<store>/<sweep>.jsonl``, one JSON line per point (flushed and fsync'ed). Its first
line holds a digest of everything a point's value depends on except the point itself
(the study kind says what: ``digest``); each record holds its point's key (its values as
canonical JSON). A run whose digest matches takes every stored point as it is and runs
only the others; a different digest (or ``Options.restart``) starts the file afresh. The
store (``results/.sweeps/<out name>/`` from the CLI) lives beside the results folder, so
replacing that folder never loses a point.

Where tasks run: ``jobs`` local worker processes (1: this process), or the Dask scheduler
``Options.scheduler`` names (dask.distributed: its workers must import this package and
see the same FMU paths). Each task is the same computation wherever it runs, so results do
not depend on where.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

from orchestrator.errors import ConfigError

__all__ = ["Options", "Progress", "Executor", "Task", "PointStore", "point_key", "sha256", "digest", "STORE_VERSION"]

#: Bumped whenever stored records would no longer mean what they did (2: unstable exact points
#: are infeasible, no longer stored with criteria).
STORE_VERSION = 2


class Progress(Protocol):
    """What shows a sweep's progress (the CLI's tqdm bar): started, then advanced once per point."""

    def start(self, name: str, total: int, done: int, failed: int) -> None: ...
    def advance(self, failed: bool) -> None: ...
    def finish(self) -> None: ...


@dataclass(frozen=True)
class Options:
    """Where and how a study's tasks run, and where its sweep points are stored."""

    jobs: int = 1                      # local worker processes; 1 runs everything in this process
    store: Path | None = None          # folder of the point stores; None keeps points in memory only
    scheduler: str | None = None       # a dask.distributed scheduler address, e.g. tcp://127.0.0.1:8786
    restart: bool = False              # discard stored points
    progress: Progress | None = None   # shows each sweep's points as they finish
    status: Callable[[str], None] | None = None  # a short line as each task is done
    step_bar: Callable | None = None   # in-process simulations: a context manager yielding the master's
                                       # progress(done, total) callback (orchestrator.progress.step_bar)


def sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def digest(described: dict) -> str:
    """A hex digest of what a sweep's points depend on (a JSON-able description), with the store's version."""
    text = json.dumps({"version": STORE_VERSION, **described}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def point_key(point: dict) -> str:
    """A point's identity: its values as canonical JSON (floats in full precision)."""
    return json.dumps({k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
                       for k, v in sorted(point.items())}, sort_keys=True)


class PointStore:
    """The append-only record of a sweep's finished points (see the module doc)."""

    def __init__(self, path: Path | None, digest: str, restart: bool = False):
        self.path, self.digest, self.records = path, digest, {}
        self.note = ""
        self._file = None
        if path is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        matched = False
        if path.exists() and not restart:
            matched = self._load(path)
        elif restart and path.exists():
            self.note = "restarted: the stored points were discarded"
        if not matched:
            temporary = path.with_name(f".{path.name}.new-{os.getpid()}")
            temporary.write_text(json.dumps({"digest": digest, "version": STORE_VERSION}) + "\n", encoding="utf-8")
            os.replace(temporary, path)
            self.records = {}
        self._file = open(path, "a", encoding="utf-8")

    def _load(self, path: Path) -> bool:
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):  # a line cut short by a kill: drop it
            data = data[:data.rfind(b"\n") + 1]
            with open(path, "r+b") as out:
                out.truncate(len(data))
        lines = data.decode("utf-8", errors="replace").splitlines()
        try:
            header = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            header = {}
        if header.get("digest") != self.digest:
            self.note = ("the stored points were made under other settings (system, simulation, FMUs or "
                         "code): starting afresh")
            return False
        for line in lines[1:]:
            try:
                record = json.loads(line)
                self.records[record["key"]] = record
            except (json.JSONDecodeError, KeyError, TypeError):
                continue
        return True

    def add(self, records: list[dict]) -> None:
        for record in records:
            self.records[record["key"]] = record
        if self._file is not None:
            self._file.write("".join(json.dumps(r) + "\n" for r in records))
            self._file.flush()
            os.fsync(self._file.fileno())

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None


@dataclass
class Task:
    key: str
    label: str
    function: Callable
    args: tuple


def _call(function, args) -> dict:
    """Run one task, its failure returned as data (so it reaches the store like a result)."""
    start = time.perf_counter()
    try:
        result = function(*args)
        return {"status": "done", "result": result, "seconds": time.perf_counter() - start}
    except Exception as exc:  # noqa: BLE001 - any failure of a point is recorded, not raised
        return {"status": "failed", "error": _failure(exc), "seconds": time.perf_counter() - start}


def _failure(exc: BaseException) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _call_or_raise(function, args):
    """Run one task of `Executor.map`: its result, or the exception it raised as data."""
    try:
        return True, function(*args)
    except Exception as exc:  # noqa: BLE001 - re-raised in the main process, in task order
        return False, exc


class Executor:
    """Runs a study's tasks where its Options say (see the module doc). Its local worker
    processes are started on first use and kept for every later task until `close` (a
    `with` block closes them); a pool broken by a dead worker is replaced."""

    def __init__(self, options: Options | None = None):
        self.options = options or Options()
        self._workers = None

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker processes (cancelling tasks not started); the next task starts new ones."""
        if self._workers is not None:
            self._workers.shutdown(wait=True, cancel_futures=True)
            self._workers = None

    @property
    def in_process(self) -> bool:
        return self.options.jobs <= 1 and not self.options.scheduler

    def say(self, line: str) -> None:
        if self.options.status:
            self.options.status(line)

    def store(self, name: str, described: dict) -> PointStore:
        """The point store of sweep `name`, whose points depend on `described` (see digest)."""
        path = None if self.options.store is None else Path(self.options.store) / f"{name}.jsonl"
        store = PointStore(path, digest(described), restart=self.options.restart)
        if store.note:
            self.say(f"sweep {name}: {store.path}: {store.note}")
        return store

    def points(self, name: str, described: dict, tasks: list[Task]) -> dict[str, dict]:
        """Run a sweep's tasks against its store (opened, run, closed): every task's record by key."""
        store = self.store(name, described)
        try:
            return self.run(name, tasks, store)
        finally:
            store.close()

    def map(self, function: Callable, tasks: list[tuple], labels: list[str]) -> list:
        """Every task's result in task order; raises the first failure in task order."""
        outcomes: dict[int, tuple] = {}
        keyed = [Task(str(k), label, _call_or_raise, (function, args))
                 for k, (args, label) in enumerate(zip(tasks, labels))]

        def finished(task: Task, record) -> bool:
            outcomes[int(task.key)] = record
            if record[0]:
                self.say(f"[{len(outcomes)}/{len(tasks)}] {task.label} done")
            return record[0]  # a failure stops the rest

        self._dispatch(keyed, finished, raw=True)
        for k in range(len(tasks)):  # the first failure in task order: every task before it ran to its end
            ok, value = outcomes.get(k, (True, None))
            if not ok:
                raise value
        return [outcomes[k][1] for k in range(len(tasks))]

    def run(self, name: str, tasks: list[Task], store: PointStore) -> dict[str, dict]:
        """Run the tasks not already in the store, appending each record as it completes;
        returns every task's record by key."""
        pending = [t for t in tasks if t.key not in store.records]
        from_store = len(tasks) - len(pending)
        if from_store:
            self.say(f"sweep {name}: {from_store} of {len(tasks)} points from {store.path}")
        progress = self.options.progress
        count = from_store
        if progress:
            progress.start(name, len(tasks), from_store,
                           sum(store.records[t.key]["status"] == "failed" for t in tasks if t.key in store.records))

        def finished(task: Task, record: dict) -> bool:
            nonlocal count
            count += 1
            store.add([{"key": task.key, "label": task.label, **record}])
            if progress:
                progress.advance(record["status"] == "failed")
            else:
                self.say(f"[{count}/{len(tasks)}] sweep {name}: {task.label} {record['status']}"
                         + (f" ({record['error']})" if record["status"] == "failed" else ""))
            return True

        try:
            self._dispatch(pending, finished, raw=False)
        finally:
            if progress:
                progress.finish()
        return {t.key: store.records[t.key] for t in tasks}

    def _dispatch(self, tasks: list[Task], finished: Callable, raw: bool) -> None:
        """Run the tasks here, on the pool or on Dask, calling finished(task, record) as each
        completes; finished returning False cancels the tasks not yet started. `raw` tasks
        return their own record; others are wrapped by _call."""
        if not tasks:
            return
        call = (lambda t: t.function(*t.args)) if raw else (lambda t: _call(t.function, t.args))
        if self.options.scheduler:
            _on_dask(tasks, self.options.scheduler, finished, raw)
        elif self.options.jobs <= 1 or (len(tasks) == 1 and not raw):
            for task in tasks:
                if not finished(task, call(task)):
                    return
        else:
            from concurrent.futures import ProcessPoolExecutor

            if self._workers is None:
                self._workers = ProcessPoolExecutor(max_workers=self.options.jobs)
            try:
                broken = _on_pool(tasks, self._workers, finished, raw)
            except BaseException:
                self.close()  # a failed or interrupted run leaves no task queued
                raise
            if broken:  # a worker died: the pool takes no more tasks
                self.close()


def _submitted(task: Task, raw: bool) -> tuple:
    return (task.function, *task.args) if raw else (_call, task.function, task.args)


def _on_pool(tasks: list[Task], workers, finished, raw: bool) -> bool:
    """Run the tasks on the pool `workers`; returns whether a worker died (the pool is broken)."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    futures = {workers.submit(*_submitted(t, raw)): t for t in tasks}
    seen, broken = set(), False
    for future in as_completed(futures):
        seen.add(future)
        try:
            record = future.result()
        except BrokenProcessPool as exc:
            if raw:
                raise
            broken = True
            record = {"status": "failed", "error": f"worker process died: {exc}", "seconds": 0.0}
        if not finished(futures[future], record):
            for other in futures:
                other.cancel()
            # the tasks already started run to their end, so the first failure in task order is known
            for other in futures:
                if not other.cancelled() and other not in seen:
                    finished(futures[other], other.result())
            return broken
    return broken


def _on_dask(tasks: list[Task], address: str, finished, raw: bool) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - a dependency of the package
        raise ConfigError(f"--scheduler {address}: dask.distributed is not installed "
                          "(pip install 'dask[distributed]')") from None
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot reach the Dask scheduler "
                          f"({' '.join(str(exc).split())})") from None
    try:
        futures = {client.submit(*_submitted(t, raw), pure=False): t for t in tasks}
        with client.as_current():  # as_completed finds the client this way, not as the process default
            for future, record in as_completed(list(futures), with_results=True, raise_errors=False):
                if isinstance(record, BaseException):
                    if raw:
                        raise record
                    record = {"status": "failed", "error": _failure(record), "seconds": 0.0}
                if not finished(futures[future], record):
                    for other in futures:
                        other.cancel()
                    return
    finally:
        client.close()
