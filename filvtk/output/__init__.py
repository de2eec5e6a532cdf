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
per-file fsync.  Per frame the writer costs about 2 ms for one 256-node filament (16 sides),
linear in the number of nodes; writing goes through no VTK object (VTK and pyvista are not
imported; VTKHDF is written with h5py).

One writer per folder: the writer holds an exclusive lock on ``DIR/.filvtk.lock`` from its
start to :meth:`OutputWriter.close` (:mod:`.lock`); a second writer waits up to 10 s for it,
then fails with a SceneError.

``filvtk run`` does not write in its own process: it builds the OutputWriter (so bad folders and
formats, and the truncation of a resumed run, happen before the first step), then hands it to a
child process, :class:`~.background.BackgroundWriter`, which writes the frames and checkpoints
the run sends it, in order, while the run steps on (:mod:`.background`; on the clover this takes
the files, the checkpoints and matplotlib's import, 0.64 s of 5.65 s, off the stepping's path;
the run still waits for the final plot).  ``FILVTK_BACKGROUND_OUTPUT=0`` writes in the run's
process instead.
"""

from __future__ import annotations

import importlib
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import SceneError
from .atomic import atomic_path, atomic_write_bytes, atomic_write_text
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
    resume_time : for a resumed run, the simulated time of the checkpoint: the frames already in
        the folder with time <= resume_time (+1e-9) are kept, the later ones dropped (``.pvd``
        entries and their files, ``state.h5`` rows, csv rows), and new frames are appended.
        None (a new run) drops every frame a previous run left in the folder.
    fsync : also fsync every ``.vtp`` and ``.pvd`` before its rename (durable against power
        loss frame by frame; costs 0.3 to 5 ms per file).  ``state.h5`` and the csv are fsynced
        at close either way.
    lock_timeout : seconds to wait for another writer of the same folder to close (see
        :mod:`.lock`: the folder is locked from here until :meth:`close`)

    Raises
    ------
    SceneError
        ``key="--out"`` when the folder cannot be created or written, or another run still
        writes it after ``lock_timeout`` seconds; ``key="output.formats"`` for an unknown
        format.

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
                 lock_timeout: float = 10.0):
        unknown = [f for f in formats if f not in FORMATS]
        if unknown:
            raise SceneError(f"unknown output format {unknown[0]!r}; allowed: "
                             + ", ".join(repr(f) for f in FORMATS),
                             key="output.formats", value=list(formats))
        from .diagnostics import DiagnosticsWriter

        self.dir = Path(out_dir)
        self.formats = tuple(formats)
        self.scene_text, self.version = scene_text, version
        self.tube_radius, self.tube_sides = tube_radius, tube_sides
        self.fsync = fsync
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            self._lock = FolderLock(out_dir, lock_timeout)
            try:
                atomic_write_text(self.dir / "scene.toml", scene_text)
                self._setup_series(resume_time)
                self._setup_state(resume_time)
                self.diagnostics = DiagnosticsWriter(self.dir, resume_time)
            except BaseException:
                self._lock.release()
                raise
        except OSError as err:
            raise SceneError(f"cannot create or write the output folder "
                             f"({err.strerror or err})", key="--out", value=str(out_dir)) from err
        times = [row["time"] for row in self.diagnostics.rows]
        self.last_time = max(times, default=-math.inf)
        self.n_frames = len(times)
        self._closed = False

    def _setup_series(self, resume_time: float | None) -> None:
        from .vtp import VTPSeries

        wanted = "pvd" in self.formats
        self.centerline = self.tube = None
        for name in ("centerline", "tube"):
            if wanted or (self.dir / f"{name}.pvd").exists():    # truncate stale ones too
                series = VTPSeries(self.dir, name, resume_time, self.fsync)
                setattr(self, name, series if wanted else None)
        self.vtkhdf = {}
        for name in ("centerline", "tube"):
            path = self.dir / f"{name}.vtkhdf"
            if "vtkhdf" in self.formats:
                from .vtkhdf import VTKHDFSeries

                self.vtkhdf[name] = VTKHDFSeries(path, resume_time)
            elif resume_time is None:
                path.unlink(missing_ok=True)

    def _setup_state(self, resume_time: float | None) -> None:
        from .h5 import truncate_state

        self.state = None
        path = self.dir / "state.h5"
        self._state_append = resume_time is not None and path.exists()
        if self._state_append:
            truncate_state(path, resume_time)
        elif resume_time is None:
            path.unlink(missing_ok=True)

    def write(self, frame: Frame) -> bool:
        """Write one frame to every format; return False (and write nothing) for a frame whose
        time is not after the last one written (a resumed run re-emitting its start frame)."""
        from ..mesh import centerline_mesh, tube_mesh
        from .vtp import TIME_TOL

        if self._closed:
            raise RuntimeError("OutputWriter.write after close()")
        if frame.time <= self.last_time + TIME_TOL:
            return False
        frame.resolve()
        if self.centerline is not None or self.vtkhdf:
            center = centerline_mesh(frame)
            tube = tube_mesh(center, frame, self.tube_radius, self.tube_sides)
            for name, mesh in (("centerline", center), ("tube", tube)):
                if self.centerline is not None:
                    getattr(self, name).write(mesh, frame.time)
                if name in self.vtkhdf:
                    self.vtkhdf[name].write(mesh, frame.time)
        if "h5" in self.formats:
            if self.state is None:
                from .h5 import StateWriter, state_fields

                self.state = StateWriter(self.dir / "state.h5", self.scene_text, self.version,
                                         len(frame.filaments), len(frame.filaments[0]["X"]),
                                         state_fields(frame), append=self._state_append)
            self.state.write(frame)
        self.diagnostics.write(frame)
        self.last_time = frame.time
        self.n_frames += 1
        return True

    def close(self) -> None:
        """Close (and fsync) ``state.h5`` and the csv, write ``diagnostics.png``, close the
        VTKHDF files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.state is not None:
                self.state.close()
            self.diagnostics.close()
            for series in self.vtkhdf.values():
                series.close()
        finally:
            self._lock.release()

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
