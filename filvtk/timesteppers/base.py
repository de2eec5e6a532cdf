"""What every time stepper shares: the :class:`Problem` contract, the :class:`Scheme` interface
and the registry of schemes by name (:data:`SCHEMES`, :func:`register`, :func:`get_scheme`).

A *family* of schemes (IMEX multistep, explicit Runge-Kutta, ...) is one :class:`Scheme`
subclass, holding the coefficients, and one :class:`~filvtk.timesteppers.stepper.Stepper`
subclass, holding the arithmetic of a step; the scheme names its stepper in
``stepper_class``.  A scheme is one registered instance of its family's class.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from .stepper import Stepper

__all__ = ["Problem", "Scheme", "SCHEMES", "register", "get_scheme", "variable_step_of"]


@runtime_checkable
class Problem(Protocol):
    """The split problem ``u_t = f(t, u) + sigma(t, u) * u`` (elementwise, u 1-D complex128).

    Contract
    --------
    ``explicit(t, u) -> f``
        The explicit (non-stiff, possibly nonlinear) part, shape ``u.shape``, complex128
        (real arrays are accepted and cast).  Multistep schemes evaluate it once per step, at
        the new level.
    ``symbol(t, u) -> sigma``
        The diagonal implicit symbol, shape ``u.shape``: e.g. -(2 pi/L)^2 k^2 on the Fourier
        coefficients, and exactly 0 on the "ODE" components (length L, scalars, base frame).
        ``sigma`` may depend on t and on the ODE components of ``u`` but must never read the
        components where it is nonzero.  At an implicit solve the stepper calls
        ``symbol(t_new, v)`` with a vector ``v`` whose ODE components already hold their
        *new* values (they are known before the solve because sigma = 0 there:
        new = rhs / a0), while the other components of ``v`` are meaningless.  The same holds
        at the nodes of the start-up collocation; ``rk4`` passes its stage values.  Returning
        the same (cached) array on every call is fine: the stepper uses it at once.

    Both methods receive read-only views into the stepper's buffers: they must not modify
    ``u`` and must not keep a reference to it across calls.

    Optional: ``layout``, an object whose ``slices`` (name -> slice, contiguous, covering u)
    name the blocks of the state (e.g. the curvature spectrum, the length): the variable-step
    schemes measure their local error per block (:mod:`~filvtk.timesteppers.control`).
    Optional: ``covariant_symbol``, a :class:`~filvtk.timesteppers.fused.CovariantSymbol`
    saying that ``symbol`` has the curve models' covariant form: with numba the multistep
    step is then one compiled loop (:mod:`~filvtk.timesteppers.fused`).
    Optional: ``solve_step(t, rhs, a0, m_dtc0, u, g, f)``, offered when ``solves_steps`` is
    true: the implicit solve and explicit evaluation of a multistep step done by the problem
    itself (its compiled kernels, in one or two calls): u = rhs / (a0 - dt c0 sigma) with
    sigma = ``symbol(t, rhs / a0)``, g = sigma u and f = ``explicit(t, u)``, written into the
    writable rows u, g, f of the stepper's history (``rhs`` read only).  The same numbers as
    the stepper's own division and the two calls; the multistep steppers use it when there is
    no covariant symbol and no Robert-Asselin filter.
    """

    def explicit(self, t: float, u: np.ndarray) -> np.ndarray: ...

    def symbol(self, t: float, u: np.ndarray) -> np.ndarray: ...


class Scheme(ABC):
    """One time-stepping scheme: the interface every family's scheme class implements.

    Attributes (dataclass fields in the families)
    ----------------------------------------------
    name : str
        The registry key (``time.scheme`` in a scene).
    order : int
        Order of accuracy.
    reference : str
        Where the coefficients come from (paper, book, section).
    dispersive_stable : bool
        With a stiff dispersive symbol (dt sigma anywhere on the imaginary axis) and a small
        dispersive explicit part, no mode grows faster than with the explicit part alone.
    stepper_class : class attribute
        The :class:`~filvtk.timesteppers.stepper.Stepper` subclass that advances the family.
    generalizes : str or None
        A variable-step scheme names the fixed-step scheme it equals at constant steps
        (:func:`variable_step_of`); None for a fixed-step scheme.
    """

    name: str
    order: int
    reference: str
    dispersive_stable: bool
    stepper_class: ClassVar[type[Stepper]]
    generalizes: str | None = None

    def _check_common(self) -> None:
        """Checks of the fields every scheme has (called from the families' __post_init__)."""
        if not (isinstance(self.name, str) and self.name):
            raise ValueError(f"a scheme needs a non-empty name, got {self.name!r}")
        if not (isinstance(self.order, int) and self.order >= 1):
            raise ValueError(f"{self.name}: order must be an integer >= 1, got {self.order!r}")
        if not (isinstance(self.reference, str) and self.reference.strip()):
            raise ValueError(f"{self.name}: a scheme cites its source in `reference`")

    @property
    @abstractmethod
    def steps(self) -> int:
        """Number of steps s: the stepper keeps the (u, f, g) of the last s levels."""

    @abstractmethod
    def fingerprint(self) -> np.ndarray:
        """The coefficients as one float array (stored in restart states)."""

    @abstractmethod
    def amplification(self, y: float) -> float:
        """Largest growth factor per step of the scheme at dt sigma = i y with f = 0."""

    @abstractmethod
    def imaginary_axis_crossings(self) -> list[float]:
        """The y > 0 where :meth:`amplification` crosses 1 (the stability boundary meets the
        imaginary axis); :func:`~filvtk.timesteppers.stability.imaginary_axis_unstable_band`
        probes the pieces between them."""

    def explicit_decay_limit(self) -> float | None:
        """The largest lambda dt at which the explicit part keeps a decay u' = -lambda u
        bounded (an explicit stiff force: :func:`~filvtk.timesteppers.stability.decay_limit`);
        0 when it grows at any step (leapfrog), None when not known (default)."""
        return None


#: every registered scheme by name
SCHEMES: dict[str, Scheme] = {}


def register(scheme: Scheme) -> Scheme:
    """Add a scheme to :data:`SCHEMES` (names are unique) and return it.

    The one way a scheme becomes known by name, whatever its family::

        SBDF2 = register(IMEXScheme("sbdf2", 2, ...))
    """
    if not isinstance(scheme, Scheme):
        raise TypeError(f"register() takes a Scheme instance, got {type(scheme).__name__}")
    if scheme.name in SCHEMES:
        raise ValueError(f"scheme {scheme.name!r} is already registered")
    SCHEMES[scheme.name] = scheme
    return scheme


def get_scheme(name: str | Scheme) -> Scheme:
    """The registered scheme called ``name`` (a scheme object is returned unchanged).

    Raises
    ------
    ValueError
        For an unknown name; the message lists the allowed names.
    """
    if isinstance(name, Scheme):
        return name
    try:
        return SCHEMES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown time-stepping scheme {name!r}: allowed are "
                         f"{', '.join(sorted(SCHEMES))}") from None


def variable_step_of(name: str) -> Scheme | None:
    """The registered variable-step scheme that generalizes the fixed-step scheme ``name``
    (``"sbdf3"`` -> ``vsbdf3``), or None when it has none."""
    for scheme in SCHEMES.values():
        if scheme.generalizes == name:
            return scheme
    return None
