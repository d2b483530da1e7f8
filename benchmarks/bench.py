"""``phri-cosim bench``: what a step, an FMU call and a batch cost, measured in one run.

    phri-cosim bench [--quick] [--json PATH] [--fmus DIR] [--ten-thousand] [--section NAME]
    python -m benchmarks.bench [the same flags]     (or python benchmarks/bench.py)

Seven sections, each in its own module (docs/performance.md gives the figures and how to
read them):

1. ``benchmarks.step_cost``: the per-step cost of the closed loop, our master against
   the in-process floor, the native plant, both native FMUs, the C host harness,
   libcosim and Ecos.
2. ``benchmarks.latency``: the controller FMU's latency per step, p50 / p99 / p99.9 /
   max, the Python controller and the native one.
3. ``benchmarks.batch_throughput``: runs/s, parallel efficiency, peak RSS per worker,
   run time against duration, RSS against runs, 10,000 runs (Python and native FMUs).
4. ``benchmarks.master_notes``: micro-costs behind the suggestions for the master.
5. ``benchmarks.cli_end_to_end``: one ``phri-cosim run`` as a whole process against Ecos's
   CLI on the same system (wall, CPU, peak RSS; native and Python FMUs), and the peak RSS
   of a long run against a 12 s one.
6. ``benchmarks.host_setup``: a batch run host's per-run set-up against its loop.
7. ``benchmarks.instantiate``: ``fmi2Instantiate`` of the Python FMUs in a fresh process.

Then the bench's targets, each met / not met / not measured with its figure. This module
holds the profiles, the shared context, the driver, the JSON and the targets.

The FMUs are built from the working tree into a temporary directory (so the figures
are those of the code as it is), unless ``--fmus DIR`` names built ones. Timings on a
shared machine are noisy: the JSON records the load average before and after every
section, and the ratios, measured within one run, are the figures to compare.
"""

import contextlib
import datetime
import json
import os
import sys
import tempfile
import time
from pathlib import Path

if not __package__:  # run as a script (python benchmarks/bench.py): find the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.batch_throughput import print_batch, section_batch  # noqa: E402
from benchmarks.cli_end_to_end import print_end_to_end, section_end_to_end  # noqa: E402
from benchmarks.common import (  # noqa: E402
    CONTROLLER,
    FLAT_FRACTION,
    SCENARIO,
    SEED,
    TARGET_CLI_RSS_MB,
    TARGET_CLI_WALL_NATIVE,
    TARGET_CLI_WALL_PYTHON,
    TARGET_DURATION_RSS_MB,
    TARGET_EFFICIENCY,
    TARGET_INSTANTIATE_MS,
    TARGET_NATIVE_P99_US,
    TARGET_NATIVE_SECONDS,
    TARGET_NATIVE_STEP_RATIO,
    TARGET_P99_US,
    TARGET_RUNS,
    TARGET_SECONDS,
    TARGET_STEP_RATIO,
    fmu_info,
    load_average,
    prepare_fmus,
)
from benchmarks.host_setup import print_host_setup, section_host_setup  # noqa: E402
from benchmarks.instantiate import print_instantiate, section_instantiate  # noqa: E402
from benchmarks.latency import print_latency, section_latency  # noqa: E402
from benchmarks.master_notes import print_master_notes, section_master_notes  # noqa: E402
from benchmarks.step_cost import print_step_cost, section_step_cost  # noqa: E402
from orchestrator.engine.errors import ConfigError  # noqa: E402
from orchestrator.engine.steploop import find_compiler  # noqa: E402

FORMAT = 1
PROFILES = {
    # what `phri-cosim bench` runs: about three minutes on the 2-core machine
    "full": dict(repeats=7, latency_steps=100_000, local_runs_per_worker=150, batch_rounds=3,
                 dask_runs_per_worker=150, memory_runs=1000, durations=(6.0, 12.0, 24.0, 48.0),
                 duration_repeats=3, micro_iterations=100_000, dask=True,
                 native_runs_per_worker=500, e2e_pairs=7, e2e_long_s=300.0, host_runs=200,
                 instantiate_processes=9),
    # --quick: the same measurements, smaller (well under a minute)
    "quick": dict(repeats=2, latency_steps=10_000, local_runs_per_worker=24, batch_rounds=1,
                  dask_runs_per_worker=12, memory_runs=40, durations=(6.0, 12.0, 24.0),
                  duration_repeats=1, micro_iterations=10_000, dask=True,
                  native_runs_per_worker=100, e2e_pairs=3, e2e_long_s=300.0, host_runs=40,
                  instantiate_processes=3),
    # the test suite's smoke run: every key, tiny numbers, no Dask cluster
    "smoke": dict(repeats=1, latency_steps=300, local_runs_per_worker=1, batch_rounds=1,
                  dask_runs_per_worker=1, memory_runs=3, durations=(1.5, 3.0),
                  duration_repeats=1, micro_iterations=200, dask=False,
                  native_runs_per_worker=2, e2e_pairs=1, e2e_long_s=24.0, host_runs=3,
                  instantiate_processes=1),
}
SECTIONS = ("step_cost", "latency", "batch", "master_notes", "end_to_end", "host_setup",
            "instantiate")


def _now():
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


# --------------------------------------------------------------------------- set-up

class Context:
    """What the sections share: the FMUs, a work directory, the profile, the printer."""

    def __init__(self, profile, workdir, fmus, echo):
        self.profile = profile
        self.p = PROFILES[profile]
        self.workdir = Path(workdir)
        self.fmus = fmus  # role -> path: plant, controller, optionally the *_native ones
        self.echo = echo
        self.compiler = find_compiler()
        self.executables = {}  # name -> compiled C host (benchmarks.common.compile_c_host)
        self._ssp = None

    @property
    def pair(self):
        return {"plant": str(self.fmus["plant"]), "controller": str(self.fmus["controller"])}

    def ssp(self):
        """The default system with our FMUs and scenario1/VIC+IFC bindings, as an .ssp."""
        if self._ssp is None:
            import orchestrator

            path = self.workdir / "table_transport_bench.ssp"
            orchestrator.run(SCENARIO, CONTROLLER, SEED, fmus=self.pair, algorithm="jacobi",
                             export_ssp=path)
            self._ssp = path
        return self._ssp


@contextlib.contextmanager
def _fmu_dir_env(fmus):
    """FMU look-up (and the run hosts') finds the measured FMUs first."""
    old = os.environ.get("PHRI_COSIM_FMU_DIR")
    first = str(Path(fmus["plant"]).parent)
    os.environ["PHRI_COSIM_FMU_DIR"] = first if not old else first + os.pathsep + old
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("PHRI_COSIM_FMU_DIR", None)
        else:
            os.environ["PHRI_COSIM_FMU_DIR"] = old


# --------------------------------------------------------------------------- targets

def evaluate_targets(result):
    """The issue's targets, each {'target', 'figure', 'met'} (met None: not measured)."""
    targets = []

    def add(name, target, figure, met):
        targets.append({"name": name, "target": target, "figure": figure, "met": met})

    sc = result.get("step_cost", {})
    v = sc.get("variants", {})
    ratio = sc.get("ratios", {}).get("master_python_fmus_gauss_seidel / in_process")
    figure = None
    if ratio is not None:
        figure = (f"{ratio:.2f}x (medians {v['master_python_fmus_gauss_seidel']['us_per_step']:.1f}"
                  f" vs {v['in_process']['us_per_step']:.1f} us/step, Gauss-Seidel)")
    add("master_vs_floor", f"our master over the Python FMUs <= {TARGET_STEP_RATIO:g}x the "
        "in-process floor per step", figure,
        None if ratio is None else ratio <= TARGET_STEP_RATIO)
    nat = v.get("master_native_fmus_gauss_seidel", {})
    r_nat = sc.get("ratios", {}).get("master_native_fmus_gauss_seidel / in_process")
    add("master_native_vs_floor", f"our master over both native FMUs <= "
        f"{TARGET_NATIVE_STEP_RATIO:g}x the in-process floor per step",
        f"{r_nat:.2f}x (medians {nat['us_per_step']:.1f} vs {v['in_process']['us_per_step']:.1f}"
        " us/step, Gauss-Seidel)" if r_nat is not None and nat.get("available")
        else nat.get("reason", "not measured"),
        None if r_nat is None else r_nat <= TARGET_NATIVE_STEP_RATIO)
    lc = v.get("libcosim", {})
    r_lc = sc.get("ratios", {}).get("libcosim / master_python_fmus_jacobi")
    if lc.get("available") and r_lc is not None:
        add("master_vs_libcosim", "our master costs less per step than libcosim on the same "
            "system", f"libcosim {r_lc:.2f}x our Jacobi master (medians "
            f"{lc['us_per_step']:.1f} vs {v['master_python_fmus_jacobi']['us_per_step']:.1f} "
            "us/step; same algorithm, same .ssp)", r_lc > 1.0)
    else:
        add("master_vs_libcosim", "our master costs less per step than libcosim",
            lc.get("reason", "not measured"), None)
    lat = result.get("latency", {}).get("c_harness", {}).get("as_built", {})
    add("controller_p99_c_harness", f"controller FMU p99 <= {TARGET_P99_US:g} us per step from "
        "the C harness",
        f"p99 {lat['p99_us']:.1f} us (p50 {lat['p50_us']:.1f}, max {lat['max_us']:.0f})"
        if lat.get("available") else lat.get("reason", "not measured"),
        lat["p99_us"] <= TARGET_P99_US if lat.get("available") else None)
    nlat = result.get("latency", {}).get("c_harness", {}).get("native_controller", {})
    add("controller_native_p99_c_harness", f"HapticControllerNative.fmu p99 <= "
        f"{TARGET_NATIVE_P99_US:g} us per step from the C harness",
        f"p99 {nlat['p99_us']:.2f} us (p50 {nlat['p50_us']:.2f}, p99.9 {nlat['p999_us']:.2f}, "
        f"max {nlat['max_us']:.1f})" if nlat.get("available")
        else nlat.get("reason", "not measured"),
        nlat["p99_us"] <= TARGET_NATIVE_P99_US if nlat.get("available") else None)
    b = result.get("batch", {})
    tk = b.get("ten_thousand", {})
    add("ten_thousand_runs", f"{TARGET_RUNS:,} runs of scenario1 through the FMUs in <= "
        f"{TARGET_SECONDS:g} s on this machine",
        f"{tk['seconds']:.0f} s ({tk['method']})" if "seconds" in tk
        else tk.get("reason", "not measured"),
        tk["seconds"] <= TARGET_SECONDS if "seconds" in tk else None)
    tn = b.get("ten_thousand_native", {})
    add("ten_thousand_runs_native", f"{TARGET_RUNS:,} runs of scenario1 through both native "
        f"FMUs in <= {TARGET_NATIVE_SECONDS:g} s on this machine (measured whole with "
        "--ten-thousand)",
        f"{tn['seconds']:.0f} s ({tn['method']})" if "seconds" in tn
        else tn.get("reason", "not measured"),
        tn["seconds"] <= TARGET_NATIVE_SECONDS if "seconds" in tn else None)
    eff = b.get("local", {}).get("parallel_efficiency_2")
    add("parallel_efficiency", f"parallel efficiency >= {TARGET_EFFICIENCY:.0%} at 2 workers "
        "(local pool)", None if eff is None else f"{eff:.0%}",
        None if eff is None else eff >= TARGET_EFFICIENCY)
    deff = b.get("dask_local", {}).get("parallel_efficiency_2") \
        if isinstance(b.get("dask_local"), dict) else None
    if deff is not None:
        add("parallel_efficiency_dask", f"parallel efficiency >= {TARGET_EFFICIENCY:.0%} at 2 "
            "workers (Dask LocalCluster)", f"{deff:.0%}", deff >= TARGET_EFFICIENCY)
    mv = b.get("memory_vs_runs", {})
    add("worker_memory_flat", "worker memory flat in the number of runs (growth over 10,000 "
        f"runs <= {FLAT_FRACTION:.0%} of its RSS)",
        f"{mv['growth_kb_per_run_last_40_percent']:.2f} KB/run -> "
        f"{mv['projected_growth_mb_over_10000_runs']:.1f} MB per 10,000 runs on "
        f"{mv['rss_mb_final']:.0f} MB" if "flat" in mv else "not measured",
        mv.get("flat"))
    ds = b.get("duration_scaling", {})
    add("run_time_linear", "run time grows linearly with the scenario duration (r^2 >= 0.99)",
        f"r^2 = {ds['r_squared']:.4f}, {ds['ms_per_simulated_s']:.2f} ms per simulated s"
        if "r_squared" in ds else "not measured", ds.get("linear"))
    _end_to_end_targets(result, add)
    return targets


def _end_to_end_targets(result, add):
    """The targets of the end-to-end, host set-up and instantiation sections."""
    e2e = result.get("end_to_end", {})
    sets = e2e.get("sets", {})
    why = e2e.get("reason", "not measured")
    for fmu_set, bound in (("native", TARGET_CLI_WALL_NATIVE), ("python", TARGET_CLI_WALL_PYTHON)):
        r = sets.get(fmu_set, {})
        ok = "ratio_wall_s" in r
        add(f"cli_{fmu_set}_vs_ecos", f"phri-cosim run, {fmu_set} FMUs, end to end <= {bound:g}x "
            "Ecos's CLI wall on the same system",
            f"{r['ratio_wall_s']:.2f}x (medians {r['ours_wall_s']:.3f} vs {r['ecos_wall_s']:.3f} "
            f"s; CPU {r['ratio_cpu_s']:.2f}x)" if ok else r.get("reason", why),
            r["ratio_wall_s"] <= bound if ok else None)
    r = sets.get("native", {})
    ok = "ours_rss_mb" in r
    add("cli_native_rss", f"that run's peak RSS < {TARGET_CLI_RSS_MB:g} MB (native FMUs)",
        f"{r['ours_rss_mb']:.1f} MB (Ecos {r['ecos_rss_mb']:.1f} MB)" if ok
        else r.get("reason", why), r["ours_rss_mb"] < TARGET_CLI_RSS_MB if ok else None)
    long = e2e.get("native_long")
    if long and ok:
        grow = long["ours_rss_mb"] - r["ours_rss_mb"]
        add("memory_flat_in_duration", f"peak RSS of a {long['stop_time']:g} s run within "
            f"{TARGET_DURATION_RSS_MB:g} MB of a {r['stop_time']:g} s run",
            f"{grow:+.1f} MB ({long['ours_rss_mb']:.1f} vs {r['ours_rss_mb']:.1f} MB)",
            grow <= TARGET_DURATION_RSS_MB)
    else:
        add("memory_flat_in_duration", f"peak RSS of a 300 s run within "
            f"{TARGET_DURATION_RSS_MB:g} MB of a 12 s run", why, None)
    hs = result.get("host_setup", {}).get("once", {})
    add("host_setup_under_loop", "a batch run's set-up under the cost of its loop (one run "
        "host, both native FMUs, CPU)",
        f"set-up {hs['setup_ms']:.2f} ms vs loop {hs['loop_ms']:.2f} ms per run" if hs
        else result.get("host_setup", {}).get("reason", "not measured"),
        hs["setup_ms"] <= hs["loop_ms"] if hs else None)
    inst = result.get("instantiate", {})
    for role in ("controller", "plant"):
        f = inst.get(role)
        add(f"instantiate_{role}", f"fmi2Instantiate of the Python {role} FMU < "
            f"{TARGET_INSTANTIATE_MS:g} ms (first instance in a process)",
            f"{f['first_ms']:.1f} ms median wall, {f['first_cpu_ms']:.1f} ms CPU (second "
            f"instance {f['second_ms']:.1f} ms)" if f
            else inst.get("reason", "not measured"),
            f["first_ms"] < TARGET_INSTANTIATE_MS if f else None)


# the section whose figures each target reads (a run of some sections prints their targets)
TARGET_SECTIONS = {
    "step_cost": ("master_vs_floor", "master_native_vs_floor", "master_vs_libcosim"),
    "latency": ("controller_p99_c_harness", "controller_native_p99_c_harness"),
    "batch": ("ten_thousand_runs", "ten_thousand_runs_native", "parallel_efficiency",
              "parallel_efficiency_dask", "worker_memory_flat", "run_time_linear"),
    "end_to_end": ("cli_native_vs_ecos", "cli_python_vs_ecos", "cli_native_rss",
                   "memory_flat_in_duration"),
    "host_setup": ("host_setup_under_loop",),
    "instantiate": ("instantiate_controller", "instantiate_plant"),
}


def _print_targets(echo, targets, sections=SECTIONS):
    shown = {name for section in sections for name in TARGET_SECTIONS.get(section, ())}
    echo("\ntargets")
    for t in targets:
        if t["name"] not in shown:
            continue
        state = {True: "met", False: "NOT MET", None: "not measured"}[t["met"]]
        echo(f"   [{state:12s}] {t['target']}: {t['figure']}")


# --------------------------------------------------------------------------- driver

def run_bench(profile="full", json_path=None, fmu_dir=None, sections=SECTIONS,
              ten_thousand=False, echo=print, command=None):
    """Run the benchmark; returns the result dict (also written to ``json_path``).

    ``command`` is the command line recorded in the JSON (default: ``phri-cosim`` and
    this process's arguments)."""
    if profile not in PROFILES:
        raise ConfigError(f"unknown bench profile {profile!r}; choose {', '.join(PROFILES)}")
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        raise ConfigError(f"unknown bench section(s) {unknown}; choose from {SECTIONS}")
    from orchestrator.study.record import package_versions

    t_start = time.perf_counter()
    result = {"format": FORMAT, "created": _now(), "profile": profile,
              "command": command or (" ".join(["phri-cosim", *sys.argv[1:]]) if sys.argv
                                     else None),
              "machine": {"cpus": len(os.sched_getaffinity(0)), "load_before": load_average(),
                          "versions": package_versions()},
              "load": {}}
    result["machine"]["git"] = result["machine"]["versions"].get("git")
    with tempfile.TemporaryDirectory(prefix="phri-bench-") as tmp:
        fmus, notes = prepare_fmus(fmu_dir, tmp)
        result["fmus"] = {role: fmu_info(p) for role, p in fmus.items()}
        result["notes"] = notes
        ctx = Context(profile, tmp, fmus, echo)
        echo(f"phri-cosim bench ({profile}): {result['machine']['cpus']} CPUs, load "
             f"{result['machine']['load_before']}, FMUs in {Path(fmus['plant']).parent}")
        for note in notes:
            echo(f"   note: {note}")
        with _fmu_dir_env(fmus):
            for name, fn, show in (
                    ("step_cost", section_step_cost, print_step_cost),
                    ("latency", section_latency, print_latency),
                    ("batch", lambda c: section_batch(c, ten_thousand), print_batch),
                    ("master_notes", section_master_notes, print_master_notes),
                    ("end_to_end", section_end_to_end, print_end_to_end),
                    ("host_setup", section_host_setup, print_host_setup),
                    ("instantiate", section_instantiate, print_instantiate)):
                if name not in sections:
                    continue
                before = load_average()
                t = time.perf_counter()
                result[name] = fn(ctx)
                result["load"][name] = {"before": before, "after": load_average(),
                                        "seconds": round(time.perf_counter() - t, 2)}
                show(echo, result[name])
    result["targets"] = evaluate_targets(result)
    _print_targets(echo, result["targets"], sections)
    result["machine"]["load_after"] = load_average()
    result["elapsed_s"] = time.perf_counter() - t_start
    echo(f"\nbench took {result['elapsed_s']:.0f} s; load {result['machine']['load_after']}")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(result, indent=2, default=str) + "\n")
        echo(f"wrote {json_path}")
    return result


def bench_command(args, command=None):
    """CLI handler of ``phri-cosim bench [--quick] [--json PATH] [--fmus DIR] [--ten-thousand]
    [--section NAME ...]``."""
    def echo(text):
        print(text, flush=True)

    run_bench("quick" if getattr(args, "quick", False) else "full",
              json_path=getattr(args, "json", None), fmu_dir=getattr(args, "fmus", None),
              sections=tuple(getattr(args, "section", None) or SECTIONS),
              ten_thousand=getattr(args, "ten_thousand", False), echo=echo, command=command)
    return 0


def make_parser():
    """The parser of ``python -m benchmarks.bench``: the ``phri-cosim bench`` verb's own
    (``orchestrator.commands.bench.add_parser``), so the two cannot drift apart."""
    import argparse

    from orchestrator.commands.bench import add_parser

    parser = add_parser(argparse.ArgumentParser(prog="python -m benchmarks.bench")
                        .add_subparsers())
    parser.prog = "python -m benchmarks.bench"
    return parser


def main(argv=None):
    """``python -m benchmarks.bench [flags]``: the flags of ``phri-cosim bench``; exit 2 on a
    bad configuration."""
    from orchestrator.engine.errors import PhriCosimError

    argv = sys.argv[1:] if argv is None else list(argv)
    args = make_parser().parse_args(argv)
    try:
        return bench_command(args, command=" ".join(["python -m benchmarks.bench", *argv]))
    except PhriCosimError as exc:
        print(f"benchmarks.bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
