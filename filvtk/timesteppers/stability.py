"""Stability of the schemes on the imaginary axis (dt sigma = i y, dispersive stiff terms).

:func:`imaginary_axis_unstable_band` works for every family through two methods of the
scheme, :meth:`~filvtk.timesteppers.Scheme.amplification` and
:meth:`~filvtk.timesteppers.Scheme.imaginary_axis_crossings`; the root-locus computations
those methods use for linear multistep and Runge-Kutta coefficients are here too.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .base import Scheme, get_scheme

__all__ = ["imaginary_axis_unstable_band", "multistep_amplification", "multistep_crossings",
           "runge_kutta_amplification", "runge_kutta_crossings", "decay_limit",
           "multistep_decay_growth", "runge_kutta_decay_growth"]


def imaginary_axis_unstable_band(scheme: str | Scheme) -> tuple[float, float] | None:
    """Interval of y > 0 where the scheme's implicit part is unstable at dt * sigma = i y.

    Computed from the root locus: the y where the stability boundary crosses the imaginary
    axis (``scheme.imaginary_axis_crossings()``) split it into pieces, and the growth factor
    ``scheme.amplification`` at one point of each piece decides it: for a multistep scheme
    the root moduli of sum_j (a_j - i y c_j) z^{s-j}, for ``rk4`` the stability function
    |R(i y)|.  ``hi`` is ``inf`` when the instability extends to infinity.  Returns the hull of
    the unstable pieces, or None when the scheme is stable (or neutral) on the whole
    imaginary axis.  Symmetric in y -> -y.

    Values: ``sbdf3`` (0, sqrt(15)/2 = 1.936), ``sbdf4`` (0, 10 sqrt(2)/3 = 4.714) (theory 7.4
    quotes 1.93 and 4.71), ``rk4`` (2 sqrt(2), inf), None for the others.
    """
    scheme = get_scheme(scheme)
    edges = sorted(set([0.0] + scheme.imaginary_axis_crossings())) + [np.inf]
    unstable = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        probe = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo + 1.0
        if scheme.amplification(probe) > 1.0 + 1e-9:
            unstable.append((lo, hi))
    if not unstable:
        return None
    return (unstable[0][0], unstable[-1][1])


# --- linear multistep: sum_j a_j u^{n+1-j} = dt sum_j c_j g^{n+1-j} ---------------------------
def multistep_amplification(a: Sequence[float], c: Sequence[float], y: float) -> float:
    """Largest root modulus of sum_j (a_j - i y c_j) z^{s-j} (implicit part, f = 0)."""
    return float(np.max(np.abs(np.roots(np.array(a) - 1j * y * np.array(c)))))


def multistep_crossings(a: Sequence[float], c: Sequence[float]) -> list[float]:
    """|y| where the boundary locus rho/sigma(e^{i theta}) crosses the imaginary axis."""
    def mu(theta):
        z = np.exp(1j * np.asarray(theta))
        return np.polyval(a, z) / np.polyval(c, z)

    theta = np.linspace(0.0, np.pi, 20001)[1:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        m = mu(theta)
        x = np.where(np.abs(m.real) > 1e-10 * (1.0 + np.abs(m)), m.real, 0.0)
    return _refine_sign_changes(theta, x, lambda th: mu(th).real, lambda th: abs(mu(th).imag),
                                lambda th: abs(mu(th)))


# --- Runge-Kutta: Butcher tableau (a, b) --------------------------------------------------------
def runge_kutta_amplification(a: Sequence[Sequence[float]], b: Sequence[float],
                              y: float) -> float:
    """|R(i y)| with the stability function R(z) = 1 + z b^T (I - z A)^{-1} 1."""
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    z = 1j * y
    return float(abs(1.0 + z * b @ np.linalg.solve(np.eye(len(b)) - z * a, np.ones(len(b)))))


def runge_kutta_crossings(a: Sequence[Sequence[float]], b: Sequence[float]) -> list[float]:
    """y where |R(i y)| crosses 1 (scanned on 1e-3 <= y <= 1e3)."""
    def excess(y):
        return runge_kutta_amplification(a, b, y) - 1.0

    ys = np.geomspace(1e-3, 1e3, 2001)
    h = np.array([excess(y) for y in ys])
    h = np.where(np.abs(h) > 1e-12, h, 0.0)
    return _refine_sign_changes(ys, h, excess, lambda y: y, lambda y: 1.0)


# --- root finding ------------------------------------------------------------------------------
def _bisect(func: Callable[[float], float], lo: float, hi: float,
            iterations: int = 60) -> float:
    """A sign change of func in [lo, hi] (func(lo) and func(hi) of opposite signs)."""
    f_lo = func(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        f_mid = func(mid)
        if (f_mid > 0) == (f_lo > 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _refine_sign_changes(grid, values, func, to_y, scale) -> list[float]:
    """Roots of func between grid points where the (zero-thresholded) values change sign."""
    nz = np.flatnonzero(values)
    flip = np.sign(values[nz[:-1]]) != np.sign(values[nz[1:]])
    out = []
    for i, j in zip(nz[:-1][flip], nz[1:][flip], strict=True):
        root = _bisect(func, grid[i], grid[j])
        if abs(func(root)) < 1e-8 * (1.0 + scale(root)):     # a zero, not a pole
            out.append(float(to_y(root)))
    return out


# --- the explicit part on the negative real axis (an explicit decay u' = -lambda u) ---------
_DECAY_LIMITS: dict[str, float] = {}          # decay_limit by scheme name


def decay_limit(growth: Callable[[float], float], name: str | None = None) -> float:
    """The largest x = lambda dt such that ``growth(x')`` (the largest growth factor per step
    of u' = -lambda u taken explicitly) stays <= 1 for every 0 < x' <= x; 0 when it grows at
    once (leapfrog), found on 1e-4 <= x <= 100 and refined by bisection (to 1e-12 of x);
    kept by the scheme's ``name`` when given."""
    if name in _DECAY_LIMITS:
        return _DECAY_LIMITS[name]
    xs = np.geomspace(1e-4, 1e2, 121)
    bad = next((i for i, x in enumerate(xs) if growth(x) > 1.0 + 1e-9), None)
    lo = xs[-1] if bad is None else xs[bad - 1] if bad > 0 else 0.0
    if bad:
        hi = xs[bad]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if growth(mid) <= 1.0 + 1e-9 else (lo, mid)
    if name is not None:
        _DECAY_LIMITS[name] = float(lo)
    return float(lo)


def multistep_decay_growth(a: Sequence[float], b: Sequence[float], x: float) -> float:
    """Largest root modulus of sum_j (a_j + x b_j) z^{s-j} (the explicit part at f = -x u/dt)."""
    return float(np.max(np.abs(np.roots(np.array(a) + x * np.array(b)))))


def runge_kutta_decay_growth(a: Sequence[Sequence[float]], b: Sequence[float],
                             x: float) -> float:
    """|R(-x)|, R the stability function of the tableau."""
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    return float(abs(1.0 - x * b @ np.linalg.solve(np.eye(len(b)) + x * a, np.ones(len(b)))))
