"""Batch spec parsing, run expansion, run_id and the metric store (no simulations)."""

import csv
import os

import pandas as pd
import pytest

from controller_fmu.core import ControllerParams
from orchestrator.engine.errors import ConfigError
from orchestrator.study.batch import (
    BatchSpec,
    BatchSpecError,
    MetricStore,
    load_spec,
    resolve_spec_path,
    summarize,
)
from orchestrator.study.record import BASE_COLUMNS

BASE = {"scenarios": ["scenario1"], "controllers": ["SIC", "VIC"], "seeds": 3}


def spec(**changes):
    data = {**BASE, **changes}
    return BatchSpec.from_dict({k: v for k, v in data.items() if v is not None})


@pytest.mark.parametrize("changes, match", [
    ({"seed": 3}, r"unknown key\(s\) 'seed' \(did you mean 'seeds'\?\); allowed: scenarios, "
                    r"controllers, seeds"),
    ({"scenarios": None}, r"missing required key\(s\) 'scenarios'"),
    ({"scenarios": []}, r"'scenarios' must be a non-empty list"),
    ({"scenarios": ["scenario1", "scenario1"]}, r"lists 'scenario1' more than once"),
    ({"scenarios": ["nowhere.toml"]}, r"scenario 'nowhere.toml' is neither a shipped"),
    ({"controllers": ["PID"]}, r"unknown controller 'PID'; choose from SIC, VIC"),
    ({"controllers": [1]}, r"every entry of 'controllers' must be a non-empty string"),
    ({"seeds": 0}, r"'seeds' count must be in \[1, "),
    ({"seeds": []}, r"'seeds' is an empty list"),
    ({"seeds": True}, r"'seeds' must be a count N .* got True of type bool"),
    ({"seeds": "10"}, r"'seeds' must be a count N"),
    ({"seeds": [1, 1]}, r"'seeds' lists 1 more than once"),
    ({"seeds": [-1]}, r"every seed must be an integer in \[0, 2\^31-1\]"),
    ({"grid": {"controller.b0": []}}, r"\[grid\] 'controller.b0' is an empty list"),
    ({"grid": {"controller.b0": 20.0}}, r"must be a list of values.*belongs in \[fixed\]"),
    ({"grid": {"controller.b0": [20.0, 20]}}, r"lists 20.0 more than once"),
    ({"grid": {"controller.bzero": [1.0]}}, r"unknown parameter 'controller.bzero'; "
                                             r"controller parameters: Ts, M"),
    ({"grid": {"robot.b0": [1.0]}}, r"unknown component 'robot'"),
    ({"grid": {"b0": [1.0]}}, r"must be addressed as COMPONENT.VARIABLE"),
    ({"grid": {"controller.b0": ["high"]}}, r"'controller.b0' must be a number, got 'high'"),
    ({"grid": {"controller.b0": [[1.0]]}}, r"must be a number, a Boolean or a string"),
    ({"grid": {"controller.Kp": [True]}}, r"'controller.Kp' must be a number"),
    ({"grid": {"plant.seed": [1, 2]}}, r"'plant.seed' is set by the spec's 'seeds' key"),
    ({"fixed": {"controller.variable_impedance": True}}, r"set by the spec's 'controllers'"),
    ({"fixed": {"plant.scenario": "scenario2"}}, r"set by the spec's 'scenarios' key"),
    ({"fixed": {"controller.b0": [1.0, 2.0]}}, r"must be a single value, got a list"),
    ({"grid": {"controller.b0": [1.0]}, "fixed": {"controller.b0": 1.0}},
     r"in both \[grid\] and \[fixed\]"),
    ({"grid": [1]}, r"\[grid\] must be a table"),
    ({"step": 0}, r"'step' must be a number of seconds > 0"),
    ({"step": "0.01"}, r"'step' must be a number"),
    ({"algorithm": "euler"}, r"'algorithm' must be one of gauss-seidel, jacobi"),
    ({"system": "missing.ssp"}, r"system 'missing.ssp' not found"),
    ({"seeds": 5_000_000, "grid": {"controller.b0": [1.0, 2.0]}}, r"expands to 20000000 runs"),
])
def test_spec_errors_name_the_item_and_the_fix(changes, match):
    with pytest.raises(BatchSpecError, match=match):
        spec(**changes)


def test_spec_error_is_a_config_error_and_a_value_error():
    with pytest.raises(ConfigError):
        spec(seeds=0)
    with pytest.raises(ValueError):
        spec(seeds=0)


def test_expansion_order_and_count():
    s = spec(grid={"controller.b0": [10.0, 20.0], "plant.F_noise": [0.0, 0.5]},
             fixed={"controller.Kp": 900})
    runs = s.runs("in-process")
    assert s.n_runs == len(runs) == 1 * 2 * 4 * 3
    assert s.parameter_columns == ["controller.b0", "plant.F_noise", "controller.Kp"]
    first = runs[0]
    assert (first.scenario, first.controller, first.seed) == ("scenario1", "SIC", 0)
    assert first.params == {"controller.Kp": 900.0, "controller.b0": 10.0, "plant.F_noise": 0.0}
    assert [r.seed for r in runs[:4]] == [0, 1, 2, 0]  # seeds innermost
    assert len({r.run_id for r in runs}) == len(runs)


def test_run_id_is_stable_and_covers_the_full_configuration():
    base = {r.run_id for r in spec().runs("in-process")}
    assert base == {r.run_id for r in spec().runs("in-process")}
    # integer and real spellings of one value are one configuration
    default_kp = ControllerParams().Kp
    assert default_kp.is_integer()
    a = spec(fixed={"controller.Kp": int(default_kp)}).runs("in-process")
    b = spec(fixed={"controller.Kp": default_kp}).runs("in-process")
    assert [r.run_id for r in a] == [r.run_id for r in b]
    # setting a parameter to its default changes nothing: defaults are in the hash
    assert {r.run_id for r in a} == base
    # anything else changes every run_id
    for other in (spec(fixed={"controller.Kp": default_kp - 1.0}), spec(step=0.01), spec(
            algorithm="jacobi")):
        assert not base & {r.run_id for r in other.runs("in-process")}
    assert not base & {r.run_id for r in spec().runs("fmu")}


def test_scenario_file_resolved_from_the_spec_directory_and_hashed_by_content(tmp_path):
    (tmp_path / "short.toml").write_text('name = "short"\nduration = 2.0\n'
                                         'waypoints = [[0.2, 0.0], [1.5, 0.4]]\n')
    (tmp_path / "spec.toml").write_text('scenarios = ["short.toml"]\ncontrollers = ["VIC"]\n'
                                        'seeds = [4, 7]\n')
    s = load_spec(str(tmp_path / "spec.toml"))
    runs = s.runs("in-process")
    assert [r.scenario for r in runs] == ["short", "short"]
    assert runs[0].scenario_source == str(tmp_path / "short.toml")
    assert s.to_dict()["scenarios"] == [str(tmp_path / "short.toml")]
    before = {r.run_id for r in runs}
    (tmp_path / "short.toml").write_text('name = "short"\nduration = 2.5\n'
                                         'waypoints = [[0.2, 0.0], [1.5, 0.4]]\n')
    assert not before & {r.run_id for r in load_spec(str(tmp_path / "spec.toml")).runs(
        "in-process")}


def test_bad_toml_and_shipped_default_spec(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("scenarios = [\n")
    with pytest.raises(BatchSpecError, match="is not valid TOML"):
        load_spec(str(bad))
    with pytest.raises(BatchSpecError, match=r"not a file, nor a shipped spec "
                       r"\(default, planar, planar_random, population, robot_drives\)"):
        load_spec("nonexistent")
    default = load_spec("default")
    assert resolve_spec_path("default").endswith(os.path.join("data", "default_batch.toml"))
    assert default.controllers == ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
    assert default.scenarios == ("scenario1", "scenario2")
    assert default.n_runs == 80


def test_metric_store_repairs_torn_line_and_duplicates(tmp_path):
    path = str(tmp_path / "metrics.csv")
    store = MetricStore(path, ["controller.b0"]).open()
    header = list(BASE_COLUMNS) + ["controller.b0", "wall_time"]
    assert store.columns == header
    store.append({"run_id": "a", "status": "ok", "controller.b0": 1.5, "ISE": 0.1})
    store.append({"run_id": "b", "status": "boom, with a comma", "ISE": float("nan")})
    store.append({"run_id": "a", "status": "ok", "ISE": 0.2})  # a duplicate
    store.close()
    with open(path, "ab") as fh:
        fh.write(b"c,scenario1,SIC,0,0.0")  # a torn last line
    store = MetricStore(path, ["controller.b0", "plant.M"]).open()
    store.close()
    assert store.repaired == ["dropped a torn last line (21 bytes)",
                              "dropped a duplicate row of run a"]
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["run_id"] for r in rows] == ["a", "b"]
    assert rows[0]["ISE"] == "0.2" and rows[1]["status"] == "boom, with a comma"
    assert list(rows[0]) == list(BASE_COLUMNS) + ["controller.b0", "plant.M", "wall_time"]
    # failed rows can be dropped for a retry
    store = MetricStore(path).open(drop=lambda row: row["status"] != "ok")
    store.close()
    assert list(store.rows) == ["a"]


def test_summarize_mean_sd_per_controller_and_scenario():
    df = pd.DataFrame({"controller": ["VIC", "SIC", "SIC", "SIC"],
                       "scenario": ["s", "s", "s", "s"], "status": ["ok", "ok", "ok", "x"],
                       "ISE": [5.0, 1.0, 3.0, float("nan")]})
    table = summarize(df, metrics=("ISE",))
    assert list(table["controller"]) == ["SIC", "VIC"]
    sic = table.iloc[0]
    assert (sic["n"], sic["failed"], sic["ISE_mean"]) == (3, 1, 2.0)
    assert sic["ISE_sd"] == pytest.approx(2 ** 0.5)
