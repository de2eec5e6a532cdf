"""The contact's neighbour search as one compiled call (numba, :mod:`filvtk.jit`): the point
pairs within a cut-off that may interact, by a cell list.

:func:`filvtk.effects.contact.contact_pairs` calls :data:`CELL_PAIRS` when numba is installed
and keeps its k-d tree (scipy.spatial, 0.3-0.5 s to import) otherwise.  Both give the same
pairs in the same (sorted) order.  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import Kernel

__all__ = ["CELL_PAIRS", "cell_pairs"]


def cell_pairs(X, cutoff, exclude, n):
    """The pairs (p < q) with |X_p - X_q| <= cutoff that may interact, (K, 2) sorted by (p, q).

    ``X`` (M, 3) holds M / n rods of ``n`` nodes each, one after the other.  Two nodes of rod r
    interact when their periodic index distance exceeds ``exclude[r]``; nodes of two rods
    always do.  The points are sorted by their cell (side ``cutoff``, or more for points
    spread over more than 2^19 cut-offs); the 27 cells around a point hold all its partners,
    each cell's points found from its key (a table of the cells' first points where the box
    holds few cells, else a binary search).  O(M log M) for rods at equal arclength.  Raises
    ValueError for a point that is not finite (as the k-d tree does).
    """
    m = X.shape[0]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for p in range(m):
        for a in range(3):
            x = X[p, a]
            if not np.isfinite(x):
                raise ValueError("a point is not finite")
            lo[a], hi[a] = min(lo[a], x), max(hi[a], x)
    side = max(cutoff, (hi - lo).max() / 2**19)     # at most 2^19 cells a side: int64 keys
    dims = np.empty(3, dtype=np.int64)
    for a in range(3):
        dims[a] = np.int64((hi[a] - lo[a]) / side) + 1
    cells = np.empty((m, 3), dtype=np.int64)
    keys, rod, node = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), \
        np.empty(m, dtype=np.int64)
    for p in range(m):
        rod[p], node[p] = p // n, p % n
        for a in range(3):
            cells[p, a] = min(np.int64((X[p, a] - lo[a]) / side), dims[a] - 1)
        keys[p] = (cells[p, 0] * dims[1] + cells[p, 1]) * dims[2] + cells[p, 2]
    order = np.argsort(keys, kind="mergesort")
    ranked = keys[order]
    dense = dims[0] * dims[1] * dims[2] <= 64 * m + 4096     # each cell's start by its key
    if dense:
        start = np.searchsorted(ranked, np.arange(dims[0] * dims[1] * dims[2] + 1))
    cut2 = cutoff * cutoff
    out = np.empty((8 * m + 16, 2), dtype=np.int64)
    found = np.empty(m, dtype=np.int64)
    k = 0
    for p in range(m):
        rp, np_ = rod[p], node[p]
        count = 0
        for dx in range(-1, 2):
            cx = cells[p, 0] + dx
            if cx < 0 or cx >= dims[0]:
                continue
            for dy in range(-1, 2):
                cy = cells[p, 1] + dy
                if cy < 0 or cy >= dims[1]:
                    continue
                for dz in range(-1, 2):
                    cz = cells[p, 2] + dz
                    if cz < 0 or cz >= dims[2]:
                        continue
                    key = (cx * dims[1] + cy) * dims[2] + cz
                    first = start[key] if dense else np.searchsorted(ranked, key)
                    for s in range(first, m):
                        if ranked[s] != key:
                            break
                        q = order[s]
                        if q <= p:
                            continue
                        if rod[q] == rp:
                            gap = abs(node[q] - np_)
                            if min(gap, n - gap) <= exclude[rp]:
                                continue
                        d0, d1, d2 = X[p, 0] - X[q, 0], X[p, 1] - X[q, 1], X[p, 2] - X[q, 2]
                        if d0 * d0 + d1 * d1 + d2 * d2 <= cut2:
                            c = count                 # insertion: found[:count] sorted
                            while c > 0 and found[c - 1] > q:
                                found[c] = found[c - 1]
                                c -= 1
                            found[c] = q
                            count += 1
        if k + count > out.shape[0]:
            grown = np.empty((2 * (k + count), 2), dtype=np.int64)
            grown[:k] = out[:k]
            out = grown
        for c in range(count):
            out[k, 0], out[k, 1] = p, found[c]
            k += 1
    return out[:k].copy()


#: the compiled :func:`cell_pairs`
CELL_PAIRS = Kernel(cell_pairs)
