"""Time steppers for u_t = f(t, u) + sigma(u) * u, with the stiff diagonal term implicit.

Every model hands the stepper a :class:`Problem`: an explicit right-hand side ``f`` and a
diagonal implicit symbol ``sigma`` (MATH section 7).  The implicit solve is then one division
per component, u_k = rhs_k / (a0 - dt c0 sigma_k).

Schemes live in one registry, :data:`SCHEMES` (``get_scheme(name)``):

- IMEX linear multistep schemes (:class:`IMEXScheme`): ``sbdf1`` .. ``sbdf4``, ``cnab2``,
  ``mcnab2``, ``cnlf``;
- explicit Runge-Kutta schemes (:class:`RungeKuttaScheme`): ``rk4`` (classical, applied to the
  whole right-hand side f + sigma u).

:class:`Stepper` advances a state with any of them, starts multistep schemes at full order
(Radau IIA collocation), saves and restores an exact restart state, and optionally applies the
Robert-Asselin-Williams filter to ``cnlf``.  :func:`imaginary_axis_unstable_band` gives the
part of the imaginary axis on which a scheme's implicit part is unstable (MATH 6.3).

This module imports only numpy (it runs in ParaView's Python with numpy 1.24).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .errors import UnstableRun

__all__ = ["Problem", "IMEXScheme", "RungeKuttaScheme", "Scheme", "SCHEMES", "register",
           "get_scheme", "Stepper", "imaginary_axis_unstable_band", "radau_collocation"]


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
    """

    def explicit(self, t: float, u: np.ndarray) -> np.ndarray: ...

    def symbol(self, t: float, u: np.ndarray) -> np.ndarray: ...


# --- schemes -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class IMEXScheme:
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

    def __post_init__(self):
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


@dataclass(frozen=True)
class RungeKuttaScheme:
    """Explicit Runge-Kutta scheme (Butcher tableau a, b, c) applied to the whole f + sigma u.

    Stage i: ``U_i = u + h sum_{j<i} a_ij k_j``, ``k_i = f(t + c_i h, U_i) + sigma_i U_i``;
    ``u_new = u + h sum_i b_i k_i``.  ``dispersive_stable`` is False for every explicit scheme.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    reference: str
    dispersive_stable: bool = False

    def __post_init__(self):
        a, s = np.array(self.a, dtype=float), len(self.c)
        if a.shape != (s, s) or np.any(np.triu(a) != 0) or len(self.b) != s:
            raise ValueError(f"{self.name}: need a strictly lower s x s matrix a and s weights")

    @property
    def steps(self) -> int:
        """A one-step scheme."""
        return 1

    def fingerprint(self) -> np.ndarray:
        """The tableau as one float array (stored in restart states)."""
        parts = [np.ravel(np.array(x, dtype=float)) for x in (self.a, self.b, self.c)]
        return np.concatenate([[1.0, self.order]] + parts)


Scheme = IMEXScheme | RungeKuttaScheme

#: every registered scheme by name
SCHEMES: dict[str, Scheme] = {}


def register(scheme: Scheme) -> Scheme:
    """Add a scheme to :data:`SCHEMES` (names are unique) and return it."""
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
    if isinstance(name, (IMEXScheme, RungeKuttaScheme)):
        return name
    try:
        return SCHEMES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown time-stepping scheme {name!r}: allowed are "
                         f"{', '.join(sorted(SCHEMES))}") from None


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

register(RungeKuttaScheme(
    "rk4", 4, a=((0, 0, 0, 0), (0.5, 0, 0, 0), (0, 0.5, 0, 0), (0, 0, 1.0, 0)),
    b=(1 / 6, 1 / 3, 1 / 3, 1 / 6), c=(0.0, 0.5, 0.5, 1.0),
    reference="classical Runge-Kutta (Kutta 1901), everything explicit; Hairer, Norsett & "
              "Wanner, Solving Ordinary Differential Equations I, section II.1"))


# --- stability on the imaginary axis -----------------------------------------------------------
def _multistep_amplification(scheme: IMEXScheme, y: float) -> float:
    """Largest root modulus of sum_j (a_j - i y c_j) z^{s-j} (implicit part, f = 0)."""
    return float(np.max(np.abs(np.roots(np.array(scheme.a) - 1j * y * np.array(scheme.c)))))


def _multistep_crossings(scheme: IMEXScheme) -> list[float]:
    """|y| where the boundary locus rho/sigma(e^{i theta}) crosses the imaginary axis."""
    def mu(theta):
        z = np.exp(1j * np.asarray(theta))
        return np.polyval(scheme.a, z) / np.polyval(scheme.c, z)

    theta = np.linspace(0.0, np.pi, 20001)[1:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        m = mu(theta)
        x = np.where(np.abs(m.real) > 1e-10 * (1.0 + np.abs(m)), m.real, 0.0)
    return _refine_sign_changes(theta, x, lambda th: mu(th).real, lambda th: abs(mu(th).imag),
                                lambda th: abs(mu(th)))


def _rk_amplification(scheme: RungeKuttaScheme, y: float) -> float:
    """|R(i y)| with the stability function R(z) = 1 + z b^T (I - z A)^{-1} 1."""
    a, b = np.array(scheme.a, dtype=float), np.array(scheme.b, dtype=float)
    z = 1j * y
    return float(abs(1.0 + z * b @ np.linalg.solve(np.eye(len(b)) - z * a, np.ones(len(b)))))


def _rk_crossings(scheme: RungeKuttaScheme) -> list[float]:
    """y where |R(i y)| crosses 1 (scanned on 1e-3 <= y <= 1e3)."""
    ys = np.geomspace(1e-3, 1e3, 2001)
    h = np.array([_rk_amplification(scheme, y) - 1.0 for y in ys])
    h = np.where(np.abs(h) > 1e-12, h, 0.0)
    return _refine_sign_changes(ys, h, lambda y: _rk_amplification(scheme, y) - 1.0,
                                lambda y: y, lambda y: 1.0)


def _bisect(func, lo: float, hi: float, iterations: int = 60) -> float:
    """A sign change of func in [lo, hi] (func(lo) and func(hi) of opposite signs)."""
    f_lo = func(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        f_mid = func(mid)
        if (f_mid > 0) == (f_lo > 0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _refine_sign_changes(grid, values, func, to_y, scale) -> list[float]:
    """Roots of func between grid points where the (zero-thresholded) values change sign."""
    nz = np.flatnonzero(values)
    flip = np.sign(values[nz[:-1]]) != np.sign(values[nz[1:]])
    out = []
    for i, j in zip(nz[:-1][flip], nz[1:][flip], strict=True):
        root = _bisect(func, grid[i], grid[j])
        if abs(func(root)) < 1e-8 * (1.0 + scale(root)):     # a zero, not a pole
            out.append(float(to_y(root)))
    return out


def imaginary_axis_unstable_band(scheme: str | Scheme) -> tuple[float, float] | None:
    """Interval of y > 0 where the scheme's implicit part is unstable at dt * sigma = i y.

    Computed from the root locus: for a multistep scheme, the points where the boundary locus
    rho/sigma(e^{i theta}) crosses the imaginary axis split it into pieces, and the root
    moduli of sum_j (a_j - i y c_j) z^{s-j} decide each piece; for ``rk4`` the stability
    function |R(i y)| does.  ``hi`` is ``inf`` when the instability extends to infinity.
    Returns the hull of the unstable pieces, or None when the scheme is stable (or neutral)
    on the whole imaginary axis.  Symmetric in y -> -y.

    Values: ``sbdf3`` (0, sqrt(15)/2 = 1.936), ``sbdf4`` (0, 10 sqrt(2)/3 = 4.714) (MATH 6.3
    quotes 1.93 and 4.71), ``rk4`` (2 sqrt(2), inf), None for the others.
    """
    scheme = get_scheme(scheme)
    if isinstance(scheme, IMEXScheme):
        crossings, amp = _multistep_crossings(scheme), _multistep_amplification
    else:
        crossings, amp = _rk_crossings(scheme), _rk_amplification
    edges = sorted(set([0.0] + crossings)) + [np.inf]
    unstable = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        probe = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo + 1.0
        if amp(scheme, probe) > 1.0 + 1e-9:
            unstable.append((lo, hi))
    if not unstable:
        return None
    return (unstable[0][0], unstable[-1][1])


# --- start-up: Radau IIA collocation -----------------------------------------------------------
def radau_collocation(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes tau (right Radau, tau_m = 1) and integration matrix Q of m-point Radau IIA.

    Q[i, j] = int_0^{tau_i} l_j(s) ds with l_j the Lagrange basis on the nodes, so the
    collocation solution is U_i = u + h sum_j Q_ij u'(U_j).  Order 2m - 1, stage order m.
    """
    from numpy.polynomial import legendre

    coef = np.zeros(m + 1)
    coef[m], coef[m - 1] = 1.0, -1.0                 # P_m - P_{m-1}: roots = right Radau nodes
    tau = 0.5 * (np.sort(legendre.legroots(coef).real) + 1.0)
    tau[-1] = 1.0
    powers = np.arange(1, m + 1)
    lagrange = np.linalg.inv(np.vander(tau, m, increasing=True))      # l_j = sum_p L[p, j] s^p
    return tau, (tau[:, None] ** powers / powers) @ lagrange


_RADAU_TAU, _RADAU_Q = radau_collocation(4)


class _RadauStart:
    """One-step start-up for the multistep schemes: 4-point Radau IIA collocation.

    The stiff diagonal part is solved exactly at all nodes at once (one small 4 x 4 system per
    component, batched); f and the ODE components that sigma depends on are iterated
    (Picard) until the change is below ``tol`` relative to max |U|.  Linear multistep
    schemes need starting values with error O(dt^p); diagonally implicit IMEX Runge-Kutta
    schemes such as ARS(4,4,3) have stage order 1 and lose order on stiff, forced modes
    (measured: ARS(4,4,3) alone converges at order 1.2-2.3 on the stiff test problems), while
    collocation has stage order 4: its errors are O(h^4) uniformly in the stiffness (measured
    4.2 under stiff forcing), O(h^8) per step on non-stiff problems.
    """

    tol, max_iter = 1e-12, 30

    def __init__(self, problem: Problem, n: int):
        self.problem, m = problem, _RADAU_TAU.size
        self.U, self.F = np.zeros((m, n), np.complex128), np.zeros((m, n), np.complex128)
        self.rhs, self.sig = np.zeros((m, n), np.complex128), np.zeros((m, n), np.complex128)
        self.U_ro, self.rhs_ro = [_readonly(v) for v in self.U], [_readonly(v) for v in self.rhs]
        self.eye = np.eye(m)

    def advance(self, t: float, h: float, u: np.ndarray, f: np.ndarray, g: np.ndarray) -> bool:
        """Replace (u, f, g) at t by their values at t + h; False if Picard did not converge."""
        prob, U, F, rhs, sig = self.problem, self.U, self.F, self.rhs, self.sig
        times, hq = t + h * _RADAU_TAU, h * _RADAU_Q
        U[...], F[...] = u, f
        for it in range(self.max_iter):
            if it:
                for j, tj in enumerate(times):
                    F[j] = prob.explicit(tj, self.U_ro[j])
            np.matmul(hq, F, out=rhs)
            rhs += u
            for j, tj in enumerate(times):                # ODE components of rhs are final
                sig[j] = prob.symbol(tj, self.rhs_ro[j])
            mats = self.eye - hq * sig.T[:, None, :]      # (n, m, m): I - h Q diag(sigma)
            try:
                with np.errstate(all="ignore"):            # a diverging iteration is reported
                    new = np.linalg.solve(mats, rhs.T[:, :, None])[:, :, 0].T
                    change = np.max(np.abs(new - U))
            except np.linalg.LinAlgError:
                return False
            if not np.isfinite(change):
                return False
            U[...] = new
            if it and change <= self.tol * np.max(np.abs(new)):
                break
        else:
            return False
        u[...] = U[-1]
        f[...] = prob.explicit(times[-1], self.U_ro[-1])
        np.multiply(sig[-1], U[-1], out=g)
        return True


# --- the stepper -------------------------------------------------------------------------------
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
    scheme : name or scheme object (see :data:`SCHEMES`)
    problem : a :class:`Problem`
    dt : time step (> 0)
    t0 : initial time
    u0 : initial state, 1-D (copied, stored as complex128)
    startup_substeps : the first s - 1 steps of an s-step scheme are each taken as this many
        Radau IIA collocation substeps (doubled automatically, up to 64 times as many, where
        the Picard iteration of the explicit part does not converge)
    asselin : Robert-Asselin filter strength nu for the 3-level schemes (``cnlf``); 0 = off
    williams : Williams' alpha of the RAW filter: 1 = the classic Robert-Asselin filter (which
        degrades cnlf to 1st order), 0.5 keeps the 3-level mean and 2nd order, 0.53 (default)
        is Williams' choice.  P. D. Williams, Mon. Wea. Rev. 137 (2009) 2538, and 139 (2011)
        1996 for semi-implicit (Crank-Nicolson) integrations

    Attributes
    ----------
    t, u : current time (t0 + nsteps * dt) and a copy of the current state
    nsteps : steps taken
    dt, scheme, problem

    Notes
    -----
    A multistep step evaluates f and sigma once each; its right-hand side is one matmul of a
    coefficient row with the (u, f, g) history, kept in a preallocated ring buffer.  ``rk4``
    evaluates both four times per step.

    Raises
    ------
    filvtk.errors.UnstableRun
        From :meth:`step` when the start-up iteration does not converge even on the finest
        substeps (dt far too large for the explicit part).
    """

    def __init__(self, scheme: str | Scheme, problem: Problem, dt: float, t0: float,
                 u0: np.ndarray, *, startup_substeps: int = 1, asselin: float = 0.0,
                 williams: float = 0.53):
        u0 = np.array(u0, dtype=np.complex128)
        if u0.ndim != 1 or u0.size == 0:
            raise ValueError(f"u0 must be a non-empty 1-D vector, got shape {u0.shape}")
        self._setup(scheme, problem, dt, t0, u0.size, startup_substeps, asselin, williams)
        self._u[0][...] = u0
        f0 = self._checked("explicit", problem.explicit(self.t0, self._u_ro[0]))
        sigma0 = self._checked("symbol", problem.symbol(self.t0, self._u_ro[0]))
        self._f[0][...] = f0
        np.multiply(sigma0, self._u[0], out=self._g[0])

    # --- construction ----------------------------------------------------------------------
    def _setup(self, scheme, problem, dt, t0, n, startup_substeps, asselin, williams):
        self.scheme, self.problem = get_scheme(scheme), problem
        self.dt, self.t0, self.n, self.nsteps = float(dt), float(t0), int(n), 0
        self.startup_substeps = int(startup_substeps)
        self.asselin, self.williams = float(asselin), float(williams)
        self._validate_options(dt, startup_substeps)
        s = self.scheme.steps
        self._hist = _aligned_zeros((3 * s, self.n))      # rows: u slots, f slots, g slots
        self._hist_r = self._hist.view(np.float64)
        self._u, self._f, self._g = ([self._hist[b * s + i] for i in range(s)] for b in range(3))
        self._u_ro = [_readonly(v) for v in self._u]
        self._rhs = _aligned_zeros((self.n,))
        self._rhs_r, self._rhs_ro = self._rhs.view(np.float64), _readonly(self._rhs)
        self._probe = np.zeros(self.n, np.complex128)
        self._probe_ro = _readonly(self._probe)
        self._den = np.zeros(self.n, np.complex128)
        self._prev = np.zeros(self.n, np.complex128)
        if isinstance(self.scheme, IMEXScheme):
            self._rows = self._multistep_rows()
            self._a0, self._m_dtc0 = self.scheme.a[0], -self.dt * self.scheme.c[0]
            self._start = _RadauStart(problem, self.n) if s > 1 else None
        else:
            st = len(self.scheme.c)
            self._rk_a = [np.array(row, dtype=float) * self.dt for row in self.scheme.a]
            self._rk_b = np.array(self.scheme.b, dtype=float) * self.dt
            self._K = _aligned_zeros((st, self.n))
            self._K_r = self._K.view(np.float64)
            self._stage = np.zeros((st, self.n), np.complex128)
            self._stage_ro = [_readonly(v) for v in self._stage]

    def _validate_options(self, dt, startup_substeps) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        if self.startup_substeps != startup_substeps or self.startup_substeps < 1:
            raise ValueError(f"startup_substeps must be an integer >= 1, got {startup_substeps!r}")
        if not 0.0 <= self.asselin < 1.0 or not 0.0 <= self.williams <= 1.0:
            raise ValueError(f"need 0 <= asselin < 1 and 0 <= williams <= 1, got "
                             f"{self.asselin!r}, {self.williams!r}")
        if self.asselin and self.scheme.steps != 2:
            raise ValueError(f"the Robert-Asselin filter needs a 3-level scheme such as cnlf, "
                             f"not {self.scheme.name}")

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

    # --- stepping --------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one step of size dt."""
        if isinstance(self.scheme, RungeKuttaScheme):
            self._rk_step()
        elif self.nsteps < self.scheme.steps - 1:
            self._startup_step()
        else:
            self._multistep_step()
        self.nsteps += 1

    def _multistep_step(self) -> None:
        s, n, prob = self.scheme.steps, self.nsteps, self.problem
        p, q = n % s, (n + 1) % s                         # ring slots of levels n and n + 1
        t1 = self.t0 + (n + 1) * self.dt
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
        for m in self.startup_substeps * 2 ** np.arange(7):
            h = self.dt / m
            for hist in (self._u, self._f, self._g):
                hist[q][...] = hist[p]
            if all(self._start.advance(self.t + i * h, h, self._u[q], self._f[q], self._g[q])
                   for i in range(m)):
                return
        raise UnstableRun(self.t, "start-up", f"the Picard iteration of the {self.scheme.name} "
                          f"start-up did not converge even on {m} substeps: reduce dt")

    def _rk_step(self) -> None:
        """Classical explicit Runge-Kutta step on f + sigma u; f and g stored at the new level."""
        prob, K, stage, u = self.problem, self._K, self._stage, self._u[0]
        t, h = self.t, self.dt
        np.add(self._f[0], self._g[0], out=K[0])
        for i in range(1, len(self.scheme.c)):
            ti = t + self.scheme.c[i] * h
            np.matmul(self._rk_a[i], self._K_r, out=stage[i].view(np.float64))
            stage[i] += u
            np.multiply(prob.symbol(ti, self._stage_ro[i]), stage[i], out=K[i])
            K[i] += prob.explicit(ti, self._stage_ro[i])
        np.matmul(self._rk_b, self._K_r, out=self._rhs_r)
        u += self._rhs
        t1 = self.t0 + (self.nsteps + 1) * self.dt
        self._f[0][...] = prob.explicit(t1, self._u_ro[0])
        np.multiply(prob.symbol(t1, self._u_ro[0]), u, out=self._g[0])

    # --- restart ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray | float | int]:
        """Everything needed for a bitwise-identical continuation (copies).

        ``u``, ``f``, ``g``: (s, n) histories, newest level first (row i = level nsteps - i;
        rows for levels before the start are zero).  ``scheme`` is the scheme's fingerprint.
        """
        s, n = self.scheme.steps, self.nsteps
        order = [(n - i) % s for i in range(s)]
        return {
            "scheme": self.scheme.fingerprint(), "t0": self.t0, "dt": self.dt, "nsteps": n,
            "startup_substeps": self.startup_substeps, "asselin": self.asselin,
            "williams": self.williams,
            "u": np.array([self._u[k] for k in order]), "f": np.array([self._f[k] for k in order]),
            "g": np.array([self._g[k] for k in order]),
        }

    def load_state(self, state: dict) -> None:
        """Replace the whole state (time, dt, options, histories) by one from :meth:`state_dict`.

        Raises
        ------
        ValueError
            When the state was written by another scheme or for another vector length.
        """
        if not np.array_equal(np.asarray(state["scheme"]), self.scheme.fingerprint()):
            raise ValueError(f"the restart state was not written by scheme {self.scheme.name}")
        hist = {key: np.asarray(state[key], dtype=np.complex128) for key in ("u", "f", "g")}
        s = self.scheme.steps
        n = hist["u"].shape[-1]
        if any(h.shape != (s, n) for h in hist.values()):
            raise ValueError(f"restart histories must have shape ({s}, n), got "
                             f"{[h.shape for h in hist.values()]}")
        self._setup(self.scheme, self.problem, float(state["dt"]), float(state["t0"]), n,
                    int(state["startup_substeps"]), float(state["asselin"]),
                    float(state["williams"]))
        self.nsteps = int(state["nsteps"])
        for key, ring in (("u", self._u), ("f", self._f), ("g", self._g)):
            for i in range(s):
                ring[(self.nsteps - i) % s][...] = hist[key][i]

    @classmethod
    def from_state(cls, scheme: str | Scheme, problem: Problem, state: dict) -> Stepper:
        """A stepper that continues exactly where the one that wrote ``state`` stopped."""
        self = cls.__new__(cls)
        self.scheme, self.problem = get_scheme(scheme), problem
        self.load_state(state)
        return self
