"""The overdamped Kirchhoff rod model (theory 5): one rod per ``[[filament]]``, and the force
densities of its effects.

Each filament is its own closed, inextensible rod (:class:`filvtk.models.rod.Rod`: its own shape,
twist, length, tension solve and state slice; all with the same ``grid.points``).  The model's
state is the rods' states one after the other.  One evaluation of the right-hand side first
takes every rod up to its centreline (:meth:`Rod.head`, :meth:`Rod.points`), then evaluates the
effects once on all rods together (so that contact acts between rods as well as within one),
then finishes every rod with its share of the summed force density (:meth:`Rod.force_terms`,
:meth:`Rod.tail`).  Without effects each rod is evaluated in one go (:meth:`Rod.evaluate`).
One compiled rod (numba) takes the same steps as two compiled calls around its effects
(``RodKernels.front`` and ``back``), its fields for a frame read from the rod's buffers.

Diagnostics: ``length`` per rod; ``energy`` (elastic plus the effects' potentials),
``elastic_energy``, ``dissipation`` summed over the rods; ``total_twist``, ``writhe``, ``link``
(Lk = Tw + Wr of each rod's own frame; a list per rod when there are several), the closest
approach of distant points (within a rod, more than ``exclude`` points apart, or on two rods)
``min_separation``, and with several rods the Gauss linking number ``linking_I_J`` of every pair
of rods (I < J).  The O(N^2) ones are computed when the frame is resolved
(:class:`filvtk.frame.Deferred`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import guards, invariants
from ..errors import UnstableRun
from ..frame import Deferred
from ..parts import Geometry, Model, check_contribution, checked
from ..schema import Key, positive
from ..twist import PROFILES
from .base import CHECK_EVERY, Layout, check_finite
from .rod import Rod

__all__ = ["KirchhoffRod"]


class KirchhoffRod(Model):
    """Closed, inextensible, overdamped Kirchhoff rods, with the force densities of their effects
    (e.g. contact within and between the rods).

    Parameters
    ----------
    scene : the validated scene (``physics``: bending A, twisting C, drag eta1, eta2;
        ``filaments[i].properties.twist``)
    curves : the initial centrelines at equal arclength (``curves[i].X`` (N, 3))
    effects : the built effects, each contributing a force density g (nf, N, 3) on the
        centrelines (summed in their order)
    """

    name = "kirchhoff"
    summary = "overdamped Kirchhoff elastic rods with twist, one per filament (theory 5)"
    physics = {
        "bending": positive(1.0, "bending modulus A"),
        "twisting": positive(1.0, "twisting modulus C"),
        "drag": {"translational": positive(1.0, "translational drag eta1"),
                 "rotational": positive(1.0, "rotational drag eta2")},
    }
    filament_keys = {"twist": {
        "total": Key(0.0, "total twist Tw (turns)"),
        "profile": Key("uniform", "twist density profile", "choice", choices=PROFILES)}}
    filaments = (1, None)
    formulations = {"k1k2w": None}
    contributions = "force"
    #: each rod's Lk (per-rod columns) and the energy; the bound on the elastic energy sums
    #: the rods' 2 pi^2 A / L; with several rods also their pairwise linking numbers
    #: (:func:`linking_invariants`, added per instance)
    invariants = (guards.CLOSURE, guards.LINK_WITH_CONTACT, guards.LINK_THROUGH_CROSSINGS,
                  guards.ENERGY_DISSIPATES, dataclasses.replace(
                      guards.BENDING_BOUND, limit=lambda model: sum(
                          2.0 * math.pi**2 * rod.A / rod.length for rod in model.rods)))
    #: the diagnostics :meth:`fields` adds after the effects' (theirs must not take them)
    LATER = ("total_twist", "writhe", "link", "min_separation", "max_curvature",
             "max_tension", "closure_error")
    #: pairs this many points apart or fewer are not "non-local" in min_separation (the
    #: contact effect's ``exclude`` when it has one)
    EXCLUDE = 20

    def __init__(self, scene, curves, effects=()):
        self.rods = [Rod(scene.physics, scene.dt, spec, curve, scene.path)
                     for spec, curve in zip(scene.filaments, curves, strict=True)]
        self.nf = nf = len(self.rods)
        self.grid = self.rods[0].grid
        self.effects = tuple(effects)
        self._every_step = any(getattr(e, "check_every_step", False) for e in self.effects)
        self.exclude = int(max((e.exclude for e in self.effects if hasattr(e, "exclude")),
                               default=self.EXCLUDE))
        self.last_contributions = None
        self._last = (None, None, None)      # (t, u, rates) of the last explicit evaluation
        self._lengths = np.array([rod.length for rod in self.rods])
        if nf > 1:
            self.invariants = type(self).invariants + linking_invariants(nf)
        if nf == 1:
            self.layout = self.rods[0].layout
            self.u0 = self.rods[0].u0
            self._slices = (slice(0, self.layout.size),)
        else:
            sizes = {f"rod{i}.{name}": sl.stop - sl.start for i, rod in enumerate(self.rods)
                     for name, sl in rod.layout.slices.items()}
            self.layout = Layout(**sizes)
            starts = np.cumsum([0] + [rod.layout.size for rod in self.rods])
            self._slices = tuple(slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:],
                                                                       strict=True))
            self.u0 = np.concatenate([rod.u0 for rod in self.rods])
            self._sigma = np.zeros(self.layout.size, dtype=complex)

    def initial_state(self) -> np.ndarray:
        return self.u0.copy()

    def _parts(self, u: np.ndarray) -> tuple:
        """Each rod's slice of the state (the state itself for one rod)."""
        return (u,) if self.nf == 1 else tuple(u[sl] for sl in self._slices)

    # --- the split u_t = f(u) + sigma(u) u -----------------------------------------------------
    def symbol(self, t: float, u: np.ndarray) -> np.ndarray:
        if self.nf == 1:
            return self.rods[0].symbol(u)
        for rod, sl in zip(self.rods, self._slices, strict=True):
            self._sigma[sl] = rod.symbol(u[sl])
        return self._sigma

    @property
    def solves_steps(self) -> bool:
        """One compiled rod takes a multistep step's solve itself (:meth:`solve_step`)."""
        return self.nf == 1 and self.rods[0]._fast is not None

    def solve_step(self, t, rhs, a0, m_dtc0, u, g, f) -> None:
        """The multistep step's implicit solve into u and g and the explicit rate at u into f
        (the Problem protocol's ``solve_step``): the solve and the front of the evaluation in
        one compiled call, the effects, the back in another; the same numbers as
        :meth:`symbol`, the stepper's division and :meth:`explicit`."""
        fast = self.rods[0]._fast
        X, frames = fast.step_front(rhs, a0, m_dtc0, u, g, bool(self.effects))
        self._effects_and_back(fast, t, u, X, frames, f)

    def explicit(self, t: float, u: np.ndarray) -> np.ndarray:
        fast = self.rods[0]._fast if self.nf == 1 else None
        if fast is not None:              # one compiled rod: two calls around the effects
            X, frames = fast.front(u, bool(self.effects))
            return self._effects_and_back(fast, t, fast.state, X, frames, None)
        rates = self._evaluate(u, t, store=True)
        self._last = (t, u.copy(), rates)        # fields() of the same state reuses it
        if self.nf == 1:
            return self.rods[0].rates(u, rates[0])
        return np.concatenate([rod.rates(v, r) for rod, v, r in
                               zip(self.rods, self._parts(u), rates, strict=True)])

    def _effects_and_back(self, fast, t: float, u: np.ndarray, X: np.ndarray,
                          frames: np.ndarray, out: np.ndarray | None) -> np.ndarray:
        """The effects on one compiled rod's centreline X and the back of its evaluation
        (:meth:`RodKernels.back`, into ``out`` or a new array)."""
        force = self._force(t, Geometry(X[None], frames[None, :, 0], self._lengths)) \
            if self.effects else None
        f = fast.back(u, t, True, None if force is None else force[0], frames, out)
        self._last = (t, u.copy(), None)     # None: its fields are in the rod's buffers
        return f

    def _evaluate(self, u: np.ndarray, t: float | None = None, store: bool = True) -> tuple:
        """Every rod's evaluation (:class:`filvtk.models.rod._Rates`) at state u: the
        centrelines of all rods first, then the effects on all of them, then the rest."""
        if self.nf == 1:                     # the one-rod path: no lists, no slices
            rod = self.rods[0]
            if not self.effects:
                return (rod.evaluate(u, t, store),)
            head = rod.head(u)
            X, frames = rod.points(u, head)
            force = self._force(t, Geometry(X[None], frames[None, :, 0], self._lengths))
            terms = rod.force_terms(None if force is None else force[0], frames, head)
            return (rod.tail(u, t, store, head, terms, self.last_contributions),)
        rods, parts_u = self.rods, self._parts(u)
        if not self.effects:
            return tuple(rod.evaluate(v, t, store) for rod, v in zip(rods, parts_u, strict=True))
        heads = [rod.head(v) for rod, v in zip(rods, parts_u, strict=True)]
        shapes = [rod.points(v, h) for rod, v, h in zip(rods, parts_u, heads, strict=True)]
        force = self._force(t, Geometry(np.stack([s[0] for s in shapes]),
                                        np.stack([s[1][:, 0] for s in shapes]), self._lengths))
        parts = self.last_contributions
        return tuple(rod.tail(v, t, store, h, rod.force_terms(None if force is None else force[k],
                                                              s[1], h), parts)
                     for k, (rod, v, h, s) in enumerate(zip(rods, parts_u, heads, shapes,
                                                            strict=True)))

    def _force(self, t: float | None, geometry: Geometry) -> np.ndarray | None:
        """The effects' contributions on all rods (kept in ``last_contributions``) and their
        summed force density (nf, N, 3), None when every one is zero."""
        try:
            parts = checked(self, [effect.contribute(t, geometry) for effect in self.effects],
                            geometry.X.shape)
        except ValueError:                  # e.g. a k-d tree of non-finite points
            if np.isfinite(geometry.X).all():
                raise
            raise UnstableRun(math.nan if t is None else t, "non-finite positions",
                              "the solution blew up between two checks") from None
        self.last_contributions = parts
        force = None
        for part in parts:
            if part.value is not None:
                force = part.value if force is None else force + part.value
        if force is not None and force.shape != geometry.X.shape:   # checked() saw the first
            for effect, part in zip(self.effects, parts, strict=True):
                check_contribution(effect, part, geometry.X.shape)
        return force

    # --- output and guards ---------------------------------------------------------------------
    def fields(self, t: float, u: np.ndarray):
        """Point arrays (material frame), closedness and diagnostics of the rods at time t."""
        last_t, last_u, rates = self._last
        if last_t != t or not np.array_equal(last_u, u):
            rates = self._evaluate(u, t, store=False)
            self._last = (t, u.copy(), rates)      # a compiled rod's evaluation reuses buffers
        elif rates is None:                        # explicit() of one compiled rod
            rates = (self.rods[0].last_rates(self.last_contributions),)
        out = [rod.fields(v, r) for rod, v, r in zip(self.rods, self._parts(u), rates,
                                                       strict=True)]
        fils = [fil for fil, _ in out]
        each = [d for _, d in out]
        elastic = each[0]["elastic"] if self.nf == 1 else sum(d["elastic"] for d in each)
        dissipation = each[0]["dissipation"] if self.nf == 1 else \
            sum(d["dissipation"] for d in each)
        diag = {"length": [float(rod.length) for rod in self.rods], "energy": elastic,
                "elastic_energy": elastic, "dissipation": dissipation}
        energy = elastic
        own = {*fils[0], *diag, *self.LATER}
        for effect, part in zip(self.effects, rates[0].contributions or (), strict=False):
            arrays, values = part.arrays(), part.diagnostics()
            taken = sorted(own.intersection([*arrays, *values]))
            if taken:
                raise TypeError(f"effect {effect.name!r} writes {', '.join(map(repr, taken))}, "
                                "which the model writes itself: give its point arrays and "
                                "diagnostics names of their own")
            for name, a in arrays.items():
                for k, fil in enumerate(fils):
                    fil[name] = fil[name] + a[k] if name in fil else a[k]
            for name, value in values.items():
                diag[name] = diag[name] + value if name in diag else value
            if part.energy is not None:
                energy = energy + part.energy
        diag["energy"] = energy
        X = [fil["X"] for fil in fils]
        tangent = [fil["tangent"] for fil in fils]
        twist = [d["total_twist"] for d in each]
        if self.nf == 1:
            names = ("writhe", "link", "min_separation")
            geometry = Deferred(names, _geometry_diagnostics, X[0], tangent[0],
                                self.rods[0].length, self.exclude, twist[0])
            diag.update({"total_twist": twist[0], **dict.fromkeys(names, geometry),
                         "max_curvature": each[0]["max_curvature"],
                         "max_tension": each[0]["max_tension"],
                         "closure_error": each[0]["closure_error"]})
            return fils, (True,), diag
        names = ("writhe", "link", "min_separation", *_pair_names(self.nf))
        geometry = Deferred(names, _rods_diagnostics, X, tangent, list(self._lengths),
                            self.exclude, twist)
        diag.update({"total_twist": twist, **dict.fromkeys(names, geometry),
                     "max_curvature": [d["max_curvature"] for d in each],
                     "max_tension": max(d["max_tension"] for d in each),
                     "closure_error": max(d["closure_error"] for d in each)})
        return fils, (True,) * self.nf, diag

    def check_interval(self, u: np.ndarray, dt: float) -> int:
        """Steps between two checks: every step when an effect asks (an obstacle)."""
        return 1 if self._every_step else CHECK_EVERY

    def check(self, t: float, u: np.ndarray, dt: float) -> None:
        """Raise UnstableRun when the solution blew up or an effect failed (e.g. contact)."""
        check_finite(t, u, self.layout)
        for rod, v in zip(self.rods, self._parts(u), strict=True):
            rod.check(t, v)
        for effect, part in zip(self.effects, self.last_contributions or (), strict=False):
            effect.check(t, part)

    def state_dict(self) -> dict[str, np.ndarray]:
        """The tension warm starts (so that a restart is bitwise identical; ``rodK.`` before
        each key when there are several rods) and the effects' states (``effectI.KEY``)."""
        if self.nf == 1:
            state = self.rods[0].tension.state_dict()
        else:
            state = {f"rod{k}.{key}": v for k, rod in enumerate(self.rods)
                     for key, v in rod.tension.state_dict().items()}
        for i, effect in enumerate(self.effects):
            state.update({f"effect{i}.{k}": v for k, v in effect.state_dict().items()})
        return state

    def load_state(self, state: dict) -> None:
        for k, rod in enumerate(self.rods):
            prefix = "" if self.nf == 1 else f"rod{k}."
            rod.tension.load_state({key: state[prefix + key]
                                    for key in ("tension", "tension_times")})
        for i, effect in enumerate(self.effects):       # every one: a state of another time
            prefix = f"effect{i}."
            effect.load_state({k[len(prefix):]: v for k, v in state.items()
                               if k.startswith(prefix)})


def _pair_names(nf: int) -> list[str]:
    """``linking_I_J`` for every pair of rods I < J."""
    return [f"linking_{a}_{b}" for a in range(nf) for b in range(a + 1, nf)]


def linking_invariants(nf: int) -> tuple:
    """The guards of the Gauss linking numbers of every pair of rods (:mod:`filvtk.guards`):
    conserved with contact (no strand passes through another); without contact it changes
    only by whole numbers (a strand of one rod through the other), so it stays an integer."""
    out = []
    for name in _pair_names(nf):
        out.append(guards.Invariant(
            name, "conserved", tolerance=guards.LINK_TOLERANCE, when=guards.with_effect("contact"),
            meaning="the linking number of two rods changes only when one passes through the "
                    "other, which contact forbids", advice=guards.UNRESOLVED))
        out.append(guards.Invariant(
            name, "conserved", tolerance=guards.LINK_TOLERANCE, modulo=1.0,
            when=guards.without_effect("contact"),
            meaning="the linking number of two closed rods is an integer (it changes by 1 where "
                    "one passes through the other)", advice=guards.UNRESOLVED))
    return tuple(out)


def _geometry_diagnostics(X, tangent, length, exclude, twist) -> dict:
    """The O(N^2) diagnostics of one rod (deferred: see :class:`filvtk.frame.Deferred`)."""
    wr, separation = invariants.writhe_and_separation(X, tangent, length, exclude)
    return {"writhe": wr, "link": twist + wr, "min_separation": separation}


def _rods_diagnostics(X, tangent, lengths, exclude, twist) -> dict:
    """The O(N^2) diagnostics of several rods: per-rod writhe and link, the closest distant
    points, and the Gauss linking number of every pair of the output curves."""
    nf = len(X)
    wr = [invariants.writhe(X[k], tangent[k], lengths[k]) for k in range(nf)]
    out = {"writhe": wr, "link": [tw + w for tw, w in zip(twist, wr, strict=True)],
           "min_separation": invariants.min_separation(X, exclude)}
    for name in _pair_names(nf):               # of the output curves (X_alpha spectral), so
        a, b = map(int, name.split("_")[1:])   # that the frames' closure error does not enter
        out[name] = invariants.linking_number(X[a], X[b])
    return out
