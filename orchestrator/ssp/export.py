"""SSP 1.0 export: a System, or one system of a scenario, as an ``.ssp`` archive.

The archive holds ``SystemStructure.ssd``, every FMU once under ``resources/``,
and each component's parameter values as an SSV parameter set
(``resources/<component>.ssv``, all named alike, bound to their component). The
same system gives the same archive bytes, and an archive appears complete or not
at all.

What other tools need to import it unchanged: element and system names that are
identifiers (ssp.names; the scenario's names kept in NAMES_ANNOTATION and as each
component's description), the fixed-step master in OMSimulator's and libcosim's
annotations, and every Enumeration written as its Integer alias (connectors and
parameters, ssv:Integer: FMI 2.0 sets an enumeration with fmi2SetInteger, and
libcosim and ecos read no ssc:/ssv:Enumeration).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from urllib.parse import quote

from lxml import etree

from orchestrator.errors import ConfigError
from orchestrator.files import replaced_whole
from orchestrator.fmi.aliases import integer_alias
from orchestrator.fmi.master import MODES
from orchestrator.fmi.system import Component, System, check_parameter, did_you_mean, model_description, split_name
from orchestrator.ssp.names import identifiers
from orchestrator.ssp.schema import (EXPERIMENT_ANNOTATION, FMU_TYPE, NAMES_ANNOTATION, NS, OMS_ANNOTATION,
                                     OSP_ANNOTATION, SSC, SSD, SSD_NAME, SSV, UNCONNECTED_ANNOTATION, Experiment,
                                     validate)
from orchestrator.study.load import load

__all__ = ["export_ssp", "export_scenario"]

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed entry dates: the same system gives the same archive bytes


def _fmu_resources(system: System) -> dict[Path, str]:
    """Each distinct FMU file -> its archive name; two different files of one name are told apart."""
    names: dict[Path, str] = {}
    for comp in system.components:
        fmu = Path(comp.fmu).resolve()
        if fmu not in names:
            stem, n = fmu.stem, 1
            while f"resources/{stem}.fmu" in names.values():
                n += 1
                stem = f"{fmu.stem}-{n}"
            names[fmu] = f"resources/{stem}.fmu"
    return names


def _sub(parent, ns: str, tag: str, **attributes):
    return etree.SubElement(parent, f"{{{NS[ns]}}}{tag}", {k: v for k, v in attributes.items() if v is not None})


def _number(value) -> str:
    return repr(float(value))  # shortest text that reads back as the same double


def _type_element(parent, var, units: dict, enumerations: dict) -> None:
    """The ssc type of a connector, collecting the units and enumerations it names."""
    if var.type == "Real":
        unit = var.unit if var.unit in units else None
        _sub(parent, "ssc", "Real", unit=unit)
    elif var.type == "Enumeration" and var.declaredType is not None:
        enumerations[var.declaredType.name] = var.declaredType
        _sub(parent, "ssc", "Enumeration", name=var.declaredType.name)
    elif var.type in ("Integer", "Boolean", "String"):
        _sub(parent, "ssc", var.type)


def _ssp_variable(md, var):
    """The variable the SSP names for `var`: an Enumeration's Integer alias where it has one."""
    return integer_alias(md, var) or var


def _ssv(component: Component, parameter_set_name: str):
    """One component's parameter values as an SSV parameter set (names are the FMU's)."""
    md = model_description(component.fmu)
    variables = {v.name: v for v in md.modelVariables}
    root = etree.Element(f"{{{SSV}}}ParameterSet", {"version": "1.0", "name": parameter_set_name},
                         nsmap={"ssv": SSV, "ssc": SSC})
    parameters = _sub(root, "ssv", "Parameters")
    for name, value in component.parameters.items():
        var = variables[name]
        p = _sub(parameters, "ssv", "Parameter", name=_ssp_variable(md, var).name)
        if var.type == "Real":
            _sub(p, "ssv", "Real", value=_number(value))
        elif var.type in ("Integer", "Enumeration"):  # an enumeration by its number, as fmi2SetInteger sets it
            _sub(p, "ssv", "Integer", value=str(int(value)))
        elif var.type == "Boolean":
            _sub(p, "ssv", "Boolean", value="true" if value else "false")
        else:
            _sub(p, "ssv", "String", value=str(value))
    return root


def _annotation(parent, annotation_type: str):
    """A new ssc:Annotation of the given type under parent's ssd:Annotations (made when missing)."""
    annotations = parent.find("ssd:Annotations", NS)
    if annotations is None:
        annotations = _sub(parent, "ssd", "Annotations")
    return _sub(annotations, "ssc", "Annotation", type=annotation_type)


def _system_annotations(top, system: System, ids: dict[str, str], step: float | None) -> None:
    """OMSimulator's master, the unconnected inputs and the original names, as the System's annotations."""
    if step is not None:  # first: OMSimulator reads only the first ssc:Annotation of a System
        information = etree.SubElement(etree.SubElement(_annotation(top, OMS_ANNOTATION), f"{{{NS['oms']}}}Annotations"),
                                       f"{{{NS['oms']}}}SimulationInformation")
        etree.SubElement(information, f"{{{NS['oms']}}}FixedStepMaster",
                         {"description": "oms-ma", "stepSize": _number(step), "relativeTolerance": "0.0001"})
    # an ssc:Annotation holds one element: each list in a container element
    if system.unconnected:
        listed = etree.SubElement(_annotation(top, UNCONNECTED_ANNOTATION), f"{{{NS['sc']}}}UnconnectedInputs")
        for input_name in sorted(system.unconnected):
            etree.SubElement(listed, f"{{{NS['sc']}}}Unconnected", {"input": input_name})
    renamed = {original: given for original, given in ids.items() if given != original}
    if renamed:
        listed = etree.SubElement(_annotation(top, NAMES_ANNOTATION), f"{{{NS['sc']}}}Names")
        for original, given in renamed.items():
            etree.SubElement(listed, f"{{{NS['sc']}}}Name", {"element": given, "name": original})


def _default_experiment(root, experiment: Experiment) -> None:
    """The recorded interval, with libcosim's master and ours (step, mode, warm-up) as annotations."""
    default = _sub(root, "ssd", "DefaultExperiment",
                   startTime=None if experiment.start_time is None else _number(experiment.start_time),
                   stopTime=None if experiment.stop_time is None else _number(experiment.stop_time))
    if experiment.step is not None:
        algorithm = etree.SubElement(_annotation(default, OSP_ANNOTATION), f"{{{NS['osp']}}}Algorithm")
        etree.SubElement(algorithm, f"{{{NS['osp']}}}FixedStepAlgorithm", {"baseStepSize": _number(experiment.step)})
    master = {k: v for k, v in (("stepSize", None if experiment.step is None else _number(experiment.step)),
                                ("mode", experiment.mode),
                                ("warmUp", _number(experiment.warm_up) if experiment.warm_up else None))
              if v is not None}
    if master:
        etree.SubElement(_annotation(default, EXPERIMENT_ANNOTATION), f"{{{NS['sc']}}}Master", master)


def _ssd(system: System, name: str, fmus: dict[Path, str], ssv_files: dict[str, str],
         experiment: Experiment):
    """The system's SSD root element."""
    # every namespace declared on the root: libcosim's reader (a property tree) would take
    # an xmlns attribute on osp:Algorithm for one more algorithm element and refuse it
    root = etree.Element(f"{{{SSD}}}SystemStructureDescription",
                         {"version": "1.0", "name": identifiers([name])[name],
                          "generationTool": "suspension-cosim orchestrator"}, nsmap=NS)
    top = _sub(root, "ssd", "System", name=root.get("name"), description=name)
    ids = identifiers([c.name for c in system.components])
    elements = _sub(top, "ssd", "Elements")
    units: dict = {}
    enumerations: dict = {}
    descriptions = {}
    for comp in system.components:
        md = descriptions[comp.name] = model_description(comp.fmu)
        units.update((u.name, u) for u in md.unitDefinitions if u.name not in units)
        element = _sub(elements, "ssd", "Component", name=ids[comp.name], type=FMU_TYPE,
                       source=quote(fmus[Path(comp.fmu).resolve()]), implementation="CoSimulation",
                       description=comp.name if ids[comp.name] != comp.name else None)
        connectors = _sub(element, "ssd", "Connectors")
        for var in md.modelVariables:
            if var.causality in ("input", "output") and _ssp_variable(md, var) is var:
                _type_element(_sub(connectors, "ssd", "Connector", name=var.name, kind=var.causality),
                              var, units, enumerations)
        if comp.name in ssv_files:
            bindings = _sub(element, "ssd", "ParameterBindings")
            _sub(bindings, "ssd", "ParameterBinding", source=quote(ssv_files[comp.name]))
    if system.connections:
        connections = _sub(top, "ssd", "Connections")

        def end(qualified: str) -> tuple[str, str]:
            comp, variable = split_name(qualified)
            md = descriptions[comp]
            var = next(v for v in md.modelVariables if v.name == variable)
            return ids[comp], _ssp_variable(md, var).name

        for conn in system.connections:
            (src, out), (dst, inp) = end(conn.source), end(conn.target)
            link = _sub(connections, "ssd", "Connection", startElement=src, startConnector=out,
                        endElement=dst, endConnector=inp)
            if conn.transforms:
                _sub(link, "ssc", "LinearTransformation", factor=repr(conn.factor), offset=repr(conn.offset))
    _system_annotations(top, system, ids, experiment.step)
    if enumerations:
        listed = _sub(root, "ssd", "Enumerations")
        for type_name, declared in enumerations.items():
            enum = _sub(listed, "ssc", "Enumeration", name=type_name)
            for item in declared.items:
                _sub(enum, "ssc", "Item", name=item.name, value=str(int(item.value)))
    used = sorted({u for u in root.xpath("//ssc:Real/@unit", namespaces=NS)})
    if used:
        listed = _sub(root, "ssd", "Units")
        for unit_name in used:
            base = units[unit_name].baseUnit
            unit = _sub(listed, "ssc", "Unit", name=unit_name)
            exponents = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                         if base is not None and getattr(base, k)}
            scale = {} if base is None else {k: _number(getattr(base, k)) for k, default in
                                             (("factor", 1.0), ("offset", 0.0)) if getattr(base, k) != default}
            _sub(unit, "ssc", "BaseUnit", **exponents, **scale)
    _default_experiment(root, experiment)
    return root


def export_ssp(system: System, path, parameter_set_name: str = "parameters", start_time: float = 0.0,
               stop_time: float | None = None, step: float | None = None, mode: str | None = None,
               name: str = "system", warm_up: float = 0.0) -> Path:
    """Write `system` as the SSP 1.0 archive `path` (.ssp) and return its path.

    start_time and stop_time (the recorded interval) become the DefaultExperiment;
    step, mode (the master's, "ordered" or "jacobi") and warm_up (seconds simulated
    before start_time, not recorded) its annotation, the step also the
    OMSimulator and libcosim master's. `name` (the system's, e.g. the scenario's)
    is kept as the System's description. Every component's
    parameters form the SSV parameter set `parameter_set_name` (ecos applies
    it with `--parameterSet NAME`). The archive appears complete or not at all.
    """
    path = Path(path)
    if path.suffix != ".ssp":
        raise ConfigError(f"{path}: an SSP archive's name must end in .ssp")
    if not parameter_set_name:
        raise ConfigError("parameter_set_name = '': a parameter set needs a name")
    if mode is not None and mode not in MODES:
        raise ConfigError(f"mode = {mode!r}: allowed: {', '.join(MODES)}")
    if not warm_up >= 0:
        raise ConfigError(f"warm_up = {warm_up!r}: a number of seconds >= 0 is required")
    system.check()
    fmus = _fmu_resources(system)
    ssv_files = {c.name: f"resources/{c.name}.ssv" for c in system.components if c.parameters}
    documents = {ssv_files[c.name]: _ssv(c, parameter_set_name) for c in system.components if c.name in ssv_files}
    documents[SSD_NAME] = _ssd(system, name, fmus, ssv_files,
                               Experiment(start_time=start_time, stop_time=stop_time, step=step, mode=mode,
                                          warm_up=warm_up))
    for member, document in documents.items():
        errors = validate(document, "ssd" if member == SSD_NAME else "ssv")
        if errors:  # our own output: a bug here, not a user mistake
            raise RuntimeError(f"export_ssp wrote an invalid {member}: {errors[0]}")

    path.parent.mkdir(parents=True, exist_ok=True)
    with replaced_whole(path, "wb") as out, zipfile.ZipFile(out, "w") as archive:
        for member in [SSD_NAME] + sorted(m for m in documents if m != SSD_NAME):
            data = etree.tostring(documents[member], xml_declaration=True, encoding="UTF-8", pretty_print=True)
            archive.writestr(zipfile.ZipInfo(member, _ZIP_TIME), data, zipfile.ZIP_DEFLATED)
        for fmu, member in fmus.items():  # an FMU is a zip already: stored, not compressed again
            archive.writestr(zipfile.ZipInfo(member, _ZIP_TIME), fmu.read_bytes(), zipfile.ZIP_STORED)
    return path


def export_scenario(scenario_path, out_path, system_name: str | None = None, seed: int | None = None,
                    overrides=()) -> Path:
    """One system of a scenario (`overrides` applied, as for run) as an SSP archive,
    with the road seed given (default: the scenario's first) and the scenario's
    recorded interval (warm-up to warm-up + duration), warm-up, step and mode as
    the default experiment (``export-ssp``; errors name the choices as its options
    --system and --seed)."""
    study = load(scenario_path, overrides)
    names = [s.name for s in study.systems]
    if system_name is None:
        if len(names) > 1:
            raise ConfigError(f"{scenario_path}: has {len(names)} systems; choose one with --system: "
                              f"{', '.join(names)}")
        system_name = names[0]
    if system_name not in names:
        raise ConfigError(f"--system {system_name}: {scenario_path} has no such system"
                          f"{did_you_mean(system_name, names)}; systems: {', '.join(names)}")
    spec = study.systems[names.index(system_name)]
    seed = study.simulation.seeds[0] if seed is None else seed
    try:
        check_parameter(model_description(spec.road_fmu), "seed", seed)
    except ConfigError as exc:
        raise ConfigError(f"--seed {seed}: {exc}") from None
    sim = study.simulation
    return export_ssp(spec.build(seed), out_path, start_time=sim.warmup, stop_time=sim.stop_time, step=sim.step,
                      mode=sim.mode, name=spec.name, warm_up=sim.warmup)
