"""Must-show: HapticControllerNative.fmu (C, controller_fmu/native) equals the Python
controller bit for bit: every output of every step compared as uint64, in closed loop
with the plant (4 controllers x 2 scenarios x seeds, h = Ts, Ts/2, 2 Ts), after an FMU
state rollback and a serialised state, after fmi2Reset, and over random parameters and
input sequences; misuse gives the Python FMU's statuses, outputs and messages.

The Python side is the real thing: ``controller_fmu.slave.HapticControllerSlave`` (the
pythonfmu slave class on the shared shell, driven in-process through the methods the
pythonfmu binary calls) or HapticController.fmu itself through its binary; the plant
is the Python core ``TableHumanPlant`` next to TableHumanPlantNative.fmu, which is
itself bit-identical to it (test_interop_native.py).
"""

import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmu_testing import DISCARD, ERROR, OK, Instance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tools import need

import orchestrator
from controller_fmu.core import ControllerOutput, ControllerParams
from controller_fmu.slave import HapticControllerSlave
from orchestrator.study.controllers import controller_switches
from plant_fmu.core import PlantParams, TableHumanPlant

OUTPUTS = list(ControllerOutput._fields)
CONTROLLERS = ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
TS = 0.01
NAN, INF = float("nan"), float("inf")


def bits(values):
    """The IEEE-754 bit patterns of floats, as uint64 (NaN payloads and -0.0 included)."""
    return np.frombuffer(struct.pack(f"<{len(values)}d", *values), dtype="<u8")


class PythonController:
    """The pythonfmu slave class in this process: the shell's own code, no binary."""

    def __init__(self):
        self.slave = HapticControllerSlave(instance_name="python")
        self.vr = {v.name: vr for vr, v in self.slave.vars.items()}

    def initialize(self, t0=0.0, **params):
        """The worst status of the initialisation calls, as the loader shim returns them."""
        for name, value in params.items():
            setter = self.slave.set_boolean if isinstance(value, bool) else self.slave.set_real
            setter([self.vr[name]], [value])
        self.slave.setup_experiment(t0)
        self.slave.enter_initialization_mode()
        status = self.slave.requested_status
        self.slave.exit_initialization_mode()
        return max(status, self.slave.requested_status)

    def set(self, v_meas, F_r_meas):
        self.slave.set_real([self.vr["v_meas"], self.vr["F_r_meas"]], [v_meas, F_r_meas])

    def step(self, t, h):
        # a refusal's status as the loader shim returns it (fmi2Discard or fmi2Error)
        return OK if self.slave.do_step(t, h) else self.slave.requested_status

    def outputs(self):
        return self.slave.get_real([self.vr[n] for n in OUTPUTS])

    def errors(self):
        return [m.msg for m in self.slave.log_queue if m.status >= 3]


class NativeController:
    """HapticControllerNative.fmu through its binary (fmpy's FMU2Slave)."""

    def __init__(self, path, name="native"):
        self.instance = Instance(path, name)
        self.fmu = self.instance.fmu
        self.vr = {n: v.valueReference for n, v in self.instance.variables.items()}
        self.out_vr = [self.vr[n] for n in OUTPUTS]
        self.in_vr = [self.vr["v_meas"], self.vr["F_r_meas"]]

    def initialize(self, t0=0.0, **params):
        return self.instance.initialize(t0, **params)

    def set(self, v_meas, F_r_meas):
        self.fmu.setReal(self.in_vr, [v_meas, F_r_meas])

    def step(self, t, h):
        return self.instance.step(t, h)

    def outputs(self):
        return self.fmu.getReal(self.out_vr)

    def errors(self):
        return self.instance.errors()

    def free(self):
        self.instance.free()


def closed_loop(controller, scenario, seed, h, stop):
    """Gauss-Seidel loop controller -> plant (the Python plant core); controller outputs."""
    plant = TableHumanPlant(PlantParams(scenario=scenario, seed=seed))
    plant.reset(0.0)
    rows = [controller.outputs()]
    for k in range(round(stop / h)):
        t = k * h
        out = plant.outputs
        controller.set(out.v_meas, out.F_r_meas)
        assert controller.step(t, h) == OK, controller.errors()
        row = controller.outputs()
        plant.step(t, h, row[0])
        rows.append(row)
    return np.array(rows)


@pytest.mark.parametrize("h", [TS, TS / 2, 2 * TS], ids=["Ts", "Ts/2", "2Ts"])
@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_closed_loop_bit_identical(native_controller_fmu, scenario, h):
    steps = 0
    for name in CONTROLLERS:
        for seed in (0, 7):
            params = controller_switches(name)
            python, native = PythonController(), NativeController(native_controller_fmu)
            try:
                assert python.initialize(**params) == OK, python.errors()
                assert native.initialize(**params) == OK, native.errors()
                expected = closed_loop(python, scenario, seed, h, stop=4.0)
                got = closed_loop(native, scenario, seed, h, stop=4.0)
            finally:
                native.free()
            differ = np.nonzero((bits(got.ravel()) != bits(expected.ravel())).reshape(
                got.shape).any(axis=1))[0]
            assert differ.size == 0, (f"{name} {scenario} seed {seed} h {h}: first differing "
                                      f"step {differ[0]}: {got[differ[0]]} vs "
                                      f"{expected[differ[0]]}")
            assert np.ptp(got[:, 0]) > 1.0  # the loop did move the table
            steps += len(got)
    print(f"\n{scenario}, h = {h}: {steps} steps x 8 outputs bit-identical (uint64)")


def test_ifc_without_reset_bit_identical(native_controller_fmu):
    """ifc_reset = False (the IFC integral runs on through F_int = 0, (2.42)) in C too."""
    runs = {}
    for reset in (True, False):
        params = {**controller_switches("VIC+IFC"), "ifc_reset": reset}
        python, native = PythonController(), NativeController(native_controller_fmu)
        try:
            assert python.initialize(**params) == OK, python.errors()
            assert native.initialize(**params) == OK, native.errors()
            expected = closed_loop(python, "scenario2", 0, TS, stop=4.0)
            got = closed_loop(native, "scenario2", 0, TS, stop=4.0)
        finally:
            native.free()
        assert np.array_equal(bits(got.ravel()), bits(expected.ravel())), reset
        runs[reset] = got
    # the parameter reached the C code: the IFC output differs once a conflict has ended
    assert not np.array_equal(runs[True][:, OUTPUTS.index("F_ifc")],
                              runs[False][:, OUTPUTS.index("F_ifc")])


def run_inputs(controller, k0, n, h=TS):
    rows = []
    for k in range(k0, k0 + n):
        controller.set(0.3 * np.sin(0.02 * k), 40.0 * np.cos(0.031 * k) - 5.0)
        assert controller.step(k * h, h) == OK
        rows.append(controller.outputs())
    return np.array(rows)


def test_rollback_serialisation_and_reset_restep_bit_identically(native_controller_fmu):
    params = controller_switches("VIC+IFC")
    python = PythonController()
    assert python.initialize(**params) == OK, python.errors()
    expected = run_inputs(python, 0, 500)
    native = NativeController(native_controller_fmu)
    fresh = NativeController(native_controller_fmu, "fresh")
    try:
        assert native.initialize(**params) == OK, native.errors()
        first = run_inputs(native, 0, 300)
        state = native.fmu.getFMUstate()
        blob = native.fmu.serializeFMUstate(state)
        straight = run_inputs(native, 300, 200)
        assert np.array_equal(bits(np.vstack([first, straight]).ravel()),
                              bits(expected.ravel()))
        native.fmu.setFMUstate(state)  # rollback
        assert np.array_equal(bits(run_inputs(native, 300, 200).ravel()),
                              bits(straight.ravel()))
        fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))  # another instance
        assert np.array_equal(bits(run_inputs(fresh, 300, 200).ravel()), bits(straight.ravel()))
        assert fresh.instance.call("deSerializeFMUstate", b"not a state") > OK
        native.fmu.freeFMUstate(state)
        assert native.instance.call("reset") == OK  # back to the start values
        p = ControllerParams()  # the outputs' start values: K_RRG_low and b0
        assert native.outputs() == [0.0, 0.0, 0.0, 0.0, p.K_RRG_low, p.b0, 0.0, 0.0]
        assert native.initialize(**params) == OK, native.errors()
        again = np.vstack([run_inputs(native, 0, 300), run_inputs(native, 300, 200)])
        assert np.array_equal(bits(again.ravel()), bits(expected.ravel()))
        assert native.errors() == []
        # the layout: magic, N, N parameters, t0, time, 2 inputs, initialized, 8 outputs,
        # x_post[3], 7 scalars of the run state, k, last[8]: 8 bytes each
        n_params = sum(1 for v in python.slave.vars.values() if v.causality.name == "parameter")
        assert len(blob) == 8 * (2 + n_params + 2 + 2 + 1 + 8 + 3 + 7 + 1 + 8)
        assert fresh.errors() == ["controller: fmi2DeSerializeFMUstate: not a serialised state "
                                  f"of HapticControllerNative (format PHRICTL1, {len(blob)} "
                                  "bytes), got 11 bytes"]
    finally:
        native.free()
        fresh.free()


def _real(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_parameters_and_inputs_agree_bit_for_bit(native_controller_fmu, data):
    b0 = data.draw(_real(-50.0, 50.0))
    low = data.draw(_real(0.0, 60.0))
    params = {
        "Ts": data.draw(st.sampled_from([0.001, 0.005, 0.01, 0.02])),
        "M": data.draw(_real(1.0, 200.0)), "R_v": data.draw(_real(1e-6, 1e-3)),
        "R_w": data.draw(_real(0.1, 50.0)), "W_x": data.draw(_real(-1e-3, 1e-3)),
        "W_v": data.draw(_real(-0.1, 0.1)), "Kp": data.draw(_real(0.0, 3000.0)),
        "Ki": data.draw(_real(0.0, 500.0)), "b0": b0,
        "variable_impedance": data.draw(st.booleans()),
        "internal_force_control": data.draw(st.booleans()),
        "K_RRG_low": low, "K_RRG_high": low + data.draw(_real(0.0, 60.0)),
        "v_scale": data.draw(_real(0.01, 1.0)), "dF_scale": data.draw(_real(1.0, 300.0)),
        "tau_dF": data.draw(st.sampled_from([0.0, 0.01, 0.06, 0.3])),
        "kp_ifc": data.draw(_real(0.0, 3.0)), "ki_ifc": data.draw(_real(0.0, 3.0)),
        "ifc_reset": data.draw(st.booleans()),
        "F_max": data.draw(_real(1.0, 300.0)), "dF_max": data.draw(_real(10.0, 5000.0)),
        "b_min": b0 - data.draw(_real(0.0, 100.0)), "b_max": b0 + data.draw(_real(0.0, 100.0)),
    }
    ratio = data.draw(st.sampled_from([1.0, 0.5, 0.25, 2.0, 3.0]))
    h = params["Ts"] * ratio
    t0 = data.draw(st.sampled_from([0.0, 0.37]))
    # mostly plausible inputs, some beyond the limits (the step is then refused)
    inputs = data.draw(st.lists(st.tuples(
        st.one_of(_real(-2.0, 2.0), _real(-2e3, 2e3)),
        st.one_of(_real(-300.0, 300.0), _real(-2e7, 2e7))), min_size=1, max_size=120))
    python, native = PythonController(), NativeController(native_controller_fmu, "prop")
    try:
        # a parameter set the core refuses (a Riccati iteration that does not converge
        # for a small Ts and R_v) gives fmi2Error on both, and both then refuse to step
        status = python.initialize(t0, **params)
        assert native.initialize(t0, **params) == status
        assert native.errors() == python.errors()
        assert bits(native.outputs()).tolist() == bits(python.outputs()).tolist()
        t = t0
        for v, f in inputs:
            python.set(v, f)
            native.set(v, f)
            status = python.step(t, h)
            assert native.step(t, h) == status
            if status == OK:
                t += h
            assert bits(native.outputs()).tolist() == bits(python.outputs()).tolist()
        assert native.errors() == python.errors()
    finally:
        native.free()


# -- misuse: the Python FMU's statuses, outputs and messages ---------------------------------

# (case, script, the statuses of its calls, a message logged with status fmi2Error).
# The error model of both FMUs: a set call returns fmi2OK and a refused value stays
# pending; initialisation with a pending refusal returns fmi2Error; a step is refused
# with fmi2Discard while a refusal is pending, for an implausible input, a time gap or
# a non-finite result, and with fmi2Error for a step size the controller never takes.
REFUSED_AT_INIT = [OK, ERROR, DISCARD]  # set, initialise, step
MISUSE = [
    ("zero mass", [("set", {"M": 0.0}), ("init",), ("step", 0.0, TS)], REFUSED_AT_INIT,
     "controller parameter 'M' must be > 0, got 0.0"),
    ("NaN gain", [("set", {"Kp": NAN}), ("init",), ("step", 0.0, TS)], REFUSED_AT_INIT,
     "controller parameter 'Kp' must be finite, got nan; give a finite number (unit N.s/m)"),
    ("negative gain", [("set", {"ki_ifc": -1.0}), ("init",), ("step", 0.0, TS)],
     REFUSED_AT_INIT, "controller parameter 'ki_ifc' must be >= 0, got -1.0"),
    ("Ts out of range", [("set", {"Ts": 2.0}), ("init",), ("step", 0.0, TS)], REFUSED_AT_INIT,
     "controller parameter 'Ts' must be in [0.0001, 1] s, got 2.0"),
    ("damping bounds", [("set", {"b_min": 30.0}), ("init",), ("step", 0.0, TS)],
     REFUSED_AT_INIT,
     f"b_min <= b0 <= b_max, got b_min=30.0, b0={ControllerParams().b0!r}, b_max=80.0"),
    ("reaction gains", [("set", {"K_RRG_low": 50.0}), ("init",), ("step", 0.0, TS)],
     REFUSED_AT_INIT, "K_RRG_low (50.0) must not exceed K_RRG_high (40.0)"),
    ("stalled Riccati", [("set", {"R_v": 1e6, "R_w": 1e-9}), ("init",), ("step", 0.0, TS)],
     REFUSED_AT_INIT, "Riccati iteration did not converge in 20000 iterations"),
    ("Real set of a Boolean", [("setvr", 9, 1.0), ("init",), ("step", 0.0, TS)],
     REFUSED_AT_INIT, "variable 'variable_impedance' is not of type Real"),
    ("refused at enter, repaired before exit",
     [("set", {"M": 0.0}), ("enter",), ("set", {"M": 44.0}), ("exit",), ("step", 0.0, TS)],
     [OK, ERROR, OK, OK, OK], "fmi2EnterInitializationMode returns fmi2Error: controller "
     "parameters refused: controller parameter 'M' must be > 0, got 0.0"),
    ("refused after enter", [("enter",), ("set", {"Ts": 0.0}), ("exit",), ("step", 0.0, TS)],
     [OK, OK, ERROR, DISCARD], "fmi2ExitInitializationMode returns fmi2Error: controller "
     "parameters refused: controller parameter 'Ts' must be in [0.0001, 1] s, got 0.0"),
    ("implausible velocity", [("init",), ("set", {"v_meas": 1e4}), ("step", 0.0, TS)],
     [OK, OK, DISCARD], "controller input v_meas must be finite and within +-1000, got 10000.0"),
    ("implausible force", [("init",), ("step", 0.0, TS), ("set", {"F_r_meas": -3e7}),
                           ("step", 0.01, TS)], [OK, OK, OK, DISCARD],
     "within +-1e+07, got -30000000.0"),
    ("infinite input", [("init",), ("set", {"F_r_meas": INF}), ("step", 0.0, TS)],
     [OK, OK, DISCARD], "controller input 'F_r_meas' must be finite, got inf"),
    ("fixed after init", [("init",), ("set", {"Kp": 50.0}), ("step", 0.0, TS)], [OK, OK, DISCARD],
     "controller parameter 'Kp' is fixed after initialisation: got 50.0, keeps 1200.0"),
    ("Boolean fixed after init", [("init",), ("set", {"variable_impedance": True}),
                                  ("step", 0.0, TS)], [OK, OK, DISCARD], "got True, keeps False"),
    ("IFC reset fixed after init", [("init",), ("set", {"ifc_reset": False}), ("step", 0.0, TS)],
     [OK, OK, DISCARD], "controller parameter 'ifc_reset' is fixed after initialisation: got "
     "False, keeps True"),
    ("output set", [("init",), ("set", {"K_HIG": 1.0}), ("step", 0.0, TS)], [OK, OK, DISCARD],
     "controller output 'K_HIG' cannot be set (got 1.0)"),
    ("unknown value reference", [("init",), ("setvr", 999, 1.0), ("step", 0.0, TS)],
     [OK, OK, DISCARD], "fmi2SetReal of value reference 999 to 1.0 failed: 999"),
    ("time gap", [("init",), ("step", 0.0, TS), ("step", 0.05, TS)], [OK, OK, DISCARD],
     "communication point t = 0.05 s does not continue from 0.01 s"),
    ("odd step", [("init",), ("step", 0.0, 0.015)], [OK, ERROR],
     "h = 0.015 s is neither an integer multiple nor an integer fraction"),
    ("odd step after good ones", [("init",), ("step", 0.0, TS), ("step", TS, 2.5 * TS)],
     [OK, OK, ERROR], "h = 0.025 s is neither an integer multiple nor an integer fraction"),
    ("huge step", [("init",), ("step", 0.0, 1e300)], [OK, ERROR],
     "outside [1/10000000, 10000000]"),
    ("tiny step", [("init",), ("step", 0.0, 1e-12)], [OK, ERROR],
     "outside [1/10000000, 10000000]"),
    ("zero step", [("init",), ("step", 0.0, 0.0)], [OK, ERROR],
     "communication step must be finite and > 0, got 0.0"),
    ("infinite step", [("init",), ("step", 0.0, INF)], [OK, ERROR],
     "communication step must be finite and > 0, got inf"),
    ("bad step while refusing", [("init",), ("set", {"Kp": 50.0}), ("step", 0.0, 0.015)],
     [OK, OK, DISCARD], "controller parameter 'Kp' is fixed after initialisation"),
    ("diverging", [("set", {"Kp": 1e308}), ("init",), ("set", {"v_meas": 900.0}),
                   ("step", 0.0, TS), ("step", 0.01, TS)], [OK, OK, OK, OK, DISCARD],
     "non-finite output after the step"),
    ("held between samples", [("init",), ("set", {"v_meas": 0.1}), ("step", 0.0, TS / 4),
                              ("step", TS / 4, TS / 4), ("set", {"v_meas": 5e3}),
                              ("step", TS / 2, TS / 4)], [OK] * 6, None),
    ("fixed then repaired", [("init",), ("set", {"Kp": 50.0}), ("set", {"Kp": 1200.0}),
                             ("step", 0.0, TS)], [OK] * 4, None),
    ("refused then repaired", [("set", {"M": -1.0}), ("set", {"M": 2.0}), ("init",),
                               ("step", 0.0, TS)], [OK] * 4, None),
    ("reset", [("set", {"v_meas": NAN}), ("reset",), ("init",), ("step", 0.0, TS)], [OK] * 4,
     None),
]


def play(instance, script):
    """Statuses of a script of calls, and the outputs at the end."""
    statuses = []
    for op, *args in script:
        if op == "set":
            statuses.append(instance.set(**args[0]))
        elif op == "setvr":
            statuses.append(instance.call("setReal", [args[0]], [args[1]]))
        elif op == "init":
            statuses.append(instance.initialize())
        elif op == "enter":
            statuses.append(max(instance.call("setupExperiment", None, 0.0),
                                instance.call("enterInitializationMode")))
        elif op == "exit":
            statuses.append(instance.call("exitInitializationMode"))
        elif op == "step":
            statuses.append(instance.step(*args))
        elif op == "reset":
            statuses.append(instance.call("reset"))
    return statuses, instance.get_outputs()


@pytest.mark.parametrize(("case", "script", "statuses", "message"), MISUSE,
                         ids=[c[0] for c in MISUSE])
def test_misuse_gives_the_python_fmus_statuses_outputs_and_messages(
        built_fmus, native_controller_fmu, case, script, statuses, message):
    python = Instance(built_fmus["controller"], "py")
    native = Instance(native_controller_fmu, "c")
    try:
        py_statuses, py_out = play(python, script)
        c_statuses, c_out = play(native, script)
        assert py_statuses == statuses, python.errors()
        assert c_statuses == py_statuses
        assert bits(c_out).tolist() == bits(py_out).tolist()
        assert native.errors() == python.errors()  # word for word
        if message is not None:
            assert any(message in m for m in native.errors()), native.errors()
    finally:
        python.free()
        native.free()


# -- the FMU -----------------------------------------------------------------------------------

def test_model_description_is_the_python_controllers_with_its_own_identity(
        native_controller_fmu, built_fmus):
    ours = read_model_description(native_controller_fmu)
    python = read_model_description(built_fmus["controller"])
    assert ours.modelName == ours.coSimulation.modelIdentifier == "HapticControllerNative"
    assert ours.guid != python.guid

    def variables(md):
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit,
                 v.start, v.description) for v in md.modelVariables]

    assert variables(ours) == variables(python)
    assert [u.variable.name for u in ours.outputs] == OUTPUTS
    assert ours.defaultExperiment.stepSize == python.defaultExperiment.stepSize
    assert ours.coSimulation.canGetAndSetFMUstate and ours.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(native_controller_fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        names = zf.namelist()
        with zf.open("binaries/linux64/HapticControllerNative.so") as so, \
                open(Path(native_controller_fmu).with_suffix(".so.check"), "wb") as out:
            out.write(so.read())
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    sources = [f.get("name") for f in root.find("CoSimulation/SourceFiles")]
    assert sources == ["haptic_controller.c", "fmi2_controller.c", "py_repr.c", "fmi2_instance.c",
                       "fmi2_values.c", "fmi2_state.c"]  # then the layer both native FMUs share
    assert {f"sources/{s}" for s in sources} | {
        "sources/haptic_controller.h", "sources/phri_controller_generated.h",
        "sources/py_repr.h", "sources/fmi2_instance.h"} <= set(names)
    assert not any(n.startswith("resources/") for n in names)  # no Python inside
    needed = subprocess.run(["objdump", "-p", str(Path(native_controller_fmu).with_suffix(
        ".so.check"))], capture_output=True, text=True).stdout if shutil.which("objdump") else ""
    if needed:
        libs = sorted(line.split()[1] for line in needed.splitlines()
                      if line.strip().startswith("NEEDED"))
        assert libs == ["libc.so.6", "libm.so.6"], libs


def test_native_controller_is_compliant(native_controller_fmu):
    from fmpy.validation import validate_fmu

    from orchestrator.engine.validate.fmu_checks import validate_fmu as phri_validate

    assert validate_fmu(native_controller_fmu) == []
    results = phri_validate(native_controller_fmu)
    assert [(r.check, r.passed) for r in results] == [
        ("fmpy-validate", True), ("fmutool-check", True), ("runtime-smoke", True),
        ("fmi2-rules", True)], results


def test_it_is_also_a_source_code_fmu_that_fmpy_compiles(tmp_path, native_controller_fmu):
    from fmpy import extract
    from fmpy.build import build_platform_binary

    need("cmake", why="fmpy's source-code build")
    unzipped = Path(extract(native_controller_fmu, str(tmp_path / "fmu")))
    (unzipped / "binaries" / "linux64" / "HapticControllerNative.so").unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipped), str(tmp_path / "build"))
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for path in sorted(unzipped.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unzipped).as_posix())
    python, native = PythonController(), NativeController(str(rebuilt), "rebuilt")
    try:
        assert python.initialize(**controller_switches("VIC")) == OK, python.errors()
        assert native.initialize(**controller_switches("VIC")) == OK, native.errors()
        assert np.array_equal(bits(run_inputs(native, 0, 300).ravel()),
                              bits(run_inputs(python, 0, 300).ravel()))
    finally:
        native.free()


# -- swapping it in ------------------------------------------------------------------------------

def test_swapped_in_with_the_api_and_the_cli(tmp_path, built_fmus, native_controller_fmu,
                                             native_plant_fmu):
    python = orchestrator.run("scenario2", "VIC+IFC", 3, fmus=built_fmus).timeseries
    native = orchestrator.run("scenario2", "VIC+IFC", 3,
                              fmus={"plant": native_plant_fmu,
                                    "controller": native_controller_fmu}).timeseries
    assert list(native.columns) == list(python.columns)
    assert np.array_equal(bits(native.to_numpy().ravel()), bits(python.to_numpy().ravel()))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", "--scenario", "scenario1",
           "--controller", "SIC+IFC", "--seed", "2", "--fmu", f"plant={built_fmus['plant']}",
           "--fmu", f"controller={native_controller_fmu}", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    import pandas as pd

    cli = pd.read_csv(out / "timeseries.csv")
    reference = orchestrator.run("scenario1", "SIC+IFC", 2, fmus=built_fmus).timeseries
    assert np.abs(cli.to_numpy() - reference.to_numpy()).max() <= 1e-9  # CSV text round trip
    assert "HapticControllerNative.fmu" in (out / "run.json").read_text()
