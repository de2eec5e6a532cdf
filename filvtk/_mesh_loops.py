"""The rings of a filament's tube as one compiled loop (numba, :mod:`filvtk.jit`).

:func:`filvtk.mesh.tube_mesh` calls :data:`TUBE` when numba is installed and keeps its numpy
code (:func:`filvtk.mesh._transport_frame` and a matrix product per ring) otherwise; the two
agree to rounding.  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import Kernel

__all__ = ["TUBE", "tube_loops"]


def tube_loops(X, closed, radius, cos_a, sin_a, points, normals):
    """Fill ``points`` (rings * sides, 3) and ``normals`` (float32, same shape) of the tube of
    ``sides = len(cos_a)`` around the polyline ``X`` (N, 3): the loop form of
    :func:`filvtk.mesh._transport_frame` (central-difference tangents, normals parallel
    transported by the smallest rotations, a closed curve's holonomy spread evenly) and of the
    rings of :func:`filvtk.mesh.tube_mesh` (nodes 0 .. N-1, then node 0 again for a closed
    filament, or the caps at nodes 0 and N-1, their normals -t and +t)."""
    n, sides = X.shape[0], cos_a.shape[0]
    t = np.empty((n, 3))
    for i in range(n):
        if closed:
            a, b = (i + 1) % n, (i - 1) % n
        else:
            a, b = min(i + 1, n - 1), max(i - 1, 0)
        d0, d1, d2 = X[a, 0] - X[b, 0], X[a, 1] - X[b, 1], X[a, 2] - X[b, 2]
        r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        t[i, 0], t[i, 1], t[i, 2] = d0 / r, d1 / r, d2 / r
    k_axis, least = 0, np.inf
    for k in range(3):                  # the axis least aligned with the tangents
        big = 0.0
        for i in range(n):
            big = max(big, abs(t[i, k]))
        if big < least:
            k_axis, least = k, big
    u = np.empty((n, 3))
    v = np.empty((n, 3))
    for i in range(n):
        t0, t1, t2 = t[i, 0], t[i, 1], t[i, 2]
        # axis x t, with axis = e_k
        if k_axis == 0:
            a, b, c = 0.0, -t2, t1
        elif k_axis == 1:
            a, b, c = t2, 0.0, -t0
        else:
            a, b, c = -t1, t0, 0.0
        r = np.sqrt(a * a + b * b + c * c)
        a, b, c = a / r, b / r, c / r
        u[i, 0], u[i, 1], u[i, 2] = a, b, c
        v[i, 0], v[i, 1], v[i, 2] = t1 * c - t2 * b, t2 * a - t0 * c, t0 * b - t1 * a
    m = n if closed else n - 1
    theta = np.zeros(n)
    total = 0.0
    for i in range(m):
        j = (i + 1) % n
        a0, a1, a2 = t[i, 0], t[i, 1], t[i, 2]
        b0, b1, b2 = t[j, 0], t[j, 1], t[j, 2]
        k0, k1, k2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        c = a0 * b0 + a1 * b1 + a2 * b2
        u0, u1, u2 = u[i, 0], u[i, 1], u[i, 2]
        f = (k0 * u0 + k1 * u1 + k2 * u2) / (1.0 + c)
        w0 = u0 * c + (k1 * u2 - k2 * u1) + k0 * f
        w1 = u1 * c + (k2 * u0 - k0 * u2) + k1 * f
        w2 = u2 * c + (k0 * u1 - k1 * u0) + k2 * f
        delta = np.arctan2(w0 * v[j, 0] + w1 * v[j, 1] + w2 * v[j, 2],
                           w0 * u[j, 0] + w1 * u[j, 1] + w2 * u[j, 2])
        total += delta
        if i + 1 < n:
            theta[i + 1] = theta[i] + delta
    holonomy = np.arctan2(np.sin(total), np.cos(total)) if closed else 0.0
    rings = n + 1 if closed else n + 2
    for r in range(rings):
        i = r if r < n else (0 if (closed or r == n) else n - 1)
        th = theta[i] - holonomy * i / n
        ct, st = np.cos(th), np.sin(th)
        n0, n1, n2 = ct * u[i, 0] + st * v[i, 0], ct * u[i, 1] + st * v[i, 1], \
            ct * u[i, 2] + st * v[i, 2]
        t0, t1, t2 = t[i, 0], t[i, 1], t[i, 2]
        e0, e1, e2 = t1 * n2 - t2 * n1, t2 * n0 - t0 * n2, t0 * n1 - t1 * n0
        cap = 0.0 if closed or r < n else (-1.0 if r == n else 1.0)
        for s in range(sides):
            p = r * sides + s
            q0 = cos_a[s] * n0 + sin_a[s] * e0
            q1 = cos_a[s] * n1 + sin_a[s] * e1
            q2 = cos_a[s] * n2 + sin_a[s] * e2
            points[p, 0] = X[i, 0] + radius * q0
            points[p, 1] = X[i, 1] + radius * q1
            points[p, 2] = X[i, 2] + radius * q2
            if cap == 0.0:
                normals[p, 0], normals[p, 1], normals[p, 2] = q0, q1, q2
            else:
                normals[p, 0], normals[p, 1], normals[p, 2] = cap * t0, cap * t1, cap * t2


#: the compiled :func:`tube_loops` (``TUBE.get()`` is None without numba)
TUBE = Kernel(tube_loops)
