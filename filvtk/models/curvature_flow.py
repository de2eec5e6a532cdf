"""Motion by curvature X_t = kappa N in the kappa1-kappa2-omega-L frame (theory section 3).

State (one packed complex vector): the Fourier coefficients of psi = kappa1 + i kappa2, the
frame twist (uniform-omega gauge: one number omega_bar; lambda3 = 0 gauge: omega on the grid),
the length L, the base frame (T, U, V) at alpha = 0 and the base point X(0).

Equal-arclength tangential velocity, so s_alpha = L/2pi and d/ds = (2pi/L) d/dalpha. The stiff
term (d/ds + i omega_bar)^2 psi has the Fourier symbol -((2pi/L) k + omega_bar)^2: implicit,
one division per mode. Everything else (at most first order) is explicit:

- uniform gauge: psi_t = (d_s + i w)^2 psi + |psi|^2 psi + W (psi_s + i w psi) - i theta psi,
  theta = -(L/2pi) d_a^{-1}[G - <G>], G = Im(conj(psi) psi_s) + w |psi|^2; the state holds the
  frame's total twist m = w L / 2pi (in turns), m_t = (L/2pi) <G>, which keeps m exactly fixed
  when <G> = 0 (a circle) instead of letting w and L drift apart;
- lambda3 = 0 gauge: theta = 0 and w_t = (|psi|^2 + <|psi|^2>) w + Im(conj(psi) psi_s);
- L_t = -L <|psi|^2>; base frame and base point by theory section 2.

With effects (a background flow, ``[effects.flow]``) the curve moves with X_t = kappa N + v: the
normal velocity is q = psi + v_perp (v_perp = v.U + i v.V; the tangential part of v only slides
the points), rho = Re(conj(psi) q) = |psi|^2 + Re(conj(psi) v_perp) replaces |psi|^2 in W,
L_t and the stretching term, G gains Im(conj(psi) D v_perp) and psi_t gains D^2 v_perp
(D = d_s + i omega), as for vortex filaments (theory 6.2).  Without effects the step is the one
above, untouched.

W and theta are fixed only up to a constant (a rigid slide of the grid along the curve, a rigid
spin of the frame about T). We take both with mean zero rather than pinned to 0 at alpha = 0
(theory 2; theory 3.6): that halves max |W| and max |theta|, the coefficients of the explicit terms
W (psi_s + i w psi) and -i theta psi that limit the time step.
"""

from __future__ import annotations

import numpy as np

from .. import guards, invariants
from ..curve import curve_frame, frames_and_points, uniform_twist_gauge
from ..errors import RunEnded, UnstableRun
from ..frame import Deferred
from ..parts import Geometry, Model, checked
from ..schema import Key
from ..spectral import Grid, fft, ifft
from ..timesteppers.fused import CovariantSymbol
from . import _kernels
from .base import (
    CHECK_EVERY,
    TWO_PI,
    Layout,
    check_finite,
    equal_arclength_w,
    filament_fields,
    frame_rate,
    orthonormalize,
    point_rate,
)


class CurvatureFlow(Model):
    """kappa1-kappa2-omega-L motion by curvature of one closed curve.

    Parameters
    ----------
    scene : the scene (``time.gauge``: ``"uniform"``, omega constant in s, or ``"lambda3"``,
        no frame spin)
    curves : the initial curve at equal arclength (``curves[0].X`` (N, 3))
    effects : the built effects, each contributing a velocity (summed in their order)
    """

    name = "curvature_flow"
    summary = "motion by curvature of a closed space curve, X_t = kappa N (theory 3)"
    time_keys = {"gauge": Key("uniform", "frame gauge (formulation 'k1k2w')", "choice",
                              choices=("uniform", "lambda3"))}
    formulations = {"k1k2w": None, "ktau": "filvtk.models.baselines:KappaTau",
                    "cartesian": "filvtk.models.baselines:Cartesian"}
    contributions = "velocity"
    invariants = (guards.CLOSURE, guards.LENGTH_SHORTENS, guards.LINK_THROUGH_CROSSINGS)
    #: adaptive runs end at L < EXTINCT * L(0) (r^2 shrunk by 1e6; see ``extinct_length``)
    EXTINCT = 1e-3

    @classmethod
    def default_scheme(cls, formulation: str) -> str:
        return "rk4" if formulation == "cartesian" else "sbdf4"

    @classmethod
    def check_scheme(cls, formulation: str, scheme: str) -> str | None:
        if formulation == "cartesian" and scheme != "rk4":
            return "formulation 'cartesian' is explicit and needs scheme 'rk4'"
        if scheme == "rk4" and formulation != "cartesian":
            return "is explicit, for formulation 'cartesian' only"
        return None

    def __init__(self, scene, curves, effects=()):
        curve, gauge = curves[0], scene.time.gauge
        n = curve.X.shape[0]
        self.grid = g = Grid(n)
        self.gauge = gauge
        cf = curve_frame(curve.X)
        psi, omega = cf.psi, cf.omega
        if gauge == "uniform":
            psi, omega, _ = uniform_twist_gauge(psi, omega, cf.L)
        self.layout = lay = Layout(psi=n, omega=1 if gauge == "uniform" else n, L=1, frame=9,
                                   X0=3)
        u = np.zeros(lay.size, dtype=complex)
        u[lay["psi"]] = fft(psi)
        u[lay["omega"]] = omega * cf.L / TWO_PI if gauge == "uniform" else omega
        u[lay["L"]] = cf.L
        u[lay["frame"]] = cf.frame[0].ravel()
        u[lay["X0"]] = cf.X0
        self.u0 = u
        self.length0 = cf.L
        #: with time.dt = "auto" the steps shrink with the remaining lifetime r^2/2 and never
        #: come within two of extinction: such a run ends when L < EXTINCT * L(0)
        self.extinct_length = self.EXTINCT * cf.L if scene.adaptive else 0.0
        self.kappa_max0 = float(np.max(np.abs(psi)))
        self._iL, self._iw = lay.index("L"), lay["omega"]
        self._psi, self._frame, self._x0 = lay["psi"], lay["frame"], lay["X0"]
        self._d = np.stack([np.ones(n), 1j * g.k_odd])             # value and d/dalpha
        self._inv_ik = g._inv_ik
        self._k_odd, self._inv_k = g.k_odd, g._inv_ik.imag.copy()
        self._sigma = np.zeros(lay.size, dtype=complex)
        self._f = np.zeros(lay.size, dtype=complex)
        self._fast = None
        if gauge == "uniform" and _kernels.available():
            self._fast = _kernels.CurvatureFlowKernels(n)
            self._sigma_out = np.zeros(lay.size, dtype=complex)
        self.effects = tuple(effects)
        #: symbol() is -((2pi/L) k + 2pi m/L)^2 (uniform gauge): the stepper may fuse its solve
        self.covariant_symbol = (CovariantSymbol(self._psi.start, g.k, np.array([-1.0 + 0j]),
                                                 self._iL, self._iw.start, turns=True)
                                 if gauge == "uniform" else None)

    def initial_state(self) -> np.ndarray:
        return self.u0.copy()

    # --- the split u_t = f(u) + sigma(u) u ---------------------------------------------------
    def _omega(self, u: np.ndarray, length: float):
        """omega_bar (uniform gauge, a float) or omega on the grid (lambda3 gauge)."""
        w = u[self._iw].real
        return w[0] * TWO_PI / length if self.gauge == "uniform" else w

    def symbol(self, t: float, u: np.ndarray) -> np.ndarray:
        length = u[self._iL].real
        if self._fast is not None:          # uniform gauge, compiled: one buffer, reused
            wbar = u[self._iw.start].real * TWO_PI / length
            self._fast.symbol(self.grid.k, TWO_PI / length, wbar, self._sigma_out[self._psi])
            return self._sigma_out
        wbar = np.mean(self._omega(u, length))
        sigma = self._sigma.copy()
        sigma[self._psi] = -((TWO_PI / length) * self.grid.k + wbar) ** 2
        return sigma

    def explicit(self, t: float, u: np.ndarray) -> np.ndarray:
        if self.effects:
            return self._explicit_effects(t, u)
        if self._fast is not None:
            return self._explicit_compiled(u)
        n = self.grid.n
        length = u[self._iL].real
        ds = TWO_PI / length
        psi, pa = ifft(u[self._psi] * self._d)
        ps = ds * pa
        a2 = psi.real**2 + psi.imag**2
        im_ps = psi.real * ps.imag - psi.imag * ps.real             # Im(conj(psi) psi_s)
        f = self._f.copy()
        if self.gauge == "uniform":
            w = self._omega(u, length)
            hat = fft(a2 + 1j * (im_ps + w * a2))                   # |psi|^2 + i G
            m_a2, m_g = hat[0].real / n, hat[0].imag / n
            anti = ifft(hat * self._inv_ik) * (length / TWO_PI)     # mean zero: see below
            wt, theta = anti.real, -anti.imag
            nonlin = psi * (a2 + 1j * (w * wt - theta)) + wt * ps
            f[self._iw] = m_g * length / TWO_PI
            c0 = ps[0] + (1j * w + wt[0]) * psi[0]
            theta0 = theta[0]
        else:
            w = self._omega(u, length)
            wbar = w.mean()
            hat = fft(a2 + 1j * w)
            m_a2 = hat[0].real / n
            anti = ifft(hat * self._inv_ik)
            wt = anti.real * (length / TWO_PI)
            w_s = ds * ifft(hat * (1j * self.grid.k_odd)).imag     # d/ds of the omega part
            nonlin = (2j * (w - wbar) * ps + psi * (1j * w_s - (w**2 - wbar**2) + a2
                                                    + 1j * w * wt) + wt * ps)
            f[self._iw] = (a2 + m_a2) * w + im_ps
            c0 = ps[0] + (1j * w[0] + wt[0]) * psi[0]
            theta0 = 0.0
        f[self._psi] = fft(nonlin)
        f[self._iL] = -length * m_a2
        frame = u[self._frame].real.reshape(3, 3)
        f[self._frame] = frame_rate(frame, c0, theta0).ravel()
        f[self._x0] = point_rate(frame, psi[0], wt[0])
        return f

    def _explicit_compiled(self, u: np.ndarray) -> np.ndarray:
        """explicit() of the uniform gauge with its pointwise terms compiled (same formulas;
        the inverse transforms unscaled, their 1/n in the kernels)."""
        k, n = self._fast, self.grid.n
        scale = u[self._iL].real / TWO_PI
        w = u[self._iw.start].real / scale
        k.spectra(u[self._psi], self._k_odd, k.both_in)
        k.sources(k.both(), 1.0 / n, 1.0 / scale, w, k.psi, k.ps, k.a2, k.fft_in)
        hat = k.fft()                                     # of |psi|^2 + i G
        k.antiderivative(hat, self._inv_k, k.ifft_in)
        anti = k.ifft()                                   # mean zero: n (W - i theta) / scale
        f = self._f.copy()
        k.rates(u, hat, anti, k.ps, k.a2, k.psi, scale, scale / n, w, self._iL,
                self._frame.start, f, k.fft_in)
        f[self._psi] = k.fft()                            # of the nonlinear term
        return f

    # --- with effects: X_t = kappa N + v ------------------------------------------------------
    def _normal_velocity(self, t, length: float, psi: np.ndarray, omega, frame0: np.ndarray,
                         x0: np.ndarray) -> np.ndarray:
        """v_perp = v.U + i v.V (N,) of the effects' summed velocity v on the curve rebuilt
        from the state (order 6)."""
        X, frames = frames_and_points(length, psi, omega, orthonormalize(frame0), x0, order=6)
        geometry = Geometry(X[None], frames[None, :, 0], np.array([length]))
        v = None
        for part in checked(self, [e.contribute(t, geometry) for e in self.effects],
                            geometry.X.shape):
            if part.value is not None:
                v = part.value[0] if v is None else v + part.value[0]
        if v is None:
            return np.zeros(self.grid.n, dtype=complex)
        return np.einsum("nc,nc->n", v, frames[:, 1]) + 1j * np.einsum("nc,nc->n", v,
                                                                        frames[:, 2])

    def _kinematics(self, t, u: np.ndarray) -> tuple:
        """(psi, psi_s, v_perp, D v_perp, rho, G) at state u with the effects' velocity."""
        length = u[self._iL].real
        ds = TWO_PI / length
        psi, pa = ifft(u[self._psi] * self._d)
        ps = ds * pa
        w = self._omega(u, length)
        vp = self._normal_velocity(t, length, psi, w, u[self._frame].real.reshape(3, 3),
                                   u[self._x0].real)
        dv = ifft(fft(vp) * (1j * ds * self.grid.k_odd)) + 1j * w * vp      # D v_perp
        a2 = psi.real**2 + psi.imag**2
        cpsi = psi.conj()
        rho = a2 + (cpsi * vp).real
        g = (cpsi * ps).imag + w * a2 + (cpsi * dv).imag                    # Im(conj(psi) c)
        return psi, ps, vp, dv, rho, g

    def _explicit_effects(self, t: float, u: np.ndarray) -> np.ndarray:
        """The explicit part with the effects' velocity (module docstring)."""
        n = self.grid.n
        length = u[self._iL].real
        ds = TWO_PI / length
        psi, ps, vp, dv, rho, g = self._kinematics(t, u)
        w = self._omega(u, length)
        f = self._f.copy()
        if self.gauge == "uniform":
            hat = fft(rho + 1j * g)
            m_rho, m_g = hat[0].real / n, hat[0].imag / n
            anti = ifft(hat * self._inv_ik) * (length / TWO_PI)
            wt, theta = anti.real, -anti.imag
            nonlin = psi * (rho + 1j * (w * wt - theta)) + wt * ps
            fpsi = fft(nonlin) - (ds * self.grid.k + w) ** 2 * fft(vp)       # + D^2 v_perp
            f[self._iw] = m_g * length / TWO_PI
            theta0 = theta[0]
        else:
            wbar = w.mean()
            hat = fft(rho + 1j * w)
            m_rho = hat[0].real / n
            wt = ifft(hat * self._inv_ik).real * (length / TWO_PI)
            w_s = ds * ifft(hat * (1j * self.grid.k_odd)).imag
            d2v = ifft(fft(dv) * (1j * ds * self.grid.k_odd)) + 1j * w * dv
            nonlin = (2j * (w - wbar) * ps + psi * (1j * w_s - (w**2 - wbar**2) + rho
                                                    + 1j * w * wt) + wt * ps + d2v)
            fpsi = fft(nonlin)
            f[self._iw] = m_rho * w + g
            theta0 = 0.0
        w0 = w if self.gauge == "uniform" else w[0]
        c0 = ps[0] + (1j * w0 + wt[0]) * psi[0] + dv[0]
        f[self._psi] = fpsi
        f[self._iL] = -length * m_rho
        frame = u[self._frame].real.reshape(3, 3)
        f[self._frame] = frame_rate(frame, c0, theta0).ravel()
        f[self._x0] = point_rate(frame, psi[0] + vp[0], wt[0])
        return f

    # --- output and guards ---------------------------------------------------------------------
    def unpack(self, u: np.ndarray):
        """(L, psi on the grid, omega (scalar or grid), base frame, base point)."""
        length = u[self._iL].real
        omega = self._omega(u, length)
        return (length, ifft(u[self._psi]), omega, u[self._frame].real.reshape(3, 3),
                u[self._x0].real)

    def fields(self, t: float, u: np.ndarray):
        """Point arrays, closedness and diagnostics of the frame at time t."""
        length, psi, omega, frame0, x0 = self.unpack(u)
        q = psi
        if self.effects:
            _, _, vp, _, rho, _ = self._kinematics(t, u)
            q = psi + vp
        else:
            rho = np.abs(psi) ** 2
        wt = equal_arclength_w(self.grid, rho, length)
        wt -= wt.mean()                                  # mean zero, as in explicit()
        fil = filament_fields(self.grid, length, psi, omega, frame0, x0, q, wt)
        tw = invariants.total_twist(np.broadcast_to(omega, psi.shape), length)
        geometry = Deferred(("writhe", "link"), _writhe_and_link, fil["X"], tw)
        diag = {"length": [float(length)], "total_twist": tw, "writhe": geometry,
                "link": geometry,
                "min_curvature": float(np.abs(self.grid.refine(psi, 16 * self.grid.n)).min()),
                "max_curvature": float(fil["curvature"].max()),
                "closure_error": float(fil.pop("_closure"))}
        fil.pop("_frame")
        return [fil], (True,), diag

    def check_interval(self, u: np.ndarray, dt: float) -> int:
        """Steps until the next check: every step within ~10 steps of extinction."""
        radius2 = (u[self._iL].real / TWO_PI) ** 2
        return 1 if radius2 < 2.0 * (CHECK_EVERY + 2) * dt else CHECK_EVERY

    def check(self, t: float, u: np.ndarray, dt: float) -> None:
        """Stop cleanly at extinction; raise UnstableRun when the solution blew up."""
        check_finite(t, u, self.layout)
        length = u[self._iL].real
        if length <= 0.0:
            raise UnstableRun(t, f"length L = {length:.3g} <= 0", "reduce time.dt")
        radius = length / TWO_PI
        if radius**2 < 4.0 * dt:          # kappa^2 dt > 1/4: two steps from extinction
            raise RunEnded(t, f"the curve has shrunk to a point (L = {length:.3g}); "
                              f"extinction at t ~ {t + radius**2 / 2:.4g}", state_valid=False)
        if length < self.extinct_length:
            raise RunEnded(t, f"the curve has shrunk to a point (L = {length:.3g} < "
                              f"{self.EXTINCT:g} L(0)); extinction at t ~ {t + radius**2 / 2:.6g}")
        limit, coef = 1e3 * max(self.kappa_max0, 1.0 / radius), u[self._psi]
        kmax = float(np.abs(coef).sum()) / self.grid.n       # >= max |psi|: cheaper first
        if kmax > limit:
            kmax = float(np.max(np.abs(ifft(coef))))
        if kmax > limit:
            raise UnstableRun(t, f"curvature exploded (max kappa ~ {kmax:.3g})",
                              "reduce time.dt or increase grid.points")
        if self.gauge == "lambda3":       # explicit: -(omega^2 - wbar^2) psi, 2i (omega - wbar)..
            w = u[self._iw].real
            wmax = float(np.max(np.abs(w**2 - w.mean() ** 2)))
            if wmax * dt > 0.12:
                raise UnstableRun(t, f"frame twist omega grew to {np.max(np.abs(w)):.3g} "
                                     f"(lambda3 = 0 gauge: dt |omega^2 - mean^2| = "
                                     f"{wmax * dt:.2g})",
                                  "the explicit twist terms need dt omega^2 < ~0.1; reduce "
                                  "time.dt or use time.gauge = 'uniform'")


def _writhe_and_link(X: np.ndarray, twist: float) -> dict:
    """The curve's writhe (O(N^2)) and Lk = Tw + Wr: computed when the frame is resolved
    (:class:`filvtk.frame.Deferred`), e.g. by the background writer of :func:`filvtk.run`."""
    wr = float(invariants.writhe(X))
    return {"writhe": wr, "link": float(twist + wr)}
