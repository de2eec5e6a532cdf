"""Shape classes of a closed rod's final centreline: circle, figure8, clover, plectoneme, other.

The numbers a class is decided from (all in ``sweep.csv``):

- ``writhe`` Wr: the run's own final diagnostic;
- ``shape_aspect`` = sqrt(g2/g1) and ``shape_flatness`` = sqrt(g3/g1), from the eigenvalues
  g1 >= g2 >= g3 of the gyration tensor of the nodes (equal arclength, so equal weights): a
  circle has aspect 1 and flatness 0, a rod folded into two strands has aspect << 1;
- ``shape_crossings``: the crossings of the centreline's projection onto its principal plane
  (the plane of the two largest gyration axes), counted as pairs of non-adjacent polygon
  segments that intersect;
- ``shape_lobes``: the local maxima of the projected distance from the centroid around the
  closed curve whose prominence is at least :data:`LOBE_PROMINENCE` of its largest value (the
  petals of a clover, the two ends of a figure eight or a plectoneme; a circle has none).

The classes, tried in this order:

========== =====================================================================================
circle     no crossing, flatness < 0.1 and \\|Wr\\| < 0.1: the ring stayed (nearly) planar
figure8    exactly one crossing: a ring that has writhed once (Wr ~ 1)
clover     two or more crossings, three lobes and aspect >= 0.5: the nearly planar three-lobed
           rosette of ``examples/clover.toml`` (Wr ~ 2.7, 3 crossings, aspect 0.84)
plectoneme two or more crossings and aspect < 0.5: two strands wound round each other
           (``examples/plectoneme.toml``: Wr ~ 2.9, 3 crossings, aspect 0.19)
other      anything else (a buckled ring that has not crossed itself yet, four lobes, ...)
========== =====================================================================================

The thresholds have wide margins on the examples: over t = 3 .. 12 the clover keeps
3 crossings, 3 lobes and aspect 0.84-0.98; the plectoneme has aspect 0.47 at t = 7 and 0.19 at
t = 12; a uniformly twisted ring above Michell's threshold goes through one crossing (aspect
0.2-0.35) before it folds further.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SHAPES", "LOBE_PROMINENCE", "Shape", "classify", "shape_numbers"]

#: the shape classes, in the order they are tried (``other`` last)
SHAPES = ("circle", "figure8", "clover", "plectoneme", "other")

#: a lobe is a maximum of the projected distance from the centroid at least this fraction of
#: the largest distance above the minima on either side
LOBE_PROMINENCE = 0.1


#: crossings are counted on at most this many nodes (every k-th node of a longer rod)
MAX_CROSSING_NODES = 512


@dataclass(frozen=True)
class Shape:
    """A shape class and the numbers it was decided from (see the module docstring)."""

    shape: str
    writhe: float
    aspect: float
    flatness: float
    crossings: int
    lobes: int

    def columns(self) -> dict:
        """The ``sweep.csv`` columns (the writhe is there already, as a diagnostic)."""
        return {"shape": self.shape, "shape_aspect": self.aspect,
                "shape_flatness": self.flatness, "shape_crossings": self.crossings,
                "shape_lobes": self.lobes}


def _principal(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gyration eigenvalues (descending) and the nodes in the principal axes' coordinates."""
    c = X - X.mean(axis=0)
    g, axes = np.linalg.eigh(c.T @ c / len(c))
    return g[::-1], c @ axes[:, ::-1]


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) \
        - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def crossings(p: np.ndarray) -> int:
    """Self-intersections of the closed polygon ``p`` (n, 2): pairs of non-adjacent segments
    that cross properly (O(n^2) time and memory: a few milliseconds for n = 512)."""
    a, b = p, np.roll(p, -1, axis=0)
    i, j = np.triu_indices(len(p), 2)
    keep = ~((i == 0) & (j == len(p) - 1))        # the last segment touches the first
    i, j = i[keep], j[keep]
    hit = (_cross(a[i], b[i], a[j]) * _cross(a[i], b[i], b[j]) < 0) \
        & (_cross(a[j], b[j], a[i]) * _cross(a[j], b[j], b[i]) < 0)
    return int(hit.sum())


def lobes(p: np.ndarray) -> int:
    """Maxima of the distance from the centroid around the closed polygon ``p`` (n, 2) with a
    prominence of at least :data:`LOBE_PROMINENCE` of the largest distance."""
    from scipy.signal import find_peaks

    r = np.hypot(p[:, 0], p[:, 1])
    n = len(r)
    peaks, _ = find_peaks(np.concatenate([r, r, r]), prominence=LOBE_PROMINENCE * r.max())
    return int(np.count_nonzero((peaks >= n) & (peaks < 2 * n)))     # the middle copy


def shape_numbers(X: np.ndarray) -> tuple[float, float, int, int]:
    """(aspect, flatness, crossings, lobes) of a closed centreline ``X`` (n, 3)."""
    g, coords = _principal(np.asarray(X, dtype=float))
    g = np.maximum(g, 0.0)
    plane = coords[:, :2]
    stride = -(-len(plane) // MAX_CROSSING_NODES)        # a long rod: every stride-th node
    return (float(np.sqrt(g[1] / g[0])), float(np.sqrt(g[2] / g[0])),
            crossings(plane[::stride]), lobes(plane))


def classify(X: np.ndarray, writhe: float) -> Shape:
    """The shape class of a closed rod's centreline ``X`` (n, 3) with writhe ``writhe``."""
    aspect, flatness, n_cross, n_lobes = shape_numbers(X)
    if n_cross == 0 and flatness < 0.1 and abs(writhe) < 0.1:
        shape = "circle"
    elif n_cross == 1:
        shape = "figure8"
    elif n_cross >= 2 and n_lobes == 3 and aspect >= 0.5:
        shape = "clover"
    elif n_cross >= 2 and aspect < 0.5:
        shape = "plectoneme"
    else:
        shape = "other"
    return Shape(shape, float(writhe), aspect, flatness, n_cross, n_lobes)
