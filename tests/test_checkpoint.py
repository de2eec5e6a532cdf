"""Checkpoints (filvtk/output/checkpoint.py): the file layout, atomic replacement, bad files."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from filvtk.errors import SceneError
from filvtk.output.checkpoint import load_checkpoint, save_checkpoint, write_checkpoint

STATE = {"scene_key": "0123abcd",
         "stepper": {"u": np.linspace(0.0, 1.0, 12).reshape(3, 4), "nsteps": 40,
                     "history": np.arange(6.0)},
         "model": {"sigma": np.array([0.5, -0.25])}}


def assert_same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys() and a["scene_key"] == b["scene_key"]
    for part in ("stepper", "model"):
        if part in a:
            assert a[part].keys() == b[part].keys()
            for key, value in a[part].items():
                assert np.array_equal(np.asarray(value), b[part][key])


def test_a_checkpoint_reads_back_exactly(tmp_path):
    path = tmp_path / "checkpoint.h5"
    write_checkpoint(path, STATE, 0.75)
    state, frame_time = load_checkpoint(path)
    assert frame_time == 0.75
    assert_same_state(STATE, state)
    assert state["stepper"]["u"].dtype == np.float64


def test_the_file_layout_is_the_one_earlier_runs_wrote(tmp_path):
    """Attributes scene_key and frame_time, groups stepper and model of datasets: a file made
    by hand in that layout loads, and write_checkpoint writes it."""
    by_hand = tmp_path / "old.h5"
    with h5py.File(by_hand, "w") as h5:
        h5.attrs["scene_key"] = STATE["scene_key"]
        h5.attrs["frame_time"] = 2.5
        for part in ("stepper", "model"):
            grp = h5.create_group(part)
            for key, value in STATE[part].items():
                grp[key] = np.asarray(value)
    state, frame_time = load_checkpoint(by_hand)
    assert frame_time == 2.5
    assert_same_state(STATE, state)
    written = tmp_path / "new.h5"
    write_checkpoint(written, STATE, 2.5)
    with h5py.File(by_hand, "r") as a, h5py.File(written, "r") as b:
        assert dict(a.attrs) == dict(b.attrs)
        assert set(a) == set(b) == {"stepper", "model"}
        for part in a:
            assert set(a[part]) == set(b[part])
            for key in a[part]:
                assert a[part][key].dtype == b[part][key].dtype
                assert np.array_equal(a[part][key][()], b[part][key][()])


def test_a_model_without_state_has_no_model_part(tmp_path):
    class Sim:
        def state_dict(self):
            return {"scene_key": "k", "stepper": STATE["stepper"]}

    path = tmp_path / "checkpoint.h5"
    save_checkpoint(Sim(), path, 0.1)
    state, _ = load_checkpoint(path)
    assert set(state) == {"scene_key", "stepper"}
    with h5py.File(path, "r") as h5:
        assert len(h5["model"]) == 0


def test_a_failed_write_leaves_the_previous_checkpoint(tmp_path):
    path = tmp_path / "checkpoint.h5"
    write_checkpoint(path, STATE, 0.5)
    before = path.read_bytes()
    bad = {**STATE, "stepper": {"u": np.ones(3), "what": object()}}    # h5py cannot store it
    with pytest.raises(TypeError):
        write_checkpoint(path, bad, 0.6)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.h5"]


@pytest.mark.parametrize("content", [b"not an HDF5 file", None])
def test_an_unreadable_checkpoint_is_a_scene_error(tmp_path, content):
    path = tmp_path / "checkpoint.h5"
    if content is None:                       # an HDF5 file, but not a checkpoint
        with h5py.File(path, "w") as h5:
            h5.create_group("stepper")
    else:
        path.write_bytes(content)
    with pytest.raises(SceneError) as err:
        load_checkpoint(path)
    assert err.value.key == "--resume" and str(path) in str(err.value)


def test_a_resume_to_an_end_before_the_checkpoint_is_refused(tmp_path):
    """Resumed with a time.end the run has passed, it ended "ok" with 0 steps and rewrote
    scene.toml to that end while the frames, state.h5 and the checkpoint went further; now a
    SceneError naming time.end, the folder untouched.  A later end continues the run."""
    from conftest import EXAMPLES

    import filvtk
    from filvtk.output import read_run

    def scene(end):
        return filvtk.load_scene(EXAMPLES / "shrinking_circle.toml", overrides={"time.end": end})

    out = tmp_path / "run"
    filvtk.run(scene(0.03), out, progress=False)
    before = (out / "scene.toml").read_text()
    with pytest.raises(SceneError, match="time.end = 0.01: the run in .* is at t = 0.03 "
                                         "already, past this end"):
        filvtk.run(scene(0.01), out, resume=True, progress=False)
    assert (out / "scene.toml").read_text() == before
    assert filvtk.run(scene(0.03), out, resume=True, progress=False).steps == 0
    assert filvtk.run(scene(0.05), out, resume=True, progress=False).frames == 2
    assert read_run(out).times[-1] == pytest.approx(0.05)


def test_an_adaptive_run_resumes_to_a_later_end_as_one_run_to_it(tmp_path):
    """time.dt = "auto": the default time.dt_min (1e-9 time.end) moved with the end, and the
    resume was refused as "a different scene"; now it continues, bitwise as one run to the
    later end.  A dt_min given in the scene still counts."""
    from conftest import EXAMPLES

    import filvtk

    def scene(end, **more):
        return filvtk.load_scene(EXAMPLES / "ring_on_wall.toml", overrides={
            "grid.points": 64, "time.dt": "auto", "time.end": end,
            "output.checkpoint_every": 0.5, **more})

    resumed, whole = tmp_path / "resumed", tmp_path / "whole"
    filvtk.run(scene(1.0), resumed, progress=False)
    assert filvtk.run(scene(1.5), resumed, resume=True, progress=False).frames == 5
    filvtk.run(scene(1.5), whole, progress=False)
    for name in ("diagnostics.csv", "centerline/centerline_000015.vtp"):
        assert (resumed / name).read_bytes() == (whole / name).read_bytes(), name
    with pytest.raises(SceneError) as info:                 # the line says it once
        filvtk.run(scene(2.0, **{"time.dt_min": 1e-6}), resumed, resume=True, progress=False)
    assert str(info.value).count("checkpoint.h5") == 1 and "damaged" not in str(info.value)
    assert "the checkpoint was made with a different scene" in str(info.value)
    # the steps are bounded by the dt_min of the later end, as in the run to it (the state's
    # own, of the earlier end, came back with it)
    short = filvtk.Simulation(scene(1.0), progress=False)
    short.advance(3)
    longer = filvtk.Simulation(scene(1.5), progress=False)
    longer.load_state(short.state_dict())
    assert longer.stepper.dt_min == longer.scene.time.dt_min == 1e-9 * 1.5


def test_a_checkpoint_fingerprinted_with_the_derived_dt_min_still_resumes():
    """The checkpoints written before counted the default dt_min in the scene's fingerprint."""
    from conftest import EXAMPLES

    import filvtk
    from filvtk.simulation import _scene_key

    scene = filvtk.load_scene(EXAMPLES / "ring_on_wall.toml", overrides={
        "grid.points": 64, "time.dt": "auto"})
    sim = filvtk.Simulation(scene, progress=False)
    sim.advance(3)
    state = {**sim.state_dict(), "scene_key": _scene_key(scene, derived_dt_min=True)}
    assert state["scene_key"] != _scene_key(scene)
    again = filvtk.Simulation(scene, progress=False)
    again.load_state(state, "checkpoint.h5")
    assert np.array_equal(again.stepper.u, sim.stepper.u)


def test_a_state_that_does_not_load_changes_nothing_and_an_empty_model_part_is_none():
    """A stepper part missing a key (adaptive: ``times``) raised after the stepper had
    changed; a model whose state_dict() is empty (a checkpoint keeps no group for it) is
    resumed without one."""
    from conftest import EXAMPLES

    import filvtk

    scene = filvtk.load_scene(EXAMPLES / "ring_on_wall.toml", overrides={
        "grid.points": 64, "time.dt": "auto"})
    ahead = filvtk.Simulation(scene, progress=False)
    ahead.advance(5)
    bad = ahead.state_dict()
    del bad["stepper"]["times"]
    sim = filvtk.Simulation(scene, progress=False)
    sim.advance(2)
    before = sim.state_dict()
    with pytest.raises(TypeError, match="load_state takes what state_dict"):
        sim.load_state(bad)
    after = sim.state_dict()
    assert after["stepper"]["nsteps"] == before["stepper"]["nsteps"] == 2
    assert np.array_equal(after["stepper"]["u"], before["stepper"]["u"])
    for key, value in before["model"].items():
        assert np.array_equal(after["model"][key], value), key
    sim.model.state_dict = dict                  # a model with nothing to keep
    sim.model.load_state = lambda state: None
    sim.load_state({k: v for k, v in ahead.state_dict().items() if k != "model"})
    assert sim.stepper.nsteps == 5
