"""The compiled kernels (filvtk.jit, numba) against the numpy code they replace, and the
numpy fallback without numba (FILVTK_JIT=numpy, as where numba has no wheel)."""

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

ROOT = Path(__file__).resolve().parents[1]
needs_numba = pytest.mark.skipif(not jit.enabled(), reason="numba not installed or switched off")


@pytest.fixture
def numpy_code(monkeypatch):
    """Call ``numpy_code(fn, *args)`` to run fn with the kernels switched off."""
    def call(fn, *args):
        with monkeypatch.context() as m:
            m.setattr(jit, "_ENABLED", False)
            return fn(*args)
    return call


def _smooth_psi(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.fft.fftfreq(n, 1.0 / n)
    return np.fft.ifft(np.fft.fft(rng.normal(size=n) + 1j * rng.normal(size=n))
                       * np.exp(-np.abs(k) / 6)) * 5


@needs_numba
def test_reconstruct_many_matches_reconstruct(numpy_code):
    from filvtk import curve

    n, shifts = 512, [np.array([0.0, 0.0, 2 * np.pi]), None]
    psi = np.stack([_smooth_psi(n, 1), _smooth_psi(n, 2)])
    args = (np.array([7.0, 6.5]), psi, np.array([0.3, -0.2]),
            np.stack([np.eye(3), np.eye(3)[[1, 2, 0]]]), np.array([[0.1, 0.2, 0.3], [1, 0, 0]]))
    for order in (4, 6):
        X, frames = curve.reconstruct_many(*args, shifts, order)
        X0, frames0 = numpy_code(curve.reconstruct_many, *args, shifts, order)
        assert np.abs(X - X0).max() < 1e-12 and np.abs(frames - frames0).max() < 1e-12
        # orthonormal frames by construction
        gram = np.einsum("fnij,fnkj->fnik", frames, frames)
        assert np.abs(gram - np.eye(3)).max() < 1e-12


@needs_numba
@pytest.mark.parametrize("periodic", [False, True])
def test_biot_savart_pair_sums_match_numpy(numpy_code, periodic):
    from filvtk.effects.biot_savart import BiotSavart

    n = 128
    a = 2 * np.pi * np.arange(n) / n
    if periodic:
        X = np.stack([np.stack([s * 0.5 + 0.3 * np.cos(a), 0.3 * np.sin(a), a], -1)
                      for s in (-1, 1)])
        bs = BiotSavart([1.0, -1.0], 0.05, n, [7.0, 7.0], shift=[0, 0, 2 * np.pi])
        lengths = [7.0, 7.0]
    else:
        X = np.stack([np.cos(a) + 0.1 * np.cos(3 * a), np.sin(a), 0.2 * np.sin(2 * a)], -1)[None]
        bs = BiotSavart([1.0], 0.01, n, [6.5])
        lengths = [6.5]
    T = np.gradient(X, axis=1)
    T /= np.linalg.norm(T, axis=-1, keepdims=True)
    kb = np.zeros_like(X)
    u = bs.induced_velocity(X, T, kb, lengths)
    u0 = numpy_code(bs.induced_velocity, X, T, kb, lengths)
    assert np.abs(u - u0).max() < 1e-11 * np.abs(u0).max()


@needs_numba
def test_kmd_field_matches_numpy(numpy_code):
    from filvtk.effects.kmd import KMDInteraction

    rng = np.random.default_rng(3)
    X = rng.normal(size=(3, 64, 3))
    kmd = KMDInteraction([1.0, -1.0, 0.5])
    v, v0 = kmd.velocity(X), numpy_code(kmd.velocity, X)
    assert np.abs(v - v0).max() < 1e-13 * np.abs(v0).max()


def _trefoil(n: int) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)]


@needs_numba
def test_writhe_and_separation_match_numpy(numpy_code):
    from filvtk import invariants

    X = _trefoil(200)
    wr, sep = invariants.writhe_and_separation(X, exclude=10)
    wr0 = numpy_code(invariants.writhe, X)
    sep0 = numpy_code(invariants.min_nonlocal_distance, X, 10)
    assert abs(wr - wr0) < 1e-12 and abs(invariants.writhe(X) - wr0) < 1e-12
    assert abs(wr - invariants.writhe_polygon(_trefoil(4000))) < 1e-4   # exact for polygons
    assert sep == sep0                              # the same closest pair, the same formula
    assert invariants.writhe_and_separation(X, exclude=100)[1] == np.inf


@needs_numba
@pytest.mark.parametrize("closed", [True, False])
def test_compiled_tube_rings_match_numpy(numpy_code, closed):
    from types import SimpleNamespace

    from filvtk.mesh import centerline_mesh, tube_mesh

    X = _trefoil(128)
    frame = SimpleNamespace(time=0.0, filaments=[{"X": X, "twist": X[:, 0]}], closed=[closed],
                            diagnostics={})
    center = centerline_mesh(frame)
    tube, tube0 = tube_mesh(center, frame, 0.1, 12), numpy_code(tube_mesh, center, frame, 0.1, 12)
    assert tube.points.shape == tube0.points.shape
    assert np.abs(tube.points - tube0.points).max() < 1e-12
    normals, normals0 = (m.point_data["TubeNormals"] for m in (tube, tube0))
    assert normals.dtype == np.float32 and np.abs(normals - normals0).max() < 1e-6
    assert np.array_equal(tube.point_data["twist"], tube0.point_data["twist"])


def _model(example: str, steps: int):
    from filvtk import load_scene
    from filvtk.simulation import Simulation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(load_scene(ROOT / "examples" / f"{example}.toml",
                                    overrides={"grid.points": 128}), progress=False)
    sim.advance(steps)
    return sim.model, sim.stepper.u


@needs_numba
@pytest.mark.parametrize("example, tol", [("thesis_curve", 1e-12), ("vortex_pair", 1e-9)])
def test_compiled_rates_match_numpy(monkeypatch, example, tol):
    """The compiled explicit rate and symbol equal the numpy code's (the vortex pair's high
    modes carry (scale k)^2 times the rounding of v_perp: 1e-9 relative)."""
    model, u = _model(example, 40)
    f, sigma = model.explicit(0.0, u), model.symbol(0.0, u).copy()
    monkeypatch.setattr(model, "_fast", None)
    f0, sigma0 = model.explicit(0.0, u), model.symbol(0.0, u)
    assert np.abs(f - f0).max() < tol * np.abs(f0).max()
    assert np.abs(sigma - sigma0).max() <= 1e-14 * np.abs(sigma0).max()


@pytest.mark.parametrize("example", ["thesis_curve", "vortex_pair", "clover"])
def test_a_copied_model_evaluates_as_the_model(example):
    """A deep copy of a model (the replica that ``filvtk validate`` and the first-step check
    step) has FFT plans of its own: its rates at a new state are the model's, bitwise."""
    import copy

    model, u = _model(example, 5)
    replica = copy.deepcopy(model)
    u2 = u * (1.0 + 1e-3)
    f_replica = replica.explicit(0.0, u2)
    f = model.explicit(0.0, u2)
    assert np.array_equal(f_replica, f)
    assert np.array_equal(replica.symbol(0.0, u2), model.symbol(0.0, u2))


def _short_run(env: dict, absent: bool = False) -> dict:
    """A short thesis_curve run in a subprocess (:func:`conftest.short_run`)."""
    return short_run("thesis_curve.toml", {"time.end": 0.05, "grid.points": 64}, env, absent)


def test_numpy_fallback_runs_without_numba_and_agrees():
    """FILVTK_JIT=numpy never imports numba and gives the compiled run's state to rounding."""
    env = dict(os.environ, FILVTK_JIT="numpy")
    plain = _short_run(env)
    assert plain["jit"] == "numpy" and not plain["numba"]
    if jit.enabled():
        compiled = _short_run(dict(os.environ, FILVTK_JIT="numba"))
        assert compiled["jit"] == "numba"
        a, b = np.array(plain["u"]), np.array(compiled["u"])
        assert np.abs(a - b).max() < 1e-10 * np.abs(a).max()


def test_without_numba_installed_the_numpy_code_runs_bitwise():
    """Where numba cannot be imported (FILVTK_JIT unset) the package runs the numpy code: the
    state is FILVTK_JIT=numpy's, bitwise."""
    env = {k: v for k, v in os.environ.items() if k != "FILVTK_JIT"}
    missing = _short_run(env, absent=True)
    assert missing["jit"] == "numpy" and not missing["numba"]
    assert missing["u"] == _short_run(dict(env, FILVTK_JIT="numpy"))["u"]


@pytest.mark.parametrize("value, absent, says", [
    ("fast", None, "allowed values are 'numba', 'numpy' or unset (numba when installed)"),
    ("numba", "numba", "numba is not installed: pip install 'filvtk[jit]', or unset it"),
    ("numba", "rocket_fft", "rocket-fft (numpy's FFT in numba) is not installed: pip install "
                            "'filvtk[jit]', or unset it"),
])
def test_a_bad_filvtk_jit_is_one_line_and_exit_2(value, absent, says):
    """FILVTK_JIT is read where the first model is built: a value it does not allow (or numba
    asked for where it or rocket-fft is missing) is exit 2 with one line naming the variable,
    no traceback."""
    code = ((f"import sys; sys.modules[{absent!r}] = None\n" if absent else "")
            + "import sys; from filvtk.cli import main; sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.run([sys.executable, "-c", code, "validate",
                           str(ROOT / "examples" / "thesis_curve.toml")],
                          env=dict(os.environ, FILVTK_JIT=value), capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"filvtk: error: FILVTK_JIT (environment) = {value!r}: {says}"]


@needs_numba
def test_a_run_that_compiles_the_kernels_says_so_once(tmp_path):
    """A run whose kernels numba compiles (an empty cache) says so in one line before its
    progress bar; a run that loads them from the cache, or shows no progress, says nothing."""
    def run(cache: str, *progress: str) -> list[str]:
        out = tmp_path / f"out{len(list(tmp_path.iterdir()))}"
        proc = subprocess.run(
            [sys.executable, "-m", "filvtk", "run", ROOT / "examples" / "thesis_curve.toml",
             "--out", out, "--set", "time.end=0.01", *progress], capture_output=True, text=True,
            env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / cache)), timeout=600)
        assert proc.returncode == 0, proc.stderr
        return [line for line in proc.stderr.replace("\r", "\n").splitlines() if "numba" in line]

    assert run("cold", "--progress") == [jit.COMPILE_NOTICE]      # compiles
    assert run("cold", "--progress") == []                        # loads from the cache
    assert run("quiet") == []                                     # compiles, no progress


@needs_numba
def test_kernels_load_from_the_cache_without_numbas_registries(tmp_path):
    """Loading a compiled kernel from the cache needs numba's runtime, not its registries of
    implementations (whose refresh is 0.1 s of a compiled run's start): a run whose kernels
    come from the cache leaves them uninstalled and steps bitwise as the run that compiled."""
    code = ("import hashlib, sys\n"
            "import filvtk\n"
            "from numba.core import base\n"
            "from numba.core.registry import cpu_target\n"
            "sim = filvtk.Simulation(filvtk.load_scene(sys.argv[1]), progress=False)\n"
            "sim.advance(20)\n"
            "X = sim.frame().filaments[0]['X']\n"
            "print(base.builtin_registry in cpu_target.target_context._registries,\n"
            "      hashlib.sha256(X.tobytes()).hexdigest())\n")

    def run() -> list[str]:
        proc = subprocess.run([sys.executable, "-c", code,
                               str(ROOT / "examples" / "thesis_curve.toml")],
                              env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.split()

    compiled, loaded = run(), run()
    assert compiled[0] == "True" and loaded[0] == "False"
    assert loaded[1] == compiled[1]


@needs_numba
def test_the_low_level_transforms_are_numpys_bitwise_in_batches_of_any_rows():
    """jit.C2C, R2C and C2R (rocket-fft's low-level interface, which the rod's kernels call)
    give numpy's np.fft results bitwise, a row the same bits in a batch of 1, 3 or 4 rows (the
    kernels pad three rows to four, which pocketfft transforms at once)."""
    import numba

    c2c, r2c, c2r = jit.C2C.get(), jit.R2C.get(), jit.C2R.get()
    rows = np.array([1])

    @numba.njit
    def transforms(a, x):
        n = a.shape[1]
        inv, fwd = np.empty_like(a), np.empty_like(a)
        c2c(a, inv, rows, False, 1.0 / n, 1)
        c2c(a, fwd, rows, True, 1.0, 1)
        half = np.empty((x.shape[0], n // 2 + 1), dtype=np.complex128)
        r2c(x, half, rows, True, 1.0, 1)
        back = np.empty_like(x)
        c2r(half, back, rows, False, 1.0 / n, 1)
        return inv, fwd, half, back

    rng = np.random.default_rng(7)
    a4, x4 = rng.normal(size=(4, 256)) + 1j * rng.normal(size=(4, 256)), rng.normal(size=(4, 256))
    inv, fwd, half, back = transforms(a4, x4)
    assert np.array_equal(inv, np.fft.ifft(a4)) and np.array_equal(fwd, np.fft.fft(a4))
    assert np.array_equal(half, np.fft.rfft(x4)) and np.array_equal(back, np.fft.irfft(half, 256))
    for k in (1, 3):
        for whole, part in zip((inv, fwd, half, back), transforms(a4[:k].copy(), x4[:k].copy()),
                               strict=True):
            assert np.array_equal(whole[:k], part)
