"""Coaxial vortex rings that leapfrog (examples/leapfrog.toml) against an independent
axisymmetric model: two circles whose radii and axial positions move with the regularized
(Rosenhead-Moore) Biot-Savart velocities of both rings, as complete elliptic integrals."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES
from scipy.integrate import quad, solve_ivp
from scipy.special import ellipe, ellipk

from filvtk.scene import load_scene
from filvtk.simulation import Simulation


def ring_velocity(Ri, zi, Rj, zj, gamma, delta):
    """(u_r, u_z) at a point of the circle (Ri, zi) induced by the circle (Rj, zj) of
    circulation gamma: (gamma / 4 pi) oint T x (x - X) / (|x - X|^2 + delta^2)^(3/2) ds with
    X = (Rj cos p, Rj sin p, zj), x = (Ri, 0, zi), in closed form:
    int_0^pi (A - B cos p)^(-3/2) dp = 2 E(m) / ((A - B) sqrt(A + B)),
    int_0^pi cos p (A - B cos p)^(-3/2) dp = 2 (A E(m) / (A - B) - K(m)) / (B sqrt(A + B)),
    A = Ri^2 + Rj^2 + dz^2 + delta^2, B = 2 Ri Rj, m = 2B / (A + B)."""
    dz = zi - zj
    A, B = Ri * Ri + Rj * Rj + dz * dz + delta * delta, 2.0 * Ri * Rj
    m = 2.0 * B / (A + B)
    K, E = ellipk(m), ellipe(m)
    i0 = 2.0 * E / ((A - B) * np.sqrt(A + B))
    i1 = 2.0 * (A * E / (A - B) - K) / (B * np.sqrt(A + B))
    return gamma / (2 * np.pi) * Rj * dz * i1, gamma / (2 * np.pi) * Rj * (Rj * i0 - Ri * i1)


def axisymmetric_rings(rings, gamma, delta, end):
    """The ODE (R_k, z_k)_t = sum over both rings (itself included: its self-induced speed)."""
    def rhs(t, y):
        out = []
        for i in range(len(rings)):
            ur = uz = 0.0
            for j in range(len(rings)):
                a, b = ring_velocity(y[2 * i], y[2 * i + 1], y[2 * j], y[2 * j + 1], gamma,
                                     delta)
                ur, uz = ur + a, uz + b
            out += [ur, uz]
        return out

    y0 = [v for ring in rings for v in ring]
    return solve_ivp(rhs, (0.0, end), y0, method="DOP853", rtol=1e-12, atol=1e-13,
                     dense_output=True)


def _kernel(p, part, Ri, Rj, dz):
    """The integrand of u_r (part 0) or u_z (part 1) over the azimuth p (core 0.05)."""
    d = (Ri**2 + Rj**2 - 2 * Ri * Rj * np.cos(p) + dz**2 + 0.05**2) ** 1.5
    return (Rj * np.cos(p) * dz if part == 0 else Rj * (Rj - Ri * np.cos(p))) / d


def test_the_closed_form_matches_adaptive_quadrature():
    """The elliptic-integral form of the ring velocity against the azimuthal integral."""
    for Ri, zi, Rj, zj in [(1.0, 0.0, 1.0, 0.4), (0.8, 0.3, 1.2, 0.0), (1.0, 0.0, 1.0, 0.0)]:
        ur, uz = (2 / (4 * np.pi) * quad(_kernel, 0, np.pi, args=(k, Ri, Rj, zi - zj),
                                         epsabs=1e-13, limit=400)[0] for k in (0, 1))
        got = ring_velocity(Ri, zi, Rj, zj, 1.0, 0.05)
        assert got == pytest.approx((ur, uz), rel=1e-9, abs=1e-12)


def test_leapfrogging_rings_follow_the_axisymmetric_model_over_two_passes():
    """Each ring stays a circle on the axis (to 1e-5) and its radius and axial position agree
    with the independent model to 1e-4 over two passes (t = 3.5: the rear ring passes through
    the front one at t = 0.71, the other one back at t = 2.12; the third pass is at 3.54).
    Measured at N = 96 (CNLF, second order): 1.4e-5 at dt = 0.005, 3.4e-6 at the example's
    dt = 0.0025, 8.6e-7 at 0.00125.  At N = 64 the rings pass within three grid spacings of
    each other and the non-axisymmetric modes grow from 1e-7 to 2e-3 by t = 3.5 (at N = 96
    and 128 they stay below 3e-6)."""
    scene = load_scene(EXAMPLES / "leapfrog.toml", overrides={
        "grid.points": 96, "time.end": 3.5, "output.every": 0.05})
    delta = scene.physics.core_size
    rings = [(f.params["radius"], f.params["center"][2]) for f in scene.filaments]
    model = axisymmetric_rings(rings, 1.0, delta, scene.end)
    worst, passes, last = 0.0, 0, None
    for fr in Simulation(scene, progress=False).frames():
        got = []
        for fil in fr.filaments:
            c = fil["X"].mean(axis=0)
            r = np.linalg.norm(fil["X"][:, :2] - c[:2], axis=1)
            assert np.ptp(r) < 1e-5 and np.abs(c[:2]).max() < 1e-5       # circles on the axis
            assert np.ptp(fil["X"][:, 2]) < 1e-5
            got += [r.mean(), c[2]]
        worst = max(worst, float(np.abs(np.array(got) - model.sol(fr.time)).max()))
        order = np.sign(got[3] - got[1])
        passes += last is not None and order != last
        last = order
    assert passes == 2
    assert worst < 1e-4
