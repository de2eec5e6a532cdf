"""Checkpoints: the exact solver state of a run in ``DIR/checkpoint.h5`` (HDF5), for ``--resume``.

A checkpoint holds what :meth:`Simulation.state_dict <filvtk.simulation.Simulation.state_dict>`
returns: the attributes ``scene_key`` (the fingerprint of the scene), ``frame_time`` (the
time of the frame the state belongs to) and ``frames`` (how many frames the output folder holds
up to and including that one: a resumed run keeps exactly these, by index), a group ``stepper``
(the stepper's state and multistep history) and a group ``model`` (the model's own state, e.g.
a warm start; empty when it has none), one dataset per key.

The file is built in memory and then written with one atomic replacement (:mod:`.atomic`): a
run killed while writing one, or a full disk, leaves the previous checkpoint and no temporary
file, and HDF5 never sees a failing write.  A checkpoint that cannot be read, was not made by
filvtk, or holds a non-finite solver state is *damaged* (:func:`load_checkpoint`).

:func:`~filvtk.simulation.run` reads one with :func:`load_checkpoint`, and its writer
(:mod:`.background`) writes them with :func:`write_checkpoint`, which needs no Simulation.
h5py is imported only when a checkpoint is written or read.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .atomic import atomic_write_bytes

__all__ = ["PARTS", "save_checkpoint", "checkpoint_bytes", "write_checkpoint", "load_checkpoint"]

#: the groups of a checkpoint: the stepper's state (always), the model's (when it has one)
PARTS = ("stepper", "model")


def save_checkpoint(sim, path: str | os.PathLike, frame_time: float,
                    frames: int | None = None) -> None:
    """Write the exact solver state of ``sim`` to ``path`` atomically.

    Parameters
    ----------
    sim : a :class:`~filvtk.simulation.Simulation` (anything with ``state_dict()``)
    path : the checkpoint file
    frame_time : the time of the frame the state belongs to
    frames : the number of frames in the output folder up to that frame (None: unknown)
    """
    write_checkpoint(path, sim.state_dict(), frame_time, frames)


def checkpoint_bytes(state: dict, frame_time: float, frames: int | None = None) -> bytes:
    """The HDF5 file of a checkpoint, built in memory (see :func:`write_checkpoint`)."""
    import h5py

    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as h5:
        h5.attrs["scene_key"] = state["scene_key"]
        h5.attrs["frame_time"] = frame_time
        if frames is not None:
            h5.attrs["frames"] = int(frames)
        if state.get("ended"):              # why the physics ended the run at this state
            h5.attrs["ended"] = state["ended"]
        for part in PARTS:
            grp = h5.create_group(part)
            for key, value in state.get(part, {}).items():
                grp[key] = np.asarray(value)
    return buffer.getvalue()


def write_checkpoint(path: str | os.PathLike, state: dict, frame_time: float,
                     frames: int | None = None) -> None:
    """Write a state from :meth:`Simulation.state_dict` to ``path`` atomically.

    Parameters
    ----------
    path : the checkpoint file (replaced atomically)
    state : ``scene_key`` and the dicts ``stepper`` (and optionally ``model``) of arrays
    frame_time : the time of the frame the state belongs to
    frames : the number of frames the output folder holds up to that frame

    Raises
    ------
    OSError
        when the file cannot be written (its ``filename`` is ``path``); ``path`` is then
        unchanged.
    """
    data = checkpoint_bytes(state, frame_time, frames)
    try:
        atomic_write_bytes(Path(path), data)
    except OSError as err:
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


def load_checkpoint(path: str | os.PathLike) -> tuple[dict, float]:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Returns
    -------
    state : dict
        for :meth:`Simulation.load_state <filvtk.simulation.Simulation.load_state>`: its
        ``scene_key``, ``stepper`` and, when the model saved any, ``model``; and ``frames``,
        the number of frames the folder holds up to the checkpoint's frame, when it was
        recorded (checkpoints of filvtk 0.1.0 before this did not)
    frame_time : float
        the time of the frame the state belongs to

    Raises
    ------
    SceneError
        ``key="--resume"`` when the file is damaged: it cannot be read, is not a checkpoint,
        or its solver state is not finite.
    """
    import h5py

    def damaged(why: str):
        return SceneError(f"damaged checkpoint ({why}); run with --overwrite to start afresh",
                          str(path), "--resume", True)

    try:
        with h5py.File(path, "r") as h5:
            state = {"scene_key": str(h5.attrs["scene_key"])}
            for part in PARTS:
                if part in h5 and (part == "stepper" or len(h5[part])):
                    state[part] = {k: v[()] for k, v in h5[part].items()}
            frame_time = float(h5.attrs["frame_time"])
            frames = int(h5.attrs["frames"]) if "frames" in h5.attrs else None
            if frames is not None:
                state["frames"] = frames
            if "ended" in h5.attrs:
                state["ended"] = str(h5.attrs["ended"])
    except (OSError, KeyError, TypeError, ValueError, AttributeError) as err:
        text = str(err).split("(")[0].strip() or type(err).__name__
        raise damaged(f"not a filvtk checkpoint: {text}") from None
    if not state.get("stepper"):
        raise damaged("it holds no solver state")
    for key, value in state["stepper"].items():
        value = np.asarray(value)
        if value.dtype.kind in "biufc" and not np.isfinite(value).all():
            raise damaged(f"its solver state {key!r} is not finite")
    if not np.isfinite(frame_time) or frame_time < 0 or (frames is not None and frames < 1):
        raise damaged(f"frame_time = {frame_time!r}, frames = {frames!r}")
    return state, frame_time
