"""Self-contact of a rod: the neighbour search against brute force, forces as the gradient of the
contact potential, Newton's third law, the thesis law's piecewise form, and independence of the
Verlet list's rebuild schedule."""

from __future__ import annotations

import numpy as np
import pytest

from filvtk import jit
from filvtk.effects.contact import ContactForce, RampLaw, ThesisLaw, contact_pairs, index_gap
from filvtk.schema import Params


def random_curve(n: int, seed: int, modes: int = 4, scale: float = 1.0) -> np.ndarray:
    """A smooth random closed curve sampled at n points (self-approaching, knotted or not)."""
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * np.arange(n) / n
    k = np.arange(1, modes + 1)
    coef = rng.normal(size=(3, 2, modes)) / k
    return scale * (np.cos(np.outer(a, k)) @ coef[:, 0].T + np.sin(np.outer(a, k)) @ coef[:, 1].T)


def brute_pairs(X: np.ndarray, cutoff: float, exclude: int) -> set[tuple[int, int]]:
    n = len(X)
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    i, j = np.nonzero(np.triu(d <= cutoff, 1))
    keep = index_gap(i, j, n) > exclude
    return set(zip(i[keep].tolist(), j[keep].tolist(), strict=True))


@pytest.fixture(params=["compiled", "kdtree"])
def search(request, monkeypatch):
    """The neighbour search of contact_pairs: the compiled cell list (with numba) or the k-d
    tree (without)."""
    if request.param == "compiled" and not jit.enabled():
        pytest.skip("numba not installed or switched off")
    if request.param == "kdtree":
        monkeypatch.setattr(jit, "_ENABLED", False)
    return request.param


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [64, 300])
def test_neighbour_search_matches_brute_force(seed, n, search):
    X = random_curve(n, seed)
    spacing = np.median(np.linalg.norm(np.diff(X, axis=0), axis=1))
    for cutoff, exclude in [(10 * spacing, 20), (25 * spacing, 5), (3 * spacing, 0)]:
        pairs = contact_pairs(X, cutoff, exclude)
        assert set(map(tuple, pairs.tolist())) == brute_pairs(X, cutoff, exclude)
        assert np.all(pairs[:, 0] < pairs[:, 1])
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        assert np.array_equal(order, np.arange(len(pairs)))      # sorted by (i, j)


def make_contact(law="ramp", **kw) -> Params:
    """A resolved [effects.contact] table: the defaults, then ``kw``."""
    defaults = {name: key.default for name, key in ContactForce.keys.items()}
    return Params({"enabled": True, **defaults, "law": law, **kw})


@pytest.mark.parametrize("law", ["ramp", "thesis"])
def test_force_is_minus_gradient_of_the_potential(law):
    n, length = 128, 2 * np.pi
    X = random_curve(n, seed=3, scale=0.5)
    spec = make_contact(law, distance=40, cutoffs=((40.0, 1e-9), (25.0, 1e-8)))
    contact = ContactForce(spec, n, length)
    res = contact.evaluate(X)
    assert res.pairs > 50
    rng = np.random.default_rng(1)
    for _ in range(3):
        v = rng.normal(size=X.shape)
        eps = 1e-6
        up = ContactForce(spec, n, length).evaluate(X + eps * v).energy
        dn = ContactForce(spec, n, length).evaluate(X - eps * v).energy
        directional = (up - dn) / (2 * eps)
        # U = sum_{i<j} phi ds^2 and g = -dU/dX per unit length: dU = -sum_i g_i . dX_i ds
        assert directional == pytest.approx(-np.sum(res.force * v) * contact.ds, rel=1e-6)


def test_pair_forces_cancel_and_are_central():
    n = 200
    X = random_curve(n, seed=5, scale=0.6)
    contact = ContactForce(make_contact(distance=30), n, 4.0)
    res = contact.evaluate(X)
    assert res.pairs > 20
    scale = np.abs(res.force).max()
    assert np.abs(res.force.sum(axis=0)).max() < 1e-12 * scale * n        # no net force
    torque = np.cross(X, res.force).sum(axis=0)
    assert np.abs(torque).max() < 1e-12 * scale * n                        # no net torque


def test_thesis_law_piecewise_mollifier():
    law = ThesisLaw(10.0, [(8.0, 0.1), (12.0, 0.005)])
    d = np.array([5.0, 7.999, 8.0, 11.0, 11.999, 12.0, 20.0])
    force, phi = law.force_potential(d)
    expected = np.array([0.1, 0.1, 0.005, 0.005, 0.005, 0.0, 0.0]) * d**-9.0
    np.testing.assert_allclose(force, expected, rtol=1e-14)
    # phi = int_d^inf M(x) x^-9 dx: continuous at the cut-offs, zero beyond the last
    lo, hi = law.force_potential(np.array([8.0 - 1e-9, 8.0 + 1e-9]))[1]
    assert lo == pytest.approx(hi, rel=1e-7)
    assert phi[-2:].tolist() == [0.0, 0.0]
    assert phi[3] == pytest.approx(0.005 * (11.0**-8 - 12.0**-8) / 8, rel=1e-12)
    # -phi' = F (central difference)
    x, h = np.array([10.0, 6.0]), 1e-5
    dphi = (law.force_potential(x + h)[1] - law.force_potential(x - h)[1]) / (2 * h)
    np.testing.assert_allclose(-dphi, law.force_potential(x)[0], rtol=1e-7)


def test_ramp_law_holds_its_form():
    law = RampLaw(100.0, 0.25, 0.025)
    force, phi = law.force_potential(np.array([0.05, 0.2, 0.25]))
    np.testing.assert_allclose(force, [100 / 0.025 * 0.2, 100 / 0.025 * 0.05, 0.0])
    np.testing.assert_allclose(phi, [0.5 * 4000 * 0.04, 0.5 * 4000 * 0.0025, 0.0])


def test_result_does_not_depend_on_the_verlet_rebuild_schedule():
    n = 256
    X0 = random_curve(n, seed=7, scale=0.7)
    rng = np.random.default_rng(2)
    drift = 0.002 * rng.normal(size=X0.shape)
    spec = make_contact(distance=12)
    stale = ContactForce(spec, n, 2 * np.pi)
    for step in range(30):
        X = X0 + step * drift
        fresh = ContactForce(spec, n, 2 * np.pi).evaluate(X)
        kept = stale.evaluate(X)
        assert np.array_equal(fresh.force, kept.force)      # bitwise
        assert fresh.energy == kept.energy
    assert 1 < stale.rebuilds < 30                           # the list was reused and rebuilt


# --- several rods ---------------------------------------------------------------------------------
def brute_rod_pairs(X: np.ndarray, cutoff: float, exclude: int, rods: int) -> set:
    n = len(X) // rods
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    i, j = np.nonzero(np.triu(d <= cutoff, 1))
    same = i // n == j // n
    keep = ~same | (index_gap(i % n, j % n, n) > exclude)
    return set(zip(i[keep].tolist(), j[keep].tolist(), strict=True))


@pytest.mark.parametrize("seed", range(4))
def test_pairs_of_several_rods_match_brute_force(seed, search):
    """Nodes of one rod are excluded by their index distance; nodes of two rods never are."""
    rods, n = 3, 80
    X = np.concatenate([random_curve(n, seed + 10 * k, scale=0.5) for k in range(rods)])
    spacing = np.median(np.linalg.norm(np.diff(X[:n], axis=0), axis=1))
    for cutoff, exclude in [(10 * spacing, 20), (25 * spacing, 5)]:
        pairs = contact_pairs(X, cutoff, exclude, rods)
        expected = brute_rod_pairs(X, cutoff, exclude, rods)
        assert set(map(tuple, pairs.tolist())) == expected
        assert any(a // n != b // n and a % n == b % n for a, b in expected)  # index gap 0
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        assert np.array_equal(order, np.arange(len(pairs)))


def test_search_of_rods_far_apart_and_of_a_non_finite_point(search):
    """Two rods 1e4 apart (a box of too many cells for a table: the binary search) find their
    own pairs only, and so do they spread over 1e17 cut-offs (larger cells); a point that is
    not finite is a ValueError (the rod then stops as unstable), not a wrong list."""
    n = 100
    X = np.concatenate([random_curve(n, 3), random_curve(n, 4) + [1e4, 0.0, 5e3]])
    spacing = np.median(np.linalg.norm(np.diff(X[:n], axis=0), axis=1))
    pairs = contact_pairs(X, 10 * spacing, 5, 2)
    assert set(map(tuple, pairs.tolist())) == brute_rod_pairs(X, 10 * spacing, 5, 2)
    assert len(pairs) and np.all(pairs[:, 0] // n == pairs[:, 1] // n)
    Y = X.copy()
    Y[n:] *= 1e12                                     # spread over 1e17 cut-offs
    assert set(map(tuple, contact_pairs(Y, 10 * spacing, 5, 2).tolist())) == \
        brute_rod_pairs(Y, 10 * spacing, 5, 2)
    X[7, 1] = np.nan
    with pytest.raises(ValueError):
        contact_pairs(X, 10 * spacing, 5, 2)


def test_rods_of_different_lengths_feel_minus_the_gradient_without_net_force():
    """g_i = sum_j F n ds_j and U = sum phi ds_i ds_j: ds_i g_i = -dU/dX_i for rods of different
    spacings, and the forces cancel (sum_i g_i ds_i = 0)."""
    n, lengths = 96, np.array([3.0, 4.5])
    X = np.concatenate([random_curve(n, 3, scale=0.5), random_curve(n, 4, scale=0.5)])
    spec = make_contact(distance=30)
    res = ContactForce(spec, n, lengths).evaluate(X)
    assert res.pairs > 50
    ds = np.repeat(lengths / n, n)[:, None]
    rng = np.random.default_rng(3)
    v = rng.normal(size=X.shape)
    eps = 1e-6
    up = ContactForce(spec, n, lengths).evaluate(X + eps * v).energy
    dn = ContactForce(spec, n, lengths).evaluate(X - eps * v).energy
    assert (up - dn) / (2 * eps) == pytest.approx(-np.sum(res.force * v * ds), rel=1e-6)
    net = (res.force * ds).sum(axis=0)
    assert np.abs(net).max() < 1e-12 * np.abs(res.force).max() * n


def coaxial_rings(n: int, gap: float) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    ring = np.stack([np.cos(a), np.sin(a), 0 * a], axis=1)
    return np.concatenate([ring, ring + [0.0, 0.0, gap]])


def test_radius_keeps_the_force_law_in_length_units_at_every_n():
    """Two coaxial unit rings 0.1 apart.  In grid spacings (distance = 10 ds) the contact range
    changes with N and so does the force; with radius = 0.1 (range 0.2 at every N, the same
    peak force stiffness * distance) the force density converges as N grows."""
    grid_mode, length_mode = [], []
    for n in (128, 256, 512):
        X = coaxial_rings(n, 0.1)
        for table, out in ((make_contact(), grid_mode), (make_contact(radius=0.1), length_mode)):
            res = ContactForce(table, n, [2 * np.pi, 2 * np.pi]).evaluate(X)
            out.append(-res.force[0, 2])          # the push on ring 0, the same at every node
    assert grid_mode[0] > 2 * grid_mode[1] > 4 * grid_mode[2] > 0   # range 10 ds: it shrinks
    # the limit: the integral over the other ring of F = K distance (1 - d / 2r) along n_z
    s = np.linspace(-0.2, 0.2, 400001)
    d = np.sqrt(0.01 + (2 * np.sin(s / 2)) ** 2)
    push = np.trapezoid(np.maximum(100 * 10 * (1 - d / 0.2), 0) * 0.1 / d, s)
    np.testing.assert_allclose(length_mode, push, rtol=5e-3)     # 90.67, 90.10, 90.22 (90.24)
    assert length_mode[2] == pytest.approx(push, rel=3e-4)


def test_radius_fixes_the_excluded_arclength():
    """With radius, exclude counts units of 2 radius / distance: the same arclength at every
    N (20 units of 0.02 = 0.4 of arclength: 8, 16, 32 nodes at N = 128, 256, 512)."""
    for n, points in ((128, 8), (256, 16), (512, 32)):
        c = ContactForce(make_contact(radius=0.1), n, 2 * np.pi)
        assert c.exclude == points == int(np.floor(0.4 / (2 * np.pi / n)))
        assert c.cutoff == pytest.approx(0.2)


@pytest.mark.slow
def test_a_twisted_ring_settles_at_the_same_writhe_at_every_n_with_radius():
    """The case of issue 16: a twisted ring (Tw = 3, A = C = 1, drag 1, dt = 0.0005) with
    contact in grid spacings settles at Wr = 0.4643 at N = 64 and 1.11 at N = 128 (the rod
    halves its thickness).  With radius = 5 ds(N = 64) (the N = 64 rod, 2 radius over 10 grid
    spacings at N = 64, 20 at 128) it is the same rod at both N: Wr(2.4) = 0.4619 and 0.4624,
    energies 27.8509, 27.8506, closest distant strands 0.9629, 0.9631."""
    from filvtk.scene import scene_from_dict
    from filvtk.simulation import Simulation

    def settled(n: int):
        scene = scene_from_dict({
            "model": "kirchhoff", "grid": {"points": n},
            "time": {"dt": 0.0005, "end": 2.4, "scheme": "sbdf3"},
            "filament": [{"shape": "circle", "radius": 1.0, "twist": {"total": 3.0},
                          "perturbation": {"mode": 2, "amplitude": 0.01}}],
            "physics": {"drag": {"translational": 1.0, "rotational": 1.0}},
            "effects": {"contact": {"radius": 5 * 2 * np.pi / 64}},
            "output": {"every": 1.2}})
        return list(Simulation(scene, progress=False).frames())[-1].diagnostics

    coarse, fine = settled(64), settled(128)
    assert 0.45 < coarse["writhe"] < 0.47
    assert fine["writhe"] == pytest.approx(coarse["writhe"], abs=2e-3)
    assert fine["energy"] == pytest.approx(coarse["energy"], rel=1e-4)
    assert fine["min_separation"] == pytest.approx(coarse["min_separation"], abs=2e-3)


@pytest.mark.parametrize(("contact", "message"), [
    ({"exclude": 32}, "fewer than grid.points / 2 = 32"),
    ({"radius": 10.0}, "with radius 10: 407 grid points"),
])
def test_an_exclusion_of_the_whole_ring_is_a_scene_error(contact, message):
    """With one rod, exclude >= N/2 leaves no pair: contact would silently do nothing."""
    from filvtk.errors import SceneError
    from filvtk.scene import scene_from_dict
    from filvtk.simulation import Simulation

    def scene(table):
        return scene_from_dict({
            "model": "kirchhoff", "grid": {"points": 64},
            "time": {"dt": 0.005, "end": 0.01, "scheme": "sbdf3"},
            "filament": [{"shape": "circle", "radius": 1.0,
                          "twist": {"total": 2.0, "profile": "uniform"}}],
            "physics": {"drag": {"translational": 10.0, "rotational": 10.0}},
            "effects": {"contact": table}, "output": {"every": 0.005}})

    with pytest.raises(SceneError, match=message) as err:
        Simulation(scene(contact), progress=False)
    assert err.value.key == "effects.contact.exclude"
    Simulation(scene({"exclude": 31}), progress=False)        # one pair apart is enough
