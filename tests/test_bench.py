"""``phri-cosim bench``: a smoke run that writes the JSON with every section and target.

No timing is asserted (the machine is shared and noisy); the figures themselves are in
docs/performance.md, each with the command that produced it. The smoke run goes in a
child process: its libcosim variant hosts libcosim, and a crash there (at exit, say)
must fail these tests, not end the session.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from isolated import run_isolated

from benchmarks.bench import PROFILES, SECTIONS, evaluate_targets, run_bench
from benchmarks.step_cost import measure_libcosim
from orchestrator.cli import make_parser
from orchestrator.commands import bench as bench_verb

TARGETS = {"master_vs_floor", "master_native_vs_floor", "master_vs_libcosim",
           "controller_p99_c_harness", "controller_native_p99_c_harness", "ten_thousand_runs",
           "ten_thousand_runs_native", "parallel_efficiency", "worker_memory_flat",
           "run_time_linear", "cli_native_vs_ecos", "cli_python_vs_ecos", "cli_native_rss",
           "memory_flat_in_duration", "host_setup_under_loop", "instantiate_controller",
           "instantiate_plant"}
STEP_VARIANTS = {"in_process", "master_python_fmus_gauss_seidel", "master_python_fmus_jacobi",
                 "master_native_plant_gauss_seidel", "master_native_fmus_gauss_seidel",
                 "libcosim", "ecos", "c_host_harness_python_fmus"}


def _figure_or_reason(entry):
    """A measured entry has its figures; a skipped one says why (never silently absent)."""
    assert isinstance(entry, dict), entry
    if entry.get("available") is False:
        assert entry["reason"].strip(), entry
        return False
    return True


def smoke_run(json_path, fmu_dir):
    """The smoke bench (run in a child process): (its result, the lines it printed)."""
    lines = []
    result = run_bench("smoke", json_path=json_path, fmu_dir=fmu_dir, echo=lines.append)
    return result, lines


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, _built_all):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    result, lines = run_isolated(smoke_run, args=(out, Path(_built_all["plant"]).parent),
                                 timeout=1800)
    return result, json.loads(out.read_text()), lines


def test_smoke_writes_every_section_to_the_json(smoke):
    result, data, _ = smoke
    assert data["format"] == 1 and data["profile"] == "smoke"
    for key in (*SECTIONS, "machine", "load", "fmus", "targets"):
        assert key in data, key
    machine = data["machine"]
    assert machine["cpus"] >= 1
    assert len(machine["load_before"]) == 3 and len(machine["load_after"]) == 3
    assert set(data["load"]) == set(SECTIONS)
    assert {"plant", "controller"} <= set(data["fmus"])
    assert json.loads(json.dumps(result, default=str)) == data


def test_step_cost_has_every_variant_and_the_ratios(smoke):
    _, data, _ = smoke
    sc = data["step_cost"]
    assert set(sc["variants"]) >= STEP_VARIANTS
    for name in ("in_process", "master_python_fmus_gauss_seidel", "master_python_fmus_jacobi"):
        v = sc["variants"][name]
        assert _figure_or_reason(v) and v["us_per_step"] > 0 and v["n_steps"] == 1200, name
    for name, v in sc["variants"].items():
        if _figure_or_reason(v):
            assert {"us_per_step", "run_ms", "setup_ms", "n_steps"} <= set(v), name
    assert sc["ratios"]["master_python_fmus_gauss_seidel / in_process"] > 0
    if {"plant_native", "controller_native"} <= set(data["fmus"]):  # built with a C compiler
        assert sc["variants"]["master_native_fmus_gauss_seidel"]["n_steps"] == 1200
        assert sc["ratios"]["master_native_fmus_gauss_seidel / in_process"] > 0


def test_latency_reports_percentiles_or_why_not(smoke):
    _, data, _ = smoke
    lat = data["latency"]
    assert lat["steps"] == PROFILES["smoke"]["latency_steps"]
    entries = [lat["fmpy_api"], lat["fmpy_ctypes_master_calls"], *lat["c_harness"].values()]
    assert set(lat["c_harness"]) == {"as_built", "pythonfmu_binary", "pythonfmu_pinned",
                                     "native_controller"}
    for entry in entries:
        if _figure_or_reason(entry):
            assert entry["n"] == lat["steps"]
            assert entry["p50_us"] <= entry["p99_us"] <= entry["p999_us"] <= entry["max_us"]
    assert _figure_or_reason(lat["fmpy_api"])
    if {"plant_native", "controller_native"} <= set(data["fmus"]):  # built with a C compiler
        assert lat["c_harness"]["native_controller"]["available"] is True


def test_batch_section_has_throughput_memory_and_scaling(smoke):
    _, data, _ = smoke
    b = data["batch"]
    for w in ("1", "2"):
        v = b["local"][w]
        assert _figure_or_reason(v)
        assert v["ok"] == v["ran"] == v["runs"] and v["runs_per_s"] > 0
        assert "run_host" in v["memory"] and v["memory"]["run_host"]["peak_rss_mb_max"] > 0
    assert "parallel_efficiency_2" in b["local"]
    _figure_or_reason(b["dask_local"])  # not run in the smoke profile: says so
    ds = b["duration_scaling"]
    assert [p["duration_s"] for p in ds["points"]] == list(PROFILES["smoke"]["durations"])
    assert {"ms_per_simulated_s", "r_squared", "linear"} <= set(ds)
    mv = b["memory_vs_runs"]
    assert mv["runs"] == mv["ok"] == PROFILES["smoke"]["memory_runs"]
    assert all(p["rss_mb"] > 0 for p in mv["series"])
    assert "seconds" in b["ten_thousand"] and "extrapolated" in b["ten_thousand"]["method"]
    native = b["ten_thousand_native"]
    if _figure_or_reason(native):
        assert "extrapolated" in native["method"] and native["seconds"] > 0
        assert native["batch"]["ok"] == native["batch"]["runs"]
        assert native["batch"]["runs"] == 2 * PROFILES["smoke"]["native_runs_per_worker"]


def test_end_to_end_host_setup_and_instantiate_sections_print_their_rows(smoke):
    _, data, lines = smoke
    text = "\n".join(lines)
    e2e = data["end_to_end"]
    if _figure_or_reason(e2e):  # Ecos's CLI found
        for fmu_set in ("native", "python"):
            r = e2e["sets"][fmu_set]
            if _figure_or_reason(r):
                assert r["pairs"] == PROFILES["smoke"]["e2e_pairs"] and r["stop_time"] == 12.0
                for key in ("wall_s", "cpu_s", "rss_mb"):
                    assert r[f"ours_{key}"] > 0 and r[f"ecos_{key}"] > 0
                assert f"{fmu_set} FMUs, scenario1 end to end" in text
        if "ratio_wall_s" in e2e["sets"]["native"]:
            assert e2e["native_long"]["stop_time"] == PROFILES["smoke"]["e2e_long_s"]
            assert e2e["native_long"]["ours_rss_mb"] > 0
    assert "5. phri-cosim run end to end against Ecos's CLI" in text
    hs = data["host_setup"]
    if _figure_or_reason(hs):
        assert hs["runs"] == PROFILES["smoke"]["host_runs"]
        for variant in ("once", "preflight_each_run", "per_run"):
            assert 0 < hs[variant]["loop_ms"] < hs[variant]["run_ms"], hs
        assert "system read and checked once per host:" in text
    inst = data["instantiate"]
    if _figure_or_reason(inst):
        for role in ("controller", "plant"):
            assert inst[role]["first_ms"] > 0 and inst[role]["second_ms"] > 0
        assert "first instance" in text and "second in the same process" in text


def test_every_target_is_reported_met_not_met_or_not_measured(smoke):
    _, data, lines = smoke
    names = {t["name"] for t in data["targets"]}
    assert names >= TARGETS
    for t in data["targets"]:
        assert t["met"] in (True, False, None) and t["target"]
        if t["met"] is not None:
            assert t["figure"]
    text = "\n".join(lines)
    assert "targets" in text and "per-step cost" in text


def test_every_target_belongs_to_one_section():
    from benchmarks.bench import TARGET_SECTIONS

    named = [n for names in TARGET_SECTIONS.values() for n in names]
    assert len(named) == len(set(named)) and set(TARGET_SECTIONS) <= set(SECTIONS)
    assert {t["name"] for t in evaluate_targets({})} <= set(named)


def test_targets_of_an_empty_result_are_not_measured():
    assert {t["met"] for t in evaluate_targets({})} == {None}


def test_cli_flags():
    args = make_parser().parse_args(["bench", "--quick", "--json", "b.json", "--fmus", "d"])
    assert (args.quick, args.json, args.fmus, args.ten_thousand) == (True, "b.json", "d", False)
    assert args.handler is bench_verb.main and args.section is None
    args = make_parser().parse_args(["bench", "--section", "end_to_end", "--section",
                                     "instantiate"])
    assert args.section == ["end_to_end", "instantiate"]


def test_only_the_sections_asked_for_run(monkeypatch):
    """``--section``: the driver runs those sections and no other, and refuses an unknown one."""
    import benchmarks.bench as bench_module

    ran = []
    monkeypatch.setattr(bench_module, "prepare_fmus",
                        lambda fmu_dir, tmp: ({"plant": Path("p.fmu"),
                                               "controller": Path("c.fmu")}, []))
    monkeypatch.setattr(bench_module, "fmu_info", lambda path: {"path": str(path)})
    monkeypatch.setattr(bench_module, "section_instantiate",
                        lambda ctx: ran.append("instantiate") or {"available": False,
                                                                  "reason": "stubbed"})
    args = make_parser().parse_args(["bench", "--quick", "--section", "instantiate"])
    lines = []
    monkeypatch.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(map(str, a))))
    assert bench_module.bench_command(args) == 0
    assert ran == ["instantiate"]
    assert any("7. fmi2Instantiate" in line for line in lines)
    assert not any("per-step cost" in line for line in lines)
    with pytest.raises(Exception, match="unknown bench section"):
        bench_module.run_bench("smoke", sections=("instantiate", "nope"))


def test_outside_a_source_checkout_the_bench_is_a_configuration_error(tmp_path, monkeypatch,
                                                                     capsys):
    from orchestrator.cli import main

    monkeypatch.setattr(bench_verb, "CHECKOUT", tmp_path)  # as an installed package has it
    assert main(["bench", "--quick"]) == 2
    err = capsys.readouterr().err
    assert "runs from a source checkout" in err and "pip install -e" in err
    assert "Traceback" not in err


def test_the_bench_is_loaded_from_the_checkout_by_file_location(tmp_path):
    """load_bench imports the benchmarks package of the checkout it is given, not whatever
    ``benchmarks`` the import path would find (here the real one, on PYTHONPATH)."""
    fake = tmp_path / "checkout" / "benchmarks"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "bench.py").write_text("from benchmarks.common import FIGURE\n"
                                   "def bench_command(args):\n    return FIGURE\n")
    (fake / "common.py").write_text("FIGURE = 42\n")
    root = Path(__file__).resolve().parent.parent
    code = ("import sys\nfrom orchestrator.commands.bench import load_bench\n"
            "before = list(sys.path)\nbench = load_bench(sys.argv[1])\n"
            "print(bench.bench_command(None), bench.__file__, sys.path == before)\n")
    env = dict(os.environ, PYTHONPATH=str(root))
    proc = subprocess.run([sys.executable, "-c", code, str(fake.parent)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    figure, path, path_unchanged = proc.stdout.split()
    assert (figure, Path(path), path_unchanged) == ("42", fake / "bench.py", "True")


def test_unknown_profile_and_section_are_refused():
    with pytest.raises(ValueError, match="unknown bench profile"):
        run_bench("huge")
    with pytest.raises(ValueError, match="unknown bench section"):
        run_bench("smoke", sections=("step_cost", "nope"))


def test_a_crash_of_the_libcosim_child_at_exit_is_that_figures_error(tmp_path):
    """libcosim runs in a child process: one that prints its figures and then aborts
    (as libcosimpy + lxml can at exit) fails that measurement with its message, and the
    bench process lives on."""
    child = tmp_path / "child.py"
    child.write_text("import json, os, sys\n"
                     "print(json.dumps({'us_per_step': 1.0}), flush=True)\n"
                     "sys.stderr.write('corrupted double-linked list\\n'); sys.stderr.flush()\n"
                     "os.abort()\n")
    with pytest.raises(RuntimeError, match=r"SIGABRT after printing its figures: "
                                           r"corrupted double-linked list"):
        measure_libcosim("none.ssp", 10, [], child=child)


@pytest.mark.parametrize("how", [["benchmarks/bench.py"], ["-m", "benchmarks.bench"]])
def test_the_bench_runs_from_the_checkout_without_the_cli(how):
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run([sys.executable, *how, "--help"], cwd=root, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "--quick" in proc.stdout and "--ten-thousand" in proc.stdout


def test_host_setup_splits_a_run_into_its_loop_and_the_rest(tmp_path, native_plant_fmu,
                                                            native_controller_fmu):
    """``python -m benchmarks.host_setup``: both variants measured, the loop inside the run
    (figures only, no timing asserted)."""
    from benchmarks import host_setup

    out = tmp_path / "host.json"
    assert host_setup.main(["--fmus", str(Path(native_plant_fmu).parent), "--runs", "3",
                            "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    for variant in host_setup.VARIANTS:
        assert 0 < r[variant]["loop_ms"] < r[variant]["run_ms"], r
    assert r["runs"] == 3
    assert r["paired_ratio_once_per_run"] > 0 and r["paired_ratio_once_preflight_each_run"] > 0


def test_cli_end_to_end_times_both_clis(tmp_path, native_plant_fmu, native_controller_fmu):
    """``python -m benchmarks.cli_end_to_end``: ours and Ecos's CLI as whole processes, one
    pair (figures only, no timing asserted)."""
    pytest.importorskip("ecospy")
    from benchmarks import cli_end_to_end

    out = tmp_path / "cli.json"
    root = Path(cli_end_to_end.__file__).resolve().parent.parent
    assert cli_end_to_end.main(["--fmus", str(Path(native_plant_fmu).parent), "--pairs", "1",
                                "--sets", "native", "--baseline", str(root),
                                "--json", str(out)]) == 0
    r = json.loads(out.read_text())["sets"]["native"]
    for key in ("wall_s", "cpu_s", "rss_mb"):
        assert r[f"ours_{key}"] > 0 and r[f"ecos_{key}"] > 0
        assert r[f"ratio_{key}"] == pytest.approx(r[f"ours_{key}"] / r[f"ecos_{key}"])
    # the interpreter's start, with and without its site-packages, and how we are installed
    assert r["python_start_no_site_wall_s"] > 0
    assert 0 < r["python_start_wall_s"] < r["ours_wall_s"]
    assert r["install"] == cli_end_to_end.install_mode() and "install" in r["install"]
    # the floor: the interpreter importing the standard-library modules of our run only
    assert r["python_floor_wall_s"] > 0 and r["floor_modules"] > 20
    assert r["floor_ratio_wall_s"] == pytest.approx(r["python_floor_wall_s"] / r["ecos_wall_s"])
    # the pages each touched (an interpreter alone touches hundreds), and what one costs here
    assert r["ours_faults"] > 100 and r["ecos_faults"] > 100 and r["first_touch_us"] > 0
    # the baseline (here this checkout itself) timed in the same round, paired
    assert r["baseline"] == str(root) and r["baseline_wall_s"] > 0
    assert r["ratio_to_baseline_cpu_s"] == pytest.approx(r["ours_cpu_s"] / r["baseline_cpu_s"])


def test_install_modes_pairs_two_venvs(tmp_path, native_plant_fmu, native_controller_fmu):
    """``python -m benchmarks.install_modes``: each venv's console script and interpreter
    start, paired by round (figures only): here this venv against itself."""
    from benchmarks import cli_end_to_end, install_modes

    venv = sys.prefix
    if not os.path.isfile(os.path.join(venv, "bin", "phri-cosim")):
        pytest.skip(f"{venv} has no phri-cosim console script (not a venv with it installed)")
    ssp = cli_end_to_end.export({"plant_native": native_plant_fmu,
                                 "controller_native": native_controller_fmu}, "native",
                                tmp_path / "native.ssp")
    (tmp_path / "work").mkdir()
    r = install_modes.measure([venv, venv], ssp, 2, tmp_path / "work")
    assert [f["venv"] for f in r["venvs"]] == [venv, venv] and r["rounds"] == 2
    for f in r["venvs"]:
        assert 0 < f["start_cpu_s"] < f["run_cpu_s"]
        assert "install" in f["install"] or "not installed" in f["install"]
    assert all(r[f"ratio_{k}_{m}"] > 0 for k in ("run", "start") for m in ("wall_s", "cpu_s"))
    assert all((tmp_path / "work" / f"out{i}" / "metrics.csv").is_file() for i in (0, 1))


def test_cli_phases_splits_one_run(tmp_path, native_plant_fmu, native_controller_fmu):
    """``python -m benchmarks.cli_phases``: the phases of one run in fresh processes (figures
    only, no timing asserted): every phase timed, the parts of ``main`` within it."""
    from benchmarks import cli_end_to_end, cli_phases

    ssp = cli_end_to_end.export({"plant_native": native_plant_fmu,
                                 "controller_native": native_controller_fmu}, "native",
                                tmp_path / "native.ssp")
    out = tmp_path / "phases.json"
    assert cli_phases.main(["--system", str(ssp), "--runs", "1", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    parts = ("configure", "Master.run", "metrics_of", "RunResult.write")
    assert all(r[k] > 0 for k in (*parts, "main_s", "cli_import_s", "run_path_imports_s",
                                  "python_start_s", "python_start_no_site_s"))
    assert sum(r[k] for k in parts) < r["main_s"]
    assert r["modules"] > 100
    assert r["rest"] == pytest.approx(r["main_s"] - sum(r[k] for k in parts))
    # the collector's time, counted in all the phases: a run's imports make it collect
    assert r["collections"] >= 1 and 0 < r["gc_s"] < r["main_s"] + r["run_path_imports_s"] \
        + r["cli_import_s"]


def test_cli_phases_pairs_a_baseline_checkout(tmp_path, native_plant_fmu,
                                              native_controller_fmu, capsys):
    """``--baseline CHECKOUT``: the other checkout's process runs in every round, its own
    code imported (a copy of this checkout whose ``main`` sleeps 0.5 s longer: one process
    each, so the mark must stand well clear of a loaded machine's noise), its phases and the
    paired ratios reported."""
    import shutil

    from benchmarks import cli_end_to_end, cli_phases

    ssp = cli_end_to_end.export({"plant_native": native_plant_fmu,
                                 "controller_native": native_controller_fmu}, "native",
                                tmp_path / "native.ssp")
    other = tmp_path / "other"
    for package in ("orchestrator", "controller_fmu", "plant_fmu"):
        shutil.copytree(cli_phases.ROOT / package, other / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    cli = other / "orchestrator" / "cli.py"
    cli.write_text(cli.read_text().replace(
        "def main(argv=None):\n", "def main(argv=None):\n    __import__('time').sleep(0.5)\n", 1))
    out = tmp_path / "phases.json"
    assert cli_phases.main(["--system", str(ssp), "--runs", "1", "--baseline", str(other),
                            "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["baseline"]["checkout"] == str(other.resolve())
    assert r["baseline"]["main_s"] > r["main_s"] + 0.4  # its own main ran, not ours
    assert 0 < r["ratio_to_baseline"]["main_s"] < 1
    assert "ours / its, paired" in capsys.readouterr().out


def test_run_host_times_the_fork_and_the_spool(tmp_path, native_plant_fmu, native_controller_fmu):
    """``python -m benchmarks.run_host``: a bare host forked and reaped, one pair of
    command-line runs with and without the host, one pair of in-process runs with and
    without a spool (figures only, no timing asserted)."""
    from benchmarks import run_host

    out = tmp_path / "host.json"
    assert run_host.main(["--fmus", str(Path(native_plant_fmu).parent), "--pairs", "1",
                          "--forks", "2", "--spool-pairs", "1", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["fork_ms"] > 0 and r["pairs"] == 1 and r["spool_pairs"] == 1
    assert r["cli_wall_s_host"] > 0 and r["cli_wall_s_in_process"] > 0
    assert r["cli_added_ms"] == pytest.approx(
        1e3 * (r["cli_wall_s_host"] - r["cli_wall_s_in_process"]))
    assert r["spool_master_ms"] > 0 and r["memory_master_ms"] > 0
