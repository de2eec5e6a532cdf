"""Off-screen movies and stills of an output folder (``filvtk render``).

:func:`render_movie` shows every frame in a :class:`~filvtk.render.SeriesView` and writes the
pictures into an h264 mp4 (imageio-ffmpeg's own ffmpeg) or an animated GIF (Pillow), chosen by
the movie's suffix (anything else is refused), and every K-th one as a PNG still.  The folders
of the movie and the stills are checked before the first frame is rendered; a movie that
cannot be written is a one-line SceneError (ffmpeg's own messages never reach the terminal).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time as _time
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SceneError
from .look import Look
from .output.reader import RunData, read_run
from .render import DEFAULT_FIELD, SeriesView, default_movie_path

__all__ = ["RenderResult", "MOVIE_SUFFIXES", "parse_size", "check_movie_path", "render_movie"]

MOVIE_SUFFIXES = (".mp4", ".gif")
CRF = 15            # h264 quality (0 lossless .. 51 worst; imageio-ffmpeg's quality 7 of 10)
#: frames per second a movie may have, by kind: above 240 an mp4's rate no longer reads back
#: (imageio-ffmpeg reads 1000 as 0), and a GIF's frame time is whole hundredths of a second,
#: which browsers show as 0.1 s when under 0.02 s
FPS_RANGE = {".mp4": (0.01, 240.0), ".gif": (0.01, 50.0)}


@dataclass
class RenderResult:
    """What :func:`render_movie` wrote and how long it took."""

    movie: Path
    stills: list[Path] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0

    @property
    def seconds_per_frame(self) -> float:
        return self.seconds / self.frames if self.frames else float("nan")


def parse_size(text: str) -> tuple[int, int]:
    """``'1280x720'`` -> (1280, 720); width and height even (h264), 16 to 8192 pixels.

    Raises
    ------
    SceneError
        with key ``--size`` for anything else.
    """
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        w = h = 0
    if len(parts) != 2 or not (16 <= w <= 8192 and 16 <= h <= 8192) or w % 2 or h % 2:
        raise SceneError("expected WIDTHxHEIGHT, even numbers of pixels from 16 to 8192, "
                         "e.g. 1280x720", key="--size", value=text)
    return w, h


def check_movie_path(path: str | os.PathLike) -> Path:
    """The movie's path, when its suffix is one :func:`render_movie` writes (.mp4, .gif).

    Raises
    ------
    SceneError
        with key ``--movie`` for any other suffix.
    """
    path = Path(path)
    if path.suffix.lower() not in MOVIE_SUFFIXES:
        raise SceneError("the movie must be an .mp4 (h264) or a .gif file", key="--movie",
                         value=str(path))
    return path


def _check_folder(path: Path, what: str, **where) -> None:
    """Before any frame is rendered: make the folder of ``path`` (when missing), and create and
    delete a temporary file there, as the atomic write will.

    Raises
    ------
    SceneError
        ``cannot write the <what>`` with ``where`` (its file, or key and value) and the reason:
        a file where a folder must be, or the operating system's error.
    """
    folder = path.parent
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir():
        raise SceneError(f"cannot write the {what}: {existing} is a file, not a folder",
                         **where)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=f".{path.name}.", suffix=".tmp"):
            pass
    except OSError as err:
        raise SceneError(f"cannot write the {what} in {folder} ({err.strerror or err})",
                         **where) from None


class _MovieWriter:
    """h264 mp4 through imageio-ffmpeg's ffmpeg binary, fed raw RGB frames on its stdin:
    ``append(image)`` each frame, then ``close()`` (``abort()`` to give up).  ffmpeg's messages
    go to a temporary file, not to the terminal: a failure is an OSError with ffmpeg's reason."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        from fractions import Fraction

        import imageio_ffmpeg

        self._log = tempfile.TemporaryFile()
        self._ffmpeg = subprocess.Popen(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-f", "rawvideo",
             "-pix_fmt", "rgb24", "-s", f"{size[0]}x{size[1]}",
             "-r", str(Fraction(fps).limit_denominator()), "-i", "-", "-an",
             "-vcodec", "libx264", "-crf", str(CRF), "-pix_fmt", "yuv420p",
             "-preset", "veryfast", "-movflags", "+faststart", "-f", "mp4", str(path)],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log,
            start_new_session=True)      # Ctrl-C interrupts the render, which stops ffmpeg

    def append(self, image: np.ndarray) -> None:
        try:
            self._ffmpeg.stdin.write(np.ascontiguousarray(image).data)
        except BrokenPipeError:                   # ffmpeg stopped: say why
            raise self._error() from None

    def close(self) -> None:
        with suppress(BrokenPipeError):
            self._ffmpeg.stdin.close()
        if self._ffmpeg.wait():                   # e.g. a full disk at the end: no movie
            raise self._error()
        self._log.close()

    def abort(self) -> None:
        self._ffmpeg.kill()
        self._ffmpeg.wait()
        with suppress(OSError):
            self._ffmpeg.stdin.close()
        self._log.close()

    def _error(self) -> OSError:
        """ffmpeg's last message line (its ``[muxer @ 0x...]`` prefix cut) as an OSError, once
        it has stopped."""
        self._ffmpeg.wait()
        self._log.seek(0)
        lines = [line.strip() for line in self._log.read().decode(errors="replace").splitlines()
                 if line.strip()]
        self._log.close()
        last = re.sub(r"^\[[^]]*\]\s*", "", lines[-1]) if lines else \
            f"ffmpeg failed (exit code {self._ffmpeg.returncode})"
        return OSError(None, last)


class _GifWriter:
    """An animated GIF (looping) through Pillow, one palette per frame, written at ``close()``;
    GIF counts time in hundredths of a second, so the frame time is 1/fps rounded to those.
    (Not imageio's GIF writer: it tries a failed write again when it is garbage collected, and
    reports it on stderr.)"""

    def __init__(self, path: Path, size: tuple[int, int], fps: float):
        self._path, self._duration, self._frames = path, 1000.0 / fps, []

    def append(self, image: np.ndarray) -> None:
        from PIL import Image

        # its palette now, as Pillow's save would make it: a byte a pixel kept, not three
        self._frames.append(Image.fromarray(np.ascontiguousarray(image)).convert(
            "P", palette=Image.Palette.ADAPTIVE))

    def close(self) -> None:
        first, *rest = self._frames
        first.save(self._path, format="GIF", save_all=True, append_images=rest, loop=0,
                   duration=self._duration)

    def abort(self) -> None:
        self._frames.clear()


def render_movie(run_dir: str | os.PathLike | RunData, movie: str | os.PathLike | None = None,
                 field: str = DEFAULT_FIELD, size: tuple[int, int] = (1280, 720),
                 fps: float = 24.0, png_every: int = 0, tube: bool = True,
                 progress: bool | Callable[[int, int], None] | None = None,
                 look: Look | None = None, stop: Callable[[], bool] | None = None
                 ) -> RenderResult:
    """Render every frame of an output folder into an mp4 (h264) or an animated GIF, and
    every ``png_every``-th frame into ``DIR/stills/<name>_NNNNNN.png`` (NNNNNN the frame
    index).

    Parameters
    ----------
    run_dir : the output folder (or its :class:`~filvtk.output.RunData`)
    movie : the movie to write, ``.mp4`` or ``.gif`` (default ``DIR/<scene name>.mp4``);
        replaced atomically
    field : the colour field (a vector array: by its length)
    size : (width, height) in pixels, both even
    fps : frames per second of the movie
    png_every : write a PNG still of every K-th frame (0: none)
    tube : tubes (True) or centerlines (False)
    progress : True for a progress bar on stderr (default: when stderr is a terminal), or a
        callback ``progress(done, total)`` called after each frame
    look : colour map, colour range, camera, background (:class:`~filvtk.look.Look`)
    stop : polled before each frame; True stops the render as Ctrl-C does (a
        KeyboardInterrupt, no movie left), e.g. a :class:`filvtk.events.StopRequest` that a
        signal sets: a KeyboardInterrupt raised while VTK calls back into Python (pyvista's
        pipeline) is lost there, and the render went on

    Raises
    ------
    SceneError
        a bad folder, no frames, no such field (listing the available ones), a movie of
        another kind than .mp4 or .gif, a movie that cannot be written.
    """
    from .output.atomic import atomic_path

    data = run_dir if isinstance(run_dir, RunData) else read_run(run_dir)
    if png_every < 0:
        raise SceneError("must be 0 (no stills) or a positive number of frames",
                         key="--png-every", value=png_every)
    out = check_movie_path(movie) if movie is not None else default_movie_path(data)
    low, high = FPS_RANGE[out.suffix.lower()]
    if not low <= fps <= high:
        kind = "an .mp4" if out.suffix.lower() == ".mp4" else "a .gif"
        raise SceneError(f"must be a number of frames per second from {low:g} to {high:g} "
                         f"for {kind} movie", key="--fps", value=fps)
    start = _time.perf_counter()
    view = SeriesView(data, field, tube=tube, size=size, look=look)
    stills_dir = data.path / "stills"
    result = RenderResult(out)
    bar = callback = None
    try:
        _check_folder(out, "movie", key="--movie", value=str(out))
        if png_every:
            _check_folder(stills_dir / view.name, "stills", key="--png-every", value=png_every)
        bar, callback = _progress(progress, data.n_frames, out)
        with atomic_path(out) as tmp:
            kind = _GifWriter if out.suffix.lower() == ".gif" else _MovieWriter
            writer = kind(tmp, size, fps)
            try:
                for i in range(data.n_frames):
                    if stop is not None and stop():
                        raise KeyboardInterrupt
                    view.show(i)
                    image = view.image()
                    writer.append(image)
                    if png_every and i % png_every == 0:
                        result.stills.append(_write_still(stills_dir, view.name, i, image))
                    result.frames += 1
                    if bar is not None:
                        bar.update(1)
                    if callback is not None:
                        callback(i + 1, data.n_frames)
            except BaseException:
                writer.abort()
                raise
            writer.close()
    except OSError as err:
        raise SceneError(f"cannot write the movie ({err.strerror or err})", key="--movie",
                         value=str(out)) from err
    finally:
        view.close()
        if bar is not None:
            bar.close()
    result.seconds = _time.perf_counter() - start
    return result


def _progress(progress, total: int, out: Path):
    """(tqdm bar or None, callback or None) for :func:`render_movie`'s ``progress``."""
    if callable(progress):
        return None, progress
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None, None
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", file=sys.stderr, desc=out.name,
                dynamic_ncols=True, leave=False), None


def _write_still(folder: Path, name: str, index: int, image: np.ndarray) -> Path:
    """``folder/<name>_NNNNNN.png`` (the folder checked before, by :func:`_check_folder`)."""
    import imageio.v2 as imageio

    from .output.atomic import atomic_path

    path = folder / f"{name}_{index:06d}.png"
    try:
        with atomic_path(path) as tmp:
            imageio.imwrite(tmp, image, format="PNG")
    except OSError as err:
        raise SceneError(f"cannot write the still ({err.strerror or err})", file=str(path)
                         ) from None
    return path
