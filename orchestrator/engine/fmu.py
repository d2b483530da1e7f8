"""FMI 2.0 co-simulation FMUs: load once, call fast, fail loudly.

``FMUModel`` is one FMU file: hashed (SHA-256, recorded in run.json), its
modelDescription.xml parsed once (an FMI 2.0 one by ``fmi2_xml``, with the standard
library; an FMI 3.0 one by fmpy) and the archive extracted at most once per
process (``safe_extract``, cached by hash). ``FMUInstance`` is one instantiated
slave. It calls the FMI functions through the ctypes functions of its library
(``fmi2_binding.Slave``, the part of fmpy's ``FMU2Slave`` the engine uses, without
fmpy's imports), with value-reference arrays and value buffers built
once, so a step costs one call per type and direction and allocates nothing.

Every FMI call's status is checked: fmi2Discard, fmi2Error, fmi2Fatal and
fmi2Pending raise ``FMUError`` naming the component, the FMU file, the call,
the simulation time and the FMU's last logged message. The FMU's log messages
(``fmi2CallbackLogger``) go to Python logging, logger
``orchestrator.engine.fmu.<component>``: fmi2OK -> DEBUG, fmi2Warning and fmi2Discard
-> WARNING, fmi2Error -> ERROR, fmi2Fatal -> CRITICAL.

After fmi2Error an instance is only freed (fmi2FreeInstance; fmi2Terminate is
not allowed there); after fmi2Fatal no further call is made to it at all, as
FMI 2.0 section 2.1.3 requires.
"""

import atexit
import contextlib
import ctypes
import os
import stat
from _thread import allocate_lock  # threading.Lock, without importing threading
from collections import deque

from . import fmi2_binding, fmi3_types
from .errors import FMUError, SystemDescriptionError
from .lazylog import CRITICAL, DEBUG, ERROR, INFO, WARNING, Logger
from .paths import PathAttribute, pure, real_file

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
_LEVELS = (DEBUG, WARNING, WARNING, ERROR, CRITICAL, INFO)
INT32 = (-(2**31), 2**31 - 1)
SSV_TYPE_OF = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
               "Boolean": "Boolean", "String": "String"}

log = Logger(__name__)

_extract_lock = allocate_lock()
_sinks = {}  # live instance name -> FMUInstance (log messages are routed by instance name)
_sink_lock = allocate_lock()
_router = None  # the logger callback of fmpy's C types (MEInstance)
_extract_root = None
_extracted = {}  # sha256 -> directory
_models = {}  # (path, size, mtime_ns) -> FMUModel
_screened = {}  # (path, size, mtime_ns) -> fmiVersion of an FMU that passed the screen
_parsed = {}  # the same key -> what _look found, until an FMUModel takes it


def _remove_at_exit(path):
    """Remove ``path`` when this process ends, also when it is a multiprocessing or Dask
    worker (those end with os._exit, which skips atexit, after running multiprocessing's
    finalizers). Only the process that made ``path`` removes it: a forked child inherits
    both registrations and neither runs in it."""
    import multiprocessing.util

    owner = os.getpid()

    def remove():
        if os.getpid() == owner:
            import shutil

            shutil.rmtree(path, ignore_errors=True)

    atexit.register(remove)
    multiprocessing.util.Finalize(None, remove, exitpriority=0)


def release_extractions():
    """Remove this process's FMU extractions now (what happens at exit anyway); the FMUs
    extract again when next loaded. For a caller that checks its temporary folder."""
    global _extract_root
    with _extract_lock:
        if _extract_root is not None:
            import shutil

            shutil.rmtree(_extract_root, ignore_errors=True)
        _extract_root = None
        _extracted.clear()


def _extract_dir(sha256, archive):
    """The directory holding FMU ``archive`` extracted: once per process per content hash."""
    global _extract_root
    with _extract_lock:
        if sha256 in _extracted:
            return _extracted[sha256]
        from . import extract_cache

        cached = extract_cache.extracted(archive, sha256)
        if cached is not None:  # the per-user cache's entry of these bytes
            _extracted[sha256] = cached
            return cached
        from .archive import safe_extract  # with zipfile: not for an FMU the cache holds

        if _extract_root is None:
            import tempfile

            _extract_root = tempfile.mkdtemp(prefix="phri-fmus-")
            _remove_at_exit(_extract_root)
        dest = os.path.join(_extract_root, sha256[:20])
        safe_extract(archive, dest)
        _extracted[sha256] = dest
        return dest


def file_sha256(path):
    """SHA-256 (hex) of a file, once per process per version of it (``extract_cache``)."""
    from .extract_cache import file_sha256 as digest

    return digest(path)


def _register_sink(name, instance):
    """A live-unique instance name (the component name unless one is alive already)."""
    with _sink_lock:
        unique, i = name, 1
        while unique in _sinks:
            i += 1
            unique = f"{name}#{i}"
        _sinks[unique] = instance
        return unique


def _unregister_sink(name):
    with _sink_lock:
        _sinks.pop(name, None)


def _route_message(env, instance_name, status, category, message):
    """The one FMI logger of the process: fmpy's native proxy, which formats printf-style
    messages, keeps a single Python callback for all instances, so messages are filed
    under the instance name the FMU passes."""
    try:
        name = instance_name.decode("utf-8", "replace") if instance_name else ""
        inst = _sinks.get(name)
        if inst is not None:
            inst._log(status, category, message)
        else:
            text = message.decode("utf-8", "replace") if message else ""
            log.log(_LEVELS[status] if 0 <= status < len(_LEVELS) else ERROR,
                    "[%s] %s", name, text)
    except Exception:  # a logger callback must never raise into the FMU
        pass


@contextlib.contextmanager
def host_imports_guarded():
    """Keep an in-process Python FMU from shadowing the host's packages.

    A pythonfmu FMU's binary prepends the FMU's ``resources/`` to ``sys.path`` and
    imports its slave there, with the copy of ``pythonfmu`` every such FMU ships
    (without its binaries). Left alone, later host imports resolve to those copies:
    ``import pythonfmu`` then yields the FMU's copy and ``phri-cosim build`` in the
    same process writes FMUs without binaries. So after fmi2Instantiate the new
    ``sys.path`` entries move to the end (the FMU's own late imports still work) and
    modules the FMU imported that the host can import itself are dropped from
    ``sys.modules`` (the slave keeps its references; the host re-imports its own).
    """
    import sys

    path_before = list(sys.path)
    modules_before = set(sys.modules)
    try:
        yield
    finally:
        # entries inserted by the FMU (possibly again: a second instance re-inserts them)
        added = []
        for p in sys.path:
            if sys.path.count(p) > path_before.count(p) and p not in added:
                added.append(p)
        if added:
            sys.path[:] = [p for p in path_before if p not in added] + added
        roots = [os.path.realpath(p) for p in added]
        if roots:
            import importlib.machinery  # only for an FMU that added to the path

            for name in [m for m in sys.modules if m not in modules_before]:
                origin = getattr(sys.modules[name], "__file__", None) or ""
                if not any(origin.startswith(r) for r in roots):
                    continue
                top = name.partition(".")[0]
                try:
                    host = importlib.machinery.PathFinder.find_spec(top, path_before)
                except (ImportError, ValueError):
                    host = None
                if host is not None:
                    del sys.modules[name]


def fmi_version_of(path):
    """The ``fmiVersion`` an FMU's modelDescription.xml declares, read without fmpy.

    This is the first look at an untrusted FMU, so it also screens it: the archive
    must be safe to extract (``archive.check_archive``: no ``..`` or absolute members,
    no links, no zip bomb), modelDescription.xml at most ``untrusted_xml.MAX_XML_BYTES`` and
    well-formed XML without DTD entities or external references (``untrusted_xml.parse_xml_bytes``,
    defusedxml). Only then does fmpy (lxml) parse it. Any failure is a
    ``SystemDescriptionError`` naming the FMU. A file that passed is not screened again
    until it changes (a batch checks its FMUs before every run), nor is one whose bytes
    have a checked entry in the extraction cache with the description kept from it
    (``fmi2_kept``, :func:`_look`).
    """
    try:
        real, st = real_file(path)
        key = (real, st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    if key is not None and key in _screened:
        return _screened[key]
    found = _look(path)
    md, root, _ = found
    version = md.fmiVersion if md is not None else root.get("fmiVersion")
    if key is not None:
        _screened[key] = version
        _parsed[key] = found  # for the FMUModel read next (the pre-flight check's)
        while len(_parsed) > 8:
            _parsed.pop(next(iter(_parsed)))
    return version


def _look(path):
    """``(md, None, None)``: the ``fmi2_xml.Description`` kept for the FMU ``path``'s bytes
    (``fmi2_kept.kept``: from a checked entry of the extraction cache); else ``(None, root,
    data)``: its modelDescription.xml parsed after the screen, and its bytes
    (:func:`_screen_data`)."""
    from .fmi2_kept import kept

    md = kept(path)
    if md is not None:
        return md, None, None
    return (None, *_screen_data(path))


def _screen_data(path):
    """The parsed modelDescription.xml of the FMU ``path``, after the screen of
    :func:`fmi_version_of`, and the bytes it was parsed from; from the extraction cache's
    entry of the same bytes when there is one (they passed ``archive.check_archive`` when
    it was made)."""
    from . import untrusted_xml

    name = os.path.basename(pure(path))  # Path(path).name
    data = _screen_cached(path, name)
    if data is None:
        import zipfile

        from . import archive

        try:
            zf = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError,
                EOFError) as exc:
            raise SystemDescriptionError(f"FMU {name}: not a readable FMU ({exc})") from None
        with zf:
            archive.check_archive(zf, path)
            try:
                info = zf.getinfo("modelDescription.xml")
            except KeyError:
                raise SystemDescriptionError(f"FMU {name}: no modelDescription.xml") from None
            if info.file_size > untrusted_xml.MAX_XML_BYTES:
                raise SystemDescriptionError(
                    f"FMU {name}: modelDescription.xml is {info.file_size} bytes, more than "
                    f"the limit of {untrusted_xml.MAX_XML_BYTES}")
            data = archive.read_member(zf, info, path)
    return untrusted_xml.parse_xml_bytes(data, f"FMU {name}: modelDescription.xml"), data


def _screen_cached(path, name):
    """The bytes of the modelDescription.xml of the FMU ``path`` from the extraction
    cache's entry of its bytes, or None (no entry of these bytes, or one whose manifest
    does not list the archive's member names)."""
    from . import extract_cache, untrusted_xml

    try:
        entry = extract_cache.existing(file_sha256(path))
    except OSError:
        return None
    names = extract_cache.member_names(entry) if entry is not None else None
    if names is None:
        return None
    if "modelDescription.xml" not in names:
        raise SystemDescriptionError(f"FMU {name}: no modelDescription.xml")
    with open(os.path.join(entry, "modelDescription.xml"), "rb") as fh:
        data = fh.read(untrusted_xml.MAX_XML_BYTES + 1)
    if len(data) > untrusted_xml.MAX_XML_BYTES:
        raise SystemDescriptionError(
            f"FMU {name}: modelDescription.xml is {os.path.getsize(fh.name)} bytes, more "
            f"than the limit of {untrusted_xml.MAX_XML_BYTES}")
    return data


class FMUModel:
    """One FMU file: its hash, model description and (lazily) extracted directory.
    ``path`` is the resolved file as a ``pathlib.Path``, ``file`` the same as a ``str``."""

    path = PathAttribute("file")

    def __init__(self, path):
        try:
            self.file, st = real_file(path)
        except OSError:
            st = None
        if st is None or not stat.S_ISREG(st.st_mode):
            raise SystemDescriptionError(f"FMU {str(path)!r} not found")
        self.sha256 = file_sha256(self.file)
        found = _parsed.pop((self.file, st.st_size, st.st_mtime_ns), None)
        # the screen of an untrusted archive, before it is read, or what is kept of it
        md, root, data = found if found is not None else _look(self.file)
        self._to_keep = None
        if md is not None:
            self.md = md
        else:
            try:
                if root.get("fmiVersion") == "2.0":
                    from . import fmi2_xml

                    self.md = fmi2_xml.read(root)
                else:  # FMI 3.0 (and what the pre-flight refuses): fmpy's reader
                    from fmpy import read_model_description

                    self.md = read_model_description(self.file, validate=False)
            except Exception as exc:  # both readers raise plain Exceptions for malformed FMUs
                raise SystemDescriptionError(
                    f"FMU {os.path.basename(self.file)}: cannot read modelDescription.xml "
                    f"({exc})") from None
            if root.get("fmiVersion") == "2.0":  # kept for the next run (fmi2_kept)
                from .fmi2_kept import pending

                self._to_keep = pending(self.md, root, data)
                self._keep()
        # FMI 3.0: Float64 is Real ... (engine/fmi3_types.py); {name: FMI 3.0 type}
        self.fmi3_types = (fmi3_types.normalise(self.md) if self.md.fmiVersion == "3.0"
                           else {})
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._dependencies = {}
        for u in (self.md.outputs or []):
            deps = None if u.dependencies is None else [d.name for d in u.dependencies]
            self._dependencies[u.variable.name] = deps
        cs, me = self.md.coSimulation, self.md.modelExchange
        self.model_identifier = (cs.modelIdentifier if cs is not None
                                 else me.modelIdentifier if me is not None else None)
        self._unzipdir = None

    def _keep(self):
        """Keep what ``fmi2_kept.pending`` made once the extraction cache's entry of this
        FMU's bytes is there (now, or when :attr:`unzipdir` makes it)."""
        if self._to_keep is None:
            return
        from .fmi2_kept import keep

        if keep(self.sha256, self._to_keep):
            self._to_keep = None

    @classmethod
    def load(cls, path):
        """The cached ``FMUModel`` of ``path`` (re-read when the file changes)."""
        try:
            p, st = real_file(path)
        except OSError:
            raise SystemDescriptionError(f"FMU {str(path)!r} not found") from None
        key = (p, st.st_size, st.st_mtime_ns)
        model = _models.get(key)
        if model is None:
            model = cls(p)
            _models[key] = model
        return model

    @property
    def fmi_version(self):
        return self.md.fmiVersion

    @property
    def guid(self):
        return self.md.guid

    @property
    def default_tolerance(self):
        """The DefaultExperiment's tolerance (None when the FMU gives none)."""
        tol = getattr(getattr(self.md, "defaultExperiment", None), "tolerance", None)
        return None if tol is None else float(tol)

    @property
    def unzipdir(self):
        if self._unzipdir is None:
            self._unzipdir = _extract_dir(self.sha256, self.file)
            self._keep()  # the extraction cache's entry is made by now
        return self._unzipdir

    def variable(self, name):
        return self.variables.get(name)

    def outputs(self):
        return [v for v in self.md.modelVariables if v.causality == "output"]

    def inputs(self):
        return [v for v in self.md.modelVariables if v.causality == "input"]

    def unit(self, var):
        if var.unit is not None:
            return var.unit
        dt = var.declaredType
        return getattr(dt, "unit", None) if dt is not None else None

    def feedthrough(self, output):
        """The inputs output ``output`` depends on directly: a list, or None when the
        FMU does not say (FMI 2.0: then it may depend on all of them)."""
        if output not in self._dependencies:
            return None
        deps = self._dependencies[output]
        if deps is None:
            return None
        inputs = {v.name for v in self.inputs()}
        return [d for d in deps if d in inputs]

    def binary_member(self, platform=None, interface=None):
        """The shared library of ``interface`` (CoSimulation or ModelExchange; default the
        CoSimulation one when the FMU has it) for ``platform``."""
        if platform is None and self.fmi_version == "3.0":  # by tuple: x86_64-linux
            import fmpy

            platform = fmpy.platform_tuple
        elif platform is None:
            platform = fmi2_binding.PLATFORM
        ident = self.model_identifier
        if interface == "ModelExchange" and self.md.modelExchange is not None:
            ident = self.md.modelExchange.modelIdentifier
        return f"binaries/{platform}/{ident}{fmi2_binding.SHARED_LIBRARY_EXTENSION}"

    def has_binary(self, platform=None, interface=None):
        return self.binary_member(platform, interface) in self._names()

    def _names(self):
        """The archive's member names, read once (a model is re-read when its file changes:
        ``FMUModel.load``)."""
        names = self.__dict__.get("_member_names")
        if names is None:  # from the extraction cache's manifest of these bytes, if any
            from . import extract_cache

            entry = extract_cache.existing(self.sha256)
            names = self._member_names = (extract_cache.member_names(entry)
                                          if entry is not None else None)
        if names is None:
            import zipfile

            with zipfile.ZipFile(self.file) as zf:
                names = self._member_names = frozenset(zf.namelist())
        return names

    def info(self):
        """What run.json records about this FMU."""
        return {"path": self.file, "sha256": self.sha256, "fmi_version": self.fmi_version,
                "model_name": self.md.modelName, "model_identifier": self.model_identifier,
                "guid": self.guid, "generation_tool": self.md.generationTool,
                "interfaces": [name for name, elem in (("CoSimulation", self.md.coSimulation),
                                                       ("ModelExchange", self.md.modelExchange))
                               if elem is not None]}


def coerce_value(var, value, where):
    """``value`` converted for FMI variable ``var`` (a ``ConfigError`` when it does not fit)."""
    from .errors import ConfigError

    t = var.type
    if t == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: Real variable needs a number, got {value!r}")
        return float(value)
    if t in ("Integer", "Enumeration"):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: {t} variable needs an integer, got {value!r}")
        if not INT32[0] <= value <= INT32[1]:
            raise ConfigError(f"{where}: {value} does not fit an FMI {t} (32-bit signed)")
        return value
    if t == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise ConfigError(f"{where}: Boolean variable needs true or false, got {value!r}")
    if t == "String":
        if isinstance(value, bool):
            raise ConfigError(f"{where}: String variable needs text, got {value!r}")
        if isinstance(value, (int, float, str)):
            return str(value)
        raise ConfigError(f"{where}: String variable needs text, got {value!r}")
    raise ConfigError(f"{where}: variables of type {t} are not supported")


_loaders = {}  # fmpy FMU class -> its subclass that reuses the C prototypes
_prototypes = {}  # fmpy FMU class -> [(function name, argnames, argtypes, restype)]


def fmpy_loader(cls):
    """``cls`` (fmpy's ``FMU2Slave`` or ``FMU2Model``) with the C prototypes of the FMI
    functions read once per process. fmpy derives them from its methods' annotations
    with ``inspect`` each time it loads a library, a few milliseconds an FMU that a batch
    of short runs would pay per run."""
    loader = _loaders.get(cls)
    if loader is not None:
        return loader

    def _loadFunctions(self):  # noqa: N802 (fmpy's name)
        known = _prototypes.get(cls)
        if known is None:
            cls._loadFunctions(self)
            _prototypes[cls] = [(name, f.argnames, f.argtypes, f.restype)
                                for name, f in self._functions.items()]
            return
        for name, argnames, argtypes, restype in known:
            f = getattr(self.dll, name)
            f.argnames, f.argtypes, f.restype = argnames, argtypes, restype
            self._functions[name] = f

    # fmpy picks the functions' prefix by the class name: keep it
    loader = _loaders[cls] = type(cls.__name__, (cls,), {"_loadFunctions": _loadFunctions})
    return loader


class FMUInstance:
    """One instantiated co-simulation slave of an ``FMUModel``."""

    _set_plans = None  # (variable names) -> the calls of set_values, per instance

    def __init__(self, model, name, logging_on=True):
        self.model = model
        self.name = name
        self.instance_name = _register_sink(name, self)
        self.logger = Logger(f"orchestrator.engine.fmu.{name}")
        self.messages = deque(maxlen=10)  # (status, message) of warnings and worse
        self.logging_on = logging_on
        self.state = "loaded"  # instantiated, error, fatal, freed
        self.time = None
        try:
            unzipdir = model.unzipdir
        except SystemDescriptionError as exc:  # the archive, not the FMU's code: exit 2
            _unregister_sink(self.instance_name)
            raise SystemDescriptionError(f"FMU {name!r} ({model.path.name}): cannot extract "
                                         f"it: {exc}") from None
        cwd = os.getcwd()
        try:
            self.fmu = self._load(unzipdir)
        except Exception as exc:
            os.chdir(cwd)  # fmpy changes into the binary's folder and, when it fails, stays
            _unregister_sink(self.instance_name)
            why = str(exc).replace(str(unzipdir) + os.sep, f"{model.path.name}!/")  # the
            # user's file, not the extraction folder, which is gone when the message is read
            raise FMUError(f"FMU {name!r} ({model.path.name}): cannot load its shared library "
                           f"({why})", component=name, call="load") from None
        self._f = self.fmu._functions
        self.component = None

    def _load(self, unzipdir):
        """This instance's shared library (co-simulation): an ``fmi2_binding.Slave``."""
        return fmi2_binding.Slave(
            guid=self.model.guid, unzipDirectory=unzipdir,
            modelIdentifier=self.model.md.coSimulation.modelIdentifier,
            instanceName=self.instance_name)

    def _new_callbacks(self):
        """The callback functions ``fmi2Instantiate`` gets, of the C types of the library
        object ``_load`` made (``fmi2_binding``'s; fmpy's for an fmpy object)."""
        return fmi2_binding.callbacks(_route_message)

    @staticmethod
    def _fmpy_callbacks():
        """The callback functions for an fmpy FMI 2.0 object (``MEInstance``)."""
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        global _router
        if _router is None:
            _router = fmi2CallbackLoggerTYPE(_route_message)
        cb = fmi2CallbackFunctions()
        cb.logger = _router
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))  # formats printf-style messages natively
        except Exception:  # pragma: no cover - the proxy only formats variadic arguments
            pass
        return cb

    # -- logging -----------------------------------------------------------------------

    def _log(self, status, category, message):
        try:
            text = message.decode("utf-8", "replace") if message else ""
            cat = category.decode("utf-8", "replace") if category else ""
            level = _LEVELS[status] if 0 <= status < len(_LEVELS) else ERROR
            if status >= 1:
                self.messages.append((status, text))
            self.logger.log(level, "[%s] %s%s", STATUS[status] if 0 <= status < 6 else status,
                            f"{cat}: " if cat else "", text)
        except Exception:  # a logger callback must never raise into the FMU
            pass

    def last_message(self):
        for status, text in reversed(self.messages):
            if status >= 2:
                return text
        return self.messages[-1][1] if self.messages else ""

    # -- errors --------------------------------------------------------------------------

    def error(self, call, status, time=None, detail=None):
        """The ``FMUError`` for ``call`` returning ``status``; marks the instance."""
        label = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
        when = "" if time is None else f" at t = {time:.9g} s"
        if call == "fmi2Instantiate":
            msg = f"FMU {self.name!r} ({self.model.path.name}): fmi2Instantiate failed{when}"
        else:
            msg = f"FMU {self.name!r} ({self.model.path.name}) returned {label} from {call}{when}"
        last = detail if detail is not None else self.last_message()
        if last:  # on one line: a batch's status keeps only the first line of a message
            msg += ": " + " | ".join(line.strip() for line in str(last).splitlines()
                                     if line.strip())
        if status == 2:
            msg += (" (fmi2Discard: the FMU could not complete the request; the master stops "
                    "the run, see docs/master.md)")
        elif status == 5:
            msg += " (asynchronous fmi2DoStep is not supported)"
        if status >= 4 or status == 5:
            self.state = "fatal"
        elif status >= 2:
            self.state = "error"
        exc = FMUError(msg, component=self.name, call=call, time=time)
        exc.status = label
        exc.fmu = self.model.file
        return exc

    def raw(self, name):
        """The ctypes function of FMI call ``name`` (status checks are the caller's)."""
        return self._f[name]

    def _call(self, name, *args):
        status = self._f[name](*args)
        if status > 1:
            raise self.error(name, status, self.time)
        return status

    # -- life cycle ----------------------------------------------------------------------

    def instantiate(self):
        cb = self._new_callbacks()
        self._callbacks = cb
        try:
            with host_imports_guarded():
                self.fmu.instantiate(callbacks=cb, loggingOn=self.logging_on)
        except Exception:
            exc = self.error("fmi2Instantiate", 3, None,
                             self.last_message() or "it returned NULL")
            self.state = "loaded"  # no instance to free; the library is unloaded by close()
            raise exc from None
        self.component = self.fmu.component
        self.state = "instantiated"

    def set_values(self, values):
        """Set {name: value} (already coerced) with one call per type, in the order the
        types first appear in ``values``."""
        names = tuple(values)
        plans = self._set_plans
        if plans is None:
            plans = self._set_plans = {}
        plan = plans.get(names)
        if plan is None:  # the calls for these names, worked out once per instance
            plan = plans[names] = _set_plan(self.model, names)
        for call, vrs, n, ctype, convert, group in plan:
            if convert is None:
                buf = ctype(*[values[k] for k in group])
            else:
                buf = ctype(*[convert(values[k]) for k in group])
            self._call(call, self.component, vrs, n, buf)

    def setup(self, start, stop=None, tolerance=None):
        """fmi2SetupExperiment; ``tolerance``: the relative tolerance (toleranceDefined
        false when None)."""
        self.time = start
        self._call("fmi2SetupExperiment", self.component, 0 if tolerance is None else 1,
                   0.0 if tolerance is None else float(tolerance), start,
                   1 if stop is not None else 0, 0.0 if stop is None else stop)

    def enter_initialization(self):
        self._call("fmi2EnterInitializationMode", self.component)

    def exit_initialization(self):
        self._call("fmi2ExitInitializationMode", self.component)

    def do_step(self, t, h):
        self.time = t
        status = self._f["fmi2DoStep"](self.component, t, h, 1)
        if status > 1:
            raise self.error("fmi2DoStep", status, t)

    def close(self):
        """Terminate and free, as far as the instance's state allows; never raises."""
        if self.state == "instantiated":
            try:
                status = self._f["fmi2Terminate"](self.component)
                if status > 1:
                    self.logger.warning("fmi2Terminate returned %s", STATUS[min(status, 5)])
                    if status >= 4:
                        self.state = "fatal"
            except Exception as exc:  # pragma: no cover
                self.logger.warning("fmi2Terminate failed: %s", exc)
        if self.state in ("instantiated", "error"):
            try:
                self.fmu.freeInstance()
            except Exception as exc:  # pragma: no cover
                self.logger.warning("fmi2FreeInstance failed: %s", exc)
            self.state = "freed"
        elif self.state == "loaded":
            with contextlib.suppress(Exception):
                self.fmu.freeLibrary()
            self.state = "freed"
        # "fatal": FMI 2.0 allows no further call; the instance is abandoned
        _unregister_sink(self.instance_name)


# what set_values calls for each type: (call, ctypes element type, conversion or None)
_SETTERS = {"Real": ("fmi2SetReal", ctypes.c_double, None),
            "Integer": ("fmi2SetInteger", ctypes.c_int, None),
            "Enumeration": ("fmi2SetInteger", ctypes.c_int, None),
            "Boolean": ("fmi2SetBoolean", ctypes.c_int, lambda v: 1 if v else 0),
            "String": ("fmi2SetString", ctypes.c_char_p, lambda v: str(v).encode("utf-8"))}


def _set_plan(model, names):
    """The calls that set the variables ``names`` of ``model``: one per type, in the order
    the types first appear (the names of one type in their order); (call, value
    references, count, ctypes array type, conversion or None, the names)."""
    groups = {}
    for name in names:
        var = model.variables[name]
        groups.setdefault(var.type, []).append((var.valueReference, name))
    plan = []
    for type_, items in groups.items():
        if type_ not in _SETTERS:  # as before: a type without a set call is not set
            continue
        call, ctype, convert = _SETTERS[type_]
        n = len(items)
        vrs = (ctypes.c_uint * n)(*(vr for vr, _ in items))
        plan.append((call, vrs, n, ctype * n, convert, tuple(k for _, k in items)))
    return tuple(plan)
