"""Benchmarks of the chapter-4 control design, run as a script (pytest does
not collect it: timing belongs in a measurement, not in a test that fails on a
slow machine):

    .venv/bin/python tests/benchmarks/bench_design.py [--runs 21] [--sweep-runs 1]

Times, in wall-clock ms over repeated runs (median, min, max; each
benchmark's first call is timed apart as its warm-up, and the very first
design of the process, which pays for lazy imports, is shown on its own):

- Table 9.1's limited-state design (q1 = 750, q2 = 75, rho = 1, filtered white
  noise alpha = 0.005 at V = 20 m/s), against its 200 ms budget;
- the five-gain full-state Riccati design at the same weights;
- one equal-workspace point of Fig 4.3 (the q2 search) for each law;
- the whole Fig 4.3 sweep (4 laws x 25 points), --sweep-runs times (0 skips it).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run from anywhere without installing

from orchestrator.control import design, models, sweep  # noqa: E402

BUDGET_MS = 200.0  # issue 4: Table 9.1's design in under 0.2 s


def timed(fn, runs: int) -> tuple[float, list[float]]:
    """(warm-up ms, ms of each of `runs` further calls)."""
    t0 = time.perf_counter()
    fn()
    warmup = 1e3 * (time.perf_counter() - t0)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return warmup, times


def report(name: str, warmup: float, times: list[float], budget: float | None = None) -> None:
    line = (f"{name:<48} median {statistics.median(times):9.1f} ms  min {min(times):9.1f}  "
            f"max {max(times):9.1f}  (n = {len(times)}, warm-up {warmup:.1f} ms)")
    if budget is not None:
        line += f"  median under {budget:g} ms: {'yes' if statistics.median(times) < budget else 'NO'}"
    print(line, flush=True)


def table_9_1():
    model = models.active_quarter_car(road="filtered", V=20.0, alpha=0.005)
    return design.limited_state(model, "limited", q1=750.0, q2=75.0, rho=1.0)


def five_gain():
    return design.lqr_full_state(models.active_quarter_car(road="filtered", V=20.0, alpha=0.005), 750.0, 75.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=21, help="timed runs of each design (default 21)")
    parser.add_argument("--sweep-runs", type=int, default=1, help="timed runs of the whole Fig 4.3 sweep "
                                                                  "(default 1, after no warm-up; 0 skips it)")
    parser.add_argument("--quick", action="store_true",
                        help="one short run of each part, as tests/test_benchmarks_quick.py runs it (the timings mean nothing)")
    args = parser.parse_args()
    if args.quick:
        args.runs, args.sweep_runs = 1, 0

    t0 = time.perf_counter()
    result = table_9_1()
    print(f"Table 9.1 design: K2, K3, K4 = {', '.join(f'{k:.4f}' for k in result.gains)} "
          f"(converged {result.converged}, {result.iterations} iterations); "
          f"first call in this process {1e3 * (time.perf_counter() - t0):.1f} ms")
    report("Table 9.1 limited-state design", *timed(table_9_1, args.runs), budget=BUDGET_MS)
    report("five-gain full-state design (Riccati)", *timed(five_gain, args.runs))
    point_runs = 1 if args.quick else max(3, args.runs // 4)
    for law in sweep.FIG43_LAWS:
        report(f"Fig 4.3 point, {law}, q1 = 300",
               *timed(lambda: sweep.equal_workspace(law, [300.0]), point_runs))
    if args.sweep_runs > 0:
        times = []
        for _ in range(args.sweep_runs):
            t0 = time.perf_counter()
            sweep.fig43()
            times.append(1e3 * (time.perf_counter() - t0))
        print(f"{'Fig 4.3 sweep, 4 laws x 25 points':<44} median {statistics.median(times):9.1f} ms  "
              f"min {min(times):9.1f}  max {max(times):9.1f}  (n = {len(times)})")


if __name__ == "__main__":
    main()
