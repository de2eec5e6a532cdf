"""Models and effects as registered parts: the registries, what a scene builds and imports, and
that a model never imports an effect."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT

from filvtk.effects import BUILTIN as BUILTIN_EFFECTS
from filvtk.models import BUILTIN as BUILTIN_MODELS
from filvtk.parts import EFFECTS, MODELS, Effect, Model, accepted_effects, effect_order
from filvtk.scene import load_scene, scene_from_dict
from filvtk.simulation import Simulation


def _imports(path) -> set[str]:
    """Absolute names of the modules a file imports (module level and inside functions)."""
    tree = ast.parse(path.read_text())
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base]) if base else ".".join(up)
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module":
            names.update(a.value for a in node.args if isinstance(a, ast.Constant))
    return names


def test_no_model_imports_an_effect():
    files = sorted((ROOT / "filvtk" / "models").glob("*.py"))
    assert len(files) >= 5
    for path in files:
        bad = sorted(n for n in _imports(path) if n.startswith("filvtk.effects"))
        assert not bad, f"{path.name} imports {bad}"


def test_the_import_walk_sees_relative_imports():
    names = _imports(ROOT / "filvtk" / "effects" / "kmd.py")
    assert "filvtk.parts" in names and "filvtk.shapes.common_period" in names


def test_builtin_tables_agree_with_the_classes():
    for name, entry in BUILTIN_EFFECTS.items():
        cls = EFFECTS.get(name)
        assert issubclass(cls, Effect) and cls.name == name
        assert (entry.models, entry.selector) == (cls.models, cls.selector), name
        for model in cls.models:
            assert cls.contribution(model) in ("force", "velocity")
            assert MODELS.get(model).contributions == cls.contribution(model), (name, model)
    for name in BUILTIN_MODELS:
        cls = MODELS.get(name)
        assert issubclass(cls, Model) and cls.name == name
        for form in cls.formulations:
            assert callable(cls.formulation_class(form))
    assert set(accepted_effects("kirchhoff")) == {"contact", "obstacle", "body_force", "flow"}
    assert set(accepted_effects("vortex")) == {"kmd", "biot_savart", "flow"}
    assert accepted_effects("curvature_flow") == ("flow",)
    assert effect_order(["contact", "kmd"]) == ["kmd", "contact"]
    assert effect_order(["flow", "body_force", "obstacle", "contact"]) == [
        "contact", "obstacle", "body_force", "flow"]


def _fresh(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints a JSON dict."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


SEEN = """
import json, sys
import filvtk
scene = filvtk.load_scene({path!r}, overrides={overrides!r})
sim = filvtk.Simulation(scene)
frame = next(iter(sim.frames()))
print(json.dumps({{"modules": sorted(m for m in sys.modules if m.startswith("filvtk.effects")),
                  "arrays": sorted(frame.filaments[0]), "columns": sorted(frame.diagnostics)}}))
"""


@pytest.mark.parametrize("example, overrides, imported", [
    ("clover.toml", {"time.end": 0.01, "output.every": 0.01, "time.dt": 0.01},
     ["filvtk.effects", "filvtk.effects.contact"]),
    ("clover.toml", {"time.end": 0.01, "output.every": 0.01, "time.dt": 0.01,
                     "effects.contact.enabled": False},
     ["filvtk.effects", "filvtk.effects.contact"]),
    ("vortex_pair.toml", {"grid.points": 64}, ["filvtk.effects", "filvtk.effects.kmd"]),
    ("vortex_ring.toml", {}, ["filvtk.effects", "filvtk.effects._biot_savart_loops",
                              "filvtk.effects.biot_savart"]),       # with its compiled loops
    ("vortex_ring.toml", {"effects.interaction": "none"}, ["filvtk.effects"]),
    ("thesis_curve.toml", {"grid.points": 64}, ["filvtk.effects"]),
    ("thesis_curve.toml", {"grid.points": 64, "effects.flow.velocity": [0.0, 0.0, 1.0]},
     ["filvtk.effects", "filvtk.effects.flow"]),
    ("clover.toml", {"time.end": 0.01, "output.every": 0.01, "time.dt": 0.01,
                     "effects.contact.enabled": False, "effects.body_force.force": [0, 0, 1]},
     ["filvtk.effects", "filvtk.effects.body_force", "filvtk.effects.contact"]),
    ("linked_rings.toml", {"grid.points": 64, "time.end": 0.01, "output.every": 0.01,
                           "time.dt": 0.01}, ["filvtk.effects", "filvtk.effects.contact"]),
])
def test_an_effect_the_scene_does_not_list_is_not_imported(example, overrides, imported):
    """Only the listed effects' modules are imported (contact's is imported, not built, when
    it is disabled: the scene names it), and only they add arrays and columns: none of the
    obstacles' or the rods' pairwise columns in a scene without them."""
    got = _fresh(SEEN.format(path=str(EXAMPLES / example), overrides=overrides))
    assert got["modules"] == imported
    contact = "effects.contact.enabled" not in overrides and example in ("clover.toml",
                                                                      "linked_rings.toml")
    assert ("contact_force" in got["arrays"]) == contact
    assert ("contact_energy" in got["columns"]) == contact
    assert ("contact_pairs" in got["columns"]) == contact
    assert "obstacle_force" not in got["arrays"]
    assert not [c for c in got["columns"] if c.startswith("obstacle_")]
    linked = example == "linked_rings.toml"
    assert bool([c for c in got["columns"] if c.startswith("linking_")]) == linked


def test_a_disabled_effect_is_resolved_but_not_built():
    scene = load_scene(EXAMPLES / "clover.toml", overrides={"effects.contact.enabled": False})
    assert scene.effects == {} and scene.data["effects"]["contact"]["enabled"] is False
    sim = Simulation(scene)
    assert sim.model.effects == ()


def test_effects_of_a_model_are_summed_in_the_documented_order():
    """Two contributions (the built-in contact and a registered constant force) are summed:
    the rod sees their sum, in effect_order, and writes both effects' outputs."""
    from filvtk.parts import Contribution, register_effect
    from filvtk.schema import Key

    class Push(Effect):
        name = "test_push"
        models = ("kirchhoff",)
        contributes = "force"
        keys = {"force": Key([0.0, 0.0, 1.0], "force per unit length", "vector", size=3)}
        order = 90
        point_arrays = ("push",)

        def contribute(self, t, geometry):
            value = np.broadcast_to(np.asarray(self.params.force), geometry.X.shape).copy()
            part = Contribution(value)
            part.arrays = lambda: {"push": value}
            return part

    register_effect(Push)
    try:
        scene = scene_from_dict({
            "model": "kirchhoff", "grid": {"points": 64},
            "time": {"dt": 1e-3, "end": 0.01}, "output": {"every": 0.01},
            "filament": [{"shape": "circle", "twist": {"total": 1.0}}],
            "effects": {"test_push": {"force": [0.0, 0.0, 2.0]}, "contact": {}}})
        assert list(scene.effects) == ["contact", "test_push"]
        sim = Simulation(scene)
        assert [e.name for e in sim.model.effects] == ["contact", "test_push"]
        frames = list(sim.frames())
        v = frames[-1].filaments[0]["velocity"]
        np.testing.assert_allclose(v.mean(axis=0), [0, 0, 2.0], atol=1e-6)   # F / eta1
        assert "push" in frames[-1].filaments[0] and "contact_force" in frames[-1].filaments[0]
    finally:
        EFFECTS.entries.pop("test_push")


def test_register_refuses_what_is_not_a_part():
    from filvtk.parts import register_effect, register_model

    with pytest.raises(TypeError, match="subclass of filvtk.parts.Effect"):
        register_effect(object)
    with pytest.raises(TypeError, match="class attribute `name`"):
        register_model(type("Nameless", (Model,), {}))


def _effect(**attrs) -> type:
    """An effect class as docs/extending.md writes one, with ``attrs`` changed."""
    from filvtk.schema import Key

    body = {"name": "test_bad", "models": ("kirchhoff",), "contributes": "force",
            "keys": {"force": Key([0.0, 0.0, 1.0], "f", "vector", size=3)}, **attrs}
    return type("Bad", (Effect,), body)


@pytest.mark.parametrize("attrs, words", [
    ({"name": "my.force"}, "`name` must be a scene key"),
    ({"models": "kirchhoff"}, "`models` must be a tuple of model names"),
    ({"contributes": "torque"}, "`contributes` must be 'force' or 'velocity'"),
    ({"contributes": "velocity"}, "contributes 'velocity' to model 'kirchhoff', which sums "
                                  "'force'"),
    ({"contributes": {"vortex": "velocity"}}, "maps each of its models ('kirchhoff',)"),
    ({"keys": ["force"]}, "`keys` must be a dict of filvtk.schema.Key, not list"),
    ({"keys": {"force": 1.0}}, "`keys.force` must be a filvtk.schema.Key"),
    ({"order": "first"}, "`order` must be a number (its place in the sum), not 'first'"),
    ({"keys": {"enabled": None}}, "`keys` must not declare `enabled`"),
])
def test_register_effect_names_a_mistake_in_its_declarations(attrs, words):
    """Each was accepted and then failed deep inside a run, silently summed a velocity as a
    force, or could never be used from a scene."""
    from filvtk.parts import register_effect
    from filvtk.schema import Key

    if attrs.get("keys") == {"enabled": None}:
        attrs = {"keys": {"enabled": Key(1.0, "a float")}}
    with pytest.raises(TypeError, match=re.escape(words)):
        register_effect(_effect(**attrs))
    assert "test_bad" not in EFFECTS


@pytest.mark.parametrize("attrs, words", [
    ({"filaments": "one"}, "`filaments` must be (fewest, most)"),
    ({"filaments": (2, 1)}, "`filaments` must be (fewest, most)"),
    ({"contributions": "torque"}, "`contributions` must be 'force' or 'velocity'"),
    ({"physics": {"stiffness": 2.0}}, "`physics.stiffness` must be a filvtk.schema.Key"),
    ({}, "a model is built as cls(scene, curves, effects)"),
])
def test_register_model_names_a_mistake_in_its_declarations(attrs, words):
    from filvtk.parts import register_model

    with pytest.raises(TypeError, match=re.escape(words)):
        register_model(type("M0", (Model,), {"name": "test_m0", "__init__": lambda s: None,
                                            **attrs}))
    assert "test_m0" not in MODELS


def _with_test_bad(end: float):
    """A ring with the registered effect ``test_bad``, N = 64, dt = 1e-3, to ``end``."""
    return scene_from_dict({
        "model": "kirchhoff", "grid": {"points": 64}, "time": {"dt": 1e-3, "end": end},
        "output": {"every": 0.01}, "filament": [{"shape": "circle"}],
        "effects": {"test_bad": {}}})


@pytest.mark.parametrize("value, words", [
    ("array", "not a ndarray"), ("none", "not a NoneType"),
    ("flat", "whose value is ndarray float64 (3,)"),
    ("complex", "whose value is ndarray complex128 (1, 64, 3)"),
    ("divide", None),
])
def test_an_effects_wrong_contribution_is_named_and_its_bug_is_not_the_scenes(value, words):
    """What contribute() returns is checked once, naming the effect (an AttributeError, a
    numba TypingError, "reduce time.dt", or a complex force summed in); a ZeroDivisionError
    in its own code comes out as itself (it was "the scene's numbers are out of range")."""
    from filvtk.parts import Contribution, register_effect

    def contribute(self, t, geometry):
        shape = geometry.X.shape
        if value == "divide":
            return Contribution(np.zeros(shape) + 1 / 0)
        return {"array": np.zeros(shape), "none": None,
                "flat": Contribution(np.zeros(3)),
                "complex": Contribution(np.zeros(shape, complex))}[value]

    register_effect(_effect(contribute=contribute))
    try:
        scene = _with_test_bad(0.01)
        error = ZeroDivisionError if words is None else TypeError
        with pytest.raises(error, match=re.escape(words or "division by zero")) as err:
            Simulation(scene, progress=False)
        if words:
            assert str(err.value).startswith("effect 'test_bad': contribute() must return a "
                                             "filvtk.parts.Contribution")
    finally:
        EFFECTS.entries.pop("test_bad", None)


@pytest.mark.parametrize("bug, words", [
    ("later", "whose value is ndarray float64 (64, 3)"),
    ("array X", "effect 'test_bad' writes 'X', which the model writes itself"),
    ("column length", "effect 'test_bad' writes 'length', which the model writes itself"),
])
def test_an_effects_later_contribution_and_its_names_are_checked(bug, words):
    """A contribution of the wrong shape after a first right one was a numba TypingError deep
    in the rod's kernels; a point array named X was added to the rod's positions (the
    centreline written shifted, exit 0) and a column named length a TypeError of lists.  Each
    is now a TypeError naming the effect."""
    from filvtk.parts import Contribution, register_effect

    class Result(Contribution):
        def arrays(self):
            return {"X": np.full((1, 64, 3), 5.0)} if bug == "array X" else {}

        def diagnostics(self):
            return {"length": 1.0} if bug == "column length" else {}

    calls = []

    def contribute(self, t, geometry):
        calls.append(t)
        shape = geometry.X.shape
        return Result(np.zeros(shape[1:] if bug == "later" and len(calls) > 3 else shape))

    register_effect(_effect(contribute=contribute))
    try:
        scene = _with_test_bad(0.02)
        with pytest.raises(TypeError, match=re.escape(words)):
            list(Simulation(scene, progress=False).frames())
    finally:
        EFFECTS.entries.pop("test_bad", None)
