"""The time of every design route (tests/design_routes.py) before and after a change of the
search, measured in one run of this script (timings are measured here, never asserted in
tests):

    .venv/bin/python tests/benchmarks/bench_design_routes.py [--runs 5] [--before REV]

REV (default: the last commit with the BFGS search) is exported with `git archive` into a
temporary folder and the same route table is timed there and in this tree, each in its own
process, with one BLAS thread (a median of --runs designs per route; the first design of
each route is timed apart as its warm-up). The table gives both medians, their ratio and
each side's verdict (converged or not, J), so a faster route that converged less is seen.
results/bench/bench_design_routes.csv gets the rows.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[2]

#: The last commit whose limited-state searches were BFGS with restarts.
BFGS = "d8b3364"


def measure(runs: int) -> dict:
    """{route: {"warmup_ms", "median_ms", "converged", "J"}} of the tree this file is in."""
    sys.path.insert(0, str(HERE.parents[1]))
    import design_routes  # noqa: E402 (the tests folder of this tree; it puts this tree first)

    out = {}
    for route in design_routes.routes():
        t0 = time.perf_counter()
        result = route.design(None)
        warmup = 1e3 * (time.perf_counter() - t0)
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            route.design(None)
            times.append(1e3 * (time.perf_counter() - t0))
        out[route.name] = {"warmup_ms": warmup, "median_ms": statistics.median(times),
                           "converged": bool(result.converged), "J": float(result.J)}
    return out


def _run(tree: Path, runs: int) -> dict:
    script = tree / "tests" / "benchmarks" / HERE.name
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, str(script), "--measure", "--runs", str(runs)], env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"error: timing the routes in {tree} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout)


def _export(rev: str, into: Path) -> Path:
    """The tree at rev, with this tree's route table and this script (the routes call only
    the design API both sides have)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True)
    if archive.returncode != 0:
        raise SystemExit(f"error: --before {rev}: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    (into / "tests" / "benchmarks").mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "tests" / "design_routes.py", into / "tests" / "design_routes.py")
    shutil.copy(HERE, into / "tests" / "benchmarks" / HERE.name)
    return into


def _verdict(r: dict) -> str:
    return f"{'converged' if r['converged'] else 'NOT converged'}, J {r['J']:.10g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="timed designs per route and side (default 5)")
    parser.add_argument("--before", default=BFGS, metavar="REV", help=f"the tree to compare with (default {BFGS})")
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)  # one side, as JSON
    parser.add_argument("--quick", action="store_true",
                        help="one design per route in this tree and in HEAD, as tests/test_benchmarks_quick.py "
                             "runs it (the timings mean nothing)")
    args = parser.parse_args()
    if args.quick:
        args.runs, args.before = 1, "HEAD"
    if args.measure:
        json.dump(measure(args.runs), sys.stdout)
        return
    with tempfile.TemporaryDirectory(prefix="bench-design-") as tmp:
        before = _run(_export(args.before, Path(tmp)), args.runs)
    after = _run(ROOT, args.runs)
    rows = []
    print(f"design routes, median of {args.runs} (ms), before = {args.before}, after = this tree, one BLAS thread")
    for name, a in after.items():
        b = before.get(name)
        ratio = b["median_ms"] / a["median_ms"] if b else float("nan")
        print(f"{name:<78} before {b['median_ms'] if b else float('nan'):8.1f}  after {a['median_ms']:8.1f}  "
              f"before/after {ratio:5.2f}\n{'':<4}before: {_verdict(b) if b else '-'}; after: {_verdict(a)}")
        rows.append({"route": name, "before_ms": b["median_ms"] if b else "", "after_ms": a["median_ms"],
                     "before_converged": b["converged"] if b else "", "after_converged": a["converged"],
                     "before_J": b["J"] if b else "", "after_J": a["J"]})
    if args.quick:  # a quick run's figures would overwrite the real ones
        return
    out = ROOT / "results" / "bench" / "bench_design_routes.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
