"""Physics as parts that plug in: the registries of models and effects and their interfaces.

A **model** (:class:`Model`) is the physics of the filaments themselves: its state layout,
its stiff linear symbol and its explicit terms (a :class:`filvtk.timesteppers.Problem`), its
scene keys, formulations and default scheme.  An **effect** (:class:`Effect`) is one extra
term a scene may list under ``[effects]``: a force density on the centreline (rods) or a
velocity (curves, vortex filaments), with its own scene table, the point arrays and
diagnostics it adds, an energy where it has one, and its own checkpoint state if it has any.

The simulation (:func:`filvtk.simulation.build_model`) builds exactly the effects the scene
lists, in :func:`effect_order`, and hands them to the model, which sums their contributions in
that order.  A model never imports an effect module, and an effect the scene does not list is
not imported: the registries hold the built-in parts by name (``filvtk.models.BUILTIN``,
``filvtk.effects.BUILTIN``) and import a part's module only when it is asked for.

Parts from outside filvtk plug in the same way, either from Python::

    import filvtk
    filvtk.register_effect(MyForce)          # a subclass of filvtk.parts.Effect

or, for an installed package, through the entry-point groups ``filvtk.effects`` and
``filvtk.models`` (``name = "package.module:Class"``), loaded when a registry is first used.
docs/extending.md walks through a complete example.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .schema import Key

__all__ = ["Model", "Effect", "Contribution", "Geometry", "EffectContext", "Entry",
           "MODELS", "EFFECTS", "register_model", "register_effect", "effect_order",
           "accepted_effects", "selectors", "check_contribution", "checked"]


# --- registries ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Entry:
    """A registered part by name: ``target`` is ``"module:Class"`` (imported on first use) or
    the class itself.  Effects also say, without being imported, which models they apply to
    and which selector key chooses them (e.g. ``effects.interaction = "kmd"``)."""

    target: object
    models: tuple[str, ...] = ()
    selector: str | None = None


class Registry:
    """Parts by name, imported lazily.

    Built-ins come from the ``BUILTIN`` table of ``package`` (name -> :class:`Entry`); parts
    of other packages from the entry-point group ``group``; :meth:`add` registers a class.
    """

    def __init__(self, kind: str, package: str, group: str):
        self.kind, self.package, self.group = kind, package, group
        self._entries: dict[str, Entry] | None = None
        self._broken: dict[str, str] = {}

    @property
    def entries(self) -> dict[str, Entry]:
        """name -> :class:`Entry` (the built-ins, then the entry points' parts, loaded now;
        one that does not import or whose class :meth:`add` would refuse is left out, and
        :meth:`broken` says why)."""
        if self._entries is None:
            self._entries = dict(importlib.import_module(self.package).BUILTIN)
            for ep in _installed_entry_points().select(group=self.group):
                if ep.name in self._entries:
                    continue
                try:
                    cls = ep.load()
                except Exception as err:                   # the plugin's own code failed
                    self._broken[ep.name] = f"cannot be imported ({ep.value}: " \
                                            f"{type(err).__name__}: {err})"
                    continue
                problem = self._problem(cls)
                if problem:
                    self._broken[ep.name] = f"is refused ({ep.value}: {problem})"
                else:
                    self._put(cls, ep.name)
        return self._entries

    def broken(self, name: str) -> str | None:
        """Why the installed entry point ``name`` is not a part (None: it is, or none is)."""
        _ = self.entries                                  # the entry points, read once
        return self._broken.get(name)

    def _problem(self, cls: type) -> str | None:
        """What :meth:`add` refuses ``cls`` for (None: nothing)."""
        base = Effect if self.kind == "effect" else Model
        if not (isinstance(cls, type) and issubclass(cls, base)):
            return f"a registered {self.kind} must be a subclass of " \
                   f"filvtk.parts.{base.__name__}, got {cls!r}"
        if not isinstance(getattr(cls, "name", None), str) or not cls.name:
            return f"{cls.__name__} needs a class attribute `name` (its scene name)"
        problem = _declaration_problem(cls, self.kind)
        return f"{self.kind} {cls.__name__} ({cls.name!r}): {problem}" if problem else None

    def _put(self, cls: type, name: str) -> type:
        self._broken.pop(name, None)                     # registered by hand after all
        self._entries[name] = Entry(cls, tuple(getattr(cls, "models", ())),
                                    getattr(cls, "selector", None))
        return cls

    def add(self, cls: type) -> type:
        """Register ``cls`` under ``cls.name`` (replacing a part of that name)."""
        problem = self._problem(cls)
        if problem:
            raise TypeError(problem)
        self.entries.pop(cls.name, None)                # built-ins loaded first
        return self._put(cls, cls.name)

    def names(self) -> tuple[str, ...]:
        return tuple(self.entries)

    def __contains__(self, name: object) -> bool:
        return name in self.entries

    def get(self, name: str) -> type:
        """The class registered as ``name`` (its module imported now)."""
        entry = self.entries[name]
        if isinstance(entry.target, str):
            module, _, attr = entry.target.partition(":")
            cls = getattr(importlib.import_module(module), attr)
            self._entries[name] = entry = Entry(cls, entry.models, entry.selector)
        return entry.target


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
KINDS = ("force", "velocity")


def _schema_problem(schema: object, attr: str) -> str | None:
    """What is wrong with a schema attribute (a dict of Keys, nested dicts allowed)."""
    if not isinstance(schema, Mapping):
        return f"`{attr}` must be a dict of filvtk.schema.Key, not {type(schema).__name__}"
    for key, value in schema.items():
        if not isinstance(key, str) or not _NAME.fullmatch(key):
            return f"`{attr}` has the key {key!r}: keys are names (letters, digits, _)"
        if isinstance(value, Mapping):
            inner = _schema_problem(value, f"{attr}.{key}")
            if inner:
                return inner
        elif not isinstance(value, Key):
            return (f"`{attr}.{key}` must be a filvtk.schema.Key (or a dict of them), not "
                    f"{type(value).__name__}")
    return None


def _declaration_problem(cls: type, kind: str) -> str | None:
    """What is wrong with the class attributes of a part being registered (None: nothing):
    the mistakes that would otherwise surface deep inside a run, or never."""
    if not _NAME.fullmatch(cls.name):
        return "`name` must be a scene key: letters, digits and _, not starting with a digit"
    if kind == "effect":
        models = cls.models
        if not isinstance(models, (tuple, list)) or not all(isinstance(m, str) for m in models):
            return f"`models` must be a tuple of model names, e.g. ('kirchhoff',), not " \
                   f"{models!r}"
        kinds = cls.contributes
        if isinstance(kinds, Mapping):
            if set(kinds) != set(models) or not all(k in KINDS for k in kinds.values()):
                return f"`contributes` maps each of its models {tuple(models)} to 'force' or " \
                       f"'velocity', not {dict(kinds)!r}"
        elif kinds not in KINDS:
            return f"`contributes` must be 'force' or 'velocity' (or a mapping model -> one " \
                   f"of them), not {kinds!r}"
        for model in models:              # the models known now must sum what it gives
            if model in MODELS and MODELS.get(model).contributions != cls.contribution(model):
                return f"contributes {cls.contribution(model)!r} to model {model!r}, which " \
                       f"sums {MODELS.get(model).contributions!r}"
        if cls.selector is not None and not (isinstance(cls.selector, str)
                                             and _NAME.fullmatch(cls.selector)):
            return f"`selector` must be None or a key name, not {cls.selector!r}"
        if isinstance(cls.order, bool) or not isinstance(cls.order, (int, float)):
            return f"`order` must be a number (its place in the sum), not {cls.order!r}"
        if isinstance(cls.keys, Mapping) and "enabled" in cls.keys:
            return "`keys` must not declare `enabled`: every effect's table has it (a bool)"
        return None if cls.selector else _schema_problem(cls.keys, "keys")
    fil = cls.filaments
    if not (isinstance(fil, tuple) and len(fil) == 2 and isinstance(fil[0], int) and fil[0] >= 1
            and (fil[1] is None or (isinstance(fil[1], int) and fil[1] >= fil[0]))):
        return f"`filaments` must be (fewest, most) with 1 <= fewest <= most (most None: no " \
               f"limit), not {fil!r}"
    if cls.contributions not in KINDS:
        return f"`contributions` must be 'force' or 'velocity', not {cls.contributions!r}"
    if not isinstance(cls.formulations, Mapping) or not all(
            isinstance(k, str) and (isinstance(v, type) or (isinstance(v, str) and ":" in v)
                                    or v is None) for k, v in cls.formulations.items()):
        return "`formulations` maps names to a class or 'module:Class' (None: the class)"
    for attr in ("physics", "time_keys", "filament_keys"):
        problem = _schema_problem(getattr(cls, attr), attr)
        if problem:
            return problem
    if not cls.formulations:              # built as cls(scene, curves, effects)
        try:
            inspect.signature(cls).bind(None, None, None)
        except (TypeError, ValueError):
            return "a model is built as cls(scene, curves, effects): define __init__(self, " \
                   "scene, curves, effects) (or `formulations` naming the classes that do)"
    return None


def checked(model, parts: list, shape: tuple) -> list:
    """``parts``, one contribution of each of ``model.effects``, the first time checked by
    :func:`check_contribution` (the models call it at every evaluation: later, a flag)."""
    if not getattr(model, "_contributions_checked", False):
        for effect, part in zip(model.effects, parts, strict=True):
            check_contribution(effect, part, shape)
        model._contributions_checked = True
    return parts


def check_contribution(effect, part, shape: tuple) -> None:
    """A TypeError naming the effect when what its ``contribute`` returned is not a
    :class:`Contribution` whose value is None or a real array of ``shape`` (nf, N, 3) (the
    model checks its effects' first contribution: their code is not the scene's fault)."""
    value = getattr(part, "value", part)
    if isinstance(part, Contribution) and (value is None or (
            isinstance(value, np.ndarray) and value.shape == shape
            and value.dtype.kind in "fiu")):
        return
    got = f"a {type(part).__name__}" if not isinstance(part, Contribution) else \
        f"a Contribution whose value is {type(value).__name__}" + (
            f" {value.dtype} {value.shape}" if isinstance(value, np.ndarray) else "")
    raise TypeError(f"effect {effect.name!r}: contribute() must return a "
                    f"filvtk.parts.Contribution whose value is None or a real array of shape "
                    f"{shape} (filaments, points, 3), not {got}")


@functools.lru_cache(maxsize=1)
def _installed_entry_points():
    """Every installed distribution's entry points, read once for both registries (each
    reading scans all of them: 12 ms here, and importing importlib.metadata 15 ms more)."""
    from importlib.metadata import entry_points

    return entry_points()


MODELS = Registry("model", "filvtk.models", "filvtk.models")
EFFECTS = Registry("effect", "filvtk.effects", "filvtk.effects")


def register_model(cls: type) -> type:
    """Register a :class:`Model` subclass under ``cls.name`` (usable as a decorator)."""
    return MODELS.add(cls)


def register_effect(cls: type) -> type:
    """Register an :class:`Effect` subclass under ``cls.name`` (usable as a decorator)."""
    return EFFECTS.add(cls)


def accepted_effects(model: str) -> tuple[str, ...]:
    """Names of the registered effects that apply to ``model`` (none imported)."""
    return tuple(n for n, e in EFFECTS.entries.items() if model in e.models)


def selectors(model: str) -> dict[str, tuple[str, ...]]:
    """Selector keys of ``[effects]`` for ``model`` -> the effects each one chooses from."""
    out: dict[str, list[str]] = {}
    for name, entry in EFFECTS.entries.items():
        if entry.selector and model in entry.models:
            out.setdefault(entry.selector, []).append(name)
    return {k: tuple(v) for k, v in out.items()}


def effect_order(names) -> list[str]:
    """The documented order in which effects are built and summed: by ``Effect.order``
    (interactions 10, contact 20, obstacles 30, body forces 40, flows 50, ...), then by name."""
    return sorted(names, key=lambda n: (EFFECTS.get(n).order, n))


# --- models -------------------------------------------------------------------------------------
class Model:
    """Base of a model: what a model declares (class attributes) and builds.

    Declarations
    ------------
    name : the scene's ``model``
    summary : one line for the key reference
    physics : schema of ``[physics]`` (empty: the model takes no physics keys)
    time_keys : extra keys of ``[time]`` (e.g. curvature flow's ``gauge``)
    filament_keys : extra keys of every ``[[filament]]`` (e.g. a rod's ``twist``)
    filaments : (fewest, most) ``[[filament]]`` tables (most None: no limit)
    periodic : whether filaments may be z-periodic (``filament.periodic``)
    formulations : formulation name -> the class that implements it (``"module:Class"`` or
        the class; the first is the default)
    contributions : what kind of effect contribution it sums: ``"force"`` (a force density on
        the centreline) or ``"velocity"``; an effect must contribute that kind
    bytes_per_point : rough memory of one grid point (state, history, work arrays), for the
        memory check before anything is allocated
    invariants : what must hold in every output frame, with thresholds (a tuple of
        :class:`filvtk.guards.Invariant`; a frame that breaks one stops the run, exit 3)

    An instance is a :class:`filvtk.timesteppers.Problem` with ``initial_state()``,
    ``fields(t, u)`` -> (filaments, closed, diagnostics), ``check(t, u, dt)`` and optionally
    ``check_interval(u, dt)``, ``state_dict()``/``load_state()``.  It is built by
    :meth:`build` from the scene, the initial curves and the effects.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    physics: ClassVar[dict] = {}
    time_keys: ClassVar[dict] = {}
    filament_keys: ClassVar[dict] = {}
    filaments: ClassVar[tuple[int, int | None]] = (1, 1)
    periodic: ClassVar[bool] = False
    formulations: ClassVar[dict[str, Any]] = {}
    contributions: ClassVar[str] = "force"
    bytes_per_point: ClassVar[int] = 4096
    invariants: ClassVar[tuple] = ()

    @classmethod
    def default_scheme(cls, formulation: str) -> str:
        """The time scheme used when ``time.scheme`` is not given."""
        return "sbdf4"

    @classmethod
    def check_scheme(cls, formulation: str, scheme: str) -> str | None:
        """Why ``scheme`` cannot integrate ``formulation`` (None: it can).  By default the
        implicit-explicit schemes serve every formulation and the explicit ``rk4`` none."""
        if scheme == "rk4":
            return "is explicit, for formulation 'cartesian' of model 'curvature_flow' only"
        return None

    @classmethod
    def memory_estimate(cls, scene) -> int:
        """Bytes the model will need: ``bytes_per_point`` per grid point of every filament,
        plus the resampling of one initial curve at a time (M up to max(8N, 1024) samples:
        :func:`filvtk.curve.resample_memory`, bounded blocks)."""
        from .curve import resample_memory

        n, nf = scene.points, len(scene.filaments)
        return cls.bytes_per_point * n * nf + resample_memory(n, max(1024, 8 * n))

    @classmethod
    def check_scene(cls, scene, ctx) -> None:
        """Rules between keys that the schema cannot say (raise via ``ctx.fail``)."""

    @classmethod
    def formulation_class(cls, formulation: str) -> type:
        target = cls.formulations.get(formulation) or cls
        if isinstance(target, str):
            module, _, attr = target.partition(":")
            target = getattr(importlib.import_module(module), attr)
        return target

    @classmethod
    def build(cls, scene, curves, effects):
        """The model object of ``scene``'s formulation."""
        return cls.formulation_class(scene.formulation)(scene, curves, effects)


# --- effects ------------------------------------------------------------------------------------
@dataclass
class Geometry:
    """What an effect sees of the filaments at one evaluation (arrays (nf, N, ...)).

    ``X`` points, ``T`` unit tangents, ``lengths`` (nf,), ``closed`` per filament and
    ``shift`` (the common z-period shift, or None); ``kappa_b`` = T x T_s where the model has
    it (vortex filaments), else None.
    """

    X: np.ndarray
    T: np.ndarray | None
    lengths: np.ndarray
    kappa_b: np.ndarray | None = None


class Contribution:
    """What one evaluation of an effect adds: ``value`` (nf, N, 3), a force density per unit
    length (rods) or a velocity (curves, vortices), or None when it is exactly zero.

    ``energy`` is its potential energy (None: it has none), computed when first read;
    :meth:`arrays` are its point arrays per filament, :meth:`diagnostics` its columns.
    Subclasses override what they have.
    """

    def __init__(self, value: np.ndarray | None):
        self.value = value

    @property
    def energy(self) -> float | None:
        return None

    def arrays(self) -> dict[str, np.ndarray]:
        """Point arrays name -> (nf, N, ...)."""
        return {}

    def diagnostics(self) -> dict[str, object]:
        return {}


@dataclass(frozen=True)
class EffectContext:
    """What an effect is built from: the scene (its model's ``physics``, the filaments'
    ``properties``), the initial curves (:class:`filvtk.shapes.InitialCurve`) and the grid."""

    scene: Any
    curves: tuple
    points: int
    dt: float


class Effect:
    """Base of an effect: declarations (class attributes) and the per-evaluation interface.

    Declarations
    ------------
    name : the key under ``[effects]`` (``[effects.NAME]`` table, or the value of its
        ``selector`` key)
    summary : one line for the key reference
    models : the models it applies to
    contributes : ``"force"`` (a force density on a rod's centreline) or ``"velocity"``, or a
        mapping model -> kind for an effect that acts on models of both kinds
        (:meth:`contribution`)
    keys : schema of its table (``enabled`` is added: default true when the table is given)
    selector : a key of ``[effects]`` whose string value chooses it among alternatives
        (``effects.interaction = "kmd"``); such an effect has no table
    many : the scene gives a list of tables (``[[effects.NAME]]``), one instance each
    order : the position in the documented order of summation (:func:`effect_order`)
    point_arrays, diagnostics : the names of the point arrays and diagnostics columns it adds

    Interface
    ---------
    ``build(params, context)`` makes the effect from its resolved table ``params``
    (:class:`filvtk.schema.Params`) and an :class:`EffectContext` (by default
    ``cls(params, context)``); a scene error found then is a
    :class:`filvtk.errors.SceneError`.  ``contribute(t, geometry) -> Contribution`` at every
    explicit evaluation (``t`` None outside the time stepping, e.g. for output);
    ``check(t, contribution)`` raises :class:`filvtk.errors.UnstableRun` when the effect
    failed; ``state_dict()``/``load_state()`` for checkpoints.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    models: ClassVar[tuple[str, ...]] = ()
    contributes: ClassVar[str | dict[str, str]] = "force"
    keys: ClassVar[dict] = {}
    selector: ClassVar[str | None] = None
    many: ClassVar[bool] = False
    order: ClassVar[int] = 50
    point_arrays: ClassVar[tuple[str, ...]] = ()
    diagnostics: ClassVar[tuple[str, ...]] = ()
    #: its :meth:`check` after every step (True: an obstacle a rod may pass between two
    #: checks) instead of the model's blocks of steps
    check_every_step: ClassVar[bool] = False

    def __init__(self, params: Mapping, context: EffectContext):
        self.params, self.context = params, context

    @classmethod
    def contribution(cls, model: str) -> str:
        """What it contributes to ``model``: ``"force"`` or ``"velocity"``."""
        kind = cls.contributes
        return kind if isinstance(kind, str) else kind[model]

    @classmethod
    def build(cls, params: Mapping, context: EffectContext) -> Effect:
        """The effect for one resolved table of a scene."""
        return cls(params, context)

    def contribute(self, t: float | None, geometry: Geometry) -> Contribution:
        """Its contribution at the filaments' current geometry."""
        raise NotImplementedError(f"effect {self.name!r} does not define contribute()")

    def check(self, t: float, contribution: Contribution | None) -> None:
        """Raise UnstableRun when the effect failed at time t (default: never); called after
        accepted steps, with the contribution at the last one."""

    def state_dict(self) -> dict[str, np.ndarray]:
        return {}

    def load_state(self, state: dict) -> None:
        """Restore :meth:`state_dict` (default: nothing to restore)."""

    @classmethod
    def memory_estimate(cls, scene) -> int:
        """Bytes it will need for ``scene`` (default: nothing worth counting)."""
        return 0

    @classmethod
    def check_params(cls, params: dict, where: str, ctx) -> None:
        """Rules between the keys of its table that the schema cannot say (``ctx.fail``)."""

    @classmethod
    def table(cls) -> dict:
        """Its full scene table, ``enabled`` first."""
        if cls.selector:
            return {}
        return {"enabled": Key(None, "default: true when the table is given", "bool"),
                **cls.keys}
