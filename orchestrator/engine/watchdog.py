"""A run in a child process watched from outside: ``--run-timeout`` of ``run`` and ``simulate``.

An FMU's C code that spins or crashes cannot be stopped or survived from inside the
process: SIGTERM waits for it forever, a SIGSEGV takes the process with it. With
``--run-timeout S`` the verb runs in a child process (the same command line, marked by
``PHRI_COSIM_RUN_HOST`` so that it runs the work itself), with a temporary folder of its
own; this process only watches it:

- past ``S`` seconds it kills the child (SIGKILL, which no FMU code can defer), and the
  verb fails as an FMU error (exit 3) with ``DIR/run.json`` saying ``timeout``;
- a child killed by a signal (an FMU that crashed) is an FMU error too, ``run.json``
  naming the signal;
- Ctrl-C and SIGTERM are passed on to the child, which stops at its next step and writes
  ``run.json`` ``interrupted`` itself (exit 130/143);
- the child's temporary folder is removed whatever happened.
"""

import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from . import outdir
from .errors import ConfigError, FMUError

HOST_ENV = "PHRI_COSIM_RUN_HOST"
MAX_RUN_TIMEOUT = 1e6  # s; the waits take milliseconds in a C int


def check_timeout(t):
    """``--run-timeout``: None, or a finite number of seconds in (0, 1e6]."""
    if t is None:
        return None
    if not (isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
            and t > 0):
        raise ConfigError(f"--run-timeout must be a finite number of seconds > 0, got {t!r}")
    if t > MAX_RUN_TIMEOUT:
        raise ConfigError(f"--run-timeout {t:g} s is more than the limit of "
                          f"{MAX_RUN_TIMEOUT:g} s (11.6 days); give less, or no timeout")
    return t


def in_run_host():
    """True in the child a watchdog started (it runs the work, not another watchdog)."""
    return os.environ.get(HOST_ENV) == "1"


def run_watched(argv, *, timeout, out, verb, what, stale=()):
    """Run ``python -m orchestrator.cli *argv`` as a watched child; its exit code.

    ``out``: the verb's output folder (run.json of a timeout or a crash goes there);
    ``what``: the FMUs or system the run steps, for the messages; ``stale``: the verb's
    output files, removed with a failure (the child may have died before it did). Raises
    ``FMUError`` on a timeout or a crash, after writing ``out/run.json``."""
    tmp = tempfile.mkdtemp(prefix="phri-host-")
    env = dict(os.environ, **{HOST_ENV: "1", "TMPDIR": tmp})
    proc = None
    forwarded = []

    def forward(signum, frame):
        forwarded.append(signum)
        if proc is not None and proc.poll() is None:
            proc.send_signal(signum)

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *argv], env=env,
                                start_new_session=True)
        deadline = time.monotonic() + timeout
        while True:
            try:
                code = proc.wait(timeout=max(0.0, min(1.0, deadline - time.monotonic())))
                break
            except subprocess.TimeoutExpired:
                if time.monotonic() >= deadline:
                    proc.kill()
                    proc.wait()
                    _fail(out, verb, stale, f"timeout: the run exceeded --run-timeout "
                                            f"{timeout:g} s; its run host was killed", what)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    if code < 0 and -code not in forwarded:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        _fail(out, verb, stale, f"crashed: the run host was killed by {name} (an FMU's native code "
                         "failed)", what)
    return code


def _fail(out, verb, stale, status, what):
    message = f"{status}; FMUs: {what}"
    with contextlib.suppress(OSError, ConfigError), outdir.claim(out, verb):
        for name in stale:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(os.path.join(out, name))
        record = {"status": status, "complete": False, "rows": 0,
                  "error": {"type": "FMUError", "message": message}}
        with open(os.path.join(out, "FAILED"), "w", encoding="utf-8") as fh:
            fh.write(status + "\n")
        with open(os.path.join(out, "run.json"), "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=2)
            fh.write("\n")
    raise FMUError(message)
