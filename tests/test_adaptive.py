"""Adaptive runs (time.dt = "auto"): the scene keys, frames at output.every exactly, the
controller against known solutions (the shrinking circle, a vortex ring's speed), extinction,
exit 3 for a tolerance that cannot be met, the dt column and progress, kill and resume."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES
from test_cli import LONG, _kill_when, filvtk, write_scene

from filvtk import SceneError, Simulation, load_scene, run
from filvtk.events import EventStream
from filvtk.output.diagnostics import read_diagnostics_csv
from filvtk.output.lock import FolderLock
from filvtk.scene import ADAPTIVE_KEYS, scene_from_dict


def circle(radius=1.0, end=0.45, every=0.05, **time) -> dict:
    return {"name": "circle", "model": "curvature_flow", "grid": {"points": 32},
            "time": {"dt": "auto", "end": end, **time},
            "filament": [{"shape": "circle", "radius": radius}],
            "output": {"every": every, "checkpoint_every": every}}


# --- the scene keys ------------------------------------------------------------------------------
def test_auto_resolves_its_keys_and_a_fixed_dt_has_none_of_them():
    scene = scene_from_dict(circle())
    t = scene.time
    assert scene.adaptive and t.dt == "auto" and scene.scheme == "sbdf4"
    assert (t.tolerance, t.dt_min, t.dt_max) == (1e-6, 1e-9 * 0.45, 0.05)
    assert t.dt_initial == pytest.approx(1e-2 * 0.05) and scene.dt == t.dt_max
    assert list(scene.data["time"])[:6] == ["dt", *ADAPTIVE_KEYS, "end"]
    again = scene_from_dict({**circle(), "time": dict(scene.data["time"])})
    assert again == scene                                    # the resolved scene reads back
    fixed = load_scene(EXAMPLES / "thesis_curve.toml")
    assert not fixed.adaptive and not set(ADAPTIVE_KEYS) & set(fixed.data["time"])


@pytest.mark.parametrize("time, key, words", [
    ({"dt": 0.01, "tolerance": 1e-4}, "time.tolerance", "auto"),
    ({"dt": "fast"}, "time.dt", "auto"),
    ({"scheme": "cnlf"}, "time.scheme", "sbdf"),
    ({"dt_min": 0.1}, "time.dt_min", "dt_max"),
    ({"dt_initial": 1.0}, "time.dt_initial", "between"),
    ({"tolerance": 0.0}, "time.tolerance", "> 0"),
])
def test_bad_adaptive_keys_are_one_line_errors(time, key, words):
    data = circle()
    data["time"].update(time)
    with pytest.raises(SceneError) as err:
        scene_from_dict(data)
    assert err.value.key == key and words in str(err.value)


def test_the_default_scheme_of_auto_is_the_models_or_sbdf2():
    with pytest.raises(SceneError) as err:                  # the example names cnlf
        load_scene(EXAMPLES / "vortex_pair.toml", overrides={"time.dt": "auto"})
    assert err.value.key == "time.scheme" and "'sbdf2'" in str(err.value)
    data = {"model": "vortex", "grid": {"points": 32}, "time": {"dt": "auto"},
            "filament": [{"shape": "circle", "radius": 1.0}]}
    assert scene_from_dict(data).scheme == "sbdf2"           # vortex's cnlf has no variable form
    data = circle()
    data["time"]["formulation"] = "cartesian"
    with pytest.raises(SceneError, match="rk4"):
        scene_from_dict(data)


# --- frames, the controller, known solutions ----------------------------------------------------
def test_frames_are_at_output_every_exactly_and_the_circle_keeps_the_tolerance():
    """Steps land on the frame times (no interpolation): the frames are at k * every exactly;
    r(t) = sqrt(r0^2 - 2t) holds to tolerance x time at every frame, and better with a
    smaller tolerance."""
    worst = {}
    for tol in (1e-4, 1e-7):
        sim = Simulation(scene_from_dict(circle(radius=1.0, end=0.45, tolerance=tol)))
        frames = list(sim.frames())
        assert [f.time for f in frames] == [k * 0.05 for k in range(10)]
        dts = [f.diagnostics["dt"] for f in frames]
        assert len(set(dts)) > 3 and all(0 < d <= 0.05 for d in dts)
        errors = [abs(f.diagnostics["length"][0] / (2 * np.pi) - math.sqrt(1 - 2 * f.time))
                  for f in frames]
        assert all(e <= tol * max(f.time, 1e-3) for e, f in zip(errors, frames, strict=True))
        worst[tol] = max(errors)
    assert worst[1e-7] < 1e-2 * worst[1e-4]
    assert frames[-1].diagnostics["dt"] < frames[1].diagnostics["dt"]   # shrinks as r -> 0


def test_the_adaptive_circle_reaches_extinction_and_stops_cleanly():
    sim = Simulation(scene_from_dict(circle(end=0.6, every=0.1, tolerance=1e-5)))
    frames = list(sim.frames())
    assert "shrunk to a point" in sim.message and "0.001 L(0)" in sim.message
    # r^2 = 1 - 2t to about tolerance x time: the numerical extinction within 1e-5 of 0.5
    assert abs(sim.time - 0.5) < 1e-5 and frames[-1].time == sim.time
    assert frames[-1].diagnostics["length"][0] < 1e-3 * 2 * np.pi


def test_a_vortex_ring_keeps_its_exact_speed_with_steps_up_to_dt_max():
    """Biot-Savart ring (theory 8.4): a steady translation, so the controller grows the step
    to dt_max; the speed stays (Gamma / 4 pi R) I(2 pi R, delta) to well within tolerance."""
    from filvtk.effects.biot_savart import ring_speed

    scene = scene_from_dict({
        "model": "vortex", "grid": {"points": 64},
        "time": {"dt": "auto", "end": 1.0, "tolerance": 1e-6, "dt_max": 0.1},
        "filament": [{"shape": "circle", "radius": 1.0, "circulation": 1.0}],
        "effects": {"interaction": "biot_savart"}, "physics": {"core_size": 0.05},
        "output": {"every": 0.5, "checkpoint_every": 0.5}})
    sim = Simulation(scene)
    frames = list(sim.frames())
    speed = frames[-1].filaments[0]["X"].mean(axis=0)[2] / frames[-1].time
    assert abs(speed / ring_speed(1.0, 0.05) - 1) < 1e-6
    assert sim.stepper.dt == 0.1 and sim.step < 80


# --- robustness ----------------------------------------------------------------------------------
def test_a_tolerance_that_cannot_be_met_is_exit_3_naming_time_and_quantity(tmp_path):
    scene = write_scene(tmp_path / "tight.toml", LONG.replace("dt = 0.0001", 'dt = "auto"\n'
                        "tolerance = 1e-12\ndt_min = 1e-3\ndt_initial = 1e-3")
                        .replace("end = 3.0", "end = 0.1"))
    res = filvtk("run", scene, "--out", tmp_path / "out", "--quiet")
    assert res.returncode == 3
    line = res.stderr.strip().splitlines()[-1]
    assert "unstable at t = " in line and "time.tolerance not met (psi)" in line
    assert "dt_min" in line


def test_dt_column_progress_and_checkpoint_of_an_adaptive_run(tmp_path):
    scene = scene_from_dict(circle(end=0.2, tolerance=1e-6))
    lines = tmp_path / "events.jsonl"
    stream = EventStream.open(str(lines), interval=0.0)
    out = run(scene, tmp_path / "out", progress=False, callbacks=[stream])
    stream.stream.close()
    table = read_diagnostics_csv(tmp_path / "out" / "diagnostics.csv")
    assert list(table)[-1] == "dt" and np.all(table["dt"] > 0) and len(set(table["dt"])) > 2
    progress = [e for e in map(json.loads, lines.read_text().splitlines())
                if e["event"] == "progress"]
    assert progress and all(0 < e["dt"] <= 0.05 for e in progress)
    assert progress[-1]["step"] == progress[-1]["total"] == out.steps
    with h5py.File(tmp_path / "out" / "checkpoint.h5", "r") as h5:
        times = h5["stepper"]["times"][...]
        assert h5.attrs["frame_time"] == 0.2 and times[0] == 0.2 and np.all(np.diff(times) < 0)
        assert h5["stepper"]["tolerance"][()] == 1e-6
    fixed = load_scene(EXAMPLES / "shrinking_circle.toml", overrides={"time.end": 0.02})
    run(fixed, tmp_path / "fixed", progress=False)
    table = read_diagnostics_csv(tmp_path / "fixed" / "diagnostics.csv")
    assert list(table)[-1] == "dt" and np.all(table["dt"] == 0.0005)


def test_kill_and_resume_of_an_adaptive_run_is_bitwise(tmp_path):
    body = LONG.replace("dt = 0.0001", 'dt = "auto"\ntolerance = 1e-7').replace(
        "end = 3.0", "end = 0.6")
    scene = write_scene(tmp_path / "auto.toml", body)
    ref = tmp_path / "ref"
    assert filvtk("run", scene, "--out", ref, "--quiet").returncode == 0
    out = tmp_path / "killed"

    events = tmp_path / "killed.events"

    def ready():                                    # the run (not its writer) at frame 8
        text = events.read_text() if events.exists() else ""
        return sum(json.loads(line)["event"] == "frame" for line in text.splitlines()
                   if line.endswith("}")) >= 8
    _kill_when(out, ["run", scene, "--out", out, "--quiet", "--events", events], ready)
    FolderLock(out, timeout=60).release()          # the killed run's writer finishes first
    with h5py.File(out / "checkpoint.h5", "r") as h5:
        assert 0 < h5.attrs["frame_time"] < 0.6
    res = filvtk("run", scene, "--out", out, "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    with h5py.File(ref / "state.h5", "r") as a, h5py.File(out / "state.h5", "r") as b:
        for key in ("time", "step", "X", "kappa1", "kappa2", "twist"):
            assert np.array_equal(a[key][...], b[key][...]), key
    with h5py.File(ref / "checkpoint.h5", "r") as a, h5py.File(out / "checkpoint.h5", "r") as b:
        for key in ("u", "f", "times", "dt", "error", "rejected"):
            assert np.array_equal(a["stepper"][key][...], b["stepper"][key][...]), key
    assert (ref / "diagnostics.csv").read_text() == (out / "diagnostics.csv").read_text()
