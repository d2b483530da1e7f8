"""A corpus of hostile inputs and faults, one CLI process each: every case gives its contract
exit code with a one-line message and no traceback, leaves the files it was given as they
were (checksums before and after), and leaves nothing in a temp folder of its own."""

import hashlib
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SPEC = 'scenarios = ["scenario1"]\ncontrollers = ["SIC"]\nseeds = 1\n'
TUNE = ('trials = 1\nscenarios = ["scenario1"]\n[space]\n"controller.kp_ifc" = [0.5, 3.0]\n')


def cli(args, tmp_path, timeout=300):
    """``phri-cosim ARGS`` in ``tmp_path`` with TMPDIR a fresh empty folder; returns the
    completed process and what the temp folder holds afterwards."""
    tmp = tmp_path / "tmpdir"
    tmp.mkdir(exist_ok=True)
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=os.pathsep.join(
        [ROOT, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], cwd=tmp_path,
                          env=env, capture_output=True, timeout=timeout)
    return proc, sorted(os.listdir(tmp))


def digests(root):
    """sha256 of every file under ``root`` except the temp folder."""
    out = {}
    for base, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "tmpdir"]
        for name in files:
            path = os.path.join(base, name)
            if os.path.isfile(path):
                with open(path, "rb") as fh:
                    out[os.path.relpath(path, root)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def _broken_ssp(tmp):
    import zipfile
    with zipfile.ZipFile(tmp / "broken.ssp", "w") as zf:
        zf.writestr("SystemStructure.ssd", "<not xml")


def _deep(tmp):
    (tmp / "deep.toml").write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")


def _finished_batch_with_a_bad_byte(tmp):
    (tmp / "spec.toml").write_text(SPEC)
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "batch", "spec.toml", "--out",
                    "out", "--in-process", "--quiet", "--workers", "1"], cwd=tmp, check=True,
                   capture_output=True, env=dict(os.environ, PYTHONPATH=ROOT))
    with open(tmp / "out" / "metrics.csv", "ab") as fh:
        fh.write(b"x\xff,1\n")


EMPTY_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0"
    name="empty">
  <ssd:System name="empty"/>
  <ssd:DefaultExperiment startTime="0" stopTime="12"/>
</ssd:SystemStructureDescription>
"""


# (id, set-up, argv, exit code, text the one-line message holds)
CASES = [
    ("batch-spec-not-utf8", lambda t: (t / "s.toml").write_bytes(SPEC.encode() + b"# \xff\n"),
     ["batch", "s.toml", "--out", "o", "--in-process"], 2, "is not UTF-8 text"),
    ("tune-spec-not-utf8", lambda t: (t / "s.toml").write_bytes(TUNE.encode() + b"# \xff\n"),
     ["tune", "s.toml", "--out", "o"], 2, "is not UTF-8 text"),
    ("scenario-not-utf8", lambda t: (t / "sc.toml").write_bytes(b'name = "\xff"\n'),
     ["run", "--scenario", "sc.toml", "--controller", "VIC", "--in-process", "--out", "o"], 2,
     "is not UTF-8 text"),
    ("batch-spec-nested-100k", _deep, ["batch", "deep.toml", "--out", "o"], 2,
     "nested too deeply"),
    ("tune-spec-nested-100k", _deep, ["tune", "deep.toml", "--out", "o"], 2,
     "nested too deeply"),
    ("scenario-nested-100k", _deep,
     ["run", "--scenario", "deep.toml", "--controller", "VIC", "--in-process", "--out", "o"], 2,
     "nested too deeply"),
    ("resume-with-a-bad-byte", _finished_batch_with_a_bad_byte,
     ["batch", "spec.toml", "--out", "out", "--in-process", "--quiet"], 2,
     "line 3 is not UTF-8 text"),
    ("batch-run-timeout-overflow", lambda t: (t / "s.toml").write_text(SPEC),
     ["batch", "s.toml", "--out", "o", "--in-process", "--run-timeout", "1e7"], 2,
     "more than the limit of 1e+06 s"),
    ("run-run-timeout-overflow", None,
     ["run", "--scenario", "scenario1", "--controller", "VIC", "--out", "o", "--run-timeout",
      "1e7"], 2, "more than the limit of 1e+06 s"),
    ("fifo-as-a-system", lambda t: os.mkfifo(t / "x.ssp"), ["info", "x.ssp"], 2,
     "is not a regular file or a directory"),
    ("fifo-simulated", lambda t: os.mkfifo(t / "x.ssp"), ["simulate", "x.ssp", "--out", "o"],
     2, "is not a regular file or a directory"),
    ("directory-as-an-fmu", lambda t: (t / "d").mkdir(),
     ["run", "--scenario", "scenario1", "--controller", "VIC", "--fmu", "plant=d", "--out",
      "o"], 2, "a directory, not an .fmu file"),
    ("spec-over-the-run-limit", lambda t: (t / "s.toml").write_text(
        'scenarios = ["scenario1"]\ncontrollers = ["SIC", "VIC"]\nseeds = 500001\n'),
     ["batch", "s.toml", "--out", "o", "--in-process"], 2, "expands to 1000002 runs"),
    ("ssp-with-a-broken-ssd", _broken_ssp, ["simulate", "broken.ssp", "--out", "o"], 2,
     "broken.ssp!/SystemStructure.ssd: not well-formed XML"),
    ("system-of-0-components", lambda t: (t / "e.ssd").write_text(EMPTY_SSD),
     ["simulate", "e.ssd", "--out", "o"], 2, "the system has no components"),
    ("tune-workers-0", lambda t: (t / "s.toml").write_text(TUNE),
     ["tune", "s.toml", "--out", "o", "--workers", "0"], 2, "--workers must be an integer"),
]


@pytest.mark.parametrize("name, setup, args, code, text", CASES, ids=[c[0] for c in CASES])
def test_a_hostile_input_is_one_line_its_exit_code_and_loses_nothing(tmp_path, name, setup,
                                                                     args, code, text):
    if setup is not None:
        setup(tmp_path)
    before = digests(tmp_path)
    proc, left = cli(args, tmp_path)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == code, err
    assert "Traceback" not in err and text in err
    assert "phri-ssp-" not in err and "phri-fmus-" not in err  # the user's files, named
    assert len([line for line in err.splitlines() if line.strip()]) <= 3, err
    assert len(err) < 2000  # no 200 KB echo of an input
    after = digests(tmp_path)
    assert {k: v for k, v in after.items() if k in before} == before  # nothing changed
    assert left == []


def test_a_step_count_of_300_digits_is_said_in_a_few(tmp_path, built_fmus):
    proc, left = cli(["run", "--scenario", "scenario1", "--controller", "VIC", "--fmu",
                      f"plant={built_fmus['plant']}", "--fmu",
                      f"controller={built_fmus['controller']}", "--step", "1e-300", "--check"],
                     tmp_path)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 2 and "about 1.2e+301 steps of 1e-300 s" in err, err
    assert "Traceback" not in err and len(err) < 2000 and left == []


def test_a_non_utf8_out_is_refused_before_anything_is_written(tmp_path):
    out = os.fsdecode(b"o\xff")
    proc, left = cli(["run", "--scenario", "scenario1", "--controller", "VIC", "--in-process",
                      "--out", out], tmp_path)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 2 and "is not a UTF-8 name" in err and "Traceback" not in err
    assert not os.path.exists(tmp_path / out) and left == []


RAW_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class {name}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time > 0.5:
            {body}
        self.y = current_time
        return True
'''


def _faulty_fmu(tmp_path, name, body):
    script = tmp_path / f"{name.lower()}.py"
    script.write_text(RAW_SLAVE.format(name=name, body=body))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d",
                    str(tmp_path)], capture_output=True, check=True, timeout=300, cwd=tmp_path)
    return str(tmp_path / f"{name}.fmu")


@pytest.mark.parametrize("name, body, watchdog, status", [
    ("Crashing", "import ctypes; ctypes.string_at(0)", ["--run-timeout", "3"],
     "crashed: the run host was killed by SIGSEGV"),
    ("Crashing", "import ctypes; ctypes.string_at(0)", [],
     "crashed: the run host was killed by SIGSEGV"),
    ("Hanging", "while True: pass", ["--run-timeout", "3"],
     "timeout: the run exceeded --run-timeout 3 s"),
], ids=["crashing-under-run-timeout", "crashing", "hanging-under-run-timeout"])
def test_a_crashing_or_hanging_fmu_is_an_fmu_error_with_run_json(tmp_path, name, body, watchdog,
                                                                 status):
    """A Python FMU's crash in its embedded interpreter (the same process as the master):
    with or without --run-timeout the run host dies, not the verb."""
    fmu = _faulty_fmu(tmp_path, name, body)
    proc, left = cli(["simulate", fmu, "--stop-time", "2", *watchdog, "--out", "o"],
                     tmp_path, timeout=120)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 3, err
    assert status in err and f"{name}.fmu" in err and "Traceback" not in err
    record = json.loads((tmp_path / "o" / "run.json").read_text())
    assert record["complete"] is False and record["status"].startswith(status)
    assert left == []  # the run host's temp folder (the FMU extracted) is gone


# -- the exit-code rule for FMU files (docs/architecture.md, "Errors and exit codes"): a
# file that is not a usable FMU archive is a usage error (2), found before any of its code
# runs; an FMU whose code runs and fails (its shared library, its FMI calls) is 3

def _fmu_cases():
    import security_fmus as sf

    def garbage(t):
        (t / "garbage.fmu").write_bytes(b"PK\x03\x04 not really a zip")
        return t / "garbage.fmu"

    def corrupt_member(t):
        src = sf.edited(sf.fault_fmu(), "fault_big", add=[("resources/data.bin", b"A" * 50_000)])
        raw = bytearray(src.read_bytes())
        at = raw.find(b"resources/data.bin") + len("resources/data.bin") + 20
        raw[at:at + 8] = b"\xff" * 8  # inside the member's compressed data
        (t / "corrupt.fmu").write_bytes(bytes(raw))
        return t / "corrupt.fmu"

    def guid(xml):
        return xml.replace(sf.FAULT_GUID, "{00000000-0000-4000-8000-000000000000}")

    return [
        ("not-a-zip", garbage, 2, "garbage.fmu: not a readable FMU"),
        ("a-corrupt-member", corrupt_member, 2, "member 'resources/data.bin' is corrupt"),
        ("no-binary-for-this-platform",
         lambda t: sf.edited(sf.fault_fmu(), "fault_nobinary", drop=("binaries/",)), 2,
         "has no binaries/linux64/fault.so for this platform"),
        ("a-binary-that-is-not-a-library",
         lambda t: sf.edited(sf.fault_fmu(), "fault_badso", drop=("binaries/",),
                             add=[("binaries/linux64/fault.so", b"not a shared library")]), 3,
         "cannot load its shared library"),
        ("instantiate-refuses-it",
         lambda t: sf.edited(sf.fault_fmu(), "fault_guid", edit_xml=guid), 3,
         "fmi2Instantiate failed"),
        ("it-crashes", lambda t: sf.fault_fmu(), 3,
         "crashed: the run host was killed by SIGSEGV"),
    ]


FMU_CASES = ["not-a-zip", "a-corrupt-member", "no-binary-for-this-platform",
             "a-binary-that-is-not-a-library", "instantiate-refuses-it", "it-crashes"]


@pytest.mark.parametrize("case", FMU_CASES)
def test_an_unreadable_fmu_file_is_2_and_a_failing_fmu_is_3(tmp_path, case):
    from tools import need

    need("cc")
    name, make, code, text = next(c for c in _fmu_cases() if c[0] == case)
    fmu = make(tmp_path)
    proc, left = cli(["simulate", str(fmu), "--stop-time", "0.5", "--param", "fault=5",
                      "--out", "o"], tmp_path, timeout=120)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == code, err
    assert text in err and "Traceback" not in err
    assert "phri-fmus-" not in err and "phri-host-" not in err  # the user's file, named
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1, err
    record = tmp_path / "o" / "run.json"
    # an FMU that failed has its run.json; a file refused before the run has no folder
    assert record.is_file() == (code == 3), err
    assert left == []
