"""Read an output folder back: for ``filvtk info``, the renderer and the dashboard.

Safe while a run is still writing the folder: every file read here is replaced atomically, but
the csv, which gets whole rows appended (a last line without its newline is ignored), and the
frame list is cut to the frames that the csv (written last for each frame) already holds.
"""

from __future__ import annotations

import math
import os
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyvista as pv

from ..errors import SceneError
from .diagnostics import read_diagnostics_csv
from .vtk_series import read_pvd

__all__ = ["RunData", "read_run"]


@dataclass
class RunData:
    """What an output folder holds.

    Attributes
    ----------
    path : the folder
    scene_text : the resolved scene (``scene.toml``), "" when absent
    times : (F,) simulated time of each frame
    diagnostics : the ``diagnostics.csv`` columns (``time`` first) as float64 arrays
    centerline_files, tube_files : the ``.vtp`` file of each frame (empty without format "pvd")
    state_path : ``state.h5`` when present
    """

    path: Path
    scene_text: str
    times: np.ndarray
    diagnostics: dict[str, np.ndarray]
    centerline_files: list[Path] = field(default_factory=list)
    tube_files: list[Path] = field(default_factory=list)
    state_path: Path | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.times)

    def frame_index(self, time: float) -> int:
        """Index of the frame nearest to simulated time ``time``."""
        if not self.n_frames:
            raise IndexError(f"{self.path} holds no frames yet")
        if not isinstance(time, (int, float, np.number)) or not math.isfinite(time):
            raise ValueError(f"frame_index(time): time is a finite number, not {time!r}")
        return int(np.argmin(np.abs(self.times - time)))

    def load_frame(self, i: int, tube: bool = False) -> pv.PolyData:
        """The centerline (or tube) of frame ``i`` (negative counts from the end).

        Raises
        ------
        SceneError
            when the folder has no ``.vtp`` series (a run without format "pvd"), or the
            frame's file is missing or damaged (the error names it).
        IndexError
            when there is no frame ``i``.
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"load_frame(i): i is a frame index (an int), not {i!r}")
        files = self.tube_files if tube else self.centerline_files
        if not files:
            kind = "tube" if tube else "centerline"
            raise SceneError(f"no {kind} series in this output folder (was 'pvd' in "
                             "output.formats?)", file=str(self.path))
        if not -len(files) <= i < len(files):
            raise IndexError(f"frame {i} out of range: {self.path} holds {len(files)} frames")
        return _read_frame(files[i], self.path)


def _read_frame(path: Path, folder: Path) -> pv.PolyData:
    """The ``.vtp`` of a frame; a one-line SceneError naming it when it is missing or damaged
    (VTK's own messages about a damaged file silenced: ours says it)."""
    from ..curvefiles import vtk_quiet

    again = f"re-run the scene into {folder} with --overwrite"
    if not path.is_file():
        raise SceneError(f"missing frame file: {again}", file=str(path))
    with vtk_quiet():
        mesh = pv.read(path)
    if not mesh.n_points:
        raise SceneError(f"damaged frame file (VTK reads no points from it): {again}",
                         file=str(path))
    return mesh


def _series(folder: Path, name: str) -> tuple[np.ndarray, list[Path]]:
    pvd = folder / f"{name}.pvd"
    if not pvd.exists():
        return np.zeros(0), []
    with _damaged(pvd):
        entries = read_pvd(pvd)
    inside = folder.resolve()
    for _, f in entries:                     # a run's frames are in its folder, nowhere else
        if not (folder / f).resolve().is_relative_to(inside):
            raise SceneError(f"damaged or foreign file: its frame file {f} is outside the "
                             "folder", file=str(pvd))
    return np.array([t for t, _ in entries]), [folder / f for _, f in entries]


@contextmanager
def _damaged(path: Path):
    """A file of the folder that cannot be read: a SceneError naming it."""
    try:
        yield
    except (ValueError, OSError) as err:
        why = "not UTF-8 text" if isinstance(err, UnicodeDecodeError) else \
            getattr(err, "strerror", None) or str(err)
        raise SceneError(f"damaged or foreign file: {why}", file=str(path)) from None


def read_run(out_dir: str | os.PathLike) -> RunData:
    """Read an output folder written by :class:`filvtk.output.OutputWriter`.

    Raises
    ------
    SceneError
        when ``out_dir`` is not a folder, holds none of ``scene.toml``, ``diagnostics.csv``,
        ``centerline.pvd``, or one of them is damaged (not UTF-8, not a number where one
        belongs, not a ``.pvd`` collection): the error names the file.
    """
    folder = Path(out_dir)
    markers = ("scene.toml", "diagnostics.csv", "centerline.pvd")
    if not folder.is_dir():
        raise SceneError("not a folder: give the output folder of a run" if folder.exists()
                         else "no such output folder", file=str(folder))
    if not any((folder / m).exists() for m in markers):
        raise SceneError("not a filvtk output folder (it has no " + ", ".join(markers) + ")",
                         file=str(folder))
    scene = folder / "scene.toml"
    scene_text = ""
    if scene.exists():
        with _damaged(scene):
            scene_text = scene.read_text(encoding="utf-8")
    csv = folder / "diagnostics.csv"
    table = {}
    if csv.exists():
        with _damaged(csv):
            table = read_diagnostics_csv(csv)
    pvd_times, centerline = _series(folder, "centerline")
    _, tube = _series(folder, "tube")
    times = table.get("time", pvd_times)
    if np.any(np.diff(times) < 0):
        raise SceneError("damaged or foreign file: its times are not in order",
                         file=str(csv if table else folder / "centerline.pvd"))
    if not table:
        table = {"time": times}
    n = len(times) if not centerline else min(len(times), len(centerline))
    if n < len(times):                       # rows without frame files (a live run's next)
        times, table = times[:n], {k: v[:n] for k, v in table.items()}
    state = folder / "state.h5"
    return RunData(folder, scene_text, np.asarray(times, dtype=float), table,
                   centerline[:n], tube[:n], state if state.exists() else None)
