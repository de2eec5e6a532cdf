"""Several rods in one Kirchhoff scene: each [[filament]] its own rod, evaluated on its own
without effects (as if alone), contact between the rods, per-rod diagnostics and the
pairwise linking numbers in the output, and the Hopf link of examples/linked_rings.toml."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES

from filvtk import invariants
from filvtk.mesh import centerline_mesh
from filvtk.output.diagnostics import read_diagnostics_csv
from filvtk.scene import load_scene, scene_from_dict
from filvtk.simulation import Simulation, run

RING = {"shape": "circle", "radius": 1.0, "twist": {"total": 3.0},
        "perturbation": {"mode": 2, "amplitude": 0.05}}
ELLIPSE = {"shape": "ellipse", "axes": [1.3, 0.7], "center": [4.0, 0.0, 0.0],
           "twist": {"total": 1.0, "profile": "sine"}}


def rods_scene(filaments, effects=None, points=64, dt=1e-3, end=0.2, every=0.05):
    data = {"model": "kirchhoff", "grid": {"points": points},
            "time": {"dt": dt, "end": end, "scheme": "sbdf3"}, "filament": filaments,
            "physics": {"drag": {"translational": 5.0, "rotational": 5.0}},
            "output": {"every": every, "checkpoint_every": every}}
    if effects:
        data["effects"] = effects
    return scene_from_dict(data)


def frames(scene):
    return list(Simulation(scene, progress=False).frames())


def test_rods_without_effects_evolve_as_each_alone():
    """Without effects nothing couples the rods: each follows its own single-rod run, to the
    tolerance of the multistep start (its collocation iterates until the change is below 1e-12
    of the largest component of the whole state; afterwards every step is the same
    arithmetic)."""
    both = frames(rods_scene([RING, ELLIPSE]))
    alone = [frames(rods_scene([f])) for f in (RING, ELLIPSE)]
    for k in range(2):
        for fb, fa in zip(both, alone[k], strict=True):
            for name in ("X", "velocity", "twist", "kappa1"):
                np.testing.assert_allclose(fb.filaments[k][name], fa.filaments[0][name],
                                           rtol=0, atol=1e-11, err_msg=f"{k} {name}")
            assert fb.diagnostics["total_twist"][k] == pytest.approx(
                fa.diagnostics["total_twist"], abs=1e-12)
            assert fb.diagnostics["writhe"][k] == pytest.approx(fa.diagnostics["writhe"],
                                                                abs=1e-11)
    d = both[-1].diagnostics
    assert d["elastic_energy"] == pytest.approx(sum(a[-1].diagnostics["elastic_energy"]
                                                    for a in alone), rel=1e-11)
    assert abs(d["writhe"][0]) > 1e-3                       # the perturbed ring has moved


def test_contact_pushes_two_rods_apart_without_net_force():
    """Two coaxial rings 0.15 apart (contact range 0.2): the contact acts between nodes of the
    same index on the two rods (the exclusion is along one rod only), as equal and opposite
    total forces, mirror images of each other, normal to the rings; and the rings move apart."""
    lower = {"shape": "circle", "radius": 1.0, "twist": {"total": 1.0}}
    upper = {**lower, "center": [0.0, 0.0, 0.15]}
    out = frames(rods_scene([lower, upper], {"contact": {"radius": 0.1}}, points=64, end=0.1,
                            every=0.1))
    g = [f["contact_force"] for f in out[0].filaments]
    assert g[0][:, 2].max() < 0 and g[1][:, 2].min() > 0      # every node pushed apart
    np.testing.assert_allclose(g[0].sum(axis=0), -g[1].sum(axis=0), atol=1e-9)
    mirror = g[0] * [1.0, 1.0, -1.0]                 # the rings are each other's mirror images
    np.testing.assert_allclose(g[1], mirror, atol=1e-9 * np.abs(g[0]).max())
    tangent = out[0].filaments[0]["tangent"]
    assert np.abs(np.einsum("nc,nc->n", g[0], tangent)).max() < 1e-9 * np.abs(g[0]).max()
    gap = [f.filaments[1]["X"][:, 2].mean() - f.filaments[0]["X"][:, 2].mean() for f in out]
    assert gap[-1] > gap[0] + 0.01
    assert out[0].diagnostics["contact_pairs"] > 64


def test_per_rod_diagnostics_and_pairwise_linking_go_to_the_csv_and_field_data(tmp_path):
    hopf = [{"shape": "circle", "radius": 1.0, "twist": {"total": 2.0}},
            {"shape": "fourier", "x": [0.6, 1.0, 0.0], "y": [0.0], "z": [0.0, 0.0, 1.0],
             "twist": {"total": 1.0}},
            {**ELLIPSE, "center": [5.0, 0.0, 0.0]}]
    scene = rods_scene(hopf, {"contact": {"radius": 0.1}}, end=0.02, every=0.01)
    run(scene, tmp_path / "out")
    table = read_diagnostics_csv(tmp_path / "out" / "diagnostics.csv")
    for name in ("total_twist", "writhe", "link", "length", "max_curvature"):
        assert [c for c in table if c.startswith(name + "_")] == [f"{name}_{k}" for k in range(3)]
    np.testing.assert_allclose(table["linking_0_1"], -1.0, atol=1e-9)
    np.testing.assert_allclose(table["linking_0_2"], 0.0, atol=1e-9)
    np.testing.assert_allclose(table["linking_1_2"], 0.0, atol=1e-9)
    np.testing.assert_allclose(table["link_0"], 2.0, atol=1e-6)
    np.testing.assert_allclose(table["total_twist_1"], 1.0, atol=1e-6)
    frame = next(iter(Simulation(scene, progress=False).frames()))
    fields = centerline_mesh(frame).field_data
    assert fields["writhe"].shape == (3,) and fields["linking_0_1"].shape == (1,)
    assert fields["linking_0_1"][0] == pytest.approx(-1.0, abs=1e-9)
    ids = centerline_mesh(frame).point_data["filament_id"]
    assert np.array_equal(np.bincount(ids), [64, 64, 64])


def test_restart_of_two_rods_in_contact_is_bitwise_identical():
    lower = {"shape": "circle", "radius": 1.0, "twist": {"total": 2.0},
             "perturbation": {"mode": 2, "amplitude": 0.02}}
    upper = {**lower, "center": [0.0, 0.0, 0.15], "perturbation": {"mode": 3, "amplitude": 0.0}}
    scene = rods_scene([lower, upper], {"contact": {"radius": 0.1}}, end=0.05, every=0.01)
    first = Simulation(scene, progress=False)
    for _ in range(13):
        first.stepper.step()
    state = first.state_dict()
    assert {"rod0.tension", "rod1.tension_times"} <= set(state["model"])
    second = Simulation(scene, progress=False)
    second.load_state(state)
    for _ in range(17):
        first.stepper.step()
        second.stepper.step()
    assert first.model.last_contributions[0].pairs > 0
    assert np.array_equal(first.stepper.u, second.stepper.u)


# --- the Hopf link of examples/linked_rings.toml --------------------------------------------------
@pytest.fixture(scope="module")
def linked():
    """The example at N = 128 (its rod of radius 0.1 is then 4 grid spacings wide) to t = 8."""
    scene = load_scene(EXAMPLES / "linked_rings.toml", overrides={"grid.points": 128,
                                                                   "time.end": 8.0})
    return scene, frames(scene)


@pytest.mark.slow
def test_linked_rings_keep_each_ring_link_and_their_linking_number(linked):
    """Lk = Tw + Wr of each ring is its initial integer, and the Gauss linking number of the
    two rings stays -1 for the whole run (no strand passes through another), while the rings
    writhe (Wr > 1) and press on each other (contact pairs between them)."""
    scene, out = linked
    link = np.array([f.diagnostics["link"] for f in out])
    twist0 = [f.properties.twist.total for f in scene.filaments]
    assert np.abs(link - twist0).max() < 1e-3
    linking = np.array([f.diagnostics["linking_0_1"] for f in out])
    assert np.abs(linking + 1.0).max() < 1e-3
    polygon = invariants.linking_number_polygon(out[-1].filaments[0]["X"],
                                                out[-1].filaments[1]["X"])
    assert polygon == pytest.approx(-1.0, abs=1e-9)
    writhe = np.array([f.diagnostics["writhe"] for f in out])
    assert writhe[-1].min() > 1.0
    gaps = [invariants.min_distance_between(f.filaments[0]["X"], f.filaments[1]["X"])
            for f in out]
    reach = 2 * scene.effects["contact"].radius
    assert min(gaps) < reach and min(gaps) > 0.5 * reach       # pressed, not passed


@pytest.mark.slow
def test_linked_rings_energy_never_rises(linked):
    _, out = linked
    energy = np.array([f.diagnostics["energy"] for f in out])
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert energy[-1] < 0.8 * energy[0]


# --- the guards (filvtk/guards.py) of several rods ------------------------------------------------
def test_several_rods_declare_per_rod_link_and_pairwise_linking_guards():
    """Each rod's Lk is guarded column by column (``link_0``, ``link_1``), the bending bound is
    the sum of the rods' 2 pi^2 A / L, and every pair's Gauss linking number is guarded:
    conserved with contact, an integer (conserved modulo 1) without."""
    from filvtk.errors import UnstableRun
    from filvtk.frame import Frame

    hopf = [{"shape": "circle", "radius": 1.0, "twist": {"total": 2.0}},
            {"shape": "fourier", "x": [0.6, 1.0, 0.0], "y": [0.0], "z": [0.0, 0.0, 1.0]},
            {**ELLIPSE, "center": [5.0, 0.0, 0.0]}]
    touching = Simulation(rods_scene(hopf, {"contact": {"radius": 0.1}}), progress=False)
    checks = touching.guard.checks
    assert list(checks) == ["closure_error", "link", "energy", "elastic_energy",
                            "linking_0_1", "linking_0_2", "linking_1_2"]
    bound = sum(2 * np.pi**2 / rod.length for rod in touching.model.rods)   # A = 1
    assert checks["elastic_energy"].limit == pytest.approx(bound)
    assert checks["linking_0_1"].invariant.modulo is None
    free = Simulation(rods_scene(hopf), progress=False)
    assert free.guard.checks["linking_0_1"].invariant.modulo == 1.0
    assert free.guard.checks["link"].invariant.modulo == 2.0

    def frame(t, linking, link=(2.0, 0.0, 1.0)):
        return Frame(t, 0, [], (True,) * 3, {"link": list(link), "linking_0_1": linking,
                                             "linking_0_2": 0.0, "linking_1_2": 0.0})

    guard = free.guard.copy()
    guard.check(frame(0.0, -1.0))
    guard.check(frame(0.1, 0.0))                       # one strand passed: still an integer
    with pytest.raises(UnstableRun, match="linking_0_1"):
        guard.check(frame(0.2, -0.5))
    guard = touching.guard.copy()
    guard.check(frame(0.0, -1.0))
    with pytest.raises(UnstableRun, match="linking_0_1"):
        guard.check(frame(0.1, 0.0))                   # with contact: no passage
    guard = touching.guard.copy()
    guard.check(frame(0.0, -1.0))
    with pytest.raises(UnstableRun, match="link_1"):
        guard.check(frame(0.1, -1.0, link=(2.0, 0.5, 1.0)))   # rod 1's own Lk drifted


def test_a_run_of_linked_rods_resolves_and_passes_its_guards(tmp_path):
    """The guards are checked in the writer process on the resolved (Deferred) linking
    numbers: the Hopf link in contact runs to its end, status ok."""
    hopf = [{"shape": "circle", "radius": 1.0, "twist": {"total": 2.0}},
            {"shape": "fourier", "x": [0.6, 1.0, 0.0], "y": [0.0], "z": [0.0, 0.0, 1.0],
             "twist": {"total": 1.0}}]
    scene = rods_scene(hopf, {"contact": {"radius": 0.1}}, end=0.05, every=0.01)
    run(scene, tmp_path / "out")
    table = read_diagnostics_csv(tmp_path / "out" / "diagnostics.csv")
    assert len(table["time"]) == 6
    np.testing.assert_allclose(table["linking_0_1"], -1.0, atol=1e-9)
