"""Import times of the package (run as a script; pytest does not collect it):

    .venv/bin/python tests/benchmarks/bench_imports.py [--repeats 7]

For `import orchestrator` and `python -m orchestrator --help`: the time spent
importing on their behalf, read from `python -X importtime` as the sum of the
cumulative times of the top-level imports less those the bare interpreter makes
at start-up (site, encodings, ...), and the whole process's wall time beside it.
Medians of --repeats runs, against issue 16's goal of under 0.5 s. (The tests
assert only what is deterministic: that no heavy module is imported;
tests/test_layers.py.)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOAL = 0.5  # s
CASES = {"import orchestrator": ("-c", "import orchestrator"),
         "python -m orchestrator --help": ("-m", "orchestrator", "--help")}
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}


def top_level_imports(*args: str) -> dict[str, float]:
    """Each top-level import of a run -> its cumulative time, s (from -X importtime)."""
    run = subprocess.run([sys.executable, "-X", "importtime", *args], cwd=ROOT, env=ENV, capture_output=True,
                         text=True, check=True)
    times = {}
    for line in run.stderr.splitlines():
        if line.startswith("import time:"):
            _, cumulative, name = line.split("|")
            if cumulative.strip().isdigit() and not name[1:].startswith(" "):  # nested imports are indented
                times[name.strip()] = int(cumulative) * 1e-6
    return times


def wall_time(*args: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=ROOT, env=ENV, capture_output=True, check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--quick", action="store_true",
                        help="one short run of each part, as tests/test_benchmarks_quick.py runs it (the timings mean nothing)")
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats
    start_up = set(top_level_imports("-c", "pass"))
    bare = statistics.median(wall_time("-c", "pass") for _ in range(repeats))
    print(f"{'':32} {'imports (s)':>12} {'process (s)':>12}   < {GOAL} s")
    for label, args in CASES.items():
        imports = statistics.median(sum(t for name, t in top_level_imports(*args).items() if name not in start_up)
                                    for _ in range(repeats))
        wall = statistics.median(wall_time(*args) for _ in range(repeats))
        print(f"{label:32} {imports:12.3f} {wall:12.3f}   {'yes' if imports < GOAL else 'NO'}")
    print(f"{'(bare interpreter: -c pass)':32} {'':12} {bare:12.3f}")


if __name__ == "__main__":
    main()
