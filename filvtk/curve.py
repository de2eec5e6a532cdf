"""Curve geometry on a periodic grid: equal-arclength resampling, frames, gauges, reconstruction.

Conventions (theory sections 1 and 4)
-----------------------------------
* A filament is sampled on alpha_j = j h, h = 2 pi / N.  On an equal-arclength grid
  s_alpha = L / (2 pi) and d/ds = (2 pi / L) d/dalpha.
* Closed curves have X periodic (``shift=None``).  z-periodic curves satisfy
  X(alpha + 2 pi) = X(alpha) + shift with ``shift = (0, 0, P)`` (any constant 3-vector works);
  X - shift * alpha / (2 pi) is then periodic and is what the spectral operations act on.
* A frame is an array (..., 3, 3) whose rows are T, U, V (right-handed, V = T x U) with
  T_s = k1 U + k2 V, U_s = -k1 T + w V, V_s = -k2 T - w U.
* psi = kappa1 + i kappa2; a rotation of (U, V) by chi about T gives psi' = psi e^{-i chi},
  omega' = omega + chi_s (theory 1.1).
* Frenet: psi = kappa e^{i phi} with N = cos(phi) U + sin(phi) V, tau = omega + phi_s (theory 1.2).

Only numpy is imported (runs on numpy 1.24).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._many_frames import ONE_FRAME, ManyFrames, full_phases
from .spectral import Grid, irfft, rfft, shift_multipliers

__all__ = [
    "CurveFrame",
    "Reconstruction",
    "frames_and_points",
    "resample_equal_arclength",
    "curve_frame",
    "rotate_gauge",
    "rotate_frame",
    "uniform_twist_gauge",
    "frenet_from_psi",
    "psi_from_frenet",
    "reconstruct",
    "reconstruct_many",
    "many_frames_work",
]

TWO_PI = 2.0 * np.pi


# --- helpers ------------------------------------------------------------------------------------
@lru_cache(maxsize=32)
def cached_grid(n: int) -> Grid:
    """The (cached) spectral grid of n points."""
    return Grid(n)


def _shift_vector(shift) -> np.ndarray | None:
    """None for closed curves, else the period shift as a float (3,) vector."""
    if shift is None:
        return None
    s = np.asarray(shift, dtype=float).reshape(-1)
    if s.shape != (3,):
        raise ValueError(f"shift must be a 3-vector (0, 0, P) or None, got {shift!r}")
    return s


def _points(X, name: str = "X") -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] < 4:
        raise ValueError(f"{name} must be an (N, 3) array of points with N >= 4, got shape "
                         f"{X.shape}")
    return X


def periodic_part(X: np.ndarray, shift=None) -> np.ndarray:
    """Rows (3, N) of X - shift * alpha / (2 pi) on the uniform grid alpha_j = 2 pi j / N."""
    shift = _shift_vector(shift)
    Y = np.array(X.T, dtype=float)
    if shift is not None:
        Y -= np.multiply.outer(shift, np.arange(X.shape[0]) / X.shape[0])
    return Y


def tangent_vectors(X: np.ndarray, shift=None) -> tuple[np.ndarray, np.ndarray]:
    """X_alpha as rows (3, N) (spectral, for any parametrization) and s_alpha = |X_alpha|."""
    shift = _shift_vector(shift)
    grid = cached_grid(X.shape[0])
    Xa = grid.deriv(periodic_part(X, shift))
    if shift is not None:
        Xa += (shift / TWO_PI)[:, None]
    return Xa, np.sqrt(np.einsum("ij,ij->j", Xa, Xa))


def _series(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted real-FFT coefficients and wavenumbers of real f (..., M).

    f(beta) = Re sum_k c_k e^{i k beta} over k = 0..M//2 (the Nyquist mode of even M as
    cos(M beta / 2), as in :meth:`Grid.interp`).
    """
    m = f.shape[-1]
    c = np.fft.rfft(f, axis=-1) / m
    c[..., 1:(m + 1) // 2] *= 2.0
    return c, np.arange(c.shape[-1], dtype=float)


#: bytes of the (K, block) matrix e^{i k beta} that :func:`_evaluate` builds at a time: the
#: resampler's memory stays bounded whatever N and M (a few such matrices at once)
EVALUATE_BLOCK_BYTES = 16 << 20


#: above this many (k, beta) pairs :func:`_evaluate` takes Horner's rule (30x faster at
#: K = 16385, n = 4096, as accurate); up to it (every example's curve) the product, as before
DENSE_ENTRIES = 1 << 21


def _evaluate(c: np.ndarray, k: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Re sum_k c_k e^{i k beta}, k = 0..K-1: c (..., K), beta (n,) -> (..., n), in blocks of
    beta whose matrix e^{i k beta} holds at most :data:`EVALUATE_BLOCK_BYTES`, or beyond
    :data:`DENSE_ENTRIES` by Horner's rule in z = e^{i beta} (no matrix: O(K n) products)."""
    beta = np.asarray(beta, dtype=float)
    if k.size * beta.size > DENSE_ENTRIES:
        z = np.exp(1j * beta)
        acc = np.repeat(c[..., -1:], beta.size, axis=-1)
        for j in range(k.size - 2, -1, -1):
            acc *= z
            acc += c[..., j:j + 1]
        return acc.real
    block = max(1, EVALUATE_BLOCK_BYTES // (16 * max(k.size, 1)))
    if beta.size <= block:
        return _products(c, np.exp(1j * np.multiply.outer(k, beta)))
    out = np.empty(c.shape[:-1] + beta.shape)
    for start in range(0, beta.size, block):
        part = beta[start:start + block]
        out[..., start:start + block] = _products(c, np.exp(1j * np.multiply.outer(k, part)))
    return out


def _products(c: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Re (c @ e), summed in an order that does not depend on the threads BLAS has: the
    matrix product gave other last bits with one BLAS thread than with two, so a run in a
    Dask worker (one thread) or on a machine of other cores started from another curve
    (up to 3e-8 apart at the end of ring_on_wall).  numpy's einsum loops, 4 ms at 3 x 513 x
    1025 against 0.5 ms, beside the 17 ms of the exponentials."""
    return np.einsum("...k,kn->...n", c, e).real


def resample_memory(n: int, m: int) -> int:
    """Bytes :func:`resample_equal_arclength` needs for ``m`` samples and ``n`` points: the
    samples and their spectra, and the blocks of :func:`_evaluate` (bounded)."""
    return 400 * m + 120 * n + 4 * min(EVALUATE_BLOCK_BYTES, 16 * (m // 2 + 1) * max(n, m + 1))


# --- 1. equal-arclength resampling ----------------------------------------------------------
def resample_equal_arclength(X, n: int, shift=None, tol: float = 1e-13,
                             max_iter: int = 50) -> tuple[np.ndarray, float]:
    """Resample a closed (or z-periodic) curve at equal arclength (theory 4.3).

    Parameters
    ----------
    X : (M, 3) samples at the uniform parameter a_j = 2 pi j / M (any speed, smooth).
    n : number of output points.
    shift : None for a closed curve, else the period shift (0, 0, P):
        X(a + 2 pi) = X(a) + shift.
    tol : Newton tolerance on the parameter beta_j.
    max_iter : Newton iteration cap.

    Returns
    -------
    Xeq : (n, 3) points X(beta_j) with S(beta_j) = j L / n, Xeq[0] = X[0].
    L : length of the curve (of one period).

    Raises
    ------
    ValueError : if the speed s_a vanishes (repeated points) or Newton does not converge
        (the curve is under-resolved by its M samples).

    Notes
    -----
    S(beta) = int_0^beta s_a da is evaluated in closed form from the Fourier series of s_a
    (mean * beta + its periodic part); Newton runs on all beta_j at once, started from a
    linear interpolation of S on the input grid; X(beta_j) is the Fourier interpolant.
    """
    X = _points(X)
    shift = _shift_vector(shift)
    n = int(n)
    if n < 4:
        raise ValueError(f"need n >= 4 output points, got {n}")
    _, sa = tangent_vectors(X, shift)
    _check_speed(X, sa, shift)
    length = TWO_PI * float(np.mean(sa))
    beta = _arclength_parameters(sa, length * np.arange(n) / n, tol, max_iter)
    cy, ky = _series(periodic_part(X, shift))
    Xeq = _evaluate(cy, ky, beta).T
    if shift is not None:
        Xeq += np.multiply.outer(beta / TWO_PI, shift)
    Xeq[0] = X[0]
    return Xeq, length


def _check_speed(X: np.ndarray, sa: np.ndarray, shift: np.ndarray | None) -> None:
    """ValueError if the speed s_a vanishes (or two consecutive samples coincide)."""
    m = X.shape[0]
    scale = float(np.mean(sa))
    end = X[:1] if shift is None else X[:1] + shift
    steps = np.linalg.norm(np.diff(X, axis=0, append=end), axis=1) * (m / TWO_PI)
    if scale == 0.0 or min(sa.min(), steps.min()) <= 1e-8 * scale:
        j = int(np.argmin(np.minimum(sa, steps)))
        raise ValueError(f"the curve's speed |dX/da| vanishes near point {j} of {m} "
                         "(repeated points?): cannot resample to equal arclength")


def _arclength_parameters(sa: np.ndarray, target: np.ndarray, tol: float,
                          max_iter: int) -> np.ndarray:
    """Parameters beta with S(beta) = target, S(beta) = int_0^beta s_a, by vectorized Newton.

    S(beta) = c_0 beta + Re sum_{k>0} c_k (e^{ik beta} - 1) / (ik) from the Fourier series
    of s_a (closed form); the start is a linear interpolation of S on the sample grid.
    """
    m = sa.shape[0]
    c, k = _series(sa)
    cs = np.zeros_like(c)
    cs[1:] = c[1:] / (1j * k[1:])
    offset = cs.real.sum()
    a = TWO_PI * np.arange(m + 1) / m
    s_grid = c[0].real * a + _evaluate(cs, k, a) - offset
    beta = np.interp(target, s_grid, a)
    coeffs = np.stack([c, cs])
    for _ in range(max_iter):
        speed, s_beta = _evaluate(coeffs, k, beta)
        if speed.min() <= 0.0:
            break
        step = (s_beta + c[0].real * beta - offset - target) / speed
        beta -= step
        if np.max(np.abs(step)) < tol:
            beta[0] = 0.0
            return beta
    raise ValueError(f"the equal-arclength Newton iteration did not converge with M = {m} "
                     "samples: the curve is under-resolved, give more points")


# --- 2. frames ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class CurveFrame:
    """A smooth periodic frame on a curve and its curvatures (theory 4.3, "Initial frame").

    Attributes
    ----------
    L : length (of one period).
    frame : (N, 3, 3) rows T, U, V at each point.
    psi : (N,) complex kappa1 + i kappa2.
    omega : (N,) twist rate U_s . V of the frame.
    X0 : (3,) the base point X[0].
    """

    L: float
    frame: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    X0: np.ndarray

    @property
    def kappa(self) -> np.ndarray:
        """Curvature |psi|."""
        return np.abs(self.psi)


def _fibonacci_directions(count: int = 256) -> np.ndarray:
    """Nearly uniform unit vectors on the upper half sphere (enough for +-e symmetry)."""
    i = np.arange(count) + 0.5
    z = i / count
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def reference_direction(T: np.ndarray) -> np.ndarray:
    """A fixed unit vector e far from +-T everywhere (T given as rows (3, N)).

    The coordinate axis least aligned with T is used when max |e . T| <= 0.9 for it;
    otherwise the best of a set of nearly uniform directions.
    """
    axes = np.max(np.abs(T), axis=1)
    best = int(np.argmin(axes))
    if axes[best] <= 0.9:
        return np.eye(3)[best]
    candidates = _fibonacci_directions()
    worst = np.max(np.abs(candidates @ T), axis=1)
    return candidates[int(np.argmin(worst))]


def curve_frame(X, shift=None, e=None) -> CurveFrame:
    """Tangent, a smooth periodic frame and its curvatures psi, omega for a sampled curve.

    Parameters
    ----------
    X : (N, 3) points at alpha_j = 2 pi j / N.  Any smooth parametrization is accepted
        (d/ds = s_alpha^{-1} d/dalpha); the kappa1-kappa2-omega-L models expect an
        equal-arclength grid (see :func:`resample_equal_arclength`).
    shift : None (closed curve) or the period shift (0, 0, P) of a z-periodic curve.
    e : fixed reference vector for U = normalize(e - (e . T) T); chosen automatically
        (:func:`reference_direction`) when None.  It must never be parallel to T.

    Returns
    -------
    CurveFrame with T = X_s, V = T x U, kappa1 = T_s . U, kappa2 = T_s . V, omega = U_s . V,
    all by spectral differentiation.
    """
    X = _points(X)
    grid = cached_grid(X.shape[0])
    Xa, sa = tangent_vectors(X, shift)
    T = Xa / sa
    e = reference_direction(T) if e is None else np.asarray(e, dtype=float)
    U = e[:, None] - (e @ T) * T
    norm = np.sqrt(np.einsum("ij,ij->j", U, U))
    if norm.min() < 1e-6 * np.linalg.norm(e):
        raise ValueError(f"reference vector e = {e} is parallel to the tangent somewhere")
    U /= norm
    V = np.cross(T, U, axis=0)
    dTU = grid.deriv(np.concatenate([T, U])) / sa
    Ts, Us = dTU[:3], dTU[3:]
    kappa1 = np.einsum("ij,ij->j", Ts, U)
    kappa2 = np.einsum("ij,ij->j", Ts, V)
    omega = np.einsum("ij,ij->j", Us, V)
    frame = np.stack([T.T, U.T, V.T], axis=1)
    return CurveFrame(L=float(TWO_PI * np.mean(sa)), frame=frame, psi=kappa1 + 1j * kappa2,
                      omega=omega, X0=X[0].copy())


# --- 3. gauge -----------------------------------------------------------------------------------
def rotate_frame(frame: np.ndarray, chi) -> np.ndarray:
    """Rotate rows U, V of frames (..., 3, 3) by the angle chi (...) about T.

    U' = cos(chi) U + sin(chi) V,  V' = -sin(chi) U + cos(chi) V  (theory 1.1).
    """
    frame = np.asarray(frame, dtype=float)
    c = np.cos(chi)[..., None]
    s = np.sin(chi)[..., None]
    out = frame.copy()
    U, V = frame[..., 1, :], frame[..., 2, :]
    out[..., 1, :] = c * U + s * V
    out[..., 2, :] = c * V - s * U
    return out


def rotate_gauge(psi, omega, chi, L: float, turns: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Curvatures after rotating the frame by chi + turns * alpha about T.

    Parameters
    ----------
    psi : (N,) complex curvature.
    omega : (N,) twist rate (or a scalar).
    chi : (N,) periodic rotation angle on the equal-arclength grid (or a scalar).
    L : length.
    turns : extra integer number of full turns of (U, V) along the curve (chi gains
        2 pi turns over one period; psi stays periodic).

    Returns
    -------
    (psi e^{-i chi_total}, omega + d chi_total / ds).
    """
    psi = np.asarray(psi, dtype=complex)
    grid = cached_grid(psi.shape[-1])
    chi = np.broadcast_to(np.asarray(chi, dtype=float), psi.shape)
    chi_s = grid.deriv(chi, scale=TWO_PI / L) + TWO_PI * turns / L
    total = chi + turns * grid.alpha
    return psi * np.exp(-1j * total), omega + chi_s


def uniform_twist_gauge(psi, omega, L: float) -> tuple[np.ndarray, float, np.ndarray]:
    """Rotate the frame so that omega becomes uniform (theory 3.1, uniform-omega gauge).

    chi = (L / 2 pi) antiderivative(omega_bar - omega) with chi(0) = 0 and
    omega_bar = <omega>, so the total twist is unchanged.

    Returns
    -------
    psi' = psi e^{-i chi}, omega_bar (float), chi (N,)  (apply :func:`rotate_frame` with chi
    to the frame to match).
    """
    omega = np.asarray(omega, dtype=float)
    chi, omega_bar = cached_grid(omega.shape[-1]).antideriv(-omega, scale=L / TWO_PI)
    return np.asarray(psi) * np.exp(-1j * chi), float(-omega_bar), chi


# --- 4. Frenet ----------------------------------------------------------------------------------
def frenet_from_psi(psi, omega, L: float, tol: float | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Frenet curvature and torsion from (psi, omega) on an equal-arclength grid (theory 1.2).

    kappa = |psi|; with psi = kappa e^{i phi}, tau = omega + phi_s where
    phi_s = Im(conj(psi) psi_s) / kappa^2 (no phase unwrapping needed).

    Parameters
    ----------
    tol : tau is nan where kappa < tol (Frenet is undefined there); default
        1e-8 * max(kappa).
    """
    psi = np.asarray(psi, dtype=complex)
    kappa = np.abs(psi)
    tol = 1e-8 * float(kappa.max()) if tol is None else tol
    psi_s = cached_grid(psi.shape[-1]).deriv(psi, scale=TWO_PI / L)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = omega + np.imag(np.conj(psi) * psi_s) / kappa**2
    return kappa, np.where(kappa < tol, np.nan, tau)


def psi_from_frenet(kappa, tau, L: float, phi0: float = 0.0) -> tuple[np.ndarray, float]:
    """psi and a uniform omega of a frame built from the Frenet data (kappa, tau).

    With omega = omega_bar uniform, phi_s = tau - omega_bar and psi = kappa e^{i phi},
    phi(0) = phi0.  psi is periodic iff L (<tau> - omega_bar) = 2 pi m for an integer m.
    The total torsion L <tau> is in general not a multiple of 2 pi, so omega_bar cannot be
    0: we take m = round(L <tau> / 2 pi), i.e. omega_bar = <tau> - 2 pi m / L, the
    smallest uniform twist (|omega_bar| <= pi / L) that makes psi periodic.  The frame is
    then the Frenet frame rotated by -phi about T (requires kappa > 0: tau must be finite).

    Returns
    -------
    psi : (N,) complex, omega_bar : float.
    """
    kappa = np.asarray(kappa, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if not np.all(np.isfinite(tau)):
        raise ValueError("tau is not finite everywhere (kappa = 0 somewhere): the Frenet "
                         "frame is undefined there")
    grid = cached_grid(kappa.shape[-1])
    F, tau_mean = grid.antideriv(tau, scale=L / TWO_PI)
    turns = np.round(L * tau_mean / TWO_PI)
    omega_bar = float(tau_mean - TWO_PI * turns / L)
    phi = phi0 + F + turns * grid.alpha
    return kappa * np.exp(1j * phi), omega_bar


# --- 5. reconstruction --------------------------------------------------------------------------
@dataclass(frozen=True)
class Reconstruction:
    """Curve and frames rebuilt from (L, psi, omega) and the base frame/point (theory 4.1).

    Attributes
    ----------
    X : (N, 3) points on the equal-arclength grid, X[0] = X0.
    frame : (N, 3, 3) rows T, U, V (orthonormal to rounding).
    closure : max(frame_closure, tangent_closure).
    frame_closure : max |frame(2 pi) - frame(0)| (entrywise) of the integrated frame.
    tangent_closure : |<T> - shift / L| before the correction (shift = 0 for closed curves).
    """

    X: np.ndarray
    frame: np.ndarray
    closure: float
    frame_closure: float
    tangent_closure: float


#: Gauss-Legendre nodes on [0, 1] of the 4th- and 6th-order Magnus methods, and the weights
#: forming the Magnus "moments" alpha_k (in units of the cell width h) from the node values
_SQ3, _SQ15 = 3.0**0.5, 15.0**0.5
_GAUSS_NODES = {4: 0.5 + np.array([-1.0, 1.0]) * (_SQ3 / 6.0),
                6: 0.5 + np.array([-1.0, 0.0, 1.0]) * (_SQ15 / 10.0)}
_MOMENT_WEIGHTS = {4: np.array([[0.5, 0.5], [-_SQ3, _SQ3]]),
                   6: np.array([[0.0, 1.0, 0.0], [-_SQ15 / 3.0, 0.0, _SQ15 / 3.0],
                                [10.0 / 3.0, -20.0 / 3.0, 10.0 / 3.0]])}
_PHASES: dict[tuple[int, int], np.ndarray] = {}


def _moment_phases(n: int, order: int) -> np.ndarray:
    """(p, n//2 + 1) real-FFT multipliers giving the Magnus moments of a cell from f (a
    ValueError for an order other than 4 or 6)."""
    phases = _PHASES.get((n, order))
    if phases is None:
        if order not in _MOMENT_WEIGHTS:
            raise ValueError(f"Magnus order must be 4 or 6, got {order!r}")
        h = TWO_PI / n                            # f(alpha_j + c_i h) = irfft(f^ * shifts_i)
        shifts = shift_multipliers(n, _GAUSS_NODES[order][:, None] * h)
        phases = _PHASES[(n, order)] = h * (_MOMENT_WEIGHTS[order] @ shifts)
    return phases


def magnus_moments(f: np.ndarray, order: int = 6) -> np.ndarray:
    """Magnus moments of each grid cell [alpha_j, alpha_j + h] of a real periodic f (..., N).

    With f_i = f(alpha_j + c_i h) at the Gauss nodes c_i (spectral interpolation):
    order 4: alpha_1 = h (f_1 + f_2) / 2, alpha_2 = sqrt(3) h (f_2 - f_1);
    order 6: alpha_1 = h f_2, alpha_2 = sqrt(15) h (f_3 - f_1) / 3,
    alpha_3 = 10 h (f_3 - 2 f_2 + f_1) / 3  (Blanes, Casas & Ros, BIT 40, 2000).
    Returns (p, ..., N); one real FFT and one inverse (FFT phase factors), O(N log N).
    """
    n = f.shape[-1]
    phases = _moment_phases(n, order)
    shape = (phases.shape[0],) + (1,) * (f.ndim - 1) + (phases.shape[-1],)
    return irfft(rfft(f) * phases.reshape(shape), n)


_BRACKET_X = np.array([2, 0, 1, 1, 2, 0])
_BRACKET_Y = np.array([1, 2, 0, 2, 0, 1])


def _bracket(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Commutator [X, Y] of skew matrices in the coordinates (a, b, c) = (X01, X02, X12).

    For X = [[0, a, b], [-a, 0, c], [-b, -c, 0]] it is -(x cross y); x, y are (3, N).
    """
    p = x.take(_BRACKET_X, axis=0) * y.take(_BRACKET_Y, axis=0)
    return p[:3] - p[3:]


def magnus_exponent(alpha: np.ndarray) -> np.ndarray:
    """Magnus exponent Omega of each cell from its moments (:func:`magnus_moments`).

    alpha : (2, 3, N) (4th order) or (3, 3, N) (6th order) moments of the coordinates
        (A01, A02, A12) of the skew generator A of d/dalpha F = A F.
    Returns the (3, N) coordinates of Omega:
    order 4: Omega = a1 - [a1, a2] / 12;
    order 6: c1 = [a1, a2], c2 = -[a1, 2 a3 + c1] / 60,
    Omega = a1 + a3 / 12 + [-20 a1 - a3 + c1, a2 + c2] / 240.
    """
    if alpha.shape[0] == 2:
        return alpha[0] - _bracket(alpha[0], alpha[1]) / 12.0
    a1, a2, a3 = alpha
    c1 = _bracket(a1, a2)
    c2 = _bracket(a1, 2.0 * a3 + c1) / -60.0
    return a1 + a3 / 12.0 + _bracket(c1 - 20.0 * a1 - a3, a2 + c2) / 240.0


def _quaternion_table() -> np.ndarray:
    """(16, 9) table C with R.ravel() = sum_ij C[4i+j] p_i p_j, the rotation matrix of the unit
    quaternion (q0, q1, q2, q3) = (p0, -p3, p2, -p1) (the axis vector of Omega, below)."""
    def matrix(p):
        q0, q1, q2, q3 = p[0], -p[3], p[2], -p[1]
        return np.array([q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3),
                         2 * (q1 * q3 + q0 * q2), 2 * (q1 * q2 + q0 * q3),
                         q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1),
                         2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1),
                         q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3])

    e = np.eye(4)
    table = np.array([[matrix(e[i]) if i == j else
                       0.5 * (matrix(e[i] + e[j]) - matrix(e[i]) - matrix(e[j]))
                       for j in range(4)] for i in range(4)])
    return table.reshape(16, 9)


_QUATERNION = _quaternion_table()


def rotations(w: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """exp(Omega) for skew Omega = [[0, a, b], [-a, 0, c], [-b, -c, 0]], w = (a, b, c) (3, N).

    Omega rotates by t = |w| about the axis v = (-c, b, -a) (Omega v = 0), so exp(Omega) is
    the rotation of the unit quaternion (cos(t/2), sin(t/2) v / t) (Rodrigues), evaluated as
    one quadratic form (exactly orthogonal to rounding).  Returns (N, 3, 3), written into
    ``out`` (a C-contiguous (N, 3, 3) array) when given.
    """
    n = w.shape[1]
    t = np.sqrt(np.einsum("ij,ij->j", w, w)) + 1e-300
    p = np.empty((4, n))
    p[0] = np.cos(0.5 * t)
    p[1:] = w * (np.sin(0.5 * t) / t)
    out = np.empty((n, 3, 3)) if out is None else out
    np.matmul((p[:, None, :] * p[None, :, :]).reshape(16, n).T, _QUATERNION,
              out=out.reshape(n, 9))
    return out


def cumulative_product(R: np.ndarray) -> np.ndarray:
    """Prefix products P_j = R_j R_{j-1} ... R_0 of a stack R (N, 3, 3).

    Odd-even recursive scan (about 2N batched 3x3 products in 2 log2(N) ``matmul`` calls),
    finished by a Hillis-Steele scan below 16 matrices (fewer calls).
    """
    n = R.shape[0]
    if n <= 16:
        P = R.copy()
        d = 1
        while d < n:
            P[d:] = P[d:] @ P[:-d]
            d *= 2
        return P
    m = n - n % 2
    pairs = cumulative_product(np.matmul(R[1:m:2], R[0:m:2]))    # P_1, P_3, P_5, ...
    P = np.empty_like(R)
    P[1::2] = pairs
    P[0] = R[0]
    np.matmul(R[2::2], pairs[:(n - 1) // 2], out=P[2::2])       # P_2k = R_2k P_2k-1
    return P


def reconstruct(L: float, psi, omega, frame0, X0, shift=None, order: int = 6
                ) -> Reconstruction:
    """Rebuild the frames and the curve from (L, psi, omega), the base frame and base point.

    Integrates d/dalpha [T; U; V] = (L / 2 pi) M [T; U; V],
    M = [[0, k1, k2], [-k1, 0, w], [-k2, -w, 0]], with a Magnus method of ``order`` 4 or 6 per
    grid cell (Gauss-point values by spectral shifts, rotations by Rodrigues' formula, a
    parallel prefix product over the cells), so the frames are orthonormal by construction.  Then
    X = X0 + (L / 2 pi) antiderivative(T) with the closure correction of theory 4.1: the mean of
    T is removed (closed curves) or set to shift / L (z-periodic curves).

    Parameters
    ----------
    L : length (of one period).
    psi : (N,) complex kappa1 + i kappa2 on the equal-arclength grid.
    omega : (N,) twist rate, or a scalar (uniform-omega gauge).
    frame0 : (3, 3) base frame, rows T, U, V at alpha = 0.
    X0 : (3,) base point.
    shift : None (closed) or the period shift (0, 0, P).
    order : 6 (default, 3 Gauss points) or 4 (2 Gauss points).  The Magnus error is
        O(h^order); on the thesis curve at N = 256 the error in X is 2.1e-6 (order 4) and
        1.9e-9 (order 6); cost about 100 and 120 microseconds.

    Returns
    -------
    Reconstruction
    """
    psi = np.asarray(psi, dtype=complex)
    n = psi.shape[-1]
    shift = _shift_vector(shift)
    X, frame, R, mean_T = _integrate(L, psi, omega, frame0, X0, order)
    frame_closure = float(np.max(np.abs(R[n] @ frame[n - 1] - R[0])))
    if shift is None:
        mismatch = mean_T
    else:
        X += np.multiply.outer(np.arange(n) / n, shift)
        mismatch = mean_T - shift / L
    tangent_closure = float(np.sqrt(mismatch @ mismatch))
    return Reconstruction(X=X, frame=frame, closure=max(frame_closure, tangent_closure),
                          frame_closure=frame_closure, tangent_closure=tangent_closure)


def frames_and_points(L: float, psi: np.ndarray, omega, frame0, X0, order: int = 4,
                      compiled: bool = False, spectrum: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(X, frame) of a closed curve as :func:`reconstruct` gives them, without its closure
    diagnostics (the per-step path of a model: ``psi`` complex (N,), order 4 by default).

    ``compiled``: with numba, the whole reconstruction as one compiled call
    (:data:`filvtk._many_frames.ONE_FRAME`, the steps of :func:`reconstruct_many`: equal to
    the numpy code to rounding, not bitwise; a uniform ``omega`` only), from ``spectrum`` =
    fft(psi) where the caller has it; without numba, or False, the numpy code (bitwise as
    before).
    """
    kernel = ONE_FRAME.get() if compiled else None
    if kernel is None:
        X, frame, _, _ = _integrate(L, psi, omega, frame0, X0, order)
        return X, frame
    phases, constant, inv_k = _one_frame_factors(psi.shape[-1], order)
    return kernel(L / TWO_PI, np.fft.fft(psi) if spectrum is None else spectrum, float(omega),
                  np.ascontiguousarray(frame0, dtype=float),
                  np.ascontiguousarray(X0, dtype=float), phases, constant, inv_k)


@lru_cache(maxsize=16)
def _one_frame_factors(n: int, order: int) -> tuple:
    """The constant arguments of ONE_FRAME for n points and a Magnus order: the complex FFT's
    phase factors of the moments, the moments of a constant 1, Im 1/(ik) of the real FFT."""
    phases = _moment_phases(n, order)
    return full_phases(phases, n), phases[:, 0].real.copy(), cached_grid(n)._inv_ikr.imag.copy()


def _moments(L, psi, omega, order):
    """N, L / 2 pi and the Magnus moments of the generator (scaled psi.real, psi.imag, omega)."""
    n = psi.shape[-1]
    scale = L / TWO_PI
    generator = np.empty((3, n))
    generator[0], generator[1], generator[2] = psi.real, psi.imag, omega
    generator *= scale
    return n, scale, magnus_moments(generator, order)


def _integrate(L, psi, omega, frame0, X0, order):
    """X (closed: mean of T removed), frames, the cell rotations [frame0, R_0 ...] and <T>."""
    n, scale, moments = _moments(L, psi, omega, order)
    R = np.empty((n + 1, 3, 3))           # [frame0, R_0, ..., R_{N-1}]
    R[0] = frame0
    rotations(magnus_exponent(moments), out=R[1:])
    frame = cumulative_product(R[:n])     # frame_j = R_{j-1} ... R_0 frame0
    F, mean_T = cached_grid(n).antideriv(frame[:, 0, :].T, scale=scale)
    X = F.T + X0
    return X, frame, R, mean_T


def reconstruct_many(lengths, psi, omega, frames0, X0, shifts, order: int = 6, work=None,
                     spectrum=None) -> tuple[np.ndarray, np.ndarray]:
    """(X (nf, N, 3), frames (nf, N, 3, 3)) of several filaments, as :func:`reconstruct` gives
    them, without the closure diagnostics: with numba, planned batched transforms and compiled
    loops, the rotations and their prefix product one sequential loop
    (:class:`filvtk._many_frames.ManyFrames`; equal to :func:`reconstruct` to rounding: 1e-13
    at N = 1024); without numba, :func:`reconstruct` per filament (bitwise).

    lengths (nf,), psi (nf, N) complex, omega (nf,) uniform twists, frames0 (nf, 3, 3)
    orthonormal base frames, X0 (nf, 3), shifts: per filament None or the period shift;
    ``work``: the :func:`many_frames_work` of this nf, N and order, for a caller on a per-step
    path (made anew when None); ``spectrum``: fft(psi) where the caller has it (with numba the
    moments are taken from it).
    """
    nf, n = psi.shape
    if ONE_FRAME.get() is None:
        recs = [reconstruct(lengths[j], psi[j], omega[j], frames0[j], X0[j], shift=shifts[j],
                            order=order) for j in range(nf)]
        return np.stack([r.X for r in recs]), np.stack([r.frame for r in recs])
    work = many_frames_work(nf, n, order) if work is None else work
    spectrum = np.fft.fft(psi, axis=-1) if spectrum is None else spectrum
    return work(lengths, spectrum, omega, frames0, X0, work.moves(shifts))


def many_frames_work(nf: int, n: int, order: int = 6) -> ManyFrames:
    """The transforms and buffers of :func:`reconstruct_many` (with numba) for nf filaments of
    n points and a Magnus order."""
    return ManyFrames(nf, n, _moment_phases(n, order), cached_grid(n)._inv_ikr.imag)
