"""Our master against fmpy on a folder of FMUs: the check docs/interop.md asks owners of
other tools' FMUs to run ("Checking your FMUs against fmpy").

    python -m doctools.against_fmpy DIR [--out REPORT.md] [--input-dir D] [--json F]
                                        [--timeout S]

Every ``*.fmu`` under DIR (recursively) runs twice, each time in a child process of its
own with a timeout (a segfaulting or hanging FMU costs its own verdict, never the
others'): through our single-FMU path (``orchestrator.engine.single.simulate_fmu``, the
code of ``phri-cosim simulate MODEL.fmu``) and through ``fmpy.simulate_fmu``, with the
same settings given explicitly to both (``settings``):

- Co-Simulation when the FMU has it, else Model Exchange (fmpy's choice);
- start and stop time from the DefaultExperiment, else 0 and start + 1 s;
- the output interval (ours: the communication step) from the DefaultExperiment's
  stepSize as it is, else fmpy's default for the interface;
- the relative tolerance from the DefaultExperiment, else fmpy's 1e-5, for Model
  Exchange (Co-Simulation: fmpy gives the DefaultExperiment's to fmi2SetupExperiment,
  ours no tolerance);
- the input file ``NAME_in.csv`` beside ``NAME.fmu``, else in ``--input-dir``
  (the Reference-FMUs convention), when there is one;
- the variables: the reference's columns when there is a reference, else the FMU's
  outputs (fmpy's default).

The band (``compare``): with a reference result ``NAME_ref.csv`` beside the FMU, each
simulator's result is compared with it; without one, ours is compared with fmpy's
result as the reference. For each of the reference's variables y_ref,

    |y(t) - y_ref(t)| <= 1e-3 * (max(y_ref) - min(y_ref)) + 1e-6

at every reference time point t that is not an event instant. An event instant is a
time stamp written twice (left then right limit), in the reference or in the result;
reference points within ``EVENT_CLOSE`` of one are skipped, because at an event the
value is a matter of which limit. y(t) is the result interpolated linearly between its
last row at or before t and its first row after t, so that across an event the right
limit before and the left limit after are the ends of the segment. A result that does
not reach the reference's last time point, lacks a variable, or has a NaN there fails.

Verdict per FMU and simulator: ``passes``, ``fails`` (out of the band; the worst
variable named), ``errors`` (an exception, an incomplete run, a crash or the timeout);
without a reference fmpy ``passes`` when it runs (it is the reference) and ours is
``unchecked`` when fmpy errors. The last line counts the FMUs where fmpy passes and ours
does not; exit code 1 when that count is > 0, 0 when it is 0, 2 for usage errors.
"""

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

RELATIVE_BAND = 1e-3  # of the reference's range
ABSOLUTE_BAND = 1e-6
EVENT_CLOSE = 1e-9  # relative (to max(1, |t|)): a reference point this close to an event instant
MAX_INTERVALS = 1000  # fmpy doubles its default output interval while it gives more
ME_TOLERANCE = 1e-5  # fmpy's relative tolerance of Model Exchange
DEFAULT_TIMEOUT = 300.0  # s per FMU and simulator
SIMULATORS = ("ours", "fmpy")
ROOT = Path(__file__).resolve().parents[1]


class UsageError(Exception):
    """A bad command line: exit code 2."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM of the harness: its children are killed, exit 128 + signal."""

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


# -- settings -------------------------------------------------------------------------------

def settings(fmu, reference=None, input_file=None):
    """The settings both simulators get for ``fmu`` (a dict, JSON-ready)."""
    from fmpy import read_model_description
    from fmpy.simulation import auto_interval

    md = read_model_description(str(fmu), validate=False)
    interface = "CS" if md.coSimulation is not None else "ME"
    de = md.defaultExperiment
    t0 = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    t1 = float(de.stopTime) if de is not None and de.stopTime is not None else t0 + 1.0
    if de is not None and de.stepSize is not None:
        interval = float(de.stepSize)  # as it is; fmpy's own defaults would double it
    elif interface == "CS":
        interval = float(auto_interval(t1 - t0))
    else:  # fmpy's Model Exchange default: its step size 10^(round(log10 T) - 3), doubled
        interval = float(10 ** (np.round(np.log10(t1 - t0)) - 3))
        while (t1 - t0) / interval > MAX_INTERVALS:
            interval *= 2
    rtol = float(de.tolerance) if de is not None and de.tolerance is not None else (
        ME_TOLERANCE if interface == "ME" else None)
    output = None
    if reference is not None:
        output = [c for c in _read_csv(reference)[0] if c != "time"]
    return {"fmu": str(Path(fmu).resolve()), "fmi_version": md.fmiVersion,
            "interface": interface, "start_time": t0,
            "stop_time": t1, "output_interval": interval, "relative_tolerance": rtol,
            "input_file": str(Path(input_file).resolve()) if input_file else None,
            "output": output}


# -- the two simulators, in a child process each ---------------------------------------------

def _simulate(simulator, s):
    """The result of ``simulator`` on settings ``s``: (names, 2-D array, time first)."""
    if simulator == "ours":
        from orchestrator.engine.single import simulate_fmu

        sim = simulate_fmu(s["fmu"], start_time=s["start_time"], stop_time=s["stop_time"],
                           step=s["output_interval"], relative_tolerance=s["relative_tolerance"],
                           input_file=s["input_file"],
                           output=s["output"], interface=s["interface"])
        if not sim.complete:
            raise RuntimeError(f"incomplete run: {type(sim.error).__name__}: {sim.error}")
        df = sim.timeseries
        return list(df.columns), df.to_numpy(dtype=float)
    import fmpy
    from fmpy.util import read_csv

    res = fmpy.simulate_fmu(
        s["fmu"], start_time=s["start_time"], stop_time=s["stop_time"],
        output_interval=s["output_interval"], relative_tolerance=s["relative_tolerance"],
        fmi_type="CoSimulation" if s["interface"] == "CS" else "ModelExchange",
        input=read_csv(s["input_file"]) if s["input_file"] else None, output=s["output"])
    names = list(res.dtype.names)
    return names, np.column_stack([np.asarray(res[n], dtype=float) for n in names])


def child_main(simulator, settings_json, result_path):
    """The child's work: the result as CSV at ``result_path``, or the error beside it."""
    try:
        names, data = _simulate(simulator, json.loads(settings_json))
        np.savetxt(result_path, data, delimiter=",", fmt="%.17g", header=",".join(names),
                   comments="")
    except Exception as exc:  # every failure is this simulator's verdict, reported as such
        Path(result_path + ".error").write_text(f"{type(exc).__name__}: {exc}",
                                                 encoding="utf-8")
        return 1
    return 0


@dataclass
class Run:
    """One simulator's run of one FMU: its result, or why there is none."""

    names: list = None
    data: np.ndarray = None
    error: str = None


_LIVE = set()  # the children running now (killed when the harness is interrupted)
_LIVE_LOCK = threading.Lock()
_STOPPING = False


def _kill(proc):
    """SIGKILL to the child's session, before it is reaped (the group is still its own)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def kill_children():
    """Stop every running child (Ctrl-C of the harness): no FMU is left running."""
    global _STOPPING
    with _LIVE_LOCK:
        _STOPPING = True
        live = list(_LIVE)
    for proc in live:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)


def run_child(simulator, s, timeout):
    """``simulator`` on settings ``s`` in a child process (its own session and temporary
    folder), killed after ``timeout`` s; a :class:`Run`."""
    tmp = tempfile.mkdtemp(prefix="phri-against-fmpy-")
    try:
        return _run_in(tmp, simulator, s, timeout)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _run_in(tmp, simulator, s, timeout):
    result = os.path.join(tmp, "result.csv")
    log = os.path.join(tmp, "log.txt")
    env = dict(os.environ, TMPDIR=tmp,
               PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get(
                   "PYTHONPATH", "").split(os.pathsep) if p]))
    with open(log, "wb") as out:
        with _LIVE_LOCK:
            if _STOPPING:
                raise Interrupted(signal.SIGTERM)
            proc = subprocess.Popen([sys.executable, "-m", "doctools.against_fmpy", "--child",
                                     simulator, json.dumps(s), result], cwd=tmp, env=env,
                                    stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            _LIVE.add(proc)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill(proc)
            code = None
        finally:
            with _LIVE_LOCK:
                _LIVE.discard(proc)
        if _STOPPING:
            raise Interrupted(signal.SIGTERM)
    if code is None:
        return Run(error=f"timeout: no result after {timeout:g} s; the child was killed")
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return Run(error=f"crashed: the child was killed by {name} (the FMU's native code)")
    if os.path.exists(result + ".error"):
        return Run(error=Path(result + ".error").read_text(encoding="utf-8").strip())
    if code != 0 or not os.path.exists(result):
        tail = Path(log).read_text(encoding="utf-8", errors="replace").strip().splitlines()
        return Run(error=f"exit code {code}: {tail[-1] if tail else 'no output'}")
    names, data = _read_csv(result)
    return Run(names, data)


# -- the band --------------------------------------------------------------------------------

def _read_csv(path):
    """(names, 2-D float array) of a CSV with a header row (quoted names allowed)."""
    import pandas as pd

    df = pd.read_csv(path, skipinitialspace=True)
    df.columns = [str(c).strip().strip('"') for c in df.columns]
    if not len(df.columns) or df.columns[0].lower() != "time":
        raise ValueError(f"{path}: the first column must be time, not {df.columns[:1].tolist()}")
    df = df.replace({"true": 1.0, "false": 0.0, True: 1.0, False: 0.0})
    names = ["time"] + list(df.columns[1:])
    return names, df.to_numpy(dtype=float)


def event_instants(t):
    """The time stamps written more than once (an event's left and right limits)."""
    t = np.asarray(t, dtype=float)
    return np.unique(t[1:][np.diff(t) == 0.0])


def interpolate(t, y, at):
    """y at the times ``at``: linear between the last row at or before and the first row
    after each (an event's right limit before, its left limit after)."""
    t, y, at = (np.asarray(a, dtype=float) for a in (t, y, at))
    j = np.searchsorted(t, at, side="right")  # the first row after
    i = np.clip(j - 1, 0, len(t) - 1)
    j = np.clip(j, 0, len(t) - 1)
    dt = t[j] - t[i]
    w = np.divide(at - t[i], dt, out=np.zeros_like(at), where=dt > 0)
    return y[i] + w * (y[j] - y[i])


@dataclass
class Verdict:
    verdict: str  # passes / fails / errors / unchecked
    detail: str = ""
    worst: dict = field(default_factory=dict)  # variable -> max |error| / band


def compare(run, ref_names, ref):
    """The verdict of ``run`` against the reference (names, array with time first)."""
    if run.error is not None:
        return Verdict("errors", run.error)
    t_ref = ref[:, 0]
    t = run.data[:, 0]
    if len(t) == 0 or np.any(np.diff(t) < 0):
        return Verdict("fails", "the result's time column is empty or decreases")
    span = max(1.0, abs(t_ref[-1]))
    if t[-1] < t_ref[-1] - EVENT_CLOSE * span:
        return Verdict("fails", f"the result ends at t = {t[-1]:g} s, the reference at "
                                f"{t_ref[-1]:g} s")
    events = np.concatenate([event_instants(t_ref), event_instants(t)])
    keep = np.ones(len(t_ref), dtype=bool)
    for e in events:
        keep &= np.abs(t_ref - e) > EVENT_CLOSE * max(1.0, abs(e))
    keep &= t_ref >= t[0] - EVENT_CLOSE * span
    worst, failed = {}, []
    for k, name in enumerate(ref_names):
        if name == "time":
            continue
        if name not in run.names:
            failed.append((math.inf, f"{name}: not in the result"))
            continue
        y_ref = ref[:, k]
        ok = keep & np.isfinite(y_ref)
        finite = y_ref[np.isfinite(y_ref)]
        band = RELATIVE_BAND * (float(finite.max() - finite.min()) if len(finite) else 0.0) \
            + ABSOLUTE_BAND
        y = interpolate(t, run.data[:, run.names.index(name)], t_ref[ok])
        err = np.abs(y - y_ref[ok])
        if np.any(~np.isfinite(err)):
            failed.append((math.inf, f"{name}: NaN in the result"))
            continue
        ratio = float(err.max() / band) if len(err) else 0.0
        worst[name] = ratio
        if ratio > 1.0:
            at = float(t_ref[ok][int(err.argmax())])
            failed.append((ratio, f"{name}: {err.max():.3g} off at t = {at:g} s, band "
                                  f"{band:.3g} ({ratio:.3g} x)"))
    if failed:
        failed.sort(key=lambda f: -f[0])
        more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
        return Verdict("fails", failed[0][1] + more, worst)
    detail = f"{len(worst)} variables, {int(keep.sum())} points"
    if worst:
        name = max(worst, key=worst.get)
        detail += f"; worst {name}, {worst[name]:.2g} of the band"
    return Verdict("passes", detail, worst)


# -- the folder ------------------------------------------------------------------------------

def find_fmus(directory, input_dir=None):
    """[(fmu, input file or None, reference or None)] under ``directory``, sorted."""
    found = []
    for fmu in sorted(Path(directory).rglob("*.fmu")):
        if not fmu.is_file():
            continue
        stem = fmu.name[:-4]
        beside = fmu.with_name(f"{stem}_in.csv")
        other = Path(input_dir) / f"{stem}_in.csv" if input_dir else None
        inp = beside if beside.is_file() else other if other and other.is_file() else None
        ref = fmu.with_name(f"{stem}_ref.csv")
        found.append((fmu, inp, ref if ref.is_file() else None))
    return found


def prepare(fmu, input_file, reference):
    """The record of one FMU before it runs: its files and settings (None: unreadable)."""
    record = {"fmu": str(fmu), "input_file": str(input_file) if input_file else None,
              "reference": str(reference) if reference else None,
              "against": "reference" if reference else "fmpy", "settings": None}
    try:
        record["settings"] = settings(fmu, reference, input_file)
    except Exception as exc:  # an unreadable FMU or reference: neither simulator can run it
        msg = f"{type(exc).__name__}: {exc}"
        record.update(ours=asdict(Verdict("errors", msg)), fmpy=asdict(Verdict("errors", msg)))
    return record


def judge(record, runs):
    """``record`` with both verdicts from ``runs`` ({simulator: Run})."""
    if record["reference"] is not None:
        ref_names, ref = _read_csv(record["reference"])
        verdicts = {sim: compare(runs[sim], ref_names, ref) for sim in SIMULATORS}
    elif runs["fmpy"].error is not None:
        verdicts = {"fmpy": Verdict("errors", runs["fmpy"].error),
                    "ours": Verdict("errors", runs["ours"].error) if runs["ours"].error
                    else Verdict("unchecked", "fmpy has no result to compare with")}
    else:
        verdicts = {"fmpy": Verdict("passes", "it is the reference (no NAME_ref.csv)"),
                    "ours": compare(runs["ours"], runs["fmpy"].names, runs["fmpy"].data)}
    record.update({sim: asdict(verdicts[sim]) for sim in SIMULATORS})
    return record


def check_all(found, timeout, jobs, progress=None):
    """The records of ``found`` ([(fmu, input, reference)]), ``jobs`` children at a time."""
    records = [prepare(*f) for f in found]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [{sim: pool.submit(run_child, sim, r["settings"], timeout)
                    for sim in SIMULATORS} if r["settings"] is not None else None
                   for r in records]
        try:
            for r, fut in zip(records, futures, strict=True):
                if fut is not None:
                    judge(r, {sim: f.result() for sim, f in fut.items()})
                if progress is not None:
                    progress(r)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            kill_children()
            raise
    return records


def shortfall(records):
    """The FMUs where fmpy passes and ours does not (the acceptance count must be 0)."""
    return [r for r in records if r["fmpy"]["verdict"] == "passes"
            and r["ours"]["verdict"] != "passes"]


def markdown(records, directory):
    def cell(text):
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = [f"# Our master against fmpy: {directory}", "",
             f"Band: |y - y_ref| <= {RELATIVE_BAND:g} * (max(y_ref) - min(y_ref)) + "
             f"{ABSOLUTE_BAND:g} at the reference's time points that are not event instants.",
             "", "| FMU | FMI | interface | input | against | ours | fmpy | ours: detail | "
             "fmpy: detail |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in records:
        s = r.get("settings") or {}
        name = os.path.relpath(r["fmu"], directory)
        inp = Path(r["input_file"]).name if r["input_file"] else ""
        lines.append("| " + " | ".join(cell(x) for x in (
            name, s.get("fmi_version", "?"), s.get("interface", "?"), inp, r["against"],
            r["ours"]["verdict"], r["fmpy"]["verdict"],
            r["ours"]["detail"], r["fmpy"]["detail"])) + " |")
    missing = shortfall(records)
    counts = {sim: sum(r[sim]["verdict"] == "passes" for r in records) for sim in SIMULATORS}
    lines += ["", f"ours passes {counts['ours']}, fmpy passes {counts['fmpy']} of "
                  f"{len(records)} FMUs.", "",
              f"fmpy passes and ours does not: {len(missing)}"
              + (f" ({', '.join(os.path.relpath(r['fmu'], directory) for r in missing)})"
                 if missing else "")]
    return "\n".join(lines) + "\n"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--child"]:
        if len(argv) != 4:
            print("--child SIMULATOR SETTINGS_JSON RESULT_CSV", file=sys.stderr)
            return 2
        return child_main(*argv[1:])
    ap = argparse.ArgumentParser(prog="python -m doctools.against_fmpy",
                                 description="Run every FMU under DIR through our master and "
                                 "fmpy and compare both with NAME_ref.csv (or ours with fmpy).")
    ap.add_argument("directory", metavar="DIR")
    ap.add_argument("--out", metavar="REPORT.md", help="write the markdown report there too")
    ap.add_argument("--input-dir", metavar="D",
                    help="where NAME_in.csv is looked for when it is not beside NAME.fmu")
    ap.add_argument("--json", metavar="F", help="write the per-FMU records as JSON")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="S",
                    help=f"seconds per FMU and simulator (default {DEFAULT_TIMEOUT:g})")
    ap.add_argument("--jobs", type=int, default=2, metavar="N",
                    help="children at a time (each FMU runs twice; default 2)")
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        if not Path(args.directory).is_dir():
            raise UsageError(f"DIR {args.directory!r} is not a folder")
        if args.input_dir is not None and not Path(args.input_dir).is_dir():
            raise UsageError(f"--input-dir {args.input_dir!r} is not a folder")
        if not (math.isfinite(args.timeout) and args.timeout > 0):
            raise UsageError(f"--timeout {args.timeout!r}: give a number of seconds > 0")
        if args.jobs < 1:
            raise UsageError(f"--jobs {args.jobs}: give at least 1")
        found = find_fmus(args.directory, args.input_dir)
        if not found:
            raise UsageError(f"no *.fmu under {args.directory!r}")
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    def progress(r):
        print(f"{os.path.relpath(r['fmu'], args.directory)}: ours {r['ours']['verdict']}, "
              f"fmpy {r['fmpy']['verdict']}", file=sys.stderr, flush=True)

    def stop(signum, frame):
        raise Interrupted(signum)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        records = check_all(found, args.timeout, args.jobs, progress)
    except Interrupted as exc:  # every child is killed by now
        print(f"interrupted by {signal.Signals(exc.signum).name}: no report", file=sys.stderr)
        return 128 + exc.signum
    text = markdown(records, args.directory)
    sys.stdout.write(text)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    if args.json:
        Path(args.json).write_text(json.dumps({"records": records, "fmpy_passes_ours_not": [
            r["fmu"] for r in shortfall(records)]}, indent=2) + "\n", encoding="utf-8")
    return 1 if shortfall(records) else 0


if __name__ == "__main__":
    sys.exit(main())
