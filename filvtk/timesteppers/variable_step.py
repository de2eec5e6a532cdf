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
state (their error is checked by the first controlled step after them; if it fails they are
taken again, smaller, from the level they began at, so that no step escapes the control).  A
rejected step is recomputed from the kept history, which it has not touched; its evaluation of
the explicit part is the only trace it leaves in the problem (e.g. a warm start of an
iterative solve).

**Order drops.** A step rejected twice, or so badly that even the smallest retry ratio (0.2)
is predicted to miss the tolerance (an abrupt change: a contact that sets in, a kink of the
explicit part, where the error per unit time shrinks only like h whatever the order), is
retried at order 1 on the kept history, and the order climbs back by one per accepted step
(variable-step SBDF-q on the newest q levels; the ratio limits of order k hold for every
q <= k).  One evaluation of the explicit part per try, as for every step: the drop costs no
start-up.  After a large step reduction the estimate of the small steps is dominated by the
earlier, larger steps H (the error of the polynomial through the old levels: per unit time it
does not shrink with h, and the controller would shrink h to the rounding level), so the k + 1
steps after a drop (until the estimate's levels are all new) are allowed the error of the
first try H of the step that dropped, tol * max(h, H) per step instead of tol * h: the kink
costs at most (k + 1) tol H, as k + 1 steps of the size that met it would.  Should the order-1
retries still reach dt_min (a cascade of drops, measured on the clover at tolerance 1e-5),
the scheme restarts from the current level with k Radau IIA steps of H, checked as the first
start-up's (:attr:`VariableStepStepper.startups`): their history is new, so the estimate is
not dominated by the old levels.

**Order selection.** Every controlled step estimates, from the same levels, also the error
the orders q - 1 and q + 1 would have made (the estimate above with their weights: two more
rows in the step's matmul), as variable-order BDF codes do (P. N. Brown, G. D. Byrne &
A. C. Hindmarsh, VODE, SIAM J. Sci. Stat. Comput. 10 (1989) 1038).  The next step takes the
neighbouring order when its elementary-controller step (safety / e)^(1/q) is more than
:data:`ORDER_GAIN` times that of the current order, between 2 and k (order 1 only after a
drop: chosen by its estimate at large steps, measured on the clover, it misses the tolerance
in the writhe by 25 times).  Where the explicit part's stability limits the step, not the
accuracy, this takes the order with the longer stability interval (SBDF2's reaches hλ = -1.34
on the negative axis, SBDF3's -0.96, SBDF4's -0.71): a stiff explicit contact force or
twist-curvature coupling runs at order 2 with larger steps, smooth dynamics at order k.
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
#: a neighbouring order is taken when its estimate allows a step this much larger
ORDER_GAIN = 1.2
#: the lowest order the selection takes (order 1 only after a drop; see the module's text)
LOWEST_SELECTED = 2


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
    restarts : drops to order 1 after a step far off the tolerance (see the module's text)
    startups : restarts of the scheme with Radau IIA steps, when the steps after a drop reach
        dt_min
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
        #: controlled steps: the step, its estimate and those of the orders q - 1 and q + 1
        self._rows4 = np.zeros((4, 3 * s))
        self._out4 = _aligned_zeros((4, n))
        self._out4_r = self._out4.view(np.float64)
        self._others: list[tuple[int, np.ndarray]] = []
        layout = getattr(self.problem, "layout", None)
        self._norm = ErrorNorm(n, getattr(layout, "slices", None))
        self._start = _BlockwiseStart(self.problem, n, self._norm) if self.tolerance > 0.0 \
            else RadauStart(self.problem, n)
        #: the controllers of the orders 1 .. k (the order drops after a step far off the
        #: tolerance and climbs back by one per accepted step)
        self._controls = [PIController(q, self.scheme.max_ratio, self.safety)
                          for q in range(1, k + 1)]
        self._order = k
        self._drop_h, self._drop_end = 0.0, 0
        self._scale2 = None                    # block mean squares of the current level
        self._startup = k if self.tolerance > 0.0 else k - 1     # start-up steps end here
        self.t_stop, self.rejected, self.error = math.inf, 0, 1.0
        self.restarts = 0                      # drops to order 1
        self.startups = 0                      # Radau restarts after a drop at dt_min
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

    def _solve(self, h: float, t1: float, estimate: bool, order: int | None = None) -> None:
        """The new level into ``_new`` and its sigma into ``_sigma``; with ``estimate``, also
        the explicit part there into ``_fnew``, the error estimate into ``_out4[1]`` and those
        of the neighbouring orders into ``_others`` ((order, estimate) pairs).  The step is of
        the scheme's order k, or of ``order`` (<= k) on the newest levels."""
        s, n = self.scheme.steps, self.nsteps
        k = self._k if order is None else order
        times = self._times
        levels = min(k + 3, s + 1) if estimate else k + 1
        tau = [0.0] + [(times[(n - i) % s] - t1) / h for i in range(levels - 1)]
        alpha, beta, _, _, p = sbdf_weights(tau[:k + 1], k)
        rows, out, out_r = (self._rows4, self._out4, self._out4_r) if estimate else \
            (self._rows, self._out, self._out_r)
        rows[...] = 0.0
        for j in range(1, k + 1):
            slot = (n + 1 - j) % s
            rows[0, slot], rows[0, s + slot] = -alpha[j], h * beta[j - 1]
        if estimate:             # p u[t_(n+1) .. t_(n-q)] - h (f^(n+1) - extrapolated f)
            orders = [q for q in (k, k - 1, k + 1)
                      if (q == k or q >= LOWEST_SELECTED) and q + 2 <= levels]
            weights = []
            for r, q in enumerate(orders, start=1):
                aq, bq, wq, _, pq = sbdf_weights(tau[:q + 2], q)
                for j in range(1, q + 2):
                    rows[r, (n + 1 - j) % s] = pq * wq[j]
                for j in range(1, q + 1):
                    rows[r, s + (n + 1 - j) % s] = h * bq[j - 1]
                weights.append((pq * wq[0], aq[0]))
        np.matmul(rows, self._hist_r, out=out_r)
        rhs = out[0]
        a0 = alpha[0]
        np.divide(rhs, a0, out=self._probe)                # ODE components: new = rhs / a0
        self._sigma = sigma = self.problem.symbol(t1, self._probe_ro)
        np.multiply(sigma, -h, out=self._den)
        self._den += a0
        np.divide(rhs, self._den, out=self._new)
        if estimate:
            self._fnew[...] = self.problem.explicit(t1, self._new_ro)
            self._others = []
            for r, (q, (pw0, aq0)) in enumerate(zip(orders, weights, strict=True), start=1):
                est = out[r]
                est += pw0 * self._new
                est -= h * self._fnew
                est /= self._den if r == 1 else aq0 - h * sigma
                if r > 1:
                    self._others.append((q, est))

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
        retried, first = False, h
        while True:
            q = self._order
            h, t1 = self._clip(h)
            self._solve(h, t1, estimate=True, order=q)
            new2 = self._norm.mean_squares(self._new)
            scale2 = np.maximum(np.maximum(self._scale2, new2), 1.0)
            norm, worst = self._norm(self._out4[1], scale2)
            budget = self._drop_h if n < self._drop_end else 0.0
            allowed = max(max(h, budget) * tol, ROUNDOFF)
            error = norm / allowed
            if error <= 1.0:
                break
            self.rejected += 1
            control = self._controls[q - 1]
            factor = control.rejected(error)
            if self._restart_from is not None:        # the start-up's steps were too large
                self._redo_startup(max(floor, self._restart_h * factor), floor, norm / h,
                                   worst)
                return
            if h <= floor * (1.0 + 1e-9):
                if q == 1 and self._drop_h > floor:      # the drop did not resolve it
                    self.startups += 1
                    self._begin_startup(self._drop_h)
                    return
                self._unmet(norm / h, worst, floor)
            if q > 1 and (retried or factor <= control.min_ratio):
                factor = self._drop(error, first)
            retried = True
            h = max(floor, h * factor)
        self._accept(t1, estimated=True)
        self._restart_from = None
        self._scale2 = new2
        factor = self._controls[q - 1].accepted(error, self.error, retried)
        self.error = error
        if n < self._drop_end:                                 # climbing after a drop
            self._order = min(q + 1, self._k)
        else:
            factor = self._select_order(q, error, factor, allowed, scale2, retried)
        self.dt = min(max(h * factor, floor), self.dt_max)

    def _select_order(self, q: int, error: float, factor: float, allowed: float, scale2,
                      retried: bool) -> float:
        """The order of the next step: the neighbouring order q -/+ 1 whose estimate allows
        a step more than :data:`ORDER_GAIN` times the elementary controller's step at order q
        (else q); returns the step factor (the PI controller's when the order stays)."""
        safety, best, gain = self.safety, q, (self.safety / max(error, 1e-10)) ** (1.0 / q)
        for other, est in self._others:
            e = max(self._norm(est, scale2)[0] / allowed, 1e-10)
            g = (safety / e) ** (1.0 / other)
            if g > ORDER_GAIN * gain:
                best, gain = other, g
        if best == q:
            return factor
        self._order, self.error = best, 1.0
        return min(max(gain, self._controls[0].min_ratio), 1.0 if retried else
                   self.scheme.max_ratio)

    def _drop(self, error: float, first: float) -> float:
        """A step rejected twice, or so far off that even the smallest retry ratio misses the
        tolerance (an abrupt change: a kink of the explicit part, where the error per unit
        time shrinks only like h whatever the order): the retry is of order 1 on the kept
        history (see the module's text), and the order climbs back by one per accepted
        step.  Returns the step factor of the retry (the order-1 controller's)."""
        self.restarts += 1
        self._order, self.error = 1, 1.0        # the proportional part starts afresh
        self._drop_h = first
        self._drop_end = self.nsteps + self._k + 1
        return self._controls[0].rejected(error)

    def _begin_startup(self, h: float) -> None:
        """The k start-up steps of h from the current level (their first one now)."""
        self.dt, self.error = h, 1.0
        self._order, self._drop_h, self._drop_end = self._k, 0.0, 0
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
        with its step, the current order, the budget step H after a drop with the step
        at which its allowance ends, and the count of Radau restarts."""
        state = super().state_dict()
        s, n = self.scheme.steps, self.nsteps
        state["times"] = np.array([self._times[(n - i) % s] for i in range(s)])
        state["error"], state["rejected"] = self.error, self.rejected
        state["restarts"], state["startup_end"] = self.restarts, self._startup
        state["restart_from"] = -1 if self._restart_from is None else self._restart_from
        state["restart_h"], state["order"] = self._restart_h, self._order
        state["drop_h"], state["drop_end"] = self._drop_h, self._drop_end
        state["startups"] = self.startups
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
        self._order = int(state.get("order", self._k))         # states before the drops
        self._drop_h = float(state.get("drop_h", 0.0))
        self._drop_end = int(state.get("drop_end", 0))
        self.startups = int(state.get("startups", 0))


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
