"""Off-screen movies and stills (``filvtk render``, :mod:`filvtk.render`).

The series is a circle shrinking by curvature flow, R(t) = sqrt(1 - 2t): its curvature is 1/R,
so the colour range over the series is known, and with a camera fixed for the whole series the
circle's picture must shrink like R(t) (plus the tube's radius).
"""

from __future__ import annotations

import math

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import EXAMPLES, need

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
    from filvtk.render import render_movie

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
    from filvtk.render import parse_size

    with pytest.raises(SceneError, match="--size"):
        parse_size(size)


def test_not_an_output_folder(tmp_path, capsys):
    assert main(["render", str(tmp_path), "--quiet"]) == 2
    assert "not a filvtk output folder" in capsys.readouterr().err
