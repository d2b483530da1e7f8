"""``phri-cosim build``: the FMUs, built with pythonfmu 0.7.0 (the 1D plant and controller,
the planar ones) and, with a C compiler, their native C twins.

Each FMU is built from a staging directory holding, under names unique to that
FMU *and to that build*, its slave script, its core package and the shared FMI
shell (``<digest>``: the first 16 hex digits of the SHA-256 of the three sources,
file names and bytes, see ``source_digest``):

    phri_haptic_controller_slave_<digest>.py   <- controller_fmu/slave.py
    phri_haptic_controller_core_<digest>/      <- controller_fmu/core/
    phri_haptic_controller_shell_<digest>.py   <- orchestrator/fmukit/shell.py
    phri_haptic_controller_units_<digest>.py   <- orchestrator/engine/units.py (the shell's)

pythonfmu copies these into the FMU's ``resources/`` (with its own ``pythonfmu``
package and the binaries), and the slave module name goes into
``resources/slavemodule.txt``. Python caches a module by name for the life of
the process, so two builds with different code or data never share a module:
a host that loads a newer build, or another parameterisation of the shipped
data, after an older one runs each build's own files (docs/interop.md).

The modelDescription.xml is the slave's ``to_xml()`` (see
``orchestrator.fmukit.shell.CoreSlave.to_xml``), with canGetAndSetFMUstate and
canSerializeFMUstate set (pythonfmu's --handle-state and --serialize-state).

With a C compiler on linux64 (``$CC``, else cc, gcc or clang), two more steps
(docs/interop.md):

- each FMU's ``binaries/linux64/<id>.so`` becomes the loader shim of
  ``orchestrator/fmukit/shim`` (pythonfmu's binary moves to ``<id>_pythonfmu.so``), so
  the FMU also runs in hosts without Python;
- ``TableHumanPlantNative.fmu`` is built from the C plant in ``plant_fmu/native`` and
  ``HapticControllerNative.fmu`` from the C controller in ``controller_fmu/native``
  (``orchestrator/fmukit/native_controller.py``); with mingw-w64 both carry win64 DLLs;
- their FMI 3.0 twins ``TableHumanPlantNative3.fmu`` and ``HapticControllerNative3.fmu``
  (``orchestrator/fmukit/native_fmi3.py``, x86_64-linux only).

Without a compiler (or a shared libpython) the FMUs are pythonfmu's as they are,
and the build says so.

The last step of every FMU is ``orchestrator.fmukit.reproducible.normalize``: fixed member
order and timestamps, a GUID derived from the content, ``generationDateAndTime`` from
``SOURCE_DATE_EPOCH`` (else 1980-01-01): two builds of one checkout are byte-identical.
"""

import hashlib
import importlib
import os
import shutil
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..engine.errors import FMUError
from ..engine.lazylog import Logger
from .bytecode import add_bytecode

log = Logger(__name__)

SHELL = Path(__file__).resolve().parent / "shell.py"
UNITS = Path(__file__).resolve().parents[1] / "engine" / "units.py"


@dataclass(frozen=True)
class FMUSpec:
    role: str  # component name in the default system
    model_identifier: str
    package: str  # host package holding slave.py and core/
    unique: str  # prefix of the module names inside the FMU
    slave: str = "slave.py"  # the slave script in the package


FMUS = (
    FMUSpec("plant", "TableHumanPlant", "plant_fmu", "phri_table_plant"),
    FMUSpec("controller", "HapticController", "controller_fmu", "phri_haptic_controller"),
    FMUSpec("plant2d", "TableHumanPlant2D", "plant_fmu", "phri_table_plant2d", "planar_slave.py"),
    FMUSpec("controller2d", "HapticController2D", "controller_fmu", "phri_haptic_controller2d",
            "planar_slave.py"),
)
STATE_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}


DIGEST_LENGTH = 16  # hex digits of SHA-256 in the module names (64 bits)
_SKIP = shutil.ignore_patterns("__pycache__", "*.pyc")


def _core_files(core):
    """The files of a core package, as sorted paths relative to it (no caches)."""
    return sorted(p.relative_to(core) for p in core.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def source_digest(package, slave="slave.py"):
    """Digest naming the modules of one build: SHA-256 over the slave, the core (every
    file's relative path and bytes: code and shipped data), the shell and its unit parser."""
    source = Path(importlib.import_module(package).__file__).resolve().parent
    digest = hashlib.sha256()
    parts = [(slave, source / slave), ("shell.py", SHELL), ("units.py", UNITS)]
    parts += [(f"core/{rel.as_posix()}", source / "core" / rel)
              for rel in _core_files(source / "core")]
    for name, path in parts:
        data = path.read_bytes()
        digest.update(f"{name}\0{len(data)}\0".encode())
        digest.update(data)
    return digest.hexdigest()[:DIGEST_LENGTH]


def module_names(spec, digest):
    """(slave, core, shell, units) module names inside the FMU of one build."""
    return tuple(f"{spec.unique}_{part}_{digest}"
                 for part in ("slave", "core", "shell", "units"))


def _stage(spec, staging):
    """Copy the slave, the core, the shell and its unit parser into ``staging`` under this
    build's names."""
    source = Path(importlib.import_module(spec.package).__file__).resolve().parent
    slave, core_name, shell_name, units_name = module_names(
        spec, source_digest(spec.package, spec.slave))
    script = staging / f"{slave}.py"
    shutil.copy2(source / spec.slave, script)
    core = staging / core_name
    shutil.copytree(source / "core", core, ignore=_SKIP)
    shell = staging / f"{shell_name}.py"
    shutil.copy2(SHELL, shell)
    units = staging / f"{units_name}.py"
    shutil.copy2(UNITS, units)
    return script, [core, shell, units]


def _build_modules(script):
    """Names in sys.modules of the build staged as ``script`` (same digest)."""
    digest = script.stem.rsplit("_", 1)[1]
    return [name for name in sys.modules if name.split(".")[0].endswith(f"_{digest}")]


def _forget(staging, script):
    """Undo what pythonfmu's builder leaves in this process (sys.path, sys.modules).

    Otherwise an FMU of this build loaded later in the same process would run the
    staged copies cached in sys.modules instead of the files inside the FMU.
    """
    while str(staging) in sys.path:
        sys.path.remove(str(staging))
    for name in _build_modules(script):
        del sys.modules[name]


def build_fmu(spec, out_dir):
    """Build one FMU into ``out_dir``; returns its path."""
    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"{spec.model_identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"{spec.unique}_") as tmp:
        staging = Path(tmp)
        script, project_files = _stage(spec, staging)
        # an FMU of this very build loaded earlier in this process: its modules (on its
        # own pythonfmu) are set aside while the builder imports the staged copies
        loaded = {name: sys.modules.pop(name) for name in _build_modules(script)}
        try:
            built = FmuBuilder.build_FMU(script, dest=dest, project_files=project_files,
                                         **STATE_OPTIONS)
        except Exception as exc:
            raise FMUError(f"building {dest.name} with pythonfmu failed: {exc}",
                           component=spec.role, call="build") from exc
        finally:
            _forget(staging, script)
            sys.modules.update(loaded)
    _check_binaries(Path(built), spec)
    add_bytecode(built)  # a first fmi2Instantiate that compiles nothing (fmukit/bytecode.py)
    return Path(built)


def _check_binaries(path, spec):
    """Refuse an FMU without binaries: the sign of a pythonfmu imported from an FMU.

    Every pythonfmu FMU ships a copy of pythonfmu without its binaries; if that copy
    is what ``import pythonfmu`` found (an FMU loaded earlier in this process put
    its resources/ first on sys.path), the builder silently writes an FMU with none.
    """
    import pythonfmu

    with zipfile.ZipFile(path) as archive:
        if any(n.startswith("binaries/") and n.endswith((".so", ".dll", ".dylib"))
               for n in archive.namelist()):
            return
    raise FMUError(f"{path.name} was built without binaries: pythonfmu was imported from "
                   f"{os.path.dirname(pythonfmu.__file__)}, not from an installed package; "
                   "run phri-cosim build in a fresh process", component=spec.role, call="build")


def _build(out_dir, progress=None):
    """Build everything this machine can; returns (paths, notes about what was left out).
    ``progress``: an ``orchestrator.engine.progress.Progress``, ticked per FMU written."""
    from ..engine.steploop import find_compiler
    from .native import NativeBuildError, mingw_compiler
    from .native_controller import NATIVE_CONTROLLER, build_native_controller
    from .native_fmi3 import build_native_fmu3
    from .native_plant import NATIVE_PLANT, build_native_plant
    from .reproducible import normalize
    from .shim import ShimError, install_shim, platform_supported

    compiler = find_compiler() if platform_supported() else None
    notes = []
    if compiler is None:
        why = ("no C compiler found (set $CC, or install cc/gcc/clang)" if platform_supported()
               else f"the loader shim and the native plant are for linux64, not {sys.platform}")
        notes.append(f"{why}: built the plain pythonfmu FMUs, which load only in a host that "
                     "has libpython loaded with global symbols (a Python host such as fmpy), "
                     "and no TableHumanPlantNative.fmu")
    paths = {}
    for spec in FMUS:
        start = time.perf_counter()
        paths[spec.role] = build_fmu(spec, out_dir)
        if compiler is not None:
            try:
                lib = install_shim(paths[spec.role], spec.model_identifier, compiler)
                log.info("%s: loader shim installed (libpython %s)", paths[spec.role].name, lib)
            except ShimError as exc:
                notes.append(f"{paths[spec.role].name}: kept pythonfmu's binary, the loader "
                             f"shim could not be built: {exc}")
        normalize(paths[spec.role])  # the last step: fixed order, times and a content GUID
        log.info("built %s in %.2f s", paths[spec.role], time.perf_counter() - start)
        if progress is not None:
            progress.update(what=paths[spec.role].name)
    if compiler is not None:
        win64 = mingw_compiler()  # the native FMUs carry win64 DLLs too when it is found
        if win64 is None:
            notes.append("no x86_64-w64-mingw32-gcc (Debian gcc-mingw-w64-x86-64): the "
                         "native FMUs have no binaries/win64")
        for role, build, key in (("plant", build_native_plant, "plant_native"),
                                 ("controller", build_native_controller, "controller_native")):
            try:
                paths[key] = build(out_dir, compiler, win64)
                normalize(paths[key], derive_guid=False)  # its GUID is compiled in
                if progress is not None:
                    progress.update(what=paths[key].name)
            except NativeBuildError as exc:
                raise FMUError(f"building the native {role} failed: {exc}", component=role,
                               call="build") from exc
        for role, twin in (("plant", NATIVE_PLANT), ("controller", NATIVE_CONTROLLER)):
            try:  # their FMI 3.0 twins: <id>3.fmu
                paths[f"{role}_native3"] = build_native_fmu3(twin, out_dir, compiler)
                normalize(paths[f"{role}_native3"], derive_guid=False)  # token compiled in
                if progress is not None:
                    progress.update(what=paths[f"{role}_native3"].name)
            except NativeBuildError as exc:
                raise FMUError(f"building the FMI 3.0 native {role} failed: {exc}",
                               component=role, call="build") from exc
    return paths, notes


def build_fmus(out_dir="fmus"):
    """Build the FMUs into ``out_dir``; returns {'plant': path, 'controller': path,
    'plant2d': path, 'controller2d': path} (the 1D and the planar pythonfmu FMUs) plus
    'plant_native', 'controller_native' and their FMI 3.0 twins 'plant_native3',
    'controller_native3' when a C compiler was found (see the module docstring). Two
    builds of one checkout give the same bytes (``reproducible``)."""
    paths, notes = build_fmus_with_notes(out_dir)
    for note in notes:
        log.warning("%s", note)
    return paths


def build_fmus_with_notes(out_dir="fmus", progress=None):
    """Build the FMUs into ``out_dir``; ``(paths, notes)``: the paths as :func:`build_fmus`
    returns them, and a note for each optional step that did not run (no C compiler, not
    linux64) for the caller to show (``phri-cosim build`` prints them). ``progress``: an
    ``orchestrator.engine.progress.Progress`` ticked per FMU (``phri-cosim build``'s)."""
    return _build(out_dir, progress)


def planned_count():
    """How many FMUs :func:`build_fmus` writes on this machine (for a progress total)."""
    from ..engine.steploop import find_compiler
    from .shim import platform_supported

    # the two native FMUs and their two FMI 3.0 twins
    return len(FMUS) + (4 if platform_supported() and find_compiler() else 0)
