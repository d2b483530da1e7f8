"""``python -m doctools.against_fmpy DIR``: our master and fmpy on a folder of real FMUs
(the C FMUs of foreign_fmus, me_fmus and security_fmus), each compared with a closed-form
reference ``NAME_ref.csv`` or, without one, ours with fmpy; inputs from ``NAME_in.csv``;
a crashing FMU, a broken archive and an FMU off by 1 % among them."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import foreign_fmus as ff
import me_fmus as me
import numpy as np
import pytest
import security_fmus as sf
from tools import needs_compiler

from doctools import against_fmpy as af

pytestmark = needs_compiler  # the FMUs are compiled from C

ROOT = Path(__file__).resolve().parents[1]
T_EVENT = 0.275  # the switch FMU with u = 2: x = 2 t reaches 0.55 at t = 0.275


def tool(*args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    return subprocess.run([sys.executable, "-m", "doctools.against_fmpy", *map(str, args)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def copy(src, dst, edit_xml=None, drop=()):
    dst.parent.mkdir(parents=True, exist_ok=True)
    made = sf.edited(src, f"against_{dst.stem}", edit_xml=edit_xml, drop=drop)
    dst.write_bytes(made.read_bytes())
    return dst


def write_csv(path, names, *columns):
    rows = np.column_stack(columns)
    path.write_text(",".join(f'"{n}"' for n in names) + "\n"
                    + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in rows))


def counter_reference(path, scale=1.0):
    """The counter with u = 1 and h = 0.1: x = t (x += u h), F = 2 u, count = steps;
    x and F times ``scale``."""
    t = np.arange(11) * 0.1
    write_csv(path, ["time", "x", "F", "count"],
              t, scale * t, scale * (2.0 + 0 * t), np.arange(11))


def switch_reference(path):
    """The switch with u = 2: x = 2 t, then x' = -4 from x = 0.55 (t = 0.275), the event's
    left and right limits written twice, as the cross-check's reference files do."""
    grid = list(np.arange(11) * 0.1)
    t = np.array(sorted(grid + [T_EVENT, T_EVENT]))
    x = np.where(t < T_EVENT, 2.0 * t, 0.55 - 4.0 * (t - T_EVENT))
    mode = (t > T_EVENT).astype(float)
    mode[np.flatnonzero(t == T_EVENT)[1]] = 1.0  # the right limit
    write_csv(path, ["time", "x", "mode"], t, x, mode)


def mass_ramp_reference(path):
    """The mass (m = 1, d = 0.5, x = 1, v = 0) driven by F = t up to t = 1 s, then F = 1:
    v = 2 t - 4 + 4 e^(-t/2), x = 1 + t^2 - 4 t + 8 (1 - e^(-t/2)); after 1 s
    v = 2 + (v1 - 2) e^(-(t-1)/2), x = x1 + 2 (t - 1) + 2 (v1 - 2) (1 - e^(-(t-1)/2))."""
    t = np.arange(201) * 0.01
    v1, x1 = -2.0 + 4.0 * np.exp(-0.5), 1.0 + 1.0 - 4.0 + 8.0 * (1.0 - np.exp(-0.5))
    s = np.exp(-(t - 1.0) / 2.0)
    v = np.where(t <= 1.0, 2 * t - 4 + 4 * np.exp(-t / 2), 2 + (v1 - 2) * s)
    x = np.where(t <= 1.0, 1 + t**2 - 4 * t + 8 * (1 - np.exp(-t / 2)),
                 x1 + 2 * (t - 1) + 2 * (v1 - 2) * (1 - s))
    write_csv(path, ["time", "x", "v"], t, x, v)


def add_units(xml):
    return xml.replace("<DefaultExperiment", '<UnitDefinitions><Unit name="m/s"><BaseUnit m="1" '
                       's="-1"/></Unit><Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>'
                       "</UnitDefinitions>\n  <DefaultExperiment")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("against_fmpy")
    fmus, inputs = d / "fmus", d / "inputs"
    inputs.mkdir()
    copy(ff.counter_fmu(), fmus / "counter.fmu")
    counter_reference(fmus / "counter_ref.csv")
    # a planted bug: the counter's outputs 1 % below what its reference says
    copy(ff.counter_fmu(), fmus / "sub" / "counter_off.fmu")
    counter_reference(fmus / "sub" / "counter_off_ref.csv", scale=1.01)
    copy(ff.switch_fmu(), fmus / "switch.fmu")
    (fmus / "switch_in.csv").write_text("time,u\n0,2\n1,2\n")
    switch_reference(fmus / "switch_ref.csv")
    copy(me.mass_fmu(), fmus / "me_mass.fmu")
    (inputs / "me_mass_in.csv").write_text("time,F\n0,1\n2,1\n")
    copy(me.mass_fmu(), fmus / "mass_ramp.fmu")
    (fmus / "mass_ramp_in.csv").write_text("time,F\n0,0\n1,1\n2,1\n")
    mass_ramp_reference(fmus / "mass_ramp_ref.csv")
    copy(ff.counter_fmu(), fmus / "broken.fmu", drop=("binaries/",))
    copy(sf.fault_fmu(sf.FAULTS["segfault"]), fmus / "crash.fmu", add_units)  # in fmi2DoStep
    copy(ff.counter_fmu(), fmus / "counter_step03.fmu",
         lambda x: x.replace('stepSize="0.1"', 'stepSize="0.3"'))
    # a run shorter than one step: fmpy and ours take one step of stop - start
    copy(ff.counter_fmu(), fmus / "counter_short.fmu",
         lambda x: x.replace('stopTime="1" stepSize="0.1"', 'stopTime="0.2" stepSize="0.3"'))
    report, js = d / "report.md", d / "report.json"
    proc = tool(fmus, "--input-dir", inputs, "--out", report, "--json", js, "--timeout", 120)
    print(proc.stdout)  # the report (pytest -s shows it; docs/master.md quotes it)
    records = {Path(r["fmu"]).name: r for r in json.loads(js.read_text())["records"]}
    return proc, records, report.read_text(), fmus


def report_json(corpus):
    return corpus[3].parent / "report.json"


def verdicts(records, name):
    return records[name]["ours"]["verdict"], records[name]["fmpy"]["verdict"]


def test_every_fmu_has_both_verdicts(corpus):
    proc, records, report, _ = corpus
    assert sorted(records) == ["broken.fmu", "counter.fmu", "counter_off.fmu",
                               "counter_short.fmu", "counter_step03.fmu", "crash.fmu",
                               "mass_ramp.fmu", "me_mass.fmu", "switch.fmu"]
    assert proc.stdout == report  # the report is printed and written
    for name in records:
        assert f"| {name} |" in report or f"| sub/{name} |" in report


def test_closed_form_references_pass_both(corpus):
    _, records, _, _ = corpus
    r = records["counter.fmu"]
    assert verdicts(records, "counter.fmu") == ("passes", "passes")
    assert r["against"] == "reference"
    assert r["settings"]["interface"] == "CS" and r["settings"]["output_interval"] == 0.1
    for sim in ("ours", "fmpy"):
        assert set(r[sim]["worst"]) == {"x", "F", "count"}
        assert max(r[sim]["worst"].values()) < 1e-6  # x += u h is exact to rounding


def test_the_event_reference_and_the_input_file_beside_the_fmu(corpus):
    """The switch driven by u = 2 from switch_in.csv passes a reference with its event at
    t = 0.275 (with u = 1, its start value, x would be half the reference's)."""
    _, records, _, fmus = corpus
    r = records["switch.fmu"]
    assert r["input_file"] == str(fmus / "switch_in.csv")
    assert r["settings"]["interface"] == "ME" and r["settings"]["relative_tolerance"] == 1e-5
    assert verdicts(records, "switch.fmu") == ("passes", "passes")
    assert r["ours"]["detail"].startswith("2 variables, 11 points; worst ")  # 2 event rows skipped
    assert r["ours"]["worst"]["x"] < 0.1


def test_an_input_file_from_input_dir_and_ours_against_fmpy(corpus):
    _, records, _, fmus = corpus
    r = records["me_mass.fmu"]
    assert r["input_file"] == str(fmus.parent / "inputs" / "me_mass_in.csv")
    assert r["against"] == "fmpy" and r["reference"] is None
    assert verdicts(records, "me_mass.fmu") == ("passes", "passes")
    assert set(r["ours"]["worst"]) == {"x", "v"}


def test_a_ramp_input_against_its_closed_form(corpus):
    """F = t from mass_ramp_in.csv: ours sets the interpolated input with every
    fmi2SetTime (within 0.1 of the band); fmpy 0.3.32 sets a Model Exchange FMU's
    continuous inputs in its root function and after each output step, not in CVode's
    right-hand side, so an FMU without event indicators sees the input held between its
    output steps: 1.1e-2 m off, more than the band (0.9 mm). Why a reference beats
    fmpy as the yardstick."""
    _, records, _, _ = corpus
    r = records["mass_ramp.fmu"]
    assert r["against"] == "reference" and r["input_file"].endswith("mass_ramp_in.csv")
    assert verdicts(records, "mass_ramp.fmu") == ("passes", "fails")
    assert r["ours"]["worst"]["x"] < 0.1 and r["fmpy"]["worst"]["x"] > 5


def test_a_one_percent_error_fails_the_band(corpus):
    _, records, _, _ = corpus
    r = records["counter_off.fmu"]
    assert verdicts(records, "counter_off.fmu") == ("fails", "fails")
    # x = t against 1.01 t: 0.01 off at t = 1 s, band 1e-3 * 1.01 + 1e-6
    for sim in ("ours", "fmpy"):
        np.testing.assert_allclose(r[sim]["worst"]["x"], 0.01 / (1.01e-3 + 1e-6), rtol=1e-9)
        assert r[sim]["worst"]["count"] < 1e-6  # the exact one still passes
    assert r["ours"]["detail"].startswith("F: 0.02 off")  # F = 2.02, a constant: band 1e-6
    assert "(and 1 more)" in r["ours"]["detail"]


def test_a_crash_and_a_broken_archive_cost_only_their_own_verdicts(corpus):
    _, records, _, _ = corpus
    for sim in ("ours", "fmpy"):
        assert records["crash.fmu"][sim]["verdict"] == "errors"
        assert "killed by SIGSEGV" in records["crash.fmu"][sim]["detail"]
    assert verdicts(records, "broken.fmu") == ("errors", "errors")
    assert "binaries" in records["broken.fmu"]["ours"]["detail"]


def test_a_stop_time_off_the_grid_passes_both(corpus):
    """A stop time that is not a whole number of steps (stepSize 0.3, stop 1): fmpy steps a
    last, shorter step to it, and so does our master (docs/master.md); it used to end at
    t0 + n h = 0.9 s and fail the band there."""
    _, records, _, _ = corpus
    assert verdicts(records, "counter_step03.fmu") == ("passes", "passes")
    assert "ends at t =" not in records["counter_step03.fmu"]["ours"]["detail"]


def test_a_run_shorter_than_one_step_passes_both(corpus):
    """A run shorter than one step (stepSize 0.3, stop 0.2): fmpy takes one step of 0.2 s,
    and so does our master now (docs/master.md); its pre-flight check used to refuse it,
    the one FMU of this corpus that fmpy passed and ours did not."""
    proc, records, report, _ = corpus
    assert verdicts(records, "counter_short.fmu") == ("passes", "passes")
    assert records["counter_short.fmu"]["against"] == "fmpy"
    assert report.rstrip().splitlines()[-1] == "fmpy passes and ours does not: 0"
    assert proc.returncode == 0, proc.stderr
    assert json.loads((report_json(corpus)).read_text())["fmpy_passes_ours_not"] == []


def test_fmpy_passes_and_ours_does_not_is_counted_and_the_exit_code(corpus, monkeypatch,
                                                                   capsys, tmp_path):
    """The count and exit code 1, on the corpus's own records with one of ours made an
    error (no FMU of the corpus is one that fmpy passes and ours does not any more)."""
    _, _, _, fmus = corpus
    records = json.loads(report_json(corpus).read_text())["records"]
    for r in records:
        if Path(r["fmu"]).name == "counter_short.fmu":
            r["ours"] = {"verdict": "errors", "detail": "planted for this test"}
    monkeypatch.setattr(af, "check_all", lambda found, timeout, jobs, progress=None: records)
    monkeypatch.setattr(af.signal, "signal", lambda signum, handler: None)  # left as it is
    js = tmp_path / "planted.json"
    assert af.main([str(fmus), "--json", str(js)]) == 1
    out = capsys.readouterr().out
    assert out.rstrip().splitlines()[-1] == \
        "fmpy passes and ours does not: 1 (counter_short.fmu)"
    listed = json.loads(js.read_text())["fmpy_passes_ours_not"]
    assert [Path(f).name for f in listed] == ["counter_short.fmu"]


def test_exit_code_0_and_usage_errors(tmp_path):
    copy(ff.counter_fmu(), tmp_path / "ok" / "counter.fmu")
    counter_reference(tmp_path / "ok" / "counter_ref.csv")
    proc = tool(tmp_path / "ok")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.rstrip().endswith("fmpy passes and ours does not: 0")
    (tmp_path / "empty").mkdir()
    for args in ([tmp_path / "empty"], [tmp_path / "nowhere"],
                 [tmp_path / "ok", "--input-dir", tmp_path / "nowhere"], []):
        proc = tool(*args)
        assert proc.returncode == 2, args
        assert proc.stdout == ""


def test_a_hanging_fmu_is_killed_at_the_timeout(tmp_path):
    """fault 4: the first fmi2DoStep sleeps an hour in C; both children are killed (their
    sessions: nothing is left running) and the verdicts say so."""
    fmu = copy(sf.fault_fmu(sf.FAULTS["sleep"]), tmp_path / "hang" / "hang.fmu", add_units)
    js = tmp_path / "hang.json"
    proc = tool(tmp_path / "hang", "--timeout", 8, "--json", js)
    assert proc.returncode == 0, proc.stdout + proc.stderr  # fmpy does not pass either
    (r,) = json.loads(js.read_text())["records"]
    for sim in ("ours", "fmpy"):
        assert r[sim]["verdict"] == "errors"
        assert r[sim]["detail"] == "timeout: no result after 8 s; the child was killed"
    assert running(fmu) == []


def running(fmu):
    """The pids of the processes whose command line names ``fmu`` (the children)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if str(fmu).encode() in cmdline.read_bytes():
                found.append(int(cmdline.parent.name))
        except OSError:
            continue
    return found


def test_sigterm_kills_the_children_and_exits_143(tmp_path):
    fmu = copy(sf.fault_fmu(sf.FAULTS["sleep"]), tmp_path / "hang" / "hang.fmu", add_units)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    proc = subprocess.Popen([sys.executable, "-m", "doctools.against_fmpy",
                             str(tmp_path / "hang"), "--timeout", "120"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(running(fmu)) < 2 and time.monotonic() < deadline:  # both children
            time.sleep(0.2)
        assert len(running(fmu)) == 2
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted by SIGTERM: no report" in err and out == ""
    assert running(fmu) == []


def test_interpolation_across_an_event_and_the_skipped_instants():
    t = np.array([0.0, 1.0, 1.0, 2.0])
    y = np.array([0.0, 1.0, 5.0, 6.0])
    # the right limit before, the left limit after: never a mix of the two limits
    np.testing.assert_allclose(af.interpolate(t, y, [0.5, 1.5, 2.0]), [0.5, 5.5, 6.0])
    ref = np.column_stack([[0.0, 0.5, 1.0, 1.0, 1.5, 2.0], [0.0, 0.5, 1.0, 5.0, 5.5, 6.0]])
    run = af.Run(["time", "y"], np.column_stack([t, y]))
    v = af.compare(run, ["time", "y"], ref)
    assert v.verdict == "passes" and v.detail == "1 variables, 4 points; worst y, 0 of the band"
    # the same result without its event rows: a straight line from 1 to 6 fails at 1.5
    smooth = af.Run(["time", "y"], np.column_stack([[0.0, 1.0, 2.0], [0.0, 1.0, 6.0]]))
    v = af.compare(smooth, ["time", "y"], ref)
    assert v.verdict == "fails" and "off at t = 1.5 s" in v.detail


def test_the_settings_from_the_default_experiment_else_fmpys_defaults(tmp_path):
    import re

    def without_de(xml):
        return re.sub(r"<DefaultExperiment[^>]*/>", "", xml)

    cs = af.settings(copy(ff.counter_fmu(), tmp_path / "cs.fmu", without_de))
    me_ = af.settings(copy(me.cos_fmu(), tmp_path / "me.fmu", without_de))
    # fmpy's defaults over 1 s: CS auto_interval(1) = 2 ms; ME its step size 1 ms
    assert (cs["interface"], cs["start_time"], cs["stop_time"]) == ("CS", 0.0, 1.0)
    assert cs["output_interval"] == 0.002 and cs["relative_tolerance"] is None
    assert me_["interface"] == "ME" and me_["output_interval"] == 0.001
    assert me_["relative_tolerance"] == 1e-5
    own = af.settings(copy(me.cos_fmu(), tmp_path / "own.fmu", lambda x: re.sub(
        r"<DefaultExperiment[^>]*/>", '<DefaultExperiment startTime="1" stopTime="11" '
        'stepSize="1e-4" tolerance="1e-7"/>', x)))
    # the DefaultExperiment's, the step not doubled to fewer than 1000 intervals
    assert (own["start_time"], own["stop_time"], own["output_interval"],
            own["relative_tolerance"]) == (1.0, 11.0, 1e-4, 1e-7)
