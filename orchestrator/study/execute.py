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

The point store (orchestrator.study.points) lives beside the results folder
(``results/.sweeps/<out name>/`` from the CLI), so replacing that folder never loses a point.
A failed record says whether the input decided the failure (``error_kind`` "user": a
ConfigError or NoSolutionError, the same on every run) or not ("fault": anything else, a dead
worker included); a resume runs the "fault" ones again (and those of older stores, which
have no ``error_kind``).

Faults of the workers
---------------------
Local workers die with the process that started them, however it dies (Linux: the kernel's
parent-death signal; elsewhere a thread watching the parent). A point whose worker died is
run again on a fresh pool, up to ``RETRIES`` times, then recorded as failed with the
signal named; the other points the broken pool held are run again without being charged.
Temporary folders named ``cosim-<pid>-*`` whose process is gone are removed when an
Executor starts workers (a killed run cannot remove its own).

On Dask, the scheduler runs a task whose worker died again on another worker (its
``distributed.scheduler.allowed-failures`` times, counting every task queued on a worker
that died), then the point fails as a fault, which a resume runs again.

Where tasks run: ``jobs`` local worker processes (1: this process), or the Dask scheduler
``Options.scheduler`` names (dask.distributed: its workers must import this package and
see the same FMU paths). Each task is the same computation wherever it runs, so results do
not depend on where.
"""

from __future__ import annotations

import gc
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

from orchestrator.errors import ConfigError, NoSolutionError, SimulationError
from orchestrator.study.points import PointStore, digest, open_store

__all__ = ["Options", "Progress", "Executor", "Task", "RETRIES", "remove_leftovers", "return_freed_memory"]

#: How many more times a point whose worker process died is run on a fresh pool.
RETRIES = 2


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
        return {"status": "failed", "error": _failure(exc), "seconds": time.perf_counter() - start,
                "error_kind": "user" if isinstance(exc, (ConfigError, NoSolutionError)) else "fault"}


def _runs_again(record: dict) -> bool:
    """Whether a stored record is run again on resume: a failure not decided by the input."""
    return record["status"] == "failed" and record.get("error_kind") != "user"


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
    processes are started on first use and kept for every later task until
    `close` (the outermost of nested `with` blocks closes them); a pool broken by a dead
    worker is replaced. `failed` counts the sweep points whose record is a failure (stored
    ones included), for the exit status."""

    def __init__(self, options: Options | None = None):
        self.options = options or Options()
        self.failed = 0
        self._workers = None
        self._marks = None  # the folder where each worker notes the task it runs (see _dead_workers)
        self._depth = 0  # nested with blocks: the outermost closes the workers
        remove_leftovers()  # of runs killed before they could

    def __enter__(self) -> "Executor":
        self._depth += 1
        return self

    def __exit__(self, *exc_info) -> None:
        self._depth -= 1
        if self._depth == 0:  # the outermost block: e.g. the CLI's, whose workers also draw the report's plots
            self.close()

    def close(self) -> None:
        """Stop the worker processes (cancelling tasks not started); the next task starts new ones."""
        if self._workers is not None:
            self._workers.shutdown(wait=True, cancel_futures=True)
            self._workers = None
            shutil.rmtree(self._marks, ignore_errors=True)
            remove_leftovers()  # the ended workers' folders (their unpacked FMUs: orchestrator.fmi.libraries)

    def start(self) -> None:
        """Start the local worker processes now (nothing to start in process or on Dask), rather
        than at the first task: forked before this process imports what only it uses, the
        workers do not carry that in their memory."""
        if self.in_process or self.options.scheduler or self._workers is not None:
            return
        self._start_workers()
        gc.freeze()  # the workers' collections then never scan, and so never copy, the pages they inherit
        self._workers.submit(os.getpid)  # a pool forks its workers on its first task
        gc.unfreeze()

    @property
    def in_process(self) -> bool:
        return self.options.jobs <= 1 and not self.options.scheduler

    def say(self, line: str) -> None:
        if self.options.status:
            self.options.status(line)

    def store(self, name: str, described: dict) -> PointStore:
        """The point store of sweep `name`, whose points depend on `described` (see digest)."""
        if self.options.store is None:
            store = PointStore(None, digest(described))
        else:
            store = open_store(Path(self.options.store), name, digest(described), restart=self.options.restart)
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

    def map(self, function: Callable, tasks: list[tuple], labels: list[str],
            each: Callable[[int, object], None] | None = None) -> list:
        """Every task's result in task order; raises the first failure in task order.
        `each(k, result)` is called here as task k succeeds, in the order they complete:
        work on the results done while the other tasks run."""
        outcomes: dict[int, tuple] = {}
        keyed = [Task(str(k), label, _call_or_raise, (function, args))
                 for k, (args, label) in enumerate(zip(tasks, labels))]

        def finished(task: Task, record) -> bool:
            outcomes[int(task.key)] = record
            if record[0]:
                self.say(f"[{len(outcomes)}/{len(tasks)}] {task.label} done")
                if each:
                    each(int(task.key), record[1])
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
        pending = [t for t in tasks if t.key not in store.records or _runs_again(store.records[t.key])]
        from_store = len(tasks) - len(pending)
        if from_store:
            self.say(f"sweep {name}: {from_store} of {len(tasks)} points from {store.path}")
        progress = self.options.progress
        count = from_store
        if progress:
            progress.start(name, len(tasks), from_store, 0)  # the failures kept are user errors, counted below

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
        records = {t.key: store.records[t.key] for t in tasks}
        self.failed += sum(r["status"] == "failed" for r in records.values())
        return records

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
            self._on_workers(tasks, finished, raw)

    def _on_workers(self, tasks: list[Task], finished: Callable, raw: bool) -> None:
        """Run the tasks on the local pool. When a worker dies the pool breaks for every task it
        held: those are run again on a fresh pool, and the one the dead worker was running is
        charged a death; past RETRIES deaths it is finished as failed."""
        deaths: dict[str, int] = {}
        while tasks:
            if self._workers is None:
                self._start_workers()
            try:
                broken, stopped = _on_pool(tasks, self._workers, finished, raw, self._marks)
            except BaseException:
                self.close()  # a failed or interrupted run leaves no task queued
                raise
            if not broken:
                return
            causes = self._dead_workers()  # after close the pool's processes are all reaped
            if stopped:
                return
            blamed = set(causes) if causes else {t.key for t in broken}  # who died running what; unknown: all
            tasks = []
            for task in broken:
                deaths[task.key] = deaths.get(task.key, 0) + (task.key in blamed)
                if deaths[task.key] <= RETRIES:
                    tasks.append(task)
                elif not finished(task, _died(causes.get(task.key, "worker process died"), task, raw)):
                    return
            if tasks:
                self.say(f"a worker process died ({'; '.join(sorted(set(causes.values()))) or 'died'}): "
                         f"running {len(tasks)} tasks again on fresh workers")

    def _start_workers(self) -> None:
        from concurrent.futures import ProcessPoolExecutor

        self._marks = tempfile.mkdtemp(prefix=f"cosim-{os.getpid()}-workers-")
        self._workers = ProcessPoolExecutor(max_workers=self.options.jobs, initializer=_worker_start,
                                            initargs=(os.getpid(),))

    def _dead_workers(self) -> dict[str, str]:
        """Close the broken pool; the key of the task each worker that died was running, with how it died."""
        # CPython's private pid -> Process map: the only place the pool keeps its workers' exit codes
        # (without it no death is blamed on one task, so every task the pool held is charged)
        processes = dict(getattr(self._workers, "_processes", None) or {})
        running = {int(mark.name): mark.read_text() for mark in Path(self._marks).iterdir()}
        self.close()
        causes = {}
        for pid, process in processes.items():
            code = process.exitcode
            if code not in (None, 0, -signal.SIGTERM) and pid in running:  # the pool terminates the others itself
                causes[running[pid]] = _death(code)
        remove_leftovers()  # the dead worker's temporary folders
        return causes


def _death(code: int) -> str:
    if code < 0:
        try:
            return f"worker process killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"worker process killed by signal {-code}"
    return f"worker process exited with status {code}"


def _died(cause: str, task: Task, raw: bool):
    """The record of a task whose worker died on every try."""
    if raw:
        return False, SimulationError(f"{task.label}: {cause} (tried {RETRIES + 1} times)")
    return {"status": "failed", "error": f"{cause} (tried {RETRIES + 1} times)", "seconds": 0.0,
            "error_kind": "fault"}


def _worker_start(parent: int) -> None:
    """A pool worker's initializer: the worker dies with its parent, however the parent dies;
    and its large blocks go back to the system when freed, its seeds' smaller ones stay on its heap."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the signal was asked for
        _die()

    def watch():  # where there is no parent-death signal; harmless where there is
        while os.getppid() == parent:
            time.sleep(0.5)
        _die()

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return_freed_memory(keep_on_heap=WORKER_HEAP_KEPT)


#: Blocks of at least this many bytes get their own mapping (glibc's M_MMAP_THRESHOLD): a seed's
#: recording (300 001 rows of 4-8 columns: 10-20 MB) and its frame. Lower, the page faults of
#: every fresh mapping cost more system time (1 MiB: about 1 s more in a condB run).
OWN_MAPPING = 4 << 20

#: A pool worker keeps up to this much freed memory at the top of its heap (glibc's M_TRIM_THRESHOLD,
#: 128 KiB by default) rather than handing it back at every free: each seed allocates and frees the
#: same blocks below OWN_MAPPING (the road's profile, the analysis's arrays: 1-3 MB each), whose pages
#: were otherwise faulted in afresh every time (condB: 520 000 page faults -> 260 000, 0.3-0.6 s
#: of system time less, the peak memory within 5 MB).
WORKER_HEAP_KEPT = 16 << 20


def return_freed_memory(keep_on_heap: int | None = None) -> None:
    """Make large blocks go back to the system when freed (glibc only; elsewhere nothing).
    By default glibc raises its threshold after the first large free, so the arrays of every
    later seed come from the heap, which keeps its high-water mark: a worker's memory grew
    by the temporaries of its largest seed and figure. `keep_on_heap`: bytes freed at the
    heap's top that stay there (see WORKER_HEAP_KEPT); None leaves glibc's default."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(M_MMAP_THRESHOLD, OWN_MAPPING)
        if keep_on_heap is not None:
            libc.mallopt(M_TRIM_THRESHOLD, keep_on_heap)
    except AttributeError:  # a C library without mallopt (musl)
        pass


def _die() -> None:
    """End this worker at once, as its parent ended (no cleanup that could block)."""
    os.kill(os.getpid(), signal.SIGKILL)


def remove_leftovers() -> None:
    """Remove the temporary folders (``cosim-<pid>-*``) of processes that no longer exist."""
    for folder in Path(tempfile.gettempdir()).glob("cosim-*-*"):
        pid = folder.name.split("-")[1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's
        return True
    try:  # a zombie (dead, not yet reaped) holds its PID but no folder
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _submitted(task: Task, raw: bool) -> tuple:
    return (task.function, *task.args) if raw else (_call, task.function, task.args)


def _marked(marks: str, key: str, function, *args):
    """Run a task on a pool worker, first noting its key under the worker's PID (who died running what)."""
    Path(marks, str(os.getpid())).write_text(key)
    return function(*args)


def _on_pool(tasks: list[Task], workers, finished, raw: bool, marks: str) -> tuple[list[Task], bool]:
    """Run the tasks on the pool `workers`; returns the tasks a dead worker broke the pool for
    (not finished), and whether `finished` stopped the run."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    futures = {workers.submit(_marked, marks, t.key, *_submitted(t, raw)): t for t in tasks}
    seen, broken = set(), []
    for future in as_completed(futures):
        seen.add(future)
        try:
            record = future.result()
        except BrokenProcessPool:
            broken.append(futures[future])
            continue
        if not finished(futures[future], record):
            for other in futures:
                other.cancel()
            # the tasks already started run to their end, so the first failure in task order is known
            for other in futures:
                if not other.cancelled() and other not in seen:
                    try:
                        finished(futures[other], other.result())
                    except BrokenProcessPool:
                        broken.append(futures[other])
            return broken, True
    return broken, False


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
                if future.status != "finished":  # the cluster failed, not the task (whose errors come as data):
                    # e.g. KilledWorker, once the scheduler's own retries on other workers are spent
                    error = future.exception() if future.status == "error" else record
                    if raw:
                        raise SimulationError(f"{futures[future].label}: {_failure(error)}") from error
                    record = {"status": "failed", "error": _failure(error), "seconds": 0.0, "error_kind": "fault"}
                if not finished(futures[future], record):
                    for other in futures:
                        other.cancel()
                    return
    finally:
        client.close()
