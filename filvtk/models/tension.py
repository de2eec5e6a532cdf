"""The periodic tension problem of an inextensible rod (theory 5): (d_ss - |psi|^2) Lambda = rhs,
solved by preconditioned conjugate gradients with a warm start extrapolated in time."""

from __future__ import annotations

import math

import numpy as np

from ..jit import Kernel
from ..spectral import Grid, PlanOwner, irfft, planned, rfft
from .base import TWO_PI

__all__ = ["TensionSolver"]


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
        """The compiled CG's kernels and private plans (their own buffers), None without."""
        if _UPDATE.get() is None:
            return {"_fast": None}
        return {"_fast": (_UPDATE.get(), _DIRECTION.get(),
                          planned("irfft", (2, self.n // 2 + 1), self.n, private=True),
                          planned("rfft", (self.n,), private=True))}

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
        n, ks2 = self.n, self.ks2
        b = -rhs
        minv = 1.0 / (ks2 + max(float(v.sum()) / n, 1e-12))
        wm = np.repeat(self.weights * minv, 2)
        x = self.guess(t)
        xh = rfft(x)
        r = b - irfft(ks2 * xh, n) - v * x
        tol2 = self.tol2 * max(float(b @ b), 1e-300)
        it = 0
        if self._fast is not None:
            it = self._iterate(v, r, xh, minv, tol2)
        elif r @ r > tol2:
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

    def _iterate(self, v, r, xh, minv, tol2) -> int:
        """The CG iterations of :meth:`solve` with their pointwise work compiled (the same
        iteration, to rounding): r and xh updated in place; returns the iterations."""
        update, direction, (inverse, pair), (forward, res) = self._fast
        res[:] = r
        rr = float(res @ res)
        it = 0
        if rr > tol2:
            wm = self.weights * minv
            rh = forward()
            rz = direction(rh, wm, minv, self.ks2, pair, 0.0, 0.0)      # p = M r
            while True:
                it += 1
                rr = update(inverse(), v, res, pair[0], xh, rz)
                if rr <= tol2 or it >= self.max_iter:
                    break
                rz = direction(forward(), wm, minv, self.ks2, pair, rz, 1.0)
        r[:] = res
        return it

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"tension": self.history.copy(), "tension_times": self.times.copy()}

    def load_state(self, state: dict) -> None:
        self.history = np.array(state["tension"], dtype=float).reshape(self.DEPTH, self.n)
        self.times = np.array(state["tension_times"], dtype=float)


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


_UPDATE, _DIRECTION = Kernel(_update), Kernel(_direction)
