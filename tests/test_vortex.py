"""Vortex filaments: LIA known solutions (ring, helix), conservation, the anti-parallel pair
against an independent x-y-z solver, its collapse, the example scene, and the scheme warning."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT

from filvtk import invariants
from filvtk.errors import RunEnded
from filvtk.models.vortex import DispersiveSchemeWarning
from filvtk.scene import load_scene, scene_from_dict
from filvtk.shapes import initial_curve
from filvtk.simulation import CHECK_EVERY, Simulation, build_model, run
from filvtk.spectral import Grid, ifft
from filvtk.timesteppers import Stepper

P = 2 * np.pi


def vortex_scene(filaments, points, dt, end, every, interaction="none", **time):
    return scene_from_dict({
        "model": "vortex", "grid": {"points": points}, "time": {"dt": dt, "end": end, **time},
        "filament": filaments, "effects": {"interaction": interaction},
        "output": {"every": every, "checkpoint_every": every}})


def helix(cx, gamma, radius=0.3, pitch=P):
    return {"shape": "helix", "periodic": True, "radius": radius, "pitch": pitch,
            "center": [cx, 0.0, 0.0], "circulation": gamma}


def pair_scene(points, dt, end, every=0.1):
    return vortex_scene([helix(-0.5, 1.0), helix(0.5, -1.0)], points, dt, end, every, "kmd")


def run_frames(scene):
    sim = Simulation(scene, progress=False)
    return sim, list(sim.frames())


# --- LIA known solutions -------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["cnlf", "sbdf2"])
def test_lia_ring_translates_along_binormal_at_gamma_over_r(scheme):
    radius, gamma = 1.5, 0.7
    scene = vortex_scene([{"shape": "circle", "radius": radius, "circulation": gamma}], 32,
                         0.01, 1.0, 0.25, scheme=scheme)
    _, frames = run_frames(scene)
    assert len(frames) == 5
    for fr in frames:
        fil = fr.filaments[0]
        X = fil["X"]
        centre = X.mean(axis=0)
        # B = z for a counter-clockwise ring in the xy plane: it moves along +z at Gamma / R
        assert np.allclose(centre, [0.0, 0.0, gamma * fr.time / radius], atol=1e-10)
        assert np.max(np.abs(np.linalg.norm(X - centre, axis=1) - radius)) < 1e-10
        assert np.allclose(fil["velocity"], [0.0, 0.0, gamma / radius], atol=1e-10)
        assert np.allclose(fil["curvature"], 1.0 / radius, atol=1e-10)
        assert fr.closed == (True,)


def helix_motion(r, c, gamma):
    """Rigid LIA motion of the helix (r cos a, r sin a, c a), from kappa and tau.

    kappa = r / l^2, tau = c / l^2, l = sqrt(r^2 + c^2); kappa B = (r / l^3)(c sin a, -c cos a, r):
    translation along z at V = Gamma kappa^2 / sqrt(kappa^2 + tau^2) = Gamma r^2 / l^3 and
    rotation about z at Omega = -Gamma tau sqrt(kappa^2 + tau^2) = -Gamma c / l^3.
    """
    kappa, tau = r / (r * r + c * c), c / (r * r + c * c)
    norm = np.hypot(kappa, tau)
    return gamma * kappa**2 / norm, -gamma * tau * norm


def test_lia_helix_moves_rigidly_with_rates_from_kappa_and_tau():
    r, c, gamma = 0.4, 0.7, 1.3
    speed, spin = helix_motion(r, c, gamma)
    assert np.isclose(speed, gamma * r * r / np.hypot(r, c) ** 3)
    errors = []
    for dt in (0.01, 0.005):
        scene = vortex_scene([helix(0.0, gamma, radius=r, pitch=P * c)], 32, dt, 1.0, 0.5)
        _, frames = run_frames(scene)
        a = Grid(32).alpha
        err = 0.0
        for fr in frames:
            t = fr.time
            exact = np.stack([r * np.cos(a + spin * t), r * np.sin(a + spin * t),
                              c * a + speed * t], axis=1)
            err = max(err, np.max(np.abs(fr.filaments[0]["X"] - exact)))
            assert fr.closed == (False,)
            assert abs(fr.diagnostics["length"][0] - P * np.hypot(r, c)) < 1e-12
        errors.append(err)
    assert errors[1] < 3e-5
    assert 3.5 < errors[0] / errors[1] < 4.5                        # second order in dt


def test_lia_conserves_length_and_the_hasimoto_invariant():
    """LIA: L_t = 0 exactly; the NLS norm oint kappa^2 ds is conserved too (Hasimoto)."""
    scene = vortex_scene([{"shape": "trefoil", "circulation": 1.0}], 128, 0.002, 0.5, 0.1)
    _, frames = run_frames(scene)
    first = frames[0]
    length0 = first.diagnostics["length"][0]
    geometric0 = invariants.length(first.filaments[0]["X"])
    norm0 = np.mean(first.filaments[0]["curvature"] ** 2) * length0
    assert len(frames) == 6
    moved = np.max(np.abs(frames[-1].filaments[0]["X"] - first.filaments[0]["X"]))
    assert moved > 0.1                                               # the knot does move
    for fr in frames[1:]:
        fil = fr.filaments[0]
        length = fr.diagnostics["length"][0]
        assert abs(length - length0) < 1e-10 * length0
        assert abs(invariants.length(fil["X"]) - geometric0) < 1e-10 * length0
        assert abs(np.mean(fil["curvature"] ** 2) * length / norm0 - 1.0) < 1e-5
        assert fr.diagnostics["closure_error"] < 1e-6


# --- the anti-parallel pair ----------------------------------------------------------------------
def xyz_rate(grid, X, gamma, ramp):
    """X_t of the kmd pair in x, y, z: Gamma kappa B + 2 Gamma_k z x P(X_j - X_k)/|P(...)|^2,
    normal part only, plus the equal-arclength tangential velocity with W(0) = 0."""
    Xa = np.swapaxes(grid.deriv(np.swapaxes(X - ramp, 1, 2)), 1, 2) + np.array([0.0, 0.0, 1.0])
    sa = np.linalg.norm(Xa, axis=-1)
    T = Xa / sa[..., None]
    Ta = np.swapaxes(grid.deriv(np.swapaxes(T, 1, 2)), 1, 2)
    d = X[0] - X[1]
    r2 = d[:, 0] ** 2 + d[:, 1] ** 2
    v = np.zeros_like(X)
    v[0, :, 0], v[0, :, 1] = -2 * gamma[1] * d[:, 1] / r2, 2 * gamma[1] * d[:, 0] / r2
    v[1, :, 0], v[1, :, 1] = 2 * gamma[0] * d[:, 1] / r2, -2 * gamma[0] * d[:, 0] / r2
    V = gamma[:, None, None] * np.cross(T, Ta) / sa[..., None] + v
    normal = V - np.sum(V * T, axis=-1)[..., None] * T
    w, _ = grid.antideriv(np.sum(Ta * V, axis=-1))                    # W_a = T_a . V - mean
    return normal + w[..., None] * T


def xyz_pair(n, t_end, dt):
    """Independent explicit solver of the pair (pseudo-spectral, classical RK4)."""
    grid = Grid(n)
    a = grid.alpha
    X = np.stack([np.stack([cx + 0.3 * np.cos(a), 0.3 * np.sin(a), a], axis=1)
                  for cx in (-0.5, 0.5)])
    ramp = np.zeros_like(X)
    ramp[..., 2] = a
    gamma = np.array([1.0, -1.0])
    for _ in range(round(t_end / dt)):
        k1 = xyz_rate(grid, X, gamma, ramp)
        k2 = xyz_rate(grid, X + 0.5 * dt * k1, gamma, ramp)
        k3 = xyz_rate(grid, X + 0.5 * dt * k2, gamma, ramp)
        k4 = xyz_rate(grid, X + dt * k3, gamma, ramp)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def test_pair_agrees_with_an_explicit_xyz_solver_at_t07():
    n = 128                                # resolved: the xyz solution at N = 256 agrees to 1e-10
    reference = xyz_pair(n, 0.7, 7e-4)      # RK4 limit: dt < 2.8 / max(Gamma k^2) ~ 1.4e-3
    _, frames = run_frames(pair_scene(n, 0.00125, 0.7, every=0.35))
    fr = frames[-1]
    assert abs(fr.time - 0.7) < 1e-12
    X = np.stack([f["X"] for f in fr.filaments])
    assert np.max(np.abs(X - reference)) < 1e-4
    ramp = np.zeros_like(reference)
    ramp[..., 2] = Grid(n).alpha
    rate = xyz_rate(Grid(n), reference, np.array([1.0, -1.0]), ramp)
    velocity = np.stack([f["velocity"] for f in fr.filaments])     # the output X_t
    assert np.max(np.abs(velocity - rate)) < 1e-3 * np.max(np.abs(rate))
    # the separation shrank from 0.958 and the filaments stretched
    assert fr.diagnostics["min_separation"] < 0.4
    lengths = [invariants.length(reference[k], shift=(0, 0, P)) for k in range(2)]
    assert np.allclose(fr.diagnostics["length"], lengths, rtol=1e-6)
    assert lengths[0] > 1.05 * P * np.hypot(0.3, 1.0)


def test_kmd_moves_a_straight_antiparallel_pair_together_at_2_gamma_over_d():
    n, d = 32, 0.8
    scene = vortex_scene([helix(-d / 2, 1.0, radius=1e-9), helix(d / 2, -1.0, radius=1e-9)],
                         n, 0.01, 0.5, 0.25, "kmd")
    sim, frames = run_frames(scene)
    assert sim.model.interaction.name == "kmd"
    for fr in frames:
        for fil, x in zip(fr.filaments, (-d / 2, d / 2), strict=True):
            # z x P(X_1 - X_2) / |.|^2 with Gamma_2 = -1: both move along +y at 2 / d
            assert np.allclose(fil["X"][:, :2], [x, 2.0 / d * fr.time], atol=1e-8)
            assert np.allclose(fil["velocity"], [0.0, 2.0 / d, 0.0], atol=1e-8)
        assert abs(fr.diagnostics["min_separation"] - d) < 1e-8


def test_no_interaction_builds_no_effect_and_filaments_ignore_each_other():
    scene = vortex_scene([{"shape": "circle", "circulation": 1.0},
                          {"shape": "circle", "center": [0.0, 0.0, 0.5], "circulation": -1.0}],
                         32, 0.01, 0.2, 0.2)
    sim, frames = run_frames(scene)
    assert sim.model.interaction is None
    z = [fil["X"][:, 2].mean() for fil in frames[-1].filaments]
    assert np.allclose(z, [0.2, 0.5 - 0.2], atol=1e-10)             # each at its own Gamma / R


def test_interaction_needs_all_closed_or_one_common_period():
    from filvtk.errors import SceneError

    mixed = vortex_scene([{"shape": "circle"}, helix(1.5, 1.0)], 32, 0.01, 0.1, 0.1, "kmd")
    with pytest.raises(SceneError, match="all closed or all z-periodic"):
        build_model(mixed)
    periods = vortex_scene([helix(-0.5, 1.0), helix(0.5, -1.0, pitch=3.0)], 32, 0.01, 0.1, 0.1,
                           "biot_savart")
    with pytest.raises(SceneError, match="common period"):
        build_model(periods)


def test_resumed_pair_run_is_bitwise_identical(tmp_path):
    def scene(end):
        return scene_from_dict({
            "model": "vortex", "grid": {"points": 32}, "time": {"dt": 0.01, "end": end},
            "filament": [helix(-0.5, 1.0), helix(0.5, -1.0)], "effects": {"interaction": "kmd"},
            "output": {"every": 0.1, "checkpoint_every": 0.1, "formats": ["h5"]}})

    import h5py

    run(scene(0.3), tmp_path / "straight", progress=False)
    run(scene(0.2), tmp_path / "resumed", progress=False)
    run(scene(0.3), tmp_path / "resumed", resume=True, progress=False)
    with h5py.File(tmp_path / "straight" / "state.h5") as a, \
            h5py.File(tmp_path / "resumed" / "state.h5") as b:
        assert np.array_equal(a["time"][()], b["time"][()])
        assert np.array_equal(a["X"][()], b["X"][()])


def advance_checked(model, stepper, t_end, kappa2, separations):
    """Step like Simulation does (check every CHECK_EVERY steps), recording max kappa of
    filament 2 after every step and the separation at every passed check."""
    n, psi = model.n, model.layout["psi"]
    while stepper.t < t_end - 1e-12:
        for _ in range(CHECK_EVERY):
            stepper.step()
            kappa2.append(np.max(np.abs(ifft(stepper.u[psi][n:]))))
        model.check(stepper.t, stepper.u, stepper.dt)
        separations.append(model.min_separation([r.X for r in model.curves(stepper.u)]))


def test_pair_collapses_with_curvature_above_10_before_t08():
    scene = pair_scene(512, 0.00125, 0.8)
    model = build_model(scene)
    stepper = Stepper(scene.scheme, model, scene.dt, 0.0, model.initial_state())
    kappa2, separations = [], []
    advance_checked(model, stepper, 0.76, kappa2, separations)
    # the last stretch of the collapse with dt / 8 (a fresh CNLF start from the state)
    stepper = Stepper(scene.scheme, model, scene.dt / 8, stepper.t, stepper.u)
    with pytest.raises(RunEnded, match="collapsed") as ended:
        advance_checked(model, stepper, 0.8, kappa2, separations)
    assert 0.77 < ended.value.time < 0.80
    passed = kappa2[:-CHECK_EVERY]                   # states that passed every check
    assert max(passed) > 10.0
    assert separations[0] > 0.9 and separations[-1] < 0.1
    assert np.all(np.diff(separations) < 0)


def test_vortex_pair_example_is_the_thesis_setup():
    scene = load_scene(EXAMPLES / "vortex_pair.toml")
    assert (scene.model, scene.points, scene.dt, scene.scheme) == ("vortex", 1024, 0.00125,
                                                                   "cnlf")
    assert list(scene.effects) == ["kmd"] and scene.data["effects"]["interaction"] == "kmd"
    assert [f.properties.circulation for f in scene.filaments] == [1.0, -1.0]
    for spec, cx in zip(scene.filaments, (-0.5, 0.5), strict=True):
        curve = initial_curve(spec, 64, scene.path)
        a = Grid(64).alpha                       # a helix is at equal arclength already
        exact = np.stack([cx + 0.3 * np.cos(a), 0.3 * np.sin(a), a], axis=1)
        assert np.max(np.abs(curve.X - exact)) < 1e-12
        assert not curve.closed and np.allclose(curve.shift, [0, 0, P])


def test_pair_run_stops_cleanly_and_writes_min_separation(tmp_path):
    scene = load_scene(EXAMPLES / "vortex_pair.toml", overrides={"grid.points": 256})
    result = run(scene, tmp_path / "pair", progress=False)
    assert "collapsed" in result.message
    assert 0.75 < result.time < 0.8
    from filvtk.output import read_run

    data = read_run(tmp_path / "pair")
    sep = data.diagnostics["min_separation"]
    assert len(sep) == result.frames and sep[0] > 0.95 and sep[-1] < 0.3
    assert np.all(np.diff(sep) < 0)
    assert (tmp_path / "pair" / "diagnostics.png").stat().st_size > 0
    import pyvista

    last = pyvista.read(sorted((tmp_path / "pair" / "centerline").glob("*.vtp"))[-1])
    assert abs(float(np.ravel(last.field_data["min_separation"])[0]) - sep[-1]) < 1e-12
    # resumed, also to a later end, it stays ended (it stepped on from the collapse: exit 3)
    for end in (0.8, 1.0):
        again = run(load_scene(EXAMPLES / "vortex_pair.toml", overrides={
            "grid.points": 256, "time.end": end}), tmp_path / "pair", resume=True,
            progress=False)
        assert (again.frames, again.steps, again.message) == (0, 0, result.message)
    assert np.array_equal(read_run(tmp_path / "pair").times, data.times)
    from filvtk.output.checkpoint import load_checkpoint

    sim = Simulation(scene, progress=False)                # the same from Python
    sim.load_state(load_checkpoint(tmp_path / "pair" / "checkpoint.h5")[0])
    assert sim.message == result.message and list(sim.frames()) == []
    with pytest.raises(RunEnded, match="collapsed"):
        sim.advance(sim.step + 1)


# --- schemes -------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme, band", [("sbdf3", "1.94"), ("sbdf4", "4.71")])
def test_sbdf3_and_sbdf4_warn_why(scheme, band):
    scene = vortex_scene([{"shape": "circle", "circulation": 1.0}], 32, 0.01, 0.1, 0.1,
                         scheme=scheme)
    with pytest.warns(DispersiveSchemeWarning, match=rf"{band}.*theory 6\.3") as record:
        build_model(scene)
    assert len(record) == 1 and "\n" not in str(record[0].message)


def test_cnlf_and_sbdf2_do_not_warn():
    for scheme in ("cnlf", "sbdf2"):
        scene = vortex_scene([{"shape": "circle", "circulation": 1.0}], 32, 0.01, 0.1, 0.1,
                             scheme=scheme)
        with warnings.catch_warnings():
            warnings.simplefilter("error", DispersiveSchemeWarning)
            build_model(scene)


def test_cli_shows_the_scheme_warning_on_stderr(tmp_path):
    scene = tmp_path / "ring.toml"
    scene.write_text('model = "vortex"\n[grid]\npoints = 16\n[time]\ndt = 0.01\nend = 0.02\n'
                     'scheme = "sbdf4"\n[[filament]]\nshape = "circle"\n[output]\nevery = 0.01\n'
                     'formats = ["h5"]\n')
    proc = subprocess.run([sys.executable, "-m", "filvtk", "run", str(scene), "--out",
                           str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "sbdf4" in proc.stderr and "theory 6.3" in proc.stderr
