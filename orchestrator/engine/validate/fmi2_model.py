"""An FMI 2.0 modelDescription.xml read into plain Python objects, for the static rules.

Nothing here judges the model: ``read_fmu`` and ``parse_model_description`` only
collect what the rules of ``fmi2_rules`` look at (variables with their 1-based
ScalarVariable index, unit and type definitions, ModelStructure, the interfaces
and the archive's member names). Untrusted XML is parsed with defusedxml (no DTD
entities, no external references). Attribute values are kept as the strings the
file has; the rules parse numbers themselves so that they can name a bad value.
"""

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from defusedxml import ElementTree as DefusedET

TYPE_TAGS = ("Real", "Integer", "Boolean", "String", "Enumeration")
# value references are unique per base type; Integer and Enumeration share one (2.2.7)
BASE_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String"}
MAX_MD_BYTES = 64 * 1024 * 1024


class ModelDescriptionUnreadable(Exception):
    """The archive or its modelDescription.xml cannot be read at all."""


@dataclass
class Variable:
    index: int                      # 1-based position in ModelVariables (2.2.8)
    name: str
    attrs: dict                     # the ScalarVariable attributes, as written
    type: str | None                # Real, Integer, Boolean, String, Enumeration
    type_attrs: dict                # the attributes of the type element, as written

    @property
    def causality(self):
        return self.attrs.get("causality", "local")

    @property
    def variability(self):
        """As written, else the schema's default, "continuous", for every type
        (fmi2ScalarVariable.xsd; so a non-Real variable without the attribute breaks
        "only Real variables can be continuous", FMI 2.0 section 2.2.7)."""
        return self.attrs.get("variability", "continuous")

    @property
    def initial(self):
        return self.attrs.get("initial")

    @property
    def value_reference(self):
        return self.attrs.get("valueReference")

    @property
    def start(self):
        return self.type_attrs.get("start")

    @property
    def declared_type(self):
        return self.type_attrs.get("declaredType")


@dataclass
class Unknown:
    """One ``<Unknown>`` of Outputs, Derivatives or InitialUnknowns."""
    index: str | None
    dependencies: str | None        # None: attribute absent
    dependencies_kind: str | None


@dataclass
class Model:
    fmi_version: str | None
    attrs: dict                                     # fmiModelDescription attributes
    interfaces: dict = field(default_factory=dict)  # 'CoSimulation'/'ModelExchange' -> attrs
    source_files: dict = field(default_factory=dict)  # interface -> [file names]
    units: dict = field(default_factory=dict)       # unit name -> [display unit names]
    unit_order: list = field(default_factory=list)  # unit names as declared (duplicates kept)
    types: dict = field(default_factory=dict)       # SimpleType name -> (tag, attrs)
    type_order: list = field(default_factory=list)
    default_experiment: dict | None = None
    variables: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    derivatives: list = field(default_factory=list)
    initial_unknowns: list = field(default_factory=list)
    members: list = field(default_factory=list)     # the FMU archive's member names
    archive: object = None                          # callable(member) -> bytes, or None

    def variable(self, index_text):
        """The Variable a 1-based index string points to, or None when it does not parse
        or is out of range."""
        try:
            i = int(index_text)
        except (TypeError, ValueError):
            return None
        return self.variables[i - 1] if 1 <= i <= len(self.variables) else None


def _local(tag):
    return tag.rsplit("}", 1)[-1]


def _unknowns(parent):
    if parent is None:
        return []
    return [Unknown(u.get("index"), u.get("dependencies"), u.get("dependenciesKind"))
            for u in parent if _local(u.tag) == "Unknown"]


def parse_model_description(data):
    """A Model from modelDescription.xml bytes (raises ModelDescriptionUnreadable)."""
    try:
        root = DefusedET.fromstring(data, forbid_dtd=False, forbid_entities=True,
                                    forbid_external=True)
    except Exception as exc:  # ParseError, DefusedXmlException, encoding errors
        raise ModelDescriptionUnreadable(
            f"modelDescription.xml is not readable XML ({type(exc).__name__}: {exc})") from None
    model = Model(fmi_version=root.get("fmiVersion"), attrs=dict(root.attrib))
    for child in root:
        tag = _local(child.tag)
        if tag in ("CoSimulation", "ModelExchange"):
            model.interfaces[tag] = dict(child.attrib)
            files = []
            for sf in child:
                if _local(sf.tag) == "SourceFiles":
                    files += [f.get("name", "") for f in sf if _local(f.tag) == "File"]
            model.source_files[tag] = files
        elif tag == "UnitDefinitions":
            for unit in child:
                if _local(unit.tag) != "Unit":
                    continue
                name = unit.get("name")
                model.unit_order.append(name)
                model.units[name] = [d.get("name") for d in unit
                                     if _local(d.tag) == "DisplayUnit"]
        elif tag == "TypeDefinitions":
            for st in child:
                if _local(st.tag) != "SimpleType":
                    continue
                elems = [e for e in st if _local(e.tag) in TYPE_TAGS]
                name = st.get("name")
                model.type_order.append(name)
                model.types[name] = ((_local(elems[0].tag), dict(elems[0].attrib))
                                     if elems else (None, {}))
        elif tag == "DefaultExperiment":
            model.default_experiment = dict(child.attrib)
        elif tag == "ModelVariables":
            for sv in child:
                if _local(sv.tag) != "ScalarVariable":
                    continue
                elems = [e for e in sv if _local(e.tag) in TYPE_TAGS]
                model.variables.append(Variable(
                    index=len(model.variables) + 1, name=sv.get("name", ""),
                    attrs=dict(sv.attrib),
                    type=_local(elems[0].tag) if elems else None,
                    type_attrs=dict(elems[0].attrib) if elems else {}))
        elif tag == "ModelStructure":
            parts = {_local(p.tag): p for p in child}
            model.outputs = _unknowns(parts.get("Outputs"))
            model.derivatives = _unknowns(parts.get("Derivatives"))
            model.initial_unknowns = _unknowns(parts.get("InitialUnknowns"))
    return model


def read_description_bytes(path):
    """(modelDescription.xml's bytes, the archive's member names) of the FMU at ``path``,
    of either FMI version (raises ModelDescriptionUnreadable)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            members = zf.namelist()
            info = zf.getinfo("modelDescription.xml")
            if info.file_size > MAX_MD_BYTES:
                raise ModelDescriptionUnreadable(
                    f"modelDescription.xml is {info.file_size} bytes, more than {MAX_MD_BYTES}")
            return zf.read(info), members
    except KeyError:
        raise ModelDescriptionUnreadable(f"{path.name} has no modelDescription.xml") from None
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise ModelDescriptionUnreadable(f"{path.name} is not a readable FMU ({exc})") from None


def read_fmu(path):
    """The Model of the FMU archive at ``path``, with the archive's member names and a
    reader for its members (raises ModelDescriptionUnreadable)."""
    data, members = read_description_bytes(path)
    model = parse_model_description(data)
    model.members = members

    def read(member):
        with zipfile.ZipFile(path) as zf:
            return zf.read(member)

    model.archive = read
    return model
