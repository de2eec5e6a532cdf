"""``.vtp`` files, ``.pvd`` collections and the per-frame ``.vtp`` series (interface section 3).

A :class:`~filvtk.mesh.PolyMesh` is written as VTK XML PolyData (``version="1.0"``,
``header_type="UInt64"``) with raw, uncompressed appended data: the XML header is a few hundred
bytes of text, each array is an 8-byte length followed by the array's own bytes, written
straight from numpy without copying.  VTK, pyvista and ParaView 5.11 read these files (the
tests check all three).  Measured here for one 256-node filament and 16 sides: about 0.1 ms to
format a file and 0.3 ms to write the tube's, against 0.6 ms (centerline) and 1.3 ms (tube) for
``vtkXMLPolyDataWriter`` with LZ4.  The files are bigger than LZ4's (tube 594 kB against 206 kB,
centerline 34 kB against 24 kB): Python has no fast LZ4 without a new dependency (VTK's
compressor takes a Python sequence from Python: 10 ms), and zlib level 1 costs about 7 ms a tube.

Every file is replaced atomically (temporary name, rename), by default without fsync: a run
killed at any moment leaves whole files (see :mod:`.atomic`).  Only numpy is imported.
"""

from __future__ import annotations

import functools
import math
import os
import re
import struct
from pathlib import Path

import numpy as np

from ..mesh import PolyMesh
from .atomic import atomic_write_bytes, atomic_write_text, remove_temp_files

__all__ = ["TIME_TOL", "vtp_chunks", "write_mesh", "read_pvd", "PVDWriter", "VTPSeries"]

#: tolerance on simulated times when frames are matched or truncated
TIME_TOL = 1e-9

_VTK_TYPES = {"f8": "Float64", "f4": "Float32", "i8": "Int64", "i4": "Int32", "i2": "Int16",
              "i1": "Int8", "u8": "UInt64", "u4": "UInt32", "u2": "UInt16", "u1": "UInt8"}


#: what an XML attribute value escapes (``xml.sax.saxutils.quoteattr``'s entities)
_ATTRIBUTE_ESCAPES = {ord("&"): "&amp;", ord("<"): "&lt;", ord(">"): "&gt;", ord("\n"): "&#10;",
                      ord("\r"): "&#13;", ord("\t"): "&#9;"}


def _quoteattr(data: str) -> str:
    """``xml.sax.saxutils.quoteattr``: &, <, >, newlines and tabs escaped, the value quoted
    (in single quotes when it holds a double one and no single one).  Here because
    ``xml.sax.saxutils`` imports ``urllib.request`` and ``ssl``: 20 ms of every run's start."""
    data = data.translate(_ATTRIBUTE_ESCAPES)
    if '"' not in data:
        return f'"{data}"'
    if "'" not in data:
        return f"'{data}'"
    return '"{}"'.format(data.replace('"', "&quot;"))


@functools.lru_cache(maxsize=256)
def _quoted(name: str) -> str:
    """``name`` as an XML attribute value, quotes included (the same names come every frame)."""
    return _quoteattr(name)


def _le(values) -> np.ndarray:
    """``values`` as a contiguous little-endian array (booleans as uint8)."""
    a = np.asarray(values)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    return np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))


def _arrays(mesh: PolyMesh) -> list[tuple[str, str, np.ndarray]]:
    """(section, name, array) of every array of ``mesh``, in the file's order."""
    out = [("field", name, _le(a)) for name, a in mesh.field_data.items()]
    out += [("point", name, _le(a)) for name, a in mesh.point_data.items()]
    out.append(("points", "Points", _le(np.asarray(mesh.points, dtype=np.float64))))
    for tag, cells in (("Lines", mesh.lines), ("Strips", mesh.strips)):
        if cells is not None and len(cells):
            out += [(tag, "connectivity", _le(cells.connectivity)),
                    (tag, "offsets", _le(cells.offsets[1:]))]
    return out


@functools.lru_cache(maxsize=64)
def _header(layout: tuple, scalars: str | None, normals: str | None) -> bytes:
    """The XML of a file whose arrays are ``layout``, ``(section, name, dtype, shape)`` each in
    the file's order: it depends on nothing else (a run's frames share it)."""
    text = {"field": "", "point": "", "points": "", "Lines": "", "Strips": ""}
    counts = {"Lines": 0, "Strips": 0}
    offset = n_points = 0
    for section, name, dtype, shape in layout:
        vtk_type = _VTK_TYPES.get(dtype[1:])
        if vtk_type is None:
            raise TypeError(f"array {name!r}: no VTK type for dtype {dtype}")
        comps = math.prod(shape[1:]) if len(shape) > 1 else 1
        extra = f' NumberOfComponents="{comps}"' if comps != 1 else ""
        if section == "field":
            extra += f' NumberOfTuples="{shape[0]}"'
        indent = "      " if section == "field" else "        "
        text[section] += (f'{indent}<DataArray type="{vtk_type}" Name={_quoted(name)}{extra} '
                          f'format="appended" offset="{offset}"/>\n')
        offset += 8 + math.prod(shape) * np.dtype(dtype).itemsize
        if section == "points":
            n_points = shape[0]
        elif name == "offsets":
            counts[section] = shape[0]
    cells = "".join(f"      <{tag}>\n{text[tag]}      </{tag}>\n" for tag in ("Lines", "Strips")
                    if counts[tag])
    active = "".join(f" {kind}={_quoted(name)}" for kind, name in
                     (("Scalars", scalars), ("Normals", normals)) if name)
    return ('<?xml version="1.0"?>\n'
            '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
            'header_type="UInt64">\n  <PolyData>\n'
            + (f"    <FieldData>\n{text['field']}    </FieldData>\n" if text["field"] else "")
            + f'    <Piece NumberOfPoints="{n_points}" NumberOfVerts="0" '
            f'NumberOfLines="{counts["Lines"]}" NumberOfStrips="{counts["Strips"]}" '
            'NumberOfPolys="0">\n'
            f"      <PointData{active}>\n{text['point']}      </PointData>\n"
            f"      <Points>\n{text['points']}      </Points>\n{cells}"
            '    </Piece>\n  </PolyData>\n  <AppendedData encoding="raw">\n   _').encode()


_TAIL = b"\n  </AppendedData>\n</VTKFile>\n"


def vtp_chunks(mesh: PolyMesh) -> list[bytes | memoryview]:
    """The bytes of a ``.vtp`` file holding ``mesh``, as a list of chunks to write in order:
    the XML header (cached by the arrays' names, types and shapes), then each array as an
    8-byte length and the array's own bytes (not copied)."""
    arrays = _arrays(mesh)
    layout = tuple((section, name, a.dtype.str, a.shape) for section, name, a in arrays)
    chunks = [_header(layout, mesh.scalars, mesh.normals)]
    for _, _, a in arrays:
        chunks += [struct.pack("<Q", a.nbytes), a.reshape(-1).view(np.uint8).data]
    chunks.append(_TAIL)
    return chunks


def write_mesh(mesh: PolyMesh, path: str | os.PathLike, fsync: bool = False) -> None:
    """Write ``mesh`` to ``path`` as a ``.vtp`` file, atomically (see :mod:`.atomic`).

    Raises
    ------
    OSError
        when the file cannot be written (disk full, folder gone); ``path`` is then unchanged.
    """
    try:
        atomic_write_bytes(path, vtp_chunks(mesh), fsync)
    except OSError as err:
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


# --------------------------------------------------------------------------- collections
def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """The ``(timestep, file)`` entries of a ``.pvd`` collection, in file order.

    ``file`` is as written (relative to the ``.pvd``'s folder).

    Raises
    ------
    ValueError
        when the file is not a ``.pvd`` collection (damaged, or another kind of file); the
        message says what is wrong.
    OSError
        when it cannot be read.
    """
    import xml.etree.ElementTree as ET  # here: 5 ms of every start, and a run reads none

    try:
        root = ET.parse(path).getroot()
        entries = [(float(ds.get("timestep", "0")), ds.get("file", ""))
                   for ds in root.iter("DataSet")]
    except ET.ParseError as err:
        raise ValueError(f"not a .pvd collection (XML: {err})") from None
    except ValueError as err:
        raise ValueError(f"not a .pvd collection (a timestep is not a number: {err})") from None
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise ValueError(f"not a .pvd collection (root element <{root.tag} "
                         f"type={root.get('type')!r}>)")
    return entries


class PVDWriter:
    """A ``.pvd`` time collection, rewritten atomically each time an entry is appended.

    Parameters
    ----------
    path : the ``.pvd`` file
    entries : ``(time, file)`` entries to start from (e.g. those kept on resume); ``file``
        relative to the ``.pvd``'s folder
    fsync : flush each rewrite to stable storage (see :mod:`.atomic`)
    """

    def __init__(self, path: str | os.PathLike, entries: list[tuple[float, str]] = (),
                 fsync: bool = False):
        self.path = Path(path)
        self.fsync = fsync
        self.entries: list[tuple[float, str]] = []
        self._lines: list[str] = []
        for time, file in entries:
            self._add(time, file)

    def _add(self, time: float, file: str) -> None:
        self.entries.append((float(time), file))
        self._lines.append(f'    <DataSet timestep="{float(time)!r}" part="0" '
                           f"file={_quoteattr(file)}/>\n")

    def append(self, time: float, file: str) -> None:
        """Add the entry ``<DataSet timestep="time" part="0" file="file"/>`` and rewrite."""
        self._add(time, file)
        self.write()

    def pop(self) -> None:
        """Forget the last entry (the file keeps it until the next rewrite)."""
        self.entries.pop()
        self._lines.pop()

    def write(self) -> None:
        """Rewrite the ``.pvd`` atomically with the current entries."""
        atomic_write_text(self.path, '<?xml version="1.0"?>\n'
                          '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                          "  <Collection>\n" + "".join(self._lines) + "  </Collection>\n"
                          "</VTKFile>\n", fsync=self.fsync)


class VTPSeries:
    """``DIR/name.pvd`` plus ``DIR/name/name_NNNNNN.vtp`` (NNNNNN = frame index).

    An existing series in the folder is taken over: its first ``keep`` frames are kept (none
    for a fresh run), the ``.pvd`` is rewritten with them, the other frames' files are
    deleted, and numbering continues after the kept ones.

    Parameters
    ----------
    out_dir : the output folder
    name : ``"centerline"`` or ``"tube"``
    resume_time : simulated time of the last frame to keep (a resumed run); None starts a new
        series
    fsync : flush every file to stable storage before its rename (see :mod:`.atomic`)
    keep : the number of frames to keep when resuming (the checkpoint's frame count); None:
        those with time <= ``resume_time`` (+1e-9)

    Raises
    ------
    ValueError
        when resuming from a ``.pvd`` that is damaged, or does not hold the frames to keep
        (fewer than ``keep``, the last kept one not at ``resume_time``, or a kept frame's
        file missing): the message says which.
    """

    def __init__(self, out_dir: str | os.PathLike, name: str,
                 resume_time: float | None = None, fsync: bool = False,
                 keep: int | None = None):
        self.dir = Path(out_dir)
        self.name = name
        self.fsync = fsync
        folder = self.dir / name
        folder.mkdir(parents=True, exist_ok=True)
        pvd = self.dir / f"{name}.pvd"
        old = []
        if pvd.exists():
            try:
                old = read_pvd(pvd)
            except ValueError:
                if resume_time is not None:
                    raise
        kept = [] if resume_time is None else _kept(old, resume_time, keep, self.dir)
        self.pvd = PVDWriter(pvd, kept, fsync)
        self.pvd.write()                # the collection first, then the files it no longer names
        kept_files = {file for _, file in kept}
        for _, file in old:
            path = (self.dir / file).resolve()
            if file not in kept_files and path.parent == folder.resolve():   # only our files
                path.unlink(missing_ok=True)
        self.index = 1 + max((_frame_index(f) for _, f in kept), default=-1)
        remove_temp_files(folder, f"{name}_*.vtp")      # left by a killed run
        remove_temp_files(self.dir, f"{name}.pvd")

    def write(self, mesh: PolyMesh, time: float) -> Path:
        """Write the next frame's file and append it to the ``.pvd``; return the file's path.

        When either cannot be written, the series is left as it was (the new ``.vtp`` is
        removed again) and the OSError raised names the file.
        """
        rel = f"{self.name}/{self.name}_{self.index:06d}.vtp"
        write_mesh(mesh, self.dir / rel, self.fsync)
        try:
            self.pvd.append(time, rel)
        except OSError as err:
            self.pvd.pop()
            (self.dir / rel).unlink(missing_ok=True)
            raise OSError(err.errno, err.strerror, str(self.pvd.path)) from err
        self.index += 1
        return self.dir / rel

    @property
    def next_path(self) -> Path:
        """The ``.vtp`` file the next :meth:`write` writes."""
        return self.dir / self.name / f"{self.name}_{self.index:06d}.vtp"

    @property
    def entries(self) -> list[tuple[float, str]]:
        """The ``(time, file)`` entries written so far (files relative to the output folder)."""
        return list(self.pvd.entries)


def _kept(old: list, resume_time: float, keep: int | None, folder: Path) -> list:
    """The entries of ``old`` a resumed series keeps (see :class:`VTPSeries`)."""
    if keep is None:
        return [e for e in old if e[0] <= resume_time + TIME_TOL]
    if len(old) < keep:
        raise ValueError(f"it holds {len(old)} frames, the checkpoint needs {keep}")
    kept = old[:keep]
    if kept and abs(kept[-1][0] - resume_time) > TIME_TOL * max(1.0, abs(resume_time)):
        raise ValueError(f"its frame {keep - 1} is at t = {kept[-1][0]!r}, the checkpoint's at "
                         f"t = {resume_time!r}")
    for _, file in kept:
        if not (folder / file).is_file():
            raise ValueError(f"its frame file {file} is missing")
    return kept


def _frame_index(file: str) -> int:
    match = re.search(r"_(\d+)\.vtp$", file)
    return int(match.group(1)) if match else -1
