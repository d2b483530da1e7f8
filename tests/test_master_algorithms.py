"""Master algorithms: Gauss-Seidel and Jacobi against closed forms and against the cores,
the Gauss-Seidel order rules, initialisation to a fixed point, drift-free time, recording."""

import master_fmus as mf
import numpy as np
import pandas as pd
import pytest

import orchestrator
from orchestrator import ConfigError
from orchestrator.engine.fmu import FMUModel
from orchestrator.engine.order import gauss_seidel_order
from orchestrator.engine.ssp import read_system
from orchestrator.study.controllers import CONTROLLERS
from orchestrator.study.data import SSP as DEFAULT_SYSTEM
from orchestrator.study.inprocess import COLUMNS, build_cores


def gain_ft():
    return mf.variant(mf.gain_fmu(), "gain_ft", edit_xml=lambda x: mf.set_dependencies(
        x, {"y": ["u"]}))


def integrator_state():
    return mf.variant(mf.integrator_fmu(), "integrator_state",
                      edit_xml=lambda x: mf.set_dependencies(x, {"x": []}))


def loop_system(tmp_path, h=0.1, stop=2.0, k=-1.5, x0=1.0):
    """a (gain, y = k u, feedthrough) -> b (integrator, x' = u) -> a."""
    return mf.write_ssd(tmp_path, components={"a": gain_ft(), "b": integrator_state()},
                        connections=[("a.y", "b.u"), ("b.x", "a.u")],
                        bindings={"a": {"k": ("Real", k)}, "b": {"x0": ("Real", x0)}},
                        stop=stop, step=h)


# -- closed forms ---------------------------------------------------------------------------

def test_gauss_seidel_and_jacobi_on_a_linear_loop(tmp_path):
    h, k, x0, n = 0.1, -1.5, 1.0, 20
    ssd = loop_system(tmp_path, h=h, stop=n * h, k=k, x0=x0)
    gs = orchestrator.run(system=ssd).timeseries
    jac = orchestrator.run(system=ssd, algorithm="jacobi").timeseries
    steps = np.arange(n + 1)
    # Gauss-Seidel, order a, b: b integrates this step's a.y = k x_k -> x_k = x0 (1 + k h)^k
    np.testing.assert_allclose(gs["b.x"], x0 * (1 + k * h) ** steps, rtol=0, atol=1e-12)
    # Jacobi: b integrates a.y from t_k, which a computed from x_k-1. At t0, a.y = k * 0:
    # a computed it at fmi2ExitInitializationMode from the u it had, b.x before b's own exit
    # (0; x0 is set there), the same as libcosim's initialisation
    assert jac["a.y"].iloc[0] == 0.0
    x = [x0, x0]
    for _ in range(n - 1):
        x.append(x[-1] + h * k * x[-2])
    np.testing.assert_allclose(jac["b.x"], x, rtol=0, atol=1e-12)
    # the row at t_k+1 holds a.y computed in the step from t_k: k x_k
    np.testing.assert_allclose(gs["a.y"].iloc[1:], k * gs["b.x"].iloc[:-1], rtol=0, atol=1e-12)


def test_jacobi_over_our_fmus_is_the_one_step_delayed_loop(built_fmus):
    """Jacobi = the in-process loop with the plant driven by the previous sample's command."""
    for controller in CONTROLLERS:
        res = orchestrator.run("scenario1", controller, seed=4, fmus=built_fmus,
                               algorithm="jacobi").timeseries
        plant, ctrl = build_cores("scenario1", controller, 4)
        h = ctrl.params.Ts
        rows = [(0.0, *plant.outputs, *ctrl.last)]
        for k in range(len(res) - 1):
            command = ctrl.last.F_r_cmd  # the controller's output at t_k: the sample of t_k-1
            c_out = ctrl.step(plant.outputs.v_meas, plant.outputs.F_r_meas)
            plant.step(k * h, h, command)
            rows.append(((k + 1) * h, *plant.outputs, *c_out))
        ref = pd.DataFrame(rows, columns=COLUMNS)
        np.testing.assert_allclose(res.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-9)


def test_time_is_drift_free(tmp_path):
    h, n, t0 = 0.1, 1000, 0.3
    ssd = mf.write_ssd(tmp_path, components={"b": integrator_state()}, connections=[],
                       bindings={"b": {"u": ("Real", 1.0)}}, stop=t0 + n * h, step=h)
    df = orchestrator.run(system=ssd, start_time=t0).timeseries
    assert len(df) == n + 1
    assert np.array_equal(df["time"].to_numpy(), t0 + np.arange(n + 1) * h)
    summed = t0
    for _ in range(n):
        summed += h
    assert summed != df["time"].iloc[-1]  # what accumulating the step would have given


# -- initialisation ----------------------------------------------------------------------

def test_initialisation_propagates_to_a_fixed_point(tmp_path):
    live = mf.live_gain_fmu()
    ssd = mf.write_ssd(tmp_path, components={"a": live, "b": live, "c": live},
                       connections=[("a.y", "b.u"), ("b.y", "c.u")],
                       bindings={"a": {"u": ("Real", 1.5)}}, stop=0.2, step=0.1)
    res = orchestrator.run(system=ssd)
    row0 = res.timeseries.iloc[0]
    assert (row0["a.y"], row0["b.y"], row0["c.y"]) == (3.0, 6.0, 12.0)
    # rounds: a.y known; -> b.y; -> c.y; one more to see nothing change
    assert res.config["init_rounds"] == 4


# -- Gauss-Seidel order -------------------------------------------------------------------

def order_of(tmp_path, components, connections):
    system = read_system(mf.write_ssd(tmp_path, components=components, connections=connections))
    models = {n: FMUModel.load(c.path) for n, c in system.components.items()}
    return gauss_seidel_order(system, models)


def test_order_rules(tmp_path):
    # feedthrough output: producer first, whatever the SSD order
    assert order_of(tmp_path, {"b": integrator_state(), "a": gain_ft()},
                    [("a.y", "b.u")]) == ["a", "b"]
    # continuous state output: the consumer samples it at t_k, so it goes first
    assert order_of(tmp_path, {"b": integrator_state(), "a": gain_ft()},
                    [("b.x", "a.u")]) == ["a", "b"]
    # undeclared dependencies: producer first
    assert order_of(tmp_path, {"b": mf.integrator_fmu(), "a": mf.gain_fmu()},
                    [("b.x", "a.u")]) == ["b", "a"]


def test_order_of_our_system_comes_from_the_fmus(built_fmus):
    system = read_system(DEFAULT_SYSTEM, resolve=False)
    for name, path in built_fmus.items():
        system.replace_fmu(name, path)
    models = {n: FMUModel.load(c.path) for n, c in system.components.items()}
    # F_r_cmd is discrete (held over the step that computed it), the plant's outputs are
    # continuous states without feedthrough: both rules put the controller first
    assert models["controller"].variable("F_r_cmd").variability == "discrete"
    assert models["plant"].feedthrough("v_meas") == []
    assert gauss_seidel_order(system, models) == ["controller", "plant"]
    system.connections.reverse()
    assert gauss_seidel_order(system, models) == ["controller", "plant"]


def test_order_override_changes_the_coupling(tmp_path, built_fmus):
    ours = orchestrator.run("scenario1", "SIC", 1, fmus=built_fmus).timeseries
    swapped = orchestrator.run("scenario1", "SIC", 1, fmus=built_fmus,
                               order=["plant", "controller"]).timeseries
    jacobi = orchestrator.run("scenario1", "SIC", 1, fmus=built_fmus,
                              algorithm="jacobi").timeseries
    # plant first: the plant gets the previous sample's command (as in Jacobi) and the
    # controller samples the plant at t_k+1 (unlike Jacobi): a third coupling
    assert np.abs(ours.to_numpy() - swapped.to_numpy()).max() > 1e-3
    assert np.abs(jacobi.to_numpy() - swapped.to_numpy()).max() > 1e-3


# -- recording -------------------------------------------------------------------------------

def test_record_selection_and_units(tmp_path, built_fmus):
    res = orchestrator.run("scenario1", "VIC", 0, fmus=built_fmus,
                           record=["plant.x", "controller.b", "plant.v"])
    # what the metrics need is recorded too, after what was asked for
    assert list(res.timeseries.columns) == ["time", "plant.x", "controller.b", "plant.v",
                                            "plant.x_des", "plant.F_h", "plant.F_r_act"]
    assert res.units == {"time": "s", "plant.x": "m", "controller.b": "N.s/m", "plant.v": "m/s",
                         "plant.x_des": "m", "plant.F_h": "N", "plant.F_r_act": "N"}
    full = orchestrator.run("scenario1", "VIC", 0, fmus=built_fmus)
    assert res.metrics == full.metrics
    with pytest.raises(ConfigError, match=r"cannot record 'plant\.nope': no such variable"):
        orchestrator.run("scenario1", "VIC", 0, fmus=built_fmus, record=["plant.nope"])
    with pytest.raises(ConfigError, match=r"cannot record 'plant\.scenario': only numeric"):
        orchestrator.run("scenario1", "VIC", 0, fmus=built_fmus, record=["plant.scenario"])


def test_written_files_round_trip(tmp_path, built_fmus):
    res = orchestrator.run("scenario2", "VIC+IFC", 3, {"controller.b0": 22}, fmus=built_fmus,
                           out=tmp_path, parquet=True)  # Parquet is opt-in
    csv = pd.read_csv(tmp_path / "timeseries.csv")
    assert list(csv.columns) == COLUMNS
    assert np.array_equal(csv.to_numpy(), res.timeseries.to_numpy())  # full precision
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(tmp_path / "timeseries.parquet")
    assert table.schema.field("plant.F_h").metadata == {b"unit": b"N"}
    assert np.array_equal(table.to_pandas().to_numpy(), res.timeseries.to_numpy())
    metrics = pd.read_csv(tmp_path / "metrics.csv")
    assert list(metrics.columns) == ["run_id", "scenario", "controller", "seed", "ISE", "ITSE",
                                     "F_r_avg", "F_h_avg", "F_int_avg", "E_r", "E_h",
                                     "efficiency", "relative_effort", "F_int_avg_241", "status",
                                     "controller.b0"]
    row = metrics.iloc[0]
    assert (row["scenario"], row["controller"], row["seed"], row["status"],
            row["controller.b0"]) == ("scenario2", "VIC+IFC", 3, "ok", 22)
    assert row["efficiency"] == pytest.approx(res.metrics["efficiency"], rel=1e-15)


def test_instance_factory_hook(tmp_path):
    from orchestrator.engine.fmu import FMUInstance
    from orchestrator.engine.master import Master
    from orchestrator.engine.preflight import preflight

    made = []

    def factory(model, name, logging_on=True):
        made.append(name)
        return FMUInstance(model, name, logging_on=logging_on)

    system = read_system(loop_system(tmp_path))
    report = preflight(system, step=0.1, stop=2.0)
    result = Master(system, report.models, report.start_values, step=0.1, stop=2.0,
                    order=report.order, instance_factory=factory).run()
    assert result.complete and made == ["a", "b"]

