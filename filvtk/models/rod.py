"""One overdamped Kirchhoff rod in the kappa1-kappa2-omega formulation (theory 5, thesis
2.65-2.67): its state, its stiff symbol and its right-hand side, evaluated in two halves
around the force density of the effects, so that the model (:mod:`filvtk.models.kirchhoff`)
can reconstruct the centrelines of all its rods before the effects see them together.

Physics (material frame; D = d/ds + i omega_frame acts on normal vectors written as complex
numbers in the frame; A, C bending and twisting moduli; eta1, eta2 translational and spin drag)::

    f = -A D psi + i C omega psi                  normal force (omega: material twist)
    eta1 q = D f + Lambda psi + g_perp            normal velocity
    eta1 W = Lambda_s - Re(conj(psi) f) + g_T     tangential velocity
    Lambda_ss - |psi|^2 Lambda = d_s[Re(conj(psi) f) - g_T] + Re(conj(psi)(D f + g_perp))
    c = D q + W psi,  psi_t = D c - i theta psi,  omega_t = (C/eta2) omega_ss + Im(conj(psi) c)

with the material spin lambda3 = (C/eta2) omega_s, the tension Lambda from its periodic
boundary-value problem (inextensibility: s_alpha = L/2pi, alpha labels material points) and g
the effects' force density.  Splitting (derivation and evidence in docs/rod.md):

- implicit, Fourier-diagonal: psi: -(Kb^3/eta1)(A Kb - C <omega>), Kb = (2pi/L) k + omega_f
  (the covariant -(A/eta1) D^4 with its twist-bend partner, for a frame of uniform twist
  omega_f); omega: -(C/eta2)(2pi/L)^2 k^2 (the slow twist eigenvalue);
- explicit: everything else (tension, effects, variable-coefficient remainders).

Which frame the curvature is stored in decides whether that split is stable.  The state holds
psi_state with, in the uniform frame (twist omega_f = <omega> - 2 pi m / L),

    psi_u = e^{i eta} (psi_state + zeta B),   eta = d_s^{-1}(W omega),  zeta = d_s^{-2} omega_hi

- m = round(Tw0) whole turns are removed from every gauge frame, so psi's spectrum is centred
  on k = 0 (no aliasing of the twisted ring's e^{-i m alpha});
- the phase gauge eta turns the frame with the twist's Fourier modes times W: C/(4A) on the
  long waves 0 < |k| <= gauge_band (this makes the third-order coefficient uniform although the
  material twist varies along the rod) and C/A on the short waves (their twist-bend coupling is
  then one-way, with no stiff psi <-> omega loop);
- the slaving shift zeta B, with B -> (i C / A^2) f relaxing over a few steps (an ODE part of
  the state), holds the short-wave curvature response to a twist perturbation (the normal force
  seen in the turned frame), which would otherwise be an explicitly lagged loop twist ->
  curvature -> twist that SBDF4 cannot take at the thesis's time step.

Every derivative is taken in the uniform frame, where D = d_s + i omega_f is exactly i Kb.
State (one packed complex vector per rod): Fourier coefficients of psi_state and of the
material omega, B on the grid, the angle chi0 from the material to the uniform frame at
alpha = 0, the base frame and the base point.  The length is constant.  The tension solve is
warm-started from the last solutions (kept in the model's ``state_dict``: a restart is bitwise
identical).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .. import invariants
from ..curve import frames_and_points, rotate_frame, uniform_twist_gauge
from ..errors import UnstableRun
from ..spectral import Grid, fft, ifft
from ..twist import circle_material_frame, material_frame
from . import _rod_kernels
from .base import TWO_PI, Layout, base_rates, filament_fields, orthonormalize
from .tension import TensionSolver

__all__ = ["Rod"]


class Rod:
    """One closed, inextensible, overdamped Kirchhoff rod (one ``[[filament]]``).

    Parameters
    ----------
    physics : the scene's ``physics`` (bending A, twisting C, drag eta1, eta2)
    dt : the time step (it sets the gauge band and the slaving relaxation)
    spec : its filament table (``properties.twist``, ``shape``)
    curve : its initial centreline at equal arclength (``curve.X`` (N, 3))
    source : the scene file, for error messages

    The right-hand side at a state u (this rod's slice of the model's state) is
    :meth:`evaluate` without effects; with effects it is :meth:`head` (everything before the
    force density), :meth:`points` (the centreline and frames the effects see),
    :meth:`force_terms` (the summed force density in the rod's equations) and :meth:`tail`.
    """

    #: largest dt (A/eta1) k^4 of the twist modes that turn the gauge frame with weight C/(4A)
    GAUGE_STIFFNESS = 1.0
    #: relaxation time of the slaving coefficient B, in time steps
    SLAVING_STEPS = 8.0

    def __init__(self, physics, dt: float, spec, curve, source=None):
        ph = physics
        self.A, self.C = float(ph.bending), float(ph.twisting)
        self.eta1, self.eta2 = float(ph.drag.translational), float(ph.drag.rotational)
        n = curve.X.shape[0]
        self.grid = Grid(n)
        mat = _initial_frame(spec, curve, source)
        self.length = mat.L
        self.initial_twist, self.initial_writhe = mat.total_twist, mat.writhe
        #: the gauge frames carry ``turns`` fewer turns than the material frame, so that the
        #: spectrum of psi is centred on k = 0 (a twisted ring's psi is then constant)
        self.turns = int(np.round(mat.total_twist))
        self.gauge_band = self._gauge_band(dt, n)
        self._operators()
        self.layout = lay = Layout(psi=n, omega=n, slaving=n, chi0=1, frame=9, X0=3)
        self._ps, self._om, self._fr, self._x0 = lay["psi"], lay["omega"], lay["frame"], lay["X0"]
        self._sl = lay["slaving"]
        self._tau = self.SLAVING_STEPS * dt      # relaxation time of the slaving shift
        self._ichi, self._iw0 = lay.index("chi0"), lay["omega"].start
        self.u0 = self._pack(mat)
        self.tension = TensionSolver(self.grid, self.length)
        self.kappa_max0 = float(np.max(np.abs(mat.psi)))
        self._sigma = np.zeros(lay.size, dtype=complex)
        self._sigma[self._om] = self._sigma_omega
        #: the compiled head, force terms and tail (numba), None: the numpy code below
        self._fast = _rod_kernels.RodKernels(self) if _rod_kernels.available() else None

    # --- set-up --------------------------------------------------------------------------------
    def _gauge_band(self, dt: float, n: int) -> int:
        """Twist modes 0 < |k| <= band turn the gauge frame with weight C/(4A), higher ones with
        C/A: the band is the non-stiff range, dt (A/eta1) ((2pi/L) k)^4 <= GAUGE_STIFFNESS."""
        k = (self.GAUGE_STIFFNESS * self.eta1 / (self.A * dt)) ** 0.25 * self.length / TWO_PI
        return int(np.clip(np.floor(k), 1, n // 4))

    def _operators(self) -> None:
        g, n, ds = self.grid, self.grid.n, TWO_PI / self.length
        self._nyq = np.ones(n)
        if n % 2 == 0:
            self._nyq[n // 2] = 0.0
        self._ks = ds * g.k * self._nyq                       # wavenumbers in arclength
        ks_odd = ds * g.k_odd
        inv_ks = np.zeros(n)
        inv_ks[ks_odd != 0] = 1.0 / ks_odd[ks_odd != 0]
        wmul = np.where(np.abs(g.k) <= self.gauge_band, self.C / (4 * self.A), self.C / self.A)
        wmul[0] = 0.0
        wmul *= self._nyq
        self._inv_ks, self._wi = inv_ks, wmul * inv_ks
        # zeta = d_s^-2 of the short waves of omega (the slaving shift psi_g = psi_state + zeta B)
        high = (np.abs(g.k) > self.gauge_band) & (self._nyq > 0)
        self._m_zeta = np.where(high, -1.0 / np.where(high, self._ks, 1.0) ** 2, 0.0)
        # ifft of omega_hat * rows -> omega + i omega_s, omega_ss + i eta, zeta
        self._m_omega = np.stack([1.0 - ks_odd, -self._ks**2 + self._wi,
                                  self._m_zeta.astype(complex)])
        self._sigma_omega = -(self.C / self.eta2) * self._ks**2
        self._turn_twist = self.turns * ds                     # twist of `turns` turns
        self._k_nyq = ds * (n // 2)
        self._filter = (g.filter_symbol() * self._nyq).astype(complex)   # complex: no casts
        self._half_sigma_omega = (0.5 * self._sigma_omega).astype(complex)
        self._rev = (-np.arange(n)) % n                        # index of -k
        self._b3 = np.zeros((3, n), dtype=complex)
        self._b4 = np.zeros((4, n), dtype=complex)
        self._slaving = 1j * self.C / self.A**2          # B = (i C / A^2) f (target)
        self._iks, self._inyq = 1j * self._ks, 1j * self._nyq
        self._m_wi = -1j * self._wi
        self._sigma_wbar, self._sigma_cache = None, None
        self._p3 = np.zeros((3, n), dtype=complex)
        self._b2 = np.zeros((2, n), dtype=complex)
        self._b4c = np.zeros((4, n), dtype=complex)
        self._m_deriv = np.stack([self._iks, self._iks])      # D (row 0 set per call), d_s

    def _eta(self, omega_hat: np.ndarray) -> np.ndarray:
        """Angle eta = d_s^{-1}(omega_g - <omega>) from the gauge frame to the uniform one."""
        eta = ifft(-1j * self._wi * omega_hat).real
        return eta - eta[0]

    def _pack(self, mat) -> np.ndarray:
        psi_u, _, _ = uniform_twist_gauge(mat.psi, mat.omega, mat.L)
        psi_u = psi_u * np.exp(1j * self.turns * self.grid.alpha)
        omega_hat = fft(mat.omega.astype(complex)) * self._nyq
        u = np.zeros(self.layout.size, dtype=complex)
        phase = np.exp(1j * self._eta(omega_hat))
        ik = self._iks + (omega_hat[0].real / self.grid.n - self._turn_twist) * self._inyq
        force = 1j * self.C * mat.omega * psi_u - self.A * ifft(fft(psi_u) * ik)
        slaving = self._slaving * force / phase
        zeta = ifft(omega_hat * self._m_zeta).real
        u[self._ps] = fft(psi_u / phase - zeta * slaving) * self._nyq
        u[self._sl] = slaving
        u[self._om] = omega_hat
        u[self._fr] = mat.frame0.ravel()
        u[self._x0] = mat.X0
        return u

    # --- the split u_t = f(u) + sigma(u) u -----------------------------------------------------
    def _sigma_psi(self, wbar: float) -> np.ndarray:
        """-(Kb^3 / eta1)(A Kb - C <omega>), Kb = (2pi/L) k + frame twist (cached on <omega>)."""
        if wbar == self._sigma_wbar:
            return self._sigma_cache
        if self._fast is not None:
            sigma = self._fast.sigma_psi(wbar)
        else:
            kb = self._ks + (wbar - self._turn_twist)
            sigma = kb * kb
            sigma *= kb
            sigma *= (self.C * wbar - self.A * kb) / self.eta1
            if self.grid.n % 2 == 0:
                sigma[self.grid.n // 2] = -(self.A / self.eta1) * self._k_nyq**4
            sigma = sigma.astype(complex)
        self._sigma_cache, self._sigma_wbar = sigma, wbar
        return self._sigma_cache

    def symbol(self, u: np.ndarray) -> np.ndarray:
        """The stiff symbol on this rod's slice (a cached array, updated in place)."""
        if self._fast is not None:
            self._fast.symbol(u, self._sigma)
        else:
            self._sigma[self._ps] = self._sigma_psi(u[self._iw0].real / self.grid.n)
        return self._sigma

    def rates(self, u: np.ndarray, r: _Rates) -> np.ndarray:
        """The explicit part f = u_t - sigma u of this rod at state u, whose evaluation is r."""
        if self._fast is not None:
            return self._fast.rates(u, r)
        f = np.empty(self.layout.size, dtype=complex)
        ps, om = f[self._ps], f[self._om]
        np.multiply(self._sigma_psi(r.wbar), u[self._ps], out=ps)
        np.subtract(r.psig_t_hat, ps, out=ps)
        ps *= self._filter
        oh = r.omega_hat                     # minus the linear part on omega's real part:
        np.add(oh, oh[self._rev].conj(), out=om)
        om *= self._half_sigma_omega
        np.subtract(r.omega_t_hat, om, out=om)
        om *= self._filter
        f[self._sl] = r.slaving_t
        f[self._ichi] = -(self.C / self.eta2) * r.omega_s[0]
        f[self._fr.start:self._x0.stop] = base_rates(u[self._fr].real.reshape(3, 3), r.c[0], 0.0,
                                                     r.q[0], r.w[0])     # theta(0) = 0
        return f

    # --- the right-hand side -------------------------------------------------------------------
    def evaluate(self, u: np.ndarray, t: float | None = None, store: bool = True) -> _Rates:
        """Every field of the rod at state u and the state's time derivative, without effects."""
        return self.tail(u, t, store, self.head(u), None, None)

    def head(self, u: np.ndarray) -> tuple:
        """The fields before the force density (uniform gauge), for :meth:`tail`.

        With f = i C omega psi - A D psi: D f = i C (omega D psi + omega_s psi) - A D^2 psi,
        Re(conj(psi) f) = -A Re(conj(psi) D psi), and the tension right-hand side
        d_s Re(conj(psi) f) + Re(conj(psi) D f) = -C omega Im(conj psi D psi)
        - 2A Re(conj psi D^2 psi) - A |D psi|^2 (+ the effects' terms, added in :meth:`tail`).
        """
        if self._fast is not None:
            return self._fast.head(u)
        n, A, C = self.grid.n, self.A, self.C
        omega_hat = u[self._om]
        b4 = self._b4
        b4[0] = u[self._ps]
        np.multiply(omega_hat, self._m_omega, out=b4[1:])
        a = ifft(b4)                   # psi_state, omega + i omega_s, omega_ss + i eta, zeta
        omega, omega_s, omega_ss, zeta = a[1].real, a[1].imag, a[2].real, a[3].real
        slaving = u[self._sl]
        psi_g = zeta * slaving               # gauge frame
        psi_g += a[0]
        phase = np.exp(1j * (a[2].imag - a[2, 0].imag))
        cphase = phase.conj()
        psi = phase * psi_g                  # uniform gauge
        wbar = omega_hat[0].real / n
        ik = self._iks + (wbar - self._turn_twist) * self._inyq      # D -> i Kb
        p3 = self._p3
        p3[0] = ik
        np.multiply(ik, ik, out=p3[1])
        np.multiply(p3[1], ik, out=p3[2])
        dpsi = ifft(fft(psi) * p3)           # D psi, D^2 psi, D^3 psi
        d1 = dpsi[0]
        cpsi = psi.conj()
        kappa2 = (psi * cpsi).real.copy()
        p12 = cpsi * dpsi[:2]                # conj(psi) D psi, conj(psi) D^2 psi
        e, es = (1j * C) * omega, (1j * C) * omega_s
        b = -A * p12[0].real                                         # Re(conj(psi) f)
        rhs = p12[0].imag * omega
        rhs *= -C
        rhs -= (2.0 * A) * p12[1].real
        rhs -= A * (d1 * d1.conj()).real                            # A |D psi|^2
        return (omega_hat, omega, omega_s, omega_ss, zeta, slaving, psi_g, cphase, psi, wbar,
                ik, dpsi, d1, cpsi, kappa2, e, es, b, rhs)

    def points(self, u: np.ndarray, head: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(X (N, 3), uniform-gauge frames (N, 3, 3)) reconstructed from the state (order 4)."""
        if self._fast is not None:
            return self._fast.points(u, head)
        frame0 = u[self._fr].real.reshape(3, 3)       # orthonormal to truncation error
        return frames_and_points(self.length, head[8], head[9] - self._turn_twist, frame0,
                                 u[self._x0].real)

    def force_terms(self, force: np.ndarray | None, frames: np.ndarray, head: tuple) -> tuple:
        """The force density g (N, 3) (None: zero) in frame components, filtered, with the
        derivatives the equations need: (g_perp, g_T, D g_perp, d_s g_T)."""
        if self._fast is not None:          # compiled: one (4, N) array, None for no force
            return None if force is None else self._fast.force_terms(force, frames, head)
        if force is None:
            zero = np.zeros(self.grid.n)
            return (zero, zero, zero, zero)
        comp = np.einsum("nij,nj->in", frames, force)            # rows g.T, g.U, g.V
        b2, b4 = self._b2, self._b4c
        b2.real[0], b2.imag[0], b2.real[1] = comp[1], comp[2], comp[0]
        gh = fft(b2)                        # g_perp, g_T
        gh *= self._filter
        b4[:2] = gh
        self._m_deriv[0] = head[10]
        np.multiply(gh, self._m_deriv, out=b4[2:])
        gg = ifft(b4)
        return (gg[0], gg[1].real, gg[2], gg[3].real)

    def tail(self, u: np.ndarray, t: float | None, store: bool, head: tuple, terms, parts
             ) -> _Rates:
        """The rest of the evaluation: tension, velocities and rates, with the force terms
        (:meth:`force_terms`; None: no effects) and the effects' contributions ``parts``."""
        if self._fast is not None:
            return _Rates(*self._fast.tail(u, t, store, head, terms, parts))
        A, C, e1 = self.A, self.C, self.eta1
        (omega_hat, omega, omega_s, omega_ss, zeta, slaving, psi_g, cphase, psi, wbar, ik, dpsi,
         d1, cpsi, kappa2, e, es, b, rhs) = head
        if terms is not None:
            gperp, gt, dgperp, gt_s = terms
            rhs += (cpsi * gperp).real
            rhs -= gt_s
        lam, lam_s = self.tension.solve(kappa2, rhs, t, store)
        # eta1 q = D f + Lambda psi, eta1 D q = D^2 f + Lambda_s psi + Lambda D psi, eta1 W
        fq = e * dpsi[:2]                    # e D psi, e D^2 psi
        fq -= A * dpsi[1:]
        q, dq = fq
        q += (es + lam) * psi
        dq += ((1j * C) * omega_ss + lam_s) * psi
        dq += (2.0 * es + lam) * d1
        w = lam_s - b
        if terms is not None:
            q += gperp
            dq += dgperp
            w += gt
        fq /= e1
        w /= e1
        c = w * psi
        c += dq
        G = (cpsi * dq).imag                                          # Im(conj(psi) c)
        b3 = self._b3
        b3[0], b3[2] = c, G
        np.multiply(omega_ss, C / self.eta2, out=b3[1])
        b3[1] += G                           # omega_t
        ch, oth, gh = fft(b3)
        np.multiply(ik, ch, out=b3[0])
        np.multiply(self._m_wi, oth, out=b3[1])
        b3[1] -= self._inv_ks * gh
        np.multiply(self._m_zeta, oth, out=b3[2])
        z = ifft(b3)                   # D c, eta_t + i theta (unpinned), zeta_t
        theta = z[1].imag - z[1, 0].imag     # spin of the uniform-gauge frame
        spin = z[1].real - z[1, 0].real
        spin += theta                        # theta + eta_t
        psig_t = z[0] * cphase
        psig_t -= (1j * spin) * psi_g
        slaving_t = e * psi
        slaving_t -= A * d1
        slaving_t *= cphase
        slaving_t *= self._slaving
        slaving_t -= slaving
        slaving_t /= self._tau
        psig_t -= z[2].real * slaving
        psig_t -= zeta * slaving_t           # the state's psi_t
        return _Rates(psi, omega, omega_hat, omega_s, wbar, kappa2, q, w, c, lam, parts, theta,
                      oth, fft(psig_t), slaving_t)

    def last_rates(self, parts) -> _Rates:
        """The compiled rod's last evaluation (its buffers), with the effects' ``parts``."""
        return _Rates(*self._fast.fields(parts))

    # --- output and guards ---------------------------------------------------------------------
    def fields(self, u: np.ndarray, r: _Rates) -> tuple[dict, dict]:
        """(point arrays in the material frame, this rod's diagnostics) at state u."""
        n, length = self.grid.n, self.length
        chi, _ = self.grid.antideriv(-r.omega, scale=length / TWO_PI)
        chi0 = u[self._ichi].real
        turn = np.exp(1j * (chi + chi0 - self.turns * self.grid.alpha))   # gauge -> material
        frame0 = rotate_frame(orthonormalize(u[self._fr].real.reshape(3, 3)), -chi0)
        fil = filament_fields(self.grid, length, turn * r.psi, r.omega, frame0,
                              u[self._x0].real, turn * r.q, r.w)
        closure = fil.pop("_closure")
        fil.pop("_frame")
        ds = length / n
        elastic = 0.5 * ds * float(np.sum(self.A * r.kappa2 + self.C * r.omega**2))
        spin = (self.C / self.eta2) * r.omega_s
        dissipation = ds * float(np.sum(self.eta1 * (np.abs(r.q)**2 + r.w**2)
                                        + self.eta2 * spin**2))
        return fil, {"elastic": elastic, "dissipation": dissipation,
                     "total_twist": invariants.total_twist(r.omega, length),
                     "max_curvature": float(np.sqrt(r.kappa2.max())),
                     "max_tension": float(np.abs(r.tension).max()),
                     "closure_error": float(closure)}

    def check(self, t: float, u: np.ndarray) -> None:
        """Raise UnstableRun when the tension solve failed or the curvature exploded."""
        if self.tension.iterations >= self.tension.max_iter:
            raise UnstableRun(t, "tension", "the tension solve did not converge")
        kmax = float(np.sum(np.abs(u[self._ps]))) / self.grid.n   # bounds max |psi|
        if kmax > 1e3 * max(self.kappa_max0, 1.0):
            raise UnstableRun(t, f"curvature exploded (max kappa <= {kmax:.3g})",
                              "reduce time.dt or increase grid.points")


def _initial_frame(spec, curve, source):
    """Material frame of the initial rod: closed form for an unperturbed circle."""
    twist = spec.properties.twist
    if spec.shape == "circle" and spec.perturbation[1] == 0.0:
        return circle_material_frame(spec.params["radius"], spec.params["center"],
                                     curve.X.shape[0], twist.total, twist.profile, source)
    return material_frame(curve.X, twist.total, twist.profile, source)


#: fields of one evaluation (uniform gauge); ``contributions``: the effects' (None without)
_Rates = namedtuple("_Rates", ["psi", "omega", "omega_hat", "omega_s", "wbar", "kappa2", "q", "w",
                               "c", "tension", "contributions", "theta", "omega_t_hat",
                               "psig_t_hat", "slaving_t"])
