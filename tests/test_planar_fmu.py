"""TableHumanPlant2D.fmu and HapticController2D.fmu: validation, the master, state, errors."""

import subprocess
import sys

import numpy as np
import pytest
from fmu_testing import OK, Instance

from orchestrator.engine.errors import ConfigError
from orchestrator.study.planar.inprocess import run_planar_in_process
from orchestrator.study.planar.system import SSD, SSP, planar_ssd, run_planar_fmu

SENSORS = ("theta_meas", "vr_e_meas", "vr_n_meas", "omega_meas", "F_r_e_meas", "F_r_n_meas",
           "tau_r_meas")
COMMANDS = ("F_r_x", "F_r_y", "tau_r")


def test_both_planar_fmus_pass_validate(planar_fmus):
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate",
                           planar_fmus["plant"], planar_fmus["controller"]],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 failed" in done.stdout


def test_the_shipped_planar_system_is_generated():
    assert SSD.read_text(encoding="utf-8") == planar_ssd()
    import zipfile
    with zipfile.ZipFile(SSP) as zf:
        assert zf.read("SystemStructure.ssd").decode("utf-8") == planar_ssd()


@pytest.mark.parametrize("scenario, strategy, seed", [("corridor", "classifier", 4),
                                                       ("lateral", "caster", 1),
                                                       ("slalom", "blend", 2),
                                                       ("random:3", "blend", 0),
                                                       ("corridor", "partner", 3),
                                                       ("turn180", "per-axis", 1)])
def test_the_master_runs_the_fmus_like_the_in_process_loop(planar_fmus, scenario, strategy,
                                                           seed):
    fmu = run_planar_fmu(scenario, strategy, seed, fmus=planar_fmus)
    ref = run_planar_in_process(scenario, strategy, seed)
    assert len(fmu) == len(ref)
    for column in ref.columns:
        assert np.array_equal(fmu[column].to_numpy(), ref[column].to_numpy()), column


def _pair(fmus, scenario="rotate", strategy="classifier", seed=2):
    plant = Instance(fmus["plant"], "plant2d")
    ctrl = Instance(fmus["controller"], "controller2d")
    assert plant.initialize(scenario=scenario, seed=seed) == OK, plant.errors()
    assert ctrl.initialize(strategy=strategy, variable_impedance=True) == OK, ctrl.errors()
    return plant, ctrl


def _loop(plant, ctrl, n, k0=0, h=0.01):
    p_vr = [plant.variables[n].valueReference for n in plant.outputs]
    c_vr = [ctrl.variables[n].valueReference for n in ctrl.outputs]
    s_out = [plant.outputs.index(n) for n in SENSORS]
    s_in = [ctrl.variables[n].valueReference for n in SENSORS]
    c_out = [ctrl.outputs.index(n) for n in COMMANDS]
    c_in = [plant.variables[n].valueReference for n in COMMANDS]
    rows = []
    for k in range(k0, k0 + n):
        out = plant.fmu.getReal(p_vr)
        ctrl.fmu.setReal(s_in, [out[i] for i in s_out])
        ctrl.fmu.doStep(k * h, h)
        cmd = ctrl.fmu.getReal(c_vr)
        plant.fmu.setReal(c_in, [cmd[i] for i in c_out])
        plant.fmu.doStep(k * h, h)
        rows.append(plant.fmu.getReal(p_vr) + cmd)
    return np.array(rows)


@pytest.mark.parametrize("scenario, strategy", [("rotate", "classifier"), ("pivot", "partner")])
def test_state_rollback_is_bit_identical(planar_fmus, scenario, strategy):
    # the partner's state includes its wrist observer and the pivot share's low-passes
    plant, ctrl = _pair(planar_fmus, scenario, strategy)
    try:
        _loop(plant, ctrl, 250)
        states = [plant.fmu.getFMUstate(), ctrl.fmu.getFMUstate()]
        first = _loop(plant, ctrl, 150, k0=250)
        for _ in range(2):  # a state restores more than once
            plant.fmu.setFMUstate(states[0])
            ctrl.fmu.setFMUstate(states[1])
            assert np.array_equal(_loop(plant, ctrl, 150, k0=250), first)
        blobs = [f.fmu.serializeFMUstate(s) for f, s in zip((plant, ctrl), states, strict=True)]
        plant.fmu.setFMUstate(plant.fmu.deSerializeFMUstate(blobs[0]))
        ctrl.fmu.setFMUstate(ctrl.fmu.deSerializeFMUstate(blobs[1]))
        assert np.array_equal(_loop(plant, ctrl, 150, k0=250), first)
        assert plant.errors() == [] and ctrl.errors() == []
    finally:
        plant.free()
        ctrl.free()


def test_bad_strategy_and_scenario_are_refused_with_their_names(planar_fmus):
    ctrl = Instance(planar_fmus["controller"], "controller2d")
    plant = Instance(planar_fmus["plant"], "plant2d")
    try:
        ctrl.initialize(strategy="magic")
        assert ctrl.step(0.0, 0.01) != OK
        assert any("strategy' must be one of per-axis, caster, classifier" in e
                   for e in ctrl.errors())
        plant.initialize(scenario="[[0, 0, 0, 0], [1, 1]]")
        assert plant.step(0.0, 0.01) != OK
        assert any("waypoint 1 must have 4 numbers" in e for e in plant.errors())
    finally:
        ctrl.free()
        plant.free()
    with pytest.raises(ConfigError, match="unknown planar strategy"):
        run_planar_fmu("lateral", "magic", 0, fmus=planar_fmus)
