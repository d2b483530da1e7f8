"""What the native (C) FMUs' builders share: C literals, compiling, the description, the GUID
and the archive. ``native_plant.py`` and ``native_controller.py`` each describe their FMU as
a :class:`NativeFMU` and write their generated header; this module does the rest.

A native FMU holds ``binaries/linux64/<id>.so`` (and ``binaries/win64/<id>.dll`` when
mingw-w64 is given), its sources in ``sources/`` listed in ``<SourceFiles>`` (a
source-code FMU too): its own, then the FMI 2.0 instance layer both share
(``native_common/``, :data:`COMMON_SOURCES`: errors, logging, experiment, initialisation,
the FMU state plumbing, Python's float repr), and the pythonfmu slave's own
``modelDescription.xml`` with this FMU's model identifier, GUID and capabilities. The GUID
is a hash of the sources, the generated header and the description, so a rebuild of the
same tree gives the same GUID.
"""

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import SubElement, tostring

from ..engine.errors import BuildError

CFLAGS = ("-shared", "-O2", "-std=c11", "-ffp-contract=off", "-Wall", "-Wextra")
LINUX_FLAGS = ("-fPIC", "-D_POSIX_C_SOURCE=200809L", "-fvisibility=hidden")
# mingw-w64: C99 printf/strtod (msvcrt's print three exponent digits), no libgcc DLL
WIN64_FLAGS = ("-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc",
               # reproducible: no build time in the PE header, no image base hashed from
               # the (temporary) output path
               "-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base")
MINGW = "x86_64-w64-mingw32-gcc"
STATE_CAPABILITIES = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
# the C both native FMUs compile in, in orchestrator/fmukit/native_common
COMMON_DIR = Path(__file__).resolve().with_name("native_common")
COMMON_SOURCES = ("py_repr.c", "fmi2_instance.c", "fmi2_values.c", "fmi2_state.c")
COMMON_HEADERS = ("py_repr.h", "fmi2_instance.h")


class NativeBuildError(BuildError):
    """A native FMU cannot be built (no compiler, a compile error, a new parameter)."""


@dataclass(frozen=True)
class NativeFMU:
    """One native FMU: its C sources and how its header and description are made."""

    model_identifier: str
    source_dir: Path
    sources: tuple  # its own, in source_dir; compiled in this order, then COMMON_SOURCES
    headers: tuple
    generated: str  # the header file the builder writes
    generation_tool: str
    description_note: str  # appended to the slave's description
    slave: object  # () -> (pythonfmu slave instance, variables)
    header: object  # (guid) -> text of the generated header
    extend: object = None  # (root) -> None: adds to the description (the plant's ME interface)

    @property
    def fmu_name(self):
        return f"{self.model_identifier}.fmu"

    @property
    def all_sources(self):
        """The C files compiled into it (``<SourceFiles>``): its own, then the common ones."""
        return (*self.sources, *COMMON_SOURCES)

    def files(self):
        """(name in sources/, path) of every C source and header, the generated one aside."""
        own = (*self.sources, *self.headers)
        return ([(name, self.source_dir / name) for name in own]
                + [(name, COMMON_DIR / name) for name in (*COMMON_SOURCES, *COMMON_HEADERS)])


def fmi2_headers():
    """fmpy's copy of the FMI 2.0 C headers (``fmpy/c-code``)."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise NativeBuildError(f"fmpy {fmpy.__version__} ships no FMI 2.0 headers in {path}")
    return path


def c_double(x):
    """An exact C literal for a Python float."""
    x = float(x)
    if not math.isfinite(x):
        raise NativeBuildError(f"cannot write the non-finite value {x!r} into the C header")
    return f"{x.hex()} /* {x!r} */"


def c_string(s):
    """A C string literal for ``s`` (UTF-8, non-printable bytes as octal escapes)."""
    out = ['"']
    for ch in s.encode("utf-8"):
        c = chr(ch)
        out.append(f"\\{ch:03o}" if ch < 32 or ch > 126 or c in '"\\?' else c)
    out.append('"')
    return "".join(out)


def mingw_compiler():
    """``x86_64-w64-mingw32-gcc`` on PATH, or None (then the FMUs have no win64 binary)."""
    return shutil.which(MINGW)


def compile_library(compiler, sources, include_dirs, dest, platform="linux64", extra=()):
    """Compile ``sources`` into the shared library ``dest`` for ``platform`` (linux64 or
    win64, the latter with mingw-w64), ``extra`` flags last; raises NativeBuildError with
    the compiler's output."""
    flags = LINUX_FLAGS if platform == "linux64" else WIN64_FLAGS
    cmd = [compiler, *CFLAGS, *flags, *(f"-I{d}" for d in include_dirs),
           *(str(s) for s in sources), "-o", str(dest), "-lm", *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling {Path(dest).name} for {platform} failed "
                               f"({' '.join(cmd)}):\n{proc.stdout}{proc.stderr}")
    return Path(dest)


def model_description(fmu, guid):
    """modelDescription.xml (bytes): the pythonfmu slave's, as this FMU."""
    slave, _ = fmu.slave()
    root = slave.to_xml(STATE_CAPABILITIES)
    root.set("modelName", fmu.model_identifier)
    root.set("guid", guid)
    root.set("generationTool", fmu.generation_tool)
    root.set("description", root.get("description", "") + fmu.description_note)
    cs = root.find("CoSimulation")
    files = SubElement(cs, "SourceFiles")  # a source-code FMU too
    for name in fmu.all_sources:
        SubElement(files, "File", name=name)
    cs.set("modelIdentifier", fmu.model_identifier)
    cs.set("needsExecutionTool", "false")
    cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
    cs.set("canNotUseMemoryManagementFunctions", "true")
    if fmu.extend is not None:
        fmu.extend(root)
    return parseString(tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


def guid_of(fmu):
    """A GUID that changes whenever the sources, the tables or the interface change."""
    digest = hashlib.sha256()
    for _, path in fmu.files():
        digest.update(path.read_bytes())
    digest.update(fmu.header("{guid}").encode())
    xml = model_description(fmu, "{guid}").decode()
    xml = "\n".join(line for line in xml.splitlines() if "generationDateAndTime" not in line)
    digest.update(xml.encode())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "phri-cosim:" + digest.hexdigest())) + "}"


def build_native_fmu(fmu, out_dir, compiler, win64_compiler=None):
    """Compile ``fmu`` and write ``out_dir/<id>.fmu``; returns its path.

    ``compiler`` builds binaries/linux64; ``win64_compiler`` (mingw-w64), when given,
    also binaries/win64. Raises ``NativeBuildError``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    guid = guid_of(fmu)
    ident = fmu.model_identifier
    with tempfile.TemporaryDirectory(prefix=f"phri_{ident}_") as tmp:
        tmp = Path(tmp)
        (tmp / fmu.generated).write_text(fmu.header(guid))
        names = [name for name, _ in fmu.files()]
        for name, path in fmu.files():
            shutil.copy2(path, tmp / name)
        includes = (tmp, fmi2_headers())
        sources = [tmp / s for s in fmu.all_sources]
        binaries = {f"binaries/linux64/{ident}.so": compile_library(
            compiler, sources, includes, tmp / f"{ident}.so")}
        if win64_compiler:
            binaries[f"binaries/win64/{ident}.dll"] = compile_library(
                win64_compiler, sources, includes, tmp / f"{ident}.dll", "win64")
        dest = out_dir / fmu.fmu_name
        partial = dest.with_suffix(".fmu.partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", model_description(fmu, guid))
            for arcname, path in binaries.items():
                zf.write(path, arcname)
            for name in (*names, fmu.generated):
                zf.write(tmp / name, f"sources/{name}")
        os.replace(partial, dest)
    return dest
