"""The :class:`Stepper` base class: what the steppers of all families share.

``Stepper(scheme, problem, dt, t0, u0, **options)`` builds the stepper of the scheme's family
(``scheme.stepper_class``, a subclass).  The base class holds the time (t0 + nsteps * dt), the
(u, f, g) of the last ``scheme.steps`` levels in one 64-byte aligned ring buffer, the restart
state and the read-only views handed to the problem; a family adds its buffers in
:meth:`Stepper._prepare`, its options in :meth:`Stepper._set_options` and its step in
:meth:`Stepper.step`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from .base import Problem, Scheme, get_scheme

__all__ = ["Stepper"]

#: Option keys every restart state carries, and the values a family without the option writes:
#: the format predates the split into families (a state from any version loads in any other).
_STATE_OPTIONS = {"startup_substeps": 1, "asselin": 0.0, "williams": 0.53}


def _aligned_zeros(shape: tuple[int, ...], align: int = 64) -> np.ndarray:
    """Zeroed complex128 array whose data starts on an ``align``-byte boundary.

    The same alignment in an original and a restored stepper keeps BLAS on the same code path,
    which the bitwise-identical restart relies on.
    """
    count = int(np.prod(shape))
    raw = np.zeros(count * 16 + align, dtype=np.uint8)
    start = (-raw.ctypes.data) % align
    return raw[start:start + count * 16].view(np.complex128).reshape(shape)


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class Stepper:
    """Advance ``u_t = f(t, u) + sigma(u) u`` with one registered scheme at a fixed dt.

    Parameters
    ----------
    scheme : name or scheme object (see :data:`~filvtk.timesteppers.SCHEMES`)
    problem : a :class:`~filvtk.timesteppers.Problem`
    dt : time step (> 0)
    t0 : initial time
    u0 : initial state, 1-D (copied, stored as complex128)
    **options : the keyword options of the scheme's family (``stepper_class.options``): for
        the multistep schemes ``startup_substeps``, ``asselin``, ``williams``
        (:class:`~filvtk.timesteppers.multistep.MultistepStepper`); none for ``rk4``

    Attributes
    ----------
    t, u : current time (t0 + nsteps * dt) and a copy of the current state
    nsteps : steps taken
    dt, scheme, problem

    Notes
    -----
    ``Stepper(...)`` and :meth:`from_state` return an instance of ``scheme.stepper_class``.
    A family subclass sets ``options`` (name -> default) and implements :meth:`_set_options`,
    :meth:`_prepare` and :meth:`step` (which ends with ``nsteps += 1``).  It finds level 0
    filled with u0, f(t0, u0) and g = sigma(t0, u0) u0, and works in the buffers of the base:
    ``_u``, ``_f``, ``_g`` (lists of the s ring slots, rows of the aligned ``_hist``; level m in
    slot m % s), ``_u_ro`` (their read-only views, for the problem), ``_rhs`` (aligned, with
    ``_rhs_r`` its float64 view and ``_rhs_ro`` its read-only view).  The restart state is
    the histories of the base, so a family with more state extends :meth:`state_dict` and
    :meth:`load_state`.
    """

    #: the family's keyword options and their defaults (all recorded in the restart state)
    options: ClassVar[dict[str, Any]] = {}

    def __new__(cls, scheme: str | Scheme | None = None, *args, **kwargs):
        # Stepper(...) builds the family's subclass; a subclass builds itself (also when copy
        # or pickle call __new__ without arguments)
        if cls is Stepper:
            cls = get_scheme(scheme).stepper_class
        return super().__new__(cls)

    def __init__(self, scheme: str | Scheme, problem: Problem, dt: float, t0: float,
                 u0: np.ndarray, **options):
        u0 = np.array(u0, dtype=np.complex128)
        if u0.ndim != 1 or u0.size == 0:
            raise ValueError(f"u0 must be a non-empty 1-D vector, got shape {u0.shape}")
        self._setup(scheme, problem, dt, t0, u0.size, options)
        self._u[0][...] = u0
        f0 = self._checked("explicit", problem.explicit(self.t0, self._u_ro[0]))
        sigma0 = self._checked("symbol", problem.symbol(self.t0, self._u_ro[0]))
        self._f[0][...] = f0
        np.multiply(sigma0, self._u[0], out=self._g[0])

    # --- construction ----------------------------------------------------------------------
    def _setup(self, scheme, problem, dt, t0, n, options: dict) -> None:
        self.scheme, self.problem = get_scheme(scheme), problem
        if not isinstance(self, self.scheme.stepper_class):
            raise TypeError(f"{type(self).__name__} cannot run {self.scheme.name}: its "
                            f"stepper is {self.scheme.stepper_class.__name__}")
        self.dt, self.t0, self.n, self.nsteps = float(dt), float(t0), int(n), 0
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise ValueError(f"scheme {self.scheme.name} takes the options "
                             f"{sorted(self.options) or 'none'}, not {', '.join(unknown)}")
        self._set_options(**{**self.options, **options})
        s = self.scheme.steps
        self._hist = _aligned_zeros((3 * s, self.n))      # rows: u slots, f slots, g slots
        self._hist_r = self._hist.view(np.float64)
        self._u, self._f, self._g = ([self._hist[b * s + i] for i in range(s)] for b in range(3))
        self._u_ro = [_readonly(v) for v in self._u]
        self._rhs = _aligned_zeros((self.n,))
        self._rhs_r, self._rhs_ro = self._rhs.view(np.float64), _readonly(self._rhs)
        self._prepare()

    def _set_options(self, **options) -> None:
        """Check and store the family's options (all of ``options``, defaults filled in)."""

    def _prepare(self) -> None:
        """Allocate the family's own buffers and coefficients (scheme, dt, n are set)."""

    def _checked(self, what: str, value) -> np.ndarray:
        value = np.asarray(value)
        if value.shape != (self.n,):
            raise ValueError(f"problem.{what} returned shape {value.shape}, expected ({self.n},)")
        return value

    # --- public state ----------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Current time t0 + nsteps * dt."""
        return self.t0 + self.nsteps * self.dt

    @property
    def u(self) -> np.ndarray:
        """Copy of the current state."""
        return self._u[self.nsteps % self.scheme.steps].copy()

    def step(self) -> None:
        """Advance one step of size dt (the new level in ring slot (nsteps + 1) % s)."""
        raise NotImplementedError(f"{type(self).__name__} does not implement step()")

    # --- restart ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray | float | int]:
        """Everything needed for a bitwise-identical continuation (copies).

        ``u``, ``f``, ``g``: (s, n) histories, newest level first (row i = level nsteps - i;
        rows for levels before the start are zero).  ``scheme`` is the scheme's fingerprint;
        ``startup_substeps``, ``asselin``, ``williams`` are always present (the family's
        options, else the values of a scheme without them).
        """
        s, n = self.scheme.steps, self.nsteps
        order = [(n - i) % s for i in range(s)]
        options = {**_STATE_OPTIONS, **{key: getattr(self, key) for key in self.options}}
        return {
            "scheme": self.scheme.fingerprint(), "t0": self.t0, "dt": self.dt, "nsteps": n,
            **options,
            "u": np.array([self._u[k] for k in order]), "f": np.array([self._f[k] for k in order]),
            "g": np.array([self._g[k] for k in order]),
        }

    def load_state(self, state: dict) -> None:
        """Replace the whole state (time, dt, options, histories) by one from :meth:`state_dict`.

        Raises
        ------
        ValueError
            When the state was written by another scheme or for another vector length.
        KeyError
            When it lacks one of its entries (nothing is changed then).
        """
        if not np.array_equal(np.asarray(state["scheme"]), self.scheme.fingerprint()):
            raise ValueError(f"the restart state was not written by scheme {self.scheme.name}")
        hist = {key: np.asarray(state[key], dtype=np.complex128) for key in ("u", "f", "g")}
        s = self.scheme.steps
        n = hist["u"].shape[-1]
        if any(h.shape != (s, n) for h in hist.values()):
            raise ValueError(f"restart histories must have shape ({s}, n), got "
                             f"{[h.shape for h in hist.values()]}")
        dt, t0, nsteps = float(state["dt"]), float(state["t0"]), int(state["nsteps"])
        self._setup(self.scheme, self.problem, dt, t0, n, {key: state[key] for key in self.options})
        self.nsteps = nsteps
        for key, ring in (("u", self._u), ("f", self._f), ("g", self._g)):
            for i in range(s):
                ring[(self.nsteps - i) % s][...] = hist[key][i]

    @classmethod
    def from_state(cls, scheme: str | Scheme, problem: Problem, state: dict) -> Stepper:
        """A stepper that continues exactly where the one that wrote ``state`` stopped."""
        scheme = get_scheme(scheme)
        self = object.__new__(scheme.stepper_class if cls is Stepper else cls)
        self.scheme, self.problem = scheme, problem
        self.load_state(state)
        return self
