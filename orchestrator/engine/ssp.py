"""System description in SSP 1.0: read and write ``.ssp`` archives, ``.ssd`` and ``.ssv`` files.

Supported subset (everything else is rejected with a message naming the element):

- ``SystemStructure.ssd`` at the root of an ``.ssp`` archive, or a bare ``.ssd``
  file, or a directory holding ``SystemStructure.ssd``;
- one flat ``ssd:System`` of ``ssd:Component`` elements of type
  ``application/x-fmu-sharedlibrary`` (FMI 2.0 co-simulation FMUs), each with
  optional ``ssd:Connectors`` (kind, type, unit) and ``ssd:ParameterBindings``,
  inline (``ssd:ParameterValues``) or in ``.ssv`` files (``source``);
- ``ssd:Connections`` between component connectors, without transformations;
- ``ssd:DefaultExperiment`` (startTime, stopTime) and the communication step
  from the OSP annotation ``osp:FixedStepAlgorithm baseStepSize``, the one
  libcosim reads.

Component sources are URIs relative to the SSD file. When a relative source
does not exist (the shipped default system: the FMUs are build output and are
not committed), the FMU of the same file name is looked up in the FMU
directories: ``fmu_dirs`` given by the caller, ``$PHRI_COSIM_FMU_DIR``,
``./fmus`` and the project's ``fmus/`` (see ``docs/master.md``).

Writing uses the prefixes ``ssd``, ``ssc``, ``ssv`` and ``osp`` exactly, since
libcosim's parser matches prefixed element names literally. Archives are
extracted with ``orchestrator.engine.archive.safe_extract``: no absolute paths, no
``..``, no links, bounded size and member count, no zip bombs, corrupt members refused.
XML (SSD, SSV, and FMUs' modelDescription.xml in ``orchestrator.engine.fmu``) is parsed
by ``untrusted_xml``, with defusedxml's refusals: DTD entities and external references
are refused. See docs/security.md.
"""

import contextlib
import math
import os
import sys

from .errors import ConfigError, SystemDescriptionError
from .lazylog import Logger
from .paths import PathAttribute, as_path, pure
from .records import field, record
from .units import base_unit_attributes

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSV_TYPE = "application/x-ssp-parameter-set"
SSD_NAME = "SystemStructure.ssd"
TYPES = ("Real", "Integer", "Boolean", "String")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
CO_SIMULATION, MODEL_EXCHANGE = "CoSimulation", "ModelExchange"  # the FMI 2.0 interfaces
IMPLEMENTATIONS = ("any", CO_SIMULATION, MODEL_EXCHANGE)  # ssd:Component/@implementation

log = Logger(__name__)

def _q(ns, tag):
    return f"{{{ns}}}{tag}"


# ---------------------------------------------------------------------------
# data model

@record
class Connector:
    """An SSD connector: a variable of the component's FMU exposed to the system."""

    name: str
    kind: str
    type: str = "Real"
    unit: str | None = None


@record
class Parameter:
    """One parameter value of a binding: SSV type (Real, Integer, Boolean, String) and value."""

    name: str
    type: str
    value: object


@record
class Component:
    """An FMU instance in the system. ``source`` is the URI as written in the SSD;
    ``path`` the FMU file it resolved to (None until resolved): a ``pathlib.Path`` when
    read, kept as the ``str`` ``file``, which the engine reads."""

    name: str
    source: str
    connectors: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)  # name -> Parameter, in binding order
    path: str | None = None  # set with any path; read as a Path (PathAttribute below)
    implementation: str = "any"  # SSP: the FMU interface to use (any, CoSimulation, ...)

    def connector(self, name):
        for c in self.connectors:
            if c.name == name:
                return c
        return None


Component.path = PathAttribute("file")


@record(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str

    @property
    def start(self):
        return f"{self.start_element}.{self.start_connector}"

    @property
    def end(self):
        return f"{self.end_element}.{self.end_connector}"

    def __str__(self):
        return f"{self.start} -> {self.end}"


@record
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None


@record
class System:
    """A flat co-simulation system: components (in SSD order), connections, experiment."""

    name: str
    components: dict  # name -> Component, SSD order
    connections: list
    experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    origin: str | None = None  # the file it was read from
    description: str | None = None
    base_dir: str | None = None  # relative sources resolve against this directory

    def component(self, name):
        try:
            return self.components[name]
        except KeyError:
            raise SystemDescriptionError(
                f"system {self.name!r} has no component {name!r}; components: "
                f"{', '.join(self.components) or '(none)'}") from None

    def copy(self):
        """A copy to configure, sharing the extracted archive (if any) with the original:
        new components, connectors, parameters and experiment (what configuring a run
        changes); the connections (frozen) and the values (numbers, strings) shared. A
        batch host makes one per run: ``copy.deepcopy`` took about 1 ms of it."""
        dup = _shallow(self)
        dup.components = {}
        for name, c in self.components.items():
            c = dup.components[name] = _shallow(c)
            c.connectors = [_shallow(k) for k in c.connectors]
            c.parameters = {n: _shallow(p) for n, p in c.parameters.items()}
        dup.connections = list(self.connections)
        dup.experiment = _shallow(self.experiment)
        return dup

    def with_binding(self, component, name, value):
        """A copy whose binding ``component.name`` (one there is) is ``value``: new objects
        on the path to it only (this system, its components dict, that component, its
        parameters dict, that parameter), everything else shared with this one. For a
        caller that keeps this system unchanged and hands the copies to readers (a batch
        host's master reads a system, never changes it)."""
        dup = _shallow(self)
        dup.components = dict(self.components)
        comp = dup.components[component] = _shallow(self.components[component])
        comp.parameters = dict(comp.parameters)
        binding = comp.parameters[name] = _shallow(comp.parameters[name])
        binding.value = value
        return dup

    def replace_fmu(self, component, path):
        """Use the FMU at ``path`` for ``component`` (``--fmu ROLE=PATH``)."""
        path = pure(path)
        if os.path.isdir(path):
            raise SystemDescriptionError(
                f"fmus={{{component!r}: {str(path)!r}}}: a directory, not an .fmu file",
                cli_message=f"--fmu {component}={path}: a directory, not an .fmu file; give "
                            "the path of an FMI 2.0 .fmu (a zip archive)")
        if not os.path.isfile(path):
            raise SystemDescriptionError(
                f"fmus={{{component!r}: {str(path)!r}}}: no such file; give the path of an "
                "FMI 2.0 .fmu",
                cli_message=f"--fmu {component}={path}: no such file; give the path of an "
                            "FMI 2.0 .fmu")
        comp = self.component(component)
        comp.file = os.path.realpath(path)
        comp.source = os.path.basename(path)

    def resolve(self, fmu_dirs=()):
        """Resolve every component's FMU file (see ``resolve_source``)."""
        for comp in self.components.values():
            comp.file = resolve_source(comp, self.base_dir or ".", fmu_dirs)
        return self

    def bindings(self):
        """{'COMPONENT.VARIABLE': value} of every parameter binding."""
        return {f"{c.name}.{p.name}": p.value
                for c in self.components.values() for p in c.parameters.values()}


def _shallow(obj):
    """``copy.copy`` of one of the plain dataclasses above (no ``__slots__``, no
    ``__copy__``): an object of its class with the same attributes, without the
    ``__reduce_ex__`` round trip (a few microseconds each, a dozen per batch run)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    return new


# ---------------------------------------------------------------------------
# reading

def _attr(elem, name, where, required=True, default=None):
    value = elem.get(name)
    if value is None:
        if required:
            raise SystemDescriptionError(f"{where}: missing attribute {name!r}")
        return default
    return value


def _float(text, what):
    try:
        return float(text)
    except (TypeError, ValueError):
        raise SystemDescriptionError(f"{what} must be a number, got {text!r}") from None


def _finite(text, what, positive=False):
    value = _float(text, what)
    if not math.isfinite(value) or (positive and value <= 0.0):
        raise SystemDescriptionError(
            f"{what} must be a finite number{' > 0' if positive else ''}, got {text!r}")
    return value


def _typed_value(type_, text, what):
    if type_ == "Real":
        return _float(text, what)
    if type_ == "Integer":
        try:
            return int(text)
        except (TypeError, ValueError):
            raise SystemDescriptionError(f"{what} must be an integer, got {text!r}") from None
    if type_ == "Boolean":
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise SystemDescriptionError(f"{what} must be true or false, got {text!r}")
    return "" if text is None else text


def _parse_parameter_set(elem, where):
    if elem.tag != _q(SSV_NS, "ParameterSet"):
        raise SystemDescriptionError(f"{where}: expected ssv:ParameterSet, found {elem.tag}")
    params = {}
    plist = elem.find(_q(SSV_NS, "Parameters"))
    for p in ([] if plist is None else plist.findall(_q(SSV_NS, "Parameter"))):
        name = _attr(p, "name", f"{where}: ssv:Parameter")
        typed = [c for c in p if c.tag.startswith(f"{{{SSV_NS}}}")]
        if len(typed) != 1:
            raise SystemDescriptionError(f"{where}: parameter {name!r} needs exactly one value "
                                         "element (ssv:Real, ssv:Integer, ssv:Boolean, ssv:String)")
        type_ = typed[0].tag.split("}")[1]
        if type_ not in TYPES:
            raise SystemDescriptionError(
                f"{where}: parameter {name!r} has type ssv:{type_}, which phri-cosim does not "
                "support; use ssv:Real, ssv:Integer, ssv:Boolean or ssv:String")
        value = _typed_value(type_, typed[0].get("value"), f"{where}: parameter {name!r}")
        if name in params:
            raise SystemDescriptionError(
                f"{where}: parameter {name!r} is given twice in one ssv:ParameterSet; keep one")
        params[name] = Parameter(name, type_, value)
    return params


def parse_xml_file(path):
    """``untrusted_xml.parse_xml_file`` (imported when a document is parsed: a system kept
    in the extraction cache is not, ``ssd_kept``)."""
    from .untrusted_xml import parse_xml_file as parse

    return parse(path)


def read_ssv(path):
    """Parameters of an ``.ssv`` file: {name: Parameter}."""
    return _parse_parameter_set(parse_xml_file(path), str(path))


def _uri_to_path(source, base_dir):
    """The file (a ``str``) of an SSD's ``source`` URI: a relative path against
    ``base_dir``, or a ``file:`` URI; percent escapes decoded."""
    if ":" in source or "%" in source:  # a plain relative path needs no URI parser
        import urllib.parse

        parsed = urllib.parse.urlparse(source)
        if parsed.scheme == "file":
            return pure(urllib.parse.unquote(parsed.path))
        if parsed.scheme and len(parsed.scheme) > 1:
            raise SystemDescriptionError(
                f"component source {source!r}: only relative paths and file: URIs are "
                "supported")
        source = urllib.parse.unquote(source)
    return pure(os.path.join(base_dir, source))  # an absolute source stays itself


def fmu_search_dirs(extra=()):
    """Where FMU files missing next to an SSD are looked up, in order."""
    dirs = [pure(d) for d in extra]
    env = os.environ.get("PHRI_COSIM_FMU_DIR")
    if env:
        dirs.extend(pure(d) for d in env.split(os.pathsep) if d)
    dirs.append(os.path.join(os.getcwd(), "fmus"))
    checkout = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
    dirs.append(os.path.join(checkout, "fmus"))  # a checkout's fmus/
    unique = []
    for d in dirs:
        if d not in unique:
            unique.append(d)
    return unique


def resolve_source(component, base_dir, fmu_dirs=()):
    """The FMU file of ``component``: next to the SSD, else by file name in the FMU dirs."""
    if component.file is not None:
        return component.file
    candidate = _uri_to_path(component.source, base_dir)
    if os.path.isfile(candidate):
        return os.path.realpath(candidate)
    searched = [candidate]
    for d in fmu_search_dirs(fmu_dirs):
        alt = os.path.join(d, os.path.basename(candidate))
        searched.append(alt)
        if os.path.isfile(alt):
            return os.path.realpath(alt)
    where = (f"component {component.name!r}: FMU {component.source!r} not found; looked in "
             f"{', '.join(searched)}. Build the FMUs with `phri-cosim build`, set "
             "PHRI_COSIM_FMU_DIR, or ")
    raise SystemDescriptionError(
        where + f"pass fmus={{{component.name!r}: PATH}} (or fmu_dirs=[DIR])",
        cli_message=where + f"pass --fmu {component.name}=PATH")


def parse_ssd(path, base_dir=None, resolve=True, fmu_dirs=()):
    """Parse an SSD file into a ``System``; sources are resolved against ``base_dir``."""
    path = pure(path)
    base_dir = pure(base_dir) if base_dir is not None else pure(os.path.dirname(path))
    system = system_of(parse_xml_file(path), path, base_dir)
    if resolve:
        system.resolve(fmu_dirs)
    return system


def system_of(root, path, base_dir):
    """The ``System`` (unresolved) of the parsed SSD ``root`` of the file ``path``."""
    where = str(path)
    if root.tag != _q(SSD_NS, "SystemStructureDescription"):
        raise SystemDescriptionError(
            f"{where}: the root element must be ssd:SystemStructureDescription in namespace "
            f"{SSD_NS}, found {root.tag}")
    version = root.get("version", "")
    if not version.startswith("1.0"):
        raise SystemDescriptionError(f"{where}: SSP version {version!r}; only SSP 1.0 is supported")

    experiment = DefaultExperiment()
    de = root.find(_q(SSD_NS, "DefaultExperiment"))
    if de is not None:
        experiment.start_time = _finite(de.get("startTime", "0"), f"{where}: startTime")
        if de.get("stopTime") is not None:
            experiment.stop_time = _finite(de.get("stopTime"), f"{where}: stopTime")
        for ann in de.iter(_q(SSC_NS, "Annotation")):
            if ann.get("type") == OSP_ANNOTATION:
                fsa = ann.find(f"{_q(OSP_NS, 'Algorithm')}/{_q(OSP_NS, 'FixedStepAlgorithm')}")
                if fsa is not None:
                    experiment.step_size = _finite(
                        fsa.get("baseStepSize"), f"{where}: osp:FixedStepAlgorithm baseStepSize",
                        positive=True)

    system_elem = root.find(_q(SSD_NS, "System"))
    if system_elem is None:
        raise SystemDescriptionError(f"{where}: no ssd:System element")
    sys_name = _attr(system_elem, "name", f"{where}: ssd:System")
    if system_elem.find(_q(SSD_NS, "Connectors")) is not None and \
            len(system_elem.find(_q(SSD_NS, "Connectors"))):
        raise SystemDescriptionError(
            f"{where}: system-level connectors are not supported; connect components directly")
    components = {}
    elements = system_elem.find(_q(SSD_NS, "Elements"))
    for elem in ([] if elements is None else list(elements)):
        tag = elem.tag.split("}")[-1]
        if tag != "Component":
            raise SystemDescriptionError(
                f"{where}: element ssd:{tag} is not supported (only a flat system of "
                "ssd:Component FMUs)")
        comp = _parse_component(elem, where, base_dir)
        if comp.name in components:
            raise SystemDescriptionError(f"{where}: duplicate component name {comp.name!r}")
        components[comp.name] = comp

    connections = []
    conns = system_elem.find(_q(SSD_NS, "Connections"))
    for c in ([] if conns is None else conns.findall(_q(SSD_NS, "Connection"))):
        cw = f"{where}: ssd:Connection"
        start_el = c.get("startElement")
        end_el = c.get("endElement")
        if start_el is None or end_el is None:
            raise SystemDescriptionError(
                f"{cw} {c.get('startConnector')} -> {c.get('endConnector')}: connections to the "
                "system's own connectors are not supported; give startElement and endElement")
        conn = Connection(start_el, _attr(c, "startConnector", cw), end_el,
                          _attr(c, "endConnector", cw))
        if len(c):
            raise SystemDescriptionError(
                f"{where}: connection {conn}: transformations "
                f"({', '.join(x.tag.split('}')[-1] for x in c)}) are not supported")
        for el in (conn.start_element, conn.end_element):
            if el not in components:
                raise SystemDescriptionError(
                    f"{where}: connection {conn} names unknown component {el!r}; components: "
                    f"{', '.join(components)}")
        connections.append(conn)

    return System(sys_name, components, connections, experiment, origin=str(path),
                  description=system_elem.get("description"), base_dir=str(base_dir))


def _parse_component(elem, where, base_dir):
    name = _attr(elem, "name", f"{where}: ssd:Component")
    cw = f"{where}: component {name!r}"
    if "." in name or not name:
        raise SystemDescriptionError(
            f"{cw}: component names must be non-empty and contain no '.', since parameters "
            "are addressed as COMPONENT.VARIABLE")
    ctype = elem.get("type", FMU_TYPE)
    if ctype != FMU_TYPE:
        raise SystemDescriptionError(f"{cw}: type {ctype!r} is not supported; only {FMU_TYPE}")
    implementation = elem.get("implementation", "any")
    if implementation not in IMPLEMENTATIONS:
        raise SystemDescriptionError(f"{cw}: implementation {implementation!r} is not one of "
                                     f"{', '.join(IMPLEMENTATIONS)} (SSP 1.0)")
    comp = Component(name, _attr(elem, "source", cw), implementation=implementation)
    connectors = elem.find(_q(SSD_NS, "Connectors"))
    for c in ([] if connectors is None else connectors.findall(_q(SSD_NS, "Connector"))):
        cname = _attr(c, "name", f"{cw}: ssd:Connector")
        kind = _attr(c, "kind", f"{cw}: connector {cname!r}")
        if kind not in KINDS:
            raise SystemDescriptionError(
                f"{cw}: connector {cname!r} has kind {kind!r}; expected one of {', '.join(KINDS)}")
        typed = [x for x in c if x.tag.startswith(f"{{{SSC_NS}}}")]
        type_, unit = "Real", None
        if typed:
            type_ = typed[0].tag.split("}")[1]
            if type_ not in TYPES:
                raise SystemDescriptionError(
                    f"{cw}: connector {cname!r} has type ssc:{type_}; supported: "
                    f"{', '.join(TYPES)}")
            unit = typed[0].get("unit")
        if comp.connector(cname) is not None:
            raise SystemDescriptionError(f"{cw}: duplicate connector name {cname!r}")
        comp.connectors.append(Connector(cname, kind, type_, unit))
    bindings = elem.find(_q(SSD_NS, "ParameterBindings"))
    for b in ([] if bindings is None else bindings.findall(_q(SSD_NS, "ParameterBinding"))):
        if b.get("prefix"):
            raise SystemDescriptionError(
                f"{cw}: parameter binding prefix {b.get('prefix')!r} is not supported; "
                "name the variables in full")
        if b.get("type", SSV_TYPE) != SSV_TYPE:
            raise SystemDescriptionError(
                f"{cw}: parameter binding type {b.get('type')!r} is not supported; use {SSV_TYPE}")
        if b.find(_q(SSD_NS, "ParameterMapping")) is not None:
            raise SystemDescriptionError(f"{cw}: ssd:ParameterMapping is not supported")
        source = b.get("source")
        if source is not None:
            ssv = _uri_to_path(source, base_dir)
            if not os.path.isfile(ssv):
                raise SystemDescriptionError(f"{cw}: parameter file {source!r} not found at {ssv}")
            params = read_ssv(ssv)
        else:
            values = b.find(_q(SSD_NS, "ParameterValues"))
            pset = None if values is None else values.find(_q(SSV_NS, "ParameterSet"))
            if pset is None:
                raise SystemDescriptionError(
                    f"{cw}: a parameter binding needs a source .ssv file or inline "
                    "ssd:ParameterValues/ssv:ParameterSet")
            params = _parse_parameter_set(pset, cw)
        comp.parameters.update(params)  # later bindings override earlier ones
    return comp


@contextlib.contextmanager
def in_archive(extracted_dir, archive):
    """An error raised in the block names ``ARCHIVE!/MEMBER``, the user's file, instead of
    the temporary folder the archive was extracted to."""
    try:
        yield
    except ConfigError as exc:
        prefix = os.path.join(str(extracted_dir), "")

        def fix(text):
            return None if text is None else text.replace(prefix, f"{archive}!/").replace(
                str(extracted_dir), f"{archive}!")

        if prefix not in str(exc) and str(extracted_dir) not in str(exc):
            raise
        try:
            named = type(exc)(fix(str(exc)), cli_message=fix(exc.cli_message))
        except TypeError:  # a subclass built otherwise
            named = SystemDescriptionError(fix(str(exc)), cli_message=fix(exc.cli_message))
        raise named from None


class _ExtractedSSP:
    """Keeps an extracted archive alive as long as the systems read from it: an entry of
    the per-user extraction cache (``extract_cache``; kept), else a temporary folder
    removed with the last system read from it."""

    def __init__(self, archive):
        from . import extract_cache

        self.sha256 = extract_cache.file_sha256(archive)
        self.cached = extract_cache.extracted(archive, self.sha256)
        if self.cached is not None:
            self.dir = self.cached
            return
        import multiprocessing.util
        import shutil
        import tempfile
        import weakref

        from .archive import safe_extract  # with zipfile: not when the cache holds it

        self.dir = tempfile.mkdtemp(prefix="phri-ssp-")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self.dir, True)
        # also when this is a multiprocessing or Dask worker, which ends with os._exit
        # (skipping atexit) after running multiprocessing's finalizers; in this process only
        multiprocessing.util.Finalize(self, shutil.rmtree, args=(self.dir, True), exitpriority=0)
        try:
            safe_extract(archive, self.dir)
        except BaseException:
            self._cleanup()
            raise


def _suffix(path):
    """``pathlib.PurePath(path).suffix``: the last part's extension, none for a name that
    starts with its only dot."""
    name = os.path.basename(path)
    i = name.rfind(".")
    return name[i:] if 0 < i < len(name) - 1 else ""


def _is_zip(path):
    import zipfile  # not for an .ssp, whose extraction the cache may hold

    return zipfile.is_zipfile(path)


def read_system(path, fmu_dirs=(), resolve=True):
    """Read a system from an ``.ssp`` archive, a bare ``.ssd`` file or a directory."""
    path = pure(path)
    if not os.path.exists(path):
        raise SystemDescriptionError(
            f"system description {str(path)!r} not found; give an .ssp archive or an .ssd file")
    if not (os.path.isdir(path) or os.path.isfile(path)):  # a fifo or a device would block the read
        raise SystemDescriptionError(
            f"system description {str(path)!r} is not a regular file or a directory; give an "
            ".ssp archive or an .ssd file")
    if os.path.isdir(path):
        ssd = os.path.join(path, SSD_NAME)
        if not os.path.isfile(ssd):
            raise SystemDescriptionError(f"directory {path} holds no {SSD_NAME}")
        return parse_ssd(ssd, resolve=resolve, fmu_dirs=fmu_dirs)
    suffix = _suffix(path).lower()
    if suffix == ".ssd":
        return parse_ssd(path, resolve=resolve, fmu_dirs=fmu_dirs)
    if suffix == ".ssp" or _is_zip(path):
        extracted = _ExtractedSSP(path)
        ssd = os.path.join(extracted.dir, SSD_NAME)
        if not os.path.isfile(ssd):
            raise SystemDescriptionError(f"{path}: the archive holds no {SSD_NAME} at its root")
        with in_archive(extracted.dir, path):
            if extracted.cached is not None:  # the system kept from the entry, or kept now
                from .ssd_kept import read_entry

                system = read_entry(extracted.sha256, ssd, sys.modules[__name__])
            else:
                system = parse_ssd(ssd, resolve=False)
            if resolve:
                system.resolve(fmu_dirs)
        system.origin = str(path)
        system._extracted = extracted  # keep the FMUs on disk while the system lives
        return system
    raise SystemDescriptionError(
        f"{path}: unknown system description; give an .ssp archive or an .ssd file")


# ---------------------------------------------------------------------------
# writing

PARAMETER_SET = "default"
"""Name of every ssv:ParameterSet the writer emits (inline or in an .ssv file).

SSP 1.0 lets a tool choose which named parameter sets to apply. libcosim applies every
component's bindings, Ecos applies one named set at initialisation
(``EcosSimulation.init(parameter_set="default")``, ``ecos simulate --parameterSet
default``), so all components' sets share this one name. Reading accepts any name and
applies every binding (docs/interop.md)."""


def _format_value(type_, value):
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _et():
    """ElementTree, with the prefixes the writers use registered: imported by the writers
    only (reading builds ``untrusted_xml``'s own tree)."""
    import xml.etree.ElementTree as ET

    for prefix, uri in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS)):
        ET.register_namespace(prefix, uri)
    return ET


def _parameter_set_element(name, parameters):
    ET = _et()
    pset = ET.Element(_q(SSV_NS, "ParameterSet"), {"version": "1.0", "name": name})
    plist = ET.SubElement(pset, _q(SSV_NS, "Parameters"))
    for p in parameters.values():
        pe = ET.SubElement(plist, _q(SSV_NS, "Parameter"), {"name": p.name})
        ET.SubElement(pe, _q(SSV_NS, p.type), {"value": _format_value(p.type, p.value)})
    return pset


def ssd_tree(system, sources=None, ssv_files=None):
    """The SSD XML of ``system``. ``sources`` overrides component sources; ``ssv_files``
    maps component names to .ssv URIs to reference instead of inline bindings."""
    ET = _et()
    sources = sources or {}
    ssv_files = ssv_files or {}
    root = ET.Element(_q(SSD_NS, "SystemStructureDescription"),
                      {"version": "1.0", "name": system.name, "generationTool": "phri-cosim"})
    attrs = {"name": system.name}
    if system.description:
        attrs["description"] = system.description
    sys_elem = ET.SubElement(root, _q(SSD_NS, "System"), attrs)
    elements = ET.SubElement(sys_elem, _q(SSD_NS, "Elements"))
    units = []
    for comp in system.components.values():
        ce = ET.SubElement(elements, _q(SSD_NS, "Component"),
                           {"name": comp.name, "type": FMU_TYPE,
                            "source": sources.get(comp.name, comp.source)})
        if comp.implementation != "any":
            ce.set("implementation", comp.implementation)
        if comp.connectors:
            cons = ET.SubElement(ce, _q(SSD_NS, "Connectors"))
            for c in comp.connectors:
                con = ET.SubElement(cons, _q(SSD_NS, "Connector"), {"name": c.name, "kind": c.kind})
                te = ET.SubElement(con, _q(SSC_NS, c.type))
                if c.unit and c.type == "Real":
                    if base_unit_attributes(c.unit) is None:  # referenced units are defined
                        log.warning("component %s connector %s: unit %r is not one the unit "
                                    "parser knows (orchestrator.engine.units); written without "
                                    "its unit", comp.name, c.name, c.unit)
                        continue
                    te.set("unit", c.unit)
                    if c.unit not in units:
                        units.append(c.unit)
        if comp.parameters:
            pbs = ET.SubElement(ce, _q(SSD_NS, "ParameterBindings"))
            if comp.name in ssv_files:
                ET.SubElement(pbs, _q(SSD_NS, "ParameterBinding"),
                              {"type": SSV_TYPE, "source": ssv_files[comp.name]})
            else:
                pb = ET.SubElement(pbs, _q(SSD_NS, "ParameterBinding"), {"type": SSV_TYPE})
                pv = ET.SubElement(pb, _q(SSD_NS, "ParameterValues"))
                pv.append(_parameter_set_element(PARAMETER_SET, comp.parameters))
    if system.connections:
        conns = ET.SubElement(sys_elem, _q(SSD_NS, "Connections"))
        for c in system.connections:
            ET.SubElement(conns, _q(SSD_NS, "Connection"),
                          {"startElement": c.start_element, "startConnector": c.start_connector,
                           "endElement": c.end_element, "endConnector": c.end_connector})
    if units:
        ue = ET.SubElement(root, _q(SSD_NS, "Units"))
        for u in units:
            ud = ET.SubElement(ue, _q(SSC_NS, "Unit"), {"name": u})
            ET.SubElement(ud, _q(SSC_NS, "BaseUnit"), base_unit_attributes(u))
    exp = system.experiment
    de_attrs = {"startTime": repr(float(exp.start_time))}
    if exp.stop_time is not None:
        de_attrs["stopTime"] = repr(float(exp.stop_time))
    de = ET.SubElement(root, _q(SSD_NS, "DefaultExperiment"), de_attrs)
    if exp.step_size is not None:
        anns = ET.SubElement(de, _q(SSD_NS, "Annotations"))
        ann = ET.SubElement(anns, _q(SSC_NS, "Annotation"), {"type": OSP_ANNOTATION})
        alg = ET.SubElement(ann, _q(OSP_NS, "Algorithm"))
        ET.SubElement(alg, _q(OSP_NS, "FixedStepAlgorithm"),
                      {"baseStepSize": repr(float(exp.step_size))})
    ET.indent(root)
    return ET.ElementTree(root)


def _tree_bytes(tree):
    return _et().tostring(tree.getroot(), encoding="UTF-8", xml_declaration=True) + b"\n"


def write_ssd(system, path, sources=None):
    """Write ``system`` as a bare SSD file (sources as they are, or ``sources``)."""
    as_path(path).write_bytes(_tree_bytes(ssd_tree(system, sources)))


def write_ssv(name, parameters, path):
    ET = _et()
    tree = ET.ElementTree(_parameter_set_element(name, parameters))
    ET.indent(tree.getroot())
    as_path(path).write_bytes(_tree_bytes(tree))


def write_ssp(system, path, include_fmus=True, ssv=False):
    """Write ``system`` as an ``.ssp`` archive: SystemStructure.ssd plus, with
    ``include_fmus``, each component's FMU under ``resources/`` (shared FMUs
    stored once); with ``ssv``, the bindings as ``resources/COMPONENT.ssv``.

    Reproducible: SystemStructure.ssd first, the other members sorted by name, each
    stamped by ``zipstamp.member_info`` (``SOURCE_DATE_EPOCH`` or 1980-01-01, mode
    0644), so one system and one set of FMUs give the same bytes."""
    import hashlib
    import zipfile

    from .zipstamp import build_epoch, member_info

    ET = _et()
    path = as_path(path)
    sources, members, by_hash = {}, {}, {}
    if include_fmus:
        for comp in system.components.values():
            if comp.path is None:
                raise SystemDescriptionError(
                    f"component {comp.name!r} has no resolved FMU to put in the archive")
            data = as_path(comp.path).read_bytes()
            digest = hashlib.sha256(data).hexdigest()
            if digest in by_hash:
                sources[comp.name] = by_hash[digest]
                continue
            member = f"resources/{as_path(comp.path).name}"
            if member in members:
                member = f"resources/{comp.name}_{as_path(comp.path).name}"
            members[member] = as_path(comp.path)
            by_hash[digest] = member
            sources[comp.name] = member
    ssv_files, ssv_members = {}, {}
    if ssv:
        for comp in system.components.values():
            if comp.parameters:
                member = f"resources/{comp.name}.ssv"
                ssv_files[comp.name] = member
                tree = ET.ElementTree(_parameter_set_element(PARAMETER_SET, comp.parameters))
                ET.indent(tree.getroot())
                ssv_members[member] = _tree_bytes(tree)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_dir():
        raise ConfigError(f"{str(path)!r} is a directory; give the path of the .ssp file "
                          "to write")
    epoch = build_epoch()
    contents = {**ssv_members, **{member: src.read_bytes() for member, src in members.items()}}
    tmp = path.with_name(path.name + ".tmp")
    try:
        with zipfile.ZipFile(tmp, "w") as zf:
            zf.writestr(member_info(SSD_NAME, epoch),
                        _tree_bytes(ssd_tree(system, sources, ssv_files)))
            for member in sorted(contents):
                zf.writestr(member_info(member, epoch), contents[member])
        os.replace(tmp, path)
    except BaseException:  # a full disk, a signal: no temporary file left behind
        tmp.unlink(missing_ok=True)
        raise
    return path
