"""Every route by which the project designs a limited-state law, at the thesis's weights,
for the robustness tests (tests/test_design_robustness.py) and the benchmark
(tests/benchmarks/bench_design_routes.py).

Run as a script it designs every route, from its default start and from `--perturbed N`
starts perturbed by up to +-30 %, and prints the results as JSON; the tests run it under
several OpenBLAS kernels (OPENBLAS_CORETYPE) and compare:

    python tests/design_routes.py [--perturbed 20] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from anywhere without installing

from orchestrator.control import design, models  # noqa: E402
from orchestrator.control import half_car as ch  # noqa: E402

#: How far a perturbed start is from the default one: each gain times 1 + U(-0.3, 0.3).
PERTURBATION = 0.3


@dataclass(frozen=True)
class Route:
    """A design route: ``design(K0)`` (K0 None: the default start) and its default ``start()``."""

    name: str
    design: Callable
    start: Callable


def _quarter_car(name, model, q1, q2, q3=0.0):
    def run(K0):
        return design.limited_state(model, "limited", q1, q2, q3=q3, K0=K0)
    return Route(name, run, lambda: design.riccati_start(model, "limited", q1, q2, q3=q3))


def _half_car(name, model, q_tyre, q_suspension, q_body=0.0, held=None):
    q = ch.weights(model, q_tyre, q_suspension, q_body)

    def run(K0):
        if model.road == "exact":
            return ch.exact_delay_design(model, q=q, K0=K0, held=held)
        return ch.limited_state(model, q=q, K0=K0, held=held)
    # the first default start: the thesis's (decoupled quarter cars, or the uncorrelated design)
    return Route(name, run, lambda: ch.default_starts(model, q, 1.0, held)[0])


def routes() -> list[Route]:
    """Chapters 4 and 5 (quarter car), 7 (half car: uncorrelated, Pade [N/N] N = 1..10, the thesis's
    N = 4 set, the exact delay), each at the weights of its published law."""
    out = [
        _quarter_car("quarter car, active, limited state (Table 9.1: q 750 / 75)",
                     models.active_quarter_car(road="filtered"), 750.0, 75.0),
        _quarter_car("quarter car, continuously variable with its spring (section 9.3: q3 0.1)",
                     models.semi_active_quarter_car(), 0.0, 0.0, q3=0.1),
        _half_car("half car, active, uncorrelated (K_AU: q 4700 / 300)",
                  ch.design_model("active", "uncorrelated"), 4700.0, 300.0),
        _half_car("half car, semi-active, uncorrelated (K_SU: q 5750 / 50 / 0.1)",
                  ch.design_model("semi_active", "uncorrelated"), 5750.0, 50.0, 0.1),
    ]
    pade = [("standard", n) for n in range(1, 11)] + [("thesis", 4)]
    out += [_half_car(f"half car, active, Pade {kind} [{n}/{n}] (K_AC: q 5000 / 400)",
                      ch.design_model("active", "pade", order=n, approximation=kind), 5000.0, 400.0,
                      held=ch.FRONT_ON_REAR) for kind, n in pade]
    out.append(_half_car("half car, active, exact delay (q 5000 / 400)", ch.design_model("active", "exact"),
                         5000.0, 400.0, held=ch.FRONT_ON_REAR))
    return out


def perturbed_starts(route: Route, n: int) -> list[np.ndarray]:
    """n starts within +-30 % of the route's default start, each gain scaled on its own; the same
    for every run (the seed is fixed by the route's name)."""
    K0 = np.asarray(route.start(), dtype=float)
    rng = np.random.default_rng(sum(map(ord, route.name)))
    return [K0 * (1.0 + PERTURBATION * rng.uniform(-1.0, 1.0, K0.shape)) for _ in range(n)]


def outcome(result) -> dict:
    """What a design reports: its gains, index, verdict."""
    K = getattr(result, "K", None)
    gains = result.gains if isinstance(result, design.Design) else K
    return {"gains": np.asarray(gains, dtype=float).ravel().tolist(), "J": float(result.J),
            "converged": bool(result.converged), "failure": getattr(result, "failure", "")}


def run(names=None, perturbed=0) -> dict:
    """{route name: {"default": outcome, "perturbed": [outcome, ...]}}."""
    out = {}
    for route in routes():
        if names and route.name not in names:
            continue
        out[route.name] = {"default": outcome(route.design(None)),
                           "perturbed": [outcome(route.design(K0)) for K0 in perturbed_starts(route, perturbed)]}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--perturbed", type=int, default=0, help="perturbed starts per route (default 0)")
    parser.add_argument("--only", nargs="*", help="route names (default: all)")
    args = parser.parse_args()
    json.dump(run(args.only, args.perturbed), sys.stdout)


if __name__ == "__main__":
    main()
