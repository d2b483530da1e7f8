"""The native FMUs as FMI 3.0 (HapticControllerNative3, TableHumanPlantNative3) against their
FMI 2.0 twins: fmpy's FMI 3.0 validation, the translated description, fmpy runs bit for bit
(co-simulation; the plant also as Model Exchange), FMU state, reset, fmi3DoStep's
early-return arguments, the error model, and the closed loop through the master with the
two standards mixed in one system."""

import ctypes
import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import orchestrator
from orchestrator.fmukit.native_fmi3 import PLATFORM

STOP, H = 12.0, 0.01


@pytest.fixture(scope="module")
def fmus(native_fmus):
    """{'plant2', 'controller2', 'plant3', 'controller3'}: the native FMUs of this tree (the
    session's build, tests/conftest.py)."""
    return native_fmus


def _inputs(path, seed):
    """A seeded random input signal for every input of the FMU at ``path``."""
    md = read_model_description(str(path))
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    t = np.arange(0.0, STOP + H / 2, H)
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    rng = np.random.default_rng(seed)
    for n in names:
        sig[n] = rng.normal(0.0, 5.0 if n.startswith("F") else 0.1, len(t))
    return sig


# -- the archive and its description --------------------------------------------------------

@pytest.mark.parametrize("role", ["plant", "controller"])
def test_fmpy_fmi3_validation_passes(fmus, role):
    assert validate_fmu(str(fmus[f"{role}3"])) == []
    assert read_model_description(str(fmus[f"{role}3"])).fmiVersion == "3.0"


@pytest.mark.parametrize("role", ["plant", "controller"])
def test_same_variables_value_references_units_and_starts(fmus, role):
    md2 = read_model_description(str(fmus[f"{role}2"]))
    md3 = read_model_description(str(fmus[f"{role}3"]))
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    v3 = {v.name: v for v in md3.modelVariables}
    for v in md2.modelVariables:
        w = v3.pop(v.name)
        assert (w.valueReference, w.type, w.causality, w.variability, w.unit) == (
            v.valueReference, types[v.type], v.causality, v.variability, v.unit), v.name
        assert str(w.start).lower() == str(v.start).lower(), v.name
        if v.derivative is not None:
            assert w.derivative.name == v.derivative.name
    (time,) = v3.values()  # FMI 3.0's independent variable, the next value reference
    assert (time.name, time.causality, time.type, time.unit) == ("time", "independent",
                                                                  "Float64", "s")
    assert time.valueReference == 1 + max(v.valueReference for v in md2.modelVariables)
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    assert md3.defaultExperiment.stepSize == md2.defaultExperiment.stepSize
    assert (md3.modelExchange is not None) == (md2.modelExchange is not None) == (role == "plant")
    assert md3.numberOfContinuousStates == md2.numberOfContinuousStates


@pytest.mark.parametrize("role", ["plant", "controller"])
def test_library_exports_only_fmi3_symbols(fmus, role, tmp_path):
    path = fmus[f"{role}3"]
    ident = path.stem
    with zipfile.ZipFile(path) as zf:
        assert f"binaries/{PLATFORM}/{ident}.so" in zf.namelist()
        assert "sources/buildDescription.xml" in zf.namelist()
        zf.extract(f"binaries/{PLATFORM}/{ident}.so", tmp_path)
    lib = ctypes.CDLL(str(tmp_path / "binaries" / PLATFORM / f"{ident}.so"))
    assert hasattr(lib, "fmi3DoStep") and hasattr(lib, "fmi3InstantiateModelExchange")
    assert not hasattr(lib, "fmi2DoStep") and not hasattr(lib, "fmi2GetReal")
    lib.fmi3GetVersion.restype = ctypes.c_char_p
    assert lib.fmi3GetVersion() == b"3.0"


# -- fmpy runs: bit for bit the FMI 2.0 twin ---------------------------------------------------

@pytest.mark.parametrize("role,seed", [("plant", 1), ("controller", 2)])
def test_fmpy_cosimulation_bit_identical_to_fmi2_twin(fmus, role, seed):
    sig = _inputs(fmus[f"{role}2"], seed)
    runs = [simulate_fmu(str(fmus[f"{role}{v}"]), stop_time=STOP, step_size=H,
                         output_interval=H, input=sig, fmi_type="CoSimulation")
            for v in (2, 3)]
    a, b = runs
    assert a.dtype.names == b.dtype.names and len(a) == round(STOP / H) + 1
    assert a.tobytes() == b.tobytes()
    assert np.ptp(a[a.dtype.names[1]]) > 0  # the outputs move: not two constant runs


def test_fmpy_model_exchange_plant_identical_to_fmi2_twin(fmus):
    t = np.arange(0.0, STOP + H / 2, H)
    sig = np.zeros(len(t), dtype=[("time", float), ("F_r", float)])
    sig["time"], sig["F_r"] = t, 5.0 * np.sin(t)
    a, b = (simulate_fmu(str(fmus[k]), fmi_type="ModelExchange", stop_time=STOP,
                         output_interval=H, input=sig, solver="CVode")
            for k in ("plant2", "plant3"))
    assert a.dtype.names == b.dtype.names and a.tobytes() == b.tobytes()
    assert abs(a["x"][-1] - a["x"][0]) > 0.5  # the table was carried


# -- the FMI 3.0 calls ---------------------------------------------------------------------------

class Slave:
    """One FMI 3.0 co-simulation instance through fmpy, with its log."""

    def __init__(self, path, tmp_path):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log = []
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path)),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="t")
        self.fmu.instantiate(logMessage=lambda env, status, cat, msg: self.log.append(
            (status, msg.decode())))
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def get(self, *names):
        return self.fmu.getFloat64([self.vr[n] for n in names])

    def step(self, t, h=H):
        """fmi3DoStep: (status, eventHandlingNeeded, terminateSimulation, earlyReturn,
        lastSuccessfulTime)."""
        f = self.fmu._functions["fmi3DoStep"]
        e, term, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        status = f(self.fmu.component, t, h, True, ctypes.byref(e), ctypes.byref(term),
                   ctypes.byref(early), ctypes.byref(last))
        return status, e.value, term.value, early.value, last.value

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_do_step_early_return_arguments_and_time(fmus, tmp_path):
    s = Slave(fmus["plant3"], tmp_path)
    s.fmu.setFloat64([s.vr["F_r"]], [3.0])
    assert s.step(0.0) == (0, False, False, False, H)
    assert s.get("time") == [H]
    # a step that does not continue from where the instance is: refused, time stays
    status, event, term, early, last = s.step(5.0)
    assert (status, event, term, early, last) == (2, False, False, False, H)
    assert "does not continue from 0.01 s" in s.log[-1][1]
    s.fmu.setFloat64([s.vr["F_r"]], [math.nan])  # a refused input: pending until set validly
    assert s.step(H)[0] == 2 and "F_r" in s.log[-1][1]
    s.fmu.setFloat64([s.vr["F_r"]], [3.0])
    assert s.step(H)[0] == 0
    s.free()


INPUTS = {"plant": ("F_r",), "controller": ("v_meas", "F_r_meas")}


@pytest.mark.parametrize("role", ["plant", "controller"])
def test_state_serialisation_and_reset_restep_bit_identically(fmus, tmp_path, role):
    s = Slave(fmus[f"{role}3"], tmp_path / role)
    outs = [n for n, _ in sorted(s.vr.items(), key=lambda kv: kv[1])
            if n in {u.variable.name for u in read_model_description(
                str(fmus[f"{role}3"])).outputs}]
    inputs = [s.vr[n] for n in INPUTS[role]]

    def step(k):  # inputs that change with k, then the step from k h
        s.fmu.setFloat64(inputs, [math.sin(0.1 * k + i) * (5.0 if i else 0.2)
                                  for i in range(len(inputs))])
        assert s.step(k * H)[0] == 0

    first = [s.get(*outs)]
    for k in range(20):
        step(k)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    after = []
    for k in range(20, 60):
        step(k)
        after.append(s.get(*outs))
    s.fmu.setFMUState(s.fmu.deserializeFMUState(blob))
    assert s.get("time") == [20 * H]
    again = []
    for k in range(20, 60):
        step(k)
        again.append(s.get(*outs))
    assert again == after and after[0] != after[-1]
    s.fmu.reset()
    s.fmu.enterInitializationMode(startTime=0.0)
    s.fmu.exitInitializationMode()
    assert [s.get(*outs)] == first
    s.fmu.freeFMUState(state)
    s.free()


def test_string_int32_and_boolean_parameters(fmus, tmp_path):
    md = read_model_description(str(fmus["plant3"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmus["plant3"]), str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    log = []
    fmu.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    assert fmu.getString([vr["scenario"]]) == ["scenario1"]
    fmu.setString([vr["scenario"]], ["no-such-scenario"])
    with pytest.raises(Exception, match="fmi3EnterInitializationMode failed with status 3"):
        fmu.enterInitializationMode(startTime=0.0)
    assert "fmi3EnterInitializationMode returns fmi3Error" in log[-1]
    assert "no-such-scenario" in log[-1] and "fmi2" not in log[-1]
    fmu.setString([vr["scenario"]], ["scenario2"])
    fmu.setInt32([vr["seed"]], [7])
    assert fmu.getInt32([vr["seed"]]) == [7]
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    # a value count that is not the value-reference count, a type the FMU does not have
    buf = (ctypes.c_double * 2)()
    vrs = (ctypes.c_uint32 * 1)(vr["x"])
    assert fmu._functions["fmi3GetFloat64"](fmu.component, vrs, 1, buf, 2) == 3
    assert "1 value references and 2 values" in log[-1]
    f32 = (ctypes.c_float * 1)()
    assert fmu._functions["fmi3GetFloat32"](fmu.component, vrs, 1, f32, 1) == 3
    assert "has no Float32 variable" in log[-1]
    fmu.terminate()
    fmu.freeInstance()
    mdc = read_model_description(str(fmus["controller3"]))
    vrc = {v.name: v.valueReference for v in mdc.modelVariables}
    ctl = FMU3Slave(guid=mdc.guid,
                    unzipDirectory=extract(str(fmus["controller3"]), str(tmp_path / "c")),
                    modelIdentifier=mdc.coSimulation.modelIdentifier, instanceName="c")
    ctl.instantiate()
    switch = vrc["variable_impedance"]
    start = ctl.getBoolean([switch])
    ctl.setBoolean([switch], [not start[0]])
    assert ctl.getBoolean([switch]) == [not start[0]]
    ctl.freeInstance()


def test_controller_refuses_model_exchange_and_a_foreign_token(fmus, tmp_path):
    md = read_model_description(str(fmus["controller3"]))
    unz = extract(str(fmus["controller3"]), str(tmp_path))
    log = []
    fmu = FMU3Slave(guid="{not-this-build}", unzipDirectory=unz,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    assert any("GUID {not-this-build} does not match" in m for m in log)
    from fmpy.fmi3 import FMU3Model

    me = FMU3Model(guid=md.guid, unzipDirectory=unz,
                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
    with pytest.raises(Exception, match="instantiate"):
        me.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    assert "co-simulation FMU only" in log[-1]


# -- the closed loop through the master, the standards mixed ------------------------------------

MIXES = {"3.0 plant, 2.0 controller": ("plant3", "controller2"),
         "2.0 plant, 3.0 controller": ("plant2", "controller3"),
         "both 3.0": ("plant3", "controller3")}


@pytest.fixture(scope="module")
def all_fmi2_run(fmus):
    return orchestrator.run("scenario1", "VIC+IFC", seed=3,
                            fmus={"plant": fmus["plant2"], "controller": fmus["controller2"]})


@pytest.mark.parametrize("mix", list(MIXES))
def test_mixed_system_equals_the_all_fmi2_run(fmus, all_fmi2_run, mix):
    plant, controller = MIXES[mix]
    r = orchestrator.run("scenario1", "VIC+IFC", seed=3,
                         fmus={"plant": fmus[plant], "controller": fmus[controller]})
    a, b = all_fmi2_run.timeseries, r.timeseries
    assert r.complete and all_fmi2_run.complete
    assert list(a.columns) == list(b.columns) and len(b) == round(STOP / H) + 1
    assert a.values.tobytes() == b.values.tobytes()
    assert r.metrics == all_fmi2_run.metrics
    assert r.config["loop"] == "python"  # an FMI 3.0 instance runs in the Python loop
    versions = {n: info["fmi_version"] for n, info in r.fmus.items()}
    assert versions == {"plant": "3.0" if plant.endswith("3") else "2.0",
                        "controller": "3.0" if controller.endswith("3") else "2.0"}
    rows = {(c["item"], c["check"]): c for c in r.preflight}
    detail = rows[("plant.v_meas -> controller.v_meas", "connection")]["detail"]
    if plant.endswith("3") and not controller.endswith("3"):
        assert detail.startswith("Float64 -> Real (Real)")
    elif controller.endswith("3") and not plant.endswith("3"):
        assert detail.startswith("Real -> Float64 (Real)")
    else:
        assert detail.startswith("Real, ")


def test_an_fmi3_step_refusal_names_the_fmi3_call(fmus):
    """A plant of almost no mass drives the FMI 3.0 controller's input out of its limits."""
    from orchestrator.engine.errors import FMUError

    with pytest.raises(FMUError) as err:
        orchestrator.run("scenario1", "VIC+IFC", seed=3, params={"plant.M": 1e-300},
                         fmus={"plant": fmus["plant2"], "controller": fmus["controller3"]})
    text = str(err.value)
    assert text.startswith("FMU 'controller' (HapticControllerNative3.fmu) returned "
                           "fmi3Discard from fmi3DoStep at t = ")
    assert "controller: fmi3DoStep(t = " in text and "v_meas must be finite" in text
    assert "fmi2" not in text
    assert err.value.call == "fmi3DoStep" and err.value.status == "fmi3Discard"


def test_description_is_valid_xml_with_the_fmi3_structure(fmus):
    with zipfile.ZipFile(fmus["plant3"]) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    tags = [e.tag for e in root.find("ModelStructure")]
    assert tags == sorted(tags, key=["Output", "ContinuousStateDerivative",
                                     "InitialUnknown"].index)
    assert tags.count("ContinuousStateDerivative") == 2
    assert root.find("CoSimulation").get("hasEventMode") == "false"
    assert root.find("ModelExchange").get("needsCompletedIntegratorStep") == "false"


def test_docs_interfaces_table_is_the_built_fmus(fmus):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "interfaces.md").read_text()
    block = text.split("<!-- fmi3-variables -->\n")[1].split("\n<!-- end fmi3-variables -->")[0]
    documented = [tuple(c.strip(" `") for c in line.split("|")[1:5])
                  for line in block.splitlines()[2:]]
    built = []
    for role in ("controller3", "plant3"):
        md = read_model_description(str(fmus[role]))
        rows = {}
        for v in md.modelVariables:
            rows.setdefault((v.causality, v.type), []).append(f"{v.name} {v.valueReference}")
        built += [(md.coSimulation.modelIdentifier, c, t, ", ".join(vs))
                  for (c, t), vs in rows.items()]
    assert documented == built


@pytest.mark.parametrize("solver", ["RK4", "CVode"])
def test_fmi3_model_exchange_plant_in_the_closed_loop_equals_the_fmi2_one(fmus, solver):
    """The plant as FMI 3.0 Model Exchange, integrated by the master (engine/fmi3_me.py),
    with the FMI 3.0 controller: the FMI 2.0 ME plant's and controller's run, bit for bit."""
    from orchestrator.engine.master import Master
    from orchestrator.engine.preflight import preflight
    from orchestrator.engine.simulate import bind_parameters, experiment_times, load_system
    from orchestrator.study.data import SSP

    runs = {}
    for v in ("2", "3"):
        sys_ = load_system(SSP, {"plant": fmus[f"plant{v}"], "controller": fmus[f"controller{v}"]})
        user = bind_parameters(sys_, {"plant.seed": 3, "plant.scenario": "scenario2",
                                      "controller.variable_impedance": True,
                                      "controller.internal_force_control": True})
        h, t0, t1 = experiment_times(sys_)
        me = {"plant": "ModelExchange"}
        report = preflight(sys_, step=h, start=t0, stop=t1, user_parameters=user,
                           interfaces=me, solver=solver)
        report.raise_for_errors()
        res = Master(sys_, report.models, report.start_values, step=h, start=t0, stop=t1,
                     order=report.order, interfaces=me, solver=solver).run()
        assert res.error is None, res.error
        runs[v] = res.recorder.frame()
        if v == "3":
            detail = next(c.detail for c in report.checks
                          if c.item == "plant" and c.check == "interface")
            assert detail.startswith("ModelExchange (TableHumanPlantNative3; 2 state(s), "
                                     "0 event indicator(s))")
    a, b = runs["2"], runs["3"]
    assert list(a.columns) == list(b.columns) and len(a) > 1000
    assert a.values.tobytes() == b.values.tobytes()
    assert abs(a["plant.x"].iloc[-1] - a["plant.x"].iloc[0]) > 0.1  # the table moved


def test_batch_instance_pool_reuses_fmi3_instances_bit_identically(fmus):
    """A batch run host keeps reset instances between runs (fmi3Terminate, fmi3Reset): the
    second run on reused FMI 3.0 instances is the first run, bit for bit."""
    from orchestrator.engine.fmi3 import FMU3Instance
    from orchestrator.engine.master import Master
    from orchestrator.engine.preflight import preflight
    from orchestrator.engine.simulate import bind_parameters, experiment_times, load_system
    from orchestrator.study.batch.runners import _InstancePool
    from orchestrator.study.data import SSP

    sys_ = load_system(SSP, {"plant": fmus["plant3"], "controller": fmus["controller2"]})
    user = bind_parameters(sys_, {"plant.seed": 5, "plant.scenario": "scenario1"})
    h, t0, t1 = experiment_times(sys_)
    report = preflight(sys_, step=h, start=t0, stop=t1, user_parameters=user)
    report.raise_for_errors()
    pool = _InstancePool()
    frames = []
    for _ in range(3):
        res = Master(sys_, report.models, report.start_values, step=h, start=t0, stop=t1,
                     order=report.order, instance_factory=pool.factory).run()
        assert res.error is None, res.error
        frames.append(res.recorder.frame())
    assert (pool.instantiated, pool.reused) == (2, 4)
    assert isinstance(pool.free[("plant", report.models["plant"].sha256)][0], FMU3Instance)
    assert frames[0].values.tobytes() == frames[1].values.tobytes() == frames[2].values.tobytes()
    pool.close()
