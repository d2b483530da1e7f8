"""The engine's own FMI 2.0 layer against fmpy, the reference: the modelDescription reader
(``engine/fmi2_xml.py``) gives what ``fmpy.read_model_description`` gives, attribute by
attribute, and the ctypes binding (``engine/fmi2_binding.py``) declares fmpy's C
prototypes and steps an FMU to the same bits as fmpy's ``FMU2Slave``."""

import ctypes
import math
import struct
import zipfile

import fmi2_corpus
import fmpy
import me_fmus
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

import orchestrator
from orchestrator.engine import fmi2_binding, fmi2_xml, fmu, untrusted_xml

SKIP = {"sourceline"}  # lxml's line numbers: the standard library's parser has none


def _ours(path):
    with zipfile.ZipFile(path) as zf:
        root = untrusted_xml.parse_xml_bytes(zf.read("modelDescription.xml"), str(path))
    return fmi2_xml.read(root)


def _same(a, b, where, top=True):
    """Assert ``a`` (ours) equals ``b`` (fmpy's): values, types, lists, nested records;
    a variable referenced from elsewhere than the variable list by its name and type."""
    if b is None or isinstance(b, (str, int, float, bool, tuple, type)):
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"
        return
    if isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{where}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]", top)
        return
    names = [f.name for f in type(b).__attrs_attrs__]
    assert set(names) <= set(type(a).DEFAULTS) | {"guid"}, (where, set(names) - set(a.DEFAULTS))
    if type(b).__name__ == "ModelVariable" and not top:
        assert (a.name, a.type, a.valueReference) == (b.name, b.type, b.valueReference), where
        return
    for name in names:
        if name in SKIP:
            continue
        inner = top and type(b).__name__ == "ModelDescription" and name == "modelVariables"
        _same(getattr(a, name), getattr(b, name), f"{where}.{name}", inner)
    if type(b).__name__ == "ModelDescription":
        _same(a.guid, b.guid, f"{where}.guid")


@pytest.fixture(scope="module")
def fmi2_fmus(_built_all, tmp_path_factory):
    """Every FMI 2.0 FMU at hand: ours (Python, native, planar), the corpus's good
    RichGain and its defective copies, and the Model Exchange test FMUs."""
    found = {k: v for k, v in _built_all.items() if not k.endswith("3")}
    try:  # these need a C compiler
        found.update(fmi2_corpus.make_good(tmp_path_factory.mktemp("good")))
        found.update({f"me_{n}": f() for n, f in (("bounce", me_fmus.bounce_fmu),
                                                   ("probe", me_fmus.probe_fmu))})
    except OSError:  # pragma: no cover - no C compiler
        pass
    found.update(fmi2_corpus.make_defects({k: _built_all[k] for k in ("plant", "controller")},
                                          tmp_path_factory.mktemp("defects")))
    return found


def test_the_reader_gives_what_fmpy_reads(fmi2_fmus):
    assert {"plant", "controller", "plant_native", "controller_native"} <= set(fmi2_fmus)
    compared = 0
    for name, path in fmi2_fmus.items():
        try:
            theirs = read_model_description(str(path), validate=False)
        except Exception as exc:  # fmpy refuses it: so does ours
            with pytest.raises(Exception):  # noqa: B017 (either reader's plain errors)
                _ours(path)
            print(name, "refused by both:", exc)
            continue
        if theirs.fmiVersion != "2.0":
            continue
        _same(_ours(path), theirs, name)
        compared += 1
    assert compared >= 6


def test_the_reader_resolves_references_as_fmpy_does(fmi2_fmus):
    """Declared types, derivatives and dependencies point at the same objects of the one
    description (the engine compares them by identity and by name)."""
    md = _ours(fmi2_fmus["RichGain"]) if "RichGain" in fmi2_fmus else None
    if md is None:
        pytest.skip("RichGain.fmu needs a C compiler")
    assert any(v.declaredType is not None for v in md.modelVariables)
    for v in md.modelVariables:
        if v.declaredType is not None:
            assert v.declaredType in md.typeDefinitions
        if v.derivative is not None:
            assert v.derivative in md.modelVariables
    for u in md.outputs + md.derivatives + md.initialUnknowns:
        assert u.variable in md.modelVariables
        assert all(d in md.modelVariables for d in (u.dependencies or []))
    assert md.numberOfContinuousStates == len(md.derivatives) > 0


def test_the_reader_refuses_what_it_cannot_read():
    import xml.etree.ElementTree as ET

    base = ('<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">'
            '<CoSimulation modelIdentifier="m"/><ModelVariables>{}</ModelVariables>'
            '</fmiModelDescription>')
    good = '<ScalarVariable name="x" valueReference="1" causality="output"><Real/></ScalarVariable>'
    md = fmi2_xml.read(ET.fromstring(base.format(good)))
    assert (md.modelVariables[0].initial, md.modelVariables[0].variability) == \
        ("calculated", "continuous")
    for bad, message in (
            ('<ScalarVariable name="x" valueReference="1"><Real declaredType="T"/>'
             '</ScalarVariable>', "has declaredType"),
            ('<ScalarVariable name="x" valueReference="1" causality="input" '
             'variability="constant"><Real/></ScalarVariable>', "illegal combination"),
            ('<ScalarVariable name="x" valueReference="1"/>', "no Real"),
            ('<ScalarVariable name="x" valueReference="one"><Real/></ScalarVariable>',
             "invalid literal")):
        with pytest.raises(ValueError, match=message):
            fmi2_xml.read(ET.fromstring(base.format(bad)))
    with pytest.raises(ValueError, match="Unsupported FMI version"):
        fmi2_xml.read(ET.fromstring('<fmiModelDescription fmiVersion="3.0"/>'))


def test_the_binding_declares_fmpys_prototypes(_built_all):
    model = fmu.FMUModel.load(_built_all["controller_native"])
    ident = model.md.coSimulation.modelIdentifier
    ours = fmi2_binding.Slave(guid=model.guid, unzipDirectory=model.unzipdir,
                              modelIdentifier=ident)
    theirs = fmu.fmpy_loader(FMU2Slave)(guid=model.guid, unzipDirectory=model.unzipdir,
                                        modelIdentifier=ident)
    try:
        assert set(ours._functions) == set(theirs._functions)
        for name, f in theirs._functions.items():
            g = ours._functions[name]
            assert [ctypes.sizeof(t) for t in f.argtypes] == \
                [ctypes.sizeof(t) for t in g.argtypes], name
            assert (f.restype is None) == (g.restype is None), name
            if f.restype is not None:
                assert f.restype._type_ == g.restype._type_, name
            for x, y in zip(f.argtypes, g.argtypes, strict=True):
                tx, ty = getattr(x, "_type_", None), getattr(y, "_type_", None)
                if isinstance(tx, str) or isinstance(ty, str):
                    assert tx == ty, (name, x, y)
                else:  # pointers: to the same C type
                    assert getattr(tx, "_type_", tx.__name__) == \
                        getattr(ty, "_type_", ty.__name__), (name, x, y)
    finally:
        theirs.freeLibrary()
        ours.freeLibrary()
    assert (fmpy.platform, fmpy.sharedLibraryExtension) == \
        (fmi2_binding.PLATFORM, fmi2_binding.SHARED_LIBRARY_EXTENSION)


def test_a_missing_library_is_an_oserror_naming_it(tmp_path):
    with pytest.raises(OSError, match=r"Cannot find shared library .*nothing\.so"):
        fmi2_binding.Slave(guid="g", unzipDirectory=str(tmp_path), modelIdentifier="nothing")


def test_a_library_without_the_fmi2_api_is_an_oserror_naming_the_function(tmp_path):
    """A library that loads but lacks the FMI 2.0 functions (here the compiled step loop's)
    is refused at load, naming the first one missing, as fmpy refuses it."""
    import shutil

    from orchestrator.engine import steploop

    lib, why = steploop.library()
    if lib is None:
        pytest.skip(f"no compiled library to load: {why}")
    folder = tmp_path / "binaries" / fmi2_binding.PLATFORM
    folder.mkdir(parents=True)
    shutil.copy(lib._name, folder / f"loop{fmi2_binding.SHARED_LIBRARY_EXTENSION}")
    with pytest.raises(OSError, match="fmi2GetTypesPlatform"):
        fmi2_binding.Slave(guid="g", unzipDirectory=str(tmp_path), modelIdentifier="loop")


def _bits(values):
    return [struct.pack("<d", v) for v in values]


@pytest.mark.parametrize("role", ["controller_native", "controller"])
def test_the_engine_steps_as_through_fmpy(_built_all, role, monkeypatch):
    """The same FMU (native; Python, through pythonfmu) driven by the engine's instance
    over the binding and over fmpy's FMU2Slave: the same outputs, bit for bit."""
    model = fmu.FMUModel.load(_built_all[role])
    outs = [v for v in model.outputs() if v.type == "Real"]
    ins = [v for v in model.inputs() if v.type == "Real"]

    def drive():
        inst = fmu.FMUInstance(model, "c")
        try:
            inst.instantiate()
            inst.setup(0.0, 1.0)
            inst.enter_initialization()
            inst.exit_initialization()
            vr_in = (ctypes.c_uint * len(ins))(*(v.valueReference for v in ins))
            vr_out = (ctypes.c_uint * len(outs))(*(v.valueReference for v in outs))
            buf_in = (ctypes.c_double * len(ins))()
            buf_out = (ctypes.c_double * len(outs))()
            rows = []
            for k in range(100):
                for j in range(len(ins)):
                    buf_in[j] = math.sin(0.1 * k + j)
                inst.raw("fmi2SetReal")(inst.component, vr_in, len(ins), buf_in)
                inst.do_step(k * 0.01, 0.01)
                inst.raw("fmi2GetReal")(inst.component, vr_out, len(outs), buf_out)
                rows.append(_bits(buf_out))
            return type(inst.fmu), rows
        finally:
            inst.close()

    ours_class, ours = drive()
    with monkeypatch.context() as m:  # the reference: fmpy's FMU2Slave and its callbacks
        m.setattr(fmu.FMUInstance, "_load", lambda self, d: fmu.fmpy_loader(FMU2Slave)(
            guid=self.model.guid, unzipDirectory=d,
            modelIdentifier=self.model.md.coSimulation.modelIdentifier,
            instanceName=self.instance_name))
        m.setattr(fmu.FMUInstance, "_new_callbacks", lambda self: self._fmpy_callbacks())
        theirs_class, theirs = drive()
    assert ours_class is fmi2_binding.Slave
    assert issubclass(theirs_class, FMU2Slave)
    assert ours == theirs
    assert len({r[0] for r in ours}) > 10  # the outputs move


def test_a_run_over_the_binding_is_a_run_over_fmpy(_built_all, monkeypatch):
    """A whole run of both native FMUs (the compiled step loop): the same table."""
    fmus = {"plant": _built_all["plant_native"], "controller": _built_all["controller_native"]}
    ours = orchestrator.run("scenario1", "VIC+IFC", 3, fmus=fmus)
    monkeypatch.setattr(fmu.FMUInstance, "_load", lambda self, d: fmu.fmpy_loader(FMU2Slave)(
        guid=self.model.guid, unzipDirectory=d,
        modelIdentifier=self.model.md.coSimulation.modelIdentifier,
        instanceName=self.instance_name))
    monkeypatch.setattr(fmu.FMUInstance, "_new_callbacks", lambda self: self._fmpy_callbacks())
    theirs = orchestrator.run("scenario1", "VIC+IFC", 3, fmus=fmus)
    assert ours.config["loop"] == theirs.config["loop"] == "c"
    a, b = ours.timeseries.to_numpy(), theirs.timeseries.to_numpy()
    assert a.shape == b.shape and a.tobytes() == b.tobytes()
    assert ours.metrics == theirs.metrics


def test_fmu_log_messages_arrive_formatted_through_the_binding(_built_all, caplog):
    """A message the FMU logs with printf arguments reaches Python logging formatted
    (fmpy's native proxy, loaded without importing fmpy), filed under the component."""
    import logging

    model = fmu.FMUModel.load(_built_all["controller_native"])
    inst = fmu.FMUInstance(model, "ctl")
    caplog.set_level(logging.DEBUG, logger="orchestrator.engine.fmu")
    try:
        inst.instantiate()
        inst.setup(0.0, 1.0)
        inst.enter_initialization()
        inst.exit_initialization()
        status = inst.raw("fmi2DoStep")(inst.component, 0.0, 0.0123, 1)  # not a step it takes
    finally:
        inst.close()
    assert status > 1
    text = inst.last_message()  # the FMU logs it as ("%s", text)
    assert "h = 0.0123 s is neither an integer multiple" in text, text
    assert any(r.name == "orchestrator.engine.fmu.ctl" for r in caplog.records)
