"""The trame dashboard (``filvtk serve``): its file-system boundary, and real Chromium driving
a real server (Playwright) through the plectoneme example: run, follow, play, colour, movie,
stop and resume.

The server runs with ``--quick`` (runs capped at 8 output intervals and N <= 128) on a free
local port, with a data folder that holds a link leading out of it.  Screenshots go to the
test's folder (and to ``$FILVTK_SCREENSHOTS`` when set).
"""

from __future__ import annotations

import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from app_browser import (
    browser,
    n_frames,
    open_page,
    picture,
    run_circle,
    serve,
    settle,
    shot,
    slider_value,
    wait_text,
    wait_value,
)
from conftest import EXAMPLES, need

from filvtk.app.paths import DataDir, bundled_examples, safe_name
from filvtk.errors import SceneError

EXAMPLE = "plectoneme"          # the example the browser runs
SECRET = "TOP-SECRET-CONTENT"


# --------------------------------------------------------------------------- the boundary
@pytest.fixture
def data(tmp_path):
    root = tmp_path / "data"
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.txt").write_text("secret")
    (outside / "diagnostics.csv").write_text("time\n0\n")
    root.mkdir()
    (root / "run1").mkdir()
    (root / "run1" / "diagnostics.csv").write_text("time\n0\n")
    (root / "escape").symlink_to(outside)
    return DataDir(root)


@pytest.mark.parametrize("path, why", [
    ("../outside/secret.txt", "'..' is not allowed"),
    ("run1/../../outside", "'..' is not allowed"),
    ("/etc/passwd", "absolute paths are not allowed"),
    ("~/x", "absolute paths are not allowed"),
    ("escape/secret.txt", "leads outside the data folder"),
    ("escape", "leads outside the data folder"),
    ("run1\\..\\..", "not a plain relative path"),
])
def test_paths_out_of_the_data_folder_are_refused(data, path, why):
    with pytest.raises(SceneError, match=why) as err:
        data.resolve(path)
    assert "\n" not in str(err.value) and str(err.value).startswith(f"path = {path!r}")


def test_paths_inside_are_resolved(data):
    assert data.resolve("run1") == data.root / "run1"
    assert data.resolve("run1/diagnostics.csv", must_exist=True).is_file()
    assert data.resolve("new/folder") == data.root / "new" / "folder"
    with pytest.raises(SceneError, match="no such file"):
        data.resolve("nothing", must_exist=True)


def test_output_folders_skip_links_out(data):
    assert data.output_folders() == ["run1"]


def test_curve_files_must_be_inside(data):
    scenes = data.root / "scenes"
    data.check_curve_files({"filament": [{"shape": "file", "path": "../run1/c.vtp"}]}, scenes)
    for bad in ("/etc/passwd", "../escape/secret.txt", "../../outside/c.vtp"):
        with pytest.raises(SceneError, match=r"filament\[0\].path.*inside the data folder"):
            data.check_curve_files({"filament": {"shape": "file", "path": bad}}, scenes)


@pytest.mark.parametrize("name", ["..", ".hidden", "a/b", "", "x" * 65, "a b"])
def test_unsafe_names_are_refused(name):
    with pytest.raises(SceneError, match="plain name"):
        safe_name(name)


def test_examples_listed_with_the_featured_first():
    names = [e.name for e in bundled_examples()]
    assert sorted(names) == sorted(p.stem for p in EXAMPLES.glob("*.toml"))
    featured = [n for n in ("clover", "plectoneme", "thesis_curve", "vortex_pair") if n in names]
    assert names[: len(featured)] == featured


def test_serve_binds_loopback_by_default():
    from filvtk.cli import build_parser

    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port, args.data, args.quick) == ("127.0.0.1", 8080, "out", False)


# --------------------------------------------------------------------------- the browser
@pytest.mark.parametrize("host, port, key", [("???", "0", "--host = '???'"),
                                              ("256.1.1.1", "0", "--host = '256.1.1.1'")])
def test_a_host_that_cannot_be_listened_on_is_named(tmp_path, host, port, key):
    res = subprocess.run([sys.executable, "-m", "filvtk", "serve", "--host", host, "--port",
                          port, "--data", str(tmp_path)], capture_output=True, text=True,
                         timeout=120)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith(
        f"filvtk: error: {key}: cannot listen on"), res.stderr


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    need("chromium", "egl")
    base = tmp_path_factory.mktemp("serve")
    data, outside = base / "data", base / "outside"
    data.mkdir()
    outside.mkdir()
    (outside / "secret.txt").write_text(SECRET)
    (data / "escape").symlink_to(outside)
    with serve(data, base / "server.log") as info:
        yield {**info, "base": base}


@pytest.fixture(scope="module")
def page(server):
    with browser() as chromium:
        page = open_page(chromium, server["url"])
        page.wait_for_selector("#view canvas, #view img")
        yield page


def run_and_wait(page, done: str = r"done|bad input|unstable|fail|stopped") -> str:
    page.click("#run-button")
    return wait_text(page, "#run-status", done, timeout=120_000)


@pytest.fixture(scope="module")
def plectoneme(page, server):
    """The plectoneme example chosen in the page and run (quick) to its end."""
    page.click(f"#example-{EXAMPLE}")
    wait_value(page, "#scene-text", "kirchhoff")
    status = run_and_wait(page)
    assert "done" in status, page.inner_text("#message")
    shot(page, "dashboard_after_run", server["base"])
    return page


def assert_not_blank(picture: np.ndarray) -> None:
    body = picture[int(0.15 * picture.shape[0]):, : int(0.78 * picture.shape[1])]
    assert body.std() > 5.0
    background = np.median(body.reshape(-1, 3), axis=0)
    assert (np.abs(body - background).sum(axis=2) > 60).mean() > 0.003


def playing(page) -> bool:
    return page.get_attribute("#play-button i", "class").find("mdi-pause") >= 0


def test_page_loads_with_the_3d_view(page):
    assert page.title()
    box = page.locator("#view").bounding_box()
    assert box["width"] > 400 and box["height"] > 300
    names = page.locator("#sources .v-list-item-title").all_inner_texts()
    assert EXAMPLE.replace("_", " ") in names and "thesis curve" in names


def test_a_finished_run_stays_on_its_last_frame(plectoneme):
    """When the run ends the view does not jump back to frame 1: it shows the last frame it
    followed, the slider at the end."""
    n = n_frames(plectoneme)
    assert n == 9
    assert slider_value(plectoneme) == n - 1
    assert plectoneme.inner_text("#time-text").startswith(f"frame {n} / {n}")


def test_play_moves_the_slider_and_the_picture(plectoneme, server):
    """Play from the last frame starts again at the first, runs through the frames and stops
    at the last; pause holds; the pictures at two times are not blank and differ where the
    rod is."""
    page = plectoneme
    n = n_frames(page)
    page.click("#play-button")
    page.wait_for_function(
        "+document.querySelector('#time-slider .v-slider-thumb').getAttribute('aria-valuenow')"
        " == 0")
    page.click("#play-button")                                     # pause at the start
    settle(page, 0.3)
    paused = slider_value(page)
    settle(page, 0.7)
    assert slider_value(page) == paused and not playing(page)
    page.locator("#time-slider .v-slider-thumb").focus()
    page.keyboard.press("Home")
    wait_text(page, "#time-text", "^frame 1 /")
    settle(page)
    first = picture(page, "#view", server["base"] / "view_first.png")
    page.click("#play-button")                                     # on to the end
    page.wait_for_function(
        "+document.querySelector('#time-slider .v-slider-thumb').getAttribute('aria-valuenow')"
        f" == {n - 1}")
    page.wait_for_function("!document.querySelector('#play-button i').className"
                           ".includes('mdi-pause')")
    settle(page)
    assert page.inner_text("#time-text").startswith(f"frame {n} / {n}")
    later = picture(page, "#view", server["base"] / "view_later.png")
    assert_not_blank(first)
    assert_not_blank(later)
    body = (slice(int(0.15 * first.shape[0]), None), slice(None, int(0.78 * first.shape[1])))
    assert np.abs(later[body] - first[body]).mean() > 0.2           # the rod moved


def choose(page, box: str, option: str) -> None:
    page.click(f"{box} .v-field")
    page.get_by_role("option", name=option, exact=True).click()


def test_switching_the_field_changes_the_scalar_bar(plectoneme, server):
    page = plectoneme
    assert page.inner_text("#scalar-bar-title") == "curvature"
    before = picture(page, "#view", server["base"] / "view_curvature.png")
    choose(page, "#field-select-box", "twist")
    page.wait_for_function("document.querySelector('#scalar-bar-title').textContent == 'twist'")
    settle(page)
    after = picture(page, "#view", server["base"] / "view_twist.png")
    assert np.abs(after - before).mean() > 0.2                      # recoloured
    page.click("#field-select-box .v-field")
    contact = page.get_by_role("option", name="|contact_force|", exact=True)
    contact.wait_for()
    options = page.get_by_role("option").all_inner_texts()
    assert options[:3] == ["curvature", "twist", "|contact_force|"]
    contact.click()
    page.wait_for_function(
        "document.querySelector('#scalar-bar-title').textContent == '|contact_force|'")
    settle(page)
    picture(page, "#view", server["base"] / "view_contact_force.png")


def test_make_movie_offers_the_mp4_and_the_link_goes_when_stale(plectoneme, server, tmp_path):
    """The movie is offered for download; opening another folder takes the link away,
    reopening this one brings it back (the movie is newer than the frames); a new run into
    the folder takes it away."""
    page = plectoneme
    page.click("#movie-button")
    page.wait_for_selector("#download-movie", timeout=120_000)
    with page.expect_download() as download:
        page.click("#download-movie")
    movie = tmp_path / "movie.mp4"
    download.value.save_as(movie)
    assert download.value.suggested_filename == f"{EXAMPLE}.mp4"
    reader = imageio.get_reader(movie)
    frames = reader.count_frames()
    reader.close()
    assert frames == n_frames(page)
    other = server["data"] / "other"
    run_circle(other, "other")
    page.fill("#folder-path", "other")
    page.click("#open-folder")
    wait_text(page, "#source", "folder other")
    assert page.locator("#download-movie").count() == 0
    page.fill("#folder-path", EXAMPLE)
    page.click("#open-folder")
    wait_text(page, "#source", f"folder {EXAMPLE}")
    page.wait_for_selector("#download-movie")
    page.click(f"#example-{EXAMPLE}")
    page.click("#run-button")
    page.wait_for_selector("#download-movie", state="detached")
    wait_text(page, "#run-status", r"done|fail", timeout=120_000)
    assert page.locator("#download-movie").count() == 0


def test_scene_errors_are_shown_in_the_page(plectoneme, server):
    page = plectoneme
    page.click("#tab-scene")
    text = page.input_value("#scene-text")
    page.fill("#scene-text", text.replace("[grid]", "[grdi]", 1))
    page.click("#validate-button")
    page.wait_for_function("document.querySelector('#message').innerText.includes('grdi')")
    message = page.inner_text("#message")
    assert "unknown key" in message and "grid" in message       # did you mean 'grid'?
    assert (server["data"] / "scenes" / f"{EXAMPLE}.toml").exists()   # saved inside the data
    page.fill("#scene-text", text)
    page.click("#validate-button")
    page.wait_for_function("document.querySelector('#message').innerText.includes(': ok')")


@pytest.mark.parametrize("path", ["download/..%2F..%2Foutside%2Fsecret.txt",
                                  "download/%2Fetc%2Fpasswd", "download/escape/secret.txt",
                                  "download/escape%2Fsecret.txt", "zip/escape", "zip/..%2F.."])
def test_requests_outside_the_data_folder_are_refused(page, server, path):
    response = page.request.get(server["url"] + path)
    assert response.status == 403
    assert "refused" in response.text() and SECRET not in response.text()


def test_opening_a_folder_outside_is_refused_in_the_page(page):
    for path in ("../outside", "escape", "/etc"):
        page.fill("#folder-path", path)
        page.click("#open-folder")
        page.wait_for_function(
            "document.querySelector('#message').innerText.includes('refused')")
        assert path in page.inner_text("#message")
        page.fill("#folder-path", "")
        page.click("#validate-button")        # any other message, so the next one is fresh
        page.wait_for_function(
            "!document.querySelector('#message').innerText.includes('refused')")


def progress_value(page) -> float:
    return float(page.get_attribute("#run-progress", "aria-valuenow") or 0)


def test_stop_is_stopped_and_resume_finishes_the_run_bitwise(plectoneme, server, tmp_path):
    """A longer run (output every 0.5: 8 of them in quick mode; dt / 4, so that it is still
    running, at about a third, when Stop is pressed) shows its progress from the
    run's events (the bar and 't = ... steps/s') beside the 3-D view, both in sight at 1400 x
    900 without scrolling; Stop ends it as 'stopped' (not failed) with a checkpoint; Resume
    continues it to the end, and the folder equals an uninterrupted filvtk run of the same
    scene bitwise."""
    import h5py

    page = plectoneme
    page.click(f"#example-{EXAMPLE}")
    # the page shows it once the folder of the earlier runs is open too: on a fresh CI machine
    # that took over the 30 s default once
    wait_text(page, "#message", "press Run", timeout=90_000)
    text = wait_value(page, "#scene-text", "kirchhoff")
    long = text.replace('name  = "plectoneme"', 'name  = "stoppable"').replace(
        "every = 0.1", "every = 0.5").replace("dt     = 0.00125", "dt     = 0.0003125")
    assert long.count("stoppable") == 1 and "every = 0.5" in long and "0.0003125" in long
    page.fill("#scene-text", long)
    assert page.is_disabled("#resume-button")
    page.click("#run-button")
    page.wait_for_function("document.querySelector('#message').innerText.includes("
                           "'stoppable: running')")
    page.wait_for_function(
        "+document.querySelector('#run-progress').getAttribute('aria-valuenow') > 3",
        timeout=90_000)
    wait_text(page, "#run-status", r"t = [\d.]+ / 4, \d+ steps/s, \d+:\d\d to go")
    bar, view = page.locator("#run-progress").bounding_box(), page.locator("#view").bounding_box()
    assert page.evaluate("[window.scrollY, window.innerHeight]") == [0, 900]
    assert 0 <= bar["y"] and bar["y"] + bar["height"] <= view["y"] <= 200      # just above it
    assert view["y"] + view["height"] <= 900 and view["height"] > 400
    shot(page, "dashboard_running", server["base"])
    page.click("#stop-button")
    wait_text(page, "#run-status", "stopped|done|fail")
    assert page.inner_text("#run-status") == "stoppable: stopped"
    message = page.inner_text("#message")
    assert "stopped by SIGTERM at t = " in message and "press Resume" in message, message
    stopped_at = progress_value(page)
    assert 3 < stopped_at < 100
    out = server["data"] / "stoppable"
    with h5py.File(out / "checkpoint.h5", "r") as h5:
        assert 0 < h5["stepper"]["nsteps"][()] < 12800
    assert page.is_enabled("#resume-button")
    page.click("#resume-button")
    page.wait_for_function("document.querySelector('#message').innerText.includes("
                           "'stoppable: resuming')")
    wait_text(page, "#run-status", "done|stopped|fail|bad", timeout=120_000)
    assert page.inner_text("#run-status") == "stoppable: done, 9 frames", \
        page.inner_text("#message")
    assert progress_value(page) == 100 and page.is_disabled("#resume-button")
    assert slider_value(page) == 8                       # the last frame, not back to the first
    ref = tmp_path / "ref"
    res = subprocess.run([sys.executable, "-m", "filvtk", "run",
                          str(server["data"] / "scenes" / "plectoneme.toml"), "--out", str(ref),
                          "--quiet", "--set", "time.end=4.0", "--set", "grid.points=128"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    with h5py.File(ref / "state.h5", "r") as a, h5py.File(out / "state.h5", "r") as b:
        for name in a:
            assert np.array_equal(a[name][...], b[name][...]), name


def test_what_the_page_sends_becomes_a_line_on_it_never_an_exception(tmp_path, capsys):
    """Values a page (or a client posing as one) can send: a frame past the end, not a
    number; a field, colour map or range mode that does not exist; no plot columns; an upload
    that is not a file; a scene nested without end. Each was an exception raised into trame
    (IndexError, ValueError, TypeError, SceneError, RecursionError); now a line on the page.
    And whatever else a handler the page calls raises is a line too, its traceback on
    stderr."""
    need("egl")
    import filvtk
    from filvtk.app import create_server

    data = tmp_path / "data"
    filvtk.run(filvtk.load_scene(EXAMPLES / "shrinking_circle.toml",
                                 overrides={"time.end": 0.03}), data / "run1", progress=False)
    server, dash = create_server(data, quick=True, name="filvtk-page-values")
    s = dash.state
    try:
        dash.open_folder("run1")
        assert "4 frames" in s.message and s.message_type == "info"
        dash.on_frame(10**9)
        assert s.frame == 3                                    # the last frame
        for frame in ("abc", None):
            dash.on_frame(frame)
            assert s.message.endswith("a frame number is a whole number") and s.frame == 3
        dash.on_field("nosuch")
        assert s.message.startswith("no point array 'nosuch' in this run; its arrays: curv")
        s.cmap = "nosuch"
        dash.on_colours()
        assert s.message.startswith("'nosuch': allowed auto, viridis")
        s.cmap = "auto"
        dash.on_plot_columns(None)
        assert s.plot_columns == []
        for upload in ("text", [1], {"name": "x.toml", "content": [1, 2]}):
            s.message = ""
            dash.on_upload(upload)
            assert s.message == "the upload is not a file"
        s.scene_label = "deep"
        dash.runs.validate("a = " + "[" * 2000 + "]" * 2000)
        assert "nested too deep" in s.message and s.message_type == "error"

        def broken(*args, **kwargs):
            raise RuntimeError("a bug")

        dash.view.reset_camera = broken
        dash.reset_camera()                      # as the page's button calls it
        assert (s.message, s.message_type) == ("cannot do that (RuntimeError: a bug)", "error")
        assert "RuntimeError: a bug" in capsys.readouterr().err
    finally:
        dash.shutdown()
