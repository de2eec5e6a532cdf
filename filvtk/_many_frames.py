"""The compiled branch of :func:`filvtk.curve.reconstruct_many`: the frames and points of nf
filaments with planned transforms (their own buffers, the inverse ones unscaled) and compiled
loops between them (numba, :mod:`filvtk.jit`), no numpy temporaries.

The same steps as the numpy code of :func:`filvtk.curve.reconstruct`: the Magnus moments of
each cell by spectral shifts (from the spectrum of psi, one inverse complex FFT of its products
with the phase factors: the real and imaginary parts of psi at once; a constant omega's moments
in closed form), the rotations and their prefix product
(:func:`filvtk._frame_loops.frames_loops`), X = X0 + the antiderivative of T (one real FFT and
one inverse) and the period shift.  Equal to the numpy code to rounding, not bitwise.
Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from ._frame_loops import FRAMES
from .jit import Kernel
from .spectral import PlanOwner, planned

__all__ = ["ManyFrames"]

TWO_PI = 2.0 * np.pi


def _moment_spectra(spectrum, phases, out):
    """out[p, f] = spectrum[f] phases[p]: the spectra of the Magnus moments of Re psi + i Im psi
    (a real shift applied to both parts at once)."""
    for p in range(phases.shape[0]):
        for f in range(spectrum.shape[0]):
            for j in range(spectrum.shape[1]):
                out[p, f, j] = spectrum[f, j] * phases[p, j]


def _moments(complex_moments, omega_moments, scale, omega, out):
    """out (p, nf, 3, n): the moments of the generator scale_f (Re psi, Im psi, omega_f), from
    those of psi (p, nf, n) and of a constant 1 (p,)."""
    for p in range(complex_moments.shape[0]):
        for f in range(complex_moments.shape[1]):
            s = scale[f]
            w = omega[f] * s * omega_moments[p]
            for j in range(complex_moments.shape[2]):
                z = complex_moments[p, f, j]
                out[p, f, 0, j] = z.real * s
                out[p, f, 1, j] = z.imag * s
                out[p, f, 2, j] = w


def _tangents(frames, out):
    """out (nf, 3, n) = the tangents frames[f, j, 0] (nf, n, 3, 3), component first."""
    for f in range(frames.shape[0]):
        for c in range(3):
            for j in range(frames.shape[1]):
                out[f, c, j] = frames[f, j, 0, c]


def _antiderivative(hat, inv_k, scale, out):
    """out = hat i inv_k scale_f: the spectrum of scale_f times the antiderivative
    (inv_k = Im 1/(ik), zero at k = 0 and Nyquist)."""
    for f in range(hat.shape[0]):
        for c in range(hat.shape[1]):
            for j in range(hat.shape[2]):
                x, h = inv_k[j] * scale[f], hat[f, c, j]
                out[f, c, j] = complex(-h.imag * x, h.real * x)


def _points(F, X0, shifts, out):
    """out[f, j] = F[f, :, j] - F[f, :, 0] + X0[f] + (j / n) shifts[f]."""
    n = F.shape[2]
    for f in range(F.shape[0]):
        for j in range(n):
            a = j / n
            for c in range(3):
                out[f, j, c] = F[f, c, j] - F[f, c, 0] + X0[f, c] + a * shifts[f, c]


_KERNELS = {name: Kernel(fn) for name, fn in (
    ("moment_spectra", _moment_spectra), ("moments", _moments), ("tangents", _tangents),
    ("antiderivative", _antiderivative), ("points", _points))}


class ManyFrames(PlanOwner):
    """The transforms, buffers and kernels of the frames of nf filaments of n points.

    Parameters
    ----------
    nf, n : filaments and points
    phases : (p, n//2 + 1) the real FFT's phase factors of the Magnus moments
        (``curve._moment_phases``); the complex FFT's are their extension to negative k (the
        Nyquist factor is real)
    inv_k : (n//2 + 1,) Im 1/(ik) of the real FFT (``Grid._inv_ikr.imag``)

    Calling it needs numba (the kernels are None without).
    """

    def __init__(self, nf: int, n: int, phases: np.ndarray, inv_k: np.ndarray):
        self.shape = (nf, n)
        full = np.concatenate([phases, np.conj(phases[:, 1:(n + 1) // 2][:, ::-1])], axis=1)
        self.phases = np.ascontiguousarray(full / n)            # the inverse's 1/n
        self.constant = phases[:, 0].real.copy()                # the moments of f = 1
        self.inv_k = np.ascontiguousarray(inv_k, dtype=float)
        self.kernels = {name: kernel.get() for name, kernel in _KERNELS.items()}
        self.frames = FRAMES.get()
        vars(self).update(self._fresh())

    def _fresh(self) -> dict:
        nf, n = self.shape
        m, p = n // 2 + 1, self.phases.shape[0]
        out = {"moments": np.empty((p, nf, 3, n))}
        for name, kind, shape in (("mom", "ifft", (p, nf, n)), ("tan", "rfft", (nf, 3, n)),
                                  ("anti", "irfft", (nf, 3, m))):
            out[name], out[name + "_in"] = planned(kind, shape, n, private=True, scaled=False)
        return out

    def __call__(self, lengths, spectrum, omega, frames0, X0, shifts
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(X (nf, N, 3), frames (nf, N, 3, 3)), new arrays; arguments as reconstruct_many's
        but ``spectrum`` (nf, N) the FFT of psi and ``shifts`` (nf, 3), zero rows for closed
        filaments."""
        k = self.kernels
        nf, n = self.shape
        scale = np.asarray(lengths, dtype=float) / TWO_PI
        k["moment_spectra"](spectrum, self.phases, self.mom_in)
        k["moments"](self.mom(), self.constant, scale, np.asarray(omega, dtype=float),
                     self.moments)
        frames = np.empty((nf, n, 3, 3))
        self.frames(self.moments, np.ascontiguousarray(frames0, dtype=float), frames)
        k["tangents"](frames, self.tan_in)
        k["antiderivative"](self.tan(), self.inv_k, scale / n, self.anti_in)
        X = np.empty((nf, n, 3))
        k["points"](self.anti(), np.ascontiguousarray(X0, dtype=float), shifts, X)
        return X, frames
