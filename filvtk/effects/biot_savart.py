"""Desingularized Biot-Savart velocity of vortex filaments (theory 6.4).

Rosenhead-Moore kernel, core size delta::

    u(x) = sum_k (Gamma_k/4pi) oint T_k(s') x (x - X_k(s')) / (|x - X_k(s')|^2 + delta^2)^{3/2} ds'

(+ the images X_k + m P e of z-periodic filaments, period shift P e).

Quadrature (equal-arclength grids, spacing ds = L/N)
----------------------------------------------------
* Between filaments, and from the images: the trapezoid rule, spectrally accurate for smooth
  curves that are many delta apart.
* Self-induction: when delta is smaller than a few ds the kernel is too sharply peaked for the
  trapezoid rule.  The near-diagonal behaviour kappa B sigma^2 / (2 (sigma^2 + delta^2)^{3/2})
  (sigma the arclength offset) is subtracted in the form of the *circle model*

      m(sigma) = c^2 / (2 (c^2 + delta^2)^{3/2}),   c = (L/pi) sin(pi sigma / L)

  (c is the chord of the circle of the same length), summed by the same rule and added back
  integrated exactly:  int m dsigma = I(L, delta) = (L/pi) (K(k^2) - E(k^2)) / sqrt((L/pi)^2
  + delta^2), k^2 = (L/pi)^2 / ((L/pi)^2 + delta^2) (complete elliptic integrals).  So

      u_self(s_i) = (Gamma/4pi) [ sum_{j != i} ds K(s_i, s_j) + kappa B(s_i) (I - S) ],
      S = sum_{l != 0} ds m(l ds),

  exact for a circle (whose kernel *is* kappa B m) and accurate to O(ds^2) (the |sigma| kink of
  the remainder) otherwise, for any delta / ds.  A ring of radius R moves at
  (Gamma / 4 pi R) I(2 pi R, delta) = (Gamma / 4 pi R)(ln(8R/delta) - 1) + O((delta/R)^2).
* Stiff part (theory 6.4): u = Gamma_eff kappa B + (explicit remainder) with
  Gamma_eff = (Gamma/4pi) ln(l_c/delta).  A wave of wavenumber k on a straight Rosenhead-Moore
  filament turns at (Gamma/4pi) c(k delta) k^2 with c(x) = (2/x) K1(x) + 2 K0(x) - 2/x^2
  (c ~ ln(2/x) - gamma - 1/2 for x -> 0, c -> -2/x^2 for x -> oo; the discrete sums follow it
  to a few per cent up to the Nyquist wavenumber, measured).  ln(l_c/delta) = c_eff is the
  minimax choice over the grid's wavenumbers, min max_k k^2 |c(k delta) - c_eff|, so the
  explicit remainder's dispersion is as small as it can be: ~ (Gamma/4pi) k_N^2 ln-size when
  delta << ds (the stiff case), and bounded by ~ (Gamma/4pi) 2/delta^2 when the core is
  resolved (then nothing is stiff).

z-periodic images (all filaments share the period shift P e)
-----------------------------------------------------------
For a target at grid index i the sources of each filament are taken in the window of index
offsets (-N/2, N/2] around i (unwrapped: X_j + w_ij P e), and then in its images m:

* |m| <= 1 at full resolution (offsets up to +-1.5 periods);
* 2 <= |m| <= ``images``: with the targets and the sources subsampled to about ``far_points``
  (64) points per period and the field interpolated back to the N targets spectrally (the
  field of sources at least 1.5 P away is smooth, and periodic in the target index because the
  windows move with the target); both parts close the trapezoid rule with half weights at
  +-1.5 periods, so the change of spacing there costs only O(ds_far^2 f');
* beyond: the exact field of the straight line through each filament's z-weighted mean
  position, along e, for axial offsets beyond the last source summed.

Accuracy of the image sums with ``images = 8`` (measured, tests/test_biot_savart.py): about
1e-6 of max |u| for helix pairs of transverse extent up to P/2; for a single long wave
eps e^{i 2 pi z / P} the omitted wavy part of the far images (~ Gamma eps / (4 pi Z^2),
Z = 8.5 P) shows as 2e-4 of its rotation rate.  The errors are smooth in alpha.

Cost
----
Direct summation with the kernel factored into BLAS products:
u_i = (G A)_i x x_i - (G (A x Y))_i - P ((G o w) (A x e))_i with G_ij = (|r_ij|^2+delta^2)^{-3/2},
A_j = Gamma ds T_j: O((nf N)^2) per image for the near part (1 image closed, 3 periodic),
O((nf n_far)^2 images) for the far images, O(nf^2 N) for the tails.  Rows are processed in
blocks (bounded memory).

Imports only numpy and scipy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .. import jit
from ..errors import SceneError
from ..parts import Contribution, Effect
from ..shapes import common_period
from ..spectral import Grid
from ._biot_savart_loops import PAIR_LOOPS

__all__ = ["BiotSavart", "rm_circle_integral", "rm_dispersion", "ring_speed",
           "ring_speed_asymptotic", "circle_model_sum", "local_log"]

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi
_BLOCK_ENTRIES = 1 << 16        # entries of one (targets x sources) block (cache-sized)
#: the thinnest core, relative to the filament's length (ln(L / delta) <= 69); the sums are
#: checked to 1e-100 (tests/test_biot_savart.py), and fail near 1e-140 (|r|^2 expanded)
THINNEST_CORE = 1e-30


# --- one-dimensional formulas --------------------------------------------------------------------
def rm_circle_integral(length: float, delta: float) -> float:
    """I(L, delta) = int_{-L/2}^{L/2} m(sigma) dsigma for the circle model m (module doc)."""
    from scipy.special import ellipe, ellipk, ellipkm1  # scipy.special: 0.4 s to import

    a = length / np.pi
    d2 = a * a + delta * delta
    m = a * a / d2
    # near m = 1, K from 1 - m itself: m rounds to 1 (K = inf) once delta < 1e-8 a
    k = ellipk(m) if m < 1.0 - 1e-6 else ellipkm1(delta * delta / d2)
    return float(a * (k - ellipe(m)) / np.sqrt(d2))


def circle_model_sum(length: float, delta: float, n: int) -> float:
    """S = sum_{l=1}^{N-1} (L/N) m(l L / N): the trapezoid sum of the circle model."""
    c = (length / np.pi) * np.sin(np.pi * np.arange(1, n) / n)
    c2 = c * c
    d2 = c2 + delta * delta
    return float((length / n) * np.sum(c2 / (2.0 * d2 * np.sqrt(d2))))


#: below this x = k delta, :func:`rm_dispersion` is its series: (2/x) K1(x) and 2/x^2 cancel,
#: losing about 4e-16 / x^2 (4e-10 here), while the series' first neglected term is ~1e-12
RM_SERIES_BELOW = 1e-3


def rm_dispersion(x):
    """c(x) = (2/x) K1(x) + 2 K0(x) - 2/x^2, x = k delta: a straight Rosenhead-Moore filament's
    wave of wavenumber k rotates at (Gamma/4pi) c(k delta) k^2 (LIA with (Gamma/4pi) c).

    Below :data:`RM_SERIES_BELOW` the series of K0 and K1 (Abramowitz & Stegun 9.6.11, 9.6.13):
    c = -(l + 1/2) + x^2 (11/32 - 3 l / 8) + O(x^4 ln x), l = ln(x/2) + gamma, which stays
    accurate for a core far thinner than the grid (delta = 1e-200 included)."""
    from scipy.special import k0, k1

    x = np.asarray(x, dtype=float)
    with np.errstate(all="ignore"):                # the discarded branch may overflow
        direct = 2.0 / x * k1(x) + 2.0 * k0(x) - 2.0 / (x * x)
        log = np.log(x / 2.0) + np.euler_gamma
        series = -(log + 0.5) + x * x * (11.0 / 32.0 - 0.375 * log)
    return np.where(x < RM_SERIES_BELOW, series, direct)


def local_log(length: float, delta: float, n: int) -> float:
    """ln(l_c / delta): the coefficient c_eff of the implicit LIA term (Gamma/4pi) c_eff kappa B.

    Minimax over the grid's wavenumbers k_j = 2 pi j / L, j = 1..N/2: c_eff minimizes
    max_j k_j^2 |c(k_j delta) - c_eff|, the largest explicit dispersion left over (module doc).
    """
    from scipy.optimize import brentq  # here: scipy.optimize costs 0.7 s

    k = TWO_PI / length * np.arange(1, n // 2 + 1)
    c = rm_dispersion(k * delta)
    k2 = k * k

    def excess(ceff: float) -> float:                  # decreasing in ceff; zero at the optimum
        return float(np.max(k2 * (c - ceff)) - np.max(k2 * (ceff - c)))

    return float(brentq(excess, float(c.min()), float(c.max()), xtol=1e-12))


def ring_speed(radius: float, delta: float, circulation: float = 1.0) -> float:
    """Exact speed of a circular Rosenhead-Moore ring: (Gamma / 4 pi R) I(2 pi R, delta)."""
    return circulation / (FOUR_PI * radius) * rm_circle_integral(TWO_PI * radius, delta)


def ring_speed_asymptotic(radius: float, delta: float, circulation: float = 1.0) -> float:
    """The thin-core formula (Gamma / 4 pi R)(ln(8 R / delta) - 1)."""
    return circulation / (FOUR_PI * radius) * (np.log(8.0 * radius / delta) - 1.0)


# --- the pair sums -------------------------------------------------------------------------------
def _window(n: int) -> np.ndarray:
    """(N, N) w_ij: source j unwrapped into the window (-N/2, N/2] of index offsets around
    target i is X_j + w_ij P e."""
    off = np.arange(n)[None, :] - np.arange(n)[:, None]            # j - i
    return np.where(off > n // 2, -1, np.where(off <= -(n // 2), 1, 0)).astype(float)


class _Sources:
    """Source points of all filaments (S = nf N rows) with their weights A = Gamma ds T, in the
    layouts the pair sums use."""

    def __init__(self, X, T, lengths, circulation, shift, delta2: float):
        nf, n = X.shape[:2]
        self.nf, self.n, self.delta2 = nf, n, delta2
        ds = np.asarray(lengths, dtype=float) / n
        self.A = ((circulation * ds)[:, None, None] * T).reshape(nf * n, 3)
        self.Y = X.reshape(nf * n, 3)
        self.Ym2T = np.ascontiguousarray(-2.0 * self.Y.T)          # (3, S)
        self.yy_d2 = np.einsum("ij,ij->i", self.Y, self.Y) + delta2
        self.AB = np.concatenate([self.A, np.cross(self.A, self.Y)], axis=1)
        if shift is not None:
            self.C = np.cross(self.A, shift)                       # A x e
            self.ey = self.Y @ shift


def _pair_sum(x, src: _Sources, win=None, images=(0,), shift=None, self_rows=None):
    """sum_j g_ij A_j x (x_i - Y_j - o_ij e) over the sources, for targets x (M, 3).

    Closed filaments (``win`` None): o = 0.  z-periodic: o = w_ij + m summed over ``images``
    m, with w (M, S) the window offsets; ``self_rows``: the source index of each target, whose
    coincident pair (m = 0) contributes exactly 0 and is removed.  g = (|r|^2 + delta^2)^{-3/2}.
    """
    base = x @ src.Ym2T
    base += np.einsum("ij,ij->i", x, x)[:, None]
    base += src.yy_d2[None, :]                                     # |x - Y|^2 + delta^2
    rows = np.arange(len(x))
    if win is None:
        g = np.power(base, -1.5, out=base)
        if self_rows is not None:
            g[rows, self_rows] = 0.0
        prod = g @ src.AB
        return np.cross(prod[:, :3], x) - prod[:, 3:]
    ee = float(shift @ shift)
    e_off = (x @ shift)[:, None] - src.ey[None, :]                # e . (x - Y)
    e_off -= ee * win                                              # e . (x - Y - w e)
    base -= win * (2.0 * e_off + ee * win)                          # |x - Y - w e|^2 + delta^2
    g = np.zeros_like(base)
    gm = np.zeros_like(base)
    for m in images:
        k = np.power(base + m * (m * ee - 2.0 * e_off), -1.5)
        if m == 0 and self_rows is not None:
            k[rows, self_rows] = 0.0
        g += k
        if m:
            gm += m * k
    gm += win * g                                                  # sum over images of g o
    prod = g @ src.AB
    return np.cross(prod[:, :3], x) - prod[:, 3:] - gm @ src.C


@lru_cache(maxsize=4)
def _tiled_window(n: int, nf: int) -> np.ndarray:
    """(nf N, nf N) window offsets of all filaments' points (:func:`_window` per block)."""
    return np.tile(_window(n), (nf, nf))


def _blocked_sum(x, src, images=(0,), shift=None, is_self=False):
    """The pair sums of the sources' own points x = src.Y (M = nf N rows, 3): with numba by
    :func:`~filvtk.effects._biot_savart_loops.pair_loops`, else by :func:`_pair_sum` over
    blocks of target rows (bounded memory).

    ``shift`` None: closed filaments (no windows); else the window offsets of z-periodic
    filaments and the images ``images``.  ``is_self``: the images include m = 0, whose
    coincident pairs are removed.
    """
    kernel = PAIR_LOOPS.get()
    if kernel is not None:
        out = np.empty((3, len(x)))
        e = np.zeros(3) if shift is None else np.asarray(shift, dtype=float)
        kernel(np.ascontiguousarray(x.T), np.ascontiguousarray(src.A.T), src.delta2, e, src.n,
               np.asarray(images, dtype=np.int64), out)
        return out.T
    win = None if shift is None else _tiled_window(src.n, src.nf)
    m = len(x)
    rows = max(1, _BLOCK_ENTRIES // max(len(src.Y), 1))
    out = np.empty((m, 3))
    for i0 in range(0, m, rows):
        i1 = min(m, i0 + rows)
        out[i0:i1] = _pair_sum(x[i0:i1], src, None if win is None else win[i0:i1], images,
                               shift, np.arange(i0, i1) if is_self else None)
    return out


def _kernel(x, Y, A, delta2: float) -> np.ndarray:
    """Pointwise A x (x - Y) / (|x - Y|^2 + delta^2)^{3/2} (broadcasting, last axis 3)."""
    r = x - Y
    return np.cross(A, r) * (np.einsum("...c,...c->...", r, r) + delta2)[..., None] ** -1.5


def _junction(Xc, A, shift, delta2: float) -> np.ndarray:
    """sum_k 1/2 [K(unwrapped offset -3N/2) - K(+3N/2)] for targets and sources on one grid.

    The windowed images m = -1, 0, 1 cover the index offsets (-3N/2, 3N/2]; this makes the
    trapezoid rule close with half weights at both ends, +-1.5 periods (where the far images
    take over on a coarser grid with the opposite correction).
    """
    nf, n = Xc.shape[:2]
    i = np.arange(n)
    j = (i + n // 2) % n
    o_up = (1 + (i + n // 2) // n).astype(float)[:, None]         # (N, 1)
    x = Xc[:, None, :, :]                                          # target a, source k
    Y, Aj = Xc[None, :, j, :], A[None, :, j, :]
    k_lo = _kernel(x, Y + (o_up - 3.0) * shift, Aj, delta2)
    k_up = _kernel(x, Y + o_up * shift, Aj, delta2)
    return 0.5 * np.sum(k_lo - k_up, axis=1)


class BiotSavart(Effect):
    """The desingularized Biot-Savart interaction between and within filaments (module doc).

    The effect ``effects.interaction = "biot_savart"`` of the vortex model (core size
    ``physics.core_size``): the model takes (Gamma/4pi) ln(l_c/delta) kappa B implicitly
    (:attr:`local_circulation`), this effect contributes the rest of the velocity.

    Parameters
    ----------
    circulation : (nf,) circulations Gamma_k
    core_size : delta > 0
    n : grid points per filament
    lengths : (nf,) initial lengths (fix the implicit coefficient :attr:`local_circulation`)
    shift : None when all filaments are closed, else their common period shift (0, 0, P)
    images : z-periodic images summed explicitly on each side (>= 1)
    far_points : about this many points per period for the images 2 <= |m| <= images
    """

    name = "biot_savart"
    summary = "full desingularized (Rosenhead-Moore) Biot-Savart law, core size physics.core_size"
    models = ("vortex",)
    contributes = "velocity"
    selector = "interaction"
    order = 10
    #: strain of a 2-D point vortex at distance d: |Gamma| / (2 pi d^2)
    pair_strain = 1.0 / TWO_PI

    def __init__(self, circulation, core_size: float, n: int, lengths, shift=None,
                 images: int = 8, far_points: int = 64):
        self.circulation = np.asarray(circulation, dtype=float)
        self.delta = float(core_size)
        self.n = int(n)
        self.shift = None if shift is None else np.asarray(shift, dtype=float)
        self.images = int(images)
        if self.images < 1:
            raise ValueError(f"images must be >= 1, got {images!r}")
        lengths = np.asarray(lengths, dtype=float)
        #: (nf,) coefficient of kappa B taken implicitly: (Gamma/4pi) ln(l_c/delta)
        self.local_circulation = self.circulation / FOUR_PI * np.array(
            [local_log(L, self.delta, self.n) for L in lengths])
        if self.shift is not None:
            self._stride = _stride(self.n, far_points)
            self._far_grid = Grid(self.n // self._stride)

    @classmethod
    def build(cls, params, context) -> BiotSavart:
        scene, curves = context.scene, context.curves
        thinnest = THINNEST_CORE * min(c.length for c in curves)
        if not scene.physics.core_size >= thinnest:
            raise SceneError(f"a core thinner than {THINNEST_CORE:g} of the filament's length "
                             "is out of double precision's range for the Biot-Savart sum (the "
                             "velocity grows only like ln(L / core_size)); allowed: core_size "
                             f">= {thinnest:.3g}", scene.path, "physics.core_size",
                             scene.physics.core_size)
        return cls([f.properties.circulation for f in scene.filaments], scene.physics.core_size,
                   context.points, [c.length for c in curves],
                   shift=common_period(curves, scene.path, cls.name))

    @classmethod
    def memory_estimate(cls, scene) -> int:
        """The (nf N)^2 window-offset matrices of z-periodic filaments (numpy code only)."""
        if jit.enabled():
            return 0
        rows = len(scene.filaments) * scene.points
        return 24 * rows * rows if any(f.periodic for f in scene.filaments) else 0

    def contribute(self, t, geometry) -> Contribution:
        return Contribution(self.velocity(geometry.X, geometry.T, geometry.kappa_b,
                                          geometry.lengths))

    # --- public ---------------------------------------------------------------------------------
    def induced_velocity(self, X, T, kappa_b, lengths) -> np.ndarray:
        """Full Biot-Savart velocity (nf, N, 3) at the filaments' own points.

        X, T, kappa_b : (nf, N, 3) points, unit tangents and kappa B = T x T_s on equal-
        arclength grids; lengths : (nf,).
        """
        X = np.asarray(X, dtype=float)
        nf, n = X.shape[:2]
        lengths = np.asarray(lengths, dtype=float)
        Xc = X - X.reshape(-1, 3).mean(axis=0)                      # small |x|: less rounding
        d2 = self.delta**2
        src = _Sources(Xc, T, lengths, self.circulation, self.shift, d2)
        x = Xc.reshape(nf * n, 3)
        if self.shift is None:
            u = _blocked_sum(x, src, is_self=True).reshape(nf, n, 3)
        else:
            u = _blocked_sum(x, src, (-1, 0, 1), self.shift, True).reshape(nf, n, 3)
            u += _junction(Xc, src.A.reshape(nf, n, 3), self.shift, d2)
            u += self._far_images(Xc, T, lengths)
        u /= FOUR_PI
        if self.shift is not None:
            u += self._tails(Xc, T, lengths)
        corr = np.array([rm_circle_integral(L, self.delta) - circle_model_sum(L, self.delta, n)
                         for L in lengths])
        u += (self.circulation * corr / FOUR_PI)[:, None, None] * kappa_b
        return u

    def velocity(self, X, T, kappa_b, lengths) -> np.ndarray:
        """The explicit part: induced velocity minus the implicit local_circulation kappa B."""
        u = self.induced_velocity(X, T, kappa_b, lengths)
        return u - self.local_circulation[:, None, None] * kappa_b

    # --- z-periodic images ----------------------------------------------------------------------
    def _far_images(self, Xc, T, lengths):
        """Images 2 <= |m| <= images (times 4 pi) on the subsampled grid, interpolated to N."""
        nf, n = Xc.shape[:2]
        if self.images < 2:
            return -_junction(Xc, (self.circulation * np.asarray(lengths) / n)[:, None, None]
                              * T, self.shift, self.delta**2)
        sub = slice(None, None, self._stride)
        Xs = Xc[:, sub]
        nc = Xs.shape[1]
        src = _Sources(Xs, T[:, sub], lengths, self.circulation, self.shift, self.delta**2)
        ms = [m for m in range(-self.images, self.images + 1) if abs(m) >= 2]
        u = _blocked_sum(Xs.reshape(nf * nc, 3), src, ms, self.shift)
        u = u.reshape(nf, nc, 3) - _junction(Xs, src.A.reshape(nf, nc, 3), self.shift,
                                             self.delta**2)
        if nc == n:
            return u
        return np.moveaxis(self._far_grid.refine(np.moveaxis(u, 1, 2), n), 2, 1)

    def _tails(self, Xc, T, lengths) -> np.ndarray:
        """Images beyond |m| = images: straight lines through each filament's mean position.

        The line of filament k along e_hat carries Gamma_k; for a target at x its field from
        the axial offsets beyond the sources summed explicitly is
        (Gamma/4pi) (e_hat x d) [F(Z_up) + F(Z_lo)], F(Z) = (1 - Z/sqrt(a^2 + Z^2)) / a^2,
        a^2 = |d|^2 + delta^2, d the offset of x from the line (exact for a straight line).
        """
        nf, n = Xc.shape[:2]
        period = float(np.linalg.norm(self.shift))
        e = self.shift / period
        z = Xc @ e                                                   # (nf, N) axial position
        dz = (np.asarray(lengths) / n)[:, None] * (T @ e)            # axial advance per point
        mean = np.einsum("kj,kjc->kc", dz, Xc) / period              # z-weighted mean (nf, 3)
        half = n // 2
        idx = np.arange(n)
        up, lo = (idx + half) % n, (idx - half + 1) % n              # the window's end sources
        reach_up = (z[:, up] + period * ((idx + half) // n + self.images) + 0.5 * dz[:, up])
        reach_lo = (z[:, lo] - period * ((idx - half + 1 < 0) + self.images) - 0.5 * dz[:, lo])
        d = Xc[:, None, :, :] - mean[None, :, None, :]               # target a, source line k
        d -= (d @ e)[..., None] * e
        a2 = np.einsum("akjc,akjc->akj", d, d) + self.delta**2
        zu = reach_up[None, :, :] - z[:, None, :]
        zl = z[:, None, :] - reach_lo[None, :, :]
        f = ((1.0 - zu / np.sqrt(a2 + zu * zu)) + (1.0 - zl / np.sqrt(a2 + zl * zl))) / a2
        w = (self.circulation / FOUR_PI)[None, :, None] * f
        return np.cross(e, np.einsum("akj,akjc->ajc", w, d))


def _stride(n: int, points: int) -> int:
    """Largest divisor s of n with n / s >= points (1 when n <= points)."""
    best = 1
    for s in range(1, n + 1):
        if n % s == 0 and n // s >= points:
            best = s
    return best
