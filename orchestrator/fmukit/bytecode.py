"""Compiled bytecode in a Python FMU: ``resources/**/__pycache__/*.pyc`` beside its sources.

pythonfmu's binary imports the slave from the FMU's extracted ``resources/``. Without
bytecode there every fresh extraction compiles each module from source again (some 25
modules: the slave, its core, the shell, the FMU's copy of pythonfmu), which is most of
the first ``fmi2Instantiate``. :func:`add_bytecode` adds, for each ``.py`` under
``resources/``, the ``.pyc`` the import system looks for (``importlib.util.
cache_from_source``, this interpreter's tag, e.g. ``cpython-311``), as a *checked
hash-based* pyc (PEP 552): it is used only while the source's hash matches, it holds no
time stamp (the same sources give the same bytes), and an interpreter of another
version ignores it and compiles from source as before.
"""

import importlib.util
import os
import tempfile
import zipfile
from importlib._bootstrap_external import _code_to_hash_pyc
from pathlib import PurePosixPath

RESOURCES = "resources/"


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
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
                for info in infos:
                    out.writestr(info, src.read(info))
                for info in sources:
                    source = src.read(info)
                    code = compile(source, info.filename, "exec", dont_inherit=True)
                    pyc = _code_to_hash_pyc(code, importlib.util.source_hash(source),
                                            checked=True)
                    entry = zipfile.ZipInfo(pyc_member(info.filename), info.date_time)
                    entry.compress_type = zipfile.ZIP_DEFLATED
                    entry.external_attr = info.external_attr
                    out.writestr(entry, bytes(pyc))
            os.replace(tmp, fmu_path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return len(sources)
