"""Invalid inputs and parameters, misuse, and the 500-cycle crash test.

pythonfmu 0.7.0 cannot make a Python slave return fmi2Error (only fmi2OK,
fmi2Discard from do_step, or fmi2Fatal from an exception, which corrupts the
process); the FMU's loader shim returns fmi2Error when the slave asks for it.
So a rejected value is logged at once with status fmi2Error, naming the variable
and the value, and the set call returns fmi2OK; while it is pending,
fmi2EnterInitializationMode and fmi2ExitInitializationMode return fmi2Error and
every fmi2DoStep returns fmi2Discard with the message, until the value is fixed
or the instance is reset. A step size that is not finite and > 0 is refused with
fmi2Error. These tests assert exactly that: statuses and messages.
"""

import math
import subprocess
import sys
import textwrap

import pytest
from fmu_testing import DISCARD, ERROR, OK, Instance
from hypothesis import given, settings
from hypothesis import strategies as st

from controller_fmu.core import PARAMETERS as CONTROLLER_PARAMETERS
from plant_fmu.core import PARAMETERS as PLANT_PARAMETERS

NAN, INF = float("nan"), float("inf")


def logged(instance, *fragments):
    """The error messages that contain every fragment."""
    return [m for m in instance.errors() if all(f in m for f in fragments)]


@pytest.fixture
def controller(built_fmus):
    instance = Instance(built_fmus["controller"], "controller")
    yield instance
    instance.free()


@pytest.fixture
def plant(built_fmus):
    instance = Instance(built_fmus["plant"], "plant")
    yield instance
    instance.free()


@pytest.mark.parametrize("role, name, value, text", [
    ("controller", "v_meas", NAN, "controller input 'v_meas' must be finite, got nan"),
    ("controller", "F_r_meas", -INF, "controller input 'F_r_meas' must be finite, got -inf"),
    ("plant", "F_r", INF, "plant input 'F_r' must be finite, got inf"),
    ("plant", "F_r", NAN, "plant input 'F_r' must be finite, got nan"),
])
def test_non_finite_input_is_refused(request, role, name, value, text):
    instance = request.getfixturevalue(role)
    assert instance.initialize() == OK
    assert instance.step(0.0, 0.01) == OK
    before = instance.get_outputs()
    assert instance.set(**{name: value}) == OK  # see the module docstring
    assert [s for s, _, m in instance.messages if text in m] == [ERROR]
    assert instance.step(0.01, 0.01) == DISCARD
    assert logged(instance, "fmi2DoStep(t = 0.01, h = 0.01) refused", text)
    assert instance.get_outputs() == before  # never NaN: nothing was stepped
    assert all(math.isfinite(v) for v in before)
    assert instance.get(name) == [0.0]  # the last finite value is kept
    assert instance.set(**{name: 1.5}) == OK  # a finite value clears the error
    assert instance.step(0.01, 0.01) == OK


def test_implausible_input_is_refused_by_the_core(controller):
    assert controller.initialize() == OK
    assert controller.set(v_meas=2000.0) == OK  # finite: the core judges it at the step
    assert controller.step(0.0, 0.01) == DISCARD
    assert logged(controller, "refused: controller input v_meas must be finite and within "
                              "+-1000, got 2000.0")
    assert all(math.isfinite(v) for v in controller.get_outputs())
    assert controller.set(v_meas=0.5) == OK
    assert controller.step(0.0, 0.01) == OK  # nothing had advanced


@pytest.mark.parametrize("role, params, text", [
    ("controller", {"M": -1.0}, "controller parameter 'M' must be > 0, got -1.0"),
    ("controller", {"b0": NAN}, "controller parameter 'b0' must be finite, got nan"),
    ("controller", {"Ts": INF}, "controller parameter 'Ts' must be finite, got inf"),
    ("controller", {"Kp": -5.0}, "controller parameter 'Kp' must be >= 0, got -5.0"),
    ("controller", {"b0": 100.0, "b_min": -40.0, "b_max": 60.0},
     "b_min <= b0 <= b_max, got b_min=-40.0, b0=100.0, b_max=60.0"),
    ("plant", {"act_delay": 2.0}, "plant parameter 'act_delay' must be at most 1.0 s, got 2.0"),
    ("plant", {"v_noise": NAN}, "plant parameter 'v_noise' must be finite, got nan"),
    ("plant", {"seed": -1}, "plant parameter 'seed' must be an integer in [0, 2^31-1], got -1"),
    ("plant", {"scenario": "nowhere"}, "unknown scenario 'nowhere'"),
    ("plant", {"scenario": "[[0, 0], [0, 1]]"}, "waypoint times must increase strictly"),
    ("plant", {"scenario": "[[0, 0], [1, nan]]"}, "not valid JSON"),
])
def test_bad_parameter_is_refused(request, role, params, text):
    instance = request.getfixturevalue(role)
    initial = instance.get_outputs()
    assert instance.initialize(**params) == ERROR  # see the module docstring
    assert [s for s, _, m in instance.messages
            if m.startswith(f"{role} parameters refused: ") and text in m] == [ERROR]
    assert logged(instance, f"{role}: fmi2EnterInitializationMode returns fmi2Error: ", text)
    assert logged(instance, f"{role}: fmi2ExitInitializationMode returns fmi2Error: ", text)
    assert instance.step(0.0, 0.01) == DISCARD
    assert logged(instance, "fmi2DoStep(t = 0.0, h = 0.01) refused", text)
    assert instance.get_outputs() == initial  # the default core's outputs, finite
    # reset, then good values: the instance works again
    assert instance.call("reset") == OK
    assert instance.initialize() == OK
    assert instance.step(0.0, 0.01) == OK


REAL_PARAMETERS = [("controller", n) for n, spec in CONTROLLER_PARAMETERS.items()
                   if spec[2] not in ("bool",)] + \
                  [("plant", n) for n, spec in PLANT_PARAMETERS.items()
                   if spec[2] not in ("seed", "scenario")]


@settings(max_examples=30, deadline=None)
@given(parameter=st.sampled_from(REAL_PARAMETERS),
       value=st.floats(allow_nan=True, allow_infinity=True)
       | st.sampled_from([0.0, -0.0, 1e-320, 1e300, -1e300, 5e-324]))
def test_any_parameter_value_gives_ok_or_discard_never_nan(built_fmus, parameter, value):
    role, name = parameter
    instance = Instance(built_fmus[role], f"{role}-{name}")
    try:
        instance.set(**{name: value})
        init = instance.initialize()
        assert init in (OK, ERROR)
        assert (init == ERROR) == bool(instance.errors()), (name, value, instance.errors())
        statuses = []
        for k in range(5):
            instance.set(**({"v_meas": 0.1, "F_r_meas": 2.0} if role == "controller"
                            else {"F_r": 5.0}))
            statuses.append(instance.step(k * 0.01, 0.01))
            outputs = instance.get_outputs()
            assert all(math.isfinite(v) for v in outputs), (name, value, outputs)
        assert set(statuses) <= {OK, DISCARD}
        if DISCARD in statuses:
            assert instance.errors(), (name, value)
    finally:
        instance.free()


def test_bad_parameter_fixed_before_initialisation_is_no_error(controller):
    assert controller.set(b0=NAN) == OK
    assert controller.set(b0=12.5) == OK
    assert controller.initialize() == OK
    assert controller.errors() == []
    assert controller.step(0.0, 0.01) == OK
    assert controller.get("b") == [12.5]


def test_fixed_parameter_cannot_change_after_initialisation(controller):
    assert controller.initialize() == OK
    b0 = CONTROLLER_PARAMETERS["b0"][0]
    assert controller.set(b0=5.0) == OK
    assert logged(controller, f"parameter 'b0' is fixed after initialisation: got 5.0, keeps {b0}")
    assert controller.step(0.0, 0.01) == DISCARD
    assert controller.get("b0") == [b0]
    assert controller.set(b0=b0) == OK  # setting the value it has is allowed
    assert controller.step(0.0, 0.01) == OK


def test_setting_an_output_is_refused(plant):
    assert plant.initialize() == OK
    assert plant.set(x=3.0) == OK
    assert logged(plant, "plant output 'x' cannot be set (got 3.0)")
    assert plant.step(0.0, 0.01) == DISCARD
    assert plant.get("x") == [0.0]


def test_unknown_value_reference_and_wrong_type_do_not_raise(controller):
    assert controller.initialize() == OK
    assert controller.fmu.getReal([9999]) == [0.0]
    assert logged(controller, "fmi2GetReal of value reference 9999 failed")
    vr_bool = controller.variables["variable_impedance"].valueReference
    assert controller.fmu.getReal([vr_bool]) == [0.0]
    assert logged(controller, "'variable_impedance' is not of type Real")
    assert controller.call("setReal", [9999], [1.0]) == OK
    assert logged(controller, "fmi2SetReal of value reference 9999 to 1.0 failed")


def test_non_finite_outputs_are_never_exposed(plant):
    """A diverging plant (absurd mass) stops with fmi2Discard, outputs stay finite."""
    assert plant.initialize(M=1e-300) == OK
    assert plant.set(F_r=1e10) == OK
    statuses = [plant.step(k * 0.01, 0.01) for k in range(100)]
    assert DISCARD in statuses
    k = statuses.index(DISCARD)
    assert set(statuses[:k]) == {OK} and set(statuses[k:]) == {DISCARD}
    assert logged(plant, "non-finite output after the step from t =")
    assert all(math.isfinite(v) for v in plant.get_outputs())


def test_step_size_must_be_positive_and_finite(plant):
    assert plant.initialize() == OK
    for h in (0.0, -0.01, NAN, INF):
        assert plant.step(0.0, h) == ERROR
        assert logged(plant, f"communication step must be finite and > 0, got {h!r}")
    assert plant.step(0.0, 0.01) == OK


CYCLES = textwrap.dedent("""
    import resource, sys
    sys.path.insert(0, sys.argv[3])
    from fmu_testing import DISCARD, ERROR, OK, Instance
    for role, path in (("controller", sys.argv[1]), ("plant", sys.argv[2])):
        name = "v_meas" if role == "controller" else "F_r"
        for cycle in range(500):
            inst = Instance(path, role)
            assert inst.set(**{name: float("nan")}) == OK
            assert inst.set(M=-1.0) == OK
            assert inst.initialize() == ERROR
            assert inst.step(0.0, 0.01) == DISCARD
            state = inst.fmu.getFMUstate()
            inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(b"garbage"))
            inst.fmu.freeFMUstate(state)
            assert inst.fmu.getReal([9999]) == [0.0]
            assert len(inst.errors()) >= 4, inst.errors()
            inst.fmu.fmi2FreeInstance(inst.fmu.component)
        assert len(sys.path) < 20, len(sys.path)  # resources/ is not added 500 times
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(role, cycle + 1, "cycles, max RSS", rss, "kB", flush=True)
""")


def test_500_failing_cycles_do_not_crash(built_fmus, request):
    """Run in a child process: a crash is a failed test, not a dead pytest."""
    tests_dir = str(request.path.parent)
    proc = subprocess.run([sys.executable, "-c", CYCLES, built_fmus["controller"],
                           built_fmus["plant"], tests_dir],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert "controller 500 cycles" in proc.stdout
    assert "plant 500 cycles" in proc.stdout
