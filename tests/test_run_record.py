"""One run record: the same configuration has one run_id from `run`, `batch` and the API,
and a different configuration another; what metrics.csv, run.json and batch.json carry."""

import json

import pandas as pd
import pytest

import orchestrator
from orchestrator.cli import main
from orchestrator.engine.integration import Integration
from orchestrator.study.batch import load_metrics, run_batch
from orchestrator.study.metrics import METRIC_UNITS
from orchestrator.study.record import RUN_ID_LENGTH, run_id, run_identity


def _spec(tmp_path, built_fmus, **extra):
    lines = ['scenarios = ["scenario1"]', 'controllers = ["VIC"]', "seeds = [4]",
             "[fmus]", f'plant = "{built_fmus["plant"]}"',
             f'controller = "{built_fmus["controller"]}"']
    for key, value in extra.items():
        lines.insert(3, f"{key} = {value}")
    path = tmp_path / "spec.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_one_configuration_has_one_run_id_everywhere(tmp_path, built_fmus):
    api = orchestrator.run("scenario1", "VIC", 4, fmus=built_fmus)
    assert len(api.run_id) == RUN_ID_LENGTH

    assert main(["run", "--scenario", "scenario1", "--controller", "VIC", "--seed", "4",
                 "--fmu", f"plant={built_fmus['plant']}",
                 "--fmu", f"controller={built_fmus['controller']}",
                 "--out", str(tmp_path / "run")]) == 0
    cli = json.loads((tmp_path / "run" / "run.json").read_text())["run_id"]
    cli_row = pd.read_csv(tmp_path / "run" / "metrics.csv", dtype={"run_id": str})

    run_batch(str(_spec(tmp_path, built_fmus)), tmp_path / "batch", workers=1, progress=False)
    batch = load_metrics(tmp_path / "batch")

    assert cli == api.run_id == cli_row["run_id"][0] == batch["run_id"][0]
    # and the rows agree on what ran, to the last bit
    assert cli_row["ISE"][0] == batch["ISE"][0] == api.metrics["ISE"]


def test_the_in_process_runner_has_its_own_ids_the_same_in_run_and_batch(tmp_path):
    api = orchestrator.run("scenario1", "VIC", 4, in_process=True)
    spec = tmp_path / "spec.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrollers = ["VIC"]\nseeds = [4]\n')
    run_batch(str(spec), tmp_path / "b", runner="in-process", workers=1, progress=False)
    assert load_metrics(tmp_path / "b")["run_id"][0] == api.run_id
    assert api.run_id != orchestrator.run("scenario1", "VIC", 4, fmus=None, in_process=True,
                                          params={"controller.b0": 21.0}).run_id


@pytest.mark.parametrize("change", [
    {"seed": 5}, {"controller": "SIC"}, {"scenario": "scenario2"},
    {"parameters": {"controller.b0": 21.0}}, {"step": 0.02}, {"algorithm": "jacobi"},
    {"runner": "in-process"}, {"fmus": {"plant": "0" * 64}}, {"stop_time": 5.0},
    {"integration": Integration({"plant": "ME"}).identity()},
    {"integration": Integration(solver="RK4").identity()},
    {"integration": Integration(options={"rtol": 1e-8}).identity()},
])
def test_every_part_of_the_identity_changes_the_id(change):
    base = dict(runner="fmu", scenario="scenario1", controller="VIC", seed=4,
                parameters={"controller.b0": 20.0})
    assert run_id(run_identity(**base)) != run_id(run_identity(**{**base, **change}))
    assert run_id(run_identity(**base)) == run_id(run_identity(**dict(base)))


def test_no_integration_leaves_the_identity_as_it_was():
    base = dict(runner="fmu", scenario="scenario1", controller="VIC", seed=4,
                parameters={"controller.b0": 20.0})
    assert "integration" not in run_identity(**base)
    assert run_identity(**base, integration=Integration().identity()) == run_identity(**base)
    me, cs = (run_id(run_identity(**base, integration=Integration({"plant": i}).identity()))
              for i in ("ME", "CS"))
    assert me != cs


def test_units_are_written_beside_the_metrics(tmp_path):
    orchestrator.run("scenario1", "SIC", 0, in_process=True, out=tmp_path / "r")
    assert json.loads((tmp_path / "r" / "metrics.units.json").read_text())["ISE"] == "m2.s"
    record = json.loads((tmp_path / "r" / "run.json").read_text())
    assert record["metric_units"]["E_h"] == METRIC_UNITS["E_h"] == "J"
    spec = tmp_path / "s.toml"
    spec.write_text('scenarios = ["scenario1"]\ncontrollers = ["SIC"]\nseeds = 1\n')
    run_batch(str(spec), tmp_path / "b", runner="in-process", workers=1, progress=False)
    units = json.loads((tmp_path / "b" / "metrics.units.json").read_text())
    assert units == json.loads((tmp_path / "b" / "batch.json").read_text())["units"]
    assert set(METRIC_UNITS) <= set(units) and units["wall_time"] == "s"
