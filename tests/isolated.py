"""Run a function in a fresh child Python process and return its result.

Native code a Python process hosts (a C++ co-simulation engine such as libcosim, an
FMU's binary) can corrupt or crash the process -- sometimes only at exit, after every
call returned. ``run_isolated`` confines that to one child: the function runs there,
its result (or exception) comes back pickled, and the child then exits normally, so a
crash in its teardown is seen as what it is -- a ``IsolatedRunError`` naming the
signal or exit status and the child's last stderr lines -- instead of taking the
caller (a test session, a benchmark) down with it.

    from isolated import run_isolated     # tests/isolated.py, a test helper module
    frame = run_isolated(run_libcosim, args=(ssp, columns, n_steps))

The function must be importable by the child: a module-level function (not a lambda,
a closure or a method), its arguments and result picklable. The child gets the
parent's ``sys.path`` and environment, so a function from a test module or a script
directory resolves there as it does here.
"""

import os
import pickle
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from orchestrator.engine.errors import ConfigError, PhriCosimError

STDERR_TAIL = 12  # lines of the child's stderr quoted in an error

# The child: only the standard library before the function's own module is imported.
_BOOTSTRAP = r"""
import importlib, pickle, sys, traceback
payload_path, result_path = sys.argv[1], sys.argv[2]
with open(payload_path, "rb") as f:
    job = pickle.load(f)
sys.path[:] = job["sys_path"]
try:
    obj = importlib.import_module(job["module"])
    for part in job["qualname"].split("."):
        obj = getattr(obj, part)
    outcome = ("ok", obj(*job["args"], **job["kwargs"]))
except BaseException as exc:
    text = traceback.format_exc()
    try:
        pickle.dumps(exc)
        outcome = ("raised", exc, text)
    except Exception:
        outcome = ("raised", RuntimeError(f"{type(exc).__name__}: {exc}"), text)
with open(result_path, "wb") as f:
    pickle.dump(outcome, f)
sys.stdout.flush()
sys.stderr.flush()
"""


class IsolatedRunError(PhriCosimError, RuntimeError):
    """The child process running a function crashed, failed to start or timed out.

    ``returncode`` is the child's exit status (negative: the signal that ended it, None:
    timed out), ``stderr`` its captured standard error, and ``result`` the function's
    return value when it returned before the crash (``has_result`` tells them apart
    from a function that returned None).
    """

    def __init__(self, message, *, returncode=None, stderr="", result=None, has_result=False):
        super().__init__(message)
        self.returncode = returncode
        self.stderr = stderr
        self.result = result
        self.has_result = has_result


def describe_exit(returncode):
    """'signal SIGABRT', 'exit status 134 (abort)', ... for a child's return code."""
    if returncode is None:
        return "no exit (timed out)"
    if returncode < 0:
        try:
            return f"signal {signal.Signals(-returncode).name}"
        except ValueError:
            return f"signal {-returncode}"
    if returncode == 134:
        return "exit status 134 (abort)"
    return f"exit status {returncode}"


def _target(func):
    module = getattr(func, "__module__", None)
    qualname = getattr(func, "__qualname__", None)
    if not module or not qualname or "<" in qualname:
        raise ConfigError(f"run_isolated needs a module-level function, got {func!r}: define "
                          "it at the top level of a module the child process can import")
    if module == "__main__":
        main_file = getattr(sys.modules["__main__"], "__file__", None)
        if not main_file:
            raise ConfigError(f"run_isolated cannot run {qualname} from an interactive "
                              "__main__: put it in a module")
        module = Path(main_file).stem
        return module, qualname, [str(Path(main_file).resolve().parent)]
    return module, qualname, []


def run_isolated(func, args=(), kwargs=None, *, timeout=600.0, env=None):
    """Call ``func(*args, **kwargs)`` in a fresh Python process; return its result.

    An exception ``func`` raises is raised here again (the child's traceback added as a
    note). Raises ``IsolatedRunError`` when the child ends with a nonzero status or a
    signal -- also when that happens at exit after ``func`` returned (its value is then
    the error's ``result``) -- or runs longer than ``timeout`` seconds. ``env`` replaces
    the child's environment (default: this process's). The child's standard output is
    copied to this process's after it ends; its standard error too, on success.
    """
    module, qualname, extra_path = _target(func)
    job = {"sys_path": extra_path + list(sys.path), "module": module, "qualname": qualname,
           "args": tuple(args), "kwargs": dict(kwargs or {})}
    with tempfile.TemporaryDirectory(prefix="phri_isolated_") as tmp:
        payload, result_path = Path(tmp) / "job.pickle", Path(tmp) / "result.pickle"
        try:
            payload.write_bytes(pickle.dumps(job))
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            raise ConfigError(f"run_isolated({qualname}): the arguments cannot be pickled "
                              f"({exc}); pass paths, numbers, strings, lists or dicts") from exc
        cmd = [sys.executable, "-c", _BOOTSTRAP, str(payload), str(result_path)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                  env=dict(os.environ) if env is None else env)
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) \
                else (exc.stderr or "")
            raise IsolatedRunError(f"{module}.{qualname} did not finish within {timeout:g} s "
                                   f"in its child process (killed){_tail(err)}",
                                   stderr=err) from None
        outcome = None
        if result_path.is_file():
            with open(result_path, "rb") as f:
                outcome = pickle.load(f)
    if proc.stdout:
        sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        if outcome is not None and outcome[0] == "ok":
            what = "returned, then its child process crashed at exit"
        elif outcome is not None:
            what = f"raised {type(outcome[1]).__name__}, and its child process then crashed"
        else:
            what = "crashed its child process"
        raise IsolatedRunError(f"{module}.{qualname} {what}: {describe_exit(proc.returncode)}"
                               f"{_tail(proc.stderr)}", returncode=proc.returncode,
                               stderr=proc.stderr,
                               result=outcome[1] if outcome and outcome[0] == "ok" else None,
                               has_result=bool(outcome and outcome[0] == "ok"))
    if proc.stderr:
        sys.stderr.write(proc.stderr)
    if outcome is None:
        raise IsolatedRunError(f"{module}.{qualname}: its child process exited 0 without a "
                               f"result{_tail(proc.stderr)}", returncode=0, stderr=proc.stderr)
    if outcome[0] == "raised":
        exc = outcome[1]
        exc.add_note(f"(raised in the child process of run_isolated)\n{outcome[2]}")
        raise exc
    return outcome[1]


def _tail(text):
    lines = (text or "").strip().splitlines()[-STDERR_TAIL:]
    return ("; its stderr ends:\n" + "\n".join(lines)) if lines else " (no stderr)"
