"""Compiled bytecode in a Python FMU: ``resources/**/__pycache__/*.pyc`` beside its sources.

pythonfmu's binary imports the slave from the FMU's extracted ``resources/``. Without
bytecode there every fresh extraction compiles each module from source again (some 25
modules: the slave, its core, the shell, the FMU's copy of pythonfmu), which is most of
the first ``fmi2Instantiate``. :func:`add_bytecode` adds, for each ``.py`` under
``resources/``, the ``.pyc`` the import system looks for (``importlib.util.
cache_from_source``, this interpreter's tag, e.g. ``cpython-311``), as a *checked
hash-based* pyc (PEP 552): it is used only while the source's hash matches, it holds no
time stamp, and an interpreter of another version ignores it and compiles from source as
before.

The same sources give the same bytes whatever the building process has imported: marshal
marks an object it meets more than once by its reference count, so a process that has
imported numpy writes other bytes than a bare one. The pycs are therefore compiled in a
child interpreter of fixed state (``python -I -S``: no site, no environment, the same
few modules every time).
"""

import base64
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import PurePosixPath

RESOURCES = "resources/"

# Run by ``python -I -S``: [[name, source base64], ...] on stdin, the pycs (base64) out.
_COMPILER = """
import base64, importlib.util, json, sys
from importlib._bootstrap_external import _code_to_hash_pyc
out = []
for name, text in json.load(sys.stdin):
    source = base64.b64decode(text)
    code = compile(source, name, "exec", dont_inherit=True)
    pyc = _code_to_hash_pyc(code, importlib.util.source_hash(source), checked=True)
    out.append(base64.b64encode(bytes(pyc)).decode("ascii"))
json.dump(out, sys.stdout)
"""


def compile_pycs(sources):
    """The checked pycs of ``sources`` ([(archive name, source bytes)]), compiled in a
    child interpreter of fixed state so that the bytes do not depend on this process."""
    request = json.dumps([[name, base64.b64encode(src).decode("ascii")]
                          for name, src in sources])
    done = subprocess.run([sys.executable, "-I", "-S", "-c", _COMPILER], input=request,
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"compiling the FMU's bytecode failed: {done.stderr.strip()}")
    return [base64.b64decode(text) for text in json.loads(done.stdout)]


def pyc_member(name):
    """The archive member of the checked pyc of source member ``name``."""
    cached = importlib.util.cache_from_source(str(PurePosixPath(name)))
    return PurePosixPath(cached).as_posix()


def add_bytecode(fmu_path):
    """Add the checked pycs of the FMU's ``resources/**/*.py`` (rewrites the archive,
    atomically; the other members keep their bytes, order and dates). Returns their
    number."""
    fmu_path = os.fspath(fmu_path)
    with zipfile.ZipFile(fmu_path) as src:
        infos = src.infolist()
        names = {i.filename for i in infos}
        sources = [i for i in infos if i.filename.startswith(RESOURCES)
                   and i.filename.endswith(".py") and pyc_member(i.filename) not in names]
        if not sources:
            return 0
        fd, tmp = tempfile.mkstemp(prefix=".bytecode-", suffix=".fmu",
                                   dir=os.path.dirname(os.path.abspath(fmu_path)))
        os.close(fd)
        try:
            pycs = compile_pycs([(i.filename, src.read(i)) for i in sources])
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
                for info in infos:
                    out.writestr(info, src.read(info))
                for info, pyc in zip(sources, pycs, strict=True):
                    entry = zipfile.ZipInfo(pyc_member(info.filename), info.date_time)
                    entry.compress_type = zipfile.ZIP_DEFLATED
                    entry.external_attr = info.external_attr
                    out.writestr(entry, pyc)
            os.replace(tmp, fmu_path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return len(sources)
