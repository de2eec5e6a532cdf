"""[[effects.obstacle]]: rigid planes and spheres with the ramp law.  Against exact answers: a ring
pushed onto a wall comes to rest on the allowed side at d_c - f / K, with the wall's total force
balancing the body force; a ring pushed onto a sphere wraps around it at the distance, height and
tension that the force balance of a circle on a sphere gives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from filvtk.errors import SceneError, UnstableRun
from filvtk.scene import scene_from_dict
from filvtk.simulation import Simulation


def scene(filament, obstacles, force, points=64, end=4.0, every=0.5, eta1=1.0, dt=2e-3):
    return scene_from_dict({
        "model": "kirchhoff", "grid": {"points": points},
        "time": {"dt": dt, "end": end, "scheme": "sbdf3"}, "filament": [filament],
        "physics": {"drag": {"translational": eta1, "rotational": 1.0}},
        "effects": {"body_force": {"force": list(force)}, "obstacle": obstacles},
        "output": {"every": every}})


def frames(sc):
    return list(Simulation(sc, progress=False).frames())


def circle_in_plane(normal, centre) -> dict:
    """A unit circle about ``centre`` in the plane normal to ``normal`` (a fourier shape)."""
    n = np.asarray(normal) / np.linalg.norm(normal)
    e1 = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return {"shape": "fourier", **{c: [float(centre[i]), float(e1[i]), float(e2[i])]
                                    for i, c in enumerate("xyz")}}


@pytest.mark.parametrize("normal", [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0]])
def test_a_ring_pushed_onto_a_wall_comes_to_rest_on_it(normal):
    """A twisted ring (Tw = 3) 0.3 above a plane and parallel to it, pushed along -normal by
    f = 1 per unit length: it comes to rest (velocity -> 0) lying on the plane with every
    point at d = d_c - f / K = 0.06 - 1 / 200 from it, and the wall's total force is f L."""
    n = np.asarray(normal) / np.linalg.norm(normal)
    point = [0.1, 0.2, -0.4]
    ring = {**circle_in_plane(n, np.asarray(point) + 0.3 * n), "twist": {"total": 3.0}}
    wall = {"kind": "plane", "point": point, "normal": normal, "rod_radius": 0.06,
            "stiffness": 200.0}
    out = frames(scene(ring, [wall], -n))
    last = out[-1]
    X = last.filaments[0]["X"]
    d = (X - point) @ n
    assert d.min() > 0                                           # the allowed side
    speed = [np.abs(f.filaments[0]["velocity"]).max() for f in out]
    assert speed[-1] < 1e-6 * speed[0]                           # at rest
    np.testing.assert_allclose(d, 0.06 - 1.0 / 200.0, atol=1e-7)
    total = np.array([last.diagnostics[f"obstacle_force_{c}"] for c in "xyz"])
    np.testing.assert_allclose(total, 2 * np.pi * n, atol=1e-7)   # balances f L
    energy = np.array([f.diagnostics["energy"] for f in out])
    assert np.all(np.diff(energy) <= 1e-12 * abs(energy[0]))
    g = last.filaments[0]["obstacle_force"]
    np.testing.assert_allclose(g, np.outer(np.full(len(g), 1.0), n), atol=1e-7)


def test_a_ring_pushed_onto_a_sphere_wraps_around_it():
    """An untwisted unit ring above a sphere of radius 1.25, centred on its axis and pushed
    down: it comes to rest around the sphere, a horizontal circle of radius 1 with every point
    at the same distance D from the centre.  The force balance of the circle gives D:
    the push g_n = K (d_c - (D - R_s)) along the normal holds f vertically,
    g_n h / D = f with h = sqrt(D^2 - 1); and the ring's tension holds the push's horizontal
    part, Lambda = f / h."""
    f, K, dc, Rs = 1.0, 100.0, 0.05, 1.25
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 1.0]}
    ball = {"kind": "sphere", "center": [0.0, 0.0, 0.0], "radius": Rs, "rod_radius": dc,
            "stiffness": K}
    out = frames(scene(ring, [ball], [0.0, 0.0, -f], end=8.0))
    X = out[-1].filaments[0]["X"]
    D = brentq(lambda D: K * (dc - (D - Rs)) * np.sqrt(D * D - 1.0) / D - f, Rs, Rs + dc)
    h = np.sqrt(D * D - 1.0)
    r = np.linalg.norm(X, axis=1)
    np.testing.assert_allclose(r, D, atol=1e-7)                  # wraps around the sphere
    np.testing.assert_allclose(X[:, 2], h, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(X[:, :2], axis=1), 1.0, atol=1e-7)
    d = out[-1].diagnostics
    assert d["obstacle_force_z"] == pytest.approx(2 * np.pi * f, rel=1e-7)
    assert abs(d["obstacle_force_x"]) + abs(d["obstacle_force_y"]) < 1e-6 * 2 * np.pi * f
    assert d["max_tension"] == pytest.approx(f / h, rel=1e-6)
    speed = [np.abs(fr.filaments[0]["velocity"]).max() for fr in out]
    assert speed[-1] < 1e-6 * speed[0]


def test_a_rod_pushed_harder_than_the_wall_holds_stops_the_run():
    """The ramp holds a pressing force up to K d_c per unit length (here 100 x 0.05 = 5)."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.1]}
    wall = {"kind": "plane", "rod_radius": 0.05, "stiffness": 100.0}
    sim = Simulation(scene(ring, [wall], [0.0, 0.0, -8.0], end=1.0), progress=False)
    with pytest.raises(UnstableRun, match="obstacle"):
        list(sim.frames())


def test_several_obstacles_sum_their_forces():
    """A ring resting on a floor under a far ceiling: two obstacles, one instance each, their
    columns summed (the ceiling adds nothing)."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.1]}
    floor = {"kind": "plane", "rod_radius": 0.06, "stiffness": 200.0}
    ceiling = {"kind": "plane", "point": [0.0, 0.0, 3.0], "normal": [0.0, 0.0, -1.0]}
    sim = Simulation(scene(ring, [floor, ceiling], [0.0, 0.0, -1.0], end=4.0), progress=False)
    assert [e.name for e in sim.model.effects] == ["obstacle", "obstacle", "body_force"]
    last = list(sim.frames())[-1]
    assert last.diagnostics["obstacle_force_z"] == pytest.approx(2 * np.pi, rel=1e-7)


@pytest.mark.parametrize("table, match", [
    ({"point": [0, 0, 0]}, "kind.*missing"),
    ({"kind": "sphere", "normal": [0, 0, 1]}, "normal.*for kind 'plane' only"),
    ({"kind": "plane", "radius": 2.0}, "radius.*for kind 'sphere' only"),
    ({"kind": "plane", "normal": [0, 0, 0]}, "must not be zero"),
    ({"kind": "cube"}, "must be one of"),
])
def test_obstacle_tables_are_checked(table, match):
    with pytest.raises(SceneError, match=match):
        scene({"shape": "circle"}, [table], [0.0, 0.0, -1.0])


def test_an_obstacle_table_is_resolved_with_its_kind_keys_only():
    sc = scene({"shape": "circle"}, [{"kind": "sphere"}, {"kind": "plane"}], [0, 0, -1])
    sphere, plane = sc.data["effects"]["obstacle"]
    assert {"center", "radius"} <= set(sphere) and not {"point", "normal"} & set(sphere)
    assert plane["normal"] == [0.0, 0.0, 1.0] and "radius" not in plane


def test_the_schemes_explicit_decay_limits_are_the_known_ones():
    """The largest lambda dt at which a scheme's explicit part keeps u' = -lambda u bounded:
    sbdf1 2, sbdf2 4/3, sbdf3 20/21, sbdf4 32/45, cnab2 1 (root -1 of the characteristic
    polynomial), rk4 2.7853 (R(-x) = 1); leapfrog grows at any step; a variable-step scheme
    does not say."""
    from filvtk.timesteppers import get_scheme

    known = {"sbdf1": 2.0, "sbdf2": 4 / 3, "sbdf3": 20 / 21, "sbdf4": 32 / 45, "cnab2": 1.0,
             "mcnab2": 1.0, "rk4": 2.785293563405282, "cnlf": 0.0}
    for name, value in known.items():
        assert get_scheme(name).explicit_decay_limit() == pytest.approx(value, rel=1e-8), name
    assert get_scheme("vsbdf2").explicit_decay_limit() is None


def test_a_wall_stiffer_than_the_step_holds_is_a_scene_error():
    """The push is explicit: K dt / eta1 above half the scheme's limit threw the ring off the
    wall or made it chatter, and the run ended "ok" (K = 3e4, dt = 1e-3, eta1 = 10: rate 3
    against sbdf2's 4/3; the ring rested at z = 0.199 instead of d_c - f / K = 0.09997).  Now a
    scene error naming the stiffness and what is allowed; half the limit (rate 0.6) comes to
    rest at d_c - f / K, and time.dt = "auto" takes any stiffness."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.05]}
    base = {"model": "kirchhoff", "grid": {"points": 64},
            "time": {"dt": 1e-3, "end": 0.1, "scheme": "sbdf2"}, "filament": [ring],
            "physics": {"drag": {"translational": 10.0, "rotational": 10.0}},
            "effects": {"body_force": {"force": [0.0, 0.0, -1.0]},
                        "obstacle": [{"kind": "plane", "rod_radius": 0.1, "stiffness": 3e4}]},
            "output": {"every": 0.05}}
    with pytest.raises(SceneError) as err:
        Simulation(scene_from_dict(base), progress=False)
    assert err.value.key == "effects.obstacle[0].stiffness" and err.value.value == 3e4
    assert "stiffness <= 6.67e+03" in str(err.value) and 'time.dt = "auto"' in str(err.value)
    held = frames(scene_from_dict(base, overrides={"effects.obstacle.0.stiffness": 6000.0}))
    np.testing.assert_allclose(held[-1].filaments[0]["X"][:, 2], 0.1 - 1.0 / 6000.0,
                               atol=1e-6)
    adaptive = scene_from_dict(base, overrides={"time.dt": "auto"})
    np.testing.assert_allclose(frames(adaptive)[-1].filaments[0]["X"][:, 2],
                               0.1 - 1.0 / 3e4, atol=1e-6)


@pytest.mark.parametrize("dt", [1e-3, "auto"])
def test_a_rod_through_a_small_sphere_between_two_checks_stops_the_run(dt):
    """A ring pushed by f = 100 onto a bead of radius 0.03 that holds 2: it goes through.  The
    run stopped only when a check (every 8 steps) found a node inside, and a node that went in
    and out between two checks, or an adaptive step that jumped over the bead, ended "ok" with
    the ring at z = -2 through it.  Now the obstacle is checked after every accepted step,
    with the straight path of each node from the last step's state."""
    ring = {"shape": "circle", "radius": 1.0}
    bead = {"kind": "sphere", "center": [1.0, 0.0, -0.52], "radius": 0.03, "rod_radius": 0.01,
            "stiffness": 200.0}
    sc = scene_from_dict({
        "model": "kirchhoff", "grid": {"points": 64},
        "time": {"dt": dt, "end": 0.2, "scheme": "sbdf2"}, "filament": [ring],
        "physics": {"drag": {"translational": 10.0, "rotational": 10.0}},
        "effects": {"body_force": {"force": [0.0, 0.0, -100.0]}, "obstacle": [bead]},
        "output": {"every": 0.1}})
    with pytest.raises(UnstableRun, match="passed .* through the surface"):
        frames(sc)


@pytest.mark.parametrize("kind, key, value", [
    ("sphere", "radius", 1e20), ("sphere", "center", [0.0, 0.0, -1e20]),
    ("plane", "point", [0.0, 0.0, 1e18])])
def test_an_obstacle_too_large_to_resolve_its_distances_is_a_scene_error(kind, key, value):
    """|X - c| - R of a sphere of radius 1e20 is rounding (2e4): it pushed a ring 0.3 away
    from it up with 126 per unit length, exit 0.  Sizes whose rounding exceeds 1 % of the
    range are refused, naming the key; a sphere of 1e12 still acts as the plane it is there."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.3]}
    big = {"kind": kind, "rod_radius": 0.1, "stiffness": 200.0,
           **({"radius": 1e20, "center": [0.0, 0.0, -1e20]} if kind == "sphere" else {}),
           key: value}
    if key == "center":
        big["radius"] = 1.0
    with pytest.raises(SceneError) as err:
        Simulation(scene(ring, [big], [0.0, 0.0, -1.0]), progress=False)
    assert err.value.key == f"effects.obstacle[0].{key}" and "resolved to" in str(err.value)
    plane = {"kind": "sphere", "center": [0.0, 0.0, -1e12], "radius": 1e12, "rod_radius": 0.1,
             "stiffness": 200.0}
    out = frames(scene(ring, [plane], [0.0, 0.0, -1.0], end=2.0, every=1.0))
    np.testing.assert_allclose(out[-1].filaments[0]["X"][:, 2], 0.1 - 1.0 / 200.0, atol=2e-3)


@pytest.mark.parametrize("normal", [[0.0, 0.0, 1e-200], [1e-170, 1e-170, 0.0]])
def test_a_normal_whose_length_is_out_of_range_is_refused(normal):
    """[0, 0, 1e-200] is not zero but its length underflows: the normalised normal was NaN and
    the run said the initial state fails (energy = nan) or "reduce time.dt"."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.3]}
    with pytest.raises(SceneError, match=r"effects.obstacle\[0\].normal = .*must not be zero"):
        scene(ring, [{"kind": "plane", "normal": normal, "rod_radius": 0.1}], [0, 0, -1.0])


def test_an_empty_list_of_obstacles_is_said_to_be_empty():
    with pytest.raises(SceneError, match="must be a non-empty list of tables"):
        scene({"shape": "circle"}, [], [0.0, 0.0, -1.0])


def test_an_adaptive_run_onto_a_wall_is_not_stopped_by_a_rejected_trial_step():
    """The check sees accepted states only: an adaptive run whose rejected trial steps went
    through the wall (the review's case: a ring 0.5 above a plane of range 0.02) runs to its
    end and rests on the wall at d_c - f / K."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.5]}
    sc = scene_from_dict({
        "model": "kirchhoff", "grid": {"points": 64},
        "time": {"dt": "auto", "end": 1.0, "scheme": "sbdf2"}, "filament": [ring],
        "effects": {"body_force": {"force": [0.0, 0.0, -1.0]},
                    "obstacle": [{"kind": "plane", "rod_radius": 0.02, "stiffness": 1e4}]},
        "output": {"every": 0.1}})
    out = frames(sc)
    assert out[-1].time == pytest.approx(1.0)
    np.testing.assert_allclose(out[-1].filaments[0]["X"][:, 2], 0.02 - 1e-4, atol=1e-5)


def test_leapfrog_with_an_obstacle_and_the_key_of_a_later_table_are_said():
    """cnlf's leapfrog grows an explicit push at any step (K = 200 died at t = 2.5 with "energy
    rose ... reduce time.dt"): a scene error naming the obstacle.  An error of the second table
    names [1] when the first is disabled (it counted the enabled tables only)."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.3]}
    wall = {"kind": "plane", "rod_radius": 0.1, "stiffness": 200.0}
    sc = scene_from_dict({
        "model": "kirchhoff", "grid": {"points": 64},
        "time": {"dt": 1e-3, "end": 0.01, "scheme": "cnlf"}, "filament": [ring],
        "effects": {"obstacle": [wall]}, "output": {"every": 0.01}})
    with pytest.raises(SceneError, match="grows an explicit push at any step") as err:
        Simulation(sc, progress=False)
    assert err.value.key == "effects.obstacle[0].kind"
    off = {**wall, "enabled": False}
    big = {"kind": "sphere", "center": [0.0, 0.0, -1e20], "radius": 1e20, "rod_radius": 0.1}
    with pytest.raises(SceneError) as err:
        Simulation(scene(ring, [off, big], [0.0, 0.0, -1.0]), progress=False)
    assert err.value.key == "effects.obstacle[1].radius"
