"""The system of an ``.ssp`` kept between processes, with its extraction-cache entry.

A run of an ``.ssp`` whose extraction is an entry of the extraction cache
(``extract_cache``, checked against its manifest) reads the entry's
``SystemStructure.ssd``. What ``ssp.system_of`` derives from it, the ``System`` before its
FMUs are resolved, is kept as plain data (JSON, ``extract_cache.keep``) under the
archive's SHA-256 and the version of the code that derived it (``KEPT_VERSION``), and a
later run of the same bytes makes the same records from it instead of parsing the XML
(:func:`read_entry`). Not kept: a system whose parameter bindings read ``.ssv`` files
(those are parsed every time, with the SSD), or one with values that JSON does not hold
exactly. A kept form that is not whole, not of this form or of another version is
parsed again (and kept again).
"""

import os

from . import extract_cache
from .paths import pure

KIND = "ssd-system"  # the extraction cache's name of a kept system
FORMAT = 1  # of to_data's data
KEPT_VERSION = extract_cache.code_version(FORMAT, __file__, "ssp.py", "untrusted_xml.py",
                                          "records.py")
"""This module, the SSD reader, the tree it reads and the records' classes, as they were
when this module was imported (``extract_cache.code_version``)."""

_SCALARS = (bool, int, float, str)  # a parameter's value


def read_entry(sha256, ssd, ssp):
    """``ssp.parse_ssd(ssd, resolve=False)`` of the file ``ssd`` of the extraction cache's
    entry of the ``.ssp`` of SHA-256 ``sha256``: the system kept from it, else parsed (and
    kept). ``ssp`` is the module ``orchestrator.engine.ssp``, the reader and its records
    (which calls this one: no import of each other)."""
    path = pure(ssd)
    base_dir = pure(os.path.dirname(path))
    data = extract_cache.kept(KIND, sha256, KEPT_VERSION)
    if data is not None:
        try:
            return from_data(data, path, base_dir, ssp)
        except (ValueError, TypeError, IndexError, KeyError):  # not of its form: parsed
            pass
    root = ssp.parse_xml_file(path)
    system = ssp.system_of(root, path, base_dir)
    binding = ssp._q(ssp.SSD_NS, "ParameterBinding")
    if KEPT_VERSION is not None and all(b.get("source") is None for b in root.iter(binding)):
        try:
            data = to_data(system, path, base_dir)
        except TypeError:  # not held exactly: parsed every time
            return system
        extract_cache.keep(KIND, sha256, KEPT_VERSION, data)
    return system


def _text(value, optional=False):
    if type(value) is str or (optional and value is None):
        return value
    raise TypeError(f"ssd_kept: {value!r} is not a text")


def _number(value, optional=False):
    if type(value) is float or (optional and value is None):
        return value
    raise TypeError(f"ssd_kept: {value!r} is not a float")


def to_data(system, path, base_dir):
    """The unresolved ``system`` read from the SSD file ``path`` as plain data:
    ``[name, description, [start, stop, step], components, connections]``, a component
    ``[name, source, implementation, connectors, parameters]``, a connector ``[name,
    kind, type, unit]``, a parameter ``[name, type, value]``, a connection ``[start
    element, start connector, end element, end connector]``. ``TypeError`` for what these
    do not hold exactly (the system of ``path`` and ``base_dir`` as ``ssp.system_of``
    makes it, values of its types)."""
    if (system.origin, system.base_dir) != (str(path), str(base_dir)):
        raise TypeError("ssd_kept: not the system of this file")
    exp = system.experiment
    components = []
    for key, c in system.components.items():
        if key != c.name or c.file is not None:
            raise TypeError(f"ssd_kept: component {key!r} is not as read")
        parameters = []
        for name, p in c.parameters.items():
            if name != p.name or type(p.value) not in _SCALARS:
                raise TypeError(f"ssd_kept: parameter {name!r} is not as read")
            parameters.append([_text(p.name), _text(p.type), p.value])
        components.append([
            _text(c.name), _text(c.source), _text(c.implementation),
            [[_text(k.name), _text(k.kind), _text(k.type), _text(k.unit, True)]
             for k in c.connectors], parameters])
    connections = [[_text(k.start_element), _text(k.start_connector), _text(k.end_element),
                    _text(k.end_connector)] for k in system.connections]
    return [_text(system.name), _text(system.description, True),
            [_number(exp.start_time), _number(exp.stop_time, True),
             _number(exp.step_size, True)], components, connections]


def from_data(data, path, base_dir, ssp):
    """The ``System`` :func:`to_data` gave ``data`` of (new records of the module ``ssp``'s
    classes, equal to those it was made of), read from ``path`` in ``base_dir``.
    ``ValueError`` or ``TypeError`` for data not of that form."""
    name, description, (start, stop, step), components, connections = data
    found = {}
    for cname, source, implementation, connectors, parameters in components:
        comp = found[cname] = ssp.Component(cname, source, implementation=implementation)
        comp.connectors = [ssp.Connector(*k) for k in connectors]
        for pname, ptype, value in parameters:
            comp.parameters[pname] = ssp.Parameter(pname, ptype, value)
    return ssp.System(name, found, [ssp.Connection(*k) for k in connections],
                      ssp.DefaultExperiment(start, stop, step), origin=str(path),
                      description=description, base_dir=str(base_dir))
