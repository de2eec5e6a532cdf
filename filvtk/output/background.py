"""Write the output folder in a background process while the run keeps stepping.

:func:`run <filvtk.simulation.run>` hands its frames and checkpoints to a
:class:`BackgroundWriter`: the :class:`~filvtk.output.OutputWriter` is built in the run's
process (so a bad folder or format fails at once, and a resumed run's folder is truncated before
the first step), then a child process forked from it owns the writer and writes what the run
sends it through a pipe, strictly in order: a checkpoint reaches the disk only after every frame
before it, as a resumed run requires.  The child also imports matplotlib at its start, so that
neither the frames' files, nor the checkpoints, nor that import are on the stepping's critical
path; only the final ``diagnostics.png`` is (the run waits for it at the end).  To make that
wait short the child plots whenever it has nothing to write, which costs the run nothing (it
has a core of its own): once there is a frame, then at most every :data:`PLOT_INTERVAL`
seconds (``DiagnosticsWriter.plot_if_new``; the run's own process keeps the writer's 30 s,
where a plot costs the run its time).  The figure is then built and warm at close (0.15 s on
the clover, instead of 0.3 s for a first plot), and ``diagnostics.png`` is at most a few
seconds old while the run goes on.  A child that the run keeps busy (the vortex pair's
frames of 2 x 1024 nodes come faster than it writes them) plots only at close, where an
earlier plot would have delayed the end of the run by its 0.25 s.  The run's process builds
each frame and pickles it into the pipe (about 30 us for a 256-node rod); when the child falls
behind by :data:`INBOX_SIZE` messages and a full pipe, the run waits for it.

An error in the child (a full disk, say: an :class:`~filvtk.errors.OutputError`; or the
guard's :class:`~filvtk.errors.UnstableRun` on a frame whose Deferred diagnostics break an
invariant) is sent back, with what the folder then holds (:attr:`BackgroundWriter.status`),
and raised in the run's process, with its own type, at the next frame or checkpoint sent or at
:meth:`BackgroundWriter.close`; the child writes nothing after it.  A child that dies (killed,
or a crash) is an OutputError in the run's process: what it wrote stays readable, as after
any killed run.  The child
ignores SIGINT (Ctrl-C reaches the whole process group; the run closes the writer, which then
finishes what it was sent).  If the run's process dies, the child writes what it already
received, closes the writer and exits; it holds the folder's lock (:mod:`.lock`) until then,
so a ``--resume`` waits for it.

:func:`background_writer` picks the writer: the background one on Linux (which can fork) when
the calling process has a single thread, else a :class:`SyncWriter` with the same API that
writes in the calling process; also when ``FILVTK_BACKGROUND_OUTPUT=0`` is set, or when the
fork fails.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import threading
import traceback
from contextlib import suppress
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import OutputError, output_error
from ..events import WAIT_REPORT, other_threads
from . import OutputWriter
from .folder import remove_temp_files
from .vtp import TIME_TOL

if TYPE_CHECKING:
    from ..frame import Frame

__all__ = ["ENV_VAR", "background_available", "background_writer", "BackgroundWriter",
           "SyncWriter"]

#: set to "0" to write in the run's own process
ENV_VAR = "FILVTK_BACKGROUND_OUTPUT"


def background_available() -> bool:
    """Whether :func:`background_writer` forks: on Linux, from a process with one thread (a
    fork copies no other thread, so a lock one of them holds would never be released in the
    child: a Jupyter kernel writes in its own process), unless ``FILVTK_BACKGROUND_OUTPUT=0``.
    tqdm's monitor thread, which a progress bar leaves running for good, does not count: it
    holds only tqdm's lock, which the writer process never takes."""
    return (sys.platform == "linux" and not other_threads()
            and os.environ.get(ENV_VAR, "1").strip() != "0")


def background_writer(writer: OutputWriter, background: bool | None = None):
    """The writer :func:`~filvtk.simulation.run` uses for ``writer``'s folder.

    Parameters
    ----------
    writer : a freshly opened OutputWriter (nothing written through it yet)
    background : force the choice; None: :func:`background_available`

    Returns
    -------
    BackgroundWriter | SyncWriter
        a BackgroundWriter owning ``writer`` or, when not in the background (or the fork
        fails), a SyncWriter around it.
    """
    if background is None:
        background = background_available()
    if background:
        try:
            return BackgroundWriter(writer)
        except OSError:                   # no fork (out of memory or processes): write here
            pass
    return SyncWriter(writer)


class _ClosedOnExit:
    """``with writer:`` calls ``writer.close()``; an exception in the block stays the one
    raised (a failure to close is added to it as a note)."""

    def __enter__(self):
        return self

    #: the error closing raised after another one (kept here, and as a note on that one)
    close_error: Exception | None = None

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is None:
            self.close()
            return
        try:                              # keep the run's own exception (e.g. UnstableRun)
            self.close()
        except Exception as err:
            self.close_error = err
            if hasattr(exc, "add_note"):  # Python >= 3.11
                exc.add_note(f"closing the output writer failed too: "
                             f"{type(err).__name__}: {err}")


class SyncWriter(_ClosedOnExit):
    """Write frames and checkpoints in the calling process, at once.

    Parameters
    ----------
    writer : the OutputWriter to write through (closed by :meth:`close`)
    """

    def __init__(self, writer: OutputWriter):
        self.writer = writer
        self.dir = writer.dir

    @property
    def n_frames(self) -> int:
        """The number of frames in the folder."""
        return self.writer.n_frames

    @property
    def last_time(self) -> float:
        """The time of the last frame in the folder (-inf for none)."""
        return self.writer.last_time

    @property
    def status(self) -> dict:
        """:attr:`OutputWriter.status`: what the folder holds now."""
        return self.writer.status

    def write(self, frame: Frame) -> bool:
        """:meth:`OutputWriter.write`."""
        return self.writer.write(frame)

    def checkpoint(self, path: str | os.PathLike, state: dict, frame_time: float) -> None:
        """Write a checkpoint now (:meth:`OutputWriter.checkpoint`)."""
        self.writer.checkpoint(Path(path), state, frame_time)

    def close(self, waiting=None) -> None:
        """:meth:`OutputWriter.close` (idempotent; nothing to wait for: ``waiting`` is not
        called)."""
        self.writer.close()


class BackgroundWriter(_ClosedOnExit):
    """Write frames and checkpoints in a child process forked now, in the order they are sent.

    Parameters
    ----------
    writer : a freshly opened OutputWriter; the child owns it from now on (this process
        never touches its files again, see :meth:`OutputWriter.detach`)

    Raises
    ------
    OSError
        When the child cannot be started (``writer`` is then still usable here).

    Notes
    -----
    ``n_frames`` and ``last_time`` count the frames sent, which the child writes unless it
    reports an error.  :attr:`status` is what the child reported the folder to hold when it
    closed or failed (None before, or when it died).
    """

    def __init__(self, writer: OutputWriter):
        ctx = multiprocessing.get_context("fork")
        self.dir, self.n_frames, self.last_time = writer.dir, writer.n_frames, writer.last_time
        self._conn, child_conn = ctx.Pipe()
        self._written = ctx.Value("q", writer.n_frames, lock=False)   # the child's count
        self._process = ctx.Process(target=_serve, args=(writer, child_conn, self._conn,
                                                         self._written),
                                    name=f"filvtk-writer {writer.dir}")
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:                              # no Ctrl-C in the child before it ignores it
            self._process.start()
        except BaseException:
            self._conn.close()
            raise
        finally:
            child_conn.close()
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        writer.detach()
        self._closed = False
        self._broken = False          # a send was interrupted: the pipe is out of step
        self.status: dict | None = None

    @property
    def pid(self) -> int:
        """The process id of the writer process."""
        return self._process.pid

    def write(self, frame: Frame) -> bool:
        """Send a frame to be written; False (nothing sent) for a frame whose time is not after
        the last one's, as :meth:`OutputWriter.write` decides.

        Raises
        ------
        Exception
            An error the child reported (e.g. OSError for a full disk), with its own type.
        """
        if self._closed:
            raise RuntimeError("BackgroundWriter.write after close()")
        if frame.time <= self.last_time + TIME_TOL:
            return False
        self._send(("frame", frame))
        self.last_time = frame.time
        self.n_frames += 1
        return True

    def checkpoint(self, path: str | os.PathLike, state: dict, frame_time: float) -> None:
        """Send a checkpoint, written once every frame sent before it is on disk.

        ``state`` as from :meth:`Simulation.state_dict <filvtk.simulation.Simulation.state_dict>`
        (it is pickled now: later steps do not change what is written).
        """
        if self._closed:
            raise RuntimeError("BackgroundWriter.checkpoint after close()")
        self._send(("checkpoint", Path(path), state, frame_time))

    def close(self, waiting=None, every: float = WAIT_REPORT) -> None:
        """Let the child write everything sent, close the OutputWriter (final plot, fsync) and
        exit; raise its error if it had one (idempotent).  ``waiting(written, sent,
        finished)`` is called every ``every`` seconds while the child is not done (the frames
        in the folder, of the :attr:`n_frames` it will hold), then once with ``finished``."""
        if self._closed:
            return
        self._closed = True
        waited = False
        try:
            if not self._broken:
                self._send(("close",))
                while waiting is not None and not self._conn.poll(every):
                    waited = True
                    waiting(self._written.value, self.n_frames, False)
                self._receive()           # ("closed",), or the error raised
        finally:
            if waited:
                waiting(self._written.value, self.n_frames, True)
            self._conn.close()            # the child stops at the end of what it got
            self._process.join()

    # --- the pipe ------------------------------------------------------------------------------
    def _send(self, message: tuple) -> None:
        if self._conn.poll():             # the child reported an error: stop now
            self._receive()
        try:
            self._conn.send(message)
        except (BrokenPipeError, ConnectionResetError):
            self._broken = True           # the child is gone: its error is in the pipe
            self._receive()
        except BaseException:             # e.g. Ctrl-C in mid-message
            self._broken = True
            raise

    def _receive(self) -> tuple:
        """The child's next message; its error raised; EOF raised as RuntimeError."""
        try:
            message = self._conn.recv()
        except (EOFError, OSError):
            self._broken = True
            self._process.join()
            remove_temp_files(self.dir)   # what the dead writer was writing (the lock is ours)
            raise OutputError(None, f"the background writer process died "
                              f"({_exit_reason(self._process.exitcode)})", str(self.dir)
                              ) from None
        if message[0] == "error":
            self._broken = True
            _, error, text, self.status = message
            raise error from _ChildTraceback(text)
        if message[0] == "closed":
            self.status = message[1]
        return message


def _exit_reason(code: int | None) -> str:
    """'killed by SIGKILL', 'exit code 1', ..."""
    if code is not None and code < 0:
        with suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


class _ChildTraceback(Exception):
    """The traceback of an error in the writer process, as text (the cause of the re-raise)."""

    def __str__(self) -> str:
        return "\n" + self.args[0]


# --- the child -----------------------------------------------------------------------------
#: seconds of wall time between two plots of ``diagnostics.png`` in the child (one costs it
#: 0.15 s on the clover).  A plot still being drawn when the run closes the writer delays the
#: close by what is left of it: about one run in 20 (0.15 s / PLOT_INTERVAL), by 0.08 s.
PLOT_INTERVAL = 3.0

#: messages the child takes off the pipe ahead of writing them.  The pipe alone holds about
#: 200 kB (5 frames of a 256-node rod): while the child imports matplotlib (0.3 s) it would fill
#: and stall the run (by 0.18 s on the clover), so a thread empties it into this queue.
INBOX_SIZE = 64


def _serve(writer: OutputWriter, conn, parent_conn, written) -> None:
    """The writer process: write what arrives, in order, until "close" or the end of the pipe
    (the frames in the folder into the shared ``written``)."""
    parent_conn.close()                   # else the pipe never ends when the parent dies
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    inbox: queue.Queue[bytes | None] = queue.Queue(INBOX_SIZE)
    threading.Thread(target=_fill_inbox, args=(conn, inbox), name="filvtk-writer-inbox",
                     daemon=True).start()
    _import_plotting()
    diagnostics = writer.diagnostics
    diagnostics.plot_interval = math.inf              # not after a frame: when idle, below
    try:
        while True:
            if inbox.empty():                         # nothing to write: plot, if it is due
                try:
                    diagnostics.plot_if_new(PLOT_INTERVAL)
                except OSError as err:                # a full disk: the run's OutputError
                    raise output_error(err, err.filename or writer.dir) from err
            if (data := inbox.get()) is None:
                break
            message = pickle.loads(data)
            kind = message[0]
            if kind == "frame":
                writer.write(message[1])
                written.value = writer.n_frames
            elif kind == "checkpoint":
                writer.checkpoint(*message[1:])
            elif kind == "close":
                writer.close()
                with suppress(OSError):   # the parent stopped waiting (a second Ctrl-C)
                    conn.send(("closed", writer.status))
                return
            else:
                raise RuntimeError(f"unknown message {kind!r} to the background writer")
        writer.close()                    # the parent is gone: keep what it sent
    except BaseException as exc:          # noqa: B036 (everything goes back to the parent)
        with suppress(Exception):
            writer.close()
        _report(conn, exc, writer.status)
        raise SystemExit(1) from None


def _fill_inbox(conn, inbox: queue.Queue) -> None:
    """Move the pipe's messages (pickled) into ``inbox``, then None at the end of the pipe."""
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):
            inbox.put(None)
            return
        inbox.put(data)


def _import_plotting() -> None:
    """Import what ``diagnostics.png`` needs now, while the parent steps (0.4 s).

    Without the docstrings that matplotlib writes, while it imports, for the ``set`` method of
    every Artist class it defines (a list of all their properties, 0.1 s of the 0.4): nothing
    in this process reads a docstring, and what is drawn does not depend on them.  Its
    ``kwdoc``, which writes those lists, is itself again once the import is done."""
    with suppress(ImportError):
        import matplotlib.artist as artist

        kwdoc = getattr(artist, "kwdoc", None)
        if kwdoc is not None:
            artist.kwdoc = _no_kwdoc
        try:
            import matplotlib.backends.backend_agg  # noqa: F401
            import matplotlib.figure  # noqa: F401
        finally:
            if kwdoc is not None:
                artist.kwdoc = kwdoc


def _no_kwdoc(artist) -> str:
    """What matplotlib's ``kwdoc`` stands in for while the writer imports matplotlib."""
    return ""


def _report(conn, exc: BaseException, status: dict) -> None:
    """Send ``exc`` (and the folder's ``status``) to the parent: itself if it pickles, else a
    RuntimeError with its text."""
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        exc = RuntimeError(f"{type(exc).__name__}: {exc}")
    with suppress(OSError):               # the parent may be gone
        conn.send(("error", exc, text, status))

