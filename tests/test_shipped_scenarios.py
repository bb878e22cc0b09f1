"""The shipped chapter-3 scenarios reproduce what issue 3 promises: the
passive car within 2% of the exact frequency-domain values, with intervals
that contain them, at 20 m/s (ch3) and at 10, 20 and 30 m/s (ch3-speeds).
One seed each, to keep the suite short; `make scenario` runs all three."""

from __future__ import annotations

import pytest

from conftest import ROOT
from orchestrator.study import load as loader
from orchestrator.study import results
from orchestrator.study.run import run as run_study


def run(name: str, *overrides: str) -> results.StudyResult:
    return run_study(loader.load(ROOT / "scenarios" / f"{name}.toml", ["simulation.seeds=[1]", *overrides]))


def check_against_exact(result: results.SystemResult) -> None:
    assert result.exact is not None, result.spec.name
    for name in ("ACC", "DTL", "SWS"):
        value, lo, hi = result.metrics[name]
        exact = result.exact[name]
        assert value == pytest.approx(exact, rel=0.02), (result.spec.name, name)
        assert lo <= exact <= hi, (result.spec.name, name)


def test_ch3_passive_matches_the_exact_values():
    results = {r.spec.name: r for r in run("ch3").systems}
    check_against_exact(results["passive"])
    assert results["passive-asymmetric"].exact is None  # nonlinear: no frequency-domain value


def test_ch3_speeds_match_the_exact_values_at_each_speed():
    for result in run("ch3-speeds").systems:
        check_against_exact(result)
