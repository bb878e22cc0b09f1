"""SSP 1.0 (System Structure and Parameterization) as both directions use it: the
namespaces and names of its files, what a DefaultExperiment says, and validation
against the standard's XSDs (those fmpy ships).

SSP 1.0's DefaultExperiment has only a start and a stop time, so the
communication step, the master's mode and the warm-up go in an annotation of it
(``EXPERIMENT_ANNOTATION``, content in our own namespace ``OURS``). The start and
stop times are the recorded interval; the simulation itself begins ``warm_up``
seconds before the start time. The step is also given in the annotations
OMSimulator (``OMS_ANNOTATION``, on the System) and libcosim
(``OSP_ANNOTATION``, on the DefaultExperiment) read to build a fixed-step master.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import fmpy
from lxml import etree

__all__ = ["SSD", "SSC", "SSV", "OURS", "NS", "PREFIXES", "SSD_NAME", "FMU_TYPE", "EXPERIMENT_ANNOTATION", "UNCONNECTED_ANNOTATION",
           "NAMES_ANNOTATION", "OMS", "OSP", "OMS_ANNOTATION", "OSP_ANNOTATION", "SCHEMA_DIR", "Experiment", "validate"]

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: The namespace of our own annotation content (SSP leaves annotations to each tool).
OURS = "urn:suspension-cosim:ssp"
#: OpenModelica's (OMSimulator) and the Open Simulation Platform's (libcosim) annotation namespaces.
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "sc": OURS, "oms": OMS, "osp": OSP}
#: Each namespace's usual prefix, for messages.
PREFIXES = {uri: prefix for prefix, uri in NS.items()}

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: The DefaultExperiment annotation that carries what SSP 1.0 has no attribute for.
EXPERIMENT_ANNOTATION = "suspension-cosim.experiment"
#: The System annotation listing the inputs left unconnected on purpose (System.unconnected).
UNCONNECTED_ANNOTATION = "suspension-cosim.unconnected"
#: The System annotation giving the scenario's name of each element whose SSD name differs (ssp.names).
NAMES_ANNOTATION = "suspension-cosim.names"
#: The annotation types OMSimulator and libcosim read their master from.
OMS_ANNOTATION = "org.openmodelica"
OSP_ANNOTATION = "com.opensimulationplatform"
SCHEMA_DIR = Path(fmpy.__file__).resolve().parent / "ssp" / "schema"


@dataclass(frozen=True)
class Experiment:
    """What an SSP says about running it; None where it says nothing. start_time and
    stop_time bound the record; the simulation begins warm_up seconds earlier."""

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    mode: str | None = None
    warm_up: float | None = None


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

