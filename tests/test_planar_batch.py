"""The planar study through `phri-cosim batch` and `phri-cosim report`.

Small batches of real closed-loop planar runs (2 strategies x 1 scenario x 2 seeds in
process, and the same through the FMUs), checked against the planar runners called
directly; the report is checked against the batch's own metric rows.
"""

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from orchestrator.cli import main
from orchestrator.study.batch import BatchSpecError, load_spec
from orchestrator.study.batch.spec import BatchSpec
from orchestrator.study.planar.batch import PlanarBatchSpec
from orchestrator.study.planar.inprocess import run_planar_in_process
from orchestrator.study.planar.metrics import (
    PLANAR_METRIC_COLUMNS,
    planar_metrics_from_timeseries,
)

SMALL = ('study = "planar"\nscenarios = ["rotate"]\nstrategies = ["caster", "classifier"]\n'
         'seeds = 2\n')


def spec_file(tmp_path, text=SMALL, name="planar.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def direct_metrics(scenario, strategy, seed):
    """What a run's metric row must hold: the planar runner and metrics, called directly."""
    return planar_metrics_from_timeseries(run_planar_in_process(scenario, strategy, seed), 2.0)


def read_rows(out):
    df = pd.read_csv(out / "metrics.csv", dtype={"run_id": str})
    return df.sort_values(["controller", "seed"]).reset_index(drop=True)


def test_cli_planar_batch_and_report_in_process(tmp_path, capsys):
    out = tmp_path / "batch"
    argv = ["batch", spec_file(tmp_path), "--out", str(out), "--in-process", "--workers", "2",
            "--quiet"]
    assert main(argv) == 0
    rows = read_rows(out)
    assert list(rows.columns) == (["run_id", "scenario", "controller", "seed",
                                   *PLANAR_METRIC_COLUMNS, "status", "wall_time"])
    assert list(zip(rows["controller"], rows["seed"], strict=True)) == [
        ("caster", 0), ("caster", 1), ("classifier", 0), ("classifier", 1)]
    assert (rows["status"] == "ok").all() and (rows["scenario"] == "rotate").all()
    for _, row in rows.iterrows():
        expected = direct_metrics("rotate", row["controller"], int(row["seed"]))
        assert {k: row[k] for k in PLANAR_METRIC_COLUMNS} == expected
    meta = json.loads((out / "batch.json").read_text())
    assert meta["runner"] == "planar-in-process"
    assert meta["spec"]["study"] == "planar"
    assert meta["spec"]["strategies"] == ["caster", "classifier"]
    assert json.loads((out / "metrics.units.json").read_text())["ISE_theta"] == "rad2.s"
    summary_text = capsys.readouterr().out
    assert "ISE_theta" in summary_text and "classifier" in summary_text

    # the same command resumes: nothing left to run, the rows unchanged
    before = (out / "metrics.csv").read_bytes()
    assert main(argv) == 0
    assert (out / "metrics.csv").read_bytes() == before
    assert "0 to run" in capsys.readouterr().err

    report = out / "report"
    assert main(["report", str(out), "--out", str(report)]) == 0
    assert capsys.readouterr().out.strip() == str(report / "index.md")
    for name in ("top_rotate.png", "profiles.png", "metric_bars.png"):
        with Image.open(report / name) as im:
            assert im.size[0] > 300 and im.size[1] > 300, name
    for strategy in ("caster", "classifier"):  # one animation per strategy
        with Image.open(report / f"rotate_{strategy}.gif") as gif:
            assert gif.n_frames > 10
    summary = pd.read_csv(report / "summary.csv", header=[0, 1], index_col=[0, 1])
    means = rows.groupby("controller")[["ISE", "ISE_theta", "E_h"]].mean()
    for strategy in ("caster", "classifier"):
        for metric in ("ISE", "ISE_theta", "E_h"):
            assert summary.loc[(strategy, "rotate"), (metric, "mean")] == pytest.approx(
                means.loc[strategy, metric], rel=1e-12)
    score = means["ISE"] + means["ISE_theta"]
    text = (report / "index.md").read_text()
    assert f"| rotate | {score.idxmin()} | {score.idxmax()} |" in text
    for ref in ("top_rotate.png", "profiles.png", "metric_bars.png", "rotate_caster.gif"):
        assert f"]({ref})" in text
    assert text.count("| recomputed |") == 2  # no --save-timeseries: seed 0 recomputed


def test_fmu_runner_planar_batch_equals_in_process(tmp_path, planar_fmus):
    """One host runs both seeds, so the second run is on reset, reused FMU instances."""
    spec = spec_file(tmp_path, SMALL.replace('"caster", "classifier"', '"classifier"'))
    out = tmp_path / "fmu"
    assert main(["batch", spec, "--out", str(out), "--workers", "1", "--quiet",
                 "--save-timeseries", "--fmu", f"plant={planar_fmus['plant']}",
                 "--fmu", f"controller={planar_fmus['controller']}"]) == 0
    rows = read_rows(out)
    assert list(rows["status"]) == ["ok", "ok"]
    for _, row in rows.iterrows():
        expected = direct_metrics("rotate", "classifier", int(row["seed"]))
        assert {k: row[k] for k in PLANAR_METRIC_COLUMNS} == expected
    meta = json.loads((out / "batch.json").read_text())
    assert meta["runner"] == "planar-fmu"
    assert set(meta["fmus"]) == {"plant", "controller"}
    saved = pd.read_parquet(out / "timeseries" / f"{rows['run_id'][1]}.parquet")
    ref = run_planar_in_process("rotate", "classifier", 1)
    for column in ref.columns:
        assert np.array_equal(saved[column].to_numpy(), ref[column].to_numpy()), column
    # the report reads the saved series instead of recomputing them
    assert main(["report", str(out), "--out", str(out / "report")]) == 0
    assert "| saved |" in (out / "report" / "index.md").read_text()


def test_shipped_planar_spec():
    spec = load_spec("planar")
    assert isinstance(spec, PlanarBatchSpec)
    assert spec.controllers == ("per-axis", "caster", "classifier", "blend", "partner")
    assert len(spec.seeds) >= 10
    assert set(spec.scenarios) == {"straight", "lateral", "rotate", "corridor", "pivot",
                                   "diagonal_turn", "turn180", "slalom", "stop_reverse"}
    runs = spec.runs("planar-fmu")
    assert len(runs) == spec.n_runs == 9 * 5 * len(spec.seeds)
    assert len({r.run_id for r in runs}) == len(runs)
    assert {r.study for r in runs} == {"planar"}
    generated = load_spec("planar_random")
    assert generated.scenarios == tuple(f"random:{i}" for i in range(100))
    assert generated.controllers == spec.controllers and len(generated.seeds) == 1


def test_planar_run_ids_hash_the_planar_parameters(tmp_path):
    plain = PlanarBatchSpec.from_dict({"study": "planar", "scenarios": ["rotate"],
                                       "strategies": ["caster"], "seeds": 1})
    ids = {r: plain.runs(r)[0].run_id for r in ("planar-fmu", "planar-in-process")}
    assert ids["planar-fmu"] != ids["planar-in-process"]

    def one(fixed):
        return PlanarBatchSpec.from_dict({"study": "planar", "scenarios": ["rotate"],
                                          "strategies": ["caster"], "seeds": 1,
                                          "fixed": fixed}).runs("planar-fmu")[0].run_id
    assert one({"plant.tau_h_max": 15.0}) == ids["planar-fmu"]  # the default: same run
    assert one({"plant.tau_h_max": 10.0}) != ids["planar-fmu"]
    assert one({"controller.B_lat": 150}) == ids["planar-fmu"]  # 150 is 150.0
    assert one({"controller.internal_force_control": False}) != ids["planar-fmu"]


@pytest.mark.parametrize("text, match", [
    ('strategies = ["sideways"]', "unknown strategy 'sideways'; choose from per-axis"),
    ('strategies = ["caster"]\ncontrollers = ["VIC"]', "'controllers' is not a key of a planar"),
    ('strategies = ["caster"]\nstep = 0.005', "'step' is not a key of a planar spec"),
    ('strategies = ["caster"]\n[fixed]\n"controller.strategy" = "caster"',
     "'controller.strategy' is set by the spec's 'strategies' key"),
    ('strategies = ["caster"]\n[fixed]\n"plant.wrist" = 1.0',
     "unknown parameter 'plant.wrist'; plant parameters: .*tau_h_max"),
    ('strategies = ["caster"]\n[grid]\n"controller.B_lat" = ["high"]',
     "'controller.B_lat' must be a number"),
    ('seeds = 2', "missing required key.*'strategies'"),
])
def test_bad_planar_specs_name_the_fix(tmp_path, text, match):
    head = 'study = "planar"\nscenarios = ["rotate"]\n'
    if "seeds" not in text:
        head += "seeds = 2\n"
    with pytest.raises(BatchSpecError, match=match):
        load_spec(spec_file(tmp_path, head + text))


def test_study_key_and_runner_kinds(tmp_path, capsys):
    with pytest.raises(BatchSpecError, match="'study' must be one of '1d', 'planar', got '3d'"):
        load_spec(spec_file(tmp_path, 'study = "3d"\n' + SMALL.split("\n", 1)[1]))
    one_d = ('scenarios = ["scenario1"]\ncontrollers = ["VIC"]\nseeds = 1\n'
             '[fixed]\n"plant.tau_h_max" = 10.0\n')
    with pytest.raises(BatchSpecError, match="unknown parameter 'plant.tau_h_max'"):
        load_spec(spec_file(tmp_path, one_d))  # a 1D spec keeps the 1D parameters
    explicit = load_spec(spec_file(tmp_path, 'study = "1d"\n' + one_d.split("[fixed]")[0]))
    assert type(explicit) is BatchSpec
    with pytest.raises(BatchSpecError, match="runs planar specs"):
        explicit.runner_kind("planar-fmu")
    assert main(["batch", spec_file(tmp_path, SMALL), "--out", str(tmp_path / "x"),
                 "--runner", "planar-unknown"]) == 2
    assert "does not run a planar spec" in capsys.readouterr().err


# -- one planar run: phri-cosim run --study planar -----------------------------------------

def test_one_planar_run_is_a_one_run_batch(tmp_path, planar_fmus, capsys):
    """`run --study planar` writes what `run` writes, with the batch's run_id and metric
    row; in process and through the FMUs alike."""
    fmu_flags = ["--fmu", f"plant={planar_fmus['plant']}", "--fmu",
                 f"controller={planar_fmus['controller']}"]
    common = ["run", "--study", "planar", "--scenario", "rotate", "--controller",
              "classifier", "--seed", "1", "--param", "plant.tau_h_max=12.0"]
    assert main([*common, "--in-process", "--out", str(tmp_path / "in")]) == 0
    assert main([*common, *fmu_flags, "--parquet", "--out", str(tmp_path / "fmu")]) == 0
    assert "ok: " in capsys.readouterr().out
    batch = tmp_path / "batch"
    spec = spec_file(tmp_path, 'study = "planar"\nscenarios = ["rotate"]\nstrategies = '
                               '["classifier"]\nseeds = [1]\n[fixed]\n"plant.tau_h_max" = 12.0\n')
    assert main(["batch", spec, "--out", str(batch), "--in-process", "--quiet"]) == 0
    rows = {d: pd.read_csv(tmp_path / d / "metrics.csv", dtype={"run_id": str})
            for d in ("in", "fmu", "batch")}
    assert list(rows["in"].columns) == list(rows["batch"].columns.drop("wall_time"))
    pd.testing.assert_frame_equal(rows["in"], rows["batch"].drop(columns="wall_time"),
                                  check_exact=True)
    assert rows["fmu"]["run_id"][0] != rows["in"]["run_id"][0]  # another runner
    metrics = list(PLANAR_METRIC_COLUMNS)
    assert np.array_equal(rows["fmu"][metrics].to_numpy(), rows["in"][metrics].to_numpy())
    reference = run_planar_in_process("rotate", "classifier", 1, {"plant.tau_h_max": 12.0})
    series = pd.read_csv(tmp_path / "fmu" / "timeseries.csv")
    for column in reference.columns:
        assert np.array_equal(series[column].to_numpy(), reference[column].to_numpy()), column
    record = json.loads((tmp_path / "fmu" / "run.json").read_text())
    assert (record["study"], record["runner"], record["complete"]) == ("planar", "planar-fmu",
                                                                         True)
    assert set(record["fmus"]) == {"plant", "controller"}
    assert record["files"] == ["timeseries.csv", "timeseries.parquet", "metrics.csv",
                               "metrics.units.json", "run.json"]


@pytest.mark.parametrize(("flags", "message"), [
    (["--step", "0.02"], "--step does not apply to --study planar: the planar cores step at "
                         "the controller period controller.Ts"),
    (["--interface", "plant=ME"], "--interface does not apply to --study planar"),
    (["--algorithm", "jacobi"], "--algorithm does not apply to --study planar"),
    (["--check"], "--check does not apply to --study planar"),
    (["--controller", "VIC"], "unknown strategy 'VIC'; choose from per-axis, caster, "
                              "classifier"),
    (["--param", "plant.Kp_h=-1"], "plant parameter 'Kp_h' must be >= 0, got -1.0"),
    (["--param", "controller.nope=1"], "--param controller.nope: unknown parameter "
                                       "'controller.nope'; controller parameters: "),
    (["--param", "plant.seed=3"], "--param plant.seed: a planar run sets it with --seed"),
])
def test_a_bad_planar_run_names_the_fix(tmp_path, capsys, flags, message):
    argv = ["run", "--study", "planar", "--scenario", "rotate", "--controller", "caster",
            "--in-process", "--out", str(tmp_path / "out"), *flags]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_ranking_does_not_add_metres_to_radians():
    """ISE (m² s) and ISE_theta (rad² s) are compared as ratios to their means, so a
    strategy 10 times worse in heading is not ranked best for a small edge in position."""
    import pandas as pd

    from orchestrator.study.planar.report import verdicts

    rows = {("a", "s"): (1.00, 0.01), ("b", "s"): (0.90, 0.10), ("c", "s"): (1.10, 0.011)}
    index = pd.MultiIndex.from_tuples(list(rows), names=["strategy", "scenario"])
    columns = pd.MultiIndex.from_tuples([("ISE", "mean"), ("ISE_theta", "mean")])
    summary = pd.DataFrame([list(v) for v in rows.values()], index=index, columns=columns)
    best, worst, score = verdicts(summary, ["s"], ["a", "b", "c"])["s"]
    # ISE + ISE_theta would rank b (1.00) best, a (1.01) second
    assert (best, worst) == ("a", "b")
    assert sum(score.values()) == pytest.approx(6.0)  # each ratio averages 1 over strategies
