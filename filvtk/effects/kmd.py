"""The thesis's simplified interaction of vortex filaments (theory 6.2, after Klein, Majda &
Damodaran 1995), chosen by ``effects.interaction = "kmd"``: full LIA plus the 2-D point-vortex
field in the plane normal to z between points with the same parameter alpha,

    X_j,t = Gamma_j kappa_j B_j + sum_{k != j} 2 Gamma_k z x P(X_j - X_k) / |P(X_j - X_k)|^2,

P = I - z z^T.  The LIA term is the vortex model's own, taken implicitly with the coefficient
``local_circulation`` = Gamma; this effect contributes the pair sum, explicitly.  Imports only
numpy.
"""

from __future__ import annotations

import numpy as np

from ..jit import Kernel
from ..parts import Contribution, Effect
from ..shapes import common_period

__all__ = ["KMDInteraction"]


def _pair_field(X, strength, out):
    """The loop form of :meth:`KMDInteraction.velocity` (compiled): out (nf, N, 3) from X
    (nf, N, 3) and strength 2 Gamma (nf,)."""
    nf, n = X.shape[0], X.shape[1]
    for j in range(nf):
        for i in range(n):
            vx = 0.0
            vy = 0.0
            for k in range(nf):
                if k != j:
                    dx = X[j, i, 0] - X[k, i, 0]
                    dy = X[j, i, 1] - X[k, i, 1]
                    w = strength[k] / (dx * dx + dy * dy)
                    vx -= w * dy
                    vy += w * dx
            out[j, i, 0] = vx
            out[j, i, 1] = vy
            out[j, i, 2] = 0.0


_PAIR_FIELD = Kernel(_pair_field)


class KMDInteraction(Effect):
    """The same-alpha 2-D point-vortex interaction of theory 6.2.

    Parameters
    ----------
    circulation : (nf,) circulations Gamma_k; the LIA coefficient of filament j is Gamma_j
    """

    name = "kmd"
    summary = "vortex pair interaction of the thesis (2.82): same-alpha 2-D point vortices"
    models = ("vortex",)
    contributes = "velocity"
    selector = "interaction"
    order = 10
    #: strain rate of the pair field is about pair_strain |Gamma| / d^2 at separation d
    pair_strain = 2.0

    def __init__(self, circulation):
        self.circulation = np.asarray(circulation, dtype=float)
        #: the LIA term Gamma_j kappa B is taken implicitly in full
        self.local_circulation = self.circulation.copy()
        nf = len(self.circulation)
        self._others = ~np.eye(nf, dtype=bool)

    @classmethod
    def build(cls, params, context) -> KMDInteraction:
        scene = context.scene
        common_period(context.curves, scene.path, cls.name)
        return cls([f.properties.circulation for f in scene.filaments])

    def contribute(self, t, geometry) -> Contribution:
        return Contribution(self.velocity(geometry.X))

    def velocity(self, X, T=None, kappa_b=None, lengths=None) -> np.ndarray:
        """sum_{k != j} 2 Gamma_k z x P(X_j - X_k) / |P(X_j - X_k)|^2 at every point (nf, N, 3).

        Only X (nf, N, 3) is used.
        """
        X = np.asarray(X, dtype=float)
        kernel = _PAIR_FIELD.get()
        if kernel is not None:
            v = np.empty_like(X)
            kernel(X, 2.0 * self.circulation, v)
            return v
        dx = X[:, None, :, 0] - X[None, :, :, 0]                    # (j, k, N)
        dy = X[:, None, :, 1] - X[None, :, :, 1]
        r2 = dx * dx + dy * dy
        r2[~self._others] = np.inf                                 # no self term
        w = (2.0 * self.circulation)[None, :, None] / r2
        v = np.zeros_like(X)
        v[..., 0] = -np.einsum("jkn,jkn->jn", w, dy)
        v[..., 1] = np.einsum("jkn,jkn->jn", w, dx)
        return v
