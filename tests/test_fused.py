"""The fused compiled step (filvtk.timesteppers.fused), the compiled vortex geometry
(filvtk._many_frames) and closest pair (filvtk.models._closest) against the numpy code they
replace; the numpy code where numba is switched off."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import short_run

from filvtk import jit
from filvtk.spectral import planned

ROOT = Path(__file__).resolve().parents[1]
needs_numba = pytest.mark.skipif(not jit.enabled(), reason="numba not installed or switched off")


def _simulation(example: str, steps: int, **overrides):
    from filvtk import load_scene
    from filvtk.simulation import Simulation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(load_scene(ROOT / "examples" / f"{example}.toml",
                                    overrides={"grid.points": 128, **overrides}), progress=False)
    sim.advance(steps)
    return sim


@pytest.mark.parametrize("example", ["thesis_curve", "vortex_pair"])
def test_the_declared_covariant_symbol_is_the_models_symbol(example):
    """What a model declares in ``covariant_symbol`` (the fused step computes it inline) is
    what its ``symbol`` returns, at a state of a run."""
    sim = _simulation(example, 30)
    model, u = sim.model, sim.stepper.u
    sigma = model.symbol(0.0, u)
    declared = model.covariant_symbol.evaluate(u)
    assert np.abs(sigma).max() > 100.0                   # the stiff high modes are there
    assert np.abs(declared - sigma).max() <= 1e-14 * np.abs(sigma).max()


def test_the_lambda3_gauge_declares_no_covariant_symbol():
    """omega on the grid (lambda3 gauge) is not of the covariant form: the step stays numpy."""
    sim = _simulation("thesis_curve", 10, **{"time.gauge": "lambda3"})
    assert sim.model.covariant_symbol is None
    assert sim.stepper._fused is None


@needs_numba
@pytest.mark.parametrize("example", ["thesis_curve", "vortex_pair"])
def test_a_fused_step_is_the_numpy_step(example):
    """One compiled step (history combination, symbol, division in one loop) gives the numpy
    step's new level u and g = sigma u to rounding."""
    stepper = _simulation(example, 30).stepper
    state = stepper.state_dict()
    assert stepper._fused is not None
    stepper.step()
    s, q = stepper.scheme.steps, stepper.nsteps % stepper.scheme.steps
    new = stepper._hist[[q, 2 * s + q]].copy()            # u and g of the new level
    stepper.load_state(state)
    stepper._fused = None
    stepper.step()
    ref = stepper._hist[[q, 2 * s + q]]
    assert np.abs(new - ref).max() <= 1e-13 * np.abs(ref).max()
    assert not np.array_equal(new, ref)                   # another code: rounding differs


@needs_numba
@pytest.mark.parametrize("example, overrides", [
    ("clover", {"time.end": 0.5}), ("thesis_curve", {"time.gauge": "lambda3"})])
def test_a_general_compiled_step_is_the_numpy_step(example, overrides):
    """A problem without a covariant symbol (the rod; the curve in the lambda3 gauge) takes
    the compiled step of a general symbol (imex_rhs, symbol, imex_divide): its new level u
    and g = sigma u are the numpy step's to rounding."""
    stepper = _simulation(example, 30, **overrides).stepper
    assert stepper._fused is None and stepper._general is not None
    state = stepper.state_dict()
    stepper.step()
    s, q = stepper.scheme.steps, stepper.nsteps % stepper.scheme.steps
    new = stepper._hist[[q, 2 * s + q]].copy()
    stepper.load_state(state)
    stepper._general = stepper._solving = None
    stepper.step()
    ref = stepper._hist[[q, 2 * s + q]]
    assert np.abs(ref[1]).max() > 1.0                    # the stiff part is there
    assert np.abs(new - ref).max() <= 1e-13 * np.abs(ref).max()


@needs_numba
def test_the_rods_own_solve_is_the_general_compiled_step_bitwise():
    """One compiled rod takes the step's solve itself (``KirchhoffRod.solve_step``: symbol,
    division and the front of its evaluation in one compiled call, its rate written into the
    stepper's history): through 2400 steps, into self-contact, the state, the whole (u, f, g)
    history and the tension's warm start are bitwise those of the general compiled step
    (imex_rhs, symbol, imex_divide, explicit)."""
    own = _simulation("clover", 0, **{"time.end": 3.0})
    general = _simulation("clover", 0, **{"time.end": 3.0})
    assert own.stepper._solving is not None
    general.stepper._solving = None
    own.advance(2400)
    general.advance(2400)
    assert own.model.last_contributions[0].pairs > 0          # in contact
    assert np.array_equal(own.stepper._hist, general.stepper._hist)
    assert np.array_equal(own.stepper.u, general.stepper.u)
    for key, value in own.model.state_dict().items():
        assert np.array_equal(value, general.model.state_dict()[key], equal_nan=True), key


#: run in a new process with an empty numba cache: imex_solve (contraction on) divides complex
#: numbers first, then imex_divide is compiled and compared with Python's complex arithmetic
_DIVISION = """
import numpy as np
from filvtk.timesteppers.fused import IMEX_DIVIDE, IMEX_SOLVE

s, m = 2, 10                       # imex_solve's ODE components: complex / real (numba's)
IMEX_SOLVE.get()(np.ones(3 * s), np.ones((3 * s, m), complex), np.empty(m, complex), 0, s, 1.5,
                 -1e-3, 2, np.arange(4.0), np.array([-1.0 + 0j]), 0, 1, False)
divide = IMEX_DIVIDE.get()
rng = np.random.default_rng(7)
special = np.array([0.0, -0.0, np.inf, -np.inf, 1e-310, -1e-310, 1e300, -1e300, 1.0])
n, a0, dtc = 400, 11.0 / 6.0, -1.25e-3
for complex_symbol in (False, True):
    rhs = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    rhs.real[:40], rhs.imag[40:80] = rng.choice(special, 40), rng.choice(special, 40)
    sr = rng.standard_normal(n) * 10.0 ** rng.integers(-6, 9, n)
    sr[80:100] = rng.choice(special, 20)
    si = rng.standard_normal(n) if complex_symbol else np.where(rng.random(n) < 0.5, 0.0, -0.0)
    sigma = sr + 1j * si
    u, g = np.empty(n, complex), np.empty(n, complex)
    divide(rhs, sigma, a0, dtc, u, g)
    for j in range(n):
        try:
            v = complex(rhs[j]) / (complex(sigma[j]) * dtc + a0)
        except ZeroDivisionError:
            continue
        for got, want in ((u[j], v), (g[j], complex(sigma[j]) * v)):
            for a, b in ((got.real, want.real), (got.imag, want.imag)):
                assert (np.isnan(a) and np.isnan(b)) or \\
                    np.float64(a).tobytes() == np.float64(b).tobytes(), (j, got, want)
print("same bits")
"""


@needs_numba
def test_the_compiled_division_is_pythons_complex_division_bitwise(tmp_path):
    """imex_divide gives the bits of Python's complex arithmetic (CPython's, which numba's
    follows) for u = rhs / (sigma m + a0) and g = sigma u, for real symbols (its short path)
    and complex ones, with signed zeros, infinities, huge and tiny entries among them; also
    compiled where imex_solve, whose flags allow contraction, divided complex numbers first
    (numba's own complex quotient is compiled once per process with the flags of the first
    kernel that needs it: with it, a contracted multiply-add moved the last bit)."""
    proc = subprocess.run([sys.executable, "-c", _DIVISION], capture_output=True, text=True,
                          env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)), timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip() == "same bits", proc.stderr


def test_several_rods_and_numpy_rods_take_the_general_step(monkeypatch):
    """Only one compiled rod solves the step itself: two rods, or the numpy code, leave it
    to the stepper."""
    two = _simulation("linked_rings", 2)
    assert two.model.nf == 2 and not two.model.solves_steps and two.stepper._solving is None
    monkeypatch.setattr(jit, "_ENABLED", False)
    sim = _simulation("clover", 2)
    assert sim.stepper._solving is None and not sim.model.solves_steps


def test_without_numba_the_step_and_the_vortex_geometry_are_numpy(monkeypatch):
    """FILVTK_JIT=numpy (or numba missing): no fused step, no compiled vortex geometry."""
    monkeypatch.setattr(jit, "_ENABLED", False)
    sim = _simulation("vortex_pair", 2)
    assert sim.stepper._fused is None and sim.stepper._general is None
    assert sim.model._frames_work is None and sim.model._fast is None


def test_the_vortex_pair_numpy_fallback_agrees_with_numba():
    """A short vortex-pair run: FILVTK_JIT=numpy (the numpy code) and, with numba, the compiled
    one give the same state to rounding."""
    overrides = {"time.end": 0.05, "grid.points": 128}
    plain = short_run("vortex_pair.toml", overrides, dict(os.environ, FILVTK_JIT="numpy"))
    assert plain["jit"] == "numpy" and not plain["numba"]
    if jit.enabled():
        compiled = short_run("vortex_pair.toml", overrides, dict(os.environ, FILVTK_JIT="numba"))
        a, b = np.array(plain["u"]), np.array(compiled["u"])
        assert np.abs(a - b).max() < 1e-10 * np.abs(a).max()


@needs_numba
def test_closest_points_by_blocks_are_the_kd_trees(monkeypatch):
    """The pruned block search finds the k-d tree's pair and distance exactly, on random
    clouds (of sizes that are not multiples of the blocks) with and without images."""
    from filvtk.models import vortex

    rng = np.random.default_rng(7)
    for trial in range(60):
        xa = rng.normal(size=(int(rng.integers(3, 300)), 3))
        xb = rng.normal(size=(int(rng.integers(3, 300)), 3)) + rng.normal(size=3)
        shifts = ([np.zeros(3)] if trial % 2 else
                  [np.array([0, 0, -2.5]), np.zeros(3), np.array([0, 0, 2.5])])
        blocks = vortex._nearest(xa, xb, shifts)
        with monkeypatch.context() as m:
            m.setattr(jit, "_ENABLED", False)
            tree = vortex._nearest(xa, xb, shifts)
        assert blocks == tree


@needs_numba
def test_closest_pair_of_the_vortex_pair_is_the_kd_trees(monkeypatch):
    sim = _simulation("vortex_pair", 40, **{"grid.points": 1024})
    X = list(sim.model.kinematics(sim.stepper.u).X)
    blocks = sim.model._closest_pair(X)
    monkeypatch.setattr(jit, "_ENABLED", False)
    tree = sim.model._closest_pair(X)
    assert blocks[:5] == tree[:5] and np.array_equal(blocks[5], tree[5])
    assert 0.5 < blocks[0] < 1.0                           # the pair's separation, from 0.96


@needs_numba
@pytest.mark.parametrize("n, amplitude", [(512, 5.0), (16, 40.0)])
def test_reconstruct_many_with_large_cell_angles_matches_reconstruct(monkeypatch, n, amplitude):
    """The compiled frames take cos and sin of the half-angle by series below t = 1/2 and by
    trigonometry above (coarse grid, large curvature: cells turn by more than 1/2)."""
    from filvtk import curve

    rng = np.random.default_rng(n)
    k = np.fft.fftfreq(n, 1.0 / n)
    psi = np.stack([np.fft.ifft(np.fft.fft(rng.normal(size=n) + 1j * rng.normal(size=n))
                                * np.exp(-np.abs(k) / 4)) * amplitude for _ in range(2)])
    args = (np.array([7.0, 6.5]), psi, np.array([0.3, -0.2]),
            np.stack([np.eye(3), np.eye(3)[[1, 2, 0]]]), np.array([[0.1, 0.2, 0.3], [1, 0, 0]]))
    shifts = [None, np.array([0.0, 0.0, 2 * np.pi])]
    angle = np.abs(psi).max() * 7.0 / n                    # ~ the largest cell rotation
    assert (angle > 0.6) == (n == 16)
    for order in (4, 6):
        X, frames = curve.reconstruct_many(*args, shifts, order)
        with monkeypatch.context() as m:
            m.setattr(jit, "_ENABLED", False)
            X0, frames0 = curve.reconstruct_many(*args, shifts, order)
        assert np.abs(X - X0).max() < 1e-12 * max(1.0, np.abs(X0).max())
        assert np.abs(frames - frames0).max() < 1e-12


@pytest.mark.parametrize("kind, shape", [("ifft", (3, 64)), ("irfft", (2, 33))])
def test_an_unscaled_inverse_transform_is_n_times_the_inverse(kind, shape):
    """planned(..., scaled=False): the inverse transform without its 1/n."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=shape) + 1j * rng.normal(size=shape)
    n = 64
    run, source = planned(kind, shape, n, private=True, scaled=False)
    source[...] = x
    ref = np.fft.ifft(x, axis=-1) if kind == "ifft" else np.fft.irfft(x, n=n, axis=-1)
    assert np.allclose(run(), n * ref, rtol=0, atol=1e-12 * n * np.abs(ref).max())
