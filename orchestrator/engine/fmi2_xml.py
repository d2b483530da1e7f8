"""An FMI 2.0 modelDescription.xml read with the standard library, as fmpy reads it.

``read(root)`` takes the parsed XML (``untrusted_xml.parse_xml_bytes``'s tree, which the
pre-flight screen parses anyway, or an ElementTree element) and returns a
:class:`Description` with the attributes, the defaults, the type conversions and the
resolved references fmpy's
``read_model_description(..., validate=False)`` gives an FMI 2.0 FMU: the model
variables (causality ``local`` and variability ``continuous`` when not given, ``initial``
from the standard's table, ``declaredType`` resolved to its SimpleType, ``derivative`` to
its variable), the model structure (``outputs``, ``derivatives``, ``initialUnknowns``
with their dependencies as variables), the interfaces, the default experiment (its
values as text), the unit and type definitions. What fmpy does not read for FMI 2.0 is
not read here either. Malformed input raises ``ValueError`` (the caller names the FMU).
fmpy itself imports numpy and lxml; ``tests/test_fmi2_binding.py`` compares the two
readers attribute by attribute over every FMI 2.0 FMU the tests build.
FMI 3.0 FMUs are read by fmpy (``FMUModel``).

:func:`to_data` and :func:`from_data` turn a :class:`Description` into plain data (JSON:
lists, strings, numbers) and back, the same records with the same attributes, values,
types and references: the form a run keeps between processes (``fmu``, in the extraction
cache), valid while :func:`kept_version` is the same.
"""

from .extract_cache import code_version


class _Record:
    """Attributes set from keywords over the class's ``DEFAULTS`` (lists copied).

    Set in the instance's ``__dict__`` at once (a model variable has some 45 of them, and
    a modelDescription hundreds of variables): what ``setattr`` one by one sets on these
    classes, which have no descriptors among the names of their ``DEFAULTS``."""

    DEFAULTS = {}
    _LISTS = ()  # the names of DEFAULTS whose default is a list (copied per instance)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._LISTS = tuple(k for k, v in cls.DEFAULTS.items() if isinstance(v, list))

    def __init__(self, **values):
        d = self.__dict__
        d.update(self.DEFAULTS)
        for key in self._LISTS:
            d[key] = list(self.DEFAULTS[key])
        if values:
            for key in values:
                if key not in self.DEFAULTS:
                    raise TypeError(f"{type(self).__name__}: unexpected attribute {key!r}")
            d.update(values)

    def __repr__(self):
        name = getattr(self, "name", None) or getattr(self, "modelIdentifier", None)
        return f"{type(self).__name__}({name!r})"


class Category(_Record):
    DEFAULTS = {"name": None, "description": None}


class DefaultExperiment(_Record):
    DEFAULTS = {"startTime": None, "stopTime": None, "tolerance": None, "stepSize": None}


_INTERFACE = {
    "modelIdentifier": None, "needsExecutionTool": False,
    "canBeInstantiatedOnlyOncePerProcess": False, "canGetAndSetFMUstate": False,
    "canSerializeFMUstate": False, "providesAdjointDerivatives": False,
    "providesPerElementDependencies": False, "canNotUseMemoryManagementFunctions": False,
    "providesDirectionalDerivative": False,
}


class ModelExchange(_Record):
    DEFAULTS = {**_INTERFACE, "needsCompletedIntegratorStep": False,
                "providesEvaluateDiscreteStates": False,
                "completedIntegratorStepNotNeeded": False}


class CoSimulation(_Record):
    DEFAULTS = {**_INTERFACE, "canHandleVariableCommunicationStepSize": False,
                "fixedInternalStepSize": None, "maxOutputDerivativeOrder": 0,
                "recommendedIntermediateInputSmoothness": 0, "canInterpolateInputs": False,
                "providesIntermediateUpdate": False, "mightReturnEarlyFromDoStep": False,
                "canReturnEarlyAfterIntermediateUpdate": False, "hasEventMode": False,
                "providesEvaluateDiscreteStates": False, "canRunAsynchronuously": False}


class SourceFileSet(_Record):
    DEFAULTS = {"name": None, "language": None, "compiler": None, "compilerOptions": None,
                "preprocessorDefinitions": [], "sourceFiles": [], "includeDirectories": []}


class BuildConfiguration(_Record):
    DEFAULTS = {"modelIdentifier": None, "sourceFileSets": []}


class Item(_Record):
    DEFAULTS = {"name": None, "value": None, "description": None}


class SimpleType(_Record):
    DEFAULTS = {"name": None, "description": None, "type": None, "quantity": None,
                "unit": None, "displayUnit": None, "relativeQuantity": False, "min": None,
                "max": None, "nominal": None, "unbounded": None, "items": []}


class DisplayUnit(_Record):
    DEFAULTS = {"name": None, "factor": 1.0, "offset": 0.0}


class BaseUnit(_Record):
    DEFAULTS = {"kg": 0, "m": 0, "s": 0, "A": 0, "K": 0, "mol": 0, "cd": 0, "rad": 0,
                "factor": 1.0, "offset": 0.0}


class Unit(_Record):
    DEFAULTS = {"name": None, "baseUnit": None, "displayUnits": []}


class VariableAlias(_Record):
    DEFAULTS = {"name": None, "description": None, "displayUnit": None}


class ModelVariable(_Record):
    DEFAULTS = {
        "name": None, "valueReference": None, "type": None, "shape": None,
        "_python_type": None, "description": None, "causality": None, "variability": None,
        "initial": None, "canHandleMultipleSetPerTimeInstant": True,
        "intermediateUpdate": False, "previous": None, "clocks": [], "declaredType": None,
        "dimensions": [], "dimensionValueReferences": [], "quantity": None, "unit": None,
        "displayUnit": None, "relativeQuantity": None, "min": None, "max": None,
        "nominal": None, "unbounded": False, "start": None, "derivative": None,
        "reinit": False, "sourceline": None, "canBeDeactivated": False, "priority": None,
        "intervalVariability": None, "intervalDecimal": None, "shiftDecimal": None,
        "supportsFraction": False, "resolution": None, "intervalCounter": None,
        "shiftCounter": 0, "aliases": [], "alias": None,
    }


class Unknown(_Record):
    DEFAULTS = {"index": 0, "variable": None, "dependencies": None,
                "dependenciesKind": None, "sourceline": 0}


class Description(_Record):
    DEFAULTS = {
        "fmiVersion": None, "modelName": None, "guid": None, "instantiationToken": None,
        "description": None, "author": None, "version": None, "copyright": None,
        "license": None, "generationTool": None, "generationDateAndTime": None,
        "variableNamingConvention": "flat", "numberOfContinuousStates": 0,
        "numberOfEventIndicators": 0, "logCategories": [], "defaultExperiment": None,
        "coSimulation": None, "modelExchange": None, "scheduledExecution": None,
        "buildConfigurations": [], "unitDefinitions": [], "typeDefinitions": [],
        "modelVariables": [], "outputs": [], "derivatives": [], "clockedStates": [],
        "eventIndicators": [], "initialUnknowns": [],
    }

    @property
    def fmiMajorVersion(self):  # noqa: N802 (fmpy's name)
        return int(self.fmiVersion.split(".")[0])


def _copy(element, obj, names):
    """Attributes of ``element`` onto ``obj``, converted by the type of the default
    (bool: ``true`` or ``1``; int; float; else the text), as fmpy converts them."""
    for name in names:
        value = element.get(name)
        if value is None:
            continue
        t = type(getattr(obj, name))
        if t is bool:
            value = value in {"true", "1"}
        elif t is int:
            value = int(value)
        elif t is float:
            value = float(value)
        setattr(obj, name, value)


_TYPES = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool, "String": str}
# ``initial`` when not given (FMI 2.0 section 2.2.7), by variability and causality
_INITIAL = {
    "constant": {"output": "exact", "local": "exact"},
    "fixed": {"structuralParameter": "exact", "parameter": "exact",
              "calculatedParameter": "calculated", "local": "calculated"},
    "tunable": {"structuralParameter": "exact", "parameter": "exact",
                "calculatedParameter": "calculated", "local": "calculated"},
    "discrete": {"input": "exact", "output": "calculated", "local": "calculated"},
    "continuous": {"input": "exact", "output": "calculated", "local": "calculated",
                   "independent": None},
}
_ME = ("modelIdentifier", "needsExecutionTool", "canBeInstantiatedOnlyOncePerProcess",
       "canNotUseMemoryManagementFunctions", "canGetAndSetFMUstate", "canSerializeFMUstate",
       "providesDirectionalDerivative")
_CS = ("modelIdentifier", "needsExecutionTool", "canHandleVariableCommunicationStepSize",
       "canInterpolateInputs", "maxOutputDerivativeOrder", "canRunAsynchronuously",
       "canBeInstantiatedOnlyOncePerProcess", "canNotUseMemoryManagementFunctions",
       "canGetAndSetFMUstate", "canSerializeFMUstate", "providesDirectionalDerivative")


def read(root):
    """The :class:`Description` of an FMI 2.0 ``fmiModelDescription`` element."""
    if root.get("fmiVersion") != "2.0":
        raise ValueError(f"Unsupported FMI version: {root.get('fmiVersion')} (this reader "
                         "reads FMI 2.0)")
    md = Description()
    _copy(root, md, ("fmiVersion", "modelName", "guid", "description", "author", "version",
                     "copyright", "license", "generationTool", "generationDateAndTime",
                     "variableNamingConvention"))
    md.instantiationToken = md.guid  # fmpy's guid is its instantiationToken
    if root.get("numberOfEventIndicators") is not None:
        md.numberOfEventIndicators = int(root.get("numberOfEventIndicators"))
    md.numberOfContinuousStates = len(root.findall("ModelStructure/Derivatives/Unknown"))
    for c in root.findall("LogCategories/Category"):
        md.logCategories.append(Category(name=c.get("name"), description=c.get("description")))
    for d in root.findall("DefaultExperiment"):
        md.defaultExperiment = DefaultExperiment(
            startTime=d.get("startTime"), stopTime=d.get("stopTime"),
            tolerance=d.get("tolerance"), stepSize=d.get("stepSize"))
    for me in root.findall("ModelExchange"):
        md.modelExchange = ModelExchange()
        _copy(me, md.modelExchange, _ME)
        md.modelExchange.needsCompletedIntegratorStep = \
            me.get("completedIntegratorStepNotNeeded") not in {"true", "1"}
    for cs in root.findall("CoSimulation"):
        md.coSimulation = CoSimulation()
        _copy(cs, md.coSimulation, _CS)
    for interface in root.findall("ModelExchange") + root.findall("CoSimulation"):
        ident = interface.get("modelIdentifier")
        if md.buildConfigurations and md.buildConfigurations[0].modelIdentifier == ident:
            continue  # one build configuration for both interfaces
        files = [f.get("name") for f in interface.findall("SourceFiles/File")]
        if files:
            md.buildConfigurations.append(BuildConfiguration(
                modelIdentifier=ident, sourceFileSets=[SourceFileSet(sourceFiles=files)]))
    for u in root.findall("UnitDefinitions/Unit"):
        unit = Unit(name=u.get("name"))
        for b in u.findall("BaseUnit"):
            unit.baseUnit = BaseUnit()
            _copy(b, unit.baseUnit, tuple(BaseUnit.DEFAULTS))
        for d in u.findall("DisplayUnit"):
            display = DisplayUnit(name=d.get("name"))
            _copy(d, display, ("factor", "offset"))
            unit.displayUnits.append(display)
        md.unitDefinitions.append(unit)
    types = {None: None}
    for t in root.findall("TypeDefinitions/SimpleType"):
        first = t[0]
        attrib = dict(first.attrib)
        attrib["relativeQuantity"] = attrib.get("relativeQuantity") in {"true", "1"}
        simple = SimpleType(name=t.get("name"), type=first.tag, **attrib)
        for item in first.findall("Item"):
            simple.items.append(Item(**item.attrib))
        md.typeDefinitions.append(simple)
        types[simple.name] = simple
    variables = root.find("ModelVariables")
    if variables is None:
        raise ValueError("no ModelVariables element")
    for element in variables:
        if element.get("name") is None:
            continue
        md.modelVariables.append(_variable(element, types))
    for v in md.modelVariables:
        v.shape = ()
    for target, name in ((md.outputs, "Outputs"), (md.derivatives, "Derivatives"),
                         (md.initialUnknowns, "InitialUnknowns")):
        for u in root.findall(f"ModelStructure/{name}/Unknown"):
            unknown = Unknown(variable=md.modelVariables[int(u.get("index")) - 1])
            deps = u.get("dependencies")
            if deps is not None:
                unknown.dependencies = [md.modelVariables[int(i) - 1]
                                        for i in deps.strip().split(" ")] if deps else []
            kinds = u.get("dependenciesKind")
            if kinds is not None:
                unknown.dependenciesKind = kinds.strip().split(" ") if kinds else []
            target.append(unknown)
    for v in md.modelVariables:
        if v.derivative is not None:
            index = int(v.derivative)
            if index == 0 or index > len(md.modelVariables):
                raise ValueError(f"The derivative attribute of model variable {v.name} "
                                 f"references model variable index {index} which does not "
                                 "exist.")
            v.derivative = md.modelVariables[index - 1]
    return md


def _variable(element, types):
    """One ``ScalarVariable`` element as a :class:`ModelVariable`."""
    sv = ModelVariable(name=element.get("name"), valueReference=int(element.get("valueReference")))
    value = next((c for c in element if c.tag in _TYPES), None)
    if value is None:
        raise ValueError(f'Variable "{sv.name}" has no Real, Integer, Enumeration, Boolean or '
                         "String element")
    sv.type = value.tag
    sv.description = element.get("description")
    sv.causality = element.get("causality", "local")
    sv.variability = element.get("variability")
    sv.initial = element.get("initial")
    sv.start = value.get("start")
    for child in element:
        if child.tag == "Alias":
            sv.aliases.append(VariableAlias(name=child.get("name"),
                                            description=child.get("description"),
                                            displayUnit=child.get("displayUnit")))
    sv._python_type = _TYPES[sv.type]
    if sv.type == "Real":
        sv.unit = value.get("unit")
        sv.displayUnit = value.get("displayUnit")
        sv.derivative = value.get("derivative")
        sv.nominal = value.get("nominal")
        sv.unbounded = value.get("unbounded") in {"true", "1"}
    if sv.type in ("Real", "Enumeration", "Integer"):
        sv.quantity = value.get("quantity")
        sv.min = value.get("min")
        sv.max = value.get("max")
    declared = value.get("declaredType")
    if declared not in types:
        raise ValueError(f'Variable "{sv.name}" has declaredType="{declared}" which has not '
                         "been defined.")
    sv.declaredType = types[declared]
    if sv.variability is None:
        sv.variability = "continuous"
    if sv.initial is None:
        try:
            sv.initial = _INITIAL[sv.variability][sv.causality]
        except KeyError:
            raise ValueError(f'Variable "{sv.name}" has an illegal combination of causality='
                             f'"{sv.causality}" and variability="{sv.variability}".') from None
    return sv


# -- the kept form ---------------------------------------------------------------------------

FORMAT = 2  # of to_data's data
_CLASSES = (Description, Category, DefaultExperiment, ModelExchange, CoSimulation,
            SourceFileSet, BuildConfiguration, Item, SimpleType, DisplayUnit, BaseUnit, Unit,
            VariableAlias, ModelVariable, Unknown)
_CODES = {cls: code for code, cls in enumerate(_CLASSES)}
_KEYS = tuple(tuple(cls.DEFAULTS) for cls in _CLASSES)
_PYTHON_TYPES = {t.__name__: t for t in (float, int, bool, str)}  # ModelVariable._python_type
_SCALARS = (type(None), bool, int, float, str)


KEPT_VERSION = code_version(FORMAT, __file__, "untrusted_xml.py")
"""What :func:`to_data`'s data is valid for (``extract_cache.code_version``): its
``FORMAT`` and the sources that derive a :class:`Description` from a modelDescription.xml,
this module and ``untrusted_xml`` (which builds the tree it reads), as they were when this
module was imported."""


def _is_default(value, default):
    """Whether ``value`` is the attribute's ``default`` exactly (a list never is: each
    record has its own; a float by its ``repr``: ``-0.0`` is not ``0.0``)."""
    t = type(value)
    if t is not type(default) or t is list:
        return False
    return repr(value) == repr(default) if t is float else value == default


def to_data(md):
    """The :class:`Description` ``md`` as plain data for :func:`from_data`:
    ``[shapes, records]``, its records in a list (``md`` first), each ``[shape, values]``.
    A shape is ``[class, positions, references, constants]``: the class's index in
    ``_CLASSES``; the positions (in its ``DEFAULTS``) of the attributes whose values the
    record lists (those that are not the default, and every list); ``[i, kind]`` for a
    listed value that refers to records by their indices (``r``: one, ``R``: a list of
    them); and ``[position, kind, value]`` for a value the records of that shape share
    that is no JSON (``t``: a tuple, as a list; ``p``: a Python type, by its name).
    ``TypeError`` for anything these records do not hold."""
    if type(md) is not Description:
        raise TypeError("fmi2_xml.to_data: not a Description")
    order, index, shapes, shape_index, records = [md], {id(md): 0}, [], {}, []

    def ref(obj):
        if type(obj) not in _CODES:
            raise TypeError(f"fmi2_xml.to_data: {type(obj).__name__} is no record of this module")
        i = index.get(id(obj))
        if i is None:
            i = index[id(obj)] = len(order)
            order.append(obj)
        return i

    for obj in order:  # grows while it is walked
        code = _CODES[type(obj)]  # every one in order is a record (ref)
        attrs, defaults = obj.__dict__, _CLASSES[code].DEFAULTS
        if tuple(attrs) != _KEYS[code]:
            raise TypeError(f"fmi2_xml.to_data: {obj!r} has attributes other than its DEFAULTS")
        positions, refs, constants, values = [], [], [], []
        for position, (key, value) in enumerate(attrs.items()):
            if _is_default(value, defaults[key]):
                continue
            t = type(value)
            if t is tuple and all(type(v) in _SCALARS for v in value):
                constants.append([position, "t", list(value)])
                continue
            if t is type and _PYTHON_TYPES.get(value.__name__) is value:
                constants.append([position, "p", value.__name__])
                continue
            if t is list:
                if value and all(type(v) in _CODES for v in value):
                    refs.append([len(values), "R"])
                    value = [ref(v) for v in value]
                elif all(type(v) in _SCALARS for v in value):
                    value = list(value)
                else:
                    raise TypeError(f"fmi2_xml.to_data: {obj!r}: a list of {value!r}")
            elif t in _CODES:
                refs.append([len(values), "r"])
                value = ref(value)
            elif t not in _SCALARS:
                raise TypeError(f"fmi2_xml.to_data: {obj!r} holds a {t.__name__}")
            positions.append(position)
            values.append(value)
        shape = [code, positions, refs, constants]
        key = repr(shape)
        i = shape_index.get(key)
        if i is None:
            i = shape_index[key] = len(shapes)
            shapes.append(shape)
        records.append([i, values])
    return [shapes, records]


def _shape(shape):
    """(class, its attributes but those the records list, the names they list, the
    references) of a shape of :func:`to_data`; ``ValueError`` for one not of its form."""
    code, positions, refs, constants = shape
    if type(code) is not int or not 0 <= code < len(_CLASSES):
        raise ValueError("fmi2_xml.from_data: a shape not of to_data's form")
    cls, keys = _CLASSES[code], _KEYS[code]
    base = cls.DEFAULTS.copy()
    for position, kind, value in constants:
        if kind == "t" and type(value) is list and all(type(v) in _SCALARS for v in value):
            base[keys[position]] = tuple(value)
        elif kind == "p" and value in _PYTHON_TYPES:
            base[keys[position]] = _PYTHON_TYPES[value]
        else:
            raise ValueError("fmi2_xml.from_data: a constant not of to_data's form")
    if not all(type(p) is int and 0 <= p < len(keys) for p in positions):
        raise ValueError("fmi2_xml.from_data: a position not of to_data's form")
    names = [keys[p] for p in positions]
    if not set(cls._LISTS) <= set(names) or not all(
            type(i) is int and 0 <= i < len(names) and kind in ("r", "R") for i, kind in refs):
        raise ValueError("fmi2_xml.from_data: a shape not of to_data's form")
    return cls, base, names, refs


def from_data(data):
    """The :class:`Description` :func:`to_data` gave ``data`` of: new records, equal to
    those it was made of. ``ValueError`` (or ``TypeError``, ``IndexError``) for data not
    of that form."""
    shapes, records = data
    if type(shapes) is not list or type(records) is not list or not records:
        raise ValueError("fmi2_xml.from_data: no records")
    shapes = [_shape(shape) for shape in shapes]
    n = len(records)
    new = object.__new__
    if not all(type(r) is list and type(r[0]) is int and r[0] >= 0 for r in records):
        raise ValueError("fmi2_xml.from_data: a record not of to_data's form")
    objs = [new(shapes[record[0]][0]) for record in records]
    if type(objs[0]) is not Description or Description in {type(o) for o in objs[1:]}:
        raise ValueError("fmi2_xml.from_data: not one Description first")
    for obj, (shape, values) in zip(objs, records, strict=True):
        _, base, names, refs = shapes[shape]
        for i, kind in refs:
            value = values[i]
            if kind == "r" and type(value) is int and 0 < value < n:
                values[i] = objs[value]
            elif kind == "R" and type(value) is list and all(
                    type(j) is int and 0 < j < n for j in value):
                values[i] = [objs[j] for j in value]
            else:
                raise ValueError("fmi2_xml.from_data: a reference not of to_data's form")
        attrs = base.copy()  # its lists are the records' own (a shape lists them all)
        attrs.update(zip(names, values, strict=True))
        obj.__dict__ = attrs
    return objs[0]
