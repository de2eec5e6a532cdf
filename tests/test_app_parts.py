"""The dashboard's parts without a browser: the scene form generated from the schema and its
TOML edits, the diagnostics plot's geometry, and the reading and drawing of sweep folders."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from conftest import EXAMPLES

from filvtk.app.form import UNSET, form_fields, lookup, parse_value, set_key
from filvtk.app.plot import figure, pick_columns, ticks
from filvtk.app.sweep import phase_figure, read_sweep
from filvtk.errors import SceneError
from filvtk.parts import EFFECTS, MODELS
from filvtk.scene import load_scene
from filvtk.schema import walk
from filvtk.shapes import SHAPES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCALARS = ("float", "int", "bool", "str", "choice")


def scalar_keys(schema: dict, prefix: str) -> set[str]:
    return {k for k, spec in walk(schema, prefix) if spec.kind in SCALARS}


@pytest.mark.parametrize("example", ["clover", "vortex_pair", "thesis_curve"])
def test_the_form_has_the_schema_keys_of_the_scene(example):
    """Every scalar key the scene's model, its filaments' shapes and its listed effects
    declare is in the form; vectors and lists are not."""
    raw = tomllib.loads((EXAMPLES / f"{example}.toml").read_text())
    keys = {f.key for f in form_fields(raw)}
    cls = MODELS.get(raw["model"])
    expected = {"name", "model", "grid.points", "time.dt", "time.end", "time.scheme",
                "output.every"}
    expected |= scalar_keys(cls.physics, "physics.") | scalar_keys(cls.time_keys, "time.")
    for i, fil in enumerate(raw["filament"]):
        expected |= scalar_keys(cls.filament_keys, f"filament.{i}.")
        if not fil.get("periodic"):
            expected |= scalar_keys(SHAPES[fil["shape"]], f"filament.{i}.")
        expected.add(f"filament.{i}.perturbation.amplitude")
        assert f"filament.{i}.center" not in keys
    for name, table in raw.get("effects", {}).items():
        if isinstance(table, dict):
            expected |= scalar_keys(EFFECTS.get(name).keys, f"effects.{name}.")
    assert expected <= keys
    assert "output.formats" not in keys and "output.tube.radius" not in keys


def test_an_adaptive_scene_shows_its_tolerance_in_the_form():
    raw = tomllib.loads((EXAMPLES / "thesis_curve.toml").read_text())
    assert "time.tolerance" not in {f.key for f in form_fields(raw)}
    raw["time"]["dt"] = "auto"
    keys = [f.key for f in form_fields(raw)]
    assert keys[3:8] == ["time.dt", "time.tolerance", "time.dt_min", "time.dt_max",
                         "time.dt_initial"]


@pytest.mark.parametrize("dt", [0.00125, "auto"])
def test_every_field_of_the_form_is_one_the_page_draws(dt):
    from filvtk.app.scene_form import _widget

    raw = tomllib.loads((EXAMPLES / "clover.toml").read_text())
    raw["time"]["dt"] = dt
    widgets = {f.key: _widget(f, raw) for f in form_fields(raw)}
    assert {w["kind"] for w in widgets.values()} <= {"text", "choice", "bool"}
    assert widgets["time.dt"]["value"] == str(dt)


def test_a_value_set_by_the_form_keeps_the_rest_of_the_file(tmp_path):
    text = (EXAMPLES / "plectoneme.toml").read_text()
    edited = set_key(text, "filament.0.twist.total", 3.0)
    changed = [(a, b) for a, b in zip(text.splitlines(), edited.splitlines(), strict=True)
               if a != b]
    assert changed == [('twist  = { total = 5.0, profile = "sine" }',
                        'twist  = { total = 3.0, profile = "sine" }')]
    edited = set_key(edited, "physics.drag.rotational", UNSET)       # back to the default
    edited = set_key(edited, "effects.contact.stiffness", 50.0)
    assert "# Kirchhoff rod, thesis example 2" in edited and "# A" in edited
    raw = tomllib.loads(edited)
    assert lookup(raw, "physics.drag.rotational") is None
    assert lookup(raw, "effects.contact.enabled") is True            # listed: enabled
    assert lookup(raw, "filament.0.twist.total") == 3.0
    (tmp_path / "edited.toml").write_text(edited)
    scene = load_scene(tmp_path / "edited.toml")                   # a valid scene with them
    assert scene.physics.drag.rotational == MODELS.get("kirchhoff").physics["drag"][
        "rotational"].default
    assert scene.effects["contact"]["stiffness"] == 50.0
    assert scene.filaments[0].properties["twist"]["total"] == 3.0
    fresh = set_key('model = "kirchhoff"\n[[filament]]\nshape = "circle"\n',
                    "physics.drag.rotational", 2.0)
    fresh = set_key(fresh, "effects.contact.enabled", True)
    assert tomllib.loads(fresh)["physics"] == {"drag": {"rotational": 2.0}}
    assert tomllib.loads(fresh)["effects"] == {"contact": {"enabled": True}}
    with pytest.raises(SceneError, match="no such"):
        set_key(fresh, "filament.3.radius", 1.0)


def test_form_values_are_checked_like_a_scene():
    fields = {f.key: f for f in form_fields(tomllib.loads(
        (EXAMPLES / "clover.toml").read_text()))}
    assert parse_value(fields["grid.points"], "128") == 128
    assert parse_value(fields["time.dt"], "1e-3") == 0.001
    assert parse_value(fields["time.dt"], "auto") == parse_value(fields["time.dt"], '"auto"') \
        == "auto"
    assert parse_value(fields["time.dt"], "  ") is UNSET
    assert parse_value(fields["time.scheme"], None) is UNSET
    assert parse_value(fields["effects.contact.enabled"], False) is False
    for key, value, why in (("grid.points", "255", "must be even"),
                            ("grid.points", "12.5", "integer"),
                            ("time.dt", "-1", "out of range"), ("time.dt", "abc", "a number"),
                            ("time.scheme", "euler", "must be one of"),
                            ("model", "rods", "must be one of"),
                            ("filament.0.twist.profile", "wavy", "must be one of")):
        with pytest.raises(SceneError, match=why) as err:
            parse_value(fields[key], value)
        assert str(err.value).startswith(f"{key} = ")


def test_the_plot_spans_both_runs_and_maps_clicks_back_to_times():
    a = {"time": np.linspace(0, 1, 11), "energy": np.linspace(2, 1, 11),
         "link": np.full(11, 5.0) + 2e-6 * np.arange(11) % 3}
    b = {"time": np.linspace(0, 2, 5), "energy": np.array([2, 1.5, np.nan, 1.0, 0.9])}
    fig = figure([("a", a), ("b", b)], ["energy", "link"])
    assert (fig.t0, fig.t1) == (0.0, 2.0)
    for t in (0.0, 0.37, 2.0):
        assert math.isclose(fig.time_at(fig.x_of(t)), t, abs_tol=1e-12)
    assert fig.time_at(-100) == 0.0 and fig.time_at(1e6) == 2.0
    energy, link = fig.data["panels"]
    colours = [line["colour"] for line in energy["lines"]]
    assert colours == ["#7fc8f8", "#ffb86b", "#ffb86b"]          # b's NaN splits its line
    assert [line["colour"] for line in link["lines"]] == ["#7fc8f8"]   # b has no link
    assert len({t["text"] for t in link["yticks"]}) == len(link["yticks"]) > 1
    assert [row["label"] for row in fig.data["legend"]] == ["a", "b"]
    assert figure([("a", {"time": np.zeros(1), "energy": np.ones(1)})], ["energy"]) is None
    assert pick_columns(a) == ["energy", "link"]
    assert [t for _, t in ticks(98.0, 106.5, 5)] == ["98", "100", "102", "104", "106"]
    assert [t for _, t in ticks(0.0, 0.1, 6)] == ["0.00", "0.02", "0.04", "0.06", "0.08",
                                                  "0.10"]
    assert [t for _, t in ticks(4.999997, 5.000003, 3)] == ["4.999998", "5.000000",
                                                            "5.000002"]


SWEEP = ("point,filament.0.twist.profile,filament.0.twist.total,status,exit_code,message,"
         "wall_s,t_end,writhe,shape,worker\n") + """0,localized,2,done,0,,1.5,12.0,0.5,circle,h:1
1,sine,2,done,0,,1.6,12.0,1.0,figure8,h:1
2,localized,5,done,0,,1.4,12.0,2.7,clover,h:2
3,sine,5,unstable,3,"rod crossed itself, t = 3.1",0.9,3.1,,,h:2
"""


def test_a_sweep_table_is_read_and_drawn(tmp_path):
    (tmp_path / "sweep.csv").write_text(SWEEP)
    sweep = read_sweep(tmp_path)
    assert sweep.parameters == ["filament.0.twist.profile", "filament.0.twist.total"]
    assert sweep.numeric == ["exit_code", "wall_s", "t_end", "writhe"]
    assert sweep.row(3)["message"] == "rod crossed itself, t = 3.1"
    assert sweep.point_folder(3) == tmp_path / "points" / "0003"
    fig = phase_figure(sweep, *sweep.parameters, "writhe")
    xs = [t["text"] for t in fig["xticks"]]
    assert xs == ["localized", "sine"]                           # categorical, in order
    points = {p["point"]: p for p in fig["points"]}

    assert points[0]["x"] < points[1]["x"]                      # localized left of sine
    assert points[2]["y"] < points[0]["y"]                      # Tw = 5 above Tw = 2 (SVG y)
    assert points[0]["d"].startswith(f"M{points[0]['x'] - 9:.1f},")     # a circle there
    assert points[3]["fill"] == "none" and points[3]["stroke"] == "#ff6b6b"
    assert points[2]["fill"] == "#fde725" and points[0]["fill"] == "#440154"   # viridis
    assert "clover" in points[2]["title"] and "writhe = 2.7" in points[2]["title"]
    one = phase_figure(sweep, "filament.0.twist.total", "writhe", None)
    assert len(one["points"]) == 3                                # no writhe: not drawn
    (tmp_path / "sweep.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SceneError, match="not a sweep table"):
        read_sweep(tmp_path)
