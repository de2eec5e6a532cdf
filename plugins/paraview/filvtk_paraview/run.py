"""The simulation behind the "filvtk Simulation" source: scene, overrides, frame cache.

:class:`SceneRun` knows the scene file, the property values the user set, the scene they
resolve to, the :class:`~filvtk.simulation.Simulation` and every frame computed, by step.
It is plain Python (no VTK), so its rules are tested without ParaView:

- **Values.** The first value ParaView pushes for a property is its XML default (ParaView
  pushes every property when it creates the source): it is not the user's.  A later value is
  the user's, unless it equals the scene file's own value (then the property follows the
  scene, also when another scene file is chosen).  The user's values that differ from the
  scene file's are its overrides (:func:`.properties.overrides`).
- **Frames.** Frames are cached by step (adaptive steps, ``time.dt = "auto"``, which land
  on the output times: by time in units of the output interval, the steps being unknown).
  A change of the resolved scene restarts the run from t = 0, except a change of
  ``time.end`` alone: the frames already computed are kept and the run continues from the
  state reached (unless a shorter end needs a frame that was never computed: then it
  restarts).
"""

from __future__ import annotations

import math

from filvtk import load_scene
from filvtk.errors import SceneError, UnstableRun
from filvtk.scene import without_end
from filvtk.schema import allows
from filvtk.simulation import Simulation, check_steps

from .properties import overrides, scene_properties, scene_values

__all__ = ["SceneRun", "Failed", "TIME_TOL"]

TIME_TOL = 1e-9                     # relative tolerance when a requested time picks a frame
#: output frames a source offers at most (every one is a time in the pipeline: a million take
#: 0.3 s to list, and their keys and times 60 MB)
MAX_FRAMES = 10**6
ERROR, WARNING = "error", "warning"


class Failed(Exception):
    """Why there is no output (a message for ParaView's output window)."""


class SceneRun:
    """A scene file, the values set on its properties, and the run they make.

    Parameters
    ----------
    callbacks : the simulation's callbacks (the source's progress)
    stop : polled between steps; True stops the computation there (ParaView's abort)
    """

    def __init__(self, callbacks=(), stop=None):
        self.callbacks, self.stop = list(callbacks), stop
        self.path = ""
        self.user: dict[str, list] = {}       # property -> elements the user set
        self._pushed: set[str] = set()         # properties whose XML default came already
        self._pending: dict[str, list] = {}    # a per-filament property being pushed
        self.own: dict[str, list] = {}         # the scene file's values, no overrides
        self.model = ""                        # the scene file's model
        self.frames_computed = self.runs_started = 0
        self.stale = True
        self.ignored: list[str] = []           # user values of properties the model lacks
        self.notes: list[str] = []             # warnings for the user, taken by the caller
        self._forget()

    # --- values ----------------------------------------------------------------------------
    def set_path(self, path: str) -> bool:
        """The scene file; True when it changed."""
        if path == self.path:
            return False
        self.path, self.stale = path, True
        return True

    def set_value(self, name: str, elements) -> bool:
        """A property value pushed by ParaView (its element list); True when it changes the
        property's value."""
        elements = list(elements)
        if name not in self._pushed:
            self._pushed.add(name)             # its XML default, at the source's creation
            return False
        before = self.user.get(name, self.own.get(name))
        if self.own.get(name) == elements:
            self.user.pop(name, None)
        else:
            self.user[name] = elements
        changed = elements != before
        self.stale = self.stale or changed
        return changed

    def clear_value(self, name: str) -> None:
        """A per-filament property is pushed: ``clear`` then one :meth:`append_value` each."""
        self._pending[name] = []

    def append_value(self, name: str, value) -> bool:
        self._pending.setdefault(name, []).append(value)
        return self.set_value(name, self._pending[name])

    def value(self, name: str, default=None):
        """The value a property has (the user's, else the scene file's), first element."""
        values = self.user.get(name) or self.own.get(name)
        return values[0] if values else default

    @property
    def overridden(self) -> list[str]:
        """The properties whose value overrides the scene file's."""
        view = {p.name for p in scene_properties() if p.view}
        return [n for n in self.user if n in self.own and n not in view]

    @property
    def kept(self) -> list[str]:
        """The properties whose value the panel keeps, the user's: the overrides and the
        display's own (Tube Radius), which overrides nothing of the scene."""
        return [n for n in self.user if n in self.own]

    def restart(self) -> None:
        """Forget every frame; the next :meth:`refresh` reads the scene file again."""
        self._forget()
        self.stale = True

    # --- the scene -------------------------------------------------------------------------
    def _forget(self) -> None:
        """Drop the simulation and every cached frame."""
        self.scene = self.sim = self._iter = None
        self.cache: dict = {}
        self.steps: list[int] = []
        self.times: list[float] = []
        self.problem = ""
        self.ended = None               # (level, why) when the run cannot go further

    def refresh(self) -> None:
        """Read the scene file again with the overrides; keep, extend or restart the run."""
        self.stale = False
        if not self.path:
            self._forget()
            self.own, self.model = {}, ""
            self.problem = "choose a scene file (property SceneFile)"
            return
        try:
            own_scene = load_scene(self.path)
        except SceneError as err:
            self._forget()
            self.own, self.model, self.problem = {}, "", str(err)
            return
        self.own, self.model = scene_values(own_scene), own_scene.model
        self.user = {n: v for n, v in self.user.items() if self.own.get(n) != v}
        for p in scene_properties():          # a display value is no override: checked here
            value = self.user.get(p.name)
            if p.view and value is not None and not allows(p.spec, value[0]):
                self.notes.append(f"{p.name} = {value[0]!r}: not a value {p.key} allows; the "
                                  f"scene file's {self.own[p.name][0]:g} is used")
                del self.user[p.name]
        ignored = sorted(n for n in self.user if n not in self.own)
        if ignored != self.ignored:
            self.ignored = ignored
            if ignored:
                owners = {p.name: p.models for p in scene_properties()}
                self.notes.append("ignored (not for this scene's model "
                                  f"{own_scene.model!r}): " + ", ".join(
                                      f"{n} (model {' or '.join(owners[n])})"
                                      for n in ignored))
        try:
            changes = overrides(own_scene, self.own, self.user)
            scene = load_scene(self.path, overrides=changes) if changes else own_scene
        except SceneError as err:
            self._forget()
            self.problem = str(err)
            return
        self._adopt(scene)

    def _adopt(self, scene) -> None:
        if self.sim is not None and not self.problem:
            if scene.data == self.scene.data:
                return
            try:
                if without_end(scene.data) == without_end(self.scene.data) and \
                        self._extend(scene):
                    return
            except SceneError as err:     # the new time.end: too many steps or frames
                self._forget()
                self.problem = str(err)
                return
        self._start(scene)

    @staticmethod
    def _outputs(sim: Simulation, scene) -> tuple[list, list[float]]:
        """(the cache keys, the times) of ``scene``'s output frames (see :meth:`_key`).

        Raises
        ------
        SceneError
            for more steps than a run may take, or more than :data:`MAX_FRAMES` frames
        """
        check_steps(scene)                # a new time.end has not been through a Simulation
        every, end = scene.output.every, scene.end
        if not sim.adaptive:              # the lengths of the lists below
            count = math.ceil(scene.steps / sim.steps_per_frame) + 1
        else:
            last = math.floor(end / every + 1e-9)
            count = last + 1 + (end - last * every > TIME_TOL * end)
        if count > MAX_FRAMES:
            raise SceneError(f"{count} output frames (time.end / output.every), more than the "
                             f"{MAX_FRAMES:.0e} a ParaView source offers; increase "
                             "output.every (property Interval) or decrease time.end",
                             scene.path, "output.every", every)
        if not sim.adaptive:
            every, total = sim.steps_per_frame, scene.steps
            steps = [*range(0, total, every), total]
            return steps, [s * sim.dt for s in steps]
        times = [k * every for k in range(math.floor(end / every + 1e-9) + 1)]
        if end - times[-1] > TIME_TOL * end:
            times.append(end)
        return [round(t / every, 6) for t in times], times

    def _key(self, frame):
        """The cache key of a frame: its step, or with adaptive steps its time in output
        intervals (the same for the same time whatever ``time.end``: 4.6 for t = 0.23 at
        every 0.05)."""
        if not self.sim.adaptive:
            return frame.step
        return round(frame.time / self.scene.output.every, 6)

    def _extend(self, scene) -> bool:
        """Another ``time.end`` for the same run: keep it if every output frame of the new end
        is cached or still ahead (True), else False (the caller restarts)."""
        sim = self.sim
        keys, times = self._outputs(sim, scene)
        ahead = sim.time * (1.0 - TIME_TOL)
        if not all(k in self.cache or t >= ahead for k, t in zip(keys, times, strict=True)):
            return False
        sim.extend(scene)                   # its steps (or dt_min) follow, as on a resume
        self.scene = scene
        self.steps, self.times = keys, times
        if self._iter is not None:
            self._iter.close()
        if self.ended is None or (self.ended[0] == WARNING and not sim.message):
            self.ended = None
            self._iter = sim.frames() if sim.step < sim.total_steps else None
        return True

    def _start(self, scene) -> None:
        """A new simulation of ``scene`` from t = 0 (frame 0 not yet computed)."""
        self._forget()
        try:
            self.sim = Simulation(scene, progress=False, callbacks=self.callbacks,
                                  stop=self.stop)
        except SceneError as err:
            self.problem = str(err)
            return
        try:
            self.steps, self.times = self._outputs(self.sim, scene)
        except SceneError as err:
            self._forget()
            self.problem = str(err)
            return
        self.scene = scene
        self._iter = self.sim.frames()

    # --- frames ----------------------------------------------------------------------------
    def index(self, t: float | None) -> int:
        """The output frame shown at time t: the last one at or before it."""
        if t is None:
            return 0
        tol = TIME_TOL * max(1.0, abs(t))
        return max(0, sum(1 for time in self.times if time <= t + tol) - 1)

    def frames(self, index: int) -> list:
        """The cached frames of the output times up to ``index``."""
        return [self.cache[s] for s in self.steps[:index + 1] if s in self.cache]

    def compute_to(self, index: int) -> tuple[int, tuple[str, str] | None]:
        """Compute frames until output ``index`` is cached; (the index of the frame to show,
        a (level, message) to report or None).

        When the run cannot reach it (aborted, unstable, ended by the physics) the last frame
        reached is shown, with a message saying why.

        Raises
        ------
        Failed
            when there is no frame at all to show.
        """
        if self.problem:
            raise Failed(self.problem)
        target = self.steps[index]
        if target not in self.cache and not self.cache and self._iter is not None:
            self.runs_started += 1
        aborted = False
        while target not in self.cache and self._iter is not None:
            if self.stop is not None and self.stop():
                aborted = True
                break
            try:
                frame = next(self._iter)
            except StopIteration:
                if self.sim.stopped:                    # aborted before its next step
                    aborted = self._continue_later()
                    break
                self._iter = None
                self.ended = (WARNING, f"the run stopped at {self.sim.message or 'its end'}")
                break
            except (UnstableRun, SceneError) as err:     # SceneError: the first steps fail
                self._iter, self.ended = None, (ERROR, str(err))
                break
            if self.sim.stopped:                        # the aborted state: no output time
                aborted = self._continue_later()
                break
            key = self._key(frame)
            if key not in self.cache:
                self.cache[key] = frame
                self.frames_computed += 1
        if target in self.cache:
            return index, None
        shown = max((i for i, s in enumerate(self.steps[:index + 1]) if s in self.cache),
                    default=None)
        if shown is None:
            raise Failed(self.ended[1] if self.ended else "interrupted")
        if aborted:
            return shown, (WARNING, f"aborted at t = {self.sim.time:.6g} (step "
                           f"{self.sim.step}); showing t = {self.times[shown]:.6g}; asking "
                           "for another time continues from the state reached")
        level, why = self.ended or (WARNING, "the run stopped")
        return shown, (level, f"no frame at t = {self.times[index]:.6g}: {why}; showing "
                       f"the last one, t = {self.times[shown]:.6g}")

    def _continue_later(self) -> bool:
        """After an abort: the frames from the state reached come from a new frames() call."""
        self._iter.close()
        self._iter = self.sim.frames()
        return True
