"""Invariant guards: a run whose invariants break stops (exit 3); it never ends "ok".

A model's stability checks (its ``check``, theory 7.6) catch a solution that blows up.  A
solution can also go wrong without blowing up: the curve stops closing, the linking number of a
rod whose strands cannot pass through each other drifts, the energy of a gradient flow rises.
Each model declares such invariants, with their thresholds, in its class attribute
``invariants`` (a tuple of :class:`Invariant`); :class:`Guard` checks them on every output frame
and raises :class:`~filvtk.errors.UnstableRun` naming the quantity, the value and the
threshold, before the frame is written.

Where the frames are checked.  :meth:`Simulation.frames <filvtk.simulation.Simulation.frames>`
checks every frame it yields, on the diagnostics the frame has (a
:class:`~filvtk.frame.Deferred` one, such as a rod's O(N^2) writhe and link, only when the
frame is resolved); :func:`filvtk.run` hands its frames unresolved to the output writer, which
resolves them in the background process and checks them there, with its own copy of the guard,
before writing any of the frame's files (:class:`filvtk.output.OutputWriter`).  So the link
guard costs the stepping nothing.  A resumed run restores the guard from the frames it keeps
(:meth:`Guard.restore`, the csv rows), so that it decides as the uninterrupted run would.

The rules (``tolerance`` as each says; docs/stability.md, "Guards", gives the values and why):

- ``at_most``: value <= limit;
- ``at_least``: value >= limit (1 - tolerance);
- ``conserved``: |value - value at the first frame| <= tolerance, or, with ``modulo``, the
  change is within tolerance of a multiple of ``modulo`` (Lk through strand passages: 2);
- ``non_increasing``: value <= its least value so far + tolerance |first value| (the first
  value of the invariant's ``scale`` column when it names one).

A per-filament diagnostic (a list) is checked filament by filament (its csv columns
``NAME_0``, ``NAME_1``, ...).  A value that is not a number (NaN) breaks every rule.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from .errors import UnstableRun

__all__ = ["Invariant", "Guard", "CLOSURE_LIMIT", "LINK_TOLERANCE", "ENERGY_TOLERANCE",
           "LENGTH_TOLERANCE", "BENDING_TOLERANCE", "CLOSURE", "LINK_WITH_CONTACT",
           "LINK_THROUGH_CROSSINGS", "ENERGY_DISSIPATES", "BENDING_BOUND", "LENGTH_SHORTENS",
           "with_effect", "without_effect", "without_effects", "conservative", "UNRESOLVED",
           "STEP_TOO_LARGE"]

RULES = ("at_most", "at_least", "conserved", "non_increasing")

#: largest frame closure error (dimensionless: frame entries and the tangent's mean) of the
#: curve rebuilt from its curvatures; the initial curve must close to 1e-2
#: (:data:`filvtk.simulation.RESOLVED_CLOSURE`), resolved runs stay below 1e-3
CLOSURE_LIMIT = 0.05
#: largest drift of Lk = Tw + Wr (turns) where it is conserved
LINK_TOLERANCE = 0.1
#: largest rise of a dissipated energy above its least value so far, relative to its start
ENERGY_TOLERANCE = 1e-6
#: largest rise of a shortening length above its least value so far, relative to its start
LENGTH_TOLERANCE = 1e-6
#: relative margin below the least bending energy 2 pi^2 A / L of a closed curve of length L
BENDING_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Invariant:
    """One invariant a model declares.

    Parameters
    ----------
    quantity : the diagnostic's name (as in the csv, without a filament suffix)
    rule : one of ``at_most``, ``at_least``, ``conserved``, ``non_increasing`` (module
        docstring)
    meaning : why a violation is a wrong answer
    advice : what to change when a run breaks it (the end of the message; not said when the
        initial state breaks it)
    tolerance : the rule's tolerance
    limit : the bound of ``at_most`` / ``at_least``: a number, or a function of the model
    modulo : ``conserved`` up to multiples of this
    when : a function of the model: the invariant holds only when it returns True (e.g. with
        contact); None: always
    scale : ``non_increasing``: the quantity whose first value's magnitude the tolerance is
        relative to, for a quantity whose zero is arbitrary (the energy, whose body-force
        potential grows with the distance from the origin: its elastic part); None: its own
    """

    quantity: str
    rule: str
    meaning: str
    advice: str = ""
    tolerance: float = 0.0
    limit: float | Callable | None = None
    modulo: float | None = None
    when: Callable | None = None
    scale: str | None = None

    def __post_init__(self):
        if self.rule not in RULES:
            raise ValueError(f"unknown rule {self.rule!r}; allowed: {', '.join(RULES)}")
        if self.rule in ("at_most", "at_least") and self.limit is None:
            raise ValueError(f"rule {self.rule!r} needs a limit")


def with_effect(name: str) -> Callable:
    """``when``: the model has the effect ``name`` (e.g. ``"contact"``)."""
    return lambda model: any(getattr(e, "name", "") == name
                             for e in getattr(model, "effects", ()))


def without_effect(name: str) -> Callable:
    """``when``: the model does not have the effect ``name``."""
    has = with_effect(name)
    return lambda model: not has(model)


def without_effects(model) -> bool:
    """``when``: the model has no effects at all."""
    return not getattr(model, "effects", ())


def conservative(model) -> bool:
    """``when``: every effect's contribution has a potential energy (it is in ``energy``), so
    that an overdamped model's energy can only decrease."""
    parts = getattr(model, "last_contributions", None) or ()
    return all(part.energy is not None for part in parts)


# --- the invariants the built-in models declare -------------------------------------------------
#: the advice of an invariant that a run under-resolved in time or space breaks
UNRESOLVED = "the solution is no longer resolved; reduce time.dt or increase grid.points"
#: the advice of an invariant that too large a time step breaks
STEP_TOO_LARGE = "the time step is too large for this scene; reduce time.dt"

CLOSURE = Invariant(
    "closure_error", "at_most", limit=CLOSURE_LIMIT, advice=UNRESOLVED,
    meaning="the curve rebuilt from its curvatures no longer closes")
LINK_WITH_CONTACT = Invariant(
    "link", "conserved", tolerance=LINK_TOLERANCE, when=with_effect("contact"),
    meaning="Lk = Tw + Wr changes only when strands pass through each other, which contact "
            "forbids", advice=UNRESOLVED)
LINK_THROUGH_CROSSINGS = Invariant(
    "link", "conserved", tolerance=LINK_TOLERANCE, modulo=2.0, when=without_effect("contact"),
    meaning="Lk = Tw + Wr changes only by 2 where the curve passes through itself",
    advice=UNRESOLVED)
ENERGY_DISSIPATES = Invariant(
    "energy", "non_increasing", tolerance=ENERGY_TOLERANCE, when=conservative,
    meaning="the overdamped rod only dissipates energy", advice=STEP_TOO_LARGE,
    scale="elastic_energy")
BENDING_BOUND = Invariant(
    "elastic_energy", "at_least", tolerance=BENDING_TOLERANCE,
    limit=lambda rod: 2.0 * math.pi**2 * rod.A / rod.length,
    meaning="below the least bending energy 2 pi^2 A / L of any closed curve of this length",
    advice="the solution is wrong; reduce time.dt or increase grid.points")
LENGTH_SHORTENS = Invariant(
    "length", "non_increasing", tolerance=LENGTH_TOLERANCE, when=without_effects,
    meaning="motion by curvature only shortens a curve", advice=STEP_TOO_LARGE)


# --- the guard ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Check:
    """An invariant resolved for one model: its limit a number."""

    invariant: Invariant
    limit: float | None


def _columns(diagnostics: Mapping) -> Iterable[tuple[str, str, float]]:
    """(name, column, value) of the numeric diagnostics, lists one column per filament."""
    for name, value in diagnostics.items():
        if isinstance(value, (list, tuple, np.ndarray)):
            for k, v in enumerate(np.ravel(value)):
                yield name, f"{name}_{k}", float(v)
        elif isinstance(value, (int, float, np.number)):
            yield name, name, float(value)


class Guard:
    """The invariants of one model, checked frame after frame (see the module docstring).

    Parameters
    ----------
    checks : the model's invariants with their limits resolved (:meth:`of` builds them)
    """

    def __init__(self, checks: Iterable[_Check] = ()):
        self.checks = {c.invariant.quantity: c for c in checks}
        self.scales = {c.invariant.scale for c in self.checks.values()} - {None}
        self.first: dict[str, float] = {}         # column -> value at the first frame
        self.least: dict[str, float] = {}         # column -> least value so far

    @classmethod
    def of(cls, model) -> Guard:
        """The guard of ``model``: its ``invariants`` whose ``when`` holds (the class's, or the
        instance's when it declares more, e.g. one per pair of rods)."""
        checks = []
        for inv in getattr(model, "invariants", ()):
            if inv.when is not None and not inv.when(model):
                continue
            limit = inv.limit(model) if callable(inv.limit) else inv.limit
            checks.append(_Check(inv, None if limit is None else float(limit)))
        return cls(checks)

    def copy(self) -> Guard:
        """An independent guard in the same state (for a second consumer of the frames)."""
        return copy.deepcopy(self)

    def restore(self, rows: Iterable[Mapping[str, float]]) -> None:
        """Replay the frames a resumed run keeps (the csv rows, flattened diagnostics)."""
        for row in rows:
            self._update([(self._name(col), col, float(v)) for col, v in row.items()])

    def _name(self, column: str) -> str:
        base, _, k = column.rpartition("_")
        return base if k.isdigit() and (base in self.checks or base in self.scales) else column

    def _update(self, values) -> None:
        for name, col, v in values:
            if name in self.checks:
                self.first.setdefault(col, v)
                self.least[col] = min(self.least.get(col, v), v)
            elif name in self.scales:
                self.first.setdefault(col, v)

    def check(self, frame) -> None:
        """Raise UnstableRun when a numeric diagnostic of ``frame`` breaks an invariant (the
        first one, in the model's order); otherwise take the frame's values into account."""
        if not self.checks:
            return
        values = [(n, c, v) for n, c, v in _columns(frame.diagnostics)
                  if n in self.checks or n in self.scales]
        for name, check in self.checks.items():
            for col, v in ((c, v) for n, c, v in values if n == name):
                broken = self._broken(check, col, v)
                if broken:
                    raise UnstableRun(frame.time, broken, check.invariant.meaning,
                                      check.invariant.advice)
        self._update(values)

    def _broken(self, check: _Check, col: str, v: float) -> str | None:
        """What is wrong with value ``v`` of column ``col`` (None: nothing)."""
        inv, limit = check.invariant, check.limit
        if not math.isfinite(v):
            return f"{col} = {v:g} is not a number" if math.isnan(v) else f"{col} = {v:g}"
        if inv.rule == "at_most":
            return None if v <= limit else f"{col} = {v:.3g} > {limit:g}"
        if inv.rule == "at_least":
            low = limit * (1.0 - inv.tolerance)
            return None if v >= low else f"{col} = {v:.4g} < {limit:.4g}"
        first = self.first.get(col, v)
        if inv.rule == "conserved":
            drift = v - first
            off = drift - inv.modulo * round(drift / inv.modulo) if inv.modulo and \
                math.isfinite(drift) else drift
            if abs(off) <= inv.tolerance:
                return None
            unit = f" (modulo {inv.modulo:g})" if inv.modulo else ""
            return (f"{col} = {v:.4g} drifted by {drift:+.3g} from {first:.4g}{unit}, more "
                    f"than {inv.tolerance:g}")
        least = self.least.get(col, v)
        rise = v - least
        scale = abs(first) if inv.scale is None else abs(self.first.get(inv.scale, first))
        if rise <= inv.tolerance * max(scale, 1e-300):
            return None
        of = "" if inv.scale is None else f"the first {inv.scale} "
        return (f"{col} = {v:.6g} rose by {rise:.3g} above its least value {least:.6g} "
                f"(more than {inv.tolerance:g} of {of}{scale:.4g})")
