"""``state.h5``: the whole history of a run, for analysis.

``state.h5`` layout (interface section 3): datasets ``time (F,)``, ``step (F,)``,
``X (F, n_fil, N, 3)``, ``kappa1``, ``kappa2``, ``twist (F, n_fil, N)``, ``length (F, n_fil)``
and, when the frames carry it, ``contact_force (F, n_fil, N, 3)``; attributes ``scene`` (the
resolved TOML text) and ``filvtk_version``.  Datasets grow by one frame per :meth:`write`
(chunks of one frame); the file is flushed (to the operating system) after each frame and
fsynced once, at close.

The file is a plain (non-SWMR) HDF5 file, so that it stays readable after a killed run.  While a
run is writing it, HDF5's file lock keeps other processes out; read it live with
``h5py.File(path, "r", locking=False)``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from contextlib import suppress
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from ..errors import OutputError, SceneError, output_error
from .atomic import fsync_path
from .vtp import TIME_TOL

if TYPE_CHECKING:
    from ..frame import Frame

__all__ = ["STATE_FIELDS", "state_fields", "StateWriter", "truncate_state"]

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
    OutputError
        from :meth:`write` (and here) when HDF5 cannot write the file (a full disk, an I/O
        error); the writer is then broken: :meth:`close` only releases the file.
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
        self.broken = False
        self._file = None
        try:
            if append and self.path.exists():
                self._file = h5py.File(self.path, "a")
                self._check_layout()
            else:
                self._file = h5py.File(self.path, "w")
                self._create()
            self._columns = {name: _Column(self._file[name].id) for name in self._file}
            self._n = self._file["time"].shape[0]
            self._file.attrs["scene"] = scene_text
            self._file.attrs["filvtk_version"] = version
            self._file.flush()
        except SceneError:
            self._file.close()
            raise
        except Exception as err:                  # h5py raises OSError and RuntimeError
            self.broken = True
            raise output_error(err, self.path) from err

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
        return self._n

    def write(self, frame: Frame) -> None:
        """Append one frame (all datasets grow by one) and flush the file."""
        if self.broken:
            raise OutputError(None, "an earlier write failed", str(self.path))
        i = self._n
        values = {"time": frame.time, "step": frame.step,
                  "length": frame.diagnostics.get("length", np.nan)}
        for name in self.layout:
            if name != "length":
                values[name] = np.stack([fil[name] for fil in frame.filaments])
        try:
            for name, value in values.items():
                self._columns[name].append(i, value)
            self._file.flush()
            self._n = i + 1
        except Exception as err:                  # the file may now end in a partial frame:
            self.broken = True                    # cut it off, where HDF5 still can
            with suppress(Exception):
                for column in self._columns.values():
                    column.truncate(i)
                self._file.flush()
            raise output_error(err, self.path) from err

    def close(self) -> None:
        """Close the file and flush it to stable storage (idempotent).  After a failed write
        the file is closed as it is, without the frame that failed where HDF5 could still cut it
        off (a resumed run cuts it back to its checkpoint's frames)."""
        if self._file is None or not self._file.id.valid:
            return
        try:
            self._file.close()
            fsync_path(self.path)
        except Exception as err:
            if not self.broken:
                self.broken = True
                raise output_error(err, self.path) from err

    def __enter__(self) -> StateWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Column:
    """One dataset that grows by a row per frame, by low-level h5py calls (five times faster than
    ``resize`` plus ``ds[i] = value``); the row's shape, memory space and selection are made
    once."""

    def __init__(self, dsid: h5py.h5d.DatasetID):
        self.dsid = dsid
        self.shape = dsid.shape[1:]
        self.dtype = dsid.dtype
        self.memory = h5py.h5s.create_simple((1,) + self.shape)
        self.count = (1,) + self.shape
        self.zeros = (0,) * len(self.shape)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows (a frame half written is dropped)."""
        if self.dsid.shape[0] > n:
            self.dsid.set_extent((n,) + self.shape)

    def append(self, i: int, value) -> None:
        """Grow the dataset to ``i + 1`` rows and write ``value`` as row ``i``."""
        row = np.ascontiguousarray(np.broadcast_to(value, self.shape), dtype=self.dtype)
        self.dsid.set_extent((i + 1,) + self.shape)
        space = self.dsid.get_space()
        space.select_hyperslab((i,) + self.zeros, self.count)
        self.dsid.write(self.memory, space, row.reshape(self.count))


def truncate_state(path: str | os.PathLike, resume_time: float, keep: int | None = None) -> int:
    """Cut ``state.h5`` back to the frames a resumed run keeps; return how many remain.

    ``keep`` is the checkpoint's number of frames: the first ``keep`` frames remain (whatever
    follows, e.g. a frame half written when a disk filled up, is dropped), after checking that
    the last of them is the checkpoint's frame (time ``resume_time``).  Without ``keep``: the
    frames with time <= ``resume_time`` (+1e-9).  Every dataset whose first axis is the frame
    axis is resized.

    Raises
    ------
    ValueError
        when the file does not hold the frames to keep, or is not a ``state.h5`` (the message
        says which); OSError when HDF5 cannot open it.
    """
    with h5py.File(path, "a") as f:
        if "time" not in f or not isinstance(f["time"], h5py.Dataset) or f["time"].ndim != 1:
            raise ValueError("not a filvtk state.h5 (no 'time' dataset)")
        times = f["time"][:]
        n_old = len(times)
        if keep is None:
            keep = int(np.count_nonzero(times <= resume_time + TIME_TOL))
        elif n_old < keep:
            raise ValueError(f"it holds {n_old} frames, the checkpoint needs {keep}")
        elif keep and abs(times[keep - 1] - resume_time) > TIME_TOL * max(1.0, abs(resume_time)):
            raise ValueError(f"its frame {keep - 1} is at t = {times[keep - 1]!r}, the "
                             f"checkpoint's at t = {resume_time!r}")
        for ds in f.values():
            if isinstance(ds, h5py.Dataset) and ds.ndim and ds.shape[0] == n_old:
                ds.resize(keep, axis=0)
    return keep
