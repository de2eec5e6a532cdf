"""Optional compiled kernels: numba where it is installed, numpy everywhere else.

A few hot loops (the prefix product of the reconstruction, the pointwise terms of the curve
models between their FFTs, the Biot-Savart pair sums) have a second implementation written as
plain loops for numba (``pip install 'filvtk[jit]'``).  Each such function keeps its numpy
code, which is what runs without numba (ParaView's Python, a platform without a numba wheel)
and what the tests compare the compiled kernels with.  The two agree to rounding (the compiled
loops sum in another order), not bitwise.

The compiled loops may call numpy's FFT (the rod's do): rocket-fft, part of the same extra,
makes numpy's own FFT (pocketfft, bitwise numpy's) callable in numba, so a whole solve with
its transforms is one compiled call; the rod's call its low-level transforms into arrays they
give (:class:`Native`).  While a run's model is built, :func:`compile_notice` says when numba
compiles a kernel rather than loading it (once per machine).  ``FILVTK_JIT=numpy`` forces the numpy
code, ``FILVTK_JIT=numba`` requires numba and rocket-fft (a SceneError naming the one that is
missing); unset, the kernels are compiled when both can be imported.  numba itself is
imported only when a kernel is first used, and every kernel is compiled once per machine and
then loaded from numba's on-disk cache (``__pycache__`` beside the module, or
``NUMBA_CACHE_DIR``).  A value of ``FILVTK_JIT`` it does not allow is a
:class:`~filvtk.errors.SceneError` where the first model is built (exit 2).  This module
imports only the standard library (and :mod:`filvtk.errors`, :mod:`filvtk.events`).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from contextlib import contextmanager

__all__ = ["enabled", "backend", "Kernel", "Native", "C2C", "R2C", "C2R", "compile_notice",
           "COMPILE_NOTICE"]


def _choose() -> bool:
    """Whether to compile, from ``FILVTK_JIT`` (a SceneError names a value it does not allow)."""
    from .errors import SceneError

    wanted = os.environ.get("FILVTK_JIT", "").strip().lower()
    if wanted not in ("", "numpy", "numba"):
        raise SceneError("allowed values are 'numba', 'numpy' or unset (numba when installed)",
                         key="FILVTK_JIT (environment)", value=os.environ["FILVTK_JIT"])
    if wanted == "numpy":
        return False
    found = importlib.util.find_spec("numba") is not None
    if wanted == "numba" and not found:
        raise SceneError("numba is not installed: pip install 'filvtk[jit]', or unset it",
                         key="FILVTK_JIT (environment)", value=os.environ["FILVTK_JIT"])
    fft = importlib.util.find_spec("rocket_fft") is not None     # numpy.fft inside kernels
    if wanted == "numba" and not fft:
        raise SceneError("rocket-fft (numpy's FFT in numba) is not installed: pip install "
                         "'filvtk[jit]', or unset it", key="FILVTK_JIT (environment)",
                         value=os.environ["FILVTK_JIT"])
    return found and fft


_ENABLED: bool | None = None           # chosen on first use, not at import


def enabled() -> bool:
    """True when the compiled kernels are used."""
    global _ENABLED
    if _ENABLED is None:
        _ENABLED = _choose()
    return _ENABLED


def backend() -> str:
    """``"numba"`` or ``"numpy"``."""
    return "numba" if enabled() else "numpy"


def _import_rocket_fft() -> None:
    """Import rocket-fft without its ``scipy.fft`` overloads (the kernels call numpy's
    transforms only; rocket-fft imports scipy.fft when it can, 0.25 s of every run's start),
    unless scipy.fft is imported already: then rocket-fft registers both as usual."""
    with _hidden("scipy.fft"):
        try:
            import rocket_fft  # noqa: F401
        except ImportError:                    # numba then runs without it (FILVTK_JIT checks)
            pass


def _import_numba() -> None:
    """Import numba without scipy, which it imports only to check its version (15 ms of
    every compiled run's start), unless scipy is imported already; it imports as usual
    afterwards."""
    if "numba" in sys.modules:
        return
    with _hidden("scipy"):
        import numba  # noqa: F401


def _import_numba_arraymath() -> None:
    """Import numba's numpy functions without scipy.linalg, unless it is imported already:
    ``numba.np.arraymath`` imports it (0.13 s of every compiled run's start) only to choose
    BLAS for ``np.convolve`` and ``np.correlate``, which then take numba's own loop; no kernel
    here calls either, and ``np.dot`` and ``np.linalg`` still import scipy.linalg when a
    compiled function of the process uses them."""
    with _hidden("scipy.linalg.cython_blas"):
        import numba.np.arraymath  # noqa: F401


class _hidden:
    """``with _hidden(name):`` imports of the module ``name`` raise ImportError in the block,
    unless it is imported already or another thread runs (which might import it meanwhile:
    a Dask worker's); then nothing changes."""

    def __init__(self, name: str):
        from .events import other_threads

        self.name, self.modules = name, sys.modules
        self.hide = name not in sys.modules and not other_threads()

    def __enter__(self):
        if self.hide:
            self.modules[self.name] = None     # ``import name`` raises ImportError
        return self

    def __exit__(self, *exc) -> None:
        if self.hide:
            del self.modules[self.name]


#: the line shown when numba first compiles one of the kernels instead of loading it
COMPILE_NOTICE = ("filvtk: numba is compiling the kernels for this machine, once (this can "
                  "take a minute); later runs load them from its cache")

_noticed = False                        # COMPILE_NOTICE was shown by this process


@contextmanager
def compile_notice(show: bool = True, stream=None):
    """In the block, print :data:`COMPILE_NOTICE` (one line, to ``stream``, default stderr)
    when numba starts compiling one of filvtk's kernels, rather than loading it from its
    cache: once per process, and not at all without ``show`` or without numba."""
    global _noticed
    if not show or _noticed or not enabled():
        yield
        return
    _import_numba()
    from numba.core import event

    class Notice(event.Listener):
        def on_start(self, ev) -> None:
            global _noticed
            fn = getattr(ev.data.get("dispatcher"), "py_func", None)
            if not _noticed and getattr(fn, "__module__", "").startswith("filvtk."):
                _noticed = True
                print(COMPILE_NOTICE, file=stream or sys.stderr, flush=True)

        def on_end(self, ev) -> None:
            pass

    with event.install_listener("numba:compile", Notice()):
        yield


class Native:
    """A transform of rocket-fft's low-level interface (:data:`C2C`, :data:`R2C`, :data:`C2R`)
    as a compiled kernel's callee (``Kernel(fn, calls={"_c2c": C2C})``): numpy's FFT (the same
    pocketfft, the same results bitwise) into an array the caller gives, with the caller's
    factor (``c2c(a, out, axes, forward, factor, threads)``), instead of a new array per call.
    pocketfft transforms four rows at once, in the lanes of one vector (AVX2): four rows of
    256 points cost 2.8 us, three 3.7 us (one after the other), each the same bits."""

    def __init__(self, name: str):
        self.name = name

    def get(self):
        _import_rocket_fft()
        import rocket_fft

        return getattr(rocket_fft, self.name)


#: complex-to-complex, real-to-complex (the halved last axis) and complex-to-real transforms
C2C, R2C, C2R = Native("c2c"), Native("r2c"), Native("c2r")


class Kernel:
    """A loop function compiled by numba on first use (None without numba).

    Parameters
    ----------
    fn : the function, in the subset of Python that numba compiles (``nopython`` mode)
    fastmath : numba's floating-point flags (e.g. ``{"reassoc", "contract"}`` to let a
        reduction vectorize); none by default
    calls : the other kernels ``fn`` calls, by the global name it calls them by: compiled
        first, and that name of ``fn``'s module then refers to the compiled one (a compiled
        loop calls only compiled functions; the module binds the name to the plain function)

    ``kernel.get()`` returns the compiled function, or None when the numpy code is to run;
    callers fetch it once (at construction, or per call: about 0.1 us) and fall back on None.
    Arithmetic follows numpy's error model (a division by zero gives inf or nan, as in the
    numpy code, and does not raise), which also lets the loops vectorize.
    """

    def __init__(self, fn, fastmath=None, calls=None):
        self.fn = fn
        self.fastmath = set(fastmath or ())
        self.calls = dict(calls or {})
        self._compiled = None

    def get(self):
        """The compiled function (numba dispatcher), or None without numba."""
        if not enabled():
            return None
        if self._compiled is None:
            _import_numba()
            import numba

            _import_numba_arraymath()
            _import_rocket_fft()
            for name, kernel in self.calls.items():
                self.fn.__globals__[name] = kernel.get()
            compiled = numba.njit(nogil=True, error_model="numpy",
                                  fastmath=self.fastmath or False)(self.fn)
            compiled._cache = _loading_cache()(compiled.py_func)
            self._compiled = compiled
        return self._compiled


_LoadingCache = None                   # the class, made on first use (it subclasses numba's)


def _loading_cache():
    """numba's on-disk cache of compiled functions (``FunctionCache``, what ``cache=True``
    gives), loading without numba's registries of implementations.

    numba's own cache refreshes its target's registries before each load
    (``BaseContext.refresh``: the import and installation of every Python and numpy
    implementation numba has, 0.08 - 0.15 s of every compiled run's start, once per
    process), which only compiling needs; loading compiled code needs only numba's runtime
    (NRT), initialized here.  On a miss numba compiles next, and its compiler refreshes the
    registries itself."""
    global _LoadingCache
    if _LoadingCache is None:
        from numba.core.caching import FunctionCache
        from numba.core.runtime import rtsys

        if not all(hasattr(FunctionCache, a) for a in ("_load_overload",
                                                       "_guard_against_spurious_io_errors")):
            return FunctionCache                     # another numba: its own cache, as is

        class LoadingCache(FunctionCache):
            def load_overload(self, sig, target_context):
                rtsys.initialize(target_context)
                with self._guard_against_spurious_io_errors():
                    return self._load_overload(sig, target_context)

        _LoadingCache = LoadingCache
    return _LoadingCache
