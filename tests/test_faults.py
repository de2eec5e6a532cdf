"""Faults injected into real runs: a full disk, the writer process killed, SIGKILL, SIGINT and
SIGTERM at several points, a second run into a live folder, damaged files.  Each checks that
the command fails with one line and the promised exit code, that the folder stays consistent
(tests/faults.py) with nothing already written lost, and that --resume then writes the folder
of the uninterrupted run, bit for bit.

Where it can, a run is the command line called in this process (``filvtk.cli.main``); runs
that are killed are real processes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES
from faults import SmallDisk, consistent, same_run, temp_files

from filvtk import cli
from filvtk.output.background import ENV_VAR, background_available
from filvtk.output.diagnostics import DiagnosticsWriter

CLOVER = EXAMPLES / "clover.toml"
#: the clover at 64 points to t = 1 (11 frames, a checkpoint every 2), about a second
ROD = ["--set", "grid.points=64", "--set", "time.end=1.0", "--set", "output.checkpoint_every=0.2"]
#: a curve-flow run of a few seconds (71 frames, a checkpoint every 10), to be killed
FLOW = ["--set", "grid.points=128", "--set", "time.dt=0.0002", "--set", "time.end=1.4",
        "--set", "output.every=0.02", "--set", "output.checkpoint_every=0.2"]
THESIS = EXAMPLES / "thesis_curve.toml"


def main(capsys, *args) -> tuple[int, list[str]]:
    """``filvtk ARGS`` in this process: (exit code, the lines on stderr)."""
    code = cli.main([str(a) for a in args])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err.strip().splitlines()


@pytest.fixture(scope="module")
def rod_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("rod") / "ref"
    assert cli.main(["run", str(CLOVER), "--out", str(out), "--quiet", *ROD]) == 0
    return out


@pytest.fixture(scope="module")
def flow_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("flow") / "ref"
    assert cli.main(["run", str(THESIS), "--out", str(out), "--quiet", *FLOW]) == 0
    return out


@pytest.fixture
def writer_mode(request, monkeypatch):
    """Run with the background writer (True) or in the run's process (False)."""
    monkeypatch.setenv(ENV_VAR, "1" if request.param else "0")
    assert background_available() == request.param
    return request.param


# --------------------------------------------------------------------------- a full disk
@pytest.mark.parametrize("writer_mode", [True, False], indirect=True,
                         ids=["background", "in-process"])
@pytest.mark.parametrize("formats, size", [(None, "1500k"), ('["h5"]', "240k"),
                                           ('["vtkhdf", "h5"]', "1200k")],
                         ids=["pvd+h5", "h5-240k", "vtkhdf+h5"])
def test_a_full_disk_is_exit_4_and_resume_completes_the_run(tmp_path, capsys, rod_ref,
                                                            writer_mode, formats, size):
    sets = [*ROD, "--set", f"output.formats={formats}"] if formats else ROD
    ref = rod_ref
    if formats:                                 # the reference with the same formats
        ref = tmp_path / "ref"
        assert main(capsys, "run", CLOVER, "--out", ref, "--quiet", *sets)[0] == 0
    disk = SmallDisk(tmp_path / "disk", size)
    try:
        out = disk.path / "out"
        code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", *sets)
        assert code == 4 and len(lines) == 1, lines
        assert f"cannot write {out}" in lines[0] and "No space left on device" in lines[0]
        written = consistent(out)                       # whole frames, no temporary file
        assert 1 <= len(written) < 11
        assert f"{len(written)} frame" in lines[0]      # says what it wrote, no more
        with h5py.File(out / "state.h5", "r") as a, h5py.File(ref / "state.h5", "r") as b:
            n = len(a["time"])
            assert n >= len(written) and np.array_equal(a["X"][()], b["X"][:n])
        disk.resize("64m")                              # space freed
        code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", *sets)
        assert (code, lines) == (0, [])
        consistent(out)
        same_run(ref, out)
    finally:
        disk.unmount()


# --------------------------------------------------------------------------- the writer dies
def test_the_writer_process_dying_is_exit_4_and_keeps_what_it_wrote(tmp_path, capsys,
                                                                     monkeypatch, rod_ref):
    monkeypatch.setenv(ENV_VAR, "1")
    # the writer must be another process, or the kill below ends this one (pytest): it is
    # not when a test before left threads alive (a sweep's in-process Dask cluster)
    assert background_available(), "threads are alive: the run would write in this process"
    real = DiagnosticsWriter.write
    calls = []

    def dies(self, frame):                                  # in the writer process
        calls.append(frame.time)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(self, frame)

    monkeypatch.setattr(DiagnosticsWriter, "write", dies)
    out = tmp_path / "out"
    code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", *ROD)
    assert code == 4 and len(lines) == 1, lines
    assert "background writer process died (killed by SIGKILL)" in lines[0]
    assert consistent(out) == [0.0, 0.1, 0.2, 0.3]          # what it wrote stays readable
    monkeypatch.undo()
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", *ROD) == (0, [])
    same_run(rod_ref, out)


# --------------------------------------------------------------------------- killed runs
def _start(out: Path, *extra) -> tuple[subprocess.Popen, Path]:
    events = out.parent / f"{out.name}.events"
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "run", str(THESIS), "--out",
                             str(out), "--quiet", "--events", str(events), *FLOW, *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return proc, events


def _wait_frames(proc, events: Path, n: int) -> None:
    """Until the run has produced ``n`` frames (its events say so)."""
    deadline = time.time() + 120
    while time.time() < deadline:
        text = events.read_text() if events.exists() else ""
        if sum(json.loads(line)["event"] == "frame" for line in text.splitlines()
               if line.endswith("}")) >= n:
            return
        assert proc.poll() is None, "the run ended before it could be interrupted"
        time.sleep(0.01)
    raise TimeoutError("the run did not get there")


def _wait_checkpoint(out: Path) -> None:
    """Until the run's writer has written its first checkpoint."""
    deadline = time.time() + 120
    while not (out / "checkpoint.h5").exists():
        assert time.time() < deadline
        time.sleep(0.01)


def _writer_of(pid: int) -> int | None:
    """The background writer process of run ``pid`` (its child), if any."""
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return int(children[0]) if children else None


def _settled(out: Path) -> None:
    """Wait until no process writes ``out`` (the writer of a killed run finishes first)."""
    from filvtk.output.lock import FolderLock

    FolderLock(out, timeout=60).release()


@pytest.mark.parametrize("frames", [2, 12, 40], ids=["after-frame-0", "after-a-checkpoint",
                                                      "mid-run"])
def test_sigkill_at_several_points_loses_nothing_and_resume_is_bitwise(tmp_path, capsys,
                                                                       flow_ref, frames):
    # A frame's event comes before the run hands that frame to its writer: once ``frames``
    # events are out, the frames before the last one and their checkpoints are in the pipe
    # (frame 0 and the t = 0 checkpoint after 2 events, the t = 0.2 one after 12), and the
    # writer of the killed run writes them.
    out = tmp_path / "out"
    proc, events = _start(out)
    _wait_frames(proc, events, frames)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _settled(out)
    kept = consistent(out)
    assert len(kept) >= frames - 1                    # the writer wrote what it was sent
    if (out / "state.h5").exists():                   # a prefix of the uninterrupted run
        with h5py.File(out / "state.h5", "r") as a, h5py.File(flow_ref / "state.h5", "r") as b:
            assert np.array_equal(a["X"][()], b["X"][:len(a["X"])])
    resume = ["--resume"]
    if not (out / "checkpoint.h5").exists():          # killed before its first checkpoint
        code, lines = main(capsys, "run", THESIS, "--out", out, "--quiet", "--resume", *FLOW)
        assert code == 2 and len(lines) == 1 and "nothing to resume" in lines[0], lines
        resume = ["--overwrite"]
    code, lines = main(capsys, "run", THESIS, "--out", out, "--quiet", *resume, *FLOW)
    assert (code, lines) == (0, [])
    same_run(flow_ref, out)


def test_the_writer_process_killed_during_a_run_is_exit_4(tmp_path, capsys, flow_ref):
    out = tmp_path / "out"
    proc, events = _start(out)
    _wait_frames(proc, events, 6)
    _wait_checkpoint(out)                               # the writer has started writing
    os.kill(_writer_of(proc.pid), signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert proc.returncode == 4 and len(lines) == 1 and "Traceback" not in err, err
    assert "the background writer process died (killed by SIGKILL)" in lines[0]
    assert "--resume to continue" in lines[0]
    consistent(out)
    code, _ = main(capsys, "run", THESIS, "--out", out, "--quiet", "--resume", *FLOW)
    assert code == 0
    same_run(flow_ref, out)


def _idle(pid: int) -> None:
    """Until process ``pid`` waits (asleep, not on the disk) and has used no CPU for 0.5 s:
    a writer with nothing left to write, waiting for its next message."""
    def state() -> tuple[str, int]:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return fields[0], int(fields[11]) + int(fields[12])   # state, utime + stime (ticks)
    deadline, last, since = time.time() + 60, -1, time.time()
    while time.time() < deadline:
        now, ticks = state()
        if ticks != last or now != "S":
            last, since = ticks, time.time()
        elif time.time() - since > 0.5:
            return
        time.sleep(0.05)
    raise TimeoutError("the writer did not settle")


def test_a_run_killed_with_its_writer_resumes_its_vtkhdf_files(tmp_path, capsys):
    """SIGKILL of the run and its writer together (as ``timeout -s KILL`` does), between two
    frames: HDF5 refuses the .vtkhdf files they held open, to read too ("may use h5clear");
    --resume clears that flag and ends with the files of the uninterrupted run."""
    vtkhdf = ["--set", 'output.formats=["vtkhdf", "h5"]']
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert main(capsys, "run", THESIS, "--out", ref, "--quiet", *FLOW, *vtkhdf) == (0, [])
    proc, events = _start(out, *vtkhdf)
    _wait_frames(proc, events, 12)
    _wait_checkpoint(out)
    writer = _writer_of(proc.pid)
    os.kill(proc.pid, signal.SIGSTOP)                   # no more frames: the writer empties
    _idle(writer)                                       # its queue, then waits
    os.kill(writer, signal.SIGKILL)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _settled(out)                                       # the writer is gone too
    with pytest.raises(OSError, match="h5clear"):
        h5py.File(out / "centerline.vtkhdf", "r")
    code, lines = main(capsys, "run", THESIS, "--out", out, "--quiet", "--resume", *FLOW,
                       *vtkhdf)
    assert (code, lines) == (0, [])
    same_run(ref, out)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_and_sigterm_stop_with_a_checkpoint_and_resume_is_bitwise(tmp_path, capsys,
                                                                         flow_ref, signum):
    out = tmp_path / "out"
    proc, events = _start(out)
    _wait_frames(proc, events, 20)
    os.kill(proc.pid, signum)
    _, err = proc.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "Traceback" not in err, err
    assert f"stopped by {signal.Signals(signum).name}" in lines[0]
    kept = consistent(out)
    assert len(kept) >= 20
    code, _ = main(capsys, "run", THESIS, "--out", out, "--quiet", "--resume", *FLOW)
    assert code == 0
    same_run(flow_ref, out)


# --------------------------------------------------------------------------- folders
def test_a_second_run_into_a_live_folder_is_refused_and_the_first_loses_nothing(
        tmp_path, capsys, monkeypatch, flow_ref):
    import filvtk.output as output
    from filvtk.output.lock import FolderLock

    out = tmp_path / "out"
    proc, events = _start(out)
    _wait_frames(proc, events, 3)
    _wait_checkpoint(out)
    os.kill(proc.pid, signal.SIGSTOP)         # live, whatever its speed, while the others try
    try:
        code, lines = main(capsys, "run", THESIS, "--out", out, "--quiet", *FLOW)
        assert code == 2 and len(lines) == 1
        assert "holds a previous run" in lines[0] and "--resume" in lines[0] \
            and "--overwrite" in lines[0]
        monkeypatch.setattr(output, "FolderLock",
                            lambda folder, timeout: FolderLock(folder, 0.3))
        for flag in ("--resume", "--overwrite"):
            code, lines = main(capsys, "run", THESIS, "--out", out, "--quiet", flag, *FLOW)
            assert code == 2 and len(lines) == 1 and "another filvtk run is writing there" \
                in lines[0], lines
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    same_run(flow_ref, out)


def test_a_folder_that_holds_a_run_needs_resume_or_overwrite(tmp_path, capsys, rod_ref):
    out = tmp_path / "out"
    code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", *ROD)
    assert code == 2 and len(lines) == 1 and "nothing to resume" in lines[0]
    assert not out.exists()
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", *ROD) == (0, [])
    before = (out / "diagnostics.csv").read_bytes()
    code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", *ROD)
    assert code == 2 and "use --resume to continue it or --overwrite" in lines[0]
    assert (out / "diagnostics.csv").read_bytes() == before      # untouched
    with pytest.raises(SystemExit) as stop:                      # argparse's exit
        main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", "--overwrite")
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "not allowed with argument --resume" in err
    assert len(err.splitlines()) == 1
    keep = out / "notes.txt"
    keep.write_text("mine")
    stale = [out / ".checkpoint.h5.123.0badf00d.tmp",
             out / "tube" / ".tube_000003.vtp.9.deadbeef.tmp",
             out / "centerline" / "centerline_000099.vtp"]
    for path in stale:
        path.write_bytes(b"left by a killed run")
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", "--overwrite", *ROD) == (0, [])
    assert keep.read_text() == "mine" and not any(p.exists() for p in stale)
    same_run(rod_ref, out)


def test_the_next_run_removes_the_temporary_files_of_killed_writers(tmp_path, capsys, rod_ref):
    out = tmp_path / "out"
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", *ROD) == (0, [])
    stale = [out / ".scene.toml.77.12345678.tmp", out / ".state.h5.5.abcdef01.tmp",
             out / "centerline" / ".centerline_000002.vtp.4.0000ffff.tmp"]
    for path in stale:
        path.write_bytes(b"x")
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", *ROD) == (0, [])
    assert not temp_files(out)
    same_run(rod_ref, out)


# --------------------------------------------------------------------------- damaged files
def _nan_checkpoint(path: Path) -> None:
    with h5py.File(path, "a") as h5:
        u = h5["stepper"]["u"]
        u[...] = np.nan


DAMAGE = {
    "centerline.pvd": lambda p: p.write_text("<VTKFile type='Collection'><Collection>"),
    "diagnostics.csv": lambda p: p.write_text("time,length_0\n0.0,six\n"),
    "state.h5": lambda p: p.write_bytes(b"not HDF5 at all" * 10),
    "checkpoint.h5": _nan_checkpoint,
    "foreign checkpoint.h5": lambda p: p.write_bytes(b"\x89HDF\r\n\x1a\n broken"),
    # what --resume took and continued from (state.h5 and the csv then lacked the frames
    # before), or stopped at with a traceback
    "missing state.h5": lambda p: p.unlink(),
    "empty diagnostics.csv": lambda p: p.write_text(""),
    "partial checkpoint.h5": lambda p: _without(p, "model"),
    "short checkpoint.h5": lambda p: _without(p, "stepper/u", keep=10),
}


def _without(path: Path, name: str, keep: int = 0) -> None:
    """Delete the dataset or group ``name`` of an HDF5 file (keep its first ``keep`` values)."""
    with h5py.File(path, "a") as h5:
        values = h5[name][()] if keep else None
        del h5[name]
        if keep:
            h5[name] = values[..., :keep]


@pytest.mark.parametrize("what", list(DAMAGE))
def test_a_damaged_file_in_the_folder_is_named_on_resume(tmp_path, capsys, what):
    out = tmp_path / "out"
    assert main(capsys, "run", CLOVER, "--out", out, "--quiet", *ROD)[0] == 0
    name = what.split()[-1]
    DAMAGE[what](out / name)
    code, lines = main(capsys, "run", CLOVER, "--out", out, "--quiet", "--resume", *ROD)
    assert code == 2 and len(lines) == 1, lines
    assert str(out / name) in lines[0] and "damaged" in lines[0], lines[0]
    if name != "checkpoint.h5":
        code, lines = main(capsys, "info", out)
        assert (code == 0 and not lines) or (code == 2 and str(out / name) in lines[0])
