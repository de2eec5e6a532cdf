"""Extension from outside the package: the example of docs/extending.md runs as it stands, and
an effect installed through the ``filvtk.effects`` entry-point group reaches the CLI."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from conftest import ROOT

DOC = ROOT / "docs" / "extending.md"


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_documented_example_runs_and_checks_its_answer():
    (code,) = _python_blocks(DOC.read_text())
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ok: the ring translates at f / eta1")


PLUGIN = '''
import numpy as np
from filvtk.parts import Contribution, Effect
from filvtk.schema import Key


class Gravity(Effect):
    name = "user_gravity"
    summary = "weight per unit length of a heavy rod"
    models = ("kirchhoff",)
    contributes = "force"
    keys = {"g": Key(1.0, "weight per unit length (along -z)")}

    def contribute(self, t, geometry):
        value = np.zeros(geometry.X.shape)
        value[..., 2] = -self.params.g
        return Contribution(value)
'''

SCENE = '''
model = "kirchhoff"
[grid]
points = 32
[time]
dt = 0.01
end = 0.05
[[filament]]
shape = "circle"
[effects.user_gravity]
g = 3.0
[output]
every = 0.01
formats = ["h5"]
'''


BROKEN = '''
import numpy as np
from filvtk.parts import Contribution, Effect
from filvtk.schema import Key


class Velocity(Effect):                  # a velocity for a model that sums forces
    name = "user_velocity"
    models = ("kirchhoff",)
    contributes = "velocity"

    def contribute(self, t, geometry):
        return Contribution(np.ones(geometry.X.shape))


class BadKeys(Effect):                   # keys that are not Keys
    name = "user_badkeys"
    models = ("kirchhoff",)
    keys = {"a": 3}
'''


def _install(tmp_path, extra: str = ""):
    """A package 'userplug' with an entry point in the group filvtk.effects (and the lines
    ``extra`` of that group), on the path."""
    site = tmp_path / "site"
    (site / "userplug-1.0.dist-info").mkdir(parents=True)
    (site / "userplug.py").write_text(PLUGIN)
    (site / "userbroken.py").write_text(BROKEN)
    (site / "usernoimport.py").write_text("raise ImportError('numpy too old for usernoimport')")
    (site / "userplug-1.0.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: userplug\nVersion: 1.0\n")
    (site / "userplug-1.0.dist-info" / "entry_points.txt").write_text(
        "[filvtk.effects]\nuser_gravity = userplug:Gravity\n" + extra)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", str(ROOT))])
    return env


def _filvtk(env, *args, cwd):
    return subprocess.run([sys.executable, "-m", "filvtk", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


def test_an_entry_point_effect_reaches_validate_keys_and_run(tmp_path):
    import h5py
    import numpy as np

    env = _install(tmp_path)
    scene = tmp_path / "heavy.toml"
    scene.write_text(SCENE)
    ok = _filvtk(env, "validate", scene, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    keys = _filvtk(env, "keys", "user_gravity", cwd=tmp_path)
    assert "effects.user_gravity.g" in keys.stdout and "heavy rod" in keys.stdout
    run = _filvtk(env, "run", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    with h5py.File(tmp_path / "out" / "state.h5") as h5:
        z = h5["X"][:, 0, :, 2].mean(axis=1)
        t = h5["time"][()]
    np.testing.assert_allclose(z - z[0], -3.0 * t, atol=1e-9)        # g / eta1, eta1 = 1
    bad = scene.read_text().replace("g = 3.0", "g = 3.0\nh = 1.0")
    scene.write_text(bad)
    err = _filvtk(env, "validate", scene, cwd=tmp_path)
    assert err.returncode == 2 and "Traceback" not in err.stderr
    assert "effects.user_gravity.h = 1.0: unknown key of effect 'user_gravity'" in err.stderr


def test_without_the_entry_point_the_effect_is_unknown(tmp_path):
    scene = tmp_path / "heavy.toml"
    scene.write_text(SCENE)
    err = _filvtk(dict(os.environ), "validate", scene, cwd=tmp_path)
    assert err.returncode == 2
    assert "effects.user_gravity" in err.stderr and "unknown effect" in err.stderr


def test_a_broken_or_refused_entry_point_is_one_line_where_it_is_used(tmp_path):
    """An installed plugin that does not import stopped every command with its traceback,
    scenes that do not use it too; one whose class register_effect refuses (a velocity for a
    model that sums forces, keys that are not Keys) ran "ok" with its velocity summed as a
    force, or broke `filvtk keys`.  Now such an entry point is left out: the other parts, the
    key reference and other scenes work, and a scene naming it is one line saying why."""
    env = _install(tmp_path, "user_velocity = userbroken:Velocity\n"
                   "user_badkeys = userbroken:BadKeys\nuser_noimport = usernoimport:Thing\n")
    scene = tmp_path / "heavy.toml"
    scene.write_text(SCENE)
    ok = _filvtk(env, "validate", scene, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    keys = _filvtk(env, "keys", cwd=tmp_path)
    assert keys.returncode == 0 and "effects.user_gravity.g" in keys.stdout, keys.stderr
    assert "user_badkeys" not in keys.stdout
    says = {"user_velocity": "the installed plugin effect is refused (userbroken:Velocity: "
                             "effect Velocity ('user_velocity'): contributes 'velocity' to "
                             "model 'kirchhoff', which sums 'force')",
            "user_badkeys": "is refused (userbroken:BadKeys: effect BadKeys ('user_badkeys'): "
                            "`keys.a` must be a filvtk.schema.Key",
            "user_noimport": "cannot be imported (usernoimport:Thing: ImportError: numpy too "
                             "old for usernoimport)"}
    for name, said in says.items():
        scene.write_text(SCENE.replace("[effects.user_gravity]", f"[effects.{name}]")
                         .replace("g = 3.0", ""))
        err = _filvtk(env, "validate", scene, cwd=tmp_path)
        assert err.returncode == 2 and "Traceback" not in err.stderr, err.stderr
        assert len(err.stderr.strip().splitlines()) == 1 and said in err.stderr, err.stderr


SHADOW = """
import filvtk
from filvtk.models.kirchhoff import KirchhoffRod


class MyRod(KirchhoffRod):
    name = "user_rod"


filvtk.register_model(MyRod)
scene = filvtk.scene.scene_from_dict({"model": "user_rod", "filament": [{"shape": "circle"}]})
print(scene.model)
"""


def test_a_part_registered_by_hand_takes_the_name_of_a_broken_entry_point(tmp_path):
    """A model registered by hand under the name of a broken entry point was refused: the
    scene said the installed plugin cannot be imported."""
    env = _install(tmp_path, "\n[filvtk.models]\nuser_rod = usernoimport:Thing\n")
    proc = subprocess.run([sys.executable, "-c", SHADOW], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "user_rod"
