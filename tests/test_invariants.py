"""Invariants: length, twist, writhe (Gauss integral and polygon), Lk = Tw + Wr, separations."""

import numpy as np
import pytest
from scipy.special import ellipe

from filvtk.curve import curve_frame, resample_equal_arclength, rotate_gauge
from filvtk.invariants import (
    length,
    link,
    linking_number,
    linking_number_polygon,
    min_distance_between,
    min_nonlocal_distance,
    min_separation,
    total_twist,
    writhe,
    writhe_polygon,
)

TWO_PI = 2 * np.pi


def grid(n):
    return TWO_PI * np.arange(n) / n


def torus_knot(a):
    """(2, 3) torus knot (trefoil)."""
    r = np.cos(3 * a) + 2
    return np.stack([r * np.cos(2 * a), r * np.sin(2 * a), -np.sin(3 * a)], axis=-1)


def thesis(a):
    return np.stack([np.sin(2 * a), np.cos(a), np.sin(a) + 2 * np.cos(2 * a)], axis=-1)


def random_rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


# --- length and twist ---------------------------------------------------------------------------
def test_length_of_ellipse_any_parametrization():
    a, b = 3.0, 1.0
    t = grid(256)
    s = t + 0.4 * np.sin(t)                     # non-uniform speed
    X = np.stack([a * np.cos(s), b * np.sin(s), 0 * s], axis=-1)
    assert abs(length(X) - 4 * a * ellipe(1 - b * b / (a * a))) < 1e-11


def test_length_of_helix_period():
    r, c = 1.3, 0.4
    t = grid(32)
    X = np.stack([r * np.cos(t), r * np.sin(t), c * t], axis=-1)
    assert abs(length(X, shift=(0, 0, TWO_PI * c)) - TWO_PI * np.hypot(r, c)) < 1e-12


def test_total_twist():
    L = 3.0
    assert abs(total_twist(TWO_PI * 5 / L, L) - 5.0) < 1e-14
    omega = (TWO_PI * 2 / L) * (1 + 0.8 * np.sin(grid(64)))
    assert abs(total_twist(omega, L) - 2.0) < 1e-13


# --- writhe -------------------------------------------------------------------------------------
def test_circle_and_planar_curves_have_zero_writhe():
    t = grid(128)
    circle = np.stack([np.cos(t), np.sin(t), 0 * t], axis=-1)
    planar = np.stack([np.cos(t) + 0.3 * np.cos(2 * t), np.sin(t) + 0.2 * np.sin(3 * t), 0 * t],
                      axis=-1) @ random_rotation(1).T + [1.0, -2.0, 0.5]
    for X in (circle, planar):
        assert abs(writhe(X)) < 1e-12
        assert abs(writhe(X, kink_correction=False)) < 1e-12
        assert abs(writhe_polygon(X)) < 1e-12


def test_mirror_image_has_opposite_writhe_and_rigid_motion_keeps_it():
    X = torus_knot(grid(128))
    mirrored = X * [1.0, 1.0, -1.0]
    moved = 2.5 * X @ random_rotation(2).T + [3.0, 1.0, -4.0]
    w, wp = writhe(X), writhe_polygon(X)
    assert w > 3.0
    assert abs(writhe(mirrored) + w) < 1e-12
    assert abs(writhe_polygon(mirrored) + wp) < 1e-12
    assert abs(writhe(moved) - w) < 1e-10
    assert abs(writhe_polygon(moved) - wp) < 1e-10


def test_torus_knot_writhe_converges():
    """Plain (diagonal = 0) rule and polygon converge like h^2, the corrected rule like h^4+."""
    ns = (64, 128, 256, 512)
    plain = [writhe(torus_knot(grid(n)), kink_correction=False) for n in ns]
    corrected = [writhe(torus_knot(grid(n))) for n in ns]
    polygon = [writhe_polygon(torus_knot(grid(n))) for n in ns[:3]]
    d_plain, d_corr, d_poly = (np.abs(np.diff(w)) for w in (plain, corrected, polygon))
    assert np.all(3.5 < d_plain[:-1] / d_plain[1:]) and np.all(d_plain[:-1] / d_plain[1:] < 4.5)
    assert np.all(d_poly[:-1] / d_poly[1:] > 3.5)
    assert np.all(d_corr[:-1] / d_corr[1:] > 14)
    assert d_corr[-1] < 1e-8
    assert abs(plain[-1] - corrected[-1]) < 1e-4
    assert abs(polygon[-1] - corrected[-1]) < 2e-3
    # Richardson on the O(h^2) polygon quadrature agrees with the corrected Gauss integral
    assert abs((4 * polygon[-1] - polygon[-2]) / 3 - corrected[-1]) < 5e-5


def test_polygon_writhe_is_the_gauss_integral_of_the_polygon():
    """Coarse polygon: segment-pair Gauss integrals by 48-point Gauss-Legendre quadrature."""
    P = torus_knot(grid(12)) + 0.1 * np.random.default_rng(4).normal(size=(12, 3))
    Q = np.roll(P, -1, axis=0)
    u, w = np.polynomial.legendre.leggauss(48)
    u, w = 0.5 * (u + 1), 0.5 * w
    pts = P[:, None] + u[None, :, None] * (Q - P)[:, None]                 # (12, 48, 3)
    edge = Q - P
    total = 0.0
    for i in range(12):
        for j in range(12):
            if min(abs(i - j), 12 - abs(i - j)) <= 1:
                continue                                  # adjacent edges are coplanar: 0
            d = pts[i][:, None] - pts[j][None]            # (48, 48, 3)
            f = np.cross(edge[i], edge[j]) @ d.reshape(-1, 3).T / np.sum(d * d, -1).ravel()**1.5
            total += np.sum(f.reshape(48, 48) * np.outer(w, w))
    assert abs(writhe_polygon(P) - total / (4 * np.pi)) < 1e-9


def test_writhe_with_given_tangent_matches_spectral_tangent():
    X, L = resample_equal_arclength(thesis(grid(512)), 256)
    cf = curve_frame(X)
    assert abs(writhe(X, T=cf.frame[:, 0, :], L=L) - writhe(X)) < 1e-12
    assert abs(writhe(X) - (-0.9392785800)) < 1e-9      # theory 3.5: about -0.94


# --- linking number -----------------------------------------------------------------------------
@pytest.mark.parametrize("curve,lk", [(thesis, -1), (torus_knot, 3)])
def test_link_of_smooth_frame_is_integer(curve, lk):
    X, L = resample_equal_arclength(curve(grid(1024)), 256)
    cf = curve_frame(X)
    assert abs(link(cf.omega, cf.L, X) - lk) < 1e-6
    # two extra turns of the frame about T add 2 to the twist and to the link
    _, omega = rotate_gauge(cf.psi, cf.omega, 0.0, cf.L, turns=2)
    assert abs(total_twist(omega, cf.L) - total_twist(cf.omega, cf.L) - 2) < 1e-12
    assert abs(link(omega, cf.L, X) - lk - 2) < 1e-6


def hopf(n, offset=1.0):
    """Two unit circles, in the planes z = 0 and y = 0, each through the other's centre."""
    a = grid(n)
    ring = np.stack([np.cos(a), np.sin(a), 0 * a], axis=-1)
    return ring, np.stack([offset + np.cos(a), 0 * a, np.sin(a)], axis=-1)


def torus_link(n, q=2):
    """The (2, 2q) torus link: two (1, q) curves on a torus, half a turn apart; |Lk| = q."""
    a = grid(n)
    out = []
    for c in (0.0, np.pi):
        r = 2.0 + np.cos(q * a + c)
        out.append(np.stack([r * np.cos(a), r * np.sin(a), np.sin(q * a + c)], axis=-1))
    return out


@pytest.mark.parametrize("pair, lk", [(hopf(64), -1), (hopf(64, 0.5), -1), (torus_link(96), -2),
                                      (torus_link(128, 3), -3)])
def test_linking_number_of_links_is_their_integer(pair, lk):
    """The polygon sum is exact (an integer to round-off at any N); the trapezoid rule of the
    Gauss integral converges to it spectrally; Lk(a, b) = Lk(b, a) = -Lk(a, reversed b)."""
    X1, X2 = pair
    assert abs(linking_number_polygon(X1, X2) - lk) < 1e-10
    assert abs(linking_number(X1, X2) - lk) < 1e-8
    assert abs(linking_number(X2, X1) - lk) < 1e-8
    assert abs(linking_number(X1, X2[::-1]) + lk) < 1e-8


def test_separate_rings_have_linking_number_zero():
    X1, X2 = hopf(64, offset=2.5)
    assert abs(linking_number_polygon(X1, X2)) < 1e-12
    assert abs(linking_number(X1, X2)) < 1e-10


def test_linking_number_of_a_ribbon_is_twist_plus_writhe():
    """Calugareanu: the curve and its frame-shifted copy X + eps U link Tw + Wr times, with the
    sign conventions of writhe() (theory 5.6): -1 for the thesis curve's own frame, +1 more
    for each extra turn of the frame."""
    X, L = resample_equal_arclength(thesis(grid(2048)), 512)
    cf = curve_frame(X)
    for turns in (0, 2):
        _, omega = rotate_gauge(cf.psi, cf.omega, 0.0, cf.L, turns=turns)
        u = np.cos(grid(512) * turns)[:, None] * cf.frame[:, 1] \
            + np.sin(grid(512) * turns)[:, None] * cf.frame[:, 2]
        lk = link(omega, cf.L, X)
        assert abs(lk - (-1 + turns)) < 1e-6
        assert abs(linking_number_polygon(X, X + 0.05 * u) - lk) < 1e-9


def test_min_separation_of_two_filaments():
    X1, X2 = random_curve(1, 300), random_curve(2, 250) + [0.5, 0.0, 0.0]
    expected = min(brute_force(X1, 20, True), brute_force(X2, 20, True),
                   np.linalg.norm(X1[:, None] - X2[None], axis=-1).min())
    assert min_separation([X1, X2], 20) == pytest.approx(expected, rel=1e-14)


# --- separations --------------------------------------------------------------------------------
def random_curve(seed, n, modes=6):
    rng = np.random.default_rng(seed)
    t = grid(n)
    k = np.arange(1, modes + 1)
    c = rng.normal(size=(2, 3, modes)) / k
    return (np.cos(np.outer(t, k)) @ c[0].T + np.sin(np.outer(t, k)) @ c[1].T)


def brute_force(X, exclude, closed):
    n = len(X)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    gap = np.abs(i - j)
    if closed:
        gap = np.minimum(gap, n - gap)
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    return d[gap > exclude].min()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("closed", [True, False])
@pytest.mark.parametrize("n,exclude", [(300, 20), (257, 3), (200, 0), (48, 5)])
def test_min_nonlocal_distance_equals_brute_force(seed, closed, n, exclude):
    X = random_curve(seed, n)
    assert min_nonlocal_distance(X, exclude, closed) == pytest.approx(
        brute_force(X, exclude, closed), rel=1e-14)


def test_min_nonlocal_distance_of_pinched_loop():
    """A figure-eight whose two strands pass 0.05 apart at its centre (t = pi/2, 3 pi/2)."""
    t = grid(400)
    X = np.stack([np.cos(t), np.sin(2 * t), 0.025 * np.sin(t)], axis=-1)
    d = min_nonlocal_distance(X, exclude=20)
    assert d == pytest.approx(brute_force(X, 20, True), rel=1e-14)
    assert 0.04 < d <= 0.05 + 1e-12


def test_min_nonlocal_distance_without_eligible_pairs_is_inf():
    X = random_curve(0, 40)
    assert min_nonlocal_distance(X, exclude=20) == np.inf
    assert min_nonlocal_distance(X, exclude=39, closed=False) == np.inf


def test_min_distance_between_filaments():
    X1, X2 = random_curve(1, 300), random_curve(2, 250) + [0.5, 0.0, 0.0]
    expected = np.linalg.norm(X1[:, None] - X2[None], axis=-1).min()
    assert min_distance_between(X1, X2) == pytest.approx(expected, rel=1e-14)
