"""Time steppers: convergence orders, stiff stability, imaginary-axis bands, start-up, restart,
the families (a new one defined here), the imports (numpy only, also in ParaView's Python).

Every test is parametrized over the registered schemes where it applies.
"""

from __future__ import annotations

import ast
import inspect
import json
import math
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import ROOT, need

from filvtk.errors import UnstableRun
from filvtk.timesteppers import (
    SCHEMES,
    IMEXScheme,
    MultistepStepper,
    RungeKuttaScheme,
    Scheme,
    Stepper,
    base,
    get_scheme,
    imaginary_axis_unstable_band,
    radau_collocation,
    register,
    stability,
    stepper,
)

ALL = sorted(SCHEMES)
IMEX = [name for name in ALL if isinstance(SCHEMES[name], IMEXScheme)]
DISPERSIVE = [name for name in IMEX if SCHEMES[name].dispersive_stable]


# --- test problems -----------------------------------------------------------------------------
class Manufactured:
    """u = [ell, v_1 .. v_K] with a known solution (the forcing h(t) is manufactured).

    ell' = -ell^2 / 2 (an ODE component, sigma = 0): ell = 1 / (1 + t/2).
    v_k' = sigma_k(ell) v_k + N(v, ell) + h_k(t), sigma_k = -beta k^2 / ell^2 ("real") or
    i beta k^2 / ell^2 ("imaginary"): the symbol depends on the ODE component, like -(2pi/L)^2 k^2.
    N = 0.5 i |v|^2 v + 0.3 ell v is nonlinear; v_k = amp_k (1 + 0.3 sin t) exp(i (1 + k/2) t).
    """

    def __init__(self, beta: float, kind: str, modes: int = 24, amp=None):
        self.k = np.arange(1, modes + 1, dtype=float)
        self.beta, self.kind = beta, kind
        self.amp = np.exp(-0.5 * self.k) if amp is None else amp(self.k)
        self.omega = 1.0 + 0.5 * self.k
        self.sig = np.zeros(modes + 1, complex)

    def ell(self, t):
        return 1.0 / (1.0 + 0.5 * t)

    def v(self, t):
        return self.amp * np.exp(1j * self.omega * t) * (1.0 + 0.3 * np.sin(t))

    def dv(self, t):
        phase = self.amp * np.exp(1j * self.omega * t)
        return phase * (1j * self.omega * (1.0 + 0.3 * np.sin(t)) + 0.3 * np.cos(t))

    def exact(self, t):
        return np.concatenate([[self.ell(t)], self.v(t)]).astype(complex)

    def lam(self, ell):
        base = self.beta * self.k**2 / ell**2
        return -base if self.kind == "real" else 1j * base

    def nonlinear(self, v, ell):
        return 0.5j * np.abs(v) ** 2 * v + 0.3 * ell * v

    def explicit(self, t, u):
        ve, le = self.v(t), self.ell(t)
        forcing = self.dv(t) - self.lam(le) * ve - self.nonlinear(ve, le)
        return np.concatenate([[-0.5 * u[0] ** 2], self.nonlinear(u[1:], u[0].real) + forcing])

    def symbol(self, t, u):
        self.sig[1:] = self.lam(u[0].real)          # reads only the ODE component u[0]
        return self.sig


class Linear:
    """u_t = explicit_rate * u + 0.5 i |u|^2 u + sigma * u with a fixed diagonal sigma."""

    def __init__(self, sigma, explicit_rate=0.0, nonlinear=True):
        self.sigma = np.asarray(sigma, dtype=complex)
        self.rate, self.nonlinear = explicit_rate, nonlinear

    def explicit(self, t, u):
        out = self.rate * u
        return out + 0.5j * np.abs(u) ** 2 * u if self.nonlinear else out

    def symbol(self, t, u):
        return self.sigma


class AllExplicit:
    """The same problem with the stiff term moved into f (the scheme's explicit counterpart)."""

    def __init__(self, problem):
        self.problem = problem

    def explicit(self, t, u):
        return self.problem.explicit(t, u) + self.problem.symbol(t, u) * u

    def symbol(self, t, u):
        return np.zeros_like(u)


class Recorder:
    """Counts the calls and keeps the last vector handed to symbol."""

    def __init__(self, problem):
        self.problem, self.n_explicit, self.n_symbol, self.probe = problem, 0, 0, None

    def explicit(self, t, u):
        self.n_explicit += 1
        return self.problem.explicit(t, u)

    def symbol(self, t, u):
        self.n_symbol += 1
        self.probe = u.copy()
        return self.problem.symbol(t, u)


def run(stepper, nsteps):
    for _ in range(nsteps):
        stepper.step()
    return stepper


def sup_error(name, problem, dt, t_end=1.0, **options):
    """max over all steps of max |u - exact| up to t_end."""
    st = Stepper(name, problem, dt, 0.0, problem.exact(0.0), **options)
    err = 0.0
    for _ in range(round(t_end / dt)):
        st.step()
        err = max(err, np.max(np.abs(st.u - problem.exact(st.t))))
    return err


def slope(dts, errors):
    return np.polyfit(np.log(dts), np.log(errors), 1)[0]


def blew_up(u):
    return not np.all(np.isfinite(u)) or np.max(np.abs(u)) > 1e6


# --- order of accuracy -------------------------------------------------------------------------
ORDER_CASES = [(name, "real") for name in ALL] + [(name, "imaginary") for name in DISPERSIVE]


@pytest.mark.parametrize("name,kind", ORDER_CASES)
def test_order_of_accuracy_on_stiff_manufactured_problem(name, kind):
    """Sup-in-time error ~ dt^order, with |dt sigma| up to ~300 (all but rk4: explicit)."""
    scheme = SCHEMES[name]
    explicit = isinstance(scheme, RungeKuttaScheme)
    problem = Manufactured(beta=0.2 if explicit else 4.0, kind=kind, modes=6 if explicit else 24)
    dts = [1 / 40, 1 / 80, 1 / 160, 1 / 320] if explicit else [1 / 20, 1 / 40, 1 / 80, 1 / 160]
    if not explicit:
        assert np.max(np.abs(problem.lam(problem.ell(1.0)))) * dts[0] > 100    # really stiff
    errors = [sup_error(name, problem, dt) for dt in dts]
    assert abs(slope(dts, errors) - scheme.order) < 0.2, errors


@pytest.mark.parametrize("name", [n for n in IMEX if SCHEMES[n].steps > 1])
def test_startup_values_have_the_full_order_under_stiff_forcing(name):
    """The s - 1 start-up values err by O(dt^4) (>= O(dt^p)), even under stiff forcing.

    The forcing balances sigma_k v_k with amplitudes 1/k and |dt sigma| up to 2e3: there a
    stage-order-1 IMEX Runge-Kutta start (ARS(4,4,3)) converges at order ~1.2 only; the Radau
    IIA collocation start-up keeps order 4.
    """
    scheme = SCHEMES[name]
    problem = Manufactured(beta=100.0, kind="real", modes=6, amp=lambda k: 1.0 / k)
    dts = [0.1, 0.05, 0.025]
    errors = []
    for dt in dts:
        st = run(Stepper(name, problem, dt, 0.0, problem.exact(0.0)), scheme.steps - 1)
        errors.append(np.max(np.abs(st.u - problem.exact(st.t))))
    assert slope(dts, errors) > max(scheme.order, 4) - 0.2, errors


def test_sbdf4_global_order_is_4_in_time_and_at_the_end():
    """theory 8.6: 4th order of SBDF4 at fixed N, also at t_end (Richardson-style, 3 dt)."""
    problem = Manufactured(beta=4.0, kind="real")
    finals = []
    for dt in (1 / 25, 1 / 50, 1 / 100):
        st = run(Stepper("sbdf4", problem, dt, 0.0, problem.exact(0.0)), round(2.0 / dt))
        finals.append(st.u)
    ratio = np.max(np.abs(finals[0] - finals[1])) / np.max(np.abs(finals[1] - finals[2]))
    assert abs(math.log2(ratio) - 4.0) < 0.2


# --- the implicit-solve contract ---------------------------------------------------------------
@pytest.mark.parametrize("name", IMEX)
def test_symbol_sees_the_new_ode_components_and_each_call_happens_once(name):
    problem = Recorder(Manufactured(beta=4.0, kind="real"))
    st = run(Stepper(name, problem, 0.05, 0.0, problem.problem.exact(0.0)), 5)
    problem.n_explicit = problem.n_symbol = 0
    st.step()
    assert (problem.n_explicit, problem.n_symbol) == (1, 1)
    assert problem.probe[0] == st.u[0]                    # exactly the new ODE value


def test_rk4_evaluates_four_times_per_step():
    problem = Recorder(Manufactured(beta=0.2, kind="real", modes=6))
    st = Stepper("rk4", problem, 0.01, 0.0, problem.problem.exact(0.0))
    problem.n_explicit = problem.n_symbol = 0
    st.step()
    assert (problem.n_explicit, problem.n_symbol) == (4, 4)


# --- stability -------------------------------------------------------------------------------
def stiff_sigma(kind, dt, magnitude=100.0, modes=8):
    """sigma_k with |dt sigma_k| from magnitude / modes^2 up to magnitude."""
    scale = magnitude / dt * (np.arange(1, modes + 1) / modes) ** 2
    return -scale if kind == "real" else 1j * scale


STABILITY_CASES = [(name, "real") for name in IMEX] + [(name, "imaginary") for name in DISPERSIVE]


@pytest.mark.parametrize("name,kind", STABILITY_CASES)
def test_stiff_term_implicit_is_bounded_explicit_counterpart_blows_up(name, kind):
    """|dt sigma| up to 100 with a dispersive explicit part f = 2 i u (leapfrog-safe).

    Bounded: no growth beyond the beating of cnlf's two neutral roots (an accurate start value
    of an under-resolved stiff mode excites both; |u| stays below 1.3 |u0| here).
    """
    dt = 0.01
    problem = Linear(stiff_sigma(kind, dt), explicit_rate=2j, nonlinear=False)
    u0 = np.full(8, 0.8 + 0.3j)
    implicit = run(Stepper(name, problem, dt, 0.0, u0), 1000)
    assert np.max(np.abs(implicit.u)) <= 1.5 * np.max(np.abs(u0))
    with np.errstate(all="ignore"):
        explicit = run(Stepper(name, AllExplicit(problem), dt, 0.0, u0), 400)
    assert blew_up(explicit.u)


@pytest.mark.parametrize("kind,limit", [("real", 2.785), ("imaginary", 2 * math.sqrt(2))])
def test_rk4_is_bounded_inside_its_stability_limit_and_blows_up_outside(kind, limit):
    dt, u0 = 0.01, np.full(4, 0.5 + 0.5j)
    unit = -1.0 if kind == "real" else 1j
    inside = run(Stepper("rk4", Linear(np.full(4, 0.95 * limit * unit / dt), nonlinear=False),
                         dt, 0.0, u0), 2000)
    assert np.max(np.abs(inside.u)) <= np.max(np.abs(u0))
    with np.errstate(all="ignore"):
        outside = run(Stepper("rk4", Linear(np.full(4, 1.08 * limit * unit / dt),
                                            nonlinear=False), dt, 0.0, u0), 2000)
    assert blew_up(outside.u)


def test_bands_on_the_imaginary_axis_match_math_6_3():
    lo3, hi3 = imaginary_axis_unstable_band("sbdf3")
    lo4, hi4 = imaginary_axis_unstable_band("sbdf4")
    assert lo3 == 0.0 and lo4 == 0.0
    assert abs(hi3 - 1.93) < 0.01 and abs(hi4 - 4.71) < 0.01              # theory 7.4, 2 digits
    assert abs(hi3 - math.sqrt(15) / 2) < 1e-9 and abs(hi4 - 10 * math.sqrt(2) / 3) < 1e-9
    lo, hi = imaginary_axis_unstable_band("rk4")
    assert abs(lo - 2 * math.sqrt(2)) < 1e-9 and hi == math.inf


def imex_root_modulus(scheme: IMEXScheme, mu: complex, mu_f: complex) -> float:
    """Largest root of sum_j (a_j - mu_f b_j - mu c_j) z^(s-j) (u' = (f' + sigma) u)."""
    a, b, c = (np.array(x) for x in (scheme.a, scheme.b, scheme.c))
    return float(np.max(np.abs(np.roots(a - mu_f * b - mu * c))))


@pytest.mark.parametrize("name", ALL)
def test_dispersive_stable_flag_agrees_with_band_and_imex_root_locus(name):
    scheme = SCHEMES[name]
    band = imaginary_axis_unstable_band(name)
    if scheme.dispersive_stable:
        assert band is None
    if isinstance(scheme, IMEXScheme):
        eps, ys = 0.01, np.geomspace(1e-3, 1e4, 300)
        alone = imex_root_modulus(scheme, 0.0, 1j * eps)
        excess = max(imex_root_modulus(scheme, 1j * y, 1j * eps) for y in ys) - alone
        assert scheme.dispersive_stable == (excess < 1e-6), excess


def test_cnab2_grows_on_stiff_dispersive_modes_and_cnlf_does_not():
    dt, u0 = 0.01, np.full(8, 0.8 + 0.3j)
    problem = Linear(stiff_sigma("imaginary", dt), explicit_rate=2j, nonlinear=False)
    cnab2 = run(Stepper("cnab2", problem, dt, 0.0, u0), 400)
    cnlf = run(Stepper("cnlf", problem, dt, 0.0, u0), 4000)
    assert np.max(np.abs(cnab2.u)) > 10.0 * abs(u0[0])
    assert np.max(np.abs(cnlf.u)) < 1.5 * abs(u0[0])


@pytest.mark.parametrize("name", [n for n in ALL if imaginary_axis_unstable_band(n)])
def test_dispersive_modes_grow_inside_the_band_and_not_outside(name):
    lo, hi = imaginary_axis_unstable_band(name)
    inside = 0.5 * (lo + hi) if math.isfinite(hi) else 1.1 * lo
    outside = 1.5 * hi if math.isfinite(hi) else 0.9 * lo
    dt, u0 = 0.01, np.array([1.0 + 0.0j])
    grow = run(Stepper(name, Linear([1j * inside / dt], nonlinear=False), dt, 0.0, u0), 300)
    keep = run(Stepper(name, Linear([1j * outside / dt], nonlinear=False), dt, 0.0, u0), 300)
    assert abs(grow.u[0]) > 10.0
    assert abs(keep.u[0]) <= 1.0 + 1e-9


# --- the registry ----------------------------------------------------------------------------
def lmm_defect(scheme: IMEXScheme, q: int, weights) -> float:
    """sum_j a_j (1-j)^q - q sum_j w_j (1-j)^(q-1): zero for all q <= order (u = t^q exact)."""
    j = np.arange(scheme.steps + 1)
    lhs = sum(a * (1 - jj) ** q for a, jj in zip(scheme.a, j, strict=True))
    if q == 0:
        return lhs
    return lhs - q * sum(w * float(1 - jj) ** (q - 1) for w, jj in zip(weights, j, strict=True))


@pytest.mark.parametrize("name", IMEX)
def test_multistep_coefficients_satisfy_the_order_conditions_exactly_to_their_order(name):
    scheme = SCHEMES[name]
    assert scheme.b[0] == 0.0 and abs(sum(scheme.a)) < 1e-14             # consistency
    for q in range(scheme.order + 1):
        assert abs(lmm_defect(scheme, q, scheme.b)) < 1e-13, ("explicit", q)
        assert abs(lmm_defect(scheme, q, scheme.c)) < 1e-13, ("implicit", q)
    q = scheme.order + 1
    assert max(abs(lmm_defect(scheme, q, scheme.b)), abs(lmm_defect(scheme, q, scheme.c))) > 1e-3
    assert "Ascher, Ruuth & Wetton" in scheme.reference


def test_rk4_tableau_satisfies_the_fourth_order_conditions():
    rk = SCHEMES["rk4"]
    a, b, c = np.array(rk.a), np.array(rk.b), np.array(rk.c)
    assert np.allclose(a.sum(axis=1), c)
    conditions = [(b.sum(), 1), (b @ c, 1 / 2), (b @ c**2, 1 / 3), (b @ a @ c, 1 / 6),
                  (b @ c**3, 1 / 4), (b @ (c * (a @ c)), 1 / 8), (b @ a @ c**2, 1 / 12),
                  (b @ a @ a @ c, 1 / 24)]
    for value, expected in conditions:
        assert abs(value - expected) < 1e-14


def test_registry_names_and_errors():
    assert {"sbdf1", "sbdf2", "sbdf3", "sbdf4", "cnab2", "mcnab2", "cnlf", "rk4"} <= set(SCHEMES)
    with pytest.raises(ValueError) as err:
        get_scheme("nope")
    assert all(name in str(err.value) for name in SCHEMES)
    assert get_scheme(SCHEMES["cnlf"]) is SCHEMES["cnlf"]
    with pytest.raises(ValueError, match="already registered"):
        register(SCHEMES["sbdf2"])
    with pytest.raises(ValueError, match="b\\[0\\]"):
        IMEXScheme("bad", 1, (1.0, -1.0), (1.0, 0.0), (1.0, 0.0), True, "none")
    with pytest.raises(ValueError, match="same length"):
        IMEXScheme("bad", 1, (1.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0), True, "none")


def test_radau_collocation_integrates_polynomials_to_its_orders():
    tau, q = radau_collocation(4)
    assert tau[-1] == 1.0 and np.all(np.diff(tau) > 0) and tau[0] > 0
    for p in range(4):                                        # stage order 4
        assert np.allclose(q @ tau**p, tau ** (p + 1) / (p + 1), atol=1e-14)
    for p in range(7):                                        # order 2m - 1 = 7
        assert abs(q[-1] @ tau**p - 1.0 / (p + 1)) < 1e-14


# --- restart ---------------------------------------------------------------------------------
RESTART_CASES = [(name, {}) for name in ALL] + [("cnlf", {"asselin": 0.1}),
                                               ("cnlf", {"asselin": 0.1, "williams": 1.0})]


@pytest.mark.parametrize("name,options", RESTART_CASES)
@pytest.mark.parametrize("stop", [1, 6])
def test_restart_from_state_dict_is_bitwise_identical(name, options, stop):
    problem = Manufactured(beta=4.0 if name != "rk4" else 0.2, kind="real", modes=8)
    reference = run(Stepper(name, problem, 0.02, 0.3, problem.exact(0.3), **options), stop)
    state = reference.state_dict()
    assert all(isinstance(v, (np.ndarray, float, int)) for v in state.values())
    state = {k: np.array(v) if isinstance(v, np.ndarray) else v for k, v in state.items()}
    restored = Stepper.from_state(name, problem, state)
    other = Stepper(name, problem, 0.5, 0.0, np.ones(9))     # load into an existing stepper
    other.load_state(state)
    for _ in range(8):
        for st in (reference, restored, other):
            st.step()
        assert np.array_equal(reference.u, restored.u) and np.array_equal(reference.u, other.u)
        assert reference.t == restored.t == other.t and reference.nsteps == restored.nsteps


def test_restart_state_of_another_scheme_is_refused():
    problem = Linear(stiff_sigma("real", 0.01))
    state = Stepper("sbdf4", problem, 0.01, 0.0, np.ones(8)).state_dict()
    with pytest.raises(ValueError, match="sbdf3"):
        Stepper.from_state("sbdf3", problem, state)


# --- Robert-Asselin-Williams filter ----------------------------------------------------------
def test_raw_filter_removes_the_leapfrog_computational_mode():
    """cnlf with an explicit damping term: leapfrog's computational mode grows like
    (1 + dt/2)^n; the filter damps it and keeps the physical mode."""
    problem = Linear([0.0, 20j], explicit_rate=-0.5, nonlinear=False)
    u0 = np.array([1.0, 1.0], complex)

    def exact(t):
        return np.exp(-0.5 * t) * np.array([1.0, np.exp(20j * t)])

    with np.errstate(all="ignore"):
        plain = run(Stepper("cnlf", problem, 0.05, 0.0, u0), 2000)
    assert blew_up(plain.u)
    filtered = Stepper("cnlf", problem, 0.05, 0.0, u0, asselin=0.05)
    run(filtered, 200)
    assert np.max(np.abs(filtered.u - exact(filtered.t))) < 0.02
    run(filtered, 1800)
    assert np.max(np.abs(filtered.u)) < 1e-10


def test_raw_filter_keeps_second_order_and_classic_robert_asselin_loses_it():
    problem = Manufactured(beta=4.0, kind="imaginary")
    dts = [1 / 20, 1 / 40, 1 / 80, 1 / 160]
    raw = [sup_error("cnlf", problem, dt, asselin=0.1) for dt in dts]
    classic = [sup_error("cnlf", problem, dt, asselin=0.1, williams=1.0) for dt in dts]
    assert abs(slope(dts, raw) - 2.0) < 0.2
    assert classic[-1] > 2.0 * raw[-1]


# --- options, errors, speed ------------------------------------------------------------------
def test_bad_options_and_shapes_are_refused():
    problem = Linear(np.zeros(3))
    with pytest.raises(ValueError, match="dt"):
        Stepper("sbdf2", problem, 0.0, 0.0, np.ones(3))
    with pytest.raises(ValueError, match="1-D"):
        Stepper("sbdf2", problem, 0.1, 0.0, np.ones((3, 1)))
    with pytest.raises(ValueError, match="startup_substeps"):
        Stepper("sbdf2", problem, 0.1, 0.0, np.ones(3), startup_substeps=0)
    with pytest.raises(ValueError, match="3-level"):
        Stepper("sbdf4", problem, 0.1, 0.0, np.ones(3), asselin=0.1)
    with pytest.raises(ValueError, match="symbol returned shape"):
        Stepper("sbdf2", Linear(np.zeros(2)), 0.1, 0.0, np.ones(3))


def test_startup_that_cannot_converge_raises_unstable_run():
    """An explicit term 1e6 times too stiff for dt: the start-up iteration diverges."""
    problem = Linear(np.zeros(2), explicit_rate=-1e6, nonlinear=False)
    st = Stepper("sbdf3", problem, 1.0, 0.0, np.ones(2))
    with np.errstate(all="ignore"), pytest.raises(UnstableRun, match="start-up"):
        st.step()


def test_state_is_a_copy_and_time_does_not_drift():
    problem = Linear(stiff_sigma("real", 0.1))
    st = Stepper("sbdf2", problem, 0.1, 1.0, np.ones(8))
    st.u[:] = 99.0
    assert np.all(st.u == 1.0)
    run(st, 1000)
    assert st.t == 1.0 + 1000 * 0.1 and st.nsteps == 1000


# --- families ----------------------------------------------------------------------------------
#: the keys of a restart state (the checkpoint's "stepper" group), the same for every family
STATE_KEYS = ["scheme", "t0", "dt", "nsteps", "startup_substeps", "asselin", "williams",
              "u", "f", "g"]
#: the keys the variable-step family adds (its options, the step-size history, the controller)
VARIABLE_STEP_KEYS = ["scheme", "t0", "dt", "nsteps", "startup_substeps", "asselin", "williams",
                      "tolerance", "dt_min", "dt_max", "safety", "u", "f", "g", "times", "error",
                      "rejected", "restarts", "startup_end", "restart_from", "restart_h",
                      "order", "drop_h", "drop_end", "startups"]


def state_keys(scheme) -> list[str]:
    return VARIABLE_STEP_KEYS if scheme.generalizes else STATE_KEYS


@pytest.mark.parametrize("name", ALL)
def test_every_scheme_cites_its_source_and_builds_its_familys_stepper(name):
    scheme = SCHEMES[name]
    assert isinstance(scheme, Scheme) and len(scheme.reference) > 20
    assert issubclass(scheme.stepper_class, Stepper) and scheme.stepper_class is not Stepper
    problem = Manufactured(beta=0.2, kind="real", modes=4)
    st = run(Stepper(name, problem, 0.01, 0.0, problem.exact(0.0)), 3)
    state = st.state_dict()
    assert type(st) is scheme.stepper_class and list(state) == state_keys(scheme)
    assert type(Stepper.from_state(name, problem, state)) is scheme.stepper_class


def test_a_familys_stepper_refuses_other_schemes_and_options():
    problem = Linear(np.zeros(3))
    with pytest.raises(TypeError, match="RungeKuttaStepper"):
        MultistepStepper("rk4", problem, 0.1, 0.0, np.ones(3))
    with pytest.raises(ValueError, match="options none, not asselin"):
        Stepper("rk4", problem, 0.1, 0.0, np.ones(3), asselin=0.1)
    with pytest.raises(ValueError, match="not williams2"):
        Stepper("cnlf", problem, 0.1, 0.0, np.ones(3), williams2=0.5)
    with pytest.raises(TypeError, match="Scheme instance"):
        register("sbdf9")


class ThetaStepper(Stepper):
    """A family defined outside the package: explicit Euler on f, the theta method on sigma u,
    u^{n+1} (1 - theta dt sigma^{n+1}) = u^n + dt f^n + (1 - theta) dt sigma^n u^n."""

    def step(self):
        u, f, g, h = self._u[0], self._f[0], self._g[0], self.dt
        t1 = self.t0 + (self.nsteps + 1) * h
        self._rhs[...] = u + h * f + (1.0 - self.scheme.theta) * h * g
        sigma = self.problem.symbol(t1, self._rhs_ro)          # ODE components: new = rhs
        np.divide(self._rhs, 1.0 - self.scheme.theta * h * sigma, out=u)
        np.multiply(sigma, u, out=g)
        f[...] = self.problem.explicit(t1, self._u_ro[0])
        self.nsteps += 1


@dataclass(frozen=True)
class ThetaScheme(Scheme):
    name: str
    theta: float
    order: int = 1
    reference: str = "the IMEX theta method (a test family: explicit Euler + theta)"
    dispersive_stable: bool = False

    stepper_class = ThetaStepper

    def __post_init__(self):
        self._check_common()

    @property
    def steps(self):
        return 1

    def fingerprint(self):
        return np.array([1.0, self.order, self.theta])

    def amplification(self, y):
        return abs((1.0 + (1.0 - self.theta) * 1j * y) / (1.0 - self.theta * 1j * y))

    def imaginary_axis_crossings(self):
        return []                       # |R(i y)| - 1 has one sign on the whole axis


@pytest.fixture
def theta():
    """theta = 1 (IMEX Euler), 1/2 (neutral on the imaginary axis), 1/4 (unstable there)."""
    schemes = {t: register(ThetaScheme(f"theta{t}", t)) for t in (1.0, 0.5, 0.25)}
    yield schemes
    for scheme in schemes.values():
        del SCHEMES[scheme.name]


def test_a_new_family_registers_runs_restarts_and_has_its_band(theta):
    """Subclassing Scheme and Stepper is all it takes: dispatch, get_scheme, restart and the
    imaginary-axis band work for it without a change to the package."""
    problem = Manufactured(beta=4.0, kind="real")
    euler = Stepper(theta[1.0].name, problem, 0.01, 0.0, problem.exact(0.0))
    assert type(euler) is ThetaStepper and get_scheme(theta[1.0]) is theta[1.0]
    sbdf1 = Stepper("sbdf1", problem, 0.01, 0.0, problem.exact(0.0))   # the same scheme
    run(euler, 50), run(sbdf1, 50)
    assert np.allclose(euler.u, sbdf1.u, rtol=1e-12, atol=1e-15)
    dts = [1 / 20, 1 / 40, 1 / 80, 1 / 160]
    errors = [sup_error(theta[1.0].name, problem, dt) for dt in dts]   # |dt sigma| > 100
    assert abs(slope(dts, errors) - 1.0) < 0.2, errors
    state = euler.state_dict()
    assert list(state) == STATE_KEYS
    restored = Stepper.from_state(theta[1.0].name, problem, state)
    run(euler, 5), run(restored, 5)
    assert type(restored) is ThetaStepper and np.array_equal(euler.u, restored.u)
    assert imaginary_axis_unstable_band(theta[1.0].name) is None
    assert imaginary_axis_unstable_band(theta[0.5].name) is None
    assert imaginary_axis_unstable_band(theta[0.25].name) == (0.0, math.inf)


def test_the_shared_modules_name_no_family():
    """base, stepper and stability never branch on a family: they name none of its classes."""
    families = {"IMEXScheme", "RungeKuttaScheme", "MultistepStepper", "RungeKuttaStepper"}
    for module in (base, stepper, stability):
        tree = ast.parse(inspect.getsource(module))
        names = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
        names |= {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
        names |= {a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                  for a in node.names}
        assert not names & families, module.__name__


# --- imports: numpy only (ParaView's Python has numpy 1.24) --------------------------------------
#: run in a fresh interpreter: what importing the package adds beyond numpy, and every scheme on
#: a small nonlinear problem (40 steps; a restart after 20 continued bitwise?)
FRESH = """
import json, sys
import numpy as np
before = set(sys.modules)
from filvtk.timesteppers import SCHEMES, Stepper
new = set(sys.modules) - before
foreign = {m.split(".")[0] for m in new} - set(sys.stdlib_module_names) - {"numpy", "filvtk"}

class Problem:
    k = np.arange(1.0, 7.0)

    def explicit(self, t, u):
        return np.concatenate([[-0.5 * u[0] ** 2], 0.5j * np.abs(u[1:]) ** 2 * u[1:]])

    def symbol(self, t, u):
        return np.concatenate([[0.0], -self.k ** 2 / u[0].real ** 2]).astype(complex)

out = {"numpy": np.__version__, "foreign": sorted(foreign),
       "filvtk": sorted(m for m in new if m.startswith("filvtk")), "u": {}, "bitwise": {}}
for name in sorted(SCHEMES):
    u0 = np.concatenate([[1.0], 0.5 * np.exp(-np.arange(1.0, 7.0))]) * (1 + 0.3j)
    st = Stepper(name, Problem(), 0.01, 0.0, u0)
    for _ in range(20):
        st.step()
    other = Stepper.from_state(name, Problem(), st.state_dict())
    for _ in range(20):
        st.step(), other.step()
    out["u"][name] = [[z.real, z.imag] for z in st.u]
    out["bitwise"][name] = bool(np.array_equal(st.u, other.u))
print(json.dumps(out))
"""


def fresh_run(python: str, env: dict) -> dict:
    proc = subprocess.run([python, "-c", FRESH], env=env, capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def check_fresh(out: dict) -> None:
    assert out["foreign"] == []
    assert set(out["filvtk"]) <= {"filvtk", "filvtk.errors", "filvtk.jit",
                                  "filvtk.timesteppers"} | {
        f"filvtk.timesteppers.{m}" for m in ("base", "stepper", "stability", "startup",
                                            "multistep", "runge_kutta", "control",
                                            "variable_step", "fused")}
    assert sorted(out["u"]) == ALL and all(out["bitwise"].values())


def test_the_package_imports_only_numpy_in_a_fresh_interpreter():
    out = fresh_run(sys.executable, dict(os.environ, PYTHONPATH=str(ROOT)))
    check_fresh(out)


@pytest.mark.integration
def test_every_scheme_runs_and_restarts_bitwise_in_paraviews_python():
    """pvpython (numpy 1.24, not this venv): the same imports, the same results to 1e-12."""
    need("paraview")
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p and not p.startswith(sys.prefix))
    pv = fresh_run(shutil.which("pvpython"), dict(env, PYTHONPATH=str(ROOT)))
    check_fresh(pv)
    here = fresh_run(sys.executable, dict(os.environ, PYTHONPATH=str(ROOT)))
    for name in ALL:
        a, b = np.array(pv["u"][name]), np.array(here["u"][name])
        assert np.allclose(a, b, rtol=1e-12, atol=1e-14), (name, pv["numpy"])
