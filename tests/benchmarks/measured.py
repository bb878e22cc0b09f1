"""Wall time and peak memory of a command, its child processes included (a helper of the
benchmarks; pytest does not collect it).

The peak is that of the sum of the resident set sizes of the process and all its
descendants, sampled every `interval` seconds with psutil: /usr/bin/time (and getrusage)
report only the largest single process, which misses a pool of workers. Pages the
workers share with their parent count once per process, as in RSS itself, so the sum
is an upper bound of the memory used. Beside it, and judged by no target, the peak of the
summed PSS (Linux: each shared page split between the processes that map it), sampled
every `PSS_EVERY` samples of the RSS (reading it costs the kernel a walk of every mapping).
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import psutil

__all__ = ["Measured", "run_measured", "medians_of_runs"]


@dataclass(frozen=True)
class Measured:
    seconds: float      # wall time
    cpu_seconds: float  # user + system time of the process and every descendant it waited for
    peak_rss: int       # bytes: the largest sum of RSS over the process tree
    peak_pss: int       # bytes: the largest sum of PSS over the process tree (0 where there is none)
    returncode: int
    stderr: str


#: The PSS is sampled once every this many samples of the RSS.
PSS_EVERY = 5


def _tree(process: psutil.Process) -> list[psutil.Process]:
    try:
        return [process, *process.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _tree_rss(process: psutil.Process) -> int:
    total = 0
    for member in _tree(process):
        try:
            total += member.memory_info().rss
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass  # ended between the listing and the reading
    return total


def _tree_pss(process: psutil.Process) -> int:
    total = 0
    for member in _tree(process):
        try:
            with open(f"/proc/{member.pid}/smaps_rollup") as rollup:
                total += next(int(line.split()[1]) * 1024 for line in rollup if line.startswith("Pss:"))
        except (OSError, StopIteration):
            pass  # ended meanwhile, or no smaps_rollup (not Linux, or before 4.14)
    return total


def run_measured(command: list[str], interval: float = 0.02, **popen) -> Measured:
    """Run `command` to its end (stdout discarded, stderr kept), sampling its tree's RSS."""
    start, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **popen)
    watched = psutil.Process(child.pid)
    peak = peak_pss = samples = 0
    stderr_chunks = []
    reader = threading.Thread(target=lambda: stderr_chunks.append(child.stderr.read()), daemon=True)
    reader.start()
    while child.poll() is None:
        peak = max(peak, _tree_rss(watched))
        if samples % PSS_EVERY == 0:
            peak_pss = max(peak_pss, _tree_pss(watched))
        samples += 1
        time.sleep(interval)
    seconds = time.perf_counter() - start
    reader.join()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Measured(seconds=seconds, cpu_seconds=cpu, peak_rss=peak, peak_pss=peak_pss, returncode=child.returncode,
                    stderr="".join(stderr_chunks))


def medians_of_runs(name: str, command_of, result: str, work: Path, repeats: int,
                    **popen) -> tuple[float, float, float, float]:
    """Run `command_of(out)` `repeats` times, each with its own folder `out` in `work`; exit
    naming `name` if a run fails or the runs' `result` files differ. The medians of wall
    time, peak RSS, CPU time and peak PSS."""
    runs, results = [], set()
    for k in range(repeats):
        out = Path(work) / f"out-{k}"
        done = run_measured(command_of(out), **popen)
        if done.returncode != 0:
            sys.exit(f"{name}: the run failed (status {done.returncode}): {done.stderr.strip()}")
        runs.append(done)
        results.add((out / result).read_text())
    if len(results) != 1:
        sys.exit(f"{name}: the runs' {result} differ")
    return tuple(statistics.median(getattr(r, field) for r in runs)
                 for field in ("seconds", "peak_rss", "cpu_seconds", "peak_pss"))
