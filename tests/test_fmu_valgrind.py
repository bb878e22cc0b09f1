"""Every FMU's full life cycle under valgrind memcheck: zero errors, zero leaks.

tests/c/fmu_fuzz_harness.c in its "simulate" mode (built plain, -g -O1, like the
FMU libraries compiled here from each FMU's shipped sources) makes two
instances, sets every parameter, initialises, runs a few hundred steps with
inputs and input derivatives, reads every variable, saves, serialises,
deserialises and restores FMU states (also across instances, checking
bit-identical continuation), survives a few refusals, resets, initialises
again, terminates and frees everything.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import MODEL_NAMES
from test_fmu_fuzz import build_all, jobs

VALGRIND_ERROR_EXIT = 42
LEAK_KINDS = ("definitely", "indirectly", "possibly")


def valgrind() -> str:
    path = shutil.which("valgrind")
    if path:
        return path
    installable = hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("apt-get")
    if installable:
        pytest.fail("valgrind is not installed, though this machine can install it: "
                    "run `make setup` or .ci/run (they apt-get install valgrind)")
    pytest.skip("valgrind is not installed and cannot be installed here (needs root and apt-get): "
                "the memcheck test did not run")


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return build_all(tmp_path_factory.mktemp("valgrind"), ["-O1", "-g"], "_plain")


def memcheck(tool: str, harness, desc, log) -> dict:
    cmd = [tool, f"--log-file={log}", f"--error-exitcode={VALGRIND_ERROR_EXIT}", "--leak-check=full",
           "--errors-for-leak-kinds=definite,indirect,possible", "--show-leak-kinds=definite,indirect,possible",
           "--track-origins=yes", str(harness), "simulate", str(desc)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    text = log.read_text()
    errors = re.search(r"ERROR SUMMARY: ([\d,]+) errors", text)
    leaks = {}
    for kind in LEAK_KINDS:
        m = re.search(kind + r" lost: ([\d,]+) bytes in ([\d,]+) blocks", text)
        leaks[kind] = int(m.group(1).replace(",", "")) if m else None
    if "All heap blocks were freed -- no leaks are possible" in text:
        leaks = {kind: 0 for kind in LEAK_KINDS}
    return {"returncode": res.returncode, "stdout": res.stdout, "stderr": res.stderr, "log": text,
            "errors": int(errors.group(1).replace(",", "")) if errors else None, "leaks": leaks}


def test_full_simulation_of_every_fmu_is_clean_under_memcheck(plain, tmp_path, capsys):
    tool = valgrind()
    harness, descriptions = plain
    with ThreadPoolExecutor(max_workers=jobs()) as pool:
        results = list(pool.map(lambda d: memcheck(tool, harness, d[1], tmp_path / f"{d[0]}.valgrind.log"),
                                zip(MODEL_NAMES, descriptions)))
    failures, lines = [], []
    for name, r in zip(MODEL_NAMES, results):
        calls = re.search(r"calls=(\d+)", r["stdout"])
        leaks = " ".join(f"{k}_lost={r['leaks'][k]}" for k in LEAK_KINDS)
        lines.append(f"valgrind {name}: errors={r['errors']} {leaks} bytes, "
                     f"calls={calls.group(1) if calls else '?'}, exit={r['returncode']}")
        if (r["returncode"] != 0 or r["errors"] != 0 or any(v != 0 for v in r["leaks"].values())
                or not re.search(r"^simulate \S+ calls=\d+ failures=0$", r["stdout"], re.M)):
            failures.append(f"--- {name} (exit {r['returncode']})\n{r['stdout']}{r['stderr']}\n{r['log'][-8000:]}")
    with capsys.disabled():  # the figures belong in the test log
        print("\n" + "\n".join(lines))
    assert not failures, "\n".join(failures)
