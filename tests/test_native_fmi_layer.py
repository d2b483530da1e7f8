"""The FMI 2.0 instance layer both native FMUs compile in
(orchestrator/fmukit/native_common): the same calls answer the same way in both, with
each FMU's name in the messages, and its FMU state plumbing refuses a state its model
cannot read without changing the instance."""

import math
import struct

import pytest
from fmu_testing import DISCARD, ERROR, OK, Instance

from orchestrator.fmukit.native import COMMON_DIR, COMMON_SOURCES
from orchestrator.fmukit.native_controller import NATIVE_CONTROLLER
from orchestrator.fmukit.native_plant import NATIVE_PLANT

# (fixture, prefix of its messages, its Real input)
FMUS = [("native_plant_fmu", "plant", "F_r"), ("native_controller_fmu", "controller", "v_meas")]


@pytest.fixture(params=FMUS, ids=[who for _, who, _ in FMUS])
def native(request):
    fixture, who, input_name = request.param
    instance = Instance(request.getfixturevalue(fixture), who)
    yield instance, who, input_name
    instance.free()


def test_both_builders_compile_the_one_layer():
    for fmu in (NATIVE_PLANT, NATIVE_CONTROLLER):
        assert fmu.all_sources[-len(COMMON_SOURCES):] == COMMON_SOURCES
        paths = dict(fmu.files())
        assert all(paths[name] == COMMON_DIR / name for name in COMMON_SOURCES)
        assert all(path.is_file() for path in paths.values())


def test_a_pending_start_time_fails_initialisation_with_the_fmus_name(native):
    instance, who, _ = native
    assert instance.call("setupExperiment", None, math.nan) == OK  # logged, kept pending
    assert instance.errors() == [f"{who}: start time must be finite, got nan"]
    assert instance.call("enterInitializationMode") == ERROR
    assert instance.errors()[-1] == (
        f"{who}: fmi2EnterInitializationMode returns fmi2Error: {who}: start time must be "
        "finite, got nan; fix the value and initialise again, or reset the instance")
    assert instance.call("setupExperiment", None, 0.0) == OK  # set validly: cleared
    assert instance.call("enterInitializationMode") == OK
    assert instance.call("exitInitializationMode") == OK
    assert instance.step(0.0, 0.01) == OK


def test_a_state_its_model_refuses_leaves_the_instance_refusing_until_reset(native):
    instance, who, input_name = native
    assert instance.initialize() == OK, instance.errors()
    for k in range(5):
        assert instance.set(**{input_name: 0.1 * k}) == OK
        assert instance.step(k * 0.01, 0.01) == OK
    state = instance.fmu.getFMUstate()
    blob = bytes(instance.fmu.serializeFMUstate(state))
    instance.fmu.freeFMUstate(state)
    outputs = instance.get_outputs()
    # the right magic and size, but a parameter count of another build
    (n,) = struct.unpack_from("<Q", blob, 8)
    bad = blob[:8] + struct.pack("<Q", n + 1) + blob[16:]
    bad_state = instance.fmu.deSerializeFMUstate(bad)  # the layer checks magic and size only
    assert instance.call("setFMUstate", bad_state) == ERROR
    why = (f"fmi2SetFMUstate failed: state of a {who} with another parameter set")
    assert instance.errors() == [f"{who}: {why}; the instance must be reset"]
    assert instance.get_outputs() == outputs  # unchanged
    assert instance.step(0.05, 0.01) == DISCARD
    assert instance.errors()[-1] == (f"{who}: fmi2DoStep(t = 0.05, h = 0.01) refused: {why}; "
                                     "reset or free the instance")
    instance.fmu.freeFMUstate(bad_state)
    assert instance.call("reset") == OK
    assert instance.initialize() == OK
    assert instance.step(0.0, 0.01) == OK
