"""The ParaView plugin (plugins/paraview) in Debian's real ParaView 5.11.

The scripts in tests/paraview/ run under pvpython / pvbatch (ParaView's own Python 3.11 with
numpy 1.24 and ParaView's VTK; never this venv) and hand their results back as .npz/.json.
The reference is ``filvtk run`` of the same shortened scene, run here with the venv's Python
and read back with the venv's VTK: the source must give the same arrays (to 1e-10 with numpy's
FFT on both sides; docs/paraview.md, "Results under ParaView's Python", says where the two
Pythons differ), the scene's output times as its time steps, cached frames when stepping back,
errors as messages with an empty output, the scene's values in the properties, a longer end
time continuing the run, a saved state reopening at its time, and a non-blank screenshot.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT, need
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOImage import vtkPNGReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from filvtk.frame import Frame
from filvtk.output.diagnostics import read_diagnostics_csv
from filvtk.output.vtk_series import centerline_polydata, read_pvd, tube_polydata

PLUGIN_DIR = ROOT / "plugins" / "paraview"
DRIVERS = ROOT / "tests" / "paraview"
SCENE = EXAMPLES / "clover.toml"
END, EVERY = 0.3, 0.05                 # the shortened scene: 7 output times
TIMES = (0.05, 0.15, 0.3)              # forward, as the animation toolbar would
BACK = (0.15, 0.0)                     # then back: both cached
# The two Pythons (venv: numpy 2.4, scipy 1.17; ParaView's: numpy 1.24, scipy 1.10) agree to
# 1e-10 when both use numpy's FFT (the CLI run is forced to FILVTK_FFT=numpy). With pyFFTW on one
# side only, the FFT round-off reaches the rod's tension, solved by CG to a relative residual of
# 1e-9, and X, tangent and velocity then agree to about 3e-10 only.
RUN_TOL = 1e-10


def _vtkdata():
    """plugins/paraview/filvtk_paraview/vtkdata.py, imported here with the venv's VTK."""
    spec = importlib.util.spec_from_file_location(
        "filvtk_paraview_vtkdata", PLUGIN_DIR / "filvtk_paraview" / "vtkdata.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pv_env(pythonpath: str | None = str(PLUGIN_DIR / "site"), **extra: str) -> dict[str, str]:
    """Environment for ParaView: no trace of this venv, only ``pythonpath`` on PYTHONPATH
    (default: the plugin's site/ folder, for its sitecustomize.py)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PV_PLUGIN_PATH")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p and not p.startswith(sys.prefix))
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def x_display():
    """A private Xvfb server (``-displayfd``: it picks a free display itself, so it cannot race
    with other servers started at the same time, as ``xvfb-run -a`` can); yields DISPLAY."""
    need("paraview", "xvfb")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24",
                               "-nolisten", "tcp"], pass_fds=(write,),
                              stderr=subprocess.DEVNULL)
    os.close(write)
    number = b""
    while not number.endswith(b"\n"):
        chunk = os.read(read, 16)
        if not chunk:
            break
        number += chunk
    os.close(read)
    assert number.strip(), "Xvfb did not start"
    display = f":{number.decode().strip()}"
    _wait_for_clients(display)
    yield display
    server.terminate()
    server.wait(timeout=30)


def _wait_for_clients(display: str, timeout: float = 30.0) -> None:
    """Until an X client can open ``display`` (VTK aborts when XOpenDisplay fails)."""
    import ctypes
    import ctypes.util

    xlib = ctypes.CDLL(ctypes.util.find_library("X11"))
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    deadline = time.time() + timeout
    while not (handle := xlib.XOpenDisplay(display.encode())):
        assert time.time() < deadline, f"no X client can open {display}"
        time.sleep(0.1)
    xlib.XCloseDisplay(handle)


#: VTK's abort when it cannot create its X window (vtkXOpenGLRenderWindow::CreateAWindow):
#: seen once in CI on a loaded machine, on the module's own Xvfb, and never again on a rerun
WINDOW_ABORT = "CreateAWindow"


def run_paraview(cmd: list[str], env: dict | None = None, timeout: float = 300):
    """Run a ParaView command line; it must exit 0 (no crash).  An abort in VTK's X window
    creation (:data:`WINDOW_ABORT`, not filvtk's code) is run once more, and only that."""
    for attempt in range(2):
        proc = subprocess.run(cmd, env=pv_env() if env is None else env, capture_output=True,
                              text=True, timeout=timeout)
        if attempt or proc.returncode != -signal.SIGABRT or WINDOW_ABORT not in proc.stderr:
            break
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    return proc


def load_results(stem: Path) -> tuple[dict, dict]:
    with np.load(f"{stem}.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    return arrays, json.loads(Path(f"{stem}.json").read_text())


def read_vtp(path: Path):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def vtk_arrays(attrs) -> dict[str, np.ndarray]:
    return {attrs.GetArrayName(i): vtk_to_numpy(attrs.GetAbstractArray(i))
            for i in range(attrs.GetNumberOfArrays())}


def polydata_arrays(poly) -> dict[str, np.ndarray]:
    """Points, line connectivity, point ('pd/') and field ('fd/') arrays of a vtkPolyData."""
    out = {"points": vtk_to_numpy(poly.GetPoints().GetData()),
           "lines_offsets": vtk_to_numpy(poly.GetLines().GetOffsetsArray()),
           "lines_ids": vtk_to_numpy(poly.GetLines().GetConnectivityArray()),
           "strips_ids": vtk_to_numpy(poly.GetStrips().GetConnectivityArray())}
    out.update({f"pd/{k}": v for k, v in vtk_arrays(poly.GetPointData()).items()})
    out.update({f"fd/{k}": v for k, v in vtk_arrays(poly.GetFieldData()).items()})
    return out


def assert_close(actual: np.ndarray, expected: np.ndarray, what: str, tol: float = 1e-10):
    """Equal to ``tol`` relative to the array's scale (exactly for integer arrays)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    if expected.dtype.kind in "iu":
        np.testing.assert_array_equal(actual, expected, err_msg=what)
    else:
        scale = max(1.0, float(np.nanmax(np.abs(expected)))) if expected.size else 1.0
        np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale, err_msg=what)


def output_index(time: float, every: float = EVERY) -> int:
    return round(time / every)


# --------------------------------------------------------------------------- no ParaView needed
def _synthetic_frame(t: float, contact_on_first: bool = True) -> Frame:
    """A closed circle and an open (z-periodic) helix; contact_force only on the circle."""
    n = 48
    a = 2 * np.pi * np.arange(n) / n
    circle = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1) * (1 + t)
    helix = np.stack([0.4 * np.cos(a + t), 0.4 * np.sin(a + t), 0.3 * a + 2.0], axis=1)
    fils = []
    for X, twist in ((circle, 0.5 * np.sin(a)), (helix, np.full(n, 0.2))):
        tangent = np.gradient(X, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1)[:, None]
        fils.append({"X": X, "curvature": np.abs(np.cos(a)) + 0.1, "kappa1": np.cos(a),
                     "kappa2": np.sin(a), "twist": twist, "arclength": a, "tangent": tangent,
                     "velocity": -X})
    if contact_on_first:
        fils[0]["contact_force"] = 0.01 * circle
    diagnostics = {"length": [2 * np.pi * (1 + t), 3.0], "energy": 1.0 + t}
    return Frame(t, round(1000 * t), fils, (True, False), diagnostics)


def test_filaments_are_filvtk_runs_centerline_then_its_tube():
    """Port 0 without the tube is filvtk run's centerline; with it, the centerline followed by
    filvtk run's tube (a closed and an open filament, an array only one of them has)."""
    vtkdata = _vtkdata()
    frame = _synthetic_frame(0.25)
    center = polydata_arrays(centerline_polydata(frame))
    tube = polydata_arrays(tube_polydata(centerline_polydata(frame), frame, 0.05, 8))
    alone = polydata_arrays(vtkdata.filaments_polydata(frame))
    assert sorted(alone) == sorted(center)
    for name, value in center.items():
        assert_close(alone[name], value, name, tol=0.0)
    assert np.isnan(alone["pd/contact_force"][48:]).all()       # the helix lacks it
    both = polydata_arrays(vtkdata.filaments_polydata(frame, tube=True, radius=0.05, sides=8))
    m = len(center["points"])
    assert_close(both["points"], np.concatenate([center["points"], tube["points"]]), "points")
    assert_close(both["lines_offsets"], center["lines_offsets"], "line offsets")
    assert_close(both["lines_ids"], center["lines_ids"], "lines")
    assert_close(both["strips_ids"], tube["strips_ids"] + m, "strips")
    for name in (k for k in center if k.startswith(("pd/", "fd/"))):
        expected = center[name] if name.startswith("fd/") else np.concatenate(
            [center[name], tube[name]])
        assert_close(both[name], expected, name, tol=0.0)
    normals = both["pd/TubeNormals"]
    assert_close(normals[m:], tube["pd/TubeNormals"], "tube normals", tol=0.0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    assert np.abs(np.einsum("ij,ij->i", normals[:m], center["pd/tangent"])).max() < 0.2


def test_diagnostics_table_has_a_row_per_frame():
    vtkdata = _vtkdata()
    frames = [_synthetic_frame(t) for t in (0.0, 0.1, 0.2)]
    frames[2].diagnostics["writhe"] = 0.5              # appears late: NaN before
    table = vtkdata.diagnostics_table(frames)
    columns = vtk_arrays(table.GetRowData())
    assert list(columns) == ["time", "step", "length", "energy", "writhe"]
    assert_close(columns["time"], [0.0, 0.1, 0.2], "time", tol=0.0)
    assert_close(columns["length"], [f.diagnostics["length"] for f in frames], "length", 0.0)
    assert_close(columns["energy"], [1.0, 1.1, 1.2], "energy")
    assert np.isnan(columns["writhe"][:2]).all() and columns["writhe"][2] == 0.5
    assert vtkdata.diagnostics_table([]).GetNumberOfRows() == 0


# --------------------------------------------------------------------------- real ParaView
@pytest.fixture(scope="module")
def cli_started(tmp_path_factory):
    """``filvtk run`` of the shortened scene with this venv's Python, started in the background
    (it runs while pvpython does)."""
    out = tmp_path_factory.mktemp("cli") / "run"
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "run", str(SCENE), "--out",
                             str(out), "--quiet", "--set", f"time.end={END}",
                             "--set", f"output.every={EVERY}",
                             "--set", 'output.formats=["pvd"]'], stderr=subprocess.PIPE,
                            env=dict(os.environ, FILVTK_FFT="numpy"))   # as ParaView's Python
    yield proc, out
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def cli_run(cli_started) -> Path:
    proc, out = cli_started
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()
    return out


@pytest.fixture(scope="module")
def source_run(cli_started, tmp_path_factory) -> tuple[dict, dict]:
    """The source driven forward, back, with the tube and after a property change (pvbatch)."""
    need("paraview")
    stem = tmp_path_factory.mktemp("pv") / "source"
    run_paraview(["pvbatch", str(DRIVERS / "check_source.py"), "--scene", str(SCENE),
                  "--end", str(END), "--every", str(EVERY),
                  "--times", *map(str, TIMES), "--back", *map(str, BACK), "--out", str(stem)])
    return load_results(stem)


@pytest.mark.integration
def test_time_steps_are_the_scenes_output_times(source_run, cli_run):
    arrays, scalars = source_run
    times = [t for t, _ in read_pvd(cli_run / "centerline.pvd")]
    assert len(times) == output_index(END) + 1
    assert scalars["timestep_values"] == times                   # exactly: step * dt
    assert scalars["timekeeper_values"] == times                 # the animation's steps
    assert scalars["data_time"][:5] == [times[output_index(t)] for t in TIMES + BACK]
    assert scalars["timestep_values_changed"] == times[::2]      # OutputInterval doubled


@pytest.mark.integration
def test_arrays_match_filvtk_run(source_run, cli_run):
    """Centerline, tube, field data and diagnostics table equal filvtk run's output files."""
    arrays, _ = source_run
    files = dict(read_pvd(cli_run / "centerline.pvd"))
    tube_files = dict(read_pvd(cli_run / "tube.pvd"))
    csv = read_diagnostics_csv(cli_run / "diagnostics.csv")
    times = list(files)
    for i, t in enumerate(TIMES):
        time = times[output_index(t)]
        expected = polydata_arrays(read_vtp(cli_run / files[time]))
        got = {k[len(f"fwd{i}/"):]: v for k, v in arrays.items() if k.startswith(f"fwd{i}/")}
        point_and_field = sorted(k for k in expected if k.startswith(("pd/", "fd/")))
        assert point_and_field == sorted(k for k in got if k.startswith(("pd/", "fd/")))
        for name in ["points", "lines_offsets", "lines_ids", *point_and_field]:
            assert_close(got[name], expected[name], f"t = {time}: {name}", RUN_TOL)
        rows = output_index(t) + 1
        assert got["table/n_rows"] == rows
        for column, values in csv.items():        # length_0, length_1: components of length
            per_filament = re.fullmatch(r"(.+)_(\d+)", column)
            if f"table/{column}" in got or not per_filament:
                table = got[f"table/{column}"]
            else:
                table = got[f"table/{per_filament[1]}"]
                table = table[:, int(per_filament[2])] if table.ndim == 2 else table
            assert_close(table, values[:rows], f"t = {time}: diagnostics {column}", RUN_TOL)
    tube = polydata_arrays(read_vtp(cli_run / tube_files[times[output_index(TIMES[-1])]]))
    m = int(arrays["fwd2/n_points"])
    assert int(arrays["tube/n_points"]) == m + len(tube["points"])
    assert int(arrays["tube/n_strips"]) > 0
    assert_close(arrays["tube/points"][:m], arrays["fwd2/points"], "tube: centerline part")
    assert_close(arrays["tube/points"][m:], tube["points"], "tube points", RUN_TOL)
    for name in (k for k in tube if k.startswith("pd/")):
        assert_close(arrays[f"tube/{name}"][m:], tube[name], f"tube {name}", tol=1e-6
                     if name == "pd/TubeNormals" else RUN_TOL)       # TubeNormals: float32


@pytest.mark.integration
def test_stepping_back_uses_the_cache(source_run):
    arrays, scalars = source_run
    frames, runs = scalars["frames"], scalars["runs"]
    forward = [output_index(t) + 1 for t in TIMES]
    assert frames[:3] == forward             # forward continues: only the new frames computed
    assert frames[3:6] == [forward[-1]] * 3  # back (twice) and the tube: nothing computed
    assert runs[:6] == [1] * 6
    assert runs[6] == 2                      # a changed property restarts from t = 0 ...
    assert frames[6] == forward[-1] + output_index(TIMES[-1], 2 * EVERY) + 1
    for j, t in enumerate(BACK):             # ... and cached frames come back bit for bit
        i = TIMES.index(t) if t in TIMES else None
        if i is not None:
            for name in (k for k in arrays if k.startswith(f"fwd{i}/")):
                np.testing.assert_array_equal(arrays[f"back{j}/" + name[len(f"fwd{i}/"):]],
                                              arrays[name], err_msg=name)
    assert arrays["back1/fd/TimeValue"][0] == 0.0 and arrays["back1/table/n_rows"] == 1
    progress = scalars["progress_events"]
    for events, todo in zip(progress[:3], np.diff([0, *forward]), strict=True):
        inner = [p for p in events if 0.0 < p < 1.0]     # reported between the steps,
        assert len(inner) > todo and np.all(np.diff(inner) > 0), events   # not per frame
    for events in progress[3:6]:
        assert not [p for p in events if 0.0 < p < 1.0], events


@pytest.mark.integration
def test_abort_stops_between_steps_and_the_next_time_continues(tmp_path, cli_run):
    """ParaView's abort (AbortExecute set from a progress observer, as the GUI's abort does):
    the source stops between two steps at once, keeps the frames before, shows the last one,
    and reports where it stopped; asking for the same time again does not restart it, a
    later time continues from the state reached, and the end equals filvtk run's."""
    need("paraview")
    stem = tmp_path / "abort"
    proc = run_paraview(["pvpython", str(DRIVERS / "check_abort.py"), "--scene", str(SCENE),
                         "--end", str(END), "--every", str(EVERY), "--abort-at", "0.4",
                         "--before", str(END - EVERY), "--out", str(stem)])
    arrays, scalars = load_results(stem)
    aborted, again, before, end = scalars["updates"]
    dt = 0.00125
    total = round(END / dt)
    inner = [p for p in aborted["progress"] if 0.0 < p < 1.0]
    assert inner[-1] == aborted["abort_at"] >= 0.4            # no step after the abort's
    k = round(aborted["abort_at"] * total)
    assert aborted["simulated_time"] == k * dt                # a whole number of steps
    per_frame = round(EVERY / dt)
    assert aborted["frames"] == k // per_frame + 1            # no frame at the aborted state
    assert aborted["data_time"] == (k // per_frame) * per_frame * dt
    assert f"aborted at t = {k * dt:.6g} (step {k}); showing t = " in proc.stderr
    assert again["progress"] == [] and again["frames"] == aborted["frames"]
    assert before["data_time"] == pytest.approx(END - EVERY, abs=1e-12)
    first = [p for p in before["progress"] if 0.0 < p < 1.0][0]
    assert first == pytest.approx(8 / (round((END - EVERY) / dt) - k))   # from step k on
    assert end["frames"] == output_index(END) + 1 and end["runs"] == 1
    assert end["simulated_time"] == pytest.approx(END, abs=1e-12)
    files = dict(read_pvd(cli_run / "centerline.pvd"))
    expected = polydata_arrays(read_vtp(cli_run / files[max(files)]))
    for name in ["points", "pd/curvature", "pd/twist", "pd/velocity"]:
        assert_close(arrays[f"end/{name}"], expected[name], f"after the abort: {name}",
                     RUN_TOL)


@pytest.fixture()
def bad_scenes(tmp_path) -> dict[str, Path]:
    files = {
        "syntax": 'model = "curvature_flow"\n[grid\npoints = 64\n',
        "unknown_key": 'model = "kirchhoff"\n[physics]\nbendng = 2.0\n'
                       '[[filament]]\nshape = "circle"\n',
        # explicit RK4 a little above its stable step: good frames, then unstable at t = 0.125
        # (at dt = 0.01 the first steps already fail: a bad scene, not an unstable run)
        "unstable": 'model = "curvature_flow"\n[grid]\npoints = 64\n[time]\ndt = 0.003125\n'
                    'end = 1.0\nformulation = "cartesian"\nscheme = "rk4"\n'
                    '[[filament]]\nshape = "circle"\n[output]\nevery = 0.05\n',
    }
    for name, text in files.items():
        (tmp_path / f"{name}.toml").write_text(text)
    return {name: tmp_path / f"{name}.toml" for name in files}


@pytest.mark.integration
def test_errors_give_a_message_and_an_empty_output(bad_scenes, tmp_path):
    """Bad paths, bad files, bad values: one message each (naming key and value), empty
    outputs, pvpython carries on; a property of another model is ignored with a warning; an
    End Time too far for a run under way is refused like one in the scene file; a good scene
    afterwards works again on the source that failed."""
    need("paraview")
    good = str(EXAMPLES / "thesis_curve.toml")
    cases = [
        ("missing", {"SceneFile": str(tmp_path / "nowhere.toml")}, 0.1, "no such scene file"),
        ("syntax", {"SceneFile": str(bad_scenes["syntax"])}, 0.1, "TOML syntax error"),
        ("unknown_key", {"SceneFile": str(bad_scenes["unknown_key"])}, 0.1,
         "physics.bendng = 2.0: unknown key for model 'kirchhoff'; did you mean 'bending'?"),
        ("odd_points", {"SceneFile": good, "Points": 15}, 0.1, "grid.points = 15"),
        ("dt_not_dividing", {"SceneFile": good, "TimeStep": 0.0007}, 0.1,
         "time.dt = 0.0007: must divide output.every"),
        ("no_file", {}, 0.1, "choose a scene file"),
        ("contact_on_curvature_flow", {"SceneFile": good, "Contact": 1, "EndTime": 0.1}, 0.1,
         "ignored (not for this scene's model 'curvature_flow'): Contact (model kirchhoff)"),
        ("unstable", {"SceneFile": str(bad_scenes["unstable"])}, 0.5, "unstable at t = "),
        # a run under way, then an End Time of 5e6 output frames (2e8 steps), back, then one
        # of 2e9 steps: each checked before its list of frames is made (it took all memory)
        ("started", {"SceneFile": good, "EndTime": 0.1}, 0.1, None),
        ("then_end_beyond_the_frames", {"EndTime": 1e5}, 0.1,
         "5000001 output frames (time.end / output.every), more than the 1e+06 a ParaView "
         "source offers"),
        ("then_back", {"EndTime": 0.1}, 0.1, None),
        ("then_end_beyond_the_steps", {"EndTime": 1e6}, 0.1,
         "time.dt = 0.0005: time.end / time.dt = 2e+09 steps, more than the 1e+09"),
        ("recovered", {"SceneFile": good, "EndTime": 0.1}, 0.1, None),
    ]
    (tmp_path / "cases.json").write_text(json.dumps([c[:3] for c in cases]))
    stem = tmp_path / "errors"
    proc = run_paraview(["pvpython", str(DRIVERS / "check_errors.py"),
                         "--cases", str(tmp_path / "cases.json"), "--out", str(stem)])
    _, results = load_results(stem)
    messages = dict(re.findall(r"@@case (\w+)\n(.*?)(?=@@)", proc.stderr, re.S))
    for name, _, _, expected in cases:
        text, result = messages[name], results[name]
        if expected is None or name == "contact_on_curvature_flow":     # it runs
            assert expected is None or expected in text, text
            assert expected is not None or "filvtk Simulation" not in text, text
            assert result["points"] == 256 and result["rows"] == 6 and result["time"] == 0.1
            assert result["steps"][-1] == 0.1
        elif name == "unstable":             # the last good frame, and why there is no later
            assert expected in text and "showing the last one" in text, text
            assert result["points"] == 64 and result["time"] < 0.5
        else:
            assert "filvtk Simulation: " in text and expected in text, (name, text)
            assert "Traceback" not in text, text
            assert (result["points"], result["rows"], result["steps"]) == (0, 0, []), name


@pytest.mark.integration
def test_gui_autoloads_the_plugin_and_follows_the_animation(tmp_path, x_display):
    """The paraview GUI with PV_PLUGIN_PATH loads one plugin; a source made as from the
    Sources menu shows the scene's values once its file is chosen (Tube on); the animation's
    time steps are the source's, and moving the animation time shows that frame."""
    out = tmp_path / "gui.json"
    run_paraview(["paraview", "--dr", f"--script={DRIVERS / 'check_gui.py'}"],
                 env=pv_env(PV_PLUGIN_PATH=str(PLUGIN_DIR), DISPLAY=x_display,
                            FILVTK_GUI_OUT=str(out),
                            FILVTK_GUI_SCENE=str(EXAMPLES / "thesis_curve.toml"),
                            FILVTK_GUI_END="0.1", FILVTK_GUI_TIME="0.06"))
    result = json.loads(out.read_text())
    assert result["defined"], "PV_PLUGIN_PATH did not load the plugin"
    assert result["plugins"] == ["filvtk_plugin.py"]
    assert (result["panel_dt"], result["panel_every"], result["panel_end"]) == (0.0005, 0.02,
                                                                                0.1)
    assert result["tube"] == 1
    assert result["model"] == "curvature_flow"      # the panel shows that model's properties
    assert result["animation_times"] == pytest.approx([0.02 * k for k in range(6)], abs=1e-12)
    assert result["view_time"] == result["time"] == pytest.approx(0.06, abs=1e-12)
    assert result["points"] > 256 and result["strips"] > 0         # centerline + tube


@pytest.mark.integration
def test_plugin_away_from_its_checkout_says_what_to_do(tmp_path):
    need("paraview")
    lone = tmp_path / "elsewhere"
    lone.mkdir()
    (lone / "filvtk_plugin.py").write_text((PLUGIN_DIR / "filvtk_plugin.py").read_text())
    shutil.copytree(PLUGIN_DIR / "filvtk_paraview", lone / "filvtk_paraview")
    script = tmp_path / "lone.py"
    script.write_text(
        "from paraview import simple\n"
        "try:\n"
        f"    simple.LoadPlugin({str(lone / 'filvtk_plugin.py')!r}, ns=vars(simple))\n"
        "except RuntimeError as err:\n"
        "    print('refused:', err)\n"
        "print('defined', hasattr(simple, 'filvtkSimulation'))\n")
    proc = run_paraview(["pvpython", str(script)])
    assert "refused:" in proc.stdout and "defined False" in proc.stdout
    assert "filvtk Simulation: cannot import filvtk" in proc.stderr
    assert "PYTHONPATH=/path/to/checkout paraview" in proc.stderr


@pytest.mark.integration
def test_screenshot_shows_tubes_coloured_by_twist(tmp_path, x_display):
    """clover_state.py under Xvfb: a picture with a tube in it whose colours vary."""
    png = tmp_path / "clover.png"
    run_paraview(["pvpython", str(PLUGIN_DIR / "filvtk_paraview" / "clover_state.py"), "--scene",
                  str(SCENE), "--end", str(END), "--out", str(png), "--size", "640", "480"],
                 env=pv_env(pythonpath=None, DISPLAY=x_display))   # it fixes getargspec itself
    reader = vtkPNGReader()
    reader.SetFileName(str(png))
    reader.Update()
    image = reader.GetOutput()
    w, h, _ = image.GetDimensions()
    rgb = vtk_to_numpy(image.GetPointData().GetScalars())[:, :3].reshape(h, w, 3)[::-1]
    rgb = rgb[int(0.12 * h):, int(0.2 * w): int(0.8 * w)].astype(float)   # top row first;
    # not the text (top left), the orientation axes (bottom left), the scalar bar (right)
    background = np.median(rgb.reshape(-1, 3), axis=0)
    tube = rgb[np.abs(rgb - background).sum(axis=2) > 60]
    assert rgb.std() > 5.0                                     # not blank
    assert 0.005 < len(tube) / (rgb.size / 3) < 0.6            # a tube, not everything
    warm = np.mean(tube[:, 0] > tube[:, 2] + 40)              # red end of Cool to Warm
    cool = np.mean(tube[:, 2] > tube[:, 0] + 40)              # blue end
    assert warm > 0.02 and cool > 0.02, f"one colour only: {warm:.3f} warm, {cool:.3f} cool"


# --------------------------------------------------------------------------- properties, state
def _plugin_package():
    """plugins/paraview/filvtk_paraview, imported here (its properties need no VTK)."""
    sys.path.insert(0, str(PLUGIN_DIR))
    try:
        return importlib.import_module("filvtk_paraview.properties")
    finally:
        sys.path.remove(str(PLUGIN_DIR))


def test_the_tolerance_property_and_time_step_zero_ask_for_adaptive_steps():
    """Tolerance shows the scene's (or the default for a fixed dt); changing it, or TimeStep 0,
    is time.dt = "auto"; an adaptive scene shows TimeStep 0."""
    from filvtk import load_scene
    from filvtk.scene import DEFAULT_TOLERANCE

    props = _plugin_package()
    fixed = load_scene(EXAMPLES / "thesis_curve.toml")
    own = props.scene_values(fixed)
    assert own["TimeStep"] == [0.0005] and own["Tolerance"] == [DEFAULT_TOLERANCE]
    assert props.overrides(fixed, own, {**own, "Tolerance": [1e-5]}) == {
        "time.tolerance": 1e-5, "time.dt": "auto"}
    assert props.overrides(fixed, own, {**own, "TimeStep": [0.0]}) == {"time.dt": "auto"}
    auto = load_scene(EXAMPLES / "thesis_curve.toml",
                      overrides={"time.dt": "auto", "time.tolerance": 1e-7})
    values = props.scene_values(auto)
    assert values["TimeStep"] == [0.0] and values["Tolerance"] == [1e-7]
    assert props.overrides(auto, values, {**values, "TimeStep": [0.001]}) == {"time.dt": 0.001}


@pytest.fixture(scope="module")
def properties_run(cli_started, tmp_path_factory) -> tuple[dict, dict]:
    need("paraview")
    stem = tmp_path_factory.mktemp("props") / "props"
    run_paraview(["pvpython", str(DRIVERS / "check_properties.py"), "--clover", str(SCENE),
                  "--plectoneme", str(EXAMPLES / "plectoneme.toml"), "--vortex",
                  str(EXAMPLES / "vortex_pair.toml"), "--end", str(END), "--every",
                  str(EVERY), "--out", str(stem)])
    return load_results(stem)


@pytest.mark.integration
def test_properties_are_the_registrys_keys_with_the_scenes_values(properties_run):
    """Every scalar key of every registered model and effect is a property; created with the
    clover they show its values (drag 10, contact stiffness 100, Tw 5 localized, sbdf3), not
    the registry's defaults, and Tube is on."""
    _, scalars = properties_run
    generated = _plugin_package().scene_properties()
    assert {p.name for p in generated} <= set(scalars["names"])
    keys = {p.key for p in generated}
    assert {"physics.bending", "physics.twisting", "physics.drag.translational",
            "physics.drag.rotational", "filament.twist.total", "filament.twist.profile",
            "effects.contact.enabled", "effects.contact.law", "effects.contact.distance",
            "effects.contact.stiffness", "filament.circulation", "physics.core_size",
            "effects.interaction", "time.gauge"} <= keys
    clover = scalars["clover"]["values"]
    assert clover["DragTranslational"] == [10.0] and clover["DragRotational"] == [10.0]
    assert clover["ContactStiffness"] == [100.0] and clover["ContactDistance"] == [10.0]
    assert clover["Contact"] == [1] and clover["TwistTotal"] == [5.0]
    profiles = next(p for p in generated if p.name == "TwistProfile").choices
    schemes = next(p for p in generated if p.name == "Scheme").choices
    assert profiles[clover["TwistProfile"][0]] == "localized"
    assert schemes[clover["Scheme"][0]] == "sbdf3"
    assert clover["TimeStep"] == [0.00125] and clover["Points"] == [256]
    assert scalars["tube"] == 1
    assert scalars["clover"]["report"]["overridden"] == []


@pytest.mark.integration
def test_another_scene_file_brings_its_values_and_keeps_the_users(properties_run):
    """Choosing the plectoneme shows its twist profile, keeps the contact stiffness the user
    set (an override); the vortex pair shows one circulation per filament."""
    _, scalars = properties_run
    props = {p.name: p for p in _plugin_package().scene_properties()}
    plectoneme = scalars["plectoneme"]
    assert props["TwistProfile"].choices[plectoneme["values"]["TwistProfile"][0]] == "sine"
    assert plectoneme["values"]["ContactStiffness"] == [50.0]
    assert plectoneme["report"]["values"]["ContactStiffness"] == [100.0]     # the file's
    assert plectoneme["report"]["overridden"] == ["ContactStiffness"]
    vortex = scalars["vortex"]["values"]
    assert vortex["Circulation"] == [1.0, -1.0] and vortex["CoreSize"] == [0.05]
    assert props["Interaction"].choices[vortex["Interaction"][0]] == "kmd"
    assert vortex["Points"] == [1024] and vortex["TimeStep"] == [0.00125]


@pytest.mark.integration
def test_a_longer_end_time_keeps_the_frames_computed(properties_run, cli_run):
    """End Time raised from E - 2D to E: only the two new frames are computed (no restart),
    and the last one equals filvtk run's to E; lowered to E - D: nothing is computed."""
    arrays, scalars = properties_run
    shorter, longer, lowered = scalars["extension"]
    n = output_index(END - 2 * EVERY) + 1
    assert (shorter["frames"], shorter["runs"]) == (n, 1)
    assert longer["times"] == pytest.approx([k * EVERY for k in range(n + 2)], abs=1e-12)
    assert (longer["frames"], longer["runs"]) == (n + 2, 1)
    assert lowered["times"] == pytest.approx(longer["times"][:-1], abs=1e-12)
    assert (lowered["frames"], lowered["runs"]) == (n + 2, 1)
    assert lowered["data_time"] == pytest.approx(END - EVERY, abs=1e-12)
    files = dict(read_pvd(cli_run / "centerline.pvd"))
    expected = polydata_arrays(read_vtp(cli_run / files[max(files)]))
    for name in ["points", "pd/curvature", "pd/twist", "pd/velocity"]:
        assert_close(arrays[f"longer/{name}"], expected[name], f"extended: {name}", RUN_TOL)


@pytest.mark.integration
def test_a_saved_state_reopens_where_it_was_saved(tmp_path):
    """clover_state.py --state at t = 3 (no picture, no display); a fresh pvpython with the
    plugin from PV_PLUGIN_PATH loads it: animation, time keeper and view at t = 3 with the
    scene's time steps, End Time as saved, and the view shows the frame at t = 3."""
    need("paraview")
    state, stem = tmp_path / "clover.pvsm", tmp_path / "state"
    run_paraview(["pvpython", str(PLUGIN_DIR / "filvtk_paraview" / "clover_state.py"),
                  "--end", "3.5", "--time", "3", "--no-picture", "--state", str(state)],
                 env=pv_env(pythonpath=None))
    run_paraview(["pvpython", str(DRIVERS / "check_state.py"), "--state", str(state),
                  "--out", str(stem)], env=pv_env(PV_PLUGIN_PATH=str(PLUGIN_DIR)))
    _, scalars = load_results(stem)
    times = [k * 0.1 for k in range(36)]
    assert scalars["animation_time"] == pytest.approx(3.0, abs=1e-12)
    assert scalars["view_time"] == pytest.approx(3.0, abs=1e-12)
    assert scalars["timekeeper_values"] == pytest.approx(times, abs=1e-9)
    assert scalars["source_values"] == pytest.approx(times, abs=1e-9)
    assert scalars["end_time"] == 3.5
    assert scalars["data_time"] == pytest.approx(3.0, abs=1e-9)
