"""The loop of :func:`filvtk.simulation.run`: a Simulation's frames and checkpoints to its
output folder's writer, in a background process where it can (:mod:`.background`).

An error of the writer (an :class:`~filvtk.errors.OutputError`, or the guard's
:class:`~filvtk.errors.UnstableRun` on a resolved frame) is thrown into the Simulation's
frames, so that its end callbacks hear how the run ended; either error, and an UnstableRun of
the Simulation itself, leaves with ``output``, what the folder then holds (the writer's
``status``), and ``output_error``, an error the writer raised while it was closed after it.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import OutputError, UnstableRun
from .background import background_writer

__all__ = ["write_frames"]


def write_frames(sim, writer, ckpt: Path, resume_time: float | None, waiting=None
                 ) -> tuple[int, int]:
    """Write the frames of ``sim`` (a :class:`~filvtk.simulation.Simulation`) through the
    OutputWriter ``writer``, with a checkpoint to ``ckpt`` every ``output.checkpoint_every``,
    at the end and where the physics or a stop request ends the run; frames at or before
    ``resume_time`` are already in the folder.  ``waiting``: called while a background writer
    finishes (:meth:`BackgroundWriter.close <filvtk.output.background.BackgroundWriter.close>`).
    Returns (frames written, the step it started from)."""
    scene = sim.scene
    frames_per_ckpt = max(1, round(scene.output.checkpoint_every / scene.output.every))
    written, steps0 = 0, sim.step
    frames = sim.frames(resolve=False)               # the writer resolves them
    output = background_writer(writer)               # writes in another process where it can
    try:
        with output:
            for frame in frames:
                if resume_time is not None and frame.time <= resume_time + 1e-9:
                    continue
                try:
                    output.write(frame)
                    written += 1
                    if sim.stopped:                  # the stop frame: checkpoint below
                        continue
                    index = round(frame.time / scene.output.every)
                    if index % frames_per_ckpt == 0 or sim.done \
                            or sim.message:
                        output.checkpoint(ckpt, sim.state_dict(), frame.time)
                except (UnstableRun, OutputError) as err:     # from the writer
                    frames.throw(err)                # the end callbacks hear how it ended
            if sim.stopped:
                output.checkpoint(ckpt, sim.state_dict(), sim.output_time)
            output.close(waiting)
    except (UnstableRun, OutputError) as err:
        if isinstance(err, UnstableRun) and steps0 == 0 and err.time == 0.0:
            raise sim._start_error(err) from None     # the writer's guard on the first frame
        err.output = output.status
        err.output_error = getattr(output, "close_error", None)
        raise
    return written, steps0
