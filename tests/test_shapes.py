"""Initial curves: lengths against closed forms and quadrature, equal arclength, z-periodicity,
polylines and curve files (.vtp written with VTK, legacy .vtk and .vtu written by meshio)."""

from __future__ import annotations

import math

import meshio
import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, quad
from scipy.interpolate import CubicSpline
from scipy.special import ellipe

from filvtk.errors import SceneError
from filvtk.scene import load_scene, scene_from_dict
from filvtk.shapes import initial_curve

THESIS_LENGTH = 20.131447444226183      # quad of |X'(a)| for (sin 2a, cos a, sin a + 2 cos 2a)


def curve(filament: dict, n: int = 128, model: str = "curvature_flow"):
    spec = scene_from_dict({"model": model, "filament": [filament]}).filaments[0]
    return initial_curve(spec, n)


def equal_arclength_oracle(X, dX, n: int, k: int = 1 << 14):
    """n points at equal arclength on the analytic curve X(a) (rows (3, m)), found without
    filvtk: cumulative Simpson on |X'(a)| and a spline inverse of s(a). Also the length."""
    a = np.linspace(0.0, 2 * np.pi, k + 1)
    s = cumulative_simpson(np.linalg.norm(dX(a), axis=0), x=a, initial=0.0)
    a_eq = CubicSpline(s, a)(s[-1] * np.arange(n) / n)
    return X(a_eq).T, s[-1]


def check_against_oracle(c, X, dX, tol: float = 1e-10) -> None:
    ref, length = equal_arclength_oracle(X, dX, len(c.X))
    exact = quad(lambda t: float(np.linalg.norm(dX(np.array([t])))), 0, 2 * np.pi,
                 epsabs=1e-13, epsrel=1e-13, limit=400)[0]
    assert abs(length - exact) < 1e-9 * exact                 # the oracle itself
    assert abs(c.length - exact) < 1e-11 * exact
    assert np.max(np.abs(c.X - ref)) < tol * exact


def uniform_speed(c) -> np.ndarray:
    """|X_{j+1} - X_j| (periodic, with the shift), equal for a helix at equal arclength."""
    return np.linalg.norm(np.diff(np.vstack([c.X, c.X[:1] + c.shift]), axis=0), axis=1)


def trig(*rows):
    """X(a) and X'(a) from rows of (cos-coefficients, sin-coefficients) per harmonic."""
    def X(a):
        return np.array([sum(cc * np.cos(k * a) + ss * np.sin(k * a)
                             for k, (cc, ss) in enumerate(r)) for r in rows])

    def dX(a):
        return np.array([sum(k * (ss * np.cos(k * a) - cc * np.sin(k * a))
                             for k, (cc, ss) in enumerate(r)) for r in rows])

    return X, dX


# --- analytic shapes ---------------------------------------------------------------------------
def test_circle_length_radius_and_center():
    c = curve({"shape": "circle", "radius": 2.5, "center": [1, -2, 3]})
    assert c.closed and np.all(c.shift == 0) and c.X.shape == (128, 3)
    assert c.length == pytest.approx(2 * math.pi * 2.5, rel=1e-13)
    r = np.linalg.norm(c.X[:, :2] - [1, -2], axis=1)
    assert np.allclose(r, 2.5, atol=1e-12) and np.allclose(c.X[:, 2], 3.0)
    assert np.allclose(c.X[0], [3.5, -2, 3])
    assert np.allclose(uniform_speed(c), uniform_speed(c)[0], rtol=1e-12)


def test_ellipse_length_against_elliptic_integral():
    c = curve({"shape": "ellipse", "axes": [3.0, 1.0]})
    assert c.length == pytest.approx(4 * 3.0 * ellipe(1 - (1.0 / 3.0) ** 2), rel=1e-12)
    check_against_oracle(c, *trig([(0, 0), (3, 0)], [(0, 0), (0, 1)], [(0, 0)]))


def test_thesis_curve_length_and_equal_arclength():
    X, dX = trig([(0, 0), (0, 0), (0, 1)], [(0, 0), (1, 0)], [(0, 0), (0, 1), (2, 0)])
    c = curve({"shape": "thesis_curve"}, n=256)
    assert abs(c.length - THESIS_LENGTH) < 1e-10 and np.allclose(c.X[0], [0, 1, 2])
    check_against_oracle(c, X, dX)


def test_trefoil_length_and_scale():
    c = curve({"shape": "trefoil", "scale": 0.5, "center": [1, 0, 0]})
    X, dX = trig([(0, 0), (0, 0.5), (0, 1)], [(0, 0), (0.5, 0), (-1, 0)],
                 [(0, 0), (0, 0), (0, 0), (0, -0.5)])
    check_against_oracle(c, lambda a: X(a) + np.array([[1], [0], [0]]), dX)


def test_fourier_default_is_the_unit_circle_and_coefficients_work():
    assert curve({"shape": "fourier"}).length == pytest.approx(2 * math.pi, rel=1e-13)
    c = curve({"shape": "fourier", "x": [1, 1, 0, 0.2, 0], "y": [0, 0, 1], "z": [0, 0, 0, 0, 0.3]})
    assert np.allclose(c.X[0], [2.2, 0, 0])
    check_against_oracle(c, *trig([(1, 0), (1, 0), (0.2, 0)], [(0, 0), (0, 1)],
                                  [(0, 0), (0, 0), (0, 0.3)]))


def test_periodic_helix_period_length_and_cylinder():
    r, pitch, turns = 0.3, 2.0, 2
    c = curve({"shape": "helix", "periodic": True, "radius": r, "pitch": pitch,
               "turns": turns, "center": [-0.5, 0, 0]}, n=128, model="vortex")
    assert not c.closed and np.allclose(c.shift, [0, 0, pitch * turns])
    assert c.length == pytest.approx(turns * math.hypot(2 * math.pi * r, pitch), rel=1e-13)
    assert np.allclose(np.linalg.norm(c.X[:, :2] - [-0.5, 0], axis=1), r, atol=1e-12)
    # equal arclength on a helix = equal steps in z, continuing across the period
    z = np.append(c.X[:, 2], c.X[0, 2] + pitch * turns)
    assert np.allclose(np.diff(z), pitch * turns / 128, atol=1e-12)
    assert np.allclose(uniform_speed(c), uniform_speed(c)[0], rtol=1e-12)


def test_vortex_pair_helix_of_the_thesis():
    """X = (-0.5 + 0.3 cos a, 0.3 sin a, a): period 2 pi, default pitch."""
    c = curve({"shape": "helix", "periodic": True, "radius": 0.3, "center": [-0.5, 0, 0]},
              model="vortex")
    assert np.allclose(c.shift, [0, 0, 2 * math.pi])
    assert c.length == pytest.approx(2 * math.pi * math.hypot(0.3, 1), rel=1e-13)
    a = 2 * np.pi * np.arange(128) / 128
    assert np.allclose(c.X, np.stack([-0.5 + 0.3 * np.cos(a), 0.3 * np.sin(a), a], 1),
                       atol=1e-12)


def test_closed_helix_lies_on_its_torus():
    c = curve({"shape": "helix", "radius": 0.5, "major_radius": 2.0, "turns": 4}, n=256)
    rho = np.linalg.norm(c.X[:, :2], axis=1)
    assert c.closed and np.allclose((rho - 2.0) ** 2 + c.X[:, 2] ** 2, 0.25, atol=1e-10)

    def X(a):
        ring = 2.0 + 0.5 * np.cos(4 * a)
        return np.array([ring * np.cos(a), ring * np.sin(a), 0.5 * np.sin(4 * a)])

    def dX(a):
        ring, dring = 2.0 + 0.5 * np.cos(4 * a), -2.0 * np.sin(4 * a)
        return np.array([dring * np.cos(a) - ring * np.sin(a),
                         dring * np.sin(a) + ring * np.cos(a), 2.0 * np.cos(4 * a)])

    check_against_oracle(c, X, dX)


def test_perturbation_is_an_out_of_plane_cosine():
    c = curve({"shape": "circle", "perturbation": {"mode": 3, "amplitude": 0.01}})
    angle = np.arctan2(c.X[:, 1], c.X[:, 0])
    assert np.allclose(c.X[:, 2], 0.01 * np.cos(3 * angle), atol=1e-12)
    assert np.allclose(np.linalg.norm(c.X[:, :2], axis=1), 1.0, atol=1e-12)
    check_against_oracle(c, *trig([(0, 0), (1, 0)], [(0, 0), (0, 1)],
                                  [(0, 0), (0, 0), (0, 0), (0.01, 0)]))


def test_vanishing_speed_is_a_scene_error():
    with pytest.raises(SceneError) as info:
        curve({"shape": "fourier", "x": [0, 1, 0], "y": [0], "z": [0]})   # a doubled segment
    assert info.value.key == "filament[0].shape" and "equal arclength" in str(info.value)


# --- polylines and files -----------------------------------------------------------------------
def polygon(k: int = 24, radius: float = 1.0) -> np.ndarray:
    a = 2 * np.pi * np.arange(k) / k
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(k)], axis=1)


def test_points_give_a_smooth_curve_close_to_the_circle_they_sample():
    c = curve({"shape": "points", "points": polygon(24).tolist()}, n=128)
    assert c.closed and np.allclose(c.X[0], [1, 0, 0])
    assert c.length == pytest.approx(2 * math.pi, rel=1e-5)         # spline error ~ h^4
    assert np.allclose(np.linalg.norm(c.X, axis=1), 1.0, atol=2e-5)
    closing = curve({"shape": "points", "points": [*polygon(24).tolist(), [1, 0, 0]]}, n=128)
    assert np.allclose(closing.X, c.X, atol=1e-13)


def write_vtp(path, polylines, closed=True, verts=False) -> None:
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    points, cells, start = vtkPoints(), vtkCellArray(), 0
    points.SetData(numpy_to_vtk(np.ascontiguousarray(np.vstack(polylines))))
    for P in polylines:
        ids = list(range(start, start + len(P))) + ([start] if closed else [])
        for chunk in ([[i] for i in ids] if verts else [ids]):
            cells.InsertNextCell(len(chunk))
            for i in chunk:
                cells.InsertCellPoint(i)
        start += len(P)
    poly = vtkPolyData()
    poly.SetPoints(points)
    poly.SetVerts(cells) if verts else poly.SetLines(cells)
    writer = vtkXMLPolyDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(poly)
    assert writer.Write() == 1


def file_curve(tmp_path, name: str, **keys):
    scene = tmp_path / "scene.toml"
    extra = "".join(f"{k} = {v}\n" for k, v in keys.items())
    scene.write_text(f'[[filament]]\nshape = "file"\npath = "{name}"\n{extra}')
    s = load_scene(scene)
    return initial_curve(s.filaments[0], 64, str(scene))


def test_vtp_polyline_file_loads_like_the_points(tmp_path):
    P = polygon(24) * [2.0, 1.0, 1.0]
    write_vtp(tmp_path / "curve.vtp", [P])                  # closed: repeats its first id
    c = file_curve(tmp_path, "curve.vtp")
    ref = curve({"shape": "points", "points": P.tolist()}, n=64)
    assert np.allclose(c.X, ref.X, atol=1e-13) and c.length == pytest.approx(ref.length)
    assert c.length == pytest.approx(4 * 2.0 * ellipe(1 - 0.25), rel=1e-4)


def test_an_open_polyline_closes_from_its_last_point_to_its_first(tmp_path):
    """As documented (scenes.md, "Curve files"): the same curve as the cell that repeats its
    first id, and as the same points listed in a scene."""
    P = polygon(24) * [2.0, 1.0, 1.0]
    write_vtp(tmp_path / "open.vtp", [P], closed=False)
    write_vtp(tmp_path / "closed.vtp", [P])
    opened, closed = file_curve(tmp_path, "open.vtp"), file_curve(tmp_path, "closed.vtp")
    assert np.array_equal(opened.X, closed.X) and opened.closed


def test_second_polyline_and_out_of_range(tmp_path):
    write_vtp(tmp_path / "two.vtp", [polygon(16), polygon(20, radius=3.0)], closed=False)
    c = file_curve(tmp_path, "two.vtp", polyline=1)
    assert np.allclose(np.linalg.norm(c.X, axis=1), 3.0, atol=1e-3)
    with pytest.raises(SceneError) as info:
        file_curve(tmp_path, "two.vtp", polyline=2)
    assert info.value.key == "filament[0].polyline" and "2 polyline(s)" in str(info.value)


@pytest.mark.parametrize("suffix", [".vtk", ".vtu"])
def test_meshio_line_files_load(tmp_path, suffix):
    """Legacy .vtk (read by VTK) and .vtu (read by meshio) with 2-point line cells."""
    P = polygon(30, radius=1.5)
    segments = np.stack([np.arange(30), (np.arange(30) + 1) % 30], axis=1)
    meshio.write(tmp_path / f"c{suffix}", meshio.Mesh(P, [("line", segments)]))
    c = file_curve(tmp_path, f"c{suffix}")
    assert c.closed and c.length == pytest.approx(2 * math.pi * 1.5, rel=1e-5)
    assert np.allclose(c.X[0], [1.5, 0, 0])


def file_error(tmp_path, name: str) -> SceneError:
    with pytest.raises(SceneError) as info:
        file_curve(tmp_path, name)
    err = info.value
    assert err.key == "filament[0].path" and err.value == str((tmp_path / name).resolve())
    assert err.file == str(tmp_path / "scene.toml") and "\n" not in str(err)
    return err


def test_bad_curve_files_are_scene_errors(tmp_path):
    (tmp_path / "empty.vtp").write_bytes(b"")
    assert "empty" in str(file_error(tmp_path, "empty.vtp"))
    (tmp_path / "junk.vtp").write_text("hello")
    assert "not a VTK XML file" in str(file_error(tmp_path, "junk.vtp"))
    (tmp_path / "junk.off").write_text("hello")
    assert "not readable by meshio" in str(file_error(tmp_path, "junk.off"))
    write_vtp(tmp_path / "verts.vtp", [polygon(8)], verts=True)
    assert "no polyline" in str(file_error(tmp_path, "verts.vtp"))
    write_vtp(tmp_path / "three.vtp", [polygon(3)])
    assert "at least 4 distinct points" in str(file_error(tmp_path, "three.vtp"))
    write_vtp(tmp_path / "repeat.vtp", [np.repeat(polygon(6), 2, axis=0)])
    assert "consecutive repeated points" in str(file_error(tmp_path, "repeat.vtp"))


def test_missing_curve_file(tmp_path):
    write_vtp(tmp_path / "curve.vtp", [polygon(8)])
    scene = tmp_path / "scene.toml"
    scene.write_text('[[filament]]\nshape = "file"\npath = "curve.vtp"\n')
    s = load_scene(scene)
    (tmp_path / "curve.vtp").unlink()                        # gone between load and run
    with pytest.raises(SceneError) as info:
        initial_curve(s.filaments[0], 32, str(scene))
    assert info.value.key == "filament[0].path" and "no such file" in str(info.value)
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    assert "no such curve file" in str(info.value)
