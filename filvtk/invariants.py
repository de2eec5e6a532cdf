"""Geometric invariants of filaments: length, twist, writhe, linking number, separations.

theory section 5.6: Tw = (1/2 pi) oint omega ds, Wr by the Gauss double integral,
Lk = Tw + Wr (Calugareanu-White); the Gauss linking number of two closed curves.  Imports only
numpy (and scipy.spatial, where a k-d tree is used).
"""

from __future__ import annotations

import numpy as np

from ._pair_loops import PAIRS
from .curve import TWO_PI, _points, cached_grid, tangent_vectors

__all__ = ["length", "total_twist", "writhe", "writhe_and_separation", "writhe_polygon", "link",
           "linking_number", "linking_number_polygon", "min_nonlocal_distance",
           "min_distance_between", "min_separation"]

#: entries per block of the O(N^2) pair sums (bounds the temporary memory to a few MB)
_BLOCK_ENTRIES = 1 << 18


def _row_blocks(n: int, width: int):
    rows = max(1, _BLOCK_ENTRIES // max(width, 1))
    for start in range(0, n, rows):
        yield start, min(n, start + rows)


def length(X, shift=None) -> float:
    """Length of a closed (or, with ``shift``, one period of a z-periodic) curve.

    X is (N, 3) at the uniform parameter alpha_j = 2 pi j / N with any speed:
    L = 2 pi <|X_alpha|>, X_alpha spectral (spectrally accurate for smooth curves).
    """
    _, sa = tangent_vectors(_points(X), shift)
    return float(TWO_PI * np.mean(sa))


def total_twist(omega, L: float) -> float:
    """Tw = (1/2 pi) oint omega ds on an equal-arclength grid (omega (N,) or a scalar)."""
    return float(L * np.mean(omega) / TWO_PI)


def writhe(X, T=None, L: float | None = None, kink_correction: bool = True) -> float:
    """Writhe of a closed curve by the Gauss double integral (theory 5.6).

    Wr = (1/4 pi) oint oint (X_a(a) x X_a(b)) . (X(a) - X(b)) / |X(a) - X(b)|^3 da db, by the
    trapezoid rule on the sample grid with the diagonal set to 0 (the integrand's limit).

    Parameters
    ----------
    X : (N, 3) points of a closed curve at alpha_j = 2 pi j / N (any speed).
    T : optional (N, 3) unit tangents on an equal-arclength grid (then X_alpha = L T / 2 pi);
        by default X_alpha is the spectral derivative of X.
    L : length, needed with T (computed when omitted).
    kink_correction : the integrand behaves like C(a) |b - a| near the diagonal, with
        C = (X_a x X_aa) . X_aaa / (12 s_a^3) (= kappa^2 tau s_a^3 / 12), which makes the
        plain rule O(h^2).  The correction adds the leading Euler-Maclaurin term of that kink,
        h^3 / (288 pi) sum_a (X_a x X_aa) . X_aaa / s_a^3, so the error becomes O(h^4).

    Notes
    -----
    Cost O(N^2): one compiled loop over the pairs (:mod:`filvtk._pair_loops`) where numba is
    installed, else vectorized in blocks of rows (BLAS products); fine for N <= a few thousand.
    """
    X = _points(X)
    D = _alpha_derivative(X, T, L)
    kernel = PAIRS.get()
    total = (kernel(np.ascontiguousarray(X), D, X.shape[0])[0] if kernel is not None
             else _gauss_sum(X, D))
    return _writhe(total, D, kink_correction)


def writhe_and_separation(X, T=None, L: float | None = None, exclude: int = 0
                          ) -> tuple[float, float]:
    """(:func:`writhe`, :func:`min_nonlocal_distance`) of a closed curve: with the compiled
    kernels (:mod:`filvtk.jit`) both from one pass over the pairs (the frame diagnostics of a
    rod), else the two functions."""
    kernel = PAIRS.get()
    if kernel is None:
        return writhe(X, T, L), min_nonlocal_distance(X, exclude)
    X = _points(X)
    D = _alpha_derivative(X, T, L)
    total, separation = kernel(np.ascontiguousarray(X), D, int(exclude))
    return _writhe(total, D, True), float(separation)


def _alpha_derivative(X: np.ndarray, T, L: float | None) -> np.ndarray:
    """X_alpha (N, 3): spectral, or L T / 2 pi from unit tangents on an equal-arclength grid."""
    if T is None:
        return np.ascontiguousarray(tangent_vectors(X)[0].T)
    L = length(X) if L is None else L
    return np.ascontiguousarray(np.asarray(T, dtype=float) * (L / TWO_PI))


def _gauss_sum(X: np.ndarray, D: np.ndarray) -> float:
    """sum over i != j of (X_i - X_j) . (D_i x D_j) / |X_i - X_j|^3, vectorized in blocks of
    rows (BLAS products)."""
    n = X.shape[0]
    Xc = X - X.mean(axis=0)
    # numerator_ij = (X_i - X_j) . (D_i x D_j) and d2_ij = |X_i - X_j|^2, each one product:
    # rows [X_i x D_i, D_i] . [D_j, X_j x D_j] and [X_i, |X_i|^2, 1] . [-2 X_j, 1, |X_j|^2]
    XD = np.cross(Xc, D)
    sq = np.einsum("ij,ij->i", Xc, Xc)
    left_n, right_n = np.hstack([XD, D]), np.hstack([D, XD]).T
    left_d = np.hstack([Xc, sq[:, None], np.ones((n, 1))])
    right_d = np.vstack([-2.0 * Xc.T, np.ones((1, n)), sq[None, :]])
    total = 0.0
    for i0, i1 in _row_blocks(n, n):
        numerator = left_n[i0:i1] @ right_n
        d2 = left_d[i0:i1] @ right_d
        rows = np.arange(i0, i1)
        d2[rows - i0, rows] = np.inf
        r = np.sqrt(d2)
        r *= d2
        numerator /= r
        total += float(numerator.sum())
    return total


def _writhe(total: float, D: np.ndarray, kink_correction: bool) -> float:
    """The writhe from the Gauss double sum ``total`` (see :func:`writhe`)."""
    h = TWO_PI / D.shape[0]
    wr = total * h * h / (2.0 * TWO_PI)
    if kink_correction:
        g = cached_grid(D.shape[0])
        (a0, a1, a2), Da = D.T, g.deriv(D.T)
        (b0, b1, b2), (c0, c1, c2) = Da, g.deriv(Da)
        triple = (a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1 + (a0 * b1 - a1 * b0) * c2
        sa = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        wr += h**3 / (288.0 * np.pi) * float(np.sum(triple / sa**3))
    return wr


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", a, b)


def _triangle_solid_angle(a, b, c, na, nb, nc) -> np.ndarray:
    """Signed solid angle of the triangle (a, b, c) seen from 0 (Van Oosterom & Strackee)."""
    top = _dot(a, np.cross(b, c))
    bottom = na * nb * nc + _dot(a, b) * nc + _dot(a, c) * nb + _dot(b, c) * na
    return 2.0 * np.arctan2(top, bottom)


def _segment_pair_writhe(P1, P2, P3, P4) -> np.ndarray:
    """Gauss integral (times 4 pi) of the segments P1 -> P2 and P3 -> P4, exactly.

    The directions P(u) - Q(v) sweep the planar quadrilateral A B C D with A = P1 - P3,
    B = P2 - P3, C = P2 - P4, D = P1 - P4, whose oriented solid angle (two triangles) is
    minus the Gauss integral.  The arctan2 form stays accurate for nearly coplanar segments,
    where the arcsin form of Klenin & Langowski loses half the digits.
    """
    A, B, C, D = P1 - P3, P2 - P3, P2 - P4, P1 - P4
    nA, nB, nC, nD = (np.sqrt(_dot(v, v)) for v in (A, B, C, D))
    return -(_triangle_solid_angle(A, B, C, nA, nB, nC)
             + _triangle_solid_angle(A, C, D, nA, nC, nD))


def writhe_polygon(X) -> float:
    """Exact writhe of the closed polygon through the points X (N, 3).

    Wr = (1/4 pi) sum over pairs of non-adjacent edges of the Gauss integral of the two
    straight edges, which is a signed solid angle (Levitt 1983; Klenin & Langowski,
    Biopolymers 54 (2000), method 1a), evaluated as two Van Oosterom-Strackee triangles.
    As a quadrature of a smooth curve it converges like O(h^2).  Cost O(N^2), in blocks.
    """
    X = _points(X)
    n = X.shape[0]
    nxt = np.roll(X, -1, axis=0)
    total = 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        for i0, i1 in _row_blocks(n, 8 * n):
            rows = np.arange(i0, i1)
            omega = _segment_pair_writhe(X[i0:i1, None], nxt[i0:i1, None], X[None], nxt[None])
            gap = np.abs(rows[:, None] - np.arange(n)[None, :])
            omega[np.minimum(gap, n - gap) <= 1] = 0.0
            total += float(np.sum(omega))
    return total / (2.0 * TWO_PI)


def _derivative(X: np.ndarray, T, L: float | None) -> np.ndarray:
    """X_alpha (N, 3): from unit tangents on an equal-arclength grid (L T / 2 pi), else
    spectral."""
    if T is None:
        return tangent_vectors(X)[0].T
    L = length(X) if L is None else L
    return np.asarray(T, dtype=float) * (L / TWO_PI)


def linking_number(X1, X2, T1=None, T2=None, L1: float | None = None,
                   L2: float | None = None) -> float:
    """Gauss linking number of two disjoint closed curves (an integer for closed curves).

    Lk = (1/4 pi) oint oint (X1_a(a) x X2_a(b)) . (X1(a) - X2(b)) / |X1(a) - X2(b)|^3 da db,
    the integrand of :func:`writhe` between two curves (so that the linking number of a curve
    and its ribbon partner X + eps U is Tw + Wr), by the trapezoid rule: smooth and periodic,
    hence spectrally accurate while the curves are many grid spacings apart.

    Parameters
    ----------
    X1, X2 : (N1, 3), (N2, 3) points of the two curves at alpha_j = 2 pi j / N (any speed).
    T1, T2, L1, L2 : optional unit tangents on equal-arclength grids and the lengths (then
        X_alpha = L T / 2 pi); by default X_alpha is spectral.

    Notes
    -----
    O(N1 N2), in blocks of rows: the numerator and the distances are each one matrix product.
    """
    X1, X2 = _points(X1), _points(X2)
    D1, D2 = _derivative(X1, T1, L1), _derivative(X2, T2, L2)
    centre = 0.5 * (X1.mean(axis=0) + X2.mean(axis=0))
    A, B = X1 - centre, X2 - centre
    # (A_i - B_j) . (D1_i x D2_j) = (A_i x D1_i) . D2_j + D1_i . (B_j x D2_j)
    left_n, right_n = np.hstack([np.cross(A, D1), D1]), np.hstack([D2, np.cross(B, D2)]).T
    sa, sb = np.einsum("ij,ij->i", A, A), np.einsum("ij,ij->i", B, B)
    left_d = np.hstack([A, sa[:, None], np.ones((len(A), 1))])
    right_d = np.vstack([-2.0 * B.T, np.ones((1, len(B))), sb[None, :]])
    total = 0.0
    for i0, i1 in _row_blocks(len(A), len(B)):
        d2 = left_d[i0:i1] @ right_d
        numerator = left_n[i0:i1] @ right_n
        numerator /= d2 * np.sqrt(d2)
        total += float(numerator.sum())
    return total * (TWO_PI / len(A)) * (TWO_PI / len(B)) / (2.0 * TWO_PI)


def linking_number_polygon(X1, X2) -> float:
    """Exact Gauss linking number of two disjoint closed polygons through the points X1, X2.

    The sum over all pairs of edges of their Gauss integrals, each a signed solid angle
    (as :func:`writhe_polygon`), divided by 4 pi: an integer to round-off for any polygons
    that do not intersect.  An independent check of :func:`linking_number`.  O(N1 N2).
    """
    X1, X2 = _points(X1), _points(X2)
    n1, n2 = np.roll(X1, -1, axis=0), np.roll(X2, -1, axis=0)
    total = 0.0
    for i0, i1 in _row_blocks(len(X1), 8 * len(X2)):
        total += float(np.sum(_segment_pair_writhe(X1[i0:i1, None], n1[i0:i1, None],
                                                   X2[None], n2[None])))
    return total / (2.0 * TWO_PI)


def link(omega, L: float, X, T=None) -> float:
    """Linking number Lk = Tw + Wr of a framed closed curve (integer for a smooth frame)."""
    return total_twist(omega, L) + writhe(X, T, L)


def _index_gap(i: np.ndarray, j: np.ndarray, n: int, closed: bool) -> np.ndarray:
    gap = np.abs(i - j)
    return np.minimum(gap, n - gap) if closed else gap


def _brute_min_distance(X: np.ndarray, exclude: int, closed: bool) -> float:
    n = X.shape[0]
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    idx = np.arange(n)
    d[_index_gap(idx[:, None], idx[None, :], n, closed) <= exclude] = np.inf
    return float(d.min())


def min_nonlocal_distance(X, exclude: int, closed: bool = True) -> float:
    """min |X_i - X_j| over pairs more than ``exclude`` points apart along the curve.

    The index distance is periodic for closed curves (min(|i - j|, N - |i - j|)).  Returns
    inf when no such pair exists.  O(N log N) with a k-d tree: pairs within a radius r are
    queried with r doubling from the median point spacing up to the distance of the nearest
    pair at index distance exclude + 1 (which bounds the answer); brute force for N <= 64.
    """
    X = _points(X)
    n = X.shape[0]
    exclude = int(exclude)
    far = exclude + 1
    if (closed and far > n // 2) or (not closed and far >= n):
        return float("inf")
    if n <= 64:
        return _brute_min_distance(X, exclude, closed)
    partner = np.roll(X, -far, axis=0) if closed else X[far:]
    bound = float(np.min(np.linalg.norm(partner - X[:len(partner)], axis=1)))
    from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.5 s

    tree = cKDTree(X)
    spacing = float(np.median(np.linalg.norm(np.diff(X, axis=0), axis=1)))
    radius = min(bound, max(spacing, 1e-300))
    while True:
        pairs = tree.query_pairs(radius, output_type="ndarray")
        if len(pairs):
            keep = _index_gap(pairs[:, 0], pairs[:, 1], n, closed) > exclude
            if keep.any():
                p = pairs[keep]
                return float(np.min(np.linalg.norm(X[p[:, 0]] - X[p[:, 1]], axis=1)))
        if radius >= bound:
            return bound
        radius = min(2.0 * radius, bound)


def min_distance_between(X1, X2) -> float:
    """Minimum distance between the points of two filaments (k-d tree, O(N log N))."""
    X1 = np.asarray(X1, dtype=float)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(np.asarray(X2, dtype=float)).query(X1, k=1)
    return float(np.min(d))


def min_separation(X, exclude: int) -> float:
    """Closest approach of distant points of several closed filaments: within one filament
    (more than ``exclude`` points apart along it, :func:`min_nonlocal_distance`) or on two
    different ones (:func:`min_distance_between`)."""
    X = [np.asarray(x, dtype=float) for x in X]
    best = min(min_nonlocal_distance(x, exclude) for x in X)
    for a in range(len(X)):
        for b in range(a + 1, len(X)):
            best = min(best, min_distance_between(X[a], X[b]))
    return float(best)
