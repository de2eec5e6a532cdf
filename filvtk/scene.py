"""Scene files: TOML -> a typed, validated, fully resolved :class:`Scene` (INTERFACE section 1).

Every key, its default, what is allowed and what it means is written once, in the tables
``SCHEMA`` (top level), ``FILAMENT`` (keys of every ``[[filament]]``) and ``SHAPES`` (the keys
of each shape); :func:`reference` prints them.  Keys without a default there (``name``,
``time.scheme``, ``effects.contact.enabled``, ``filament.shape``, ``path``) are computed or
required, as their doc says.  Every mistake raises :class:`filvtk.errors.SceneError`, one line
naming the file, the dotted key and the value and saying what is allowed.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import numpy as np

from . import timesteppers as _timesteppers
from .errors import SceneError
from .shapes import closed_polyline

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Scene", "FilamentSpec", "Physics", "Contact", "Effects", "Output", "load_scene",
           "scene_from_dict", "parse_overrides", "reference", "default_scheme", "to_toml"]

MODELS = ("curvature_flow", "kirchhoff", "vortex")
SCHEMES = tuple(_timesteppers.SCHEMES)          # the registry: sbdf1..4, cnab2, mcnab2, cnlf, rk4
FORMULATIONS = ("k1k2w", "ktau", "cartesian")
FORMATS = ("pvd", "h5", "vtkhdf")
RELTOL = 1e-9            # dt must divide output.every to this relative tolerance


@dataclass(frozen=True)
class Key:
    """One scene key.

    ``default`` None means required or computed (the doc says which).  ``kind`` is one of
    float, int, bool, str, choice, vector (``size`` numbers), formats, pairs, coeffs, points;
    ``low`` is the smallest allowed number (excluded when ``strict``).
    """

    default: object
    doc: str
    kind: str = "float"
    low: float | None = None
    strict: bool = False
    choices: tuple = ()
    size: int = 0
    even: bool = False


def _pos(default: float, doc: str) -> Key:
    return Key(default, doc, low=0.0, strict=True)


def _center() -> Key:
    return Key([0.0, 0.0, 0.0], "translation of the shape", "vector", size=3)


SCHEMA: dict = {
    "name": Key(None, "used for output names; default: the scene file's stem, else 'scene'",
                "str"),
    "model": Key("curvature_flow", "the physics", "choice", choices=MODELS),
    "grid": {"points": Key(256, "nodes per filament; even, >= 16", "int", low=16, even=True)},
    "time": {
        "dt": _pos(1e-3, "time step; must divide output.every"),
        "end": _pos(1.0, "simulated end time"),
        "scheme": Key(None, "default: 'rk4' for cartesian, 'cnlf' for vortex, else 'sbdf4'",
                      "choice", choices=SCHEMES),
        "formulation": Key("k1k2w", "'ktau' and 'cartesian': curvature_flow only", "choice",
                           choices=FORMULATIONS),
        "gauge": Key("uniform", "frame gauge, curvature_flow only", "choice",
                     choices=("uniform", "lambda3")),
    },
    "physics": {
        "bending": _pos(1.0, "bending modulus A"),
        "twisting": _pos(1.0, "twisting modulus C"),
        "drag": {"translational": _pos(1.0, "translational drag eta1"),
                 "rotational": _pos(1.0, "rotational drag eta2")},
        "core_size": _pos(0.05, "vortex core size delta (biot_savart)"),
    },
    "effects": {
        "contact": {
            "enabled": Key(None, "default: true when the contact table is given", "bool"),
            "law": Key("ramp", "'ramp': linear repulsion; 'thesis': power law (2.107)",
                       "choice", choices=("ramp", "thesis")),
            "distance": _pos(10.0, "ramp: contact distance in grid spacings"),
            "stiffness": _pos(100.0, "ramp: stiffness K"),
            "exclude": Key(20, "pairs this many grid points apart or fewer never interact",
                           "int", low=0),
            "power": _pos(10.0, "thesis: power of |d| in the kernel"),
            "cutoffs": Key([[12.0, 0.005], [8.0, 0.1]],
                           "thesis: [distance in grid spacings, strength] pairs", "pairs"),
        },
        "interaction": Key("none", "between vortex filaments", "choice",
                           choices=("none", "kmd", "biot_savart")),
    },
    "output": {
        "every": _pos(0.1, "simulated time between frames"),
        "tube": {"radius": _pos(0.07, "tube radius"),
                 "sides": Key(16, "tube sides", "int", low=3)},
        "formats": Key(["pvd", "h5"], "any of 'pvd', 'h5', 'vtkhdf'", "formats",
                       choices=FORMATS),
        "checkpoint_every": _pos(1.0, "time between checkpoints, a multiple of every; when not "
                                 "given: 1.0 rounded up to a multiple of every"),
    },
}

_HELIX = {"radius": _pos(1.0, "helix radius"), "center": _center(),
          "axis": Key("z", "helix axis", "choice", choices=("z",))}

#: the keys of each shape (closed curves)
SHAPES: dict = {
    "circle": {"radius": _pos(1.0, "radius"), "center": _center()},
    "ellipse": {"axes": Key([2.0, 1.0], "semi-axes [a, b] along x and y", "vector", low=0.0,
                            strict=True, size=2), "center": _center()},
    "helix": {**_HELIX, "major_radius": _pos(3.0, "radius of the torus the helix winds on"),
              "turns": Key(5, "windings around the torus", "int", low=1)},
    "trefoil": {"scale": _pos(1.0, "(sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t)"),
                "center": _center()},
    "thesis_curve": {"scale": _pos(1.0, "(sin 2a, cos a, sin a + 2 cos 2a)"),
                     "center": _center()},
    "fourier": {c: Key(d, f"{c}(a) = c0 + sum a_k cos(ka) + b_k sin(ka): [c0, a1, b1, ...]",
                       "coeffs") for c, d in (("x", [0.0, 1.0, 0.0]), ("y", [0.0, 0.0, 1.0]),
                                              ("z", [0.0]))},
    "points": {"points": Key(None, "required: [[x, y, z], ...], >= 4 points", "points")},
    "file": {"path": Key(None, "required: curve file, relative to the scene's folder", "str"),
             "polyline": Key(0, "which polyline of the file (0-based)", "int", low=0)},
}
#: z-periodic shapes (periodic = true): X = center + (r cos(ta), r sin(ta), pitch t a/2pi)
PERIODIC_SHAPES: dict = {
    "helix": {**_HELIX, "pitch": _pos(2 * math.pi, "rise per turn; period pitch*turns"),
              "turns": Key(1, "turns per period", "int", low=1)},
}

#: keys of every [[filament]] table, besides those of its shape
FILAMENT: dict = {
    "shape": Key(None, "required", "choice", choices=tuple(SHAPES)),
    "twist": {"total": Key(0.0, "total twist Tw (kirchhoff)"),
              "profile": Key("uniform", "twist density profile (kirchhoff)", "choice",
                             choices=("uniform", "localized", "sine"))},
    "circulation": Key(1.0, "circulation Gamma (vortex)"),
    "periodic": Key(False, "true: z-periodic filament (vortex model, helix only)", "bool"),
    "perturbation": {"mode": Key(2, "z displacement amplitude*cos(mode*a)", "int", low=1),
                     "amplitude": Key(0.0, "z displacement amplitude")},
}


def _default(dotted: str):
    node = SCHEMA
    for part in dotted.split("."):
        node = node[part]
    return copy.deepcopy(node.default)


def default_scheme(model: str, formulation: str) -> str:
    """The time scheme used when ``time.scheme`` is not given."""
    if formulation == "cartesian":
        return "rk4"
    return "cnlf" if model == "vortex" else "sbdf4"


# --- the typed result ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FilamentSpec:
    """One ``[[filament]]``: its shape, the shape's keys (defaults filled) and its properties.

    ``index`` is its position in the scene (for error keys ``filament[i].path``).
    """

    shape: str
    params: dict
    twist_total: float = 0.0
    twist_profile: str = "uniform"
    circulation: float = 1.0
    periodic: bool = False
    perturbation: tuple[int, float] = (2, 0.0)
    index: int = 0


@dataclass(frozen=True)
class Physics:
    """Model parameters ([physics])."""

    bending: float = _default("physics.bending")
    twisting: float = _default("physics.twisting")
    drag_translational: float = _default("physics.drag.translational")
    drag_rotational: float = _default("physics.drag.rotational")
    core_size: float = _default("physics.core_size")


@dataclass(frozen=True)
class Contact:
    """Self-contact of a rod ([effects.contact]); distances in grid spacings."""

    enabled: bool = False
    law: str = _default("effects.contact.law")
    distance: float = _default("effects.contact.distance")
    stiffness: float = _default("effects.contact.stiffness")
    exclude: int = _default("effects.contact.exclude")
    power: float = _default("effects.contact.power")
    cutoffs: tuple[tuple[float, float], ...] = ((12.0, 0.005), (8.0, 0.1))


@dataclass(frozen=True)
class Effects:
    """Which extra terms are simulated ([effects])."""

    contact: Contact = field(default_factory=Contact)
    interaction: str = _default("effects.interaction")


@dataclass(frozen=True)
class Output:
    """What is written and how often ([output])."""

    every: float = _default("output.every")
    tube_radius: float = _default("output.tube.radius")
    tube_sides: int = _default("output.tube.sides")
    formats: tuple[str, ...] = ("pvd", "h5")
    checkpoint_every: float = _default("output.checkpoint_every")


@dataclass(frozen=True)
class Scene:
    """A validated scene.  ``data`` is the fully resolved nested dict (every default filled
    in); :meth:`to_toml` writes it.  ``path`` (where it was read from) is not compared."""

    path: str | None = field(default=None, compare=False)
    name: str = "scene"
    model: str = _default("model")
    points: int = _default("grid.points")
    dt: float = _default("time.dt")
    end: float = _default("time.end")
    scheme: str = "sbdf4"
    formulation: str = _default("time.formulation")
    gauge: str = _default("time.gauge")
    filaments: tuple[FilamentSpec, ...] = ()
    physics: Physics = field(default_factory=Physics)
    effects: Effects = field(default_factory=Effects)
    output: Output = field(default_factory=Output)
    data: dict = field(default_factory=dict, repr=False)

    def to_toml(self) -> str:
        """The resolved scene as TOML text that :func:`load_scene` reads back equal."""
        return "# filvtk scene, fully resolved\n" + to_toml(self.data)


# --- checking values ----------------------------------------------------------------------------
class _Ctx:
    def __init__(self, file: str):
        self.file = file

    def fail(self, key: str | None, value: object, message: str) -> NoReturn:
        raise SceneError(" ".join(message.split()), self.file, key, _Shown.wrap(value))


class _Shown:
    """A value whose repr is cut short, so an error stays one readable line."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text

    @classmethod
    def wrap(cls, value: object) -> object:
        text = repr(value)
        return value if len(text) <= 60 and "\n" not in text else cls(text[:57] + "...")


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _bound(key: Key) -> str:
    return "" if key.low is None else f" {'>' if key.strict else '>='} {key.low:g}"


def _number(key: Key, v: object, name: str, ctx: _Ctx, what: str = "a number") -> float:
    if not _is_number(v):
        ctx.fail(name, v, f"must be {what}{_bound(key)}")
    if not math.isfinite(v):
        ctx.fail(name, v, "must be finite")
    if key.low is not None and (v < key.low or (key.strict and v == key.low)):
        ctx.fail(name, v, f"out of range: must be{_bound(key)}")
    return float(v)


def _numbers(key: Key, v: object, name: str, ctx: _Ctx, size: int = 0) -> list[float]:
    what = f"a list of {size} numbers" if size else "a list of numbers"
    if not isinstance(v, list) or (size and len(v) != size) or not v:
        ctx.fail(name, v, f"must be {what}")
    return [_number(key, x, name, ctx, what) for x in v]


def _check_float(key, v, name, ctx):
    return _number(key, v, name, ctx)


def _check_int(key, v, name, ctx):
    if not isinstance(v, int) or isinstance(v, bool):
        ctx.fail(name, v, f"must be an integer{_bound(key)}{' and even' if key.even else ''}")
    _number(key, v, name, ctx)
    if key.even and v % 2:
        ctx.fail(name, v, "must be even")
    return v


def _check_bool(key, v, name, ctx):
    if not isinstance(v, bool):
        ctx.fail(name, v, "must be true or false")
    return v


def _check_str(key, v, name, ctx):
    if not isinstance(v, str) or not v.strip():
        ctx.fail(name, v, "must be a non-empty string")
    return v


def _check_choice(key, v, name, ctx):
    if not isinstance(v, str) or v not in key.choices:
        hint = _did_you_mean(v, key.choices) if isinstance(v, str) else ""
        ctx.fail(name, v, f"{hint}must be one of {', '.join(map(repr, key.choices))}")
    return v


def _check_formats(key, v, name, ctx):
    allowed = ", ".join(map(repr, key.choices))
    if (not isinstance(v, list) or not v or len(set(map(str, v))) != len(v)
            or any(f not in key.choices for f in v)):
        ctx.fail(name, v, f"must be a non-empty list of distinct formats from {allowed}")
    return list(v)


def _check_vector(key, v, name, ctx):
    return _numbers(key, v, name, ctx, key.size)


def _check_pairs(key, v, name, ctx):
    if not isinstance(v, list) or not v or not all(isinstance(p, list) for p in v):
        ctx.fail(name, v, "must be a list of [distance, strength] pairs")
    pairs = [_numbers(Key(0, "", low=0.0), p, name, ctx, 2) for p in v]
    if any(d <= 0 for d, _ in pairs):
        ctx.fail(name, v, "distances must be > 0")
    return pairs


def _check_coeffs(key, v, name, ctx):
    c = _numbers(key, v, name, ctx)
    if len(c) % 2 == 0:
        ctx.fail(name, v, "must have odd length: [c0, a1, b1, a2, b2, ...]")
    return c


def _check_points(key, v, name, ctx):
    if not isinstance(v, list) or not all(isinstance(p, list) for p in v):
        ctx.fail(name, v, "must be a list of [x, y, z] points")
    pts = [_numbers(key, p, name, ctx, 3) for p in v]
    try:
        return closed_polyline(np.array(pts)).tolist()
    except ValueError as err:
        ctx.fail(name, v, str(err))


_CHECKS = {"float": _check_float, "int": _check_int, "bool": _check_bool, "str": _check_str,
           "choice": _check_choice, "formats": _check_formats, "vector": _check_vector,
           "pairs": _check_pairs, "coeffs": _check_coeffs, "points": _check_points}


def _did_you_mean(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    close = close or [o for o in options if len(word) >= 3 and o.startswith(word)][:1]
    return f"did you mean {close[0]!r}? " if close else ""


def _table(schema: dict, raw: object, where: str, ctx: _Ctx, label: str = "") -> dict:
    """Check a table against its schema; return it with every default filled in."""
    if not isinstance(raw, dict):
        ctx.fail(where, raw, "must be a table")
    dotted = f"{where}." if where else ""
    for name in raw:
        if name not in schema:
            ctx.fail(dotted + name, raw[name], f"unknown key{label}; {_did_you_mean(name, schema)}"
                     f"allowed keys: {', '.join(schema)}")
    out = {}
    for name, spec in schema.items():
        if isinstance(spec, dict):
            out[name] = _table(spec, raw.get(name, {}), dotted + name, ctx)
        elif name in raw:
            out[name] = _CHECKS[spec.kind](spec, raw[name], dotted + name, ctx)
        elif spec.default is not None:
            out[name] = copy.deepcopy(spec.default)
    return out


# --- whole-scene rules --------------------------------------------------------------------------
def _check_multiple(ctx: _Ctx, name: str, value: float, unit_name: str, unit: float,
                    big: bool) -> None:
    """Fail unless the larger of value, unit is an integer multiple of the smaller."""
    ratio = unit / value if not big else value / unit
    k = round(ratio)
    if k >= 1 and abs(ratio - k) <= RELTOL * ratio:
        return
    if big:
        ctx.fail(name, value, f"must be a multiple of {unit_name} = {unit:g} "
                 f"(ratio {ratio:.6g}), e.g. {max(k, 1) * unit:g}")
    if ratio < 1:
        ctx.fail(name, value, f"must be <= {unit_name} = {unit:g} and divide it")
    lo, hi = unit / math.ceil(ratio), unit / math.floor(ratio)
    ctx.fail(name, value, f"must divide {unit_name} = {unit:g} (ratio {ratio:.6g}), "
             f"e.g. {lo:.6g} or {hi:.6g}")


def _check_time(d: dict, raw: dict, ctx: _Ctx) -> None:
    model, time, out = d["model"], d["time"], d["output"]
    form, scheme = time["formulation"], time["scheme"]
    if form != "k1k2w" and model != "curvature_flow":
        ctx.fail("time.formulation", form, f"is for model 'curvature_flow' only (model is "
                 f"{model!r}); allowed: 'k1k2w'")
    if scheme == "rk4" and form != "cartesian":
        ctx.fail("time.scheme", scheme, f"is explicit, for formulation 'cartesian' only "
                 f"(formulation is {form!r}); allowed: "
                 f"{', '.join(repr(x) for x in SCHEMES if x != 'rk4')}")
    if form == "cartesian" and scheme != "rk4":
        ctx.fail("time.scheme", scheme, "formulation 'cartesian' needs scheme 'rk4'")
    if "gauge" in raw.get("time", {}) and model != "curvature_flow":
        ctx.fail("time.gauge", time["gauge"], f"is for model 'curvature_flow' only (model is "
                 f"{model!r})")
    _check_multiple(ctx, "time.dt", time["dt"], "output.every", out["every"], big=False)
    _check_multiple(ctx, "output.checkpoint_every", out["checkpoint_every"], "output.every",
                    out["every"], big=True)


def _check_effects(d: dict, ctx: _Ctx) -> None:
    model, fx = d["model"], d["effects"]
    if fx["contact"]["enabled"] and model != "kirchhoff":
        ctx.fail("effects.contact.enabled", True, f"contact is for model 'kirchhoff' only "
                 f"(model is {model!r}); set enabled = false or remove it")
    if fx["interaction"] != "none" and model != "vortex":
        ctx.fail("effects.interaction", fx["interaction"], f"is for model 'vortex' only "
                 f"(model is {model!r}); allowed: 'none'")


def _filament_list(raw: object, model: str, ctx: _Ctx) -> list:
    fils = [raw] if isinstance(raw, dict) else raw
    if not isinstance(fils, list):
        ctx.fail("filament", raw, "must be an array of tables: [[filament]] shape = ...")
    if not fils:
        ctx.fail("filament", fils, f"missing: model {model!r} needs "
                 f"{'at least' if model == 'vortex' else 'exactly'} one [[filament]] table")
    if model != "vortex" and len(fils) != 1:
        ctx.fail("filament", _Shown(f"<{len(fils)} filaments>"),
                 f"model {model!r} takes exactly one [[filament]]")
    return fils


def _filament(raw: object, i: int, model: str, ctx: _Ctx,
              base: Path | None) -> tuple[FilamentSpec, dict]:
    where = f"filament[{i}]"
    if not isinstance(raw, dict):
        ctx.fail(where, raw, "must be a table: [[filament]] shape = ...")
    shapes = ", ".join(map(repr, SHAPES))
    if "shape" not in raw:
        ctx.fail(f"{where}.shape", None, f"missing: every filament needs a shape, one of {shapes}")
    shape = _check_choice(FILAMENT["shape"], raw["shape"], f"{where}.shape", ctx)
    periodic = _check_bool(FILAMENT["periodic"], raw.get("periodic", False),
                           f"{where}.periodic", ctx)
    if periodic and model != "vortex":
        ctx.fail(f"{where}.periodic", True, f"z-periodic filaments are for model 'vortex' only "
                 f"(model is {model!r})")
    if periodic and shape not in PERIODIC_SHAPES:
        ctx.fail(f"{where}.periodic", True, f"shape {shape!r} cannot be z-periodic; allowed: "
                 f"{', '.join(map(repr, PERIODIC_SHAPES))}")
    keys = (PERIODIC_SHAPES if periodic else SHAPES)[shape]
    label = f" for shape {shape!r}" + (" with periodic = true" if periodic else "")
    d = _table({**FILAMENT, **keys}, raw, where, ctx, label)
    for name, only in (("twist", "kirchhoff"), ("circulation", "vortex")):
        if name in raw and model != only:
            ctx.fail(f"{where}.{name}", raw[name], f"is for model {only!r} only (model is "
                     f"{model!r})")
        if model != only:
            del d[name]
    _check_shape(d, where, ctx, base)
    d = {"shape": shape, **{k: d[k] for k in keys if k in d},
         **{k: v for k, v in d.items() if k not in keys and k != "shape"}}
    spec = FilamentSpec(
        shape, {k: _freeze(d[k]) for k in keys},
        twist_total=d.get("twist", {}).get("total", 0.0),
        twist_profile=d.get("twist", {}).get("profile", "uniform"),
        circulation=d.get("circulation", 1.0), periodic=periodic,
        perturbation=(d["perturbation"]["mode"], d["perturbation"]["amplitude"]), index=i)
    return spec, d


def _check_shape(d: dict, where: str, ctx: _Ctx, base: Path | None) -> None:
    shape = d["shape"]
    if shape == "helix" and not d["periodic"] and d["major_radius"] <= d["radius"]:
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
        if not path.is_file():
            ctx.fail(f"{where}.path", d["path"], f"no such curve file: {path}")
        d["path"] = str(path.resolve())


def _in_order(table: dict, schema: dict) -> dict:
    return {k: table[k] for k in schema if k in table}


def _freeze(v: object) -> object:
    return tuple(_freeze(x) for x in v) if isinstance(v, list) else v


# --- building -----------------------------------------------------------------------------------
def _build(raw: dict, ctx: _Ctx, path: str | None, base: Path | None) -> Scene:
    raw = dict(raw)
    fil_raw = raw.pop("filament", [])
    d = _table(SCHEMA, raw, "", ctx)
    name = d.get("name", Path(path).stem if path else "scene")
    if re.search(r"[/\\\x00-\x1f]", name):
        ctx.fail("name", name, "must be a plain name without '/', '\\' or control characters")
    model, time, contact = d["model"], d["time"], d["effects"]["contact"]
    time.setdefault("scheme", default_scheme(model, time["formulation"]))
    contact.setdefault("enabled", "contact" in raw.get("effects", {}))
    if "checkpoint_every" not in raw.get("output", {}):
        every = d["output"]["every"]
        d["output"]["checkpoint_every"] = every * max(1, math.ceil(1.0 / every - RELTOL))
    d["time"] = time = _in_order(time, SCHEMA["time"])
    d["effects"]["contact"] = _in_order(contact, SCHEMA["effects"]["contact"])
    _check_time(d, raw, ctx)
    _check_effects(d, ctx)
    if model != "curvature_flow":
        del time["gauge"]
    specs, fdata = [], []
    for i, f in enumerate(_filament_list(fil_raw, model, ctx)):
        spec, fd = _filament(f, i, model, ctx, base)
        specs.append(spec)
        fdata.append(fd)
    data = {"name": name, "model": model, "grid": d["grid"], "time": time, "filament": fdata,
            "physics": d["physics"], "effects": d["effects"], "output": d["output"]}
    return _typed(data, path, tuple(specs))


def _typed(d: dict, path: str | None, specs: tuple[FilamentSpec, ...]) -> Scene:
    time, ph, c, out = d["time"], d["physics"], d["effects"]["contact"], d["output"]
    contact = Contact(c["enabled"], c["law"], c["distance"], c["stiffness"], c["exclude"],
                      c["power"], _freeze(c["cutoffs"]))
    return Scene(
        path=path, name=d["name"], model=d["model"], points=d["grid"]["points"],
        dt=time["dt"], end=time["end"], scheme=time["scheme"], formulation=time["formulation"],
        gauge=time.get("gauge", Scene.gauge), filaments=specs,
        physics=Physics(ph["bending"], ph["twisting"], ph["drag"]["translational"],
                        ph["drag"]["rotational"], ph["core_size"]),
        effects=Effects(contact, d["effects"]["interaction"]),
        output=Output(out["every"], out["tube"]["radius"], out["tube"]["sides"],
                      tuple(out["formats"]), out["checkpoint_every"]),
        data=d)


def _apply_overrides(raw: dict, overrides: dict[str, object], ctx: _Ctx) -> None:
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        targets, rest = [raw], parts
        if parts[0] == "filament":
            fils = raw.get("filament", [])
            fils = [fils] if isinstance(fils, dict) else fils
            if not isinstance(fils, list) or not fils:
                ctx.fail(dotted, value, "the scene has no [[filament]] to set")
            targets, rest = fils, parts[1:]
            if rest and rest[0].isdigit():
                if int(rest[0]) >= len(fils):
                    ctx.fail(dotted, value, f"filament index out of range: the scene has "
                             f"{len(fils)} filament(s), 0..{len(fils) - 1}")
                targets, rest = [fils[int(rest[0])]], rest[1:]
        if not rest or not all(rest):
            ctx.fail(dotted, value, "not a key: use dotted names like time.dt or "
                     "filament.0.radius")
        for table in targets:
            _set(table, rest, value, dotted, ctx)


def _set(table: object, parts: list[str], value: object, dotted: str, ctx: _Ctx) -> None:
    for part in parts[:-1]:
        if not isinstance(table, dict):
            break
        table = table.setdefault(part, {})
    if not isinstance(table, dict):
        ctx.fail(dotted, value, f"cannot set: {'.'.join(parts[:-1])} is not a table")
    table[parts[-1]] = copy.deepcopy(value)


def scene_from_dict(data: dict, source: str = "<dict>",
                    overrides: dict[str, object] | None = None) -> Scene:
    """Build a scene from a nested dict shaped like the TOML file (not modified).

    Relative curve-file paths are taken relative to the current folder; errors name
    ``source`` as the file.
    """
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        ctx.fail(None, data, "a scene must be a table")
    raw = copy.deepcopy(data)
    _apply_overrides(raw, overrides or {}, ctx)
    return _build(raw, ctx, None, None)


def load_scene(path: str | Path, overrides: dict[str, object] | None = None) -> Scene:
    """Read, validate and resolve a scene file.

    ``overrides`` maps dotted keys to values (``{"time.dt": 0.01, "filament.0.radius": 2}``;
    ``filament.KEY`` sets KEY on every filament), applied before validation.
    """
    ctx = _Ctx(str(path))
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        ctx.fail(None, None, "no such scene file")
    except UnicodeDecodeError:
        ctx.fail(None, None, "not a text file (UTF-8 TOML expected)")
    except OSError as err:
        ctx.fail(None, None, f"cannot read the scene file: {err.strerror or err}")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        end = f"(at line {text.count(chr(10)) + 1}, end of document)"
        ctx.fail(None, None, "TOML syntax error: "
                 + str(err).replace("(at end of document)", end))
    _apply_overrides(raw, overrides or {}, ctx)
    return _build(raw, ctx, str(path), p.resolve().parent)


def parse_overrides(items: list[str]) -> dict[str, object]:
    """Parse CLI ``--set KEY=VALUE`` items; VALUE is TOML (``0.01``, ``["pvd"]``, ``false``)
    or else a bare string."""
    out: dict[str, object] = {}
    for item in items:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key or not all(key.split(".")):
            raise SceneError("expected KEY=VALUE, e.g. time.dt=0.01", "--set", key or item, item)
        try:
            out[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text.strip()
    return out


# --- writing TOML -------------------------------------------------------------------------------
def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else str(v)
    if isinstance(v, str):
        return json.dumps(v).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML: {v!r}")


def _is_table_array(v: object) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit_table(lines: list[str], path: list[str], table: dict, array: bool = False) -> None:
    """Scalars (and, inside an array of tables, nested tables inline), then sub-tables."""
    if path:
        name = ".".join(map(_toml_key, path))
        lines += ["", f"[[{name}]]" if array else f"[{name}]"]
    subs = [k for k, v in table.items() if (isinstance(v, dict) and not array)
            or _is_table_array(v)]
    lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if k not in subs]
    for k in subs:
        v = table[k]
        for item in v if isinstance(v, list) else [v]:
            _emit_table(lines, [*path, k], item, isinstance(v, list))


def to_toml(data: dict) -> str:
    """TOML text of a nested dict: tables, arrays of tables, inline arrays."""
    lines: list[str] = []
    _emit_table(lines, [], data)
    return "\n".join(lines).lstrip("\n") + "\n"


def reference() -> str:
    """Every scene key with its default and meaning, one line each."""
    rows: list[str] = []

    def walk(schema: dict, prefix: str) -> None:
        for name, spec in schema.items():
            if isinstance(spec, dict):
                walk(spec, f"{prefix}{name}.")
            else:
                key = f"{prefix}{name}"
                rows.append(f"{key:<32} {json.dumps(spec.default):<18} {spec.doc}")

    walk(SCHEMA, "")
    walk(FILAMENT, "filament.")
    for shape, keys in [*SHAPES.items(), *(("periodic " + s, k) for s, k in
                                           PERIODIC_SHAPES.items())]:
        walk(keys, f"filament({shape}).")
    return "\n".join(rows)
