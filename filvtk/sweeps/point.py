"""One point of a sweep, run where a Dask worker runs it: an ordinary ``filvtk.run``.

:func:`run_point` loads the base scene with the point's overrides, runs it into the point's
folder (the full output folder of interface section 3) and returns its row of ``sweep.csv``,
which it also writes to ``DIR/points/NNNN/point.json``: a sweep that is killed, or whose client
loses its connection, still knows on ``--resume`` which points finished.

A point whose folder holds a checkpoint continues from it (``filvtk.run(..., resume=True)``):
that is a point whose worker was killed (Dask runs it again on another worker) or a sweep
resumed after it was killed.  Restarts are exact, so the point's ``state.h5`` is bitwise the
one of an uninterrupted run.  If the resume itself fails (a checkpoint or ``state.h5`` left
unreadable), the point is run again from its start.

Inside a Dask worker the process has several threads, so the run's background writer, which
forks only from a single-threaded process (:mod:`filvtk.output.background`), writes in the
worker's own process; the worker's one task thread does the stepping and the writing.
"""

from __future__ import annotations

import csv
import json
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import SceneError, UnstableRun

__all__ = ["POINT_FILE", "FINISHED", "PointTask", "run_point", "read_point", "dask_setup"]

#: the row of a finished point, in its run folder
POINT_FILE = "point.json"

#: the statuses a resumed sweep does not run again (an unstable run would be unstable again;
#: an error may have been the disk's or the worker's, so it is retried)
FINISHED = ("done", "unstable")

EXIT_BAD_INPUT, EXIT_UNSTABLE, EXIT_OUTPUT = 2, 3, 4


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point (plain data: it is pickled to the worker).

    Attributes
    ----------
    index : the point's number
    base : the base scene file (absolute path, readable by the worker)
    overrides : dotted scene key -> value (the sweep's ``[set]`` and the point's values)
    out : the point's run folder (absolute path, on a file system the client reads too)
    """

    index: int
    base: str
    overrides: dict
    out: str


def run_point(task: PointTask) -> dict:
    """Run one point; return its row (never raises for a failed run).

    The row: ``point``, ``status`` ("done", "unstable" or "error"), ``exit_code`` (0, 3, or
    2 / 4 / 1 for a scene error at run time / an output that could not be written / anything
    else), ``message``, ``wall_s`` (this attempt, the final values and shape included),
    ``worker`` (host:pid), ``started`` and ``finished`` (its clock's time.time(), in
    point.json only), ``t_end`` and ``diagnostics`` (the last row of ``diagnostics.csv``, or
    none), and for a single closed rod ``shape`` (:mod:`.shape`: its class and numbers, from
    the last frame of ``state.h5``).
    """
    out = Path(task.out)
    start, started = time.perf_counter(), time.time()
    row = {"point": task.index, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    scene = None
    try:
        import filvtk

        out.mkdir(parents=True, exist_ok=True)
        (out / POINT_FILE).unlink(missing_ok=True)

        scene = filvtk.load_scene(task.base, overrides=task.overrides)
        message = _run(filvtk, scene, out)
        status, code = "done", 0
    except UnstableRun as err:
        status, code, message = "unstable", EXIT_UNSTABLE, str(err)
    except SceneError as err:
        status, code, message = "error", EXIT_BAD_INPUT, str(err)
    except OSError as err:
        status, code = "error", EXIT_OUTPUT
        detail = f"{err.filename}: {err.strerror}" if err.filename else (err.strerror or err)
        message = f"cannot write the output ({detail})"
    except Exception as err:          # a bug or a library's error: recorded, the sweep goes on
        status, code, message = "error", 1, f"{type(err).__name__}: {err}"
    row.update(status=status, exit_code=code, message=message)
    row.update(final_values(out, scene))
    row.update(wall_s=time.perf_counter() - start, started=started, finished=time.time())
    _write_point(out, row)
    return row


def dask_setup(worker=None) -> None:
    """Preload of a local cluster's workers: import what a point needs (numpy, scipy, h5py, the
    models, the writers, matplotlib: about a second) while the worker starts, which is while
    the client validates the points, instead of in the worker's first point."""
    import importlib

    for name in ("filvtk.simulation", "filvtk.models.kirchhoff", "filvtk.models.vortex",
                 "filvtk.models.curvature_flow", "filvtk.output.vtp", "filvtk.output.mesh",
                 "filvtk.output.h5", "filvtk.output.diagnostics", "matplotlib.figure",
                 "matplotlib.backends.backend_agg", "scipy.signal"):
        try:
            importlib.import_module(name)
        except ImportError:               # only a warm-up: the point imports what it needs
            pass


def _run(filvtk, scene, out: Path) -> str:
    """``filvtk.run`` into ``out``, from its checkpoint when there is one; the stop message.  The
    sweep owns the point's folder: what a killed or failed attempt left there is replaced."""
    if (out / "checkpoint.h5").exists():
        try:
            return filvtk.run(scene, out, resume=True, progress=False).message
        except (SceneError, OSError):     # an unreadable checkpoint or state.h5: from the start
            pass
    from ..output.folder import holds_run

    return filvtk.run(scene, out, progress=False, overwrite=bool(holds_run(out))).message


def _last_row(path: Path) -> dict[str, float] | None:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return None
    if not rows:
        return None
    return {k: float(v) for k, v in rows[-1].items() if v not in (None, "")}


def _rod_shape(out: Path, scene, t_end: float, writhe: float | None) -> dict:
    """Shape columns of a single closed rod from its frame at ``t_end`` in ``state.h5``."""
    fils = scene.data.get("filament", [])
    if (scene.model != "kirchhoff" or len(fils) != 1 or fils[0].get("periodic")
            or writhe is None):
        return {}
    try:
        import h5py
        import numpy as np

        with h5py.File(out / "state.h5", "r", locking=False) as h5:
            times = h5["time"][()]
            i = int(np.argmin(np.abs(times - t_end)))
            X = h5["X"][i, 0]
    except (OSError, KeyError):           # no "h5" in output.formats, or no frame
        return {}
    from .shape import classify

    return classify(X, writhe).columns()


def final_values(out: Path, scene) -> dict:
    """``t_end``, ``diagnostics`` (the last row of ``diagnostics.csv``) and the rod's shape."""
    last = _last_row(out / "diagnostics.csv") if scene is not None else None
    if last is None:
        return {"t_end": math.nan, "diagnostics": {}}
    t_end = last.pop("time")
    values = {"t_end": t_end, "diagnostics": last}
    values.update(_rod_shape(out, scene, t_end, last.get("writhe")))
    return values


def _write_point(out: Path, row: dict) -> None:
    from ..output import atomic_write_text

    try:
        atomic_write_text(out / POINT_FILE, json.dumps(row, indent=1) + "\n", fsync=False)
    except OSError:                       # the row still reaches the client
        pass


def read_point(folder: Path) -> dict | None:
    """The row a finished attempt left in ``folder/point.json`` (None: none, or unreadable)."""
    try:
        return json.loads((Path(folder) / POINT_FILE).read_text())
    except (OSError, ValueError):
        return None
