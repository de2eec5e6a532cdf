"""Curve files: the polylines of a file that ``shape = "file"`` names (interface section 1).

VTK (``.vtp``, ``.vtk``: polydata or unstructured grids with line or poly-line cells), plain
point lists (``.csv``, ``.xyz``, ``.txt``: ``x y z`` per line, the curve closing from the last
point to the first) and anything else meshio reads with line cells; neither VTK nor meshio is
imported until a file of theirs is read.  Every reader raises ValueError saying what is wrong
(:func:`filvtk.shapes.initial_curve` makes it a one-line SceneError naming the file).
"""

from __future__ import annotations

import io
import re
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np

__all__ = ["CURVE_FORMATS", "POINT_LIST_SUFFIXES", "MAX_CURVE_FILE_BYTES", "read_polylines",
           "read_point_list", "vtk_quiet"]

VTK_LINE, VTK_POLY_LINE = 3, 4
#: suffixes of plain point lists (one point per line)
POINT_LIST_SUFFIXES = (".csv", ".xyz", ".txt")
#: the curve files ``shape = "file"`` reads, one entry per kind (for the key reference)
CURVE_FORMATS = (
    "`.vtp`, `.vtk`: VTK polydata or unstructured grids with line or poly-line cells",
    "`.csv`, `.xyz`, `.txt`: plain point lists, `x y z` per line, separated by spaces, tabs, "
    "commas or semicolons (`#` comments and one header line allowed); the curve closes from "
    "the last point to the first",
    "any other format meshio reads (`.msh`, `.obj`, ...), with line cells",
)
#: largest curve file read (a plain point list: about a million points)
MAX_CURVE_FILE_BYTES = 64 << 20


def _chains(cells: list[np.ndarray]) -> list[np.ndarray]:
    """Join line cells that continue each other (end id = next start id) into polylines."""
    chains: list[list[int]] = []
    for cell in cells:
        ids = [int(i) for i in cell]
        last = chains[-1] if chains else None
        if last is not None and last[-1] == ids[0] and last[0] != last[-1]:
            last.extend(ids[1:])
        elif len(ids) > 1:
            chains.append(ids)
    return [np.asarray(c) for c in chains]


def _split(offsets: np.ndarray, conn: np.ndarray, keep: np.ndarray | None = None) -> list:
    cells = np.split(conn, offsets[1:-1])
    return cells if keep is None else [c for c, k in zip(cells, keep, strict=True) if k]


def _looks_like_vtk(path: Path) -> bool:
    with open(path, "rb") as handle:
        head = handle.read(256)
    if path.suffix.lower() == ".vtk":
        return head.startswith(b"# vtk DataFile")
    return head.lstrip().startswith(b"<?xml") or b"<VTKFile" in head


@contextmanager
def vtk_quiet():
    """VTK's warnings and errors not shown in the block (a damaged file: the caller's one-line
    message, not VTK's log); the display as it was afterwards."""
    from vtkmodules.vtkCommonCore import vtkObject

    shown = vtkObject.GetGlobalWarningDisplay()
    vtkObject.GlobalWarningDisplayOff()
    try:
        yield
    finally:
        vtkObject.SetGlobalWarningDisplay(shown)


def _read_vtk(path: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonDataModel import vtkPolyData, vtkUnstructuredGrid
    from vtkmodules.vtkIOLegacy import vtkGenericDataObjectReader
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    if not _looks_like_vtk(path):
        raise ValueError(f"not a VTK {'legacy' if path.suffix.lower() == '.vtk' else 'XML'} file")
    reader = vtkXMLPolyDataReader() if path.suffix.lower() == ".vtp" else \
        vtkGenericDataObjectReader()
    reader.SetFileName(str(path))
    with vtk_quiet():
        reader.Update()
    data = reader.GetOutputDataObject(0)
    if data is None or not hasattr(data, "GetNumberOfPoints") or not data.GetNumberOfPoints():
        raise ValueError("VTK read no points from it (damaged file?)")
    points = vtk_to_numpy(data.GetPoints().GetData()).astype(float)
    if isinstance(data, vtkPolyData):
        lines = data.GetLines()
        cells = _split(vtk_to_numpy(lines.GetOffsetsArray()),
                       vtk_to_numpy(lines.GetConnectivityArray()))
    elif isinstance(data, vtkUnstructuredGrid):
        try:
            types = vtk_to_numpy(data.GetCellTypes())
        except TypeError:                                     # VTK < 9.6
            types = vtk_to_numpy(data.GetCellTypesArray())
        cells = _split(vtk_to_numpy(data.GetCells().GetOffsetsArray()),
                       vtk_to_numpy(data.GetCells().GetConnectivityArray()),
                       np.isin(types, (VTK_LINE, VTK_POLY_LINE)))
    else:
        raise ValueError(f"a {data.GetClassName()} holds no polylines")
    return points, cells


def _read_meshio(path: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    import meshio

    said = io.StringIO()
    try:              # meshio raises many kinds, some formats print and sys.exit(1) instead
        with redirect_stdout(said), redirect_stderr(said):
            mesh = meshio.read(path)
    except (Exception, SystemExit) as err:
        why = str(err).strip() if not isinstance(err, SystemExit) else said.getvalue()
        raise ValueError(f"not readable by meshio ({' '.join(why.split()) or 'no reason given'})"
                         ) from None
    raw = np.asarray(mesh.points, dtype=float)
    if raw.ndim != 2 or not len(raw) or not 1 <= raw.shape[1] <= 3:
        raise ValueError("the file has no points")
    points = np.zeros((len(raw), 3))
    points[:, :raw.shape[1]] = raw
    cells = [row for block in mesh.cells if block.type == "line" for row in block.data]
    return points, cells


def read_point_list(path: str | Path) -> np.ndarray:
    """The points of a plain point list (``.csv``, ``.xyz``, ``.txt``): ``x y z`` per line,
    separated by spaces, tabs, commas or semicolons; blank lines and ``#`` comments are
    skipped, and a first line that is not numbers (a header such as ``x,y,z``).

    Raises
    ------
    ValueError
        naming the line that is not three numbers (or: not text, no points).
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError("not a text file (a point list is UTF-8 text, x y z per line)") from None
    rows, header_allowed = [], True
    for number, line in enumerate(text.splitlines(), start=1):
        fields = re.split(r"[\s,;]+", line.split("#", 1)[0].strip())
        if fields == [""]:
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise ValueError(f"line {number}: {line.strip()[:40]!r} is not three numbers "
                             "x y z") from None
        if len(values) != 3:
            raise ValueError(f"line {number}: expected 3 numbers x y z, got {len(values)}")
        header_allowed = False
        rows.append(values)
    if not rows:
        raise ValueError("the file holds no points (x y z per line)")
    return np.array(rows)


def read_polylines(path: str | Path) -> list[np.ndarray]:
    """The polylines of a curve file (:data:`CURVE_FORMATS`) as (k, 3) vertex arrays; a point
    list is one closed polyline (ValueError, saying why, if there are none)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError("no such file" if not path.exists() else "not a regular file")
    with open(path, "rb") as handle:          # OSError (permissions, ...) before any reader
        if not handle.read(1):
            raise ValueError("the file is empty")
    if path.stat().st_size > MAX_CURVE_FILE_BYTES:
        raise ValueError(f"larger than {MAX_CURVE_FILE_BYTES >> 20} MB")
    suffix = path.suffix.lower()
    if suffix in POINT_LIST_SUFFIXES:
        return [read_point_list(path)]
    reader = _read_vtk if suffix in (".vtp", ".vtk") else _read_meshio
    points, cells = reader(path)
    chains = _chains(cells)
    if not chains:
        raise ValueError("the file has no polyline (line) cells")
    return [points[c] for c in chains]
