"""SSP 1.0 (System Structure and Parameterization) as both directions use it: the
namespaces and names of its files, what a DefaultExperiment says, and validation
against the standard's XSDs (those fmpy ships).

SSP 1.0's DefaultExperiment has only a start and a stop time, so the
communication step and the master's mode go in an annotation of it
(``EXPERIMENT_ANNOTATION``, content in our own namespace ``OURS``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import fmpy
from lxml import etree

__all__ = ["SSD", "SSC", "SSV", "OURS", "NS", "PREFIXES", "SSD_NAME", "FMU_TYPE", "EXPERIMENT_ANNOTATION", "UNCONNECTED_ANNOTATION",
           "SCHEMA_DIR", "Experiment", "validate"]

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: The namespace of our own annotation content (SSP leaves annotations to each tool).
OURS = "urn:suspension-cosim:ssp"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "sc": OURS}
#: Each namespace's usual prefix, for messages.
PREFIXES = {uri: prefix for prefix, uri in NS.items()}

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: The DefaultExperiment annotation that carries what SSP 1.0 has no attribute for.
EXPERIMENT_ANNOTATION = "suspension-cosim.experiment"
#: The System annotation listing the inputs left unconnected on purpose (System.unconnected).
UNCONNECTED_ANNOTATION = "suspension-cosim.unconnected"
SCHEMA_DIR = Path(fmpy.__file__).resolve().parent / "ssp" / "schema"


@dataclass(frozen=True)
class Experiment:
    """What an SSP says about running it; None where it says nothing."""

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    mode: str | None = None


@lru_cache(maxsize=None)
def _schema(kind: str) -> etree.XMLSchema:
    files = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / files[kind])))


def _readable(text: str) -> str:
    """lxml's messages with namespace URIs written as the usual prefixes."""
    for uri, prefix in PREFIXES.items():
        text = text.replace("{%s}" % uri, prefix + ":")
    return text


def validate(document, kind: str = "ssd") -> list[str]:
    """Errors of an SSD ("ssd") or SSV ("ssv") document or element against the
    SSP 1.0 XSDs that fmpy ships, as 'line N: message'; [] when valid."""
    schema = _schema(kind)
    if schema.validate(document):
        return []
    return [f"line {e.line}: {_readable(e.message)}" for e in schema.error_log]

