"""Interaction between vortex filaments, chosen by the scene's ``effects.interaction``.

* ``"none"``: LIA self-induction only -- no effect object is built (:func:`build_interaction`
  returns None).
* ``"kmd"``: the thesis's simplified interaction (MATH 6.2, after Klein, Majda & Damodaran
  1995): full LIA plus the 2-D point-vortex field in the plane normal to z between points
  with the same parameter alpha,

      X_j,t = Gamma_j kappa_j B_j + sum_{k != j} 2 Gamma_k z x P(X_j - X_k) / |P(X_j - X_k)|^2,

  P = I - z z^T (:class:`KMDInteraction`).
* ``"biot_savart"``: the full desingularized Biot-Savart law
  (:class:`filvtk.effects.biot_savart.BiotSavart`).

Every interaction object has ``local_circulation`` (nf,), the coefficient of kappa B the model
takes implicitly; ``pair_strain`` s, the strain of the pair field being about s |Gamma| / d^2
at separation d (it bounds the explicit time step near a collapse); and
``velocity(X, T, kappa_b, lengths) -> (nf, N, 3)``, the rest of the filaments' velocity
(explicit).  Imports only numpy and scipy.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError

__all__ = ["KMDInteraction", "build_interaction", "common_shift"]


class KMDInteraction:
    """The simplified interaction of MATH 6.2 (LIA + same-alpha 2-D point vortices).

    Parameters
    ----------
    circulation : (nf,) circulations Gamma_k; the LIA coefficient of filament j is Gamma_j
    """

    name = "kmd"
    #: strain rate of the pair field is about pair_strain |Gamma| / d^2 at separation d
    pair_strain = 2.0

    def __init__(self, circulation):
        self.circulation = np.asarray(circulation, dtype=float)
        #: the LIA term Gamma_j kappa B is taken implicitly in full
        self.local_circulation = self.circulation.copy()
        nf = len(self.circulation)
        self._others = ~np.eye(nf, dtype=bool)

    def velocity(self, X, T=None, kappa_b=None, lengths=None) -> np.ndarray:
        """sum_{k != j} 2 Gamma_k z x P(X_j - X_k) / |P(X_j - X_k)|^2 at every point (nf, N, 3).

        Only X (nf, N, 3) is used (the other arguments keep the interaction interface).
        """
        X = np.asarray(X, dtype=float)
        dx = X[:, None, :, 0] - X[None, :, :, 0]                    # (j, k, N)
        dy = X[:, None, :, 1] - X[None, :, :, 1]
        r2 = dx * dx + dy * dy
        r2[~self._others] = np.inf                                 # no self term
        w = (2.0 * self.circulation)[None, :, None] / r2
        v = np.zeros_like(X)
        v[..., 0] = -np.einsum("jkn,jkn->jn", w, dy)
        v[..., 1] = np.einsum("jkn,jkn->jn", w, dx)
        return v


def common_shift(curves, scene_path: str | None, interaction: str) -> np.ndarray | None:
    """None when every filament is closed, the common period shift when all are z-periodic.

    Raises SceneError for a mix, or for z-periodic filaments with different periods, when an
    interaction couples them.
    """
    periodic = [not c.closed for c in curves]
    if not any(periodic):
        return None
    if not all(periodic):
        i = periodic.index(False)
        raise SceneError(f"interaction {interaction!r} couples filaments that must be all "
                         f"closed or all z-periodic; filament {i} is closed, filament "
                         f"{periodic.index(True)} is periodic", scene_path,
                         f"filament[{i}].periodic", False)
    shift = np.asarray(curves[0].shift, dtype=float)
    for i, c in enumerate(curves[1:], start=1):
        if not np.allclose(c.shift, shift, rtol=1e-12, atol=0.0):
            raise SceneError(f"z-periodic filaments coupled by {interaction!r} need one common "
                             f"period; filament 0 has {shift[2]:g}, filament {i} has "
                             f"{c.shift[2]:g} (pitch * turns)", scene_path,
                             f"filament[{i}].pitch", float(c.shift[2]))
    return shift


def build_interaction(scene, curves):
    """The interaction object for ``scene.effects.interaction`` (None for ``"none"``).

    ``curves`` are the initial curves (:class:`filvtk.shapes.InitialCurve`), which fix the
    number of points, the lengths and the periodicity.
    """
    kind = scene.effects.interaction
    if kind == "none":
        return None
    circulation = [f.circulation for f in scene.filaments]
    shift = common_shift(curves, scene.path, kind)
    if kind == "kmd":
        return KMDInteraction(circulation)
    if kind == "biot_savart":
        from .biot_savart import BiotSavart

        return BiotSavart(circulation, scene.physics.core_size, curves[0].X.shape[0],
                          [c.length for c in curves], shift=shift)
    raise SceneError("unknown interaction", scene.path, "effects.interaction", kind)
