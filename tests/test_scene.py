"""Scene files: defaults, validation errors (one line naming file, key, value), overrides and
the to_toml -> load_scene round trip."""

from __future__ import annotations

import math
import sys

import pytest
from conftest import EXAMPLES

from filvtk.effects.contact import ContactForce
from filvtk.errors import SceneError
from filvtk.keys import reference
from filvtk.models.kirchhoff import KirchhoffRod
from filvtk.scene import (
    ADAPTIVE_KEYS,
    COMMON,
    Output,
    Scene,
    load_scene,
    parse_overrides,
    scene_from_dict,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CIRCLE = [{"shape": "circle"}]


def scene(**top) -> Scene:
    top.setdefault("filament", CIRCLE)
    return scene_from_dict(top)


def write(tmp_path, text: str, name: str = "clover.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(build, *args, **kwargs) -> SceneError:
    with pytest.raises(SceneError) as info:
        build(*args, **kwargs)
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    return info.value


# --- defaults ----------------------------------------------------------------------------------
def test_defaults_fill_every_documented_field():
    s = scene()
    assert (s.name, s.model, s.points, s.dt, s.end) == ("scene", "curvature_flow", 256, 1e-3, 1.0)
    assert (s.scheme, s.formulation, s.time.gauge) == ("sbdf4", "k1k2w", "uniform")
    assert s.physics == {} and s.effects == {}        # motion by curvature has neither
    assert s.output == Output(0.1, 0.07, 16, ("pvd", "h5"), 1.0)
    (f,) = s.filaments
    assert (f.shape, f.params) == ("circle", {"radius": 1.0, "center": (0.0, 0.0, 0.0)})
    assert (f.periodic, f.perturbation, f.properties) == (False, (2, 0.0), {})
    # data: every key resolved, and only the model's: no [physics], no [effects]
    for table in ("grid", "output"):
        assert set(s.data[table]) == set(COMMON[table]), table
    # (the keys of time.dt = "auto" only in an adaptive scene)
    assert set(s.data["time"]) == {*COMMON["time"], "gauge"} - set(ADAPTIVE_KEYS)
    assert "physics" not in s.data and "effects" not in s.data
    assert s.data["filament"][0] == {"shape": "circle", "radius": 1.0, "center": [0, 0, 0],
                                     "perturbation": {"mode": 2, "amplitude": 0.0}}


def test_a_rod_resolves_its_own_keys_and_its_effects():
    s = scene(model="kirchhoff", effects={"contact": {}})
    assert s.physics == {"bending": 1.0, "twisting": 1.0,
                         "drag": {"translational": 1.0, "rotational": 1.0}}
    assert s.physics.drag.rotational == 1.0
    assert set(s.data["physics"]) == set(KirchhoffRod.physics)
    contact = s.effects["contact"]
    assert contact == {"enabled": True, "law": "ramp", "distance": 10.0, "stiffness": 100.0,
                       "exclude": 20, "power": 10.0, "cutoffs": ((12.0, 0.005), (8.0, 0.1))}
    assert list(s.data["effects"]["contact"]) == ["enabled", *(
        k for k, key in ContactForce.keys.items() if key.default is not None)]   # not radius
    assert s.filaments[0].properties == {"twist": {"total": 0.0, "profile": "uniform"}}


def test_model_dependent_defaults():
    assert scene(model="vortex").scheme == "cnlf"
    assert scene(model="kirchhoff").scheme == "sbdf4"
    assert scene(time={"formulation": "cartesian"}).scheme == "rk4"
    rod = scene(model="kirchhoff", filament=[{"shape": "circle", "twist": {"total": 5.0}}])
    assert rod.filaments[0].properties.twist == {"total": 5.0, "profile": "uniform"}
    assert "gauge" not in rod.data["time"] and "circulation" not in rod.data["filament"][0]
    assert "contact" in scene(model="kirchhoff", effects={"contact": {"law": "thesis"}}).effects
    off = scene(model="kirchhoff", effects={"contact": {"enabled": False}})
    assert "contact" not in off.effects and off.data["effects"]["contact"]["enabled"] is False
    ring = scene(model="vortex")
    assert ring.effects == {} and ring.data["effects"] == {"interaction": "none"}
    pair = scene(model="vortex", effects={"interaction": "biot_savart"})
    assert list(pair.effects) == ["biot_savart"] and pair.physics == {"core_size": 0.05}


def test_name_defaults_to_file_stem_and_int_is_a_float(tmp_path):
    s = load_scene(write(tmp_path, '[[filament]]\nshape = "circle"\nradius = 2\n', "ring.toml"))
    assert s.name == "ring" and s.filaments[0].params["radius"] == 2.0
    assert isinstance(s.filaments[0].params["radius"], float)


def test_a_single_filament_table_is_accepted():
    s = scene_from_dict({"filament": {"shape": "ellipse", "axes": [3, 1]}})
    assert s.filaments[0].params["axes"] == (3.0, 1.0)


def test_reference_lists_every_key_with_its_default():
    text = reference()
    assert "physics.drag.translational" in text and "effects.contact.cutoffs" in text
    assert "filament(periodic helix).pitch" in text and "6.28318" in text
    for model in ("curvature_flow", "kirchhoff", "vortex"):
        assert f"### Model `{model}`" in text
    for effect in ("contact", "kmd", "biot_savart"):
        assert f"### Effect `{effect}`" in text
    assert "effects.interaction" in text and "time.gauge" in text


# --- errors ------------------------------------------------------------------------------------
BAD = [  # (scene dict, dotted key, words that must be in the message)
    ({"grid": {"points": 255}}, "grid.points", ["255", "even"]),
    ({"grid": {"points": 8}}, "grid.points", ["8", ">= 16"]),
    ({"grid": {"points": 256.0}}, "grid.points", ["integer"]),
    ({"time": {"dt": True}}, "time.dt", ["True", "number"]),
    ({"time": {"dt": "0.1"}}, "time.dt", ["'0.1'", "number"]),
    ({"time": {"end": -1}}, "time.end", ["-1", "> 0"]),
    ({"time": {"dt": float("inf")}}, "time.dt", ["finite"]),
    ({"time": {"dt": 0.003}}, "time.dt", ["0.003", "divide output.every", "0.0030303"]),
    ({"time": {"dt": 0.5}}, "time.dt", ["0.5", "<= output.every"]),
    ({"output": {"checkpoint_every": 0.25}}, "output.checkpoint_every",
     ["0.25", "multiple of output.every"]),
    ({"model": "kirchoff"}, "model", ["'kirchoff'", "did you mean 'kirchhoff'", "'vortex'"]),
    ({"time": {"scheme": "sbdf5"}}, "time.scheme", ["'sbdf5'", "'sbdf4'", "'cnlf'"]),
    ({"model": "kirchhoff", "time": {"formulation": "ktau"}}, "time.formulation",
     ["'ktau'", "curvature_flow"]),
    ({"model": "vortex", "time": {"formulation": "cartesian"}}, "time.formulation",
     ["'cartesian'", "curvature_flow"]),
    ({"time": {"scheme": "rk4"}}, "time.scheme", ["'rk4'", "cartesian"]),
    ({"time": {"formulation": "cartesian", "scheme": "sbdf2"}}, "time.scheme",
     ["'sbdf2'", "'rk4'"]),
    ({"model": "vortex", "time": {"gauge": "lambda3"}}, "time.gauge",
     ["'lambda3'", "curvature_flow"]),
    ({"time": {"gauge": "bishop"}}, "time.gauge", ["'bishop'", "'uniform'", "'lambda3'"]),
    ({"effects": {"contact": {"enabled": True}}}, "effects.contact",
     ["kirchhoff", "effects of model 'curvature_flow': 'flow'"]),
    ({"model": "kirchhoff", "effects": {"contakt": {}}}, "effects.contakt",
     ["unknown effect", "did you mean 'contact'"]),
    ({"model": "kirchhoff", "effects": {"contact": True}}, "effects.contact",
     ["True", "table of effect 'contact'"]),
    ({"model": "kirchhoff", "effects": {"contact": {"lw": "ramp"}}}, "effects.contact.lw",
     ["unknown key of effect 'contact'", "did you mean 'law'"]),
    ({"model": "kirchhoff", "effects": {"contact": {"law": "soft"}}}, "effects.contact.law",
     ["'soft'", "'ramp'", "'thesis'"]),
    ({"model": "kirchhoff", "effects": {"contact": {"exclude": -1}}},
     "effects.contact.exclude", ["-1", ">= 0"]),
    ({"model": "kirchhoff", "effects": {"contact": {"cutoffs": [[12, 0.1, 3]]}}},
     "effects.contact.cutoffs", ["2 numbers"]),
    ({"effects": {"interaction": "kmd"}}, "effects.interaction", ["'kmd'", "vortex"]),
    ({"model": "vortex", "effects": {"interaction": "kdm"}}, "effects.interaction",
     ["did you mean 'kmd'", "'biot_savart'"]),
    ({"model": "kirchhoff", "physics": {"bendng": 1.0}}, "physics.bendng",
     ["unknown key for model 'kirchhoff'", "did you mean 'bending'", "twisting"]),
    ({"physics": {"bending": 1.0}}, "physics.bending",
     ["unknown key for model 'curvature_flow'", "takes no physics keys"]),
    ({"model": "vortex", "physics": {"bending": 1.0}}, "physics.bending",
     ["model 'vortex'", "allowed keys: core_size"]),
    ({"model": "kirchhoff", "physics": {"core_size": 1.0}}, "physics.core_size",
     ["model 'kirchhoff'", "bending, twisting, drag"]),
    ({"model": "kirchhoff", "physics": {"drag": {"translational": 1, "rotationl": 2}}},
     "physics.drag.rotationl", ["unknown key", "did you mean 'rotational'"]),
    ({"model": "kirchhoff", "physics": {"drag": 3}}, "physics.drag", ["3", "table"]),
    ({"model": "kirchhoff", "physics": {"twisting": 0}}, "physics.twisting", ["0", "> 0"]),
    ({"physics": 3}, "physics", ["3", "table"]),
    ({"time": 5}, "time", ["5", "table"]),
    ({"time": {"dt": 0.01, "end": 0.001}}, "time.end", ["0.001", "shorter than one step",
                                                         "time.dt = 0.01"]),
    ({"time": [{"dt": 0.1}]}, "time", ["table"]),
    ({"output": {"formats": ["pvd", "vtu"]}}, "output.formats", ["'vtu'", "'vtkhdf'"]),
    ({"output": {"formats": []}}, "output.formats", ["non-empty"]),
    ({"output": {"tube": {"sides": 2}}}, "output.tube.sides", ["2", ">= 3"]),
    ({"outptu": {}}, "outptu", ["unknown key", "did you mean 'output'"]),
    ({"name": "a/b"}, "name", ["'a/b'", "'/'"]),
    ({"name": ".."}, "name", ["'..'", "plain file name"]),
    ({"name": "."}, "name", ["'.'", "plain file name"]),
    ({"filament": []}, "filament", ["exactly 1 [[filament]]"]),
    ({"filament": CIRCLE * 2}, "filament", ["2 filaments", "exactly 1"]),
    ({"model": "vortex", "filament": []}, "filament", ["at least 1"]),
    ({"filament": [{"radius": 1}]}, "filament[0].shape", ["missing", "'thesis_curve'"]),
    ({"filament": [{"shape": "circel"}]}, "filament[0].shape", ["did you mean 'circle'"]),
    ({"filament": [{"shape": "circle", "raduis": 2}]}, "filament[0].raduis",
     ["unknown key for shape 'circle'", "did you mean 'radius'"]),
    ({"filament": [{"shape": "circle", "axes": [1, 2]}]}, "filament[0].axes",
     ["unknown key for shape 'circle'"]),
    ({"filament": [{"shape": "circle", "radius": -1}]}, "filament[0].radius", ["-1", "> 0"]),
    ({"filament": [{"shape": "circle", "center": [0, 0]}]}, "filament[0].center",
     ["3 numbers"]),
    ({"filament": [{"shape": "circle", "twist": {"total": 5}}]}, "filament[0].twist",
     ["is for model 'kirchhoff' only", "model is 'curvature_flow'"]),
    ({"model": "kirchhoff", "filament": [{"shape": "circle", "twist": {"totl": 5}}]},
     "filament[0].twist.totl", ["did you mean 'total'"]),
    ({"model": "kirchhoff", "filament": [{"shape": "circle",
                                           "twist": {"profile": "gauss"}}]},
     "filament[0].twist.profile", ["'gauss'", "'localized'", "'sine'"]),
    ({"filament": [{"shape": "circle", "circulation": 2}]}, "filament[0].circulation",
     ["vortex"]),
    ({"filament": [{"shape": "helix", "periodic": True}]}, "filament[0].periodic",
     ["vortex", "curvature_flow"]),
    ({"model": "vortex", "filament": [{"shape": "circle", "periodic": True}]},
     "filament[0].periodic", ["'circle'", "'helix'"]),
    ({"model": "vortex", "filament": [{"shape": "helix", "periodic": True,
                                        "major_radius": 2}]},
     "filament[0].major_radius", ["unknown key", "periodic = true"]),
    ({"filament": [{"shape": "helix", "major_radius": 1.0}]}, "filament[0].major_radius",
     ["1.0", "must exceed radius"]),
    ({"filament": [{"shape": "helix", "axis": "x"}]}, "filament[0].axis", ["'x'", "'z'"]),
    ({"filament": [{"shape": "helix", "turns": 2.5}]}, "filament[0].turns", ["integer"]),
    ({"filament": [{"shape": "circle", "perturbation": {"mode": 0}}]},
     "filament[0].perturbation.mode", [">= 1"]),
    ({"filament": [{"shape": "circle", "perturbation": {"amp": 0.1}}]},
     "filament[0].perturbation.amp", ["did you mean 'amplitude'"]),
    ({"filament": [{"shape": "fourier", "x": [0, 1]}]}, "filament[0].x", ["odd length"]),
    ({"filament": [{"shape": "fourier", "x": [0], "y": [1], "z": [2]}]}, "filament[0].x",
     ["single point"]),
    ({"filament": [{"shape": "points"}]}, "filament[0].points", ["missing"]),
    ({"filament": [{"shape": "points", "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}]},
     "filament[0].points", ["at least 4"]),
    ({"filament": [{"shape": "points",
                    "points": [[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]]}]},
     "filament[0].points", ["consecutive repeated points"]),
    ({"filament": [{"shape": "points",
                    "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0]]}]},
     "filament[0].points", ["at least 4 distinct points, got 3"]),
    ({"filament": [{"shape": "points",
                    "points": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]}]},
     "filament[0].points", ["one straight line", "span a plane"]),
    ({"filament": [{"shape": "points", "points": [[0, 0, 0], [1, 0], [0, 1, 0], [1, 1, 0]]}]},
     "filament[0].points", ["3 numbers"]),
    ({"filament": [{"shape": "file"}]}, "filament[0].path", ["missing"]),
    ({"filament": [{"shape": "file", "path": "no/such.vtp"}]}, "filament[0].path",
     ["'no/such.vtp'", "no such curve file"]),
]


@pytest.mark.parametrize("data, key, words", BAD, ids=[b[1] + ":" + b[2][0] for b in BAD])
def test_every_error_names_file_key_and_value(data, key, words):
    err = error_of(scene, **data)
    message = str(err)
    assert err.key == key and err.file == "<dict>"
    # the value, as the file spells it; a missing key has none to show
    assert message.startswith(f"<dict>: {key}: missing" if err.value is None
                              else f"<dict>: {key} = ")
    for word in words:
        assert word in message, (word, message)


def test_did_you_mean_message_in_a_file(tmp_path):
    path = write(tmp_path, 'model = "kirchhoff"\n[[filament]]\nshape = "circle"\n'
                           '[physics]\nbendng = 1.0\n')
    err = error_of(load_scene, path)
    assert str(err).startswith(f"{path}: physics.bendng = 1.0: unknown key for model "
                               "'kirchhoff'; did you mean 'bending'?")


def test_a_scene_file_may_start_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b'\xef\xbb\xbfname = "bom"\n[[filament]]\nshape = "circle"\n')
    assert load_scene(path).name == "bom"


def test_unreadable_scene_files(tmp_path):
    assert "no such scene file" in str(error_of(load_scene, tmp_path / "gone.toml"))
    assert "cannot read" in str(error_of(load_scene, tmp_path))
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    assert "UTF-8" in str(error_of(load_scene, binary))


@pytest.mark.parametrize("text, line", [("name = \"x\"\nmodel = = 2\n", 2),
                                        ("[time]\ndt = 0.1\n[time]\nend = 2\n", 3),
                                        ("a = 1\nb = [1,\n", 3)])
def test_toml_syntax_errors_give_the_line(tmp_path, text, line):
    path = write(tmp_path, text)
    message = str(error_of(load_scene, path))
    assert message.startswith(f"{path}: TOML syntax error") and f"line {line}" in message


# --- overrides ---------------------------------------------------------------------------------
def test_parse_overrides_takes_toml_values_or_bare_strings():
    got = parse_overrides(["time.dt=0.01", 'output.formats=["pvd"]', "name=foo",
                           "effects.contact.enabled=false", "grid.points = 128",
                           "filament.0.center=[1, 2, 3]"])
    assert got == {"time.dt": 0.01, "output.formats": ["pvd"], "name": "foo",
                   "effects.contact.enabled": False, "grid.points": 128,
                   "filament.0.center": [1, 2, 3]}
    assert isinstance(got["grid.points"], int)
    err = error_of(parse_overrides, ["time.dt"])
    assert err.file == "--set" and "KEY=VALUE" in str(err)
    assert error_of(parse_overrides, ["time..dt=1"]).file == "--set"


def test_values_are_shown_as_the_scene_file_spells_them(tmp_path):
    path = write(tmp_path, 'foo = {bar = 1}\n[time]\nend = 1979-05-27\n'
                           '[[filament]]\nshape = "circle"\n')
    assert "foo = {bar = 1}: unknown key" in str(error_of(load_scene, path))
    path = write(tmp_path, '[time]\nend = 1979-05-27\n[[filament]]\nshape = "circle"\n')
    assert "time.end = 1979-05-27: must be a number" in str(error_of(load_scene, path))


@pytest.mark.parametrize("key, words", [
    ("filament.-1.radius", ["filament index -1 out of range", "0..1"]),
    ("filament.2.radius", ["filament index 2 out of range", "0..1"]),
    ("effects.obstacle.0.kind", ["effects.obstacle is not a list of tables", "no index 0"]),
])
def test_an_override_of_an_item_that_is_not_there(tmp_path, key, words):
    path = write(tmp_path, 'model = "vortex"\n[time]\ndt = 0.01\n'
                           '[[filament]]\nshape = "circle"\n[[filament]]\nshape = "circle"\n')
    message = str(error_of(load_scene, path, overrides={key: 2.0}))
    assert message.startswith(f"{path}: {key} = 2.0: ")
    for word in words:
        assert word in message, (word, message)


def test_a_table_override_sets_its_keys_and_keeps_the_others(tmp_path):
    """--set 'time={end=0.2}' is time.end = 0.2: the file's time.dt stays (it used to be
    replaced by the default, a run ten times longer with another answer)."""
    path = write(tmp_path, '[time]\ndt = 0.01\nend = 0.1\n[[filament]]\nshape = "circle"\n')
    scene = load_scene(path, overrides={"time": {"end": 0.2}})
    assert (scene.dt, scene.end) == (0.01, 0.2)


@pytest.mark.parametrize("overrides", [{1: 2}, [("time.end", 1)], "time.end=1"])
def test_overrides_that_are_not_a_table_of_dotted_keys_are_a_type_error(tmp_path, overrides):
    path = write(tmp_path, '[[filament]]\nshape = "circle"\n')
    with pytest.raises(TypeError, match="overrides map dotted scene keys to values"):
        load_scene(path, overrides=overrides)


def test_an_override_reaches_the_item_of_a_list_of_tables():
    scene = load_scene(EXAMPLES / "ring_on_wall.toml",
                       overrides={"effects.obstacle.0.stiffness": 50.0})
    assert scene.effects["obstacle"][0].stiffness == 50.0


def test_a_table_override_of_an_item_sets_its_keys_and_keeps_the_others():
    """--set 'effects.obstacle.0={stiffness=50}' and 'filament.1={radius=2}' are the dotted
    keys of the item (they were refused: "not a table", "not a key"); not a table: one line."""
    wall = load_scene(EXAMPLES / "ring_on_wall.toml")
    scene = load_scene(EXAMPLES / "ring_on_wall.toml",
                       overrides=parse_overrides(["effects.obstacle.0={stiffness=50}"]))
    assert scene.effects["obstacle"][0].stiffness == 50.0
    assert scene.effects["obstacle"][0].kind == wall.effects["obstacle"][0].kind
    assert scene.effects["obstacle"][0].rod_radius == wall.effects["obstacle"][0].rod_radius
    pair = load_scene(EXAMPLES / "vortex_pair.toml", overrides=parse_overrides(
        ["filament.1={radius=0.4}", "filament={circulation=2.0}"]))
    assert [f.params["radius"] for f in pair.filaments] == [0.3, 0.4]
    assert [f.properties["circulation"] for f in pair.filaments] == [2.0, 2.0]
    assert [f.params["center"] for f in pair.filaments] == [(-0.5, 0, 0), (0.5, 0, 0)]
    for dotted, value, words in [("effects.obstacle.0", 3, "an item of [[effects.obstacle]] "
                                  "is a table"),
                                 ("effects.obstacle.1", {"stiffness": 1.0}, "out of range"),
                                 ("filament.0", 2, "an item of [[filament]] is a table")]:
        error = error_of(load_scene, EXAMPLES / ("vortex_pair.toml" if dotted[0] == "f" else
                                                 "ring_on_wall.toml"), {dotted: value})
        assert error.key == dotted and words in str(error), str(error)
    for dotted, value in [("effects.obstacle.0", {"stiffness": 1.0}),   # no [[effects.obstacle]]
                          ("effects.obstacle.0.stiffness", 1.0)]:        # the same line
        error = error_of(load_scene, EXAMPLES / "clover.toml", {dotted: value})
        assert error.key == dotted and "effects.obstacle is not a list of tables " \
            "([[effects.obstacle]]): no index 0 to set" in str(error), str(error)


def test_overrides_reach_every_level(tmp_path):
    path = write(tmp_path, 'model = "vortex"\n[time]\ndt = 0.01\n'
                           '[[filament]]\nshape = "circle"\n[[filament]]\nshape = "circle"\n')
    s = load_scene(path, overrides=parse_overrides(
        ["time.dt=0.02", "filament.radius=2", "filament.1.center=[0, 0, 1]", "time.end=3",
         "effects.interaction=kmd", "physics.core_size=0.5"]))
    assert (s.dt, s.end, list(s.effects), s.physics.core_size) == (0.02, 3.0, ["kmd"], 0.5)
    assert [f.params["radius"] for f in s.filaments] == [2.0, 2.0]
    assert [f.params["center"] for f in s.filaments] == [(0, 0, 0), (0, 0, 1)]
    assert load_scene(path).dt == 0.01                     # the file is not changed
    assert "unknown key" in str(error_of(load_scene, path, {"time.dtt": 0.1}))
    assert "out of range" in str(error_of(load_scene, path, {"filament.2.radius": 1.0}))
    assert "not a table" in str(error_of(load_scene, path, {"time.dt.x": 1.0}))
    assert error_of(load_scene, path, {"time.dt": "fast"}).key == "time.dt"


def test_scene_from_dict_does_not_modify_its_input():
    data = {"filament": [{"shape": "circle"}], "time": {"dt": 0.01}}
    s = scene_from_dict(data, overrides={"filament.radius": 3.0, "time.dt": 0.05})
    assert s.dt == 0.05 and s.filaments[0].params["radius"] == 3.0
    assert data == {"filament": [{"shape": "circle"}], "time": {"dt": 0.01}}


def test_values_from_python_are_taken_as_toml_would_give_them(tmp_path):
    """numpy scalars and arrays, tuples: the numbers and lists they are (np.int64(64) points
    were refused as not an integer); an integer too large for a float, a key that is not a
    string, tables nested without end: one-line SceneErrors (were OverflowError, TypeError,
    RecursionError)."""
    import numpy as np

    path = write(tmp_path, '[[filament]]\nshape = "circle"\n')
    s = load_scene(path, overrides={"grid.points": np.int64(64), "time.end": np.float32(0.5),
                                    "filament.center": np.array([0.0, 1.0, 0.0])})
    assert (s.points, s.end, s.data["filament"][0]["center"]) == (64, 0.5, [0.0, 1.0, 0.0])
    assert type(s.points) is int and type(s.end) is float
    t = scene_from_dict({"grid": {"points": np.int32(32)},
                         "filament": ({"shape": "circle", "center": (0, 1, 0)},)})
    assert t.points == 32 and t.data["filament"][0]["center"] == [0.0, 1.0, 0.0]
    deep = cur = {}
    for _ in range(3000):
        cur["a"] = cur = {}
    for bad, words in (({"time.end": 10**5000}, "an integer of about 5001 digits"),
                       ({"grid.points": 10**400}, "grid.points = an integer of about 401 digits: "
                        "out of range"), ({"time": {1: 2}}, "time.1 = 2: a key must be a "
                                          "string"), ({"effects": deep}, "nested more than")):
        with pytest.raises(SceneError, match=words):
            load_scene(path, overrides=bad)
    with pytest.raises(SceneError, match="nested more than"):
        scene_from_dict(deep)


def test_default_checkpoint_interval_is_a_multiple_of_the_output_interval():
    assert scene(output={"every": 0.3}).output.checkpoint_every == pytest.approx(1.2)
    assert scene(output={"every": 0.02}).output.checkpoint_every == pytest.approx(1.0)
    assert scene(output={"every": 2.5}).output.checkpoint_every == 2.5


def test_dt_that_divides_up_to_rounding_is_accepted():
    assert scene(time={"dt": 0.1 / 3}).dt == pytest.approx(0.1 / 3)
    assert scene(time={"dt": 0.00125}, output={"every": 0.05, "checkpoint_every": 0.35}).dt == \
        0.00125


# --- round trip --------------------------------------------------------------------------------
def _round_trip(tmp_path, s: Scene) -> Scene:
    text = s.to_toml()
    tomllib.loads(text)                                    # valid TOML
    again = load_scene(write(tmp_path, text, "resolved.toml"))
    assert again == s and again.data == s.data
    assert again.to_toml() == text                         # a fixed point
    return again


def test_round_trip_kirchhoff_with_contact(tmp_path):
    s = scene_from_dict({
        "name": 'clover "5" é', "model": "kirchhoff", "grid": {"points": 128},
        "time": {"dt": 0.00125, "end": 12.0, "scheme": "sbdf2"},
        "filament": [{"shape": "circle", "twist": {"total": 5.0, "profile": "localized"},
                      "perturbation": {"mode": 3, "amplitude": 1e-3}}],
        "physics": {"bending": 2, "drag": {"rotational": 10.0}},
        "effects": {"contact": {"law": "thesis", "cutoffs": [[14, 0.004], [8, 0.04]]}},
        "output": {"every": 0.05, "formats": ["vtkhdf"], "tube": {"radius": 0.1}}})
    again = _round_trip(tmp_path, s)
    assert again.name == 'clover "5" é' and again.effects["contact"].cutoffs == \
        ((14.0, 0.004), (8.0, 0.04))


def test_round_trip_vortex_pair_and_shapes(tmp_path):
    helix = {"shape": "helix", "periodic": True, "radius": 0.3}
    s = scene_from_dict({
        "model": "vortex", "time": {"dt": 0.00125}, "effects": {"interaction": "kmd"},
        "filament": [{**helix, "center": [-0.5, 0, 0], "circulation": 1.0},
                     {**helix, "center": [0.5, 0, 0], "circulation": -1.0},
                     {"shape": "fourier", "x": [0, 1, 0, 0.1, 0], "y": [0, 0, 1], "z": [1]},
                     {"shape": "points", "points": [[1, 0, 0], [0, 1, 0], [-1, 0, 0],
                                                    [0, -1, 0.5], [1, 0, 0]]},
                     {"shape": "trefoil", "scale": 0.5}, {"shape": "helix", "turns": 3}]})
    assert s.filaments[0].params["pitch"] == 2 * math.pi and s.filaments[0].periodic
    assert len(s.filaments[3].params["points"]) == 4          # the closing point is dropped
    assert s.filaments[5].params["major_radius"] == 3.0
    _round_trip(tmp_path, s)


def test_round_trip_curvature_flow_with_file_shape(tmp_path):
    (tmp_path / "curves").mkdir()
    (tmp_path / "curves" / "c.vtp").write_text("<?xml version='1.0'?>")
    s = load_scene(write(tmp_path, '[time]\nformulation = "cartesian"\ngauge = "lambda3"\n'
                                   '[[filament]]\nshape = "file"\npath = "curves/c.vtp"\n'))
    assert s.scheme == "rk4" and s.time.gauge == "lambda3"
    assert s.filaments[0].params["path"] == str((tmp_path / "curves" / "c.vtp").resolve())
    sub = tmp_path / "elsewhere"
    sub.mkdir()
    _round_trip(sub, s)                                       # the resolved path still works
