"""The C the emitter writes, built into a shared library at run time and called through ctypes.

:func:`build` compiles a C source with the system's compiler (``$CC``, else ``cc``, ``gcc`` or
``clang`` on the PATH) and keeps the library in a cache directory, named by the hash of the source,
the compiler and its flags, so that a model is compiled once per machine, not once per kernel or
process. The directory (:func:`cache_dir`) is ``$COURSE_LIB_CACHE/codegen`` when that variable is
set, else ``codegen`` in the user's cache directory (platformdirs' ``user_cache_dir("course_lib")``:
``$XDG_CACHE_HOME/course_lib`` or ``~/.cache/course_lib`` on Linux), else a temporary directory
when neither is writable. Concurrent processes are safe: each compiles into a temporary file of its
own in the cache directory and renames it onto the entry (atomic on one file system), so a reader
sees a whole library or none. An entry that does not load (truncated, not a library: a full disk,
a crash, a copy from another machine) is compiled again and replaced, never fatal.
:func:`compiled_rhs` wraps a generated right-hand side ``int f(double t, const double *x, const
double *r, const double *p, double *xdot)`` as ``rhs(t, x, r, p) -> ndarray``.

Why ctypes and not cffi or a Cython extension: ctypes is in the standard library, needs no
build step of its own and loads any shared library; what it costs per call (about a microsecond)
is kept low by a lean hot path: the argument types are declared once, the state, inputs,
parameters and result live in preallocated buffers whose addresses are passed as plain integers,
and only the result is copied out. When the compiled function reports a mass matrix that is not
positive definite, the generated Python is called on the same arguments so that the error (and
its message naming the time and the pivot) is exactly the Python backend's.

What this module does not do: write C (:mod:`course_lib.codegen.emit`) or decide when to compile
(:func:`course_lib.codegen.numeric`, ``backend=``).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

__all__ = ["build", "compiled_rhs", "compiler", "compiler_available", "CompilerNotFound",
           "CompileError", "CompilerWarning", "CFLAGS", "cache_dir", "cache_key", "CACHE_ENV"]

CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC")
#: The environment variable that overrides the cache directory (its ``codegen`` subfolder).
CACHE_ENV = "COURSE_LIB_CACHE"
_LOADED: dict = {}
_WARNED = []


class CompilerNotFound(RuntimeError):
    """No C compiler: the compiled backend is not available."""


class CompileError(RuntimeError):
    """The C compiler rejected the generated source (a bug of the generator: please report)."""


class CompilerWarning(UserWarning):
    """The compiled backend was asked for implicitly but cannot be used; Python runs instead."""


def compiler() -> str | None:
    """Path of the C compiler to use: ``$CC`` if set (None if it does not exist), else cc/gcc/clang."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _no_compiler_message():
    cc = os.environ.get("CC")
    where = f"CC={cc!r} is not an executable" if cc else "no cc, gcc or clang on the PATH"
    return (f"no C compiler found ({where}), so the compiled right-hand side is not available. "
            "Install one (Debian/Ubuntu: apt-get install gcc) or set CC to its path; "
            "numeric(model, backend='python') runs the generated Python instead.")


def compiler_available(*, warn=False) -> bool:
    """Whether a C compiler is present; with ``warn``, say once per process when it is not."""
    if compiler() is not None:
        return True
    if warn and not _WARNED:
        _WARNED.append(True)
        warnings.warn(_no_compiler_message() + " Using the generated Python.", CompilerWarning,
                      stacklevel=3)
    return False


def _user_cache_root() -> Path:
    try:
        import platformdirs   # jupyter_core's dependency: present wherever the course runs
    except ImportError:       # pragma: no cover - the XDG rule by hand
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        return Path(base) / "course_lib"
    return Path(platformdirs.user_cache_dir("course_lib", appauthor=False))


def cache_dir() -> Path:
    """The directory of the compiled libraries (created): ``$COURSE_LIB_CACHE/codegen``, else
    ``codegen`` in the user's cache directory, else a temporary one when neither is writable."""
    base = os.environ.get(CACHE_ENV)
    path = (Path(base) if base else _user_cache_root()) / "codegen"
    try:
        path.mkdir(parents=True, exist_ok=True)
        if os.access(path, os.W_OK):
            return path
    except OSError:
        pass
    path = Path(tempfile.gettempdir()) / f"course_lib-codegen-{os.getuid()}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_key(source: str, cc: str) -> str:
    """The name of ``source``'s entry: the hash of the source, the compiler and :data:`CFLAGS`."""
    return hashlib.sha256("\0".join((source, cc, *CFLAGS)).encode()).hexdigest()[:24]


def _compile_into(cc, source, folder: Path, target: Path):
    """Compile ``source`` into a temporary file of ``folder`` and rename it onto ``target``."""
    fd, tmp_so = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".so.tmp", dir=folder)
    os.close(fd)
    src = Path(tmp_so[:-len(".so.tmp")] + ".c")
    try:
        src.write_text(source)
        proc = subprocess.run([cc, *CFLAGS, str(src), "-o", tmp_so, "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            text = "\n".join((proc.stderr or proc.stdout).splitlines()[:12])
            raise CompileError(f"{cc} could not compile the generated C:\n{text}")
        os.replace(tmp_so, target)   # atomic: a concurrent process sees a whole library or none
    finally:
        for leftover in (src, Path(tmp_so)):
            leftover.unlink(missing_ok=True)


def build(source: str) -> ctypes.CDLL:
    """The shared library compiled from C ``source`` (cached by source hash), loaded.

    A cached entry is loaded without compiling (also by another process); one that does not
    load is compiled again and replaced.

    Raises
    ------
    CompilerNotFound
        No C compiler (see :func:`compiler`).
    CompileError
        The compiler failed; the message holds its first lines of output.

    Examples
    --------
    >>> import ctypes
    >>> lib = build("double twice(double v) { return 2.0 * v; }")   # doctest: +SKIP
    >>> lib.twice.restype, lib.twice.argtypes = ctypes.c_double, [ctypes.c_double]  # doctest: +SKIP
    >>> lib.twice(1.5)                                                # doctest: +SKIP
    3.0
    """
    cc = compiler()
    if cc is None:
        raise CompilerNotFound(_no_compiler_message())
    key = cache_key(source, cc)
    if key in _LOADED:
        return _LOADED[key]
    folder = cache_dir()
    lib = folder / f"course_lib_{key}.so"
    handle = None
    if lib.exists():
        try:
            handle = ctypes.CDLL(str(lib))
        except OSError:            # a corrupt or partial entry: compiled again below
            handle = None
    if handle is None:
        _compile_into(cc, source, folder, lib)
        handle = ctypes.CDLL(str(lib))
    _LOADED[key] = handle
    return handle


def compiled_rhs(source, symbol, *, nx, nr, np_, fallback):
    """``rhs(t, x, r, p) -> ndarray (nx,)`` calling C function ``symbol`` of ``source``.

    ``fallback(t, x, r, p)`` (the generated Python) is called when the C reports a mass matrix
    that is not positive definite, so that the same error is raised. The buffers are shared by
    the calls of one function: call it from one thread at a time (as solve_ivp does).
    """
    lib = build(source)
    fun = getattr(lib, symbol)
    fun.restype = ctypes.c_int
    fun.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 4
    xb, rb, pb = np.zeros(nx), np.zeros(max(nr, 1)), np.zeros(max(np_, 1))
    zero_r = np.zeros(max(nr, 1))
    out = np.zeros(nx)
    xa, ra, pa, oa, za = (a.ctypes.data for a in (xb, rb, pb, out, zero_r))
    copy = out.copy
    has_r = nr > 0

    def rhs(t, x, r, p):
        xb[:] = x
        pb[:np_] = p
        if r is not None and has_r:
            rb[:] = r
            status = fun(t, xa, ra, pa, oa)
        else:
            status = fun(t, xa, za, pa, oa)
        if status:
            return fallback(t, x, r, p)
        return copy()

    rhs._keep = (lib, xb, rb, pb, out, zero_r)   # the buffers live as long as the function
    rhs.__doc__ = "``[q', u']`` from the compiled C (same arguments as the Python rhs)."
    return rhs



def compiled_solve(source, symbol, *, nx, nr, np_, outputs, fallback):
    """``f(t, x, r, p, alpha) -> (out1, out2)`` calling the C function ``symbol`` of ``source``.

    The signature of :mod:`course_lib.statespace`'s saddle-point solve: scalars ``t`` and
    ``alpha``, vectors ``x`` (``nx``), ``r`` (``nr``, None for zeros) and ``p`` (``np_``); two
    output vectors of the lengths in ``outputs``. ``fallback(t, x, r, p, alpha)`` (the generated
    Python) is called when the C reports a vanishing pivot, so that the Python raises its error.
    One thread at a time, as :func:`compiled_rhs`.
    """
    lib = build(source)
    fun = getattr(lib, symbol)
    fun.restype = ctypes.c_int
    fun.argtypes = [ctypes.c_double] + [ctypes.c_void_p] * 3 + [ctypes.c_double] + \
        [ctypes.c_void_p] * 2
    xb, rb, pb, zero_r = np.zeros(nx), np.zeros(max(nr, 1)), np.zeros(max(np_, 1)), np.zeros(max(nr, 1))
    m1, m2 = outputs
    o1, o2 = np.zeros(max(m1, 1)), np.zeros(max(m2, 1))
    xa, ra, pa, za, a1, a2 = (b.ctypes.data for b in (xb, rb, pb, zero_r, o1, o2))
    has_r = nr > 0
    c1, c2 = (o1.copy, o2.copy) if m2 else (o1.copy, (lambda: np.zeros(0)))

    def solve(t, x, r, p, alpha):
        xb[:] = x
        pb[:np_] = p
        if r is not None and has_r:
            rb[:] = r
            status = fun(t, xa, ra, pa, alpha, a1, a2)
        else:
            status = fun(t, xa, za, pa, alpha, a1, a2)
        if status:
            return fallback(t, x, r, p, alpha)
        return c1(), c2()

    solve._keep = (lib, xb, rb, pb, zero_r, o1, o2)
    return solve


class CompiledLoop:
    """A whole integration loop compiled with a model's C right-hand side (one ctypes call).

    The common part of :class:`course_lib.solvers.CompiledStepper` (fixed step) and
    :class:`course_lib.codegen.adaptive.AdaptiveStepper`: the library, the entry point and the
    constant inputs and parameters in the buffers the C reads.

    Attributes
    ----------
    method : str
    nx : int
        Length of the state.
    source : str
        The C source (the emitter's right-hand side and the loop).
    numeric : NumericModel
        The model's numeric functions (parameters, names).
    """

    def __init__(self, numeric, method, source, symbol, restype, argtypes):
        self.numeric, self.method, self.source = numeric, method, source
        self.nx = numeric.nq + numeric.n
        self._nr = len(numeric.input_names)
        lib = build(source)
        fun = getattr(lib, symbol)
        fun.restype, fun.argtypes = restype, argtypes
        self._fun, self._lib = fun, lib

    def _inputs_and_params(self, inputs, p):
        """The constant inputs (zeros when None) and the parameter vector, as C buffers."""
        f = self.numeric
        r = np.zeros(max(self._nr, 1))
        if inputs is not None:
            ri = np.asarray(inputs, dtype=float).ravel()
            if ri.size != self._nr:
                raise ValueError(f"inputs must be {self._nr} constant values "
                                 f"({', '.join(f.input_names)}), got {ri.size}.")
            r[:self._nr] = ri
        pv = f.params() if p is None else (f.params(p) if isinstance(p, dict) else
                                           np.asarray(p, dtype=float))
        return r, np.ascontiguousarray(pv, dtype=float)
