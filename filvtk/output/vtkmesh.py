""":class:`~filvtk.output.mesh.PolyMesh` to and from ``vtkPolyData``, with VTK alone.

No pyvista: the ParaView plugin (ParaView's own Python and VTK 9.2, numpy 1.24) builds its
outputs with :func:`filvtk.output.mesh.centerline_mesh` / :func:`~filvtk.output.mesh.tube_mesh`
and this module, so that they are exactly what ``filvtk run`` writes.
"""

from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

from .mesh import Cells, PolyMesh

__all__ = ["polydata_from_mesh", "mesh_from_polydata"]


def _vtk_array(name: str, values: np.ndarray):
    array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    array.SetName(name)
    return array


def _vtk_cells(cells: Cells) -> vtkCellArray:
    out = vtkCellArray()
    out.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(cells.offsets), deep=True),
                numpy_to_vtkIdTypeArray(np.ascontiguousarray(cells.connectivity), deep=True))
    return out


def polydata_from_mesh(mesh: PolyMesh) -> vtkPolyData:
    """A ``vtkPolyData`` holding a copy of ``mesh`` (active scalars and normals kept)."""
    poly = vtkPolyData()
    points = vtkPoints()
    points.SetData(numpy_to_vtk(np.ascontiguousarray(mesh.points, dtype=np.float64), deep=True))
    poly.SetPoints(points)
    if mesh.lines is not None:
        poly.SetLines(_vtk_cells(mesh.lines))
    if mesh.strips is not None:
        poly.SetStrips(_vtk_cells(mesh.strips))
    point_data = poly.GetPointData()
    for name, values in mesh.point_data.items():
        point_data.AddArray(_vtk_array(name, values))
    if mesh.scalars:
        point_data.SetActiveScalars(mesh.scalars)
    if mesh.normals:
        point_data.SetActiveNormals(mesh.normals)
    for name, values in mesh.field_data.items():
        poly.GetFieldData().AddArray(_vtk_array(name, values))
    return poly


def _cells_of(cells: vtkCellArray) -> Cells | None:
    if not cells.GetNumberOfCells():
        return None
    return Cells(vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64),
                 vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64))


def mesh_from_polydata(poly: vtkPolyData) -> PolyMesh:
    """The points, lines, strips, point and field arrays of a PolyData (views where possible).

    Raises
    ------
    ValueError
        when ``poly`` has vertex or polygon cells (not part of the output format).
    """
    if poly.GetNumberOfVerts() or poly.GetNumberOfPolys():
        raise ValueError("only poly-line and triangle-strip cells can be written")
    n = poly.GetNumberOfPoints()
    points = vtk_to_numpy(poly.GetPoints().GetData()) if n else np.zeros((0, 3))
    pd, fd = poly.GetPointData(), poly.GetFieldData()
    scalars, normals = pd.GetScalars(), pd.GetNormals()
    return PolyMesh(
        points, _cells_of(poly.GetLines()), _cells_of(poly.GetStrips()),
        {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())
         if pd.GetArray(i) is not None},
        {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)) for i in range(fd.GetNumberOfArrays())
         if fd.GetArray(i) is not None},
        scalars.GetName() if scalars is not None else None,
        normals.GetName() if normals is not None else None)
