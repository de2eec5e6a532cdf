"""Helpers for the scripts that tests/test_paraview.py runs under pvpython / pvbatch.

Only ParaView's Python (3.11, numpy 1.24, its own VTK) runs these; results go back to pytest
as an ``.npz`` file (arrays) plus a JSON file (scalars and lists).
"""

from __future__ import annotations

import inspect
import json
import sys
from pathlib import Path

import numpy as np

PLUGIN = Path(__file__).resolve().parents[2] / "plugins" / "paraview" / "filvtk_plugin.py"


def paraview_simple():
    """``paraview.simple`` with the filvtk plugin loaded (its functions in the module)."""
    if not hasattr(inspect, "getargspec"):       # in case sitecustomize.py is not on the path
        inspect.getargspec = inspect.getfullargspec
    from paraview import simple

    simple.LoadPlugin(str(PLUGIN), ns=vars(simple))
    return simple


def info(source, name: str) -> list:
    """An information-only property's current value."""
    source.UpdatePropertyInformation()
    return list(source.GetProperty(name))


def _attributes(attrs, prefix: str, out: dict) -> None:
    from vtkmodules.util.numpy_support import vtk_to_numpy

    for i in range(attrs.GetNumberOfArrays()):
        array = attrs.GetAbstractArray(i)
        out[prefix + array.GetName()] = vtk_to_numpy(array).copy()


def polydata_arrays(poly, prefix: str) -> dict:
    """Points, line connectivity, strips count, point and field arrays of a vtkPolyData."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    out = {f"{prefix}n_points": np.array(poly.GetNumberOfPoints()),
           f"{prefix}n_strips": np.array(poly.GetNumberOfStrips())}
    if poly.GetNumberOfPoints():
        out[f"{prefix}points"] = vtk_to_numpy(poly.GetPoints().GetData()).copy()
        lines = poly.GetLines()
        out[f"{prefix}lines_offsets"] = vtk_to_numpy(lines.GetOffsetsArray()).copy()
        out[f"{prefix}lines_ids"] = vtk_to_numpy(lines.GetConnectivityArray()).copy()
    _attributes(poly.GetPointData(), f"{prefix}pd/", out)
    _attributes(poly.GetFieldData(), f"{prefix}fd/", out)
    return out


def table_arrays(table, prefix: str) -> dict:
    from vtkmodules.util.numpy_support import vtk_to_numpy

    out = {f"{prefix}n_rows": np.array(table.GetNumberOfRows())}
    for i in range(table.GetNumberOfColumns()):
        out[prefix + table.GetColumnName(i)] = vtk_to_numpy(table.GetColumn(i)).copy()
    return out


def save(stem: str, arrays: dict, scalars: dict) -> None:
    """Write ``stem.npz`` and ``stem.json`` for the pytest side."""
    np.savez(stem + ".npz", **arrays)
    Path(stem + ".json").write_text(json.dumps(scalars))
    print(f"wrote {stem}.npz/.json", file=sys.stderr)
