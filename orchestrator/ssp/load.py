"""SSP 1.0 import: an archive or an unpacked folder read back as a System the master can run.

Components, connections with their ``ssc:LinearTransformation``s and parameter
bindings (SSV parameter sets, inline or in files) are read. Anything else the
standard allows but the master cannot honour is refused, naming it. Parameter
names that match no FMU parameter are refused as well (the standard ignores
them), so a misspelt parameter cannot go unnoticed. What the export writes for
other tools is read back as the System it came from: an Enumeration's Integer
alias (connector or parameter) as the Enumeration, an element renamed to an
identifier by its original name (NAMES_ANNOTATION).

An archive is unpacked once into a cache folder named by the hash of its
bytes (``$XDG_CACHE_HOME/suspension-cosim/ssp/``, default ``~/.cache/...``),
after bounds on its size (a zip bomb is refused); a folder found there is used
again only if it still matches the archive byte for byte, and only the KEEP
most recently used are kept. The FMU paths of the returned System stay valid
until then, and a path always means the same content (fmpy's model
descriptions are cached by path).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from urllib.parse import unquote, urlsplit

from lxml import etree

from orchestrator.errors import ConfigError
from orchestrator.files import sha256
from orchestrator.fmi.aliases import aliased_enumeration
from orchestrator.fmi.master import MODES
from orchestrator.fmi.system import Component, Connection, System, check_parameter, did_you_mean, model_description
from orchestrator.ssp.schema import (EXPERIMENT_ANNOTATION, FMU_TYPE, NAMES_ANNOTATION, NS, PREFIXES, SSC, SSD_NAME,
                                     UNCONNECTED_ANNOTATION, Experiment, validate)

__all__ = ["load_ssp", "default_experiment", "cache_dir"]

PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
#: The connector kinds an FMU variable can have: each is the variable's FMI causality.
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")


#: Bounds on what an archive may unpack to: an SSP holds a few FMUs and XML files,
#: so anything far larger is a zip bomb, refused before it fills the disk.
MAX_ENTRIES = 1000
MAX_UNPACKED = 1 << 30      # bytes in all
MAX_RATIO = 100             # unpacked / compressed size of an entry larger than RATIO_FROM
RATIO_FROM = 1 << 20
#: Unpacked archives kept in the cache; the least recently used beyond these are removed.
KEEP = 16


def cache_dir() -> Path:
    """Where archives are unpacked: one folder per archive content. Resolved, so that
    paths inside it compare as the same through a symlink or a relative XDG_CACHE_HOME."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return (Path(base) / "suspension-cosim" / "ssp").resolve()


def _file_entries(z: zipfile.ZipFile, archive: Path) -> list[zipfile.ZipInfo]:
    """The archive's file entries, refused when too many, too large or not plain relative paths."""
    entries = z.infolist()
    if len(entries) > MAX_ENTRIES:
        raise ConfigError(f"{archive}: {len(entries)} entries; an SSP may hold at most {MAX_ENTRIES}")
    total = sum(e.file_size for e in entries)
    if total > MAX_UNPACKED:
        raise ConfigError(f"{archive}: unpacks to {total} bytes; an SSP may unpack to at most {MAX_UNPACKED}")
    for e in entries:
        parts = Path(e.filename).parts
        if e.filename.startswith("/") or ".." in parts or "\\" in e.filename:
            raise ConfigError(f"{archive}: entry '{e.filename}' is not a relative path inside the archive")
        if e.file_size > RATIO_FROM and e.file_size > MAX_RATIO * max(e.compress_size, 1):
            raise ConfigError(f"{archive}: entry '{e.filename}' unpacks {e.file_size // max(e.compress_size, 1)} "
                              f"times its size; at most {MAX_RATIO} is allowed (a zip bomb?)")
    return [e for e in entries if not e.is_dir()]


def _same_content(z: zipfile.ZipFile, entries: list[zipfile.ZipInfo], folder: Path) -> bool:
    """Whether the folder holds exactly the archive's files, byte for byte."""
    present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    if present != {e.filename for e in entries}:
        return False
    return all(z.read(e) == (folder / e.filename).read_bytes() for e in entries)


def _unpacked(archive: Path) -> Path:
    """The archive's contents in the cache, unpacked once (atomically: a folder is complete or
    absent) and unpacked again when its folder no longer matches the archive."""
    digest = sha256(archive)[:32]
    target = cache_dir() / digest
    target.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{digest}."))
    try:
        with zipfile.ZipFile(archive) as z:
            entries = _file_entries(z, archive)
            if target.is_dir() and _same_content(z, entries, target):
                os.utime(target)  # recently used: kept by _prune
                return target
            shutil.rmtree(target, ignore_errors=True)  # edited since it was unpacked
            z.extractall(work)
        try:
            work.rename(target)
        except OSError:
            if not target.is_dir():  # not a concurrent load of the same archive
                raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as exc:
        raise ConfigError(f"{archive}: not an SSP archive (an SSP is a zip file): {exc}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    _prune(target.parent)
    return target


def _prune(cache: Path) -> None:
    """Keep the KEEP most recently used unpacked archives."""
    folders = sorted((p for p in cache.iterdir() if p.is_dir() and not p.name.startswith(".")),
                     key=lambda p: p.stat().st_mtime, reverse=True)
    for old in folders[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)


class _Where:
    """Names the file of the SSP a node came from (`x.ssp!member` inside an
    archive) and formats the one-line error."""

    def __init__(self, ssp: Path, member: str, archive: bool):
        self.ssp, self.archive = ssp, archive
        self.label = f"{ssp}!{member}" if archive else str(ssp / member)

    def member(self, member: str) -> _Where:
        return _Where(self.ssp, member, self.archive)

    def error(self, node, problem: str) -> ConfigError:
        if node is None:
            return ConfigError(f"{self.label}: {problem}")
        return ConfigError(f"{self.label} line {node.sourceline}: {_describe(node)}: {problem}")


def _describe(node) -> str:
    qname = etree.QName(node)
    shown = f"{PREFIXES.get(qname.namespace, '')}:{qname.localname}" if qname.namespace else qname.localname
    keys = ("name", "startElement", "startConnector", "endElement", "endConnector", "source")
    attributes = " ".join(f'{k}="{node.get(k)}"' for k in keys if node.get(k) is not None)
    return f"<{shown}{' ' + attributes if attributes else ''}>"


def _parse(file: Path, where: _Where, root_tag: str, kind: str):
    """The root element of an SSD or SSV file: well-formed, the right root, version 1.0, valid against the XSD."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    try:
        tree = etree.parse(str(file), parser)
    except etree.XMLSyntaxError as exc:
        raise where.error(None, f"not well-formed XML: {exc}") from None
    except OSError as exc:
        raise where.error(None, f"cannot be read: {exc}") from None
    return _checked(tree.getroot(), where, root_tag, kind)


def _checked(root, where: _Where, root_tag: str, kind: str):
    ns, tag = root_tag.split(":")
    if root.tag != f"{{{NS[ns]}}}{tag}":
        raise where.error(root, f"the root element must be {root_tag} (namespace {NS[ns]})")
    if root.get("version") != "1.0":
        raise where.error(root, f"version = {root.get('version')!r}: only SSP version 1.0 is supported")
    errors = validate(root, kind)
    if errors:
        raise ConfigError(f"{where.label} {errors[0]} (not valid against the SSP 1.0 schema)")
    return root


def _source(node, attribute: str, top: Path, where: _Where) -> Path:
    """The file a URI relative to the SSD names, which must lie inside the SSP."""
    uri = node.get(attribute)
    parts = urlsplit(uri)
    if parts.scheme or parts.netloc or not parts.path:
        raise where.error(node, f'{attribute} = "{uri}": only a relative path to a file inside the SSP is supported')
    file = (top / unquote(parts.path)).resolve()
    if not file.is_relative_to(top):
        raise where.error(node, f'{attribute} = "{uri}": points outside the SSP')
    if not file.is_file():
        present = sorted(str(p.relative_to(top)) for p in top.rglob("*") if p.is_file() and p.suffix == file.suffix)
        raise where.error(node, f'{attribute} = "{uri}": no such file in the SSP'
                                f"{did_you_mean(unquote(parts.path), present)}; "
                                f"{file.suffix or 'such'} files: {', '.join(present) or 'none'}")
    return file


def _open(path) -> tuple:
    """(the SSP's top folder, where its SSD is, the parsed SSD root)."""
    path = Path(path)
    if path.is_dir():
        top = path.resolve()
    elif path.is_file():
        top = _unpacked(path)
    else:
        raise ConfigError(f"{path}: no such SSP archive or folder")
    where = _Where(path, SSD_NAME, archive=not path.is_dir())
    if not (top / SSD_NAME).is_file():
        raise ConfigError(f"{path}: has no {SSD_NAME} at its top level")
    return top, where, _parse(top / SSD_NAME, where, "ssd:SystemStructureDescription", "ssd")


def _refuse_unsupported(system, where: _Where) -> None:
    for tag, what in (("ssd:SignalDictionaries", "signal dictionaries"),
                      ("ssd:ParameterBindings", "parameter bindings on the system (bind them to each component)"),
                      ("ssd:Elements/ssd:System", "nested systems"),
                      ("ssd:Elements/ssd:SignalDictionaryReference", "signal dictionary references")):
        found = system.find(tag, NS)
        if found is not None:
            raise where.error(found, f"{what} are not supported")


def _fmu_of(node, top: Path, where: _Where):
    if node.get("type", FMU_TYPE) != FMU_TYPE:
        raise where.error(node, f'type = "{node.get("type")}": only FMUs ({FMU_TYPE}) are supported')
    if node.get("implementation", "any") == "ModelExchange":
        raise where.error(node, 'implementation = "ModelExchange": only Co-Simulation is supported')
    fmu = _source(node, "source", top, where)
    try:
        md = model_description(fmu)
    except Exception as exc:  # fmpy raises plain exceptions for a broken archive or description
        raise where.error(node, f"{fmu.name} is not a readable FMU: {exc}") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise where.error(node, f"{fmu.name} is FMI {md.fmiVersion}"
                                f"{'' if md.coSimulation else ' without Co-Simulation'}: "
                                "only FMI 2.0 Co-Simulation FMUs are supported")
    return fmu, md


def _fmu_name(md, var) -> str:
    """The name the System uses for `var`: an Enumeration's, when `var` is its Integer alias."""
    return (aliased_enumeration(md, var) or var).name


def _connectors(node, md, where: _Where) -> dict[str, str]:
    """The connectors a component declares, each checked against its FMU's variable:
    connector name -> the System's name of the variable."""
    variables = {v.name: v for v in md.modelVariables}
    names = {}
    for c in node.findall("ssd:Connectors/ssd:Connector", NS):
        name, kind = c.get("name"), c.get("kind")
        var = variables.get(name)
        if var is None:
            raise where.error(c, f"{md.modelName} has no variable '{name}'{did_you_mean(name, variables)}")
        if kind not in CONNECTOR_KINDS:
            raise where.error(c, f'kind = "{kind}" is not supported; allowed: {", ".join(CONNECTOR_KINDS)}')
        if kind != var.causality:
            raise where.error(c, f'kind = "{kind}" but {md.modelName}.{name} has causality {var.causality}')
        typed = [t for t in c.iterchildren(etree.Element) if etree.QName(t).namespace == SSC]
        if typed and etree.QName(typed[0]).localname != var.type:
            raise where.error(c, f"type ssc:{etree.QName(typed[0]).localname} but {md.modelName}.{name} "
                                 f"is {var.type}")
        names[name] = _fmu_name(md, var)
    return names


def _value(parameter, md, where: _Where):
    """One ssv:Parameter as the value to set on the FMU, checked against its declaration."""
    name = parameter.get("name")
    var = next((v for v in md.modelVariables if v.name == name), None)
    if var is None or var.causality != "parameter":
        names = [v.name for v in md.modelVariables if v.causality == "parameter"]
        raise where.error(parameter, f"{md.modelName} has no parameter '{name}'{did_you_mean(name, names)}; "
                                     f"parameters: {', '.join(names)}")
    typed = next(t for t in parameter.iterchildren(etree.Element) if etree.QName(t).localname != "Annotations")
    kind, text = etree.QName(typed).localname, typed.get("value")
    # the types an FMU variable of each type accepts (an Integer may give an Enumeration's number)
    accepted = {"Real": ("Real", "Integer"), "Integer": ("Integer",), "Enumeration": ("Enumeration", "Integer"),
                "Boolean": ("Boolean",), "String": ("String",)}
    if kind not in accepted.get(var.type, ()):
        raise where.error(parameter, f"ssv:{kind} value = {text!r} but {md.modelName}.{name} is {var.type}")
    if kind == "Real":
        unit = typed.get("unit")
        if unit is not None and unit != var.unit:
            raise where.error(parameter, f'unit = "{unit}" but {md.modelName}.{name} is in '
                                         f'"{var.unit or ""}" (unit conversion is not supported)')
        value = float(text)
    elif kind == "Integer":
        value = int(text)
        value = float(value) if var.type == "Real" else value
    elif kind == "Boolean":
        value = text.strip() in ("true", "1")
    elif kind == "Enumeration":
        items = {i.name: int(i.value) for i in var.declaredType.items}
        if text not in items:
            raise where.error(parameter, f"value = {text!r}: allowed: {', '.join(items)}{did_you_mean(text, items)}")
        value = items[text]
    else:
        value = text
    name = _fmu_name(md, var)
    try:
        check_parameter(md, name, value)
    except ConfigError as exc:
        raise where.error(parameter, str(exc)) from None
    return name, value


def _parameters(node, md, top: Path, where: _Where) -> dict:
    """A component's parameter bindings, applied in document order (a later value wins)."""
    values = {}
    for binding in node.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if binding.get("type", PARAMETER_SET_TYPE) != PARAMETER_SET_TYPE:
            raise where.error(binding, f'type = "{binding.get("type")}": only SSV parameter sets '
                                       f"({PARAMETER_SET_TYPE}) are supported")
        if binding.get("sourceBase", "SSD") != "SSD":
            raise where.error(binding, 'sourceBase = "component" is not supported (give source relative to the SSD)')
        if binding.get("prefix"):
            raise where.error(binding, f'prefix = "{binding.get("prefix")}": name prefixes are not supported')
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise where.error(binding, "ssd:ParameterMapping is not supported (name the FMU's parameters directly)")
        inline = binding.find("ssd:ParameterValues", NS)
        if binding.get("source") is not None:
            if inline is not None:
                raise where.error(binding, "has both a source and inline ssd:ParameterValues; give one")
            file = _source(binding, "source", top, where)
            set_where = where.member(file.relative_to(top).as_posix())
            parameter_set = _parse(file, set_where, "ssv:ParameterSet", "ssv")
        elif inline is not None:
            set_where = where
            parameter_set = inline.find("ssv:ParameterSet", NS)
            if parameter_set is None:
                raise where.error(inline, "holds no ssv:ParameterSet (only SSV parameter sets are supported)")
            _checked(parameter_set, where, "ssv:ParameterSet", "ssv")
        else:
            raise where.error(binding, "has neither a source nor inline ssd:ParameterValues")
        for parameter in parameter_set.findall("ssv:Parameters/ssv:Parameter", NS):
            name, value = _value(parameter, md, set_where)
            values[name] = value
    return values


def _connection(node, declared: dict[str, dict[str, str]], names: dict[str, str], where: _Where) -> Connection:
    """A connection between components, named as in the System (`names`: element -> original name)."""
    ends = []
    for element, connector in (("startElement", "startConnector"), ("endElement", "endConnector")):
        comp, name = node.get(element), node.get(connector)
        if comp is None:
            raise where.error(node, f"no {element}: connections to the system's own connectors are not supported")
        if comp not in declared:
            raise where.error(node, f'{element} = "{comp}": no such component{did_you_mean(comp, declared)}; '
                                    f"components: {', '.join(declared)}")
        if name not in declared[comp]:
            raise where.error(node, f'{connector} = "{name}": component \'{comp}\' declares no such connector'
                                    f"{did_you_mean(name, declared[comp])}; "
                                    f"its connectors: {', '.join(sorted(declared[comp])) or 'none'}")
        ends.append(f"{names.get(comp, comp)}.{declared[comp][name]}")
    factor, offset = 1.0, 0.0
    for transformation in node.iterchildren(etree.Element):  # elements only, not comments
        localname = etree.QName(transformation).localname
        if localname == "LinearTransformation":
            factor = float(transformation.get("factor", "1"))
            offset = float(transformation.get("offset", "0"))
        elif localname.endswith("MappingTransformation"):
            raise where.error(transformation, f"ssc:{localname} is not supported")
    return Connection(*ends, factor=factor, offset=offset)


def _original_names(system_node, where: _Where) -> dict[str, str]:
    """Element name in the SSD -> the scenario's name, from the export's NAMES_ANNOTATION."""
    names = {}
    for entry in system_node.xpath(f"ssd:Annotations/ssc:Annotation[@type='{NAMES_ANNOTATION}']/sc:Names/sc:Name",
                                   namespaces=NS):
        element, name = entry.get("element"), entry.get("name")
        if not element or not name:
            raise where.error(entry, "needs the attributes element (the SSD's name) and name (the original)")
        names[element] = name
    return names


def load_ssp(path) -> System:
    """The System an SSP 1.0 archive (.ssp) or unpacked folder describes.

    Raises ConfigError, one line naming the file, the element and what is
    wrong, for a malformed SSP or a feature the master does not support.
    """
    top, where, root = _open(path)
    system_node = root.find("ssd:System", NS)
    _refuse_unsupported(system_node, where)
    names = _original_names(system_node, where)
    components, declared = [], {}
    for node in system_node.findall("ssd:Elements/ssd:Component", NS):
        name = node.get("name")
        if name in declared:
            raise where.error(node, f"component name '{name}' is used twice")
        if names.get(name, name) in {c.name for c in components}:
            raise where.error(node, f"component name '{names.get(name, name)}' is used twice "
                                    f"(annotation {NAMES_ANNOTATION})")
        fmu, md = _fmu_of(node, top, where)
        declared[name] = _connectors(node, md, where)
        components.append(Component(names.get(name, name), fmu, _parameters(node, md, top, where)))
    if not components:
        raise where.error(system_node, "has no components")
    connections = [_connection(c, declared, names, where)
                   for c in system_node.findall("ssd:Connections/ssd:Connection", NS)]
    # the list in its container (sc:UnconnectedInputs), or one input alone as archives before it held it
    unconnected = system_node.xpath(f"ssd:Annotations/ssc:Annotation[@type='{UNCONNECTED_ANNOTATION}']"
                                    "//sc:Unconnected/@input", namespaces=NS)
    system = System(components, connections, unconnected=frozenset(unconnected))
    try:
        system.check()
    except ConfigError as exc:
        raise ConfigError(f"{where.label}: {exc}") from None
    return system


def default_experiment(path) -> Experiment:
    """The SSP's DefaultExperiment, with the step, mode and warm-up of our annotation where present."""
    _, where, root = _open(path)
    node = root.find("ssd:DefaultExperiment", NS)
    if node is None:
        return Experiment()
    master = node.find(f"ssd:Annotations/ssc:Annotation[@type='{EXPERIMENT_ANNOTATION}']/sc:Master", NS)

    def number(element, attribute):
        text = None if element is None else element.get(attribute)
        try:
            return None if text is None else float(text)
        except ValueError:
            raise where.error(element, f"{attribute} = {text!r}: a number is required") from None

    mode = None if master is None else master.get("mode")
    if mode is not None and mode not in MODES:
        raise where.error(master, f"mode = {mode!r}: allowed: {', '.join(MODES)}")
    step = number(master, "stepSize")
    if step is not None and not step > 0:
        raise where.error(master, f"stepSize = {step!r}: a step > 0 is required")
    warm_up = number(master, "warmUp")
    if warm_up is not None and not warm_up >= 0:
        raise where.error(master, f"warmUp = {warm_up!r}: a number of seconds >= 0 is required")
    return Experiment(start_time=number(node, "startTime"), stop_time=number(node, "stopTime"), step=step, mode=mode,
                      warm_up=warm_up)

