"""Atomic file replacement: a reader sees the old file or the new one, never a partial one.

Every file of an output folder is written to a hidden temporary name in the same folder and
renamed over its final name with :func:`os.replace`, which is atomic on POSIX file systems: a
reader sees, and a process killed at any moment leaves, the old file or the new one, never a
partial one.  If anything fails before the rename, the temporary file is removed and the
previous file under the final name is untouched.

``fsync=True`` (the default) also flushes the new file to stable storage before the rename,
which only matters for a crash of the whole machine (power loss), and costs 0.3 to 5 ms per
file here; the per-frame output files pass ``fsync=False``.  Without fsync, a file that already
exists is replaced by swapping the two names (Linux ``renameat2(RENAME_EXCHANGE)``, just as
atomic) and deleting the old file: a plain rename over an existing file makes ext4 write the new
file's data out first (its ``auto_da_alloc`` heuristic), which cost 0.1 to 3 ms per ``.pvd``
here, against 15 microseconds for the swap.  Where the swap is not available (another system,
a file system without it) the plain rename is used.
"""

from __future__ import annotations

import ctypes
import functools
import os
import secrets
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "fsync_path",
           "remove_temp_files"]


def _temp_name(path: Path) -> Path:
    """A fresh hidden name next to ``path`` (same folder, so the rename stays atomic)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def remove_temp_files(folder: str | os.PathLike, pattern: str) -> None:
    """Delete the temporary files that atomic writes of ``folder/pattern`` (a glob, e.g.
    ``"tube_*.vtp"``) left behind when their process was killed."""
    for tmp in Path(folder).glob(f".{pattern}.*.tmp"):
        tmp.unlink(missing_ok=True)


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file that some other library has written and closed to stable storage."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@functools.cache
def _renameat2():
    """glibc's ``renameat2``, or None (not Linux, or a C library without it)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def _swap(a: Path, b: Path) -> bool:
    """Exchange the names ``a`` and ``b`` atomically; False when that cannot be done (no
    ``renameat2``, a file system without ``RENAME_EXCHANGE``, or nothing under ``b`` yet)."""
    fn = _renameat2()
    at_fdcwd, rename_exchange = -100, 2
    return fn is not None and fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b),
                                 rename_exchange) == 0


@contextmanager
def atomic_path(path: str | os.PathLike, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it over ``path`` when the block succeeds.

    The block must create and close the file under the yielded name (e.g. hand it to a VTK
    writer).  On success the file is fsynced and renamed over ``path`` (``os.replace``), or,
    with ``fsync=False``, swapped with the previous file, which is then deleted (see the module
    docstring); when the block raises, or the rename fails, the temporary file is removed and
    ``path`` keeps its previous content (an OSError about the temporary file is raised again
    naming ``path``).

    Parameters
    ----------
    path : the final file name
    fsync : flush the file to stable storage before the rename

    Examples
    --------
    >>> with atomic_path("out/frame.vtp") as tmp:   # doctest: +SKIP
    ...     writer.SetFileName(str(tmp)); writer.Write()
    """
    final = Path(path)
    tmp = _temp_name(final)
    try:
        yield tmp
        if fsync:
            fsync_path(tmp)
        if not fsync and _swap(tmp, final):
            tmp.unlink()                                # the previous file, now under tmp
        else:
            os.replace(tmp, final)
    except OSError as err:                              # named by the file meant, not tmp
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        if err.filename in (None, str(tmp), os.fsencode(tmp)):
            raise OSError(err.errno, err.strerror, str(final)) from err
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes | Iterable[bytes | memoryview],
                       fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    ``data`` is one bytes-like object or an iterable of them, written one after the other
    (e.g. a header and numpy arrays, without joining them first).  The new file gets the usual
    permissions (0o666 minus the umask), like ``open(path, "wb")``.
    """
    chunks = [data] if isinstance(data, (bytes, bytearray, memoryview)) else data
    with atomic_path(path, fsync) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.writelines(chunks)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8",
                      fsync: bool = True) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode(encoding), fsync)
