"""The event hook of a run (filvtk.events): callback order and counts, the stop request at a
step boundary (bitwise), run()'s stop frame and checkpoint, and a resume that writes the same
folder as a run that never stopped."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES

import filvtk
from filvtk.errors import UnstableRun
from filvtk.events import Callback, EventStream, Progress, StopRequest
from filvtk.output.checkpoint import load_checkpoint
from filvtk.simulation import Simulation, run

ROD = {"time.end": 0.3, "grid.points": 128, "output.every": 0.05,
       "output.checkpoint_every": 0.1}


def rod(**overrides):
    return filvtk.load_scene(EXAMPLES / "clover.toml", overrides={**ROD, **overrides})


def flow(**overrides):
    return filvtk.load_scene(EXAMPLES / "thesis_curve.toml",
                             overrides={"time.end": 0.1, "grid.points": 64, **overrides})


class Recorder(Callback):
    """Every call, in order: (hook, step or frame, ...)."""

    def __init__(self):
        self.calls = []

    def on_start(self, p):
        self.calls.append(("start", p))

    def on_progress(self, p):
        self.calls.append(("progress", p))

    def on_frame(self, frame):
        self.calls.append(("frame", frame))

    def on_end(self, p, status, message):
        self.calls.append(("end", p, status, message))

    def of(self, hook):
        return [c for c in self.calls if c[0] == hook]


def test_callbacks_in_order_with_a_frame_event_per_frame():
    rec = Recorder()
    sim = Simulation(flow(), progress=False, callbacks=[rec])
    frames = list(sim.frames())
    assert rec.calls[0][0] == "start" and rec.calls[0][1].step == 0
    assert rec.calls[-1][0] == "end" and rec.calls[-1][2:] == ("done", "")
    assert len(rec.of("start")) == len(rec.of("end")) == 1
    assert [c[1] for c in rec.of("frame")] == frames                 # the same objects
    steps = [c[1].step for c in rec.of("progress")]
    assert np.all(np.diff(steps) > 0) and steps[-1] == sim.total_steps
    assert all(0 < b - a <= 8 for a, b in zip([0, *steps], steps, strict=False))
    for i, call in enumerate(rec.calls):          # a frame comes after its step's progress
        if call[0] == "frame" and call[1].step > 0:
            before = [c[1].step for c in rec.calls[:i] if c[0] == "progress"]
            assert before[-1] == call[1].step
    last = rec.of("progress")[-1][1]
    assert last.fraction == 1.0 and last.time == sim.time and last.end == sim.scene.end
    assert math.isfinite(last.steps_per_second) and last.steps_per_second > 0
    assert last.eta == 0.0 and rec.calls[-1][1].step == sim.total_steps


def test_a_frame_whose_callback_raised_comes_again():
    """on_frame raises once, on the second frame: the consumer catches it and iterates again;
    that frame comes first (it was lost), then the others, each once."""
    failed = []

    class FailsOnce:
        def on_frame(self, frame):
            if frame.step > 0 and not failed:
                failed.append(frame.time)
                raise RuntimeError("a callback's bug")

    sim = Simulation(flow(), progress=False, callbacks=[FailsOnce()])
    got = []
    with pytest.raises(RuntimeError, match="a callback's bug"):
        got.extend(f.time for f in sim.frames())
    got.extend(f.time for f in sim.frames())
    every = [f.time for f in Simulation(flow(), progress=False).frames()]
    assert failed == [every[1]] and got == every


def test_a_callback_that_fails_before_the_first_frame_leaves_no_half_folder(tmp_path):
    """on_start raises: run() raises it and takes back the folder it began (scene.toml, an
    empty csv, the .pvd files, the lock), which could neither be resumed (no checkpoint) nor
    run into again without overwrite; the same run then goes into that folder."""
    class Broken:
        def on_start(self, progress):
            raise RuntimeError("a callback's bug")

    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="a callback's bug"):
        filvtk.run(flow(), out, progress=False, callbacks=[Broken()])
    assert not out.exists()
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    with pytest.raises(RuntimeError, match="a callback's bug"):
        filvtk.run(flow(), out, progress=False, callbacks=[Broken()])
    assert not (out / "scene.toml").exists() and (out / "mine.txt").read_text() == "kept"
    assert filvtk.run(flow(), out, progress=False).frames > 1      # no --overwrite needed


def test_callbacks_need_only_the_hooks_they_use():
    """A plain object with one hook works; Callback's no-op hooks are not even called."""
    seen = []

    class OnlyFrames:
        def on_frame(self, frame):
            seen.append(frame.time)

    sim = Simulation(flow(), progress=False, callbacks=[OnlyFrames(), Callback()])
    frames = list(sim.frames())
    assert seen == [f.time for f in frames]
    assert sim._dispatch().progresses == []


def test_the_progress_bar_shows_the_frames_left_to_write(monkeypatch):
    """After the steps, ProgressBar.on_output draws a second bar (frames written of those
    sent) and closes it when told the wait is over."""
    import io

    import tqdm

    from filvtk.events import ProgressBar

    monkeypatch.setattr(tqdm.tqdm, "monitor_interval", 0)   # no monitor thread left behind
    text = io.StringIO()
    bar = ProgressBar("ring", file=text)
    bar.on_output(1, 5, False)
    bar.on_output(4, 5, False)
    assert bar._writing is not None and bar._writing.n == 4 and bar._writing.total == 5
    bar.on_output(5, 5, True)
    assert bar._writing is None
    assert "ring: writing" in text.getvalue() and "1/5" in text.getvalue()
    bar.on_output(5, 5, True)                      # a second end: nothing to close


def test_advance_alone_reports_progress_and_honours_the_stop():
    rec = Recorder()
    sim = Simulation(rod(), progress=False, callbacks=[rec])
    assert sim.advance(40) and sim.step == 40
    assert [c[1].step for c in rec.calls] == [8, 16, 24, 32, 40]
    sim.stop = lambda: True
    assert not sim.advance(80) and sim.stopped and sim.step == 40


class StopAt(Callback):
    """A stop request that becomes True once progress reaches ``step``."""

    def __init__(self, step):
        self.step, self.hit = step, False

    def on_progress(self, p):
        self.hit = self.hit or p.step >= self.step

    def __call__(self):
        return self.hit


def test_stop_leaves_the_state_after_a_whole_number_of_steps():
    """Stopped inside a frame interval: the state is bitwise that of a run advanced by the
    same number of steps; frames() yields it last; a new frames() call continues, and its
    frames are those of a run that never stopped."""
    stop = StopAt(50)
    rec = Recorder()
    sim = Simulation(rod(), progress=False, callbacks=[stop, rec], stop=stop)
    frames = list(sim.frames())
    k = sim.step
    assert sim.stopped and 50 <= k < 50 + 8 and k % sim.steps_per_frame != 0
    assert frames[-1].step == k and [f.step for f in frames[:-1]] == [0, 40]
    assert rec.calls[-1][2] == "stopped" and rec.calls[-1][1].step == k
    reference = Simulation(rod(), progress=False)
    reference.advance(k)
    assert np.array_equal(sim.stepper.u, reference.stepper.u)
    assert np.array_equal(frames[-1].filaments[0]["X"], reference.frame().filaments[0]["X"])
    sim.stop = None
    rest = list(sim.frames())
    assert not sim.stopped and rec.calls[-1][2] == "done"
    straight = list(Simulation(rod(), progress=False).frames())
    assert [f.step for f in rest] == [f.step for f in straight[2:]]
    for a, b in zip(rest, straight[2:], strict=True):
        assert np.array_equal(a.filaments[0]["X"], b.filaments[0]["X"])


def test_stop_right_after_a_frame_yields_no_extra_frame():
    sim = Simulation(rod(), progress=False)
    frames = []
    for frame in sim.frames():
        frames.append(frame)
        if frame.step == 40:
            sim.stop = StopRequest()
            sim.stop.request()
    assert sim.stopped and sim.step == 40 and [f.step for f in frames] == [0, 40]


def test_end_statuses_unstable_and_closed():
    rec = Recorder()
    bad = flow(**{"grid.points": 128, "time.formulation": "cartesian", "time.scheme": "rk4",
                  "time.dt": 0.005, "time.end": 1.0, "output.every": 0.05})
    with pytest.raises(UnstableRun) as err:
        list(Simulation(bad, progress=False, callbacks=[rec]).frames())
    assert rec.calls[-1][2:] == ("unstable", str(err.value))
    rec = Recorder()
    frames = Simulation(flow(), progress=False, callbacks=[rec]).frames()
    next(frames)
    frames.close()
    assert rec.calls[-1][2] == "closed"


def test_run_stopped_writes_the_stop_frame_and_a_checkpoint_resume_is_bitwise(tmp_path):
    """run() with a stop request: the result says stopped; the folder holds the frames so far
    and the stop frame; the checkpoint is the stopped state and keeps the frames up to the
    last output time; resume=True then writes the folder of a run that never stopped."""
    ref = run(rod(), tmp_path / "ref", progress=False)
    stop = StopAt(130)
    out = tmp_path / "stopped"
    result = run(rod(), out, progress=False, callbacks=[stop], stop=stop)
    k = round(result.time / rod().dt)
    assert result.stopped and 130 <= k < 138 and not ref.stopped
    with h5py.File(out / "state.h5", "r") as h5:
        assert list(h5["step"][...]) == [0, 40, 80, 120, k]
    state, frame_time = load_checkpoint(out / "checkpoint.h5")
    assert int(state["stepper"]["nsteps"]) == k and frame_time == 120 * rod().dt
    resumed = run(rod(), out, resume=True, progress=False)
    assert not resumed.stopped and resumed.steps == ref.steps - k
    with h5py.File(ref.out / "state.h5", "r") as a, h5py.File(out / "state.h5", "r") as b:
        assert sorted(a) == sorted(b)
        for name in a:
            assert np.array_equal(a[name][...], b[name][...]), name
    with h5py.File(ref.out / "checkpoint.h5", "r") as a, \
            h5py.File(out / "checkpoint.h5", "r") as b:
        for part in ("stepper", "model"):
            for name in a[part]:
                assert np.array_equal(a[part][name][()], b[part][name][()]), name
    assert (out / "diagnostics.csv").read_text() == (ref.out / "diagnostics.csv").read_text()


def test_progress_fields():
    p = Progress(step=30, total=120, time=0.3, end=1.2, elapsed=2.0, steps_per_second=15.0)
    assert p.fraction == 0.25 and p.eta == 6.0
    assert math.isnan(Progress(0, 10, 0.0, 1.0, 0.0, math.nan).eta)


def test_event_stream_lines(tmp_path):
    """JSON lines: start, frames, progress thinned to the interval but the last one kept;
    non-finite numbers as null; a closed reader silences it without an error."""
    path = tmp_path / "events.jsonl"
    stream = EventStream.open(str(path), interval=3600.0, name="flow")
    sim = Simulation(flow(), progress=False, callbacks=[stream])
    frames = list(sim.frames())
    stream.end("done", 0, "", time=sim.time)
    stream.stream.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    kinds = [e["event"] for e in lines]
    assert kinds[0] == "start" and lines[0]["name"] == "flow" and kinds[-1] == "end"
    assert kinds.count("frame") == len(frames)
    progress = [e for e in lines if e["event"] == "progress"]
    assert len(progress) == 1 and progress[0]["step"] == sim.total_steps   # only the last
    assert lines[-1] == {"event": "end", "status": "done", "exit_code": 0, "message": "",
                         "time": sim.time}
    stream.emit("progress", eta=math.nan)          # closed file: dropped, no exception
    assert stream.stream is None


def test_event_stream_says_how_the_writing_after_the_last_step_goes(tmp_path):
    """"output" lines while run waits for its writer: thinned to the interval, the finished
    one always written; the dashboard's job shows them as its status line."""
    from filvtk.app.jobs import Job

    path = tmp_path / "events.jsonl"
    stream = EventStream.open(str(path), interval=3600.0)
    stream.on_output(1, 5, False)
    stream.on_output(3, 5, False)                  # within the interval: not written
    stream.on_output(5, 5, True)
    stream.stream.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert lines == [{"event": "output", "written": 1, "sent": 5, "finished": False},
                     {"event": "output", "written": 5, "sent": 5, "finished": True}]
    job = Job.__new__(Job)                          # the page's view of a child's lines
    job.label, job.stopping, job._lock = "ring", False, threading.Lock()
    job.last_progress = {"step": 10, "total": 10, "time": 1.0, "end": 1.0}
    job.last_output = lines[0]
    assert job.summary == "ring: writing frames 1 / 5"
    job.last_output = lines[1]
    assert job.summary == "ring: t = 1 / 1"


# --------------------------------------------------------------------------- the command line
CLI_SET = ["--set", "time.end=0.6", "--set", "grid.points=512", "--set", "output.every=0.05",
           "--set", "output.checkpoint_every=0.2"]
#: the signal test's run: 1920 steps of dt / 4 (0.7 s at N = 512, before the strands touch),
#: so that the signal sent once the progress passes step 150 finds it running, however fast
#: the rod steps
STOP_DT = 0.0003125
STOP_SET = [*CLI_SET, "--set", f"time.dt={STOP_DT}"]
BAR = re.compile(r"clover: +\d+%\|.*\| \d+/1920 \[\d\d:\d\d<\d\d:\d\d, +[\d.]+step/s, "
                 r"t=[\d.]+/0\.6 dt=0\.000313\]")          # the time and the step in use


def filvtk_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "filvtk", *map(str, args)],
                          capture_output=True, text=True, timeout=300, **kw)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_cli_signal_stops_cleanly_and_resume_is_bitwise(tmp_path, signum):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) or SIGTERM (to the group,
    as a service manager sends it): exit 130 and one line naming where it stopped and
    --resume; the checkpoint holds that state; --resume then writes the folder of a run that
    never stopped, bitwise."""
    scene = EXAMPLES / "clover.toml"
    ref = tmp_path / "ref"
    assert filvtk_cli("run", scene, "--out", ref, "--quiet", *STOP_SET).returncode == 0
    out = tmp_path / "stopped"
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "run", str(scene), "--out",
                             str(out), "--progress", "--events", "-", *STOP_SET],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    events = []
    for line in proc.stdout:
        events.append(json.loads(line))
        if events[-1]["event"] == "progress" and events[-1]["step"] >= 150:
            os.killpg(proc.pid, signum)
            break
    events += [json.loads(line) for line in proc.stdout]
    err = proc.stderr.read()
    assert proc.wait(60) == 130, err
    end = events[-1]
    assert end["event"] == "end" and end["status"] == "stopped" and end["exit_code"] == 130
    k = round(end["time"] / STOP_DT)
    told = [e for e in events if e["event"] != "output"]    # the wait for the writer aside
    assert 150 <= k < 1920 and told[-2] == {"event": "frame", "time": end["time"], "step": k}
    lines = [ln for ln in re.split(r"[\r\n]+", err) if ln.strip()]
    assert "Traceback" not in err and BAR.search(err), err      # the bar as before
    assert re.fullmatch(rf"filvtk: clover: stopped by {signum.name} at t = {end['time']:.6g} "
                        rf"\(step {k}\), before t = 0\.6; checkpoint written to .*checkpoint"
                        r"\.h5: run the same command with --resume to continue", lines[-1])
    state, frame_time = load_checkpoint(out / "checkpoint.h5")
    assert int(state["stepper"]["nsteps"]) == k and frame_time == k // 160 * 160 * STOP_DT
    res = filvtk_cli("run", scene, "--out", out, "--resume", "--quiet", *STOP_SET)
    assert res.returncode == 0, res.stderr
    with h5py.File(ref / "state.h5", "r") as a, h5py.File(out / "state.h5", "r") as b:
        for name in a:
            assert np.array_equal(a[name][...], b[name][...]), name
    with h5py.File(ref / "checkpoint.h5", "r") as a, h5py.File(out / "checkpoint.h5", "r") as b:
        assert np.array_equal(a["stepper"]["u"][...], b["stepper"]["u"][...])
        assert a["stepper"]["nsteps"][()] == b["stepper"]["nsteps"][()] == 1920


def test_cli_events_of_a_whole_run_and_of_bad_input(tmp_path):
    """--events FD (a pipe): start first, progress monotone up to the total, one frame line
    per frame of the folder, end last with status done; bad input: an end line with status
    'bad input', exit code 2 and the one-line message."""
    read, write = os.pipe()
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "run", EXAMPLES / "clover.toml",
                             "--out", tmp_path / "run", "--quiet", "--events", str(write),
                             *CLI_SET], pass_fds=(write,), stderr=subprocess.PIPE)
    os.close(write)
    with os.fdopen(read) as stream:
        events = [json.loads(line) for line in stream]
    assert proc.wait(300) == 0, proc.stderr.read()
    kinds = [e["event"] for e in events]
    assert kinds[0] == "start" and events[0]["total"] == 480 and events[0]["name"] == "clover"
    assert kinds[-1] == "end" and events[-1]["status"] == "done" and events[-1]["frames"] == 13
    frames = [e["time"] for e in events if e["event"] == "frame"]
    with h5py.File(tmp_path / "run" / "state.h5", "r") as h5:
        assert frames == list(h5["time"][...])
    steps = [e["step"] for e in events if e["event"] == "progress"]
    assert steps == sorted(set(steps)) and steps[-1] == 480
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "clover.toml").read_text().replace("points = 256",
                                                                   "points = 7"))
    res = filvtk_cli("run", bad, "--out", tmp_path / "bad", "--events", "-")
    assert res.returncode == 2
    end = json.loads(res.stdout.splitlines()[-1])
    assert end["event"] == "end" and end["status"] == "bad input" and end["exit_code"] == 2
    assert "grid.points = 7" in end["message"] and end["message"] in res.stderr


def test_events_that_cannot_be_written_are_said_once_and_the_run_goes_on(tmp_path):
    """--events to a full device (/dev/full): one warning line, the run's folder complete."""
    res = filvtk_cli("run", EXAMPLES / "clover.toml", "--out", tmp_path / "run", "--quiet",
                     "--events", "/dev/full", *CLI_SET)
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip().splitlines() == [
        "filvtk: warning: --events: cannot write the events (No space left on device); the "
        "run goes on without them"]
    with h5py.File(tmp_path / "run" / "state.h5", "r") as h5:
        assert len(h5["time"]) == 13


def test_a_simulation_takes_a_scene_and_advances_to_a_step_number():
    with pytest.raises(TypeError, match="takes a Scene"):
        Simulation({"model": "curvature_flow"})
    sim = Simulation(filvtk.load_scene(EXAMPLES / "shrinking_circle.toml"), progress=False)
    for bad in ("x", None, 1.5, float("nan"), True):
        with pytest.raises(TypeError, match="target is a step number"):
            sim.advance(bad)
    assert sim.advance(3.0) and sim.step == 3                  # a float that is a whole number


def test_the_simulations_arguments_and_states_are_checked():
    """callbacks, stop, advance_to and load_state given what they do not take: a TypeError or
    ValueError saying what they take (were 'NoneType' object is not iterable, a failure at the
    first poll, "'<' not supported", nothing done for NaN, KeyError 'scene_key', a numpy
    broadcast error for a forged key), and the simulation unchanged."""
    scene = filvtk.load_scene(EXAMPLES / "shrinking_circle.toml")
    assert Simulation(scene, progress=False, callbacks=None).callbacks == []
    with pytest.raises(TypeError, match=r"callbacks=\[cb\]"):
        Simulation(scene, progress=False, callbacks=Callback())
    with pytest.raises(TypeError, match="stop is a function of no arguments"):
        Simulation(scene, progress=False, stop=True)
    sim = Simulation(scene, progress=False)
    for bad in ("1", None, float("nan"), float("inf"), True):
        with pytest.raises(TypeError, match="time is a finite number"):
            sim.advance_to(bad)
    sim.advance(5)
    state = sim.state_dict()
    for bad in (None, {}, {"scene_key": state["scene_key"]}, [state],
                {**state, "stepper": {k: v for k, v in state["stepper"].items() if k != "u"}}):
        with pytest.raises(TypeError, match="load_state takes what state_dict\\(\\) returned"):
            sim.load_state(bad)
    other = Simulation(filvtk.load_scene(EXAMPLES / "thesis_curve.toml"), progress=False)
    with pytest.raises(ValueError, match="of another scene"):
        sim.load_state(other.state_dict())
    forged = {**other.state_dict(), "scene_key": state["scene_key"]}
    with pytest.raises(ValueError):
        sim.load_state(forged)
    u = sim.stepper.u.copy()
    assert sim.step == 5 and np.array_equal(sim.stepper.u, u)
    sim.advance(8)
    sim.load_state(state)                      # the right state still loads
    assert sim.step == 5 and np.array_equal(sim.stepper.u, u)


def test_a_scene_that_disagrees_with_its_data_is_refused(tmp_path):
    """dataclasses.replace(scene, dt=...) steps at the new dt but scene.toml, the checkpoint's
    key and to_toml() keep the old one: a silent wrong answer, now a TypeError saying how a
    scene is changed; a hand-built Scene (its data not a valid scene) too."""
    import dataclasses

    scene = filvtk.load_scene(EXAMPLES / "shrinking_circle.toml")
    changed = dataclasses.replace(scene, dt=scene.dt / 2)
    for bad, says in ((changed, "disagrees with its resolved data in dt"),
                      (dataclasses.replace(scene, points=64, end=scene.end / 2), "in points, end"),
                      (filvtk.Scene(points=64), "data is not a valid scene")):
        with pytest.raises(TypeError, match=says) as err:
            filvtk.run(bad, tmp_path / "out")
        assert "overrides" in str(err.value)
    assert not (tmp_path / "out").exists()
    right = filvtk.load_scene(EXAMPLES / "shrinking_circle.toml",
                              overrides={"time.dt": scene.dt / 2})
    assert Simulation(right, progress=False).dt == changed.dt


def test_stop_request_on_signals_first_stops_second_interrupts():
    """The first signal only requests the stop; a second SIGINT raises KeyboardInterrupt; the
    handlers before are back afterwards; a second SIGTERM ends the process (in a child)."""
    stop = StopRequest()
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with stop.on_signals(signal.SIGINT, signal.SIGTERM):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(100):
            if stop():
                break
            time.sleep(0.01)
        assert stop() and stop.reason == "SIGTERM"
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):
                time.sleep(0.01)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    child = subprocess.run(
        [sys.executable, "-c", "import os, signal, time\nfrom filvtk.events import StopRequest\n"
         "s = StopRequest()\nwith s.on_signals(signal.SIGTERM):\n"
         "    os.kill(os.getpid(), signal.SIGTERM); time.sleep(0.2); print(s.reason)\n"
         "    os.kill(os.getpid(), signal.SIGTERM); time.sleep(5); print('survived')\n"],
        capture_output=True, text=True, timeout=60)
    assert child.returncode == -signal.SIGTERM and child.stdout.split() == ["SIGTERM"]
