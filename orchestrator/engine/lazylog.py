"""Loggers that import ``logging`` only when a record can be shown.

``logging`` and what it imports (``traceback``, ``string``, ...) cost a short native run
about a tenth of its start-up, for records it almost never shows. ``Logger(name)`` stands
for ``logging.getLogger(name)``, with the methods this package uses:

- ``warning``, ``error``, ``critical`` and ``log`` at those levels import ``logging`` and
  pass the record on, so they go where they always went (handlers, ``caplog``, logging's
  last-resort handler on stderr when nothing is configured);
- ``debug``, ``info`` and ``log`` below WARNING pass the record on only when ``logging``
  has been imported. Until then nothing can have configured it: the root logger is at its
  default level, WARNING, and would drop the record anyway.

The records keep their caller's file, line and function (``stacklevel``).

``set_up(level, fmt)`` is the command line's ``logging.basicConfig``: done now when
``logging`` is imported already or ``level`` is below WARNING (``-v``), else before the
first record a ``Logger`` passes on. A third-party library that logs by itself before
that finds logging not yet set up (its record goes to the last-resort handler, message
only).
"""

import sys

DEBUG, INFO, WARNING, ERROR, CRITICAL = 10, 20, 30, 40, 50  # logging's levels

_pending = None  # the keyword arguments of a logging.basicConfig that set_up deferred


def set_up(level, fmt):
    """``logging.basicConfig(level=level, format=fmt)``, now or before the first record."""
    global _pending
    _pending = {"level": level, "format": fmt}
    if level < WARNING or "logging" in sys.modules:
        _logging()


def _logging():
    """The ``logging`` module, imported, with a deferred ``set_up`` done."""
    global _pending
    import logging

    if _pending is not None:
        pending, _pending = _pending, None
        logging.basicConfig(**pending)
    return logging


class Logger:
    """``logging.getLogger(name)``, looked up when a record can be shown (module docstring)."""

    __slots__ = ("name",)

    def __init__(self, name):
        self.name = name

    def log(self, level, msg, *args, **kwargs):
        if level >= WARNING or "logging" in sys.modules:
            kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
            _logging().getLogger(self.name).log(level, msg, *args, **kwargs)

    def debug(self, msg, *args, **kwargs):
        kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
        self.log(DEBUG, msg, *args, **kwargs)

    def info(self, msg, *args, **kwargs):
        kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
        self.log(INFO, msg, *args, **kwargs)

    def warning(self, msg, *args, **kwargs):
        kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
        self.log(WARNING, msg, *args, **kwargs)

    def error(self, msg, *args, **kwargs):
        kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
        self.log(ERROR, msg, *args, **kwargs)

    def critical(self, msg, *args, **kwargs):
        kwargs["stacklevel"] = kwargs.get("stacklevel", 1) + 1
        self.log(CRITICAL, msg, *args, **kwargs)

    def __repr__(self):
        return f"<Logger {self.name} (lazy)>"
