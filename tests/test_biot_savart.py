"""Desingularized (Rosenhead-Moore) Biot-Savart interaction: ring speeds, the quadrature against
a resolved brute-force sum, straight and wavy periodic filaments, images, and the implicit split."""

from __future__ import annotations

import numpy as np
import pytest

from filvtk.curve import curve_frame, resample_equal_arclength, tangent_vectors
from filvtk.effects.biot_savart import (
    BiotSavart,
    local_log,
    ring_speed,
    ring_speed_asymptotic,
    rm_dispersion,
)
from filvtk.errors import UnstableRun
from filvtk.scene import scene_from_dict
from filvtk.simulation import Simulation, build_model
from filvtk.spectral import Grid
from filvtk.timesteppers import Stepper

P = 2 * np.pi


def geometry(X, shift=None):
    """Unit tangents, kappa B = kappa1 V - kappa2 U and the length of a sampled curve."""
    cf = curve_frame(X, shift=shift)
    U, V = cf.frame[:, 1], cf.frame[:, 2]
    return cf.frame[:, 0], cf.psi.real[:, None] * V - cf.psi.imag[:, None] * U, cf.L


def velocity(curves, circulation, delta, shift=None, **options):
    """Induced velocity (nf, N, 3) of the curves (list of (N, 3) arrays)."""
    geo = [geometry(X, shift) for X in curves]
    lengths = [g[2] for g in geo]
    bs = BiotSavart(circulation, delta, len(curves[0]), lengths, shift=shift, **options)
    return bs.induced_velocity(np.stack(curves), np.stack([g[0] for g in geo]),
                               np.stack([g[1] for g in geo]), lengths)


def circle(n, radius=1.0):
    a = P * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)


def brute_force(targets, X, delta):
    """The Rosenhead-Moore integral by the trapezoid rule in the parameter of X (M, 3), on a
    grid that resolves delta: sum_j X_a(a_j) x (x - X_j) / (|x - X_j|^2 + delta^2)^{3/2} h."""
    Xa = tangent_vectors(X)[0].T * (P / len(X))
    r = targets[:, None, :] - X[None]
    g = (np.sum(r * r, axis=-1) + delta**2) ** -1.5
    return np.einsum("ij,ijc->ic", g, np.cross(Xa[None], r)) / (4 * np.pi)


@pytest.mark.parametrize("delta", [0.01, 0.05, 1e-10, 1e-30, 1e-100])
@pytest.mark.parametrize("n", [16, 128])
def test_circle_moves_at_the_exact_rosenhead_moore_ring_speed(n, delta):
    radius = 1.7
    u = velocity([circle(n, radius)], [0.8], delta)[0]
    exact = ring_speed(radius, delta, 0.8)
    assert np.allclose(u[:, 2], exact, rtol=1e-12)
    assert np.max(np.abs(u[:, :2])) < 1e-12
    # the thin-core formula (Gamma / 4 pi R)(ln(8R/delta) - 1) holds to O((delta/R)^2 log)
    assert abs(exact / ring_speed_asymptotic(radius, delta, 0.8) - 1) < 3 * (delta / radius)**2 \
        * np.log(8 * radius / delta)


@pytest.mark.parametrize("delta", [0.01, 0.05, 1e-10, 1e-20])
def test_thin_ring_runs_at_the_thin_core_speed(delta):
    """The model with biot_savart: a ring of radius R translates at
    (Gamma / 4 pi R)(ln(8R/delta) - 1) (within 1%) and keeps its radius."""
    scene = scene_from_dict({
        "model": "vortex", "grid": {"points": 64}, "time": {"dt": 0.02, "end": 1.0},
        "filament": [{"shape": "circle", "radius": 1.0, "circulation": 1.0}],
        "effects": {"interaction": "biot_savart"}, "physics": {"core_size": delta},
        "output": {"every": 0.5, "checkpoint_every": 0.5}})
    frames = list(Simulation(scene, progress=False).frames())
    X = frames[-1].filaments[0]["X"]
    centre = X.mean(axis=0)
    speed = centre[2] / frames[-1].time
    assert abs(speed / ring_speed_asymptotic(1.0, delta) - 1) < 0.01
    assert abs(speed / ring_speed(1.0, delta) - 1) < 1e-9
    assert np.max(np.abs(np.linalg.norm(X - centre, axis=1) - 1.0)) < 1e-9


@pytest.mark.parametrize("delta", [0.01, 0.05])
def test_self_induction_matches_a_resolved_brute_force_sum(delta):
    """Non-circular closed curve: the corrected trapezoid sum on N points converges to the
    integral (brute force on 16384 points of the same curve, spacing 4e-4 << delta)."""
    a = P * np.arange(1024) / 1024
    X1024, _ = resample_equal_arclength(
        np.stack([1.5 * np.cos(a), np.sin(a), 0.3 * np.sin(2 * a)], axis=1), 1024)
    fine = Grid(1024).refine(X1024.T, 1 << 14).T                   # spacing 4e-4 << delta
    errors = []
    for n in (64, 256):
        X = X1024[:: 1024 // n]
        exact = brute_force(X, fine, delta)
        u = velocity([X], [1.0], delta)[0]
        errors.append(np.max(np.abs(u - exact)) / np.max(np.abs(exact)))
    assert errors[0] < 3e-4
    assert errors[1] < 1e-6


@pytest.mark.parametrize("separation", [0.5, 1.0])
def test_straight_periodic_pair_has_the_line_vortex_velocity(separation):
    """Two straight z-periodic lines (Gamma = +-1): images and tails sum to the infinite line,
    u = Gamma d / (2 pi (d^2 + delta^2)) along y, nothing else."""
    n, delta = 64, 0.05
    z = P * np.arange(n) / n
    lines = [np.stack([np.full(n, x), np.zeros(n), z], axis=1)
             for x in (-separation / 2, separation / 2)]
    u = velocity(lines, [1.0, -1.0], delta, shift=np.array([0.0, 0.0, P]))
    exact = separation / (P * (separation**2 + delta**2))
    assert np.allclose(u[..., 1], exact, rtol=1e-8)
    assert np.max(np.abs(u[..., [0, 2]])) < 1e-12


@pytest.mark.parametrize("delta", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("k", [1, 3])
def test_helical_wave_turns_at_the_rosenhead_moore_rate(k, delta):
    """A small helical wave eps e^{ikz} on a straight periodic filament turns at
    (Gamma/4pi) c(k delta) k^2, c(x) = (2/x) K1(x) + 2 K0(x) - 2/x^2: the local correction,
    the images and the dispersion used for the implicit coefficient."""
    n, eps = 64, 1e-6
    z = P * np.arange(n) / n
    X = np.stack([eps * np.cos(k * z), eps * np.sin(k * z), z], axis=1)
    u = velocity([X], [1.0], delta, shift=np.array([0.0, 0.0, P]))[0]
    rate = (u[:, 0] + 1j * u[:, 1]) / (X[:, 0] + 1j * X[:, 1])
    expected = -1j * rm_dispersion(k * delta) * k * k / (4 * np.pi)
    assert np.max(np.abs(rate - expected)) < 1e-3 * abs(expected)


def test_rosenhead_moore_dispersion_limits():
    x = np.array([1e-4, 1e-3])
    assert np.allclose(rm_dispersion(x), np.log(2 / x) - np.euler_gamma - 0.5, atol=1e-5)
    assert np.isclose(rm_dispersion(50.0), -2 / 50.0**2, rtol=1e-12)
    # far below the grid (k delta down to 1e-200): the series, not 2/x^2 - 2/x^2 cancelling
    x = np.array([1e-6, 1e-10, 1e-30, 1e-200])
    assert np.allclose(rm_dispersion(x), np.log(2 / x) - np.euler_gamma - 0.5, rtol=1e-12)
    # the series meets the Bessel functions where it takes over (x = 1e-3): within 1e-9
    below, above = rm_dispersion(np.array([1e-3 * (1 - 1e-12), 1e-3]))
    assert abs(below - above) < 1e-9


def test_a_core_too_thin_for_double_precision_is_a_scene_error():
    from filvtk.errors import SceneError
    scene = {"model": "vortex", "grid": {"points": 32}, "time": {"dt": 0.02, "end": 0.1},
             "filament": [{"shape": "circle", "radius": 1.0, "circulation": 1.0}],
             "effects": {"interaction": "biot_savart"}, "physics": {"core_size": 1e-200},
             "output": {"every": 0.1}}
    with pytest.raises(SceneError, match="core_size >= 6.28e-30") as err:
        Simulation(scene_from_dict(scene), progress=False)
    assert err.value.key == "physics.core_size"


def helix_pair(n, radius):
    a = P * np.arange(n) / n
    return [np.stack([cx + radius * np.cos(a), radius * np.sin(a), a + 0.2 * np.sin(2 * a)],
                     axis=1) for cx in (-0.5, 0.5)]


@pytest.mark.parametrize("radius", [0.3, 1.0])
def test_periodic_images_are_summed_to_about_1e_6(radius):
    """Default images (8, far ones on a 64-point subgrid, straight-line tails) against 48
    images at full resolution; the error is smooth (no spectral tail)."""
    n = 128
    curves, shift = helix_pair(n, radius), np.array([0.0, 0.0, P])
    reference = velocity(curves, [1.0, -1.0], 0.05, shift, images=48, far_points=10**6)
    u = velocity(curves, [1.0, -1.0], 0.05, shift)
    err = u - reference
    assert np.max(np.abs(err)) < 2e-6 * np.max(np.abs(reference))
    tail = np.abs(np.fft.rfft(err, axis=1))[:, n // 4:]
    assert tail.max() < 1e-14
    # fewer images are measurably worse: the sum does converge to the reference
    coarse = velocity(curves, [1.0, -1.0], 0.05, shift, images=2)
    assert np.max(np.abs(coarse - reference)) > 5 * np.max(np.abs(err))


def test_local_coefficient_is_the_minimax_of_the_dispersion():
    """The implicit coefficient leaves the smallest possible explicit dispersion:
    max_k k^2 |c(k delta) - c_eff| is larger for any other c."""
    length, delta, n = P, 0.002, 128
    k = np.arange(1, n // 2 + 1) * (P / length)
    c = rm_dispersion(k * delta)
    ceff = local_log(length, delta, n)
    worst = np.max(k**2 * np.abs(c - ceff))
    for other in (ceff - 0.05, ceff + 0.05, 0.0, c[-1]):
        assert np.max(k**2 * np.abs(c - other)) > worst
    assert worst < 0.2 * np.max(k**2 * np.abs(c))            # most of the stiffness is implicit


def perturbed_ring_scene(dt):
    return scene_from_dict({
        "model": "vortex", "grid": {"points": 64}, "time": {"dt": dt, "end": 0.5},
        "filament": [{"shape": "circle", "radius": 1.0, "circulation": 1.0,
                      "perturbation": {"mode": 3, "amplitude": 0.02}}],
        "effects": {"interaction": "biot_savart"}, "physics": {"core_size": 0.001},
        "output": {"every": 0.1, "checkpoint_every": 0.1}})


def test_implicit_local_term_removes_the_stiffness():
    """delta = 0.001 << ds: the Biot-Savart operator is stiff (~ (1/4pi) ln(1/(k delta)) k^2 ~ 250
    at the Nyquist wavenumber, so an explicit leapfrog needs dt < 0.004).  With its local part
    implicit, dt = 0.01 is stable and agrees with dt = 0.0025; without it, it blows up."""
    ends = []
    for dt in (0.01, 0.0025):
        frames = list(Simulation(perturbed_ring_scene(dt), progress=False).frames())
        ends.append(frames[-1].filaments[0]["X"])
        assert frames[-1].time == pytest.approx(0.5)
    assert np.max(np.abs(ends[0] - ends[1])) < 1e-4
    scene = perturbed_ring_scene(0.01)
    model = build_model(scene)
    model.local_circulation[:] = 0.0                   # everything explicit
    stepper = Stepper(scene.scheme, model, scene.dt, 0.0, model.initial_state())
    with pytest.raises(UnstableRun), np.errstate(all="ignore"):
        for _ in range(50):
            for _ in range(8):
                stepper.step()
            model.check(stepper.t, stepper.u, scene.dt)
