"""The native FMUs as FMI 3.0: HapticControllerNative3.fmu and TableHumanPlantNative3.fmu.

Each is built from the same C sources as its FMI 2.0 twin (:mod:`.native_controller`,
:mod:`.native_plant`) plus the FMI 3.0 layer in ``native_common/`` (``fmi3_instance.c``,
and ``fmi3_me.c`` for an FMU that is also Model Exchange): every fmi3 call is the twin's
fmi2 call, so the FMI 3.0 FMU computes what the FMI 2.0 one computes, bit for bit, with
the same messages. The library exports only the ``fmi3*`` symbols (a linker version
script) and lives in ``binaries/x86_64-linux`` (FMI 3.0's platform tuple).

``modelDescription.xml`` is the twin's, translated by :func:`fmi3_description`: the same
variables, value references, units, start values and DefaultExperiment; Real is Float64,
Integer is Int32; the independent variable ``time`` gets the next value reference; the
ModelStructure lists ``Output``, ``ContinuousStateDerivative`` and ``InitialUnknown`` by
value reference. The instantiation token is a hash of the twin's GUID, the FMI 3.0 layer
and the FMI 3.0 description.
"""

import copy
import hashlib
import os
import shutil
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, fromstring, tostring

from ..engine.units import base_unit_attributes
from .native import (
    COMMON_DIR,
    NativeBuildError,
    c_string,
    compile_library,
    fmi2_headers,
    guid_of,
    model_description,
)

SUFFIX = "3"  # HapticControllerNative -> HapticControllerNative3
PLATFORM = "x86_64-linux"
FMI3_SOURCES = ("fmi3_instance.c",)
FMI3_ME_SOURCES = ("fmi3_me.c",)  # an FMU that is also Model Exchange
FMI3_NO_ME_SOURCES = ("fmi3_no_me.c",)  # one that is not: the ME calls refuse
FMI3_HEADERS = ("fmi3_instance.h",)
FMI3_GENERATED = "phri_fmi3_generated.h"
EXPORTS = "phri_fmi3.map"
EXPORTS_TEXT = "{ global: fmi3*; local: *; };\n"
TIME_DESCRIPTION = "simulation time, the independent variable"

# FMI 2.0 -> FMI 3.0 names
_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
_TYPE_ATTRIBUTES = {
    "Float64": ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min",
                "max", "nominal", "unbounded", "start", "derivative", "reinit"),
    "Int32": ("declaredType", "quantity", "min", "max", "start"),
    "Boolean": ("declaredType", "start"),
    "String": ("declaredType",),
}
_VARIABLE_ATTRIBUTES = ("name", "valueReference", "description", "causality", "variability",
                        "initial", "canHandleMultipleSetPerTimeInstant")
_COMMON_CAPABILITIES = {"modelIdentifier": "modelIdentifier",
                        "needsExecutionTool": "needsExecutionTool",
                        "canBeInstantiatedOnlyOncePerProcess":
                            "canBeInstantiatedOnlyOncePerProcess",
                        "canGetAndSetFMUstate": "canGetAndSetFMUState",
                        "canSerializeFMUstate": "canSerializeFMUState",
                        "providesDirectionalDerivative": "providesDirectionalDerivatives"}
_CS_CAPABILITIES = {"canHandleVariableCommunicationStepSize":
                    "canHandleVariableCommunicationStepSize",
                    "maxOutputDerivativeOrder": "maxOutputDerivativeOrder"}
_STRUCTURE = (("Outputs", "Output"), ("Derivatives", "ContinuousStateDerivative"),
              ("InitialUnknowns", "InitialUnknown"))


def fmu3_name(model_identifier):
    """The FMI 3.0 twin's model identifier."""
    return model_identifier + SUFFIX


def _capabilities(old, names, model_identifier):
    attrs = {new: old.get(key) for key, new in names.items() if old.get(key) is not None}
    attrs["modelIdentifier"] = model_identifier
    return attrs


def fmi3_description(fmi2_xml, model_identifier, token):
    """The FMI 3.0 modelDescription.xml (bytes) of the FMI 2.0 one ``fmi2_xml`` (bytes)."""
    old = fromstring(fmi2_xml)
    if old.get("fmiVersion") != "2.0":
        raise NativeBuildError(f"not an FMI 2.0 description: fmiVersion {old.get('fmiVersion')!r}")
    root = Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for key in ("modelName", "description", "author", "version", "copyright", "license",
                "generationTool", "generationDateAndTime", "variableNamingConvention"):
        if old.get(key) is not None:
            root.set(key, old.get(key))
    root.set("modelName", model_identifier)
    root.set("instantiationToken", token)
    me, cs = old.find("ModelExchange"), old.find("CoSimulation")
    if me is not None:
        attrs = _capabilities(me, _COMMON_CAPABILITIES, model_identifier)
        attrs["needsCompletedIntegratorStep"] = (
            "false" if me.get("completedIntegratorStepNotNeeded") == "true" else "true")
        SubElement(root, "ModelExchange", attrs)
    if cs is not None:
        attrs = _capabilities(cs, {**_COMMON_CAPABILITIES, **_CS_CAPABILITIES},
                              model_identifier)
        attrs.update(hasEventMode="false", mightReturnEarlyFromDoStep="false",
                     providesIntermediateUpdate="false")
        SubElement(root, "CoSimulation", attrs)
    units = old.find("UnitDefinitions")
    units = copy.deepcopy(units) if units is not None else Element("UnitDefinitions")
    if "s" not in {u.get("name") for u in units}:
        unit = SubElement(units, "Unit", name="s")
        SubElement(unit, "BaseUnit", base_unit_attributes("s"))
        units[:] = sorted(units, key=lambda u: u.get("name"))
    root.append(units)
    if old.find("TypeDefinitions") is not None and len(old.find("TypeDefinitions")):
        raise NativeBuildError("the FMI 2.0 description has TypeDefinitions, which "
                               "fmi3_description does not translate")
    for name in ("LogCategories", "DefaultExperiment"):
        if old.find(name) is not None:
            root.append(copy.deepcopy(old.find(name)))
    old_vars = list(old.find("ModelVariables"))
    vr_of_index = {i + 1: sv.get("valueReference") for i, sv in enumerate(old_vars)}
    time_vr = str(1 + max(int(sv.get("valueReference")) for sv in old_vars))
    variables = SubElement(root, "ModelVariables")
    SubElement(variables, "Float64", {"name": "time", "valueReference": time_vr,
                                      "description": TIME_DESCRIPTION,
                                      "causality": "independent",
                                      "variability": "continuous", "unit": "s"})
    for sv in old_vars:
        (typed,) = list(sv)
        kind = _TYPES.get(typed.tag)
        if kind is None:
            raise NativeBuildError(f"variable {sv.get('name')!r} has the type {typed.tag}, "
                                   "which fmi3_description does not translate")
        attrs = {k: sv.get(k) for k in _VARIABLE_ATTRIBUTES if sv.get(k) is not None}
        attrs.update({k: typed.get(k) for k in _TYPE_ATTRIBUTES[kind]
                      if typed.get(k) is not None})
        if "derivative" in attrs:  # FMI 2.0: an index; FMI 3.0: a value reference
            attrs["derivative"] = vr_of_index[int(attrs["derivative"])]
        var = SubElement(variables, kind, attrs)
        if kind == "String" and typed.get("start") is not None:
            SubElement(var, "Start", value=typed.get("start"))
    structure = SubElement(root, "ModelStructure")
    old_structure = old.find("ModelStructure")
    for group, tag in _STRUCTURE:
        for unknown in old_structure.findall(f"{group}/Unknown"):
            attrs = {"valueReference": vr_of_index[int(unknown.get("index"))]}
            deps = unknown.get("dependencies")
            if deps is not None:
                attrs["dependencies"] = " ".join(vr_of_index[int(i)] for i in deps.split())
                if unknown.get("dependenciesKind") is not None:
                    attrs["dependenciesKind"] = unknown.get("dependenciesKind")
            SubElement(structure, tag, attrs)
    return parseString(tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


@dataclass(frozen=True)
class NativeFMU3:
    """The FMI 3.0 twin of a :class:`.native.NativeFMU`."""

    twin: object  # the NativeFMU

    @property
    def model_identifier(self):
        return fmu3_name(self.twin.model_identifier)

    @property
    def fmu_name(self):
        return f"{self.model_identifier}.fmu"

    @property
    def model_exchange(self):
        return self.twin.extend is not None and b"<ModelExchange" in self._fmi2_xml("{g}")

    def _fmi2_xml(self, guid):
        return model_description(self.twin, guid)

    @property
    def own_sources(self):
        return FMI3_SOURCES + (FMI3_ME_SOURCES if self.model_exchange else FMI3_NO_ME_SOURCES)

    @property
    def all_sources(self):
        return (*self.twin.all_sources, *self.own_sources)

    def files(self):
        return self.twin.files() + [(n, COMMON_DIR / n)
                                    for n in (*self.own_sources, *FMI3_HEADERS)]

    def header(self, guid):
        """The twin's generated header, with this FMU's identifier and token."""
        lines = []
        for line in self.twin.header(guid).splitlines():
            if line.startswith("#define ") and line.split()[1].endswith("_MODEL_IDENTIFIER"):
                line = f"#define {line.split()[1]} {c_string(self.model_identifier)}"
            lines.append(line)
        return "\n".join(lines) + "\n"

    def description(self, token):
        return fmi3_description(self._fmi2_xml(token), self.model_identifier, token)

    def counts_header(self, token):
        """phri_fmi3_generated.h: what fmi3_me.c needs, counted in the description."""
        root = fromstring(self.description(token))
        n_states = len(root.findall("ModelStructure/ContinuousStateDerivative"))
        n_events = len(root.findall("ModelStructure/EventIndicator"))
        return ("/* Generated by orchestrator/fmukit/native_fmi3.py from the FMI 3.0 "
                "modelDescription.xml: do not edit. */\n"
                "#ifndef PHRI_FMI3_GENERATED_H\n#define PHRI_FMI3_GENERATED_H\n"
                f"#define FI3_N_CONTINUOUS_STATES {n_states}\n"
                f"#define FI3_N_EVENT_INDICATORS {n_events}\n#endif\n")

    def token(self):
        """The instantiation token: changes with the twin, the FMI 3.0 layer or the XML."""
        digest = hashlib.sha256(guid_of(self.twin).encode())
        for name in (*self.own_sources, *FMI3_HEADERS):
            digest.update((COMMON_DIR / name).read_bytes())
        xml = self.description("{token}").decode()
        digest.update("\n".join(line for line in xml.splitlines()
                                if "generationDateAndTime" not in line).encode())
        return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL,
                                    "phri-cosim-fmi3:" + digest.hexdigest())) + "}"


def build_description(sources, fmu3):
    """sources/buildDescription.xml: how to compile the source-code FMU."""
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    config = SubElement(root, "BuildConfiguration", modelIdentifier=fmu3.model_identifier)
    files = SubElement(config, "SourceFileSet", language="C99")
    for name in sources:
        SubElement(files, "SourceFile", name=name)
    return parseString(tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


def build_native_fmu3(twin, out_dir, compiler):
    """Compile the FMI 3.0 twin of the NativeFMU ``twin`` and write
    ``out_dir/<id>3.fmu`` (x86_64-linux); returns its path, raises NativeBuildError."""
    fmu3 = NativeFMU3(twin)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    token = fmu3.token()
    ident = fmu3.model_identifier
    with tempfile.TemporaryDirectory(prefix=f"phri_{ident}_") as tmp:
        tmp = Path(tmp)
        generated = {twin.generated: fmu3.header(token)}
        if fmu3.model_exchange:
            generated[FMI3_GENERATED] = fmu3.counts_header(token)
        for name, text in generated.items():
            (tmp / name).write_text(text)
        names = [name for name, _ in fmu3.files()]
        for name, path in fmu3.files():
            shutil.copy2(path, tmp / name)
        (tmp / EXPORTS).write_text(EXPORTS_TEXT)
        library = tmp / f"{ident}.so"
        compile_library(compiler, [tmp / s for s in fmu3.all_sources],
                        (tmp, check_headers()), library,
                        extra=(f"-Wl,--version-script={tmp / EXPORTS}",))
        dest = out_dir / fmu3.fmu_name
        partial = dest.with_suffix(".fmu.partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", fmu3.description(token))
            zf.write(library, f"binaries/{PLATFORM}/{ident}.so")
            for name in (*names, *generated):
                zf.write(tmp / name, f"sources/{name}")
            zf.writestr("sources/buildDescription.xml",
                        build_description(fmu3.all_sources, fmu3))
        os.replace(partial, dest)
    return dest


def check_headers():
    """fmpy's FMI 3.0 C headers are where the FMI 2.0 ones are (``fmpy/c-code``)."""
    path = fmi2_headers()
    if not (path / "fmi3Functions.h").is_file():
        raise NativeBuildError(f"fmpy ships no FMI 3.0 headers in {path}")
    return path
