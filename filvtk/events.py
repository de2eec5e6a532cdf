"""Hooks into a running simulation: progress, frames, the end, and a stop request.

A front end (the command line's progress bar, ``filvtk run --events``, the dashboard, the
ParaView source) follows a run through callbacks and stops it through a stop request::

    class Printer(filvtk.Callback):
        def on_progress(self, p):
            print(f"{p.step}/{p.total} t = {p.time:.3g} {p.steps_per_second:.0f} steps/s")

    stop = filvtk.StopRequest()                 # stop.request() from anywhere: a clean stop
    sim = filvtk.Simulation(scene, callbacks=[Printer()], stop=stop)
    for frame in sim.frames():
        ...
    sim.stopped                                  # True when the stop request ended the run

A callback is any object with some of the methods of :class:`Callback` (a subclass of it
needs to define only the ones it uses; the others cost nothing).  The order of the calls:
``on_start`` once, then ``on_progress`` after every stability check (every few steps, see
:meth:`Simulation.advance <filvtk.simulation.Simulation.advance>`) with ``step`` strictly
increasing, ``on_frame`` for every frame :meth:`~filvtk.simulation.Simulation.frames` yields
(just before it yields it; the progress call for that frame's step comes first), and
``on_end`` once, also when the run stops early or raises.  A run that reaches its end calls
``on_progress`` with ``step == total`` last.  :func:`filvtk.run` may then call ``on_output``
while its writer process writes the frames that are left (large N, where a frame's
diagnostics are slow).

The stop request is any callable returning True when the run is to stop; it is polled before
every block of steps between two stability checks, so the run stops after a whole number of
steps, never inside one.  :func:`filvtk.run` then writes the frame of that state and a
checkpoint, from which ``resume=True`` continues exactly as if there had been no stop (the
checkpoint keeps the frames up to the last output time, so the stop frame is replaced by the
regular frames on resume).

:class:`ProgressBar` is the command line's tqdm bar; :class:`EventStream` writes one JSON line
per event (``filvtk run --events``), which the dashboard reads.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import NamedTuple

__all__ = ["Callback", "Dispatch", "EventStream", "Progress", "ProgressBar", "StopRequest",
           "STATUSES", "WAIT_REPORT"]

#: how a run's frames ended, as ``on_end`` is told: reached the end time; stopped by the stop
#: request; ended early by the physics (e.g. extinction, the message says why); unstable (an
#: UnstableRun was raised); closed (the consumer stopped iterating); error (another exception)
STATUSES = ("done", "stopped", "ended", "unstable", "closed", "error")

#: seconds between two ``on_output`` calls while :func:`filvtk.run` waits for its writer
WAIT_REPORT = 0.25


class Progress(NamedTuple):
    """Where a run is (what ``on_start``, ``on_progress`` and ``on_end`` receive).

    Attributes
    ----------
    step : time steps taken since t = 0
    total : the steps of the whole run (to ``time.end``; with ``time.dt = "auto"`` an
        estimate: the steps taken plus the rest at the current step)
    time : simulated time (``step * dt`` at a fixed dt)
    end : the simulated end time
    elapsed : wall seconds since the run (this ``frames()`` call) started
    steps_per_second : steps of this call per wall second so far (nan before the first)
    dt : the time step in use (with ``time.dt = "auto"``: the one the error control chose)
    """

    step: int
    total: int
    time: float
    end: float
    elapsed: float
    steps_per_second: float
    dt: float = math.nan

    @property
    def fraction(self) -> float:
        """``step / total``, in [0, 1]."""
        return min(1.0, self.step / self.total) if self.total else 1.0

    @property
    def eta(self) -> float:
        """Wall seconds still to go at the current speed (nan while unknown)."""
        rate = self.steps_per_second
        return (self.total - self.step) / rate if rate > 0 else math.nan


class Callback:
    """Base class of the hooks of a run; every method does nothing unless overridden."""

    def on_start(self, progress: Progress) -> None:
        """The run starts (or continues from a checkpoint) at ``progress.step``."""

    def on_progress(self, progress: Progress) -> None:
        """Called after every stability check: must be cheap (it runs every few steps)."""

    def on_frame(self, frame) -> None:
        """A :class:`~filvtk.frame.Frame` was produced (before it is yielded; in
        :func:`filvtk.run` its :class:`~filvtk.frame.Deferred` diagnostics are not resolved
        yet: the writer does that)."""

    def on_end(self, progress: Progress, status: str, message: str) -> None:
        """The frames ended: ``status`` one of :data:`STATUSES`; ``message`` says why an
        ``ended`` or ``unstable`` run stopped early (else empty)."""

    def on_output(self, written: int, sent: int, finished: bool) -> None:
        """:func:`filvtk.run` waits for its background writer after the frames ended (after
        ``on_end``): called every :data:`WAIT_REPORT` seconds while it waits, with the frames
        in the folder of the ``sent`` it will hold (``written == sent`` while it draws the
        final plot), then once with ``finished``; not at all when the wait is shorter."""


def _hooks(callbacks, name: str) -> list:
    """The bound methods ``name`` of ``callbacks`` that do something (not Callback's no-op)."""
    base = getattr(Callback, name)
    found = []
    for cb in callbacks:
        fn = getattr(cb, name, None)
        if fn is not None and getattr(fn, "__func__", None) is not base:
            found.append(fn)
    return found


def other_threads() -> list[threading.Thread]:
    """The threads of this process besides the calling one and tqdm's monitor, which the first
    progress bar of a process starts and leaves running (a daemon that takes only tqdm's own
    lock): what keeps a fork from being safe, or the process from ending at once."""
    monitor = getattr(sys.modules.get("tqdm._monitor"), "TMonitor", None)
    return [t for t in threading.enumerate() if t is not threading.current_thread()
            and not (monitor is not None and isinstance(t, monitor))]


class Dispatch:
    """The callbacks of one run, sorted by hook, with the run's wall clock.

    Parameters
    ----------
    callbacks : objects with some of :class:`Callback`'s methods
    total, end, dt : the run's total steps, end time and time step
    step : the step it starts from

    Attributes
    ----------
    where : None (a fixed step: the time is ``step * dt``) or a callable giving the current
        (time, dt, total steps) of a run whose steps vary
    """

    def __init__(self, callbacks, total: int, end: float, dt: float, step: int):
        self.starts, self.ends = _hooks(callbacks, "on_start"), _hooks(callbacks, "on_end")
        self.progresses, self.frames = _hooks(callbacks, "on_progress"), \
            _hooks(callbacks, "on_frame")
        self.outputs = _hooks(callbacks, "on_output")
        self.total, self.end, self.dt = total, end, dt
        self.step0, self.clock0 = step, time.perf_counter()
        self.where = None

    def progress(self, step: int) -> Progress:
        """The Progress at step ``step`` now."""
        elapsed = time.perf_counter() - self.clock0
        rate = (step - self.step0) / elapsed if elapsed > 0 and step > self.step0 else math.nan
        if self.where is None:
            return Progress(step, self.total, step * self.dt, self.end, elapsed, rate, self.dt)
        now, dt, total = self.where()
        return Progress(step, total, now, self.end, elapsed, rate, dt)

    def start(self, step: int) -> None:
        if self.starts:
            p = self.progress(step)
            for fn in self.starts:
                fn(p)

    def progressed(self, step: int) -> None:
        if self.progresses:
            p = self.progress(step)
            for fn in self.progresses:
                fn(p)

    def frame(self, frame) -> None:
        for fn in self.frames:
            fn(frame)

    def finish(self, step: int, status: str, message: str) -> None:
        if self.ends:
            p = self.progress(step)
            for fn in self.ends:
                fn(p, status, message)

    def output(self, written: int, sent: int, finished: bool) -> None:
        for fn in self.outputs:
            fn(written, sent, finished)


class StopRequest:
    """A stop request to pass as ``stop=``: call :meth:`request` (or let a signal do it,
    :meth:`on_signals`) and the run stops after the current block of steps.

    ``stop()`` is True once requested; ``reason`` says by what (e.g. ``"SIGINT"``).
    """

    def __init__(self):
        self.reason: str | None = None

    def __call__(self) -> bool:
        return self.reason is not None

    def request(self, reason: str = "request") -> None:
        """Ask the run to stop (safe from a signal handler or another thread)."""
        if self.reason is None:
            self.reason = reason

    @contextmanager
    def on_signals(self, *signums: int):
        """While in the block, the first of ``signums`` (e.g. SIGINT, SIGTERM) requests the
        stop; a second one acts as if not caught (SIGINT raises KeyboardInterrupt, SIGTERM
        ends the process).  Outside the main thread (where Python cannot set signal handlers)
        it does nothing."""
        def handler(signum, _frame):
            name = signal.Signals(signum).name
            if self.reason is None:
                self.request(name)
                return
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = {s: signal.signal(s, handler) for s in signums}
        try:
            yield self
        finally:
            for s, old in previous.items():
                signal.signal(s, old)


class ProgressBar(Callback):
    """The command line's progress bar (tqdm on stderr): steps, simulated time, steps/s, ETA.

    Parameters
    ----------
    desc : the label in front of the bar (the scene's name)
    file : where it is drawn
    """

    def __init__(self, desc: str, file=None):
        self.desc, self.file, self.bar = desc, file, None
        self._drawn = False
        self._writing = None             # the bar of the frames still to write, at the end

    def on_start(self, progress: Progress) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=progress.total, initial=progress.step, unit="step",
                        file=self.file or sys.stderr, desc=self.desc, dynamic_ncols=True,
                        leave=False)
        self._drawn = False

    def on_progress(self, progress: Progress) -> None:
        bar = self.bar
        if progress.total != bar.total:                # variable steps: a new estimate
            bar.total = progress.total
        bar.set_postfix_str(f"t={progress.time:.4g}/{progress.end:g} dt={progress.dt:.3g}",
                            refresh=False)
        bar.update(progress.step - bar.n)
        if not self._drawn:            # the first block: drawn now, however soon it came (tqdm
            self._drawn = True         # draws at most every 0.1 s, and the run may be stopped)
            bar.refresh()

    def on_end(self, progress: Progress, status: str, message: str) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def on_output(self, written: int, sent: int, finished: bool) -> None:
        """A second bar while the run waits for its writer: the frames written of those sent."""
        from tqdm import tqdm

        if finished:
            if self._writing is not None:
                self._writing.close()
                self._writing = None
            return
        if self._writing is None:
            self._writing = tqdm(total=sent, initial=written, unit="frame",
                                 file=self.file or sys.stderr, dynamic_ncols=True,
                                 desc=f"{self.desc}: writing", leave=False)
        self._writing.update(written - self._writing.n)


class EventStream(Callback):
    """One JSON object per line for every event of a run (``filvtk run --events``).

    Lines: ``{"event": "start", "step", "total", "time", "end", ...}``; ``{"event":
    "progress", "step", "total", "time", "end", "steps_per_second", "eta", "dt"}`` at most every
    ``interval`` seconds (and always the one at ``step == total``); ``{"event": "frame",
    "time", "step"}`` per frame; ``{"event": "output", "written", "sent", "finished"}`` while
    :func:`filvtk.run` waits for its writer after the last step (at most every ``interval``
    seconds, and always the ``finished`` one); ``{"event": "end", "status", "exit_code",
    "message", ...}`` last, written by :meth:`end` (the command line, which knows its exit
    code).  Numbers that are not finite are written as null.  A reader that goes away does
    not stop the run: the stream then writes nothing more (and a stream that cannot be
    written, a full disk say, says so once on stderr).

    Parameters
    ----------
    stream : a text file open for writing (each line is flushed)
    interval : least wall seconds between two progress lines
    extra : fields added to the start line (e.g. ``name``, ``out``)
    """

    def __init__(self, stream, interval: float = 0.1, **extra):
        self.stream, self.interval, self.extra = stream, interval, extra
        self._next = 0.0

    @classmethod
    def open(cls, target: str, **extra) -> EventStream:
        """The stream for ``--events TARGET``: ``-`` stdout, a number an open file
        descriptor (e.g. a pipe the parent passed), anything else a file path."""
        if target == "-":
            stream = sys.stdout
        elif target.isdigit():
            stream = os.fdopen(int(target), "w", encoding="utf-8", closefd=False)
        else:
            stream = open(target, "w", encoding="utf-8")   # noqa: SIM115 (open for the run)
        return cls(stream, **extra)

    def emit(self, event: str, **fields) -> None:
        """Write one line ``{"event": event, **fields}``."""
        if self.stream is None:
            return
        clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                 for k, v in fields.items()}
        try:
            self.stream.write(json.dumps({"event": event, **clean}) + "\n")
            self.stream.flush()
        except (BrokenPipeError, ValueError):              # the reader is gone
            self.stream = None
        except OSError as err:                             # e.g. a full disk: say it, once
            self.stream = None
            print(f"filvtk: warning: --events: cannot write the events "
                  f"({err.strerror or err}); the run goes on without them", file=sys.stderr)

    def _where(self, p: Progress) -> dict:
        return {"step": p.step, "total": p.total, "time": p.time, "end": p.end}

    def on_start(self, progress: Progress) -> None:
        self._next = time.monotonic() + self.interval
        self.emit("start", **self._where(progress), **self.extra)

    def on_progress(self, progress: Progress) -> None:
        now = time.monotonic()
        if now < self._next and progress.step < progress.total:
            return
        self._next = now + self.interval
        self.emit("progress", **self._where(progress),
                  steps_per_second=progress.steps_per_second, eta=progress.eta, dt=progress.dt)

    def on_frame(self, frame) -> None:
        self.emit("frame", time=frame.time, step=frame.step)

    def on_output(self, written: int, sent: int, finished: bool) -> None:
        now = time.monotonic()
        if now < self._next and not finished:
            return
        self._next = now + self.interval
        self.emit("output", written=written, sent=sent, finished=finished)

    def end(self, status: str, exit_code: int, message: str = "", **fields) -> None:
        """The last line: how the command ended."""
        self.emit("end", status=status, exit_code=exit_code, message=message, **fields)
