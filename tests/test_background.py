"""The background writer of ``filvtk run`` (filvtk/output/background.py) and the folder lock.

Real processes throughout: the writer process is forked, errors are raised in it, the run's
process is killed.  The scene is the clover rod cut short (64 points, t to 0.5, a frame every
0.1): a run takes well under a second.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES, ROOT
from PIL import Image

from filvtk import Simulation, load_scene, run
from filvtk.errors import OutputError, SceneError, UnstableRun
from filvtk.output import OutputWriter
from filvtk.output.background import (
    ENV_VAR,
    BackgroundWriter,
    SyncWriter,
    background_available,
    background_writer,
)
from filvtk.output.diagnostics import DiagnosticsWriter, read_diagnostics_csv
from filvtk.output.lock import LOCK_NAME
from filvtk.output.vtp import read_pvd

ROD = {"grid.points": 64, "time.end": 0.5, "output.every": 0.1,
       "output.checkpoint_every": 0.2}
TIMES = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]


@pytest.fixture(scope="module")
def scene():
    return load_scene(EXAMPLES / "clover.toml", overrides=ROD)


@pytest.fixture(scope="module")
def frames(scene):
    """The rod's frames, each with the solver state after it."""
    sim = Simulation(scene, progress=False)
    return [(frame, sim.state_dict()) for frame in sim.frames()]


@pytest.fixture
def no_hang():
    """Fail (instead of hanging the suite) when the test takes over a minute."""
    def fail(signum, stack):
        raise TimeoutError("the test hung")
    old = signal.signal(signal.SIGALRM, fail)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def open_writer(folder: Path, scene, **kw) -> OutputWriter:
    return OutputWriter(folder, scene.to_toml(), formats=scene.output.formats, **kw)


def fail_on_call(n: int, error: BaseException):
    """A DiagnosticsWriter.write that raises ``error`` on its n-th call (counted per process)."""
    real = DiagnosticsWriter.write
    calls = []

    def write(self, frame):
        calls.append(frame.time)
        if len(calls) == n:
            raise error
        return real(self, frame)
    return write


def csv_times(folder: Path) -> list[float]:
    return read_diagnostics_csv(folder / "diagnostics.csv")["time"].tolist()


def pvd_times(folder: Path) -> list[float]:
    return [t for t, _ in read_pvd(folder / "centerline.pvd")]


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def h5_datasets(path: Path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                      if isinstance(obj, h5py.Dataset) else None)
        out.update({f"@{k}": v for k, v in h5.attrs.items()})
    return out


# --------------------------------------------------------------------------- same output
def test_background_and_synchronous_runs_write_the_same_folder(scene, tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_VAR, "0")
    sync = run(scene, tmp_path / "sync", progress=False)
    monkeypatch.delenv(ENV_VAR)
    assert background_available()
    back = run(scene, tmp_path / "back", progress=False)
    assert (sync.frames, sync.steps, sync.time) == (back.frames, back.steps, back.time) \
        == (6, 400, 0.5)
    a, b = tmp_path / "sync", tmp_path / "back"
    assert files(a) == files(b)
    assert {"diagnostics.png", "checkpoint.h5", "state.h5", LOCK_NAME} <= set(files(a))
    for name in files(a):
        if name.endswith((".vtp", ".pvd", ".csv", ".toml")):
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for name in ("state.h5", "checkpoint.h5"):
        sa, sb = h5_datasets(a / name), h5_datasets(b / name)
        assert sa.keys() == sb.keys() and len(sa) > 4
        for key in sa:
            assert np.array_equal(sa[key], sb[key]), f"{name}: {key}"
    assert csv_times(b) == TIMES


def test_the_writer_skips_frames_not_after_the_last(scene, frames, tmp_path):
    with BackgroundWriter(open_writer(tmp_path, scene)) as out:
        assert out.dir == tmp_path and out.n_frames == 0
        assert out.write(frames[0][0]) and out.write(frames[1][0])
        assert not out.write(frames[1][0]) and not out.write(frames[0][0])
        assert out.n_frames == 2 and out.last_time == frames[1][0].time
    assert csv_times(tmp_path) == TIMES[:2]
    with pytest.raises(RuntimeError):
        out.write(frames[2][0])
    out.close()                                          # idempotent


def slow_diagnostics(monkeypatch, seconds: float) -> None:
    """Each frame takes the writer ``seconds`` longer (as an O(N^2) writhe at large N does)."""
    real = DiagnosticsWriter.write

    def write(self, frame):
        time.sleep(seconds)
        return real(self, frame)
    monkeypatch.setattr(DiagnosticsWriter, "write", write)


def test_close_reports_the_frames_written_while_it_waits(scene, frames, tmp_path,
                                                         monkeypatch, no_hang):
    slow_diagnostics(monkeypatch, 0.3)
    calls = []
    out = BackgroundWriter(open_writer(tmp_path / "a", scene))
    for frame, _ in frames[:4]:
        out.write(frame)
    out.close(lambda *call: calls.append(call), every=0.05)
    assert calls[-1] == (4, 4, True)
    assert all(sent == 4 and not finished for _, sent, finished in calls[:-1])
    written = [w for w, _, _ in calls[:-1]]
    assert written == sorted(written) and written[0] < 4 and len(set(written)) >= 3
    assert csv_times(tmp_path / "a") == TIMES[:4]
    calls.clear()                                 # a wait shorter than `every`: no call
    out = BackgroundWriter(open_writer(tmp_path / "b", scene))
    out.close(lambda *call: calls.append(call), every=30.0)
    assert calls == []


def test_run_reports_the_frames_left_to_write_after_the_end(scene, tmp_path, monkeypatch,
                                                            no_hang):
    """The progress bar's second bar: on_output after on_end, while the writer catches up."""
    from filvtk import Callback

    slow_diagnostics(monkeypatch, 0.15)
    events = []

    class Record(Callback):
        def on_end(self, progress, status, message):
            events.append(("end", status))

        def on_output(self, written, sent, finished):
            events.append(("output", written, sent, finished))

    result = run(scene, tmp_path / "out", progress=False, callbacks=[Record()])
    assert result.frames == 6 and events[0] == ("end", "done")
    assert events[-1] == ("output", 6, 6, True) and len(events) > 3
    assert all(e[0] == "output" and e[2] == 6 and not e[3] for e in events[1:-1])


# --------------------------------------------------------------------------- errors
def test_an_error_in_the_writer_process_is_raised_here(scene, frames, tmp_path, monkeypatch,
                                                       no_hang):
    writer = open_writer(tmp_path, scene)
    full = OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "diagnostics.csv"))
    monkeypatch.setattr(DiagnosticsWriter, "write", fail_on_call(3, full))
    out = BackgroundWriter(writer)
    with pytest.raises(OSError) as err:
        with out:
            for frame, _ in frames:
                out.write(frame)
    assert isinstance(err.value, OutputError) and err.value.errno == errno.ENOSPC
    assert err.value.filename == str(tmp_path / "diagnostics.csv")
    assert "No space left on device" in str(err.value)
    assert out.status == {"frames": 2, "last_time": TIMES[1], "checkpoint_time": None}
    assert "Traceback" in str(err.value.__cause__)       # the child's traceback, for debugging
    assert not out._process.is_alive()
    assert csv_times(tmp_path) == TIMES[:2]              # the frames before it are kept
    assert pvd_times(tmp_path) == TIMES[:3]              # (.vtp before the csv, as always)


def test_run_stops_with_the_writers_error(scene, tmp_path, monkeypatch, no_hang):
    monkeypatch.setattr(DiagnosticsWriter, "write",
                        fail_on_call(3, OSError(errno.EIO, "Input/output error")))
    with pytest.raises(OSError, match="Input/output error"):
        run(scene, tmp_path, progress=False)
    assert csv_times(tmp_path) == TIMES[:2]


def test_a_plot_the_disk_cannot_take_is_the_runs_output_error(scene, frames, tmp_path,
                                                              monkeypatch, no_hang):
    """The writer process plots while it is idle; a full disk there is the OutputError of any
    other file (exit 4, one line), not the OSError's traceback."""
    png = str(tmp_path / "diagnostics.png")

    def plot(self):
        raise OSError(errno.ENOSPC, "No space left on device", png)

    monkeypatch.setattr(DiagnosticsWriter, "plot", plot)
    out = BackgroundWriter(open_writer(tmp_path, scene))
    with pytest.raises(OSError) as err:
        with out:
            out.write(frames[0][0])
            deadline = time.monotonic() + 30
            while out._process.is_alive() and time.monotonic() < deadline:
                time.sleep(0.05)                         # the idle plot fails, the child ends
            for frame, _ in frames[1:]:
                out.write(frame)
    assert isinstance(err.value, OutputError) and err.value.errno == errno.ENOSPC
    assert err.value.filename == png and "No space left on device" in str(err.value)


class _Unpicklable(Exception):
    def __init__(self, what, code):
        super().__init__(f"{what} ({code})")


def test_an_error_that_does_not_pickle_arrives_as_runtime_error(scene, frames, tmp_path,
                                                                monkeypatch, no_hang):
    monkeypatch.setattr(DiagnosticsWriter, "write", fail_on_call(1, _Unpicklable("odd", 7)))
    with pytest.raises(RuntimeError, match=r"_Unpicklable: odd \(7\)"):
        with BackgroundWriter(open_writer(tmp_path, scene)) as out:
            out.write(frames[0][0])


def test_an_exception_in_the_run_keeps_what_was_sent(scene, frames, tmp_path):
    with pytest.raises(UnstableRun) as err:
        with BackgroundWriter(open_writer(tmp_path, scene)) as out:
            for frame, _ in frames[:4]:
                out.write(frame)
            out.checkpoint(tmp_path / "checkpoint.h5", frames[3][1], frames[3][0].time)
            raise UnstableRun(0.35, "kappa")
    assert err.value.quantity == "kappa" and not getattr(err.value, "__notes__", None)
    assert csv_times(tmp_path) == pvd_times(tmp_path) == TIMES[:4]
    with h5py.File(tmp_path / "checkpoint.h5", "r") as h5:
        assert h5.attrs["frame_time"] == TIMES[3]
    assert (tmp_path / "diagnostics.png").exists()       # closed as usual


def test_the_writer_process_ignores_ctrl_c(scene, frames, tmp_path):
    with BackgroundWriter(open_writer(tmp_path, scene)) as out:
        os.kill(out.pid, signal.SIGINT)                 # Ctrl-C reaches the process group
        for frame, _ in frames:
            out.write(frame)
    assert out._process.exitcode == 0
    assert csv_times(tmp_path) == TIMES


# --------------------------------------------------------------------------- ordering
def test_a_checkpoint_is_written_after_the_frames_before_it(scene, frames, tmp_path,
                                                            monkeypatch):
    """The child is slowed down, so that checkpoints arrive while frames are still queued."""
    real_write, real_checkpoint = DiagnosticsWriter.write, OutputWriter.checkpoint
    log = tmp_path / "checkpoints.log"

    def slow_write(self, frame):
        time.sleep(0.05)
        return real_write(self, frame)

    def logged_checkpoint(self, path, state, frame_time):     # runs in the child
        with open(log, "a") as fh:
            fh.write(json.dumps([frame_time, csv_times(tmp_path), pvd_times(tmp_path)]) + "\n")
        real_checkpoint(self, path, state, frame_time)

    monkeypatch.setattr(DiagnosticsWriter, "write", slow_write)
    monkeypatch.setattr(OutputWriter, "checkpoint", logged_checkpoint)
    ckpt = tmp_path / "checkpoint.h5"
    with BackgroundWriter(open_writer(tmp_path, scene)) as out:
        for frame, state in frames:
            out.write(frame)
            if frame.time in (0.2, 0.4):
                out.checkpoint(ckpt, state, frame.time)
    seen = [json.loads(line) for line in log.read_text().splitlines()]
    assert [t for t, _, _ in seen] == [0.2, 0.4]
    for t, in_csv, in_pvd in seen:
        assert in_csv == in_pvd == [x for x in TIMES if x <= t]
    assert csv_times(tmp_path) == pvd_times(tmp_path) == TIMES
    with h5py.File(ckpt, "r") as h5:
        assert h5.attrs["frame_time"] == 0.4 and h5.attrs["frames"] == 5   # 0, 0.1, ..., 0.4
        assert np.array_equal(h5["stepper"]["u"][()], frames[4][1]["stepper"]["u"])


# --------------------------------------------------------------------------- the plot
def test_the_writer_process_plots_at_the_first_frame(scene, frames, tmp_path, no_hang):
    png = tmp_path / "diagnostics.png"
    with BackgroundWriter(open_writer(tmp_path, scene)) as out:
        out.write(frames[0][0])
        while not png.exists():                          # drawn while the run goes on
            time.sleep(0.01)
        first = png.stat().st_ino
        for frame, _ in frames[1:]:
            out.write(frame)
    assert png.stat().st_ino != first                    # and replaced at close
    image = Image.open(png)
    assert image.format == "PNG" and image.size[0] > 0


def test_the_run_process_plots_only_every_30_s(scene, frames, tmp_path):
    with SyncWriter(open_writer(tmp_path, scene)) as out:
        diagnostics = out.writer.diagnostics
        assert diagnostics.plot_interval == 30.0
        out.write(frames[0][0])
        assert not (tmp_path / "diagnostics.png").exists()
    assert (tmp_path / "diagnostics.png").exists()


PLOT_IN_A_NEW_PROCESS = """
import sys
from pathlib import Path

import numpy as np

from filvtk.output.background import _import_plotting

if sys.argv[1] == "writer":
    _import_plotting()                    # as the writer process imports matplotlib
import matplotlib.artist
import matplotlib.lines

from filvtk.output.diagnostics import DiagnosticsFigure

t = np.linspace(0.0, 2.0, 21)
figure = DiagnosticsFigure({"time": t, "length": 6.28 + 0 * t, "energy": np.exp(-t)}, 90)
Path(sys.argv[2]).write_bytes(figure.png())
print("Properties" in matplotlib.lines.Line2D.set.__doc__,
      "Properties" in matplotlib.artist.kwdoc(matplotlib.lines.Line2D))
"""


def test_the_writer_imports_matplotlib_without_docstrings_and_draws_the_same_png(tmp_path):
    """The writer process skips matplotlib's lists of properties in its docstrings (0.1 s of
    its 0.4 s import) and leaves ``kwdoc`` working: the same diagnostics.png, byte for byte."""
    said = {}
    for how in ("usual", "writer"):
        said[how] = subprocess.run([sys.executable, "-c", PLOT_IN_A_NEW_PROCESS, how,
                                    str(tmp_path / f"{how}.png")], capture_output=True,
                                   text=True, check=True).stdout.split()
    assert said == {"usual": ["True", "True"], "writer": ["False", "True"]}
    assert (tmp_path / "writer.png").read_bytes() == (tmp_path / "usual.png").read_bytes()


# --------------------------------------------------------------------------- the lock
def test_a_second_writer_on_the_folder_fails_with_a_scene_error(scene, tmp_path):
    first = open_writer(tmp_path, scene)
    with pytest.raises(SceneError) as err:
        open_writer(tmp_path, scene, lock_timeout=0.2)
    assert err.value.key == "--out" and err.value.value == str(tmp_path)
    assert "another filvtk run is writing there" in str(err.value)
    out = BackgroundWriter(first)                        # the lock moves to the child
    with pytest.raises(SceneError):
        open_writer(tmp_path, scene, lock_timeout=0.2)
    out.close()
    open_writer(tmp_path, scene, lock_timeout=0).close()  # released with the child


def test_a_second_writer_waits_for_the_first_to_close(scene, tmp_path):
    first = open_writer(tmp_path, scene)
    closing = threading.Event()
    threading.Timer(0.3, lambda: (closing.set(), first.close())).start()
    open_writer(tmp_path, scene, lock_timeout=30).close()
    assert closing.is_set()                              # it got the lock only then


def test_the_writer_of_a_killed_run_finishes_and_then_frees_the_folder(tmp_path):
    """The run's process dies (os._exit) with frames in the pipe: the child writes them all,
    closes the writer (plot included) and exits, and only then can the folder be reopened."""
    go = tmp_path / "go"
    script = textwrap.dedent(f"""
        import os, time
        from filvtk import Simulation, load_scene
        from filvtk.output import OutputWriter
        from filvtk.output.background import BackgroundWriter
        from filvtk.output.diagnostics import DiagnosticsWriter

        real = DiagnosticsWriter.write
        def held_back(self, frame):                 # the child waits for the test's go
            while not os.path.exists({str(go)!r}):
                time.sleep(0.01)
            return real(self, frame)
        DiagnosticsWriter.write = held_back
        scene = load_scene({str(EXAMPLES / "clover.toml")!r}, overrides={ROD!r})
        out = BackgroundWriter(OutputWriter({str(tmp_path)!r}, scene.to_toml()))
        for frame in Simulation(scene, progress=False).frames():
            out.write(frame)
        os._exit(0)
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, timeout=120)
    assert proc.returncode == 0
    assert csv_times(tmp_path) == []                     # the child is still writing
    with pytest.raises(SceneError):
        OutputWriter(tmp_path, "", lock_timeout=0)
    go.touch()
    OutputWriter(tmp_path, "", resume_time=1.0, lock_timeout=30).close()
    assert csv_times(tmp_path) == pvd_times(tmp_path) == TIMES
    assert (tmp_path / "diagnostics.png").exists()


# --------------------------------------------------------------------------- the fallback
def test_without_background_output_the_run_writes_in_its_process(scene, frames, tmp_path,
                                                                  monkeypatch):
    monkeypatch.setenv(ENV_VAR, "0")
    assert not background_available()
    out = background_writer(open_writer(tmp_path / "a", scene))
    assert isinstance(out, SyncWriter)
    with out:
        for frame, state in frames[:3]:
            assert out.write(frame)
            out.checkpoint(tmp_path / "a" / "checkpoint.h5", state, frame.time)
            assert csv_times(tmp_path / "a")[-1] == frame.time    # written at once
            with h5py.File(tmp_path / "a" / "checkpoint.h5", "r") as h5:
                assert h5.attrs["frame_time"] == frame.time
        assert not out.write(frames[2][0]) and out.n_frames == 3
    result = run(scene, tmp_path / "b", progress=False)
    assert result.frames == 6 and csv_times(tmp_path / "b") == TIMES
    monkeypatch.delenv(ENV_VAR)
    assert isinstance(background_writer(open_writer(tmp_path / "c", scene), background=False),
                      SyncWriter)
    back = background_writer(open_writer(tmp_path / "d", scene))
    assert isinstance(back, BackgroundWriter)
    back.close()


def test_a_process_with_other_threads_writes_in_its_own_process(scene, tmp_path):
    """A fork copies only the calling thread (a lock another thread holds would stay locked in
    the child): with a second thread alive, the writer is the synchronous one."""
    assert background_available()
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not background_available()
        out = background_writer(open_writer(tmp_path, scene))
        assert isinstance(out, SyncWriter)
        out.close()
    finally:
        stop.set()
        other.join()
    assert background_available()


def test_a_progress_bar_shown_before_leaves_the_next_run_in_the_background(scene, tmp_path):
    """tqdm leaves its monitor thread running after the first bar of a process: a second run
    with a progress bar still writes in a background process (its folder as the first's)."""
    first = run(scene, tmp_path / "a", progress=True)
    from tqdm import tqdm

    if tqdm.monitor_interval:                  # the monitor exists unless tqdm is told not to
        assert any(t.name == "tqdm_monitor" for t in threading.enumerate())
    assert background_available()
    out = background_writer(open_writer(tmp_path / "c", scene))
    assert isinstance(out, BackgroundWriter)
    out.close()
    second = run(scene, tmp_path / "b", progress=True)
    assert first.frames == second.frames == 6
    assert csv_times(tmp_path / "a") == csv_times(tmp_path / "b") == TIMES
