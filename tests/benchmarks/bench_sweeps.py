"""Benchmarks of the sweep engine (orchestrator.study.kinds.design_sweep), run as a script by
`make bench` (timings are measured here, never asserted in tests):

    .venv/bin/python tests/benchmarks/bench_sweeps.py [--runs 5] [--cosim-runs 3] [--points 16]

- a 1000-point frequency-domain grid of the passive car (Ks x d, 40 x 25), exact,
  against its 5 s budget; and a 1000-point equal-workspace contour (d solved at
  each of 1000 springs);
- a co-simulated grid of the switchable car (Karnopp, 81.92 s at 1 ms per point)
  on the local process pool with 1 worker and with 2, in one run: medians of
  several runs each, and the speed-up, against 1.8x; beside it, as a control, the
  machine's own scaling (a fixed busy loop in 2 processes at once against 1).

Nothing is stored (an Executor's Options have no store by default); results/bench/bench_sweeps.csv gets the medians.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # this tree's orchestrator, whatever is installed, before it is imported

from orchestrator.study import load as loader  # noqa: E402
from orchestrator.study.execute import Executor, Options  # noqa: E402
from orchestrator.study.kinds import design_sweep  # noqa: E402


EXACT_BUDGET_S = 5.0
SPEEDUP_TARGET = 1.8



def grid_override(springs: int, dampings: int) -> str:
    return (f'sweeps.fig32.axes={{ "parameters.Ks" = {{ from = 1000.0, to = 40000.0, points = {springs} }}, '
            f'"parameters.d" = {{ from = 0.1, to = 2.0, points = {dampings} }} }}')


def contour_override(springs: int) -> str:
    return f'sweeps.fig33.axes={{ "parameters.Ks" = {{ from = 1000.0, to = 40000.0, points = {springs} }} }}'


def timed(fn, runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def line(name, times, budget=None, unit="s"):
    text = (f"{name:<58} median {statistics.median(times):7.3f} {unit}  min {min(times):7.3f}  max {max(times):7.3f}"
            f"  (n = {len(times)})")
    if budget is not None:
        text += f"  under {budget:g} s: {'yes' if statistics.median(times) < budget else 'NO'}"
    print(text, flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="runs of each frequency-domain sweep (default 5)")
    parser.add_argument("--cosim-runs", type=int, default=3, help="runs of the co-simulated sweep per worker count")
    parser.add_argument("--points", type=int, default=24, help="points of the co-simulated sweep (default 24)")
    parser.add_argument("--quick", action="store_true",
                        help="one run of each part on 4 points, as tests/test_benchmarks_quick.py runs it "
                             "(the timings mean nothing; nothing is written)")
    args = parser.parse_args()
    if args.quick:
        args.runs, args.cosim_runs, args.points = 1, 1, 4
    rows = []

    springs, dampings = (8, 5) if args.quick else (40, 25)
    sc = loader.load(ROOT / "scenarios" / "ch3-contour.toml",
                     [grid_override(springs, dampings), contour_override(springs * dampings)])
    grid = next(s for s in sc.sweeps if s.name == "fig32")
    contour = next(s for s in sc.sweeps if s.name == "fig33")
    assert len(grid.cases) == springs * dampings and len(contour.cases) == springs * dampings
    points = springs * dampings
    design_sweep.run(grid, sc, Executor())  # warm-up: imports, FMU descriptions
    times = timed(lambda: design_sweep.run(grid, sc, Executor()), args.runs)
    line(f"{points}-point exact grid, passive car (Ks x d)", times, EXACT_BUDGET_S)
    rows.append((f"exact grid {points} points", statistics.median(times), EXACT_BUDGET_S))
    times = timed(lambda: design_sweep.run(contour, sc, Executor()), args.runs)
    line(f"{points}-point exact contour (d solved for SWS = 0.029 m)", times, EXACT_BUDGET_S)
    rows.append((f"exact contour {points} points", statistics.median(times), EXACT_BUDGET_S))

    ratios = [round(1.0 - 0.9 * k / (args.points // 2 - 1), 6) for k in range(args.points // 2)]
    sw = loader.load(ROOT / "scenarios" / "ch5-switchable.toml", [
        f'sweeps.fig59.axes={{ "controller_parameters.soft_ratio" = {ratios}, '
        '"controller_parameters.C_hard" = [1320.0, 2380.0] }'])
    cosim = sw.sweeps[0]
    print(f"co-simulated grid: {len(cosim.cases)} points of {sw.simulation.stop_time:g} s at "
          f"{sw.simulation.step * 1e3:g} ms, {os.cpu_count()} CPUs", flush=True)
    design_sweep.run(dataclasses_replace_cases(cosim, 2), sw, Executor(Options(jobs=1)))  # warm-up: the native core's build
    medians = {}
    for jobs in (1, 2):
        times = timed(lambda: design_sweep.run(cosim, sw, Executor(Options(jobs=jobs))), args.cosim_runs)
        line(f"co-simulated grid on {jobs} worker{'s' if jobs > 1 else ''}", times)
        medians[jobs] = statistics.median(times)
        rows.append((f"co-simulated grid {len(cosim.cases)} points, {jobs} workers", medians[jobs], ""))
    speedup = medians[1] / medians[2]
    print(f"{'speed-up, 2 workers against 1 (medians)':<58} {speedup:.2f}x  at least {SPEEDUP_TARGET:g}x: "
          f"{'yes' if speedup >= SPEEDUP_TARGET else 'NO'}", flush=True)
    rows.append(("speed-up 2 workers / 1", speedup, SPEEDUP_TARGET))
    # The same points split in two halves run in two independent processes at once (no pool):
    # the ceiling of this workload on this machine, whatever the scheduler.
    halves = [dataclasses_replace_cases(cosim, len(cosim.cases) // 2, start) for start in (0, len(cosim.cases) // 2)]
    split = statistics.median(_timed_wall(lambda: _in_two_processes(halves, sw)) for _ in range(args.cosim_runs))
    print(f"{'control: the two halves in two independent processes':<58} {medians[1] / split:.2f}x  (this "
          "workload's ceiling here)", flush=True)
    rows.append(("control: the same points in two independent processes / 1 worker", medians[1] / split, ""))
    # The machine's own ceiling: the same fixed busy loop in 1 process, then in 2 at once.
    control = _machine_scaling(n=100_000, runs=1) if args.quick else _machine_scaling()
    print(f"{'control: a busy loop in 2 processes against 1 (machine)':<58} {control:.2f}x  (the most any pool "
          "can get here)", flush=True)
    rows.append(("control: machine scaling, 2 processes / 1", control, ""))

    if args.quick:  # a quick run's figures would overwrite the real ones
        return 0
    out = ROOT / "results" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bench_sweeps.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["benchmark", "median (s, or x)", "budget"])
        writer.writerows(rows)
    return 0


def _busy(n: int) -> float:
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i * i
    return time.perf_counter() - start


def _machine_scaling(n: int = 10_000_000, runs: int = 3) -> float:
    """Throughput of 2 processes running a fixed pure-Python loop at once, against 1 (2.0 on two free cores)."""
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_busy, [1000, 1000]))
        one = statistics.median(_timed_wall(lambda: pool.submit(_busy, n).result()) for _ in range(runs))
        two = statistics.median(_timed_wall(lambda: list(pool.map(_busy, [n, n]))) for _ in range(runs))
    return 2 * one / two


def _timed_wall(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def dataclasses_replace_cases(spec, n, start=0):
    import dataclasses
    return dataclasses.replace(spec, cases=spec.cases[start:start + n])


def _run_serially(spec, sw):
    design_sweep.run(spec, sw, Executor(Options(jobs=1)))


def _in_two_processes(specs, sw) -> None:
    """Each spec's points in a process of its own, both at once (forked, so nothing is re-imported)."""
    import multiprocessing
    processes = [multiprocessing.get_context("fork").Process(target=_run_serially, args=(spec, sw)) for spec in specs]
    for process in processes:
        process.start()
    for process in processes:
        process.join()
        assert process.exitcode == 0


if __name__ == "__main__":
    sys.exit(main())
