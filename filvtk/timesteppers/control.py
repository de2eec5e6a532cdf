"""Step-size control of the variable-step schemes: the error norm and the PI controller
(theory 7.8).

The local error estimate of a step (a vector like u) is measured per *block* of the state
(the problem's ``layout``: curvature spectrum, twist, length, base frame, ...): the RMS of the
block's error over the RMS size of the block, before or after the step, or 1 where both are
smaller (a block near zero is measured absolutely).  The largest block counts, divided by the
step, so that the tolerance is a local error *per unit time*, relative to the state's scale
(error per unit step: the global error of a dissipative problem then stays near tolerance x
time, whatever the number of steps).

The controller is Gustafsson's PI controller (K. Gustafsson, ACM Trans. Math. Softw. 17
(1991) 533; E. Hairer, S. P. Norsett & G. Wanner, Solving ODEs I, section II.4, "stabilized
step size control"): with e_n the error of step n over the tolerance and p the order of e in
the step (p = the scheme's order for an error per unit step),

    h_(n+1) = h_n * safety * e_n^(-0.7/p) * e_(n-1)^(0.4/p)

limited to the ratios [min_ratio, max_ratio].  The integral part alone, e_n^(-1/p), is the
classical elementary controller; the proportional part damps the step-size oscillations of a
step at the edge of an explicit stability limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ErrorNorm", "PIController"]


class ErrorNorm:
    """The largest over the blocks of RMS(error) / max(RMS(u_old), RMS(u_new), 1).

    Parameters
    ----------
    n : length of the state vector
    blocks : name -> slice, contiguous and covering 0..n in order (e.g. a model's
        ``layout.slices``); None or anything else: one block ``"u"``
    """

    def __init__(self, n: int, blocks: dict[str, slice] | None = None):
        items = sorted(((s.start, s.stop, name) for name, s in (blocks or {}).items()
                        if isinstance(s, slice) and s.stop > s.start))
        bounds = [(a, b) for a, b, _ in items]
        if not items or bounds[0][0] != 0 or bounds[-1][1] != n or any(
                b0[1] != b1[0] for b0, b1 in zip(bounds[:-1], bounds[1:], strict=True)):
            items = [(0, n, "u")]
        self.names = [name for _, _, name in items]
        self._starts = 2 * np.array([a for a, _, _ in items])      # in the float64 view
        self._sizes = np.array([b - a for a, b, _ in items], dtype=float)
        self._sq = np.zeros(2 * n)

    def mean_squares(self, v: np.ndarray) -> np.ndarray:
        """Per block, the mean of |v|^2 over its components (v complex, length n)."""
        x = np.ascontiguousarray(v).view(np.float64)
        np.multiply(x, x, out=self._sq)
        return np.add.reduceat(self._sq, self._starts) / self._sizes

    def __call__(self, error: np.ndarray, scale2: np.ndarray) -> tuple[float, int]:
        """(the norm, the index of the block that gives it) for block scales^2 ``scale2``."""
        ratio = self.mean_squares(error) / scale2
        worst = int(np.argmax(ratio))
        return float(np.sqrt(ratio[worst])), worst


@dataclass(frozen=True)
class PIController:
    """The step-size factor after a step, from its error ``e`` (over the tolerance).

    Parameters
    ----------
    order : p, the power of h in the controlled error
    safety : factor on the ideal step
    max_ratio : largest h_(n+1) / h_n (the zero-stability limit of the scheme)
    min_ratio : smallest factor after a rejected step
    """

    order: int
    max_ratio: float
    safety: float = 0.9
    min_ratio: float = 0.2

    def accepted(self, error: float, previous: float, after_reject: bool) -> float:
        """Factor for the next step after an accepted one, in [min_ratio, max_ratio] (at most 1
        right after a rejected step)."""
        e = max(error, 1e-10)
        factor = self.safety * e ** (-0.7 / self.order) * max(previous, 1e-10) ** (0.4 / self.order)
        return min(max(factor, self.min_ratio), 1.0 if after_reject else self.max_ratio)

    def rejected(self, error: float) -> float:
        """Factor for the retry of a rejected step (the elementary controller, bounded)."""
        return min(0.9, max(self.min_ratio, self.safety * error ** (-1.0 / self.order)))
