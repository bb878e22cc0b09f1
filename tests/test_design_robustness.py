"""Every design route converges to the same law from starts around its default, and under
every OpenBLAS kernel this CPU can run: the search (orchestrator/control/search.py) is
robust by construction, not by restarts that happen to work on one machine.

The routes (tests/design_routes.py): chapters 4 and 5 (quarter car), 7 (half car:
uncorrelated active and semi-active, Pade [N/N] for N = 1..10, the thesis's N = 4 set,
the exact delay), each at its published law's weights.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import blas_kernels
import design_routes

HERE = Path(__file__).resolve().parent
PERTURBED = 20

#: Routes whose index has no stabilising optimum at these weights: on the [2/2] and [3/3]
#: models J falls toward the edge of the stabilising set (a closed-loop mode the single,
#: Pade-delayed road noise does not excite) or as the gains grow.
NO_OPTIMUM = {f"half car, active, Pade standard [{n}/{n}] (K_AC: q 5000 / 400)" for n in (2, 3)}

NAMES = [r.name for r in design_routes.routes()]


def _relative_gap(K, reference):
    """Largest gain difference relative to each gain's scale max(|K_i|, 1e-3 max|K|), the search's own."""
    K, reference = np.asarray(K), np.asarray(reference)
    return float(np.max(np.abs(K - reference) / np.maximum(np.abs(reference), 1e-3 * np.max(np.abs(reference)))))


@pytest.fixture(scope="module")
def here():
    """Every route from its default start and 20 perturbed starts, in this process's kernel."""
    return design_routes.run(perturbed=PERTURBED)


def test_the_route_table_covers_every_design_route():
    assert len(NAMES) == 16 and NO_OPTIMUM <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_perturbed_starts_converge_to_the_same_law(here, name):
    """20 starts within +-30 % of the default one: the same J to 1e-6 relative (in fact ~1e-13)
    and the same gains to 1e-6 of their scale, or, where no stabilising optimum exists, that
    verdict from every start."""
    default, perturbed = here[name]["default"], here[name]["perturbed"]
    assert len(perturbed) == PERTURBED
    if name in NO_OPTIMUM:
        assert not default["converged"] and not any(p["converged"] for p in perturbed)
        assert default["failure"].startswith("no stabilising optimum found in ")
        return
    assert default["converged"] and default["failure"] == ""
    for p in perturbed:
        assert p["converged"]
        assert abs(p["J"] / default["J"] - 1.0) < 1e-6
        assert _relative_gap(p["gains"], default["gains"]) < 1e-6


def _under(kernel: str) -> dict:
    # one BLAS thread each: two such processes share the two cores without spinning on each other
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel, "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, str(HERE / "design_routes.py"), "--perturbed", str(PERTURBED)], env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def kernels():
    names = blas_kernels.available()
    if len(names) < 2:
        pytest.skip("this CPU runs fewer than two selectable OpenBLAS kernels (not x86-64)")
    with ThreadPoolExecutor(max_workers=2) as pool:   # one subprocess per core
        return dict(zip(names, pool.map(_under, names)))


def test_the_kernels_are_really_in_use():
    """OPENBLAS_CORETYPE takes effect (numpy's OpenBLAS is built for every kernel): at least
    two distinct cores among those the comparison runs under."""
    cores = {blas_kernels.core_in_use(k) for k in blas_kernels.available()}
    if len(blas_kernels.available()) < 2:
        pytest.skip("fewer than two selectable OpenBLAS kernels")
    assert len(cores - {""}) >= 2, cores


@pytest.mark.parametrize("name", NAMES)
def test_designs_do_not_depend_on_the_blas_kernel(here, kernels, name):
    """Under each kernel (Prescott, Sandybridge, Haswell, Zen where the CPU has them): the same
    verdict as here, the same gains to 1e-6 of their scale, and every perturbed start at the
    same J to 1e-6."""
    mine = here[name]["default"]
    for kernel, result in kernels.items():
        theirs = result[name]
        assert theirs["default"]["converged"] == mine["converged"], kernel
        assert [p["converged"] for p in theirs["perturbed"]] == [p["converged"] for p in here[name]["perturbed"]], \
            kernel
        if mine["converged"]:
            assert _relative_gap(theirs["default"]["gains"], mine["gains"]) < 1e-6, kernel
            assert abs(theirs["default"]["J"] / mine["J"] - 1.0) < 1e-10, kernel
            for p in theirs["perturbed"]:
                assert abs(p["J"] / mine["J"] - 1.0) < 1e-6, kernel
