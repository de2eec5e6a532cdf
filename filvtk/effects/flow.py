"""A background flow U(x) = velocity + gradient . x: the effect ``[effects.flow]`` of every
model.

Curves moving by curvature and vortex filaments are carried by it: their velocity gains U(X)
(its tangential part only slides the points along the curve, theory 2).  A rod feels it
through its drag: the force density eta1 U(X), so that eta1 (X_t - U) balances the rod's
internal forces (theory 5.1).  ``gradient`` is the 3 x 3 matrix G_ij = dU_i / dx_j: e.g.
diag(-e/2, -e/2, e) is the axisymmetric straining flow, an antisymmetric G a rigid rotation
with angular velocity (G_32, G_13, G_21).  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from ..parts import Contribution, Effect
from ..schema import Key

__all__ = ["Flow"]


class Flow(Effect):
    """The background velocity U(x) = ``velocity`` + ``gradient`` . x at every point."""

    name = "flow"
    summary = "a background flow U(x) = velocity + gradient . x (a rod feels its drag)"
    models = ("curvature_flow", "kirchhoff", "vortex")
    contributes = {"curvature_flow": "velocity", "kirchhoff": "force", "vortex": "velocity"}
    order = 50
    keys = {"velocity": Key([0.0, 0.0, 0.0], "uniform velocity [u, v, w]", "vector", size=3),
            "gradient": Key([[0.0] * 3] * 3, "velocity gradient G_ij = dU_i/dx_j, 3 x 3 rows",
                            "matrix", size=3)}

    def __init__(self, params, context):
        super().__init__(params, context)
        scene = context.scene
        if scene.model == "curvature_flow" and scene.formulation != "k1k2w":
            raise SceneError(f"effects.flow needs formulation 'k1k2w' (formulation is "
                             f"{scene.formulation!r})", scene.path, "time.formulation",
                             scene.formulation)
        gradient = np.asarray(params.gradient, dtype=float)
        if any(not c.closed for c in context.curves) and np.any(gradient[:, 2]):
            raise SceneError("a z-periodic filament needs a flow that is periodic in z: the "
                             "third column of gradient (dU/dz) must be zero", scene.path,
                             "effects.flow.gradient", [list(r) for r in params.gradient])
        #: a rod is moved by its drag eta1 (U - X_t): the force density eta1 U
        self.scale = float(scene.physics.drag.translational) if \
            self.contribution(scene.model) == "force" else 1.0
        self.velocity = self.scale * np.asarray(params.velocity, dtype=float)
        self.gradient_t = self.scale * gradient.T

    def contribute(self, t, geometry) -> Contribution:
        """U(X) (a velocity) or eta1 U(X) (a rod's force density), (nf, N, 3)."""
        return Contribution(geometry.X @ self.gradient_t + self.velocity)
