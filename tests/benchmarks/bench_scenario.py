"""The command line's speed (issue 19), run as a script; pytest does not collect it:

    .venv/bin/python tests/benchmarks/bench_scenario.py [--repeats 5] [--quick]

- `python -m orchestrator run scenarios/condB.toml` (what `make scenario NAME=condB` runs,
  FMUs built): wall time and peak memory, the summed RSS of the process and its workers
  (tests/benchmarks/measured.py), medians of --repeats runs, against 6 s and 400 MB, with the
  summed PSS beside it (judged by no target); every run's metrics.csv must be the same.
- `python -m orchestrator --help`: wall time, median of --repeats runs, against 0.3 s.

--quick runs condB for 30 s of road and one seed (two batches), once each, and judges no timing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measured import medians_of_runs  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
SCENARIO = ROOT / "scenarios" / "condB.toml"
WALL_GOAL, RSS_GOAL, HELP_GOAL = 6.0, 400e6, 0.3  # s, bytes, s
QUICK = ["--set", "simulation.duration=30", "--set", "simulation.seeds=[1]", "--set", "analysis.batches=2"]


def verdict(met: bool) -> str:
    return "met" if met else "NOT met"


def run_condb(repeats: int, extra: list[str]) -> None:
    with tempfile.TemporaryDirectory(prefix="bench-scenario-") as work:
        wall, rss, cpu, pss = medians_of_runs(
            "bench_scenario", lambda out: [sys.executable, "-m", "orchestrator", "run", str(SCENARIO), "--out",
                                           str(out), "--quiet", *extra],
            "metrics.csv", Path(work), repeats, cwd=ROOT, env=ENV)
    print(f"condB run{' (quick)' if extra else ''}: wall {wall:.2f} s (CPU {cpu:.1f} s), peak RSS (process + workers) "
          f"{rss / 1e6:.0f} MB (summed PSS {pss / 1e6:.0f} MB), median of {repeats}; metrics.csv the same in every run")
    if not extra:
        print(f"  target wall <= {WALL_GOAL:g} s: {verdict(wall <= WALL_GOAL)}")
        print(f"  target peak RSS <= {RSS_GOAL / 1e6:.0f} MB: {verdict(rss <= RSS_GOAL)}")


def run_help(repeats: int, judged: bool) -> None:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "orchestrator", "--help"], cwd=ROOT, env=ENV, capture_output=True,
                       check=True)
        times.append(time.perf_counter() - start)
    median = statistics.median(times)
    print(f"python -m orchestrator --help: {median:.3f} s, median of {repeats}")
    if judged:
        print(f"  target < {HELP_GOAL:g} s: {verdict(median < HELP_GOAL)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="30 s of road, one seed, one run; no timing judged")
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats
    run_condb(repeats, QUICK if args.quick else [])
    run_help(repeats, judged=not args.quick)


if __name__ == "__main__":
    main()
