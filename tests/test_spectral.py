"""Spectral grid: exact calculus on trigonometric polynomials, both FFT backends agree."""

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from filvtk import spectral
from filvtk.spectral import Grid


def trig(a, terms):
    """sum c cos(k a) + d sin(k a) and its derivatives of order `order`."""
    def f(order=0):
        out = np.zeros_like(a)
        for k, c, d in terms:
            # d^m/da^m cos(ka) = k^m cos(ka + m pi/2)
            out += c * k**order * np.cos(k * a + order * np.pi / 2)
            out += d * k**order * np.sin(k * a + order * np.pi / 2)
        return out
    return f


TERMS = [(0, 1.5, 0.0), (1, 0.3, -0.7), (3, 1.0, 0.25), (5, -0.5, 2.0)]


@pytest.mark.parametrize("n", [16, 17, 32, 33])
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_derivatives_exact(n, order):
    g = Grid(n)
    f = trig(g.alpha, TERMS)
    assert np.max(np.abs(g.deriv(f(), order) - f(order))) < 1e-12 * 5**order


@pytest.mark.parametrize("n", [16, 17])
def test_complex_derivative_and_scale(n):
    g = Grid(n)
    z = (1 + 0.5j) * np.exp(3j * g.alpha) - 0.2j * np.exp(-2j * g.alpha)
    dz = (1 + 0.5j) * 3j * np.exp(3j * g.alpha) - 0.2j * (-2j) * np.exp(-2j * g.alpha)
    assert np.max(np.abs(g.deriv(z, 1, scale=0.5) - 0.5 * dz)) < 1e-12


@pytest.mark.parametrize("n", [16, 17])
def test_antiderivative_exact(n):
    g = Grid(n)
    f = trig(g.alpha, TERMS)
    F, mean = g.antideriv(f())
    assert abs(mean - 1.5) < 1e-13
    # int_0^a (f - mean) = sum over k >= 1 of the exact antiderivatives, pinned at 0
    exact = np.zeros_like(g.alpha)
    for k, c, d in TERMS[1:]:
        exact += c * np.sin(k * g.alpha) / k - d * (np.cos(k * g.alpha) - 1) / k
    assert np.max(np.abs(F - exact)) < 1e-12
    # derivative of the antiderivative gives back f - mean
    assert np.max(np.abs(g.deriv(F) - (f() - mean))) < 1e-12


@pytest.mark.parametrize("n", [16, 17])
def test_interpolation_exact(n):
    g = Grid(n)
    f = trig(g.alpha, TERMS)
    x = np.random.default_rng(1).uniform(-1, 8, 50)
    assert np.max(np.abs(g.interp(f(), x) - trig(x, TERMS)())) < 1e-12
    fine = 2 * np.pi * np.arange(3 * n) / (3 * n)
    assert np.max(np.abs(g.refine(f(), 3 * n) - trig(fine, TERMS)())) < 1e-12
    two = np.stack([f(), 2 * f()])
    assert np.allclose(g.interp(two, x)[1], 2 * trig(x, TERMS)(), atol=1e-12)


def test_filter_keeps_low_modes_and_kills_top():
    g = Grid(64)
    low = np.cos(3 * g.alpha)
    top = np.cos(31 * g.alpha)
    assert np.max(np.abs(g.filter(low) - low)) < 1e-12
    assert np.max(np.abs(g.filter(top))) < 1e-3


CHECK = """
import numpy as np
from filvtk.spectral import Grid, backend
g = Grid({n})
rng = np.random.default_rng(0)
f = rng.standard_normal({n})
z = rng.standard_normal({n}) + 1j * rng.standard_normal({n})
out = [g.deriv(f), g.deriv(f, 2), g.antideriv(f)[0], g.deriv(z, 3), g.antideriv(z)[0],
       g.filter(f)]
np.save({path!r}, np.concatenate([np.asarray(o, complex) for o in out]))
print(backend())
"""


@pytest.mark.parametrize("n", [256, 255])
def test_backends_agree(tmp_path, n):
    pytest.importorskip("pyfftw")
    results = {}
    for name in ("numpy", "pyfftw"):
        path = str(tmp_path / f"{name}.npy")
        env = dict(os.environ, FILVTK_FFT=name)
        out = subprocess.run([sys.executable, "-c", CHECK.format(n=n, path=path)], env=env,
                             capture_output=True, text=True, check=True)
        assert out.stdout.strip() == name
        results[name] = np.load(path)
    scale = np.max(np.abs(results["numpy"]))
    assert np.max(np.abs(results["numpy"] - results["pyfftw"])) < 1e-13 * scale


def test_pyfftw_plans_are_copied():
    """Results must not alias the plan's reused output buffer."""
    a = spectral.rfft(np.arange(8.0))
    b = spectral.rfft(np.ones(8))
    assert a[1] != b[1] and abs(a[0] - 28) < 1e-12


def test_pyfftw_is_imported_without_its_dask_and_scipy_interfaces():
    """pyfftw's package imports dask.array and scipy.fftpack when they are installed (0.75 s of
    every run): filvtk imports it without them, and both import normally afterwards."""
    pytest.importorskip("pyfftw")
    code = ("import sys\nfrom filvtk import spectral\n"
            "print(spectral.backend(), *(m in sys.modules for m in ('dask.array', "
            "'scipy.fftpack')))\n"
            "import scipy.fftpack, pyfftw.interfaces.scipy_fftpack\n"
            "print(scipy.fftpack.fft([1.0, 0.0])[1].real)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={k: v for k, v in os.environ.items() if k != "FILVTK_FFT"})
    assert out.stdout.split() == ["pyfftw", "False", "False", "1.0"]


@pytest.mark.parametrize("value, hide, said", [
    ("fast", False, "FILVTK_FFT (environment) = 'fast': allowed values are 'numpy', 'pyfftw'"),
    ("pyfftw", True, "FILVTK_FFT (environment) = 'pyfftw': pyfftw is not installed: pip "
                     "install 'filvtk[fft]', or unset it")])
def test_a_bad_fft_backend_is_one_line_and_exit_2(value, hide, said):
    """FILVTK_FFT that cannot be had is a user's mistake (as FILVTK_JIT's is), not a
    traceback; ``hide``: pyfftw made unimportable."""
    code = ("import sys\n" + ("sys.modules['pyfftw'] = None\n" if hide else "") +
            "from filvtk.cli import entry\nsys.argv = ['filvtk', 'validate', "
            f"{str(ROOT / 'examples' / 'shrinking_circle.toml')!r}]\nentry()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ, FILVTK_FFT=value))
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert said in out.stderr and "Traceback" not in out.stderr
