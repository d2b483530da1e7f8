"""The FMI 2.0 Co-Simulation calls through ctypes, without fmpy.

A run of co-simulation FMUs needs a shared library loaded, its FMI functions with their
C prototypes, ``fmi2Instantiate`` with the callback functions, and the library freed.
fmpy does this too, but importing ``fmpy.fmi2`` runs fmpy's ``__init__``, which imports
its simulation module (numpy) and its lxml model-description reader: about 20 MB and a
fifth of a second before the first step. :class:`Slave` is that part of fmpy's
``FMU2Slave`` the engine uses, with the same interface (``_functions``, ``component``,
``instantiate``, ``freeInstance``, ``freeLibrary``), the same prototypes (the C types
fmpy declares, ``PROTOTYPES``), the same instantiation arguments and the same library
loading (from the binary's folder, every function of the FMI 2.0 Co-Simulation API
looked up at load: a library that lacks one fails to load, as with fmpy).
``tests/test_fmi2_binding.py`` checks it against fmpy's ``FMU2Slave``.

FMU log messages are printf-style and variadic, which ctypes cannot receive; fmpy's
native logger proxy formats them. Its library is loaded here from fmpy's package folder
by file location (the import system's finders find it without importing fmpy); without
it the messages arrive unformatted.
"""

import ctypes
import os
import sys
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)

from .paths import file_uri

# -- the platform, as fmpy names it ----------------------------------------------------


def machine():
    """The machine's name, as ``platform.machine()`` gives it (from ``os.uname`` where
    there is one: without importing ``platform``, a few ms of a command-line run)."""
    if hasattr(os, "uname"):
        return os.uname().machine
    import platform

    return platform.machine()


if sys.platform.startswith("win"):
    PLATFORM, SHARED_LIBRARY_EXTENSION = "win", ".dll"
elif sys.platform.startswith("darwin"):
    PLATFORM, SHARED_LIBRARY_EXTENSION = "darwin", ".dylib"
else:
    PLATFORM, SHARED_LIBRARY_EXTENSION = "linux", ".so"
if machine().lower() in {"aarch64", "arm64"}:
    PLATFORM += "64"
else:
    PLATFORM += "64" if sys.maxsize > 2**32 else "32"

# -- the FMI 2.0 C types ---------------------------------------------------------------

fmi2Component = c_void_p  # noqa: N816 (the FMI standard's names)
fmi2ComponentEnvironment = c_void_p  # noqa: N816
fmi2FMUstate = c_void_p  # noqa: N816
fmi2ValueReference = c_uint  # noqa: N816
fmi2Real = c_double  # noqa: N816
fmi2Integer = c_int  # noqa: N816
fmi2Boolean = c_int  # noqa: N816
fmi2String = c_char_p  # noqa: N816
fmi2Status = c_int  # noqa: N816
fmi2CoSimulation = 1  # noqa: N816

fmi2CallbackLoggerTYPE = CFUNCTYPE(None, fmi2ComponentEnvironment, fmi2String, fmi2Status,  # noqa: N816
                                   fmi2String, fmi2String)
fmi2CallbackAllocateMemoryTYPE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)  # noqa: N816
fmi2CallbackFreeMemoryTYPE = CFUNCTYPE(None, c_void_p)  # noqa: N816
fmi2StepFinishedTYPE = CFUNCTYPE(None, fmi2ComponentEnvironment, fmi2Status)  # noqa: N816


class fmi2CallbackFunctions(Structure):  # noqa: N801
    _fields_ = [
        ("logger", fmi2CallbackLoggerTYPE),
        ("allocateMemory", fmi2CallbackAllocateMemoryTYPE),
        ("freeMemory", fmi2CallbackFreeMemoryTYPE),
        ("stepFinished", fmi2StepFinishedTYPE),
        ("componentEnvironment", fmi2ComponentEnvironment),
    ]


_C, _VR, _N = fmi2Component, POINTER(fmi2ValueReference), c_size_t
_STATE = POINTER(fmi2FMUstate)
# every function of the FMI 2.0 Co-Simulation API: (argument types, result type), the
# prototypes fmpy's FMU2Slave declares
PROTOTYPES = {
    "fmi2GetTypesPlatform": ([], c_char_p),
    "fmi2GetVersion": ([], c_char_p),
    "fmi2SetDebugLogging": ([_C, fmi2Boolean, _N, POINTER(fmi2String)], fmi2Status),
    "fmi2Instantiate": ([fmi2String, c_int, fmi2String, fmi2String,
                         POINTER(fmi2CallbackFunctions), fmi2Boolean, fmi2Boolean], fmi2Component),
    "fmi2FreeInstance": ([_C], None),
    "fmi2SetupExperiment": ([_C, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real],
                            fmi2Status),
    "fmi2EnterInitializationMode": ([_C], fmi2Status),
    "fmi2ExitInitializationMode": ([_C], fmi2Status),
    "fmi2Terminate": ([_C], fmi2Status),
    "fmi2Reset": ([_C], fmi2Status),
    "fmi2GetReal": ([_C, _VR, _N, POINTER(fmi2Real)], fmi2Status),
    "fmi2GetInteger": ([_C, _VR, _N, POINTER(fmi2Integer)], fmi2Status),
    "fmi2GetBoolean": ([_C, _VR, _N, POINTER(fmi2Boolean)], fmi2Status),
    "fmi2GetString": ([_C, _VR, _N, POINTER(fmi2String)], fmi2Status),
    "fmi2SetReal": ([_C, _VR, _N, POINTER(fmi2Real)], fmi2Status),
    "fmi2SetInteger": ([_C, _VR, _N, POINTER(fmi2Integer)], fmi2Status),
    "fmi2SetBoolean": ([_C, _VR, _N, POINTER(fmi2Boolean)], fmi2Status),
    "fmi2SetString": ([_C, _VR, _N, POINTER(fmi2String)], fmi2Status),
    "fmi2GetFMUstate": ([_C, _STATE], fmi2Status),
    "fmi2SetFMUstate": ([_C, fmi2FMUstate], fmi2Status),
    "fmi2FreeFMUstate": ([_C, _STATE], fmi2Status),
    "fmi2SerializedFMUstateSize": ([_C, fmi2FMUstate, POINTER(c_size_t)], fmi2Status),
    "fmi2SerializeFMUstate": ([_C, fmi2FMUstate, POINTER(c_char), c_size_t], fmi2Status),
    "fmi2DeSerializeFMUstate": ([_C, POINTER(c_char), c_size_t, _STATE], fmi2Status),
    "fmi2GetDirectionalDerivative": ([_C, _VR, _N, _VR, _N, POINTER(fmi2Real),
                                      POINTER(fmi2Real)], fmi2Status),
    "fmi2SetRealInputDerivatives": ([_C, _VR, _N, POINTER(fmi2Integer), POINTER(fmi2Real)],
                                    fmi2Status),
    "fmi2GetRealOutputDerivatives": ([_C, _VR, _N, POINTER(fmi2Integer), POINTER(fmi2Real)],
                                     fmi2Status),
    "fmi2DoStep": ([_C, fmi2Real, fmi2Real, fmi2Boolean], fmi2Status),
    "fmi2CancelStep": ([_C], fmi2Status),
    "fmi2GetStatus": ([_C, c_int, POINTER(fmi2Status)], fmi2Status),
    "fmi2GetRealStatus": ([_C, c_int, POINTER(fmi2Real)], fmi2Status),
    "fmi2GetIntegerStatus": ([_C, c_int, POINTER(fmi2Integer)], fmi2Status),
    "fmi2GetBooleanStatus": ([_C, c_int, POINTER(fmi2Boolean)], fmi2Status),
    "fmi2GetStringStatus": ([_C, c_int, POINTER(fmi2String)], fmi2Status),
}

# -- the C library's memory functions and dlclose --------------------------------------

_libc = None


def _c_library():
    """(calloc, free, the library unloader), as fmpy declares them."""
    global _libc
    if _libc is None:
        if sys.platform.startswith("win"):  # pragma: no cover - the project runs on linux64
            calloc, free = ctypes.cdll.msvcrt.calloc, ctypes.cdll.msvcrt.free
            unload = ctypes.windll.kernel32.FreeLibrary
        else:  # the process's own symbols: the C library is loaded already
            own = ctypes.CDLL(None)
            calloc, free, unload = own.calloc, own.free, own.dlclose
        calloc.argtypes, calloc.restype = [c_size_t, c_size_t], c_void_p
        free.argtypes, free.restype = [c_void_p], None
        unload.argtypes = [c_void_p]
        _libc = (calloc, free, unload)
    return _libc


def _package_folder(name):
    """The folder of the top-level package ``name``, as ``importlib.util.find_spec``
    finds it (the module's own spec when imported, else the first of ``sys.meta_path``'s
    finders that knows it), without importing the package or importlib.util; None when
    no finder knows it."""
    module = sys.modules.get(name)
    if module is not None:
        spec = getattr(module, "__spec__", None)
    else:
        spec = None
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec = find(name, None) if find is not None else None
            if spec is not None:
                break
    locations = list(getattr(spec, "submodule_search_locations", None) or [])
    return locations[0] if locations else None


_proxy = None  # fmpy's native logger proxy: a function, or False when not found


def _logger_proxy():
    """fmpy's ``addLoggerProxy`` (its ``logging`` library), loaded by file location."""
    global _proxy
    if _proxy is None:
        _proxy = False
        try:
            folder = _package_folder("fmpy")
            lib = (os.path.join(folder, "logging", PLATFORM, "logging" + SHARED_LIBRARY_EXTENSION)
                   if folder else None)
            if lib and os.path.isfile(lib):
                f = ctypes.cdll.LoadLibrary(lib).addLoggerProxy
                f.argtypes, f.restype = [c_void_p], None
                _proxy = f
        except (ImportError, OSError, AttributeError, ValueError):  # pragma: no cover
            _proxy = False
    return _proxy or None


_routers = {}  # Python logger function -> its C callback (kept alive for the process)


def callbacks(route):
    """The ``fmi2CallbackFunctions`` of an instance: ``route(env, instance name, status,
    category, message)`` receives every log message (formatted by fmpy's native proxy
    when it is found), memory from the C library's calloc and free."""
    calloc, free, _ = _c_library()
    router = _routers.get(route)
    if router is None:
        router = _routers[route] = fmi2CallbackLoggerTYPE(route)
    cb = fmi2CallbackFunctions()
    cb.logger = router
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    proxy = _logger_proxy()
    if proxy is not None:
        proxy(ctypes.byref(cb))
    return cb


class Slave:
    """One FMI 2.0 Co-Simulation shared library of an extracted FMU, the interface of
    fmpy's ``FMU2Slave`` the engine uses. Raises ``OSError`` when the library is missing,
    cannot be loaded or lacks a function of the API (the caller names the FMU)."""

    def __init__(self, guid, unzipDirectory, modelIdentifier, instanceName=None):  # noqa: N803
        self.guid = guid
        self.unzipDirectory = unzipDirectory
        self.modelIdentifier = modelIdentifier
        self.instanceName = instanceName if instanceName is not None else modelIdentifier
        library_dir = os.path.abspath(os.path.join(unzipDirectory, "binaries", PLATFORM))
        path = os.path.join(library_dir, modelIdentifier + SHARED_LIBRARY_EXTENSION)
        if not os.path.isfile(path):
            raise OSError(f"Cannot find shared library {path}.")
        work_dir = os.getcwd()
        os.chdir(library_dir)  # as fmpy: some libraries resolve their dependencies there
        try:
            self.dll = ctypes.cdll.LoadLibrary(path)
        except OSError as exc:
            raise OSError(f"Failed to load shared library {path}. {exc}") from None
        finally:
            os.chdir(work_dir)
        self._functions = {}
        make = self.dll._FuncPtr  # what getattr(dll, name) makes, without its caching
        try:
            for name, (argtypes, restype) in PROTOTYPES.items():
                f = make((name, self.dll))  # AttributeError: the library lacks it
                f.argtypes, f.restype = argtypes, restype
                self._functions[name] = f
        except AttributeError as exc:
            self.freeLibrary()
            raise OSError(str(exc)) from None
        self.component = None
        self.callbacks = None

    def instantiate(self, visible=False, callbacks=None, loggingOn=False):  # noqa: N803
        """``fmi2Instantiate`` with fmpy's arguments (the resources folder as a file URI);
        raises ``RuntimeError`` when it returns NULL."""
        if callbacks is None:
            raise ValueError("callbacks are required (fmi2_binding.callbacks)")
        resources = file_uri(os.path.join(self.unzipDirectory, "resources"))
        self.callbacks = callbacks
        self.component = self._functions["fmi2Instantiate"](
            self.instanceName.encode("utf-8"), fmi2CoSimulation, self.guid.encode("utf-8"),
            resources.encode("utf-8"), ctypes.byref(callbacks), 1 if visible else 0,
            1 if loggingOn else 0)
        if self.component is None:
            raise RuntimeError("Failed to instantiate model")

    def freeInstance(self):  # noqa: N802
        self._functions["fmi2FreeInstance"](self.component)
        self.freeLibrary()

    def freeLibrary(self):  # noqa: N802
        _c_library()[2](self.dll._handle)
