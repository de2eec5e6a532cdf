"""Background work of the dashboard: ``filvtk run`` and ``filvtk render`` in child processes.

A child process keeps the server responsive (the simulation and the movie encoder do not hold
its GIL), gives the run the command line's exact behaviour (validation, exit codes, the
one-line errors) and can be stopped on its own.  Progress is read from the child's tqdm bar on
stderr; the last other line of stderr is its message.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["Job"]

_BAR = re.compile(r"(\d+)/(\d+) \[")
_KEEP = 16384                      # characters of stderr kept
_STATUS = {0: "done", 2: "bad input", 3: "unstable", 130: "interrupted"}


class Job:
    """``python -m filvtk ARGS...`` running in the background.

    Parameters
    ----------
    args : the command line after ``filvtk`` (e.g. ``["run", "scene.toml", "--progress"]``)
    label : what the page calls it
    cwd : working folder of the child
    """

    def __init__(self, args: list[str], label: str, cwd: Path | None = None):
        self.args, self.label = list(args), label
        self._buffer = ""
        self._lock = threading.Lock()
        self.proc = subprocess.Popen([sys.executable, "-m", "filvtk", *self.args],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, cwd=cwd)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        stream = self.proc.stderr
        while chunk := stream.read1(4096):
            with self._lock:
                self._buffer = (self._buffer + chunk.decode("utf-8", "replace"))[-_KEEP:]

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
        """``running``, ``done``, ``bad input``, ``unstable``, ``interrupted`` or ``failed``."""
        code = self.proc.poll()
        if code is None:
            return "running"
        return _STATUS.get(code, "failed")

    @property
    def progress(self) -> float:
        """Fraction done, from the child's progress bar (1.0 once it ended well)."""
        if self.proc.poll() == 0:
            return 1.0
        found = _BAR.findall(self.stderr)
        if not found:
            return 0.0
        done, total = (int(v) for v in found[-1])
        return min(1.0, done / total) if total else 0.0

    @property
    def message(self) -> str:
        """The child's last line on stderr that is not its progress bar."""
        self.finish(timeout=0.0)
        lines = [ln.strip() for ln in re.split(r"[\r\n]+", self.stderr)]
        lines = [ln for ln in lines if ln and not _BAR.search(ln)]
        return lines[-1] if lines else ""

    def finish(self, timeout: float = 2.0) -> None:
        """Wait (briefly) for the stderr reader once the child has ended."""
        if self.proc.poll() is not None:
            self._reader.join(timeout)

    def cancel(self) -> None:
        """Stop the child (this one process, by its pid) and wait for it."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.finish()
