"""The command line and the output contract: exit codes, one-line errors, output arrays,
kill-and-resume, atomic output, a user's .vtp curve."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES

POINT_ARRAYS = {"curvature": 1, "kappa1": 1, "kappa2": 1, "twist": 1, "arclength": 1,
                "tangent": 3, "velocity": 3, "filament_id": 1}


def filvtk(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "filvtk", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **kw)


def write_scene(path: Path, body: str) -> Path:
    path.write_text(body)
    return path


SHORT = """name = "short"
model = "curvature_flow"
[grid]
points = 64
[time]
dt = 0.002
end = 0.2
[[filament]]
shape = "thesis_curve"
[output]
every = 0.02
checkpoint_every = 0.1
"""


# --- bad input: exit 2, one line naming key and value, no traceback -------------------------------
BAD = [
    ("unknown key", SHORT.replace("points = 64", "pionts = 64"), ["grid.pionts", "points"]),
    ("wrong type", SHORT.replace("dt = 0.002", 'dt = "fast"'), ["time.dt", "fast"]),
    ("out of range", SHORT.replace("points = 64", "points = 7"), ["grid.points", "7"]),
    ("not allowed", SHORT.replace('model = "curvature_flow"', 'model = "rod"'), ["model", "rod"]),
    ("combination", SHORT.replace("end = 0.2", 'end = 0.2\nscheme = "rk4"'), ["rk4"]),
    ("dt vs every", SHORT.replace("dt = 0.002", "dt = 0.003"), ["time.dt", "0.003"]),
    ("toml syntax", SHORT.replace("points = 64", "points = = 64"), ["line"]),
    ("missing curve file", SHORT.replace('shape = "thesis_curve"',
                                         'shape = "file"\npath = "nope.vtp"'), ["nope.vtp"]),
    ("time not a table", "time = 5\n" + SHORT.replace("[time]\ndt = 0.002\nend = 0.2\n", ""),
     ["time = 5", "table"]),
    ("end within a step", SHORT.replace("end = 0.2", "end = 0.001"),
     ["time.end = 0.001", "time.dt = 0.002"]),
]


def test_validate_says_where_whole_steps_end(tmp_path):
    """A time.end between two steps runs to the step after it, and validate says so."""
    res = filvtk("validate", write_scene(tmp_path / "s.toml",
                                         SHORT.replace("end = 0.2", "end = 0.0105")))
    assert res.returncode == 0, res.stderr
    assert "t to 0.012 (time.end = 0.0105 rounded up to whole steps)" in res.stdout
    res = filvtk("validate", write_scene(tmp_path / "s.toml", SHORT))
    assert "t to 0.2, sbdf4)" in res.stdout


@pytest.mark.parametrize("what,text,words", BAD, ids=[b[0] for b in BAD])
def test_bad_scene_is_one_line_exit_2(tmp_path, what, text, words):
    scene = write_scene(tmp_path / "bad.toml", text)
    for cmd in (["run", scene, "--out", tmp_path / "o"], ["validate", scene]):
        res = filvtk(*cmd)
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in res.stderr
        assert "bad.toml" in lines[0]
        for w in words:
            assert w in lines[0]


def test_bad_override_and_missing_scene(tmp_path):
    scene = write_scene(tmp_path / "s.toml", SHORT)
    res = filvtk("run", scene, "--set", "time.dt=-1", "--out", tmp_path / "o")
    assert res.returncode == 2 and "time.dt" in res.stderr and "-1" in res.stderr
    res = filvtk("run", tmp_path / "missing.toml")
    assert res.returncode == 2 and "missing.toml" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    res = filvtk("run", scene, "--set", "time.end=1e12", "--out", tmp_path / "o")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "steps, more than the 1e+09 a run may take; increase time.dt" in res.stderr
    assert not (tmp_path / "o").exists()
    res = filvtk("run", scene, "--out", scene)                   # the scene file itself
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "cannot create or write the output folder (a file is in the way" in res.stderr


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_empty_out_is_refused_not_the_default(tmp_path, command):
    res = filvtk(command, write_scene(tmp_path / "s.toml", SHORT), "--out", "", cwd=tmp_path)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert "--out: an empty path" in lines[0] and not (tmp_path / "out").exists()


def test_an_output_folder_on_a_read_only_disk_is_a_user_error(tmp_path, monkeypatch, capsys):
    """A read-only file system (EROFS) where the run starts its folder: exit 2 and the line
    of a folder without permission, as sweep and render say, not exit 4 with "make room"."""
    import errno
    import pathlib

    from filvtk.cli import main

    scene, out = write_scene(tmp_path / "s.toml", SHORT), tmp_path / "ro" / "new"
    real = pathlib.Path.mkdir

    def mkdir(self, *args, **kw):
        if self == out:
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real(self, *args, **kw)
    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"filvtk: error: --out = '{out}': cannot create or write the output folder "
        "(Read-only file system)"]


def test_a_benchmark_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("")
    for out, why in ((tmp_path / "afile", "a file is in the way"),
                     ("/proc/x", "No such file or directory")):
        res = filvtk("bench", "performance", "--quick", "--out", out)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1, res.stderr
        assert f"--out = '{out}'" in lines[0] and why in lines[0]


def test_a_reader_that_closes_stdout_early_gets_no_traceback():
    """`filvtk keys | head -1` (more than a pipe's buffer): the exit code a shell gives
    SIGPIPE, nothing on stderr."""
    keys = subprocess.Popen([sys.executable, "-m", "filvtk", "keys"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    keys.stdout.close()                                  # the reader is gone at once
    err = keys.stderr.read().decode()
    assert keys.wait(60) == 141 and err == "", err


def test_unwritable_output_folder(tmp_path):
    scene = write_scene(tmp_path / "s.toml", SHORT)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = filvtk("run", scene, "--out", blocker / "sub", "--quiet")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert str(blocker) in res.stderr


def test_a_run_into_a_sweep_folder_is_refused_and_the_sweep_kept(tmp_path):
    scene = write_scene(tmp_path / "s.toml", SHORT)
    sweep = tmp_path / "sweep"
    (sweep / "points" / "0000").mkdir(parents=True)
    (sweep / "sweep.toml").write_text('name = "sw"\n')
    (sweep / "sweep.csv").write_text("point,status\n0,done\n")
    for again in ([], ["--overwrite"], ["--resume"]):
        res = filvtk("run", scene, "--out", sweep, "--quiet", *again)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and f"--out = '{sweep}'" in lines[0], res.stderr
        assert "holds a sweep" in lines[0] and "another --out" in lines[0]
        assert sorted(p.name for p in sweep.iterdir()) == ["points", "sweep.csv", "sweep.toml"]


def test_unstable_run_exit_3_keeps_output(tmp_path):
    scene = write_scene(tmp_path / "k.toml", (EXAMPLES / "ktau_breakdown.toml").read_text()
                        .replace("points = 256", "points = 128"))
    out = tmp_path / "o"
    res = filvtk("run", scene, "--out", out, "--quiet")
    assert res.returncode == 3
    line = res.stderr.strip().splitlines()[-1]
    assert "t = 1.0" in line and "kappa" in line and "Traceback" not in res.stderr
    entries = ET.parse(out / "centerline.pvd").getroot().iter("DataSet")
    times = [float(e.get("timestep")) for e in entries]
    assert 0.9 < times[-1] < 1.02
    with h5py.File(out / "checkpoint.h5", "r") as h5:
        assert np.isfinite(h5["stepper"]["u"][...]).all()


def test_help_is_complete():
    res = filvtk("--help")
    assert res.returncode == 0
    for cmd in ("run", "validate", "info"):
        assert cmd in res.stdout
        sub = filvtk(cmd, "--help")
        assert sub.returncode == 0 and "usage" in sub.stdout
    assert "--resume" in filvtk("run", "--help").stdout


ENTRY_PROBE = """
import atexit, sys
atexit.register(lambda: print("exit handler ran"))
print("buffered", end="")                  # not flushed before the end of the process
from filvtk.cli import entry
sys.argv = ["filvtk", *sys.argv[1:]]
entry()
"""


@pytest.mark.parametrize("args, code", [(["validate", EXAMPLES / "clover.toml"], 0),
                                        (["validate", "no-such-scene.toml"], 2)])
def test_the_command_ends_with_its_exit_code_after_its_handlers_and_output(args, code):
    """The ``filvtk`` command ends the process without the interpreter's teardown: the exit
    code is main's, atexit handlers ran and buffered output is written."""
    res = subprocess.run([sys.executable, "-c", ENTRY_PROBE, *map(str, args)],
                         capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert res.returncode == code, res.stderr
    assert res.stdout.startswith("buffered") and res.stdout.rstrip().endswith("exit handler ran")
    assert ("error" in res.stderr) == (code != 0)


def test_a_run_with_its_progress_bar_also_ends_at_once(tmp_path):
    """tqdm's monitor thread, which the bar leaves running, does not keep the command from
    ending without the interpreter's teardown (os._exit)."""
    probe = "import os\nreal = os._exit\n" \
        "os._exit = lambda code: (print('ended at once', flush=True), real(code))\n" + ENTRY_PROBE
    scene = write_scene(tmp_path / "short.toml", SHORT)
    res = subprocess.run([sys.executable, "-c", probe, "run", str(scene), "--out",
                          str(tmp_path / "out"), "--progress"], capture_output=True, text=True,
                         timeout=120, stdin=subprocess.DEVNULL)
    assert res.returncode == 0, res.stderr
    assert "step/s" in res.stderr                     # the bar was drawn
    assert res.stdout.rstrip().endswith("exit handler ran\nended at once"), res.stdout


# --- the output folder of interface section 3 ----------------------------------------------------
@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    scene = write_scene(d / "short.toml", SHORT)
    res = filvtk("run", scene, "--out", d / "out", "--quiet")
    assert res.returncode == 0, res.stderr
    return d / "out"


def test_output_contract_pyvista_and_vtk(short_run):
    import pyvista as pv
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    for name in ("centerline.pvd", "tube.pvd", "state.h5", "diagnostics.csv", "diagnostics.png",
                 "scene.toml", "checkpoint.h5"):
        assert (short_run / name).is_file(), name
    reader = pv.get_reader(str(short_run / "centerline.pvd"))
    assert np.allclose(reader.time_values, np.arange(11) * 0.02)
    reader.set_active_time_value(0.1)
    mesh = reader.read()[0]
    assert mesh.n_points == 64 and mesh.n_cells == 1
    assert mesh.get_cell(0).point_ids[-1] == mesh.get_cell(0).point_ids[0]   # closed cell
    for name, comps in POINT_ARRAYS.items():
        arr = mesh.point_data[name]
        assert arr.shape == ((64,) if comps == 1 else (64, comps)), name
    assert mesh.point_data["curvature"].dtype == np.float64
    assert "contact_force" not in mesh.point_data                      # contact is off
    assert abs(mesh.field_data["TimeValue"][0] - 0.1) < 1e-12
    assert "length" in mesh.field_data and "writhe" in mesh.field_data
    tubes = pv.get_reader(str(short_run / "tube.pvd"))
    tubes.set_active_time_value(0.2)
    tube = tubes.read()[0]
    assert tube.n_points > 64 * 8 and set(POINT_ARRAYS) <= set(tube.point_data.keys())
    files = sorted((short_run / "centerline").glob("*.vtp"))
    vr = vtkXMLPolyDataReader()
    vr.SetFileName(str(files[-1]))
    vr.Update()
    out = vr.GetOutput()
    assert out.GetNumberOfPoints() == 64
    for name in POINT_ARRAYS:
        assert out.GetPointData().GetArray(name) is not None


def test_state_h5_matches_frames(short_run):
    import pyvista as pv

    with h5py.File(short_run / "state.h5", "r") as h5:
        assert h5["X"].shape == (11, 1, 64, 3) and h5["kappa1"].shape == (11, 1, 64)
        assert "[grid]" in h5.attrs["scene"] and h5.attrs["filvtk_version"] == "0.1.0"
        x_last = h5["X"][-1, 0]
        length = h5["length"][:, 0]
    reader = pv.get_reader(str(short_run / "centerline.pvd"))
    reader.set_active_time_value(0.2)
    assert np.array_equal(reader.read()[0].points, x_last)
    assert np.all(np.diff(length) < 0)                               # L_t = -oint kappa^2 ds


def test_info_of_run_and_scene(short_run):
    res = filvtk("info", short_run)
    assert res.returncode == 0 and "11 frames" in res.stdout and "length" in res.stdout
    res = filvtk("info", short_run / "scene.toml")
    assert res.returncode == 0 and "points = 64" in res.stdout


# --- kill and resume ------------------------------------------------------------------------------
LONG = SHORT.replace("end = 0.2", "end = 3.0").replace("points = 64", "points = 128") \
    .replace("dt = 0.002", "dt = 0.0001").replace('shape = "thesis_curve"',
                                                 'shape = "trefoil"') \
    .replace("checkpoint_every = 0.1", "checkpoint_every = 0.04")


def _kill_when(out: Path, cmd, ready) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", *map(str, cmd)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not ready() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


SIGTERM_AFTER_THE_RUN = """
import os, signal, sys
from filvtk import cli

said = cli._ended
def ended(events, status, code, *args, **kw):          # the run is over, its line not said
    os.kill(os.getpid(), signal.SIGTERM)
    return said(events, status, code, *args, **kw)
cli._ended = ended
sys.exit(cli.main(["run", sys.argv[1], "--out", sys.argv[2], "--set", "time.end=0.02"]))
"""


def test_a_sigterm_just_after_the_run_ends_nothing_half_said(tmp_path):
    """SIGTERM after the run, while it says how it went: the folder is complete, so the line
    is said and the exit is 0 (it was killed there: exit 143, no word)."""
    res = subprocess.run([sys.executable, "-c", SIGTERM_AFTER_THE_RUN,
                          str(EXAMPLES / "shrinking_circle.toml"), str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, (res.returncode, res.stderr)
    assert "shrinking_circle: 3 frames, 40 steps to t = 0.02" in res.stderr


def test_kill_and_resume_is_bitwise(tmp_path):
    scene = write_scene(tmp_path / "long.toml", LONG.replace("end = 3.0", "end = 0.3"))
    ref = tmp_path / "ref"
    assert filvtk("run", scene, "--out", ref, "--quiet").returncode == 0
    out = tmp_path / "killed"

    def ready():
        pvd = out / "centerline.pvd"
        return pvd.exists() and pvd.read_text().count("<DataSet") >= 6
    _kill_when(out, ["run", scene, "--out", out, "--quiet"], ready)
    with h5py.File(out / "checkpoint.h5", "r") as h5:
        assert 0 < h5.attrs["frame_time"] < 0.3                  # killed in the middle
    res = filvtk("run", scene, "--out", out, "--resume", "--quiet")
    assert res.returncode == 0, res.stderr
    with h5py.File(ref / "state.h5", "r") as a, h5py.File(out / "state.h5", "r") as b:
        assert np.array_equal(a["time"][...], b["time"][...])
        assert np.array_equal(a["X"][...], b["X"][...])
        assert np.array_equal(a["kappa1"][...], b["kappa1"][...])
    with h5py.File(ref / "checkpoint.h5", "r") as a, h5py.File(out / "checkpoint.h5", "r") as b:
        assert np.array_equal(a["stepper"]["u"][...], b["stepper"]["u"][...])


def test_killed_while_writing_leaves_readable_files(tmp_path):
    """SIGKILL at arbitrary moments: every file named by the .pvd reads, the csv parses."""
    import pyvista as pv

    scene = write_scene(tmp_path / "w.toml", LONG.replace("dt = 0.0001", "dt = 0.0005")
                        .replace("end = 3.0", "end = 50.0").replace("every = 0.02", "every = 0.001")
                        .replace('shape = "trefoil"', 'shape = "trefoil"\nscale = 3.0')
                        .replace("checkpoint_every = 0.04", "checkpoint_every = 0.01"))
    out = tmp_path / "o"
    rng = np.random.default_rng(7)
    for i in range(4):
        # kill at a random moment after the run has written its first checkpoint, whatever the
        # machine's load (a fixed deadline could fall before the first checkpoint)
        delay, seen = rng.uniform(0, 1.5) + (2.0 if i else 0.0), []   # a resume's checkpoint exists

        def ready(delay=delay, seen=seen):
            if not seen and (out / "checkpoint.h5").exists():
                seen.append(time.time())
            return bool(seen) and time.time() > seen[0] + delay
        cmd = ["run", scene, "--out", out, "--quiet"] + (["--resume"] if i else [])
        _kill_when(out, cmd, ready)
        for series in ("centerline", "tube"):
            pvd = out / f"{series}.pvd"
            if not pvd.exists():
                continue
            entries = list(ET.parse(pvd).getroot().iter("DataSet"))
            assert entries
            for e in entries[-3:]:
                assert pv.read(str(out / e.get("file"))).n_points > 0
        rows = (out / "diagnostics.csv").read_text().strip().splitlines()
        assert all(len(r.split(",")) == len(rows[0].split(",")) for r in rows)
        with h5py.File(out / "checkpoint.h5", "r") as h5:
            assert np.isfinite(h5["stepper"]["u"][...]).all()


# --- a user's curve from a .vtp file --------------------------------------------------------
def test_scene_from_user_vtp_curve_runs(tmp_path):
    import pyvista as pv

    a = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    pts = np.stack([np.cos(a) * (1 + 0.3 * np.cos(3 * a)), np.sin(a) * (1 + 0.3 * np.cos(3 * a)),
                    0.4 * np.sin(2 * a)], axis=1)
    line = pv.PolyData(pts)
    line.lines = np.hstack([[201], np.arange(200), [0]])
    line.save(tmp_path / "curve.vtp")
    scene = write_scene(tmp_path / "user.toml", SHORT.replace(
        'shape = "thesis_curve"', 'shape = "file"\npath = "curve.vtp"'))
    res = filvtk("run", scene, "--out", tmp_path / "o", "--quiet")
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "o" / "state.h5", "r") as h5:
        length = h5["length"][:, 0]
    assert length[0] == pytest.approx(np.sum(np.linalg.norm(np.roll(pts, -1, 0) - pts, axis=1)),
                                      rel=2e-3)
    assert np.all(np.diff(length) < 0)


def test_rough_user_curve_is_rejected_clearly(tmp_path):
    """A noisy polyline that the grid cannot resolve is refused, not silently smoothed."""
    rng = np.random.default_rng(0)
    a = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    pts = np.stack([np.cos(a), np.sin(a), 0 * a], axis=1) + 0.02 * rng.standard_normal((300, 3))
    rows = ", ".join(f"[{x:.6f}, {y:.6f}, {z:.6f}]" for x, y, z in pts)
    scene = write_scene(tmp_path / "rough.toml", SHORT.replace(
        'shape = "thesis_curve"', f'shape = "points"\npoints = [{rows}]'))
    res = filvtk("run", scene, "--out", tmp_path / "o", "--quiet")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line = res.stderr.strip()
    assert "\n" not in line and "grid.points" in line and "not resolved" in line


def _curve_file(tmp_path: Path, kind: str) -> str:
    """A curve file with one defect; returns the scene's `path` value."""
    import pyvista as pv

    if kind == "empty":
        (tmp_path / "c.vtp").write_text("")
    elif kind == "unreadable":
        (tmp_path / "c.vtp").write_bytes(b"\x00\x01 not a VTK file")
    elif kind == "not a polyline":
        pv.PolyData(np.random.default_rng(0).random((20, 3))).save(tmp_path / "c.vtp")
    else:
        pts = {"too few points": np.eye(3),
               "repeated points": np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0],
                                            [0, 1, 0.2]], float)}[kind]
        line = pv.PolyData(pts)
        line.lines = np.hstack([[len(pts)], np.arange(len(pts))])
        line.save(tmp_path / "c.vtp")
    return "c.vtp"


@pytest.mark.parametrize("kind", ["empty", "unreadable", "not a polyline", "too few points",
                                  "repeated points"])
def test_bad_curve_file_is_one_line_exit_2(tmp_path, kind):
    path = _curve_file(tmp_path, kind)
    scene = write_scene(tmp_path / "c.toml", SHORT.replace(
        'shape = "thesis_curve"', f'shape = "file"\npath = "{path}"'))
    res = filvtk("run", scene, "--out", tmp_path / "o", "--quiet")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "c.vtp" in lines[0] and "filament[0].path" in lines[0]


def test_python_api_of_interface_section_4(tmp_path):
    """load_scene with overrides, Simulation.frames, Frame.to_pyvista, run (interface section 4)."""
    import filvtk

    scene = filvtk.load_scene(EXAMPLES / "thesis_curve.toml",
                              overrides={"time.end": 0.1, "grid.points": 64})
    assert scene.end == 0.1 and scene.points == 64
    frames = list(filvtk.Simulation(scene, progress=False).frames())
    assert [round(f.time, 12) for f in frames] == [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]
    line = frames[-1].to_pyvista()
    tube = frames[-1].to_pyvista(tube=True, radius=0.05, sides=8)
    assert line.n_points == 64 and tube.n_points >= 64 * 8
    assert np.allclose(line.points, frames[-1].filaments[0]["X"])
    for mesh in (line, tube):
        assert "curvature" in mesh.point_data and "twist" in mesh.point_data
    result = filvtk.run(scene, out=tmp_path / "api", progress=False)
    assert result.frames == 6 and (tmp_path / "api" / "tube.pvd").exists()
    for bad in (0.0, -0.1, float("nan"), float("inf"), None, True):     # as the scene allows
        with pytest.raises(ValueError, match="radius=...\\): a number > 0"):
            frames[-1].to_pyvista(tube=True, radius=bad)
    for bad in (0, 2, 257, 16.0, True, None):
        with pytest.raises(ValueError, match="sides=...\\): an integer from 3 to 256"):
            frames[-1].to_pyvista(tube=True, sides=bad)
    for bad in ("", None, 3):                     # "" wrote the run into the current folder
        with pytest.raises(filvtk.SceneError, match="give a folder"):
            filvtk.run(scene, out=bad, progress=False)


def test_self_crossing_rod_stops_with_exit_3(tmp_path):
    """Contact too weak to hold the strands apart: the run stops at the crossing (exit 3)."""
    res = filvtk("run", EXAMPLES / "clover.toml", "--out", tmp_path / "o", "--quiet",
                 "--set", "effects.contact.stiffness=1", "--set", "time.end=3")
    assert res.returncode == 3 and "Traceback" not in res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert "self-contact" in line and "t = " in line
    with h5py.File(tmp_path / "o" / "checkpoint.h5", "r") as h5:
        assert h5.attrs["frame_time"] < 1.1 and np.isfinite(h5["stepper"]["u"][...]).all()


@pytest.mark.parametrize("given, clim", [("-2,2", "-2,2"), ("-.5,1", "-.5,1"), ("0,3", "0,3"),
                                         ("p2,p98", "p2,p98")])
def test_a_colour_range_may_begin_with_a_minus_sign(given, clim):
    """render --clim -2,2 (as its help says) is the range -2 .. 2, not an unknown option."""
    from filvtk.cli import _signed_values, build_parser

    args = build_parser().parse_args(_signed_values(["render", "out/x", "--clim", given,
                                                     "--azimuth", "-30", "--quiet"]))
    assert (args.clim, args.azimuth, args.quiet) == (clim, -30.0, True)
    assert _signed_values(["render", "d", "--clim", "--quiet"]) == \
        ["render", "d", "--clim", "--quiet"]                  # an option stays one
