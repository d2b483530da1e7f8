"""Progress of long work (batches, tuning, reports, validation, builds) on stderr.

On a terminal: a tqdm bar with done/total, rate, ETA and the failures so far.
Elsewhere (a log file, CI): one plain line every ``interval`` seconds and one at
the end, so a log shows the work moving without a bar's control characters.
Work whose size is not known in advance (a report's figures) gives ``total=None``:
the lines then count what is done and name the last item.

Here, in the engine, so that every layer can use it (the engine imports nothing above it).
"""

import sys
import time


class Progress:
    """``update(ok)`` once per finished item; ``close()`` at the end.

    ``mode``: ``"auto"`` (a bar on a terminal, else lines), ``"bar"``, ``"lines"``
    or ``"off"`` (``--quiet``).
    """

    def __init__(self, total, label, *, mode="auto", interval=10.0, stream=None, unit="run"):
        self.total, self.label, self.unit = None if total is None else int(total), label, unit
        self.what = ""
        self.stream = stream if stream is not None else sys.stderr
        self.interval = float(interval)
        self.done = self.failed = 0
        self.start = self._last = time.monotonic()
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "lines"
        self.mode = mode if self.total is None or self.total > 0 else "off"
        self._bar = None
        if self.mode == "bar":
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, unit=unit, file=self.stream, dynamic_ncols=True,
                             desc=label, smoothing=0.1)

    def update(self, ok=True, what=""):
        """One more item done (``ok``: without failure; ``what``: its name, for the lines)."""
        self.what = what
        self.done += 1
        self.failed += 0 if ok else 1
        if self._bar is not None:
            self._bar.set_postfix_str(f"ok={self.done - self.failed} failed={self.failed}",
                                      refresh=False)
            self._bar.update(1)
        elif self.mode == "lines" and time.monotonic() - self._last >= self.interval:
            self._line()

    def line(self):
        """The plain progress line: done/total, percent, rate, ETA, failures."""
        elapsed = time.monotonic() - self.start
        if self.total is None:
            last = f", last {self.what}" if self.what else ""
            return (f"{self.label}: {self.done} {self.unit}s done in {elapsed:.0f} s{last}, "
                    f"{self.failed} failed")
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        return (f"{self.label}: {self.done}/{self.total} {self.unit}s "
                f"({100.0 * self.done / self.total:.0f} %), {rate:.2f} {self.unit}s/s, "
                f"ETA {eta}, {self.failed} failed")

    def _line(self):
        self._last, self._shown = time.monotonic(), self.done
        print(self.line(), file=self.stream, flush=True)

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.mode == "lines" and self.done and getattr(self, "_shown", None) != self.done:
            self._line()  # the final count, unless the last line showed it
        self.mode = "off"
