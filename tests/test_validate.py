"""One validation path: every user error is a SceneError (exit 2, one line naming file, key and
value), found by ``filvtk validate`` exactly as by ``filvtk run`` before its first step."""

from __future__ import annotations

import pytest
from conftest import EXAMPLES

from filvtk import cli

CIRCLE = '[[filament]]\nshape = "circle"\n'
SHORT = "[time]\ndt = 0.001\nend = 0.01\n[output]\nevery = 0.01\n"
LEMNISCATE = ('[[filament]]\nshape = "fourier"\nx = [0, 1, 0]\ny = [0, 0, 0, 0, 0.5]\n'
              'z = [0]\n')

#: (name, scene text or example, --set overrides, key, words in the message)
CASES = [
    ("ktau_flat_point",
     '[time]\nformulation = "ktau"\ndt = 0.0001\nend = 0.01\n[grid]\npoints = 128\n'
     '[[filament]]\nshape = "fourier"\nx = [0, 1, 0, -0.05, 0, 0, 0, -0.05, 0]\n'
     'y = [0, 0, 1, 0, 0.05, 0, 0, 0, -0.05]\nz = [0]\n[output]\nevery = 0.01\n', [],
     "time.formulation", ["Frenet frame is undefined", "'k1k2w'"]),
    ("rod_half_turn", 'model = "kirchhoff"\n' + SHORT +
     '[[filament]]\nshape = "ellipse"\ntwist = { total = 2.5 }\n', [],
     "filament[0].twist.total", ["2.5", "integer"]),
    ("rough_curve", '[grid]\npoints = 32\n' + SHORT + '[[filament]]\nshape = "points"\n'
     'points = [[0, 0, 0], [1, 0, 0.9], [1, 1, -0.8], [0, 1, 0.7], [0.5, 0.5, -0.9],'
     ' [0.2, 0.8, 0.95], [0.9, 0.1, -0.85]]\n', [], "grid.points", ["not resolved"]),
    ("mixed_periodic", 'model = "vortex"\n' + SHORT + CIRCLE +
     '[[filament]]\nshape = "helix"\nperiodic = true\nradius = 0.3\n'
     '[effects]\ninteraction = "kmd"\n', [], "filament[0].periodic", ["all closed", "kmd"]),
    ("two_periods", 'model = "vortex"\n' + SHORT +
     '[[filament]]\nshape = "helix"\nperiodic = true\nradius = 0.3\n'
     '[[filament]]\nshape = "helix"\nperiodic = true\nradius = 0.3\ncenter = [1, 0, 0]\n'
     'pitch = 3.0\n[effects]\ninteraction = "biot_savart"\n', [], "filament[1].pitch",
     ["common period", "biot_savart"]),
    ("empty_curve_file", SHORT + '[[filament]]\nshape = "file"\npath = "empty.vtp"\n', [],
     "filament[0].path", ["empty"]),
    ("garbage_curve_file", SHORT + '[[filament]]\nshape = "file"\npath = "garbage.vtk"\n', [],
     "filament[0].path", ["bad curve file"]),
    ("too_much_memory", 'model = "vortex"\n' + SHORT +
     '[[filament]]\nshape = "helix"\nperiodic = true\nradius = 0.3\n'
     '[effects]\ninteraction = "biot_savart"\n', ["grid.points=4000000"], "grid.points",
     ["GiB of memory", "fewer points"]),
    ("too_many_steps", CIRCLE + SHORT, ["time.dt=1e-300"], "time.dt",
     ["steps", "increase time.dt"]),
    ("rod_through_itself", 'model = "kirchhoff"\n' + SHORT + LEMNISCATE +
     '[effects.contact]\n', [], "filament", ["initial state", "self-contact"]),
    ("extinct_at_start", '[[filament]]\nshape = "circle"\nradius = 0.05\n' + SHORT, [],
     "filament", ["initial state", "shrunk to a point"]),
    # two rods on one circle: their linking number is not a number, found in the first
    # frame (by run's writer process); with contact, by the contact's check, said without
    # the advice for a run that was stepping ("stiffen effects.contact or reduce time.dt")
    ("coincident_rods", 'model = "kirchhoff"\n' + SHORT + CIRCLE + CIRCLE, [], "filament",
     ["initial state fails the model's check (linking_0_1 = nan is not a number: the "
      "linking number of two closed rods is an integer", "one passes through the other)); "
      "fix the initial curve"]),
    ("coincident_rods_in_contact", 'model = "kirchhoff"\n' + SHORT + CIRCLE + CIRCLE +
     '[effects.contact]\n', [], "filament",
     ["initial state fails the model's check (contact: strands came within 0.00 grid "
      "spacings); fix the initial curve or the parameters"]),
    ("coincident_vortices", 'model = "vortex"\n' + SHORT + CIRCLE + CIRCLE +
     '[effects]\ninteraction = "kmd"\n', [], "filament", ["initial state", "collapsed"]),
    ("first_step_fails", "clover.toml", ["filament.0.twist.total=30", "grid.points=128"],
     "time.dt", ["first time steps already fail", "start-up", "less twist"]),
    ("unresolved_initial_twist", "clover.toml", ["grid.points=16", "effects.contact.exclude=5"],
     "filament",
     ["initial state", "closure_error = 0.138 > 0.05"]),
    ("unknown_effect_key", None, ["effects.contact.stiffnes=3"], "effects.contact.stiffnes",
     ["did you mean 'stiffness'"]),
    ("physics_of_another_model", "thesis_curve.toml", ["physics.bending=2"],
     "physics.bending", ["model 'curvature_flow'", "takes no physics keys"]),
]


def _scene(tmp_path, text) -> str:
    (tmp_path / "empty.vtp").write_text("")
    (tmp_path / "garbage.vtk").write_bytes(b"\x00\x01 not a vtk file")
    if text is None:
        return str(EXAMPLES / "clover.toml")
    if text.endswith(".toml") and "\n" not in text:
        return str(EXAMPLES / text)
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return str(path)


def _cli(capsys, *args) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("name, text, sets, key, words", CASES, ids=[c[0] for c in CASES])
def test_validate_and_run_give_the_same_one_line_error(tmp_path, capsys, name, text, sets,
                                                       key, words):
    scene = _scene(tmp_path, text)
    options = [x for s in sets for x in ("--set", s)]
    code, _, err = _cli(capsys, "validate", scene, *options)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"filvtk: error: {scene}: {key} = "), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    out = tmp_path / "out"
    code_run, _, err_run = _cli(capsys, "run", scene, "--out", out, "--quiet", *options)
    assert (code_run, err_run) == (code, err)
    assert not out.exists()                       # nothing was written before the error


def test_validate_of_a_good_scene_builds_everything(capsys, monkeypatch):
    import filvtk.simulation as simulation

    built = []
    real = simulation.build_model
    monkeypatch.setattr(simulation, "build_model", lambda s: built.append(s) or real(s))
    code, out, err = _cli(capsys, "validate", EXAMPLES / "vortex_ring.toml")
    assert (code, err) == (0, "")
    assert "ok (vortex, 1 filament(s), N = 128" in out and len(built) == 1
