"""What the ParaView plugin outputs, as VTK objects: the filaments and the diagnostics table.

The meshes are filvtk's own (:mod:`filvtk.mesh`: numpy, and VTK alone for
:meth:`~filvtk.mesh.PolyMesh.to_vtk`), so the plugin outputs exactly what ``filvtk run``
writes, without pyvista (which ParaView's Python lacks):

- :func:`filaments_polydata`: the centerline (``centerline_NNNNNN.vtp``), and with ``tube`` its
  tube surface (``tube_NNNNNN.vtp``) in the same dataset, after the centerline's points;
- :func:`diagnostics_table`: one row per frame, for ParaView's Line Chart view.

Imports numpy, vtkmodules (ParaView's or the PyPI wheel's) and filvtk's mesh module.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkPolyData, vtkTable

from filvtk.mesh import Cells, PolyMesh, centerline_mesh, transport_normals, tube_mesh

__all__ = ["filaments_polydata", "centerline_and_tube", "diagnostics_table"]


def centerline_and_tube(center: PolyMesh, tube: PolyMesh, frame) -> PolyMesh:
    """One mesh: the centerline's points and poly lines, then the tube's points and strips.

    Every point array is on both parts; ``TubeNormals`` (the active normals) are, on the
    centerline's points, its transported normals.  Field data and active scalars as on the
    centerline.
    """
    sizes = [len(fil["X"]) for fil in frame.filaments]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    normals = [transport_normals(center.points[starts[i]:starts[i + 1]], closed)
               for i, closed in enumerate(frame.closed)]
    point_data = {name: np.concatenate([center.point_data[name], values])
                  for name, values in tube.point_data.items() if name in center.point_data}
    point_data["TubeNormals"] = np.concatenate(
        [np.concatenate(normals).astype(np.float32), tube.point_data["TubeNormals"]])
    strips = Cells(tube.strips.connectivity + len(center.points), tube.strips.offsets)
    return PolyMesh(np.concatenate([center.points, tube.points]), lines=center.lines,
                    strips=strips, point_data=point_data, field_data=center.field_data,
                    scalars=center.scalars, normals="TubeNormals")


def filaments_polydata(frame, tube: bool = False, radius: float = 0.07,
                       sides: int = 16) -> vtkPolyData:
    """The frame's centerline as ``vtkPolyData`` (interface section 3), with ``tube`` followed
    by the tube surface of that radius and number of sides."""
    center = centerline_mesh(frame)
    if not tube:
        return center.to_vtk()
    return centerline_and_tube(center, tube_mesh(center, frame, radius, sides), frame).to_vtk()


def _column(name: str, values: np.ndarray):
    array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    array.SetName(name)
    return array


def diagnostics_table(frames: Sequence) -> vtkTable:
    """The diagnostics time series: one row per frame.

    Columns ``time``, ``step`` and one per diagnostic (a per-filament list such as ``length``
    becomes one array with a component per filament); a diagnostic a frame lacks is NaN there.
    """
    table = vtkTable()
    if not frames:
        return table
    names: list[str] = []
    for frame in frames:
        names += [k for k in frame.diagnostics if k not in names]
    table.AddColumn(_column("time", np.array([float(f.time) for f in frames])))
    table.AddColumn(_column("step", np.array([int(f.step) for f in frames], dtype=np.int64)))
    for name in names:
        width = max(np.size(f.diagnostics[name]) for f in frames if name in f.diagnostics)
        column = np.full((len(frames), width), np.nan)
        for row, frame in enumerate(frames):
            if name in frame.diagnostics:
                column[row] = np.asarray(frame.diagnostics[name], dtype=np.float64).ravel()
        table.AddColumn(_column(name, column[:, 0] if width == 1 else column))
    return table
