"""Compiled pointwise terms of the Kirchhoff rod (numba, :mod:`filvtk.jit`).

:class:`RodKernels` evaluates :meth:`filvtk.models.rod.Rod.head`, ``points``, ``force_terms``,
``tail`` and ``rates`` with the same formulas, each one compiled call: the pointwise work
between the FFTs as a few fused loops and the FFTs themselves inside (numpy's pocketfft,
through rocket-fft's low-level interface into the kernels' arrays, batches of three rows
padded to four: :class:`filvtk.jit.Native`), instead of about a hundred numpy calls (the
rod's step at N = 256 is per-call overhead); ``front`` and ``back`` chain them, the model's
one rod evaluated in two calls around its effects, and ``step_front`` begins with the
multistep step's implicit solve (the model's ``solve_step``: a step is then two compiled
calls and the history's combination).  Their constant arguments are bound once
(:meth:`RodKernels._bind`), and those three calls return no array (numba boxes each array a
call returns, about 0.5 us): they write into arrays they are given.  The results agree with
the numpy code to rounding (the loops associate some products differently, e.g. numpy's
complex multiply uses fused multiply-adds); the rod keeps its numpy code, which runs
without numba and which ``tests/test_jit_rod.py`` compares these with.
"""

from __future__ import annotations

import numpy as np

from .. import jit
from .._many_frames import FRAME_FROM_MOMENTS, _frame_from_moments
from ..curve import _one_frame_factors, frames_and_points
from ..jit import C2C, Kernel
from ..spectral import AXIS_0, AXIS_1, PlanOwner
from ..timesteppers.fused import IMEX_DIVIDE
from .base import TWO_PI
from .tension import SOLVE, _solve

__all__ = ["RodKernels", "available"]


#: the name the kernels call rocket-fft's c2c by (:class:`filvtk.jit.Native`), bound when
#: they are compiled; _divide, the stepper's division (``fused.imex_divide``), likewise
_c2c = _divide = None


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
        qk = complex(qk.real / e1, qk.imag / e1)      # numba's complex / real: three
        dq = complex(dq.real / e1, dq.imag / e1)      # divisions and branches (the same bits)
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
        st = (e[k] * psi[k] - A * d1[k]) * cphase[k] * coef - slaving[k]
        st = complex(st.real / tau, st.imag / tau)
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


def _symbol(u, iw0, ps, ks, turn_twist, A, C, e1, nyq4, sigma, a0):
    """Rod.symbol: the psi block of sigma (from ps on) at the <omega> of u / a0 (:func:`_stiff`;
    a0 = 1, or a multistep step's probe rhs / a0), in place."""
    wbar = u[iw0].real / a0 / ks.shape[0]
    _stiff(ks, wbar - turn_twist, A, C * wbar, e1, nyq4, sigma[ps:ps + ks.shape[0]])


#: rows of the evaluation's complex and real buffers (:class:`RodKernels`): the head's (dpsi
#: three rows, d1 its first; psi_hat for the reconstruction), then the tail's
_C_ROWS = ("omega_hat", "slaving", "psi_g", "cphase", "psi", "ik", "dpsi", "dpsi2", "dpsi3",
           "cpsi", "e", "es", "psi_hat", "q", "c", "omega_t_hat", "psig_t_hat", "slaving_t")
_R_ROWS = ("omega", "omega_s", "omega_ss", "zeta", "kappa2", "b", "rhs", "tension", "w",
           "theta")


def _head(u, ps, om, sl, m_omega, iks, inyq, turn_twist, A, C, cb, rb, phases, moments):
    """Rod.head as one compiled call, its three transforms inside (numpy's FFT): the fields
    (and the spectrum of psi, for the reconstruction) into the rows of cb (complex) and rb
    (real) named by _C_ROWS and _R_ROWS; returns wbar.  With moments (p, 1, N), 0 < p <= 3,
    also the Magnus moments of psi for the reconstruction (the phase factors' first p rows):
    their inverse transform goes with the derivatives' into rows 6 - 8 + p of cb (rows 9 - 11
    are written after them), the four lanes of one vector and p - 1 rows, instead of p rows
    after them."""
    n = m_omega.shape[1]
    omega_hat, slaving, psi_g, cphase, psi, ik = cb[0], cb[1], cb[2], cb[3], cb[4], cb[5]
    dpsi, cpsi, e, es = cb[6:9], cb[9], cb[10], cb[11]
    omega, omega_s, omega_ss, zeta = rb[0], rb[1], rb[2], rb[3]
    b4, a = np.empty((4, n), dtype=np.complex128), np.empty((4, n), dtype=np.complex128)
    for k in range(n):
        omega_hat[k], slaving[k] = u[om + k], u[sl + k]
        b4[0, k] = u[ps + k]
        for r in range(3):
            b4[r + 1, k] = omega_hat[k] * m_omega[r, k]
    _c2c(b4, a, AXIS_1, False, 1.0 / n, 1)
    for k in range(n):
        omega[k], omega_s[k] = a[1, k].real, a[1, k].imag
        omega_ss[k], zeta[k] = a[2, k].real, a[3, k].real
    _shape(a, slaving, psi_g, cphase, psi)
    wbar = omega_hat[0].real / n
    p = moments.shape[0]
    rows = max(4, 3 + p)
    d, psi_hat = np.empty((rows, n), dtype=np.complex128), cb[12]
    _c2c(psi, psi_hat, AXIS_0, True, 1.0, 1)
    _derivatives(psi_hat, iks, inyq, wbar - turn_twist, ik, d)
    if p == 0:
        d[3, :] = 0.0                   # four rows transform at once (the fourth: zeros)
    for r in range(p):
        for k in range(n):
            d[3 + r, k] = psi_hat[k] * phases[r, k]
    _c2c(d, cb[6:6 + rows], AXIS_1, False, 1.0 / n, 1)
    for r in range(p):
        for k in range(n):
            moments[r, 0, k] = cb[9 + r, k]
    _moments(psi, dpsi, omega, omega_s, A, C, cpsi, rb[4], e, es, rb[5], rb[6])
    return wbar


def _force_terms(frames, force, filt, ik, iks):
    """Rod.force_terms as one compiled call: the filtered g_perp, g_T, D g_perp, d_s g_T."""
    n = force.shape[0]
    g, gh = np.empty((2, n), dtype=np.complex128), np.empty((2, n), dtype=np.complex128)
    _components(frames, force, g)
    _c2c(g, gh, AXIS_1, True, 1.0, 1)
    out, terms = np.empty((4, n), dtype=np.complex128), np.empty((4, n), dtype=np.complex128)
    _filtered(gh, filt, ik, iks, out)
    _c2c(out, terms, AXIS_1, False, 1.0 / n, 1)
    return terms


def _tail(dpsi, psi, cpsi, e, es, kappa2, rhs, b, omega_ss, gg, forced, A, C, e1, spin, ik,
          m_wi, inv_ks, m_zeta, cphase, psi_g, slaving, zeta, coef, tau, t, store, history,
          times, ks2, iks_r, weights, tol2, max_iter, cb, rb):
    """Rod.tail as one compiled call: the force terms in the tension's right-hand side, the
    tension solve (:func:`filvtk.models.tension._solve` on the solver's arrays, its history
    updated in place) and the rest, its transforms inside, into the rows of cb and rb named
    q ... slaving_t and tension, w, theta; returns the CG iterations."""
    n = psi.shape[0]
    q, c, omega_t_hat, psig_t_hat, slaving_t = cb[13], cb[14], cb[15], cb[16], cb[17]
    lam, w, theta = rb[7], rb[8], rb[9]
    if forced:
        _forced_rhs(rhs, cpsi, gg)
    x, lam_s, iterations = _solve(kappa2, rhs, t, store, history, times, ks2, iks_r, weights,
                                  tol2, max_iter)
    lam[:] = x
    src, hats = np.empty((4, n), dtype=np.complex128), np.empty((4, n), dtype=np.complex128)
    src[3, :] = 0.0                     # four rows transform at once (three are used)
    _velocities(dpsi, psi, cpsi, e, es, lam, lam_s, b, omega_ss, gg, forced, A, C, e1, spin,
                q, w, c, src)
    _c2c(src, hats, AXIS_1, True, 1.0, 1)
    omega_t_hat[:] = hats[1]
    _spins(hats, ik, m_wi, inv_ks, m_zeta, src)
    z = np.empty((4, n), dtype=np.complex128)
    _c2c(src, z, AXIS_1, False, 1.0 / n, 1)
    rate = np.empty(n, dtype=np.complex128)
    _curvature_rate(z, cphase, psi_g, psi, e, dpsi[0], slaving, zeta, A, coef, tau, theta,
                    slaving_t, rate)
    _c2c(rate, psig_t_hat, AXIS_0, True, 1.0, 1)
    return iterations


def _rates(u, ps, om, sl, ichi, fr, sigma, psig_t_hat, filt, omega_hat, half_sigma_omega,
           omega_t_hat, slaving_t, chi_rate, c0, q0, w0, out):
    """Rod.rates into out (the rod's layout): f = u_t - sigma u of psi and omega (filtered),
    the slaving rate, chi0's rate chi_rate and the base frame's and point's rates (compiled)."""
    n = sigma.shape[0]
    for k in range(n):
        out[ps + k] = (psig_t_hat[k] - sigma[k] * u[ps + k]) * filt[k]
        mirror = (omega_hat[k] + omega_hat[(n - k) % n].conjugate()) * half_sigma_omega[k]
        out[om + k] = (omega_t_hat[k] - mirror) * filt[k]
        out[sl + k] = slaving_t[k]
    out[ichi] = chi_rate
    a, b, qr, qi = c0.real, c0.imag, q0.real, q0.imag
    for j in range(3):                     # rows T_t, U_t, V_t, X_t of base_rates (theta0 = 0)
        t, un, v = u[fr + j].real, u[fr + 3 + j].real, u[fr + 6 + j].real
        out[fr + j] = a * un + b * v
        out[fr + 3 + j] = -a * t
        out[fr + 6 + j] = -b * t
        out[fr + 9 + j] = w0 * t + qr * un + qi * v


def _front(u, ps, om, sl, m_omega, iks, inyq, turn_twist, A, C, cb, rb, points, scale, fr, x0,
           phases, constant, inv_k, X, frames):
    """:func:`_head` and, when ``points``, the reconstruction from the Magnus moments it
    computes (:data:`filvtk._many_frames.FRAME_FROM_MOMENTS`, base frame and point from u)
    into X (N, 3) and frames (N, 3, 3) in one compiled call; returns wbar."""
    n = phases.shape[1]
    moments = np.empty((phases.shape[0] if points else 0, 1, n), dtype=np.complex128)
    wbar = _head(u, ps, om, sl, m_omega, iks, inyq, turn_twist, A, C, cb, rb, phases, moments)
    if not points:
        return wbar
    frame0, x0r = np.empty((3, 3)), np.empty(3)
    for a in range(3):
        x0r[a] = u[x0 + a].real
        for b in range(3):
            frame0[a, b] = u[fr + 3 * a + b].real
    _frame_from_moments(scale, moments, wbar - turn_twist, frame0, x0r, constant, inv_k, X,
                        frames)
    return wbar


def _step_front(solve, rhs, a0, m_dtc0, uq, gq, sigma, iw0, ks, e1, nyq4, ps, om, sl, m_omega,
                iks, inyq, turn_twist, A, C, cb, rb, points, scale, fr, x0, phases, constant,
                inv_k, X, frames):
    """When ``solve``, the implicit solve of a multistep step: sigma at rhs / a0
    (:func:`_symbol`: its psi block into sigma), then u = rhs / (a0 - dt c0 sigma) and g =
    sigma u into uq, gq (the stepper's division, :func:`_divide`); then :func:`_front` at uq
    (into X and frames), in one compiled call; returns wbar.  Without ``solve`` the front of
    the state uq alone (rhs, gq untouched): the rod's ``explicit`` takes the same compiled
    code as its step, one specialization of it and of :func:`_back` for both."""
    if solve:
        _symbol(rhs, iw0, ps, ks, turn_twist, A, C, e1, nyq4, sigma, a0)
        _divide(rhs, sigma, a0, m_dtc0, uq, gq)
    return _front(uq, ps, om, sl, m_omega, iks, inyq, turn_twist, A, C, cb, rb, points, scale,
                  fr, x0, phases, constant, inv_k, X, frames)


def _back(u, ps, om, sl, ichi, fr, force, frames, forced, cconst, rconst, A, C, e1, spin,
          coef, tau, shift, nyq4, t, store, history, times, ks2, iks_r, weights, tol2,
          max_iter, cb, rb, out):
    """:func:`_force_terms` (when ``forced``), :func:`_tail` and :func:`_rates` with the
    symbol of psi (:func:`_stiff`) in one compiled call, on the fields :func:`_front` left in
    cb and rb: the explicit rate into out; returns the CG iterations.  cconst: the rows iks,
    m_wi, filter, half_sigma_omega; rconst: inv_ks, m_zeta, ks (:data:`_CONSTANTS`)."""
    n = rconst.shape[1]
    iks, m_wi, filt, half_sigma_omega = cconst[0], cconst[1], cconst[2], cconst[3]
    inv_ks, m_zeta, ks = rconst[0], rconst[1], rconst[2]
    gg = _force_terms(frames, force, filt, cb[5], iks) if forced else cb[6:10]
    iterations = _tail(cb[6:9], cb[4], cb[9], cb[10], cb[11], rb[4], rb[6], rb[5], rb[2], gg,
                       forced, A, C, e1, spin, cb[5], m_wi, inv_ks, m_zeta, cb[3], cb[2],
                       cb[1], rb[3], coef, tau, t, store, history, times, ks2, iks_r, weights,
                       tol2, max_iter, cb, rb)
    wbar = cb[0, 0].real / n
    sigma = np.empty(n, dtype=np.complex128)
    _stiff(ks, wbar - shift, A, C * wbar, e1, nyq4, sigma)
    _rates(u, ps, om, sl, ichi, fr, sigma, cb[16], filt, cb[0], half_sigma_omega, cb[15],
           cb[17], -spin * rb[1, 0], cb[14, 0], cb[13, 0], rb[8, 0], out)
    return iterations


#: the rod's constant rows that :func:`_back` takes packed (complex, then real)
_CONSTANTS = (("_iks", "_m_wi", "_filter", "_half_sigma_omega"), ("_inv_ks", "_m_zeta", "_ks"))


_SHAPE, _DERIVS, _MOMENTS = Kernel(_shape), Kernel(_derivatives), Kernel(_moments)
_COMPONENTS, _FILTERED, _FORCED = Kernel(_components), Kernel(_filtered), Kernel(_forced_rhs)
_VELOCITIES, _SPINS, _RATE = Kernel(_velocities), Kernel(_spins), Kernel(_curvature_rate)
_STIFF, _RATES = Kernel(_stiff), Kernel(_rates)
_SYMBOL = Kernel(_symbol, calls={"_stiff": _STIFF})
_HEAD = Kernel(_head, calls={"_shape": _SHAPE, "_derivatives": _DERIVS, "_moments": _MOMENTS,
                             "_c2c": C2C})
_FORCE_TERMS = Kernel(_force_terms, calls={"_components": _COMPONENTS, "_filtered": _FILTERED,
                                           "_c2c": C2C})
_TAIL = Kernel(_tail, calls={"_velocities": _VELOCITIES, "_spins": _SPINS,
                             "_curvature_rate": _RATE, "_forced_rhs": _FORCED, "_solve": SOLVE,
                             "_c2c": C2C})
_FRONT = Kernel(_front, calls={"_head": _HEAD, "_frame_from_moments": FRAME_FROM_MOMENTS})
_BACK = Kernel(_back, calls={"_force_terms": _FORCE_TERMS, "_tail": _TAIL, "_stiff": _STIFF,
                             "_rates": _RATES})
_STEP_FRONT = Kernel(_step_front, calls={"_symbol": _SYMBOL, "_divide": IMEX_DIVIDE,
                                         "_front": _FRONT})


class RodKernels(PlanOwner):
    """Rod.head, points, force_terms, tail and rates of one rod, each one compiled call with its
    transforms inside (numpy's FFT in numba through rocket-fft; the same formulas and returns),
    the tail with the tension solve on the rod's solver's arrays; and the whole evaluation of
    one rod as two such calls around its effects, :meth:`front` and :meth:`back` (the same
    compiled functions in the same order: bitwise the parts' results).  The evaluation's
    fields live in buffers of this rod's own (no array made or returned per call: numba takes
    about 0.6 us to box each array it returns), valid until the rod's next evaluation; the
    rates and the output fields made from them are new arrays (a copy of the rod makes its own
    buffers).  ``KirchhoffRod`` keeps its last evaluation for the output of the same state
    only."""

    def __init__(self, rod):
        self.rod = rod
        self.head_k, self.force_k, self.tail_k = _HEAD.get(), _FORCE_TERMS.get(), _TAIL.get()
        self.rates_k, self.back_k = _RATES.get(), _BACK.get()
        self.symbol_k, self.step_front_k = _SYMBOL.get(), _STEP_FRONT.get()
        self._factors = _one_frame_factors(rod.grid.n, 4)
        self._nyq4 = -(rod.A / rod.eta1) * rod._k_nyq**4       # the symbol's Nyquist entry
        self._none = (np.empty((0, 3)), np.empty((0, 3, 3)))      # the force and frames of none
        self._no_moments = np.empty((0, 1, rod.grid.n), dtype=complex)   # a head without points
        vars(self).update(self._fresh())

    def _fresh(self) -> dict:
        n = self.rod.grid.n
        cb, rb = np.zeros((len(_C_ROWS), n), dtype=complex), np.zeros((len(_R_ROWS), n))
        c, r = dict(zip(_C_ROWS, cb, strict=True)), dict(zip(_R_ROWS, rb, strict=True))
        before = (c["omega_hat"], r["omega"], r["omega_s"], r["omega_ss"], r["zeta"],
                  c["slaving"], c["psi_g"], c["cphase"], c["psi"])
        after = (c["ik"], cb[6:9], c["dpsi"], c["cpsi"], r["kappa2"], c["e"], c["es"], r["b"],
                 r["rhs"])
        tail = (r["tension"], c["q"], r["w"], c["c"], r["theta"], c["omega_t_hat"],
                c["psig_t_hat"], c["slaving_t"])
        consts = tuple(np.array([getattr(self.rod, name) for name in names])
                       for names in _CONSTANTS)
        work = np.zeros((2, self.rod.layout.size), dtype=complex)   # front's state and g
        none = np.zeros(0, dtype=complex)
        none.flags.writeable = False                   # typed as the stepper's read-only rhs
        return {"_cb": cb, "_rb": rb, "_before": before, "_after": after, "_tail": tail,
                "_consts": consts, "_bound": None, "_work": work, "_rhs_none": none}

    def _bind(self) -> tuple:
        """The compiled calls' arguments that stay the same from call to call (the rod's
        constants, buffers and its tension solver's arrays, which ``load_state`` fills in
        place): made at the first call, anew in a copy (:meth:`_fresh`)."""
        rod = self.rod
        head = self._head_arguments(None)[1:]
        recon = (rod.length / TWO_PI, rod._fr.start, rod._x0.start, *self._factors)
        sigma = (rod._sigma, rod._iw0, rod._ks, rod.eta1, self._nyq4)
        index = (rod._ps.start, rod._om.start, rod._sl.start, rod._ichi, rod._fr.start)
        rod_constants = (*self._consts, rod.A, rod.C, rod.eta1, rod.C / rod.eta2, rod._slaving,
                         rod._tau, rod._turn_twist, self._nyq4)
        tension = rod.tension.compiled_arguments(0.0, True)[2:] + (self._cb, self._rb)
        self._bound = (head, recon, sigma, index, rod_constants, tension)
        return self._bound

    def _points_out(self, points: bool) -> tuple[np.ndarray, np.ndarray]:
        """New X (N, 3) and frames (N, 3, 3) for the reconstruction (empty without points)."""
        if not points:
            return self._none
        n = self.rod.grid.n
        return np.empty((n, 3)), np.empty((n, 3, 3))

    def front(self, u: np.ndarray, points: bool) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`head` and, when ``points``, :meth:`points` as one compiled call at a copy of
        u (:attr:`state`, which :meth:`back` then reads): (X, frames) (new arrays; empty
        without points), the fields in this rod's buffers for :meth:`back`."""
        state, unused_g = self._work
        state[...] = u
        return self.step_front(self._rhs_none, 1.0, 0.0, state, unused_g, points, solve=False)

    @property
    def state(self) -> np.ndarray:
        """The copy of the state the last :meth:`front` evaluated (for :meth:`back`)."""
        return self._work[0]

    def step_front(self, rhs: np.ndarray, a0: float, m_dtc0: float, u: np.ndarray,
                   g: np.ndarray, points: bool, solve: bool = True
                   ) -> tuple[np.ndarray, np.ndarray]:
        """The implicit solve of a multistep step into u and g (sigma from :meth:`symbol` at
        rhs / a0, into the rod's symbol array; without ``solve``, u as it is) and
        :meth:`front` at u, one compiled call; ``rhs`` read only (a read-only view)."""
        head, recon, sigma = (self._bound or self._bind())[:3]
        X, frames = self._points_out(points)
        self.step_front_k(solve, rhs, a0, m_dtc0, u, g, *sigma, *head, points, *recon, X,
                          frames)
        return X, frames

    def back(self, u: np.ndarray, t: float, store: bool, force: np.ndarray | None,
             frames: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`force_terms`, :meth:`tail` and :meth:`rates` after :meth:`front` as one
        compiled call: the explicit rate (into ``out``, else a new array)."""
        index, rod_constants, tension = (self._bound or self._bind())[3:]
        forced = force is not None
        force, frames = (np.ascontiguousarray(force), frames) if forced else self._none
        f = np.empty(self.rod.layout.size, dtype=complex) if out is None else out
        self.rod.tension.iterations = self.back_k(u, *index, force, frames, forced,
                                                  *rod_constants, t, store, *tension, f)
        return f

    def fields(self, parts) -> tuple:
        """The fields of the last evaluation (the buffers), as :meth:`tail` returns them."""
        lam, q, w, c, theta, omega_t_hat, psig_t_hat, slaving_t = self._tail
        omega_hat, omega, omega_s, psi = (self._before[i] for i in (0, 1, 2, 8))
        wbar = omega_hat[0].real / self.rod.grid.n        # as the head computes it
        return (psi, omega, omega_hat, omega_s, wbar, self._after[4], q, w, c, lam, parts,
                theta, omega_t_hat, psig_t_hat, slaving_t)

    def symbol(self, u: np.ndarray, sigma: np.ndarray) -> None:
        """Rod.symbol into ``sigma`` (the rod's layout; its psi block only), one compiled call."""
        rod = self.rod
        self.symbol_k(u, rod._iw0, rod._ps.start, rod._ks, rod._turn_twist, rod.A, rod.C,
                      rod.eta1, self._nyq4, sigma, 1.0)

    def sigma_psi(self, wbar: float) -> np.ndarray:
        """Rod._sigma_psi's symbol at <omega> = wbar (a new array)."""
        rod = self.rod
        out = np.empty(rod.grid.n, dtype=complex)
        _STIFF.get()(rod._ks, wbar - rod._turn_twist, rod.A, rod.C * wbar, rod.eta1,
                     self._nyq4, out)
        return out

    def _head_arguments(self, u: np.ndarray) -> tuple:
        """The arguments of the compiled head (and of the front, which begins with them)."""
        rod = self.rod
        return (u, rod._ps.start, rod._om.start, rod._sl.start, rod._m_omega, rod._iks,
                rod._inyq, rod._turn_twist, rod.A, rod.C, self._cb, self._rb)

    def head(self, u: np.ndarray) -> tuple:
        return self._before + (self.head_k(*self._head_arguments(u), self._factors[0],
                                           self._no_moments),) + self._after

    def points(self, u: np.ndarray, head: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Rod.points from the spectrum of psi that :meth:`head` left in the buffer."""
        rod = self.rod
        return frames_and_points(rod.length, head[8], head[9] - rod._turn_twist,
                                 u[rod._fr].real.reshape(3, 3), u[rod._x0].real, compiled=True,
                                 spectrum=self._cb[12])

    def force_terms(self, force: np.ndarray, frames: np.ndarray, head: tuple) -> np.ndarray:
        """The filtered g_perp, g_T, D g_perp, d_s g_T as one (4, N) complex array."""
        rod = self.rod
        return self.force_k(frames, np.ascontiguousarray(force), rod._filter, head[10], rod._iks)

    def tail(self, u, t, store, head, gg, parts):
        rod, tension = self.rod, self.rod.tension
        (omega_hat, omega, omega_s, omega_ss, zeta, slaving, psi_g, cphase, psi, wbar, ik, dpsi,
         d1, cpsi, kappa2, e, es, b, rhs) = head
        forced = gg is not None
        tension.iterations = self.tail_k(
            dpsi, psi, cpsi, e, es, kappa2, rhs, b, omega_ss, gg if forced else dpsi, forced,
            rod.A, rod.C, rod.eta1, rod.C / rod.eta2, ik, rod._m_wi, rod._inv_ks, rod._m_zeta,
            cphase, psi_g, slaving, zeta, rod._slaving, rod._tau,
            *tension.compiled_arguments(t, store), self._cb, self._rb)
        return self.fields(parts)

    def rates(self, u: np.ndarray, r) -> np.ndarray:
        """Rod.rates: the explicit part of the state's time derivative (a new array)."""
        rod = self.rod
        f = np.empty(rod.layout.size, dtype=complex)
        self.rates_k(u, rod._ps.start, rod._om.start, rod._sl.start, rod._ichi, rod._fr.start,
                     rod._sigma_psi(r.wbar), r.psig_t_hat, rod._filter, r.omega_hat,
                     rod._half_sigma_omega, r.omega_t_hat, r.slaving_t,
                     -(rod.C / rod.eta2) * r.omega_s[0], r.c[0], r.q[0], r.w[0], f)
        return f
