"""Compiled pointwise terms of the curve models (numba, :mod:`filvtk.jit`).

Each function is the loop form of a few numpy lines of a model's ``explicit`` or ``symbol``;
the models keep the numpy lines, which run without numba and which the tests compare these
with.  Between the kernels the models transform with :func:`filvtk.spectral.planned` (the
FFT plans' own buffers, no copies).
"""

from __future__ import annotations

import numpy as np

from .. import jit
from ..jit import Kernel
from ..spectral import planned

__all__ = ["available", "CurvatureFlowKernels"]


def available() -> bool:
    """True when the compiled kernels are used (numba installed and not switched off)."""
    return jit.enabled()


# --- shared -----------------------------------------------------------------------------------
def _base_rates(frame, c0, theta0, q0, w0, out):
    """base.base_rates as a loop: rows T_t, U_t, V_t, X_t of the base frame and point into out
    (12,), from the base frame (9,) (rows T, U, V, complex storage of real values)."""
    a, b = c0.real, c0.imag
    for c in range(3):
        t, u, v = frame[c].real, frame[3 + c].real, frame[6 + c].real
        out[c] = a * u + b * v
        out[3 + c] = -a * t + theta0 * v
        out[6 + c] = -b * t - theta0 * u
        out[9 + c] = w0 * t + q0.real * u + q0.imag * v


def _rates(u, hat, anti, ps, a2, psi, scale, w, il, ifr, f, out):
    """After the antiderivative: the nonlinear term psi (a2 + i (w W - theta)) + W ps into out
    (W - i theta = scale * anti) and the ODE components of curvature flow's f (uniform gauge):
    the twist in turns (f[il - 1]), L (f[il]), the base frame and point (f[ifr:ifr + 12])."""
    n = psi.shape[0]
    length = u[il].real
    wt0, theta0 = scale * anti[0].real, -scale * anti[0].imag
    c0 = ps[0] + complex(wt0, w) * psi[0]
    f[il - 1] = hat[0].imag / n * scale
    f[il] = -length * hat[0].real / n
    _BASE_JIT(u[ifr:ifr + 9], c0, theta0, psi[0], wt0, f[ifr:ifr + 12])
    for j in range(n):
        wt = scale * anti[j].real
        theta = -scale * anti[j].imag
        out[j] = psi[j] * complex(a2[j], w * wt - theta) + wt * ps[j]


def _sources(both, ds, w, ps, a2, out):
    """ps = ds psi_alpha, a2 = |psi|^2 and out = |psi|^2 + i G, G = Im(conj(psi) psi_s) + w a2."""
    psi, pa = both[0], both[1]
    for j in range(psi.shape[0]):
        p = psi[j]
        q = ds * pa[j]
        ps[j] = q
        m = p.real * p.real + p.imag * p.imag
        a2[j] = m
        out[j] = complex(m, p.real * q.imag - p.imag * q.real + w * m)


def _covariant_symbol(k, scale, wbar, out):
    """out = -(scale k + wbar)^2."""
    for j in range(k.shape[0]):
        x = scale * k[j] + wbar
        out[j] = -(x * x)


_BASE, _SOURCES, _SYMBOL = Kernel(_base_rates), Kernel(_sources), Kernel(_covariant_symbol)
_BASE_JIT = _BASE.get()          # called by _rates (a compiled function calls compiled ones)
_RATES = Kernel(_rates)


class CurvatureFlowKernels:
    """The compiled kernels and the FFT plans (with their buffers) of one curvature flow of n
    points in the uniform gauge (:meth:`filvtk.models.curvature_flow.CurvatureFlow.explicit`)."""

    def __init__(self, n: int):
        self.sources, self.rates = _SOURCES.get(), _RATES.get()
        self.symbol, self.base_rates = _SYMBOL.get(), _BASE.get()
        self.both, self.both_in = planned("ifft", (2, n))
        self.fft, self.fft_in = planned("fft", (n,))
        self.ifft, self.ifft_in = planned("ifft", (n,))
        self.ps = np.zeros(n, dtype=complex)
        self.a2 = np.zeros(n)
