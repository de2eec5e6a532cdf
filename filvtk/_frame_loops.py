"""The frames of closed curves as one sequential compiled loop (numba, :mod:`filvtk.jit`).

:func:`filvtk.curve.frames_and_points` (``compiled=True``, the rod) calls :data:`POINTS` (the
Magnus moments, :data:`FRAMES` and the antiderivative of the tangent in one compiled call, its
transforms numpy's FFT through rocket-fft) when numba is installed and keeps the numpy code (the odd-even scan of batched products) otherwise;
:func:`filvtk.curve.reconstruct_many` (the vortex model) has its own two-pass form of the same
loop (:mod:`filvtk._many_frames`).  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import Kernel

__all__ = ["FRAMES", "POINTS", "ROTATION", "frames_loops", "points_loops", "rotation"]


def rotation(q0, q1, q2, q3):
    """The rotation matrix (r00, r01, ..., r22, by rows) of the unit quaternion (q0, q1, q2, q3)
    (compiled: :data:`ROTATION`, called by the compiled prefix products)."""
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),
            2.0 * (q1 * q3 + q0 * q2), 2.0 * (q1 * q2 + q0 * q3),
            q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1),
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


#: the compiled :func:`rotation`; ``_rotation`` is the name the loops call it by
ROTATION = Kernel(rotation)
_rotation = rotation


def frames_loops(moments, frames0, out):
    """Magnus exponent (order 4 or 6 by the number of moments), rotation (Rodrigues) and the
    sequential prefix product of every cell of every filament: the loop form of
    :func:`filvtk.curve.magnus_exponent`, :func:`~filvtk.curve.rotations` and
    :func:`~filvtk.curve.cumulative_product` (compiled).

    moments (p, nf, 3, N); frames0 (nf, 3, 3); out (nf, N, 3, 3) with out[f, 0] = frames0[f].
    """
    p, nf, n = moments.shape[0], moments.shape[1], moments.shape[3]
    w = np.empty(3)
    for f in range(nf):
        out[f, 0] = frames0[f]
        for j in range(n - 1):
            a10, a11, a12 = moments[0, f, 0, j], moments[0, f, 1, j], moments[0, f, 2, j]
            a20, a21, a22 = moments[1, f, 0, j], moments[1, f, 1, j], moments[1, f, 2, j]
            if p == 2:                      # Omega = a1 - [a1, a2] / 12, [x, y] = -(x cross y)
                w[0] = a10 - (a12 * a21 - a11 * a22) / 12.0
                w[1] = a11 - (a10 * a22 - a12 * a20) / 12.0
                w[2] = a12 - (a11 * a20 - a10 * a21) / 12.0
            else:
                a30, a31, a32 = moments[2, f, 0, j], moments[2, f, 1, j], moments[2, f, 2, j]
                c10, c11, c12 = a12 * a21 - a11 * a22, a10 * a22 - a12 * a20, a11 * a20 - a10 * a21
                y0, y1, y2 = 2.0 * a30 + c10, 2.0 * a31 + c11, 2.0 * a32 + c12
                c20 = (a12 * y1 - a11 * y2) / -60.0
                c21 = (a10 * y2 - a12 * y0) / -60.0
                c22 = (a11 * y0 - a10 * y1) / -60.0
                x0, x1, x2 = c10 - 20.0 * a10 - a30, c11 - 20.0 * a11 - a31, c12 - 20.0 * a12 - a32
                y0, y1, y2 = a20 + c20, a21 + c21, a22 + c22
                w[0] = a10 + a30 / 12.0 + (x2 * y1 - x1 * y2) / 240.0
                w[1] = a11 + a31 / 12.0 + (x0 * y2 - x2 * y0) / 240.0
                w[2] = a12 + a32 / 12.0 + (x1 * y0 - x0 * y1) / 240.0
            t = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) + 1e-300
            sn = np.sin(0.5 * t) / t
            q0, q1, q2, q3 = np.cos(0.5 * t), -w[2] * sn, w[1] * sn, -w[0] * sn
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(q0, q1, q2, q3)
            for c in range(3):
                f0, f1, f2 = out[f, j, 0, c], out[f, j, 1, c], out[f, j, 2, c]
                out[f, j + 1, 0, c] = r00 * f0 + r01 * f1 + r02 * f2
                out[f, j + 1, 1, c] = r10 * f0 + r11 * f1 + r12 * f2
                out[f, j + 1, 2, c] = r20 * f0 + r21 * f1 + r22 * f2


FRAMES = Kernel(frames_loops, calls={"_rotation": ROTATION})


def points_loops(scale, psi, omega, frame0, x0, phases, inv_ikr):
    """(X (N, 3), frames (N, 3, 3)) of one closed curve, as the numpy code of
    :func:`filvtk.curve.frames_and_points` computes them, in one compiled call: the Magnus
    moments of the generator scale (psi.real, psi.imag, omega) by FFT phases (``phases`` of
    :func:`filvtk.curve._moment_phases`), :func:`frames_loops`, and X = x0 + the periodic
    antiderivative of the tangent (``inv_ikr``: the grid's 1/(ik), real-FFT half)."""
    n, m, p = psi.shape[0], phases.shape[1], phases.shape[0]
    g = np.empty((3, n))
    for k in range(n):
        g[0, k] = psi[k].real * scale
        g[1, k] = psi[k].imag * scale
        g[2, k] = omega * scale
    gh = np.fft.rfft(g)
    spectra = np.empty((p, 3, m), dtype=np.complex128)
    for i in range(p):
        for r in range(3):
            for k in range(m):
                spectra[i, r, k] = gh[r, k] * phases[i, k]
    moments = np.fft.irfft(spectra, n)
    frames = np.empty((1, n, 3, 3))
    _frames(moments.reshape((p, 1, 3, n)), frame0.reshape((1, 3, 3)), frames)
    tangent = np.empty((3, n))
    for j in range(n):
        for c in range(3):
            tangent[c, j] = frames[0, j, 0, c]
    th = np.fft.rfft(tangent)
    for r in range(3):
        for k in range(m):
            th[r, k] = th[r, k] * (inv_ikr[k] * scale)
    f = np.fft.irfft(th, n)
    X = np.empty((n, 3))
    for j in range(n):
        for c in range(3):
            X[j, c] = (f[c, j] - f[c, 0]) + x0[c]
    return X, frames[0]


#: the compiled :func:`frames_loops`; ``_frames`` is the name :func:`points_loops` calls it by
_frames = frames_loops
POINTS = Kernel(points_loops, calls={"_frames": FRAMES})
