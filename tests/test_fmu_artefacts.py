"""Checks on every built FMU by tools nobody here wrote: the FMI 2.0 XSD,
fmpy's validation and simulator, fmpy's source-FMU compiler, and the symbol
table of the binary against the functions the standard's header declares."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from lxml import etree

from conftest import MODEL_NAMES, fmu_path

FMPY = Path(fmpy.__file__).resolve().parent
SCHEMA = etree.XMLSchema(etree.parse(str(FMPY / "schema" / "fmi2" / "fmi2ModelDescription.xsd")))


def fmi2_function_names() -> set[str]:
    """Every function fmi2Functions.h (the standard's header) declares."""
    header = (FMPY / "c-code" / "fmi2Functions.h").read_text()
    return set(re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+)\s*;", header))


@pytest.fixture(params=MODEL_NAMES)
def fmu(request) -> Path:
    return fmu_path(request.param)


def test_model_description_is_valid_against_the_fmi2_xsd(fmu):
    with zipfile.ZipFile(fmu) as z:
        doc = etree.fromstring(z.read("modelDescription.xml"))
    assert SCHEMA.validate(doc), SCHEMA.error_log


def test_fmpy_validate_finds_no_problems(fmu):
    assert validate_fmu(str(fmu)) == []


def test_guids_are_unique():
    guids = [fmpy.read_model_description(str(fmu_path(n))).guid for n in MODEL_NAMES]
    assert len(set(guids)) == len(guids)


def test_zip_layout(fmu):
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert "modelDescription.xml" in names
    assert all(not n.startswith(("/", "./")) and "\\" not in n for n in names)
    assert f"binaries/linux64/{fmu.stem}.so" in names
    assert "sources/fmu.c" in names
    assert not any(n.endswith(("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")) for n in names)


def test_exports_exactly_the_fmi2_functions(fmu, tmp_path):
    with zipfile.ZipFile(fmu) as z:
        z.extract(f"binaries/linux64/{fmu.stem}.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries" / "linux64" / f"{fmu.stem}.so")],
                         check=True, capture_output=True, text=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[1] in "TtWwDdBbRr"}
    assert exported == fmi2_function_names()
    assert MODEL_EXCHANGE_FUNCTIONS <= exported  # the header's list includes them: said here, not assumed


# The functions only Model Exchange calls (FMI 2.0, section 3.2).
MODEL_EXCHANGE_FUNCTIONS = {"fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
                            "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates",
                            "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
                            "fmi2GetNominalsOfContinuousStates"}


def test_both_interfaces_in_one_archive_with_the_states_declared(fmu):
    """ModelExchange and CoSimulation name the same binary; each continuous state s is a variable
    with a der(s) whose derivative attribute points at it, in ModelStructure/Derivatives order."""
    md = fmpy.read_model_description(str(fmu))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == fmu.stem
    derivatives = [unknown.variable for unknown in md.derivatives]
    assert md.numberOfContinuousStates == len(derivatives)
    for der in derivatives:
        assert der.derivative is not None and der.name == f"der({der.derivative.name})"
        assert der.causality == der.derivative.causality == "local" and der.variability == "continuous"
    assert len({der.derivative.name for der in derivatives}) == len(derivatives)


def test_simulates_standalone_in_fmpy(fmu):
    result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.01)
    assert len(result) == 101
    for name in result.dtype.names:
        assert np.all(np.isfinite(result[name])), name


def test_source_fmu_rebuilt_by_fmpy_gives_the_same_results(fmu, tmp_path):
    # A copy without the shipped binary, so whatever runs afterwards was built from the sources.
    rebuilt = tmp_path / fmu.name
    binary = f"binaries/linux64/{fmu.stem}.so"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != binary:
                dst.writestr(info, src.read(info))
    # the importer's own build (CMake), with all warnings as errors
    subprocess.run([sys.executable, "-m", "fmpy", "compile", "--all-warnings", "--warning-as-error", str(rebuilt)],
                   check=True, capture_output=True)
    with zipfile.ZipFile(rebuilt) as z:
        assert binary in z.namelist()
    kwargs = dict(stop_time=2.0, output_interval=0.002)
    a = simulate_fmu(str(fmu), **kwargs)
    b = simulate_fmu(str(rebuilt), **kwargs)
    for name in a.dtype.names:
        np.testing.assert_allclose(b[name], a[name], rtol=1e-12, atol=1e-15, err_msg=name)
