"""``state.h5`` (the whole history for analysis) and the optional VTKHDF time series.

``state.h5`` layout (INTERFACE section 3): datasets ``time (F,)``, ``step (F,)``,
``X (F, n_fil, N, 3)``, ``kappa1``, ``kappa2``, ``twist (F, n_fil, N)``, ``length (F, n_fil)``
and, when the frames carry it, ``contact_force (F, n_fil, N, 3)``; attributes ``scene`` (the
resolved TOML text) and ``filvtk_version``.  Datasets grow by one frame per :meth:`write`
(chunks of one frame) and the file is flushed after each frame.

The file is a plain (non-SWMR) HDF5 file, so that it stays readable after a killed run.  While a
run is writing it, HDF5's file lock keeps other processes out; read it live with
``h5py.File(path, "r", locking=False)``.

VTKHDF: ``vtkHDFWriter`` has no call to append one time step to an open file, so
:class:`VTKHDFWriter` builds ``NAME.vtkhdf`` at close from the series' ``.vtp`` files (through a
small temporal source), atomically.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import h5py
import numpy as np
from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonDataModel import vtkPolyData
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as SDDP
from vtkmodules.vtkIOHDF import vtkHDFWriter
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from ..errors import SceneError
from ..frame import Frame
from .atomic import atomic_path
from .vtk_series import TIME_TOL

__all__ = ["STATE_FIELDS", "state_fields", "StateWriter", "truncate_state", "VTKHDFWriter",
           "write_vtkhdf"]

#: per-point arrays stored in state.h5 besides X (each only when the frames carry it)
STATE_FIELDS = ("kappa1", "kappa2", "twist", "contact_force")


def state_fields(frame: Frame) -> dict[str, int]:
    """The :data:`STATE_FIELDS` present in ``frame``: name -> number of components (1 or 3)."""
    first = frame.filaments[0]
    return {name: int(np.prod(np.shape(first[name])[1:], dtype=int))
            for name in STATE_FIELDS if name in first}


class StateWriter:
    """Append frames to ``state.h5``.

    Parameters
    ----------
    path : the ``.h5`` file
    scene_text : the resolved scene (TOML), stored as attribute ``scene``
    version : stored as attribute ``filvtk_version``
    n_fil, n_points : number of filaments and of nodes per filament
    fields : per-point fields to store besides ``X``: name -> components (1 scalar, 3 vector);
        see :func:`state_fields`
    append : continue an existing file with the same layout (a resumed run, after
        :func:`truncate_state`) instead of creating a new one

    Raises
    ------
    SceneError
        when ``append`` finds a file whose layout differs from the one asked for.
    """

    def __init__(self, path: str | os.PathLike, scene_text: str, version: str, n_fil: int,
                 n_points: int, fields: Mapping[str, int] | Sequence[str] = ("kappa1", "kappa2",
                                                                            "twist"),
                 append: bool = False):
        self.path = Path(path)
        if not isinstance(fields, Mapping):
            fields = {name: 3 if name == "contact_force" else 1 for name in fields}
        self.layout = {"X": (n_fil, n_points, 3), "length": (n_fil,)}
        for name, comps in fields.items():
            self.layout[name] = (n_fil, n_points) + ((comps,) if comps > 1 else ())
        if append and self.path.exists():
            self._file = h5py.File(self.path, "a")
            self._check_layout()
        else:
            self._file = h5py.File(self.path, "w")
            self._create()
        self._ids = {name: self._file[name].id for name in self._file}
        self._file.attrs["scene"] = scene_text
        self._file.attrs["filvtk_version"] = version
        self._file.flush()

    def _create(self) -> None:
        f = self._file
        f.create_dataset("time", (0,), maxshape=(None,), chunks=(256,), dtype="f8")
        f.create_dataset("step", (0,), maxshape=(None,), chunks=(256,), dtype="i8")
        for name, shape in self.layout.items():
            f.create_dataset(name, (0,) + shape, maxshape=(None,) + shape, chunks=(1,) + shape,
                             dtype="f8")

    def _check_layout(self) -> None:
        found = {name: self._file[name].shape[1:] for name in self._file
                 if name not in ("time", "step")}
        if found != self.layout:
            raise SceneError(f"cannot resume: {self.path.name} holds {found}, the scene makes "
                             f"{self.layout}", file=str(self.path), key="--resume")

    @property
    def n_frames(self) -> int:
        """Number of frames in the file."""
        return self._ids["time"].shape[0]

    def write(self, frame: Frame) -> None:
        """Append one frame (all datasets grow by one) and flush the file."""
        i = self.n_frames
        values = {"time": frame.time, "step": frame.step,
                  "length": frame.diagnostics.get("length", np.nan)}
        for name in self.layout:
            if name != "length":
                values[name] = np.stack([fil[name] for fil in frame.filaments])
        for name, value in values.items():
            _append(self._ids[name], i, value)
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._file.id.valid:
            self._file.close()

    def __enter__(self) -> StateWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _append(dsid: h5py.h5d.DatasetID, i: int, value) -> None:
    """Grow a dataset to ``i + 1`` rows and write ``value`` as row ``i`` (low-level h5py calls:
    five times faster than ``resize`` plus ``ds[i] = value``)."""
    shape = dsid.shape[1:]
    row = np.ascontiguousarray(np.broadcast_to(value, shape), dtype=dsid.dtype)
    dsid.set_extent((i + 1,) + shape)
    space = dsid.get_space()
    space.select_hyperslab((i,) + (0,) * len(shape), (1,) + shape)
    dsid.write(h5py.h5s.create_simple((1,) + shape), space, row.reshape((1,) + shape))


def truncate_state(path: str | os.PathLike, resume_time: float) -> int:
    """Drop the frames of ``state.h5`` later than ``resume_time`` (+1e-9); return how many remain.

    Every dataset whose first axis is the frame axis is resized.
    """
    with h5py.File(path, "a") as f:
        n_old = len(f["time"])
        keep = int(np.count_nonzero(f["time"][:] <= resume_time + TIME_TOL))
        for ds in f.values():
            if isinstance(ds, h5py.Dataset) and ds.ndim and ds.shape[0] == n_old:
                ds.resize(keep, axis=0)
    return keep


# --------------------------------------------------------------------------- VTKHDF
class _SeriesSource(VTKPythonAlgorithmBase):
    """A temporal PolyData source serving ``.vtp`` files by time step."""

    def __init__(self, times: Sequence[float], files: Sequence[str | os.PathLike]):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType="vtkPolyData")
        self.times, self.files = np.asarray(times, dtype=float), [str(f) for f in files]

    def RequestInformation(self, request, in_info, out_info):  # noqa: N802 (VTK API)
        info = out_info.GetInformationObject(0)
        info.Set(SDDP.TIME_STEPS(), list(self.times), len(self.times))
        info.Set(SDDP.TIME_RANGE(), [self.times[0], self.times[-1]], 2)
        return 1

    def RequestData(self, request, in_info, out_info):  # noqa: N802 (VTK API)
        info = out_info.GetInformationObject(0)
        t = info.Get(SDDP.UPDATE_TIME_STEP()) if info.Has(SDDP.UPDATE_TIME_STEP()) else 0.0
        i = int(np.argmin(np.abs(self.times - t)))
        reader = vtkXMLPolyDataReader()
        reader.SetFileName(self.files[i])
        reader.Update()
        out = vtkPolyData.GetData(out_info)
        out.ShallowCopy(reader.GetOutput())
        out.GetInformation().Set(out.DATA_TIME_STEP(), float(self.times[i]))
        return 1


def write_vtkhdf(path: str | os.PathLike, times: Sequence[float],
                 files: Sequence[str | os.PathLike], chunk_size: int = 1024,
                 compression_level: int = 1) -> None:
    """Write a temporal VTKHDF PolyData file from one ``.vtp`` per time, atomically.

    Parameters
    ----------
    path : the ``.vtkhdf`` file
    times, files : the time steps and their ``.vtp`` files (same length, at least one)
    chunk_size : HDF5 chunk size in tuples (VTK's default, 25000, makes a 50-point file 2 MB)
    compression_level : gzip level; measured for 20 frames of one 256-node filament:
        uncompressed 12 MB for the tube, level 1 (chunks 1024) 1.96 MB, the ``.vtp`` files 2.3 MB

    """
    if not len(times):
        raise ValueError("write_vtkhdf needs at least one time step")
    writer = vtkHDFWriter()
    source = _SeriesSource(times, files)
    writer.SetInputConnection(source.GetOutputPort())
    writer.SetWriteAllTimeSteps(True)
    writer.SetChunkSize(chunk_size)
    writer.SetCompressionLevel(compression_level)
    with atomic_path(path) as tmp:
        writer.SetFileName(str(tmp))
        if writer.Write() != 1 or writer.GetErrorCode() != 0:
            raise OSError(f"VTK could not write {path} (error code {writer.GetErrorCode()})")


class VTKHDFWriter:
    """``NAME.vtkhdf`` for a ``.vtp`` series, written at :meth:`close` from its files.

    Parameters
    ----------
    path : the ``.vtkhdf`` file
    series : a :class:`filvtk.output.vtk_series.VTPSeries` (its ``entries`` and ``dir``)
    """

    def __init__(self, path: str | os.PathLike, series) -> None:
        self.path, self.series = Path(path), series

    def close(self) -> None:
        """Write the file from every frame of the series so far (nothing when it is empty)."""
        entries = self.series.entries
        if entries:
            write_vtkhdf(self.path, [t for t, _ in entries],
                         [self.series.dir / f for _, f in entries])
