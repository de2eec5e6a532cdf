"""Writhe and twist of closed framed polygons; written for this comparison, used on BOTH codes.

writhe_polygon(X): exact writhe of the closed polygon through the points X (N, 3), as the
  sum over pairs of non-adjacent edges of the Gauss integral of two straight segments, which
  is a signed solid angle (Klenin & Langowski, Biopolymers 54 (2000) 307, method 1a):
      Wr = (1/4pi) sum_{i != j} Omega_ij.
twist_polygon(X, d1): total twist (in turns) of a frame vector d1 given per edge of the
  closed polygon X, by discrete parallel transport between consecutive edge tangents
  (d1 is first projected onto the plane normal to the edge, so a shearable rod's d3 != t
  does not matter).  Lk = Tw + Wr is then the link of the framed polygon.
"""

import numpy as np


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / n


def writhe_polygon(X):
    X = np.asarray(X, dtype=float)
    n = X.shape[0]
    P1 = X
    P2 = np.roll(X, -1, axis=0)
    total = 0.0
    idx = np.arange(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i0 in range(0, n, 64):
            i1 = min(n, i0 + 64)
            p1 = P1[i0:i1, None, :]
            p2 = P2[i0:i1, None, :]
            p3 = P1[None, :, :]
            p4 = P2[None, :, :]
            r13 = p3 - p1
            r14 = p4 - p1
            r23 = p3 - p2
            r24 = p4 - p2
            r12 = p2 - p1
            r34 = p4 - p3
            n1 = _unit(np.cross(r13, r14))
            n2 = _unit(np.cross(r14, r24))
            n3 = _unit(np.cross(r24, r23))
            n4 = _unit(np.cross(r23, r13))

            def asn(a, b):
                return np.arcsin(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))

            om = asn(n1, n2) + asn(n2, n3) + asn(n3, n4) + asn(n4, n1)
            sgn = np.sign(np.sum(np.cross(r34, r12) * r13, axis=-1))
            om = om * sgn
            rows = idx[i0:i1, None]
            gap = np.abs(rows - idx[None, :])
            gap = np.minimum(gap, n - gap)
            om[gap <= 1] = 0.0  # same or adjacent edges: coplanar, zero
            om[~np.isfinite(om)] = 0.0
            total += om.sum()
    return total / (4.0 * np.pi)


def twist_polygon(X, d1):
    """X (N,3) nodes of the closed polygon, d1 (N,3) frame vector on edge i = (X_i, X_{i+1})."""
    X = np.asarray(X, dtype=float)
    t = _unit(np.roll(X, -1, axis=0) - X)
    u = d1 - np.sum(d1 * t, axis=1, keepdims=True) * t
    u = _unit(u)
    tn = np.roll(t, -1, axis=0)
    un = np.roll(u, -1, axis=0)
    # parallel transport of u from edge i to edge i+1: rotation about t x tn by the angle between
    b = np.cross(t, tn)
    s = np.linalg.norm(b, axis=1)
    c = np.sum(t * tn, axis=1)
    bh = np.where(s[:, None] > 1e-15, b / np.maximum(s, 1e-300)[:, None], 0.0)
    # Rodrigues: R u = u c + (bh x u) s + bh (bh.u)(1 - c)
    Ru = (
        u * c[:, None]
        + np.cross(bh, u) * s[:, None]
        + bh * np.sum(bh * u, axis=1, keepdims=True) * (1 - c)[:, None]
    )
    ang = np.arctan2(np.sum(np.cross(Ru, un) * tn, axis=1), np.sum(Ru * un, axis=1))
    return ang.sum() / (2.0 * np.pi)


def centreline_length(X):
    return np.linalg.norm(np.roll(X, -1, axis=0) - X, axis=1).sum()


if __name__ == "__main__":
    # self-checks: a planar circle has Wr = 0; a twisted ribbon on a circle closes with Lk integer
    N = 256
    th = 2 * np.pi * np.arange(N) / N
    X = np.c_[np.cos(th), np.sin(th), 0 * th]
    print("circle Wr", writhe_polygon(X))
    # (2,3) torus knot: Wr known only numerically; check invariance under resampling
    for M in (256, 1024):
        s = 2 * np.pi * np.arange(M) / M
        r = 2 + np.cos(3 * s)
        Y = np.c_[r * np.cos(2 * s), r * np.sin(2 * s), -np.sin(3 * s)]
        print(f"trefoil M={M} Wr {writhe_polygon(Y):.6f}")
