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
from ..spectral import PlanOwner, planned

__all__ = ["available", "CurvatureFlowKernels", "VortexKernels", "NORMAL_PART", "ORTHONORMAL",
           "BINORMAL"]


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


def _rates(u, hat, anti, ps, a2, psi, scale, sa, w, il, ifr, f, out):
    """After the antiderivative: the nonlinear term psi (a2 + i (w W - theta)) + W ps into out
    (W - i theta = sa * anti, anti unscaled by 1/n: sa = scale / n) and the ODE components of
    curvature flow's f (uniform gauge): the twist in turns (f[il - 1]), L (f[il]), the base
    frame and point (f[ifr:ifr + 12])."""
    n = psi.shape[0]
    length = u[il].real
    wt0, theta0 = sa * anti[0].real, -sa * anti[0].imag
    c0 = ps[0] + complex(wt0, w) * psi[0]
    f[il - 1] = hat[0].imag / n * scale
    f[il] = -length * hat[0].real / n
    _BASE_JIT(u[ifr:ifr + 9], c0, theta0, psi[0], wt0, f[ifr:ifr + 12])
    for j in range(n):
        wt = sa * anti[j].real
        theta = -sa * anti[j].imag
        out[j] = psi[j] * complex(a2[j], w * wt - theta) + wt * ps[j]


def _spectra(coef, k_odd, out):
    """out[0] = coef, out[1] = i k_odd coef: the spectra of psi and psi_alpha (coef (m,), the
    blocks of n = len(k_odd) coefficients of m / n filaments; out (2, m))."""
    n = k_odd.shape[0]
    for b in range(0, coef.shape[0], n):
        for j in range(n):
            c, k = coef[b + j], k_odd[j]
            out[0, b + j] = c
            out[1, b + j] = complex(-k * c.imag, k * c.real)


def _sources(both, inv_n, ds, w, psi, ps, a2, out):
    """From the unscaled inverse transforms both (2, n) (times inv_n = 1/n): psi, ps = ds
    psi_alpha, a2 = |psi|^2 and out = |psi|^2 + i G, G = Im(conj(psi) psi_s) + w a2."""
    dsn = ds * inv_n
    for j in range(psi.shape[0]):
        p = inv_n * both[0, j]
        q = dsn * both[1, j]
        psi[j] = p
        ps[j] = q
        m = p.real * p.real + p.imag * p.imag
        a2[j] = m
        out[j] = complex(m, p.real * q.imag - p.imag * q.real + w * m)


def _antiderivative_spectrum(hat, inv_k, out):
    """out = hat * (i inv_k): the spectrum of the antiderivative (inv_k = Im 1/(ik)); hat and
    out (m,), blocks of n = len(inv_k) coefficients."""
    n = inv_k.shape[0]
    for b in range(0, hat.shape[0], n):
        for j in range(n):
            h, c = hat[b + j], inv_k[j]
            out[b + j] = complex(-h.imag * c, h.real * c)


def _covariant_symbol(k, scale, wbar, out):
    """out = -(scale k + wbar)^2."""
    for j in range(k.shape[0]):
        x = scale * k[j] + wbar
        out[j] = -(x * x)


_BASE, _SOURCES, _SYMBOL = Kernel(_base_rates), Kernel(_sources), Kernel(_covariant_symbol)
_BASE_JIT = _base_rates          # the compiled _BASE inside _rates (jit.Kernel's calls)
_RATES = Kernel(_rates, calls={"_BASE_JIT": _BASE})
_SPECTRA, _ANTI = Kernel(_spectra), Kernel(_antiderivative_spectrum)


def _normal_part(v, frames, out):
    """out = v.U + i v.V per point: v (nf, N, 3), frames (nf, N, 3, 3) rows T, U, V."""
    for j in range(v.shape[0]):
        for i in range(v.shape[1]):
            a = v[j, i, 0] * frames[j, i, 1, 0] + v[j, i, 1] * frames[j, i, 1, 1] \
                + v[j, i, 2] * frames[j, i, 1, 2]
            b = v[j, i, 0] * frames[j, i, 2, 0] + v[j, i, 1] * frames[j, i, 2, 1] \
                + v[j, i, 2] * frames[j, i, 2, 2]
            out[j, i] = complex(a, b)


def _orthonormal(frames, out):
    """base.orthonormalize of each (3, 3) frame of frames (nf, 9) (complex storage of the
    rows T, U, V), as a loop: T normalized, U orthogonalized to T and normalized, V = T x U."""
    for f in range(frames.shape[0]):
        t0, t1, t2 = frames[f, 0].real, frames[f, 1].real, frames[f, 2].real
        u0, u1, u2 = frames[f, 3].real, frames[f, 4].real, frames[f, 5].real
        r = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        t0, t1, t2 = t0 / r, t1 / r, t2 / r
        d = u0 * t0 + u1 * t1 + u2 * t2
        u0, u1, u2 = u0 - d * t0, u1 - d * t1, u2 - d * t2
        r = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / r, u1 / r, u2 / r
        out[f, 0, 0], out[f, 0, 1], out[f, 0, 2] = t0, t1, t2
        out[f, 1, 0], out[f, 1, 1], out[f, 1, 2] = u0, u1, u2
        out[f, 2, 0] = t1 * u2 - t2 * u1
        out[f, 2, 1] = t2 * u0 - t0 * u2
        out[f, 2, 2] = t0 * u1 - t1 * u0


def _binormal(psi, frames, out):
    """out = kappa B = kappa1 V - kappa2 U per point: psi (nf, N), frames (nf, N, 3, 3)."""
    for j in range(psi.shape[0]):
        for i in range(psi.shape[1]):
            k1, k2 = psi[j, i].real, psi[j, i].imag
            for c in range(3):
                out[j, i, c] = k1 * frames[j, i, 2, c] - k2 * frames[j, i, 1, c]


NORMAL_PART, ORTHONORMAL = Kernel(_normal_part), Kernel(_orthonormal)
BINORMAL = Kernel(_binormal)


# --- vortex filaments (VortexFilaments.kinematics and explicit with an interaction) ----------
def _derivative(vhat, scale, k, w, inv_n, out):
    """out = vhat i (scale k + w) inv_n: the spectrum of (d_s + i w) v_perp (k: odd
    wavenumbers) for an unscaled inverse transform (inv_n = 1/n)."""
    for f in range(vhat.shape[0]):
        for j in range(vhat.shape[1]):
            out[f, j] = vhat[f, j] * (1j * (scale[f] * k[j] + w[f])) * inv_n


def _vortex_terms(both, inv_n, dv, vp, scale, w, gamma, psi_s, q, cq, rho, sums, field):
    """psi_s, q = i Gamma psi + v_perp, cq = (d_s + i w) q, rho = Re(conj(psi) v_perp) and
    field = rho + i G, G = Im(conj(psi) cq); sums (nf, 2) of rho and G over the grid; both =
    n (psi, psi_alpha) (unscaled inverse transforms, inv_n = 1/n).  field may be vp (each
    value read before it is written)."""
    for f in range(both.shape[1]):
        s_rho = 0.0
        s_g = 0.0
        sn = scale[f] * inv_n
        for j in range(both.shape[2]):
            p = both[0, f, j] * inv_n
            ps = sn * both[1, f, j]
            psi_s[f, j] = ps
            c = 1j * gamma[f] * (ps + 1j * w[f] * p) + dv[f, j]
            cq[f, j] = c
            v = vp[f, j]
            q[f, j] = 1j * gamma[f] * p + v
            r = p.real * v.real + p.imag * v.imag
            g = p.real * c.imag - p.imag * c.real
            rho[f, j] = r
            s_rho += r
            s_g += g
            field[f, j] = complex(r, g)
        sums[f, 0] = s_rho
        sums[f, 1] = s_g


def _vortex_rates(anti, psi, psi_s, cq, rho, scale, w, c, w_tan, theta, out):
    """W - i theta = (L/2pi) (anti - anti[0]) (W(0) = theta(0) = 0), c = cq + W psi and out =
    rho psi + W (psi_s + i w psi) - i theta psi (scale here: L/2pi)."""
    for f in range(anti.shape[0]):
        a0 = scale[f] * anti[f, 0]
        for j in range(anti.shape[1]):
            a = scale[f] * anti[f, j] - a0
            wt, th = a.real, -a.imag
            w_tan[f, j] = wt
            theta[f, j] = th
            p = psi[f, j]
            c[f, j] = cq[f, j] + wt * p
            out[f, j] = rho[f, j] * p + wt * (psi_s[f, j] + 1j * w[f] * p) - 1j * th * p


def _dispersion(fpsi, vhat, scale, k, w, out):
    """out = fpsi - (scale k + w)^2 vhat: the spectrum of psi's explicit rate."""
    for f in range(fpsi.shape[0]):
        for j in range(fpsi.shape[1]):
            x = scale[f] * k[j] + w[f]
            out[f, j] = fpsi[f, j] - (x * x) * vhat[f, j]


def _vortex_base(frames, c0, q0, out_frames, out_points):
    """Base frame and point rates of every filament (theta(0) = W(0) = 0), as _base_rates."""
    for f in range(c0.shape[0]):
        a, b = c0[f].real, c0[f].imag
        for i in range(3):
            t, u, v = frames[9 * f + i].real, frames[9 * f + 3 + i].real, frames[9 * f + 6 + i].real
            out_frames[9 * f + i] = a * u + b * v
            out_frames[9 * f + 3 + i] = -a * t
            out_frames[9 * f + 6 + i] = -b * t
            out_points[3 * f + i] = q0[f].real * u + q0[f].imag * v


def _own_plans(scaled: bool = True, **specs) -> dict:
    """name=(kind, shape) -> {name: run, name + "_in": source}: private :func:`planned`
    transforms (their buffers no other caller shares); ``scaled=False``: the inverse ones
    without their 1/n."""
    out = {}
    for name, (kind, shape) in specs.items():
        out[name], out[name + "_in"] = planned(kind, shape, private=True, scaled=scaled)
    return out


class VortexKernels(PlanOwner):
    """The compiled kernels, FFT plans (this object's own) and work arrays of nf vortex
    filaments of n points."""

    def __init__(self, nf: int, n: int):
        self.shape = (nf, n)
        self.derivative, self.terms = _DERIVATIVE.get(), _TERMS.get()
        self.rates, self.dispersion, self.base = _RATES_V.get(), _DISPERSION.get(), _VBASE.get()
        self.normal_part, self.orthonormal = NORMAL_PART.get(), ORTHONORMAL.get()
        self.spectra, self.binormal = _SPECTRA.get(), BINORMAL.get()
        self.antiderivative = _ANTI.get()
        vars(self).update(self._fresh())

    def _fresh(self) -> dict:
        nf, n = self.shape                # the inverse transforms unscaled: the kernels take 1/n
        return {**_own_plans(False, both=("ifft", (2, nf, n)), fft=("fft", (nf, n)),
                             ifft=("ifft", (nf, n))), "sums": np.zeros((nf, 2))}


_DERIVATIVE, _TERMS, _RATES_V = Kernel(_derivative), Kernel(_vortex_terms), Kernel(_vortex_rates)
_DISPERSION, _VBASE = Kernel(_dispersion), Kernel(_vortex_base)


class CurvatureFlowKernels(PlanOwner):
    """The compiled kernels and the FFT plans (this object's own, with their buffers) of one
    curvature flow of n points in the uniform gauge
    (:meth:`filvtk.models.curvature_flow.CurvatureFlow.explicit`)."""

    def __init__(self, n: int):
        self.n = n
        self.sources, self.rates = _SOURCES.get(), _RATES.get()
        self.symbol, self.base_rates = _SYMBOL.get(), _BASE.get()
        self.spectra, self.antiderivative = _SPECTRA.get(), _ANTI.get()
        vars(self).update(self._fresh())

    def _fresh(self) -> dict:
        n = self.n                       # the inverse transforms unscaled: the kernels take 1/n
        return {**_own_plans(False, both=("ifft", (2, n)), fft=("fft", (n,)),
                             ifft=("ifft", (n,))),
                "ps": np.zeros(n, dtype=complex), "a2": np.zeros(n),
                "psi": np.zeros(n, dtype=complex)}
