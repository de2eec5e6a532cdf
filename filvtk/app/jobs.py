"""Background work of the dashboard: ``filvtk run`` and ``filvtk render`` in child processes.

A child process keeps the server responsive (the simulation and the movie encoder do not hold
its GIL), gives the run the command line's exact behaviour (validation, exit codes, the
one-line errors) and can be stopped on its own.  The child reports through ``--events FD``: one
JSON line per event on a pipe (:class:`filvtk.events.EventStream`: start, progress, frame, and
an end line with its status and message), read here by a thread; its stderr is kept for a
message when it dies without an end line.  :meth:`Job.stop` sends SIGTERM, which the child
takes as a stop request: it stops between steps, writes its checkpoint and ends with status
``stopped``; the same arguments with ``--resume`` continue it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["Job"]

_KEEP = 16384                      # characters of stderr kept
#: the status of a child that ended without an end line, by exit code
_STATUS = {0: "done", 2: "bad input", 3: "unstable", 4: "output failed", 130: "interrupted"}


class Job:
    """``python -m filvtk ARGS... --events FD`` running in the background.

    Parameters
    ----------
    args : the command line after ``filvtk`` (e.g. ``["run", "scene.toml", "--out", "o"]``)
    label : what the page calls it
    cwd : working folder of the child
    """

    def __init__(self, args: list[str], label: str, cwd: Path | None = None):
        self.args, self.label = list(args), label
        self._buffer = ""
        self._lock = threading.Lock()
        self.last_progress: dict = {}      # the child's latest progress line
        self.last_output: dict = {}        # its latest output line (writing the frames left)
        self.frames = 0                    # frame lines received
        self.end: dict | None = None       # the child's end line, once it came
        self.stopping = False
        read, write = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "filvtk", *self.args, "--events", str(write)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                cwd=cwd, pass_fds=(write,))
        except BaseException:
            os.close(read)
            raise
        finally:
            os.close(write)
        self._readers = [threading.Thread(target=self._read_stderr, daemon=True),
                         threading.Thread(target=self._read_events, args=(read,), daemon=True)]
        for reader in self._readers:
            reader.start()

    def _read_stderr(self) -> None:
        stream = self.proc.stderr
        while chunk := stream.read1(4096):
            with self._lock:
                self._buffer = (self._buffer + chunk.decode("utf-8", "replace"))[-_KEEP:]

    def _read_events(self, fd: int) -> None:
        with open(fd, encoding="utf-8", errors="replace") as stream:
            for line in stream:
                try:
                    event = json.loads(line)
                except ValueError:
                    continue
                kind = event.get("event")
                with self._lock:
                    if kind == "progress":
                        self.last_progress = event
                    elif kind == "output":
                        self.last_output = event
                    elif kind == "frame":
                        self.frames += 1
                    elif kind == "end":
                        self.end = event

    @property
    def stderr(self) -> str:
        """What the child wrote to stderr (the last 16 kB)."""
        with self._lock:
            return self._buffer

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    @property
    def status(self) -> str:
        """``running``, ``stopping``, then the child's end status: ``done``, ``stopped``,
        ``bad input``, ``unstable``, ``output failed`` (exit 4: a full disk, an I/O error),
        ``interrupted`` or ``failed``."""
        code = self.proc.poll()
        if code is None:
            return "stopping" if self.stopping else "running"
        self.finish()
        if self.end is not None:
            return str(self.end.get("status", "failed"))
        return _STATUS.get(code, "failed")

    @property
    def progress(self) -> float:
        """Fraction done, from the child's progress lines (1.0 once it ended well)."""
        if self.proc.poll() == 0:
            return 1.0
        with self._lock:
            step, total = self.last_progress.get("step"), self.last_progress.get("total")
        return min(1.0, step / total) if step is not None and total else 0.0

    @property
    def message(self) -> str:
        """The child's end message, else its last line on stderr."""
        self.finish(timeout=0.0)
        if self.end is not None and self.end.get("message"):
            return str(self.end["message"])
        lines = [ln.strip() for ln in re.split(r"[\r\n]+", self.stderr)]
        lines = [ln for ln in lines if ln]
        return lines[-1] if lines else ""

    @property
    def summary(self) -> str:
        """One line for the page while it runs: ``label: t = 1.2 / 12, 450 steps/s, 0:20 to
        go`` (from its latest progress line), ``label: writing frames 3 / 11`` while the run
        waits for its writer after the last step, or ``label: stopping``."""
        if self.stopping:
            return f"{self.label}: stopping"
        with self._lock:
            p, out = dict(self.last_progress), dict(self.last_output)
        if out and not out.get("finished"):
            return f"{self.label}: writing frames {out.get('written')} / {out.get('sent')}"
        if "time" not in p:
            return f"{self.label}: starting" if "total" not in p else \
                f"{self.label}: {p.get('step', 0)} / {p['total']}"
        text = f"{self.label}: t = {p['time']:.4g} / {p['end']:g}"
        if p.get("steps_per_second"):
            text += f", {p['steps_per_second']:.0f} steps/s"
        if p.get("eta") is not None:
            minutes, seconds = divmod(round(p["eta"]), 60)
            text += f", {minutes}:{seconds:02d} to go"
        return text

    def finish(self, timeout: float = 2.0) -> None:
        """Wait (briefly) for the readers once the child has ended."""
        if self.proc.poll() is not None:
            for reader in self._readers:
                reader.join(timeout)

    def stop(self) -> None:
        """Ask the child to stop (SIGTERM to this one process): a run stops between steps
        with a checkpoint; returns at once (:attr:`status` is ``stopping`` until it ended)."""
        if self.proc.poll() is None:
            self.stopping = True
            self.proc.terminate()

    def cancel(self) -> None:
        """Stop the child (this one process, by its pid) and wait for it (killed after 5 s)."""
        self.stop()
        if self.proc.poll() is None:
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.finish()
