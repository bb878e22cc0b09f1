"""The OpenBLAS kernels this CPU can run, for the tests that check a result does not depend
on the kernel numpy's OpenBLAS picks (OPENBLAS_CORETYPE). A kernel is listed only where the
CPU has its instructions: forcing AVX2 kernels on a CPU without AVX2 would crash.

    python tests/blas_kernels.py [--limit N]    # prints the names, space-separated
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from pathlib import Path

#: Kernel -> the CPU flags (/proc/cpuinfo) it needs; OpenBLAS maps Zen onto its Haswell kernels.
KERNELS = {"Haswell": {"avx2", "fma"}, "Sandybridge": {"avx"}, "Prescott": {"sse3"}, "Zen": {"avx2", "fma"}}


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((l for l in text.splitlines() if l.startswith("flags")), "")
    flags = set(line.partition(":")[2].split())
    return flags | ({"sse3"} if "pni" in flags else set())  # Linux names SSE3 "pni"


def available() -> list[str]:
    """The kernels of KERNELS this CPU runs, in that order (none off x86-64)."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return []
    flags = _cpu_flags()
    return [k for k, need in KERNELS.items() if need <= flags]


def core_in_use(kernel: str) -> str:
    """The core OpenBLAS reports when asked for `kernel` (e.g. Prescott -> Katmai), from a
    numpy import under OPENBLAS_VERBOSE=2; "" if it says nothing."""
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel, "OPENBLAS_VERBOSE": "2"}
    err = subprocess.run([sys.executable, "-c", "import numpy"], env=env, capture_output=True, text=True).stderr
    return next((l.split(":", 1)[1].strip() for l in err.splitlines() if l.startswith("Core:")), "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limit", type=int, help="at most this many")
    args = parser.parse_args()
    print(" ".join(available()[:args.limit]))


if __name__ == "__main__":
    main()
