"""The simulation loop: scene -> model -> stepper -> frames; checkpoints, guards, progress.

``Simulation(scene).frames()`` yields one :class:`~filvtk.frame.Frame` per output time.
``run(scene, out)`` is what ``filvtk run`` does: frames to the writers, checkpoints, resume.
"""

from __future__ import annotations

import copy
import gc
import hashlib
import math
import os
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import jit
from .errors import OutputError, RunEnded, SceneError, UnstableRun
from .events import Dispatch, ProgressBar
from .frame import Frame
from .guards import Guard
from .models.base import CHECK_EVERY
from .scene import Scene, check_made, without_end
from .schema import Shown
from .timesteppers import Stepper, variable_step_of
from .timesteppers.variable_step import TOLERANCE_NOT_MET


def validate(scene) -> Simulation:
    """Everything :func:`run` does before it writes anything (``filvtk validate``): read and
    resample the curves, check their resolution and the memory, build the model and its
    effects, evaluate the initial right-hand side, check the initial state and its first frame
    (:meth:`Simulation.check_initial_frame`), and take the first block of steps on a copy
    (:meth:`Simulation.check_first_steps`).  Every user error is a SceneError; the Simulation
    returned has not stepped."""
    sim = Simulation(scene, progress=False)
    sim.check_initial_frame()
    sim.check_first_steps()
    return sim


def build_model(scene):
    """The model object of a scene, with the effects it lists (docs/design.md): the initial
    curves (curve files read, resampled to equal arclength, checked to be resolved), the
    effects (:func:`build_effects`) and the model of the scene's formulation.  A user error
    found on the way is a SceneError; :func:`check_memory` runs first."""
    from .parts import MODELS
    from .shapes import initial_curve

    check_memory(scene)
    curves = tuple(initial_curve(spec, scene.points, scene.path) for spec in scene.filaments)
    for i, curve in enumerate(curves):
        check_resolved(scene, i, curve)
    return MODELS.get(scene.model).build(scene, curves, build_effects(scene, curves))


def _raised_in_filvtk(err: BaseException) -> bool:
    """Whether the innermost frame of ``err``'s traceback is filvtk's own code (not that of a
    registered model or effect of another package)."""
    tb = err.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    return tb is None or os.path.abspath(tb.tb_frame.f_code.co_filename).startswith(package)


def build_effects(scene, curves) -> list:
    """The effects ``scene.effects`` lists, built in their documented order
    (:func:`filvtk.parts.effect_order`); nothing else is imported or built."""
    from .parts import EFFECTS, EffectContext

    context = EffectContext(scene, tuple(curves), scene.points, scene.dt)
    effects = []
    for name, params in scene.effects.items():
        cls = EFFECTS.get(name)
        for table in params if cls.many else (params,):
            effects.append(cls.build(table, context))
    return effects


def available_memory() -> int:
    """Bytes of memory this process may still use (MemAvailable; 4 GiB when unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 4 << 30


def check_memory(scene) -> None:
    """Refuse, before allocating anything, a scene whose model and effects would need more
    memory than is available (their ``memory_estimate``)."""
    from .parts import EFFECTS, MODELS

    need = MODELS.get(scene.model).memory_estimate(scene)
    need += sum(EFFECTS.get(name).memory_estimate(scene) for name in scene.effects)
    have = available_memory()
    if need > have:
        raise SceneError(f"this scene needs about {need / 2**30:.3g} GiB of memory, more than "
                         f"the {have / 2**30:.3g} GiB available; use fewer points",
                         scene.path, "grid.points", scene.points)


MAX_STEPS = 10**9         # more time steps than this is a mistake in time.dt or time.end
RESOLVED_CLOSURE = 1e-2   # largest closure error of the initial reconstruction we accept


def check_steps(scene) -> None:
    """Refuse a fixed-step scene of more than :data:`MAX_STEPS` steps (SceneError, naming
    time.dt); a Simulation checks it, and so does whatever plans a scene's frames ahead."""
    if not scene.adaptive and scene.steps > MAX_STEPS:
        raise SceneError(f"time.end / time.dt = {scene.end / scene.dt:.3g} steps, more than "
                         f"the {MAX_STEPS:.0e} a run may take; increase time.dt", scene.path,
                         "time.dt", scene.dt)


def check_resolved(scene, index: int, curve) -> None:
    """Refuse an initial curve that N points do not resolve (e.g. a rough, noisy polyline).

    The test: rebuild the curve from its own kappa1, kappa2, omega (theory 4.1) and measure how
    far the frame misses closing; a resolved curve closes to round-off.
    """
    from .curve import curve_frame, reconstruct

    shift = None if curve.closed else curve.shift
    cf = curve_frame(curve.X, shift=shift)
    closure = reconstruct(cf.L, cf.psi, cf.omega, cf.frame[0], cf.X0, shift=shift).closure
    if not closure < RESOLVED_CLOSURE:
        raise SceneError(f"filament {index} is not resolved by {scene.points} points (its "
                         f"reconstruction misses closing by {closure:.2g}); increase grid.points "
                         "or give a smoother curve", scene.path, "grid.points", scene.points)


def _scene_key(scene, derived_dt_min: bool = False) -> str:
    """Fingerprint of everything but time.end and the default time.dt_min derived from it
    (:func:`~filvtk.scene.without_end`): a run may be resumed with a later end.  With
    ``derived_dt_min``, that dt_min counts, as in the checkpoints written before (one of
    those still resumes to its own end)."""
    data = without_end(scene.data)
    if derived_dt_min:
        data = {**scene.data, "time": {k: v for k, v in scene.data.get("time", {}).items()
                                       if k != "end"}}
    return hashlib.sha256(repr(sorted(_flatten(data).items())).encode()).hexdigest()


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = repr(v)
    return out


class Simulation:
    """A scene being integrated in time.

    Parameters
    ----------
    scene : a validated :class:`filvtk.scene.Scene`
    progress : show a progress bar on stderr (default: when stderr is a terminal)
    callbacks : objects with some of the methods of :class:`filvtk.events.Callback`
        (``on_start``, ``on_progress``, ``on_frame``, ``on_end``), called by :meth:`frames`
        and :meth:`advance` in the order :mod:`filvtk.events` describes
    stop : a callable polled between blocks of steps; when it returns True the run stops
        after a whole number of steps (:attr:`stopped` becomes True; :meth:`frames` yields the
        frame of that state and ends), e.g. a :class:`filvtk.events.StopRequest`
    """

    def __init__(self, scene, progress: bool | None = None, callbacks=(), stop=None):
        if not isinstance(scene, Scene):
            raise TypeError(f"Simulation takes a Scene (filvtk.load_scene(path)), not "
                            f"{type(scene).__name__}")
        check_made(scene)
        if callbacks is None:
            callbacks = ()
        if isinstance(callbacks, (str, bytes, dict)) or not hasattr(callbacks, "__iter__"):
            raise TypeError(f"callbacks is a list of callback objects (callbacks=[cb]), not "
                            f"{callbacks!r}")
        if stop is not None and not callable(stop):
            raise TypeError(f"stop is a function of no arguments that returns True to stop "
                            f"(e.g. filvtk.StopRequest()), not {stop!r}")
        self.scene = scene
        self.adaptive = scene.adaptive
        self.dt = scene.dt             # adaptive: the largest step (the current one: stepper.dt)
        if self.adaptive:
            self.steps_per_frame = None
        else:
            self.steps_per_frame = max(1, round(scene.output.every / scene.dt))
            check_steps(scene)
            self.total_steps = scene.steps
        self.progress = sys.stderr.isatty() if progress is None else progress
        try:
            with np.errstate(all="ignore"), jit.compile_notice(self.progress):
                self.model = build_model(scene)
                u0 = self.model.initial_state()
                if not np.all(np.isfinite(u0)):
                    raise OverflowError("the initial state is not finite")
                self.stepper = self._stepper(self.model, u0)
        except (OverflowError, FloatingPointError, ZeroDivisionError) as err:
            if not _raised_in_filvtk(err):      # a plugin's own code: its bug, not the scene's
                raise
            raise SceneError(f"the scene's numbers are out of range for model "
                             f"{scene.model!r} ({err}); use values nearer to 1 (e.g. other "
                             "units)", scene.path) from None
        except (UnstableRun, RunEnded) as err:          # the initial right-hand side
            raise self._start_error(err) from None
        #: the model's invariants, checked on every frame (:mod:`filvtk.guards`)
        self.guard = Guard.of(self.model)
        self.callbacks = list(callbacks)
        self.stop = stop
        self.stopped = False         # the stop request ended the last frames()/advance()
        self.message = ""            # why the run ended early, if it did
        self.wall_time = 0.0
        self._events = None          # the Dispatch of the frames() call under way
        self._bar = None             # the progress bar of frames(), made at the first
        self._frame_step = -1        # the step of the last frame frames() yielded
        self._owed = None            # the step of a frame whose callbacks raised, not yielded
        self._check_start()
        every = self.model.check_interval(self.stepper.u, self.current_dt) \
            if hasattr(self.model, "check_interval") else CHECK_EVERY
        #: the steps of the first block (up to the first stability check): an instability in
        #: it is a bad scene, not an unstable run (an adaptive run's unmet tolerance is one)
        self.first_block = every if self.adaptive else \
            min(every, self.steps_per_frame, self.total_steps)

    def _stepper(self, model, u0: np.ndarray) -> Stepper:
        """The stepper of the scene for ``model`` from ``u0``: its scheme at the fixed dt, or
        the scheme's variable-step version with the error control of ``time.tolerance``
        (``time.dt = "auto"``)."""
        if not self.adaptive:
            return Stepper(self.scene.scheme, model, self.scene.dt, 0.0, u0)
        t = self.scene.time
        stepper = Stepper(variable_step_of(self.scene.scheme), model, t.dt_initial, 0.0, u0,
                          tolerance=t.tolerance, dt_min=t.dt_min, dt_max=t.dt_max)
        stepper.t_stop = self.scene.end
        return stepper

    @property
    def total_steps(self) -> int:
        """The steps of the whole run (adaptive: those taken plus the rest at the current
        step size, an estimate)."""
        if not self.adaptive:
            return self._total_steps
        left = self.scene.end - self.stepper.t
        return self.stepper.nsteps + (math.ceil(left / self.stepper.dt - 1e-9) if left > 0 else 0)

    @total_steps.setter
    def total_steps(self, value: int) -> None:
        self._total_steps = value

    @property
    def done(self) -> bool:
        """Whether the run has reached time.end."""
        if self.adaptive:
            return self.stepper.t >= self.scene.end
        return self.step >= self.total_steps

    @property
    def current_dt(self) -> float:
        """The time step in use (adaptive: the one the error control chose last)."""
        return self.stepper.dt if self.adaptive else self.dt

    def _check_start(self) -> None:
        """The model's checks and invariants (:attr:`guard`, on what the frame computes at
        once) on the initial state: a state that fails them is a bad scene (SceneError), not
        an unstable run."""
        try:
            with np.errstate(all="ignore"):
                self.model.check(0.0, self.stepper.u, self.current_dt)
                self.guard.check(self.frame(resolve=False))
        except (UnstableRun, RunEnded) as err:
            raise self._start_error(err) from None

    def _start_error(self, err: UnstableRun | RunEnded) -> SceneError:
        """The SceneError of an initial state that fails a check: what failed, without the
        advice for a run that was stepping (:attr:`UnstableRun.advice`)."""
        detail = err.detail if isinstance(err, UnstableRun) else str(err)
        what = err.quantity if isinstance(err, UnstableRun) else "the physics ends it"
        said = f"{what}: {detail}" if detail else what
        return SceneError(f"the initial state fails the model's check ({said}); fix the "
                          "initial curve or the parameters", self.scene.path,
                          "filament", Shown(f"<{len(self.scene.filaments)} filament(s)>"))

    def check_initial_frame(self) -> None:
        """The model's invariants on the initial frame with all its diagnostics computed (the
        O(N^2) ones too, which :func:`run` leaves to its writer): a SceneError, as from the
        run's first frame, when the initial state breaks one (e.g. two rods that touch: their
        linking number is not a number)."""
        try:
            with np.errstate(all="ignore"):
                self.guard.copy().check(self.frame(resolve=True))
        except UnstableRun as err:
            raise self._start_error(err) from None

    def _first_step_error(self, err: UnstableRun) -> SceneError:
        dt = f"time.dt_initial = {self.scene.time.dt_initial:g}" if self.adaptive else \
            f"time.dt = {self.dt:g}"
        return SceneError(f"the first time steps already fail ({err.quantity}: {err.detail}): "
                          f"this initial state cannot be integrated at {dt}; reduce time.dt, "
                          "or start from a less extreme state (less twist or curvature)",
                          self.scene.path, "time.dt", self.scene.time.dt)

    def check_first_steps(self) -> None:
        """Take the first block of steps (:attr:`first_block`, up to the first stability
        check) on a copy of the model and the stepper, as :meth:`advance` would: a SceneError
        if they fail.  This Simulation does not step."""
        try:
            model, stepper = self._replica()
        except Exception:                                   # a part that does not copy
            probe = Simulation(self.scene, progress=False)
            model, stepper = probe.model, probe.stepper
        try:
            with np.errstate(all="ignore"):
                for _ in range(self.first_block):
                    stepper.step()
                    if self.adaptive and stepper.t >= stepper.t_stop:
                        break
                model.check(stepper.t if self.adaptive else stepper.nsteps * self.dt,
                            stepper.u, stepper.dt)
        except UnstableRun as err:
            if err.quantity.startswith(TOLERANCE_NOT_MET):      # a run's end (exit 3)
                return
            raise self._first_step_error(err) from None
        except RunEnded:                                    # a clean early end: run says so
            pass

    def _replica(self):
        """A model and a stepper in exactly this Simulation's state, sharing nothing with it
        (the stepper's ring buffer holds views, so it is rebuilt and loaded, not copied)."""
        model = copy.deepcopy(self.model)
        stepper = self._stepper(model, model.initial_state())
        stepper.load_state(self.stepper.state_dict())
        if hasattr(model, "load_state"):
            model.load_state(self.model.state_dict())
        return model, stepper

    # --- state ---------------------------------------------------------------------------------
    @property
    def step(self) -> int:
        return self.stepper.nsteps

    @property
    def time(self) -> float:
        return self.stepper.t if self.adaptive else self.stepper.nsteps * self.dt

    def frame(self, resolve: bool = True) -> Frame:
        """The frame at the current time (``resolve=False``: its :class:`~filvtk.frame.Deferred`
        diagnostics left to the consumer, e.g. the background writer of :func:`run`).

        Its diagnostics end with ``dt``, the time step in use (:attr:`current_dt`)."""
        filaments, closed, diagnostics = self.model.fields(self.time, self.stepper.u)
        diagnostics["dt"] = float(self.current_dt)
        frame = Frame(self.time, self.step, filaments, closed, diagnostics)
        return frame.resolve() if resolve else frame

    def state_dict(self) -> dict:
        """Everything needed for an exact restart (the stepper's multistep history)."""
        state = {"stepper": self.stepper.state_dict(), "scene_key": _scene_key(self.scene)}
        if hasattr(self.model, "state_dict"):          # e.g. a warm start kept by the model
            state["model"] = self.model.state_dict()
        if self.message:                    # the physics ended the run here: it stays ended
            state["ended"] = self.message
        return state

    def load_state(self, state: dict, source: str | None = None) -> None:
        """Continue exactly from ``state`` (a :meth:`state_dict` of a Simulation of the same
        scene, up to time.end).  A state of another scene is a ValueError, or, read from the
        checkpoint file ``source`` (``run(resume=True)``), a SceneError naming it; what is not
        such a state at all is a TypeError.  Nothing is changed unless the state loads."""
        stepper = state.get("stepper") if isinstance(state, dict) else None
        taken = f"load_state takes what state_dict() returned, not {Shown.wrap(state)!r}"
        if not isinstance(stepper, dict) or "scene_key" not in state or "u" not in stepper:
            raise TypeError(taken)
        if state["scene_key"] not in (_scene_key(self.scene), _scene_key(self.scene, True)):
            if source is None:
                raise ValueError("this state is of a simulation of another scene: load it into "
                                 "a Simulation of that scene")
            raise SceneError("the checkpoint was made with a different scene; run with "
                             "--overwrite to start afresh, or choose another --out", source,
                             "--resume", True)
        size = np.shape(stepper["u"])[-1:]
        if size != np.shape(self.stepper.u):
            raise ValueError(f"this state holds {size} unknowns, this simulation "
                             f"{np.shape(self.stepper.u)}: it is not of this scene")
        model_before = self.model.state_dict() if hasattr(self.model, "state_dict") else {}
        if model_before and "model" not in state:
            raise TypeError(taken)            # its state would differ, e.g. a warm start
        before = self.stepper.state_dict()
        try:
            self.stepper.load_state(stepper)
            if "model" in state:
                self.model.load_state(state["model"])
        except (KeyError, TypeError, ValueError):   # a part missing: back to where it was
            self.stepper.load_state(before)
            if model_before:
                self.model.load_state(model_before)
            raise TypeError(taken) from None
        if self.adaptive:                     # the scene's, which a later end may have moved
            self.stepper.dt_min = self.scene.time.dt_min
        self.message = str(state.get("ended", ""))

    def extend(self, scene) -> None:
        """Go on to the ``time.end`` of ``scene``, the same scene but for its end (and the
        default time.dt_min derived from it), as a resume to that end does: its steps, or its
        adaptive steps' dt_min, follow.  A ValueError for another scene; a SceneError for too
        many steps (:func:`check_steps`)."""
        if without_end(scene.data) != without_end(self.scene.data):
            raise ValueError("extend takes the same scene with another time.end")
        check_steps(scene)
        self.scene = scene
        if self.adaptive:
            self.stepper.dt_min = scene.time.dt_min
        else:
            self.total_steps = scene.steps

    # --- the loop ------------------------------------------------------------------------------
    @property
    def output_time(self) -> float:
        """The time of the last regular output frame at or before the current step (the frame
        a checkpoint of a stopped run keeps: the frames after it come again on resume)."""
        if self.adaptive:
            every = self.scene.output.every
            return math.floor(self.time / every + 1e-9) * every
        return (self.step // self.steps_per_frame * self.steps_per_frame) * self.dt

    def _next_frame_time(self) -> float:
        """Adaptive runs: the next output time after the current time (or time.end)."""
        every = self.scene.output.every
        return min((math.floor(self.time / every + 1e-9) + 1) * every, self.scene.end)

    def _dispatch(self, bar: bool = False) -> Dispatch:
        """The callbacks (with the progress bar when ``bar`` and :attr:`progress`)."""
        callbacks = self.callbacks
        if bar and self.progress:
            self._bar = self._bar or ProgressBar(self.scene.name)
            callbacks = [*callbacks, self._bar]
        events = Dispatch(callbacks, self.total_steps, self.scene.end, self.dt, self.step)
        if self.adaptive:
            events.where = lambda: (self.time, self.stepper.dt, self.total_steps)
        return events

    def advance(self, target: int) -> bool:
        """Step to step number ``target`` with the stability checks, writing no frame.

        The steps go in blocks between two stability checks (``CHECK_EVERY`` steps, fewer
        where the model asks); the stop request is polled before each block and the
        ``on_progress`` callbacks are called after it.  Returns False (and sets
        :attr:`stopped`) when the stop request stopped it before ``target``.  An adaptive run
        never steps past time.end (:meth:`advance_to` steps to a time).

        Python's cyclic garbage collector is paused meanwhile (a step makes no reference
        cycles, and its generation-0 passes cost about 2 % of the clover's steps); it runs
        again between frames.  Raises UnstableRun or RunEnded as :meth:`frames` does (which
        catches the latter).
        """
        if isinstance(target, float) and target.is_integer():
            target = int(target)                        # 1e6 is a step number too
        if not isinstance(target, (int, np.integer)) or isinstance(target, bool):
            raise TypeError(f"advance(target): target is a step number (an int), not "
                            f"{target!r}")
        if self.adaptive:
            self.stepper.t_stop = self.scene.end
        return self._march(lambda: target - self.stepper.nsteps)

    def advance_to(self, time: float) -> bool:
        """Adaptive runs: step to exactly ``time`` (the last steps land on it), as
        :meth:`advance` does; a time beyond time.end is time.end."""
        if isinstance(time, bool) or not isinstance(time, (int, float, np.number)) or \
                not math.isfinite(time):
            raise TypeError(f"advance_to(time): time is a finite number, not {time!r}")
        stepper = self.stepper
        stepper.t_stop = min(time, self.scene.end)
        return self._march(lambda: 1 if stepper.t < stepper.t_stop else 0)

    def _march(self, left) -> bool:
        """The blocks of steps of :meth:`advance` while ``left()`` (steps still to go, or
        1 while an adaptive run has not reached its t_stop) is positive."""
        if self.message:                  # the physics ended the run (a state loaded too)
            raise RunEnded(self.time, self.message.split(": ", 1)[-1])
        stepper, model, stop = self.stepper, self.model, self.stop
        adaptive = self.adaptive
        events = self._events or self._dispatch()
        progressed = events.progressed if events.progresses else None
        self.stopped = False
        collecting = gc.isenabled()
        gc.disable()
        try:
            while (m := left()) > 0:
                if stop is not None and stop():
                    self.stopped = True
                    return False
                dt = self.current_dt
                every = model.check_interval(stepper.u, dt) \
                    if hasattr(model, "check_interval") else CHECK_EVERY
                n = min(every, m)
                with np.errstate(all="ignore"):          # a blow-up is reported by check()
                    if adaptive:
                        t_stop = stepper.t_stop
                        for _ in range(n):
                            stepper.step()
                            if stepper.t >= t_stop:
                                break
                    else:
                        for _ in range(n):
                            stepper.step()
                    model.check(self.time, stepper.u, self.current_dt)
                if progressed is not None:
                    progressed(stepper.nsteps)
        finally:
            if collecting:
                gc.enable()
        return True

    def _yield(self, resolve: bool) -> Frame:
        with np.errstate(all="ignore"):      # a frame that overflowed: the guard reports it
            frame = self.frame(resolve)
        self.guard.check(frame)
        self._owed = self.step               # a callback that raises: frames() yields it again
        self._events.frame(frame)
        self._frame_step, self._owed = self.step, None
        return frame

    def frames(self, resolve: bool = True):
        """Yield a Frame at t = 0 (unless resumed past it, or yielded before) and at every
        output time (resolved unless ``resolve=False``, see :meth:`frame`).

        Raises :class:`~filvtk.errors.UnstableRun` when the run becomes unstable, or a frame
        breaks one of the model's invariants (:attr:`guard`, on the diagnostics the frame has
        computed: a Deferred one only when ``resolve``); that frame is not yielded.  An
        instability within the first block of steps (:attr:`first_block`) is a
        :class:`~filvtk.errors.SceneError`: the scene's initial state cannot be integrated.
        Stops early (with ``self.message`` set) when the physics ends the run (e.g.
        extinction).  When the stop request stops it, the frame of the state reached is yielded
        last (unless it is the last one yielded already) and :attr:`stopped` is True; calling
        frames() again continues from there.  A frame whose ``on_frame`` callback raised is
        not counted as yielded: the next frames() call yields it first.
        """
        self.stopped = False
        self._events = events = self._dispatch(bar=True)
        events.start(self.step)
        start = _time.perf_counter()
        status, note = "closed", ""
        try:
            if self.step in (0, self._owed) and self._frame_step != self.step:
                if self.step == 0:
                    self.model.check(0.0, self.stepper.u, self.current_dt)
                yield self._yield(resolve)       # frame 0, or one a callback failed on
            while not self.done and not self.message:      # ended by the physics: no more
                first = self.step == 0
                try:
                    if self.adaptive:
                        self.advance_to(self._next_frame_time())
                    else:
                        nxt = (self.step // self.steps_per_frame + 1) * self.steps_per_frame
                        self.advance(min(nxt, self.total_steps))
                except UnstableRun as err:
                    if first and self.step <= self.first_block and not err.quantity.startswith(
                            TOLERANCE_NOT_MET):
                        raise self._first_step_error(err) from None
                    raise
                except RunEnded as end:
                    self.message, status = str(end), "ended"
                    if end.state_valid:
                        yield self._yield(resolve)
                    return
                if self.stopped:
                    status = "stopped"
                    if self.step != self._frame_step:
                        yield self._yield(resolve)
                    return
                if self.done:
                    status = "done"                 # also if the consumer stops here
                yield self._yield(resolve)
            status = "ended" if self.message else "done"
        except UnstableRun as err:
            status, note = "unstable", str(err)
            raise
        except Exception:
            status = "error"
            raise
        finally:
            self.wall_time += _time.perf_counter() - start
            if self._events is events:
                self._events = None
            events.finish(self.step, status, note or self.message)


@dataclass
class RunResult:
    """Summary of a finished (or cleanly stopped) run.

    ``steps`` and ``wall_time`` count this call's steps (not those before a resume);
    ``stopped``: the stop request ended it at ``time`` (a checkpoint of that state is in
    ``out``: ``resume=True`` continues it); ``message``: why the physics ended it early.
    """

    out: Path
    frames: int
    steps: int
    time: float
    wall_time: float
    message: str
    stopped: bool = False

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.wall_time if self.wall_time > 0 else float("nan")


def run(scene, out: str | Path, resume: bool = False, progress: bool | None = None,
        callbacks=(), stop=None, overwrite: bool = False) -> RunResult:
    """Run a scene and write the output folder of interface section 3 (what ``filvtk run`` does).

    A folder that already holds a run is refused (SceneError, ``key="--out"``) unless
    ``overwrite`` (its previous run's files are deleted) or ``resume``; one that holds a sweep
    always is.  With ``resume=True``
    the run continues from ``out/checkpoint.h5`` (:mod:`filvtk.output.checkpoint`; none is a
    SceneError): the folder is cut back to exactly the checkpoint's frames, and the later ones
    are computed again, bit for bit.  An unstable run, or one whose frames break the model's
    invariants (:mod:`filvtk.guards`), raises :class:`~filvtk.errors.UnstableRun` after the
    frames up to the last good one, and the last good checkpoint, are on disk; a file that
    cannot be written raises :class:`~filvtk.errors.OutputError` (the folder keeps whole
    frames).  Either exception carries ``output``, what the folder then holds
    (:attr:`filvtk.output.OutputWriter.status`: ``frames``, ``last_time``,
    ``checkpoint_time``; None when the writer process died), and an UnstableRun carries
    ``output_error``, an OutputError raised while the folder was closed after it (or None).
    ``callbacks`` and ``stop`` go to the :class:`Simulation` (:mod:`filvtk.events`): when the
    stop request stops the run, the frame of the state reached and a checkpoint of it are
    written, and the result says ``stopped``; the checkpoint keeps the frames up to the last
    output time, so that a resumed run writes the same folder as one that never stopped.

    A scene whose first block of steps fails is a SceneError, as from :func:`validate`; what
    the run wrote before (its t = 0 frame) is removed again.  The files are written by a
    background process while the run steps on (:mod:`filvtk.output.background`;
    ``FILVTK_BACKGROUND_OUTPUT=0`` writes them in this process); either way every frame and
    checkpoint is on disk when this returns.
    """
    from . import __version__
    from .output import OutputWriter
    from .output.checkpoint import load_checkpoint
    from .output.folder import refuse_sweep_folder, remove_run
    from .output.loop import write_frames

    if not isinstance(out, (str, os.PathLike)) or not str(out):
        raise SceneError("give a folder (an empty path would write into the current one)",
                         key="out", value=Shown(repr(out)))
    out = Path(out)
    if resume and overwrite:
        raise SceneError("give --resume or --overwrite, not both", key="--resume", value=True)
    refuse_sweep_folder(out)
    sim = Simulation(scene, progress=progress, callbacks=callbacks, stop=stop)
    ckpt = out / "checkpoint.h5"
    resume_time = keep = None
    if resume:
        if not ckpt.is_file():
            raise SceneError(f"nothing to resume: {out} holds no checkpoint.h5; run without "
                             "--resume", key="--resume", value=True)
        state, resume_time = load_checkpoint(ckpt)
        keep = state.get("frames")
        try:
            sim.load_state(state, str(ckpt))
        except SceneError:                              # of another scene: it says so
            raise
        except (TypeError, ValueError) as err:          # a part missing, or of other sizes
            why = "a part of the solver's state is missing or not one of this simulation" \
                if isinstance(err, TypeError) else str(err)
            raise SceneError(f"cannot resume: damaged or foreign checkpoint ({why}); run with "
                             "--overwrite to start afresh", str(ckpt), "--resume",
                             True) from None
        if scene.end < resume_time * (1.0 - 1e-12):    # its files would say one end, hold another
            raise SceneError(f"the run in {out} is at t = {resume_time:g} already, past this "
                             f"end: give a time.end of at least {resume_time:g} to continue it "
                             "(or --overwrite to run it afresh)", scene.path, "time.end",
                             scene.end)
    created = not out.exists()
    writer = OutputWriter(out, scene.to_toml(), formats=scene.output.formats,
                          tube_radius=scene.output.tube_radius,
                          tube_sides=scene.output.tube_sides, version=__version__,
                          resume_time=resume_time, resume_frames=keep,
                          existing="replace" if overwrite else "refuse", guard=sim.guard)
    sim.guard = writer.guard.copy()               # restored from the frames kept
    try:
        written, steps0 = write_frames(sim, writer, ckpt, resume_time,
                                       sim._dispatch(bar=True).output)
    except SceneError:                            # the first steps failed: a bad scene
        if not resume:
            remove_run(out, created)
        raise
    except (UnstableRun, OutputError):            # the frames so far stay (the message says)
        raise
    except BaseException:                         # e.g. a callback's error before frame 0:
        if not resume and not ckpt.is_file():     # nothing to resume, so take back the folder
            remove_run(out, created)
        raise
    return RunResult(out, written, sim.step - steps0, sim.time, sim.wall_time, sim.message,
                     sim.stopped)
