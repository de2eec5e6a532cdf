"""Atomic file replacement: a reader sees the old file or the new one, never a partial one.

Every file of an output folder is written to a hidden temporary name in the same folder, flushed
to disk (fsync) and renamed over its final name with :func:`os.replace`, which is atomic on POSIX
file systems.  If anything fails before the rename, the temporary file is removed and the
previous file under the final name is untouched.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "fsync_path"]


def _temp_name(path: Path) -> Path:
    """A fresh hidden name next to ``path`` (same folder, so the rename stays atomic)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file that some other library has written and closed to stable storage."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it over ``path`` when the block succeeds.

    The block must create and close the file under the yielded name (e.g. hand it to a VTK
    writer).  On success the file is fsynced and renamed over ``path`` (``os.replace``); when
    the block raises, or the rename fails, the temporary file is removed and ``path`` keeps its
    previous content.

    Parameters
    ----------
    path : the final file name

    Examples
    --------
    >>> with atomic_path("out/frame.vtp") as tmp:   # doctest: +SKIP
    ...     writer.SetFileName(str(tmp)); writer.Write()
    """
    final = Path(path)
    tmp = _temp_name(final)
    try:
        yield tmp
        fsync_path(tmp)
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    The new file gets the usual permissions (0o666 minus the umask), like ``open(path, "wb")``.
    """
    with atomic_path(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode(encoding))
