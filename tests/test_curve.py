"""Curve geometry: equal-arclength resampling, frames, gauges, Frenet data, reconstruction."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from filvtk.curve import (
    cumulative_product,
    curve_frame,
    frenet_from_psi,
    psi_from_frenet,
    reconstruct,
    resample_equal_arclength,
    rotate_frame,
    rotate_gauge,
    rotations,
    tangent_vectors,
    uniform_twist_gauge,
)

TWO_PI = 2 * np.pi


def thesis(a):
    """The thesis's MBC test curve (theory 3.5)."""
    return np.stack([np.sin(2 * a), np.cos(a), np.sin(a) + 2 * np.cos(2 * a)], axis=-1)


def thesis_speed(a):
    return np.linalg.norm([2 * np.cos(2 * a), -np.sin(a), np.cos(a) - 4 * np.sin(2 * a)], axis=0)


def ellipse(a):
    return np.stack([3 * np.cos(a), np.sin(a), 0 * a], axis=-1)


def helix(a, r=1.3, c=0.4):
    return np.stack([r * np.cos(a), r * np.sin(a), c * a], axis=-1)


def samples(curve, m, warp=0.0):
    """m samples of curve at a_j = 2 pi j / m, optionally re-parametrized by a + warp sin a."""
    a = TWO_PI * np.arange(m) / m
    return curve(a + warp * np.sin(a))


def equal_arclength(curve, n, m=512):
    return resample_equal_arclength(samples(curve, m), n)


def orthonormality_error(frame):
    return np.max(np.abs(frame @ np.swapaxes(frame, -1, -2) - np.eye(3)))


# --- resampling ---------------------------------------------------------------------------------
def test_thesis_length_matches_quadrature():
    exact = quad(thesis_speed, 0, TWO_PI, limit=200, epsabs=1e-13, epsrel=1e-13)[0]
    _, L = resample_equal_arclength(samples(thesis, 256), 64)
    assert abs(exact - 20.13) < 5e-3
    assert abs(L - exact) < 1e-10


@pytest.mark.parametrize("curve", [ellipse, thesis])
def test_resampled_speed_is_uniform(curve):
    Xeq, L = resample_equal_arclength(samples(curve, 256, warp=0.3), 512)
    _, sa = tangent_vectors(Xeq)
    assert np.max(np.abs(sa - L / TWO_PI)) < 1e-12 * L
    assert np.array_equal(Xeq[0], curve(np.zeros(1))[0])


@pytest.mark.parametrize("curve", [ellipse, thesis])
def test_resampling_does_not_depend_on_input_parametrization(curve):
    """The equal-arclength grid from a fixed start point is unique."""
    X1, L1 = resample_equal_arclength(samples(curve, 256), 128)
    X2, L2 = resample_equal_arclength(samples(curve, 256, warp=0.5), 128)
    assert abs(L1 - L2) < 1e-11 * L1
    assert np.max(np.abs(X1 - X2)) < 1e-11


def test_resample_z_periodic_helix():
    """A warped helix resamples back onto the uniform (= equal-arclength) helix."""
    r, c = 1.3, 0.4
    X, L = resample_equal_arclength(samples(helix, 128, warp=0.4), 100, shift=(0, 0, TWO_PI * c))
    assert abs(L - TWO_PI * np.hypot(r, c)) < 1e-11
    assert np.max(np.abs(X - samples(helix, 100))) < 1e-11


def test_resample_rejects_repeated_points():
    X = samples(ellipse, 64)
    X[10] = X[11]
    with pytest.raises(ValueError, match="repeated points"):
        resample_equal_arclength(X, 64)


# --- frames, gauges, Frenet ---------------------------------------------------------------------
def test_circle_curvature_and_integer_twist_gauges():
    r, n = 2.5, 64
    X = samples(lambda a: np.stack([r * np.cos(a), r * np.sin(a), 0 * a], -1), n)
    cf = curve_frame(X)
    assert abs(cf.L - TWO_PI * r) < 1e-12
    assert np.max(np.abs(cf.kappa - 1 / r)) < 1e-12
    assert np.max(np.abs(cf.omega)) < 1e-12                  # U = z: no twist
    for turns in (1, -3):
        psi, omega = rotate_gauge(cf.psi, cf.omega, 0.0, cf.L, turns=turns)
        assert np.max(np.abs(omega - TWO_PI * turns / cf.L)) < 1e-12
        # uniform frame of integer twist n: psi = kappa e^{-i n alpha} (theory 8.1)
        alpha = TWO_PI * np.arange(n) / n
        assert np.max(np.abs(psi - cf.psi[0] * np.exp(-1j * turns * alpha))) < 1e-12
    # a tilted reference vector gives a non-uniform omega; its uniform gauge has zero twist
    tilted = curve_frame(X, e=np.array([1.0, 1.0, 1.0]))
    assert np.ptp(tilted.omega) > 0.1
    psi_u, omega_bar, _ = uniform_twist_gauge(tilted.psi, tilted.omega, tilted.L)
    assert abs(omega_bar) < 1e-12
    assert np.max(np.abs(np.abs(psi_u) - 1 / r)) < 1e-12


def test_helix_curvature_and_torsion_exact():
    r, c, n = 1.3, 0.4, 64
    cf = curve_frame(samples(helix, n), shift=(0, 0, TWO_PI * c))
    l2 = r * r + c * c
    assert abs(cf.L - TWO_PI * np.sqrt(l2)) < 1e-12
    kappa, tau = frenet_from_psi(cf.psi, cf.omega, cf.L)
    assert np.max(np.abs(kappa - r / l2)) < 1e-12
    assert np.max(np.abs(tau - c / l2)) < 1e-11
    assert orthonormality_error(cf.frame) < 1e-14
    assert np.min(np.linalg.det(cf.frame)) > 0.999999


def fd_derivative(f, ds):
    """Periodic 4th-order central difference along axis 0 (independent of the FFT)."""
    return (8 * (np.roll(f, -1, 0) - np.roll(f, 1, 0))
            - (np.roll(f, -2, 0) - np.roll(f, 2, 0))) / (12 * ds)


def test_frame_equations_hold():
    """T_s, U_s, V_s of the frame match the frame equations with (kappa1, kappa2, omega)."""
    X, L = equal_arclength(thesis, 1024, m=1024)
    cf = curve_frame(X)
    T, U, V = (cf.frame[:, i, :] for i in range(3))
    ds = L / 1024
    k1, k2, w = cf.psi.real[:, None], cf.psi.imag[:, None], cf.omega[:, None]
    assert np.max(np.abs(fd_derivative(X, ds) - T)) < 1e-5
    assert np.max(np.abs(fd_derivative(T, ds) - (k1 * U + k2 * V))) < 1e-4
    assert np.max(np.abs(fd_derivative(U, ds) - (-k1 * T + w * V))) < 1e-4
    assert np.max(np.abs(fd_derivative(V, ds) - (-k2 * T - w * U))) < 1e-4
    assert orthonormality_error(cf.frame) < 1e-14
    assert np.min(np.linalg.det(cf.frame)) > 0.999999


def torus_knot(a):
    """(2, 3) torus knot: total torsion about 2.48 turns."""
    r = np.cos(3 * a) + 2
    return np.stack([r * np.cos(2 * a), r * np.sin(2 * a), -np.sin(3 * a)], axis=-1)


@pytest.mark.parametrize("curve,turns", [(thesis, 0), (torus_knot, 2)])
def test_frenet_round_trip_and_sign_convention(curve, turns):
    """(kappa, tau) -> psi with uniform omega -> the same curve, starting from N(0), B(0).

    N = 512: tau (a ratio with kappa^2) is resolved only to ~1e-6 at N = 256.
    """
    X, L = equal_arclength(curve, 512)
    cf = curve_frame(X)
    kappa, tau = frenet_from_psi(cf.psi, cf.omega, cf.L)
    assert kappa.min() > 0.17 and np.all(np.isfinite(tau))
    psi, omega_bar = psi_from_frenet(kappa, tau, cf.L)
    # the smallest uniform twist that makes psi periodic: total torsion minus whole turns
    assert abs(omega_bar) <= np.pi / cf.L
    assert abs(cf.L * (np.mean(tau) - omega_bar) / TWO_PI - turns) < 1e-12
    kappa2, tau2 = frenet_from_psi(psi, omega_bar, cf.L)
    assert np.max(np.abs(kappa2 - kappa)) < 1e-12
    assert np.max(np.abs(tau2 - tau)) < 1e-9
    # phi0 = 0: U(0) = N(0), V(0) = B(0)
    T0, U0, V0 = cf.frame[0]
    N0 = (cf.psi[0].real * U0 + cf.psi[0].imag * V0) / kappa[0]
    frame0 = np.array([T0, N0, np.cross(T0, N0)])
    rec = reconstruct(cf.L, psi, omega_bar, frame0, cf.X0)
    assert np.max(np.abs(rec.X - X)) < 1e-7


def test_frenet_torsion_undefined_where_curvature_vanishes():
    n = 64
    alpha = TWO_PI * np.arange(n) / n
    kappa, tau = frenet_from_psi(np.cos(alpha) + 0j, 0.0, TWO_PI)
    assert np.isnan(tau[n // 4]) and np.isnan(tau[3 * n // 4])
    assert np.max(np.abs(tau[np.abs(np.cos(alpha)) > 0.1])) < 1e-12   # psi real: tau = omega
    with pytest.raises(ValueError, match="not finite"):
        psi_from_frenet(kappa, tau, TWO_PI)


def test_uniform_gauge_is_uniform_and_keeps_curve():
    X, L = equal_arclength(thesis, 1024, m=1024)
    cf = curve_frame(X)
    psi_u, omega_bar, chi = uniform_twist_gauge(cf.psi, cf.omega, cf.L)
    assert abs(omega_bar - np.mean(cf.omega)) < 1e-14
    assert np.max(np.abs(np.abs(psi_u) - cf.kappa)) < 1e-14
    frame_u = rotate_frame(cf.frame, chi)
    # the rotated frame's own curvatures (independent finite differences) are (psi_u, omega_bar)
    T, U, V = (frame_u[:, i, :] for i in range(3))
    Ts, Us = fd_derivative(T, L / 1024), fd_derivative(U, L / 1024)
    assert np.max(np.abs(np.sum(Ts * U, 1) + 1j * np.sum(Ts * V, 1) - psi_u)) < 1e-4
    assert np.max(np.abs(np.sum(Us * V, 1) - omega_bar)) < 1e-4
    rec = reconstruct(cf.L, psi_u, omega_bar, frame_u[0], cf.X0)
    assert np.max(np.abs(rec.X - X)) < 1e-10
    assert np.max(np.abs(rec.frame - frame_u)) < 1e-10


def test_gauge_rotation_leaves_kappa_and_curve_unchanged():
    X, L = equal_arclength(thesis, 256)
    cf = curve_frame(X)
    alpha = TWO_PI * np.arange(256) / 256
    chi = 0.7 + 0.5 * np.sin(alpha) - 0.3 * np.cos(3 * alpha)
    psi, omega = rotate_gauge(cf.psi, cf.omega, chi, cf.L, turns=2)
    assert np.max(np.abs(np.abs(psi) - cf.kappa)) < 1e-14
    frame = rotate_frame(cf.frame, chi + 2 * alpha)
    rec = reconstruct(cf.L, psi, omega, frame[0], cf.X0)
    assert np.max(np.abs(rec.X - X)) < 5e-8
    assert np.max(np.abs(rec.frame - frame)) < 5e-8


# --- reconstruction -----------------------------------------------------------------------------
def test_rotations_are_matrix_exponentials():
    rng = np.random.default_rng(3)
    w = rng.normal(size=(3, 7)) * np.array([0.0, 1e-9, 0.1, 1.0, 2.0, 3.0, 10.0])
    R = rotations(w)
    for j in range(7):
        a, b, c = w[:, j]
        skew = np.array([[0, a, b], [-a, 0, c], [-b, -c, 0]])
        assert np.max(np.abs(R[j] - expm(skew))) < 1e-13


@pytest.mark.parametrize("n", [1, 2, 15, 16, 17, 100, 257])
def test_cumulative_product_matches_sequential(n):
    R = rotations(np.random.default_rng(n).normal(size=(3, n)))
    expected = [R[0]]
    for j in range(1, n):
        expected.append(R[j] @ expected[-1])
    assert np.max(np.abs(cumulative_product(R) - np.array(expected))) < 1e-13


@pytest.mark.parametrize("n", [256, 255])
def test_thesis_round_trip(n):
    """X -> (L, kappa1, kappa2, omega) -> X at N = 256 (measured error 1.9e-9 in X)."""
    X, L = equal_arclength(thesis, n)
    cf = curve_frame(X)
    rec = reconstruct(cf.L, cf.psi, cf.omega, cf.frame[0], cf.X0)
    assert np.max(np.abs(rec.X - X)) < 1e-8
    assert np.max(np.abs(rec.frame - cf.frame)) < 3e-8
    assert rec.closure < 1e-9
    assert orthonormality_error(rec.frame) < 1e-12        # rounding: ~N eps
    assert np.array_equal(rec.X[0], cf.X0)


def test_closure_detects_inconsistent_data():
    X, L = equal_arclength(thesis, 128)
    cf = curve_frame(X)
    rec = reconstruct(cf.L, cf.psi * 1.01, cf.omega, cf.frame[0], cf.X0)
    assert rec.closure > 1e-3 and rec.frame_closure > 1e-3


def test_perturbed_helix_round_trip_z_periodic():
    P = TWO_PI * 0.5

    def curve(a):
        return np.stack([np.cos(a) + 0.2 * np.cos(2 * a), np.sin(a) - 0.1 * np.sin(3 * a),
                         0.5 * a + 0.1 * np.sin(2 * a)], axis=-1)

    X, L = resample_equal_arclength(samples(curve, 256), 256, shift=(0, 0, P))
    cf = curve_frame(X, shift=(0, 0, P))
    rec = reconstruct(cf.L, cf.psi, cf.omega, cf.frame[0], cf.X0, shift=(0, 0, P))
    assert np.max(np.abs(rec.X - X)) < 1e-9
    assert rec.closure < 1e-10


@pytest.mark.parametrize("order,expected", [(4, 16.0), (6, 64.0)])
def test_magnus_convergence_order(order, expected):
    """Band-limited (psi, omega), exactly interpolated: the frame error falls like h^order."""
    def frame_at_pi(n):
        a = TWO_PI * np.arange(n) / n
        psi = 1 + 0.5 * np.cos(a) + 0.3j * np.sin(2 * a)
        omega = 0.2 + 0.4 * np.cos(a)
        return reconstruct(TWO_PI, psi, omega, np.eye(3), np.zeros(3), order=order).frame[n // 2]

    ref = frame_at_pi(1024)
    e1, e2 = (np.max(np.abs(frame_at_pi(n) - ref)) for n in (16, 32))
    assert 0.7 * expected < e1 / e2 < 1.5 * expected


def test_reconstruct_rejects_unknown_order():
    with pytest.raises(ValueError, match="order"):
        reconstruct(TWO_PI, np.ones(16, complex), 0.0, np.eye(3), np.zeros(3), order=5)


def test_horners_rule_gives_the_products_points(monkeypatch):
    """Beyond DENSE_ENTRIES the series go by Horner's rule: the same resampled curve (a
    spline-like curve of slowly decaying spectrum, M = 8192) to round-off."""
    import filvtk.curve as curve

    m, n = 8192, 1024
    a = 2 * np.pi * np.arange(m) / m
    r = 2 + 0.3 * np.cos(3 * a) + 0.05 * np.abs(np.sin(a)) ** 3       # a C^2 kink at a = 0, pi
    X = np.stack([r * np.cos(a), r * np.sin(a), 0.5 * np.sin(2 * a)], axis=1)
    monkeypatch.setattr(curve, "DENSE_ENTRIES", 1 << 40)
    dense, length = curve.resample_equal_arclength(X, n)
    monkeypatch.setattr(curve, "DENSE_ENTRIES", 0)
    horner, length_h = curve.resample_equal_arclength(X, n)
    assert np.abs(horner - dense).max() < 1e-12 and abs(length_h - length) < 1e-13


def test_the_resampler_evaluates_in_blocks_of_bounded_memory(monkeypatch):
    """The series evaluations go in blocks: far less memory than the (M/2, N) matrix, and the
    same points to round-off (the examples' single block: bit for bit)."""
    import tracemalloc

    import filvtk.curve as curve

    m, n = 2048, 300
    a = 2 * np.pi * np.arange(m) / m
    X = np.stack([np.cos(a) * (2 + 0.3 * np.cos(3 * a)), np.sin(a) * (2 + 0.3 * np.cos(3 * a)),
                  0.5 * np.sin(2 * a)], axis=1)
    monkeypatch.setattr(curve, "DENSE_ENTRIES", 1 << 40)           # the blocked products
    whole, length = curve.resample_equal_arclength(X, n)
    monkeypatch.setattr(curve, "EVALUATE_BLOCK_BYTES", 1 << 18)
    tracemalloc.start()
    blocked, length_b = curve.resample_equal_arclength(X, n)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    dense = 16 * (m // 2 + 1) * (m + 1)                 # the matrix of one evaluation
    assert peak < dense / 20 and peak < curve.resample_memory(n, m)
    assert np.abs(blocked - whole).max() < 1e-12 and length_b == length


def test_the_resampled_curve_does_not_depend_on_the_blas_threads():
    """With one BLAS thread (as in a Dask worker) and with two, the matrix products of the
    series gave other last bits: a run started from another curve (ring_on_wall ended 3e-8
    apart, a chaotic run far more).  Now the same bits."""
    import os
    import subprocess
    import sys

    from conftest import EXAMPLES

    code = ("import sys; from filvtk import load_scene; from filvtk.shapes import "
            "initial_curve; s = load_scene(sys.argv[1]); "
            "sys.stdout.buffer.write(initial_curve(s.filaments[0], 1024, s.path).X.tobytes())")
    out = {n: subprocess.run([sys.executable, "-c", code, str(EXAMPLES / "vortex_pair.toml")],
                             env={**os.environ, "OPENBLAS_NUM_THREADS": n},
                             capture_output=True, check=True, timeout=120).stdout
           for n in ("1", "2")}
    assert len(out["1"]) == 1024 * 3 * 8 and out["1"] == out["2"]
