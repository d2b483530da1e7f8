"""Bad parameters, inputs and scenario files raise typed errors that name the field and the fix.

python-control style: one ``pytest.raises(..., match=...)`` table per kind of
input. Every error class is a ValueError, so callers that only know the standard
hierarchy still catch them.
"""

import math
import os

import pytest

from controller_fmu.core import (
    ControllerInputError,
    ControllerParameterError,
    ControllerParams,
    ControllerStateError,
    HapticController,
)
from plant_fmu.core import (
    PlantInputError,
    PlantParameterError,
    PlantParams,
    PlantStateError,
    ScenarioError,
    TableHumanPlant,
    load_scenario,
)

NAN, INF = math.nan, math.inf


@pytest.mark.parametrize("cls", [ControllerParameterError, ControllerInputError,
                                 ControllerStateError, PlantParameterError, PlantInputError,
                                 PlantStateError, ScenarioError])
def test_error_classes_are_value_errors(cls):
    assert issubclass(cls, ValueError)


# ---------------------------------------------------------------------------
# Controller parameters
# ---------------------------------------------------------------------------

CONTROLLER_BAD = [
    # (values, message pattern: the field, then what is expected)
    ({"M": 0.0}, r"'M' must be > 0, got 0\.0"),
    ({"M": -44.0}, r"'M' must be > 0, got -44\.0"),
    ({"Ts": 0.0}, r"'Ts' must be in \[0\.0001, 1\] s, got 0\.0"),
    ({"Ts": -0.01}, r"'Ts' must be in \[0\.0001, 1\] s, got -0\.01"),
    ({"Ts": 1e-9}, r"'Ts' must be in \[0\.0001, 1\] s, got 1e-09"),
    ({"Ts": 2.0}, r"'Ts' must be in \[0\.0001, 1\] s, got 2\.0"),
    ({"R_v": 0.0}, r"'R_v' must be > 0"),
    ({"R_w": -1.0}, r"'R_w' must be > 0"),
    ({"Kp": NAN}, r"'Kp' must be finite, got nan; give a finite number \(unit N\.s/m\)"),
    ({"Ki": NAN}, r"'Ki' must be finite"),
    ({"b0": INF}, r"'b0' must be finite"),
    ({"kp_ifc": NAN}, r"'kp_ifc' must be finite"),
    ({"ki_ifc": -INF}, r"'ki_ifc' must be finite"),
    ({"K_RRG_high": NAN}, r"'K_RRG_high' must be finite"),
    ({"Kp": -1.0}, r"'Kp' must be >= 0"),
    ({"kp_ifc": -0.5}, r"'kp_ifc' must be >= 0"),
    ({"tau_dF": -0.05}, r"'tau_dF' must be >= 0"),
    ({"F_max": 0.0}, r"'F_max' must be > 0"),
    ({"v_scale": 0.0}, r"'v_scale' must be > 0"),
    # wrong types
    ({"Ts": "0.01"}, r"'Ts' must be a real number, got '0\.01' of type str"),
    ({"M": None}, r"'M' must be a real number, got None"),
    ({"Kp": [1000.0]}, r"'Kp' must be a real number"),
    ({"b0": True}, r"'b0' must be a real number, got True of type bool"),
    ({"variable_impedance": 1}, r"'variable_impedance' must be a Boolean \(true/false\), "
                                r"got 1 of type int"),
    ({"internal_force_control": "yes"}, r"'internal_force_control' must be a Boolean"),
    # cross-field consistency
    ({"b_min": 30.0}, r"b_min <= b0 <= b_max.*widen the bounds"),
    ({"b_max": -30.0}, r"b_min <= b0 <= b_max"),
    ({"K_RRG_low": 50.0}, r"K_RRG_low \(50\.0\) must not exceed K_RRG_high \(40\.0\)"),
]


@pytest.mark.parametrize("values, match", CONTROLLER_BAD)
def test_bad_controller_parameters(values, match):
    with pytest.raises(ControllerParameterError, match=match):
        ControllerParams(**values)
    with pytest.raises(ControllerParameterError, match=match):
        ControllerParams.from_mapping(values)
    with pytest.raises(ControllerParameterError, match=match):
        ControllerParams().with_values(**values)


@pytest.mark.parametrize("values, match", [
    ({"Mass": 44.0}, r"unknown controller parameter\(s\) 'Mass'; known: Ts, M, "),
    ({"kp": 1.0, "ts": 0.01}, r"unknown controller parameter\(s\) 'kp', 'ts'; known: .*Kp"),
    ({"controller.b0": 1.0}, r"unknown controller parameter\(s\) 'controller\.b0'"),
])
def test_unknown_controller_keys(values, match):
    with pytest.raises(ControllerParameterError, match=match):
        ControllerParams.from_mapping(values)
    with pytest.raises(ControllerParameterError, match=match):
        ControllerParams().with_values(**values)


def test_good_controller_values_are_normalised():
    p = ControllerParams.from_mapping({"Kp": 800, "variable_impedance": True})
    assert p.Kp == 800.0 and isinstance(p.Kp, float)
    with pytest.raises(AttributeError):
        p.Kp = 1.0  # frozen definition


@pytest.mark.parametrize("v, F, match", [
    (NAN, 0.0, r"v_meas must be finite and within \+-[0-9e+]+, got nan"),
    (INF, 0.0, r"v_meas must be finite and within \+-[0-9e+]+, got inf"),
    (0.0, NAN, r"F_r_meas must be finite and within \+-[0-9e+]+, got nan"),
    (0.0, -INF, r"F_r_meas must be finite and within \+-[0-9e+]+, got -inf"),
])
def test_bad_controller_inputs(v, F, match):
    ctrl = HapticController()
    with pytest.raises(ControllerInputError, match=match):
        ctrl.step(v, F)
    assert ctrl.k == 0  # rejected before touching the run state


def test_bad_controller_state():
    ctrl = HapticController()
    state = ctrl.get_state()
    with pytest.raises(ControllerStateError, match="exactly the keys"):
        ctrl.set_state({k: v for k, v in state.items() if k != "F_pi"})
    with pytest.raises(ControllerStateError, match="exactly the keys"):
        ctrl.set_state({**state, "extra": 1})
    with pytest.raises(ControllerStateError, match="wrong vector sizes"):
        ctrl.set_state({**state, "x_post": [0.0, 0.0]})


# ---------------------------------------------------------------------------
# Plant parameters
# ---------------------------------------------------------------------------

PLANT_BAD = [
    ({"M": 0.0}, PlantParameterError, r"'M' must be > 0, got 0\.0"),
    ({"M": -1.0}, PlantParameterError, r"'M' must be > 0"),
    ({"M": NAN}, PlantParameterError, r"'M' must be finite"),
    ({"Kp_h": NAN}, PlantParameterError, r"'Kp_h' must be finite"),
    ({"Kd_h": INF}, PlantParameterError, r"'Kd_h' must be finite"),
    ({"Kp_h": -300.0}, PlantParameterError, r"'Kp_h' must be >= 0"),
    ({"F_h_max": 0.0}, PlantParameterError, r"'F_h_max' must be > 0"),
    ({"v_noise": -0.1}, PlantParameterError, r"'v_noise' must be >= 0"),
    ({"F_noise": NAN}, PlantParameterError, r"'F_noise' must be finite"),
    ({"act_tau": -0.03}, PlantParameterError, r"'act_tau' must be >= 0"),
    ({"act_delay": -0.02}, PlantParameterError, r"'act_delay' must be >= 0"),
    ({"human_delay": 2.0}, PlantParameterError, r"'human_delay' must be at most 1\.0 s"),
    ({"seed": -1}, PlantParameterError, r"'seed' must be an integer in \[0, 2\^31-1\], got -1"),
    ({"seed": 2 ** 31}, PlantParameterError, r"'seed' must be an integer in \[0, 2\^31-1\]"),
    ({"seed": 1.5}, PlantParameterError, r"'seed' must be an integer"),
    ({"seed": True}, PlantParameterError, r"'seed' must be an integer"),
    ({"seed": "7"}, PlantParameterError, r"'seed' must be an integer"),
    ({"M": "44"}, PlantParameterError, r"'M' must be a real number, got '44' of type str"),
    ({"Kd_h": False}, PlantParameterError, r"'Kd_h' must be a real number"),
    ({"scenario": 3}, PlantParameterError, r"'scenario' must be a string"),
    ({"scenario": "scenario9"}, ScenarioError,
     r"unknown scenario 'scenario9': not a shipped scenario \(scenario1, scenario2\)"),
]


@pytest.mark.parametrize("values, error, match", PLANT_BAD)
def test_bad_plant_parameters(values, error, match):
    with pytest.raises(error, match=match):
        PlantParams(**values)
    with pytest.raises(error, match=match):
        PlantParams.from_mapping(values)


@pytest.mark.parametrize("values, match", [
    ({"mass": 44.0}, r"unknown plant parameter\(s\) 'mass'; known: M, "),
    ({"Kp": 1.0}, r"unknown plant parameter\(s\) 'Kp'; known: .*Kp_h"),
])
def test_unknown_plant_keys(values, match):
    with pytest.raises(PlantParameterError, match=match):
        PlantParams.from_mapping(values)


def test_plant_integer_valued_float_seed_is_accepted():
    assert PlantParams(seed=3.0).seed == 3


@pytest.mark.parametrize("h, F, match", [
    (0.01, NAN, r"plant input F_r must be finite, got nan"),
    (0.01, INF, r"plant input F_r must be finite"),
    (0.0, 1.0, r"communication step must be finite and > 0, got 0\.0"),
    (-0.01, 1.0, r"communication step must be finite and > 0"),
    (NAN, 1.0, r"communication step must be finite and > 0"),
])
def test_bad_plant_inputs(h, F, match):
    plant = TableHumanPlant()
    before = plant.get_state()
    with pytest.raises(PlantInputError, match=match):
        plant.step(0.0, h, F)
    assert plant.get_state() == before  # rejected before touching the run state


def test_bad_plant_state():
    plant = TableHumanPlant()
    state = plant.get_state()
    with pytest.raises(PlantStateError, match="exactly the keys"):
        plant.set_state({k: v for k, v in state.items() if k != "rng"})


# ---------------------------------------------------------------------------
# Scenario files
# ---------------------------------------------------------------------------

SCENARIO_BAD = [
    # (file id, TOML text, message pattern naming the field)
    ("equal-times", 'name = "a"\nwaypoints = [[0, 0], [2, 1], [2, 2]]\n',
     r"waypoint times must increase strictly, by at least 0\.001 s; waypoint 2 has "
     r"t = 2\.0 after t = 2\.0; sort the waypoints or fix the times"),
    ("decreasing-times", 'name = "a"\nwaypoints = [[0, 0], [3, 1], [1, 2]]\n',
     r"waypoint times must increase strictly, by at least 0\.001 s; waypoint 2 has "
     r"t = 1\.0 after t = 3\.0"),
    ("too-close-times", 'name = "a"\nwaypoints = [[0, 0], [1, 1], [1.0000001, 2]]\n',
     r"by at least 0\.001 s; waypoint 2 has t = 1\.0000001 after t = 1\.0"),
    ("no-waypoints", 'name = "a"\nwaypoints = []\n',
     r"'waypoints' must be a non-empty list of \[t, x\] pairs, got \[\]"),
    ("missing-waypoints", 'name = "a"\nduration = 3\n',
     r"'waypoints' must be a non-empty list of \[t, x\] pairs, got None"),
    ("waypoints-string", 'name = "a"\nwaypoints = "0 0 1 1"\n', r"'waypoints' must be a non-empty"),
    ("waypoints-table", 'name = "a"\n[waypoints]\nt = 1\n', r"'waypoints' must be a non-empty"),
    ("position-string", 'name = "a"\nwaypoints = [[0, 0], [1, "x"]]\n',
     r"waypoint 1 position must be a number, got 'x'"),
    ("time-bool", 'name = "a"\nwaypoints = [[0, 0], [true, 1]]\n',
     r"waypoint 1 time must be a number, got True"),
    ("position-nan", 'name = "a"\nwaypoints = [[0, 0], [1, nan]]\n',
     r"waypoint 1 position must be finite, got nan"),
    ("time-inf", 'name = "a"\nwaypoints = [[0, 0], [inf, 1]]\n', r"waypoint 1 time must be finite"),
    ("triple", 'name = "a"\nwaypoints = [[0, 0, 0]]\n',
     r"waypoint 0 must be a pair \[t, x\], got \[0, 0, 0\]"),
    ("scalar-waypoint", 'name = "a"\nwaypoints = [0, 1]\n', r"waypoint 0 must be a pair \[t, x\]"),
    ("negative-start", 'name = "a"\nwaypoints = [[-1, 0], [1, 1]]\n',
     r"waypoint 0 time must be >= 0, got -1\.0"),
    ("far-away", 'name = "a"\nwaypoints = [[0, 0], [1, 5000]]\n',
     r"waypoint 1 position 5000\.0 m is beyond \+-1000 m"),
    ("name-number", 'name = 5\nwaypoints = [[0, 0], [1, 1]]\n',
     r"'name' must be a non-empty string, got 5"),
    ("name-missing", 'waypoints = [[0, 0], [1, 1]]\n', r"'name' must be a non-empty string"),
    ("name-blank", 'name = "  "\nwaypoints = [[0, 0], [1, 1]]\n', r"'name' must be a non-empty"),
    ("description-number", 'name = "a"\ndescription = 3\nwaypoints = [[0, 0], [1, 1]]\n',
     r"'description' must be a string"),
    ("duration-string", 'name = "a"\nduration = "long"\nwaypoints = [[0, 0], [1, 1]]\n',
     r"'duration' must be a number, got 'long'"),
    ("duration-zero", 'name = "a"\nduration = 0\nwaypoints = [[0, 0], [1, 1]]\n',
     r"duration must be in \(0, 86400\] s, got 0\.0; set 'duration'"),
    ("single-waypoint-at-0", 'name = "a"\nwaypoints = [[0, 0]]\n',
     r"duration must be in \(0, 86400\] s.*give a last waypoint at a later time"),
    ("unknown-key", 'name = "a"\nwaypoint = [[0, 0], [1, 1]]\n',
     r"unknown key\(s\) 'waypoint'; allowed: description, duration, name, waypoints"),
    ("unknown-keys", 'name = "a"\nwaypoints = [[0, 0], [1, 1]]\nspeed = 2\nmass = 3\n',
     r"unknown key\(s\) 'mass', 'speed'"),
    ("not-toml", 'name = "a"\nwaypoints = [[0, 0], [1, 1]\n', r"is not valid TOML"),
]


@pytest.mark.parametrize("file_id, text, match", SCENARIO_BAD, ids=[c[0] for c in SCENARIO_BAD])
def test_malformed_scenario_files(tmp_path, file_id, text, match):
    path = tmp_path / f"{file_id}.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)  # names the file
    # the plant parameter reaches the same error
    with pytest.raises(ScenarioError, match=match):
        PlantParams(scenario=str(path))


@pytest.mark.parametrize("spec, match", [
    ("[[0, 0], [1]]", r"waypoint 1 must be a pair \[t, x\], got \[1\]"),
    ("[[0, 0], [0, 1]]", r"waypoint times must increase strictly"),
    ("[]", r"'waypoints' must be a non-empty list"),
    ("[[0, 0], [1, 1]", r"inline scenario waypoints are not valid JSON"),
    ("   ", r"scenario must be a name, a path or inline waypoints"),
    ("no/such/file.toml", r"unknown scenario 'no/such/file\.toml': not a shipped scenario"),
])
def test_malformed_inline_scenarios(spec, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(spec)


def test_non_string_scenario_spec():
    with pytest.raises(ScenarioError, match="must be a name, a path or inline waypoints"):
        load_scenario(42)


def test_non_utf8_scenario_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\nwaypoints = [[0, 0], [1, 1]]\n'.encode("latin-1"))
    with pytest.raises(ScenarioError, match="is not UTF-8 text"):
        load_scenario(str(path))


@pytest.mark.parametrize("filename", ["walk.toml", "name.toml", "names_of_moves.toml"])
def test_valid_scenario_file_loads_whatever_its_name(tmp_path, filename):
    """A path is a path: a file whose name starts with 'name' is not TOML text."""
    path = tmp_path / filename
    path.write_text('name = "walk"\nwaypoints = [[0, 0], [2, 1.0], [3, 0.5]]\n')
    scn = load_scenario(str(path))
    assert scn.name == "walk" and scn.duration == 3.0
    assert scn.waypoints == ((0.0, 0.0), (2.0, 1.0), (3.0, 0.5))
    # relative paths too (the CLI takes them as typed)
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        assert load_scenario(filename).name == "walk"
    finally:
        os.chdir(cwd)


def test_observer_that_cannot_converge_is_a_parameter_error():
    """A noise ratio so extreme that the Riccati iteration stalls names R_v, R_w and the fix."""
    from controller_fmu.core import ControllerParameterError, HapticController

    with pytest.raises(ControllerParameterError,
                       match=r"observer gain for R_v=1000\.0, R_w=1e-09, Ts=0\.01: Riccati "
                             r"iteration did not converge .* raise R_w or lower R_v"):
        HapticController(ControllerParams(R_v=1e3, R_w=1e-9))
