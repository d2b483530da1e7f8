"""Tools the tests take from the machine, and how a test asks for one.

A test that cannot run without a Debian tool skips with a reason starting with
``MISSING_TOOL`` and naming the tool and the package. Locally that is a skip; under
``CI=true`` the conftest hook turns it into a failure, because the Makefile's install
step (``BUILD_PACKAGES``, ``TEST_PACKAGES``) provides every tool listed here.
"""

import os
import shutil

import pytest

from orchestrator.engine.steploop import find_compiler as compiler  # the build's search

MISSING_TOOL = "missing tool: "

# tool -> the Debian package that provides it
# (keep in step with BUILD_PACKAGES and TEST_PACKAGES in the Makefile)
PACKAGES = {"cc": "gcc", "gcc": "gcc", "unzip": "unzip", "readelf": "binutils",
            "nm": "binutils", "cmake": "cmake",
            "x86_64-w64-mingw32-gcc": "gcc-mingw-w64-x86-64-win32", "wine": "wine64 wine"}




def _reason(tool, why):
    package = PACKAGES.get(tool, tool)
    text = f"{MISSING_TOOL}{tool} (Debian package {package})"
    return f"{text}: {why}" if why else text


def _find(tool):
    return compiler() if tool == "cc" else shutil.which(tool)


def need(tool, why=""):
    """The path of ``tool`` ("cc" = the C compiler), or skip naming it."""
    path = _find(tool)
    if path is None:
        pytest.skip(_reason(tool, why))
    return path


def needs(*tools, why=""):
    """A mark: skip (naming the first missing tool) unless every one of ``tools`` is found."""
    missing = [t for t in tools if _find(t) is None]
    return pytest.mark.skipif(bool(missing), reason=_reason(missing[0], why) if missing else "")


needs_compiler = needs("cc", why="the test compiles a C FMU or host")


def on_ci():
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")
