"""``phri-cosim info FMU|SSP``: what an FMU or a system holds, as text or JSON.

An FMU: FMI version, interfaces (Co-Simulation, Model Exchange), GUID, generation
tool, default experiment, capability flags, and every variable with causality,
variability, type, unit, start and description. A system (.ssp/.ssd): its
components with their FMU files, connections, parameter bindings and default
experiment.
"""

import contextlib
from pathlib import Path

from .errors import ConfigError
from .fmi3_types import type_label
from .fmu import FMUModel
from .interfaces import interfaces_of
from .ssp import read_system

CAPABILITIES = ("canHandleVariableCommunicationStepSize", "canBeInstantiatedOnlyOncePerProcess",
                "canGetAndSetFMUstate", "canSerializeFMUstate", "needsExecutionTool",
                "providesDirectionalDerivative", "canInterpolateInputs")


def fmu_info(path):
    """A plain-data description of the FMU at ``path``."""
    model = FMUModel.load(path)
    md = model.md
    interfaces = {}
    for kind, iface in (("CoSimulation", md.coSimulation), ("ModelExchange", md.modelExchange)):
        if iface is not None:
            interfaces[kind] = {"modelIdentifier": iface.modelIdentifier,
                                **{c: getattr(iface, c) for c in CAPABILITIES
                                   if getattr(iface, c, None) is not None}}
    if md.modelExchange is not None:  # what an integrator needs to know
        interfaces["ModelExchange"].update(
            continuousStates=md.numberOfContinuousStates,
            eventIndicators=md.numberOfEventIndicators,
            needsCompletedIntegratorStep=md.modelExchange.needsCompletedIntegratorStep)
    de = md.defaultExperiment
    experiment = None if de is None else {
        "startTime": de.startTime, "stopTime": de.stopTime, "stepSize": de.stepSize,
        "tolerance": de.tolerance}
    variables = [{"name": v.name, "valueReference": v.valueReference, "causality": v.causality,
                  "variability": v.variability, "type": type_label(model, v), "unit": model.unit(v),
                  "start": v.start, "description": v.description}
                 for v in md.modelVariables]
    return {"kind": "fmu", "path": str(model.path), "fmiVersion": md.fmiVersion,
            "modelName": md.modelName, "guid": md.guid, "description": md.description,
            "generationTool": md.generationTool, "interfaces": interfaces,
            "defaultExperiment": experiment, "variables": variables, "sha256": model.sha256}


def system_info(path):
    """A plain-data description of the SSP system at ``path``."""
    system = read_system(path, resolve=False)
    with contextlib.suppress(ConfigError):  # a missing FMU shows as not found, no error
        system.resolve()
    exp = system.experiment
    return {"kind": "system", "path": str(path), "name": system.name,
            "description": system.description,
            "defaultExperiment": {"startTime": exp.start_time, "stopTime": exp.stop_time,
                                  "stepSize": exp.step_size},
            "components": [{"name": c.name, "source": c.source,
                            "fmu": str(c.path) if c.path else None,
                            "interface": _default_interface(c),
                            "connectors": [{"name": k.name, "kind": k.kind, "type": k.type,
                                            "unit": k.unit} for k in c.connectors]}
                           for c in system.components.values()],
            "connections": [str(c) for c in system.connections],
            "bindings": system.bindings()}


def _default_interface(component):
    """The interface the master uses unless told otherwise (the SSD's ``implementation``,
    else CoSimulation when offered), with the others the FMU offers."""
    if component.path is None:
        return None
    try:
        offered = interfaces_of(FMUModel.load(component.path))
    except ConfigError:
        return None
    if not offered:
        return "none"
    used = offered[0] if component.implementation == "any" else component.implementation
    others = [i for i in offered if i != used]
    return used + (f" (also offers {', '.join(others)})" if others else "")


def describe(path):
    """fmu_info or system_info by the file's kind."""
    suffix = Path(path).suffix.lower()
    if suffix == ".fmu":
        return fmu_info(path)
    if suffix in (".ssp", ".ssd") or Path(path).is_dir():
        return system_info(path)
    raise ConfigError(f"info: {path!r} is neither an .fmu nor an .ssp/.ssd system")


def _fmt(value):
    return "" if value is None else str(value)


def format_info(info):
    """The description as text (a header, then aligned tables)."""
    lines = []
    if info["kind"] == "fmu":
        lines += [f"FMU           {info['path']}",
                  f"FMI version   {info['fmiVersion']}",
                  f"model name    {info['modelName']}",
                  f"GUID          {info['guid']}",
                  f"generated by  {_fmt(info['generationTool'])}",
                  f"description   {_fmt(info['description'])}"]
        for kind, caps in info["interfaces"].items():
            flags = ", ".join(f"{k}={v}" for k, v in caps.items() if k != "modelIdentifier")
            lines.append(f"interface     {kind} ({caps['modelIdentifier']}): {flags}")
        de = info["defaultExperiment"]
        if de:
            lines.append("experiment    " + ", ".join(f"{k}={v}" for k, v in de.items()
                                                      if v is not None))
        rows = [("name", "causality", "variability", "type", "unit", "start", "description")]
        rows += [(v["name"], v["causality"], v["variability"], v["type"], _fmt(v["unit"]),
                  _fmt(v["start"]), _fmt(v["description"])) for v in info["variables"]]
        lines += ["", f"{len(info['variables'])} variables:", *_table(rows)]
    else:
        de = info["defaultExperiment"]
        lines += [f"system        {info['name']} ({info['path']})",
                  f"description   {_fmt(info['description'])}",
                  "experiment    " + ", ".join(f"{k}={v}" for k, v in de.items()
                                               if v is not None), "",
                  f"{len(info['components'])} components:"]
        lines += _table([("name", "source", "FMU file", "interface (default)")]
                        + [(c["name"], c["source"], _fmt(c["fmu"]) or "(not found)",
                            _fmt(c["interface"])) for c in info["components"]])
        lines += ["", f"{len(info['connections'])} connections:",
                  *(f"  {c}" for c in info["connections"]),
                  "", f"{len(info['bindings'])} parameter bindings:",
                  *(f"  {k} = {v!r}" for k, v in info["bindings"].items())]
    return "\n".join(lines)


def _table(rows):
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    return ["  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
            for r in rows]
