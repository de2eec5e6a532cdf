"""Variable-step IMEX BDF schemes with local error control: vsbdf1 .. vsbdf4 (theory 7.8).

The variable-step SBDF-k family of Wang & Ruuth (2008, section 2: "VSSBDF"): on the grid
t_(n+1), t_n, ..., t_(n+1-k) with the new step h = t_(n+1) - t_n,

    sum_(j=0..k) alpha_j u^(n+1-j) = h g^(n+1) + h sum_(j=1..k) beta_j f^(n+1-j),  g = sigma u

where alpha_j = h l_j'(t_(n+1)) are the BDF weights of the Lagrange basis l_j on the k + 1
levels (the implicit part is variable-step BDF-k) and beta_j are the weights that extrapolate
f to t_(n+1) through the last k levels.  For k = 2, with w = h_n / h_(n-1) (Wang & Ruuth's
VSSBDF2):

    (1 + 2w)/(1 + w) u^(n+1) - (1 + w) u^n + w^2/(1 + w) u^(n-1) = h [(1 + w) f^n - w f^(n-1)]
                                                                    + h g^(n+1)

At constant steps every scheme is the fixed-step SBDF-k of Ascher, Ruuth & Wetton (1995).
The weights are computed from the step ratios for every step (:func:`sbdf_weights`).

**Local error.**  With exact history, the defect of the step is
delta = -P h^k y[t_(n+1), ..., t_(n-k)] + (f^(n+1) - E f)/h, where y[...] is the divided
difference of order k + 1 over the new level and k + 1 earlier ones (about y^(k+1)/(k+1)!),
P = prod_(j=1..k) (t_(n+1) - t_(n+1-j))/h, and f^(n+1) - E f is the error of the explicit
part's extrapolation E f to the new level.  The implicit solve propagates it as
e = -h delta / (alpha_0 - h sigma).  The estimate takes y and f from the computed levels: it
needs one level more than the scheme uses (one more row in the step's matmul) and f at the new
level, which an accepted step needs anyway.  The explicit term's own error is thus measured,
not extrapolated, so an abrupt change of the explicit part (the onset of a contact force, an
explicit term at the edge of its stability) is seen in the step where it happens.  The division
by alpha_0 - h sigma filters the stiff modes, as Shampine's filter does for implicit
Runge-Kutta estimates (Hairer & Wanner, Solving ODEs II, section IV.8): a stiff mode that the
scheme damps is not taken for an error.  Estimates below :data:`ROUNDOFF` per step (relative)
never reject a step.

**Zero stability.** Variable-step BDF-k is zero stable only for bounded ratios of successive
steps: for a constant ratio w the parasitic roots stay inside the unit circle for w < 1 + sqrt 2
(k = 2; Grigorieff, Numer. Math. 42 (1983) 359), w < (1 + sqrt 5)/2 (k = 3) and w < 1.2807
(k = 4) (the tests compute these limits).  The controller keeps h_(n+1)/h_n below
``max_ratio``: 2, 1.5 and 1.2 (and 2 for k = 1, whose backward Euler is stable for any ratio).
Shrinking is not limited by zero stability; a rejected step is retried at no less than 0.2 of
its size.

The first k steps (k - 1 at constant steps) are taken by Radau IIA collocation
(:mod:`~filvtk.timesteppers.startup`), with its Picard iteration converged per block of the
state.  A rejected step is recomputed from the kept history, which it has not touched; its
evaluation of the explicit part is the only trace it leaves in the problem (e.g. a warm start
of an iterative solve).  A step rejected twice, or so badly that even the smallest retry ratio
(0.2) is predicted to miss the tolerance (an abrupt change, e.g. a contact that sets in),
restarts the scheme from the current level with k Radau IIA steps at the reduced size (their
error is checked by the first controlled step after them; if it fails they are taken again,
smaller, from the level they began at, so that no step escapes the control): after a
large step reduction the error of the variable-step scheme is dominated by the earlier, larger
steps H (the error of the polynomial through the old levels, ~ h H^k y^(k+1) per step: per
unit time it does not shrink with h), and the controller would otherwise shrink h to the
rounding level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import UnstableRun
from .base import Scheme, register
from .control import ErrorNorm, PIController
from .stability import multistep_amplification, multistep_crossings
from .startup import RadauStart
from .stepper import Stepper, _aligned_zeros, _readonly

__all__ = ["VariableStepScheme", "VariableStepStepper", "sbdf_weights", "ROUNDOFF",
           "TOLERANCE_NOT_MET"]

#: relative error per step that the estimate cannot resolve (rounding in the levels, amplified
#: by the divided differences): a step is never rejected for an estimate below it
ROUNDOFF = 1e-12
#: how the quantity of the UnstableRun of an unmet tolerance begins ("... (psi)": the block)
TOLERANCE_NOT_MET = "time.tolerance not met"


def sbdf_weights(tau, order: int) -> tuple[list[float], list[float], list[float], list[float],
                                           float]:
    """The weights of one variable-step SBDF-k step (k = ``order``) and of its error estimate.

    Parameters
    ----------
    tau : the levels t_(n+1-j), j = 0 .. k + 1 (j = 0 .. k: no estimate), as
        (t_(n+1-j) - t_(n+1)) / h: tau[0] = 0, tau[1] = -1, decreasing
    order : k

    Returns
    -------
    alpha : k + 1 BDF weights (sum alpha_j u^(n+1-j) = h u'(t_(n+1)) for polynomials of
        degree k)
    beta : k extrapolation weights, beta[j - 1] for level n + 1 - j (exact for polynomials of
        degree k - 1)
    w : k + 2 weights of the divided difference of order k + 1 over all levels, in units of h
        (empty without the extra level)
    v : k + 1 weights of the divided difference of order k over the past levels, v[j - 1] for
        level n + 1 - j (empty without the extra level)
    p : prod_(j=1..k) (-tau_j)
    """
    k, tau = order, [float(x) for x in tau]
    if len(tau) not in (k + 1, k + 2):
        raise ValueError(f"order {k} needs {k + 1} or {k + 2} levels, got {len(tau)}")
    alpha, beta, p = [-sum(1.0 / tau[i] for i in range(1, k + 1))], [], 1.0
    for j in range(1, k + 1):                 # plain loops: this runs every step (k <= 4)
        tj, num, den, b = tau[j], 1.0, tau[j], 1.0
        p *= -tj
        for i in range(1, k + 1):
            if i != j:
                ti = tau[i]
                num *= -ti
                den *= tj - ti
                b *= -ti / (tj - ti)
        alpha.append(num / den)
        beta.append(b)
    if len(tau) == k + 1:
        return alpha, beta, [], [], p
    w, v = [], []
    for j in range(k + 2):
        tj, q = tau[j], 1.0
        for i in range(k + 2):
            if i != j:
                q *= tj - tau[i]
        w.append(1.0 / q)
        if j:
            v.append(tj / q)              # 1 / prod over the past levels: (tau_j - tau_0) / q
    return alpha, beta, w, v, p


class _BlockwiseStart(RadauStart):
    """The Radau start-up, its Picard iteration converged in every block of the state (the
    fixed-step family measures the change against the largest component, which leaves the
    small blocks, e.g. the base point beside a large curvature spectrum, at 1e-9 relative:
    too coarse for the divided differences of the error estimate)."""

    tol = 1e-14

    def __init__(self, problem, n: int, norm: ErrorNorm):
        super().__init__(problem, n)
        self.norm, self._last = norm, np.inf

    def _change(self, new: np.ndarray) -> float:
        norm = self.norm
        change = 0.0
        for stage, old in zip(new, self.U, strict=True):
            ratio = norm.mean_squares(stage - old) / np.maximum(norm.mean_squares(stage), 1.0)
            change = max(change, float(np.sqrt(np.max(ratio))))
        self._previous, self._last = self._last, change
        return change

    def _converged(self, change: float, new: np.ndarray) -> bool:
        """Below tol, or below 1e-11 and no longer shrinking (rounding)."""
        return change <= self.tol or (change <= 1e-11 and change >= 0.5 * self._previous)


class VariableStepStepper(Stepper):
    """The stepper of the :class:`VariableStepScheme` family (arguments: :class:`Stepper`;
    ``dt`` is the first step).

    Options
    -------
    tolerance : the local error per unit time allowed, relative to the state's scale
        (:mod:`~filvtk.timesteppers.control`); 0 (default): constant steps of ``dt``
    dt_min, dt_max : bounds of the step; a tolerance that needs a step below ``dt_min`` raises
        UnstableRun
    safety : the controller's safety factor
    startup_substeps : as for :class:`~filvtk.timesteppers.MultistepStepper`

    Attributes
    ----------
    dt : the step the controller will try next (the first step before any)
    t_stop : a time the steps land on exactly and never pass (inf: none); the steps before
        it are stretched or halved so that the last one is not a sliver
    rejected : steps rejected so far
    restarts : restarts from the current level after a step far off the tolerance
    error : the last accepted step's error estimate over the tolerance

    Notes
    -----
    ``step()`` takes one accepted step (retrying rejected ones); ``step(h)`` one step of
    exactly h, without control.  A step evaluates ``explicit`` once (at the accepted level)
    and ``symbol`` once per try.
    """

    options = {"tolerance": 0.0, "dt_min": 0.0, "dt_max": math.inf, "safety": 0.9,
               "startup_substeps": 1}

    def _set_options(self, tolerance, dt_min, dt_max, safety, startup_substeps) -> None:
        self.tolerance, self.dt_min, self.dt_max = float(tolerance), float(dt_min), float(dt_max)
        self.safety, self.startup_substeps = float(safety), int(startup_substeps)
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0.0):
            raise ValueError(f"tolerance must be a number >= 0, got {tolerance!r}")
        if not (0.0 <= self.dt_min < self.dt_max):
            raise ValueError(f"need 0 <= dt_min < dt_max, got {dt_min!r}, {dt_max!r}")
        if not 0.0 < self.safety <= 1.0:
            raise ValueError(f"safety must be in (0, 1], got {safety!r}")
        if self.startup_substeps != startup_substeps or self.startup_substeps < 1:
            raise ValueError(f"startup_substeps must be an integer >= 1, got {startup_substeps!r}")

    def _prepare(self) -> None:
        n, s, k = self.n, self.scheme.steps, self.scheme.order
        self._k = k
        self._times = [math.nan] * s
        self._times[0] = self.t0
        self._new = np.zeros(n, np.complex128)
        self._new_ro = _readonly(self._new)
        self._fnew = np.zeros(n, np.complex128)
        self._probe = np.zeros(n, np.complex128)
        self._probe_ro = _readonly(self._probe)
        self._den = np.zeros(n, np.complex128)
        self._rows = np.zeros((2, 3 * s))
        self._out = _aligned_zeros((2, n))
        self._out_r = self._out.view(np.float64)
        layout = getattr(self.problem, "layout", None)
        self._norm = ErrorNorm(n, getattr(layout, "slices", None))
        self._start = _BlockwiseStart(self.problem, n, self._norm) if self.tolerance > 0.0 \
            else RadauStart(self.problem, n)
        self._control = PIController(k, self.scheme.max_ratio, self.safety)
        self._scale2 = None                    # block mean squares of the current level
        self._startup = k if self.tolerance > 0.0 else k - 1     # start-up steps end here
        self.t_stop, self.rejected, self.error = math.inf, 0, 1.0
        self.restarts = 0
        #: the level the last start-up began from, until a controlled step after it is
        #: accepted (None then), and the start-up's step
        self._restart_from = 0 if self.tolerance > 0.0 else None
        self._restart_h = self.dt

    # --- time ------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """The time of the current level."""
        return self._times[self.nsteps % self.scheme.steps]

    @property
    def last_dt(self) -> float:
        """The size of the last step taken (nan before the first)."""
        s = self.scheme.steps
        return self.t - self._times[(self.nsteps - 1) % s] if self.nsteps else math.nan

    def _floor(self) -> float:
        return max(self.dt_min, 1e-13 * max(1.0, abs(self.t)))

    def _clip(self, h: float) -> tuple[float, float]:
        """(step, new time): land exactly on t_stop, and halve the way there when one step
        would leave a sliver."""
        t = self.t
        remaining = self.t_stop - t
        if not remaining > 0.0:
            raise ValueError(f"the stepper is at t = {t!r}, not before t_stop = {self.t_stop!r}")
        if h >= remaining * (1.0 - 1e-9):
            return remaining, self.t_stop
        if 2.0 * h > remaining:
            h = 0.5 * remaining
        return h, t + h

    # --- stepping --------------------------------------------------------------------------
    def step(self, h: float | None = None) -> None:
        """One accepted step: of exactly ``h`` when given, else of ``dt`` at constant steps
        (tolerance 0) or as the error controller chooses."""
        if self.nsteps < self._startup:
            self._startup_step(h)
        elif h is not None:
            self._solve(h, self.t + h, estimate=False)
            self._accept(self.t + h)
        elif self.tolerance == 0.0:
            h, t1 = self._clip(self.dt)
            self._solve(h, t1, estimate=False)
            self._accept(t1)
        else:
            self._controlled_step()

    def _startup_step(self, h: float | None) -> None:
        s, n = self.scheme.steps, self.nsteps
        p, q = n % s, (n + 1) % s
        h, t1 = (h, self.t + h) if h is not None else self._clip(self.dt)
        self._start.step(self.t, h, self.startup_substeps, (self._u[p], self._f[p], self._g[p]),
                         (self._u[q], self._f[q], self._g[q]), self.scheme.name)
        self._times[q] = t1
        self.nsteps += 1
        self._scale2 = None

    def _solve(self, h: float, t1: float, estimate: bool) -> None:
        """The new level into ``_new`` and its sigma into ``_sigma``; with ``estimate``, also
        the explicit part there into ``_fnew`` and the error estimate into ``_out[1]``."""
        s, n, k = self.scheme.steps, self.nsteps, self._k
        times = self._times
        levels = k + 2 if estimate else k + 1
        tau = [0.0] + [(times[(n - i) % s] - t1) / h for i in range(levels - 1)]
        alpha, beta, w, _, p = sbdf_weights(tau, k)
        rows = self._rows
        rows[...] = 0.0
        for j in range(1, k + 1):
            slot = (n + 1 - j) % s
            rows[0, slot], rows[0, s + slot] = -alpha[j], h * beta[j - 1]
        if estimate:             # p u[t_(n+1) .. t_(n-k)] - h (f^(n+1) - extrapolated f)
            rows[1, s:] = rows[0, s:]
            for j in range(1, k + 2):
                rows[1, (n + 1 - j) % s] = p * w[j]
        np.matmul(rows, self._hist_r, out=self._out_r)
        rhs = self._out[0]
        a0 = alpha[0]
        np.divide(rhs, a0, out=self._probe)                # ODE components: new = rhs / a0
        self._sigma = sigma = self.problem.symbol(t1, self._probe_ro)
        np.multiply(sigma, -h, out=self._den)
        self._den += a0
        np.divide(rhs, self._den, out=self._new)
        if estimate:
            self._fnew[...] = self.problem.explicit(t1, self._new_ro)
            est = self._out[1]
            est += (p * w[0]) * self._new
            est -= h * self._fnew
            est /= self._den

    def _accept(self, t1: float, estimated: bool = False) -> None:
        """The solved level becomes level n + 1 (f evaluated there unless ``estimated``)."""
        s, n = self.scheme.steps, self.nsteps
        q = (n + 1) % s
        self._u[q][...] = self._new
        np.multiply(self._sigma, self._u[q], out=self._g[q])
        self._times[q] = t1
        self.nsteps += 1
        if estimated:
            self._f[q][...] = self._fnew
        else:
            self._f[q][...] = self.problem.explicit(t1, self._u_ro[q])

    def _controlled_step(self) -> None:
        s, n, tol = self.scheme.steps, self.nsteps, self.tolerance
        if self._scale2 is None:
            self._scale2 = self._norm.mean_squares(self._u[n % s])
        floor = self._floor()
        h = min(self.dt, self.scheme.max_ratio * self.last_dt, self.dt_max)
        h = max(h, floor)
        retried = False
        while True:
            h, t1 = self._clip(h)
            self._solve(h, t1, estimate=True)
            new2 = self._norm.mean_squares(self._new)
            scale2 = np.maximum(np.maximum(self._scale2, new2), 1.0)
            norm, worst = self._norm(self._out[1], scale2)
            error = norm / max(h * tol, ROUNDOFF)
            if error <= 1.0:
                break
            self.rejected += 1
            factor = self._control.rejected(error)
            if self._restart_from is not None:        # the start-up's steps were too large
                self._redo_startup(max(floor, self._restart_h * factor), floor, norm / h,
                                   worst)
                return
            if h <= floor * (1.0 + 1e-9):
                self._unmet(norm / h, worst, floor)
            if retried or factor <= self._control.min_ratio:
                self._restart(max(floor, h * factor))
                return
            retried = True
            h = max(floor, h * factor)
        self._accept(t1, estimated=True)
        self._restart_from = None
        self._scale2 = new2
        factor = self._control.accepted(error, self.error, retried)
        self.error = error
        self.dt = min(max(h * factor, floor), self.dt_max)

    def _restart(self, h: float) -> None:
        """A step rejected twice, or so far off that even the smallest retry ratio misses the
        tolerance: the history was taken with steps far larger than the ones now needed (see
        the module's text), so the scheme starts again from the current level: k Radau IIA
        steps of h (:mod:`~filvtk.timesteppers.startup`), then controlled steps."""
        self.restarts += 1
        self._begin_startup(h)

    def _begin_startup(self, h: float) -> None:
        """The k start-up steps of h from the current level (their first one now)."""
        self.dt, self.error = h, 1.0
        self._startup = self.nsteps + self._k
        self._restart_from, self._restart_h = self.nsteps, h
        self._startup_step(None)

    def _redo_startup(self, h: float, floor: float, rate: float, worst: int) -> None:
        """The first controlled step after a start-up missed the tolerance: the start-up's
        own steps (not controlled) may have stepped over what needs small steps, so they are
        taken again, smaller, from the level they started from (still kept: the k + 1 levels
        of the history are the start-up's)."""
        if self._restart_h <= floor * (1.0 + 1e-9):
            self._unmet(rate, worst, floor)
        self.rejected += self.nsteps - self._restart_from
        self.nsteps = self._restart_from
        self._begin_startup(h)

    def _unmet(self, rate: float, worst: int, floor: float):
        """Raise UnstableRun: the tolerance is not met at the smallest step."""
        name = self._norm.names[worst]
        raise UnstableRun(self.t, f"{TOLERANCE_NOT_MET} ({name})",
                          f"the local error of {name} is {rate:.3g} per unit time at the "
                          f"smallest step dt_min = {floor:.3g}, above the tolerance "
                          f"{self.tolerance:g}: raise time.tolerance or lower time.dt_min")

    # --- restart ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The base state plus the times of the kept levels (newest first), the last error,
        the counts of rejected steps and of restarts, the step at which the current start-up
        ends, and the level it began from (-1 once a controlled step after it was accepted)
        with its step."""
        state = super().state_dict()
        s, n = self.scheme.steps, self.nsteps
        state["times"] = np.array([self._times[(n - i) % s] for i in range(s)])
        state["error"], state["rejected"] = self.error, self.rejected
        state["restarts"], state["startup_end"] = self.restarts, self._startup
        state["restart_from"] = -1 if self._restart_from is None else self._restart_from
        state["restart_h"] = self._restart_h
        return state

    def load_state(self, state: dict) -> None:
        super().load_state(state)
        s, n = self.scheme.steps, self.nsteps
        times = np.asarray(state["times"], dtype=float)
        for i in range(s):
            self._times[(n - i) % s] = float(times[i])
        self.error, self.rejected = float(state["error"]), int(state["rejected"])
        self.restarts, self._startup = int(state["restarts"]), int(state["startup_end"])
        start = int(state["restart_from"])
        self._restart_from = None if start < 0 else start
        self._restart_h = float(state["restart_h"])


@dataclass(frozen=True)
class VariableStepScheme(Scheme):
    """A variable-step SBDF-k scheme (see the module's text).

    ``generalizes`` names the fixed-step scheme it equals at constant steps; ``max_ratio`` is
    the largest ratio of successive steps the controller allows.  ``steps`` is k + 1: the
    stepper keeps one level more than the scheme uses, for the error estimate.
    """

    name: str
    order: int
    max_ratio: float
    dispersive_stable: bool
    reference: str
    generalizes: str | None = None

    stepper_class = VariableStepStepper

    def __post_init__(self):
        self._check_common()
        if not isinstance(self.generalizes, str):
            raise ValueError(f"{self.name}: name the fixed-step scheme it generalizes")
        if not self.max_ratio > 1.0:
            raise ValueError(f"{self.name}: max_ratio must be > 1")

    @property
    def steps(self) -> int:
        return self.order + 1

    def constant_step_coefficients(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(a, b) of the scheme at constant steps (ARW 1995 notation, c = (1, 0, ...))."""
        alpha, beta, _, _, _ = sbdf_weights([-float(j) for j in range(self.order + 1)],
                                           self.order)
        return tuple(alpha), (0.0, *beta)

    def fingerprint(self) -> np.ndarray:
        """(steps, order, max_ratio) and the constant-step coefficients."""
        a, b = self.constant_step_coefficients()
        return np.array((self.steps, self.order, self.max_ratio, -1.0) + a + b, dtype=float)

    def amplification(self, y: float) -> float:
        """At constant steps: as the fixed-step scheme (roots of sum_j (a_j - i y c_j) z^(k-j))."""
        a, _ = self.constant_step_coefficients()
        return multistep_amplification(a, (1.0,) + (0.0,) * self.order, y)

    def imaginary_axis_crossings(self) -> list[float]:
        a, _ = self.constant_step_coefficients()
        return multistep_crossings(a, (1.0,) + (0.0,) * self.order)


_WR = ("Wang & Ruuth, J. Comput. Math. 26 (2008) 838, variable-step SBDF (VSSBDF); at constant "
       "steps Ascher, Ruuth & Wetton, SIAM J. Numer. Anal. 32 (1995) 797")
register(VariableStepScheme("vsbdf1", 1, 2.0, True, f"{_WR} (order 1)", "sbdf1"))
register(VariableStepScheme("vsbdf2", 2, 2.0, True, f"{_WR} (order 2); ratio limit 1 + sqrt 2: "
                            "Grigorieff, Numer. Math. 42 (1983) 359", "sbdf2"))
register(VariableStepScheme("vsbdf3", 3, 1.5, False,
                            f"{_WR} (order 3); constant-ratio limit (1 + sqrt 5)/2", "sbdf3"))
register(VariableStepScheme("vsbdf4", 4, 1.2, False, f"{_WR} (order 4); constant-ratio limit "
                            "1.2807", "sbdf4"))
