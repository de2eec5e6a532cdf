"""The sweep file (interface section 6): read it, expand it into points, validate every point.

A sweep file names a base scene and values of its keys::

    base = "../clover.toml"          # a scene file, relative to the sweep file
    mode = "grid"                    # "grid": every combination | "zip": lists side by side
    name = "twist_map"               # optional (default: the file's stem): the default --out
    [parameters]                     # scene keys as for --set -> lists of values
    "filament.0.twist.total" = [1.0, 2.0, 3.0]
    "physics.twisting"       = [0.6, 1.0]
    [set]                            # overrides for every point
    "time.end" = 20.0

Keys are the dotted keys of ``filvtk run --set``; written unquoted (``time.end = 20.0``) TOML
nests them into tables, which are flattened back into dotted keys here.  Grid points are
numbered in the order of ``itertools.product`` over the parameters as written (the last one
varies fastest); zip points in list order.

:func:`validate` builds every point's scene and model (:func:`filvtk.validate`: everything a run
does before its first step: curve files read, resolution and memory checked, the model and its
effects built) before anything runs; the first bad point is a
:class:`PointError`, a :class:`~filvtk.errors.SceneError` whose one line names the point, its
parameter values, and the key and value that are wrong.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import SceneError
from ..schema import LIST_INDEX, toml_value

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["MODES", "Point", "SweepPlan", "PointError", "load_sweep", "validate", "to_toml",
           "value_text"]

#: the values of ``mode``
MODES = ("grid", "zip")
_KEYS = ("base", "mode", "name", "parameters", "set")


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its number, its parameter values and every override it runs with.

    Attributes
    ----------
    index : 0-based number; the point's run folder is ``DIR/points/{label}``
    values : parameter key -> value, in the order of the sweep file
    overrides : the sweep's ``[set]`` with ``values`` on top (for :func:`filvtk.load_scene`)
    """

    index: int
    values: dict
    overrides: dict

    @property
    def label(self) -> str:
        """The point's number as four digits (``0007``)."""
        return f"{self.index:04d}"

    def describe(self) -> str:
        """``key = value, ...`` of its parameters."""
        return ", ".join(f"{k} = {value_text(v)}" for k, v in self.values.items())


@dataclass(frozen=True)
class SweepPlan:
    """A read and checked sweep file, expanded into its points.

    Attributes
    ----------
    path : the sweep file
    name : ``name`` or the file's stem
    base : the base scene, an absolute path
    mode : "grid" or "zip"
    parameters : key -> list of values
    set : key -> value, for every point (the file's ``[set]`` and the caller's overrides)
    points : every point, in order
    """

    path: Path
    name: str
    base: Path
    mode: str
    parameters: dict
    set: dict
    points: tuple

    def resolved(self, scene_hashes: list[str]) -> dict:
        """The resolved sweep (written to ``DIR/sweep.toml``): the absolute base, the mode, the
        parameters, the overrides and every point with the SHA-256 of its resolved scene, so
        that ``--resume`` can tell whether anything changed."""
        points = [{"index": p.index, **p.values, "scene_sha256": h}
                  for p, h in zip(self.points, scene_hashes, strict=True)]
        return {"name": self.name, "base": str(self.base), "mode": self.mode,
                "parameters": self.parameters, "set": self.set, "point": points}


class PointError(SceneError):
    """A point of a sweep whose scene is invalid (exit 2).

    ``str(err)`` is one line: the sweep file, the point's number and parameter values, then the
    scene's own error (key, value, what is allowed).  ``key`` and ``value`` are the scene
    error's; ``point`` is the point's index.
    """

    def __init__(self, sweep_file: str, point: Point, err: SceneError):
        what = f"{err.key} = {err.value!r}: {err.message}" if err.key is not None else err.message
        super().__init__(f"point {point.label} ({point.describe()}): {what}", sweep_file)
        self.key, self.value, self.point = err.key, err.value, point.index


def _fail(path, key, value, message):
    raise SceneError(message, str(path), key, value)


def _flatten(table: dict, prefix: str = "") -> dict:
    """``{"time": {"end": 1}}`` -> ``{"time.end": 1}`` (quoted dotted keys stay as they are)."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _leaves(key: str, values: list) -> set[str]:
    """The dotted keys that ``key`` set to each of ``values`` sets: a table's own keys (a table
    value sets its keys in the scene's table, the others stay; an empty one none), else
    ``key``."""
    leaves = set()
    for value in values:
        leaves |= {f"{key}.{k}" for k in _flatten(value)} if isinstance(value, dict) else {key}
    return leaves


def _replaces(later: set[str], earlier: set[str]) -> bool:
    """Whether the dotted scene keys ``later``, set after ``earlier``, replace a value that
    ``earlier`` set: a key of ``later`` names one of ``earlier`` or a table above it,
    ``filament.KEY`` standing for ``filament.I.KEY`` of every I (``filament.0.twist.total``
    replaces what ``filament.twist.total`` set on filament 0, and the other way round).  A
    key below one of ``earlier`` only changes part of it (the stiffness of an obstacle in a
    list of obstacles set before)."""
    return any(len(k) <= len(m) and all(x == y or "*" in (x, y)
                                        for x, y in zip(k, m, strict=False))
               for k in map(_place, later) for m in map(_place, earlier))


def _place(key: str) -> list[str]:
    """The parts of a dotted key, its list indices as numbers (``filament.00`` is
    ``filament.0``) and ``*`` for the filament of ``filament.KEY``, which is every one."""
    parts = [str(int(p)) if LIST_INDEX.fullmatch(p) else p for p in key.split(".")]
    if parts[0] == "filament" and (len(parts) == 1 or not LIST_INDEX.fullmatch(parts[1])):
        parts.insert(1, "*")
    return parts


def _read(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        _fail(path, None, None, "no such sweep file")
    except (OSError, UnicodeDecodeError) as err:
        _fail(path, None, None, f"cannot read the sweep file: {err}")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        _fail(path, None, None, f"TOML syntax error: {err}")


def load_sweep(path: str | Path, overrides: dict | None = None) -> SweepPlan:
    """Read and check a sweep file and expand it into points (no scene is built yet).

    Parameters
    ----------
    path : the sweep file
    overrides : dotted scene keys -> values for every point, on top of the file's ``[set]``
        (``filvtk sweep --set``); a parameter may not be overridden

    Raises
    ------
    SceneError
        For a mistake in the sweep file: the file, the key and the value named.
    """
    path = Path(path)
    raw = _read(path)
    for key in raw:
        if key not in _KEYS:
            close = difflib.get_close_matches(key, _KEYS, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            _fail(path, key, raw[key], f"unknown key; {hint}allowed keys: {', '.join(_KEYS)}")
    if not isinstance(raw.get("base"), str) or not raw["base"]:
        _fail(path, "base", raw.get("base"), "required: the scene file the points start from "
              "(a path relative to the sweep file)")
    base = (path.resolve().parent / raw["base"]).resolve()
    if not base.is_file():
        _fail(path, "base", raw["base"], f"not a file: give a scene file ({base})"
              if base.exists() else f"no such scene file ({base})")
    mode = raw.get("mode", "grid")
    if mode not in MODES:
        _fail(path, "mode", mode, "allowed: 'grid' (every combination), 'zip' (the lists side "
              "by side)")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name or "/" in name:
        _fail(path, "name", name, "must be a non-empty string without '/'")
    parameters = _parameters(path, raw.get("parameters"), mode)
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        _fail(path, "set", fixed, "must be a table of scene keys and values")
    fixed = {**_flatten(fixed), **(overrides or {})}
    for key in fixed:
        if key in parameters:
            _fail(path, f"set.{key}", fixed[key], "is also a parameter: set it in one place")
        same = next((p for p in parameters if _replaces(_leaves(p, parameters[p]),
                                                         _leaves(key, [fixed[key]]))), None)
        if same is not None:                      # the points would not run this value
            _fail(path, f"set.{key}", fixed[key], f"is replaced by the parameter {same!r} "
                  "(set after it): set it in one place")
    if mode == "grid":
        combos = itertools.product(*parameters.values())
    else:
        combos = zip(*parameters.values(), strict=True)        # lengths checked above
    points = []
    for i, combo in enumerate(combos):
        values = dict(zip(parameters, combo, strict=True))
        points.append(Point(i, values, {**fixed, **values}))
    return SweepPlan(path, name, base, mode, parameters, fixed, tuple(points))


def _parameters(path: Path, raw: object, mode: str) -> dict:
    if not isinstance(raw, dict) or not raw:
        _fail(path, "parameters", raw, "required: a table of scene keys and their lists of "
              "values, e.g. \"physics.twisting\" = [0.6, 1.0]")
    parameters = _flatten(raw)
    for i, (key, values) in enumerate(parameters.items()):
        if not isinstance(values, list) or not values:
            _fail(path, f"parameters.{key}", values, "must be a non-empty list of values")
        same = next((p for p in list(parameters)[:i] if _replaces(_leaves(key, values),
                                                                  _leaves(p, parameters[p]))),
                    None)
        if same is not None:                      # the table would show values not run
            _fail(path, f"parameters.{key}", values, f"replaces what the parameter {same!r} "
                  "sets: give it once")
    if mode == "zip":
        lengths = {k: len(v) for k, v in parameters.items()}
        first = next(iter(parameters))
        for key, n in lengths.items():
            if n != lengths[first]:
                _fail(path, f"parameters.{key}", parameters[key],
                      f"mode 'zip' needs lists of one length: {n} values here, "
                      f"{lengths[first]} for {first!r}")
    return parameters


def scene_hash(scene) -> str:
    """SHA-256 of a scene's fully resolved data (what a point runs)."""
    text = json.dumps(scene.data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def validate(plan: SweepPlan, points=None) -> list[str]:
    """Build every point's scene and model (or those of ``points``); return the hashes of the
    scenes.

    Raises
    ------
    PointError
        For the first point whose scene or model cannot be built.
    """
    from .. import load_scene
    from .. import validate as check

    hashes = []
    for point in plan.points if points is None else points:
        try:
            scene = load_scene(plan.base, overrides=point.overrides)
            check(scene)
        except SceneError as err:
            raise PointError(str(plan.path), point, err) from None
        hashes.append(scene_hash(scene))
    return hashes


# --- TOML out ------------------------------------------------------------------------------------
#: a value as TOML text (read back equal by ``tomllib``)
value_text = toml_value


def to_toml(resolved: dict) -> str:
    """TOML text of :meth:`SweepPlan.resolved` (read back equal by ``tomllib``)."""
    lines = ["# filvtk sweep, resolved"]
    lines += [f"{k} = {value_text(resolved[k])}" for k in ("name", "base", "mode")]
    for table in ("parameters", "set"):
        lines += ["", f"[{table}]"]
        lines += [f"{json.dumps(k)} = {value_text(v)}" for k, v in resolved[table].items()]
    for point in resolved["point"]:
        lines += ["", "[[point]]"]
        lines += [f"{json.dumps(k)} = {value_text(v)}" for k, v in point.items()]
    return "\n".join(lines) + "\n"
