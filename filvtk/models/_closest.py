"""The closest pair of points of two sampled curves, exactly, as one compiled loop (numba).

:meth:`filvtk.models.vortex.VortexFilaments.check` needs the smallest distance between the
points of two filaments (and the periodic images of the second) every few steps.  A k-d tree
query of every point is slow there (2.5 ms at N = 1024: the nearest points are far apart
against the grid spacing, so each query visits many cells).  This kernel prunes by blocks of
consecutive points instead, on two levels (``COARSE`` and ``FINE`` points a block), each block
bounded by the sphere about its middle point: the pairs of a pair of blocks are looked at only
where the two spheres can hold a pair closer than the best found so far.  The result is the
exact minimum, the distance computed as the k-d tree computes it (sqrt of dx^2 + dy^2 + dz^2),
the lowest point index of the first curve on a tie.  Without numba the vortex model keeps its
k-d tree.  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from ..jit import Kernel

__all__ = ["COARSE", "FINE", "CLOSEST", "closest_points"]

#: points a block on the two levels (COARSE a multiple of FINE)
COARSE, FINE = 64, 8


def _spheres(x, moves, block):
    """Centres (middle point of each block of x plus each row of moves) (nm, nb, 3) and radii
    (nb,) of the blocks of ``block`` consecutive points of x (n, 3)."""
    n = x.shape[0]
    nb = (n + block - 1) // block
    centres, radii = np.empty((moves.shape[0], nb, 3)), np.empty(nb)
    for b in range(nb):
        lo, hi = b * block, min((b + 1) * block, n)
        c = (lo + hi) // 2
        r2 = 0.0
        for i in range(lo, hi):
            d0, d1, d2 = x[i, 0] - x[c, 0], x[i, 1] - x[c, 1], x[i, 2] - x[c, 2]
            r2 = max(r2, d0 * d0 + d1 * d1 + d2 * d2)
        radii[b] = np.sqrt(r2) * (1.0 + 1e-12)
        for m in range(moves.shape[0]):
            for a in range(3):
                centres[m, b, a] = x[c, a] + moves[m, a]
    return centres, radii


def _gap(ca, cb, p, q, m):
    """|ca[0, p] - cb[m, q]|."""
    d0, d1, d2 = ca[0, p, 0] - cb[m, q, 0], ca[0, p, 1] - cb[m, q, 1], ca[0, p, 2] - cb[m, q, 2]
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


_SPHERES, _GAP = Kernel(_spheres).get(), Kernel(_gap).get()   # called compiled, as below


def closest_points(xa, xb, shifts, coarse, fine):
    """(d, i, j, m): the smallest distance d = |xa[i] - (xb[j] + shifts[m])| over all i, j and
    images m (compiled).

    xa (na, 3), xb (nb, 3), shifts (ns, 3) the images of xb (a row of zeros: xb itself);
    coarse, fine: points a block on the two levels (coarse a multiple of fine).
    """
    na, nb, ns = xa.shape[0], xb.shape[0], shifts.shape[0]
    zero = np.zeros((1, 3))
    ca, ra = _SPHERES(xa, zero, coarse)
    cb, rb = _SPHERES(xb, shifts, coarse)
    fa, sa = _SPHERES(xa, zero, fine)
    fb, sb = _SPHERES(xb, shifts, fine)
    best = np.inf                                  # the centres are points: upper bounds
    for m in range(ns):
        for p in range(ra.shape[0]):
            for q in range(rb.shape[0]):
                best = min(best, _GAP(ca, cb, p, q, m))
    best2, bi, bj, bm = np.inf, 0, 0, 0
    per = coarse // fine
    for m in range(ns):
        for p in range(ra.shape[0]):
            for q in range(rb.shape[0]):
                if _GAP(ca, cb, p, q, m) - ra[p] - rb[q] > best:
                    continue
                for p2 in range(p * per, min((p + 1) * per, sa.shape[0])):
                    for q2 in range(q * per, min((q + 1) * per, sb.shape[0])):
                        if _GAP(fa, fb, p2, q2, m) - sa[p2] - sb[q2] > best:
                            continue
                        for i in range(p2 * fine, min((p2 + 1) * fine, na)):
                            for j in range(q2 * fine, min((q2 + 1) * fine, nb)):
                                d0 = xa[i, 0] - (xb[j, 0] + shifts[m, 0])
                                d1 = xa[i, 1] - (xb[j, 1] + shifts[m, 1])
                                d2 = xa[i, 2] - (xb[j, 2] + shifts[m, 2])
                                r = d0 * d0 + d1 * d1 + d2 * d2
                                if r < best2 or (r == best2 and i < bi):
                                    best2, bi, bj, bm = r, i, j, m
                                    best = min(best, np.sqrt(r))
    return np.sqrt(best2), bi, bj, bm


CLOSEST = Kernel(closest_points)
