"""IMEX linear multistep schemes: sbdf1 .. sbdf4, cnab2, mcnab2, cnlf.

:class:`IMEXScheme` holds the coefficients (Ascher, Ruuth & Wetton 1995 notation),
:class:`MultistepStepper` the step: one matmul of a coefficient row with the (u, f, g) ring
buffer, one division per component, f and sigma evaluated once each; the first s - 1 steps by
Radau IIA collocation (:mod:`~filvtk.timesteppers.startup`); optionally the
Robert-Asselin-Williams filter for the 3-level schemes (cnlf).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Scheme, register
from .fused import COMBINE, IMEX_DIVIDE, IMEX_RHS, IMEX_SOLVE
from .stability import (
    decay_limit,
    multistep_amplification,
    multistep_crossings,
    multistep_decay_growth,
)
from .startup import RadauStart
from .stepper import Stepper, _readonly

__all__ = ["IMEXScheme", "MultistepStepper"]


class MultistepStepper(Stepper):
    """The stepper of the :class:`IMEXScheme` family (see :class:`Stepper` for the arguments).

    Options
    -------
    startup_substeps : the first s - 1 steps of an s-step scheme are each taken as this many
        Radau IIA collocation substeps (doubled automatically, up to 64 times as many, where
        the Picard iteration of the explicit part does not converge)
    asselin : Robert-Asselin filter strength nu for the 3-level schemes (``cnlf``); 0 = off
    williams : Williams' alpha of the RAW filter: 1 = the classic Robert-Asselin filter (which
        degrades cnlf to 1st order), 0.5 keeps the 3-level mean and 2nd order, 0.53 (default)
        is Williams' choice.  P. D. Williams, Mon. Wea. Rev. 137 (2009) 2538, and 139 (2011)
        1996 for semi-implicit (Crank-Nicolson) integrations

    Notes
    -----
    A step evaluates f and sigma once each; its right-hand side is one matmul of a coefficient
    row with the (u, f, g) history, kept in a preallocated ring buffer.

    Raises
    ------
    filvtk.errors.UnstableRun
        From :meth:`step` when the start-up iteration does not converge even on the finest
        substeps (dt far too large for the explicit part).
    """

    options = {"startup_substeps": 1, "asselin": 0.0, "williams": 0.53}

    def _set_options(self, startup_substeps, asselin, williams) -> None:
        self.startup_substeps = int(startup_substeps)
        self.asselin, self.williams = float(asselin), float(williams)
        if self.startup_substeps != startup_substeps or self.startup_substeps < 1:
            raise ValueError(f"startup_substeps must be an integer >= 1, got {startup_substeps!r}")
        if not 0.0 <= self.asselin < 1.0 or not 0.0 <= self.williams <= 1.0:
            raise ValueError(f"need 0 <= asselin < 1 and 0 <= williams <= 1, got "
                             f"{self.asselin!r}, {self.williams!r}")
        if self.asselin and self.scheme.steps != 2:
            raise ValueError(f"the Robert-Asselin filter needs a 3-level scheme such as cnlf, "
                             f"not {self.scheme.name}")

    def _prepare(self) -> None:
        n, s = self.n, self.scheme.steps
        self._probe = np.zeros(n, np.complex128)
        self._probe_ro = _readonly(self._probe)
        self._den = np.zeros(n, np.complex128)
        self._prev = np.zeros(n, np.complex128)
        self._rows = self._multistep_rows()
        self._a0, self._m_dtc0 = self.scheme.a[0], -self.dt * self.scheme.c[0]
        self._start = RadauStart(self.problem, n) if s > 1 else None
        self._fused = self._fused_arguments()
        #: the compiled step of a general symbol (numba, no Robert-Asselin filter), else None
        self._general = (IMEX_RHS.get(), IMEX_DIVIDE.get()) \
            if self._fused is None and not self.asselin and IMEX_RHS.get() is not None else None
        #: (combine, the problem's solve_step) when the problem takes the solve itself
        self._solving = (COMBINE.get(), self.problem.solve_step) \
            if self._general is not None and getattr(self.problem, "solves_steps", False) \
            else None

    def _fused_arguments(self) -> tuple | None:
        """(kernel, its constant trailing arguments) of the compiled implicit step
        (:mod:`~filvtk.timesteppers.fused`) when numba is used and the problem declares a
        covariant symbol (and no Robert-Asselin filter, which re-evaluates the symbol); else
        None: the numpy step."""
        symbol = getattr(self.problem, "covariant_symbol", None)
        if symbol is None or self.asselin:
            return None
        kernel = IMEX_SOLVE.get()
        if kernel is None:
            return None
        return kernel, (self.scheme.steps, float(self._a0), float(self._m_dtc0),
                        int(symbol.start), np.ascontiguousarray(symbol.k, dtype=float),
                        np.ascontiguousarray(symbol.coef, dtype=complex), int(symbol.length),
                        int(symbol.twist), bool(symbol.turns))

    def _multistep_rows(self) -> list[np.ndarray]:
        """Per ring phase p (slot of level n): the row w with rhs = w @ [u; f; g] history."""
        sch, s, dt = self.scheme, self.scheme.steps, self.dt
        rows = []
        for p in range(s):
            w = np.zeros(3 * s)
            for j in range(1, s + 1):
                slot = (p + 1 - j) % s
                w[slot], w[s + slot], w[2 * s + slot] = -sch.a[j], dt * sch.b[j], dt * sch.c[j]
            rows.append(w)
        return rows

    # --- stepping --------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one step of size dt (the first s - 1 by the collocation start-up)."""
        if self.nsteps < self.scheme.steps - 1:
            self._startup_step()
        else:
            self._multistep_step()
        self.nsteps += 1

    def _multistep_step(self) -> None:
        s, n, prob = self.scheme.steps, self.nsteps, self.problem
        p, q = n % s, (n + 1) % s                         # ring slots of levels n and n + 1
        t1 = self.t0 + (n + 1) * self.dt
        if self._fused is not None:                       # the same step, compiled
            kernel, args = self._fused
            kernel(self._rows[p], self._hist, self._rhs, q, *args)
            self._f[q][...] = prob.explicit(t1, self._u_ro[q])
            return
        if self._solving is not None:                     # the same step, by the problem
            combine, solve = self._solving
            combine(self._rows[p], self._hist, self._rhs)
            solve(t1, self._rhs_ro, self._a0, self._m_dtc0, self._u[q], self._g[q], self._f[q])
            return
        if self._general is not None:                     # the same step, compiled
            rhs, divide = self._general
            rhs(self._rows[p], self._hist, self._rhs, self._a0, self._probe)
            divide(self._rhs, prob.symbol(t1, self._probe_ro), self._a0, self._m_dtc0,
                   self._u[q], self._g[q])
            self._f[q][...] = prob.explicit(t1, self._u_ro[q])
            return
        # rhs = -sum a_j u^{n+1-j} + dt sum b_j f^{n+1-j} + dt sum c_j g^{n+1-j} (j >= 1):
        # the real (3s,) row times the (3s, 2n) float view of the complex history
        np.matmul(self._rows[p], self._hist_r, out=self._rhs_r)
        if self._a0 == 1.0:
            probe = self._rhs_ro
        else:                                             # ODE components: new = rhs / a0
            np.divide(self._rhs, self._a0, out=self._probe)
            probe = self._probe_ro
        sigma = prob.symbol(t1, probe)
        if self.asselin:
            self._prev[...] = self._u[q]                  # u^{n-1}, about to be replaced
        np.multiply(sigma, self._m_dtc0, out=self._den)
        self._den += self._a0
        np.divide(self._rhs, self._den, out=self._u[q])
        np.multiply(sigma, self._u[q], out=self._g[q])
        if self.asselin:
            self._robert_asselin(p, q, t1)
        self._f[q][...] = prob.explicit(t1, self._u_ro[q])

    def _robert_asselin(self, p: int, q: int, t1: float) -> None:
        """RAW filter: d = nu/2 (u^{n-1} - 2 u^n + u^{n+1}); u^n += alpha d; u^{n+1} -= (1-alpha) d.

        g is re-evaluated at the filtered levels (sigma may depend on their ODE components).
        """
        d = (0.5 * self.asselin) * (self._prev - 2.0 * self._u[p] + self._u[q])
        self._u[p] += self.williams * d
        np.multiply(self.problem.symbol(t1 - self.dt, self._u_ro[p]), self._u[p], out=self._g[p])
        if self.williams != 1.0:
            self._u[q] -= (1.0 - self.williams) * d
            np.multiply(self.problem.symbol(t1, self._u_ro[q]), self._u[q], out=self._g[q])

    def _startup_step(self) -> None:
        """Level n + 1 from level n by Radau IIA collocation substeps, into the next ring slot."""
        s, n = self.scheme.steps, self.nsteps
        p, q = n % s, (n + 1) % s
        self._start.step(self.t, self.dt, self.startup_substeps, (self._u[p], self._f[p],
                         self._g[p]), (self._u[q], self._f[q], self._g[q]), self.scheme.name)


@dataclass(frozen=True)
class IMEXScheme(Scheme):
    """IMEX linear multistep scheme with s steps (ARW 1995 notation).

    ``sum_{j=0..s} a_j u^{n+1-j} = dt sum_{j=1..s} b_j f^{n+1-j} + dt sum_{j=0..s} c_j g^{n+1-j}``
    with g^m = sigma^m * u^m.  ``a``, ``b``, ``c`` all have s + 1 entries, index j; ``b[0]`` is 0
    (the explicit part never uses the new level).

    ``dispersive_stable``: with a stiff dispersive symbol (dt sigma anywhere on the imaginary
    axis) and a small dispersive explicit part (dt f' = i eps), no root grows faster than with
    the explicit part alone.  This needs the implicit part stable on the imaginary axis
    (:func:`imaginary_axis_unstable_band` is None: not sbdf3, sbdf4) and more: cnab2 fails,
    because at |dt sigma| ~ 1..10 its CN root couples with the AB2 extrapolation into a growth
    of ~0.65 eps per step (measured), while cnlf stays exactly neutral.
    """

    name: str
    order: int
    a: tuple[float, ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    dispersive_stable: bool
    reference: str

    stepper_class = MultistepStepper

    def __post_init__(self):
        self._check_common()
        if not len(self.a) == len(self.b) == len(self.c) >= 2:
            raise ValueError(f"{self.name}: a, b, c need the same length s + 1 >= 2")
        if self.b[0] != 0.0 or self.a[0] == 0.0:
            raise ValueError(f"{self.name}: need b[0] == 0 and a[0] != 0")

    @property
    def steps(self) -> int:
        """Number of steps s (time levels used: s + 1)."""
        return len(self.a) - 1

    def fingerprint(self) -> np.ndarray:
        """The coefficients as one float array (stored in restart states)."""
        return np.array((self.steps, self.order) + self.a + self.b + self.c, dtype=float)

    def amplification(self, y: float) -> float:
        """Largest root modulus of sum_j (a_j - i y c_j) z^{s-j} (the implicit part alone)."""
        return multistep_amplification(self.a, self.c, y)

    def imaginary_axis_crossings(self) -> list[float]:
        """|y| where the boundary locus rho/sigma(e^{i theta}) crosses the imaginary axis."""
        return multistep_crossings(self.a, self.c)

    def explicit_decay_limit(self) -> float:
        return decay_limit(lambda x: multistep_decay_growth(self.a, self.b, x), self.name)


_ARW = "Ascher, Ruuth & Wetton, SIAM J. Numer. Anal. 32 (1995) 797"
register(IMEXScheme("sbdf1", 1, (1.0, -1.0), (0.0, 1.0), (1.0, 0.0), True,
                    f"{_ARW}, SBDF (1st order: IMEX Euler)"))
register(IMEXScheme("sbdf2", 2, (1.5, -2.0, 0.5), (0.0, 2.0, -1.0), (1.0, 0.0, 0.0), True,
                    f"{_ARW}, SBDF (2nd order)"))
register(IMEXScheme("sbdf3", 3, (11 / 6, -3.0, 1.5, -1 / 3), (0.0, 3.0, -3.0, 1.0),
                    (1.0, 0.0, 0.0, 0.0), False, f"{_ARW}, SBDF (3rd order)"))
register(IMEXScheme("sbdf4", 4, (25 / 12, -4.0, 3.0, -4 / 3, 0.25), (0.0, 4.0, -6.0, 4.0, -1.0),
                    (1.0, 0.0, 0.0, 0.0, 0.0), False,
                    f"{_ARW}, SBDF (4th order); the thesis's scheme (2.84)"))
register(IMEXScheme("cnab2", 2, (1.0, -1.0, 0.0), (0.0, 1.5, -0.5), (0.5, 0.5, 0.0), False,
                    f"{_ARW}, Crank-Nicolson / Adams-Bashforth (CNAB)"))
register(IMEXScheme("mcnab2", 2, (1.0, -1.0, 0.0), (0.0, 1.5, -0.5),
                    (9 / 16, 3 / 8, 1 / 16), True, f"{_ARW}, modified CNAB (MCNAB)"))
register(IMEXScheme("cnlf", 2, (1.0, 0.0, -1.0), (0.0, 2.0, 0.0), (1.0, 0.0, 1.0), True,
                    f"{_ARW}, Crank-Nicolson / leapfrog (CNLF); the thesis's scheme (2.110)"))
