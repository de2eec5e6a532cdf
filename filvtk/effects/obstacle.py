"""Rigid obstacles the rods cannot pass: the effect ``[[effects.obstacle]]`` of the Kirchhoff
model, one table per obstacle, a plane or a sphere.

Each point of a rod at signed distance d from the obstacle's surface (d > 0 on the allowed
side: along ``normal`` from a plane, outside a sphere) is pushed along the surface normal n
with the ramp law

    g = K (d_c - d) n   for d < d_c,        U = sum_i K (d_c - d_i)^2 / 2 ds_i,

K = ``stiffness`` (a force per unit length per unit length: its explicit stiffness is K / eta1,
the same at every N) and d_c = ``distance`` grid spacings of the rod (ds = L / N) or, with
``rod_radius``, that length: the rod's radius, the same at every N.  U is part of the rod's
``energy``.  A rod pressed on with a force f per unit length comes to rest at
d = d_c - f_n / K.  Diagnostics (summed over the obstacles): ``obstacle_energy`` and the total
force of the obstacles on the rods, ``obstacle_force_x``, ``_y``, ``_z`` (= sum_i g_i ds_i); the
point array ``obstacle_force``.  :meth:`Obstacle.check`, after every accepted step, stops the
run (exit 3) when a rod's centreline has passed the surface (d < 0), or (a sphere) did so on
the straight path of a node from the last step's state.  A fixed step must hold the explicit
push: K dt / eta1 at most half the scheme's explicit limit (:meth:`Obstacle.build`, a scene
error otherwise).  Imports only numpy.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError, UnstableRun
from ..parts import Contribution, Effect
from ..schema import Key, positive

__all__ = ["Obstacle", "ObstacleResult"]

#: the keys each kind of obstacle takes, with their defaults
KIND_KEYS = {"plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
             "sphere": {"center": [0.0, 0.0, 0.0], "radius": 1.0}}


class ObstacleResult(Contribution):
    """The obstacle's force density (rods, N, 3), None where no point is within range."""

    def __init__(self, force, gap, stiffness, ds, distance):
        super().__init__(force)
        self._gap, self._k, self._ds, self.distance = gap, stiffness, ds, distance
        self._force = np.zeros(gap.shape + (3,)) if force is None else force

    @property
    def energy(self) -> float:
        return 0.5 * self._k * float(np.sum(self._gap**2 * self._ds[:, None]))

    def arrays(self) -> dict[str, np.ndarray]:
        return {"obstacle_force": self._force}

    def diagnostics(self) -> dict[str, object]:
        total = np.einsum("knc,k->c", self._force, self._ds)
        return {"obstacle_energy": self.energy, "obstacle_force_x": float(total[0]),
                "obstacle_force_y": float(total[1]), "obstacle_force_z": float(total[2])}


class Obstacle(Effect):
    """A plane (``point``, ``normal``) or a sphere (``center``, ``radius``) that pushes the rods
    away with the ramp law of the module docstring."""

    name = "obstacle"
    summary = "a rigid plane or sphere the rods cannot pass (ramp law)"
    models = ("kirchhoff",)
    contributes = "force"
    many = True
    order = 30
    point_arrays = ("obstacle_force",)
    check_every_step = True
    diagnostics = ("obstacle_energy", "obstacle_force_x", "obstacle_force_y",
                   "obstacle_force_z")
    keys = {
        "kind": Key(None, "required: 'plane' or 'sphere'", "choice", choices=tuple(KIND_KEYS)),
        "point": Key(None, "plane: a point on it (default [0, 0, 0])", "vector", size=3),
        "normal": Key(None, "plane: its normal, towards the allowed side (default [0, 0, 1])",
                      "vector", size=3),
        "center": Key(None, "sphere: its centre (default [0, 0, 0]); the outside is allowed",
                      "vector", size=3),
        "radius": Key(None, "sphere: its radius (default 1)", low=0.0, strict=True),
        "distance": positive(5.0, "range of the push in grid spacings of the rod"),
        "stiffness": positive(100.0, "K: the push per unit length is K (range - d), d the "
                              "centreline's distance from the surface"),
        "rod_radius": Key(None, "the range in length units instead (the rod's radius, the same "
                          "at every grid.points)", low=0.0, strict=True),
    }

    @classmethod
    def check_params(cls, params: dict, where: str, ctx) -> None:
        """``kind`` is required; each kind takes only its own keys (defaults filled in)."""
        kind = params.get("kind")
        if kind is None:
            ctx.fail(f"{where}.kind", None, "missing: an obstacle needs kind = 'plane' or "
                     "'sphere'")
        for other, keys in KIND_KEYS.items():
            for key, default in keys.items():
                if other != kind and key in params:
                    ctx.fail(f"{where}.{key}", params[key], f"is for kind {other!r} only "
                             f"(kind is {kind!r})")
                if other == kind:
                    params.setdefault(key, default)
        if kind == "plane" and not 0.0 < np.linalg.norm(params["normal"]) < np.inf:
            ctx.fail(f"{where}.normal", params["normal"], "must not be zero (nor so small or so "
                     "large that its length is out of floating-point range: 1e-200 underflows)")

    @classmethod
    def build(cls, params, context) -> Obstacle:
        """The obstacle; a SceneError when the time step cannot hold its push (below)."""
        effect = cls(params, context)
        effect._check_step(params, context.scene)
        effect._check_scale(params, context)
        return effect

    def _key(self, params, scene, key: str) -> str:
        """The scene key ``effects.obstacle[i].key`` of this obstacle's table ``params`` (i
        its place among all the scene's obstacle tables, the disabled ones too)."""
        built = next((i for i, table in enumerate(scene.effects.get(self.name, ()))
                      if table is params), 0)
        given = [i for i, table in enumerate(scene.data.get("effects", {}).get(self.name, ()))
                 if table.get("enabled", True)]
        return f"effects.{self.name}[{given[built] if built < len(given) else built}].{key}"

    def _check_scale(self, params, context) -> None:
        """The distances to the surface are differences of numbers of the obstacle's size
        (|X - centre| - radius, X . n - offset), resolved to that size times 2^-52: beyond 1 %
        of the push's range they are rounding, and a sphere of radius 1e20 pushed a rod that
        was nowhere near it.  A SceneError then, naming the key."""
        reach = float(self._range(np.array([c.length for c in context.curves])).min())
        if self.kind == "plane":
            key, size = "point", abs(self.offset)
        else:
            centre = float(np.abs(self.center).max())
            key, size = ("radius", self.radius) if self.radius >= centre else ("center", centre)
        if size * 2.0**-52 > 1e-2 * reach:
            most = f"{1e-2 * reach * 2.0**52:.3g}"
            allowed = f"a point within {most} of the origin" if self.kind == "plane" else \
                f"a radius and centre within {most} (a sphere that large is a plane near the rod)"
            raise SceneError(
                f"the distances to the obstacle are resolved to {size * 2.0**-52:.2g}, more "
                f"than 1 % of its range {reach:.3g}; allowed: {allowed}",
                context.scene.path, self._key(params, context.scene, key),
                getattr(params, key))

    def _check_step(self, params, scene) -> None:
        """The push is explicit: a point in range relaxes at the rate K / eta1, and a
        fixed-step scheme holds that only for K dt / eta1 below the limit of its explicit part
        (``Scheme.explicit_decay_limit``: 4/3 for sbdf2, 0.71 for sbdf4); beyond half that
        limit a pressed rod is thrown off the surface or chatters on it, and the run would end
        with a wrong answer.  A SceneError then, naming the stiffness."""
        from ..timesteppers import get_scheme

        if scene.adaptive:                     # the step is controlled by its error
            return
        limit = get_scheme(scene.scheme).explicit_decay_limit()
        if limit == 0.0:
            raise SceneError(f"time.scheme {scene.scheme!r} grows an explicit push at any step "
                             "(its leapfrog): allowed with an obstacle: sbdf1 .. sbdf4, cnab2, "
                             "mcnab2, rk4 or time.dt = \"auto\"", scene.path,
                             self._key(params, scene, "kind"), self.kind)
        drag = float(scene.physics.drag.translational)
        rate = self.stiffness * scene.dt / drag
        if limit is None or rate <= 0.5 * limit:
            return
        held = 0.5 * limit * drag / scene.dt
        raise SceneError(
            f"with time.dt = {scene.dt:g} and physics.drag.translational = {drag:g} its push "
            f"relaxes by stiffness * dt / drag = {rate:.3g} a step, more than {scene.scheme} "
            f"holds explicitly ({0.5 * limit:.3g}, half its limit {limit:.3g}): a pressed rod "
            f"would be thrown off or chatter; allowed: stiffness <= {held:.3g}, a time.dt "
            f"{rate / (0.5 * limit):.3g} times smaller, or time.dt = \"auto\"", scene.path,
            self._key(params, scene, "stiffness"), self.stiffness)

    def __init__(self, params, context):
        super().__init__(params, context)
        self.kind, self.stiffness = params.kind, float(params.stiffness)
        if self.kind == "plane":
            normal = np.asarray(params.normal, dtype=float)
            self.normal = normal / np.linalg.norm(normal)
            self.offset = float(self.normal @ np.asarray(params.point, dtype=float))
        else:
            self.center = np.asarray(params.center, dtype=float)
            self.radius = float(params.radius)
        self.rod_radius = params.get("rod_radius")
        self.distance = float(params.distance)
        self.closest = np.inf                  # the least distance at the last evaluation
        self._last_X = self._previous = None   # its points; a sphere: those of the last check

    def _range(self, lengths: np.ndarray) -> np.ndarray:
        """d_c per rod: ``distance`` grid spacings, or ``rod_radius``."""
        if self.rod_radius is not None:
            return np.full(len(lengths), float(self.rod_radius))
        return self.distance * lengths / self.context.points

    def surface(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(signed distance d (...), unit normal n (..., 3)) at the points X (..., 3)."""
        if self.kind == "plane":
            return X @ self.normal - self.offset, np.broadcast_to(self.normal, X.shape)
        r = X - self.center
        norm = np.sqrt(np.einsum("...c,...c->...", r, r))
        return norm - self.radius, r / norm[..., None]

    def contribute(self, t, geometry) -> ObstacleResult:
        X, lengths = geometry.X, geometry.lengths
        d, n = self.surface(X)
        reach = self._range(lengths)
        gap = np.maximum(reach[:, None] - d, 0.0)
        ds = lengths / X.shape[1]
        force = (self.stiffness * gap)[..., None] * n if gap.any() else None
        self.closest, self._last_X = float(d.min()), X
        return ObstacleResult(force, gap, self.stiffness, ds, reach)

    def _swept(self, X: np.ndarray) -> float:
        """A sphere: the least signed distance of the straight paths of the points from the
        state of the last check to this one (a step that carries a point through a small
        sphere, or over it whole, as a large adaptive step can); inf for a plane, which a point
        cannot cross without ending on its wrong side."""
        if self.kind != "sphere" or X is None:
            return np.inf
        before, self._previous = self._previous, X.copy()
        if before is None or before.shape != X.shape:
            return np.inf
        r0, v = before - self.center, X - before
        vv = np.einsum("...c,...c->...", v, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip(-np.einsum("...c,...c->...", r0, v) / vv, 0.0, 1.0)
        r = r0 + np.where(vv > 0.0, s, 0.0)[..., None] * v
        return float(np.sqrt(np.einsum("...c,...c->...", r, r)).min()) - self.radius

    def load_state(self, state: dict) -> None:
        """A state of another time: the path from the last check's is no path."""
        self._previous = None

    def check(self, t: float, contribution) -> None:
        """A rod's centreline on the wrong side of the surface after a step, or on the way
        from the last step's state through a sphere (checked after every accepted step:
        :attr:`check_every_step`; a rod that went in and out of a small sphere between two
        checks of 8 steps had ended the run "ok"): the push did not hold it."""
        closest = min(self.closest, self._swept(self._last_X))
        if closest < 0.0:
            raise UnstableRun(t, f"obstacle ({self.kind})", f"a rod's centreline passed "
                              f"{-closest:.3g} through the surface", "raise its stiffness "
                              "(the push holds a pressing force up to stiffness * range per "
                              "unit length) or reduce time.dt")
