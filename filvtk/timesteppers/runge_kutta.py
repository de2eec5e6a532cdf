"""Explicit Runge-Kutta schemes applied to the whole right-hand side f + sigma u: rk4.

:class:`RungeKuttaScheme` holds the Butcher tableau, :class:`RungeKuttaStepper` the step
(stage increments in one aligned buffer, each stage one matmul of a tableau row with them).
Everything is explicit: the time step is bounded by the stiffness (|dt sigma| <= 2.785 on the
negative real axis, 2 sqrt(2) on the imaginary axis for rk4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Scheme, register
from .stability import (
    decay_limit,
    runge_kutta_amplification,
    runge_kutta_crossings,
    runge_kutta_decay_growth,
)
from .stepper import Stepper, _aligned_zeros, _readonly

__all__ = ["RungeKuttaScheme", "RungeKuttaStepper"]


class RungeKuttaStepper(Stepper):
    """The stepper of the :class:`RungeKuttaScheme` family (no options; see :class:`Stepper`).

    A step evaluates f and sigma once per stage (four times for ``rk4``); f and g = sigma u
    are kept at the new level, so the first stage of the next step reuses them.
    """

    def _prepare(self) -> None:
        st = len(self.scheme.c)
        self._rk_a = [np.array(row, dtype=float) * self.dt for row in self.scheme.a]
        self._rk_b = np.array(self.scheme.b, dtype=float) * self.dt
        self._K = _aligned_zeros((st, self.n))
        self._K_r = self._K.view(np.float64)
        self._stage = np.zeros((st, self.n), np.complex128)
        self._stage_ro = [_readonly(v) for v in self._stage]

    def step(self) -> None:
        """One explicit Runge-Kutta step on f + sigma u; f and g stored at the new level."""
        prob, K, stage, u = self.problem, self._K, self._stage, self._u[0]
        t, h = self.t, self.dt
        np.add(self._f[0], self._g[0], out=K[0])
        for i in range(1, len(self.scheme.c)):
            ti = t + self.scheme.c[i] * h
            np.matmul(self._rk_a[i], self._K_r, out=stage[i].view(np.float64))
            stage[i] += u
            np.multiply(prob.symbol(ti, self._stage_ro[i]), stage[i], out=K[i])
            K[i] += prob.explicit(ti, self._stage_ro[i])
        np.matmul(self._rk_b, self._K_r, out=self._rhs_r)
        u += self._rhs
        t1 = self.t0 + (self.nsteps + 1) * self.dt
        self._f[0][...] = prob.explicit(t1, self._u_ro[0])
        np.multiply(prob.symbol(t1, self._u_ro[0]), u, out=self._g[0])
        self.nsteps += 1


@dataclass(frozen=True)
class RungeKuttaScheme(Scheme):
    """Explicit Runge-Kutta scheme (Butcher tableau a, b, c) applied to the whole f + sigma u.

    Stage i: ``U_i = u + h sum_{j<i} a_ij k_j``, ``k_i = f(t + c_i h, U_i) + sigma_i U_i``;
    ``u_new = u + h sum_i b_i k_i``.  ``dispersive_stable`` is False for every explicit scheme.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    reference: str
    dispersive_stable: bool = False

    stepper_class = RungeKuttaStepper

    def __post_init__(self):
        self._check_common()
        a, s = np.array(self.a, dtype=float), len(self.c)
        if a.shape != (s, s) or np.any(np.triu(a) != 0) or len(self.b) != s:
            raise ValueError(f"{self.name}: need a strictly lower s x s matrix a and s weights")

    @property
    def steps(self) -> int:
        """A one-step scheme."""
        return 1

    def fingerprint(self) -> np.ndarray:
        """The tableau as one float array (stored in restart states)."""
        parts = [np.ravel(np.array(x, dtype=float)) for x in (self.a, self.b, self.c)]
        return np.concatenate([[1.0, self.order]] + parts)

    def amplification(self, y: float) -> float:
        """|R(i y)|, R the stability function of the tableau."""
        return runge_kutta_amplification(self.a, self.b, y)

    def imaginary_axis_crossings(self) -> list[float]:
        """y where |R(i y)| crosses 1 (scanned on 1e-3 <= y <= 1e3)."""
        return runge_kutta_crossings(self.a, self.b)

    def explicit_decay_limit(self) -> float:
        return decay_limit(lambda x: runge_kutta_decay_growth(self.a, self.b, x), self.name)


register(RungeKuttaScheme(
    "rk4", 4, a=((0, 0, 0, 0), (0.5, 0, 0, 0), (0, 0.5, 0, 0), (0, 0, 1.0, 0)),
    b=(1 / 6, 1 / 3, 1 / 3, 1 / 6), c=(0.0, 0.5, 0.5, 1.0),
    reference="classical Runge-Kutta (Kutta 1901), everything explicit; Hairer, Norsett & "
              "Wanner, Solving Ordinary Differential Equations I, section II.1"))
