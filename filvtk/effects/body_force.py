"""A uniform force per unit length on rods (gravity on a heavy filament, a filament pulled
through a fluid): the effect ``[effects.body_force]`` of the Kirchhoff model.

The force density g = f is the same at every point of every rod.  For the overdamped rod
(theory 5.1) a uniform g changes neither the tension nor the shape: with g_perp = f.U + i f.V
and g_T = f.T, the tension's right-hand side gains Re(conj(psi) g_perp) - d_s g_T = f.T_s -
f.T_s = 0, so the rod moves as without it plus the rigid translation f t / eta1.  Its potential
energy, -f . oint X ds summed over the rods (zero at the origin), is part of the rod's
``energy``, which then still never rises.  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from ..parts import Contribution, Effect
from ..schema import Key

__all__ = ["BodyForce", "BodyForceResult"]


class BodyForceResult(Contribution):
    """The uniform force density (rods, N, 3) and its potential energy -f . sum_k oint X ds."""

    def __init__(self, force: np.ndarray, X: np.ndarray, lengths: np.ndarray):
        super().__init__(np.broadcast_to(force, X.shape))
        self._force, self._X, self._lengths = force, X, lengths

    @property
    def energy(self) -> float:
        ds = self._lengths / self._X.shape[1]
        return -float(np.sum(ds * (self._X.sum(axis=1) @ self._force)))


class BodyForce(Effect):
    """A force per unit length ``force`` = [fx, fy, fz] on every point of every rod."""

    name = "body_force"
    summary = "a uniform force per unit length on rods (e.g. gravity on a heavy filament)"
    models = ("kirchhoff",)
    contributes = "force"
    order = 40
    keys = {"force": Key([0.0, 0.0, -1.0], "force per unit length [fx, fy, fz]", "vector",
                         size=3)}

    def __init__(self, params, context):
        super().__init__(params, context)
        self.force = np.asarray(params.force, dtype=float)

    def contribute(self, t, geometry) -> BodyForceResult:
        return BodyForceResult(self.force, geometry.X, geometry.lengths)
