"""The rod's compiled kernels (filvtk.models._rod_kernels, the tension CG, the contact pairs,
the frames' prefix product) against the numpy code they replace, and the rod's numpy fallback
without numba."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import short_run

from filvtk import jit

ROOT = Path(__file__).resolve().parents[1]
needs_numba = pytest.mark.skipif(not jit.enabled(), reason="numba not installed or switched off")


@pytest.fixture(scope="module")
def clover():
    """The clover at N = 128 in self-contact (t = 3)."""
    from filvtk import load_scene
    from filvtk.simulation import Simulation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(load_scene(ROOT / "examples" / "clover.toml",
                                    overrides={"grid.points": 128, "time.end": 3.0}),
                         progress=False)
    sim.advance(sim.total_steps)
    return sim


def _numpy(monkeypatch, rod):
    monkeypatch.setattr(rod, "_fast", None)
    monkeypatch.setattr(rod.tension, "_fast", None)
    monkeypatch.setattr(jit, "_ENABLED", False)


@needs_numba
def test_compiled_rod_rates_match_numpy_in_contact(clover, monkeypatch):
    """Rate, symbol and contact force of the compiled rod equal the numpy code's to rounding
    (the rate's stiff modes carry k^3 times the rounding: 1e-10 relative)."""
    model = clover.model
    rod, u, t = model.rods[0], clover.stepper.u, clover.time
    tension = rod.tension.state_dict()
    f, sigma = model.explicit(t, u).copy(), model.symbol(t, u).copy()
    contact = model.last_contributions[0]
    assert contact.pairs > 0                       # the force path is exercised
    rod.tension.load_state(tension)
    _numpy(monkeypatch, rod)
    rod._sigma_wbar = None
    f0, sigma0 = model.explicit(t, u), model.symbol(t, u)
    contact0 = model.last_contributions[0]
    assert np.abs(f - f0).max() < 1e-10 * np.abs(f0).max()
    assert np.abs(sigma - sigma0).max() <= 1e-14 * np.abs(sigma0).max()
    assert contact.pairs == contact0.pairs
    assert np.abs(contact.force - contact0.force).max() < 1e-12 * np.abs(contact0.force).max()
    assert contact.energy == pytest.approx(contact0.energy, rel=1e-12)


@needs_numba
def test_one_compiled_rods_fields_are_its_last_evaluation(clover):
    """The fields of a frame after explicit() of the same state (read from the compiled rod's
    buffers: two compiled calls around the effects) are those of a fresh evaluation of that
    state, and those of another state are that state's."""
    model = clover.model
    u, t = clover.stepper.u.copy(), clover.time
    model.explicit(t, u)
    assert model._last[2] is None                     # the fields are in the rod's buffers
    fils, _, diag = model.fields(t, u)
    model._last = (None, None, None)                  # force a fresh evaluation
    fresh, _, diag0 = model.fields(t, u)
    for name in ("curvature", "kappa1", "twist", "velocity", "contact_force", "X"):
        a, b = fils[0][name], fresh[0][name]
        assert np.abs(a - b).max() <= 1e-12 * max(np.abs(b).max(), 1.0), name
    for name in ("elastic_energy", "dissipation", "total_twist", "max_tension"):
        assert diag[name] == pytest.approx(diag0[name], rel=1e-12, abs=1e-14), name
    v = u.copy()
    v[1] += 1e-3                                      # another state: its own fields
    model.explicit(t, v)
    other, _, _ = model.fields(t, v)
    assert np.abs(other[0]["curvature"] - fresh[0]["curvature"]).max() > 1e-6


@needs_numba
def test_compiled_tension_solves_the_tension_problem(monkeypatch):
    """(d_ss - V) Lambda = rhs is solved to the CG tolerance, as by the numpy iteration."""
    from filvtk.models.tension import TensionSolver
    from filvtk.spectral import Grid

    n, length = 128, 2 * np.pi
    a = Grid(n).alpha
    v = 1.0 + 0.5 * np.cos(3 * a) ** 2
    rhs = np.sin(2 * a) + 0.3 * np.cos(5 * a)
    solver = TensionSolver(Grid(n), length)
    lam, lam_s = solver.solve(v, rhs.copy())
    assert solver.iterations > 1
    ks = np.fft.fftfreq(n, 1.0 / n)
    lam_ss = np.fft.ifft(-(ks**2) * np.fft.fft(lam)).real
    assert np.abs(lam_ss - v * lam - rhs).max() < 1e-6 * np.abs(rhs).max()
    reference = TensionSolver(Grid(n), length)
    monkeypatch.setattr(reference, "_fast", None)
    lam0, lam_s0 = reference.solve(v, rhs.copy())
    assert reference.iterations == solver.iterations
    assert np.abs(lam - lam0).max() < 1e-12 * np.abs(lam0).max()
    assert np.abs(lam_s - lam_s0).max() < 1e-12 * np.abs(lam_s0).max()


@needs_numba
def test_compiled_tension_extrapolates_and_stores_its_history_as_numpy(monkeypatch):
    """A sequence of solves in time (the warm start extrapolates the last three solutions,
    a repeated time replaces the newest one): the compiled solve's iterations, solutions and
    history are the numpy solver's (to rounding)."""
    from filvtk.models.tension import TensionSolver
    from filvtk.spectral import Grid

    n = 128
    a = Grid(n).alpha
    compiled, reference = TensionSolver(Grid(n), 5.0), TensionSolver(Grid(n), 5.0)
    monkeypatch.setattr(reference, "_fast", None)
    iterations = []
    for t in (0.1, 0.2, 0.3, 0.4, 0.4, 0.5, None, 0.7):
        s = 0.0 if t is None else t
        v = 1.0 + 0.5 * np.cos(3 * a + s) ** 2
        rhs = np.sin(2 * a - s) + 0.3 * np.cos(5 * a)
        out = [solver.solve(v, rhs.copy(), t, store=True) for solver in (compiled, reference)]
        for (x, x_s), (x0, x_s0) in [out]:
            assert np.abs(x - x0).max() < 1e-12 * np.abs(x0).max()
            assert np.abs(x_s - x_s0).max() < 1e-12 * np.abs(x_s0).max()
        assert compiled.iterations == reference.iterations
        iterations.append(compiled.iterations)
        assert np.abs(compiled.history - reference.history).max() < 1e-12
        np.testing.assert_array_equal(compiled.times, reference.times)
    assert min(iterations[3:6]) < max(iterations[:2])     # the extrapolated guess is better


@needs_numba
def test_compiled_frames_and_points_match_numpy():
    from filvtk import curve

    n = 256
    rng = np.random.default_rng(4)
    k = np.fft.fftfreq(n, 1.0 / n)
    psi = np.fft.ifft(np.fft.fft(rng.normal(size=n) + 1j * rng.normal(size=n))
                      * np.exp(-np.abs(k) / 6)) * 5
    args = (6.5, psi, 0.7, np.eye(3)[[2, 0, 1]], np.array([0.1, -0.2, 0.3]))
    X, frames = curve.frames_and_points(*args, compiled=True)
    X0, frames0 = curve.frames_and_points(*args)
    assert np.abs(X - X0).max() < 1e-12 and np.abs(frames - frames0).max() < 1e-12


def _clover_run(env: dict) -> dict:
    return short_run("clover.toml", {"time.end": 0.1, "grid.points": 128}, env)


def test_rod_numpy_fallback_runs_without_numba_and_agrees():
    """FILVTK_JIT=numpy runs the rod without importing numba, to the compiled run's state."""
    plain = _clover_run(dict(os.environ, FILVTK_JIT="numpy"))
    assert plain["jit"] == "numpy" and not plain["numba"]
    if jit.enabled():
        compiled = _clover_run(dict(os.environ, FILVTK_JIT="numba"))
        a, b = np.array(plain["u"]), np.array(compiled["u"])
        assert np.abs(a - b).max() < 1e-10 * np.abs(a).max()
