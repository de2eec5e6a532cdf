"""Periodic spectral grid on alpha in [0, 2*pi) with N points.

Wavenumbers, derivatives of any order, the periodic antiderivative, trigonometric interpolation
to arbitrary alpha and to finer grids, and an optional high-order exponential filter.

FFT backend: pre-planned pyFFTW objects when pyfftw is importable (one plan per shape, dtype and
kind, cached; their output buffers are reused, so results are copied before they are returned),
``numpy.fft`` otherwise.  ``FILVTK_FFT=numpy|pyfftw`` forces one.  This module imports only
numpy (and optionally pyfftw), so it runs in ParaView's Python (numpy 1.24).
"""

from __future__ import annotations

import copy
import os
import sys

import numpy as np

__all__ = ["Grid", "fft", "ifft", "rfft", "irfft", "backend", "planned", "PlanOwner", "AXIS_0",
           "AXIS_1", "AXIS_2", "shift_multipliers"]

#: the ``axes`` argument of rocket-fft's low-level transforms in the compiled kernels
#: (:class:`filvtk.jit.Native`): along a 1-D array, or the last axis of a 2-D or 3-D one
AXIS_0, AXIS_1, AXIS_2 = np.array([0]), np.array([1]), np.array([2])


def _choose_backend() -> str:
    from .errors import SceneError

    wanted = os.environ.get("FILVTK_FFT", "").strip().lower()
    if wanted not in ("", "numpy", "pyfftw"):
        raise SceneError("allowed values are 'numpy', 'pyfftw' or unset (pyfftw when "
                         "installed)", key="FILVTK_FFT (environment)",
                         value=os.environ["FILVTK_FFT"])
    if wanted == "numpy":
        return "numpy"
    try:
        _import_pyfftw()
    except ImportError:
        if wanted == "pyfftw":
            raise SceneError("pyfftw is not installed: pip install 'filvtk[fft]', or unset it",
                             key="FILVTK_FFT (environment)",
                             value=os.environ["FILVTK_FFT"]) from None
        return "numpy"
    return "pyfftw"


def _import_pyfftw():
    """Import pyfftw without the interfaces to ``scipy.fftpack`` and ``dask.array`` that its
    package imports when they are installed (0.75 s of every start; filvtk uses only
    ``pyfftw.builders``): those two are hidden while pyfftw is imported, and importable again
    after (``pyfftw.interfaces`` then lacks only those two interfaces)."""
    hidden = [name for name in ("scipy.fftpack", "dask.array") if name not in sys.modules]
    sys.modules.update(dict.fromkeys(hidden))
    try:
        import pyfftw
    finally:
        for name in hidden:
            if sys.modules.get(name, "") is None:
                del sys.modules[name]
    return pyfftw


_BACKEND = _choose_backend()


def backend() -> str:
    """Name of the FFT backend in use: ``"pyfftw"`` or ``"numpy"``."""
    return _BACKEND


_PLANS: dict[tuple, object] = {}     # (kind, shape, n) -> plan


def _plan(kind: str, shape: tuple, dtype: str, n: int):
    import pyfftw

    a = pyfftw.empty_aligned(shape, dtype=dtype)
    build = {"fft": pyfftw.builders.fft, "ifft": pyfftw.builders.ifft,
             "rfft": pyfftw.builders.rfft}
    if kind == "irfft":
        return pyfftw.builders.irfft(a, n=n, axis=-1, threads=1, planner_effort="FFTW_ESTIMATE",
                                     avoid_copy=False, overwrite_input=False)
    return build[kind](a, axis=-1, threads=1, planner_effort="FFTW_ESTIMATE", avoid_copy=False,
                       overwrite_input=False)


def _run(kind: str, x: np.ndarray, n: int, dtype: str) -> np.ndarray:
    if not isinstance(x, np.ndarray):
        x = np.asarray(x, dtype=dtype)
    key = (kind, x.shape, n)
    plan = _PLANS.get(key)
    if plan is None:
        plan = _PLANS[key] = _plan(kind, x.shape, dtype, n)
    plan.input_array[...] = x            # casts to the plan's dtype
    return plan().copy()


def planned(kind: str, shape: tuple, n: int | None = None, private: bool = False,
            scaled: bool = True):
    """A transform of one fixed input shape for a per-step path: ``(run, source)``.

    ``kind`` is ``"fft"``, ``"ifft"``, ``"rfft"`` or ``"irfft"`` (along the last axis; ``n``
    the output length of ``irfft``).  ``source`` is an array of the input's shape to write the
    input into (pyFFTW: the plan's own input buffer) and ``run()`` transforms what ``source``
    holds and returns the result, an array that the next ``run()`` overwrites (pyFFTW: the
    plan's output buffer, no copy).  The plan is the one :func:`fft` and the others use, so the
    results are bitwise theirs.  ``private``: a plan of its own (the same transform), whose
    buffers no other caller of this shape shares.  ``scaled=False``: the inverse transforms
    without their 1/n (a compiled caller folds it into its own loop; not bitwise then).
    """
    shape = tuple(shape)
    n = shape[-1] if n is None else int(n)
    dtype = "float64" if kind == "rfft" else "complex128"
    if _BACKEND == "numpy":
        source = np.zeros(shape, dtype=dtype)
        numpy_kind = {"fft": np.fft.fft, "ifft": np.fft.ifft, "rfft": np.fft.rfft}
        norm = None if scaled else "forward"          # "forward": the inverse unscaled
        if kind == "irfft":
            return (lambda: np.fft.irfft(source, n=n, axis=-1, norm=norm)), source
        transform = numpy_kind[kind]
        if kind == "ifft":
            return (lambda: transform(source, axis=-1, norm=norm)), source
        return (lambda: transform(source, axis=-1)), source
    key = (kind, shape, n)
    plan = _PLANS.get(key) if not private else _plan(kind, shape, dtype, n)
    if plan is None:
        plan = _PLANS[key] = _plan(kind, shape, dtype, n)
    out, execute = plan.output_array, plan.execute
    if kind in ("ifft", "irfft") and scaled:      # what the plan's __call__ does after execute
        scaling = 1 / float(plan.N)

        def run() -> np.ndarray:
            execute()
            out.__imul__(scaling)
            return out
    else:
        def run() -> np.ndarray:
            execute()
            return out

    return run, plan.input_array


class PlanOwner:
    """An object holding :func:`planned` transforms and their buffers, copied correctly.

    A plan reads and writes its own buffers, so a deep copy of such an object (e.g. the model
    replica of :meth:`filvtk.simulation.Simulation.check_first_steps`) must not deep-copy the
    buffers: the copies would not be what the plan transforms.  A subclass lists what is made
    anew in :meth:`_fresh`; a deep copy deep-copies every other attribute and takes those.
    """

    def _fresh(self) -> dict:
        """The attributes a copy makes anew (new plans, new buffers), by name."""
        raise NotImplementedError

    def __deepcopy__(self, memo):
        new = object.__new__(type(self))
        memo[id(self)] = new
        fresh = self._fresh()
        for name, value in vars(self).items():
            setattr(new, name, fresh[name] if name in fresh else copy.deepcopy(value, memo))
        return new


def shift_multipliers(n: int, delta: np.ndarray) -> np.ndarray:
    """The real-FFT multipliers (..., n // 2 + 1) that take a real f on the n-point grid to
    its trigonometric interpolant at alpha_j + delta: f(alpha + delta) = irfft(rfft(f) * m),
    one row per row of ``delta`` (shape (..., 1)).  For even n the interpolant's Nyquist mode
    is cos(n alpha / 2): it shifts as a cosine (its sine part is zero on the grid)."""
    kr = np.arange(n // 2 + 1, dtype=float)
    shifts = np.exp(1j * kr * delta)
    if n % 2 == 0:
        shifts[..., -1] = np.cos(kr[-1] * delta[..., 0])
    return shifts


def fft(x: np.ndarray) -> np.ndarray:
    """Complex FFT along the last axis."""
    if _BACKEND == "numpy":
        return np.fft.fft(x, axis=-1)
    return _run("fft", x, x.shape[-1], "complex128")


def ifft(x: np.ndarray) -> np.ndarray:
    """Inverse complex FFT along the last axis."""
    if _BACKEND == "numpy":
        return np.fft.ifft(x, axis=-1)
    # pyFFTW's ifft builder normalizes by 1/n like numpy.
    return _run("ifft", x, x.shape[-1], "complex128")


def rfft(x: np.ndarray) -> np.ndarray:
    """Real-to-complex FFT along the last axis."""
    if _BACKEND == "numpy":
        return np.fft.rfft(x, axis=-1)
    return _run("rfft", x, x.shape[-1], "float64")


def irfft(x: np.ndarray, n: int) -> np.ndarray:
    """Complex-to-real inverse FFT along the last axis, output length ``n``."""
    if _BACKEND == "numpy":
        return np.fft.irfft(x, n=n, axis=-1)
    return _run("irfft", x, n, "complex128")


class Grid:
    """Uniform periodic grid alpha_j = j*h, h = 2*pi/N.

    Attributes
    ----------
    n : number of points
    h : grid spacing 2*pi/n
    alpha : (n,) nodes
    k : (n,) signed integer wavenumbers in FFT order (the Nyquist mode of even n is -n/2)
    kr : (n//2+1,) wavenumbers of the real FFT
    """

    def __init__(self, n: int):
        if n < 4:
            raise ValueError(f"a spectral grid needs at least 4 points, got {n}")
        self.n = int(n)
        self.h = 2.0 * np.pi / self.n
        self.alpha = self.h * np.arange(self.n)
        self.k = np.fft.fftfreq(self.n, 1.0 / self.n)
        self.kr = np.arange(self.n // 2 + 1, dtype=float)
        # wavenumbers for odd derivatives: the Nyquist mode of an even grid has no derivative
        self.k_odd = self.k.copy()
        self.kr_odd = self.kr.copy()
        if self.n % 2 == 0:
            self.k_odd[self.n // 2] = 0.0
            self.kr_odd[-1] = 0.0
        self._ik = 1j * self.k_odd
        self._ikr = 1j * self.kr_odd
        inv = np.zeros(self.n)
        inv[1:] = 1.0 / self.k[1:]
        if self.n % 2 == 0:
            inv[self.n // 2] = 0.0
        self._inv_ik = -1j * inv                     # 1/(ik), zero for k = 0 and Nyquist
        invr = np.zeros(self.kr.size)
        invr[1:] = 1.0 / self.kr[1:]
        if self.n % 2 == 0:
            invr[-1] = 0.0
        self._inv_ikr = -1j * invr

    # --- transforms --------------------------------------------------------------------------
    def _forward(self, f: np.ndarray) -> tuple[np.ndarray, bool]:
        real = not np.iscomplexobj(f)
        return (rfft(f) if real else fft(f)), real

    def _backward(self, fh: np.ndarray, real: bool) -> np.ndarray:
        return irfft(fh, self.n) if real else ifft(fh)

    # --- calculus ------------------------------------------------------------------------------
    def symbol(self, order: int, real: bool) -> np.ndarray:
        """Fourier symbol (ik)^order (Nyquist zeroed for odd orders)."""
        if order % 2:
            return (self._ikr if real else self._ik) ** order
        return (1j * (self.kr if real else self.k)) ** order

    def deriv(self, f: np.ndarray, order: int = 1, scale: float = 1.0) -> np.ndarray:
        """Spectral derivative (scale * d/dalpha)^order of f along the last axis.

        Real input gives real output, complex input complex output.  Use ``scale = 2*pi/L``
        for derivatives in arclength on an equal-arclength grid.
        """
        fh, real = self._forward(f)
        return self._backward(fh * (self.symbol(order, real) * scale**order), real)

    def antideriv(self, f: np.ndarray, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Periodic antiderivative of f - mean(f), pinned to 0 at alpha = 0.

        Returns ``(F, mean)`` with F(alpha) = scale * int_0^alpha (f - mean) dalpha'.  The full
        antiderivative of f is ``F + scale * mean * alpha``.
        """
        fh, real = self._forward(f)
        mean = fh[..., 0].real / self.n if real else fh[..., 0] / self.n
        gh = fh * ((self._inv_ikr if real else self._inv_ik) * scale)
        g = self._backward(gh, real)
        return g - g[..., :1], mean

    def mean(self, f: np.ndarray) -> np.ndarray:
        """alpha-average <f> = (1/2pi) int f dalpha (exact for trigonometric polynomials)."""
        return np.mean(f, axis=-1)

    # --- interpolation -------------------------------------------------------------------------
    def coefficients(self, f: np.ndarray) -> np.ndarray:
        """Complex Fourier coefficients c_k (f = sum c_k e^{ik alpha} on the grid), FFT order.

        For even n, :meth:`interp` and :meth:`refine` split the Nyquist coefficient in halves
        between +n/2 and -n/2, so that the interpolant of real data is real.
        """
        return np.fft.fft(f, axis=-1) / self.n

    def interp(self, f: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """Trigonometric interpolant of f (last axis on this grid) evaluated at arbitrary alpha.

        Cost O(n * len(alpha)); use :meth:`refine` for a uniform finer grid.
        """
        alpha = np.asarray(alpha, dtype=float)
        c = self.coefficients(f)
        k = self.k
        w = np.ones(self.n)
        if self.n % 2 == 0:
            w[self.n // 2] = 0.5
        e = np.exp(1j * np.multiply.outer(alpha, k)) * w            # (m, n)
        out = c @ e.T
        if self.n % 2 == 0:                                          # the +n/2 twin
            out = out + 0.5 * np.multiply.outer(c[..., self.n // 2],
                                                np.exp(0.5j * self.n * alpha))
        return out if np.iscomplexobj(f) else out.real

    def refine(self, f: np.ndarray, m: int) -> np.ndarray:
        """Values of the trigonometric interpolant of f on the uniform grid of m >= n points."""
        if m < self.n:
            raise ValueError(f"refine to m={m} < n={self.n}")
        c = np.fft.fft(f, axis=-1)
        pad = np.zeros(c.shape[:-1] + (m,), dtype=complex)
        half = (self.n + 1) // 2
        pad[..., :half] = c[..., :half]
        pad[..., m - (self.n - half):] = c[..., half:]
        if self.n % 2 == 0 and m > self.n:                          # split the Nyquist mode
            nyq = c[..., self.n // 2]
            pad[..., m - self.n // 2] = 0.5 * nyq
            pad[..., self.n // 2] = 0.5 * nyq
        g = np.fft.ifft(pad, axis=-1) * (m / self.n)
        return g if np.iscomplexobj(f) else g.real

    # --- filter --------------------------------------------------------------------------------
    def filter_symbol(self, strength: float = 36.0, order: int = 36, real: bool = False):
        """exp(-strength (|k|/(n/2))^order), the high-order filter of theory 7.5."""
        k = self.kr if real else np.abs(self.k)
        return np.exp(-strength * (k / (self.n / 2)) ** order)

    def filter(self, f: np.ndarray, strength: float = 36.0, order: int = 36) -> np.ndarray:
        """Apply the high-order exponential filter to f."""
        fh, real = self._forward(f)
        return self._backward(fh * self.filter_symbol(strength, order, real), real)
