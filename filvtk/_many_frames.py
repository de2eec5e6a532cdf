"""The compiled branch of :func:`filvtk.curve.reconstruct_many`: the frames and points of nf
filaments with planned transforms (their own buffers, the inverse ones unscaled) and compiled
loops between them (numba, :mod:`filvtk.jit`), no numpy temporaries.

The same steps as the numpy code of :func:`filvtk.curve.reconstruct`: the Magnus moments of
each cell by spectral shifts (from the spectrum of psi, one inverse complex FFT of its products
with the phase factors: the real and imaginary parts of psi at once; a constant omega's moments
in closed form), the rotations (a vectorized loop: :func:`_cell_rotations`) and their prefix
product (:func:`_frame_products`), X = X0 + the antiderivative of T (one real FFT and
one inverse) and the period shift.  Equal to the numpy code to rounding, not bitwise.
:data:`ONE_FRAME` takes the same steps for one closed filament in one compiled call, the
transforms numpy's inside it (rocket-fft): the rod's reconstruction for its effects.
Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import C2C, C2R, R2C, Kernel
from .spectral import AXIS_2, PlanOwner, planned

__all__ = ["ManyFrames", "ONE_FRAME", "ONE_FRAME_INTO", "FRAME_FROM_MOMENTS", "full_phases"]

TWO_PI = 2.0 * np.pi


def rotation(q0, q1, q2, q3):
    """The rotation matrix (r00, r01, ..., r22, by rows) of the unit quaternion (q0, q1, q2, q3)
    (compiled: :data:`ROTATION`, called by the compiled prefix product)."""
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),
            2.0 * (q1 * q3 + q0 * q2), 2.0 * (q1 * q2 + q0 * q3),
            q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1),
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


#: the compiled :func:`rotation`; ``_rotation`` is the name the loops call it by
ROTATION = Kernel(rotation)
_rotation = rotation


def _moment_spectra(spectrum, phases, out):
    """out[p, f] = spectrum[f] phases[p]: the spectra of the Magnus moments of Re psi + i Im psi
    (a real shift applied to both parts at once)."""
    for p in range(phases.shape[0]):
        for f in range(spectrum.shape[0]):
            for j in range(spectrum.shape[1]):
                out[p, f, j] = spectrum[f, j] * phases[p, j]


def _cell_rotations(moments, constant, scale, omega, q):
    """The rotation of every cell as a unit quaternion q[0:4] (nf, N) from its Magnus moments
    (the Rodrigues rotation of the Magnus exponent, as :func:`filvtk.curve.rotations`), but
    for cos(t/2), sin(t/2)/t by their Taylor series in (t/2)^2 (exact to rounding for
    t < 1/2; q[4] = (t/2)^2 and q[5:8] = the exponent for the cells beyond, which
    :func:`_frame_products` takes by trigonometry) and constants multiplied, not divided: a
    loop without calls, vectorized (``q`` (8, nf, N)).

    The moments of the generator scale_f (Re psi, Im psi, omega_f): from those of psi,
    ``moments`` (p, nf, N) complex (order 4: p = 2, order 6: p = 3), and of a constant 1,
    ``constant`` (p,).
    """
    p, nf, n = moments.shape[0], moments.shape[1], moments.shape[2]
    re, im = np.empty((p, n)), np.empty((p, n))
    for f in range(nf):
        s = scale[f]
        b0, b1 = s * omega[f] * constant[0], s * omega[f] * constant[1]
        b2 = s * omega[f] * constant[p - 1]
        for r in range(p):                  # unit strides below: the main loop vectorizes
            for j in range(n):
                z = moments[r, f, j]
                re[r, j] = z.real * s
                im[r, j] = z.imag * s
        for j in range(n):
            a10, a11, a12 = re[0, j], im[0, j], b0
            a20, a21, a22 = re[1, j], im[1, j], b1
            if p == 2:                      # Omega = a1 - [a1, a2] / 12, [x, y] = -(x cross y)
                w0 = a10 - (a12 * a21 - a11 * a22) * (1.0 / 12.0)
                w1 = a11 - (a10 * a22 - a12 * a20) * (1.0 / 12.0)
                w2 = a12 - (a11 * a20 - a10 * a21) * (1.0 / 12.0)
            else:
                a30, a31, a32 = re[p - 1, j], im[p - 1, j], b2
                c10, c11, c12 = a12 * a21 - a11 * a22, a10 * a22 - a12 * a20, a11 * a20 - a10 * a21
                y0, y1, y2 = 2.0 * a30 + c10, 2.0 * a31 + c11, 2.0 * a32 + c12
                c20 = (a12 * y1 - a11 * y2) * (-1.0 / 60.0)
                c21 = (a10 * y2 - a12 * y0) * (-1.0 / 60.0)
                c22 = (a11 * y0 - a10 * y1) * (-1.0 / 60.0)
                x0, x1, x2 = c10 - 20.0 * a10 - a30, c11 - 20.0 * a11 - a31, c12 - 20.0 * a12 - a32
                y0, y1, y2 = a20 + c20, a21 + c21, a22 + c22
                w0 = a10 + a30 * (1.0 / 12.0) + (x2 * y1 - x1 * y2) * (1.0 / 240.0)
                w1 = a11 + a31 * (1.0 / 12.0) + (x0 * y2 - x2 * y0) * (1.0 / 240.0)
                w2 = a12 + a32 * (1.0 / 12.0) + (x1 * y0 - x0 * y1) * (1.0 / 240.0)
            y = 0.25 * (w0 * w0 + w1 * w1 + w2 * w2)
            c = 1.0 - y * (1 / 2 - y * (1 / 24 - y * (1 / 720 - y * (1 / 40320 - y * (
                1 / 3628800 - y * (1 / 479001600))))))                       # cos(t / 2)
            sn = 0.5 - y * (1 / 12 - y * (1 / 240 - y * (1 / 10080 - y * (1 / 725760 - y * (
                1 / 79833600 - y * (1 / 12454041600))))))                    # sin(t / 2) / t
            q[0, f, j], q[1, f, j], q[2, f, j], q[3, f, j] = c, -w2 * sn, w1 * sn, -w0 * sn
            q[4, f, j], q[5, f, j], q[6, f, j], q[7, f, j] = y, w0, w1, w2


def _frame_products(q, frames0, out, tangents):
    """out[f, j] = R_{j-1} ... R_0 frames0[f] (nf, N, 3, 3), R_j the rotation (Rodrigues) of
    the quaternion q[0:4, f, j] (by sin and cos of the exponent q[5:8] where the angle t exceeds
    1/2): the sequential prefix product, the frame carried in registers; ``tangents`` (nf, 3,
    N) the rows T, component first."""
    nf, n = q.shape[1], q.shape[2]
    for f in range(nf):
        g00, g01, g02 = frames0[f, 0, 0], frames0[f, 0, 1], frames0[f, 0, 2]
        g10, g11, g12 = frames0[f, 1, 0], frames0[f, 1, 1], frames0[f, 1, 2]
        g20, g21, g22 = frames0[f, 2, 0], frames0[f, 2, 1], frames0[f, 2, 2]
        for j in range(n):
            o = out[f, j]
            o[0, 0], o[0, 1], o[0, 2] = g00, g01, g02
            o[1, 0], o[1, 1], o[1, 2] = g10, g11, g12
            o[2, 0], o[2, 1], o[2, 2] = g20, g21, g22
            tangents[f, 0, j], tangents[f, 1, j], tangents[f, 2, j] = g00, g01, g02
            if j == n - 1:
                break
            q0, q1, q2, q3 = q[0, f, j], q[1, f, j], q[2, f, j], q[3, f, j]
            if q[4, f, j] >= 0.0625:
                t = np.sqrt(4.0 * q[4, f, j]) + 1e-300
                sn = np.sin(0.5 * t) / t
                q0, q1 = np.cos(0.5 * t), -q[7, f, j] * sn
                q2, q3 = q[6, f, j] * sn, -q[5, f, j] * sn
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(q0, q1, q2, q3)
            g00, g10, g20 = (r00 * g00 + r01 * g10 + r02 * g20, r10 * g00 + r11 * g10 + r12 * g20,
                             r20 * g00 + r21 * g10 + r22 * g20)
            g01, g11, g21 = (r00 * g01 + r01 * g11 + r02 * g21, r10 * g01 + r11 * g11 + r12 * g21,
                             r20 * g01 + r21 * g11 + r22 * g21)
            g02, g12, g22 = (r00 * g02 + r01 * g12 + r02 * g22, r10 * g02 + r11 * g12 + r12 * g22,
                             r20 * g02 + r21 * g12 + r22 * g22)


def _antiderivative(hat, inv_k, scale, out):
    """out = hat i inv_k scale_f: the spectrum of scale_f times the antiderivative
    (inv_k = Im 1/(ik), zero at k = 0 and Nyquist)."""
    for f in range(hat.shape[0]):
        for c in range(hat.shape[1]):
            for j in range(hat.shape[2]):
                x, h = inv_k[j] * scale[f], hat[f, c, j]
                out[f, c, j] = complex(-h.imag * x, h.real * x)


def _points(F, X0, shifts, out):
    """out[f, j] = F[f, :, j] - F[f, :, 0] + X0[f] + (j / n) shifts[f]."""
    n = F.shape[2]
    for f in range(F.shape[0]):
        for j in range(n):
            a = j / n
            for c in range(3):
                out[f, j, c] = F[f, c, j] - F[f, c, 0] + X0[f, c] + a * shifts[f, c]


def _one_frame(scale, spectrum, omega, frame0, x0, phases, constant, inv_k):
    """(X (N, 3), frames (N, 3, 3)) of one closed filament in one compiled call, the steps of
    :class:`ManyFrames` with numpy's transforms inside (rocket-fft): ``spectrum`` the FFT of
    psi, ``phases`` the complex FFT's phase factors (p, N) (not divided by N), ``inv_k`` Im
    1/(ik) of the real FFT; scale = L / 2 pi, omega the uniform twist."""
    n = phases.shape[1]
    X, frames = np.empty((n, 3)), np.empty((n, 3, 3))
    _one_frame_into(scale, spectrum, omega, frame0, x0, phases, constant, inv_k, X, frames)
    return X, frames


def _one_frame_into(scale, spectrum, omega, frame0, x0, phases, constant, inv_k, X, frames):
    """:func:`_one_frame` into the given X (N, 3) and frames (N, 3, 3) (C-contiguous): a
    compiled caller that returns them to Python makes them there (numba's boxing of a
    returned array costs about 0.5 us)."""
    p, n = phases.shape
    spectra = np.empty((p, 1, n), dtype=np.complex128)
    moments = np.empty((p, 1, n), dtype=np.complex128)
    for r in range(p):
        for j in range(n):
            spectra[r, 0, j] = spectrum[j] * phases[r, j]
    _c2c(spectra, moments, AXIS_2, False, 1.0 / n, 1)
    _frame_from_moments(scale, moments, omega, frame0, x0, constant, inv_k, X, frames)


def _frame_from_moments(scale, moments, omega, frame0, x0, constant, inv_k, X, frames):
    """The rest of :func:`_one_frame_into` from the Magnus moments of psi (p, 1, N), the
    inverse transform of its spectrum times the phase factors (a caller that transforms other
    rows at once gives them: the rod's head)."""
    n = moments.shape[2]
    q = np.empty((8, 1, n))
    _cell_rotations(moments, constant, np.full(1, scale), np.full(1, omega), q)
    tangents = np.empty((1, 4, n))
    _frame_products(q, frame0.reshape((1, 3, 3)), frames.reshape((1, n, 3, 3)), tangents)
    tangents[0, 3, :] = 0.0             # four rows transform at once (three are used)
    hat = np.empty((1, 4, n // 2 + 1), dtype=np.complex128)
    _r2c(tangents, hat, AXIS_2, True, 1.0, 1)
    anti = np.empty_like(hat)
    _antiderivative(hat, inv_k, np.full(1, scale), anti)
    F = np.empty((1, 4, n))
    _c2r(anti, F, AXIS_2, False, 1.0 / n, 1)
    _points(F, x0.reshape((1, 3)), np.zeros((1, 3)), X.reshape((1, n, 3)))


_KERNELS = {name: Kernel(fn) for name, fn in (
    ("moment_spectra", _moment_spectra), ("antiderivative", _antiderivative), ("points", _points),
    ("rotations", _cell_rotations))}
_KERNELS["products"] = Kernel(_frame_products, calls={"_rotation": ROTATION})
#: the compiled :func:`_frame_from_moments`, :func:`_one_frame_into` and :func:`_one_frame`
#: (the rod's reconstruction: ``frames_and_points``)
FRAME_FROM_MOMENTS = Kernel(_frame_from_moments, calls={
    "_cell_rotations": _KERNELS["rotations"], "_frame_products": _KERNELS["products"],
    "_antiderivative": _KERNELS["antiderivative"], "_points": _KERNELS["points"],
    "_r2c": R2C, "_c2r": C2R})
ONE_FRAME_INTO = Kernel(_one_frame_into, calls={"_frame_from_moments": FRAME_FROM_MOMENTS,
                                                "_c2c": C2C})
ONE_FRAME = Kernel(_one_frame, calls={"_one_frame_into": ONE_FRAME_INTO})
#: the names _one_frame_into calls rocket-fft's transforms by (:class:`filvtk.jit.Native`),
#: bound when it is compiled
_c2c = _r2c = _c2r = None


def full_phases(phases: np.ndarray, n: int) -> np.ndarray:
    """The real FFT's phase factors (p, n//2 + 1) extended to the complex FFT's (p, n) (the
    Nyquist factor is real)."""
    return np.ascontiguousarray(
        np.concatenate([phases, np.conj(phases[:, 1:(n + 1) // 2][:, ::-1])], axis=1))


class ManyFrames(PlanOwner):
    """The transforms, buffers and kernels of the frames of nf filaments of n points.

    Parameters
    ----------
    nf, n : filaments and points
    phases : (p, n//2 + 1) the real FFT's phase factors of the Magnus moments
        (``curve._moment_phases``); the complex FFT's are their extension to negative k (the
        Nyquist factor is real)
    inv_k : (n//2 + 1,) Im 1/(ik) of the real FFT (``Grid._inv_ikr.imag``)

    Calling it needs numba (the kernels are None without).
    """

    def __init__(self, nf: int, n: int, phases: np.ndarray, inv_k: np.ndarray):
        self.shape = (nf, n)
        self.phases = full_phases(phases, n) / n                # the inverse's 1/n
        self.constant = phases[:, 0].real.copy()                # the moments of f = 1
        self.inv_k = np.ascontiguousarray(inv_k, dtype=float)
        self.kernels = {name: kernel.get() for name, kernel in _KERNELS.items()}
        self._moves: tuple = (None, None)
        vars(self).update(self._fresh())

    def moves(self, shifts: list) -> np.ndarray:
        """(nf, 3) the period shifts (None: a zero row), kept for the same list object."""
        if self._moves[0] is not shifts:
            rows = [np.zeros(3) if sh is None else np.asarray(sh, dtype=float).reshape(3)
                    for sh in shifts]
            self._moves = (shifts, np.array(rows))
        return self._moves[1]

    def _fresh(self) -> dict:
        nf, n = self.shape
        m, p = n // 2 + 1, self.phases.shape[0]
        out = {"quaternions": np.empty((8, nf, n))}
        for name, kind, shape in (("mom", "ifft", (p, nf, n)), ("tan", "rfft", (nf, 3, n)),
                                  ("anti", "irfft", (nf, 3, m))):
            out[name], out[name + "_in"] = planned(kind, shape, n, private=True, scaled=False)
        return out

    def __call__(self, lengths, spectrum, omega, frames0, X0, shifts
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(X (nf, N, 3), frames (nf, N, 3, 3)), new arrays; arguments as reconstruct_many's
        but ``spectrum`` (nf, N) the FFT of psi and ``shifts`` (nf, 3), zero rows for closed
        filaments."""
        k = self.kernels
        nf, n = self.shape
        scale = np.asarray(lengths, dtype=float) / TWO_PI
        k["moment_spectra"](spectrum, self.phases, self.mom_in)
        k["rotations"](self.mom(), self.constant, scale, np.asarray(omega, dtype=float),
                       self.quaternions)
        frames = np.empty((nf, n, 3, 3))
        k["products"](self.quaternions, np.ascontiguousarray(frames0, dtype=float), frames,
                      self.tan_in)
        k["antiderivative"](self.tan(), self.inv_k, scale / n, self.anti_in)
        X = np.empty((nf, n, 3))
        k["points"](self.anti(), np.ascontiguousarray(X0, dtype=float), shifts, X)
        return X, frames
