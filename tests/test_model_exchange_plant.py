"""Must-show: TableHumanPlantNative.fmu as a Model Exchange FMU (plant_fmu/native/
fmi2_plant_me.c) is the co-simulation plant sampled every Ts, integrated by a host.

Checked against the Python plant (plant_fmu/core, an independent implementation of the
same equations), against the same FMU as co-simulation in the closed loop of our
master, and under fmpy.simulate_fmu(fmi_type="ModelExchange"). RK4 integrates the
table's motion (a parabola between samples) exactly, so with it the agreement is to
rounding; CVode's agrees within its tolerance and converges as that tightens.
"""

import ctypes
import math

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

from orchestrator.engine.errors import FMUError
from orchestrator.engine.fmu import FMUInstance, FMUModel
from orchestrator.engine.master import Master
from orchestrator.engine.model_exchange import MEInstance
from orchestrator.engine.preflight import preflight
from orchestrator.engine.simulate import bind_parameters, experiment_times, load_system
from orchestrator.study.data import __file__ as data_init
from plant_fmu.core import PlantOutputs, PlantParams, TableHumanPlant

OUTPUTS = list(PlantOutputs._fields)
TS = 0.01  # the plant's default sample period, the master's default step
SSP = f"{data_init.rsplit('/', 1)[0]}/table_transport.ssp"


def command(k):
    """A robot force command with jumps and a slow part (N)."""
    return 40.0 * math.sin(0.02 * k) + (15.0 if (k // 7) % 2 else -15.0)


def start(fmu, params, solver="RK4", options=None, step=TS, t0=0.0):
    inst = MEInstance(FMUModel.load(fmu), "plant", solver=solver,
                      options=options if options is not None else {"rk4_step": step},
                      step=step)
    inst.instantiate()
    inst.set_values(params)
    inst.setup(t0)
    inst.enter_initialization()
    inst.exit_initialization()
    return inst


def outputs(inst):
    vrs = [inst.model.variables[n].valueReference for n in OUTPUTS]
    return np.array(inst.fmu.getReal(vrs))


def run_me(inst, n, step, inputs, t0=0.0):
    """Outputs after each of n steps of ``step`` with input ``inputs[k]`` over step k."""
    rows = []
    for k in range(n):
        inst.set_values({"F_r": inputs[k]})
        inst.do_step(t0 + k * step, step)
        rows.append(outputs(inst))
    return np.array(rows)


def python_plant(params, n, inputs, t0=0.0, h=TS):
    plant = TableHumanPlant(PlantParams(**params))
    plant.reset(t0)
    return np.array([plant.step(t0 + k * h, h, inputs[k]) for k in range(n)])


CASES = [
    ({"scenario": "scenario1", "seed": 0}, 0.0),
    # no delays: the command at t is used over [t, t + Ts], so the sample taken when the
    # integrator reached t must be taken again with the input the host sets at t
    ({"scenario": "scenario2", "seed": 7, "act_delay": 0.0, "human_delay": 0.0,
      "act_tau": 0.0}, 0.0),
    ({"scenario": "[[0.2, -0.3], [3.3, 2.0], [5, 1e0]]", "seed": 123, "act_delay": 0.013,
      "human_delay": 0.37, "M": 12.5}, 0.25),
]


@pytest.mark.parametrize(("params", "t0"), CASES)
def test_sampled_every_step_it_equals_the_python_plant(native_plant_fmu, params, t0):
    n = 500
    inputs = [command(k) for k in range(n)]
    inst = start(native_plant_fmu, params, t0=t0)
    try:
        ours = run_me(inst, n, TS, inputs, t0)
    finally:
        inst.close()
    reference = python_plant(params, n, inputs, t0)
    gap = np.abs(ours - reference).max(axis=0)
    print(f"\nME (RK4) vs the Python plant, {params['scenario'][:10]}: max gap per output "
          + ", ".join(f"{o} {g:.2g}" for o, g in zip(OUTPUTS, gap, strict=True)))
    assert gap.max() <= 1e-9


@pytest.mark.parametrize("ratio", [2, 3])
def test_a_step_of_several_sample_periods_samples_inside_it(native_plant_fmu, ratio):
    """h = ratio Ts: time events sample the held input inside each step."""
    params = {"scenario": "scenario2", "seed": 3, "act_delay": 0.013}
    n = 200
    inputs = [command(k) for k in range(n)]
    inst = start(native_plant_fmu, params, step=ratio * TS, options={"rk4_step": TS})
    try:
        ours = run_me(inst, n, ratio * TS, inputs)
    finally:
        inst.close()
    held = [u for u in inputs for _ in range(ratio)]  # the Python plant steps every Ts
    reference = python_plant(params, n * ratio, held)[ratio - 1::ratio]
    assert np.abs(ours - reference).max() <= 1e-9


def test_a_step_shorter_than_the_sample_period_sees_the_input_at_the_samples(
        native_plant_fmu):
    """h = Ts / 2: the inputs set between samples do not reach the actuator."""
    params = {"scenario": "scenario1", "seed": 5, "act_delay": 0.0}
    n = 300
    inputs = [command(k) for k in range(n)]
    inst = start(native_plant_fmu, params, step=TS / 2, options={"rk4_step": TS / 2})
    try:
        ours = run_me(inst, n, TS / 2, inputs)
    finally:
        inst.close()
    reference = python_plant(params, n // 2, inputs[::2])
    assert np.abs(ours[1::2] - reference).max() <= 1e-9  # at the sample points
    forces = [OUTPUTS.index(o) for o in ("F_h", "F_r_meas", "F_r_act")]
    # half-way, the forces are still the last sample's
    np.testing.assert_array_equal(ours[2::2, forces], ours[1:-1:2, forces])


def test_cvode_agrees_within_its_tolerance_and_converges(native_plant_fmu):
    params = {"scenario": "scenario1", "seed": 2}
    n = 800
    inputs = [command(k) for k in range(n)]
    reference = python_plant(params, n, inputs)
    states = [OUTPUTS.index("x"), OUTPUTS.index("v")]
    gaps = {}
    for rtol in (1e-6, 1e-8, 1e-10):
        inst = start(native_plant_fmu, params, solver="CVode", options={"rtol": rtol})
        try:
            ours = run_me(inst, n, TS, inputs)
        finally:
            inst.close()
        gaps[rtol] = np.abs(ours[:, states] - reference[:, states]).max()
        scale = 1.0 + np.abs(reference[:, states]).max()
        # the global error is at most the sum of the local errors of the n restarts
        assert gaps[rtol] <= n * rtol * scale, (rtol, gaps[rtol])
        forces = [OUTPUTS.index(o) for o in ("F_r_act", "F_r_meas")]
        assert np.abs(ours[:, forces] - reference[:, forces]).max() <= 1e-9  # discrete
    print("\nME (CVode) vs the Python plant, max |x, v gap|: "
          + ", ".join(f"rtol {r:g}: {g:.2g}" for r, g in gaps.items()))
    assert gaps[1e-8] <= gaps[1e-6] / 10 and gaps[1e-10] <= gaps[1e-8] / 10


# -- in the closed loop of our master -------------------------------------------------

def closed_loop(fmus, interfaces=None, solver="RK4", options=None, algorithm="gauss-seidel",
                controller="VIC+IFC", scenario="scenario2", seed=3):
    sys_ = load_system(SSP, fmus)
    user = bind_parameters(sys_, {"plant.seed": seed, "plant.scenario": scenario,
                                  "controller.variable_impedance": "VIC" in controller,
                                  "controller.internal_force_control": "IFC" in controller})
    h, t0, t1 = experiment_times(sys_)
    report = preflight(sys_, step=h, start=t0, stop=t1, algorithm=algorithm,
                       user_parameters=user, interfaces=interfaces, solver=solver)
    report.raise_for_errors()
    master = Master(sys_, report.models, report.start_values, algorithm=algorithm, step=h,
                    start=t0, stop=t1, order=report.order, interfaces=interfaces,
                    solver=solver, solver_options=options)
    result = master.run()
    assert result.error is None, result.error
    return result.recorder.frame(), report


@pytest.mark.parametrize(("controller", "scenario", "algorithm", "native_controller"), [
    ("VIC+IFC", "scenario2", "gauss-seidel", True),
    ("SIC", "scenario1", "jacobi", True),
    ("VIC", "scenario1", "gauss-seidel", False),
])
def test_swapped_into_the_closed_loop_it_equals_the_co_simulation_plant(
        built_fmus, native_plant_fmu, native_controller_fmu, controller, scenario, algorithm,
        native_controller):
    fmus = {"plant": native_plant_fmu,
            "controller": native_controller_fmu if native_controller else built_fmus[
                "controller"]}
    cs, report_cs = closed_loop(fmus, algorithm=algorithm, controller=controller,
                                scenario=scenario)
    me, report_me = closed_loop(fmus, {"plant": "ModelExchange"}, "RK4", {"rk4_step": TS},
                                algorithm, controller, scenario)
    assert report_cs.interfaces["plant"] == "CoSimulation"
    assert report_me.interfaces == {"controller": "CoSimulation", "plant": "ModelExchange"}
    detail = next(c.detail for c in report_me.checks
                  if c.check == "interface" and c.item == "plant")
    assert detail.startswith("ModelExchange") and "RK4" in detail
    assert list(me.columns) == list(cs.columns)
    gap = float(np.abs(me.to_numpy() - cs.to_numpy()).max())
    print(f"\nclosed loop {controller} {scenario} {algorithm}: plant as ME (RK4) vs as CS, "
          f"max gap {gap:.2g} over {len(cs)} rows x {len(cs.columns)} columns")
    assert gap <= 1e-9


def test_in_the_closed_loop_with_cvode(built_fmus, native_plant_fmu, native_controller_fmu):
    fmus = {"plant": native_plant_fmu, "controller": native_controller_fmu}
    cs, _ = closed_loop(fmus)
    gaps = []
    for rtol in (1e-6, 1e-8, 1e-10):
        me, _ = closed_loop(fmus, {"plant": "me"}, "CVode", {"rtol": rtol})
        gaps.append(float(np.abs(me["plant.x"] - cs["plant.x"]).max()))
        switched = int((me["controller.K_RRG"] != cs["controller.K_RRG"]).sum())
        print(f"\nclosed loop, plant as ME (CVode rtol {rtol:g}) vs CS: max |x gap| "
              f"{gaps[-1]:.2g} m; K_RRG differs in {switched} of {len(cs)} rows")
        assert gaps[-1] <= len(cs) * rtol * (1.0 + cs["plant.x"].abs().max())
    assert gaps[1] <= gaps[0] / 10 and gaps[2] <= gaps[1] / 10


# -- another host: fmpy ----------------------------------------------------------------

def test_fmpy_simulates_it_as_model_exchange(native_plant_fmu):
    n, params = 300, {"scenario": "scenario1", "seed": 4}
    inputs = [command(k) for k in range(n)]
    grid = np.round(np.arange(n + 1) * TS, 12)
    values = inputs + [inputs[-1]]
    # each value held over [t_k, t_k+1): a repeated time stamp is a jump, an input event
    signal = np.array(list(zip(np.repeat(grid, 2)[1:], np.repeat(values, 2)[:-1],
                               strict=True)), dtype=[("time", float), ("F_r", float)])
    res = fmpy.simulate_fmu(native_plant_fmu, fmi_type="ModelExchange", stop_time=n * TS,
                            output_interval=TS, input=signal, output=OUTPUTS,
                            relative_tolerance=1e-9, start_values=params)
    reference = python_plant(params, n, inputs)
    rows = [np.nonzero(np.isclose(res["time"], t, rtol=0, atol=1e-9))[0] for t in grid[1:]]
    first = np.array([[res[o][r[0]] for o in OUTPUTS] for r in rows])
    last = np.array([[res[o][r[-1]] for o in OUTPUTS] for r in rows])
    i = {o: OUTPUTS.index(o) for o in OUTPUTS}
    # fmpy records before and after each sample event: the sampled outputs hold in between
    sampled = [i["F_h"], i["F_r_act"], i["F_r_meas"]]
    np.testing.assert_array_equal(first[1:, sampled], last[:-1, sampled])
    assert np.abs(last[:, [i["F_r_act"], i["F_r_meas"]]]
                  - reference[:, [i["F_r_act"], i["F_r_meas"]]]).max() <= 1e-9
    assert np.abs(last[:, [i["x"], i["v"]]] - reference[:, [i["x"], i["v"]]]).max() <= 1e-5


# -- the FMU ------------------------------------------------------------------------------

def test_it_describes_both_interfaces(native_plant_fmu):
    md = read_model_description(native_plant_fmu)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier
    assert md.numberOfContinuousStates == 2 and md.numberOfEventIndicators == 0
    assert [(d.variable.name, d.variable.derivative.name) for d in md.derivatives] == [
        ("der(x)", "x"), ("der(v)", "v")]
    ts = next(v for v in md.modelVariables if v.name == "Ts")
    assert (ts.causality, ts.variability, ts.unit, float(ts.start)) == (
        "parameter", "fixed", "s", TS)


def test_state_get_set_and_serialise_reintegrate_bit_identically(native_plant_fmu):
    n, params = 300, {"scenario": "scenario2", "seed": 9, "act_delay": 0.0}
    inputs = [command(k) for k in range(n)]
    inst = start(native_plant_fmu, params)
    try:
        run_me(inst, 100, TS, inputs)
        state = inst.fmu.getFMUstate()
        blob = inst.fmu.serializeFMUstate(state)
        first = run_me(inst, 200, TS, inputs[100:], t0=100 * TS)
        inst.fmu.setFMUstate(state)
        again = run_me(inst, 200, TS, inputs[100:], t0=100 * TS)
        inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
        third = run_me(inst, 200, TS, inputs[100:], t0=100 * TS)
    finally:
        inst.close()
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(third, first)


def test_misuse_is_refused_with_a_message(native_plant_fmu):
    inst = start(native_plant_fmu, {"seed": 1})
    try:
        do_step = inst.fmu.dll.fmi2DoStep
        do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        do_step.restype = ctypes.c_int
        assert do_step(inst.component, 0.0, TS, 1) == 3  # fmi2Error
        assert inst.last_message() == ("plant: fmi2DoStep called on a Model Exchange instance; "
                                       "integrate it, or instantiate it as fmi2CoSimulation")
        inst.set_values({"F_r": float("nan")})
        with pytest.raises(FMUError, match="fmi2NewDiscreteStates.*plant input 'F_r' must be "
                                           "finite, got nan"):
            inst.do_step(0.0, TS)
    finally:
        inst.close()
    with pytest.raises(FMUError, match="plant parameter 'Ts' must be finite and > 0, got 0.0"):
        start(native_plant_fmu, {"Ts": 0.0})
    cs = FMUInstance(FMUModel.load(native_plant_fmu), "cs")  # a co-simulation instance
    cs.instantiate()
    try:
        set_time = cs.fmu.dll.fmi2SetTime
        set_time.argtypes, set_time.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
        assert set_time(cs.component, 0.5) == 3  # fmi2Error
        assert cs.last_message() == ("plant: fmi2SetTime needs a Model Exchange instance (this "
                                     "one is fmi2CoSimulation)")
    finally:
        cs.close()


def test_info_names_the_interfaces(tmp_path, built_fmus, native_plant_fmu):
    from orchestrator.engine.info import describe, format_info
    from orchestrator.engine.ssp import read_system, write_ssd

    me = describe(native_plant_fmu)["interfaces"]["ModelExchange"]
    assert (me["continuousStates"], me["eventIndicators"]) == (2, 0)
    ssd = tmp_path / "native.ssd"
    write_ssd(read_system(SSP, resolve=False), ssd, sources={
        "plant": native_plant_fmu, "controller": built_fmus["controller"]})
    text = format_info(describe(ssd))
    assert "interface (default)" in text
    plant_row = next(line for line in text.splitlines() if line.strip().startswith("plant "))
    assert plant_row.endswith("CoSimulation (also offers ModelExchange)")


def test_the_cli_runs_it_as_model_exchange(tmp_path, native_plant_fmu, native_controller_fmu):
    import json

    import pandas as pd

    from orchestrator.cli import main

    common = ["run", "--scenario", "scenario2", "--controller", "VIC+IFC", "--seed", "3",
              "--fmu", f"plant={native_plant_fmu}", "--fmu",
              f"controller={native_controller_fmu}"]
    assert main([*common, "--out", str(tmp_path / "cs")]) == 0
    assert main([*common, "--interface", "plant=ME", "--solver", "RK4", "--solver-option",
                 f"rk4_step={TS}", "--out", str(tmp_path / "me")]) == 0
    cs, me = (pd.read_csv(tmp_path / d / "timeseries.csv") for d in ("cs", "me"))
    assert list(me.columns) == list(cs.columns)
    assert np.abs(me.to_numpy() - cs.to_numpy()).max() <= 1e-9
    record = json.loads((tmp_path / "me" / "run.json").read_text())
    assert record["config"]["integration"] == {
        "interfaces": {"plant": "ModelExchange", "controller": "CoSimulation"},
        "solver": "RK4", "solver_options": {"rk4_step": TS}}
    metrics = {d: pd.read_csv(tmp_path / d / "metrics.csv") for d in ("cs", "me")}
    assert metrics["me"]["run_id"][0] != metrics["cs"]["run_id"][0]


def test_an_ssd_chooses_the_interface_with_its_implementation_attribute(
        tmp_path, built_fmus, native_plant_fmu, native_controller_fmu, capsys):
    """SSP 1.0's ssd:Component/@implementation: ModelExchange must be used; the CLI's
    --interface goes over it; an FMU without that interface is an error."""
    import pandas as pd

    from orchestrator.cli import main
    from orchestrator.engine.errors import SystemDescriptionError
    from orchestrator.engine.ssp import read_system, write_ssd
    from orchestrator.engine.validate.system import schema_problems

    system = read_system(SSP, resolve=False)
    system.components["plant"].implementation = "ModelExchange"
    ssd = tmp_path / "me.ssd"
    write_ssd(system, ssd, sources={"plant": native_plant_fmu,
                                    "controller": native_controller_fmu})
    assert 'implementation="ModelExchange"' in ssd.read_text()
    assert schema_problems(ssd.read_bytes(), str(ssd)) == []
    assert read_system(ssd).components["plant"].implementation == "ModelExchange"
    assert main(["simulate", str(ssd), "--check"]) == 0
    assert "ModelExchange (TableHumanPlantNative" in capsys.readouterr().out
    flags = ["--solver", "RK4", "--solver-option", f"rk4_step={TS}"]
    assert main(["simulate", str(ssd), *flags, "--out", str(tmp_path / "me")]) == 0
    assert main(["simulate", str(ssd), "--interface", "plant=CS", "--out",
                 str(tmp_path / "cs")]) == 0
    me, cs = (pd.read_csv(tmp_path / d / "timeseries.csv") for d in ("me", "cs"))
    # the Model Exchange plant's events (its samples inside a step) are rows of their own,
    # two per event, between the communication points; at the points ME equals CS
    events = json_config(tmp_path / "me")["events"]
    points = me[me["time"].isin(cs["time"])].drop_duplicates("time", keep="last")
    assert len(points) == len(cs) and len(me) <= len(cs) + 2 * events
    assert events > 0 and len(me) > len(cs)
    assert np.abs(points.to_numpy() - cs.to_numpy()).max() <= 1e-9
    # --no-events: the communication points only, those of the run with event rows
    assert main(["simulate", str(ssd), *flags, "--no-events", "--out",
                 str(tmp_path / "me_points")]) == 0
    plain = pd.read_csv(tmp_path / "me_points" / "timeseries.csv")
    assert np.abs(plain.to_numpy() - cs.to_numpy()).max() <= 1e-9
    pd.testing.assert_frame_equal(plain, points.reset_index(drop=True), check_exact=True)
    assert json_config(tmp_path / "cs")["integration"]["interfaces"]["plant"] == "CoSimulation"

    system.components["controller"].implementation = "ModelExchange"  # CS only
    bad = tmp_path / "bad.ssd"
    write_ssd(system, bad, sources={"plant": native_plant_fmu,
                                    "controller": built_fmus["controller"]})
    assert main(["simulate", str(bad), "--check"]) == 2
    assert ("controller: interface: component 'controller' (HapticController.fmu): the FMU "
            "has no ModelExchange interface; it offers CoSimulation") in capsys.readouterr().err
    bad.write_text(bad.read_text().replace('implementation="ModelExchange"',
                                           'implementation="Both"'))
    with pytest.raises(SystemDescriptionError, match="implementation 'Both' is not one of "
                                                     "any, CoSimulation, ModelExchange"):
        read_system(bad)


def json_config(out):
    import json

    return json.loads((out / "run.json").read_text())["config"]
