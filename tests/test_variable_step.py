"""The variable-step IMEX BDF family (vsbdf1..4) and its error control: coefficients, zero
stability, observed orders on prescribed step sequences, the controller on problems with a
known solution, restarts.  The simulation-level behaviour (frames, checkpoints, the scene keys,
exit 3) is in tests/test_adaptive.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_timesteppers import Linear, Manufactured, run, slope

from filvtk.errors import UnstableRun
from filvtk.timesteppers import SCHEMES, Stepper, VariableStepScheme, variable_step_of
from filvtk.timesteppers import variable_step as variable_step
from filvtk.timesteppers.control import ErrorNorm, PIController
from filvtk.timesteppers.variable_step import sbdf_weights

VARIABLE = [name for name, s in SCHEMES.items() if isinstance(s, VariableStepScheme)]
RNG = np.random.default_rng(7)


def levels(steps):
    """tau_j = (t_(n+1-j) - t_(n+1)) / h for the steps h_n (newest first), in units of h_n."""
    return [0.0] + list(-np.cumsum(steps) / steps[0])


# --- coefficients ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", VARIABLE)
def test_the_coefficients_reduce_to_the_fixed_step_ones_at_constant_steps(name):
    scheme = SCHEMES[name]
    fixed = SCHEMES[scheme.generalizes]
    assert variable_step_of(fixed.name) is scheme and fixed.order == scheme.order
    alpha, beta, w, v, p = sbdf_weights(levels([1.0] * (scheme.order + 1)), scheme.order)
    assert np.allclose(alpha, fixed.a, rtol=0, atol=1e-15)
    assert np.allclose([0.0, *beta], fixed.b, rtol=0, atol=1e-15)
    assert all(c == (1.0 if j == 0 else 0.0) for j, c in enumerate(fixed.c))   # c0 = 1: g^(n+1)
    assert p == math.factorial(scheme.order)
    assert scheme.constant_step_coefficients() == (tuple(alpha), (0.0, *beta))
    assert "Wang & Ruuth" in scheme.reference


def test_vsbdf2_is_wang_and_ruuths_formula():
    """(1 + 2w)/(1 + w) u^(n+1) - (1 + w) u^n + w^2/(1 + w) u^(n-1)
    = h [(1 + w) f^n - w f^(n-1)]."""
    for w in RNG.uniform(0.2, 2.0, 20):
        alpha, beta, _, _, _ = sbdf_weights(levels([1.0, 1.0 / w]), 2)
        assert np.allclose(alpha, [(1 + 2 * w) / (1 + w), -(1 + w), w * w / (1 + w)], atol=1e-14)
        assert np.allclose(beta, [1 + w, -w], atol=1e-14)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_the_weights_are_exact_for_polynomials_on_random_grids(k):
    """BDF: sum alpha_j p(tau_j) = p'(0) for degree <= k; extrapolation exact for degree < k;
    the divided differences of the estimate give the leading coefficient of degree k + 1 and
    k."""
    for _ in range(10):
        tau = levels(RNG.uniform(0.3, 1.0, k + 1))
        alpha, beta, w, v, p = sbdf_weights(tau, k)
        t = np.array(tau)
        for q in range(k + 1):
            assert abs(alpha @ t[:k + 1] ** q - (q == 1)) < 1e-10, q
        for q in range(k):
            assert abs(beta @ t[1:k + 1] ** q - (q == 0)) < 1e-10, q
        assert abs(np.dot(w, t ** (k + 1)) - 1.0) < 1e-9 and abs(np.dot(w, t ** k)) < 1e-9
        assert abs(np.dot(v, t[1:] ** k) - 1.0) < 1e-9
        assert p == pytest.approx(np.prod(-t[1:k + 1]))


# --- zero stability ------------------------------------------------------------------------------
def parasitic_root(k: int, ratio: float) -> float:
    """Largest parasitic root of the variable-step BDF-k recursion at a constant step ratio."""
    alpha, _, _, _, _ = sbdf_weights(levels([ratio ** -i for i in range(k)]), k)
    roots = np.roots(alpha)
    return float(np.max(np.abs(np.delete(roots, np.argmin(np.abs(roots - 1.0))))))


@pytest.mark.parametrize("k, limit", [(2, 1 + math.sqrt(2)), (3, (1 + math.sqrt(5)) / 2),
                                      (4, 1.2807)])
def test_constant_ratio_zero_stability_limits_and_the_ratio_the_controller_allows(k, limit):
    """The parasitic root crosses the unit circle at the documented ratio; max_ratio is below
    it, and the homogeneous recursion stays bounded for any sequence of ratios up to it."""
    assert parasitic_root(k, 0.999 * limit) < 1.0 < parasitic_root(k, 1.001 * limit)
    scheme = variable_step_of(f"sbdf{k}")
    assert scheme.max_ratio < limit
    worst = 0.0
    for trial in range(40):
        ratios = RNG.choice([0.2, 0.5, scheme.max_ratio], 7) if trial % 2 else \
            RNG.uniform(0.2, scheme.max_ratio, 7)
        hs, u = [1.0] * k, list(RNG.standard_normal(k))
        for i in range(600):
            hs = [1.0] + [h / (hs[0] * ratios[i % 7]) for h in hs[:-1]]     # scale-free
            alpha, _, _, _, _ = sbdf_weights(levels(hs), k)
            u = [-np.dot(alpha[1:], u) / alpha[0]] + u[:-1]
            worst = max(worst, abs(u[0]))
    assert worst < 20.0
    hs, u = [1.0] * k, list(RNG.standard_normal(k))
    for _ in range(300):                                   # 10 % above the limit: grows
        hs = [1.0] + [h / (1.1 * limit) for h in hs[:-1]]
        alpha, _, _, _, _ = sbdf_weights(levels(hs), k)
        u = [-np.dot(alpha[1:], u) / alpha[0]] + u[:-1]
    assert abs(u[0]) > 1e6


# --- orders on prescribed step sequences ---------------------------------------------------------
RATIO = {1: 2.0, 2: 2.0, 3: 1.4, 4: 1.15}


@pytest.mark.parametrize("name", VARIABLE)
def test_observed_order_with_alternating_step_ratios_is_the_design_order(name):
    """Steps H, c H, H, c H, ... (ratios c and 1/c alternating) to t = 1 on the stiff
    manufactured problem (|h sigma| up to ~200): the error at t = 1 falls like H^k."""
    scheme = SCHEMES[name]
    k, c = scheme.order, RATIO[scheme.order]
    problem = Manufactured(beta=4.0, kind="real")
    errors, hs = [], []
    for pairs in (10, 20, 40, 80):
        H = 1.0 / (pairs * (1.0 + c))
        st = Stepper(name, problem, H, 0.0, problem.exact(0.0))
        for i in range(2 * pairs):
            st.step(H if i % 2 == 0 else c * H)
        assert st.t == pytest.approx(1.0, abs=1e-12)
        errors.append(np.max(np.abs(st.u - problem.exact(st.t))))
        hs.append(H)
    assert abs(slope(hs, errors) - k) < 0.25, errors


@pytest.mark.parametrize("name", VARIABLE)
def test_at_constant_steps_it_is_the_fixed_step_scheme(name):
    problem = Manufactured(beta=4.0, kind="real")
    fixed = run(Stepper(SCHEMES[name].generalizes, problem, 0.02, 0.0, problem.exact(0.0)), 60)
    variable = run(Stepper(name, problem, 0.02, 0.0, problem.exact(0.0)), 60)
    assert np.max(np.abs(fixed.u - variable.u)) < 1e-12
    assert variable.t == pytest.approx(fixed.t, abs=1e-13)


# --- the controller ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["vsbdf2", "vsbdf3", "vsbdf4"])
def test_the_error_follows_the_tolerance_and_the_steps_follow_the_order(name):
    """Manufactured stiff problem to t = 2: the global error stays below tolerance x time, falls
    in proportion to the tolerance, and the steps grow by 100^(1/k) per factor 100."""
    problem = Manufactured(beta=4.0, kind="real")
    k = SCHEMES[name].order
    out = {}
    for tol in (1e-4, 1e-6):
        st = Stepper(name, problem, 1e-4, 0.0, problem.exact(0.0), tolerance=tol)
        st.t_stop = 2.0
        while st.t < 2.0:
            st.step()
        assert st.t == 2.0                                  # landed exactly
        out[tol] = (np.max(np.abs(st.u - problem.exact(2.0))), st.nsteps)
        assert out[tol][0] < 2.0 * tol
    assert 20.0 < out[1e-4][0] / out[1e-6][0] < 1000.0
    assert out[1e-6][1] / out[1e-4][1] == pytest.approx(100.0 ** (1.0 / k), rel=0.35)


class Kink(Linear):
    """u' = -u + c max(t - 0.5, 0): the explicit forcing has a kink at t = 0.5."""

    c = 40.0

    def explicit(self, t, u):
        return np.full_like(u, self.c * max(t - 0.5, 0.0))

    def exact(self, t):
        s = max(t - 0.5, 0.0)
        return math.exp(-t) + self.c * (s - 1.0 + math.exp(-s))


def test_steps_that_miss_the_tolerance_are_retried_and_the_tolerance_holds():
    """The kink makes the controller reject steps there; the solution after it stays within
    tolerance x time, and the explicit part was evaluated only at accepted levels and at the
    retried ones (one evaluation per try)."""
    problem = Kink(-np.ones(3))
    calls = []
    explicit = problem.explicit
    problem.explicit = lambda t, u: calls.append(t) or explicit(t, u)
    tol = 1e-5
    st = Stepper("vsbdf2", problem, 1e-4, 0.0, np.ones(3), tolerance=tol)
    st.t_stop = 1.0
    before = len(calls)
    while st.t < 0.45:
        st.step()
    assert st.rejected == 0
    tries = st.nsteps + st.rejected
    while st.t < 1.0:
        st.step()
    assert st.rejected > 0 and st.t == 1.0
    assert len(calls) - before - (st.nsteps + st.rejected - tries) >= 0
    assert abs(st.u[0] - problem.exact(1.0)) < tol
    kink = [t for t in calls if 0.49 < t < 0.52]
    assert len(kink) > 3                                    # small steps around the kink


def test_an_unmeetable_tolerance_names_the_time_and_the_block():
    """A jump in the explicit part that no step above dt_min resolves."""
    class Jump(Linear):
        layout = type("L", (), {"slices": {"x": slice(0, 2), "y": slice(2, 4)}})()

        def explicit(self, t, u):
            out = np.zeros_like(u)
            out[2:] = 0.0 if t < 0.3 else 1e3
            return out
    st = Stepper("vsbdf2", Jump(np.zeros(4)), 1e-3, 0.0, np.ones(4), tolerance=1e-6,
                 dt_min=1e-6)
    st.t_stop = 1.0
    with pytest.raises(UnstableRun) as err:
        while st.t < 1.0:
            st.step()
    assert err.value.quantity == "time.tolerance not met (y)"
    assert 0.29 < err.value.time < 0.31 and "dt_min" in err.value.detail


@pytest.mark.parametrize("stop", [3, 40])
def test_restart_of_a_controlled_run_is_bitwise_identical(stop):
    problem = Manufactured(beta=4.0, kind="real", modes=8)
    ref = Stepper("vsbdf3", problem, 1e-3, 0.0, problem.exact(0.0), tolerance=1e-7)
    ref.t_stop = 1.0
    run(ref, stop)
    state = {k: np.array(v) if isinstance(v, np.ndarray) else v
             for k, v in ref.state_dict().items()}
    assert len(state["times"]) == 4 and state["tolerance"] == 1e-7
    again = Stepper.from_state("vsbdf3", problem, state)
    again.t_stop = 1.0
    for _ in range(30):
        ref.step(), again.step()
        assert np.array_equal(ref.u, again.u) and ref.t == again.t and ref.dt == again.dt


def test_error_norm_is_per_block_and_relative_to_the_block_or_one():
    norm = ErrorNorm(5, {"a": slice(0, 3), "b": slice(3, 5)})
    u = np.array([100.0, 100.0, 100.0, 0.01, 0.01], complex)
    err = np.array([1.0, 1.0, 1.0, 0.1, 0.1], complex)
    scale2 = np.maximum(norm.mean_squares(u), 1.0)
    value, worst = norm(err, scale2)
    assert norm.names == ["a", "b"] and worst == 1 and value == pytest.approx(0.1)
    assert ErrorNorm(5, {"a": slice(0, 2)}).names == ["u"]          # not a cover: one block


def test_pi_controller_limits():
    pi = PIController(order=2, max_ratio=2.0)
    assert pi.accepted(1e-12, 1.0, False) == 2.0                    # growth limited
    assert pi.accepted(1e-12, 1.0, True) == 1.0                     # not right after a reject
    assert pi.accepted(1.0, 1e-12, False) == 0.2                    # at least min_ratio
    assert pi.rejected(1e9) == 0.2 and pi.rejected(1.5) < 0.9
    assert pi.accepted(0.5, 0.5, False) == pytest.approx(0.9 * 0.5 ** -0.15)


def test_an_abrupt_change_drops_the_order_without_a_start_up_and_resumes_bitwise():
    """A strong kink (c = 4000) after large steps: the step that meets it misses by far, the
    retry is of order 1 on the kept history (no Radau start-up: one evaluation of the explicit
    part per try, accepted or rejected), the order climbs back to 3 and the solution keeps the
    tolerance; a restart state taken while the order climbs resumes bitwise."""
    problem = Kink(-np.ones(3))
    problem.c = 4000.0
    calls = []
    explicit = problem.explicit
    problem.explicit = lambda t, u: calls.append(t) or explicit(t, u)
    tol = 1e-4
    st = Stepper("vsbdf3", problem, 1e-3, 0.0, np.ones(3), tolerance=tol)
    st.t_stop = 1.0
    while st.t < 0.4:                                  # smooth: no step misses by far
        st.step()
    assert st.restarts == 0 and st._order == 3
    before, tries = len(calls), st.nsteps + st.rejected
    copy, orders = None, []
    while st.t < 1.0:
        st.step()
        orders.append(st._order)
        if copy is None and st._order < 3:                          # the order climbs
            copy = Stepper.from_state("vsbdf3", problem, st.state_dict())
            copy.t_stop = 1.0
            for _ in range(5):
                st.step(), copy.step()
                assert np.array_equal(st.u, copy.u) and st.t == copy.t and st.dt == copy.dt
    assert st.restarts > 0 and copy is not None and st.t == 1.0
    assert 2 in orders and orders[-1] == 3
    assert len(calls) - before == (st.nsteps + st.rejected - tries) + 5    # + copy's 5 steps
    assert abs(st.u[0] - problem.exact(1.0)) < tol * abs(problem.exact(1.0))


def test_order_1_retries_that_reach_dt_min_restart_the_scheme_with_radau_steps():
    """The last resort: at a tight tolerance the order-1 retries at the kink reach dt_min; the
    scheme then restarts from the current level with Radau IIA steps of the step that met the
    kink (checked as the first start-up's), and the run keeps the tolerance after it."""
    problem = Kink(-np.ones(3))
    problem.c = 4000.0
    tol = 1e-6
    st = Stepper("vsbdf3", problem, 1e-3, 0.0, np.ones(3), tolerance=tol, dt_min=1e-5)
    st.t_stop = 1.0
    while st.t < 1.0:
        st.step()
    assert st.startups == 1 and st.restarts > 0 and st.t == 1.0
    assert abs(st.u[0] - problem.exact(1.0)) < tol * abs(problem.exact(1.0))


class Relax(Linear):
    """u' = -lam (u - cos t) - u with the relaxation explicit: smooth, and beyond a step of
    about 1/lam limited by the stability of the explicit part, not by accuracy."""

    lam = 200.0

    def explicit(self, t, u):
        return -self.lam * (u - math.cos(t))

    def exact(self, t):
        s = self.lam + 1.0
        a, b = self.lam * s / (s * s + 1.0), self.lam / (s * s + 1.0)
        return a * math.cos(t) + b * math.sin(t) + (1.0 - a) * math.exp(-s * t)


def test_where_the_explicit_part_limits_the_step_the_order_selection_takes_order_2(
        monkeypatch):
    """SBDF2's real stability interval (hλ > -1.34) is longer than SBDF3's (-0.96): where the
    steps are stability-limited the estimates favour order 2, and the run takes fewer steps
    than order 3 alone (selection off), within the tolerance."""
    tol, runs = 1e-4, {}
    for gain in (variable_step.ORDER_GAIN, math.inf):
        monkeypatch.setattr(variable_step, "ORDER_GAIN", gain)
        problem = Relax(-np.ones(2))
        st = Stepper("vsbdf3", problem, 1e-4, 0.0, np.ones(2), tolerance=tol)
        st.t_stop, orders = 4.0, []
        while st.t < 4.0:
            st.step()
            orders.append(st._order)
        assert abs(st.u[0] - problem.exact(4.0)) < tol
        runs[gain] = st.nsteps, set(orders[len(orders) // 2:])
    (selected, late), (fixed_order, late3) = runs.values()
    assert late == {2} and late3 == {3}
    assert selected < 0.9 * fixed_order
