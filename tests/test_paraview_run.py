"""The rules of the ParaView source's properties and frame cache, without ParaView.

``plugins/paraview/filvtk_paraview/run.py`` and ``properties.py`` are plain Python; here they
are driven the way ParaView drives them (every property pushed once with its XML default when
the source is created, then the user's values), with this venv's filvtk.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT

sys.path.insert(0, str(ROOT / "plugins" / "paraview"))
from filvtk_paraview.properties import overrides, scene_properties, scene_values  # noqa: E402
from filvtk_paraview.run import SceneRun  # noqa: E402

sys.path.remove(str(ROOT / "plugins" / "paraview"))

import filvtk  # noqa: E402

CLOVER = str(EXAMPLES / "clover.toml")
PROPS = {p.name: p for p in scene_properties()}


def created(path: str = CLOVER, **values) -> SceneRun:
    """A SceneRun as ParaView makes it: XML defaults pushed first, then ``values``."""
    run = SceneRun()
    for p in scene_properties():
        run.set_value(p.name, [0])
    run.set_path(path)
    for name, value in values.items():
        run.set_value(name, value if isinstance(value, list) else [value])
    run.refresh()
    return run


def test_the_defaults_pushed_at_creation_are_not_overrides():
    run = created()
    assert run.problem == "" and run.overridden == []
    assert run.scene.data == filvtk.load_scene(CLOVER).data


def test_a_value_equal_to_the_scenes_follows_it_and_another_overrides_it():
    run = created(DragTranslational=10.0, EndTime=0.3)
    assert run.overridden == ["EndTime"] and run.scene.end == 0.3
    run.set_value("ContactStiffness", [50.0])
    run.set_path(str(EXAMPLES / "plectoneme.toml"))
    run.refresh()
    assert run.scene.name == "plectoneme"
    assert run.scene.effects["contact"]["stiffness"] == 50.0        # the user's, kept
    assert run.scene.physics.drag.translational == 10.0
    assert run.own["ContactStiffness"] == [100.0]                  # the file's
    assert sorted(run.overridden) == ["ContactStiffness", "EndTime"]


def test_a_property_of_another_model_is_ignored_with_a_note():
    run = created(Bending=2.0)
    run.set_path(str(EXAMPLES / "thesis_curve.toml"))
    run.refresh()
    assert run.problem == "" and run.scene.model == "curvature_flow"
    assert run.notes == ["ignored (not for this scene's model 'curvature_flow'): Bending "
                         "(model kirchhoff)"]


def test_per_filament_values_and_a_wrong_count():
    pair = filvtk.load_scene(EXAMPLES / "vortex_pair.toml")
    own = scene_values(pair)
    assert own["Circulation"] == [1.0, -1.0]
    assert overrides(pair, own, {"Circulation": [2.0, -2.0]}) == {
        "filament.0.circulation": 2.0, "filament.1.circulation": -2.0}
    assert overrides(pair, own, {"Circulation": [0.5]}) == {"filament.circulation": 0.5}
    run = created(str(EXAMPLES / "vortex_pair.toml"), Circulation=[1.0, 2.0, 3.0])
    assert "Circulation = [1.0, 2.0, 3.0]: give one value" in run.problem


def test_a_contact_parameter_alone_leaves_contact_off():
    scene = filvtk.load_scene(CLOVER, overrides={"effects.contact.enabled": False})
    own = scene_values(scene)
    assert own["Contact"] == [0]
    changes = overrides(scene, own, {"ContactStiffness": [5.0]})
    assert changes == {"effects.contact.stiffness": 5.0, "effects.contact.enabled": False}
    assert "contact" not in filvtk.load_scene(CLOVER, overrides=changes).effects


def test_an_enumeration_index_out_of_range_is_named_by_the_scene():
    run = created(Scheme=99)
    assert "time.scheme = '<choice 99>'" in run.problem and "sbdf4" in run.problem


def _frame_at(run: SceneRun, index: int):
    shown, note = run.compute_to(index)
    assert shown == index and note is None
    return run.cache[run.steps[index]]


def test_a_longer_end_continues_the_run_bit_for_bit():
    """End 0.2 then 0.3 (D = 0.05): two frames computed after the first five, and the frame at
    0.3 equals that of a run straight to 0.3 bit for bit."""
    run = created(EndTime=0.2, OutputInterval=0.05)
    _frame_at(run, len(run.steps) - 1)
    assert (run.frames_computed, run.runs_started) == (5, 1)
    run.set_value("EndTime", [0.3])
    run.refresh()
    assert run.times == pytest.approx([0.05 * k for k in range(7)], abs=1e-12)
    extended = _frame_at(run, len(run.steps) - 1)
    assert (run.frames_computed, run.runs_started) == (7, 1)
    straight = created(EndTime=0.3, OutputInterval=0.05)
    expected = _frame_at(straight, len(straight.steps) - 1)
    for name in ("X", "twist", "velocity"):
        np.testing.assert_array_equal(extended.filaments[0][name], expected.filaments[0][name])


def test_a_shorter_end_off_the_grid_needs_a_restart():
    """0.3 -> 0.25 keeps every frame (0.25 was computed); 0.25 -> 0.23 needs the state at 0.23,
    which the run passed without keeping: it starts again."""
    run = created(EndTime=0.3, OutputInterval=0.05)
    _frame_at(run, len(run.steps) - 1)
    run.set_value("EndTime", [0.25])
    run.refresh()
    assert run.runs_started == 1 and run.index(0.25) == len(run.steps) - 1
    _frame_at(run, len(run.steps) - 1)
    assert run.frames_computed == 7
    run.set_value("EndTime", [0.23])
    run.refresh()
    _frame_at(run, len(run.steps) - 1)
    assert run.runs_started == 2 and run.times[-1] == pytest.approx(0.23, abs=1e-12)


def test_other_changes_restart():
    run = created(EndTime=0.1, OutputInterval=0.05)
    _frame_at(run, 2)
    run.set_value("Bending", [2.0])
    run.refresh()
    _frame_at(run, 2)
    assert run.runs_started == 2 and run.scene.physics.bending == 2.0
    run.set_value("TubeRadius", [0.2])              # a view property: no change of the run
    run.refresh()
    assert run.runs_started == 2 and run.value("TubeRadius") == 0.2
    assert "TubeRadius" not in run.overridden                  # it overrides no scene key
    assert "TubeRadius" in run.kept and "Bending" in run.kept    # the panel keeps both
    for bad in (0.0, -1.0, float("nan")):        # accepted silently: a tube turned inside out
        run.set_value("TubeRadius", [bad])
        run.refresh()
        assert run.notes.pop() == (f"TubeRadius = {bad!r}: not a value output.tube.radius "
                                   "allows; the scene file's 0.07 is used")
        assert run.value("TubeRadius") == 0.07 and "TubeRadius" not in run.kept


def test_property_names_are_unique_and_cover_every_scalar_key():
    names = [p.name for p in scene_properties()]
    assert len(names) == len(set(names))
    assert PROPS["Contact"].key == "effects.contact.enabled"
    assert PROPS["DragTranslational"].key == "physics.drag.translational"
    assert "effects.contact.cutoffs" not in {p.key for p in scene_properties()}   # a list


def test_adaptive_steps_run_and_keep_their_frames_by_time(tmp_path):
    """time.dt = "auto": the run was a TypeError traceback (its steps are not known ahead);
    now its frames are the output times, cached by time: a longer end goes on from the state
    reached (also with the default time.dt_min, derived from the end, which follows it: that
    started again), a shorter one off the output grid starts again (it is not served the
    cached frame of another time)."""
    text = (EXAMPLES / "thesis_curve.toml").read_text()
    path = tmp_path / "auto.toml"
    path.write_text(text.replace("dt     = 0.0005", 'dt     = "auto"\ndt_min = 1e-10'))
    run = created(str(path), EndTime=0.1, OutputInterval=0.02)
    assert run.problem == "" and run.scene.adaptive
    assert run.times == pytest.approx([0.0, 0.02, 0.04, 0.06, 0.08, 0.1], abs=1e-12)
    last = _frame_at(run, len(run.steps) - 1)
    assert last.time == pytest.approx(0.1, abs=1e-12) and run.frames_computed == 6
    straight = list(filvtk.Simulation(run.scene, progress=False).frames())
    np.testing.assert_array_equal(last.filaments[0]["X"], straight[-1].filaments[0]["X"])
    run.set_value("EndTime", [0.14])
    run.refresh()
    assert _frame_at(run, len(run.steps) - 1).time == pytest.approx(0.14, abs=1e-12)
    assert (run.frames_computed, run.runs_started) == (8, 1)
    run.set_value("EndTime", [0.13])
    run.refresh()
    assert _frame_at(run, len(run.steps) - 1).time == pytest.approx(0.13, abs=1e-12)
    assert run.runs_started == 2
    auto = created(str(EXAMPLES / "thesis_curve.toml"), TimeStep=0.0, EndTime=0.04,
                   OutputInterval=0.02)                    # TimeStep 0 is "auto" too
    assert auto.scene.adaptive and _frame_at(auto, 2).time == pytest.approx(0.04, abs=1e-12)
    auto.set_value("EndTime", [0.08])
    auto.refresh()
    assert _frame_at(auto, 4).time == pytest.approx(0.08, abs=1e-12)
    assert (auto.frames_computed, auto.runs_started) == (5, 1)
    assert auto.sim.stepper.dt_min == auto.scene.time.dt_min == 1e-9 * 0.08


@pytest.mark.parametrize("step", [0.0005, 0.0], ids=["fixed", "auto"])
def test_a_million_output_frames_are_offered_and_one_more_is_refused(step):
    """The limit counts the frames the source lists (time 0 and the end included)."""
    for end, problem in ((19999.98, ""), (20000.0, "1000001 output frames (time.end / "
                                                   "output.every), more than the 1e+06")):
        run = created(str(EXAMPLES / "thesis_curve.toml"), TimeStep=step, EndTime=end,
                      OutputInterval=0.02)
        assert problem in run.problem and (problem or len(run.times) == 10**6), run.problem
