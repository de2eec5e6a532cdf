"""Off-screen movies and stills (``filvtk render``, :mod:`filvtk.render`).

The series is a circle shrinking by curvature flow, R(t) = sqrt(1 - 2t): its curvature is 1/R,
so the colour range over the series is known, and with a camera fixed for the whole series the
circle's picture must shrink like R(t) (plus the tube's radius).
"""

from __future__ import annotations

import math
import shutil
import signal
import subprocess
import sys
import time

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import EXAMPLES, need
from faults import SmallDisk, temp_files

import filvtk
from filvtk.cli import main
from filvtk.errors import SceneError
from filvtk.output import read_run

END = 0.3                    # R(END) = sqrt(0.4)
TUBE_RADIUS = 0.03           # examples/shrinking_circle.toml
SIZE = (320, 240)


def radius(t: float) -> float:
    return math.sqrt(1.0 - 2.0 * t)


@pytest.fixture(scope="session")
def circle_run(tmp_path_factory):
    """A short run of the shrinking circle: 31 frames, t = 0 .. 0.3."""
    out = tmp_path_factory.mktemp("render") / "circle"
    scene = filvtk.load_scene(EXAMPLES / "shrinking_circle.toml", overrides={"time.end": END})
    filvtk.run(scene, out, progress=False)
    return out


@pytest.fixture(scope="module")
def view(circle_run):
    need("egl")
    from filvtk.render import SeriesView

    v = SeriesView(read_run(circle_run), "curvature", size=(640, 480))
    yield v
    v.close()


def figure_mask(v, i: int) -> np.ndarray:
    """Pixels of frame ``i`` that differ from the empty background, away from the text and
    the scalar bar."""
    v.actor.SetVisibility(False)
    v.show(i)
    background = v.image().astype(int)
    v.actor.SetVisibility(True)
    v.show(i)
    image = v.image().astype(int)
    h, w, _ = image.shape
    mask = np.abs(image - background).sum(axis=2) > 40
    mask[: int(0.15 * h), :] = False             # the caption
    mask[:, int(0.8 * w):] = False               # the scalar bar
    return mask


def extent(mask: np.ndarray) -> int:
    cols = np.flatnonzero(mask.any(axis=0))
    return int(cols[-1] - cols[0] + 1)


def test_colour_range_is_fixed_over_the_series(view):
    """The colour limits are curvature's min and max over all frames: 1/R(0) and 1/R(END)."""
    lo, hi = view.actor.mapper.scalar_range
    assert lo == pytest.approx(1.0, rel=2e-3)
    assert hi == pytest.approx(1.0 / radius(END), rel=2e-3)
    view.show(0)
    assert view.actor.mapper.scalar_range == (lo, hi)
    assert view.scalar_bar_title == "curvature"


def test_camera_is_fixed_and_the_picture_shrinks_with_the_circle(view):
    """No reframing between frames: the circle's width on screen scales like R + tube radius."""
    first = figure_mask(view, 0)
    position = tuple(view.plotter.camera.position)
    last = figure_mask(view, -1)
    assert tuple(view.plotter.camera.position) == position
    assert first.mean() > 0.005 and last.mean() > 0.001
    expected = (radius(END) + TUBE_RADIUS) / (1.0 + TUBE_RADIUS)
    assert extent(last) / extent(first) == pytest.approx(expected, rel=0.06)


def test_every_frame_is_inside_the_picture(view):
    """The camera frames the bounds of all frames: the first (largest) circle is not cut."""
    mask = figure_mask(view, 0)
    h, w = mask.shape
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert rows[0] > 0.15 * h and rows[-1] < h - 1
    assert cols[0] > 0 and cols[-1] < 0.8 * w


def test_time_on_screen_and_vector_fields_by_magnitude(view):
    """The caption shows the simulated time; a vector field colours by its length, titled
    |name|, with its range over the series (|velocity| = curvature = 1/R for this flow)."""
    view.show(10)
    assert f"t = {view.data.times[10]:.3f}" in view.text.GetInput()
    view.reload(field="velocity")
    try:
        assert view.scalar_bar_title == "|velocity|"
        assert "|" not in view.bar.GetTitle()       # VTK would take a bare '|' as markup
        lo, hi = view.actor.mapper.scalar_range
        assert lo == pytest.approx(1.0, rel=5e-3)
        assert hi == pytest.approx(1.0 / radius(END), rel=5e-3)
    finally:
        view.reload(field="curvature")


def test_colour_range_rules():
    from filvtk.render import colour_range

    assert colour_range(-1.0, 2.0) == ((-2.0, 2.0), "coolwarm")     # signed: symmetric
    assert colour_range(0.5, 3.0) == ((0.5, 3.0), "viridis")
    (lo, hi), _ = colour_range(2.0, 2.0)                             # constant: widened
    assert lo < 2.0 < hi


def test_render_cli_writes_the_movie_and_stills(circle_run, tmp_path, capsys):
    """The mp4 reads back with one frame per output frame at the asked size; frames are not
    blank and change over time; every 10th frame is a PNG still."""
    need("egl")
    movie = tmp_path / "circle.mp4"
    code = main(["render", str(circle_run), "--movie", str(movie), "--size", "x".join(
        map(str, SIZE)), "--fps", "12", "--png-every", "10"])
    assert code == 0
    assert "31 frames 320x240" in capsys.readouterr().err
    reader = imageio.get_reader(movie)
    assert reader.get_meta_data()["fps"] == pytest.approx(12)
    frames = np.array([f for f in reader], dtype=float)
    reader.close()
    assert frames.shape == (read_run(circle_run).n_frames, SIZE[1], SIZE[0], 3)
    centre = frames[:, int(0.15 * SIZE[1]):, : int(0.8 * SIZE[0])]
    assert all(f.std() > 8.0 for f in centre)                        # not blank
    assert np.abs(centre[-1] - centre[0]).mean() > 2.0               # the circle shrank
    assert np.abs(centre[1] - centre[0]).mean() > 0.05               # ... frame by frame
    stills = sorted((circle_run / "stills").glob("*.png"))
    assert [p.name for p in stills] == [f"shrinking_circle_{i:06d}.png" for i in (0, 10, 20, 30)]
    assert imageio.imread(stills[0]).shape[:2] == (SIZE[1], SIZE[0])


def test_render_default_movie_name_and_progress(circle_run):
    """Without a movie path: DIR/<scene name>.mp4 (``make demo`` relies on
    out/clover/clover.mp4); a progress callback hears of every frame."""
    need("egl")
    from filvtk.movie import render_movie

    calls = []
    result = render_movie(circle_run, size=(64, 48), progress=lambda *a: calls.append(a))
    assert result.movie == circle_run / "shrinking_circle.mp4"
    assert result.movie.stat().st_size > 1000 and result.frames == 31
    assert calls == [(i, 31) for i in range(1, 32)]
    assert not list(circle_run.glob(".*.tmp"))                  # written atomically


def test_missing_field_is_one_line_exit_2(circle_run, capsys):
    assert main(["render", str(circle_run), "--field", "contact_force", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "--field = 'contact_force'" in err and "no such point array" in err
    assert "available: curvature, twist, kappa1, kappa2" in err and "velocity" in err
    assert "TubeNormals" not in err


@pytest.mark.parametrize("size", ["1281x720", "12x12", "wide", "1280x720x3"])
def test_bad_size_is_refused(size):
    from filvtk.movie import parse_size

    with pytest.raises(SceneError, match="--size"):
        parse_size(size)


def test_not_an_output_folder(tmp_path, capsys):
    assert main(["render", str(tmp_path), "--quiet"]) == 2
    assert "not a filvtk output folder" in capsys.readouterr().err
    (tmp_path / "scene.toml").write_text("")                 # a file: not "no such folder"
    assert main(["render", str(tmp_path / "scene.toml"), "--quiet"]) == 2
    assert "scene.toml: not a folder: give the output folder of a run" in \
        capsys.readouterr().err


# --------------------------------------------------------------------------- bad inputs, run
#                                                                             as the command
def render_error(*args, named: list, folders: list) -> str:
    """``python -m filvtk render ARGS --quiet`` in a subprocess fails as a user error should:
    exit 2, one line on stderr (no traceback, no VTK or ffmpeg log) naming each of ``named``,
    and no temporary file left in ``folders``; the line."""
    res = subprocess.run([sys.executable, "-m", "filvtk", "render", *map(str, args), "--quiet"],
                         capture_output=True, text=True, timeout=300)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "Traceback" not in res.stderr, lines
    assert all(str(n) in lines[0] for n in named), lines[0]
    for folder in folders:
        assert not temp_files(folder), temp_files(folder)
    return lines[0]


@pytest.fixture
def run_copy(circle_run, tmp_path):
    """A copy of the circle's output folder, to damage."""
    return shutil.copytree(circle_run, tmp_path / "run")


@pytest.mark.parametrize("movie, why", [
    ("/proc/m.gif", "in /proc (No such file or directory)"),
    ("/proc/m.mp4", "in /proc (No such file or directory)"),
    ("/sys/m.mp4", "in /sys (Permission denied)"),
])
def test_a_movie_folder_that_cannot_be_written_is_one_line(circle_run, movie, why):
    """Checked before any frame is rendered; no imageio writer left to complain when it is
    collected, no ffmpeg log."""
    need("egl")
    render_error(circle_run, "--movie", movie, named=[f"--movie = '{movie}'",
                                                      f"cannot write the movie {why}"],
                 folders=[circle_run])


def test_a_file_in_the_way_of_a_folder_is_named(run_copy, tmp_path):
    """A file where the movie's folder (or a folder above it) must be; DIR/stills a file."""
    need("egl")
    (tmp_path / "afile").write_text("")
    for movie in (tmp_path / "afile" / "m.mp4", tmp_path / "afile" / "sub" / "m.gif"):
        render_error(run_copy, "--movie", movie, named=[
            f"--movie = '{movie}'", f"{tmp_path / 'afile'} is a file, not a folder"],
            folders=[tmp_path])
    shutil.rmtree(run_copy / "stills", ignore_errors=True)     # another test's stills
    (run_copy / "stills").write_text("")
    render_error(run_copy, "--movie", tmp_path / "m.mp4", "--png-every", "1", named=[
        "--png-every = 1", f"{run_copy / 'stills'} is a file, not a folder"],
        folders=[tmp_path, run_copy])
    assert not (tmp_path / "m.mp4").exists()


@pytest.mark.parametrize("series", ["tube", "centerline"])
@pytest.mark.parametrize("frame", [1, 30])
@pytest.mark.parametrize("damage", ["missing", "damaged"])
def test_a_missing_or_damaged_frame_file_is_named(run_copy, tmp_path, series, frame, damage):
    """A frame file deleted, or not VTK XML: one line naming it, VTK's errors silenced."""
    need("egl")
    path = run_copy / series / f"{series}_{frame:06d}.vtp"
    if damage == "missing":
        path.unlink()
    else:
        path.write_text("garbage\n")
    options = ["--centerline"] if series == "centerline" else []
    render_error(run_copy, "--movie", tmp_path / "m.mp4", *options, named=[
        f"{path}: {damage} frame file", f"re-run the scene into {run_copy} with --overwrite"],
        folders=[tmp_path])
    assert not (tmp_path / "m.mp4").exists()


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_full_disk_is_one_line_and_leaves_no_movie(circle_run, tmp_path, suffix):
    """The disk fills while the movie is written: ffmpeg's failure (which it says only on its
    stderr, at the end) is the error, not a truncated movie; the GIF's writer does not report
    its failure again when it is collected."""
    need("egl")
    disk = SmallDisk(tmp_path / "disk", "16k")
    try:
        movie = disk.path / f"m{suffix}"
        render_error(circle_run, "--movie", movie, "--size", "640x480", named=[
            f"--movie = '{movie}'", "cannot write the movie (", "No space left on device"],
            folders=[disk.path])
        assert not list(disk.path.iterdir())
    finally:
        disk.unmount()


# --------------------------------------------------------------------------- the look
def look_view(circle_run, size=(320, 240), **options):
    from filvtk.look import Look
    from filvtk.render import SeriesView

    need("egl")
    return SeriesView(read_run(circle_run), "curvature", size=size,
                      look=Look.from_options(**options))


def test_fixed_percentile_and_per_frame_colour_ranges(circle_run):
    """Fixed: as given.  Percentiles: of every curvature value of the series (1/R(t) at every
    point).  Per frame: centred on that frame's curvature 1/R(t) (uniform on a circle, so the
    range is widened by 5 % either side)."""
    data = read_run(circle_run)
    fixed = look_view(circle_run, clim="0.5,3")
    assert fixed.clim == (0.5, 3.0)
    fixed.close()
    curvature = 1.0 / np.sqrt(1.0 - 2.0 * np.asarray(data.times))
    pct = look_view(circle_run, clim="p10,p90")
    lo, hi = pct.clim
    assert lo == pytest.approx(np.percentile(curvature, 10), rel=3e-3)
    assert hi == pytest.approx(np.percentile(curvature, 90), rel=3e-3)
    assert 1.0 < lo < hi < 1.0 / radius(END)                      # inside the series' range
    pct.close()
    frame = look_view(circle_run, clim="frame")
    for i in (0, 15, 30):
        frame.show(i)
        lo, hi = frame.clim
        assert (lo + hi) / 2 == pytest.approx(curvature[i], rel=3e-3)
        assert hi / lo == pytest.approx(1.05 / 0.95, rel=1e-3)
    frame.close()


def test_colour_map_and_background(circle_run):
    """plasma from its dark to its bright end; a white background with dark text."""
    from matplotlib import colormaps

    view = look_view(circle_run, cmap="plasma", background="white")
    lut = view.actor.mapper.lookup_table
    n = lut.GetNumberOfTableValues()
    for index, at in ((0, 0.0), (n - 1, 1.0)):
        assert lut.GetTableValue(index)[:3] == pytest.approx(colormaps["plasma"](at)[:3],
                                                             abs=0.02)
    view.show(0)
    image = view.image()
    assert (image[-1, 0] == 255).all() and (image[0, -1] == 255).all()   # corners
    assert view.text.GetTextProperty().GetColor() == pytest.approx((0.102, 0.102, 0.102),
                                                                    abs=0.01)
    view.close()


def test_named_views_turns_and_zoom(circle_run):
    """The circle lies in the xy-plane: from the top it is round on screen, from the front
    edge-on (a band as thin as the tube); azimuth and elevation turn the camera, zoom 2 halves
    its distance."""
    top = look_view(circle_run, camera="top", size=(400, 400))
    mask = figure_mask(top, 0)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert (rows[-1] - rows[0]) / (cols[-1] - cols[0]) == pytest.approx(1.0, abs=0.05)
    distance = top.plotter.camera.distance
    top.close()
    front = look_view(circle_run, camera="front", size=(400, 400))
    mask = figure_mask(front, 0)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert (rows[-1] - rows[0]) < 0.1 * (cols[-1] - cols[0])
    front.close()
    zoomed = look_view(circle_run, camera="top", size=(400, 400), zoom=2.0)
    assert zoomed.plotter.camera.distance == pytest.approx(distance / 2, rel=1e-9)
    zoomed.close()
    from filvtk.look import Camera

    view, up = Camera("front", azimuth=90.0).orientation()
    assert view == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)          # turned to the right
    view, up = Camera("front", elevation=90.0).orientation()
    assert view == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)          # raised to the top
    assert up == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("size", [(320, 240), (640, 360), (1920, 1080)])
def test_caption_scales_with_the_picture_and_stays_inside(circle_run, size):
    """The caption's height is a fixed share of the picture's (a least size for tiny ones),
    and its box is inside the picture (at 640x360 it used to be cut at the top)."""
    view = look_view(circle_run, size=size)
    view.show(0)
    box = [0.0] * 4
    renderer = view.plotter.renderer
    view.text.GetBoundingBox(renderer, box)          # relative to the text's anchor
    ax, ay = view.text.GetPositionCoordinate().GetComputedDisplayValue(renderer)
    x0, x1, y0, y1 = box[0] + ax, box[1] + ax, box[2] + ay, box[3] + ay
    w, h = size
    assert 0 <= x0 and x1 <= w and 0 <= y0 and y1 <= h, (box, size)
    assert 0.025 * h <= y1 - y0 <= 0.07 * h, (box, size)
    view.close()


@pytest.mark.parametrize("fps, movie, allowed", [
    ("inf", "m.mp4", "from 0.01 to 240 for an .mp4 movie"),
    ("nan", "m.mp4", "from 0.01 to 240"), ("0", "m.mp4", "from 0.01 to 240"),
    ("1e9", "m.mp4", "from 0.01 to 240"), ("1e-9", "m.mp4", "from 0.01 to 240"),
    ("51", "m.gif", "from 0.01 to 50 for a .gif movie"),
])
def test_a_frame_rate_the_movie_cannot_have_is_one_line(circle_run, tmp_path, fps, movie,
                                                        allowed):
    """Not a traceback (inf), nor a movie at another rate (1e9 read back 0), nor ffmpeg's
    complaint about the movie file (1e-9)."""
    render_error(circle_run, "--fps", fps, "--movie", tmp_path / movie,
                 named=[f"--fps = {float(fps)!r}", allowed], folders=[circle_run, tmp_path])
    assert not (tmp_path / movie).exists()


def test_a_movie_at_the_highest_frame_rate_reads_back_at_it(circle_run, tmp_path):
    need("egl")
    movie = tmp_path / "fast.mp4"
    assert main(["render", str(circle_run), "--movie", str(movie), "--size", "96x64",
                 "--fps", "240", "--quiet"]) == 0
    assert imageio.get_reader(movie).get_meta_data()["fps"] == pytest.approx(240)


def test_render_writes_a_gif_that_reads_back(circle_run, tmp_path):
    need("egl")
    gif = tmp_path / "circle.gif"
    assert main(["render", str(circle_run), "--movie", str(gif), "--size", "96x64",
                 "--fps", "10", "--quiet", "--clim", "frame", "--camera", "top"]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a"
    frames = imageio.mimread(gif)
    assert len(frames) == read_run(circle_run).n_frames
    assert frames[0].shape[:2] == (64, 96)
    assert np.abs(frames[-1].astype(float) - frames[0].astype(float)).mean() > 1.0
    assert imageio.get_reader(gif).get_meta_data()["duration"] == 100      # 1/fps in ms


def test_sigterm_during_a_render_leaves_neither_movie_nor_temporary_file(circle_run, tmp_path):
    """SIGTERM while the mp4 is being written (its temporary file begun): the render stops as
    Ctrl-C stops it, exit 130 and one line, and removes the temporary file; no movie."""
    need("egl")
    movie = tmp_path / "m.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "render", str(circle_run),
                             "--movie", str(movie), "--size", "1280x720", "--quiet"],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not temp_files(tmp_path) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    assert proc.poll() is None, "the render ended before its movie was begun"
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert (proc.returncode, err.strip()) == (130, "filvtk: interrupted"), err
    assert list(tmp_path.iterdir()) == []


def test_a_stop_request_ends_the_render_before_its_next_frame(circle_run, tmp_path):
    """The command's signals only request the stop, polled before each frame: a
    KeyboardInterrupt raised by the handler while VTK called back into Python (pyvista's
    pipeline) was lost there, and the render ended "ok" after SIGTERM (seen in CI)."""
    from filvtk.movie import render_movie

    need("egl")
    movie, polls = tmp_path / "m.mp4", []

    def stop():
        polls.append(1)
        return len(polls) > 3
    with pytest.raises(KeyboardInterrupt):
        render_movie(circle_run, movie, size=(96, 64), progress=False, stop=stop)
    assert len(polls) == 4 and list(tmp_path.iterdir()) == []


def test_a_later_frame_without_the_field_is_named(circle_run, tmp_path, capsys):
    """A folder edited by hand: frame 7's tube has lost the curvature array that frame 0 has.
    One line naming that file and --field (was a KeyError traceback); no movie."""
    need("egl")
    run = tmp_path / "run"
    shutil.copytree(circle_run, run)
    frame = read_run(run).tube_files[7]
    mesh = read_run(run).load_frame(7, tube=True)
    del mesh.point_data["curvature"]
    mesh.save(frame)
    movie = tmp_path / "m.mp4"
    assert main(["render", str(run), "--movie", str(movie), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"filvtk: error: {frame}: --field = 'curvature': this frame has no such "
                   f"point array (frame 0 has it): re-run the scene into {run} with "
                   "--overwrite"), err
    assert not movie.exists() and not temp_files(tmp_path)


@pytest.mark.parametrize("option, value, message", [
    ("--movie", "x.avi", "the movie must be an .mp4 (h264) or a .gif file"),
    ("--cmap", "Viridis", "did you mean 'viridis'?"),
    ("--clim", "3,1", "expected 'series', 'frame', LO,HI with LO < HI"),
    ("--clim", "p50,p101", "percentiles pLO,pHI from 0 to 100"),
    ("--camera", "sideways", "must be one of iso, front, back, right, left, top, bottom"),
    ("--zoom", "0", "must be a positive factor"),
    ("--background", "greenish", "not a colour"),
])
def test_bad_look_options_are_one_line_exit_2(circle_run, tmp_path, capsys, option, value,
                                               message):
    args = ["render", str(circle_run), "--quiet", option, value]
    if option != "--movie":
        args += ["--movie", str(tmp_path / "m.mp4")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{option} = " in err and message in err, err
    assert not list(tmp_path.iterdir())
