"""The C loader shim that lets a pythonfmu FMU run in a host without Python.

pythonfmu 0.7.0's linux64 binary calls the CPython C API without linking
libpython, so a C host (Simulink, Dymola, OMSimulator, a plain C program) fails
to load it: ``undefined symbol: _Py_NoneStruct``. ``install_shim`` makes the FMU
self-sufficient: the FMU's ``binaries/linux64/<id>.so`` becomes
``fmi2_python_shim.c`` compiled with the system C compiler, and pythonfmu's
binary moves beside it as ``<id>_pythonfmu.so``. At the first fmi2Instantiate
the shim uses the process's Python if there is one (fmpy, libcosimpy), else
loads libpython with ``RTLD_GLOBAL`` -- the path in ``$PHRI_COSIM_LIBPYTHON``,
else the one recorded here at build time, else its soname on the library search
path -- initialises it once (no signal handlers, never finalised; with this
Python's headers, through ``Py_InitializeFromConfig`` so that a configuration
error fails fmi2Instantiate instead of exiting the host), then loads
pythonfmu's binary and forwards all 32 fmi2 functions that take an instance
(fmi2GetTypesPlatform and fmi2GetVersion it answers itself). The one change: the
status the Python slave asks for after initialisation and a refused step, which
pythonfmu's binary cannot return (fmi2Error; see ``orchestrator/fmukit/shell.py``).
See docs/interop.md.

Only linux64 is shimmed; ``binaries/win64`` stays pythonfmu's DLL.
"""

import json
import os
import platform
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from ...engine.errors import BuildError

SOURCE = Path(__file__).resolve().parent / "fmi2_python_shim.c"
ENV_LIBPYTHON = "PHRI_COSIM_LIBPYTHON"
CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wextra")
LIBS = ("-ldl", "-lpthread")


class ShimError(BuildError):
    """The shim cannot be built here (no compiler, no shared libpython, a compile error)."""


def platform_supported():
    """The shim is for linux64 (x86_64 Linux) binaries, the platform pythonfmu ships."""
    return sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")


def libpython():
    """(path of this interpreter's shared libpython, its home ``sys.base_prefix``).

    Raises ``ShimError`` when this Python has no shared library (a static build:
    then no host can load it either).
    """
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    candidates = [Path(d) / name for d in (sysconfig.get_config_var("LIBDIR"),
                                           sysconfig.get_config_var("LIBPL")) if d and name]
    for path in candidates:
        if path.is_file() and ".so" in path.name:
            return str(path.resolve()), sys.base_prefix
    raise ShimError(f"this Python ({sys.executable}) has no shared libpython "
                    f"(looked for {', '.join(map(str, candidates)) or 'INSTSONAME'}): build with "
                    "a Python configured with --enable-shared")


def _c_string(text):
    """A C string literal for -D (JSON escapes are valid C for printable text)."""
    return json.dumps(text, ensure_ascii=False)


def fmi2_headers():
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise ShimError(f"fmpy ships no FMI 2.0 headers in {path}")
    return path


def python_headers(libpython_path):
    """-I/-D flags for this Python's headers (the PyConfig layout), if they are installed and
    ``libpython_path`` is this Python's library; else none (the shim then starts Python with
    Py_InitializeEx, see fmi2_python_shim.c)."""
    include = sysconfig.get_paths().get("include")
    platinclude = sysconfig.get_paths().get("platinclude")
    try:
        own = libpython()[0]
    except ShimError:
        return []
    if not include or not (Path(include) / "Python.h").is_file() or \
            Path(libpython_path).name != Path(own).name:
        return []
    flags = [f"-I{include}", "-DPHRI_HAVE_PYTHON_H"]
    if platinclude and platinclude != include:
        flags.insert(1, f"-I{platinclude}")
    return flags


def compile_shim(dest, model_identifier, compiler, libpython_path=None, python_home=None):
    """Compile the shim for ``model_identifier`` into ``dest`` (a .so path)."""
    if libpython_path is None:
        libpython_path, python_home = libpython()
    inner = f"{model_identifier}_pythonfmu.so"
    cmd = [compiler, *CFLAGS, f"-I{fmi2_headers()}", *python_headers(libpython_path),
           f"-DPHRI_LIBPYTHON={_c_string(libpython_path)}",
           f"-DPHRI_PYTHONHOME={_c_string(python_home or '')}",
           f"-DPHRI_INNER={_c_string(inner)}", str(SOURCE), "-o", str(dest), *LIBS]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise ShimError(f"compiling the loader shim failed ({' '.join(cmd)}):\n"
                        f"{proc.stdout}{proc.stderr}")
    return Path(dest)


def install_shim(fmu_path, model_identifier, compiler):
    """Put the shim into the pythonfmu FMU at ``fmu_path`` (rewritten in place).

    Returns the libpython path recorded in the shim. Raises ``ShimError``.
    """
    fmu_path = Path(fmu_path)
    member = f"binaries/linux64/{model_identifier}.so"
    inner = f"binaries/linux64/{model_identifier}_pythonfmu.so"
    lib, home = libpython()
    with tempfile.TemporaryDirectory(prefix="phri_shim_") as tmp:
        shim = compile_shim(Path(tmp) / f"{model_identifier}.so", model_identifier, compiler,
                            lib, home)
        partial = fmu_path.with_suffix(".fmu.partial")
        with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(partial, "w") as dst:
            names = src.namelist()
            if member not in names:
                raise ShimError(f"{fmu_path.name} has no {member} to wrap")
            if inner in names:
                raise ShimError(f"{fmu_path.name} already holds {inner}: shimmed twice?")
            for info in src.infolist():
                data = src.read(info)
                if info.filename == member:
                    dst.writestr(zipfile.ZipInfo(inner, info.date_time), data,
                                 compress_type=zipfile.ZIP_DEFLATED)
                    dst.write(shim, member, compress_type=zipfile.ZIP_DEFLATED)
                else:
                    dst.writestr(info, data, compress_type=info.compress_type)
        os.replace(partial, fmu_path)
    return lib

