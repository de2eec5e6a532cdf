"""Initial curves of the scene's filaments, resampled to N points at equal arclength.

Shapes are sampled densely at uniform parameter a, with the fewest M = 1024, 2048, ...,
max(8N, 1024) points that resolve the curve and its speed to round-off (analytic shapes stop
at 1024: the resampler's cost grows like N*M), and resampled spectrally by
:func:`filvtk.curve.resample_equal_arclength`.  Polylines (``points``
and ``file`` shapes) first go through a smooth periodic cubic spline on the chord-length
parameter, since a polygon's corners would ring in a Fourier series.  Curve files are read by
:mod:`filvtk.curvefiles` (:data:`~filvtk.curvefiles.CURVE_FORMATS`).  A file that holds no
curve (empty, no line cells, fewer than 4 distinct points, coordinates that are not finite or
beyond :data:`MAX_COORDINATE`) is a one-line SceneError.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .curve import periodic_part, resample_equal_arclength, tangent_vectors
from .curvefiles import CURVE_FORMATS, read_point_list, read_polylines
from .errors import SceneError
from .schema import CHECKS, Ctx, Key, Params, positive, register_check

__all__ = ["InitialCurve", "FilamentSpec", "SHAPES", "PERIODIC_SHAPES", "CURVE_FORMATS",
           "initial_curve", "shape_function", "closed_polyline", "read_polylines",
           "read_point_list", "check_filament_shape", "common_period"]

#: largest coordinate a curve may have (lengths must stay finite in float64)
MAX_COORDINATE = 1e100


@dataclass(frozen=True)
class InitialCurve:
    """An initial filament: ``X`` (n, 3) at equal arclength from X[0]; ``closed`` False for a
    z-periodic piece, whose ``shift`` (0, 0, P) gives X(a + 2pi) = X(a) + shift (zeros for
    closed curves); ``length`` of one period."""

    X: np.ndarray
    closed: bool
    shift: np.ndarray
    length: float


@dataclass(frozen=True)
class FilamentSpec:
    """One ``[[filament]]`` of a scene: its shape, the shape's keys (defaults filled, lists as
    tuples), z-periodicity, perturbation, and ``properties``: the keys its model adds (a rod's
    ``twist``, a vortex's ``circulation``).  ``index`` is its position in the scene (error keys
    ``filament[i].path``)."""

    shape: str
    params: dict
    periodic: bool = False
    perturbation: tuple[int, float] = (2, 0.0)
    properties: Params = field(default_factory=Params)
    index: int = 0


# --- scene keys of the shapes ------------------------------------------------------------------
def _center() -> Key:
    return Key([0.0, 0.0, 0.0], "translation of the shape", "vector", size=3)


_HELIX = {"radius": positive(1.0, "helix radius"), "center": _center(),
          "axis": Key("z", "helix axis", "choice", choices=("z",))}

#: the keys of each shape (closed curves)
SHAPES: dict = {
    "circle": {"radius": positive(1.0, "radius"), "center": _center()},
    "ellipse": {"axes": Key([2.0, 1.0], "semi-axes [a, b] along x and y", "vector", low=0.0,
                            strict=True, size=2), "center": _center()},
    "helix": {**_HELIX, "major_radius": positive(3.0, "radius of the torus the helix winds on"),
              "turns": Key(5, "windings around the torus", "int", low=1)},
    "trefoil": {"scale": positive(1.0, "(sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t)"),
                "center": _center()},
    "thesis_curve": {"scale": positive(1.0, "(sin 2a, cos a, sin a + 2 cos 2a)"),
                     "center": _center()},
    "fourier": {c: Key(d, f"{c}(a) = c0 + sum a_k cos(ka) + b_k sin(ka): [c0, a1, b1, ...]",
                       "coeffs") for c, d in (("x", [0.0, 1.0, 0.0]), ("y", [0.0, 0.0, 1.0]),
                                              ("z", [0.0]))},
    "points": {"points": Key(None, "required: [[x, y, z], ...], >= 4 points", "points")},
    "file": {"path": Key(None, "required: curve file (.vtp, .vtk, .csv/.xyz/.txt point list, "
                         "meshio formats with line cells), relative to the scene's folder",
                         "str"),
             "polyline": Key(0, "which polyline of the file (0-based)", "int", low=0)},
}
#: z-periodic shapes (periodic = true): X = center + (r cos(ta), r sin(ta), pitch t a/2pi)
PERIODIC_SHAPES: dict = {
    "helix": {**_HELIX, "pitch": positive(2 * np.pi, "rise per turn; period pitch*turns"),
              "turns": Key(1, "turns per period", "int", low=1)},
}


def _check_points(key, v, name, ctx):
    if not isinstance(v, list) or not all(isinstance(p, list) for p in v):
        ctx.fail(name, v, "must be a list of [x, y, z] points")
    pts = [CHECKS["vector"](Key(None, "", "vector", size=3), p, name, ctx) for p in v]
    try:
        return closed_polyline(np.array(pts)).tolist()
    except ValueError as err:
        ctx.fail(name, v, str(err))


def check_filament_shape(d: dict, where: str, ctx: Ctx, base: Path | None) -> None:
    """The rules between a shape's keys that its schema cannot say; resolves a curve file's
    path against the scene's folder ``base``."""
    shape = d["shape"]
    if shape == "helix" and not d.get("periodic") and d["major_radius"] <= d["radius"]:
        ctx.fail(f"{where}.major_radius", d["major_radius"], f"must exceed radius = "
                 f"{d['radius']:g} (the toroidal helix would cross itself)")
    if shape == "fourier" and not any(any(d[c][1:]) for c in "xyz"):
        ctx.fail(f"{where}.x", d["x"], "the curve is a single point: give some a_k, b_k")
    if shape in ("points", "file"):
        name = "points" if shape == "points" else "path"
        if name not in d:
            ctx.fail(f"{where}.{name}", None, f"missing: shape {shape!r} needs {name!r}")
    if shape == "file":
        path = Path(d["path"]).expanduser()
        path = base / path if base is not None and not path.is_absolute() else path
        if not path.exists():
            ctx.fail(f"{where}.path", d["path"], f"no such curve file: {path}")
        if not path.is_file():
            ctx.fail(f"{where}.path", d["path"], f"not a regular file: {path}")
        d["path"] = str(path.resolve())


def common_period(curves, scene_path: str | None, coupling: str) -> np.ndarray | None:
    """None when every filament is closed, the common period shift when all are z-periodic.

    Raises SceneError for a mix, or for z-periodic filaments with different periods, when
    ``coupling`` (an effect's name) couples them.
    """
    periodic = [not c.closed for c in curves]
    if not any(periodic):
        return None
    if not all(periodic):
        i = periodic.index(False)
        raise SceneError(f"{coupling!r} couples filaments that must be all closed or all "
                         f"z-periodic; filament {i} is closed, filament "
                         f"{periodic.index(True)} is periodic", scene_path,
                         f"filament[{i}].periodic", False)
    shift = np.asarray(curves[0].shift, dtype=float)
    for i, c in enumerate(curves[1:], start=1):
        if not np.allclose(c.shift, shift, rtol=1e-12, atol=0.0):
            raise SceneError(f"z-periodic filaments coupled by {coupling!r} need one common "
                             f"period; filament 0 has {shift[2]:g}, filament {i} has "
                             f"{c.shift[2]:g} (pitch * turns)", scene_path,
                             f"filament[{i}].pitch", float(c.shift[2]))
    return shift


# --- analytic shapes: (params, a) -> (M, 3), without their center ------------------------------
def _circle(p: dict, a: np.ndarray) -> np.ndarray:
    r = p["radius"]
    return np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a)], axis=1)


def _ellipse(p: dict, a: np.ndarray) -> np.ndarray:
    ax, by = p["axes"]
    return np.stack([ax * np.cos(a), by * np.sin(a), np.zeros_like(a)], axis=1)


def _helix(p: dict, a: np.ndarray) -> np.ndarray:
    r, t = p["radius"], p["turns"]
    if "pitch" in p:                                    # z-periodic, period pitch * turns
        return np.stack([r * np.cos(t * a), r * np.sin(t * a), p["pitch"] * t * a / (2 * np.pi)],
                        axis=1)
    ring = p["major_radius"] + r * np.cos(t * a)        # toroidal helix, closed
    return np.stack([ring * np.cos(a), ring * np.sin(a), r * np.sin(t * a)], axis=1)


def _trefoil(p: dict, a: np.ndarray) -> np.ndarray:
    return p["scale"] * np.stack([np.sin(a) + 2 * np.sin(2 * a), np.cos(a) - 2 * np.cos(2 * a),
                                  -np.sin(3 * a)], axis=1)


def _thesis_curve(p: dict, a: np.ndarray) -> np.ndarray:
    return p["scale"] * np.stack([np.sin(2 * a), np.cos(a), np.sin(a) + 2 * np.cos(2 * a)],
                                 axis=1)


def _fourier(p: dict, a: np.ndarray) -> np.ndarray:
    def series(c: tuple) -> np.ndarray:
        c = np.asarray(c, dtype=float)
        ka = np.multiply.outer(a, np.arange(1, (c.size - 1) // 2 + 1))
        return c[0] + np.cos(ka) @ c[1::2] + np.sin(ka) @ c[2::2]

    return np.stack([series(p[c]) for c in "xyz"], axis=1)


_ANALYTIC = {"circle": _circle, "ellipse": _ellipse, "helix": _helix, "trefoil": _trefoil,
             "thesis_curve": _thesis_curve, "fourier": _fourier}


# --- polylines -----------------------------------------------------------------------------------
def closed_polyline(points: np.ndarray) -> np.ndarray:
    """The vertices of a closed polyline, without a repeated closing point.

    Raises ValueError (saying what is wrong) on non-finite coordinates or coordinates beyond
    :data:`MAX_COORDINATE`, fewer than 4 distinct points (all points equal, say),
    consecutive repeated points, or points all on one line.
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or not len(P) or not np.all(np.isfinite(P)):
        raise ValueError("must be a list of finite [x, y, z] points")
    big = float(np.abs(P).max())
    if big > MAX_COORDINATE:
        raise ValueError(f"coordinates must be at most {MAX_COORDINATE:g} in magnitude, got "
                         f"{big:g}")
    extent = float(np.ptp(P, axis=0).max(initial=0.0))
    if len(P) > 1 and (extent <= 1e-12 * big or extent < 1.0 / MAX_COORDINATE):
        raise ValueError("all its points are (nearly) equal: a closed curve needs at least 4 "
                         "distinct points")
    tol = 1e-12 * max(extent, 1e-300)
    if len(P) > 1 and np.linalg.norm(P[-1] - P[0]) <= tol:
        P = P[:-1]
    if len(P) < 4:
        raise ValueError(f"a closed curve needs at least 4 distinct points, got {len(P)}")
    gaps = np.linalg.norm(P - np.roll(P, 1, axis=0), axis=1)
    if np.any(gaps <= tol):
        j = int(np.argmax(gaps <= tol))
        raise ValueError(f"consecutive repeated points: point {(j - 1) % len(P)} equals "
                         f"point {j}")
    distinct = len(np.unique(P, axis=0))
    if distinct < 4:
        raise ValueError(f"a closed curve needs at least 4 distinct points, got {distinct}")
    spread = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    if spread[1] <= 1e-9 * spread[0]:
        raise ValueError("all its points lie on one straight line: a closed curve through them "
                         "folds back on itself; give points that span a plane")
    return P


def _spline(P: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Periodic cubic spline through the closed polyline P, on its chord-length parameter
    scaled to [0, 2pi), starting at P[0]."""
    from scipy.interpolate import CubicSpline

    loop = np.vstack([P, P[:1]])
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(loop, axis=0), axis=1))])
    return CubicSpline(t * (2 * np.pi / t[-1]), loop, axis=0, bc_type="periodic")


def _file_curve(spec: FilamentSpec, scene_path: str | None) -> np.ndarray:
    path = Path(spec.params["path"]).expanduser()
    if not path.is_absolute() and scene_path is not None:
        path = Path(scene_path).resolve().parent / path
    key = f"filament[{spec.index}].path"
    try:
        polylines = read_polylines(path)
    except (OSError, ValueError) as err:
        raise SceneError(f"bad curve file: {getattr(err, 'strerror', None) or err}", scene_path,
                         key, str(path)) from None
    k = spec.params.get("polyline", 0)
    if k >= len(polylines):
        raise SceneError(f"{path} has {len(polylines)} polyline(s): allowed 0.."
                         f"{len(polylines) - 1}", scene_path, f"filament[{spec.index}].polyline",
                         k)
    try:
        return closed_polyline(polylines[k])
    except ValueError as err:
        raise SceneError(f"bad curve in polyline {k}: {err}", scene_path, key,
                         str(path)) from None


def shape_function(spec: FilamentSpec,
                   scene_path: str | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """X(a) of a filament, (M,) parameters -> (M, 3) points, its center and perturbation
    included (before resampling).  Curve files are read here, once."""
    if spec.shape in _ANALYTIC:
        sample, center = _ANALYTIC[spec.shape], np.asarray(spec.params.get("center", 0.0))

        def base(a: np.ndarray) -> np.ndarray:
            return sample(spec.params, a) + center
    elif spec.shape == "points":
        base = _spline(closed_polyline(spec.params["points"]))
    elif spec.shape == "file":
        base = _spline(_file_curve(spec, scene_path))
    else:
        raise SceneError("unknown shape", scene_path, f"filament[{spec.index}].shape", spec.shape)
    mode, amplitude = spec.perturbation

    def curve(a: np.ndarray) -> np.ndarray:
        X = base(a)
        X[:, 2] += amplitude * np.cos(mode * a)
        return X

    return curve


def _resolved(X: np.ndarray, shift: np.ndarray | None, tol: float = 1e-13) -> bool:
    """True when the top half of the spectrum of X (periodic part) and of its speed is below
    tol relative to the largest mode."""
    with np.errstate(all="ignore"):
        Y, (_, speed) = periodic_part(X, shift), tangent_vectors(X, shift)
    for f in (Y, speed):
        c = np.abs(np.fft.rfft(f, axis=-1))
        if not c[..., c.shape[-1] // 2:].max() <= tol * c.max():
            return False
    return True


def initial_curve(spec: FilamentSpec, n: int, scene_path: str | None = None) -> InitialCurve:
    """The filament ``spec`` as n points at equal arclength.

    ``scene_path`` is the scene file: relative curve-file paths are taken from its folder and
    errors (SceneError) name it.
    """
    shift = np.zeros(3)
    if spec.periodic:
        shift[2] = spec.params["pitch"] * spec.params["turns"]
    curve, m, m_max = shape_function(spec, scene_path), 1024, max(8 * n, 1024)
    while True:
        with np.errstate(all="ignore"):
            X = curve(2 * np.pi * np.arange(m) / m)
        big = float(np.max(np.abs(X))) if np.all(np.isfinite(X)) else math.inf
        if not big <= MAX_COORDINATE or not np.all(np.abs(shift) <= MAX_COORDINATE):
            raise SceneError(f"the curve's coordinates reach {big:.3g}, more than "
                             f"{MAX_COORDINATE:g}: make it smaller", scene_path,
                             f"filament[{spec.index}].shape", spec.shape)
        if m >= m_max or _resolved(X, shift if spec.periodic else None):
            break
        m *= 2
    try:
        Xeq, length = resample_equal_arclength(X, n, shift=shift if spec.periodic else None)
    except ValueError as err:
        raise SceneError(f"cannot resample this curve to equal arclength: {err}", scene_path,
                         f"filament[{spec.index}].shape", spec.shape) from None
    return InitialCurve(np.asarray(Xeq), not spec.periodic, shift, float(length))


register_check("points", _check_points)
