"""The Biot-Savart pair sums as loops, compiled by numba (:mod:`filvtk.jit`).

:func:`filvtk.effects.biot_savart._blocked_sum` calls :data:`PAIR_LOOPS` when numba is
installed and keeps its numpy code (BLAS products, bitwise main's) otherwise.  Imports only
numpy.
"""

from __future__ import annotations

import numpy as np

from ..jit import Kernel

__all__ = ["PAIR_LOOPS", "pair_loops"]


def pair_loops(x, a, delta2, shift, n, images, out):
    """The pair sums of :func:`filvtk.effects.biot_savart._pair_sum` as loops (compiled by
    numba; targets = sources).

    x, a : (3, S) points and weights A = Gamma ds T of all filaments (n points each);
    out (3, S) = sum_j sum_m g A_j x (x_i - x_j - (w_ij + m) e) with w_ij the window offset of
    :func:`filvtk.effects.biot_savart._window` (within each filament's index) and m over
    ``images``; e = ``shift`` (zero for closed filaments: then w does not matter).  The
    coincident pair gives exactly 0.
    """
    total = x.shape[1]
    half = n // 2
    x0, x1, x2 = x[0], x[1], x[2]
    a0, a1, a2 = a[0], a[1], a[2]
    for i in range(total):
        ti = i % n
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for part in range(3):            # source index ranges of window offset w = 1, 0, -1
            if part == 0:
                lo, hi, w = 0, ti - half + 1, 1.0
            elif part == 1:
                lo, hi, w = max(ti - half + 1, 0), min(ti + half + 1, n), 0.0
            else:
                lo, hi, w = ti + half + 1, n, -1.0
            if hi <= lo:
                continue
            for m in images:
                o = w + m
                y0 = x0[i] - o * shift[0]
                y1 = x1[i] - o * shift[1]
                y2 = x2[i] - o * shift[2]
                for b in range(0, total, n):
                    for j in range(b + lo, b + hi):
                        r0 = y0 - x0[j]
                        r1 = y1 - x1[j]
                        r2 = y2 - x2[j]
                        q = r0 * r0 + r1 * r1 + r2 * r2 + delta2
                        g = 1.0 / (q * np.sqrt(q))
                        s0 += g * (a1[j] * r2 - a2[j] * r1)
                        s1 += g * (a2[j] * r0 - a0[j] * r2)
                        s2 += g * (a0[j] * r1 - a1[j] * r0)
        out[0, i] = s0
        out[1, i] = s1
        out[2, i] = s2


PAIR_LOOPS = Kernel(pair_loops, fastmath={"reassoc", "contract"})
