"""Ctrl-C and SIGTERM acted on at a clean point, never inside an FMU's or a write's code.

Python runs a signal handler in the main thread at its next bytecode, wherever that is:
inside a Python FMU's ``fmi2DoStep`` (which then reports the exception as an FMU failure),
or between a row's ``write`` and the count of it. :func:`deferred` replaces the handlers
of SIGINT and SIGTERM by ones that only note the signal; the code in the block looks at
``pending.signum`` at its clean points (the master: between communication steps), and
:meth:`Pending.deliver` acts on the signal as the original handler would have (the
command line's raises ``KeyboardInterrupt``, or its subclass for SIGTERM).
"""

import _signal
import contextlib
import os
import sys

# ``_signal`` is the module ``signal`` wraps, with the same functions and constants: the
# handlers and signal numbers as ints (SIG_DFL 0, SIG_IGN 1, equal to signal's enum
# members) or callables. ``signal`` itself converts them to enums (a raised and caught
# ValueError per Python handler), and its import builds those enums (about 2 ms a run):
# the run path's modules use ``_signal``, and ``signal`` only for a signal's name.
SIGNALS = (_signal.SIGINT, _signal.SIGTERM)


def in_main_thread():
    """True in the main thread, the only one where Python sets and runs signal handlers.
    Found without importing ``threading`` (about 2 ms of a run) while it is not imported:
    then no thread has been started through it, and this is the main thread."""
    threading = sys.modules.get("threading")
    return threading is None or threading.current_thread() is threading.main_thread()


def signal_name(signum):
    """``SIGINT``, ``SIGKILL``, ... of a signal number (``signal.Signals``)."""
    import signal

    return signal.Signals(signum).name


class Interrupted(KeyboardInterrupt):
    """A run stopped at a clean point by Ctrl-C (SIGINT) or SIGTERM; ``signum`` says which
    (the command line exits 130 or 143)."""

    def __init__(self, signum):
        self.signum = signum
        super().__init__(f"interrupted ({signal_name(signum)})")


class Pending:
    """The signal noted in a :func:`deferred` block (``signum`` None: none)."""

    def __init__(self):
        self.signum = None
        self.frame = None
        self.handlers = {}

    def deliver(self):
        """Act on the noted signal as its original handler would have (after the block)."""
        if self.signum is None:
            return
        signum, handler = self.signum, self.handlers.get(self.signum, _signal.SIG_DFL)
        self.signum = None
        if callable(handler):
            handler(signum, self.frame)
        elif handler == _signal.SIG_DFL and signum == _signal.SIGINT:
            raise KeyboardInterrupt
        elif handler == _signal.SIG_DFL:
            os.kill(os.getpid(), signum)


@contextlib.contextmanager
def deferred(escalate=False):
    """Note SIGINT and SIGTERM instead of acting on them while the block runs; yields a
    :class:`Pending`. ``escalate``: a second signal while one is noted acts at once (a
    run stuck in an FMU can still be stopped by a second Ctrl-C). Outside the main thread
    (where Python runs no handlers) the block runs as it is."""
    pending = Pending()
    if not in_main_thread():
        yield pending
        return

    def note(signum, frame):
        if pending.signum is not None and escalate:
            handler = pending.handlers[signum]
            if callable(handler):
                handler(signum, frame)
                return
            raise KeyboardInterrupt
        if pending.signum is None:
            pending.signum, pending.frame = signum, frame

    for signum in SIGNALS:
        if _signal.getsignal(signum) != _signal.SIG_IGN:  # an ignored signal stays ignored
            pending.handlers[signum] = _signal.signal(signum, note)
    try:
        yield pending
    finally:
        for signum, handler in pending.handlers.items():
            _signal.signal(signum, _signal.SIG_DFL if handler is None else handler)
