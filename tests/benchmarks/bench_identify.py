"""identify-road on a large measurements file (issue 19), run as a script; pytest does not collect it:

    .venv/bin/python tests/benchmarks/bench_identify.py [--rows 10000000] [--repeats 5] [--quick]

Writes a CSV of --rows samples at 1 kHz (white noise in each column, about 50 bytes a
row: 490 MB for 10^7 rows) into a temporary folder, removed afterwards, and runs
`python -m orchestrator identify-road` on it: wall time and peak memory (the summed RSS
of the process tree, tests/benchmarks/measured.py), medians of --repeats runs, against
20 s and 1.5 GB; every run's estimates.csv must be the same.

--quick: 10^5 rows, one run, no timing judged.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measured import medians_of_runs  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
WALL_GOAL, RSS_GOAL = 20.0, 1.5e9  # s, bytes
STEP = 0.001  # s
BLOCK = 1 << 20  # rows written at once


def write_measurements(path: Path, rows: int) -> None:
    """A measurements CSV (the README's format, with a note before the header) of `rows` samples."""
    rng = np.random.default_rng(19)
    with open(path, "w", encoding="utf-8") as out:
        out.write("# white noise written by tests/benchmarks/bench_identify.py\n")
        out.write("time,body_acceleration,arm_acceleration,suspension_displacement\n")
        for start in range(0, rows, BLOCK):
            n = min(BLOCK, rows - start)
            block = np.column_stack([(start + np.arange(n)) * STEP, rng.standard_normal(n), rng.standard_normal(n),
                                     1e-3 * rng.standard_normal(n)])
            np.savetxt(out, block, delimiter=",", fmt=("%.3f", "%.8g", "%.8g", "%.8g"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="10^5 rows, one run; no timing judged")
    args = parser.parse_args()
    rows, repeats = (100_000, 1) if args.quick else (args.rows, args.repeats)
    with tempfile.TemporaryDirectory(prefix="bench-identify-") as work:
        csv = Path(work) / "measurements.csv"
        write_measurements(csv, rows)
        size = csv.stat().st_size
        wall, rss, cpu, _ = medians_of_runs(
            "bench_identify", lambda out: [sys.executable, "-m", "orchestrator", "identify-road", str(csv),
                                           "--speed", "20", "--out", str(out)],
            "estimates.csv", Path(work), repeats, cwd=ROOT, env=ENV)
    print(f"identify-road on {rows:.3g} rows ({size / 1e6:.0f} MB): wall {wall:.2f} s (CPU {cpu:.1f} s), "
          f"peak RSS {rss / 1e6:.0f} MB, median of {repeats}; estimates.csv the same in every run")
    if not args.quick:
        print(f"  target wall <= {WALL_GOAL:g} s: {'met' if wall <= WALL_GOAL else 'NOT met'}")
        print(f"  target peak RSS <= {RSS_GOAL / 1e9:g} GB: {'met' if rss <= RSS_GOAL else 'NOT met'}")


if __name__ == "__main__":
    main()
