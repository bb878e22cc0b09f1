"""Fuzzing every FMU through the FMI 2.0 API under AddressSanitizer and
UndefinedBehaviorSanitizer (tests/c/fmu_fuzz_harness.c, "fuzz" mode).

The FMUs are found at test time (models/*/variables.toml, built into fmus/*.fmu);
each one's shipped sources (sources/fmu.c) are compiled into a sanitized shared
library, and the harness dlopens all of them and drives each one with random
legal and illegal call sequences and values from a fixed seed, checking the
invariants listed at the top of the harness. Any sanitizer report, crash or
invariant violation fails the test.

The helpers here (unpacking, describing and compiling an FMU) are shared with
tests/test_fmu_valgrind.py.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from lxml import etree

from conftest import MODEL_NAMES, fmu_path

ROOT = Path(__file__).resolve().parent.parent
HARNESS_SRC = ROOT / "tests" / "c" / "fmu_fuzz_harness.c"
SANITIZE = ["-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer"]
SEED = 20240611
TOTAL_CALLS = 3_000_000  # across every FMU; at least 10^6 are required
SANITIZER_REPORT = re.compile(r"(ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:|"
                              r"UndefinedBehaviorSanitizer|SUMMARY: \w+Sanitizer)")


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).resolve().parent / "c-code"


def jobs() -> int:
    return max(1, min(os.cpu_count() or 1, 4))


def unpack_sources(name: str, root: Path) -> Path:
    """Extract an FMU's modelDescription.xml and sources/ into root/name."""
    folder = root / name
    if folder.exists():
        shutil.rmtree(folder)
    with zipfile.ZipFile(fmu_path(name)) as z:
        members = [m for m in z.namelist() if m == "modelDescription.xml" or m.startswith("sources/")]
        assert "sources/fmu.c" in members, f"{name}.fmu carries no sources/fmu.c"
        z.extractall(folder, members)
    return folder


def describe(folder: Path, library: Path) -> Path:
    """Write the harness's description of the FMU from its modelDescription.xml."""
    md = etree.parse(str(folder / "modelDescription.xml")).getroot()
    cs = md.find("CoSimulation")
    lines = [f"name {cs.get('modelIdentifier')}", f"guid {md.get('guid')}", f"lib {library}",
             f"maxorder {cs.get('maxOutputDerivativeOrder', '0')}",
             f"interp {1 if cs.get('canInterpolateInputs') == 'true' else 0}",
             f"states {len(md.findall('ModelStructure/Derivatives/Unknown'))}",
             f"indicators {md.get('numberOfEventIndicators', '0')}"]
    for cat in md.iterfind("LogCategories/Category"):
        lines.append(f"category {cat.get('name')}")
    enum_range = {}
    for st in md.iterfind("TypeDefinitions/SimpleType"):
        values = [int(i.get("value")) for i in st.iterfind("Enumeration/Item")]
        if values:
            enum_range[st.get("name")] = (min(values), max(values))
    described = set()
    for sv in md.iterfind("ModelVariables/ScalarVariable"):
        elem = sv[0]
        kind = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B", "String": "S"}[elem.tag]
        if (kind, sv.get("valueReference")) in described:
            continue  # an alias (an Enumeration's Integer alias): the same value to the FMU, described once
        described.add((kind, sv.get("valueReference")))
        lo, hi = elem.get("min"), elem.get("max")
        if elem.tag == "Enumeration" and elem.get("declaredType") in enum_range:
            elo, ehi = enum_range[elem.get("declaredType")]
            lo = lo if lo is not None else str(elo)
            hi = hi if hi is not None else str(ehi)
        start = elem.get("start")
        if start is None or kind == "S":
            start = "-"
        elif kind == "B":
            start = "1" if start == "true" else "0"
        lines.append(" ".join([
            "var", sv.get("valueReference"), kind, sv.get("causality", "local"),
            sv.get("variability", "continuous"),
            "1" if lo is not None else "0", lo if lo is not None else "0",
            "1" if hi is not None else "0", hi if hi is not None else "0",
            start, sv.get("name")]))
    path = folder / "harness.desc"
    path.write_text("\n".join(lines) + "\n")
    return path


def compile_library(folder: Path, out: Path, flags: list[str]) -> None:
    """The FMU's sources/fmu.c as a shared library, the way fmu_build.py does it, with other flags."""
    src = folder / "sources"
    cmd = ["gcc", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", *flags,
           f"-I{src}", f"-I{fmi_headers()}", str(src / "fmu.c"), "-o", str(out), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)} failed:\n{res.stderr}"


def compile_harness(out: Path, flags: list[str]) -> None:
    cmd = ["gcc", "-std=gnu11", "-Wall", "-Wextra", "-Werror", *flags, f"-I{fmi_headers()}", str(HARNESS_SRC),
           "-o", str(out), "-ldl", "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)} failed:\n{res.stderr}"


def build_all(root: Path, flags: list[str], suffix: str) -> tuple[Path, list[Path]]:
    """Harness and one library per FMU, compiled in parallel; returns (harness, descriptions)."""
    root.mkdir(parents=True, exist_ok=True)
    assert MODEL_NAMES, "no models found under models/"
    folders = [unpack_sources(name, root) for name in MODEL_NAMES]
    harness = root / f"fmu_fuzz_harness{suffix}"
    with ThreadPoolExecutor(max_workers=jobs()) as pool:
        futures = [pool.submit(compile_harness, harness, flags)]
        libs = []
        for name, folder in zip(MODEL_NAMES, folders):
            lib = folder / f"{name}{suffix}.so"
            libs.append(lib)
            futures.append(pool.submit(compile_library, folder, lib, flags))
        for fut in futures:
            fut.result()
    return harness, [describe(folder, lib) for folder, lib in zip(folders, libs)]


def sanitizer_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = ("detect_leaks=1:halt_on_error=1:exitcode=99:abort_on_error=0:"
                           "strict_string_checks=1:detect_invalid_pointer_pairs=0:check_initialization_order=1")
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1:exitcode=98"
    env["LSAN_OPTIONS"] = "exitcode=97"
    return env


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    return build_all(tmp_path_factory.mktemp("fuzz"), ["-O1", "-g", *SANITIZE], "_asan")


def test_fuzz_every_fmu_under_asan_and_ubsan(sanitized, tmp_path, capsys):
    harness, descriptions = sanitized
    per_fmu = -(-TOTAL_CALLS // len(descriptions))
    cmd = [str(harness), "fuzz", str(SEED), str(per_fmu), str(jobs()), *map(str, descriptions)]
    env = sanitizer_env()
    env["TMPDIR"] = str(tmp_path)  # the harness writes its few scratch files there
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    with capsys.disabled():  # the figures belong in the test log
        print("\n" + res.stdout.rstrip())
    report = SANITIZER_REPORT.search(res.stderr)
    assert not report, f"sanitizer report:\n{res.stderr[-20000:]}"
    assert "VIOLATION" not in res.stderr and "CRASH" not in res.stderr, res.stderr[-20000:]
    assert res.returncode == 0, f"exit status {res.returncode}\n{res.stderr[-20000:]}"
    lines = {m.group(1): m.group(0) for m in re.finditer(r"^fmu (\S+) .*$", res.stdout, re.M)}
    assert sorted(lines) == sorted(MODEL_NAMES), res.stdout
    for name, line in lines.items():
        assert " crashes=0" in line and " violations=0 " in line, line
        # Model Exchange sequences reached continuous time and events, not only refusals
        me = dict(re.findall(r" (me_\w+)=(\d+)", line))
        assert int(me["me_calls"]) > 0 and int(me["me_steps"]) > 0 and int(me["me_events"]) > 0, line
    total = re.search(r"^total fmus=(\d+) calls=(\d+) ok=(\d+) refusals=(\d+) violations=(\d+) crashes=(\d+)$",
                      res.stdout, re.M)
    assert total, res.stdout
    fmus, calls, ok, refusals, violations, crashes = map(int, total.groups())
    assert fmus == len(MODEL_NAMES)
    assert calls >= 1_000_000
    assert violations == 0 and crashes == 0
    assert ok > 0 and refusals > 0  # both paths exercised
