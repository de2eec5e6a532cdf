"""Centerline and tube meshes of a frame as plain numpy arrays (VTK and pyvista imported lazily).

:class:`PolyMesh` is what one ``.vtp`` file holds: points, poly-line and triangle-strip
connectivity, point arrays and field data.  :func:`centerline_mesh` and :func:`tube_mesh` build
the two meshes of interface section 3 with a few vectorized numpy calls per filament; their
topology (connectivity, which node each tube point copies) depends only on the filaments' sizes,
closedness and the number of sides, and is cached.  They read a frame by its attributes
(``time``, ``filaments``, ``closed``, ``diagnostics``) and import nothing of filvtk but, where
numba is installed, the compiled rings of :mod:`filvtk._mesh_loops` (loaded by the first tube,
skipped when this module is loaded on its own): the mesh is
part of the core, below :mod:`filvtk.frame` (whose :meth:`~filvtk.frame.Frame.to_pyvista` uses
it) and below :mod:`filvtk.output` (whose :mod:`~filvtk.output.vtp` writes a mesh to disk).

:meth:`PolyMesh.to_vtk` and :meth:`PolyMesh.from_vtk` convert to and from ``vtkPolyData`` with
VTK alone (ParaView's own Python, VTK 9.2 and numpy 1.24, has no pyvista: the ParaView plugin
builds its outputs this way, so that they are exactly what ``filvtk run`` writes);
:meth:`PolyMesh.to_pyvista` wraps the former as ``pyvista.PolyData``.  Importing this module
imports numpy only; VTK and pyvista are imported by those methods.

The tube is built like ``vtkTubeFilter`` builds it, with the parallel-transported normals of
:func:`transport_normals`: a ring of ``sides`` points in the plane normal to the
central-difference tangent around every node (a closed filament repeats its first ring at the
end, so the surface closes up without a crack), one triangle strip per side, and for an open
filament two end caps (triangle strips over copies of the end rings, normals -t and +t).
Strips are wound so that their faces point outwards; ``TubeNormals`` (float32) are the
outward unit normals, the other point arrays copy the node's values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = ["Cells", "PolyMesh", "centerline_mesh", "tube_mesh", "transport_normals",
           "point_arrays", "field_arrays"]


@dataclass(frozen=True)
class Cells:
    """Cells in VTK's layout: cell ``i`` is ``connectivity[offsets[i]:offsets[i + 1]]``."""

    connectivity: np.ndarray        # (K,) int64 point ids
    offsets: np.ndarray             # (n_cells + 1,) int64, offsets[0] == 0

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def to_vtk(self):
        """A ``vtkCellArray`` holding a copy of these cells."""
        from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray
        from vtkmodules.vtkCommonDataModel import vtkCellArray

        out = vtkCellArray()
        out.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(self.offsets), deep=True),
                    numpy_to_vtkIdTypeArray(np.ascontiguousarray(self.connectivity), deep=True))
        return out

    @classmethod
    def from_vtk(cls, cells) -> Cells | None:
        """The cells of a ``vtkCellArray`` (int64 copies); None when it has none."""
        from vtkmodules.util.numpy_support import vtk_to_numpy

        if not cells.GetNumberOfCells():
            return None
        return cls(vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64),
                   vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64))


@dataclass
class PolyMesh:
    """The content of one PolyData file.

    Attributes
    ----------
    points : (M, 3) float64
    lines, strips : poly-line and triangle-strip cells (None: none)
    point_data : name -> (M,) or (M, k) array
    field_data : name -> 1-D float64 array
    scalars, normals : names of the active scalars / normals among ``point_data`` (or None)
    """

    points: np.ndarray
    lines: Cells | None = None
    strips: Cells | None = None
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    field_data: dict[str, np.ndarray] = field(default_factory=dict)
    scalars: str | None = None
    normals: str | None = None

    def to_vtk(self):
        """A ``vtkPolyData`` holding a copy of this mesh (active scalars and normals kept)."""
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkPolyData

        def vtk_array(name: str, values: np.ndarray):
            array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
            array.SetName(name)
            return array

        poly = vtkPolyData()
        points = vtkPoints()
        points.SetData(numpy_to_vtk(np.ascontiguousarray(self.points, dtype=np.float64),
                                    deep=True))
        poly.SetPoints(points)
        if self.lines is not None:
            poly.SetLines(self.lines.to_vtk())
        if self.strips is not None:
            poly.SetStrips(self.strips.to_vtk())
        point_data = poly.GetPointData()
        for name, values in self.point_data.items():
            point_data.AddArray(vtk_array(name, values))
        if self.scalars:
            point_data.SetActiveScalars(self.scalars)
        if self.normals:
            point_data.SetActiveNormals(self.normals)
        for name, values in self.field_data.items():
            poly.GetFieldData().AddArray(vtk_array(name, values))
        return poly

    def to_pyvista(self):
        """This mesh as ``pyvista.PolyData`` (a copy, :meth:`to_vtk` wrapped)."""
        import pyvista as pv

        return pv.wrap(self.to_vtk())

    @classmethod
    def from_vtk(cls, poly) -> PolyMesh:
        """The points, lines, strips, point and field arrays of a ``vtkPolyData`` (or
        ``pyvista.PolyData``), as views where possible.

        Raises
        ------
        ValueError
            when ``poly`` has vertex or polygon cells (not part of the output format).
        """
        from vtkmodules.util.numpy_support import vtk_to_numpy

        if poly.GetNumberOfVerts() or poly.GetNumberOfPolys():
            raise ValueError("only poly-line and triangle-strip cells can be written")
        n = poly.GetNumberOfPoints()
        points = vtk_to_numpy(poly.GetPoints().GetData()) if n else np.zeros((0, 3))
        pd, fd = poly.GetPointData(), poly.GetFieldData()
        scalars, normals = pd.GetScalars(), pd.GetNormals()
        return cls(
            points, Cells.from_vtk(poly.GetLines()), Cells.from_vtk(poly.GetStrips()),
            {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i))
             for i in range(pd.GetNumberOfArrays()) if pd.GetArray(i) is not None},
            {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i))
             for i in range(fd.GetNumberOfArrays()) if fd.GetArray(i) is not None},
            scalars.GetName() if scalars is not None else None,
            normals.GetName() if normals is not None else None)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False         # cached topology is shared between frames
    return a


def _cells(pieces: list[np.ndarray], sizes: list[int]) -> Cells:
    return Cells(_frozen(np.concatenate(pieces).astype(np.int64)),
                 _frozen(np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)))


# --------------------------------------------------------------------------- centerline
def point_arrays(frame) -> dict[str, np.ndarray]:
    """Every point array of the frame (all keys but ``X``), concatenated over filaments.

    Float arrays become float64; an array that some filaments lack is NaN on those.

    Raises
    ------
    ValueError
        when an array's first axis is not the filament's number of nodes.
    """
    names: list[str] = []
    for fil in frame.filaments:
        names += [k for k in fil if k != "X" and k not in names]
    arrays = {}
    for name in names:
        shape = next(np.shape(f[name])[1:] for f in frame.filaments if name in f)
        parts = []
        for i, fil in enumerate(frame.filaments):
            n = len(fil["X"])
            a = np.asarray(fil[name]) if name in fil else np.full((n,) + shape, np.nan)
            if a.shape[:1] != (n,):
                raise ValueError(f"filament {i}: point array {name!r} has shape {a.shape}, "
                                 f"expected ({n}, ...)")
            parts.append(a)
        a = np.concatenate(parts) if len(parts) > 1 else parts[0]
        arrays[name] = a.astype(np.float64, copy=False) if a.dtype.kind == "f" else a
    return arrays


def field_arrays(frame) -> dict[str, np.ndarray]:
    """``TimeValue`` and every diagnostic as 1-D float64 arrays (lists: one value per filament)."""
    fields = {"TimeValue": np.array([float(frame.time)])}
    for name, value in frame.diagnostics.items():
        fields[name] = np.atleast_1d(np.asarray(value, dtype=np.float64))
    return fields


@lru_cache(maxsize=32)
def _centerline_topology(sizes: tuple[int, ...], closed: tuple[bool, ...]):
    """(poly-line cells, filament_id) of filaments with these sizes and closedness."""
    starts = np.concatenate([[0], np.cumsum(sizes)])
    ids = [np.arange(starts[i], starts[i] + n + closed[i]) for i, n in enumerate(sizes)]
    for i, c in enumerate(closed):
        if c:
            ids[i][-1] = starts[i]                   # a closed cell repeats its first point id
    fid = np.repeat(np.arange(len(sizes), dtype=np.int32), sizes)
    return _cells(ids, [len(i) for i in ids]), _frozen(fid)


def centerline_mesh(frame) -> PolyMesh:
    """All filaments' nodes, one poly-line cell per filament (interface section 3).

    Parameters
    ----------
    frame : a :class:`filvtk.frame.Frame` (or anything with its ``time``, ``filaments``,
        ``closed`` and ``diagnostics``)

    Returns
    -------
    PolyMesh
        points: the nodes of filament 0, then 1, ...; lines: one per filament, a closed one
        repeating its first point id at the end (no duplicated point); point data: every array
        of the frame (float64) and ``filament_id`` (int32); field data: ``TimeValue`` and the
        diagnostics; active scalars ``curvature`` when present.
    """
    sizes = tuple(len(fil["X"]) for fil in frame.filaments)
    lines, fid = _centerline_topology(sizes, tuple(bool(c) for c in frame.closed))
    xs = [np.asarray(fil["X"], dtype=np.float64) for fil in frame.filaments]
    data = point_arrays(frame)
    data["filament_id"] = fid
    return PolyMesh(np.concatenate(xs) if len(xs) > 1 else xs[0], lines=lines, point_data=data,
                    field_data=field_arrays(frame),
                    scalars="curvature" if "curvature" in data else None)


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


def _transport_frame(X: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """(unit tangents, transported unit normals) at the nodes; see :func:`transport_normals`."""
    if closed:                          # (slices and concatenate: np.roll costs 5 times more)
        ext = np.concatenate((X[-1:], X, X[:1]))
        t = _unit(ext[2:] - ext[:-2])
        t1 = np.concatenate((t[1:], t[:1]))
    else:
        t = _unit(np.gradient(X, axis=0))
        t1 = t[1:]
    axis = np.eye(3)[np.argmin(np.abs(t).max(axis=0))]     # the axis least aligned with t
    u = _unit(_cross(np.broadcast_to(axis, t.shape), t))
    v = _cross(t, u)
    m = len(t1)
    u1, v1 = ((np.concatenate((a[1:], a[:1])) for a in (u, v)) if closed
              else (u[1:], v[1:]))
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
    return t, np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v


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
    return _transport_frame(np.asarray(X, dtype=np.float64), closed)[1]


def _cap(sides: int, outward: bool) -> np.ndarray:
    """Ring indices of a triangle strip covering the ring polygon: 0, 1, s-1, 2, s-2, ...
    faces along +t (the ring runs counterclockwise about t); mirrored it faces -t."""
    j = np.arange(1, sides)
    zigzag = np.concatenate([[0], np.where(j % 2 == 1, (j + 1) // 2, sides - (j + 1) // 2)])
    return zigzag if outward else (sides - zigzag) % sides


def _rows(n: int, closed: bool) -> np.ndarray:
    """The node of each ring of a filament's tube: 0..n-1, then 0 (closed) or the caps 0, n-1."""
    return np.concatenate([np.arange(n), [0] if closed else [0, n - 1]])


@lru_cache(maxsize=32)
def _tube_topology(sizes: tuple[int, ...], closed: tuple[bool, ...], sides: int):
    """(triangle strips, node index of every tube point) of the tubes of these filaments."""
    k = np.arange(sides)
    ring_pts = np.stack([k, (k + 1) % sides], axis=-1)                   # (sides, 2)
    strips, lengths, nodes = [], [], []
    point0 = node0 = 0
    for n, c in zip(sizes, closed, strict=True):
        body = n + 1 if c else n                                           # rings on the body
        ring0 = point0 + sides * np.arange(body)
        # strip k: ring i's points k, k+1 for i = 0, 1, ...: faces outwards (see _cap)
        along = ring0[None, :, None] + ring_pts[:, None, :]                # (sides, body, 2)
        strips += list(along.reshape(sides, 2 * body))
        lengths += [2 * body] * sides
        if not c:
            strips += [point0 + sides * n + _cap(sides, False),
                       point0 + sides * (n + 1) + _cap(sides, True)]
            lengths += [sides, sides]
        nodes.append(node0 + np.repeat(_rows(n, c), sides))
        point0 += sides * len(_rows(n, c))
        node0 += n
    return _cells(strips, lengths), _frozen(np.concatenate(nodes))


def _tube_kernel():
    """The compiled rings (:mod:`filvtk._mesh_loops`), or None: numba missing, not wanted, or
    this module used without the rest of filvtk (ParaView's Python loads it on its own)."""
    try:
        from ._mesh_loops import TUBE
    except ImportError:
        return None
    return TUBE.get()


def tube_mesh(center: PolyMesh, frame, radius: float = 0.07, sides: int = 16) -> PolyMesh:
    """Tube surfaces around the filaments of a centerline, its point arrays copied to the rings.

    Parameters
    ----------
    center : the centerline from :func:`centerline_mesh` (points in filament order)
    frame : the frame it was made from (sizes and closedness of the filaments)
    radius : tube radius, in the units of X
    sides : number of sides of each tube (points per ring), >= 3

    Returns
    -------
    PolyMesh
        ``sides`` triangle strips per filament (plus two caps for an open one); point data: the
        centerline's arrays at every tube point and the outward ``TubeNormals`` (float32, the
        active normals); the centerline's field data and active scalars.
    """
    sizes = tuple(len(fil["X"]) for fil in frame.filaments)
    closed = tuple(bool(c) for c in frame.closed)
    strips, node = _tube_topology(sizes, closed, int(sides))
    angle = 2 * np.pi * np.arange(sides) / sides
    weights = np.stack([np.cos(angle), np.sin(angle), np.ones(sides)], axis=1)    # (sides, 3)
    points, normals = [], []
    start = 0
    kernel = _tube_kernel()
    for n, c in zip(sizes, closed, strict=True):
        X = center.points[start:start + n]
        if kernel is not None:                       # the same rings in one compiled loop
            rings = sides * len(_rows(n, c))
            points.append(np.empty((rings, 3)))
            normals.append(np.empty((rings, 3), dtype=np.float32))
            kernel(np.ascontiguousarray(X, dtype=np.float64), c, float(radius),
                   weights[:, 0], weights[:, 1], points[-1], normals[-1])
            start += n
            continue
        t, nrm = _transport_frame(X, c)
        basis = np.stack([nrm, _cross(t, nrm), X], axis=1)[_rows(n, c)]    # (rings, 3, 3)
        # ring point k of node i: X_i + radius (cos a_k n_i + sin a_k b_i), by one matmul each
        points.append(((weights * [radius, radius, 1.0]) @ basis).reshape(-1, 3))
        ring = weights[:, :2] @ basis[:, :2]
        if not c:                                           # caps: normals along -t, +t
            ring[n] = -t[0]
            ring[n + 1] = t[-1]
        normals.append(ring.reshape(-1, 3))
        start += n
    data = {name: np.take(a, node, axis=0) for name, a in center.point_data.items()}
    data["TubeNormals"] = np.concatenate(normals).astype(np.float32, copy=False)
    return PolyMesh(np.concatenate(points), strips=strips, point_data=data,
                    field_data=center.field_data, scalars=center.scalars,
                    normals="TubeNormals")
