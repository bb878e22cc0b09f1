"""Run every shipped scenario at reduced length on two versions of the project and diff the
CSV files they write (metrics.csv, curves.csv, the sweep tables): a refactoring must leave
them identical.

    python tests/scenario_diff.py --old REV [--new REV | working tree] [--only NAME ...]

Each version is checked out into its own git worktree under --work (default
build/scenario-diff), its FMUs built there with this interpreter, and every scenario run
from that tree with `python -m orchestrator run` and the overrides in REDUCED (short
records, one or two seeds, the batch count that the short record allows). Prints one line
per scenario (identical / differs, with the first differing cells) and exits 1 on any
difference.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

#: Overrides making each scenario quick: 40.96 s records in 3 batches (13.65 s each, two
#: periods of 0.15 Hz) and two seeds; ch7-step's 2.3 s step response is short already.
REDUCED = ["simulation.duration=40.96", "simulation.warmup=2.0", "analysis.batches=3",
           "simulation.seeds=[1, 2]"]
UNCHANGED = {"ch7-step"}


def checkout(rev: str | None, work: Path) -> Path:
    """A tree holding `rev` (None: this working tree), with its FMUs built."""
    if rev is None:
        tree = ROOT
    else:
        tree = work / f"tree-{rev}"
        if not tree.exists():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
                           check=True, capture_output=True)
    subprocess.run(["make", "-C", str(tree), "fmus", "STAMP=", f"PY={sys.executable}"],
                   check=True, capture_output=True)
    return tree


def run_all(tree: Path, out: Path, names: list[str], reuse: bool) -> dict[str, str]:
    """Run each scenario from `tree` into out/<name>; returns name -> exit status and error.
    With `reuse`, a scenario already run into `out` (its status.json entry) is not rerun."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    record = out / "status.json"
    status = json.loads(record.read_text()) if reuse and record.exists() else {}
    for name in names:
        if name in status:
            continue
        target = out / name
        shutil.rmtree(target, ignore_errors=True)
        overrides = [] if name in UNCHANGED else [a for o in REDUCED for a in ("--set", o)]
        done = subprocess.run([sys.executable, "-m", "orchestrator", "run", f"scenarios/{name}.toml",
                               "--out", str(target), "--quiet", *overrides],
                              cwd=tree, env=env, capture_output=True, text=True)
        status[name] = f"exit {done.returncode}" + (f": {done.stderr.strip()[-300:]}" if done.returncode else "")
        out.mkdir(parents=True, exist_ok=True)
        record.write_text(json.dumps(status, indent=1))
    return status


def first_differences(old: Path, new: Path, limit: int = 3) -> list[str]:
    """The first differing cells of two CSV files, or why they cannot be compared."""
    a, b = pd.read_csv(old, dtype=str), pd.read_csv(new, dtype=str)
    if list(a.columns) != list(b.columns):
        return [f"columns {list(a.columns)} != {list(b.columns)}"]
    if a.shape != b.shape:
        return [f"{a.shape[0]} rows != {b.shape[0]} rows"]
    cells = [(r, c, a.iat[r, c], b.iat[r, c]) for r, c in zip(*(a.fillna("") != b.fillna("")).to_numpy().nonzero())]
    return [f"row {r} {a.columns[c]}: {x} -> {y}" for r, c, x, y in cells[:limit]]


def compare(old: Path, new: Path, name: str) -> list[str]:
    """What differs between two results folders of one scenario, CSV by CSV."""
    files = sorted({p.relative_to(old / name) for p in (old / name).rglob("*.csv")}
                   | {p.relative_to(new / name) for p in (new / name).rglob("*.csv")})
    problems = []
    for rel in files:
        a, b = old / name / rel, new / name / rel
        if not (a.exists() and b.exists()):
            problems.append(f"{rel}: only in {'old' if a.exists() else 'new'}")
        elif a.read_bytes() != b.read_bytes():
            problems.append(f"{rel}: " + "; ".join(first_differences(a, b) or ["formatting differs"]))
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="git revision of the old code")
    parser.add_argument("--new", help="git revision of the new code (default: this working tree)")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "scenario-diff")
    parser.add_argument("--only", nargs="*", help="scenario names (default: every file in scenarios/)")
    args = parser.parse_args(argv)
    names = args.only or sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    # the old revision's results are kept and reused (it does not change); the new are rerun
    old_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.old],
                             check=True, capture_output=True, text=True).stdout.strip()
    old_out, new_out = args.work / f"old-{old_rev}", args.work / "new"
    runs = {"old": run_all(checkout(old_rev, args.work), old_out, names, reuse=True),
            "new": run_all(checkout(args.new, args.work), new_out, names, reuse=False)}
    differing = 0
    for name in names:
        if runs["old"][name] != runs["new"][name]:
            problems = [f"old {runs['old'][name]}; new {runs['new'][name]}"]
        else:
            problems = compare(old_out, new_out, name)
        csvs = len(list((new_out / name).rglob("*.csv")))
        verdict = "differs: " + " | ".join(problems) if problems else f"identical ({csvs} CSV files, {runs['new'][name]})"
        print(f"{name:16s} {verdict}")
        differing += bool(problems)
    print(f"{len(names) - differing} of {len(names)} scenarios identical")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
