"""An FMI 3.0 modelDescription.xml read into plain Python objects, for the static FMI 3.0
rules (``fmi3_rules``).

As ``fmi2_model`` for FMI 2.0: nothing here judges the model. Variables are the typed
elements of ``ModelVariables`` (``<Float64 .../>``, ``<Int32 .../>`` ...) with their
``Dimension`` children and, for String and Binary, their ``Start`` children; the
ModelStructure is the list of its ``Output``, ``ContinuousStateDerivative``,
``ClockedState``, ``InitialUnknown`` and ``EventIndicator`` elements. Untrusted XML is
parsed with defusedxml.
"""

from dataclasses import dataclass, field

from defusedxml import ElementTree as DefusedET

from .fmi2_model import ModelDescriptionUnreadable, read_description_bytes

FLOAT_TYPES = ("Float32", "Float64")
INT_TYPES = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
TYPE_TAGS = (*FLOAT_TYPES, *INT_TYPES, "Boolean", "String", "Binary", "Enumeration", "Clock")
INT_RANGE = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
             "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
             "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
             "Enumeration": (-2**63, 2**63 - 1)}
STRUCTURE_TAGS = ("Output", "ContinuousStateDerivative", "ClockedState", "InitialUnknown",
                  "EventIndicator")


@dataclass
class Variable:
    name: str
    type: str                      # the element's tag: Float64, Int32, Clock ...
    attrs: dict                    # its attributes, as written
    dimensions: list = field(default_factory=list)  # attribute dicts of <Dimension>
    starts: list = field(default_factory=list)      # String/Binary <Start value=...>

    @property
    def causality(self):
        return self.attrs.get("causality", "local")

    @property
    def variability(self):
        """As written, else the default: continuous for Float32/Float64, discrete for the
        other types (FMI 3.0 section 2.4.7.4)."""
        default = "continuous" if self.type in FLOAT_TYPES else "discrete"
        return self.attrs.get("variability", default)

    @property
    def initial(self):
        return self.attrs.get("initial")

    @property
    def value_reference(self):
        return self.attrs.get("valueReference")

    @property
    def start(self):
        if self.type in ("String", "Binary"):
            return self.starts[0] if self.starts else None
        return self.attrs.get("start")


@dataclass
class StructureEntry:
    kind: str                      # Output, ContinuousStateDerivative, InitialUnknown ...
    value_reference: str | None
    dependencies: str | None
    dependencies_kind: str | None


@dataclass
class Model3:
    fmi_version: str | None
    attrs: dict
    interfaces: dict = field(default_factory=dict)  # CoSimulation/ModelExchange/... -> attrs
    units: dict = field(default_factory=dict)       # unit name -> [display unit names]
    types: dict = field(default_factory=dict)       # type definition name -> (tag, attrs)
    variables: list = field(default_factory=list)
    structure: list = field(default_factory=list)   # StructureEntry, in document order
    members: list = field(default_factory=list)

    def by_vr(self):
        """{value reference text: [variables]} (a list: duplicates are a rule's to find)."""
        out = {}
        for v in self.variables:
            out.setdefault(v.value_reference, []).append(v)
        return out

    def entries(self, kind):
        return [e for e in self.structure if e.kind == kind]


def _local(tag):
    return tag.rsplit("}", 1)[-1]


def parse_model_description3(data):
    """A Model3 from modelDescription.xml bytes (raises ModelDescriptionUnreadable)."""
    try:
        root = DefusedET.fromstring(data, forbid_dtd=False, forbid_entities=True,
                                    forbid_external=True)
    except Exception as exc:
        raise ModelDescriptionUnreadable(
            f"modelDescription.xml is not readable XML ({type(exc).__name__}: {exc})") from None
    model = Model3(fmi_version=root.get("fmiVersion"), attrs=dict(root.attrib))
    for child in root:
        tag = _local(child.tag)
        if tag in ("CoSimulation", "ModelExchange", "ScheduledExecution"):
            model.interfaces[tag] = dict(child.attrib)
        elif tag == "UnitDefinitions":
            for unit in child:
                if _local(unit.tag) == "Unit":
                    model.units[unit.get("name")] = [d.get("name") for d in unit
                                                     if _local(d.tag) == "DisplayUnit"]
        elif tag == "TypeDefinitions":
            for t in child:
                name = _local(t.tag)
                if name.endswith("Type"):
                    model.types[t.get("name")] = (name[:-4], dict(t.attrib))
        elif tag == "ModelVariables":
            for v in child:
                vt = _local(v.tag)
                if vt not in TYPE_TAGS:
                    continue
                model.variables.append(Variable(
                    name=v.get("name", ""), type=vt, attrs=dict(v.attrib),
                    dimensions=[dict(d.attrib) for d in v if _local(d.tag) == "Dimension"],
                    starts=[s.get("value") for s in v if _local(s.tag) == "Start"]))
        elif tag == "ModelStructure":
            for e in child:
                kind = _local(e.tag)
                if kind in STRUCTURE_TAGS:
                    model.structure.append(StructureEntry(
                        kind, e.get("valueReference"), e.get("dependencies"),
                        e.get("dependenciesKind")))
    return model


def read_fmu3(path):
    """The Model3 of the FMU archive at ``path`` with its member names."""
    data, members = read_description_bytes(path)
    model = parse_model_description3(data)
    model.members = members
    return model
