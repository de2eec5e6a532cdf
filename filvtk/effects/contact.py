"""Self-contact of a rod: a repulsive force between points far apart along the rod and close in
space (thesis 2.90 and 2.107, theory 5.3 and 5.4a).

For node pairs (i, j) whose periodic index distance exceeds ``exclude`` and whose distance
d = |X_i - X_j| is below the cut-off, with n = (X_i - X_j) / d and ds = L / N,

    g_i = sum_j F(d_ij) n_ij ds,        U = sum_{i<j} phi(d_ij) ds^2,     F = -phi',

so that g = -dU/dX per unit length: the contact potential U is part of the rod's energy and
the pair forces cancel (no net force).  Two laws (distances in grid spacings ds):

- ``ramp`` (default): F = (K / ds)(d_c - d) for d < d_c, phi = (K / ds)(d_c - d)^2 / 2, with
  K = ``stiffness`` and d_c = ``distance`` * ds.  K = 100, d_c = 10 ds hold strands at about
  6-7 ds (the rod's diameter) and stay stable at the thesis's time step (calibration in
  docs/rod.md);
- ``thesis`` (2.107): F = M(d) d^(1 - p) with p = ``power`` and M piecewise constant from
  ``cutoffs`` = [[r, M], ...] (M(d) = M_k for the smallest r_k > d, 0 beyond the largest r),
  phi(d) = int_d^inf M(x) x^(1-p) dx.

Neighbours: pairs within the cut-off are found with a cell list (compiled, with numba) or a
k-d tree (scipy, without; O(N log N) both) into a Verlet list with a skin, which is rebuilt
only when some node has moved more than half the skin since the last build; each evaluation
then costs O(number of listed pairs).  Every listed pair is evaluated (the force is zero beyond
the cut-off) and the pair forces are summed per node in the list's sorted order, where an
inactive pair adds an exact zero, so the result does not depend on when the list was rebuilt
(restarts stay bitwise identical).  Imports only numpy (and scipy.spatial without numba).
"""

from __future__ import annotations

import math

import numpy as np

from .._pair_search import CELL_PAIRS
from ..errors import SceneError, UnstableRun
from ..jit import Kernel
from ..parts import Contribution, Effect
from ..schema import Key, positive

__all__ = ["ContactForce", "ContactResult", "RampLaw", "ThesisLaw", "contact_pairs",
           "index_gap"]


def index_gap(i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    """Periodic index distance min(|i - j|, n - |i - j|) along a closed rod of n nodes."""
    gap = np.abs(i - j)
    return np.minimum(gap, n - gap)


def contact_pairs(X: np.ndarray, cutoff: float, exclude, rods: int = 1) -> np.ndarray:
    """Point pairs (p < q) with |X_p - X_q| <= cutoff that may interact.

    ``X`` (M, 3) holds ``rods`` rods of n = M / rods nodes each, one after the other (point p is
    node p mod n of rod p // n).  Two nodes of one rod interact when their periodic index
    distance exceeds ``exclude`` (an int, or one per rod); nodes of two different rods always
    do.  Returns an (K, 2) int array sorted by (p, q).  With numba a compiled cell list
    (:data:`filvtk._pair_search.CELL_PAIRS`), else a k-d tree query with the cut-off (the same
    pairs): O(M log M) for rods whose nodes are spread at equal arclength.
    """
    m = len(X)
    kernel = CELL_PAIRS.get()
    if kernel is not None:
        excl = np.ascontiguousarray(np.broadcast_to(np.asarray(exclude, dtype=np.int64),
                                                    (rods,)))
        return kernel(np.ascontiguousarray(X, dtype=float), float(cutoff), excl, m // rods)
    from scipy.spatial import cKDTree  # here (without numba): scipy.spatial costs 0.3-0.5 s

    pairs = cKDTree(X).query_pairs(cutoff, output_type="ndarray")     # p < q, in tree order
    if rods == 1:
        pairs = pairs[index_gap(pairs[:, 0], pairs[:, 1], m) > exclude]
    else:
        n = m // rods
        (ri, ni), (rj, nj) = np.divmod(pairs[:, 0], n), np.divmod(pairs[:, 1], n)
        excl = np.broadcast_to(np.asarray(exclude), (rods,))[ri]
        pairs = pairs[(ri != rj) | (index_gap(ni, nj, n) > excl)]
    key = pairs[:, 0] * m + pairs[:, 1]
    key.sort()
    return np.stack(np.divmod(key, m), axis=1)


class RampLaw:
    """Linear repulsion F = (K / ds)(d_c - d) below d_c."""

    def __init__(self, stiffness: float, distance: float, ds: float):
        self.k, self.dc, self.ds = stiffness / ds, distance, ds
        self.cutoff = distance

    def force(self, d: np.ndarray) -> np.ndarray:
        """F(d), zero beyond the cut-off."""
        gap = self.dc - d
        np.maximum(gap, 0.0, out=gap)
        gap *= self.k
        return gap

    def force_potential(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        gap = np.maximum(self.dc - d, 0.0)
        return self.k * gap, 0.5 * self.k * gap * gap


class ThesisLaw:
    """Mollified inverse power F = M(d) d^(1 - p) (thesis 2.107, p = 10 there)."""

    def __init__(self, power: float, cutoffs: list[tuple[float, float]]):
        steps = sorted(((float(r), float(m)) for r, m in cutoffs), reverse=True)
        self.radii = np.array([r for r, _ in steps] + [0.0])
        self.strengths = np.array([m for _, m in steps])
        self.p = float(power)
        self.cutoff = float(self.radii[0])

    def _tail(self, a: np.ndarray, b: float) -> np.ndarray:
        """int_a^b x^(1-p) dx for 0 < a <= b."""
        if self.p == 2.0:
            return np.log(b / a)
        e = 2.0 - self.p
        return (b**e - a**e) / e

    def force(self, d: np.ndarray) -> np.ndarray:
        """F(d), zero beyond the cut-off."""
        force = np.zeros_like(d)
        for k, m in enumerate(self.strengths):
            band = (d < self.radii[k]) & (d >= self.radii[k + 1])
            force = np.where(band, m * d ** (1.0 - self.p), force)
        return force

    def force_potential(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi = np.zeros_like(d)
        for k, m in enumerate(self.strengths):
            outer, inner = self.radii[k], self.radii[k + 1]
            phi += np.where(d < outer, m * self._tail(np.maximum(d, inner), outer), 0.0)
        return self.force(d), phi


class ContactResult(Contribution):
    """One evaluation: ``force`` g (M, 3) per unit length at the M = rods x N nodes, ``pairs``
    active, ``min_distance`` over listed pairs (inf when none is listed) and ``energy`` U
    (computed when first read: a time step needs only the force).  As a
    :class:`~filvtk.parts.Contribution` its value is the force per rod, (rods, N, 3), None
    without active pairs.  ``weights``: the pair weights ds_i ds_j of the energy (None: ds^2
    for every pair)."""

    def __init__(self, force: np.ndarray, pairs: int, min_distance: float,
                 law=None, d2: np.ndarray | None = None, ds: float = 1.0, rods: int = 1,
                 weights: np.ndarray | None = None):
        shaped = force[None] if rods == 1 else force.reshape(rods, -1, 3)
        super().__init__(shaped if pairs else None)
        self.force, self.pairs, self.min_distance = force, pairs, min_distance
        self._shaped = shaped
        self._law, self._d2, self._ds, self._weights = law, d2, ds, weights
        self._energy = None if pairs else 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        return {"contact_force": self._shaped}

    def diagnostics(self) -> dict[str, object]:
        return {"contact_energy": self.energy, "contact_pairs": float(self.pairs)}

    @property
    def energy(self) -> float:
        """U = sum over the active pairs, in sorted order, of phi(d) ds_i ds_j."""
        if self._energy is None:
            active = self._d2 < self._law.cutoff ** 2
            phi = self._law.force_potential(np.sqrt(self._d2[active]))[1]
            if self._weights is None:
                self._energy = float(np.sum(phi)) * self._ds**2
            else:
                self._energy = float(np.sum(phi * self._weights[active]))
        return self._energy


class ContactForce(Effect):
    """The contact force of closed rods of ``n`` nodes each: the effect ``[effects.contact]``
    of the Kirchhoff model, within every rod and between every two rods.

    Parameters
    ----------
    contact : the scene's ``effects.contact`` (law, distance, stiffness, exclude, power,
        cutoffs, radius); without ``radius`` its distances are in grid spacings ds = L / n
        (with several rods: their mean spacing); with it, in units of 2 radius / distance
        (ramp) or 2 radius / the largest cut-off (thesis), the same at every n.
    n : nodes of each rod.
    length : the rod's length, or one length per rod.
    skin : Verlet skin in units of the cut-off.
    """

    name = "contact"
    summary = "contact of rods: repulsion between points far apart along one rod or on two rods"
    models = ("kirchhoff",)
    contributes = "force"
    order = 20
    point_arrays = ("contact_force",)
    diagnostics = ("contact_energy", "contact_pairs")
    keys = {
        "law": Key("ramp", "'ramp': linear repulsion; 'thesis': power law (2.107)", "choice",
                   choices=("ramp", "thesis")),
        "distance": positive(10.0, "ramp: contact distance in grid spacings (with radius: "
                             "its force at contact, stiffness * distance, is kept)"),
        "stiffness": positive(100.0, "ramp: stiffness K"),
        "exclude": Key(20, "pairs this many grid points apart or fewer along one rod never "
                       "interact (with radius: this many units of 2 radius / distance)", "int",
                       low=0),
        "power": positive(10.0, "thesis: power of |d| in the kernel"),
        "cutoffs": Key([[12.0, 0.005], [8.0, 0.1]],
                       "thesis: [distance in grid spacings, strength] pairs", "pairs"),
        "radius": Key(None, "the rod's radius in length units: contact when centrelines come "
                      "closer than twice it, at every grid.points (default: distances in grid "
                      "spacings)", low=0.0, strict=True),
    }

    @classmethod
    def build(cls, params, context) -> ContactForce:
        lengths = [c.length for c in context.curves]
        effect = cls(params, context.points, lengths[0] if len(lengths) == 1 else lengths)
        if effect.rods == 1 and effect.exclude >= context.points // 2:
            derived = "" if params.get("radius") is None else \
                f" (with radius {params.radius:g}: {effect.exclude} grid points; lower it or " \
                "the radius)"
            raise SceneError(f"excludes every pair of the ring{derived}, so contact would never "
                             f"act; allowed: fewer than grid.points / 2 = {context.points // 2} "
                             "grid points", context.scene.path, "effects.contact.exclude",
                             params.exclude)
        return effect

    def contribute(self, t, geometry) -> ContactResult:
        if self.rods == 1:
            if geometry.lengths[0] != self.length:          # the length the model carries
                self._configure(geometry.lengths[:1])
            return self.evaluate(geometry.X[0])
        if not np.array_equal(geometry.lengths, self.lengths):
            self._configure(geometry.lengths)
        return self.evaluate(geometry.X.reshape(-1, 3))

    def check(self, t: float, contribution: ContactResult | None) -> None:
        """Strands closer than half a grid spacing: the contact force did not hold them."""
        if contribution is not None and contribution.min_distance < 0.5 * self.ds:
            raise UnstableRun(t, "self-contact" if self.rods == 1 else "contact",
                              f"strands came within "
                              f"{contribution.min_distance / self.ds:.2f} grid spacings",
                              "stiffen effects.contact or reduce time.dt")

    def __init__(self, contact, n: int, length, skin: float = 0.15):
        self.contact, self.n, self.skin_fraction = contact, int(n), skin
        lengths = np.atleast_1d(np.asarray(length, dtype=float))
        self.rods = len(lengths)
        self._configure(lengths)

    def _configure(self, lengths: np.ndarray) -> None:
        """The law and the Verlet list for rods of these lengths (grid distances scale with
        ds; with ``radius``, the law's unit is fixed in length and the exclusion in arclength)."""
        contact, skin, n = self.contact, self.skin_fraction, self.n
        self.lengths = np.array(lengths, dtype=float)
        self.length = float(self.lengths[0])
        spacing = self.lengths / n
        if self.rods == 1:
            self.ds = self.length / n
            self._weight = self.ds
        else:
            self.ds = float(spacing.min())
            uniform = bool(np.all(spacing == spacing[0]))
            self._weight = float(spacing[0]) if uniform else None
            self._node_weight = np.repeat(spacing, n)
        radius = contact.get("radius")
        if contact.law not in ("ramp", "thesis"):
            raise ValueError(f"unknown contact law {contact.law!r}: allowed 'ramp', 'thesis'")
        if radius is None:
            unit = self.ds if self.rods == 1 else float(spacing.mean())
        else:
            top = contact.distance if contact.law == "ramp" else max(r for r, _ in contact.cutoffs)
            unit = 2.0 * float(radius) / top
        self.unit = unit
        if contact.law == "ramp":
            self.law = RampLaw(contact.stiffness, contact.distance * unit, unit)
        else:
            self.law = ThesisLaw(contact.power, [(r * unit, m) for r, m in contact.cutoffs])
        if radius is None:
            self._exclude = self.exclude = int(contact.exclude)
        else:                                   # the same excluded arclength on every rod
            points = np.floor(contact.exclude * unit / spacing + 1e-9).astype(int)
            self._exclude = int(points[0]) if self.rods == 1 else points
            self.exclude = int(points.max())
        self.cutoff = self.law.cutoff
        self.skin = skin * self.cutoff
        empty = np.zeros(0, dtype=np.intp)
        self._pairs = (empty, empty)
        self._built_at: np.ndarray | None = None
        self._trigger = (0.5 * self.skin) ** 2      # rebuild when a node moved by skin / 2
        self.rebuilds = 0

    def _moved(self, X: np.ndarray) -> float:
        """Largest squared displacement of a node since the last build."""
        kernel = _MOVED.get()
        if kernel is not None:
            return kernel(X, self._built_at)
        moved = X - self._built_at
        return float(np.einsum("ij,ij->i", moved, moved).max())

    def candidates(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Verlet list (pairs within cut-off + skin at the last build) as index arrays
        (i, j), rebuilt when some node has moved more than half the skin since."""
        if self._built_at is None or self._moved(X) > self._trigger:
            pairs = contact_pairs(X, self.cutoff + self.skin, self._exclude, self.rods)
            self._pairs = (np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1]))
            self._slots = None                  # the numpy sums' indices, made when needed
            if self._weight is None:            # rods of different spacings: ds_j, ds_i
                w = self._node_weight
                self._pair_ds = (w[self._pairs[1]], w[self._pairs[0]])
                self._pair_weights = self._pair_ds[0] * self._pair_ds[1]
            self._built_at = X.copy()
            self.rebuilds += 1
        return self._pairs

    def evaluate(self, X: np.ndarray) -> ContactResult:
        """Contact force per unit length g (M, 3), potential energy and statistics at the M
        nodes X (the rods one after the other).

        g_i = sum_j F(d_ij) n_ij ds_j.  Every listed pair is evaluated (F = 0 beyond the
        cut-off) and the pair forces are summed per node with one ``bincount`` in list order:
        inactive pairs add exact zeros, so the sums are those over the active pairs alone,
        whatever the list holds.
        """
        m = len(X)
        i, j = self.candidates(X)
        if len(i) == 0:
            return ContactResult(np.zeros((m, 3)), 0, np.inf, rods=self.rods)
        kernel = _RAMP_PAIRS.get() if self._weight is not None and \
            isinstance(self.law, RampLaw) else None
        if kernel is not None:                  # the same sums as one compiled loop
            force, d2 = np.empty((m, 3)), np.empty(len(i))
            pairs, d2min = kernel(X, i, j, self.law.dc, self.law.k * self._weight,
                                  self.cutoff * self.cutoff, force, d2)
            return ContactResult(force, pairs, math.sqrt(d2min), self.law, d2, self._weight,
                                 self.rods)
        diff = X.take(i, axis=0)
        diff -= X.take(j, axis=0)
        d2 = np.einsum("ij,ij->i", diff, diff)
        d = np.sqrt(d2)
        scale = self.law.force(d)
        weights = None
        if self._weight is not None:
            scale *= self._weight
            scale /= d
            diff *= scale[:, None]
            halves = np.concatenate([diff, -diff]).ravel()
        else:
            scale /= d
            diff *= scale[:, None]
            ds_j, ds_i = self._pair_ds
            halves = np.concatenate([diff * ds_j[:, None], diff * -ds_i[:, None]]).ravel()
            weights = self._pair_weights
        if self._slots is None:     # flat (node, coordinate) of the i-halves, then the j-halves
            self._slots = (3 * np.concatenate(self._pairs)[:, None] + np.arange(3)).ravel()
        force = np.bincount(self._slots, halves, minlength=3 * m).reshape(m, 3)
        pairs = int(np.count_nonzero(d2 < self.cutoff * self.cutoff))
        return ContactResult(force, pairs, float(np.sqrt(d2.min())), self.law, d2, self._weight,
                             self.rods, weights)


def _ramp_pairs(X, i, j, dc, kw, cut2, force, d2):
    """The ramp law's force on the listed pairs (i, j) as one loop (compiled with numba): the
    sums of :meth:`ContactForce.evaluate`, each node's terms added in list order (inactive
    pairs skipped, so the result does not depend on the list either), to rounding.  kw: the
    stiffness K / ds times the pair weight.  Writes force (M, 3) and the squared distances d2
    (K,); returns (active pairs, the smallest d2)."""
    force[:] = 0.0
    active, d2min = 0, np.inf
    for p in range(i.shape[0]):
        a, b = i[p], j[p]
        x, y, z = X[a, 0] - X[b, 0], X[a, 1] - X[b, 1], X[a, 2] - X[b, 2]
        q = x * x + y * y + z * z
        d2[p] = q
        d2min = min(d2min, q)
        if q < cut2:
            active += 1
        d = np.sqrt(q)
        if d < dc:
            s = (dc - d) * kw / d
            force[a, 0] += s * x
            force[a, 1] += s * y
            force[a, 2] += s * z
            force[b, 0] -= s * x
            force[b, 1] -= s * y
            force[b, 2] -= s * z
    return active, d2min


_RAMP_PAIRS = Kernel(_ramp_pairs)


def _moved_loop(X, built):
    """Largest squared displacement of a row of X from built (compiled; nan as numpy's max
    gives it when a point is not finite)."""
    top = 0.0
    for k in range(X.shape[0]):
        x, y, z = X[k, 0] - built[k, 0], X[k, 1] - built[k, 1], X[k, 2] - built[k, 2]
        q = x * x + y * y + z * z
        if q != q:
            return q
        top = max(top, q)
    return top


_MOVED = Kernel(_moved_loop)
