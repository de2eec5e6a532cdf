"""[effects.body_force]: a uniform force per unit length on rods.  Against the exact answer: a rod
of any shape moves as without the force plus the rigid translation f t / eta1."""

from __future__ import annotations

import numpy as np
import pytest

from filvtk.errors import SceneError
from filvtk.scene import scene_from_dict
from filvtk.simulation import Simulation

FORCE = [0.3, -0.4, -1.2]


def scene(filament, force=None, points=64, end=0.5, eta1=4.0, contact=False):
    effects = {}
    if force is not None:
        effects["body_force"] = {"force": force}
    if contact:
        effects["contact"] = {}
    return scene_from_dict({
        "model": "kirchhoff", "grid": {"points": points},
        "time": {"dt": 1e-3, "end": end, "scheme": "sbdf3"}, "filament": [filament],
        "physics": {"drag": {"translational": eta1, "rotational": 2.0}},
        "effects": effects, "output": {"every": 0.1}})


def frames(sc):
    return list(Simulation(sc, progress=False).frames())


def test_a_rod_at_rest_translates_at_force_over_eta1_without_change_of_shape():
    """A uniformly twisted ring below Michell's threshold is an equilibrium: with the force it
    translates rigidly, X(t) = X(0) + f t / eta1, at velocity f / eta1 everywhere."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.2, 0.0, 0.5],
            "twist": {"total": 1.0}}
    out = frames(scene(ring, FORCE))
    X0 = out[0].filaments[0]["X"]
    drift = np.asarray(FORCE) / 4.0
    for fr in out:
        assert np.abs(fr.filaments[0]["X"] - X0 - drift * fr.time).max() < 1e-9
        assert np.abs(fr.filaments[0]["velocity"] - drift).max() < 1e-9
        assert fr.diagnostics["max_tension"] < 1e-9            # the tension does not change


@pytest.mark.parametrize("filament", [
    {"shape": "ellipse", "axes": [1.4, 0.7], "twist": {"total": 2.0, "profile": "sine"}},
    {"shape": "circle", "radius": 1.0, "twist": {"total": 4.0, "profile": "localized"},
     "perturbation": {"mode": 2, "amplitude": 0.1}},
])
def test_a_moving_rod_of_any_shape_moves_as_without_the_force_plus_the_drift(filament):
    """The force changes neither the tension nor the shape (module docstring of
    filvtk.effects.body_force): a relaxing ellipse and a writhing twisted ring with the force
    are the runs without it, translated by f t / eta1.  The shapes agree to 1e-5; the
    translation to the model's frame-closure error (the multistep start leaves the frame
    unclosed by 4e-4 and 8e-4 here, and the force is projected on that frame)."""
    free, pushed = frames(scene(filament, points=128)), frames(scene(filament, FORCE, 128))
    drift = np.asarray(FORCE) / 4.0
    moved = 0.0
    for a, b in zip(free, pushed, strict=True):
        error = b.filaments[0]["X"] - a.filaments[0]["X"] - drift * a.time
        rigid = error.mean(axis=0)
        assert np.abs(error - rigid).max() < 1e-5
        closure = max(a.diagnostics["closure_error"], 1e-6)
        assert np.linalg.norm(rigid) < 2 * closure * np.linalg.norm(drift) * a.time + 1e-12
        assert b.diagnostics["writhe"] == pytest.approx(a.diagnostics["writhe"], abs=5e-5)
        moved = max(moved, np.abs(a.filaments[0]["X"] - free[0].filaments[0]["X"]).max())
    assert moved > 0.05                                         # the shape did change


def test_the_energy_includes_the_potential_of_the_force():
    """E = elastic - f . oint X ds: for the translating ring it falls at exactly |f|^2 L / eta1
    (the dissipation eta1 |X_t|^2 L)."""
    ring = {"shape": "circle", "radius": 1.0, "twist": {"total": 1.0}}
    out = frames(scene(ring, FORCE))
    E = np.array([fr.diagnostics["energy"] for fr in out])
    t = np.array([fr.time for fr in out])
    rate = np.dot(FORCE, FORCE) * 2 * np.pi / 4.0
    np.testing.assert_allclose(E - E[0], -rate * t, atol=1e-9)
    np.testing.assert_allclose([fr.diagnostics["dissipation"] for fr in out], rate, rtol=1e-9)


def test_body_force_is_for_rods_only():
    with pytest.raises(SceneError, match="kirchhoff"):
        scene_from_dict({"model": "vortex", "filament": [{"shape": "circle"}],
                         "effects": {"body_force": {"force": [0, 0, 1]}}})
