"""The implicit step of the multistep schemes as one compiled loop, for a covariant symbol.

A problem whose symbol has the covariant form of the curve models,

    sigma = coef_f ((2 pi / L_f) k + w_f)^2   on block f (the Fourier coefficients of psi_f),
    sigma = 0                                 on every other (ODE) component,

with L_f and w_f read from the state's ODE components, says so by its attribute
``covariant_symbol`` (a :class:`CovariantSymbol`).  With numba (:mod:`filvtk.jit`),
:class:`~filvtk.timesteppers.multistep.MultistepStepper` then takes its step's combination of
the history, the symbol at the new level and the division per component in one call of
:func:`imex_solve` instead of about eight numpy calls and ``problem.symbol`` (the per-call
overhead, not the arithmetic, is the cost at N = 256).  The sums run in another order than the
numpy path's matmul: equal to rounding, not bitwise.  A problem without a covariant
symbol takes the same step in two compiled calls around its ``symbol``
(:func:`imex_rhs`, :func:`imex_divide`), or, when it ``solves_steps`` (one compiled rod),
:func:`combine` and its own ``solve_step``, whose compiled solve calls :func:`imex_divide`
(the same numbers).  Without numba the numpy path runs, unchanged.
Imports only numpy (and filvtk.jit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..jit import Kernel

__all__ = ["CovariantSymbol", "imex_solve", "IMEX_SOLVE", "IMEX_RHS", "IMEX_DIVIDE", "COMBINE"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class CovariantSymbol:
    """sigma = coef_f ((2 pi / L_f) k + w_f)^2 on nf blocks of n components, 0 elsewhere.

    Attributes
    ----------
    start : index of the first component of block 0 (block f: start + f n ... start + (f+1) n)
    k : (n,) float wavenumbers of a block
    coef : (nf,) complex coefficients (curvature flow: -1; a vortex filament: -i Gamma_loc)
    length : index of L_0 (L_f = u[length + f].real)
    twist : index of the twist of filament 0 (u[twist + f].real)
    turns : the twist is stored in turns m = w L / 2 pi (w = 2 pi m / L), else as w
    """

    start: int
    k: np.ndarray
    coef: np.ndarray
    length: int
    twist: int
    turns: bool = False

    def evaluate(self, u: np.ndarray) -> np.ndarray:
        """sigma at state u (numpy; what :func:`imex_solve` computes inline)."""
        nf, n = len(self.coef), len(self.k)
        length = u[self.length:self.length + nf].real
        scale = TWO_PI / length
        w = u[self.twist:self.twist + nf].real * (scale if self.turns else 1.0)
        sigma = np.zeros(u.shape, dtype=complex)
        sigma[self.start:self.start + nf * n] = (
            np.asarray(self.coef)[:, None] * (scale[:, None] * self.k + w[:, None]) ** 2).ravel()
        return sigma


def combine(row, hist, rhs):
    """rhs = row @ history: the real (3s,) weights row times the (3s, m) complex history
    rows hist, as real pairs (compiled)."""
    hist_r, rhs_r = hist.view(np.float64), rhs.view(np.float64)
    width = hist_r.shape[1]
    rhs_r[:] = 0.0
    for r in range(row.shape[0]):
        wr = row[r]
        if wr != 0.0:
            for j in range(width):
                rhs_r[j] += wr * hist_r[r, j]


#: the compiled :func:`combine`; ``_combine`` is the name the step kernels call it by
COMBINE = Kernel(combine, fastmath={"contract"})
_combine = combine


def imex_solve(row, hist, rhs, q, s, a0, m_dtc0, start, k, coef, il, iw, turns):
    """One implicit step: rhs = row @ history, then u = rhs / (a0 - dt c0 sigma) and
    g = sigma u into ring slot q, sigma the covariant symbol at the new level (compiled).

    row (3s,) real weights of the (u, f, g) history rows hist (3s, m) (complex, contiguous);
    rhs (m,) complex work array; a0, m_dtc0 = -dt c0; start, k, coef, il, iw, turns: the
    :class:`CovariantSymbol` (turns 1 or 0).  The division by a0 - dt c0 sigma is a product
    with its conjugate over its squared modulus (equal to numpy's division to rounding).
    """
    _combine(row, hist, rhs)
    rhs_r = rhs.view(np.float64)
    m, nf, n = rhs.shape[0], coef.shape[0], k.shape[0]
    uq, gq = hist[q], hist[2 * s + q]
    stop = start + nf * n
    for j in range(m):                    # the ODE components: sigma = 0, new = rhs / a0
        if j < start or j >= stop:
            uq[j] = rhs[j] / a0
            gq[j] = 0.0
    for f in range(nf):
        scale = TWO_PI / (rhs_r[2 * (il + f)] / a0)
        w = rhs_r[2 * (iw + f)] / a0
        if turns:
            w = w * scale
        cr, ci = coef[f].real, coef[f].imag
        base = start + f * n
        for j in range(n):
            x = scale * k[j] + w
            x2 = x * x
            sr, si = cr * x2, ci * x2                         # sigma
            dr, di = a0 + m_dtc0 * sr, m_dtc0 * si            # a0 - dt c0 sigma
            inv = 1.0 / (dr * dr + di * di)
            z = rhs[base + j]
            vr, vi = (z.real * dr + z.imag * di) * inv, (z.imag * dr - z.real * di) * inv
            uq[base + j] = complex(vr, vi)
            gq[base + j] = complex(sr * vr - si * vi, sr * vi + si * vr)


IMEX_SOLVE = Kernel(imex_solve, fastmath={"contract"}, calls={"_combine": COMBINE})


def imex_rhs(row, hist, rhs, a0, probe):
    """The step's right-hand side rhs = row @ history (as in :func:`imex_solve`) and the probe
    rhs / a0 at which a general symbol is evaluated (compiled)."""
    _combine(row, hist, rhs)
    for j in range(rhs.shape[0]):
        probe[j] = rhs[j] / a0


def imex_divide(rhs, sigma, a0, m_dtc0, uq, gq):
    """u = rhs / (a0 - dt c0 sigma) and g = sigma u for a general symbol array (compiled).

    CPython's complex arithmetic (numba's own), written out in real arithmetic: numba compiles
    its complex product and quotient once per process, as internal functions that keep the
    fastmath flags of the kernel that first needed them (their cache key has none, numba
    0.68), so that a kernel using them would take contracted multiply-adds, other bits, after
    :func:`imex_solve` (contraction on) had divided a complex number in the same process.
    Where the denominator d is real (a real symbol: the rod's), the ratio d.imag / d.real of
    CPython's quotient is a signed zero, not a division: 4.7 -> 3.5 us for the rod's 781
    components."""
    for j in range(rhs.shape[0]):
        sr, si = sigma[j].real, sigma[j].imag
        br = (sr * m_dtc0 - si * 0.0) + a0              # d = sigma m_dtc0 + a0, complex
        bi = (sr * 0.0 + si * m_dtc0) + 0.0
        zr, zi = rhs[j].real, rhs[j].imag
        if bi == 0.0 and br != 0.0:                    # a real d (a NaN one gives NaNs)
            ratio = math.copysign(0.0, bi) * math.copysign(1.0, br)    # = bi / br
            denom = br + bi * ratio
            vr, vi = (zr + zi * ratio) / denom, (zi - zr * ratio) / denom
        elif abs(br) >= abs(bi):
            if br == 0.0:
                raise ZeroDivisionError("complex division by zero")
            ratio = bi / br
            denom = br + bi * ratio
            vr, vi = (zr + zi * ratio) / denom, (zi - zr * ratio) / denom
        elif abs(bi) >= abs(br):
            ratio = br / bi
            denom = br * ratio + bi
            vr, vi = (zr * ratio + zi) / denom, (zi * ratio - zr) / denom
        else:                                           # a NaN in d
            vr = vi = math.nan
        uq[j] = complex(vr, vi)
        gq[j] = complex(sr * vr - si * vi, sr * vi + si * vr)


#: the implicit step of a problem without a covariant symbol, in two compiled calls around
#: ``problem.symbol`` (instead of seven numpy calls)
IMEX_RHS, IMEX_DIVIDE = Kernel(imex_rhs, calls={"_combine": COMBINE}), Kernel(imex_divide)
