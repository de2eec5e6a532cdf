"""The output folder (interface section 3): .vtp/.pvd series, state.h5, diagnostics, resume.

Frames are synthetic but geometrically exact: a circle shrinking under curve-shortening flow,
R(t) = sqrt(R0^2 - 2 t), with its exact curvature, tangent and velocity -X/R^2, and a z-periodic
(open) helix rotating rigidly about its axis, with its exact Frenet curvature and torsion.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
import pyvista as pv
from conftest import EXAMPLES
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from filvtk.errors import SceneError
from filvtk.frame import POINT_ARRAYS, Frame
from filvtk.mesh import Cells, PolyMesh
from filvtk.output import OutputWriter, read_run
from filvtk.output import atomic as atomic_module
from filvtk.output.atomic import atomic_path, atomic_write_text
from filvtk.output.diagnostics import DiagnosticsWriter, read_diagnostics_csv
from filvtk.output.vtk_series import (
    centerline_polydata,
    read_pvd,
    transport_normals,
    tube_polydata,
    write_vtp,
)
from filvtk.output.vtp import write_mesh

N = 64
R0 = 1.0
HELIX_R, HELIX_C, SPIN = 0.5, 0.3, 0.7      # radius, pitch / (2 pi), angular velocity
SCENE = 'name = "test"\nmodel = "curvature_flow"\n'


def circle(t: float, contact: bool = False) -> dict[str, np.ndarray]:
    """The curve-shortening-flow circle at time t (closed)."""
    a = 2 * np.pi * np.arange(N) / N
    r = np.sqrt(R0**2 - 2 * t)
    X = r * np.stack([np.cos(a), np.sin(a), np.zeros(N)], axis=1)
    fil = {"X": X, "curvature": np.full(N, 1 / r), "kappa1": np.full(N, 1 / r),
           "kappa2": np.zeros(N), "twist": np.zeros(N), "arclength": r * a,
           "tangent": np.stack([-np.sin(a), np.cos(a), np.zeros(N)], axis=1),
           "velocity": -X / r**2}
    if contact:
        fil["contact_force"] = 0.01 * X
    return fil


def helix(t: float, contact: bool = False) -> dict[str, np.ndarray]:
    """A z-periodic helix (open piece, one period) rotating rigidly about z."""
    a = 2 * np.pi * np.arange(N) / N + SPIN * t
    speed = np.hypot(HELIX_R, HELIX_C)
    X = np.stack([HELIX_R * np.cos(a), HELIX_R * np.sin(a), HELIX_C * (a - SPIN * t)], axis=1)
    fil = {"X": X, "curvature": np.full(N, HELIX_R / speed**2),
           "kappa1": np.full(N, HELIX_R / speed**2), "kappa2": np.zeros(N),
           "twist": np.full(N, HELIX_C / speed**2), "arclength": speed * (a - SPIN * t),
           "tangent": np.stack([-HELIX_R * np.sin(a), HELIX_R * np.cos(a),
                                np.full(N, HELIX_C)], axis=1) / speed,
           "velocity": SPIN * np.stack([-X[:, 1], X[:, 0], np.zeros(N)], axis=1)}
    if contact:
        fil["contact_force"] = np.zeros((N, 3))
    return fil


def make_frame(t: float, contact: bool = False, with_helix: bool = True) -> Frame:
    fils = [circle(t, contact)] + ([helix(t, contact)] if with_helix else [])
    r = np.sqrt(R0**2 - 2 * t)
    lengths = [2 * np.pi * r] + ([2 * np.pi * np.hypot(HELIX_R, HELIX_C)] if with_helix else [])
    diagnostics = {"length": lengths, "energy": np.pi / r, "writhe": 0.0}
    return Frame(t, round(t * 1000), fils, (True, False)[: len(fils)], diagnostics)


TIMES = [0.0, 0.05, 0.1, 0.15, 0.2]


def write_run(folder, times=TIMES, **kw) -> list[Frame]:
    contact = kw.pop("contact", False)
    frames = [make_frame(t, contact) for t in times]
    with OutputWriter(folder, SCENE, **kw) as out:
        for frame in frames:
            assert out.write(frame)
    return frames


# --------------------------------------------------------------------------- centerline, tube
def test_centerline_cells_arrays_and_field_data():
    frame = make_frame(0.1, contact=True)
    poly = centerline_polydata(frame)
    assert poly.n_points == 2 * N                                 # no duplicated point
    assert np.array_equal(poly.points, np.concatenate([f["X"] for f in frame.filaments]))
    cells = [poly.get_cell(i) for i in range(poly.n_cells)]
    assert [c.type for c in cells] == [pv.CellType.POLY_LINE] * 2
    assert list(cells[0].point_ids) == list(range(N)) + [0]        # closed: repeats first id
    assert list(cells[1].point_ids) == list(range(N, 2 * N))       # open: does not
    for name in (*POINT_ARRAYS, "contact_force"):
        array = poly.point_data[name]
        assert array.dtype == np.float64
        expected = np.concatenate([f[name] for f in frame.filaments])
        assert array.shape == expected.shape and np.array_equal(array, expected)
    assert set(poly.point_data) == {*POINT_ARRAYS, "contact_force", "filament_id"}
    assert poly.point_data["filament_id"].dtype.kind == "i"
    assert np.array_equal(poly.point_data["filament_id"], np.repeat([0, 1], N))
    assert poly.field_data["TimeValue"].tolist() == [0.1]
    assert np.array_equal(poly.field_data["length"], frame.diagnostics["length"])
    assert poly.field_data["energy"][0] == frame.diagnostics["energy"]
    assert "contact_force" not in centerline_polydata(make_frame(0.1)).point_data
    extra = make_frame(0.1)
    for fil in extra.filaments:
        fil["strain"] = np.linspace(0, 1, N)                    # a model's own array: written too
    assert np.array_equal(centerline_polydata(extra).point_data["strain"][N:], np.linspace(0, 1, N))


def test_to_pyvista_is_the_mesh_of_the_written_files(tmp_path):
    """Frame.to_pyvista(tube=...) gives, bit for bit, the .vtp files OutputWriter writes (the
    same numpy meshes), for the synthetic pair and for a stepped thesis curve."""
    from filvtk import Simulation, load_scene

    scene = load_scene(EXAMPLES / "thesis_curve.toml",
                       overrides={"grid.points": 64, "time.end": 0.04, "output.every": 0.02})
    frames = [make_frame(0.1, contact=True)] + list(Simulation(scene, progress=False).frames())
    for i, frame in enumerate(frames):
        with OutputWriter(tmp_path / str(i), SCENE, tube_radius=0.05, tube_sides=8) as out:
            out.write(frame)
        for kind in ("centerline", "tube"):
            disk = pv.read(tmp_path / str(i) / kind / f"{kind}_000000.vtp")
            mesh = frame.to_pyvista(tube=kind == "tube", radius=0.05, sides=8)
            assert np.array_equal(mesh.points, disk.points)
            assert set(mesh.point_data) == set(disk.point_data)
            for name in disk.point_data:
                assert np.array_equal(mesh.point_data[name], disk.point_data[name]), name
            for name in disk.field_data:
                assert np.array_equal(mesh.field_data[name], disk.field_data[name]), name
            assert mesh.n_cells == disk.n_cells


def test_read_run_while_the_run_is_writing(tmp_path):
    with OutputWriter(tmp_path, SCENE) as out:
        assert read_run(tmp_path).n_frames == 0
        for t in TIMES[:2]:
            out.write(make_frame(t))
        run = read_run(tmp_path)
        assert run.times.tolist() == TIMES[:2] and len(run.tube_files) == 2
        live = subprocess.run(                                   # another process, as documented
            [sys.executable, "-c", "import h5py, sys; f = h5py.File(sys.argv[1], 'r', "
             "locking=False); print(f['time'][:].tolist(), f['X'].shape[0])",
             str(tmp_path / "state.h5")], capture_output=True, text=True, timeout=60)
        assert live.stdout.split("]")[0] + "]" == str(TIMES[:2]), live.stderr
        assert live.stdout.split()[-1] == "2"


def test_tube_surrounds_the_circle_at_the_radius_and_carries_the_arrays():
    frame = make_frame(0.1, with_helix=False)
    radius, sides = 0.05, 12
    tube = tube_polydata(centerline_polydata(frame), frame, radius, sides)
    r = np.sqrt(R0**2 - 0.2)
    assert tube.n_points == (N + 1) * sides                   # one ring per cell point id
    assert tube.GetNumberOfStrips() == sides                   # closed: no caps
    x, y, z = tube.points.T
    off_torus = np.abs(np.hypot(np.hypot(x, y) - r, z) - radius)
    assert off_torus.max() < 1e-12                              # every ring on the torus
    rings = tube.points.reshape(N + 1, sides, 3)
    assert np.array_equal(rings[-1], rings[0])                  # the seam closes: no crack
    for name in (*POINT_ARRAYS, "filament_id"):
        assert name in tube.point_data and len(tube.point_data[name]) == tube.n_points
    assert np.allclose(tube.point_data["curvature"], 1 / r)
    assert tube.field_data["TimeValue"][0] == 0.1
    assert np.array_equal(tube.field_data["length"], frame.diagnostics["length"])


def test_tube_caps_open_filaments_only():
    frame = make_frame(0.0)
    tube = tube_polydata(centerline_polydata(frame), frame, 0.05, 8)
    assert tube.GetNumberOfStrips() == 8 + 8 + 2               # the helix's two end caps
    ids = tube.point_data["filament_id"]
    assert set(np.unique(ids)) == {0, 1}
    helix_pts = tube.points[ids == 1]
    axis_dist = np.hypot(helix_pts[:, 0], helix_pts[:, 1])
    assert HELIX_R - 0.05 - 1e-9 <= axis_dist.min() and axis_dist.max() <= HELIX_R + 0.05 + 1e-9


def _triangles(poly) -> np.ndarray:
    """The triangles of a PolyData's strips, (T, 3) point ids wound as the strips are."""
    strips = poly.GetStrips()
    offsets = vtk_to_numpy(strips.GetOffsetsArray())
    ids = vtk_to_numpy(strips.GetConnectivityArray())
    tris = []
    for a, b in zip(offsets[:-1], offsets[1:], strict=True):
        v = ids[a:b]
        for j in range(len(v) - 2):       # every other triangle of a strip is reversed
            tris.append((v[j], v[j + 1], v[j + 2]) if j % 2 == 0 else (v[j + 1], v[j], v[j + 2]))
    return np.array(tris)


def test_tube_is_a_closed_outward_surface_enclosing_cross_section_times_length():
    """Divergence theorem on the triangulated tubes: the enclosed volume is the polygon's area
    times the centerline's length (Pappus), positive (faces point outwards), for the seamed
    torus around the circle and for the capped open helix; and TubeNormals are the outward unit
    normals that the faces' winding agrees with."""
    frame = make_frame(0.1)
    radius, sides = 0.05, 12
    tube = tube_polydata(centerline_polydata(frame), frame, radius, sides)
    pts, normals = tube.points, tube.point_data["TubeNormals"]
    assert normals.dtype == np.float32 and np.allclose(np.linalg.norm(normals, axis=1), 1)
    tris = _triangles(tube)
    p0, p1, p2 = (pts[tris[:, k]] for k in range(3))
    face = np.cross(p1 - p0, p2 - p0)
    assert (np.einsum("ij,ij->i", face, normals[tris].mean(axis=1)) > 0).all()
    area = 0.5 * sides * radius**2 * np.sin(2 * np.pi / sides)
    r = np.sqrt(R0**2 - 0.2)
    lengths = (2 * np.pi * r, 2 * np.pi * np.hypot(HELIX_R, HELIX_C) * (N - 1) / N)
    fid = tube.point_data["filament_id"][tris[:, 0]]
    for i, length in enumerate(lengths):
        mine = fid == i
        volume = np.einsum("ij,ij->i", p0[mine], np.cross(p1[mine], p2[mine])).sum() / 6
        assert volume == pytest.approx(area * length, rel=5e-3)
    on_circle = tube.point_data["filament_id"] == 0       # the torus: normals point radially
    x, y, z = pts[on_circle].T
    rho = np.hypot(x, y)
    radial = np.stack([x - r * x / rho, y - r * y / rho, z], axis=1) / radius
    assert np.abs(normals[on_circle] - radial).max() < 1e-6


def test_tube_caps_face_along_the_tangent_at_the_ends():
    frame = make_frame(0.0, with_helix=True)
    sides = 8
    tube = tube_polydata(centerline_polydata(frame), frame, 0.05, sides)
    strips = tube.GetStrips()
    offsets = vtk_to_numpy(strips.GetOffsetsArray())
    ids = vtk_to_numpy(strips.GetConnectivityArray())
    caps = [ids[a:b] for a, b in zip(offsets[:-1], offsets[1:], strict=True) if b - a == sides]
    assert len(caps) == 2
    tangent = tube.point_data["tangent"]
    for cap, sign in zip(caps, (-1, 1), strict=True):       # start cap -t, end cap +t
        dots = np.einsum("ij,ij->i", tube.point_data["TubeNormals"][cap], tangent[cap])
        assert (sign * dots > 0.99).all()


def test_transport_normals_twist_at_minus_torsion_against_frenet():
    """Along a helix the rotation-minimizing normal turns against the Frenet normal at the
    torsion rate: angle(s) = -tau s (+ const)."""
    n = 256
    a = 2 * np.pi * np.arange(n) / n
    X = np.stack([HELIX_R * np.cos(a), HELIX_R * np.sin(a), HELIX_C * a], axis=1)
    normals = transport_normals(X, closed=False)
    speed = np.hypot(HELIX_R, HELIX_C)
    tangent = np.stack([-HELIX_R * np.sin(a), HELIX_R * np.cos(a), np.full(n, HELIX_C)], 1) / speed
    frenet_n = np.stack([-np.cos(a), -np.sin(a), np.zeros(n)], axis=1)
    frenet_b = np.cross(tangent, frenet_n)
    angle = np.unwrap(np.arctan2((normals * frenet_b).sum(1), (normals * frenet_n).sum(1)))
    s = speed * a
    slope = np.polyfit(s[5:-5], angle[5:-5], 1)[0]                    # away from one-sided ends
    assert slope == pytest.approx(-HELIX_C / speed**2, rel=1e-3)


def test_transport_normals_close_up_on_a_nonplanar_loop():
    """On a closed nonplanar curve the normals come back to themselves and twist evenly (VTK's
    sliding normals jump by 22 degrees in the first segment of this curve)."""
    n = 256
    a = 2 * np.pi * np.arange(n) / n
    X = np.stack([np.sin(2 * a), np.cos(a), np.sin(a) + 2 * np.cos(2 * a)], axis=1)
    normals = transport_normals(X, closed=True)
    tangent = np.roll(X, -1, 0) - np.roll(X, 1, 0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1)
    assert np.abs((normals * tangent).sum(1)).max() < 1e-12
    turn = np.degrees(np.arccos(np.clip((normals * np.roll(normals, -1, 0)).sum(1), -1, 1)))
    tangent_turn = np.degrees(np.arccos(np.clip(
        (tangent * np.roll(tangent, -1, 0)).sum(1)
        / np.linalg.norm(tangent, axis=1) / np.linalg.norm(np.roll(tangent, -1, 0), axis=1),
        -1, 1)))
    assert turn.max() < tangent_turn.max() + 1.0                     # no jump anywhere


# --------------------------------------------------------------------------- the folder
def test_folder_opens_in_pyvista_and_vtk_with_all_arrays(tmp_path):
    frames = write_run(tmp_path, contact=True)
    assert (tmp_path / "scene.toml").read_text() == SCENE
    reader = pv.get_reader(str(tmp_path / "centerline.pvd"))
    assert reader.time_values == pytest.approx(TIMES, abs=0)
    reader.set_active_time_value(TIMES[3])
    block = reader.read()[0]
    assert block.field_data["TimeValue"][0] == TIMES[3]
    assert np.array_equal(block.points[:N], frames[3].filaments[0]["X"])
    assert np.array_equal(block.point_data["velocity"][N:], frames[3].filaments[1]["velocity"])
    assert np.array_equal(block.field_data["length"], frames[3].diagnostics["length"])

    for kind in ("centerline", "tube"):
        assert [t for t, _ in read_pvd(tmp_path / f"{kind}.pvd")] == TIMES
        vtk_reader = vtkXMLPolyDataReader()
        vtk_reader.SetFileName(str(tmp_path / kind / f"{kind}_000004.vtp"))
        vtk_reader.Update()
        data = vtk_reader.GetOutput()
        pd = data.GetPointData()
        n_points = data.GetNumberOfPoints()
        for name in (*POINT_ARRAYS, "contact_force"):
            array = vtk_to_numpy(pd.GetArray(name))
            comps = 3 if name in ("tangent", "velocity", "contact_force") else 1
            assert array.dtype == np.float64 and array.shape[0] == n_points
            assert (array.shape[1] if array.ndim == 2 else 1) == comps
        assert vtk_to_numpy(pd.GetArray("filament_id")).dtype.kind == "i"
        fd = data.GetFieldData()
        assert vtk_to_numpy(fd.GetArray("TimeValue")).tolist() == [TIMES[4]]
        assert fd.GetArray("length").GetNumberOfTuples() == 2
    assert not list(tmp_path.rglob("*.tmp"))


def test_vtp_files_read_back_exactly_in_vtk(tmp_path):
    """The hand-written VTK XML: every array type, both cell kinds, field data and the active
    attributes come back bit for bit through vtkXMLPolyDataReader (and pyvista)."""
    points = np.random.default_rng(1).random((5, 3))
    mesh = PolyMesh(points, lines=Cells(np.array([0, 1, 2]), np.array([0, 3])),
                    strips=Cells(np.array([1, 2, 3, 4, 0, 2, 4]), np.array([0, 4, 7])),
                    point_data={"curvature": np.linspace(0, 1, 5), "flag": np.arange(5) % 2 == 0,
                                "filament_id": np.arange(5, dtype=np.int32),
                                "TubeNormals": np.ones((5, 3), np.float32) / np.sqrt(3)},
                    field_data={"TimeValue": np.array([0.25]), "length": np.array([1.0, 2.0])},
                    scalars="curvature", normals="TubeNormals")
    path = tmp_path / "m.vtp"
    write_mesh(mesh, path)
    assert b'header_type="UInt64"' in path.read_bytes()[:200]
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    back = PolyMesh.from_vtk(reader.GetOutput())
    assert np.array_equal(back.points, points)
    for kind in ("lines", "strips"):
        for part in ("connectivity", "offsets"):
            assert np.array_equal(getattr(getattr(back, kind), part),
                                  getattr(getattr(mesh, kind), part))
    assert back.point_data.keys() == mesh.point_data.keys()
    for name, array in mesh.point_data.items():
        expected = array.astype(np.uint8) if array.dtype == bool else array
        assert back.point_data[name].dtype == expected.dtype
        assert np.array_equal(back.point_data[name], expected)
    for name, array in mesh.field_data.items():
        assert np.array_equal(back.field_data[name], array)
    assert (back.scalars, back.normals) == ("curvature", "TubeNormals")
    again = pv.read(path)
    assert again.n_lines == 1 and again.GetNumberOfStrips() == 2
    frame = make_frame(0.1)             # a centerline read from disk makes the same tube
    write_vtp(centerline_polydata(frame), tmp_path / "c.vtp")
    from_disk = tube_polydata(pv.read(tmp_path / "c.vtp"), frame, 0.05, 8)
    assert np.array_equal(from_disk.points, tube_polydata(centerline_polydata(frame), frame,
                                                          0.05, 8).points)


def test_state_h5_round_trips_the_frames(tmp_path):
    frames = write_run(tmp_path, version="9.9.9")
    with h5py.File(tmp_path / "state.h5", "r") as h5:
        assert h5.attrs["scene"] == SCENE and h5.attrs["filvtk_version"] == "9.9.9"
        assert np.array_equal(h5["time"][:], TIMES)
        assert h5["X"].shape == (len(TIMES), 2, N, 3) and h5["kappa1"].shape == (len(TIMES), 2, N)
        for i, frame in enumerate(frames):
            for name in ("X", "kappa1", "kappa2", "twist"):
                for j, fil in enumerate(frame.filaments):
                    assert np.array_equal(h5[name][i, j], fil[name])
            assert np.array_equal(h5["length"][i], frame.diagnostics["length"])
        assert "contact_force" not in h5


def test_a_frame_that_fails_half_written_is_cut_off_state_h5(tmp_path, monkeypatch):
    """A write that fails after some of the frame's datasets grew (a full disk): state.h5
    keeps the frames before it, every dataset the same length (no row of zeros)."""
    from filvtk.errors import OutputError
    from filvtk.output import h5 as h5_module

    real, calls = h5_module._Column.append, []

    def append(self, i, value):
        calls.append(i)
        if i == 2 and calls.count(2) == 3:                 # the third dataset of frame 2
            raise OSError(28, "No space left on device")
        return real(self, i, value)

    monkeypatch.setattr(h5_module._Column, "append", append)
    out = OutputWriter(tmp_path, SCENE)
    frames = [make_frame(t, False) for t in TIMES[:3]]
    assert out.write(frames[0]) and out.write(frames[1])
    with pytest.raises(OutputError, match="No space left on device"):
        out.write(frames[2])
    out.close()
    with h5py.File(tmp_path / "state.h5", "r") as h5:
        assert {name: len(h5[name]) for name in h5} == {name: 2 for name in h5}
        assert np.array_equal(h5["time"][:], TIMES[:2])


def test_contact_force_in_state_h5_only_when_present(tmp_path):
    frames = write_run(tmp_path, contact=True)
    with h5py.File(tmp_path / "state.h5", "r") as h5:
        assert h5["contact_force"].shape == (len(TIMES), 2, N, 3)
        assert np.array_equal(h5["contact_force"][2, 0], frames[2].filaments[0]["contact_force"])


def test_diagnostics_csv_and_png(tmp_path):
    write_run(tmp_path)
    text = (tmp_path / "diagnostics.csv").read_text().splitlines()
    assert text[0] == "time,length_0,length_1,energy,writhe"
    table = read_diagnostics_csv(tmp_path / "diagnostics.csv")
    r = np.sqrt(R0**2 - 2 * np.array(TIMES))
    assert np.array_equal(table["length_0"], 2 * np.pi * r)          # repr round-trips exactly
    assert np.array_equal(table["energy"], np.pi / r)
    png = (tmp_path / "diagnostics.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_diagnostics_plot_is_throttled(tmp_path):
    slow = DiagnosticsWriter(tmp_path, plot_interval=3600)
    slow.write(make_frame(0.0))
    assert not (tmp_path / "diagnostics.png").exists()               # not before close
    slow.close()
    assert (tmp_path / "diagnostics.png").exists()


def test_csv_rows_are_appended_and_a_half_written_row_is_not_read(tmp_path):
    diag = DiagnosticsWriter(tmp_path, plot_interval=3600)
    diag.write(make_frame(0.0))
    inode = os.stat(tmp_path / "diagnostics.csv").st_ino
    diag.write(make_frame(0.05))
    assert os.stat(tmp_path / "diagnostics.csv").st_ino == inode       # appended in place
    with open(tmp_path / "diagnostics.csv", "a") as fh:                # a row being written
        fh.write("0.1,6.1")
    assert read_diagnostics_csv(tmp_path / "diagnostics.csv")["time"].tolist() == [0.0, 0.05]
    diag.close()


def test_a_diagnostic_appearing_later_gets_a_column_nan_before(tmp_path):
    diag = DiagnosticsWriter(tmp_path, plot_interval=3600)
    diag.write(make_frame(0.0))
    late = make_frame(0.05)
    late.diagnostics["link"] = 1.0
    diag.write(late)
    diag.write(late.__class__(0.1, 100, late.filaments, late.closed, late.diagnostics))
    diag.close()
    table = read_diagnostics_csv(tmp_path / "diagnostics.csv")
    assert list(table)[-1] == "link" and table["time"].tolist() == [0.0, 0.05, 0.1]
    assert np.isnan(table["link"][0]) and table["link"][1:].tolist() == [1.0, 1.0]


# --------------------------------------------------------------------------- atomicity
def test_failure_inside_atomic_path_keeps_the_previous_file(tmp_path):
    target = tmp_path / "file.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half a ne")
        raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_failed_rename_keeps_the_previous_vtp_readable(tmp_path, monkeypatch):
    frame0, frame1 = make_frame(0.0), make_frame(0.1)
    target = tmp_path / "c.vtp"
    write_vtp(centerline_polydata(frame0), target)

    def broken_rename(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic_module.os, "replace", broken_rename)
    monkeypatch.setattr(atomic_module, "_swap", broken_rename)      # the no-fsync fast path
    with pytest.raises(OSError):
        write_vtp(centerline_polydata(frame1), target)
    monkeypatch.undo()
    assert pv.read(target).field_data["TimeValue"][0] == 0.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.vtp"]


def test_a_write_error_raises_and_names_the_file(tmp_path):
    target = tmp_path / "gone" / "c.vtp"
    with pytest.raises(FileNotFoundError) as caught:
        write_vtp(centerline_polydata(make_frame(0.0)), target)
    assert caught.value.filename == str(target) and caught.value.strerror
    assert list(tmp_path.iterdir()) == []


def test_replacing_a_file_leaves_an_open_reader_the_old_one(tmp_path):
    """The fast (no fsync) replacement swaps in a new file: a reader that opened the old one
    reads it whole, a new reader gets the new one, and no temporary file is left."""
    target = tmp_path / "series.pvd"
    atomic_write_text(target, "old" * 1000, fsync=False)
    with open(target) as early:
        atomic_write_text(target, "new", fsync=False)
        assert early.read() == "old" * 1000
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["series.pvd"]


def test_frames_are_not_fsynced_but_state_and_csv_are_at_close(tmp_path, monkeypatch):
    calls = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd) or real_fsync(fd))
    out = OutputWriter(tmp_path / "fast", SCENE)
    calls.clear()
    for t in TIMES:
        out.write(make_frame(t))
    assert calls == []                                   # rename is atomic without it
    out.close()
    assert len(calls) == 2                               # state.h5 and diagnostics.csv
    calls.clear()
    with OutputWriter(tmp_path / "durable", SCENE, fsync=True) as out:
        out.write(make_frame(0.0))
        assert len(calls) >= 4                           # both .vtp and both .pvd


def test_a_killed_writers_temporary_files_are_removed(tmp_path):
    write_run(tmp_path)
    stale = [tmp_path / "tube" / ".tube_000005.vtp.99.ab12cd34.tmp",
             tmp_path / ".centerline.pvd.99.ab12cd34.tmp",
             tmp_path / ".diagnostics.csv.99.ab12cd34.tmp"]
    for path in stale:
        path.write_bytes(b"half a fr")
    OutputWriter(tmp_path, SCENE, resume_time=0.2).close()
    assert not any(path.exists() for path in stale)
    assert read_run(tmp_path).times.tolist() == TIMES


# --------------------------------------------------------------------------- resume, errors
def test_resume_truncates_every_file_and_continues(tmp_path):
    write_run(tmp_path, times=[0.0, 0.05, 0.1, 0.15, 0.2])
    out = OutputWriter(tmp_path, SCENE, resume_time=0.1 - 1e-12)    # within the 1e-9 tolerance
    assert not out.write(make_frame(0.1))                           # the checkpoint frame again
    with out:
        for t in (0.15, 0.2, 0.25):
            assert out.write(make_frame(t))
    entries = read_pvd(tmp_path / "centerline.pvd")
    assert [t for t, _ in entries] == [0.0, 0.05, 0.1, 0.15, 0.2, 0.25]
    assert [f for _, f in entries][-1] == "centerline/centerline_000005.vtp"
    assert len(list((tmp_path / "tube").glob("*.vtp"))) == 6
    with h5py.File(tmp_path / "state.h5", "r") as h5:
        assert np.array_equal(h5["time"][:], [0.0, 0.05, 0.1, 0.15, 0.2, 0.25])
        assert np.array_equal(h5["X"][5, 0], circle(0.25)["X"])
    run = read_run(tmp_path)
    assert np.array_equal(run.times, [0.0, 0.05, 0.1, 0.15, 0.2, 0.25])
    assert run.load_frame(4).field_data["TimeValue"][0] == 0.2


def test_resume_drops_the_later_frames_files(tmp_path):
    write_run(tmp_path)
    OutputWriter(tmp_path, SCENE, resume_time=0.05).close()
    assert len(read_pvd(tmp_path / "tube.pvd")) == 2
    assert sorted(p.name for p in (tmp_path / "centerline").iterdir()) == [
        "centerline_000000.vtp", "centerline_000001.vtp"]
    with h5py.File(tmp_path / "state.h5", "r") as h5:
        assert h5["kappa2"].shape[0] == 2
    assert read_diagnostics_csv(tmp_path / "diagnostics.csv")["time"].tolist() == [0.0, 0.05]


def test_a_new_run_replaces_the_old_frames(tmp_path):
    write_run(tmp_path)
    write_run(tmp_path, times=[0.0, 0.01])
    assert len(list((tmp_path / "centerline").glob("*.vtp"))) == 2
    assert read_run(tmp_path).times.tolist() == [0.0, 0.01]


def test_unwritable_output_folder_is_a_scene_error(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(SceneError) as err:
        OutputWriter(blocker / "out", SCENE)
    assert err.value.key == "--out" and err.value.value == str(blocker / "out")
    with pytest.raises(SceneError) as err:
        OutputWriter(tmp_path / "x", SCENE, formats=("pvd", "xdmf"))
    assert err.value.key == "output.formats"


# --------------------------------------------------------------------------- reader
def test_read_run_gives_times_diagnostics_scene_and_frames(tmp_path):
    frames = write_run(tmp_path)
    run = read_run(tmp_path)
    assert run.scene_text == SCENE and run.n_frames == len(TIMES)
    assert np.array_equal(run.times, TIMES)
    assert list(run.diagnostics) == ["time", "length_0", "length_1", "energy", "writhe"]
    assert run.frame_index(0.11) == 2
    assert np.array_equal(run.load_frame(-1).points[:N], frames[-1].filaments[0]["X"])
    assert run.load_frame(1, tube=True).n_points > 2 * N * 8
    assert run.state_path == tmp_path / "state.h5"
    with pytest.raises(IndexError):
        run.load_frame(len(TIMES))


def test_read_run_rejects_other_folders(tmp_path):
    with pytest.raises(SceneError, match="not a filvtk output folder"):
        read_run(tmp_path)
    with pytest.raises(SceneError, match="no such output folder"):
        read_run(tmp_path / "missing")
    write_run(tmp_path / "h5only", formats=("h5",))
    with pytest.raises(SceneError, match="no centerline series"):
        read_run(tmp_path / "h5only").load_frame(0)


def test_read_run_keeps_to_the_folder_and_its_frames(tmp_path):
    """A .pvd entry that points out of the folder (the dashboard would show a file outside
    its --data), csv rows without frame files (an IndexError in the dashboard), times out of
    order: each a SceneError naming the file, or (the rows) cut to the frames there are."""
    write_run(tmp_path / "run")
    run = tmp_path / "run"
    csv = run / "diagnostics.csv"
    text = csv.read_text()
    last = text.strip().splitlines()[-1]
    csv.write_text(text + last + "\n" + last + "\n")          # two rows without frame files
    data = read_run(run)
    assert data.n_frames == len(TIMES) == len(data.centerline_files)
    assert all(len(v) == len(TIMES) for v in data.diagnostics.values())
    lines = text.strip().splitlines()
    csv.write_text("\n".join([lines[0], *reversed(lines[1:])]) + "\n")
    with pytest.raises(SceneError, match="diagnostics.csv: damaged or foreign file: its times "
                                         "are not in order"):
        read_run(run)
    csv.write_text(text)
    outside = tmp_path / "secret.vtp"
    outside.write_bytes((run / "centerline" / "centerline_000000.vtp").read_bytes())
    pvd = run / "centerline.pvd"
    pvd.write_text(pvd.read_text().replace('file="centerline/centerline_000001.vtp"',
                                           'file="../secret.vtp"'))
    with pytest.raises(SceneError, match="centerline.pvd: damaged or foreign file: its frame "
                                         "file ../secret.vtp is outside the folder"):
        read_run(run)
    write_run(tmp_path / "run2")
    good = read_run(tmp_path / "run2")
    for bad in (1.0, "1", None, True):
        with pytest.raises(TypeError, match="frame index"):
            good.load_frame(bad)
    with pytest.raises(ValueError, match="a finite number"):
        good.frame_index(float("nan"))


# --------------------------------------------------------------------------- ParaView 5.11
PVSCRIPT = textwrap.dedent("""
    import inspect, sys
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = inspect.getfullargspec
    from paraview import simple, servermanager
    for name in ("centerline", "tube"):
        src = simple.PVDReader(FileName=sys.argv[1] + "/" + name + ".pvd")
        src.UpdatePipelineInformation()
        times = list(src.TimestepValues)
        src.UpdatePipeline(times[2])
        data = servermanager.Fetch(src)
        block = data.GetBlock(0) if data.IsA("vtkMultiBlockDataSet") else data
        pd = block.GetPointData()
        print(name, times, block.GetNumberOfPoints(),
              block.GetFieldData().GetArray("TimeValue").GetValue(0),
              pd.GetArray("kappa1").GetValue(0), pd.GetNumberOfArrays())
""")


@pytest.mark.integration
def test_paraview_511_reads_the_series(tmp_path):
    from conftest import need

    need("paraview")
    write_run(tmp_path / "run", contact=True)
    script = tmp_path / "read.py"
    script.write_text(PVSCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    result = subprocess.run([shutil.which("pvpython"), str(script), str(tmp_path / "run")],
                            capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 0, result.stderr
    lines = dict(line.split(" ", 1) for line in result.stdout.splitlines()
                 if line.startswith(("centerline", "tube")))
    r = np.sqrt(R0**2 - 2 * TIMES[2])
    for name, n_points in (("centerline", 2 * N), ("tube", None)):
        fields = lines[name].rsplit("]", 1)
        assert [float(x) for x in fields[0].strip("[").split(",")] == TIMES
        npts, time, kappa1, n_arrays = fields[1].split()
        assert n_points is None or int(npts) == n_points
        assert float(time) == TIMES[2] and float(kappa1) == pytest.approx(1 / r)
        assert int(n_arrays) >= len(POINT_ARRAYS) + 2          # + contact_force, filament_id


@pytest.mark.parametrize("value", ["kappa1", "a&b<c>d", 'say "hi"', "it's", "both ' and \"",
                                   "tab\tnew\nline\rreturn", "", "tube/tube_0001.vtp"])
def test_the_vtp_writers_attribute_quoting_is_xml_sax_s(value):
    """The .vtp and .pvd writers quote attribute values as ``xml.sax.saxutils.quoteattr``
    does (without importing it: it imports urllib and ssl)."""
    from xml.sax.saxutils import quoteattr

    from filvtk.output.vtp import _quoteattr

    assert _quoteattr(value) == quoteattr(value)
