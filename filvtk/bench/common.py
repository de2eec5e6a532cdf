"""What both benchmarks share: a timed run of a scene, observed orders, JSON and figures.

Wall time here is the time of the stepping only: building the simulation (the initial
equal-arclength resampling), computing the quantity of interest and writing output are timed
separately or not at all.  Short runs are repeated from the saved initial state (an exact
restart) and the fastest repetition is kept, which removes most of the noise of a shared
machine.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RunEnded, SceneError, UnstableRun
from ..simulation import CHECK_EVERY, Simulation

__all__ = ["Run", "build", "march", "timed_run", "record", "verdict_of",
           "cached_initial_curves", "observed_order", "write_json", "pyplot", "save",
           "scene_or_error"]

#: repeat a run until this much stepping time has been measured (at most MAX_REPEATS runs)
MIN_TIMED, MAX_REPEATS = 0.3, 5


@dataclass
class Run:
    """Outcome of one timed run.

    ``status`` is ``"ok"`` (reached the target step), ``"ended"`` (the physics ended it
    cleanly, ``message`` says why) or ``"unstable"`` (UnstableRun: a missing point).
    ``wall`` is the fastest stepping time over the repetitions, ``setup`` the time to build
    the simulation.
    """

    sim: Simulation
    status: str
    message: str
    steps: int
    wall: float
    setup: float
    repeats: int = 1
    probe: object = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status != "unstable"

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.wall if self.wall > 0 else math.nan

    def summary(self) -> dict:
        """JSON-ready fields (no arrays)."""
        return {"status": self.status, "message": self.message, "steps_taken": self.steps,
                "wall": self.wall, "setup": self.setup, "repeats": self.repeats}


@contextlib.contextmanager
def cached_initial_curves() -> Iterator[dict]:
    """Within the block, every initial curve (filament spec, N, scene file) is resampled once.

    A sweep builds the same initial curve for every dt and scheme; its equal-arclength
    resampling (not part of the measured stepping) would otherwise dominate the benchmark's
    own run time.  Curve files are always read again.  Yields a dict: the first (uncached)
    resampling time in seconds per (shape, N).
    """
    from .. import shapes

    original, cache, seconds = shapes.initial_curve, {}, {}

    def cached(spec, n, scene_path=None):
        if spec.shape == "file":              # the file may change between runs
            return original(spec, n, scene_path)
        key = (repr(spec), int(n), scene_path)
        if key not in cache:
            t0 = time.perf_counter()
            cache[key] = original(spec, n, scene_path)
            seconds[f"{spec.shape} N={n}"] = time.perf_counter() - t0
        return cache[key]

    shapes.initial_curve = cached
    try:
        yield seconds
    finally:
        shapes.initial_curve = original


def build(scene, tail_limit: float | None = None) -> tuple[Simulation, float]:
    """A Simulation of ``scene`` (no progress bar) and the seconds it took to build.

    ``tail_limit``: the explicit Cartesian baseline's resolution guard for this simulation
    (from its first check on), instead of the class default.
    """
    from ..models.baselines import Cartesian

    t0 = time.perf_counter()
    default = Cartesian.tail_limit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")           # e.g. DispersiveSchemeWarning: measured here
        try:
            if tail_limit is not None:
                Cartesian.tail_limit = tail_limit
            sim = Simulation(scene, progress=False)
        finally:
            Cartesian.tail_limit = default
    if tail_limit is not None and isinstance(sim.model, Cartesian):
        sim.model.tail_limit = tail_limit
    return sim, time.perf_counter() - t0


def march(sim: Simulation, target: int, probe: Callable[[Simulation], object] | None = None
          ) -> float:
    """Step ``sim`` to step ``target`` as :class:`Simulation` does; return the stepping time.

    ``model.check`` runs every CHECK_EVERY steps (as in a real run) and may raise
    UnstableRun or RunEnded.  ``probe(sim)``, if given, runs after every step; its time is
    not counted.
    """
    stepper, model, dt = sim.stepper, sim.model, sim.dt
    if probe is None:
        t0 = time.perf_counter()
        sim.advance(target)     # the loop of Simulation.frames(), without frames
        return time.perf_counter() - t0
    wall = 0.0
    with np.errstate(all="ignore"):
        while stepper.nsteps < target:
            t0 = time.perf_counter()
            stepper.step()
            wall += time.perf_counter() - t0
            if stepper.nsteps % CHECK_EVERY == 0 or stepper.nsteps == target:
                t0 = time.perf_counter()
                model.check(sim.time, stepper.u, dt)
                wall += time.perf_counter() - t0
            probe(sim)
    return wall


def timed_run(scene, target: int | None = None,
              probe: Callable[[], Callable[[Simulation], object]] | None = None,
              tail_limit: float | None = None,
              min_time: float = MIN_TIMED, max_repeats: int = MAX_REPEATS) -> Run:
    """Build ``scene`` and step it to ``target`` (default: its end), timed.

    ``probe`` makes a fresh per-step probe (see :func:`march`) for each repetition; the last
    one (its repetitions are identical) is returned in ``Run.probe``.  ``tail_limit``: the
    explicit baseline's resolution guard (:func:`build`).  A run shorter than ``min_time``
    is repeated from the initial state, up to ``max_repeats`` runs, and the fastest is kept.
    The model's invariants (:mod:`filvtk.guards`) are checked on the first and the last
    frame, untimed, as a run with those frames checks them: a run whose end breaks one (e.g.
    a frame that no longer closes at too large a dt) is unstable, not a result.
    """
    sim, setup = build(scene, tail_limit)
    target = sim.total_steps if target is None else target
    start = sim.state_dict()
    guard = sim.guard.copy()
    walls, status, message, p = [], "ok", "", None
    try:
        with np.errstate(all="ignore"):
            guard.check(sim.frame())
    except UnstableRun as err:
        return Run(sim, "unstable", str(err), 0, 0.0, setup, 0, p)
    while len(walls) < max_repeats and (not walls or sum(walls) < min_time):
        if walls:
            sim.load_state(start)             # exact restart: the same run again
        p = probe() if probe is not None else None
        t0 = time.perf_counter()
        try:
            walls.append(march(sim, target, p))
            if len(walls) == 1:               # the repetitions are the same run
                with np.errstate(all="ignore"):
                    guard.check(sim.frame())
        except RunEnded as end:
            walls.append(time.perf_counter() - t0)
            status, message = "ended", str(end)
        except UnstableRun as err:
            return Run(sim, "unstable", str(err), sim.step, time.perf_counter() - t0, setup,
                       len(walls) + 1, p)
    return Run(sim, status, message, sim.step, min(walls), setup, len(walls), p)


def record(scene, quantities, tail_limit: float | None = None) -> dict:
    """Run ``scene`` frame by frame.

    Returns {"status", "message", "time", "steps", "wall", "setup", "t": frame times, and one
    array per key of ``quantities(frame)``}.  status: "ok" (reached the end), "ended" (a clean
    early stop, e.g. extinction; the state at the stop is the last row), "unstable"
    (UnstableRun; ``message`` is its one line).
    """
    sim, setup = build(scene, tail_limit)
    rows: list[dict] = []
    status, message = "ok", ""
    with np.errstate(all="ignore"):              # blow-ups are measured here, on purpose
        try:
            for frame in sim.frames():
                rows.append({"t": frame.time, **quantities(frame)})
        except UnstableRun as err:
            status, message = "unstable", str(err)
        if sim.message:
            status, message = "ended", sim.message
            if not rows or rows[-1]["t"] < sim.time:
                frame = sim.frame()
                rows.append({"t": frame.time, **quantities(frame)})
    out = {k: np.array([r[k] for r in rows], dtype=float) for k in (rows[0] if rows else ["t"])}
    return {"status": status, "message": message, "time": sim.time, "steps": sim.step,
            "wall": sim.wall_time, "setup": setup, **out}


def verdict_of(checks: dict) -> str:
    """"pass" when there are checks and all hold, else "fail"."""
    return "pass" if checks and all(checks.values()) else "fail"


def scene_or_error(make: Callable[[], object]) -> tuple[object | None, str]:
    """(scene, "") or (None, the SceneError's one line) when the settings are not allowed."""
    try:
        return make(), ""
    except SceneError as err:
        return None, str(err)


# --- analysis -----------------------------------------------------------------------------------
def observed_order(dts, errors, floor: float = 0.0, points: int = 2) -> float:
    """Slope of log(error) against log(dt) over the ``points`` smallest dt whose error is
    finite and above 10 * ``floor`` (the error level the reference or the grid allows).

    NaN when fewer than two such points exist, or when the error does not decrease with dt
    there (no convergence: e.g. a scheme going unstable as dt shrinks).
    """
    dts, errors = np.asarray(dts, dtype=float), np.asarray(errors, dtype=float)
    keep = np.isfinite(errors) & (errors > max(10.0 * floor, 1e-300))
    order = np.argsort(dts[keep])[:points]
    x, y = np.log(dts[keep][order]), np.log(errors[keep][order])
    if x.size < 2 or np.ptp(x) == 0:
        return math.nan
    slope = float(np.polyfit(x, y, 1)[0])
    return slope if slope > 0 else math.nan


# --- output -------------------------------------------------------------------------------------
def _plain(obj):
    """JSON-ready copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: Path, data: dict) -> str:
    """Write ``data`` as indented JSON (NaN and inf as null); return the text."""
    text = json.dumps(_plain(data), indent=2)
    Path(path).write_text(text + "\n")
    return text


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path) -> Path:
    """Save and close a figure (PNG, 120 dpi)."""
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    return Path(path)
