"""One writer per output folder: an exclusive ``flock`` on ``DIR/.filvtk.lock``.

:class:`~filvtk.output.OutputWriter` takes the lock before it touches anything in the folder
(``scene.toml``, the truncation of a resumed run) and keeps it until it is closed, so that two
runs never write one folder at the same time.  A second run waits for the lock (by default up to
10 s: e.g. the background writer of a killed run finishing its last frames before a
``--resume``), then gives up with a :class:`~filvtk.errors.SceneError`.

The lock belongs to the open file, not to the process: a process forked while holding it shares
it, and it is released when the last descriptor of the file is closed (by hand, or when the last
process holding one exits, however it exits).  It is never unlocked explicitly, since that would
also release it for a forked process that shares it.  The lock file itself is left in place
(deleting it would let two runs lock two different files).  Where ``fcntl`` is missing (not
POSIX), or the file system does not support ``flock``, there is no lock.
"""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

from ..errors import SceneError

__all__ = ["LOCK_NAME", "FolderLock"]

#: the lock file in the output folder
LOCK_NAME = ".filvtk.lock"

# errors of flock that mean "this file system has no locks", not "somebody holds it"
_UNSUPPORTED = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.ENOSYS}


class FolderLock:
    """Hold the exclusive lock of an output folder (acquired by the constructor).

    Parameters
    ----------
    folder : the output folder (it must exist)
    timeout : seconds to wait for another holder to release it
    poll : seconds between two attempts while waiting

    Raises
    ------
    SceneError
        ``key="--out"``, ``value=folder`` when another process still holds the lock after
        ``timeout`` seconds.
    OSError
        When the lock file cannot be created.
    """

    def __init__(self, folder: str | os.PathLike, timeout: float = 10.0, poll: float = 0.05):
        self.path = Path(folder) / LOCK_NAME
        self._file = None
        try:
            import fcntl
        except ImportError:
            return
        file = open(self.path, "ab", buffering=0)    # closed (and so released) when collected
        deadline = time.monotonic() + timeout
        try:
            while True:
                try:
                    fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() >= deadline:
                        raise SceneError(
                            f"another filvtk run is writing there (it holds {self.path}; "
                            f"waited {timeout:g} s); wait for it to end or choose another --out",
                            key="--out", value=str(folder)) from None
                    time.sleep(poll)
        except OSError as err:
            file.close()
            if err.errno in _UNSUPPORTED:
                return
            raise
        except BaseException:
            file.close()
            raise
        self._file = file

    def release(self) -> None:
        """Close this process's descriptor of the lock (idempotent).

        The lock is released when no process has the file open any more: at once, unless a
        process forked meanwhile still holds its copy of the descriptor.
        """
        if self._file is not None:
            self._file.close()
            self._file = None
