"""Compiled pointwise terms of the Kirchhoff rod (numba, :mod:`filvtk.jit`).

:class:`RodKernels` evaluates :meth:`filvtk.models.rod.Rod.head`, ``force_terms`` and ``tail``
with the same formulas, the pointwise work between the FFTs as a few fused loops instead of
about a hundred numpy calls (the rod's step at N = 256 is per-call overhead).  The results
agree with the numpy code to rounding (the loops associate some products differently, e.g.
numpy's complex multiply uses fused multiply-adds); the rod keeps its numpy code, which runs
without numba and which ``tests/test_jit.py`` compares these with.
"""

from __future__ import annotations

import numpy as np

from .. import jit
from ..jit import Kernel
from ..spectral import PlanOwner, planned

__all__ = ["RodKernels", "available"]


def available() -> bool:
    """True when the compiled kernels are used (numba installed and not switched off)."""
    return jit.enabled()


def _shape(a, slaving, psi_g, cphase, psi):
    """After ifft(psi_state, omega + i omega_s, omega_ss + i eta, zeta): the gauge curvature
    psi_g = psi_state + zeta B, the phase e^{i (eta - eta_0)} (its conjugate into cphase) and
    the uniform-gauge psi."""
    e0 = a[2, 0].imag
    for k in range(psi.shape[0]):
        x = a[2, k].imag - e0
        ph = np.cos(x) + 1j * np.sin(x)
        g = a[3, k].real * slaving[k] + a[0, k]
        psi_g[k] = g
        cphase[k] = ph.conjugate()
        psi[k] = ph * g


def _derivatives(psih, iks, inyq, shift, ik, out):
    """ik = i Kb (D in Fourier space) and psi^ (ik, ik^2, ik^3) into out (3, N)."""
    for k in range(psih.shape[0]):
        z = iks[k] + shift * inyq[k]
        ik[k] = z
        z2 = z * z
        out[0, k] = psih[k] * z
        out[1, k] = psih[k] * z2
        out[2, k] = psih[k] * (z2 * z)


def _moments(psi, dpsi, omega, omega_s, A, C, cpsi, kappa2, e, es, b, rhs):
    """conj(psi), |psi|^2, e = i C omega, es = i C omega_s, b = Re(conj(psi) f) and the
    tension's right-hand side without the force terms (Rod.head)."""
    for k in range(psi.shape[0]):
        cp = psi[k].conjugate()
        cpsi[k] = cp
        kappa2[k] = psi[k].real * psi[k].real + psi[k].imag * psi[k].imag
        p0, p1, d1 = cp * dpsi[0, k], cp * dpsi[1, k], dpsi[0, k]
        e[k] = 1j * (C * omega[k])
        es[k] = 1j * (C * omega_s[k])
        b[k] = -A * p0.real
        rhs[k] = (-C * (p0.imag * omega[k]) - 2.0 * A * p1.real
                  - A * (d1.real * d1.real + d1.imag * d1.imag))


def _components(frames, force, out):
    """g_perp = g.U + i g.V into out[0], g_T = g.T into out[1] (out (2, N) complex)."""
    for k in range(force.shape[0]):
        g0, g1, g2 = force[k, 0], force[k, 1], force[k, 2]
        t = frames[k, 0, 0] * g0 + frames[k, 0, 1] * g1 + frames[k, 0, 2] * g2
        u = frames[k, 1, 0] * g0 + frames[k, 1, 1] * g1 + frames[k, 1, 2] * g2
        v = frames[k, 2, 0] * g0 + frames[k, 2, 1] * g1 + frames[k, 2, 2] * g2
        out[0, k] = u + 1j * v
        out[1, k] = t


def _filtered(gh, filt, ik, iks, out):
    """The filtered spectra of g_perp, g_T and of D g_perp, d_s g_T into out (4, N)."""
    for k in range(gh.shape[1]):
        a, c = gh[0, k] * filt[k], gh[1, k] * filt[k]
        out[0, k], out[1, k] = a, c
        out[2, k], out[3, k] = a * ik[k], c * iks[k]


def _forced_rhs(rhs, cpsi, gg):
    """rhs += Re(conj(psi) g_perp) - d_s g_T."""
    for k in range(rhs.shape[0]):
        rhs[k] += (cpsi[k] * gg[0, k]).real - gg[3, k].real


def _velocities(d, psi, cpsi, e, es, lam, lam_s, b, omega_ss, gg, forced, A, C, e1, spin,
                q, w, c, out):
    """eta1 q = D f + Lambda psi + g_perp, eta1 D q, eta1 W = Lambda_s - b + g_T, c = D q +
    W psi, G = Im(conj(psi) c); into out (3, N): c, spin omega_ss + G, G (Rod.tail)."""
    for k in range(psi.shape[0]):
        d1, d2, d3, p = d[0, k], d[1, k], d[2, k], psi[k]
        qk = e[k] * d1 - A * d2 + (es[k] + lam[k]) * p
        dq = e[k] * d2 - A * d3 + (1j * (C * omega_ss[k]) + lam_s[k]) * p \
            + (2.0 * es[k] + lam[k]) * d1
        wk = lam_s[k] - b[k]
        if forced:
            qk += gg[0, k]
            dq += gg[2, k]
            wk += gg[1, k].real
        qk /= e1
        dq /= e1
        wk /= e1
        ck = wk * p + dq
        g = (cpsi[k] * dq).imag
        q[k], w[k], c[k] = qk, wk, ck
        out[0, k] = ck
        out[1, k] = spin * omega_ss[k] + g
        out[2, k] = g


def _spins(hats, ik, m_wi, inv_ks, m_zeta, out):
    """Spectra of D c, eta_t + i theta and zeta_t into out (3, N)."""
    for k in range(ik.shape[0]):
        oth = hats[1, k]
        out[0, k] = ik[k] * hats[0, k]
        out[1, k] = m_wi[k] * oth - inv_ks[k] * hats[2, k]
        out[2, k] = m_zeta[k] * oth


def _curvature_rate(z, cphase, psi_g, psi, e, d1, slaving, zeta, A, coef, tau, theta,
                    slaving_t, out):
    """theta, the slaving rate and the state's psi_t (Rod.tail) into out."""
    t0, s0 = z[1, 0].imag, z[1, 0].real
    for k in range(psi.shape[0]):
        th = z[1, k].imag - t0
        theta[k] = th
        spin = (z[1, k].real - s0) + th
        st = ((e[k] * psi[k] - A * d1[k]) * cphase[k] * coef - slaving[k]) / tau
        slaving_t[k] = st
        out[k] = z[0, k] * cphase[k] - (1j * spin) * psi_g[k] - z[2, k].real * slaving[k] \
            - zeta[k] * st


def _stiff(ks, shift, a, c_wbar, eta1, nyq4, out):
    """The psi symbol -(Kb^3 / eta1)(A Kb - C <omega>), Kb = ks + shift, into out (complex);
    out[N/2] = nyq4 (even N: the Nyquist mode's -(A / eta1) k^4)."""
    n = ks.shape[0]
    for k in range(n):
        kb = ks[k] + shift
        out[k] = kb * kb * kb * ((c_wbar - a * kb) / eta1)
    if n % 2 == 0:
        out[n // 2] = nyq4


_SHAPE, _DERIVS, _MOMENTS = Kernel(_shape), Kernel(_derivatives), Kernel(_moments)
_COMPONENTS, _FILTERED, _FORCED = Kernel(_components), Kernel(_filtered), Kernel(_forced_rhs)
_VELOCITIES, _SPINS, _RATE = Kernel(_velocities), Kernel(_spins), Kernel(_curvature_rate)
_STIFF = Kernel(_stiff)


class RodKernels(PlanOwner):
    """Rod.head, force_terms and tail of one rod with their pointwise work compiled (the
    same formulas and returns), the kernels writing into and reading from FFT plans of this
    rod's own (:func:`filvtk.spectral.planned`, ``private``: their buffers live until the
    rod's next evaluation; what the evaluation returns is copied out of them; a copy of the
    rod makes its own)."""

    def __init__(self, rod):
        self.rod = rod
        self.k = [k.get() for k in (_SHAPE, _DERIVS, _MOMENTS, _COMPONENTS, _FILTERED,
                                    _FORCED, _VELOCITIES, _SPINS, _RATE)]
        self.plan = self._fresh()["plan"]

    def _fresh(self) -> dict:
        n = self.rod.grid.n
        plan = {name: planned(kind, (rows, n), private=True) if rows else
                planned(kind, (n,), private=True)
                for name, kind, rows in (("a", "ifft", 4), ("psi", "fft", 0), ("d", "ifft", 3),
                                         ("g", "fft", 2), ("gg", "ifft", 4), ("c", "fft", 3),
                                         ("z", "ifft", 3), ("t", "fft", 0))}
        plan["g"][1][:] = 0.0                        # g_T is real: its imaginary part stays 0
        return {"plan": plan}

    def sigma_psi(self, wbar: float) -> np.ndarray:
        """Rod._sigma_psi's symbol at <omega> = wbar (a new array)."""
        rod = self.rod
        out = np.empty(rod.grid.n, dtype=complex)
        _STIFF.get()(rod._ks, wbar - rod._turn_twist, rod.A, rod.C * wbar, rod.eta1,
                     -(rod.A / rod.eta1) * rod._k_nyq**4, out)
        return out

    def head(self, u: np.ndarray) -> tuple:
        rod, n, plan = self.rod, self.rod.grid.n, self.plan
        shape, derivs, moments = self.k[:3]
        omega_hat = u[rod._om]
        run, b4 = plan["a"]
        b4[0] = u[rod._ps]
        np.multiply(omega_hat, rod._m_omega, out=b4[1:])
        a = run()
        omega, omega_s, omega_ss, zeta = a[1].real, a[1].imag, a[2].real, a[3].real
        slaving = u[rod._sl]
        psi_g, cphase, psi = (np.empty(n, dtype=complex) for _ in range(3))
        shape(a, slaving, psi_g, cphase, psi)
        wbar = omega_hat[0].real / n
        ik = np.empty(n, dtype=complex)
        run, source = plan["psi"]
        source[:] = psi
        run_d, source_d = plan["d"]
        derivs(run(), rod._iks, rod._inyq, wbar - rod._turn_twist, ik, source_d)
        dpsi = run_d()
        cpsi, e, es = (np.empty(n, dtype=complex) for _ in range(3))
        kappa2, b, rhs = np.empty(n), np.empty(n), np.empty(n)
        moments(psi, dpsi, omega, omega_s, rod.A, rod.C, cpsi, kappa2, e, es, b, rhs)
        return (omega_hat, omega, omega_s, omega_ss, zeta, slaving, psi_g, cphase, psi, wbar,
                ik, dpsi, dpsi[0], cpsi, kappa2, e, es, b, rhs)

    def force_terms(self, force: np.ndarray, frames: np.ndarray, head: tuple) -> np.ndarray:
        """The filtered g_perp, g_T, D g_perp, d_s g_T as one (4, N) complex array."""
        rod, plan = self.rod, self.plan
        run, source = plan["g"]
        self.k[3](frames, np.ascontiguousarray(force), source)
        run_gg, source_gg = plan["gg"]
        self.k[4](run(), rod._filter, head[10], rod._iks, source_gg)
        return run_gg()

    def tail(self, u, t, store, head, gg, parts):
        rod, n, plan = self.rod, self.rod.grid.n, self.plan
        (omega_hat, omega, omega_s, omega_ss, zeta, slaving, psi_g, cphase, psi, wbar, ik, dpsi,
         d1, cpsi, kappa2, e, es, b, rhs) = head
        forced = gg is not None
        if forced:
            self.k[5](rhs, cpsi, gg)
        else:
            gg = dpsi                               # not read
        lam, lam_s = rod.tension.solve(kappa2, rhs, t, store)
        q, c = np.empty(n, dtype=complex), np.empty(n, dtype=complex)
        w = np.empty(n)
        run, source = plan["c"]
        self.k[6](dpsi, psi, cpsi, e, es, lam, lam_s, b, omega_ss, gg, forced, rod.A, rod.C,
                  rod.eta1, rod.C / rod.eta2, q, w, c, source)
        hats = run()
        run, source = plan["z"]
        self.k[7](hats, ik, rod._m_wi, rod._inv_ks, rod._m_zeta, source)
        z = run()
        theta, slaving_t = np.empty(n), np.empty(n, dtype=complex)
        run, source = plan["t"]
        self.k[8](z, cphase, psi_g, psi, e, d1, slaving, zeta, rod.A, rod._slaving, rod._tau,
                  theta, slaving_t, source)
        return (psi, omega.copy(), omega_hat, omega_s.copy(), wbar, kappa2, q, w, c, lam, parts,
                theta, hats[1].copy(), run().copy(), slaving_t)
