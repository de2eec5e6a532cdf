"""The output folder as a whole: is there a previous run in it, clearing it for ``--overwrite``,
the temporary files of killed writers, and the free space a frame needs.

A folder **holds a run** when any of :data:`RUN_FILES` is in it (a run killed at its start has
written ``scene.toml`` at least).  A fresh run refuses such a folder unless it is told to
overwrite it (``filvtk run --overwrite``); :func:`clear_run` then deletes the previous run's
files, and only those: the names of :data:`RUN_FILES` and the frame files
``centerline/*.vtp``, ``tube/*.vtp``; movies, stills and anything else kept there stay.  A
folder that holds a sweep (:data:`SWEEP_FILE`) takes no run, and one that holds a run takes no
sweep, ``--overwrite`` or not (:func:`refuse_sweep_folder`, :func:`refuse_run_folder`): the
two would mix, and neither command's ``--overwrite`` clears the other's files.

Every file of a run is written under a hidden temporary name first (:mod:`.atomic`); a process
killed in the middle leaves such a file behind.  :func:`remove_temp_files` deletes them; the
writer of the folder calls it when it starts (holding the folder's lock, so no live writer's
file is touched).

**Free space.**  A full disk must not reach HDF5 (which can leave ``state.h5`` with a half
written frame, or crash): before a frame is written, :func:`require_space` compares the free
space (``statvfs``) with what the frame's files will take plus :data:`SPACE_MARGIN`, and raises
:class:`~filvtk.errors.OutputError` (ENOSPC) when it does not fit, before any of its files is
touched.  Another process filling the disk between the check and the write is still caught by
the writers themselves (every error becomes an OutputError naming the file), only not before
the write.
"""

from __future__ import annotations

import errno
import os
import re
from pathlib import Path

import numpy as np

from ..errors import OutputError, SceneError

__all__ = ["RUN_FILES", "SWEEP_FILE", "SERIES", "SPACE_MARGIN", "DISK_ERRORS", "holds_run",
           "refuse_previous_run", "refuse_sweep_folder", "refuse_run_folder", "clear_run",
           "remove_run", "remove_temp_files", "free_bytes", "require_space", "disk_bytes",
           "mesh_bytes", "folder_problem"]

#: the files that make a folder hold a run
RUN_FILES = ("scene.toml", "diagnostics.csv", "centerline.pvd", "tube.pvd", "state.h5",
             "checkpoint.h5", "diagnostics.png", "centerline.vtkhdf", "tube.vtkhdf")
#: the file that makes a folder hold a sweep (``filvtk.sweeps.RESOLVED``; its points are in
#: ``points/``)
SWEEP_FILE = "sweep.toml"
#: the per-frame series (``NAME.pvd`` and ``NAME/NAME_NNNNNN.vtp``)
SERIES = ("centerline", "tube")
#: bytes kept free beyond the next frame's files: closing ``state.h5`` (its metadata) and the
#: csv needs a few kB; a run stops cleanly (exit 4) rather than use the last of them
SPACE_MARGIN = 32 * 1024

_TEMP = re.compile(r"^\..+\.\d+\.[0-9a-f]{8}\.tmp$")      # atomic._temp_name
_FRAME = re.compile(r"^(centerline|tube)_\d+\.vtp$")


def holds_run(folder: str | os.PathLike) -> list[str]:
    """The :data:`RUN_FILES` present in ``folder`` (empty: it holds no run)."""
    folder = Path(folder)
    return [name for name in RUN_FILES if (folder / name).exists()] if folder.is_dir() else []


def clear_run(folder: str | os.PathLike) -> None:
    """Delete a previous run's files from ``folder`` (see the module docstring)."""
    folder = Path(folder)
    for name in RUN_FILES:
        (folder / name).unlink(missing_ok=True)
    for series in SERIES:
        sub = folder / series
        if sub.is_dir():
            for path in sub.iterdir():
                if (_FRAME.match(path.name) or _TEMP.match(path.name)) and not path.is_dir():
                    path.unlink(missing_ok=True)      # a folder of that name is not ours
    remove_temp_files(folder)


def remove_run(folder: str | os.PathLike, created: bool) -> None:
    """Take back what a run that turned out to be a bad scene wrote (its t = 0 frame, a
    checkpoint): its files, and when it ``created`` the folder, the folder, its series
    subfolders and lock file if nothing else is in them."""
    from .lock import LOCK_NAME

    folder = Path(folder)
    clear_run(folder)
    if created:
        for sub in (folder / name for name in SERIES):
            if sub.is_dir() and not any(sub.iterdir()):
                sub.rmdir()
        (folder / LOCK_NAME).unlink(missing_ok=True)
        if folder.is_dir() and not any(folder.iterdir()):
            folder.rmdir()


def remove_temp_files(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that killed writers left in ``folder`` and in its series
    subfolders; returns them."""
    folder = Path(folder)
    removed = []
    for where in (folder, *(folder / s for s in SERIES)):
        if not where.is_dir():
            continue
        for path in where.iterdir():
            if _TEMP.match(path.name) and path.is_file():
                path.unlink(missing_ok=True)
                removed.append(path)
    return removed


def free_bytes(folder: str | os.PathLike) -> int | None:
    """Bytes an unprivileged process may still write on ``folder``'s file system (None when
    the system cannot tell)."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return None
    return st.f_bavail * st.f_frsize


def disk_bytes(nbytes: int, block: int = 4096) -> int:
    """``nbytes`` rounded up to whole blocks: what a file of that size takes on disk."""
    return -(-int(nbytes) // block) * block


def require_space(folder: str | os.PathLike, nbytes: int, path: str | os.PathLike) -> None:
    """Raise OutputError (ENOSPC, naming ``path``) unless ``nbytes`` plus :data:`SPACE_MARGIN`
    are free on ``folder``'s file system."""
    free = free_bytes(folder)
    if free is not None and free < nbytes + SPACE_MARGIN:
        raise OutputError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} ({free >> 10} kB free; "
                          f"the next frame needs about {nbytes >> 10} kB, and "
                          f"{SPACE_MARGIN >> 10} kB are kept to close the files cleanly)",
                          str(path))


def mesh_bytes(mesh) -> int:
    """The bytes of a mesh's arrays (its ``.vtp`` file is that plus a small header)."""
    arrays = [mesh.points, *mesh.point_data.values(), *mesh.field_data.values()]
    for cells in (mesh.lines, mesh.strips):
        if cells is not None:
            arrays += [cells.connectivity, cells.offsets]
    return sum(np.asarray(a).nbytes + 8 for a in arrays)


#: errno values that mean the disk (not the user's --out) failed: exit code 4, not 2
DISK_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG, errno.EROFS}


def folder_problem(err: OSError) -> str:
    """Why a folder could not be made or written, for a line: "a file is in the way" (the
    folder, or one above it, is a file), else the OS's reason."""
    if isinstance(err, (FileExistsError, NotADirectoryError)):
        return "a file is in the way"
    return err.strerror or str(err)


def refuse_previous_run(folder: Path) -> None:
    """A SceneError (``key="--out"``) when ``folder`` holds a run (:func:`holds_run`)."""
    found = holds_run(folder)
    if found:
        raise SceneError(f"the folder holds a previous run ({', '.join(found)}); use --resume "
                         "to continue it or --overwrite to replace it", key="--out",
                         value=str(folder))


def refuse_sweep_folder(folder: Path) -> None:
    """A SceneError (``key="--out"``) when ``folder`` holds a sweep: a run there would mix its
    files with the sweep's, which ``--overwrite`` (a run's files only) would not clear."""
    if (Path(folder) / SWEEP_FILE).is_file():
        raise SceneError(f"the folder holds a sweep ({SWEEP_FILE}, points/), not a run: give "
                         "the run another --out (--overwrite replaces only a previous run)",
                         key="--out", value=str(folder))


def refuse_run_folder(folder: Path) -> None:
    """A SceneError (``key="--out"``) when ``folder`` holds a run (:func:`holds_run`): the
    sweep's folder of :func:`refuse_sweep_folder`'s rule, the other way round."""
    found = holds_run(folder)
    if found:
        raise SceneError(f"the folder holds a run ({', '.join(found)}), not a sweep: give the "
                         "sweep another --out (--overwrite replaces only a previous sweep)",
                         key="--out", value=str(folder))
