"""Start-up of the multistep schemes: Radau IIA collocation, the stiff part solved exactly.

An s-step scheme needs s starting levels with errors O(dt^p).  :class:`RadauStart` takes one
step (or substep) by 4-point Radau IIA collocation (order 7, stage order 4): E. Hairer &
G. Wanner, Solving Ordinary Differential Equations II, section IV.5.
"""

from __future__ import annotations

import numpy as np

from ..errors import UnstableRun
from .base import Problem
from .stepper import _readonly

__all__ = ["radau_collocation", "RadauStart"]


def radau_collocation(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes tau (right Radau, tau_m = 1) and integration matrix Q of m-point Radau IIA.

    Q[i, j] = int_0^{tau_i} l_j(s) ds with l_j the Lagrange basis on the nodes, so the
    collocation solution is U_i = u + h sum_j Q_ij u'(U_j).  Order 2m - 1, stage order m.
    """
    from numpy.polynomial import legendre

    coef = np.zeros(m + 1)
    coef[m], coef[m - 1] = 1.0, -1.0                 # P_m - P_{m-1}: roots = right Radau nodes
    tau = 0.5 * (np.sort(legendre.legroots(coef).real) + 1.0)
    tau[-1] = 1.0
    powers = np.arange(1, m + 1)
    lagrange = np.linalg.inv(np.vander(tau, m, increasing=True))      # l_j = sum_p L[p, j] s^p
    return tau, (tau[:, None] ** powers / powers) @ lagrange


_RADAU_TAU, _RADAU_Q = radau_collocation(4)


class RadauStart:
    """One-step start-up for the multistep schemes: 4-point Radau IIA collocation.

    The stiff diagonal part is solved exactly at all nodes at once (one small 4 x 4 system per
    component, batched); f and the ODE components that sigma depends on are iterated
    (Picard) until the change is below ``tol`` relative to max |U|.  Linear multistep
    schemes need starting values with error O(dt^p); diagonally implicit IMEX Runge-Kutta
    schemes such as ARS(4,4,3) have stage order 1 and lose order on stiff, forced modes
    (measured: ARS(4,4,3) alone converges at order 1.2-2.3 on the stiff test problems), while
    collocation has stage order 4: its errors are O(h^4) uniformly in the stiffness (measured
    4.2 under stiff forcing), O(h^8) per step on non-stiff problems.
    """

    tol, max_iter = 1e-12, 30

    def __init__(self, problem: Problem, n: int):
        self.problem, m = problem, _RADAU_TAU.size
        self.U, self.F = np.zeros((m, n), np.complex128), np.zeros((m, n), np.complex128)
        self.rhs, self.sig = np.zeros((m, n), np.complex128), np.zeros((m, n), np.complex128)
        self.U_ro, self.rhs_ro = [_readonly(v) for v in self.U], [_readonly(v) for v in self.rhs]
        self.eye = np.eye(m)

    def _change(self, new: np.ndarray) -> float:
        """How much the stages moved in this iteration (new: the (m, n) stage values)."""
        return np.max(np.abs(new - self.U))

    def _converged(self, change: float, new: np.ndarray) -> bool:
        """Whether the iteration has converged (after a change of ``change``)."""
        return change <= self.tol * np.max(np.abs(new))

    def step(self, t: float, h: float, substeps: int, source: tuple, target: tuple,
             scheme: str) -> None:
        """One start-up step of size h from ``source`` = (u, f, g) at t into ``target``.

        It is taken as ``substeps`` collocation substeps, doubled (up to 64 times as many)
        while the Picard iteration does not converge.

        Raises
        ------
        filvtk.errors.UnstableRun
            When even the finest substeps do not converge (h far too large for the explicit
            part); the message names ``scheme``.
        """
        for m in substeps * 2 ** np.arange(7):
            sub = h / m
            for src, dst in zip(source, target, strict=True):
                dst[...] = src
            if all(self.advance(t + i * sub, sub, *target) for i in range(m)):
                return
        raise UnstableRun(t, "start-up", f"the Picard iteration of the {scheme} start-up did "
                          f"not converge even on {m} substeps: reduce dt")

    def advance(self, t: float, h: float, u: np.ndarray, f: np.ndarray, g: np.ndarray) -> bool:
        """Replace (u, f, g) at t by their values at t + h; False if Picard did not converge."""
        prob, U, F, rhs, sig = self.problem, self.U, self.F, self.rhs, self.sig
        times, hq = t + h * _RADAU_TAU, h * _RADAU_Q
        U[...], F[...] = u, f
        for it in range(self.max_iter):
            if it:
                for j, tj in enumerate(times):
                    F[j] = prob.explicit(tj, self.U_ro[j])
            np.matmul(hq, F, out=rhs)
            rhs += u
            for j, tj in enumerate(times):                # ODE components of rhs are final
                sig[j] = prob.symbol(tj, self.rhs_ro[j])
            mats = self.eye - hq * sig.T[:, None, :]      # (n, m, m): I - h Q diag(sigma)
            try:
                with np.errstate(all="ignore"):            # a diverging iteration is reported
                    new = np.linalg.solve(mats, rhs.T[:, :, None])[:, :, 0].T
                    change = self._change(new)
            except np.linalg.LinAlgError:
                return False
            if not np.isfinite(change):
                return False
            U[...] = new
            if it and self._converged(change, new):
                break
        else:
            return False
        u[...] = U[-1]
        f[...] = prob.explicit(times[-1], self.U_ro[-1])
        np.multiply(sig[-1], U[-1], out=g)
        return True
