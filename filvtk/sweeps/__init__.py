"""Parameter sweeps on dask.distributed (interface section 6; ``filvtk sweep``).

::

    result = filvtk.sweep("examples/sweeps/michell.toml", out="out/michell")
    result.rows[0]["shape"], result.table, result.phase

The pieces: :mod:`.spec` (the sweep file, its points, their validation), :mod:`.engine` (the
Dask cluster, the tasks, the progress bar), :mod:`.point` (one point as an ordinary run, on a
worker), :mod:`.shape` (the rod's shape classes), :mod:`.table` (``sweep.csv``) and
:mod:`.plot` (``phase.png``).  The sweep folder::

    DIR/sweep.toml         the resolved sweep (base, mode, parameters, set, every point)
    DIR/points/NNNN/       one ordinary run folder per point (+ point.json: its row)
    DIR/sweep.csv          one row per point
    DIR/phase.png          the phase diagram (two parameters)

Every point's scene and model are built before anything runs.  Workers and the client must see
the base scene and ``DIR`` under the same paths (one machine, or a shared file system).
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SceneError

__all__ = ["sweep", "SweepResult"]

POINTS = "points"
RESOLVED = "sweep.toml"


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    name : the sweep's name
    out : the sweep folder
    rows : one dict per point, in point order (the flat rows of ``sweep.csv``, as values)
    skipped : points a ``--resume`` found finished and did not run again
    wall_s : seconds from waiting for the cluster (a local one starts while the points are
        validated) to the last row
    table, phase : ``sweep.csv`` and ``phase.png`` (None when not drawn)
    """

    name: str
    out: Path
    rows: list[dict]
    skipped: int = 0
    wall_s: float = 0.0
    table: Path | None = None
    phase: Path | None = None
    counts: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One line: the points by status, the time, the folder."""
        parts = ", ".join(f"{n} {s}" for s, n in self.counts.items() if n)
        skipped = f" ({self.skipped} finished before)" if self.skipped else ""
        return (f"{self.name}: {len(self.rows)} points: {parts}{skipped} in {self.wall_s:.1f} s "
                f"-> {self.out}")


def _occupied(out: Path) -> SceneError:
    return SceneError("holds a sweep already: --resume continues it, --overwrite starts it "
                      "again", key="--out", value=str(out))


def _prepare(out: Path, text: str, resume: bool, overwrite: bool) -> None:
    """Check ``out`` against ``--resume`` / ``--overwrite`` and write the resolved sweep."""
    from ..output import atomic_write_text
    from ..output.folder import refuse_run_folder
    from .spec import tomllib
    from .table import TABLE

    refuse_run_folder(out)
    resolved = out / RESOLVED
    if resolved.exists():
        if resume:
            try:
                same = tomllib.loads(resolved.read_text()) == tomllib.loads(text)
            except (OSError, ValueError):
                same = False
            if not same:
                raise SceneError(f"{resolved} is a different sweep (its base scene, parameters "
                                 "or set differ); run it into another --out, or --overwrite",
                                 key="--resume", value=True)
        elif overwrite:
            shutil.rmtree(out / POINTS, ignore_errors=True)
            for name in (TABLE, "phase.png"):
                (out / name).unlink(missing_ok=True)
        else:
            raise _occupied(out)
    elif resume:
        raise SceneError(f"nothing to resume: no {RESOLVED} there", key="--out",
                         value=str(out))
    try:
        (out / POINTS).mkdir(parents=True, exist_ok=True)
        atomic_write_text(resolved, text, fsync=False)
    except OSError as err:
        raise SceneError(f"cannot create or write the sweep folder ({err.strerror or err})",
                         key="--out", value=str(out)) from None


def sweep(path: str | Path, out: str | Path | None = None, *, scheduler: str | None = None,
          workers: int | None = None, resume: bool = False, overwrite: bool = False,
          overrides: dict | None = None, progress: bool | None = None) -> SweepResult:
    """Run every point of a sweep file on dask.distributed (what ``filvtk sweep`` does).

    Parameters
    ----------
    path : the sweep file (see :mod:`filvtk.sweeps.spec`)
    out : the sweep folder (default: ``out/<name>``)
    scheduler : ``tcp://HOST:PORT`` of a running Dask scheduler; None: a local cluster
    workers : local cluster: worker processes (default: one per core; at most
        :data:`.engine.WORKERS_PER_CORE` per core); with ``scheduler``: how many workers to wait
        for (default 1); either way no more than the points (:func:`.engine.worker_count`)
    resume : continue the sweep in ``out``: finished points (done, unstable) are kept, the
        others continue from their checkpoints
    overwrite : start again in a folder that holds a sweep (its points are deleted); a folder
        that holds a run is refused either way
    overrides : dotted scene keys -> values for every point (``--set``)
    progress : progress bar on stderr (default: when stderr is a terminal)

    Returns
    -------
    SweepResult

    Raises
    ------
    SceneError
        A mistake in the sweep file or in a point (:class:`.spec.PointError`: nothing has run),
        or an unusable ``out``, ``--scheduler`` or ``--resume``.
    MissingDask
        dask.distributed is not installed.
    """
    from ..output.folder import refuse_run_folder
    from .engine import check_scheduler, require_dask, worker_count
    from .spec import load_sweep

    require_dask()
    if scheduler is not None:
        check_scheduler(scheduler)                   # at once, not after connecting fails
    plan = load_sweep(path, overrides)
    workers = worker_count(workers, scheduler, len(plan.points))   # before any cluster starts
    out = Path(out if out is not None else Path("out") / plan.name).resolve()
    refuse_run_folder(out)                             # before any cluster starts
    if (out / RESOLVED).exists() and not (resume or overwrite):
        raise _occupied(out)
    try:
        return _sweep(plan, out, scheduler, workers, resume, overwrite, progress)
    except KeyboardInterrupt as err:      # whether a folder says what ran (for the message)
        err.sweep_folder = out if (out / RESOLVED).exists() else None
        raise


def _sweep(plan, out: Path, scheduler, workers, resume, overwrite, progress) -> SweepResult:
    """:func:`sweep` once its arguments are checked: the points validated and run."""
    from .engine import Connecting
    from .plot import plottable
    from .spec import validate

    with contextlib.ExitStack() as stack:
        hashes = validate(plan, plan.points[:1])     # most mistakes show in the first point
        # a fresh sweep starts its cluster now, while the other points are validated
        early = None if resume else stack.enter_context(Connecting(scheduler, workers))
        hashes += validate(plan, plan.points[1:])
        if plottable(plan):                          # matplotlib, while the points run
            _Thread(_import_matplotlib)
        if early is not None:                        # a cluster out of reach writes nothing
            early.client()
        result = _run(plan, out, hashes, resume, overwrite, progress,
                      lambda: early or stack.enter_context(Connecting(scheduler, workers)))
        phase = _Thread(_phase, result.out, plan, result.rows)   # while the cluster closes
    result.phase = phase.result()
    return result


class _Thread(threading.Thread):
    """``fn(*args)`` in a thread started at once; :meth:`result` waits for it and returns its
    value, or raises what it raised."""

    def __init__(self, fn, *args):
        super().__init__(daemon=True, name="filvtk-sweep")
        self._call, self._value, self._error = (fn, args), None, None
        self.start()

    def run(self) -> None:
        fn, args = self._call
        try:
            self._value = fn(*args)
        except BaseException as err:      # noqa: B036 (raised in the caller's thread)
            self._error = err

    def result(self):
        self.join()
        if self._error is not None:
            raise self._error
        return self._value


def _import_matplotlib() -> None:
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def _run(plan, out: Path, hashes, resume, overwrite, progress, connection) -> SweepResult:
    """The resolved sweep written; the points not finished run on ``connection().client()``;
    the table."""
    from .engine import execute
    from .point import FINISHED, PointTask, read_point
    from .spec import to_toml
    from .table import flat_row, write_table

    _prepare(out, to_toml(plan.resolved(hashes)), resume, overwrite)
    folders = {p.index: out / POINTS / p.label for p in plan.points}
    rows: dict[int, dict] = {}
    if resume:
        for i, folder in folders.items():
            row = read_point(folder)
            if row is not None and row.get("status") in FINISHED and row.get("point") == i:
                rows[i] = row
    skipped = len(rows)
    tasks = [PointTask(p.index, str(plan.base), p.overrides, str(folders[p.index]))
             for p in plan.points if p.index not in rows]

    def on_row(row: dict) -> None:
        rows[row["point"]] = row
        write_table(out, plan, rows)

    show = sys.stderr.isatty() if progress is None else progress
    start = time.perf_counter()
    if tasks:
        execute(connection().client(), tasks, on_row, plan.name, show, initial=skipped,
                failed=sum(r["status"] != "done" for r in rows.values()))
    table = write_table(out, plan, rows)
    flat = [flat_row(plan, rows[i]) for i in sorted(rows)]
    result = SweepResult(plan.name, out, flat, skipped, time.perf_counter() - start, table)
    result.counts = {s: sum(r["status"] == s for r in flat) for s in ("done", "unstable", "error")}
    return result


def _phase(out: Path, plan, flat: list[dict]) -> Path | None:
    from .plot import PHASE, phase_plot, plottable

    if not plottable(plan):
        return None
    from .. import load_scene

    physics = load_scene(plan.base, overrides=plan.points[0].overrides).data.get("physics")
    return phase_plot(out / PHASE, plan, flat, physics)
