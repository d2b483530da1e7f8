"""Batches that run a component through Model Exchange: the spec's [integration] table and
``phri-cosim batch --interface/--solver/--solver-option``. The native plant as ME (RK4)
gives the co-simulation plant's metrics to rounding, under other run ids."""

import json
import os
import tomllib

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.engine.integration import Integration
from orchestrator.study.batch import BatchSpecError, load_metrics, load_spec, run_batch
from orchestrator.study.batch.spec import BatchSpec
from orchestrator.study.metrics import METRIC_COLUMNS

BASE = {"scenarios": ["scenario1"], "controllers": ["VIC", "SIC+IFC"], "seeds": [0]}


def spec_file(tmp_path, native_plant_fmu, integration=""):
    text = ('scenarios = ["scenario1"]\ncontrollers = ["VIC", "SIC+IFC"]\nseeds = [0]\n'
            f'[fmus]\nplant = "{native_plant_fmu}"\n{integration}')
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def test_the_integration_table_is_read_and_checked():
    spec = BatchSpec.from_dict({**BASE, "integration": {
        "interfaces": {"plant": "me"}, "solver": "RK4", "options": {"rk4_step": 0.01}}})
    assert spec.integration == Integration({"plant": "ModelExchange"}, "RK4",
                                           {"rk4_step": 0.01})
    assert spec.to_dict()["integration"] == {"interfaces": {"plant": "ModelExchange"},
                                             "solver": "RK4",
                                             "solver_options": {"rk4_step": 0.01}}
    plain = BatchSpec.from_dict(BASE)
    ids = [r.run_id for r in spec.runs()]
    assert set(ids).isdisjoint(r.run_id for r in plain.runs())
    assert all(r.integration == spec.integration for r in spec.runs())
    bad = {
        "solvr": "unknown key(s) 'solvr'; allowed: interfaces, solver, options",
        "interfaces = 3": "interfaces must be a table, got 3",
        "interfaces = {robot = 'ME'}": "names unknown component 'robot'; components: plant, "
                                       "controller",
        "interfaces = {plant = 'XE'}": "unknown FMI interface 'XE'",
        "solver = 'Euler'": "unknown Model Exchange solver 'Euler'",
        "options = {rtol = -1}": "solver option rtol = -1: give a finite number > 0",
    }
    for text, message in bad.items():
        raw = tomllib.loads(text if "=" in text else f"{text} = 1")
        with pytest.raises(BatchSpecError) as info:
            BatchSpec.from_dict({**BASE, "integration": raw})
        assert str(info.value).startswith("<batch spec>: [integration]"), str(info.value)
        assert message in str(info.value), (text, str(info.value))
    with pytest.raises(BatchSpecError, match="not to the in-process runner"):
        spec.runner_kind("in-process")


def test_a_batch_runs_the_native_plant_as_model_exchange(tmp_path, built_fmus,
                                                         native_plant_fmu, monkeypatch):
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", os.path.dirname(built_fmus["plant"]))
    cs = load_spec(spec_file(tmp_path, native_plant_fmu))
    me = load_spec(spec_file(tmp_path, native_plant_fmu, '[integration]\ninterfaces = {plant '
                             '= "ME"}\nsolver = "RK4"\noptions = {rk4_step = 0.01}\n'))
    for spec, out in ((cs, "cs"), (me, "me")):
        outcome = run_batch(spec, str(tmp_path / out), workers=1, progress="off")
        assert (outcome.ok, outcome.failed) == (2, 0)
    a, b = (load_metrics(str(tmp_path / d)).sort_values("controller") for d in ("cs", "me"))
    assert set(a["run_id"]).isdisjoint(b["run_id"])
    gap = np.abs(a[list(METRIC_COLUMNS)].to_numpy() - b[list(METRIC_COLUMNS)].to_numpy())
    scale = np.maximum(np.abs(a[list(METRIC_COLUMNS)].to_numpy()), 1.0)
    assert (gap / scale).max() <= 1e-9
    recorded = json.loads((tmp_path / "me" / "batch.json").read_text())
    assert recorded["spec"]["integration"]["interfaces"] == {"plant": "ModelExchange"}


def test_the_cli_flags_replace_the_spec_table(tmp_path, built_fmus, native_plant_fmu,
                                              monkeypatch, capsys):
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", os.path.dirname(built_fmus["plant"]))
    spec = spec_file(tmp_path, native_plant_fmu)
    out = tmp_path / "flags"
    assert main(["batch", str(spec), "--out", str(out), "--workers", "1", "--quiet",
                 "--interface", "plant=ME", "--solver", "RK4"]) == 0
    recorded = json.loads((out / "batch.json").read_text())
    assert recorded["spec"]["integration"] == {"interfaces": {"plant": "ModelExchange"},
                                               "solver": "RK4", "solver_options": {}}
    assert main(["batch", str(spec), "--out", str(tmp_path / "bad"), "--in-process",
                 "--interface", "plant=ME"]) == 2
    assert "not to the in-process runner" in capsys.readouterr().err
