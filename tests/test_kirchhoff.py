"""The overdamped Kirchhoff rod: the twisted-ring equilibrium, Michell's threshold, the energy
identity, inextensibility, the tension problem, initial twist profiles, Lk = Tw + Wr with
self-contact, the contact switch, and bitwise restarts."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EXAMPLES

import filvtk.effects.contact as contact_module
from filvtk import invariants
from filvtk.curve import reconstruct
from filvtk.errors import SceneError
from filvtk.parts import EFFECTS, Entry
from filvtk.scene import load_scene, scene_from_dict
from filvtk.shapes import initial_curve
from filvtk.simulation import Simulation
from filvtk.twist import circle_material_frame, material_frame, twist_density

TWO_PI = 2 * np.pi


def rod_scene(points=64, dt=1e-3, end=0.1, every=0.05, twist=5.0, profile="uniform",
              shape=None, bending=1.0, twisting=1.0, eta1=1.0, eta2=1.0, perturbation=None,
              contact=None, scheme=None):
    filament = shape or {"shape": "circle", "radius": 1.0}
    filament = {**filament, "twist": {"total": twist, "profile": profile}}
    if perturbation:
        filament["perturbation"] = {"mode": perturbation[0], "amplitude": perturbation[1]}
    data = {"model": "kirchhoff", "grid": {"points": points},
            "time": {"dt": dt, "end": end, **({"scheme": scheme} if scheme else {})},
            "filament": [filament],
            "physics": {"bending": bending, "twisting": twisting,
                        "drag": {"translational": eta1, "rotational": eta2}},
            "output": {"every": every, "checkpoint_every": every}}
    if contact is not None:
        data["effects"] = {"contact": contact}
    return scene_from_dict(data)


def frames(scene):
    sim = Simulation(scene, progress=False)
    return sim, list(sim.frames())


# --- equilibrium ---------------------------------------------------------------------------------
@pytest.mark.parametrize("twist", [1.0, 5.0])
def test_uniformly_twisted_ring_is_an_exact_equilibrium(twist):
    sim, out = frames(rod_scene(points=256, twist=twist, end=0.05, every=0.05))
    for fr in out if twist < np.sqrt(3) else out[:1]:   # Tw = 5 is Michell-unstable: t = 0
        assert np.abs(fr.filaments[0]["velocity"]).max() < 1e-10
        assert fr.diagnostics["max_tension"] < 1e-10
    np.testing.assert_allclose(out[-1].filaments[0]["curvature"], 1.0, atol=1e-12)


# --- Michell's threshold Tw_c = sqrt(3) A / C ----------------------------------------------------
def out_of_plane(fr) -> float:
    z = fr.filaments[0]["X"][:, 2]
    return 0.5 * float(z.max() - z.min())


@pytest.mark.parametrize("twist, ratio, grows", [(2, 0.8, False), (2, 0.95, True),
                                                 (3, 0.5, False), (3, 0.65, True)])
def test_michell_threshold(twist, ratio, grows):
    """Ring of integer twist with an n = 2 out-of-plane perturbation z = 1e-3 cos 2a:
    it decays below Tw_c = sqrt(3) A / C and grows above."""
    scene = rod_scene(points=32, dt=2e-3, end=4.0, every=0.5, twist=twist, twisting=ratio,
                      perturbation=(2, 1e-3))
    _, out = frames(scene)
    amp = np.array([out_of_plane(fr) for fr in out])
    assert amp[0] == pytest.approx(1e-3, rel=5e-3)
    if grows:
        assert amp[-1] > 5 * amp[0] and np.all(np.diff(amp[2:]) > 0)
    else:
        assert amp[-1] < 0.5 * amp[0] and np.all(np.diff(amp[2:]) < 0)


# --- energy identity, inextensibility, tension ---------------------------------------------------
def test_energy_decreases_at_the_dissipation_rate():
    """dE/dt = -oint (eta1 |X_t|^2 + eta2 lambda3^2) ds (no contact), E monotone."""
    every = 0.005
    _, out = frames(rod_scene(points=64, dt=5e-4, end=0.6, every=every, twist=3.0, eta2=10.0,
                              perturbation=(2, 0.05)))
    E = np.array([fr.diagnostics["energy"] for fr in out])
    D = np.array([fr.diagnostics["dissipation"] for fr in out])
    t = np.array([fr.time for fr in out])
    assert np.all(np.diff(E) < 0)
    assert E[-1] < 0.9 * E[0]
    dEdt = (E[:-4] - 8 * E[1:-3] + 8 * E[3:-1] - E[4:]) / (12 * every)   # 4th order
    later = t[2:-2] >= 0.05                                               # after the transient
    np.testing.assert_allclose(dEdt[later], -D[2:-2][later], atol=1e-5 * D.max())


def test_length_stays_constant_and_the_tension_problem_is_solved():
    sim, out = frames(rod_scene(points=128, dt=1e-3, end=0.5, every=0.1, twist=5.0,
                                profile="localized", eta1=20.0, eta2=20.0, scheme="sbdf2"))
    for fr in out:
        assert abs(invariants.length(fr.filaments[0]["X"]) - TWO_PI) < 1e-8
    assert out[-1].diagnostics["writhe"] > 0.01          # the rod has moved out of plane
    # inextensibility: W_s = Re(conj(psi) q) (theory 8.5), with the solved tension
    model, u = sim.model, sim.stepper.u
    r = model._evaluate(u, sim.time, store=False)[0]
    w_s = model.grid.deriv(r.w, scale=TWO_PI / model.rods[0].length)
    stretch = (r.psi.conj() * r.q).real
    assert np.abs(w_s - stretch).max() < 1e-7 * np.abs(stretch).max()
    assert np.abs(r.tension).max() > 1.0                 # a non-trivial tension


# --- initial twist --------------------------------------------------------------------------------
@pytest.mark.parametrize("profile", ["uniform", "localized", "sine"])
def test_twist_profiles_carry_the_requested_total_twist(profile):
    n, length = 256, 3.0
    omega = twist_density(profile, 5.0, n, length)
    assert invariants.total_twist(omega, length) == pytest.approx(5.0, abs=1e-12)
    x = TWO_PI * np.arange(n) / n
    if profile == "sine":
        np.testing.assert_allclose(omega, TWO_PI / length * 5 * (1 + 0.8 * np.sin(x)))
    if profile == "localized":
        bump = omega / omega.min() - 1.0
        assert omega.max() / omega.min() == pytest.approx(9.0 / (5.0 + 4 / np.cosh(3 * np.pi)**2))
        assert np.all(bump[np.abs(x - np.pi) >= np.pi / 2] < 3e-4)   # sech^2 bump in the middle
        assert bump[n // 2] == pytest.approx(0.8, rel=1e-6)


def test_twisted_circle_curvatures_follow_2_106():
    mat = circle_material_frame(1.0, (0, 0, 0), 128, 5.0, "localized")
    np.testing.assert_allclose(np.abs(mat.psi), 1.0, atol=1e-14)       # kappa = 1
    phase = np.unwrap(np.angle(mat.psi))
    g_s = np.gradient(phase, TWO_PI / 128)
    np.testing.assert_allclose(g_s[5:-5], -mat.omega[5:-5], atol=0.05)  # phi_s = -omega
    rec = reconstruct(mat.L, mat.psi, mat.omega, mat.frame0, mat.X0)
    a = TWO_PI * np.arange(128) / 128
    circle = np.stack([np.cos(a), np.sin(a), 0 * a], axis=1)
    assert np.abs(rec.X - circle).max() < 1e-6 and rec.closure < 1e-6


def test_twist_on_a_general_curve_is_added_by_a_gauge_rotation():
    scene = rod_scene(points=128, twist=3.0, profile="sine",
                      shape={"shape": "ellipse", "axes": [1.5, 0.8]})
    curve = initial_curve(scene.filaments[0], 128)
    mat = material_frame(curve.X, 3.0, "sine")
    assert invariants.total_twist(mat.omega, mat.L) == pytest.approx(3.0, abs=1e-9)
    rec = reconstruct(mat.L, mat.psi, mat.omega, mat.frame0, mat.X0)
    assert np.abs(rec.X - curve.X).max() < 1e-6
    with pytest.raises(SceneError, match="integer"):
        material_frame(curve.X, 2.5, "uniform")            # a planar closed rod: Tw in Z


# --- contact switch, restarts ---------------------------------------------------------------------
class SpyContact(contact_module.ContactForce):
    built = 0
    calls = 0

    def __init__(self, *args, **kw):
        type(self).built += 1
        super().__init__(*args, **kw)

    def evaluate(self, X):
        type(self).calls += 1
        return super().evaluate(X)


PINCHED = {"shape": "ellipse", "axes": [2.0, 0.4]}      # waist 12 ds wide at N = 128
NEAR = {"distance": 20}                                   # contact distance 20 ds


@pytest.mark.parametrize("enabled", [False, True])
def test_contact_is_built_and_written_only_when_enabled(monkeypatch, enabled):
    monkeypatch.setitem(EFFECTS.entries, "contact", Entry(SpyContact, ("kirchhoff",)))
    SpyContact.built = SpyContact.calls = 0
    scene = rod_scene(points=128, dt=1e-3, end=0.02, every=0.01, twist=0.0, shape=PINCHED,
                      eta1=20.0, eta2=20.0, contact={"enabled": enabled, **NEAR}, scheme="sbdf1")
    sim, out = frames(scene)
    assert [type(e) for e in sim.model.effects] == ([SpyContact] if enabled else [])
    assert SpyContact.built == int(enabled)
    assert (SpyContact.calls >= sim.step) == enabled and (SpyContact.calls == 0) != enabled
    for fr in out:
        assert ("contact_force" in fr.filaments[0]) == enabled
        assert ("contact_energy" in fr.diagnostics) == enabled
    if enabled:                                   # the pinched waist is pushed apart
        assert out[0].diagnostics["contact_energy"] > 0
        g = out[0].filaments[0]["contact_force"]
        assert np.abs(g).max() > 0 and np.abs(g.sum(axis=0)).max() < 1e-9 * np.abs(g).max()


def test_restart_is_bitwise_identical():
    scene = rod_scene(points=128, dt=1e-3, end=0.05, every=0.01, twist=2.0, shape=PINCHED,
                      eta1=20.0, eta2=20.0, contact={"enabled": True, **NEAR}, scheme="sbdf4")
    first = Simulation(scene, progress=False)
    for _ in range(17):
        first.stepper.step()
    state = {k: {n: np.array(v) for n, v in part.items()} if isinstance(part, dict) else part
             for k, part in first.state_dict().items()}
    second = Simulation(scene, progress=False)
    second.load_state(state)
    for _ in range(23):
        first.stepper.step()
        second.stepper.step()
    assert first.model.last_contributions[0].pairs > 0
    assert np.array_equal(first.stepper.u, second.stepper.u)


# --- the thesis's two examples (full runs, t = 0 .. 12) ------------------------------------------
def principal_extents(X: np.ndarray) -> np.ndarray:
    """Extents of the curve along its principal axes, smallest first."""
    Xc = X - X.mean(axis=0)
    return np.ptp(Xc @ np.linalg.eigh(np.cov(Xc.T))[1], axis=0)


def lobes(X: np.ndarray) -> int:
    """Number of local maxima of the (smoothed) distance from the centroid along the curve."""
    r = np.linalg.norm(X - X.mean(axis=0), axis=1)
    r = np.convolve(np.r_[r[-8:], r, r[:8]], np.ones(9) / 9, "same")[8:-8]
    peak = (r > np.roll(r, 1)) & (r >= np.roll(r, -1)) & (r > 0.6 * r.max())
    return int(peak.sum())


@pytest.fixture(scope="module", params=["clover", "plectoneme"])
def example_run(request):
    sim, out = frames(load_scene(EXAMPLES / f"{request.param}.toml"))
    return request.param, sim, out


@pytest.mark.slow
def test_example_conserves_link_and_length_and_keeps_its_thickness(example_run):
    name, sim, out = example_run
    assert out[-1].time == pytest.approx(12.0)
    h = sim.model.rods[0].length / sim.model.grid.n
    for fr in out:
        d = fr.diagnostics
        assert abs(d["link"] - 5.0) < 1e-3                     # no strand passage
        # the rod's length is constant by construction; the spectral length of the rebuilt
        # curve sees the frame-closure error of the start (1.4e-4 for the clover) at 1e-8
        assert abs(invariants.length(fr.filaments[0]["X"]) - TWO_PI) < 2e-8
        assert d["min_separation"] >= 3 * h                     # half the rod's diameter 6h
    writhe = np.array([fr.diagnostics["writhe"] for fr in out])
    assert abs(writhe[0]) < 1e-6 and writhe[-1] > 2.5           # Wr grows from 0
    energy = np.array([fr.diagnostics["energy"] for fr in out])
    assert np.all(np.diff(energy) < 0)                          # elastic + contact energy


@pytest.mark.slow
def test_examples_reach_the_thesis_shapes(example_run):
    name, _, out = example_run
    X = out[-1].filaments[0]["X"]
    thin, middle, longest = principal_extents(X)
    if name == "clover":                          # three lobes, nearly planar
        assert lobes(X) == 3 and thin < 0.25 * longest and longest < 1.3 * middle
    else:                                         # interwound strands, elongated, two end loops
        assert lobes(X) == 2 and longest > 3 * middle


# --- deferred diagnostics ------------------------------------------------------------------------
def test_writhe_and_separation_are_deferred_to_the_writer_and_resolve_in_place():
    """run() hands frames over unresolved: the O(N^2) diagnostics are computed (in the writer
    process) when resolved, in their column order, equal to computing them at once."""
    import pickle

    from filvtk.frame import Deferred

    sim = Simulation(rod_scene(points=64, dt=1e-3, end=0.2, eta1=20.0, eta2=20.0,
                               profile="localized", perturbation=(2, 0.05)), progress=False)
    sim.advance(100)
    lazy = sim.frame(resolve=False)
    names = list(lazy.diagnostics)
    deferred = [n for n, v in lazy.diagnostics.items() if isinstance(v, Deferred)]
    assert deferred == ["writhe", "link", "min_separation"]
    shipped = pickle.loads(pickle.dumps(lazy)).resolve()       # as the writer process gets it
    d, fil = shipped.diagnostics, shipped.filaments[0]
    assert list(d) == names
    assert d["writhe"] == invariants.writhe(fil["X"], fil["tangent"], sim.model.rods[0].length)
    assert d["link"] == d["total_twist"] + d["writhe"] and abs(d["writhe"]) > 1e-3
    assert d["min_separation"] == invariants.min_nonlocal_distance(fil["X"], sim.model.exclude)
    assert sim.frame().diagnostics == d                          # resolved by default


def test_steps_make_no_reference_cycles():
    """Simulation.advance pauses the cyclic garbage collector: nothing may be left for it."""
    import gc

    sim = Simulation(rod_scene(points=64, dt=1e-3, end=0.2, eta1=20.0, eta2=20.0,
                               profile="localized", contact={"enabled": True}), progress=False)
    sim.advance(20)
    gc.collect()
    assert gc.isenabled()
    sim.advance(120)
    assert gc.isenabled()                           # collection resumes after the steps
    assert gc.collect() == 0
