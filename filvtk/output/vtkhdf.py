"""The optional VTKHDF time series (format "vtkhdf"): ``centerline.vtkhdf``, ``tube.vtkhdf``.

One HDF5 file per series holds every frame as one time step of a temporal ``PolyData``
(VTKHDF 2.0: one partition per step, the four cell kinds, point and field data, the
``Steps`` group).  :class:`VTKHDFSeries` appends each frame to it with h5py (resizable,
chunked, gzip level 1 datasets) and flushes the file after it, so the format needs no ``.vtp``
series and no VTK object.  A resumed run cuts the steps after the resume time and appends.

Who reads it, checked with VTK's own ``vtkHDFReader`` step by step (the PyPI wheels): VTK
9.4.2 and 9.7.2 read every step as written (the tests use the venv's VTK); VTK 9.3.1 too,
except field data with several values per step (``length`` of each filament: it returns the
first); VTK 9.2.6 fails with "Unknown data set type: PolyData", as Debian's ParaView 5.11
(VTK 9.2) does: PolyData and time steps came with VTKHDF 2.0, in VTK 9.3.  So ParaView >=
5.12 (VTK 9.3) reads these files, >= 5.13 (VTK 9.4) with multi-filament field data; for older
ParaView use the ``.pvd`` series (format "pvd", the default).

HDF5 is not written atomically: a run killed in the middle of a frame can leave the file
unreadable (the ``.pvd`` series and ``state.h5`` are the robust record).  A killed run (its
writer killed too, as ``timeout -s KILL`` does) leaves its file flagged as open for writing,
which HDF5 then refuses to open at all, to read too ("may use h5clear"): ``--resume`` clears
the flag (:func:`clear_write_flag`) and continues the file.  Measured for 20
frames of the clover (a 256-point centerline, a 4112-point tube of 16 sides; on this shared
2-core machine, the best frame): the tube's file is 3.5 MB against 13.9 MB of ``.vtp`` files
(gzip level 1; uncompressed 14.1 MB), the centerline's 0.65 MB against 0.82 MB; a frame costs
22 ms (centerline) and 45 ms (tube) against about 1 ms for a ``.vtp`` file: about 90 small
HDF5 appends a frame, through h5py's low-level calls (a fifth of the cost of its high-level
ones).  ``filvtk run`` writes them in its background writer, beside the stepping.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..mesh import Cells, PolyMesh

__all__ = ["VTKHDFSeries", "VERSION", "CELL_KINDS", "clear_write_flag"]

VERSION = (2, 0)
#: the cell groups of a VTKHDF PolyData, in the order of ``Steps/CellOffsets``' columns
CELL_KINDS = ("Vertices", "Lines", "Polygons", "Strips")
CHUNK = 1024              # tuples per HDF5 chunk of the bulk arrays (points, point data,
SMALL = 64                # connectivity), and of the per-step ones (a chunk is allocated whole)
TIME_TOL = 1e-9
ROOT = "VTKHDF"
LIBVER = ("v110", "latest")     # compact metadata: HDF5 >= 1.10 reads it (VTK 9.3 has 1.14)


class VTKHDFSeries:
    """``NAME.vtkhdf``: a temporal PolyData file that grows by one step per :meth:`write`.

    Parameters
    ----------
    path : the ``.vtkhdf`` file
    resume_time : keep the steps at or before this time (+1e-9) of an existing file and
        append after them; None starts a new file
    compression : gzip level of the bulk datasets (0: none)
    keep : when resuming, keep exactly the first ``keep`` steps (the checkpoint's frames,
        the last of them at ``resume_time``) instead

    Raises
    ------
    ValueError
        when resuming from a file that does not hold the steps to keep (OSError, KeyError:
        one HDF5 cannot read)
    """

    def __init__(self, path: str | os.PathLike, resume_time: float | None = None,
                 compression: int = 1, keep: int | None = None):
        self.path, self.compression = Path(path), compression
        self._file = self._sets = None
        self._names: dict[str, list[str]] = {}            # arrays of PointData, FieldData
        if resume_time is None:
            self.path.unlink(missing_ok=True)
        elif self.path.exists():
            import h5py

            clear_write_flag(self.path)                   # left by a killed run
            with h5py.File(self.path, "a") as f:
                times = f["VTKHDF/Steps/Values"][()]
                if keep is None:
                    keep = int(np.sum(times <= resume_time + TIME_TOL))
                elif len(times) < keep or (keep and abs(times[keep - 1] - resume_time)
                                           > TIME_TOL * max(1.0, abs(resume_time))):
                    raise ValueError(f"it holds {len(times)} steps, not the checkpoint's "
                                     f"{keep} up to t = {resume_time!r}")
                _truncate(f["VTKHDF"], keep)
        elif keep:                                       # a new one would lack the steps before
            raise ValueError(f"it is missing; the checkpoint needs its first {keep} steps")

    @property
    def n_steps(self) -> int:
        """Steps written (0 before the first write, the file is opened then)."""
        return self._sets.size(f"{ROOT}/Steps/Values") if self._file else 0

    def write(self, mesh: PolyMesh, time: float) -> None:
        """Append ``mesh`` as the step at simulated ``time`` and flush the file."""
        if self._file is None:
            self._open()
        d, k = self._sets, self.n_steps
        cells = {kind: _cells(mesh, kind) for kind in CELL_KINDS}
        d.append(f"{ROOT}/Steps/Values", [float(time)])
        d.append(f"{ROOT}/Steps/PartOffsets", [k])
        d.append(f"{ROOT}/Steps/NumberOfParts", [1])
        d.append(f"{ROOT}/Steps/PointOffsets", [d.size(f"{ROOT}/Points")])
        d.append(f"{ROOT}/Steps/CellOffsets", [[self._cell_totals[c] for c in CELL_KINDS]])
        d.append(f"{ROOT}/Steps/ConnectivityIdOffsets",
                 [[d.size(f"{ROOT}/{c}/Connectivity") for c in CELL_KINDS]])
        d.append(f"{ROOT}/NumberOfPoints", [len(mesh.points)])
        d.append(f"{ROOT}/Points", np.asarray(mesh.points, dtype=np.float64))
        for kind, c in cells.items():
            d.append(f"{ROOT}/{kind}/NumberOfCells", [len(c.offsets) - 1])
            d.append(f"{ROOT}/{kind}/NumberOfConnectivityIds", [len(c.connectivity)])
            d.append(f"{ROOT}/{kind}/Offsets", c.offsets)
            d.append(f"{ROOT}/{kind}/Connectivity", c.connectivity)
            self._cell_totals[kind] += len(c.offsets) - 1
        self._attributes("PointData", mesh.point_data, len(mesh.points), k, mesh)
        self._attributes("FieldData", mesh.field_data, None, k, mesh)
        self._file[f"{ROOT}/Steps"].attrs["NSteps"] = k + 1
        self._file.flush()

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    # --- layout ------------------------------------------------------------------------------
    def _open(self) -> None:
        import h5py

        if self.path.exists():
            self._file = h5py.File(self.path, "a")
            self._sets = _Datasets(self._file, self.compression)
            self._cell_totals = {c: int(np.sum(self._file[f"{ROOT}/{c}/NumberOfCells"][()]))
                                 for c in CELL_KINDS}
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = self._file = h5py.File(self.path, "w", libver=LIBVER)
        d = self._sets = _Datasets(f, self.compression)
        self._cell_totals = dict.fromkeys(CELL_KINDS, 0)
        root = f.create_group(ROOT)
        root.attrs["Version"] = np.array(VERSION, dtype=np.int64)
        root.attrs.create("Type", np.bytes_("PolyData"))
        for group in ("PointData", "CellData", "FieldData"):
            root.create_group(group)
        d.new(f"{ROOT}/NumberOfPoints", np.int64)
        d.new(f"{ROOT}/Points", np.float64, (3,), bulk=True)
        for kind in CELL_KINDS:
            for name in ("NumberOfCells", "NumberOfConnectivityIds", "Offsets"):
                d.new(f"{ROOT}/{kind}/{name}", np.int64)
            d.new(f"{ROOT}/{kind}/Connectivity", np.int64, bulk=True)
        steps = root.require_group("Steps")
        steps.attrs["NSteps"] = 0
        d.new(f"{ROOT}/Steps/Values", np.float64)
        for name in ("PartOffsets", "NumberOfParts", "PointOffsets"):
            d.new(f"{ROOT}/Steps/{name}", np.int64)
        for name in ("CellOffsets", "ConnectivityIdOffsets"):
            d.new(f"{ROOT}/Steps/{name}", np.int64, (len(CELL_KINDS),))
        for group in ("PointDataOffsets", "CellDataOffsets", "FieldDataOffsets",
                      "FieldDataSizes"):
            steps.create_group(group)

    def _attributes(self, kind: str, arrays: dict, n_points: int | None, k: int,
                    mesh: PolyMesh) -> None:
        """Append this step's point (``n_points`` given) or field arrays; an array that
        appears now gets NaN (or 0) for the steps before, one missing now gets them for this
        step."""
        d = self._sets
        group, offsets = f"{ROOT}/{kind}", f"{ROOT}/Steps/{kind}Offsets"
        sizes = f"{ROOT}/Steps/FieldDataSizes" if n_points is None else None
        names = self._names.setdefault(kind, list(self._file[group]))
        for name, values in arrays.items():
            a = np.asarray(values)
            if a.dtype == np.bool_:
                a = a.astype(np.uint8)
            if name not in names:
                names.append(name)
                self._first(kind, name, a, n_points, k, mesh)
            dataset = f"{group}/{name}"
            d.append(f"{offsets}/{name}", [d.size(dataset)])
            if sizes is not None:
                d.append(f"{sizes}/{name}", [[int(np.prod(a.shape[1:], dtype=int)), len(a)]])
            d.append(dataset, a)
        for name in names:
            if name not in arrays:                       # absent from this step
                dataset = f"{group}/{name}"
                count = n_points if n_points is not None else 1
                d.append(f"{offsets}/{name}", [d.size(dataset)])
                if sizes is not None:
                    d.append(f"{sizes}/{name}", [[d.width(dataset), count]])
                d.append(dataset, d.missing(dataset, count))

    def _first(self, kind: str, name: str, a: np.ndarray, n_points: int | None, k: int,
               mesh: PolyMesh) -> None:
        """Make the datasets of an array that appears at step ``k``, filled for the steps
        before."""
        d = self._sets
        dataset, offsets = f"{ROOT}/{kind}/{name}", f"{ROOT}/Steps/{kind}Offsets/{name}"
        d.new(dataset, a.dtype, a.shape[1:], bulk=n_points is not None)
        d.new(offsets, np.int64)
        if n_points is None:
            d.new(f"{ROOT}/Steps/FieldDataSizes/{name}", np.int64, (2,))
        if name in (mesh.scalars, mesh.normals):
            d.get(dataset).attrs.create("Attribute", np.bytes_(
                "Scalars" if name == mesh.scalars else "Normals"))
        if not k:
            return
        if n_points is not None:                          # point data: per step's points
            d.append(offsets, d.get(f"{ROOT}/Steps/PointOffsets")[:k])
            d.append(dataset, d.missing(dataset, d.size(f"{ROOT}/Points") - n_points))
        else:
            d.append(offsets, np.arange(k))
            d.append(f"{ROOT}/Steps/FieldDataSizes/{name}", [[d.width(dataset), 1]] * k)
            d.append(dataset, d.missing(dataset, k))


def clear_write_flag(path: str | os.PathLike) -> bool:
    """Clear the "open for writing" flag of an HDF5 file whose writer was killed; whether it
    was set.  Only for a file that nothing has open (a run's, under its folder's lock).

    The flag is in the file's superblock (version 3, which :data:`LIBVER` makes), whose last 4
    bytes are Jenkins' lookup3 checksum of the rest.  A file without that superblock, or
    whose checksum does not hold (another kind of damage), is left as it is: HDF5 then says
    what is wrong with it."""
    with open(path, "r+b") as f:
        head = f.read(12)
        if len(head) < 12 or head[:8] != b"\x89HDF\r\n\x1a\n" or head[8] != 3 or not head[11]:
            return False
        size = 12 + 4 * head[9] + 4               # four addresses of head[9] bytes, the sum
        block = head + f.read(size - 12)
        if len(block) != size or _lookup3(block[:-4]) != int.from_bytes(block[-4:], "little"):
            return False
        block = block[:11] + b"\x00" + block[12:-4]
        f.seek(0)
        f.write(block + _lookup3(block).to_bytes(4, "little"))
        f.flush()
        os.fsync(f.fileno())
    return True


def _lookup3(data: bytes) -> int:
    """Bob Jenkins' lookup3 ``hashlittle`` of ``data`` (initial value 0): HDF5's checksum of
    its metadata (``H5_checksum_lookup3``)."""
    mask = 0xFFFFFFFF

    def rot(x: int, k: int) -> int:
        return ((x << k) | (x >> (32 - k))) & mask

    def words(chunk: bytes) -> tuple[int, int, int]:
        chunk = chunk + bytes(12 - len(chunk))
        return tuple(int.from_bytes(chunk[i:i + 4], "little") for i in (0, 4, 8))

    n = len(data)
    a = b = c = (0xDEADBEEF + n) & mask
    while n > 12:
        x, y, z = words(data[len(data) - n:len(data) - n + 12])
        a, b, c = (a + x) & mask, (b + y) & mask, (c + z) & mask
        for left, right, k in ((0, 2, 4), (1, 0, 6), (2, 1, 8), (0, 2, 16), (1, 0, 19),
                               (2, 1, 4)):        # mix: a -= c; a ^= rot(c, 4); c += b; ...
            v = [a, b, c]
            v[left] = ((v[left] - v[right]) & mask) ^ rot(v[right], k)
            v[right] = (v[right] + v[3 - left - right]) & mask
            a, b, c = v
        n -= 12
    if n == 0:
        return c
    x, y, z = words(data[len(data) - n:])
    a, b, c = (a + x) & mask, (b + y) & mask, (c + z) & mask
    for left, right, k in ((2, 1, 14), (0, 2, 11), (1, 0, 25), (2, 1, 16), (0, 2, 4),
                           (1, 0, 14), (2, 1, 24)):   # final: c ^= b; c -= rot(b, 14); ...
        v = [a, b, c]
        v[left] = ((v[left] ^ v[right]) - rot(v[right], k)) & mask
        a, b, c = v
    return c


class _Datasets:
    """The file's resizable datasets by path, their lengths kept here (h5py's lookups and
    shape reads cost more than small writes)."""

    def __init__(self, file, compression: int):
        self.file, self.compression = file, compression
        self.handles: dict = {}
        self.sizes: dict[str, int] = {}

    def get(self, path: str):
        if path not in self.handles:
            self.handles[path] = self.file[path]
            self.sizes[path] = int(self.handles[path].shape[0])
        return self.handles[path]

    def size(self, path: str) -> int:
        self.get(path)
        return self.sizes[path]

    def width(self, path: str) -> int:
        """Components per tuple."""
        return int(np.prod(self.get(path).shape[1:], dtype=int))

    def new(self, path: str, dtype, tail: tuple = (), bulk: bool = False) -> None:
        """An empty resizable dataset, chunked (gzip for the bulk ones)."""
        group, _, name = path.rpartition("/")
        options = {"compression": "gzip", "compression_opts": self.compression} \
            if bulk and self.compression else {}
        self.handles[path] = self.file.require_group(group).create_dataset(
            name, shape=(0, *tail), maxshape=(None, *tail), dtype=dtype,
            chunks=(CHUNK if bulk else SMALL, *tail), **options)
        self.sizes[path] = 0

    def append(self, path: str, values) -> None:
        """Append rows, through h5py's low-level calls (a fifth of the high-level ones'
        cost, which dominates at about 90 small appends a frame)."""
        import h5py

        dataset = self.get(path)
        values = np.ascontiguousarray(values, dtype=dataset.dtype)
        n, m = self.sizes[path], len(values)
        if not m:
            return
        tail = dataset.shape[1:]
        dataset.id.set_extent((n + m, *tail))
        space = dataset.id.get_space()
        space.select_hyperslab((n, *(0,) * len(tail)), (m, *tail))
        dataset.id.write(h5py.h5s.create_simple(values.shape), space, values)
        self.sizes[path] = n + m

    def missing(self, path: str, count: int) -> np.ndarray:
        """``count`` tuples of NaN (0 for integers) for ``path``."""
        dataset = self.get(path)
        fill = np.nan if dataset.dtype.kind == "f" else 0
        return np.full((count, *dataset.shape[1:]), fill, dtype=dataset.dtype)


# --- helpers ------------------------------------------------------------------------------------
def _cells(mesh: PolyMesh, kind: str) -> Cells:
    cells = {"Lines": mesh.lines, "Strips": mesh.strips}.get(kind)
    if cells is None:
        return Cells(np.zeros(0, np.int64), np.zeros(1, np.int64))
    return cells


def _truncate(root, k: int) -> None:
    """Keep the first ``k`` steps of a file (sizes from its ``Steps`` group)."""
    steps = root["Steps"]
    if k >= int(steps.attrs["NSteps"]):
        return
    points = int(steps["PointOffsets"][k])
    cells, conn = steps["CellOffsets"][k], steps["ConnectivityIdOffsets"][k]
    root["Points"].resize(points, axis=0)
    root["NumberOfPoints"].resize(k, axis=0)
    for i, kind in enumerate(CELL_KINDS):
        group = root[kind]
        for name in ("NumberOfCells", "NumberOfConnectivityIds"):
            group[name].resize(k, axis=0)
        group["Offsets"].resize(int(cells[i]) + k, axis=0)
        group["Connectivity"].resize(int(conn[i]), axis=0)
    for kind in ("PointData", "FieldData"):
        offsets = steps[f"{kind}Offsets"]
        for name in list(root[kind]):
            root[kind][name].resize(int(offsets[name][k]), axis=0)
            offsets[name].resize(k, axis=0)
            if kind == "FieldData":
                steps["FieldDataSizes"][name].resize(k, axis=0)
    for name in ("Values", "PartOffsets", "NumberOfParts", "PointOffsets", "CellOffsets",
                 "ConnectivityIdOffsets"):
        steps[name].resize(k, axis=0)
    steps.attrs["NSteps"] = k
