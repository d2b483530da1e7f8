"""The four checks of one FMU, in order, and :func:`validate_fmu` that runs them."""

import os
import time

from .fmpy_validate import check_fmpy
from .fmutool_check import check_fmutool
from .result import CheckResult
from .runtime_smoke import check_runtime
from .screen import screen


def check_fmi2_rules(path):
    from . import fmi2_rules

    passed, details, rules, skipped = fmi2_rules.check(path)
    return passed, details, {"rules": rules, "skipped": skipped}


CHECKS = (("fmpy-validate", check_fmpy), ("fmutool-check", check_fmutool),
          ("runtime-smoke", check_runtime), ("fmi2-rules", check_fmi2_rules))


def validate_fmu(path, only=None):
    """All checks (or those named in ``only``) on one FMU; a list of CheckResult."""
    results = []
    refused = screen(path) if os.path.isfile(path) else None
    for name, check in CHECKS:
        if only and name not in only:
            continue
        start = time.perf_counter()
        extra = {}
        if not os.path.isfile(path):
            passed, details = False, [f"no such file: {path}"]
        elif refused is not None:
            passed, details = False, [f"refused before checking: {refused}"]
        else:
            try:
                passed, details, *more = check(path)
                extra = more[0] if more else {}
            except Exception as exc:  # a check that cannot run is a failed check
                passed, details = False, [f"{type(exc).__name__}: {exc}"]
        results.append(CheckResult(path, name, passed, time.perf_counter() - start, details,
                                   **extra))
    return results
