"""The ``fmutool-check`` check: ``fmutool -input FMU -check`` (PyPI
fmu-manipulation-toolbox), a second checker (XSD and the FMI rules the schema cannot
express), in a child process."""

import subprocess
import sys

FMUTOOL_TIMEOUT = 300.0


def check_fmutool(path):
    code = "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()"
    try:
        proc = subprocess.run([sys.executable, "-c", code, "-input", path, "-check"],
                              capture_output=True, text=True, timeout=FMUTOOL_TIMEOUT)
    except subprocess.TimeoutExpired:
        return False, [f"fmutool -check did not finish in {FMUTOOL_TIMEOUT:g} s"]
    lines = (proc.stdout + proc.stderr).splitlines()
    errors = [line.strip() for line in lines if "ERROR" in line or "FATAL" in line]
    passed = proc.returncode == 0 and not errors
    return passed, [f"exit code {proc.returncode}, {len(errors)} error line(s)"] + errors
