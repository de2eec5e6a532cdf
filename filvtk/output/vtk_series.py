"""Centerline and tube ``.vtp`` files and their ``.pvd`` time collections (INTERFACE section 3).

The centerline holds the solver's nodes of all filaments, one ``VTK_POLY_LINE`` cell per filament
(a closed filament's cell repeats its first point id at the end; no point is duplicated), every
point array of the frame as float64, ``filament_id`` (int32) and, as field data, ``TimeValue``
and every diagnostic (``length`` one value per filament).

Files are VTK XML PolyData with raw appended data compressed by LZ4: the fastest variant to write
that ParaView 5.11 reads (measured, N = 256, 16 sides: centerline 0.6 ms, tube 1.3 ms, against
1.7 ms and 13 ms with zlib; base64 encoding costs a third more; uncompressed raw is as fast
but 3 to 5 times bigger).  Every file and every
``.pvd`` is written atomically (temporary name in the same folder, fsync, rename).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
from vtkmodules.vtkFiltersCore import vtkAppendPolyData, vtkTubeFilter
from vtkmodules.vtkIOCore import vtkLZ4DataCompressor
from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

from ..frame import Frame
from .atomic import atomic_path, atomic_write_text

__all__ = [
    "centerline_polydata", "tube_polydata", "transport_normals", "write_vtp", "read_pvd",
    "PVDWriter", "VTPSeries",
]

#: tolerance on simulated times when frames are matched or truncated
TIME_TOL = 1e-9


# --------------------------------------------------------------------------- centerline
def _point_arrays(frame: Frame) -> dict[str, np.ndarray]:
    """Every point array of the frame, concatenated over filaments (float arrays as float64)."""
    names: list[str] = []
    for fil in frame.filaments:
        names += [k for k in fil if k != "X" and k not in names]
    arrays = {}
    for name in names:
        parts = []
        for i, fil in enumerate(frame.filaments):
            n = len(fil["X"])
            if name in fil:
                a = np.asarray(fil[name])
                if a.shape[:1] != (n,):
                    raise ValueError(f"filament {i}: point array {name!r} has shape {a.shape}, "
                                     f"expected ({n}, ...)")
            else:                       # absent on this filament only: not-a-number there
                shape = next(f[name].shape[1:] for f in frame.filaments if name in f)
                a = np.full((n,) + shape, np.nan)
            parts.append(a)
        a = np.concatenate(parts)
        arrays[name] = a.astype(np.float64) if a.dtype.kind == "f" else a
    return arrays


def _cell_array(sizes: list[int], closed: tuple[bool, ...], which: list[int]) -> np.ndarray:
    """Legacy ``[n, id0, id1, ...]`` polyline connectivity of the filaments ``which``."""
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    cells = []
    for i in which:
        ids = np.arange(offsets[i], offsets[i + 1])
        if closed[i]:
            ids = np.append(ids, offsets[i])
        cells.append(np.concatenate([[len(ids)], ids]))
    return np.concatenate(cells).astype(np.int64)


def _field_arrays(frame: Frame) -> dict[str, np.ndarray]:
    """``TimeValue`` and every diagnostic as 1-D float64 arrays (lists: one value per filament)."""
    fields = {"TimeValue": np.array([float(frame.time)])}
    for name, value in frame.diagnostics.items():
        fields[name] = np.atleast_1d(np.asarray(value, dtype=np.float64))
    return fields


def centerline_polydata(frame: Frame) -> pv.PolyData:
    """All filaments' nodes as one ``PolyData``, one ``VTK_POLY_LINE`` cell per filament.

    Parameters
    ----------
    frame : the output frame

    Returns
    -------
    pyvista.PolyData
        points: the nodes of filament 0, then 1, ...; lines: one polyline per filament, a closed
        one repeating its first point id at the end; point data: every array of the frame
        (float64) and ``filament_id`` (int32); field data: ``TimeValue`` and the diagnostics.
    """
    sizes = [len(fil["X"]) for fil in frame.filaments]
    points = np.concatenate([np.asarray(fil["X"], dtype=np.float64) for fil in frame.filaments])
    poly = pv.PolyData(points, lines=_cell_array(sizes, frame.closed, list(range(len(sizes)))))
    for name, array in _point_arrays(frame).items():
        poly.point_data[name] = array
    poly.point_data["filament_id"] = np.repeat(np.arange(len(sizes), dtype=np.int32), sizes)
    for name, array in _field_arrays(frame).items():
        poly.field_data[name] = array
    return poly


# --------------------------------------------------------------------------- tube
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(np.einsum("ij,ij->i", v, v))[:, None]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (M, 3) arrays (np.cross costs 4 times as much at M = 256)."""
    a1, a2, a3 = a.T
    b1, b2, b3 = b.T
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def transport_normals(X: np.ndarray, closed: bool) -> np.ndarray:
    """Unit normals along a polyline that rotate as little as possible (parallel transport).

    A closed curve's transported normal comes back rotated by the holonomy angle; that angle is
    spread evenly along the loop so the normals close up.  VTK's sliding normals put the whole
    jump into the first segment, which twists the tube there.

    Parameters
    ----------
    X : (N, 3) nodes
    closed : whether node N-1 connects back to node 0

    Returns
    -------
    (N, 3) unit normals, each orthogonal to the central-difference tangent at its node
    """
    if closed:
        ext = np.concatenate([X[-1:], X, X[:1]])
        t = _unit(ext[2:] - ext[:-2])
        t1 = np.concatenate([t[1:], t[:1]])
    else:
        t = _unit(np.gradient(X, axis=0))
        t1 = t[1:]
    axis = np.eye(3)[np.argmin(np.abs(t).max(axis=0))]     # the axis least aligned with t
    u = _unit(_cross(np.broadcast_to(axis, t.shape), t))
    v = _cross(t, u)
    m = len(t1)
    u1, v1 = (np.concatenate([a[1:], a[:1]]) for a in (u, v)) if closed else (u[1:], v[1:])
    t0, u0 = t[:m], u[:m]
    # rotate u_i by the smallest rotation taking t_i to t_(i+1) (Rodrigues, axis t_i x t_(i+1))
    k = _cross(t0, t1)
    c = _dot(t0, t1)[:, None]
    moved = u0 * c + _cross(k, u0) + k * (_dot(k, u0)[:, None] / (1.0 + c))
    delta = np.arctan2(_dot(moved, v1), _dot(moved, u1))
    theta = np.concatenate([[0.0], np.cumsum(delta[: len(X) - 1])])
    if closed:
        holonomy = np.angle(np.exp(1j * np.sum(delta)))   # wrapped to (-pi, pi]
        theta -= holonomy * np.arange(len(X)) / len(X)
    return np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v


def _tube_of(poly: vtkPolyData, radius: float, sides: int, capping: bool) -> vtkPolyData:
    tube = vtkTubeFilter()
    tube.SetInputData(poly)
    tube.SetRadius(radius)
    tube.SetNumberOfSides(sides)
    tube.SetCapping(capping)
    tube.Update()
    return tube.GetOutput()


def _with_lines(poly: vtkPolyData, lines: np.ndarray) -> vtkPolyData:
    """A shallow copy of ``poly`` with other (legacy-format) line connectivity."""
    part = vtkPolyData()
    part.ShallowCopy(poly)
    cells = vtkCellArray()
    cells.ImportLegacyFormat(numpy_to_vtkIdTypeArray(lines, deep=True))
    part.SetLines(cells)
    return part


def tube_polydata(poly: pv.PolyData, frame: Frame, radius: float = 0.07,
                  sides: int = 16) -> pv.PolyData:
    """Tube surfaces around the filaments of a centerline, with its point arrays interpolated.

    Parameters
    ----------
    poly : the centerline from :func:`centerline_polydata`
    frame : the frame it was made from (which filaments are closed)
    radius : tube radius, in the units of X
    sides : number of sides of each tube

    Returns
    -------
    pyvista.PolyData
        triangle strips (vtkTubeFilter) capped at the ends of open filaments, the centerline's
        point arrays on every tube point, ``TubeNormals``, and the centerline's field data.
    """
    sizes = [len(fil["X"]) for fil in frame.filaments]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    points = np.asarray(poly.points)
    normals = np.concatenate([transport_normals(points[offsets[i]:offsets[i + 1]], closed)
                              for i, closed in enumerate(frame.closed)])
    work = vtkPolyData()
    work.ShallowCopy(poly)
    work.GetPointData().SetNormals(numpy_to_vtk(normals, deep=True))
    parts = []
    for closed in (True, False):
        which = [i for i, c in enumerate(frame.closed) if c == closed]
        if len(which) == len(sizes):
            parts.append(_tube_of(work, radius, sides, capping=not closed))
        elif which:
            part = _with_lines(work, _cell_array(sizes, frame.closed, which))
            parts.append(_tube_of(part, radius, sides, capping=not closed))
    if len(parts) == 1:
        tube = pv.wrap(parts[0])
    else:
        append = vtkAppendPolyData()
        for part in parts:
            append.AddInputData(part)
        append.Update()
        tube = pv.wrap(append.GetOutput())
    tube.GetFieldData().ShallowCopy(poly.GetFieldData())
    return tube


# --------------------------------------------------------------------------- files
def write_vtp(poly: pv.PolyData, path: str | os.PathLike) -> None:
    """Write ``poly`` to ``path`` as VTK XML (raw appended, LZ4), atomically.

    Raises
    ------
    OSError
        when VTK reports a write error (disk full, folder gone); ``path`` is then unchanged.
    """
    writer = vtkXMLPolyDataWriter()
    writer.SetInputData(poly)
    writer.SetDataModeToAppended()
    writer.SetEncodeAppendedData(False)
    writer.SetCompressor(vtkLZ4DataCompressor())
    with atomic_path(path) as tmp:
        writer.SetFileName(str(tmp))
        if writer.Write() != 1 or writer.GetErrorCode() != 0:
            raise OSError(f"VTK could not write {path} (error code {writer.GetErrorCode()})")


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """The ``(timestep, file)`` entries of a ``.pvd`` collection, in file order.

    ``file`` is as written (relative to the ``.pvd``'s folder).
    """
    root = ET.parse(path).getroot()
    return [(float(ds.get("timestep", "0")), ds.get("file", ""))
            for ds in root.iter("DataSet")]


class PVDWriter:
    """A ``.pvd`` time collection, rewritten atomically each time an entry is appended.

    Parameters
    ----------
    path : the ``.pvd`` file
    entries : ``(time, file)`` entries to start from (e.g. those kept on resume); ``file``
        relative to the ``.pvd``'s folder
    """

    def __init__(self, path: str | os.PathLike, entries: list[tuple[float, str]] = ()):
        self.path = Path(path)
        self.entries: list[tuple[float, str]] = []
        self._lines: list[str] = []
        for time, file in entries:
            self._add(time, file)

    def _add(self, time: float, file: str) -> None:
        self.entries.append((float(time), file))
        self._lines.append(f'    <DataSet timestep="{float(time)!r}" part="0" '
                           f"file={quoteattr(file)}/>\n")

    def append(self, time: float, file: str) -> None:
        """Add the entry ``<DataSet timestep="time" part="0" file="file"/>`` and rewrite."""
        self._add(time, file)
        self.write()

    def write(self) -> None:
        """Rewrite the ``.pvd`` atomically with the current entries."""
        atomic_write_text(self.path, '<?xml version="1.0"?>\n'
                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                          "  <Collection>\n" + "".join(self._lines) + "  </Collection>\n"
                          "</VTKFile>\n")


class VTPSeries:
    """``DIR/name.pvd`` plus ``DIR/name/name_NNNNNN.vtp`` (NNNNNN = frame index).

    An existing series in the folder is taken over: its frames with time <= ``resume_time``
    (+1e-9) are kept (none when ``resume_time`` is None, a fresh run), the ``.pvd`` is rewritten
    with them, the other frames' files are deleted, and numbering continues after the kept ones.

    Parameters
    ----------
    out_dir : the output folder
    name : ``"centerline"`` or ``"tube"``
    resume_time : simulated time to resume from; None starts a new series
    """

    def __init__(self, out_dir: str | os.PathLike, name: str,
                 resume_time: float | None = None):
        self.dir = Path(out_dir)
        self.name = name
        folder = self.dir / name
        folder.mkdir(parents=True, exist_ok=True)
        pvd = self.dir / f"{name}.pvd"
        old = read_pvd(pvd) if pvd.exists() else []
        limit = -np.inf if resume_time is None else resume_time + TIME_TOL
        kept = [e for e in old if e[0] <= limit]
        self.pvd = PVDWriter(pvd, kept)
        self.pvd.write()                # the collection first, then the files it no longer names
        kept_files = {file for _, file in kept}
        for _, file in old:
            path = (self.dir / file).resolve()
            if file not in kept_files and path.parent == folder.resolve():   # only our files
                path.unlink(missing_ok=True)
        self.index = 1 + max((_frame_index(f) for _, f in kept), default=-1)

    def write(self, poly: pv.PolyData, time: float) -> Path:
        """Write the next frame's file and append it to the ``.pvd``; return the file's path."""
        rel = f"{self.name}/{self.name}_{self.index:06d}.vtp"
        write_vtp(poly, self.dir / rel)
        self.pvd.append(time, rel)
        self.index += 1
        return self.dir / rel

    @property
    def entries(self) -> list[tuple[float, str]]:
        """The ``(time, file)`` entries written so far (files relative to the output folder)."""
        return list(self.pvd.entries)


def _frame_index(file: str) -> int:
    match = re.search(r"_(\d+)\.vtp$", file)
    return int(match.group(1)) if match else -1
