"""Bench section 3: batch throughput, memory and scaling, through the FMUs.

Runs/s and parallel efficiency at 1 and 2 workers, local pool and Dask LocalCluster
(``orchestrator.study.batch.run_batch``, runner 'fmu'), the peak RSS of every run host
and worker (polled from /proc by ``RSSMonitor``), run time against scenario duration
(linear?), a run host's RSS against the number of runs it has done (flat?), and the time
for 10,000 runs of scenario1 (extrapolated from the 2-worker batch unless ``ten_thousand``
runs them), and the same 10,000 runs through both native FMUs (``HapticControllerNative``
+ ``TableHumanPlantNative``, the spec's ``[fmus]`` table; extrapolated from a smaller
2-worker batch unless ``ten_thousand``).
"""

import json
import math
import os
import shutil
import statistics
import subprocess
import threading
import time
from pathlib import Path

from benchmarks.common import (
    CONTROLLER,
    CONTROLLERS,
    FLAT_FRACTION,
    MIN_MEMORY_RUNS,
    SCENARIO,
    SEED,
    TARGET_RUNS,
    load_average,
    not_available,
    reason,
)

# --------------------------------------------------------------------------- RSS monitor

def _proc_status(pid):
    """(VmRSS, VmHWM) of a process in MB, or None when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            text = fh.read()
    except OSError:
        return None
    vals = {}
    for line in text.splitlines():
        if line.startswith(("VmRSS:", "VmHWM:")):
            key, value = line.split(":", 1)
            vals[key] = int(value.split()[0]) / 1024.0
    if "VmRSS" not in vals:
        return None
    return vals["VmRSS"], vals.get("VmHWM", vals["VmRSS"])


def _descendants(pid):
    """The pids of every descendant process of ``pid`` (from /proc/*/stat)."""
    children = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                stat = fh.read()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    out, stack = [], [pid]
    while stack:
        for child in children.get(stack.pop(), ()):
            out.append(child)
            stack.append(child)
    return out


def _cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode("utf-8", "replace")
    except OSError:
        return ""


class RSSMonitor:
    """Polls this process's descendants: the peak RSS of each run host and Dask worker.

    Every ``interval`` seconds: the process tree (from /proc: a few ms, command lines
    read once per process), then each run host's and worker's VmHWM (its own peak). The
    first polls come sooner (20 ms, doubling up to ``interval``): a short batch's hosts
    can come and go within half a second, and VmHWM is only read while a host lives.
    """

    def __init__(self, interval=0.5):
        self.interval = interval
        self.peak = {}  # pid -> (kind, peak MB)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _poll(self):
        me = os.getpid()
        kinds = {}  # pid -> kind (None: not ours to watch)
        wait = 0.02
        while not self._stop.is_set():
            known = {}
            for pid in _descendants(me):
                if pid not in kinds:
                    cmd = _cmdline(pid)
                    kinds[pid] = ("run_host" if "_host_main" in cmd else "dask_worker"
                                  if "multiprocessing" in cmd or "dask" in cmd else None)
                if kinds[pid] is not None:
                    known[pid] = kinds[pid]
            for pid, kind in known.items():
                st = _proc_status(pid)
                if st is None:
                    continue
                old = self.peak.get(pid, (kind, 0.0))[1]
                self.peak[pid] = (kind, max(old, st[0], st[1]))
            self._stop.wait(wait)
            wait = min(self.interval, 2 * wait)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        return False

    def summary(self):
        out = {}
        for kind in ("run_host", "dask_worker"):
            vals = [mb for k, mb in self.peak.values() if k == kind]
            if vals:
                out[kind] = {"processes": len(vals), "peak_rss_mb_max": round(max(vals), 1),
                             "peak_rss_mb_each": sorted(round(v, 1) for v in vals)}
        return out


# --------------------------------------------------------------------------- batches

def _write_spec(path, n_runs, seed0=0, scenario=SCENARIO, fmus=None):
    """A batch spec of about ``n_runs`` runs; ``fmus``: component -> FMU ([fmus] table)."""
    controllers = CONTROLLERS[:max(1, min(len(CONTROLLERS), n_runs))]
    seeds = max(1, math.ceil(n_runs / len(controllers)))
    seed_list = ", ".join(str(seed0 + i) for i in range(seeds))
    text = (f'scenarios = ["{scenario}"]\ncontrollers = '
            f'[{", ".join(json.dumps(c) for c in controllers)}]\nseeds = [{seed_list}]\n')
    if fmus:
        text += "\n[fmus]\n" + "".join(f"{role} = {json.dumps(str(path))}\n"
                                        for role, path in fmus.items())
    Path(path).write_text(text)
    return len(controllers) * seeds


def _native_pair(ctx):
    """component -> path of both native FMUs, or None when either was not built."""
    if "plant_native" in ctx.fmus and "controller_native" in ctx.fmus:
        return {"plant": ctx.fmus["plant_native"], "controller": ctx.fmus["controller_native"]}
    return None


def _batch(ctx, label, n_runs, workers, dask_local, fmus=None):
    from orchestrator.study.batch import load_metrics, run_batch

    d = ctx.workdir / f"batch_{label}"
    spec = ctx.workdir / f"spec_{label}.toml"
    runs = _write_spec(spec, n_runs, fmus=fmus)
    load_before = load_average()
    with RSSMonitor() as mon:
        outcome = run_batch(str(spec), str(d), runner="fmu", workers=workers,
                            dask_local=dask_local, progress=False)
    df = load_metrics(str(d))
    wall = df["wall_time"].astype(float)
    res = {"runs": runs, "ran": outcome.ran, "ok": outcome.ok, "failed": outcome.failed,
           "workers": workers, "elapsed_s": outcome.elapsed, "runs_per_s": outcome.rate,
           "run_wall_time_ms_median": float(wall.median() * 1e3),
           "overhead_ms_per_run": float(outcome.elapsed * workers / max(1, outcome.ran) * 1e3
                                        - wall.mean() * 1e3),
           "memory": mon.summary(), "load": {"before": load_before, "after": load_average()}}
    if outcome.failures:
        res["failures"] = dict(outcome.failures.most_common(3))
    shutil.rmtree(d, ignore_errors=True)
    return res


def _cluster_start(workers):
    """Seconds to start (and close) a LocalCluster like the batch's, with a client."""
    import logging

    from distributed import Client, LocalCluster

    t = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    client.wait_for_workers(workers)
    elapsed = time.perf_counter() - t
    client.close()
    cluster.close()
    return elapsed


def _efficiency(one, two):
    if not one or not two or not one.get("runs_per_s") or not two.get("runs_per_s"):
        return None
    return two["runs_per_s"] / (2.0 * one["runs_per_s"])


def _duration_scaling(ctx):
    """Whole-run wall time (our master, Python FMUs) against the simulated duration."""
    import numpy as np

    import orchestrator
    from plant_fmu.core import load_scenario

    base = load_scenario(SCENARIO)
    rows = []
    for _ in range(ctx.p["duration_repeats"]):
        for duration in ctx.p["durations"]:
            k = duration / base.duration  # the whole scenario stretched in time
            points = ", ".join(f"[{t * k!r}, {x!r}]" for t, x in base.waypoints)
            text = (f'name = "{SCENARIO}_x{k:g}"\nduration = {duration!r}\n'
                    f"waypoints = [{points}]\n")
            t = time.perf_counter()
            res = orchestrator.run(text, CONTROLLER, SEED, fmus=ctx.pair)
            rows.append((duration, time.perf_counter() - t, res.config["n_steps"]))
    by = {}
    for duration, wall, n in rows:
        by.setdefault(duration, []).append((wall, n))
    # the minimum over the repeats: a run slowed by another process's burst says nothing
    # about how the run time scales
    points = [{"duration_s": d, "n_steps": v[0][1],
               "run_ms": min(w for w, _ in v) * 1e3,
               "run_ms_samples": [round(w * 1e3, 2) for w, _ in v]} for d, v in sorted(by.items())]
    x = np.array([p["duration_s"] for p in points])
    y = np.array([p["run_ms"] for p in points])
    out = {"scenario": f"{SCENARIO} stretched in time", "controller": CONTROLLER,
           "statistic": f"minimum over {ctx.p['duration_repeats']} repeats", "points": points}
    if len(points) >= 2:
        slope, intercept = np.polyfit(x, y, 1)
        fit = slope * x + intercept
        ss_res = float(((y - fit) ** 2).sum())
        ss_tot = float(((y - y.mean()) ** 2).sum())
        r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
        out.update(ms_per_simulated_s=float(slope), intercept_ms=float(intercept),
                   r_squared=r2, linear=bool(r2 >= 0.99),
                   max_relative_residual=float(np.max(np.abs(y - fit) / y)))
    return out


def _memory_vs_runs(ctx):
    """One run host (the batch's worker process) doing runs one after the other: its RSS
    after each run."""
    import numpy as np

    from orchestrator.study.batch import RunHost, load_spec, runner_spec

    n = ctx.p["memory_runs"]
    spec_path = ctx.workdir / "spec_memory.toml"
    _write_spec(spec_path, n, seed0=10_000)
    spec = load_spec(str(spec_path))
    host_spec, _ = runner_spec("fmu", spec)
    runs = spec.runs("fmu")[:n]
    host = RunHost(host_spec, stderr=subprocess.DEVNULL)
    series, statuses = [], []
    try:
        host.wait_ready()
        st = _proc_status(host.proc.pid)
        start_mb = st[0] if st else None
        for i, cfg in enumerate(runs, start=1):
            result = host.run(cfg)
            statuses.append(result["status"])
            st = _proc_status(host.proc.pid)
            if st is None:
                break
            series.append((i, st[0]))
    finally:
        host.close()
    out = {"runs": len(series), "rss_mb_before_first_run": start_mb,
           "ok": sum(s == "ok" for s in statuses),
           "series": [{"runs": i, "rss_mb": round(mb, 2)} for i, mb in series]}
    if len(series) >= 4:
        # the last 40 %: after the warm-up (the RSS climbs for the first few hundred runs,
        # then stays: cyclic garbage between full collections, allocator arenas)
        tail = series[int(len(series) * 0.6):]
        x = np.array([i for i, _ in tail], dtype=float)
        y = np.array([mb for _, mb in tail])
        slope = float(np.polyfit(x, y, 1)[0]) if np.ptp(x) > 0 else 0.0
        final = series[-1][1]
        projected = slope * TARGET_RUNS
        out.update(growth_kb_per_run_last_40_percent=slope * 1024.0,
                   rss_mb_after_first_run=series[0][1], rss_mb_final=final,
                   projected_growth_mb_over_10000_runs=projected,
                   flat=bool(projected <= FLAT_FRACTION * final) if len(series) >= MIN_MEMORY_RUNS
                   else None)
        if len(series) < MIN_MEMORY_RUNS:
            out["note"] = (f"fewer than {MIN_MEMORY_RUNS} runs: the RSS still climbs during "
                           "the first few hundred runs, too early to call it flat")
    return out


def section_batch(ctx, ten_thousand=False):
    p = ctx.p
    out = {"spec": f"{SCENARIO} x {', '.join(CONTROLLERS)} x seeds, through the FMUs "
                   "(orchestrator.study.batch.run_batch, runner 'fmu')",
           "cpus": len(os.sched_getaffinity(0))}
    # 1 and 2 workers alternately, `batch_rounds` times, the same runs per worker: each
    # round's efficiency compares two batches run seconds apart; the figures are medians
    rounds = []
    for r in range(p["batch_rounds"]):
        pair = {}
        for w in (1, 2):
            try:
                pair[str(w)] = _batch(ctx, f"local{w}_{r}", p["local_runs_per_worker"] * w, w,
                                      False)
            except Exception as exc:
                pair[str(w)] = not_available(reason(exc))
        pair["parallel_efficiency_2"] = _efficiency(pair.get("1"), pair.get("2"))
        rounds.append(pair)
    local = {}
    for w in ("1", "2"):
        ok = [pr[w] for pr in rounds if pr[w].get("runs_per_s")]
        if not ok:
            local[w] = rounds[0][w]
            continue
        median_rate = statistics.median(b["runs_per_s"] for b in ok)
        local[w] = dict(min(ok, key=lambda b: abs(b["runs_per_s"] - median_rate)))
        local[w]["runs_per_s"] = median_rate
        local[w]["runs_per_s_rounds"] = [round(b["runs_per_s"], 2) for b in ok]
    effs = [pr["parallel_efficiency_2"] for pr in rounds if pr["parallel_efficiency_2"]]
    local["parallel_efficiency_2"] = statistics.median(effs) if effs else None
    local["parallel_efficiency_2_rounds"] = [round(e, 3) for e in effs]
    local["statistic"] = (f"median over {p['batch_rounds']} rounds of 1 then 2 workers "
                          "(runs_per_s_rounds: each round's)")
    out["local"] = local
    if p["dask"]:
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            out["dask_local"] = not_available(f"dask[distributed] is not installed ({exc})")
        else:
            dask = {}
            for w in (1, 2):
                try:
                    r = _batch(ctx, f"dask{w}", p["dask_runs_per_worker"] * w, w, True)
                    start = _cluster_start(w)
                    r["cluster_start_s"] = start
                    r["runs_per_s_after_start"] = r["ran"] / max(1e-9, r["elapsed_s"] - start)
                    dask[str(w)] = r
                except Exception as exc:
                    dask[str(w)] = not_available(reason(exc))
            dask["parallel_efficiency_2"] = _efficiency(dask.get("1"), dask.get("2"))
            one, two = dask.get("1", {}), dask.get("2", {})
            if one.get("runs_per_s_after_start") and two.get("runs_per_s_after_start"):
                dask["parallel_efficiency_2_after_start"] = (
                    two["runs_per_s_after_start"] / (2.0 * one["runs_per_s_after_start"]))
            dask["note"] = ("elapsed includes starting the LocalCluster; cluster_start_s is a "
                            "separate start and close of the same cluster")
            out["dask_local"] = dask
    else:
        out["dask_local"] = not_available(f"not run in the {ctx.profile!r} profile")
    out["duration_scaling"] = _duration_scaling(ctx)
    out["memory_vs_runs"] = _memory_vs_runs(ctx)
    two = local.get("2", {})
    if ten_thousand:
        r = _batch(ctx, "tenk", TARGET_RUNS, 2, False)
        out["ten_thousand"] = {"method": "measured: the whole 10,000-run batch, 2 local workers",
                               "seconds": r["elapsed_s"], "runs_per_s": r["runs_per_s"],
                               "batch": r}
    elif two.get("runs_per_s"):
        out["ten_thousand"] = {
            "method": f"extrapolated from {two['ran']}-run batches at 2 local workers "
                      f"(median runs/s, start-up included)",
            "seconds": TARGET_RUNS / two["runs_per_s"], "runs_per_s": two["runs_per_s"]}
    else:
        out["ten_thousand"] = not_available("the 2-worker batch did not run")
    out["ten_thousand_native"] = _ten_thousand_native(ctx, ten_thousand)
    return out


def _ten_thousand_native(ctx, ten_thousand):
    """10,000 runs of scenario1 through both native FMUs at 2 local workers: the whole
    batch with ``ten_thousand``, else extrapolated from ``native_runs_per_worker`` x 2."""
    pair = _native_pair(ctx)
    if pair is None:
        return not_available("no TableHumanPlantNative.fmu or HapticControllerNative.fmu "
                             "(phri-cosim build makes them when a C compiler is found)")
    n = TARGET_RUNS if ten_thousand else 2 * ctx.p["native_runs_per_worker"]
    try:
        r = _batch(ctx, "native", n, 2, False, fmus=pair)
    except Exception as exc:
        return not_available(reason(exc))
    if r["ok"] != r["runs"]:
        return not_available(f"{r['failed']} of {r['runs']} native runs failed: "
                             f"{r.get('failures')}")
    if ten_thousand:
        return {"method": "measured: the whole 10,000-run batch through both native FMUs, "
                          "2 local workers", "seconds": r["elapsed_s"],
                "runs_per_s": r["runs_per_s"], "batch": r}
    return {"method": f"extrapolated from a {r['ran']}-run batch through both native FMUs "
                      "at 2 local workers (start-up included)",
            "seconds": TARGET_RUNS / r["runs_per_s"], "runs_per_s": r["runs_per_s"], "batch": r}


def print_batch(echo, b):
    echo(f"\n3. batch throughput ({b['spec']}), {b['cpus']} CPUs")
    for kind in ("local", "dask_local"):
        entry = b.get(kind, {})
        if entry.get("available") is False:
            echo(f"   {kind:10s} not available: {entry['reason']}")
            continue
        for w in ("1", "2"):
            v = entry.get(w, {})
            if v.get("available") is False:
                echo(f"   {kind:10s} {w} worker(s): not available: {v['reason']}")
                continue
            mem = v["memory"].get("run_host", {})
            echo(f"   {kind:10s} {w} worker(s): {v['ran']:5d} runs in {v['elapsed_s']:7.1f} s = "
                 f"{v['runs_per_s']:6.2f} runs/s (run {v['run_wall_time_ms_median']:.0f} ms, "
                 f"overhead {v['overhead_ms_per_run']:.0f} ms/run), peak RSS per worker "
                 f"{mem.get('peak_rss_mb_max', float('nan')):.0f} MB")
        eff = entry.get("parallel_efficiency_2")
        if eff is not None:
            each = entry.get("parallel_efficiency_2_rounds")
            rounds = f" (rounds: {', '.join(f'{e:.0%}' for e in each)})" if each else ""
            echo(f"   {kind:10s} parallel efficiency at 2 workers: {eff:.0%}{rounds}")
        eff = entry.get("parallel_efficiency_2_after_start")
        if eff is not None:
            starts = ", ".join(f"{entry[w]['cluster_start_s']:.1f} s" for w in ("1", "2"))
            echo(f"   {kind:10s} ... without the cluster start-up ({starts}): {eff:.0%}")
    ds = b["duration_scaling"]
    pts = ", ".join(f"{p['duration_s']:g} s: {p['run_ms']:.0f} ms" for p in ds["points"])
    echo(f"   run time vs duration: {pts}")
    if "r_squared" in ds:
        echo(f"     fit {ds['ms_per_simulated_s']:.2f} ms per simulated s + "
             f"{ds['intercept_ms']:.1f} ms, r^2 = {ds['r_squared']:.4f} "
             f"({'linear' if ds['linear'] else 'NOT linear'})")
    mv = b["memory_vs_runs"]
    if "growth_kb_per_run_last_40_percent" in mv:
        verdict = {True: "flat", False: "NOT flat", None: "too few runs to judge"}[mv["flat"]]
        echo(f"   worker RSS vs runs: {mv['rss_mb_after_first_run']:.1f} MB after 1 run, "
             f"{mv['rss_mb_final']:.1f} MB after {mv['runs']}; "
             f"{mv['growth_kb_per_run_last_40_percent']:.2f} KB/run over the last 40 % "
             f"-> {mv['projected_growth_mb_over_10000_runs']:.1f} MB over 10,000 runs "
             f"({verdict})")
    for key, label in (("ten_thousand", "10,000 runs"),
                       ("ten_thousand_native", "10,000 runs, native FMUs")):
        tk = b.get(key, {})
        if tk.get("available") is False:
            echo(f"   {label}: not available: {tk['reason']}")
        elif tk:
            echo(f"   {label}: {tk['seconds']:.0f} s = {tk['runs_per_s']:.1f} runs/s "
                 f"({tk['method']})")


