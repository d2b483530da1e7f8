"""`phri-cosim tune`: a real (tiny) study through the batch engine, resumed after a cut-off
trial, on local processes and on a local Dask cluster; spec errors are ConfigErrors."""

import json
import os

import optuna
import pandas as pd
import pytest

from orchestrator.cli import main
from orchestrator.engine.errors import ConfigError
from orchestrator.study.tune import load_study_spec, tune

DATA = os.path.join(os.path.dirname(__file__), "..", "orchestrator", "study", "data")


def tiny_spec(tmp_path, trials=2):
    path = tmp_path / "study.toml"
    heldout = os.path.abspath(os.path.join(DATA, "heldout", "short_quick.toml"))
    path.write_text(f"""trials = {trials}
seeds = 1
scenarios = ["scenario1"]
heldout = [{json.dumps(heldout)}]
heldout_seeds = 1
sampler = "tpe"
seed = 3
[space]
"controller.kp_ifc" = [0.5, 3.0]
"controller.ifc_reset" = [true, false]
""")
    return str(path)


def test_tune_runs_records_every_trial_and_checks_held_out(tmp_path, capsys):
    spec = tiny_spec(tmp_path)
    out = tmp_path / "out"
    assert main(["tune", spec, "--out", str(out), "--workers", "1"]) == 0
    assert capsys.readouterr().out.strip().endswith("heldout.md")
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials["state"]) == ["COMPLETE", "COMPLETE"]
    assert trials["claims_held"].between(0, trials["total"]).all()
    for d in trials["dir"]:  # each trial is a batch directory with its metric CSV
        metrics = pd.read_csv(out / d / "metrics.csv")
        assert len(metrics) == 4 and (metrics["status"] == "ok").all()
    held = json.loads((out / "heldout.json").read_text())
    assert set(held["summary"]) == {"chosen/tuning", "chosen/heldout", "defaults/tuning",
                                    "defaults/heldout"}
    assert (out / "tradeoff.png").stat().st_size > 0 and (out / "importances.png").exists()
    assert "heldout_short_quick" in (out / "heldout.md").read_text()


def test_tune_resumes_a_cut_off_trial(tmp_path):
    spec = tiny_spec(tmp_path, trials=2)
    out = tmp_path / "out"
    os.makedirs(out)
    # a study killed mid-trial: one trial left RUNNING in the storage
    storage = f"sqlite:///{out / 'study.db'}"
    study = optuna.create_study(study_name="claims", storage=storage,
                                directions=["maximize", "minimize"])
    cut = study.ask({"controller.kp_ifc": optuna.distributions.FloatDistribution(0.5, 3.0),
                     "controller.ifc_reset": optuna.distributions.CategoricalDistribution(
                         [True, False])})
    lines = []
    tune(spec, str(out), workers=1, echo=lines.append)
    assert any("cut off" in line for line in lines)
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials["state"]) == ["FAIL", "COMPLETE", "COMPLETE"]
    # the cut-off trial's parameters were run again first
    assert trials.loc[1, "controller.kp_ifc"] == pytest.approx(cut.params["controller.kp_ifc"])
    # a rerun of a finished study runs nothing new
    lines.clear()
    tune(spec, str(out), workers=1, echo=lines.append)
    assert lines[0] == "tune: 2 of 2 trials done"
    assert len(pd.read_csv(out / "trials.csv")) == 3


def premise_spec(tmp_path, b0_range):
    path = tmp_path / "premise.toml"
    path.write_text(f"""trials = 2
seeds = 1
scenarios = ["scenario1"]
heldout_seeds = 1
sampler = "tpe"
seed = 1
human_leads = true
[space]
"controller.b0" = {json.dumps(b0_range)}
""")
    return str(path)


def test_tune_with_the_premise_counts_its_failures_and_chooses_a_trial_where_it_holds(
        tmp_path):
    from orchestrator.study.inprocess import run_in_process
    from orchestrator.study.premise import human_alone, run_verdicts

    # b0 in [-30, -20] (docs/who-leads.md: the human leads there in scenario 1)
    out = tmp_path / "out"
    lines = []
    tune(premise_spec(tmp_path, [-30.0, -20.0]), str(out), workers=1, echo=lines.append)
    trials = pd.read_csv(out / "trials.csv")
    assert (trials["premise_failures"] == 0).all()
    assert any("the human leads everywhere" in line for line in lines)
    # the count is the premise's own verdicts on the trial's runs, recomputed here
    b0 = trials.loc[0, "controller.b0"]
    alone = human_alone("scenario1", 0, {"controller.b0": b0})
    for c in ("SIC", "VIC", "SIC+IFC", "VIC+IFC"):
        df = run_in_process("scenario1", c, 0, {"controller.b0": b0})
        assert all(run_verdicts(df, alone).values())
    summary = json.loads((out / "heldout.json").read_text())["summary"]
    assert summary["chosen/tuning"]["premise_failures"] == 0
    # the defaults' count is the premise's verdicts at the defaults (the human leads there)
    alone = human_alone("scenario1", 0)
    failing = sum(not ok for c in ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
                  for ok in run_verdicts(run_in_process("scenario1", c, 0), alone).values())
    assert summary["defaults/tuning"]["premise_failures"] == failing == 0
    assert "Conditions of the premise" in (out / "heldout.md").read_text()


def test_tune_with_the_premise_refuses_to_choose_when_it_never_holds(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match="no trial of the study has the human leading"):
        tune(premise_spec(tmp_path, [20.0, 30.0]), str(out), workers=1, echo=lambda *a: None)
    trials = pd.read_csv(out / "trials.csv")  # the trials are still recorded
    assert (trials["premise_failures"] > 0).all() and len(trials) == 2


def test_tune_on_a_local_dask_cluster(tmp_path):
    spec = tiny_spec(tmp_path, trials=1)
    out = tmp_path / "out"
    tune(spec, str(out), workers=1, dask_local=True, echo=lambda *a: None)
    assert list(pd.read_csv(out / "trials.csv")["state"]) == ["COMPLETE"]


@pytest.mark.parametrize(("text", "match"), [
    ("trials = 2\n", r"\[space\] is empty"),
    ("bogus = 1\n[space]\n\"controller.b0\" = [1, 2]\n", "unknown key"),
    ("[space]\n\"controller.b0\" = [3, 2]\n", "low < high"),
    ("sampler = \"grid\"\n[space]\n\"controller.b0\" = [1, 2]\n", "sampler"),
    ("human_leads = \"yes\"\n[space]\n\"controller.b0\" = [1, 2]\n", "'human_leads' must be"),
])
def test_bad_study_specs(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_study_spec(str(path))
