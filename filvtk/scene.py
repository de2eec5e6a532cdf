"""Scene files: TOML -> a typed, validated, fully resolved :class:`Scene` (docs/interface.md
section 1).

The keys every scene has are declared here (:data:`COMMON`, :data:`FILAMENT`), the shapes'
keys in :mod:`filvtk.shapes`, and each model's and each effect's keys on its class
(:mod:`filvtk.parts`): a scene is checked against the schema its ``model`` and its listed
``[effects]`` assemble, by the engine of :mod:`filvtk.schema`.  Keys without a default
(``name``, ``time.scheme``, ``effects.NAME.enabled``, ``filament.shape``, ``path``) are
computed or required, as their doc says.  Every mistake raises
:class:`filvtk.errors.SceneError`, one line naming the file, the dotted key and the value and
saying what is allowed.  :func:`filvtk.keys.reference` prints every key, per model and per
effect.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path

from . import timesteppers as _timesteppers
from .errors import SceneError
from .parts import EFFECTS, MODELS, accepted_effects, selectors
from .schema import (
    CHECKS,
    Ctx,
    Key,
    Params,
    Shown,
    apply_overrides,
    check_table,
    did_you_mean,
    freeze,
    plain,
    positive,
    register_check,
)
from .schema import to_toml as _to_toml
from .shapes import PERIODIC_SHAPES, SHAPES, FilamentSpec, check_filament_shape

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Scene", "FilamentSpec", "Output", "load_scene", "scene_from_dict", "check_made",
           "parse_overrides", "to_toml", "COMMON", "FILAMENT", "SCHEMES", "FORMATS"]

#: the schemes a scene names (sbdf1..4, cnab2, mcnab2, cnlf, rk4); their variable-step versions
#: (vsbdf1..4, used with time.dt = "auto") are not named in scenes
SCHEMES = tuple(n for n, s in _timesteppers.SCHEMES.items() if s.generalizes is None)
AUTO = "auto"
#: the [time] keys of time.dt = "auto" (absent from a scene with a fixed dt)
ADAPTIVE_KEYS = ("tolerance", "dt_min", "dt_max", "dt_initial")
DEFAULT_TOLERANCE = 1e-6
FORMATS = ("pvd", "h5", "vtkhdf")
RELTOL = 1e-9            # dt must divide output.every to this relative tolerance
MAX_SCENE_BYTES = 1 << 20   # a scene file larger than this is not a scene

#: the keys of every scene (the model adds [physics] and keys of [time] and [[filament]])
COMMON: dict = {
    "name": Key(None, "used for output names, a plain file name; default: the scene file's "
                "stem, else 'scene'", "str"),
    "model": Key("curvature_flow", "the physics: a registered model", "str"),
    "grid": {"points": Key(256, "nodes per filament; even, >= 16", "int", low=16, even=True)},
    "time": {
        "dt": Key(1e-3, "time step; must divide output.every; \"auto\": variable steps chosen "
                  "by the error control (the keys below), the frames still at output.every "
                  "exactly", "dt", low=0.0, strict=True),
        "tolerance": Key(None, "time.dt = \"auto\" only (default 1e-6): the local error per "
                         "unit time allowed, relative to the state's scale (each block of the "
                         "state: the RMS of its error over the larger of its RMS size and 1; "
                         "theory 7.8)",
                         low=0.0, strict=True),
        "dt_min": Key(None, "time.dt = \"auto\" only (default 1e-9 time.end): the smallest "
                      "step; a tolerance that needs less stops the run (exit 3)", low=0.0,
                      strict=True),
        "dt_max": Key(None, "time.dt = \"auto\" only (default output.every): the largest "
                      "step; the rod's splitting is set up for it", low=0.0, strict=True),
        "dt_initial": Key(None, "time.dt = \"auto\" only (default 1e-2 dt_max): the first "
                          "steps (the start-up)", low=0.0, strict=True),
        "end": positive(1.0, "simulated end time (a fixed time.dt runs whole steps: to the "
                        "first step at or after it)"),
        "scheme": Key(None, "default: the model's (sbdf4; cnlf for vortex; rk4 for the "
                      "cartesian formulation); with time.dt = \"auto\" one of sbdf1..sbdf4 "
                      "(default: the model's if it is one, else sbdf2)", "choice",
                      choices=SCHEMES),
        "formulation": Key(None, "default: the model's first; 'ktau' and 'cartesian': "
                           "curvature_flow only", "str"),
    },
    "output": {
        "every": positive(0.1, "simulated time between frames"),
        "tube": {"radius": positive(0.07, "tube radius"),
                 "sides": Key(16, "tube sides", "int", low=3, high=256)},
        "formats": Key(["pvd", "h5"], "any of 'pvd', 'h5', 'vtkhdf'", "formats",
                       choices=FORMATS),
        "checkpoint_every": positive(1.0, "time between checkpoints, a multiple of every; when "
                                     "not given: 1.0 rounded up to a multiple of every"),
    },
}

#: keys of every [[filament]] table, besides those of its shape and of its model
FILAMENT: dict = {
    "shape": Key(None, "required", "choice", choices=tuple(SHAPES)),
    "periodic": Key(False, "true: z-periodic filament (helix only; models that allow it)",
                    "bool"),
    "perturbation": {"mode": Key(2, "z displacement amplitude*cos(mode*a)", "int", low=1),
                     "amplitude": Key(0.0, "z displacement amplitude")},
}


# --- the typed result ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Output:
    """What is written and how often ([output])."""

    every: float = 0.1
    tube_radius: float = 0.07
    tube_sides: int = 16
    formats: tuple[str, ...] = ("pvd", "h5")
    checkpoint_every: float = 1.0


@dataclass(frozen=True)
class Scene:
    """A validated scene.

    ``time`` holds every ``[time]`` key (the model's own, e.g. ``gauge``, too), ``physics`` the
    model's ``[physics]``; ``effects`` maps each enabled effect, in :func:`filvtk.parts.
    effect_order`, to its resolved table (a tuple of tables for effects given as a list).
    ``data`` is the fully resolved nested dict (every default filled in); :meth:`to_toml`
    writes it.  ``path`` (where it was read from) is not compared.  ``dt`` is the time step,
    or with ``time.dt = "auto"`` (:attr:`adaptive`) the largest step ``time.dt_max``.
    """

    path: str | None = field(default=None, compare=False)
    name: str = "scene"
    model: str = "curvature_flow"
    points: int = 256
    dt: float = 1e-3
    end: float = 1.0
    scheme: str = "sbdf4"
    formulation: str = "k1k2w"
    time: Params = field(default_factory=Params)
    filaments: tuple[FilamentSpec, ...] = ()
    physics: Params = field(default_factory=Params)
    effects: Params = field(default_factory=Params)
    output: Output = field(default_factory=Output)
    data: dict = field(default_factory=dict, repr=False)

    @property
    def adaptive(self) -> bool:
        """Whether the steps are chosen by the error control (``time.dt = "auto"``)."""
        return self.time.get("dt") == AUTO

    @property
    def steps(self) -> int | None:
        """The fixed steps to ``time.end``: whole steps, to the first at or after it (None for
        ``time.dt = "auto"``, which ends on time.end)."""
        return None if self.adaptive else max(1, math.ceil(self.end / self.dt - 1e-9))

    def to_toml(self) -> str:
        """The resolved scene as TOML text that :func:`load_scene` reads back equal."""
        return "# filvtk scene, fully resolved\n" + to_toml(self.data)


def to_toml(data: dict) -> str:
    """TOML text of a nested dict (a resolved scene)."""
    return _to_toml(data)


def _check_dt(key: Key, v: object, name: str, ctx: Ctx):
    """A time step > 0, or "auto"."""
    if v == AUTO:
        return v
    if isinstance(v, str):
        ctx.fail(name, v, f"must be a number > 0 or {AUTO!r}")
    return CHECKS["float"](key, v, name, ctx)


register_check("dt", _check_dt)


# --- whole-scene rules --------------------------------------------------------------------------
def _check_multiple(ctx: Ctx, name: str, value: float, unit_name: str, unit: float,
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


def _model_class(raw: dict, ctx: Ctx):
    name = raw.get("model", COMMON["model"].default)
    if isinstance(name, str) and name not in MODELS and MODELS.broken(name):
        ctx.fail("model", name, f"the installed plugin model {MODELS.broken(name)}")
    if not isinstance(name, str) or name not in MODELS:
        names = MODELS.names()
        hint = did_you_mean(name, names) if isinstance(name, str) else ""
        ctx.fail("model", name, f"{hint}must be one of {', '.join(map(repr, names))}")
    return MODELS.get(name)


def _owners(attr: str, key: str) -> list[str]:
    """The models whose declaration ``attr`` has ``key`` (for error messages)."""
    return [n for n in MODELS.names() if key in getattr(MODELS.get(n), attr)]


def _only_for(owners: list[str], model: str) -> str:
    who = " or ".join(map(repr, owners)) if owners else "no model"
    return f"is for model {who} only (model is {model!r})"


def _time(cls, raw: object, ctx: Ctx) -> dict:
    schema = {**COMMON["time"], **cls.time_keys}
    if not isinstance(raw, dict):
        ctx.fail("time", raw, "must be a table")
    for k in raw:
        if k not in schema and _owners("time_keys", k):
            ctx.fail(f"time.{k}", raw[k], _only_for(_owners("time_keys", k), cls.name))
    time = check_table(schema, raw, "time", ctx)
    forms = tuple(cls.formulations) or ("k1k2w",)
    form = time.setdefault("formulation", forms[0])
    if form not in forms:
        owners = _owners("formulations", form)
        if not isinstance(form, str) or not owners:
            ctx.fail("time.formulation", form, f"{did_you_mean(str(form), forms)}must be one "
                     f"of {', '.join(map(repr, forms))}")
        ctx.fail("time.formulation", form, f"{_only_for(owners, cls.name)}; allowed: "
                 f"{', '.join(map(repr, forms))}")
    auto = time["dt"] == AUTO
    if auto and "scheme" not in time:
        default = cls.default_scheme(form)
        time["scheme"] = default if _timesteppers.variable_step_of(default) else "sbdf2"
    time.setdefault("scheme", cls.default_scheme(form))
    why = cls.check_scheme(form, time["scheme"])
    if why:
        allowed = [s for s in SCHEMES if cls.check_scheme(form, s) is None]
        ctx.fail("time.scheme", time["scheme"], f"{why} (formulation is {form!r}); allowed: "
                 f"{', '.join(map(repr, allowed))}")
    if auto:
        _adaptive(time, ctx)
    else:
        for k in ADAPTIVE_KEYS:
            if k in time:
                ctx.fail(f"time.{k}", time[k], f"is for time.dt = {AUTO!r} only (time.dt is "
                         f"{time['dt']!r})")
    return {k: time[k] for k in (*COMMON["time"], *cls.time_keys) if k in time}


def _adaptive(time: dict, ctx: Ctx) -> None:
    """The defaults and the rules of the keys of time.dt = "auto" (output.every is checked
    in :func:`_build`, which fills the default dt_max)."""
    scheme = time["scheme"]
    if _timesteppers.variable_step_of(scheme) is None:
        allowed = [s for s in SCHEMES if _timesteppers.variable_step_of(s)]
        ctx.fail("time.scheme", scheme, f"has no variable-step version for time.dt = {AUTO!r}; "
                 f"allowed: {', '.join(map(repr, allowed))}")
    time.setdefault("tolerance", DEFAULT_TOLERANCE)
    time.setdefault("dt_min", _default_dt_min(time["end"]))


def _default_dt_min(end: float) -> float:
    return 1e-9 * end


def without_end(data: dict) -> dict:
    """A scene's resolved data without time.end, and without time.dt_min when it is the
    default derived from the end: what a run continued to a later end keeps."""
    time = {k: v for k, v in data.get("time", {}).items() if k != "end"}
    if "dt_min" in time and time["dt_min"] == _default_dt_min(data["time"]["end"]):
        del time["dt_min"]
    return {**data, "time": time}


def _physics(cls, raw: object, ctx: Ctx) -> dict:
    unknown = f"model {cls.name!r} takes no physics keys"
    return check_table(cls.physics, raw, "physics", ctx, f" for model {cls.name!r}", unknown)


# --- effects ------------------------------------------------------------------------------------
def _effect_table(ecls, raw: object, where: str, ctx: Ctx) -> dict:
    if not isinstance(raw, dict):
        ctx.fail(where, raw, f"must be a table of effect {ecls.name!r}")
    d = check_table(ecls.table(), raw, where, ctx, f" of effect {ecls.name!r}")
    d = {"enabled": d.pop("enabled", True), **d}
    ecls.check_params(d, where, ctx)
    return d


def _effects(model: str, raw: object, ctx: Ctx) -> tuple[dict, dict]:
    """(resolved [effects] data, enabled effect name -> table(s))."""
    if not isinstance(raw, dict):
        ctx.fail("effects", raw, "must be a table")
    picks, tables = selectors(model), accepted_effects(model)
    data: dict = {key: "none" for key in picks}
    enabled: dict = {}
    allowed = [*picks, *(n for n in tables if not EFFECTS.entries[n].selector)]
    for key, value in raw.items():
        where = f"effects.{key}"
        if key in picks:
            choices = ("none", *picks[key])
            if not isinstance(value, str) or value not in choices:
                hint = did_you_mean(value, choices) if isinstance(value, str) else ""
                ctx.fail(where, value, f"{hint}must be one of {', '.join(map(repr, choices))}")
            data[key] = value
            if value != "none":
                enabled[value] = Params()
        elif key in allowed:
            ecls = EFFECTS.get(key)
            if ecls.many:
                items = [value] if isinstance(value, dict) else value
                if not isinstance(items, list) or not items:
                    ctx.fail(where, Shown.wrap(value), f"must be a non-empty list of tables: "
                             f"[[effects.{key}]] ...")
                data[key] = [_effect_table(ecls, v, f"{where}[{i}]", ctx)
                             for i, v in enumerate(items)]
                on = tuple(Params(d) for d in data[key] if d["enabled"])
                if on:
                    enabled[key] = on
            else:
                data[key] = _effect_table(ecls, value, where, ctx)
                if data[key]["enabled"]:
                    enabled[key] = Params(data[key])
        elif EFFECTS.broken(key):
            ctx.fail(where, value, f"the installed plugin effect {EFFECTS.broken(key)}")
        else:
            owners = [m for m in MODELS.names() if key in accepted_effects(m)
                      or key in selectors(m)]
            if owners:
                ctx.fail(where, value, f"{_only_for(owners, model)}; effects of model "
                         f"{model!r}: {', '.join(map(repr, allowed)) or 'none'}")
            ctx.fail(where, value, f"unknown effect; {did_you_mean(key, allowed)}effects of "
                     f"model {model!r}: {', '.join(map(repr, allowed)) or 'none'}")
    order = sorted(enabled, key=lambda n: (EFFECTS.get(n).order, n))
    return data, {n: enabled[n] for n in order}


# --- filaments ----------------------------------------------------------------------------------
def _filament_list(raw: object, cls, ctx: Ctx) -> list:
    fils = [raw] if isinstance(raw, dict) else raw
    if not isinstance(fils, list):
        ctx.fail("filament", raw, "must be an array of tables: [[filament]] shape = ...")
    low, high = cls.filaments
    count = f"exactly {low}" if low == high else f"at least {low}" if high is None else \
        f"{low} to {high}"
    if len(fils) < low:
        ctx.fail("filament", fils, f"missing: model {cls.name!r} needs {count} [[filament]] "
                 "table(s)")
    if high is not None and len(fils) > high:
        ctx.fail("filament", Shown(f"<{len(fils)} filaments>"),
                 f"model {cls.name!r} takes {count} [[filament]]")
    return fils


def _filament(raw: object, i: int, cls, ctx: Ctx, base: Path | None):
    where = f"filament[{i}]"
    if not isinstance(raw, dict):
        ctx.fail(where, raw, "must be a table: [[filament]] shape = ...")
    shapes = ", ".join(map(repr, SHAPES))
    if "shape" not in raw:
        ctx.fail(f"{where}.shape", None, f"missing: every filament needs a shape, one of {shapes}")
    shape = check_table({"shape": FILAMENT["shape"]}, {"shape": raw["shape"]}, where,
                        ctx)["shape"]
    periodic = check_table({"periodic": FILAMENT["periodic"]},
                           {"periodic": raw.get("periodic", False)}, where, ctx)["periodic"]
    if periodic and not cls.periodic:
        owners = [n for n in MODELS.names() if MODELS.get(n).periodic]
        ctx.fail(f"{where}.periodic", True, f"z-periodic filaments {_only_for(owners, cls.name)}")
    if periodic and shape not in PERIODIC_SHAPES:
        ctx.fail(f"{where}.periodic", True, f"shape {shape!r} cannot be z-periodic; allowed: "
                 f"{', '.join(map(repr, PERIODIC_SHAPES))}")
    keys = (PERIODIC_SHAPES if periodic else SHAPES)[shape]
    for k in raw:
        if k not in keys and k not in FILAMENT and k not in cls.filament_keys \
                and _owners("filament_keys", k):
            ctx.fail(f"{where}.{k}", raw[k], _only_for(_owners("filament_keys", k), cls.name))
    label = f" for shape {shape!r}" + (" with periodic = true" if periodic else "")
    d = check_table({**FILAMENT, **keys, **cls.filament_keys}, raw, where, ctx, label)
    check_filament_shape(d, where, ctx, base)
    d = {"shape": shape, **{k: d[k] for k in keys if k in d},
         **{k: v for k, v in d.items() if k not in keys and k != "shape"}}
    if not cls.periodic:
        del d["periodic"]
    spec = FilamentSpec(shape, {k: freeze(d[k]) for k in keys}, periodic=periodic,
                        perturbation=(d["perturbation"]["mode"], d["perturbation"]["amplitude"]),
                        properties=Params({k: d[k] for k in cls.filament_keys}), index=i)
    return spec, d


# --- building -----------------------------------------------------------------------------------
def _name(d: dict, path: str | None, ctx: Ctx) -> str:
    name = d.get("name", Path(path).stem if path else "scene")
    if re.search(r"[/\\\x00-\x1f]", name) or name.strip() in (".", ".."):
        ctx.fail("name", name, "must be a plain file name, not '.' or '..', without '/', "
                 "'\\' or control characters")
    return name


def _build(raw: dict, ctx: Ctx, path: str | None, base: Path | None) -> Scene:
    raw = dict(raw)
    cls = _model_class(raw, ctx)
    top = {k: v for k, v in COMMON.items() if k != "time"}
    parts = {k: raw.pop(k) for k in ("filament", "time", "physics", "effects") if k in raw}
    d = check_table({**top, "time": {}, "physics": {}, "effects": {}}, raw, "", ctx)
    name = _name(d, path, ctx)
    time = _time(cls, parts.get("time", {}), ctx)
    physics = _physics(cls, parts.get("physics", {}), ctx)
    effects, enabled = _effects(cls.name, parts.get("effects", {}), ctx)
    out = d["output"]
    if "checkpoint_every" not in raw.get("output", {}):
        every = out["every"]
        out["checkpoint_every"] = every * max(1, math.ceil(1.0 / every - RELTOL))
    if time["dt"] == AUTO:
        time.setdefault("dt_max", out["every"])
        time.setdefault("dt_initial", min(max(1e-2 * time["dt_max"], time["dt_min"]),
                                          time["dt_max"]))
        if not time["dt_min"] < time["dt_max"]:
            ctx.fail("time.dt_min", time["dt_min"], f"must be < time.dt_max = "
                     f"{time['dt_max']:g}")
        if not time["dt_min"] <= time["dt_initial"] <= time["dt_max"]:
            ctx.fail("time.dt_initial", time["dt_initial"], f"must be between time.dt_min = "
                     f"{time['dt_min']:g} and time.dt_max = {time['dt_max']:g}")
        order = {k: time.pop(k) for k in ADAPTIVE_KEYS}          # documented order
        rest = {k: time.pop(k) for k in list(time) if k != "dt"}
        time.update(order)
        time.update(rest)
    else:
        _check_multiple(ctx, "time.dt", time["dt"], "output.every", out["every"], big=False)
        if time["end"] < time["dt"] * (1.0 - RELTOL):
            ctx.fail("time.end", time["end"], f"is shorter than one step; allowed: time.end >= "
                     f"time.dt = {time['dt']:g}")
    _check_multiple(ctx, "output.checkpoint_every", out["checkpoint_every"], "output.every",
                    out["every"], big=True)
    specs, fdata = [], []
    for i, f in enumerate(_filament_list(parts.get("filament", []), cls, ctx)):
        spec, fd = _filament(f, i, cls, ctx, base)
        specs.append(spec)
        fdata.append(fd)
    data = {"name": name, "model": cls.name, "grid": d["grid"], "time": time,
            "filament": fdata}
    if physics:
        data["physics"] = physics
    if effects:
        data["effects"] = effects
    data["output"] = out
    scene = Scene(
        path=path, name=name, model=cls.name, points=d["grid"]["points"],
        dt=time["dt_max"] if time["dt"] == AUTO else time["dt"],
        end=time["end"], scheme=time["scheme"], formulation=time["formulation"],
        time=Params(time), filaments=tuple(specs), physics=Params(physics),
        effects=Params(enabled),
        output=Output(out["every"], out["tube"]["radius"], out["tube"]["sides"],
                      tuple(out["formats"]), out["checkpoint_every"]),
        data=data)
    cls.check_scene(scene, ctx)
    return scene


def scene_from_dict(data: dict, source: str = "<dict>",
                    overrides: dict[str, object] | None = None) -> Scene:
    """Build a scene from a nested dict shaped like the TOML file (not modified).

    Relative curve-file paths are taken relative to the current folder; errors name
    ``source`` as the file.
    """
    ctx = Ctx(source)
    if not isinstance(data, dict):
        ctx.fail(None, data, "a scene must be a table")
    raw = plain(data, ctx)                    # a copy: numpy scalars as numbers, tuples lists
    apply_overrides(raw, overrides or {}, ctx)
    return _build(raw, ctx, None, None)


def check_made(scene: Scene) -> None:
    """A TypeError unless ``scene`` is what :func:`scene_from_dict` makes of its own resolved
    ``data`` (as every Scene that :func:`load_scene` or :func:`scene_from_dict` made is): a
    Scene built by hand, or changed with ``dataclasses.replace``, can disagree with its data,
    and a run would then step with the one and write the other into scene.toml (0.3 ms)."""
    how = ("a scene is made by filvtk.load_scene(path, overrides={'time.dt': ...}) or "
           "filvtk.scene.scene_from_dict(data, overrides=...), and changed by their overrides")
    try:
        again = scene_from_dict(scene.data, scene.path or "<scene>")
    except SceneError as err:
        raise TypeError(f"this Scene's data is not a valid scene ({err}); {how}") from None
    if again != scene:
        differ = [f.name for f in fields(Scene) if f.compare and
                  getattr(again, f.name) != getattr(scene, f.name)]
        raise TypeError(f"this Scene disagrees with its resolved data in {', '.join(differ)} "
                        f"(a Scene built by hand or by dataclasses.replace); {how}")


def _read_text(p: Path, ctx: Ctx) -> str:
    try:
        if not p.is_file():
            ctx.fail(None, None, "no such scene file" if not p.exists() else
                     "cannot read the scene file: not a regular file")
        if p.stat().st_size > MAX_SCENE_BYTES:
            ctx.fail(None, None, f"not a scene file: larger than {MAX_SCENE_BYTES >> 10} kB")
        return p.read_text(encoding="utf-8-sig")          # a BOM is allowed
    except UnicodeDecodeError:
        ctx.fail(None, None, "not a text file (UTF-8 TOML expected)")
    except OSError as err:
        ctx.fail(None, None, f"cannot read the scene file: {err.strerror or err}")


def load_scene(path: str | Path, overrides: dict[str, object] | None = None) -> Scene:
    """Read, validate and resolve a scene file.

    ``overrides`` maps dotted keys to values (``{"time.dt": 0.01, "filament.0.radius": 2}``;
    ``filament.KEY`` sets KEY on every filament), applied before validation.
    """
    ctx = Ctx(str(path))
    p = Path(path)
    text = _read_text(p, ctx)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        end = f"(at line {text.count(chr(10)) + 1}, end of document)"
        ctx.fail(None, None, "TOML syntax error: "
                 + str(err).replace("(at end of document)", end))
    except RecursionError:
        ctx.fail(None, None, "TOML syntax error: tables or arrays nested too deep")
    apply_overrides(raw, overrides or {}, ctx)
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
        except (tomllib.TOMLDecodeError, RecursionError):
            out[key] = text.strip()
    return out
