"""Benchmarks of the chapter-7 half-car designs, run as a script (pytest does not
collect it: timing belongs in a measurement, not in a test):

    .venv/bin/python tests/benchmarks/bench_half_car_design.py [--runs 7]

Times, in wall-clock ms over repeated runs (median, min, max; each benchmark's
first call is timed apart as its warm-up):

- the uncorrelated K_AU design (q = 4700 tyre, 300 suspension, rho = 1, filtered
  white noise alpha = 0.005, V = 20 m/s; decoupled quarter-car start, trust-region Newton);
- the exact-delay design (q = 5000, 400, front gains on rear measurements held at
  zero; frequency-domain index with its analytic gradient and Hessian, the better
  of two starts: the uncorrelated design at the same weights, the Pade Riccati law);
- one exact-delay index evaluation (J and gradient) at K_AC, and the Pade-[4/4]
  model design at K_AC's weights, for scale.

On a machine shared with other jobs the multithreaded BLAS can stall small
products; OPENBLAS_NUM_THREADS=1 gives steadier figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run from anywhere without installing

from bench_design import report, timed  # noqa: E402 (this folder: the same timing and line format)
from orchestrator.control import half_car as ch  # noqa: E402
from orchestrator.data import thesis_tables  # noqa: E402

K_AC = np.array(thesis_tables()["eq7.49.K_AC"]["K"])  # eq 7.49 as printed


def k_au():
    return ch.limited_state(ch.design_model("active", "uncorrelated", V=20.0, alpha=0.005),
                            q_tyre=4700.0, q_suspension=300.0, rho=1.0)


def exact():
    return ch.exact_delay_design(q_tyre=5000.0, q_suspension=400.0, V=20.0, alpha=0.005)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=7, help="timed runs of each design (default 7)")
    parser.add_argument("--quick", action="store_true",
                        help="one short run of each part, as tests/test_benchmarks_quick.py runs it (the timings mean nothing)")
    args = parser.parse_args()
    if args.quick:
        args.runs = 1

    d = k_au()
    print(f"K_AU design: J = {d.J:.6f}, |grad| = {d.grad_norm:.2e}, converged {d.converged}, "
          f"{d.iterations} iterations\n{np.array2string(d.K, precision=4, suppress_small=True)}")
    t0 = time.perf_counter()
    e = exact()
    exact_ms = 1e3 * (time.perf_counter() - t0)
    print(f"exact-delay design: J_exact = {e.J:.6f}, |grad| = {e.grad_norm:.2e}, converged {e.converged}, "
          f"{e.iterations} iterations\n{np.array2string(e.K, precision=4, suppress_small=True)}")
    report("K_AU design (uncorrelated, limited state)", *timed(k_au, args.runs))
    if args.quick:  # the design takes seconds: its one call above is the quick mode's one run
        report("exact-delay design (q = 5000, 400)", exact_ms, [exact_ms])
    else:
        report("exact-delay design (q = 5000, 400)", *timed(exact, args.runs))
    model = ch.design_model("active", "exact")
    report("exact-delay index + gradient at K_AC",
           *timed(lambda: ch.exact_delay_index(model, K_AC, q_tyre=5000.0, q_suspension=400.0), 10 * args.runs))
    pade = ch.design_model("active", "pade", order=4)
    report("Pade [4/4] design (q = 5000, 400)",
           *timed(lambda: ch.limited_state(pade, 5000.0, 400.0, held=ch.FRONT_ON_REAR), args.runs))


if __name__ == "__main__":
    main()
