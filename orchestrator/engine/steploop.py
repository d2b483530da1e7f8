"""The compiled step loop: ``steploop.c`` built with the system C compiler, run through ctypes.

``Master._loop`` hands its communication steps to the C function ``phri_steploop_run``
when every instance is a co-simulation ``FMUInstance`` (or a subclass that changes only
its life cycle, as the batch's instance pool does, not ``raw``, ``do_step`` or ``_load``):
its FMI calls are then the FMU's own C functions. The C loop does what the Python
loop does, in the same order, and only moves doubles (the communication points
t_k = t0 + k h are computed as Python computes them), so both give bit-identical results;
the Python loop stays the reference and the fallback.

Build: on first use, ``steploop.c`` is compiled (``$CC``, else cc, gcc or clang on PATH)
into a cache directory, ``$PHRI_COSIM_CACHE``, else ``$XDG_CACHE_HOME/phri-cosim`` or
``~/.cache/phri-cosim`` (a temporary directory when it is not writable), as
``steploop-<hash>.so``, the hash taken over the source, the flags and the machine; written
to a temporary name and renamed, so processes racing to build it never load a half-written
file.

The Python loop runs instead, with one INFO log line saying why, when
``PHRI_COSIM_STEP_LOOP=python`` is set, on Windows, without a C compiler, or when the
compile fails.
"""

import ctypes
import os
import sys
from _thread import allocate_lock  # threading.Lock, without importing threading

from .fmi2_binding import machine
from .lazylog import Logger
from .paths import as_path

# steps per call: Ctrl-C and SIGTERM get through between calls, and a streaming recorder
# writes its rows out (``recording.CHUNK_ROWS``, the rows it holds between flushes)
CHUNK = 4096

SOURCE = os.path.join(os.path.dirname(os.path.realpath(__file__)), "steploop.c")
ENV = "PHRI_COSIM_STEP_LOOP"  # "python": always the Python loop
CFLAGS = ("-std=c11", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-Wall", "-Wextra")
PHASE_SET, PHASE_STEP, PHASE_GET = 0, 1, 2

log = Logger(__name__)

_lock = allocate_lock()
_loaded = {}  # .so path -> the loaded library
_failed = {}  # (.so path, compiler) -> why the compile failed
_resolved = {}  # _where() -> the .so path last loaded for it


class _Transfer(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("real", ctypes.c_int32), ("n", ctypes.c_int32),
                ("vrs", ctypes.c_void_p), ("buf", ctypes.c_void_p), ("src", ctypes.c_void_p)]


class _Component(ctypes.Structure):
    _fields_ = [("component", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("n_sets", ctypes.c_int32), ("n_gets", ctypes.c_int32),
                ("sets", ctypes.POINTER(_Transfer)), ("gets", ctypes.POINTER(_Transfer))]


class _Plan(ctypes.Structure):
    _fields_ = [("n_components", ctypes.c_int32), ("jacobi", ctypes.c_int32),
                ("components", ctypes.POINTER(_Component)),
                ("t0", ctypes.c_double), ("h", ctypes.c_double),
                ("R", ctypes.c_void_p), ("I", ctypes.c_void_p),
                ("data", ctypes.c_void_p), ("n_columns", ctypes.c_int64),
                ("n_rec_real", ctypes.c_int32), ("n_rec_int", ctypes.c_int32),
                ("rec_real", ctypes.c_void_p), ("rec_int", ctypes.c_void_p),
                ("rows", ctypes.c_void_p), ("row0", ctypes.c_int64)]


class _Failure(ctypes.Structure):
    _fields_ = [("component", ctypes.c_int32), ("phase", ctypes.c_int32),
                ("index", ctypes.c_int32), ("status", ctypes.c_int32)]


# --------------------------------------------------------------------------- the build

def find_compiler():
    """The C compiler: ``$CC`` if set (and found), else cc, gcc or clang on PATH; or None.
    The one search: ``phri-cosim build`` (the shim, the native FMUs) uses it too."""
    import shutil

    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    return None


def cache_dir():
    """Where the compiled loop is kept (a ``pathlib.Path``, or None): :func:`cache_folder`."""
    folder = cache_folder()
    return None if folder is None else as_path(folder)


def cache_folder():
    """Where the compiled loop is kept: a user cache directory, else a temporary one (a
    ``str``), or None when neither can be made writable."""
    root = os.environ.get("PHRI_COSIM_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        root = os.path.join(base, "phri-cosim")
    for d in _cache_candidates(root):
        try:
            os.makedirs(d, exist_ok=True)
            if os.access(d, os.W_OK | os.X_OK):
                return d
        except OSError:
            continue
    return None


def _cache_candidates(root):
    yield root
    import tempfile  # only when the user cache directory is refused

    yield os.path.join(tempfile.gettempdir(), f"phri-cosim-{os.getuid()}")


def library_name(source=None):
    """``steploop-<hash>.so`` (``<stem>-<hash>.so`` of another ``source``): the hash of
    the source, the flags and the machine."""
    from .digest import sha256

    source = SOURCE if source is None else source
    with open(source, "rb") as fh:
        h = sha256(fh.read())
    h.update(" ".join(CFLAGS).encode())
    h.update(f"{sys.platform} {machine()}".encode())
    stem = os.path.splitext(os.path.basename(source))[0]
    return f"{stem}-{h.hexdigest()[:16]}.so"


def _compile(compiler, dest, source=None):
    """Compile ``source`` (default ``steploop.c``) into ``dest`` atomically; returns None
    or why it failed."""
    import subprocess
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(dest) + ".", suffix=".tmp",
                               dir=os.path.dirname(dest))
    os.close(fd)
    cmd = [compiler, *CFLAGS, os.fspath(SOURCE if source is None else source), "-o", tmp]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            return f"compiling it failed ({' '.join(cmd)}): {(proc.stdout + proc.stderr).strip()}"
        os.replace(tmp, dest)  # atomic: a racing process loads either no file or a whole one
        return None
    except (OSError, subprocess.SubprocessError) as exc:
        return f"compiling it failed ({' '.join(cmd)}): {exc}"
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _load(path):
    lib = ctypes.CDLL(str(path))
    fn = lib.phri_steploop_run
    fn.argtypes = (ctypes.POINTER(_Plan), ctypes.c_int64, ctypes.c_int64,
                   ctypes.POINTER(_Failure))
    fn.restype = ctypes.c_int64
    csv = lib.phri_csv_rows
    csv.argtypes = (ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p,
                    ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64)
    csv.restype = ctypes.c_int64
    scan = lib.phri_first_nonfinite
    scan.argtypes = (ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64,
                     ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p)
    scan.restype = None
    return lib


def _where(source):
    """What :func:`cache_dir` and :func:`library_name` depend on: the cache's variables,
    the source file (its path, size and modification time) and the flags."""
    source = os.fspath(source)  # os.stat of a str: half the cost of a Path's
    try:
        st = os.stat(source)
    except OSError:
        return None
    return (os.environ.get("PHRI_COSIM_CACHE"), os.environ.get("XDG_CACHE_HOME"),
            os.environ.get("HOME"), source, st.st_size, st.st_mtime_ns, st.st_ino,
            tuple(CFLAGS))


def _library():
    """(the loaded ``steploop.c`` library, None), or (None, why the Python loop runs)."""
    if os.environ.get(ENV, "").strip().lower() == "python":
        return None, f"{ENV}=python is set"
    return compiled(SOURCE, _load)


def compiled(source, load):
    """(``load(path)`` of the C file ``source`` built as :func:`_library` builds the step
    loop's: once per version of it into the cache directory, loaded once per process,
    None), or (None, why it is not available). The step loop's builder for another C
    source: the study's metrics (``orchestrator/study/metrics.c``)."""
    source = os.fspath(source)
    if sys.platform == "win32":
        return None, "the compiled step loop is not built on Windows"
    where = _where(source)
    lib = _loaded.get(_resolved.get(where))
    if lib is not None:  # every run but the first: no directory made, no source hashed
        return lib, None
    directory = cache_folder()
    if directory is None:
        return None, "no writable cache directory for the compiled step loop"
    path = os.path.join(directory, library_name(source))
    with _lock:
        if path in _loaded:
            _resolved[where] = path
            return _loaded[path], None
        if os.path.isfile(path):
            try:
                _loaded[path] = load(path)
                _resolved[where] = path
                return _loaded[path], None
            except (OSError, AttributeError) as exc:  # e.g. truncated by hand: build again
                log.debug("cannot load %s (%s); compiling it again", path, exc)
        compiler = find_compiler()
        if compiler is None:
            return None, ("no C compiler ($CC, cc, gcc, clang) to build the compiled step "
                          "loop (Debian package gcc)")
        why = _failed.get((path, compiler)) or _compile(compiler, path, source)
        if why is None:
            try:
                _loaded[path] = load(path)
                _resolved[where] = path
                return _loaded[path], None
            except (OSError, AttributeError) as exc:
                why = f"loading {path} failed: {exc}"
        _failed[(path, compiler)] = why
        return None, why


def run_function():
    """(the C function ``phri_steploop_run``, None), or (None, why the Python loop runs)."""
    lib, why = _library()
    return (None, why) if lib is None else (lib.phri_steploop_run, None)


def library():
    """(the loaded ``steploop.c`` library, None), or (None, why the Python loop runs): for
    a caller that takes several of its functions for one run (one look-up)."""
    return _library()


def csv_function():
    """The C function ``phri_csv_rows`` (the CSV formatter of ``recording.csv_rows``), or
    None where the compiled loop is not available (then ``recording.csv_text`` formats)."""
    lib, _ = _library()
    return None if lib is None else lib.phri_csv_rows


def nonfinite_function():
    """The C function ``phri_first_nonfinite`` (``recording.first_nonfinite``), or None
    where the compiled loop is not available."""
    lib, _ = _library()
    return None if lib is None else lib.phri_first_nonfinite


# --------------------------------------------------------------------------- the plan

def c_function_address(f):
    """The address of a ctypes function of a C library, or None (a Python callable)."""
    if isinstance(f, ctypes._CFuncPtr):
        addr = ctypes.cast(f, ctypes.c_void_p).value
        return addr or None
    return None


class Plan:
    """The master's compiled plan packed into ``steploop.c``'s structures (:meth:`retarget`
    points a packed plan at another run's grid and recording table).

    ``ordered``: the master's ``_Compiled`` components in stepping order; ``R_c``/``I_c``
    the value tables; ``data`` the recording table (a flat ctypes double array, row-major,
    ``n_columns`` to a row, ``n_steps`` + 1 rows: time, the Reals ``rec_real``, the
    integers ``rec_int``); ``rows_slot`` a ctypes double array whose first element the
    row count is written to after each step, or None;
    ``window``: ``data`` holds one chunk of rows (``CHUNK`` + 1), the one :meth:`rebase`
    names, not the whole run.
    Raises ``ValueError`` if a call is not a C function (then the Python loop runs).
    """

    def __init__(self, ordered, *, jacobi, t0, h, n_steps, R_c, I_c, rec_real, rec_int, data,
                 n_columns, rows_slot=None, window=False):
        self.ordered = ordered
        self.n_columns = 1 + len(rec_real) + len(rec_int)
        self._fixed = []  # everything a pointer in the plan points into, but the recording
        self.components = (_Component * len(ordered))()
        for c_comp, cc in zip(self.components, ordered, strict=True):
            sets = (_Transfer * max(1, len(cc.sets)))()
            for x, (f, vrs, n, buf, table_c, pairs, _call) in zip(sets, cc.sets, strict=False):
                src = _int64s(i for _, i in sorted(pairs))
                self._fill(x, f, table_c is R_c, n, vrs, ctypes.addressof(buf), src)
            gets = (_Transfer * max(1, len(cc.gets)))()
            for x, (f, vrs, n, buf, call) in zip(gets, cc.gets, strict=False):
                self._fill(x, f, call == "fmi2GetReal", n, vrs, ctypes.addressof(buf), None)
            do_step = c_function_address(cc.inst.raw("fmi2DoStep"))
            if do_step is None or not cc.ptr:
                raise ValueError(f"component {cc.name!r}: fmi2DoStep is not a C function")
            c_comp.component = cc.ptr
            c_comp.do_step = do_step
            c_comp.n_sets, c_comp.n_gets = len(cc.sets), len(cc.gets)
            c_comp.sets, c_comp.gets = sets, gets
            self._fixed += [sets, gets]
        n_real, n_int = len(rec_real), len(rec_int)
        rec_real, rec_int = _int64s(rec_real), _int64s(rec_int)
        self._fixed += [rec_real, rec_int, R_c, I_c]
        p = self.plan = _Plan()
        p.n_components, p.jacobi = len(ordered), 1 if jacobi else 0
        p.components = self.components
        p.R, p.I = ctypes.addressof(R_c), ctypes.addressof(I_c)
        p.n_rec_real, p.n_rec_int = n_real, n_int
        p.rec_real, p.rec_int = ctypes.addressof(rec_real), ctypes.addressof(rec_int)
        self.failure = _Failure()
        self.retarget(t0=t0, h=h, n_steps=n_steps, data=data, n_columns=n_columns,
                      rows_slot=rows_slot, window=window)

    def retarget(self, *, t0, h, n_steps, data, n_columns, rows_slot=None, window=False):
        """The run's grid and recording table: a plan packed for one run of the same
        components and value tables serves the next (``orchestrator.engine.reuse``).
        Raises ``ValueError`` as the constructor does."""
        needed = min(n_steps, CHUNK) + 1 if window else n_steps + 1
        if not (isinstance(data, ctypes.Array) and data._type_ is ctypes.c_double
                and n_columns == self.n_columns and len(data) >= needed * n_columns):
            raise ValueError("the recording table is not a ctypes double array of a row per "
                             "communication point and a column per variable")
        if rows_slot is not None and not (isinstance(rows_slot, ctypes.Array)
                                          and rows_slot._type_ is ctypes.c_double):
            raise ValueError("the recorder's rows_slot is not a ctypes double array")
        self._keep = [data, rows_slot]  # the recording the plan points into
        p = self.plan
        p.t0, p.h = t0, h
        p.data, p.n_columns, p.row0 = ctypes.addressof(data), n_columns, 0
        p.rows = None if rows_slot is None else ctypes.addressof(rows_slot)
        ctypes.memset(ctypes.addressof(self.failure), 0, ctypes.sizeof(self.failure))

    def rebase(self, row0):
        """The recording table now holds the rows from ``row0`` on (a chunk window)."""
        self.plan.row0 = row0

    def _fill(self, x, f, real, n, vrs, buf, src):
        addr = c_function_address(f)
        if addr is None:
            raise ValueError("an FMI get/set function is not a C function")
        x.fn, x.real, x.n = addr, 1 if real else 0, n
        x.vrs, x.buf = ctypes.addressof(vrs), buf
        if src is not None:
            self._fixed.append(src)
            x.src = ctypes.addressof(src)

    def run(self, fn, k0, k1):
        """Steps k0 .. k1-1: (steps completed, None) or, on a failure, (steps completed,
        (the ``_Compiled`` component, the call's name, its status, the phase))."""
        done = fn(ctypes.byref(self.plan), k0, k1, ctypes.byref(self.failure))
        f = self.failure
        if f.status <= 1:
            return done, None
        cc = self.ordered[f.component]
        if f.phase == PHASE_STEP:
            call = "fmi2DoStep"
        elif f.phase == PHASE_SET:
            call = cc.sets[f.index][-1]
        else:
            call = cc.gets[f.index][-1]
        return done, (cc, call, f.status, f.phase)


def _int64s(values):
    """A ctypes array of the ints ``values`` (at least one element)."""
    values = [int(v) for v in values]
    return (ctypes.c_int64 * max(1, len(values)))(*values)
