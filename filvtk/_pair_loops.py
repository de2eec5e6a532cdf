"""The O(N^2) pair sums of a frame's diagnostics as one compiled loop (numba, :mod:`filvtk.jit`).

:func:`filvtk.invariants.writhe_and_separation` calls :data:`PAIRS` when numba is installed
(the writhe's Gauss double sum and the closest distant pair of one closed rod, in one pass over
the pairs i < j) and keeps the numpy code (BLAS products for the sum, a k-d tree for the
distance) otherwise.  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import Kernel

__all__ = ["PAIRS", "pair_loops"]


def pair_loops(X, D, exclude):
    """(sum over i != j of (X_i - X_j) . (D_i x D_j) / |X_i - X_j|^3, min |X_i - X_j| over the
    pairs more than ``exclude`` points apart around the closed curve; inf when there is none).

    X, D (N, 3): the points and X_alpha.  The summand is symmetric in i and j, so the pairs
    i < j are summed once and doubled.  Pair (i, j > i) is distant when
    exclude < j - i < N - exclude; each inner loop has no branch, so that it vectorizes.
    """
    n = X.shape[0]
    total = 0.0
    best2 = np.inf
    for i in range(n - 1):
        x0, x1, x2 = X[i, 0], X[i, 1], X[i, 2]
        d0, d1, d2 = D[i, 0], D[i, 1], D[i, 2]
        row = 0.0
        for j in range(i + 1, n):
            r0, r1, r2 = x0 - X[j, 0], x1 - X[j, 1], x2 - X[j, 2]
            e0, e1, e2 = D[j, 0], D[j, 1], D[j, 2]
            num = r0 * (d1 * e2 - d2 * e1) + r1 * (d2 * e0 - d0 * e2) + r2 * (d0 * e1 - d1 * e0)
            q = r0 * r0 + r1 * r1 + r2 * r2
            row += num / (q * np.sqrt(q))
        total += row
        for j in range(i + exclude + 1, min(n, i + n - exclude)):
            r0, r1, r2 = x0 - X[j, 0], x1 - X[j, 1], x2 - X[j, 2]
            best2 = min(best2, r0 * r0 + r1 * r1 + r2 * r2)
    return 2.0 * total, np.sqrt(best2)


#: the compiled :func:`pair_loops` (``PAIRS.get()`` is None without numba)
PAIRS = Kernel(pair_loops, fastmath={"reassoc", "contract"})
