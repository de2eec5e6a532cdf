"""The output folder of a run (interface section 3): one :class:`OutputWriter` writes it all.

- ``DIR/scene.toml``: the resolved scene, at start;
- ``DIR/centerline.pvd`` + ``centerline/``, ``DIR/tube.pvd`` + ``tube/``: format "pvd"
  (meshes built with numpy in :mod:`filvtk.mesh`, files written by :mod:`.vtp`;
  :mod:`.vtk_series` wraps the meshes as ``pyvista.PolyData``);
- ``DIR/state.h5``: format "h5" (:mod:`.h5`);
- ``DIR/centerline.vtkhdf``, ``DIR/tube.vtkhdf``: format "vtkhdf", one time step appended
  per frame (:mod:`.vtkhdf`: VTK >= 9.3, ParaView >= 5.12 read them; no ``.vtp`` series);
- ``DIR/diagnostics.csv``, ``DIR/diagnostics.png``: always (:mod:`.diagnostics`).

Per frame the files are written in the order centerline, tube, ``state.h5``, csv: once a row is
in ``diagnostics.csv`` every other file holds that frame.  The ``.vtp``, ``.pvd`` and ``.png``
files are replaced atomically, ``state.h5`` is flushed after each frame and the csv gets its row
appended in one write: a run killed at any moment leaves a readable folder.  Nothing is fsynced
per frame (that protects only against a crash of the whole machine, and cost more than the rest
of the write); ``state.h5`` and the csv are fsynced at close, and ``fsync=True`` restores a
per-file fsync.  Per frame of the clover (one 256-node rod, nine point arrays, 16 sides) the
writer costs about 4.5 ms of CPU inside a run (3 ms timed on its own): the two ``.vtp`` files
and their ``.pvd`` about 2 ms, ``state.h5`` 1.2 ms (nine datasets grown by a row, and a
flush), the meshes 0.4 ms and the O(N^2) diagnostics it resolves (writhe and closest distant
pair, one compiled pass) 0.35 ms; linear in the number of nodes but for those.  Writing goes
through no VTK object (VTK and pyvista are not imported; VTKHDF is written with h5py).

One writer per folder: the writer holds an exclusive lock on ``DIR/.filvtk.lock`` from its
start to :meth:`OutputWriter.close` (:mod:`.lock`); a second writer waits up to 10 s for it,
then fails with a SceneError.  Holding it, the writer removes the temporary files of killed
writers and deals with a previous run in the folder (:mod:`.folder`: replaced, refused, or
for a resumed run cut back to exactly the checkpoint's frames, by index; a damaged file of a
resumed folder is a SceneError naming it).

**Failures.**  Every file that cannot be written is an :class:`~filvtk.errors.OutputError`
naming it (exit code 4).  A frame is refused before any of its files is touched when the disk
has no room for it (:func:`.folder.require_space`), so that a full disk leaves whole frames, a
``state.h5`` without a half-written row, and the last complete checkpoint (built in memory,
then replaced atomically: :mod:`.checkpoint`).  A frame that breaks the model's invariants
(the ``guard``, :mod:`filvtk.guards`) is refused too, with an UnstableRun.

``filvtk run`` does not write in its own process: it builds the OutputWriter (so bad folders and
formats, and the truncation of a resumed run, happen before the first step), then hands it to a
child process, :class:`~.background.BackgroundWriter`, which writes the frames and checkpoints
the run sends it, in order, while the run steps on (:mod:`.background`; on the clover this takes
the files, the checkpoints and matplotlib's import, 0.64 s of 5.65 s, off the stepping's path;
the run still waits for the final plot).  ``FILVTK_BACKGROUND_OUTPUT=0`` writes in the run's
process instead.
"""

from __future__ import annotations

import errno
import importlib
import math
import os
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import OutputError, SceneError, output_error
from .atomic import atomic_path, atomic_write_bytes, atomic_write_text
from .folder import (
    DISK_ERRORS,
    clear_run,
    disk_bytes,
    folder_problem,
    mesh_bytes,
    refuse_previous_run,
    remove_temp_files,
    require_space,
)
from .lock import FolderLock

if TYPE_CHECKING:
    from ..frame import Frame

__all__ = [
    "FORMATS", "OutputWriter", "RunData", "read_run", "centerline_polydata", "tube_polydata",
    "PolyMesh", "centerline_mesh", "tube_mesh", "write_mesh", "PVDWriter", "StateWriter",
    "DiagnosticsWriter", "atomic_path", "atomic_write_bytes", "atomic_write_text",
    "FolderLock", "BackgroundWriter", "SyncWriter", "background_writer",
]

#: the values allowed in ``output.formats``
FORMATS = ("pvd", "h5", "vtkhdf")

# Re-exports load their module (VTK, pyvista, h5py) on first use, so that importing
# ``filvtk.output.checkpoint`` stays as light as the numerical core.
_LAZY = {"RunData": ".reader", "read_run": ".reader", "centerline_polydata": ".vtk_series",
         "tube_polydata": ".vtk_series", "PolyMesh": "..mesh", "centerline_mesh": "..mesh",
         "tube_mesh": "..mesh", "write_mesh": ".vtp", "PVDWriter": ".vtp", "StateWriter": ".h5",
         "DiagnosticsWriter": ".diagnostics", "BackgroundWriter": ".background",
         "SyncWriter": ".background", "background_writer": ".background"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class OutputWriter:
    """Write the frames of a run into an output folder.

    Parameters
    ----------
    out_dir : the output folder (created with its parents)
    scene_text : the resolved scene (TOML), written to ``DIR/scene.toml`` and into ``state.h5``
    formats : any of ``"pvd"`` (centerline and tube series), ``"h5"`` (``state.h5``),
        ``"vtkhdf"``; ``diagnostics.csv``/``.png`` are always written
    tube_radius, tube_sides : the tube surfaces
    version : the filvtk version stored in ``state.h5``
    resume_time : for a resumed run, the simulated time of the checkpoint's frame: the frames
        up to it are kept (``resume_frames`` of them), the later ones dropped (``.pvd`` entries
        and their files, ``state.h5`` rows, csv rows), and new frames are appended.  None (a
        new run): a previous run's files are deleted first (:func:`.folder.clear_run`), or,
        with ``existing="refuse"``, the folder must not hold one.
    fsync : also fsync every ``.vtp`` and ``.pvd`` before its rename (durable against power
        loss frame by frame; costs 0.3 to 5 ms per file).  ``state.h5`` and the csv are fsynced
        at close either way.
    lock_timeout : seconds to wait for another writer of the same folder to close (see
        :mod:`.lock`: the folder is locked from here until :meth:`close`)
    resume_frames : the checkpoint's number of frames: a resumed folder is cut back to exactly
        these, by index (None: the frames with time <= ``resume_time``)
    existing : what a new run (``resume_time`` None) does with a folder that holds a run:
        ``"replace"`` it, or ``"refuse"`` (``filvtk run`` without ``--overwrite``)
    guard : a :class:`filvtk.guards.Guard` checking every frame, once resolved, before any of
        its files is written (its Deferred diagnostics are known only then); restored from the
        kept csv rows on resume

    Raises
    ------
    SceneError
        ``key="--out"`` when the folder cannot be created or written, holds a run (with
        ``existing="refuse"``), or another run still writes it after ``lock_timeout``
        seconds; ``key="--resume"`` when a file of a resumed folder is damaged or does not
        hold the checkpoint's frames; ``key="output.formats"`` for an unknown format.
    OutputError
        when the disk is full (or another I/O error) here, or in :meth:`write`,
        :meth:`checkpoint` and :meth:`close`; the error names the file.  A frame that does not
        fit on the disk is refused before any of its files is touched
        (:func:`.folder.require_space`), so the folder keeps whole frames.

    Examples
    --------
    >>> with OutputWriter("out/clover", scene_text) as out:     # doctest: +SKIP
    ...     for frame in sim.frames():
    ...         out.write(frame)
    """

    def __init__(self, out_dir: str | os.PathLike, scene_text: str,
                 formats: Sequence[str] = ("pvd", "h5"), tube_radius: float = 0.07,
                 tube_sides: int = 16, version: str = "0.1.0",
                 resume_time: float | None = None, fsync: bool = False,
                 lock_timeout: float = 10.0, resume_frames: int | None = None,
                 existing: str = "replace", guard=None):
        unknown = [f for f in formats if f not in FORMATS]
        if unknown:
            raise SceneError(f"unknown output format {unknown[0]!r}; allowed: "
                             + ", ".join(repr(f) for f in FORMATS),
                             key="output.formats", value=list(formats))
        self.dir = Path(out_dir)
        self.formats = tuple(formats)
        self.scene_text, self.version = scene_text, version
        self.tube_radius, self.tube_sides = tube_radius, tube_sides
        self.fsync = fsync
        self.guard = guard
        self.checkpoint_time = resume_time            # the last checkpoint in the folder
        self.failed = False                           # a write failed: no more frames
        refuse = resume_time is None and existing == "refuse"
        if refuse:
            refuse_previous_run(self.dir)            # at once, without waiting for the lock
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            self._lock = FolderLock(out_dir, lock_timeout)
            try:
                self._open(resume_time, resume_frames, refuse)
            except BaseException:
                self._lock.release()
                raise
        except OSError as err:            # a read-only place is where the user pointed: as a
            if err.errno in DISK_ERRORS and err.errno != errno.EROFS:     # folder not allowed
                raise output_error(err, err.filename or self.dir) from err
            why = folder_problem(err)
            if why == "a file is in the way":
                why += ": give a folder"
            raise SceneError(f"cannot create or write the output folder ({why})", key="--out",
                             value=str(out_dir)) from err
        times = [row["time"] for row in self.diagnostics.rows]
        self.last_time = max(times, default=-math.inf)
        self.n_frames = len(times)
        if guard is not None:
            guard.restore(self.diagnostics.rows)
        self._closed = False

    def _open(self, resume_time: float | None, keep: int | None, refuse: bool) -> None:
        """Under the lock: the folder's previous content, then every file's writer."""
        from .diagnostics import DiagnosticsWriter

        if refuse:
            refuse_previous_run(self.dir)
        remove_temp_files(self.dir)                   # left by killed writers
        if resume_time is None:
            clear_run(self.dir)
        atomic_write_text(self.dir / "scene.toml", self.scene_text)
        self._setup_series(resume_time, keep)
        with _damaged(self.dir / "state.h5", resume_time):
            self._setup_state(resume_time, keep)
        with _damaged(self.dir / "diagnostics.csv", resume_time):
            self.diagnostics = DiagnosticsWriter(self.dir, resume_time, keep=keep)

    def _setup_series(self, resume_time: float | None, keep: int | None) -> None:
        from .vtp import VTPSeries

        wanted = "pvd" in self.formats
        self.centerline = self.tube = None
        for name in ("centerline", "tube"):
            if wanted or (self.dir / f"{name}.pvd").exists():    # truncate stale ones too
                with _damaged(self.dir / f"{name}.pvd", resume_time):
                    series = VTPSeries(self.dir, name, resume_time, self.fsync, keep)
                setattr(self, name, series if wanted else None)
        self.vtkhdf = {}
        for name in ("centerline", "tube"):
            path = self.dir / f"{name}.vtkhdf"
            if "vtkhdf" in self.formats:
                from .vtkhdf import VTKHDFSeries

                with _damaged(path, resume_time):
                    self.vtkhdf[name] = VTKHDFSeries(path, resume_time, keep=keep)
            elif resume_time is None:
                path.unlink(missing_ok=True)

    def _setup_state(self, resume_time: float | None, keep: int | None) -> None:
        self.state = None
        path = self.dir / "state.h5"
        self._state_append = resume_time is not None and path.exists()
        if self._state_append:
            from .h5 import truncate_state  # here: h5py takes 60 ms to import

            truncate_state(path, resume_time, keep)
        elif resume_time is None:
            path.unlink(missing_ok=True)
        elif keep and "h5" in self.formats:       # a new one would lack the frames before
            raise ValueError(f"it is missing; the checkpoint needs its first {keep} frames")

    def write(self, frame: Frame) -> bool:
        """Write one frame to every format; return False (and write nothing) for a frame whose
        time is not after the last one written (a resumed run re-emitting its start frame).

        Raises
        ------
        UnstableRun
            from the guard (nothing of the frame is written)
        OutputError
            when a file cannot be written (the disk is full: nothing of the frame is written)
        """
        from ..mesh import centerline_mesh, tube_mesh
        from .vtp import TIME_TOL

        if self._closed:
            raise RuntimeError("OutputWriter.write after close()")
        if self.failed:
            raise OutputError(None, "an earlier write failed", str(self.dir))
        if frame.time <= self.last_time + TIME_TOL:
            return False
        with np.errstate(all="ignore"):      # a value that overflowed: the guard reports it
            frame.resolve()
        if self.guard is not None:
            self.guard.check(frame)
        center = tube = None
        if self.centerline is not None or self.vtkhdf:
            center = centerline_mesh(frame)
            tube = tube_mesh(center, frame, self.tube_radius, self.tube_sides)
        first = self.centerline.next_path if self.centerline is not None else \
            self.vtkhdf["centerline"].path if self.vtkhdf else \
            self.dir / ("state.h5" if "h5" in self.formats else "diagnostics.csv")
        try:
            require_space(self.dir, self._frame_bytes(frame, center, tube), first)
            self._write(frame, center, tube)
        except OSError as err:
            self.failed = True
            raise output_error(err, err.filename or first) from err
        self.last_time = frame.time
        self.n_frames += 1
        return True

    def _write(self, frame: Frame, center, tube) -> None:
        for name, mesh in (("centerline", center), ("tube", tube)):
            if self.centerline is not None:
                getattr(self, name).write(mesh, frame.time)
            if name in self.vtkhdf:
                series = self.vtkhdf[name]
                try:
                    series.write(mesh, frame.time)
                except Exception as err:          # h5py raises OSError and RuntimeError
                    raise output_error(err, series.path) from err
        if "h5" in self.formats:
            if self.state is None:
                from .h5 import StateWriter, state_fields

                self.state = StateWriter(self.dir / "state.h5", self.scene_text, self.version,
                                         len(frame.filaments), len(frame.filaments[0]["X"]),
                                         state_fields(frame), append=self._state_append)
            self.state.write(frame)
        self.diagnostics.write(frame)

    def _frame_bytes(self, frame: Frame, center, tube) -> int:
        """About what the frame's files take on disk (an upper estimate)."""
        need = 4096 + 64 * len(frame.diagnostics)                       # the csv row
        for series, mesh in ((self.centerline, center), (self.tube, tube)):
            if series is not None:
                need += disk_bytes(mesh_bytes(mesh) + 4096) + 2 * disk_bytes(
                    120 * (len(series.pvd.entries) + 1) + 200)        # the .pvd and its copy
        for mesh in (center, tube) if self.vtkhdf else ():              # gzip: at most this
            need += mesh_bytes(mesh) + 32 * 1024
        if "h5" in self.formats:          # a row of every dataset, and now and then a new
            from .h5 import STATE_FIELDS  # node of its chunk index (measured: < 4 kB each)

            row = 16 + sum(np.size(fil[name]) * 8 for fil in frame.filaments
                           for name in ("X", "length", *STATE_FIELDS) if name in fil)
            need += 2 * row + 8192 * (len(STATE_FIELDS) + 4)
            if self.state is None:                                    # a new file
                need += 64 * 1024
        return need

    def frames_up_to(self, time: float) -> int:
        """The number of frames in the folder up to and including the one at ``time``."""
        from .vtp import TIME_TOL

        return sum(1 for row in self.diagnostics.rows if row["time"] <= time + TIME_TOL)

    def checkpoint(self, path: str | os.PathLike, state: dict, frame_time: float) -> None:
        """Write a checkpoint of ``state`` (its frame at ``frame_time``, already written) with
        the folder's frame count up to that frame (:mod:`.checkpoint`).

        Raises
        ------
        OutputError
            when it cannot be written (the previous checkpoint is then unchanged).
        """
        from .checkpoint import write_checkpoint

        try:
            write_checkpoint(path, state, frame_time, self.frames_up_to(frame_time))
        except OSError as err:
            raise output_error(err, path) from err
        self.checkpoint_time = frame_time

    @property
    def status(self) -> dict:
        """What the folder holds now: ``frames``, ``last_time`` (of the last frame) and
        ``checkpoint_time`` (of the last checkpoint: written by this writer, or the one it
        resumed from; None: none)."""
        return {"frames": self.n_frames, "last_time": self.last_time,
                "checkpoint_time": self.checkpoint_time}

    def close(self) -> None:
        """Close (and fsync) ``state.h5`` and the csv, write ``diagnostics.png``, close the
        VTKHDF files (idempotent).  Every file is closed even when one fails (the first error is
        raised, as an OutputError naming its file)."""
        if self._closed:
            return
        self._closed = True
        errors = []
        try:
            parts = [(p, p.path if hasattr(p, "path") else self.dir)
                     for p in (self.state, self.diagnostics, *self.vtkhdf.values())
                     if p is not None]
            for part, path in parts:
                try:
                    part.close()
                except Exception as err:          # h5py raises OSError and RuntimeError
                    errors.append(output_error(err, getattr(err, "filename", None) or path))
        finally:
            self._lock.release()
        if errors:
            self.failed = True
            raise errors[0]

    def detach(self) -> None:
        """Hand the writer over to a process forked from this one (:mod:`.background`).

        Closes this process's descriptor of the folder's lock (the lock stays held through the
        forked process's copy) and refuses any further :meth:`write` here; :meth:`close` here
        becomes a no-op.  Call it in the parent, after the fork.
        """
        self._closed = True
        self._lock.release()

    def __enter__(self) -> OutputWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextmanager
def _damaged(path: Path, resume_time: float | None):
    """A file of a resumed folder that cannot be taken over: a SceneError naming it."""
    try:
        yield
    except (ValueError, KeyError) as err:
        if resume_time is None:
            raise
        raise SceneError(f"cannot resume: damaged or foreign file ({err}); run with "
                         "--overwrite to start afresh", str(path), "--resume", True) from None
    except OSError as err:
        if resume_time is None or err.errno in DISK_ERRORS:
            raise
        raise SceneError(f"cannot resume: damaged or foreign file "
                         f"({err.strerror or str(err).split('(')[0].strip()}); run with "
                         "--overwrite to start afresh", str(path), "--resume", True) from None
