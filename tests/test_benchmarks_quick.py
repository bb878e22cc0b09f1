"""Every benchmark of `make bench` runs once in its quick mode (--quick: short
durations, one repeat, nothing written), so none can rot unnoticed again, as
tests/benchmarks/monolithic/ did when fmu_initial_values changed. Nothing
here asserts a timing: a benchmark's own checks of its results (that loop
(e), the monolithic loop and the native core agree) make it exit non-zero,
and that is what fails the test."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT, fmu_path

BENCHMARKS = sorted(p.name for p in (ROOT / "tests" / "benchmarks").glob("bench_*.py"))


def run_quick(script: str) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, str(ROOT / "tests" / "benchmarks" / script), "--quick"], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{script} --quick failed ({done.returncode}):\n{done.stdout[-3000:]}\n" \
                                 f"{done.stderr[-3000:]}"
    return done.stdout


def test_make_bench_runs_every_benchmark():
    """A benchmark file that `make bench` does not run would rot unseen: each is in both lists."""
    makefile = (ROOT / "Makefile").read_text()
    assert sorted(re.findall(r"tests/benchmarks/(bench_\w+\.py)", makefile)) == BENCHMARKS


@pytest.mark.parametrize("script", [b for b in BENCHMARKS if b != "bench_stepping.py"])
def test_benchmark_runs_quickly(script):
    run_quick(script)


def test_stepping_benchmark_checks_every_system():
    """The stepping benchmark builds the monolithic loop and the three loops (e), runs them beside
    the native core and checks their results; each system's target is printed with its verdict and
    the range of its rounds' ratios."""
    for name in ("Road", "QuarterCarSemiActive", "Karnopp", "QuarterCarActive", "StateFeedback", "HalfCarActive",
                 "HalfCarLimitedState"):
        fmu_path(name)
    out = run_quick("bench_stepping.py")
    targets = re.findall(r"^target native <= 1\.5x \(e\), (.+): [\d.]+x, (met|NOT met) \(rounds [\d.]+-[\d.]+x\)$", out,
                         re.M)
    assert [system for system, _ in targets] == ["road + semi-active car + Karnopp",
                                                 "road + active car + StateFeedback",
                                                 "road + half car + HalfCarLimitedState"]
    checks = re.findall(r"^loop \(e\) and native core, .+: (bit-identical|max \|difference\| .+)$", out, re.M)
    assert len(checks) == 3
    assert "monolithic loop and native core, road + semi-active car + Karnopp: bit-identical" in out
