"""The periodic tension problem of an inextensible rod (theory 5): (d_ss - |psi|^2) Lambda = rhs,
solved by preconditioned conjugate gradients with a warm start extrapolated in time."""

from __future__ import annotations

import math

import numpy as np

from ..jit import C2R, R2C, Kernel
from ..spectral import AXIS_0, AXIS_1, Grid, PlanOwner, irfft, rfft
from .base import TWO_PI

__all__ = ["TensionSolver", "SOLVE"]


def _squares(z: np.ndarray) -> np.ndarray:
    """(Re z_0^2, Im z_0^2, Re z_1^2, ...) of a complex array, as one real array."""
    z = z.view(np.float64)
    return z * z


class TensionSolver(PlanOwner):
    """Periodic tension problem (d_ss - V) Lambda = rhs, V = |psi|^2 >= 0, by preconditioned CG.

    The SPD form (-d_ss + V) Lambda = -rhs is solved with the Fourier-diagonal preconditioner
    (-d_ss + <V>).  The initial guess extrapolates the last DEPTH solutions in time (or
    repeats the last one), so that a time step of the clover needs 1.5 to 3 iterations.  One
    real FFT and one (batched) inverse per iteration; the preconditioned dot product by
    Parseval.  ``tol`` bounds the residual relative to the right-hand side: against 1e-9, 1e-8
    moves the clover's final writhe by 3e-8 (halving dt moves it by ~1e-4) and saves a third
    of the iterations.
    """

    #: number of earlier solutions the initial guess extrapolates from
    DEPTH = 3

    def __init__(self, grid: Grid, length: float, tol: float = 1e-8, max_iter: int = 300):
        n = grid.n
        self.n, self.tol2, self.max_iter = n, tol * tol, max_iter
        ks = (TWO_PI / length) * grid.kr
        self.ks2 = ks * ks
        self.iks = 1j * (TWO_PI / length) * grid.kr_odd
        self.weights = np.full(grid.kr.size, 2.0 / n)
        self.weights[0] = 1.0 / n
        if n % 2 == 0:
            self.weights[-1] = 1.0 / n
        self.history = np.zeros((self.DEPTH, n))          # the last solutions, newest first
        self.times = np.full(self.DEPTH, np.nan)            # and their times
        self.iterations = 0
        self._buf = np.zeros((2, grid.kr.size), dtype=complex)
        self._fast = self._fresh()["_fast"]

    def _fresh(self) -> dict:
        """The compiled solve (its FFTs inside, :func:`_solve`), None without numba."""
        return {"_fast": SOLVE.get()}

    def compiled_arguments(self, t: float | None, store: bool) -> tuple:
        """The arguments of the compiled :func:`_solve` after (v, rhs): the time (nan for
        None), ``store``, and this solver's history, times, operators and tolerance (the
        history and times updated in place by the call)."""
        return (math.nan if t is None else t, store, self.history, self.times, self.ks2,
                self.iks, self.weights, self.tol2, self.max_iter)

    def guess(self, t: float | None) -> np.ndarray:
        """Initial guess at time t: Lagrange extrapolation of the last solutions in time (when
        they are at distinct earlier times, not too far back), else the last solution."""
        ts = self.times.tolist()
        if t is None or not 0.0 < t - ts[0] <= 1.5 * (ts[0] - ts[1]) \
                or not all(a > b for a, b in zip(ts[:-1], ts[1:], strict=True)):
            return self.history[0].copy()
        weights = [math.prod((t - tj) / (ti - tj) for j, tj in enumerate(ts) if j != i)
                   for i, ti in enumerate(ts)]
        return np.asarray(weights) @ self.history

    def solve(self, v: np.ndarray, rhs: np.ndarray, t: float | None = None,
              store: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(Lambda, Lambda_s) for the current V and rhs; ``store`` records it (time t) for the
        next initial guess.  The iterate is kept as its spectrum only; the preconditioned
        residual norm sum w_k M_k |r_k|^2 is one dot product of the residual's spectrum, seen as
        real pairs, with the weights w M repeated."""
        if self._fast is not None:
            x, x_s, self.iterations = self._fast(v, rhs, *self.compiled_arguments(t, store))
            return x, x_s
        n, ks2 = self.n, self.ks2
        b = -rhs
        minv = 1.0 / (ks2 + max(float(v.sum()) / n, 1e-12))
        wm = np.repeat(self.weights * minv, 2)
        x = self.guess(t)
        xh = rfft(x)
        r = b - irfft(ks2 * xh, n) - v * x
        tol2 = self.tol2 * max(float(b @ b), 1e-300)
        it = 0
        if r @ r > tol2:
            buf = self._buf
            rh = rfft(r)
            rz = float(_squares(rh) @ wm)
            np.multiply(rh, minv, out=buf[0])                 # p = M r
            while True:
                it += 1
                np.multiply(ks2, buf[0], out=buf[1])
                pp = irfft(buf, n)                            # p, -p_ss
                ap = v * pp[0]
                ap += pp[1]
                alpha = rz / float(pp[0] @ ap)
                xh += alpha * buf[0]
                r -= alpha * ap
                if r @ r <= tol2 or it >= self.max_iter:
                    break
                rh = rfft(r)
                rz_new = float(_squares(rh) @ wm)
                buf[0] *= rz_new / rz                         # p = M r + beta p
                buf[0] += rh * minv
                rz = rz_new
        self.iterations = it
        buf = self._buf
        buf[0] = xh
        np.multiply(self.iks, xh, out=buf[1])
        x, x_s = irfft(buf, n)
        if store:
            if t is not None and t == self.times[0]:
                self.history[0] = x
            else:
                self.history[1:] = self.history[:-1]
                self.history[0] = x
                self.times[1:] = self.times[:-1]
                self.times[0] = np.nan if t is None else t
        return x, x_s

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"tension": self.history.copy(), "tension_times": self.times.copy()}

    def load_state(self, state: dict) -> None:
        """The history of a state_dict, into this solver's arrays (in place: the compiled
        callers keep them)."""
        self.history[...] = np.asarray(state["tension"], dtype=float).reshape(self.DEPTH,
                                                                              self.n)
        self.times[...] = np.asarray(state["tension_times"], dtype=float)


def _update(pp, v, r, ph, xh, rz):
    """One CG step after the inverse transform pp = (p, -p_ss): Ap = V p - p_ss, alpha =
    rz / (p . Ap), xh += alpha p^, r -= alpha Ap; returns r . r (compiled)."""
    n = r.shape[0]
    pap = 0.0
    for k in range(n):
        a = v[k] * pp[0, k] + pp[1, k]
        pp[1, k] = a
        pap += pp[0, k] * a
    alpha = rz / pap
    rr = 0.0
    for k in range(n):
        r[k] -= alpha * pp[1, k]
        rr += r[k] * r[k]
    for k in range(ph.shape[0]):
        xh[k] += alpha * ph[k]
    return rr


def _direction(rh, wm, minv, ks2, pair, rz, keep):
    """The new direction from the residual's spectrum rh: rz_new = sum w M |rh|^2, p^ = M rh
    + keep (rz_new / rz) p^ into pair[0] and ks2 p^ into pair[1] (compiled); returns rz_new."""
    rzn = 0.0
    for k in range(rh.shape[0]):
        rzn += wm[k] * (rh[k].real * rh[k].real + rh[k].imag * rh[k].imag)
    beta = keep * rzn / rz if keep != 0.0 else 0.0
    for k in range(rh.shape[0]):
        p = rh[k] * minv[k]
        if keep != 0.0:
            p += pair[0, k] * beta
        pair[0, k] = p
        pair[1, k] = ks2[k] * p
    return rzn


def _solve(v, rhs, t, store, history, times, ks2, iks, weights, tol2, max_iter):
    """:meth:`TensionSolver.solve` as one compiled call, its transforms inside (numpy's FFT
    through rocket-fft): the same guess (from the DEPTH = 3 last solutions), CG iteration and
    update of the history (t: nan for None); returns (Lambda, Lambda_s, iterations).  Equal to
    the numpy code to rounding."""
    n, m = v.shape[0], ks2.shape[0]
    b = -rhs
    mean_v = 0.0
    for k in range(n):
        mean_v += v[k]
    minv = 1.0 / (ks2 + max(mean_v / n, 1e-12))
    t0, t1, t2 = times[0], times[1], times[2]
    if t == t and 0.0 < t - t0 <= 1.5 * (t0 - t1) and t0 > t1 > t2:   # Lagrange in time
        w0 = (t - t1) / (t0 - t1) * ((t - t2) / (t0 - t2))
        w1 = (t - t0) / (t1 - t0) * ((t - t2) / (t1 - t2))
        w2 = (t - t0) / (t2 - t0) * ((t - t1) / (t2 - t1))
        x = w0 * history[0] + w1 * history[1] + w2 * history[2]
    else:
        x = history[0].copy()
    xh, back = np.empty(m, dtype=np.complex128), np.empty(n)
    _r2c(x, xh, AXIS_0, True, 1.0, 1)
    _c2r(ks2 * xh, back, AXIS_0, False, 1.0 / n, 1)
    r = b - back - v * x
    bb = 0.0
    for k in range(n):
        bb += b[k] * b[k]
    tol2 = tol2 * max(bb, 1e-300)
    it = 0
    rr = 0.0
    for k in range(n):
        rr += r[k] * r[k]
    if rr > tol2:
        wm = weights * minv
        pair, rh = np.empty((2, m), dtype=np.complex128), np.empty(m, dtype=np.complex128)
        pp = np.empty((2, n))
        _r2c(r, rh, AXIS_0, True, 1.0, 1)
        rz = _direction(rh, wm, minv, ks2, pair, 0.0, 0.0)      # p = M r
        while True:
            it += 1
            _c2r(pair, pp, AXIS_1, False, 1.0 / n, 1)
            rr = _update(pp, v, r, pair[0], xh, rz)
            if rr <= tol2 or it >= max_iter:
                break
            _r2c(r, rh, AXIS_0, True, 1.0, 1)
            rz = _direction(rh, wm, minv, ks2, pair, rz, 1.0)
    out = np.empty((2, m), dtype=np.complex128)
    out[0] = xh
    out[1] = iks * xh
    both = np.empty((2, n))
    _c2r(out, both, AXIS_1, False, 1.0 / n, 1)
    x, x_s = both[0], both[1]
    if store:
        if t == t0:
            history[0] = x
        else:
            history[2] = history[1]
            history[1] = history[0]
            history[0] = x
            times[2] = times[1]
            times[1] = t0
            times[0] = t
    return x, x_s, it


_UPDATE, _DIRECTION = Kernel(_update), Kernel(_direction)
#: the compiled :func:`_solve` (the rod's compiled tail calls it too)
SOLVE = Kernel(_solve, calls={"_update": _UPDATE, "_direction": _DIRECTION, "_r2c": R2C,
                              "_c2r": C2R})
#: the names _solve calls rocket-fft's transforms by (:class:`filvtk.jit.Native`), bound
#: when it is compiled
_r2c = _c2r = None
