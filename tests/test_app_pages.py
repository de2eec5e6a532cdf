"""The dashboard's pages in real Chromium on a real ``filvtk serve``, with output folders made
beforehand (no run from the page): a clean load, the scene form beside the TOML editor, the
interactive diagnostics plot, colour map and range, camera reset, downloads, the comparison of
two runs, a sweep folder's phase diagram and two tabs on one dashboard.

Screenshots go to the test's folder (and to ``$FILVTK_SCREENSHOTS`` when set).
"""

from __future__ import annotations

import io
import os
import zipfile

import app_browser as ab
import numpy as np
import pytest
from conftest import need

from filvtk.app.plot import pick_columns, plottable_columns
from filvtk.output.reader import read_run


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """Two small runs (circle_a, circle_b: another radius, perturbed) and a 2 x 2 sweep."""
    need("chromium", "egl")
    base = tmp_path_factory.mktemp("pages")
    data = base / "data"
    before = os.environ.get("FILVTK_BACKGROUND_OUTPUT")
    os.environ["FILVTK_BACKGROUND_OUTPUT"] = "0"       # small runs: no writer process
    try:
        ab.run_circle(data / "circle_a", "circle_a", 1.0, 0.0)
        ab.run_circle(data / "circle_b", "circle_b", 0.9, 0.08)
        rows = ab.make_sweep(data / "mysweep")
    finally:
        if before is None:
            os.environ.pop("FILVTK_BACKGROUND_OUTPUT")
        else:
            os.environ["FILVTK_BACKGROUND_OUTPUT"] = before
    with ab.serve(data, base / "server.log") as info:
        yield {**info, "base": base, "rows": rows}


@pytest.fixture(scope="module")
def chromium(site):
    with ab.browser() as chromium:
        yield chromium


@pytest.fixture(scope="module")
def page(chromium, site):
    page = ab.open_page(chromium, site["url"])
    page.wait_for_selector("#view canvas, #view img")
    return page


def open_folder(page, name: str) -> None:
    page.fill("#folder-path", name)
    page.click("#open-folder")
    ab.wait_text(page, "#source", f"^folder {name}$")


def choose(page, box: str, option: str) -> None:
    page.click(f"{box} .v-field")
    page.get_by_role("option", name=option, exact=True).click()


def test_the_page_loads_without_console_errors(chromium, site):
    """No console error, page error or failed request while the page loads and shows its
    first picture (the launcher request trame's page makes first is answered: no 405)."""
    page = ab.open_page(chromium, site["url"])
    page.wait_for_selector("#view img")
    ab.settle(page, 2.0)
    assert page.console.errors == []
    answer = page.request.post(site["url"] + "paraview/", data="{}")
    assert answer.status == 200 and answer.json()["sessionURL"] == "ws://USE_HOST/ws"
    page.close()


def test_the_form_and_the_toml_editor_stay_in_sync(page, site):
    """The form lists the scene's scalar keys from the schema; a value set in the form is
    written into the TOML (comments kept); an edit of the TOML shows in the form; a value the
    schema refuses is refused on its field and not written."""
    open_folder(page, "circle_a")
    page.click("#tab-scene")
    ab.wait_value(page, "#form-time-end", "0.1")
    labels = page.locator("#scene-form .v-label").all_inner_texts()
    for key in ("grid.points", "time.dt", "time.scheme", "radius", "perturbation.amplitude"):
        assert key in labels
    assert "center" not in labels                                  # vectors: TOML only
    text = page.input_value("#scene-text")
    page.fill("#scene-text", "# my own comment\n" + text)
    page.fill("#form-time-end", "0.06")
    page.press("#form-time-end", "Tab")
    toml = ab.wait_value(page, "#scene-text", "end = 0.06")
    assert toml.startswith("# my own comment\n") and "end = 0.1\n" not in toml
    page.fill("#scene-text", toml.replace("radius = 1.0", "radius = 0.7"))
    ab.wait_value(page, "#form-filament-0-radius", "0.7")
    page.fill("#form-grid-points", "33")
    page.press("#form-grid-points", "Tab")
    ab.wait_text(page, "#scene-form", "grid.points = 33: must be even")
    assert "points = 32" in page.input_value("#scene-text")
    choose(page, "#scene-form .v-input:has(#form-time-scheme)", "sbdf2")
    ab.wait_value(page, "#scene-text", 'scheme = "sbdf2"')
    ab.shot(page, "scene_form", site["base"])
    page.click("#validate-button")
    message = ab.wait_text(page, "#message", ": ok|error")
    assert ": ok (curvature_flow, 1 filament(s), N = 32, dt = 0.001, t to 0.06, sbdf2)" in \
        message


def plot_box(page, prefix: str = "plot"):
    """The page box of the plot's first panel (its x span is the time axis)."""
    return page.locator(f"#{prefix}-svg rect").first.bounding_box()


def test_the_plot_has_a_choice_of_columns_and_a_click_seeks(page, site):
    open_folder(page, "circle_b")
    page.click("#tab-view")
    data = read_run(site["data"] / "circle_b")
    names = page.locator("#plot-svg .plot-panel-name").all_text_contents()
    assert names == pick_columns(data.diagnostics)
    page.fill("#plot-columns", "closure")
    page.get_by_role("option", name="closure_error", exact=True).click()
    page.keyboard.press("Escape")
    page.wait_for_function("document.querySelectorAll('#plot-svg .plot-panel-name').length == "
                           f"{len(names) + 1}")
    assert page.locator("#plot-svg .plot-panel-name").all_text_contents()[-1] == "closure_error"
    box = plot_box(page)
    t = data.times
    frac = (t[2] - t[0]) / (t[-1] - t[0])
    page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
    ab.wait_text(page, "#time-text", "^frame 3 / 6")
    assert ab.slider_value(page) == 2
    readout = page.locator("#plot-readout").all_inner_texts()
    assert readout[0] == f"t = {t[2]:.6g}"
    assert f"closure_error = {data.diagnostics['closure_error'][2]:.6g}" in readout
    ab.settle(page, 1.5)
    ab.shot(page, "plot_and_view", site["base"])


def test_colour_map_and_range_change_the_picture(page, site):
    open_folder(page, "circle_b")
    page.click("#tab-view")
    ab.settle(page)
    auto = ab.picture(page, "#view", site["base"] / "colour_auto.png")
    choose(page, "#cmap-box", "plasma")
    ab.settle(page)
    plasma = ab.picture(page, "#view", site["base"] / "colour_plasma.png")
    assert np.abs(plasma - auto).mean() > 0.5
    page.locator("#time-slider .v-slider-thumb").focus()
    page.keyboard.press("End")                 # the last frame: the perturbation has decayed
    ab.wait_text(page, "#time-text", "^frame 6 / 6")
    series = (page.input_value("#range-min"), page.input_value("#range-max"))
    choose(page, "#range-mode-box", "frame")
    page.wait_for_function(f"document.querySelector('#range-max').value != '{series[1]}'")
    lo, hi = float(page.input_value("#range-min")), float(page.input_value("#range-max"))
    assert float(series[0]) < lo < hi < float(series[1])       # this frame's, inside the run's
    page.fill("#range-min", "0")
    page.fill("#range-max", "5")
    page.click("#range-apply")
    ab.wait_text(page, "#range-mode-box", "manual")
    ab.settle(page)
    manual = ab.picture(page, "#view", site["base"] / "colour_manual.png")
    assert np.abs(manual - plasma).mean() > 0.5
    assert (page.input_value("#range-min"), page.input_value("#range-max")) == ("0", "5")
    choose(page, "#cmap-box", "auto")
    choose(page, "#range-mode-box", "series")


def test_camera_reset_brings_the_picture_back(page, site):
    open_folder(page, "circle_a")
    page.click("#tab-view")
    ab.settle(page)
    start = ab.picture(page, "#view", site["base"] / "camera_start.png")
    box = page.locator("#view").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    for k in range(1, 9):
        page.mouse.move(cx + 25 * k, cy + 12 * k)
    page.mouse.up()
    ab.settle(page, 1.5)
    turned = ab.picture(page, "#view", site["base"] / "camera_turned.png")
    assert np.abs(turned - start).mean() > 1.0
    page.click("#reset-camera")
    ab.settle(page, 1.5)
    back = ab.picture(page, "#view", site["base"] / "camera_reset.png")
    assert np.abs(back - start).mean() < 0.2 * np.abs(turned - start).mean()


def test_the_picture_follows_a_new_frame_at_once(page, site):
    """VTK encodes the pictures in a thread and sends the last one done: the push of a new
    frame sends the frame before it, and trame-vtk sent the new one 0.5 s after the last push,
    so that a followed run's picture, pushed every 0.5 s, stayed a frame behind its time text.
    Now the new frame's picture follows its text within 0.3 s (the best of three seeks; at
    trame-vtk's own pace it came 0.45 - 0.55 s after)."""
    open_folder(page, "circle_b")
    page.click("#tab-view")
    thumb = page.locator("#time-slider .v-slider-thumb")
    lags = []
    for _ in range(3):
        thumb.focus()
        page.keyboard.press("Home")
        ab.wait_text(page, "#time-text", "^frame 1 /")
        ab.settle(page, 1.5)
        first = ab.picture(page, "#view", site["base"] / "follow_first.png")
        thumb.focus()
        page.keyboard.press("End")
        ab.wait_text(page, "#time-text", "^frame 6 / 6")
        seen, pictures = ab.time.monotonic(), []
        while ab.time.monotonic() - seen < 1.2:               # (the time it was taken by)
            now = ab.picture(page, "#view", site["base"] / "follow_now.png")
            pictures.append((ab.time.monotonic() - seen, now))
        last = pictures[-1][1]
        moved = np.abs(last - first).mean()
        assert moved > 0.5                                   # the circle shrank
        lags.append(next(t for t, p in pictures if np.abs(p - first).mean() > 0.5 * moved))
    assert min(lags) < 0.3, lags


def download(page, item: str, tmp_path):
    page.click("#download-menu")
    with page.expect_download() as d:
        page.click(item)
    path = tmp_path / d.value.suggested_filename
    d.value.save_as(path)
    return path


def test_downloads_csv_h5_and_the_whole_folder(page, site, tmp_path):
    open_folder(page, "circle_a")
    folder = site["data"] / "circle_a"
    csv = download(page, "#dl-csv", tmp_path)
    assert csv.name == "diagnostics.csv" and csv.read_bytes() == \
        (folder / "diagnostics.csv").read_bytes()
    h5 = download(page, "#dl-h5", tmp_path)
    assert h5.name == "state.h5" and h5.read_bytes() == (folder / "state.h5").read_bytes()
    archive = download(page, "#dl-zip", tmp_path)
    assert archive.name == "circle_a.zip"
    with zipfile.ZipFile(io.BytesIO(archive.read_bytes())) as z:
        names = set(z.namelist())
        expected = {f"circle_a/{p.relative_to(folder).as_posix()}" for p in folder.rglob("*")
                    if p.is_file() and not p.name.startswith(".")}
        assert names == expected and "circle_a/tube.pvd" in names
        assert z.read("circle_a/diagnostics.csv") == (folder / "diagnostics.csv").read_bytes()


def test_two_runs_compared_side_by_side(page, site):
    """The second run in a second view at the main view's time, coloured over the union of
    both ranges; its diagnostics overlaid on the plot in a second colour."""
    open_folder(page, "circle_a")
    page.click("#tab-compare")
    choose(page, "#cmp-select-box", "circle_b")
    ab.wait_text(page, "#cmp-text", "^circle_b: frame")
    page.wait_for_selector("#cmp-view img")
    page.locator("#time-slider .v-slider-thumb").focus()
    page.keyboard.press("End")
    ab.wait_text(page, "#cmp-text", "frame 6 / 6")
    shown = pick_columns(read_run(site["data"] / "circle_a").diagnostics)
    extra = [c for c in plottable_columns(read_run(site["data"] / "circle_a").diagnostics)
             if c not in shown][:3]
    for column in extra:                                           # a taller plot column
        page.fill("#cmp-plot-columns", column)
        page.get_by_role("option", name=column, exact=True).click()
        page.keyboard.press("Escape")
    page.wait_for_function("document.querySelectorAll('#cmp-plot-svg .plot-panel-name')"
                           f".length == {len(shown) + len(extra)}")
    assert len(shown) + len(extra) >= 6
    # both views, the time row and the run bar in sight at 1400 x 900 without scrolling
    assert page.evaluate("[document.documentElement.scrollHeight, window.scrollY]") == [900, 0]
    colours = set(page.eval_on_selector_all("#cmp-plot-svg polyline",
                                            "ls => ls.map(l => l.getAttribute('stroke'))"))
    assert colours == {"#7fc8f8", "#ffb86b"}
    legend = page.inner_text("#cmp-plot")
    assert "circle_a" in legend and "circle_b" in legend
    a, b = (read_run(site["data"] / n).diagnostics for n in ("circle_a", "circle_b"))
    name = page.locator("#cmp-plot-svg .plot-panel-name").first.text_content()
    assert f"{name} = {a[name][-1]:.6g} | {b[name][-1]:.6g}" in \
        page.locator("#cmp-plot-readout").all_inner_texts()
    ab.settle(page, 1.5)
    ab.shot(page, "compare", site["base"])
    main = ab.picture(page, "#view", site["base"] / "compare_a.png")
    other = ab.picture(page, "#cmp-view", site["base"] / "compare_b.png")
    assert main.std() > 5 and other.std() > 5 and np.abs(main - other).mean() > 0.5
    page.click("#cmp-select-box .v-field__clearable i")
    ab.wait_text(page, "#cmp-text", "^$|^\\s*$")


def test_a_sweep_folder_opens_as_its_phase_diagram(page, site):
    """One marker per point at its parameters (the unstable one a cross); a click on a point
    opens that point's run."""
    page.click("#folder-mysweep")
    ab.wait_text(page, "#sweep-info", "4 points: 3 done, 1 unstable")
    points = page.locator("#sweep-svg .sweep-point")
    assert points.count() == 4
    assert page.get_attribute("#sweep-point-3", "fill") == "none"          # unstable: a cross
    assert page.get_attribute("#sweep-point-3", "stroke") == "#ff6b6b"
    choose(page, "#sweep-colour-box", "min_curvature")
    page.wait_for_function("document.querySelector('#sweep-point-0').getAttribute('fill') != "
                           "document.querySelector('#sweep-point-2').getAttribute('fill')")
    boxes = [page.locator(f"#sweep-point-{i}").bounding_box() for i in range(4)]
    assert boxes[0]["x"] < boxes[2]["x"] and boxes[1]["y"] < boxes[0]["y"]   # radius across,
    ab.shot(page, "sweep", site["base"])                                     # amplitude up
    page.click("#sweep-point-2")
    ab.wait_text(page, "#source", "^folder mysweep/points/0002$")
    assert "point 0002: filament.0.radius = 1.2, filament.0.perturbation.amplitude = 0" in \
        page.inner_text("#message")
    page.wait_for_selector("#view img")
    page.click("#tab-scene")
    assert "radius = 1.2" in ab.wait_value(page, "#scene-text", 'name = "point2"')


def test_run_replaces_the_run_its_folder_holds(page, site):
    """The dashboard's Run starts afresh: into a folder that holds a run it replaces that run
    (``filvtk run`` itself refuses such a folder unless told --overwrite)."""
    open_folder(page, "circle_a")
    page.click("#tab-scene")
    toml = ab.wait_value(page, "#scene-text", 'name = "circle_a"')
    assert "radius = 1.0\n" in toml
    page.fill("#scene-text", toml.replace("radius = 1.0\n", "radius = 0.6\n"))
    page.click("#run-button")
    ab.wait_text(page, "#message", "replacing the run there")
    ab.wait_text(page, "#run-status", "done|stopped|fail|bad|unstable", timeout=120_000)
    assert page.inner_text("#run-status") == "circle_a: done, 6 frames", \
        page.inner_text("#message")
    data = read_run(site["data"] / "circle_a")
    assert data.n_frames == 6 and data.times[0] == 0.0 and data.times[-1] == pytest.approx(0.1)
    assert data.diagnostics["length_0"][0] == pytest.approx(2 * np.pi * 0.6, rel=1e-3)


def test_two_tabs_do_not_steer_each_other(chromium, site):
    """The dashboard is single-user: the tab that loaded last drives it, the other says so and
    covers its controls until it takes over."""
    first = ab.open_page(chromium, site["url"])
    ab.settle(first)
    assert first.locator("#single-user").count() == 0
    second = ab.open_page(chromium, site["url"])
    first.wait_for_selector("#single-user")
    assert "single-user" in first.inner_text("#single-user")
    # the tab that loaded last drives it (its own notice, if its state came first, goes)
    second.wait_for_selector("#single-user", state="detached", timeout=15000)
    with pytest.raises(Exception, match="intercepts pointer events"):
        first.click("#run-button", timeout=1500)
    ab.shot(first, "single_user", site["base"])
    first.click("#take-over")
    second.wait_for_selector("#single-user")
    first.wait_for_selector("#single-user", state="detached")
    second.close()
    first.close()


@pytest.mark.parametrize("width", [360, 620, 960])
def test_the_scalar_bar_title_fits_in_narrow_views(site, width):
    """The title stays inside the picture however narrow the page's element makes the view
    (the bar's own title, centred on the bar, ran out of it: '|contact_force|' at 620)."""
    from filvtk.app.view import View

    view = View("", size=(width, 560))
    try:
        view.open(read_run(site["data"] / "circle_b"), "velocity", True)
        view.plotter.render()
        box = [0.0] * 4                                  # relative to the text's anchor
        view.title_actor.GetBoundingBox(view.plotter.renderer, box)
        x, y = view.title_actor.GetPositionCoordinate().GetComputedDisplayValue(
            view.plotter.renderer)
        assert view.title == "|velocity|" and view.series.bar.GetTitle().strip() == ""
        assert box[1] - box[0] > 50                                      # the whole text
        assert 0 <= x + box[0] < x + box[1] <= width and x + box[1] > width - 40
        assert 0.7 * 560 < y + box[2] < y + box[3] <= 560
    finally:
        view.close()
