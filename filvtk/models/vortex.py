"""Vortex filaments in the kappa1-kappa2-omega-L frame (theory 6).

Each filament j (closed, or z-periodic with X(alpha + 2 pi) = X(alpha) + P z) moves with

    X_t = Gamma_loc,j kappa B + v_j,        kappa B = T x T_s = kappa1 V - kappa2 U,

where the local term is taken implicitly and v_j (the interaction, :mod:`filvtk.effects`) is
explicit: ``effects.interaction = "none"`` gives pure LIA (Gamma_loc = Gamma, v = 0), ``"kmd"``
LIA plus the same-alpha 2-D interaction of theory 6.2, ``"biot_savart"`` the full desingularized
Biot-Savart law split as in theory 6.4 (Gamma_loc = (Gamma/4pi) ln(l_c/delta)).

Frame equations (theory 2).  Normal velocity q = u1 + i u2 = i Gamma_loc psi + v_perp with
v_perp = v.U + i v.V (the tangential part of v only re-parametrizes the curve and is dropped);
equal-arclength tangential velocity W, W(0) = 0, so s_alpha = L/2pi and d/ds = (2pi/L) d/dalpha:

    rho = Re(conj(psi) v_perp),  W = (L/2pi) d_a^{-1}[rho - <rho>],  L_t = -L <rho>,
    lambda = L_t / L,  c = q_s + i w q + W psi.

Uniform-omega gauge (omega = w(t) constant in s): the frame spin theta about T is chosen to keep
omega uniform,

    G = Im(conj(psi) c) = Im(conj(psi)(q_s + i w q)),  theta = -(L/2pi) d_a^{-1}[G - <G>],
    w_t = <rho> w + <G>,

and then psi_t = (d_s + i w) c - lambda psi - i theta psi, i.e.

    psi_t = i Gamma_loc (d_s + i w)^2 psi                                 [implicit]
          + (d_s + i w)^2 v_perp + rho psi + W (psi_s + i w psi) - i theta psi   [explicit]

The implicit symbol i Gamma_loc (-((2pi/L) k + w)^2) is exactly Fourier-diagonal (covariant
form) and purely imaginary: dispersive, which is why the default scheme is CNLF (2.110) and
SBDF3/SBDF4 warn (theory 6.3).  With v = 0: W = 0, theta = -(Gamma/2)(|psi|^2 - |psi(0)|^2)
(the Hasimoto gauge, theory 6.1) and L, w are constant.

Interacting filaments can collapse (the kmd pair does near t = 0.78): :meth:`check` ends the
run cleanly (RunEnded) when their separation falls below RESOLVED_SEPARATION grid spacings, or
when, at its current rate of approach, it would within CHECK_HORIZON steps reach the point
where the explicit interaction's strain exceeds 1/dt.

State (one packed complex vector): Fourier coefficients of psi of all filaments (one (nf, N)
block, so every transform is one batched FFT), w (nf), L (nf), base frames (nf x 9) and base
points (nf x 3).  The base frame obeys T_t = a U + b V, U_t = -a T, V_t = -b T with
a + i b = c(0) (theta(0) = 0) and the base point X_t(0) = q(0) (W(0) = 0).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .. import guards
from ..curve import (
    curve_frame,
    many_frames_work,
    reconstruct,
    reconstruct_many,
    uniform_twist_gauge,
)
from ..errors import RunEnded, UnstableRun
from ..parts import Geometry, Model, checked
from ..schema import Key, positive
from ..spectral import Grid, fft, ifft
from ..timesteppers import get_scheme, imaginary_axis_unstable_band
from ..timesteppers.fused import CovariantSymbol
from . import _closest, _kernels
from .base import (
    TWO_PI,
    Layout,
    check_finite,
    filament_fields,
    frame_rate,
    orthonormalize,
    point_rate,
)

__all__ = ["VortexFilaments", "DispersiveSchemeWarning", "RESOLVED_SEPARATION", "CHECK_HORIZON"]

#: the run ends when two filaments come closer than this many grid spacings, ...
RESOLVED_SEPARATION = 3.0
#: ... or when, extrapolating the separation's current rate of approach over this many steps
#: (the stepping between two checks), the interaction strain s |Gamma| / d^2 would exceed 1/dt
#: (the explicit, leapfrog limit)
CHECK_HORIZON = 8


def _nearest(xa: np.ndarray, xb: np.ndarray, shifts: list) -> tuple[float, int, int, int]:
    """(d, i, j, m): the closest pair |xa[i] - (xb[j] + shifts[m])| = d; with numba by blocks
    (:mod:`~filvtk.models._closest`, the same pair), else by a k-d tree."""
    closest = _closest.CLOSEST.get()
    if closest is not None:
        d, i, j, m = closest(np.ascontiguousarray(xa, dtype=float),
                             np.ascontiguousarray(xb, dtype=float), np.array(shifts),
                             _closest.COARSE, _closest.FINE)
        return float(d), int(i), int(j), int(m)
    from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.5 s

    dist, idx = cKDTree(np.concatenate([xb + sh for sh in shifts])).query(xa, k=1)
    i = int(np.argmin(dist))
    return float(dist[i]), i, int(idx[i] % len(xb)), int(idx[i] // len(xb))


class DispersiveSchemeWarning(UserWarning):
    """The chosen scheme is unstable on part of the imaginary axis (theory 6.3)."""


def warn_if_dispersive_unstable(scheme: str) -> None:
    """Warn (one line) when ``scheme`` amplifies purely dispersive modes (SBDF3, SBDF4)."""
    band = imaginary_axis_unstable_band(get_scheme(scheme))
    if band is None or not np.isfinite(band[1]):
        return
    warnings.warn(f"time.scheme = {scheme!r} is unstable for the dispersive vortex term: its "
                  f"implicit part amplifies modes with 0 < dt |sigma| < {band[1]:.3g} on the "
                  f"imaginary axis (theory 6.3), so it needs a small dt; use 'cnlf' (default) or "
                  f"'sbdf2'", DispersiveSchemeWarning, stacklevel=2)


@dataclass
class _Kinematics:
    """One evaluation of the right-hand side (grid values, arrays (nf, N))."""

    psi: np.ndarray
    psi_s: np.ndarray
    q: np.ndarray          # normal velocity u1 + i u2
    w_tan: np.ndarray      # tangential velocity W
    c: np.ndarray          # q_s + i w q + W psi
    theta: np.ndarray
    rho: np.ndarray        # Re(conj(psi) v_perp)
    g: np.ndarray          # Im(conj(psi) c)
    vhat: np.ndarray | None   # Fourier coefficients of v_perp (None without interaction)
    X: np.ndarray | None   # reconstructed curves (nf, N, 3) (None without interaction)
    frames: np.ndarray | None  # and their frames (nf, N, 3, 3)


class VortexFilaments(Model):
    """Vortex filaments: LIA self-induction (implicit) plus the velocities of the effects.

    Parameters
    ----------
    scene : the scene (``filament[i].circulation``, ``time.scheme``)
    curves : the initial curves at equal arclength (:func:`filvtk.shapes.initial_curve`), all
        with the same number of points
    effects : the built effects, each contributing a velocity (summed in their order); an
        interaction (``effects.interaction``) has ``local_circulation``, the coefficient of
        kappa B the model takes implicitly instead of Gamma, and ``pair_strain``
    """

    name = "vortex"
    summary = "vortex filaments: local induction (LIA) plus interactions (theory 6)"
    physics = {"core_size": positive(0.05, "vortex core size delta (biot_savart: at least 1e-30 "
                                         "of the filament's length)")}
    filament_keys = {"circulation": Key(1.0, "circulation Gamma")}
    filaments = (1, None)
    periodic = True
    formulations = {"k1k2w": None}
    contributions = "velocity"
    invariants = (guards.CLOSURE,)

    @classmethod
    def default_scheme(cls, formulation: str) -> str:
        return "cnlf"

    def __init__(self, scene, curves, effects=()):
        warn_if_dispersive_unstable(scene.scheme)
        self.nf = nf = len(curves)
        self.n = n = curves[0].X.shape[0]
        self.grid = g = Grid(n)
        self.closed = tuple(bool(c.closed) for c in curves)
        self.shifts = [None if c.closed else np.asarray(c.shift, dtype=float) for c in curves]
        self.circulation = np.array([f.properties.circulation for f in scene.filaments],
                                    dtype=float)
        self.effects = tuple(effects)
        #: the effect that replaces LIA's coefficient (an interaction), if any
        self.interaction = next((e for e in self.effects if hasattr(e, "local_circulation")),
                                None)
        self.local_circulation = (self.circulation if self.interaction is None
                                  else np.asarray(self.interaction.local_circulation))
        self.layout = lay = Layout(psi=nf * n, omega=nf, L=nf, frame=9 * nf, X0=3 * nf)
        self.u0 = self._pack_initial(curves)
        self._psi, self._om, self._L = lay["psi"], lay["omega"], lay["L"]
        self._frame, self._x0 = lay["frame"], lay["X0"]
        self._d = np.stack([np.ones(n), 1j * g.k_odd])              # value and d/dalpha
        self._inv_k = g._inv_ik.imag.copy()
        self._sigma = np.zeros(lay.size, dtype=complex)
        self._f = np.zeros(lay.size, dtype=complex)
        self._last: tuple | None = None
        self._separation: tuple | None = None      # (kinematics, minimum separation) of check
        self._fast = None
        self._frames_work = None
        if self.effects and _kernels.available():
            self._fast = _kernels.VortexKernels(nf, n)
            self._frames_work = many_frames_work(nf, n)
        #: symbol() in the covariant form: the stepper may fuse its solve
        self.covariant_symbol = CovariantSymbol(self._psi.start, g.k,
                                                -1j * self.local_circulation, self._L.start,
                                                self._om.start)
        self._d0 = self.min_separation([c.X for c in curves]) if nf > 1 else np.inf

    def _pack_initial(self, curves) -> np.ndarray:
        lay = self.layout
        u = np.zeros(lay.size, dtype=complex)
        psi = u[lay["psi"]].reshape(self.nf, self.n)
        for j, (c, shift) in enumerate(zip(curves, self.shifts, strict=True)):
            cf = curve_frame(c.X, shift=shift)
            psi_j, wbar, _ = uniform_twist_gauge(cf.psi, cf.omega, cf.L)   # chi(0) = 0
            psi[j] = fft(psi_j)
            u[lay["omega"].start + j] = wbar
            u[lay["L"].start + j] = cf.L
            u[lay["frame"].start + 9 * j:lay["frame"].start + 9 * (j + 1)] = cf.frame[0].ravel()
            u[lay["X0"].start + 3 * j:lay["X0"].start + 3 * (j + 1)] = cf.X0
        return u

    def initial_state(self) -> np.ndarray:
        return self.u0.copy()

    # --- unpacking -----------------------------------------------------------------------------
    def unpack(self, u: np.ndarray):
        """(L (nf,), psi Fourier coefficients (nf, N), w (nf,), base frames (nf, 3, 3),
        base points (nf, 3))."""
        return (u[self._L].real, u[self._psi].reshape(self.nf, self.n), u[self._om].real,
                u[self._frame].real.reshape(self.nf, 3, 3), u[self._x0].real.reshape(self.nf, 3))

    def curves(self, u: np.ndarray, psi: np.ndarray | None = None):
        """Reconstructions (X, frames) of every filament from the state."""
        length, phat, w, frames, x0 = self.unpack(u)
        psi = ifft(phat) if psi is None else psi
        return [reconstruct(length[j], psi[j], w[j], orthonormalize(frames[j]), x0[j],
                            shift=self.shifts[j]) for j in range(self.nf)]

    def _geometry(self, u: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X (nf, N, 3) and frames (nf, N, 3, 3) of every filament (as :meth:`curves`)."""
        length, _, w, frames, x0 = self.unpack(u)
        orthonormal = _kernels.ORTHONORMAL.get()
        if orthonormal is None:
            base = np.stack([orthonormalize(fr) for fr in frames])
        else:
            base = np.empty((self.nf, 3, 3))
            orthonormal(u[self._frame].reshape(self.nf, 9), base)
        return reconstruct_many(length, psi, w, base, x0, self.shifts, work=self._frames_work,
                                spectrum=u[self._psi].reshape(self.nf, self.n))

    # --- the split u_t = f(u) + sigma(u) u ---------------------------------------------------
    def symbol(self, t: float, u: np.ndarray) -> np.ndarray:
        """i Gamma_loc (-((2pi/L) k + w)^2) on each filament's psi block, 0 elsewhere."""
        scale = TWO_PI / u[self._L].real
        w = u[self._om].real
        sigma = self._sigma.copy()
        sigma[self._psi] = ((-1j * self.local_circulation)[:, None]
                            * (scale[:, None] * self.grid.k + w[:, None]) ** 2).ravel()
        return sigma

    def kinematics(self, u: np.ndarray) -> _Kinematics:
        """Normal and tangential velocity, c, theta and the interaction at state u."""
        if self._fast is not None:
            return self._kinematics_compiled(u)
        length, phat, w, _, _ = self.unpack(u)
        scale = (TWO_PI / length)[:, None]
        wc = w[:, None]
        both = ifft(phat[None] * self._d[:, None, :])
        psi, psi_s = both[0], scale * both[1]
        gamma = 1j * self.local_circulation[:, None]
        cq = gamma * (psi_s + 1j * wc * psi)                       # (d_s + i w)(i Gamma psi)
        q = gamma * psi
        vhat = X = frames = None
        if self.effects:
            X, frames = self._geometry(u, psi)
            vp = self._normal_interaction(X, frames, psi, length)
            q = q + vp
            vhat = fft(vp)
            cq = cq + ifft(vhat * (1j * (scale * self.grid.k_odd + wc)))
            rho = psi.real * vp.real + psi.imag * vp.imag
        else:
            rho = np.zeros(psi.shape)
        g = psi.real * cq.imag - psi.imag * cq.real                 # Im(conj(psi) c)
        hat = fft(rho + 1j * g)
        anti = ifft(hat * self.grid._inv_ik) * (length / TWO_PI)[:, None]
        anti -= anti[:, :1]
        w_tan, theta = anti.real, -anti.imag
        kin = _Kinematics(psi, psi_s, q, w_tan, cq + w_tan * psi, theta, rho, g, vhat, X, frames)
        self._last = (u.copy(), kin)                    # check() reuses it for the same state
        return kin

    def _kinematics_compiled(self, u: np.ndarray, fpsi: np.ndarray | None = None
                             ) -> _Kinematics:
        """kinematics() with an interaction, its pointwise terms compiled (same formulas); the
        explicit rate's spectrum ``kin.fpsi`` (into ``fpsi`` (nf, N) when given) and the grid
        sums of rho and G come with it."""
        k = self._fast
        length, _, w, _, _ = self.unpack(u)
        scale = TWO_PI / length
        k.spectra(u[self._psi], self.grid.k_odd, k.both_in.reshape(2, -1))
        both = k.both()                                   # unscaled: n (psi, psi_alpha)
        inv_n = 1.0 / self.n
        psi = both[0] * inv_n
        X, frames = self._geometry(u, psi)
        vp = self._normal_interaction(X, frames, psi, length, out=k.fft_in)
        vhat = k.fft().copy()
        k.derivative(vhat, scale, self.grid.k_odd, w, inv_n, k.ifft_in)
        dv = k.ifft()                                             # (d_s + i w) v_perp
        shape = psi.shape
        psi_s, q, cq, c = (np.empty(shape, dtype=complex) for _ in range(4))
        rho, g_field, w_tan, theta = np.empty(shape), k.fft_in, np.empty(shape), np.empty(shape)
        k.terms(both, inv_n, dv, vp, scale, w, self.local_circulation, psi_s, q, cq, rho, k.sums,
                g_field)
        k.antiderivative(k.fft().reshape(-1), self._inv_k, k.ifft_in.reshape(-1))  # rho + i G
        anti = k.ifft()                                           # unscaled
        k.rates(anti, psi, psi_s, cq, rho, length / (TWO_PI * self.n), w, c, w_tan, theta,
                k.fft_in)
        fpsi = np.empty(shape, dtype=complex) if fpsi is None else fpsi
        k.dispersion(k.fft(), vhat, scale, self.grid.k, w, fpsi)
        kin = _Kinematics(psi, psi_s, q, w_tan, c, theta, rho, None, vhat, X, frames)
        kin.fpsi, kin.sums = fpsi, k.sums / self.n
        self._last = (u.copy(), kin)
        return kin

    def _kinematics_of(self, u: np.ndarray) -> _Kinematics:
        """The kinematics of state u: the last evaluation's when it was of the same state."""
        last = self._last
        return last[1] if last is not None and np.array_equal(last[0], u) else self.kinematics(u)

    def _normal_interaction(self, X, frames, psi, length, out=None) -> np.ndarray:
        """v_perp = v.U + i v.V of the effects' explicit velocity v (summed), (nf, N) (with
        numba into ``out`` when given)."""
        T, U, V = frames[:, :, 0], frames[:, :, 1], frames[:, :, 2]
        binormal = _kernels.BINORMAL.get()
        if binormal is None:
            kappa_b = psi.real[..., None] * V - psi.imag[..., None] * U
        else:
            kappa_b = np.empty(X.shape)
            binormal(psi, frames, kappa_b)
        geometry = Geometry(X, T, length, kappa_b)
        v = None
        for part in checked(self, [e.contribute(None, geometry) for e in self.effects], X.shape):
            if part.value is not None:
                v = part.value if v is None else v + part.value
        if v is None:
            v = np.zeros_like(X)
        normal_part = _kernels.NORMAL_PART.get()
        if normal_part is not None:
            out = np.empty(v.shape[:2], dtype=complex) if out is None else out
            normal_part(np.ascontiguousarray(v), frames, out)
            return out
        return np.einsum("jnc,jnc->jn", v, U) + 1j * np.einsum("jnc,jnc->jn", v, V)

    def explicit(self, t: float, u: np.ndarray) -> np.ndarray:
        if self._fast is not None:
            return self._explicit_compiled(u)
        kin = self.kinematics(u)
        length, _, w, frames, _ = self.unpack(u)
        n = self.n
        wc = w[:, None]
        grid_terms = (kin.rho * kin.psi + kin.w_tan * (kin.psi_s + 1j * wc * kin.psi)
                      - 1j * kin.theta * kin.psi)
        fpsi = fft(grid_terms)
        if kin.vhat is not None:
            scale = (TWO_PI / length)[:, None]
            fpsi -= (scale * self.grid.k + wc) ** 2 * kin.vhat       # (d_s + i w)^2 v_perp
        mean_rho = kin.rho.sum(axis=1) / n
        f = self._f.copy()
        f[self._psi] = fpsi.ravel()
        f[self._L] = -length * mean_rho
        f[self._om] = mean_rho * w + kin.g.sum(axis=1) / n
        for j in range(self.nf):                                     # W(0) = theta(0) = 0
            fr = slice(self._frame.start + 9 * j, self._frame.start + 9 * (j + 1))
            f[fr] = frame_rate(frames[j], kin.c[j, 0], 0.0).ravel()
            x0 = slice(self._x0.start + 3 * j, self._x0.start + 3 * (j + 1))
            f[x0] = point_rate(frames[j], kin.q[j, 0], 0.0)
        return f

    def _explicit_compiled(self, u: np.ndarray) -> np.ndarray:
        """explicit() from :meth:`_kinematics_compiled` (the same formulas)."""
        f = self._f.copy()
        kin = self._kinematics_compiled(u, f[self._psi].reshape(self.nf, self.n))
        length, w = u[self._L].real, u[self._om].real
        mean_rho, mean_g = kin.sums[:, 0], kin.sums[:, 1]
        f[self._L] = -length * mean_rho
        f[self._om] = mean_rho * w + mean_g
        self._fast.base(u[self._frame], kin.c[:, 0], kin.q[:, 0], f[self._frame], f[self._x0])
        return f

    # --- output and guards ---------------------------------------------------------------------
    def fields(self, t: float, u: np.ndarray):
        """Point arrays, closedness and diagnostics of every filament at time t."""
        kin = self._kinematics_of(u)
        length, _, w, frames, x0 = self.unpack(u)
        fils, closure = [], []
        for j in range(self.nf):
            fil = filament_fields(self.grid, length[j], kin.psi[j], w[j], frames[j], x0[j],
                                  kin.q[j], kin.w_tan[j], shift=self.shifts[j])
            fil.pop("_frame")
            closure.append(float(fil.pop("_closure")))
            fils.append(fil)
        diag = {"length": [float(x) for x in length],
                "max_curvature": [float(f["curvature"].max()) for f in fils],
                "total_twist": [float(x) for x in length * w / TWO_PI],
                "closure_error": max(closure)}
        if self.nf > 1:
            seen = self._separation                  # check() of this state found it already
            diag["min_separation"] = (seen[1] if seen is not None and seen[0] is kin
                                      else self.min_separation([f["X"] for f in fils]))
        return fils, self.closed, diag

    def min_separation(self, X: list) -> float:
        """Smallest distance between points of two different filaments (and their images)."""
        return self._closest_pair(X)[0]

    def _closest_pair(self, X: list):
        """(distance, filament a, point i, filament b, point j, image shift of b)."""
        best = (np.inf, 0, 0, 1, 0, np.zeros(3))
        for a in range(self.nf):
            for b in range(a + 1, self.nf):
                shifts = [np.zeros(3)]
                if self.shifts[b] is not None:
                    shifts = [-self.shifts[b], shifts[0], self.shifts[b]]
                d, i, j, m = _nearest(X[a], X[b], shifts)
                if d < best[0]:
                    best = (d, a, i, b, j, shifts[m])
        return best

    def _node_velocity(self, kin: _Kinematics, a: int, i: int) -> np.ndarray:
        frame = kin.frames[a, i]
        q = kin.q[a, i]
        return q.real * frame[1] + q.imag * frame[2] + kin.w_tan[a, i] * frame[0]

    def check(self, t: float, u: np.ndarray, dt: float) -> None:
        """Raise UnstableRun on non-finite values; end the run cleanly (RunEnded) when two
        interacting filaments come closer than the grid and the time step resolve.

        Grid: the separation d must stay above RESOLVED_SEPARATION grid spacings.  Time step:
        with the current rate of approach, d^2 after CHECK_HORIZON more steps must keep the
        interaction strain s |Gamma| / d^2 below 1/dt.
        """
        check_finite(t, u, self.layout)
        if self.nf < 2 or not hasattr(self.interaction, "pair_strain"):
            return
        kin = self._kinematics_of(u)
        if not np.isfinite(kin.X).all():
            raise UnstableRun(t, "non-finite filament positions",
                              "the time step is too large for this scene, or the solution blew "
                              "up")
        d, a, i, b, j, image = self._closest_pair(list(kin.X))
        self._separation = (kin, d)
        spacing = float(np.max(u[self._L].real)) / self.n
        if d < RESOLVED_SEPARATION * spacing:
            raise RunEnded(t, f"the filaments collapsed: their minimum separation {d:.3g} is "
                              f"below {RESOLVED_SEPARATION:g} grid spacings (spacing "
                              f"{spacing:.3g}), the least N = {self.n} resolves")
        r = kin.X[a, i] - kin.X[b, j] - image
        rate = 2.0 * float(r @ (self._node_velocity(kin, a, i) - self._node_velocity(kin, b, j)))
        ahead = d * d + CHECK_HORIZON * dt * min(rate, 0.0)
        strain = self.interaction.pair_strain * float(np.max(np.abs(self.circulation)))
        if ahead < strain * dt and d > 0.5 * self._d0:   # not a collapse: a blow-up
            raise UnstableRun(t, f"the filaments approach at an unresolved rate (separation "
                                 f"{d:.3g}, d(d^2)/dt = {rate:.3g})",
                              "reduce time.dt or increase grid.points")
        if ahead < strain * dt:
            raise RunEnded(t, f"the filaments collapsed: their minimum separation {d:.3g} "
                              f"shrinks too fast for dt = {dt:g} (within {CHECK_HORIZON} steps "
                              f"the strain {self.interaction.pair_strain:.3g} |Gamma| / d^2 "
                              f"would exceed 1/dt)")
