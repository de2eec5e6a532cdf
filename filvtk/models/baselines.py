"""The two formulations the kappa1-kappa2-omega-L method beats (theory 3.3 and 3.4).

- :class:`KappaTau`: the Frenet kappa-tau-L formulation, equal arclength, kappa_ss and tau_ss
  implicit. Singular where kappa -> 0 (tau and 2 kappa_s / kappa undefined): it stops there.
- :class:`Cartesian`: X_t = s_a^{-1} d_a (X_a / s_a) in x, y, z, pseudo-spectral, no tangential
  velocity, explicit RK4. Grid points cluster; it stops when the resolution is lost.
"""

from __future__ import annotations

import numpy as np

from .. import guards, invariants
from ..curve import curve_frame, frenet_from_psi
from ..errors import SceneError, UnstableRun
from ..spectral import Grid, fft, ifft, irfft, rfft
from .base import TWO_PI, Layout, check_finite, equal_arclength_w, frame_rate, point_rate


class KappaTau:
    """Motion by curvature in the Frenet (kappa, tau, L) variables, equal-arclength frame.

    kappa_t = kappa_ss - tau^2 kappa + kappa^3 + W kappa_s,
    tau_t = tau_ss + 2 (tau kappa_s / kappa)_s + 2 kappa^2 tau + W tau_s,  L_t = -L <kappa^2>.
    """

    name = "curvature_flow/ktau"
    invariants = (guards.CLOSURE, guards.LENGTH_SHORTENS)

    def __init__(self, scene, curves, effects=()):
        n = curves[0].X.shape[0]
        self.grid = g = Grid(n)
        cf = curve_frame(curves[0].X)
        with np.errstate(all="ignore"):
            kappa, tau = frenet_from_psi(cf.psi, cf.omega, cf.L)
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(kappa))):
            raise SceneError("the Frenet frame is undefined on the initial curve (its "
                             "curvature vanishes somewhere, e.g. at an inflection): use "
                             "time.formulation = 'k1k2w'", scene.path, "time.formulation",
                             "ktau")
        t0 = cf.frame[0, 0]
        n0 = (cf.psi[0].real * cf.frame[0, 1] + cf.psi[0].imag * cf.frame[0, 2]) / kappa[0]
        self.layout = lay = Layout(kappa=n, tau=n, L=1, frame=9, X0=3)
        u = np.zeros(lay.size, dtype=complex)
        u[lay["kappa"]] = fft(kappa)
        u[lay["tau"]] = fft(tau)
        u[lay["L"]] = cf.L
        u[lay["frame"]] = np.array([t0, n0, np.cross(t0, n0)]).ravel()
        u[lay["X0"]] = cf.X0
        self.u0 = u
        self.tau_max0 = float(np.max(np.abs(tau))) + 1.0
        self._kmin = (0.0, float(kappa.min()))
        self._iL = lay.index("L")
        self._kt = slice(0, 2 * n)
        self._d = np.stack([np.ones(n), 1j * g.k_odd])
        self._zero = np.zeros(lay.size, dtype=complex)

    def initial_state(self) -> np.ndarray:
        return self.u0.copy()

    def symbol(self, t, u):
        ds = TWO_PI / u[self._iL].real
        sigma = self._zero.copy()
        k2 = -(ds * self.grid.k) ** 2
        sigma[self._kt] = np.concatenate([k2, k2])
        return sigma

    def explicit(self, t, u):
        g, n = self.grid, self.grid.n
        length = u[self._iL].real
        ds = TWO_PI / length
        hat = u[self._kt].reshape(2, n)
        vals = ifft(hat[:, None, :] * self._d).real                  # (2 fields, value/deriv, n)
        kappa, k_s = vals[0, 0], ds * vals[0, 1]
        tau, t_s = vals[1, 0], ds * vals[1, 1]
        k2 = kappa**2
        wt = equal_arclength_w(g, k2, length)
        h_s = g.deriv(tau * k_s / kappa, scale=ds)
        f = self._zero.copy()
        f[self._kt] = fft(np.stack([-tau**2 * kappa + kappa**3 + wt * k_s,
                                    2 * h_s + 2 * k2 * tau + wt * t_s])).ravel()
        f[self._iL] = -length * k2.mean()
        frame = u[self._kt.stop + 1:self._kt.stop + 10].real.reshape(3, 3)
        c0 = k_s[0] + 1j * tau[0] * kappa[0]
        theta0 = (tau[0] * k_s[0] + t_s[0] * kappa[0] + tau[0] * k_s[0]) / kappa[0]
        f[self._kt.stop + 1:self._kt.stop + 10] = frame_rate(frame, c0, theta0).ravel()
        f[-3:] = point_rate(frame, complex(kappa[0]), 0.0)
        return f

    def unpack(self, u):
        n = self.grid.n
        kappa, tau = ifft(u[self._kt].reshape(2, n)).real
        return (u[self._iL].real, kappa, tau, u[self._kt.stop + 1:self._kt.stop + 10].real
                .reshape(3, 3), u[-3:].real)

    def fields(self, t, u):
        from .base import filament_fields

        length, kappa, tau, frame0, x0 = self.unpack(u)
        wt = equal_arclength_w(self.grid, kappa**2, length)
        fil = filament_fields(self.grid, length, kappa.astype(complex), tau, frame0, x0,
                              kappa.astype(complex), wt)
        fil.pop("_frame")
        diag = {"length": [float(length)], "min_curvature": float(kappa.min()),
                "max_curvature": float(kappa.max()), "closure_error": float(fil.pop("_closure"))}
        return [fil], (True,), diag

    def check(self, t, u, dt):
        """The Frenet variables are singular where kappa -> 0: name that, not just the NaN."""
        _, kappa, tau, _, _ = self.unpack(u)
        hint = ("the Frenet kappa-tau formulation is singular where kappa = 0 (tau and "
                "2 kappa_s/kappa undefined); use time.formulation = 'k1k2w'")
        if not (np.isfinite(kappa).all() and np.isfinite(tau).all()):
            raise UnstableRun(t, f"curvature/torsion became non-finite as kappa -> 0 (min kappa "
                                 f"= {self._kmin[1]:.3g} at t = {self._kmin[0]:.6g})", hint)
        check_finite(t, u, self.layout)
        i = int(np.argmin(kappa))
        self._kmin = (t, float(kappa[i]))
        if kappa[i] <= 0.0:
            raise UnstableRun(t, f"curvature kappa reached 0 (min kappa = {kappa[i]:.3g} at "
                                 f"alpha = {self.grid.alpha[i]:.3f})", hint)
        tmax = float(np.max(np.abs(tau)))
        if tmax > 1e3 * self.tau_max0:
            raise UnstableRun(t, f"torsion tau exploded (max |tau| = {tmax:.3g}) as kappa -> "
                                 f"{kappa[i]:.3g}", hint)


class Cartesian:
    """Explicit pseudo-spectral x, y, z motion by curvature, original parametrization (RK4)."""

    name = "curvature_flow/cartesian"
    invariants = (guards.LENGTH_SHORTENS,)

    #: the resolution guard: largest spectral tail (top third of the modes, relative to the
    #: largest) the run accepts
    tail_limit = 1e-4

    def __init__(self, scene, curves, effects=()):
        curve = curves[0]
        n = curve.X.shape[0]
        self.grid = Grid(n)
        self.u0 = curve.X.T.ravel().astype(complex)
        self.layout = Layout(x=n, y=n, z=n)
        self._ik = 1j * self.grid.kr_odd
        self._zero = np.zeros(3 * n, dtype=complex)

    def initial_state(self):
        return self.u0.copy()

    def symbol(self, t, u):
        return self._zero

    def _rate(self, x):
        n = self.grid.n
        xa = irfft(rfft(x) * self._ik, n)
        sa = np.sqrt((xa**2).sum(axis=0))
        return irfft(rfft(xa / sa) * self._ik, n) / sa, xa, sa

    def explicit(self, t, u):
        n = self.grid.n
        return self._rate(u.real.reshape(3, n))[0].ravel().astype(complex)

    def fields(self, t, u):
        n = self.grid.n
        x = u.real.reshape(3, n)
        vel, xa, sa = self._rate(x)
        kappa = np.sqrt((vel**2).sum(axis=0))
        tangent = (xa / sa).T
        arc, mean = self.grid.antideriv(sa)
        length = float(TWO_PI * mean)
        fil = {"X": x.T.copy(), "curvature": kappa, "kappa1": kappa, "kappa2": np.zeros(n),
               "twist": np.zeros(n), "arclength": arc + mean * self.grid.alpha,
               "tangent": tangent, "velocity": vel.T.copy()}
        diag = {"length": [length], "min_curvature": float(kappa.min()),
                "max_curvature": float(kappa.max()),
                "writhe": float(invariants.writhe(fil["X"])),
                "min_speed": float(sa.min() / mean)}
        return [fil], (True,), diag

    def check(self, t, u, dt):
        check_finite(t, u, self.layout)
        n = self.grid.n
        x = u.real.reshape(3, n)
        hat = np.abs(rfft(x))
        tail = float(hat[:, n // 3:].max() / hat[:, 1:].max())
        if tail > self.tail_limit:
            sa = np.sqrt((irfft(rfft(x) * self._ik, n) ** 2).sum(axis=0))
            raise UnstableRun(t, f"resolution lost (spectral tail {tail:.2g} > "
                                 f"{self.tail_limit:g})",
                              f"grid points clustered: s_alpha from {sa.min():.3g} to "
                              f"{sa.max():.3g}; the explicit x-y-z method needs more points or "
                              "time.formulation = 'k1k2w'")
