"""The checks of one FMU, in order, and :func:`validate_fmu` that runs them.

Four run on every FMU: ``fmpy-validate``, ``fmutool-check``, ``runtime-smoke`` and the static
rules of its standard, ``fmi2-rules`` for FMI 2.0 (and any other version, which they report
not checked) or ``fmi3-rules`` for FMI 3.0; the other standard's rules run only when named
(``--check``), and then say they do not apply.
"""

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


def check_fmi3_rules(path):
    from . import fmi3_rules

    return fmi3_rules.check(path)


CHECKS = (("fmpy-validate", check_fmpy), ("fmutool-check", check_fmutool),
          ("runtime-smoke", check_runtime), ("fmi2-rules", check_fmi2_rules),
          ("fmi3-rules", check_fmi3_rules))
RULES_OF = {"3.0": "fmi3-rules"}  # the static rules of a version; any other: fmi2-rules


def _version(path):
    try:
        from ..fmu import fmi_version_of

        return fmi_version_of(path)
    except Exception:  # unreadable: the checks say why
        return None


def validate_fmu(path, only=None):
    """All checks (or those named in ``only``) on one FMU; a list of CheckResult."""
    results = []
    refused = screen(path) if os.path.isfile(path) else None
    rules = RULES_OF.get(_version(path) if os.path.isfile(path) and refused is None else None,
                         "fmi2-rules")
    for name, check in CHECKS:
        if only and name not in only:
            continue
        if not only and name.endswith("-rules") and name != rules:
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
