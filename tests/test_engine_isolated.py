"""run_isolated: a function runs in a fresh child process; its value or exception comes
back, and a crash of the child -- also one at exit, after the function returned -- is
an IsolatedRunError naming the signal, not the end of this process."""

import atexit
import os
import signal
import sys

import pytest
from isolated import IsolatedRunError, run_isolated

from orchestrator.engine.errors import ConfigError


def pid_and_sum(a, b, scale=1):
    return os.getpid(), (a + b) * scale


def raise_value_error(text):
    raise ValueError(f"bad input: {text}")


def abort_at_exit(value):
    # what a third-party library's broken teardown does: the call returns, exit aborts
    atexit.register(os.abort)
    return value


def die_by_signal():
    os.kill(os.getpid(), signal.SIGSEGV)


def sleep_long():
    import time

    time.sleep(60)


def test_runs_in_another_process_and_returns_the_value():
    pid, total = run_isolated(pid_and_sum, args=(2, 3), kwargs={"scale": 10})
    assert total == 50
    assert pid != os.getpid()


def test_an_exception_is_raised_again_with_the_childs_traceback():
    with pytest.raises(ValueError, match="bad input: x") as info:
        run_isolated(raise_value_error, args=("x",))
    assert any("raise_value_error" in note for note in info.value.__notes__)


def test_a_crash_at_exit_after_returning_is_an_error_that_keeps_the_result():
    with pytest.raises(IsolatedRunError, match="returned, then its child process crashed at "
                       "exit: signal SIGABRT") as info:
        run_isolated(abort_at_exit, args=({"rows": 3},))
    assert info.value.returncode == -signal.SIGABRT
    assert info.value.has_result and info.value.result == {"rows": 3}


def test_a_crash_before_returning_has_no_result():
    with pytest.raises(IsolatedRunError, match="crashed its child process: signal SIGSEGV") \
            as info:
        run_isolated(die_by_signal)
    assert not info.value.has_result and info.value.result is None


def test_a_child_that_runs_too_long_is_killed():
    with pytest.raises(IsolatedRunError, match="did not finish within 2 s"):
        run_isolated(sleep_long, timeout=2)


def test_a_function_the_child_cannot_import_is_refused():
    with pytest.raises(ConfigError, match="module-level function"):
        run_isolated(lambda: 1)


def child_sys_path():
    return list(sys.path)


def test_the_child_has_this_process_sys_path():
    # so this test module (on the path pytest set up) imports in the child
    assert run_isolated(child_sys_path) == sys.path
