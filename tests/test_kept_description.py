"""What a run keeps of an FMU's modelDescription.xml between processes: the records
``fmi2_xml.read`` derives, as plain data in the extraction cache (``fmi2_xml.to_data``,
``extract_cache.keep``), read back as the same records (``fmi2_xml.from_data``) by a later
run of the same bytes, which then parses no XML; and only for an FMU whose bytes have a
checked entry in the cache: a corrupt or stale kept form, or a file of other bytes, is
parsed again, as without it."""

import json
import os
import shutil
import zipfile
from pathlib import Path

import pytest

from orchestrator.engine import extract_cache as X
from orchestrator.engine import fmi2_kept, fmi2_xml, fmu, untrusted_xml

# a modelDescription.xml with what our FMUs do not have: both interfaces (with source
# files and log categories), units with display units, type definitions with items,
# aliases, a float attribute of -0.0 and a declared type shared by two variables
RICH = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Rich" guid="{7d9e2f14-0c1b-4a55-8e0e-1}"
  description="both interfaces" author="tests" version="1.2" copyright="none"
  license="none" generationTool="phri-cosim tests" generationDateAndTime="2024-01-01T00:00:00Z"
  variableNamingConvention="structured" numberOfEventIndicators="2">
  <ModelExchange modelIdentifier="rich" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="true" providesDirectionalDerivative="1">
    <SourceFiles><File name="rich.c"/><File name="util.c"/></SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="rich" canHandleVariableCommunicationStepSize="true"
    maxOutputDerivativeOrder="2" canInterpolateInputs="true">
    <SourceFiles><File name="rich.c"/></SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/>
      <DisplayUnit name="km" factor="0.001" offset="-0"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2" factor="1.0"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Acceleration" description="a"><Real quantity="Acceleration"
      unit="m/s2" nominal="10" min="0" relativeQuantity="true"/></SimpleType>
    <SimpleType name="Mode"><Enumeration>
      <Item name="off" value="1" description="o"/><Item name="on" value="2"/></Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logAll" description="everything"/>
    <Category name="logError"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" tolerance="1e-6" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent"><Real/>
    </ScalarVariable>
    <ScalarVariable name="h" valueReference="1" causality="output" initial="exact"
      description="height"><Real start="1" unit="m" displayUnit="mm" unbounded="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="2"><Real derivative="2" unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="g" valueReference="3" causality="parameter" variability="fixed">
      <Real declaredType="Acceleration" start="9.81" max="100"/></ScalarVariable>
    <ScalarVariable name="g2" valueReference="4" causality="calculatedParameter"
      variability="fixed"><Real declaredType="Acceleration"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="0" causality="input" variability="discrete">
      <Enumeration declaredType="Mode" start="1" min="1" max="2"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="output" variability="discrete">
      <Integer quantity="count"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" variability="discrete" initial="exact">
      <Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter"
      variability="tunable"><String start="x &amp; y"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="7" dependencies="6" dependenciesKind="dependent"/>
    </Outputs>
    <Derivatives><Unknown index="3" dependencies="2 4" dependenciesKind="dependent fixed"/>
    </Derivatives>
    <InitialUnknowns><Unknown index="2"/><Unknown index="3" dependencies="4"/>
      <Unknown index="5" dependencies="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _records_equal(a, b, where="md", pairs=None):
    """Assert ``a`` and ``b`` are the same records: the same classes, the same attributes in
    the same order, values of the same types and ``repr`` (``-0.0`` is not ``0.0``), lists
    and tuples item by item, and the same sharing (a record referred to twice in ``a`` is
    one record in ``b``, and two are two)."""
    pairs = {} if pairs is None else pairs
    if isinstance(a, fmi2_xml._Record):
        assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
        if id(a) in pairs:
            assert pairs[id(a)] is b, f"{where}: not the same record as elsewhere"
            return
        assert id(b) not in {id(v) for v in pairs.values()}, f"{where}: one record for two"
        pairs[id(a)] = b
        assert list(vars(a)) == list(vars(b)), f"{where}: attributes differ"
        for key in vars(a):
            _records_equal(vars(a)[key], vars(b)[key], f"{where}.{key}", pairs)
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), f"{where}: {a!r} != {b!r}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _records_equal(x, y, f"{where}[{i}]", pairs)
    else:
        assert type(a) is type(b) and repr(a) == repr(b), f"{where}: {a!r} != {b!r}"


def _read(data):
    return fmi2_xml.read(untrusted_xml.parse_xml_bytes(data, "test"))


def _round_trip(md):
    return fmi2_xml.from_data(json.loads(json.dumps(fmi2_xml.to_data(md))))


def _fmu(path, xml=RICH):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.writestr("resources/note.txt", "no binary: the description is all these read")
    return path


def test_the_comparison_sees_a_changed_value_a_type_and_broken_sharing():
    md = _read(RICH.encode())
    _records_equal(md, _read(RICH.encode()))
    for change in (lambda m: setattr(m.unitDefinitions[0].displayUnits[1], "offset", 0.0),
                   lambda m: setattr(m.modelVariables[1], "valueReference", 1.0),
                   lambda m: setattr(m.modelVariables[4], "declaredType",
                                     _read(RICH.encode()).typeDefinitions[0]),
                   lambda m: m.outputs.pop()):
        other = _read(RICH.encode())
        change(other)
        with pytest.raises(AssertionError):
            _records_equal(md, other)


def test_the_kept_form_gives_the_records_of_every_fmu_we_build(_built_all):
    """Every FMI 2.0 FMU ``phri-cosim build`` makes, and one with both interfaces, units
    and type definitions."""
    documents = {"rich": RICH.encode()}
    for name, path in _built_all.items():
        with zipfile.ZipFile(path) as zf:
            data = zf.read("modelDescription.xml")
        if b'fmiVersion="2.0"' in data:
            documents[name] = data
    assert {"plant", "controller", "plant_native", "controller_native"} <= set(documents)
    for name, data in documents.items():
        md = _read(data)
        again = _round_trip(md)
        _records_equal(md, again, name)
        assert again is not md and again.modelVariables[0] is not md.modelVariables[0]
    rich = _round_trip(_read(RICH.encode()))
    assert rich.modelExchange.needsCompletedIntegratorStep is False
    assert rich.modelVariables[3].declaredType is rich.modelVariables[4].declaredType \
        is rich.typeDefinitions[0]
    assert rich.modelVariables[2].derivative is rich.modelVariables[1]
    assert rich.derivatives[0].dependencies == [rich.modelVariables[1], rich.modelVariables[3]]
    assert repr(rich.unitDefinitions[0].displayUnits[1].offset) == "-0.0"
    assert rich.modelVariables[1].shape == () and rich.modelVariables[5]._python_type is int
    # each record has its own lists, as the reader makes them
    rich.modelVariables[0].aliases.append("x")
    assert rich.modelVariables[1].aliases == [] and fmi2_xml.ModelVariable.DEFAULTS["aliases"] == []


@pytest.mark.parametrize("bad", [
    [], [[], []], [[[0, [], [], []]], [[1, []]]],  # no shape 1
    [[[1, [0], [], []]], [[0, [None]]]],  # the first record is no Description
    [[[0, [99], [], []]], [[0, [1]]]],  # a position beyond the attributes
    [[[0, [], [], [[0, "x", 1]]]], [[0, []]]],  # a constant of no kind
    [[[0, [0], [[0, "r"]], []]], [[0, [-1]]]],  # a reference to no record
    [[[0, [0], [], []]], [[-1, [1]]]],  # a negative shape
])
def test_data_not_of_the_kept_form_is_refused(bad):
    with pytest.raises((ValueError, TypeError, IndexError)):
        fmi2_xml.from_data(bad)


def test_a_change_of_the_readers_sources_is_a_new_version(tmp_path):
    here = Path(fmi2_xml.__file__).parent
    expected = [fmi2_xml.FORMAT, *(
        [str(here / name), os.stat(here / name).st_size, os.stat(here / name).st_mtime_ns]
        for name in ("fmi2_xml.py", "untrusted_xml.py"))]
    assert expected == fmi2_xml.KEPT_VERSION
    for name in ("fmi2_xml.py", "untrusted_xml.py"):
        shutil.copy(here / name, tmp_path / name)

    def version():
        return X.code_version(fmi2_xml.FORMAT, str(tmp_path / "fmi2_xml.py"), "untrusted_xml.py")

    first = version()
    assert first[0] == fmi2_xml.FORMAT and first == version()
    for name in ("untrusted_xml.py", "fmi2_xml.py"):
        st = os.stat(tmp_path / name)
        os.utime(tmp_path / name, ns=(st.st_atime_ns, st.st_mtime_ns + 1))
        assert version() != first
        first = version()
    (tmp_path / "fmi2_xml.py").write_text("# another reader\n")
    assert version() != first
    (tmp_path / "untrusted_xml.py").unlink()
    assert version() is None  # then nothing is kept


def _new_process(monkeypatch):
    """Forget what this process knows of FMUs and of the cache (as a new run would)."""
    for name in ("_models", "_screened", "_parsed", "_extracted"):
        monkeypatch.setattr(fmu, name, {})
    for name in ("_checked", "_digests", "_member_names"):
        monkeypatch.setattr(X, name, {})


@pytest.fixture
def parses(monkeypatch):
    """The FMUs' modelDescription.xml documents parsed from now on (not the test's own)."""
    seen = []
    real = untrusted_xml.parse_xml_bytes

    def parse(data, where):
        if where != "test":
            seen.append(where)
        return real(data, where)

    monkeypatch.setattr(untrusted_xml, "parse_xml_bytes", parse)
    return seen


def test_a_second_run_reads_the_kept_records_and_parses_nothing(extract_cache_folder, tmp_path,
                                                                 monkeypatch, parses):
    path = _fmu(tmp_path / "Rich.fmu")
    parsed = _read(RICH.encode())
    first = fmu.FMUModel(path)  # no entry yet: the archive is screened and parsed
    assert len(parses) == 1 and not (extract_cache_folder / X.KEPT).exists()
    first.unzipdir  # noqa: B018 (the entry is made: the description is kept with it)
    kept = list((extract_cache_folder / X.KEPT).iterdir())
    assert [p.name for p in kept] == [f"{fmi2_kept.KIND}-{first.sha256}.json"]
    _new_process(monkeypatch)
    assert fmu.fmi_version_of(path) == "2.0"  # the pre-flight's screen
    second = fmu.FMUModel(path)
    assert len(parses) == 1  # nothing parsed
    _records_equal(parsed, second.md)
    _records_equal(parsed, first.md)
    assert second.variables.keys() == first.variables.keys()


def _kept_file(cache, model):
    return cache / X.KEPT / f"{fmi2_kept.KIND}-{model.sha256}.json"


@pytest.mark.parametrize("spoil", ["truncated", "not json", "nested too deep", "other form",
                                   "other version", "other archive", "too large"])
def test_a_corrupt_or_stale_kept_form_is_parsed_again(extract_cache_folder, tmp_path,
                                                      monkeypatch, parses, spoil):
    path = _fmu(tmp_path / "Rich.fmu")
    model = fmu.FMUModel(path)
    model.unzipdir  # noqa: B018
    kept = _kept_file(extract_cache_folder, model)
    text = kept.read_text()
    whole = json.loads(text)
    if spoil == "truncated":
        kept.write_text(text[:len(text) // 2])
    elif spoil == "not json":
        kept.write_bytes(os.urandom(64))
    elif spoil == "nested too deep":  # json raises RecursionError for this
        kept.write_text("[" * 200_000)
    elif spoil == "other form":  # a variable's declared type is a record that is not there
        shapes, records = whole["data"]
        refers = [i for i, (code, _, refs, _) in enumerate(shapes)
                  if fmi2_xml._CLASSES[code] is fmi2_xml.ModelVariable and refs]
        shape, values = next(r for r in records if r[0] in refers)
        values[shapes[shape][2][0][0]] = 10**6
        kept.write_text(json.dumps(whole))
    elif spoil == "other version":
        monkeypatch.setattr(fmi2_xml, "KEPT_VERSION", [fmi2_xml.FORMAT + 1])
    elif spoil == "other archive":
        whole["sha256"] = "0" * 64
        kept.write_text(json.dumps(whole))
    else:
        monkeypatch.setattr(X, "MAX_KEPT_BYTES", len(text) - 1)
    _new_process(monkeypatch)
    before = len(parses)
    again = fmu.FMUModel(path)
    assert len(parses) == before + 1  # parsed again, from the entry
    _records_equal(_read(RICH.encode()), again.md)
    if spoil != "too large":  # kept again, whole: the next run parses nothing
        assert json.loads(kept.read_text())["version"] == fmi2_xml.KEPT_VERSION
        _new_process(monkeypatch)
        fmu.FMUModel(path)
        assert len(parses) == before + 1


def test_only_a_checked_entry_lets_the_parse_be_skipped(extract_cache_folder, tmp_path,
                                                        monkeypatch, parses):
    path = _fmu(tmp_path / "Rich.fmu")
    model = fmu.FMUModel(path)
    entry = Path(model.unzipdir)
    assert _kept_file(extract_cache_folder, model).exists()
    # the entry changed (an FMU writing into its folder, or a hand): the kept form is not
    # used, whatever the entry's modelDescription.xml now says; the archive is screened
    (entry / "modelDescription.xml").write_text(RICH.replace('modelName="Rich"',
                                                             'modelName="Planted"'))
    _new_process(monkeypatch)
    assert X.kept(fmi2_kept.KIND, model.sha256, fmi2_xml.KEPT_VERSION) is None
    before = len(parses)
    again = fmu.FMUModel(path)
    assert len(parses) == before + 1 and again.md.modelName == "Rich"
    # a file of other bytes is screened and parsed as always, the same name or not
    other = _fmu(tmp_path / "Other.fmu", RICH.replace('modelName="Rich"', 'modelName="Other"'))
    _new_process(monkeypatch)
    assert fmu.FMUModel(other).md.modelName == "Other" and len(parses) == before + 2
    # no cache: parsed every time, nothing kept
    monkeypatch.setenv(X.ENV, "0")
    for _ in range(2):
        _new_process(monkeypatch)
        assert fmu.FMUModel(path).md.modelName == "Rich"
    assert len(parses) == before + 4


def test_an_unsafe_archive_is_refused_although_bytes_like_it_were_kept(
        extract_cache_folder, tmp_path, monkeypatch):
    """A kept form belongs to one archive's bytes: an unsafe archive of the same name is
    refused by the screen."""
    path = _fmu(tmp_path / "Rich.fmu")
    fmu.FMUModel(path).unzipdir  # noqa: B018
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("../escape.txt", "out")
    _new_process(monkeypatch)
    from orchestrator import SystemDescriptionError

    with pytest.raises(SystemDescriptionError, match="escape"):
        fmu.fmi_version_of(path)


def test_at_most_max_kept_are_kept_the_oldest_go(extract_cache_folder, tmp_path, monkeypatch):
    monkeypatch.setattr(X, "MAX_KEPT", 2)
    models = []
    for i in range(3):
        path = _fmu(tmp_path / f"R{i}.fmu", RICH.replace('modelName="Rich"', f'modelName="R{i}"'))
        model = fmu.FMUModel(path)
        model.unzipdir  # noqa: B018
        kept = _kept_file(extract_cache_folder, model)
        st = os.stat(kept)  # an older one for each earlier model, whatever the clock's tick
        os.utime(kept, ns=(st.st_atime_ns, st.st_mtime_ns - (3 - i) * 10**9))
        models.append(model)
    assert sorted(p.name for p in (extract_cache_folder / X.KEPT).iterdir()) == sorted(
        _kept_file(extract_cache_folder, m).name for m in models[1:])
