"""The dashboard's page (trame 4, vuetify 3, trame-vtk): built once per server.

Left drawer: bundled examples, output folders (and sweep folders) of the data directory, a
folder path field, a scene upload.  Main area, top to bottom: the run bar (Validate / Run / Stop
/ Resume, the progress bar and the run's status line: always in sight, beside the 3-D view),
the message line, then four tabs: **Scene** (the form generated from the schema beside the TOML
editor), **View** (the server-rendered 3-D view beside the interactive diagnostics plot),
**Compare** (two runs side by side, their diagnostics overlaid) and **Sweep** (a sweep folder's
phase diagram).  Below the views: play / pause, the time slider, the colour field, colour map
and range, tube or centerline, camera reset, downloads and "Make movie".
Elements the browser tests use carry an ``id``.
"""

from __future__ import annotations

from trame.ui.vuetify3 import SinglePageWithDrawerLayout
from trame.widgets import client, html
from trame.widgets import vtk as vtk_widgets
from trame.widgets import vuetify3 as v3

from .ui_panels import compare_tab, scene_tab, sweep_tab, view_tab

__all__ = ["build_ui", "remote_view", "MONO"]

MONO = "font-family: monospace; font-size: 12px;"
VIEW_HEIGHT = "calc(100vh - 336px)"      # the 3-D view: the page fits 1400 x 900 unscrolled
CSS = """
#scene-text { font-family: monospace; font-size: 12px; line-height: 1.45;
              height: calc(100vh - 284px) !important; }
"""


#: seconds between the push of a picture that VTK was still encoding (it encodes in a thread
#: and sends the last picture done) and a look for the finished one; trame-vtk looked once,
#: 0.5 s after the last push, so with a push every poll a followed run's picture stayed a
#: frame behind its time
STALE_PICTURE_SECONDS = 0.05
#: looks for it before giving up (the next push looks again)
STALE_PICTURE_LOOKS = 20


def prompt_pictures(server) -> None:
    """Send each picture as soon as it is encoded, once the server's protocol exists
    (``on_server_ready``): look for it every :data:`STALE_PICTURE_SECONDS` while it is being
    encoded, up to :data:`STALE_PICTURE_LOOKS` times (trame-vtk's own look came once, 0.5 s
    after the last push).  Nothing changes where trame-vtk's protocol has another shape."""
    from trame_vtk.modules.vtk.protocols import vtkWebPublishImageDelivery

    protocol = server.protocol
    for link in protocol.getLinkProtocols() if protocol is not None else ():
        if isinstance(link, vtkWebPublishImageDelivery) and all(
                hasattr(link, a) for a in ("push_render", "stale_handler_count",
                                           "last_stale_time", "delta_stale_time_before_render")):
            link.delta_stale_time_before_render = STALE_PICTURE_SECONDS
            link.render_stale_image = _looks_again(link)


def _looks_again(link):
    """``render_stale_image`` of the protocol ``link``: push again (no new render: the picture
    encoded meanwhile) while the last push was stale, up to :data:`STALE_PICTURE_LOOKS`."""
    def render_stale_image(v_id, stale_count=0):
        if link.stale_handler_count.get(v_id, 0) > 0:
            link.stale_handler_count[v_id] -= 1
            if link.last_stale_time.get(v_id, 0) and stale_count < STALE_PICTURE_LOOKS:
                link.push_render(v_id, False, stale_count + 1)
    return render_stale_image


def remote_view(view, element_id: str, height: str = VIEW_HEIGHT):
    """A server-rendered view of ``view``'s plotter (trackball interaction), in a div of id
    ``element_id`` and CSS height ``height``; the view pushes its pictures through it."""
    from vtkmodules.vtkRenderingCore import vtkRenderWindowInteractor

    window = view.plotter.ren_win
    if window.GetInteractor() is None:
        interactor = vtkRenderWindowInteractor()
        interactor.SetRenderWindow(window)
        interactor.GetInteractorStyle().SetCurrentStyleToTrackballCamera()
    with html.Div(id=element_id, style=f"height: {height}; position: relative;"):
        widget = vtk_widgets.VtkRemoteView(window, interactive_ratio=1, still_quality=94,
                                           interactive_quality=70)
    view.update = widget.update        # pushes the window's picture, whichever div shows it
    return widget


def _sources(dash):
    with v3.VList(density="compact", nav=True, id="sources"):
        v3.VListSubheader("Examples")
        v3.VListItem(v_for="e in examples", key="e.value", title=("e.title",),
                     id=("'example-' + e.value",), prepend_icon="mdi-file-document-outline",
                     click=(dash.select_example, "[e.value]"))
        v3.VListSubheader("Output folders in {{ data_root }}")
        v3.VListItem(v_for="f in folders", key="f", title=("f",), id=("'folder-' + f",),
                     prepend_icon="mdi-folder-outline", click=(dash.open_folder, "[f]"))
    with html.Div(classes="d-flex align-center px-2"):
        enter = dash.server.trigger_name(dash.open_folder)
        v3.VTextField(v_model=("folder_path",), label="folder in the data folder",
                      density="compact", hide_details=True, id="folder-path",
                      raw_attrs=[f'@keydown.enter="trigger(\'{enter}\', [folder_path])"'])
        v3.VBtn("Open", size="small", classes="ml-2", id="open-folder",
                click=(dash.open_folder, "[folder_path]"))
    with html.Div(classes="px-2 pt-3"):
        v3.VFileInput(v_model=("upload",), label="upload a scene (.toml)", density="compact",
                      raw_attrs=['accept=".toml"'], hide_details=True, id="upload",
                      prepend_icon="mdi-upload")
        html.Div("quick mode: runs are cut short", v_if="quick",
                 classes="text-caption text-warning mt-2")


def _run_bar(dash):
    runs = dash.runs
    with html.Div(classes="d-flex align-center px-1", id="run-bar"):
        v3.VBtn("Validate", size="small", id="validate-button",
                click=(runs.validate, "[scene_text]"))
        v3.VBtn("Run", size="small", color="primary", classes="ml-2", id="run-button",
                disabled=("run_busy",), click=(runs.run, "[scene_text]"))
        v3.VBtn("Stop", size="small", classes="ml-2", id="stop-button",
                disabled=("!run_busy",), click=(runs.stop,))
        v3.VBtn("Resume", size="small", classes="ml-2", id="resume-button",
                disabled=("!can_resume || run_busy",), click=(runs.resume,))
        with html.Div(classes="flex-grow-1 ml-4", style="min-width: 0"):
            v3.VProgressLinear(model_value=("run_progress",), height=8, color="primary",
                               id="run-progress", rounded=True)
            html.Div("{{ run_status || 'no run going' }}", id="run-status",
                     classes="text-caption text-truncate")
        html.Div("scene {{ scene_label }}", v_if="scene_label",
                 classes="text-caption ml-4 text-truncate", style="max-width: 220px")


def _controls(dash):
    with v3.VRow(dense=True, classes="ma-0 align-center"):
        with v3.VCol(cols="auto"):
            v3.VBtn(icon=("playing ? 'mdi-pause' : 'mdi-play'",), id="play-button",
                    size="small", disabled=("!has_data",), click="playing = !playing")
        with v3.VCol():
            with html.Div(id="time-slider"):
                v3.VSlider(v_model=("frame",), min=0, max=("Math.max(n_frames - 1, 0)",),
                           step=1, hide_details=True, disabled=("!has_data",))
        with v3.VCol(cols="auto"):
            html.Div("{{ time_text }}", id="time-text", style=MONO)
    with html.Div(classes="d-flex align-center flex-wrap px-1", style="gap: 8px"):
        with html.Div(id="field-select-box", style="width: 170px"):
            v3.VSelect(v_model=("field",), items=("fields",), label="colour field",
                       density="compact", hide_details=True, id="field-select",
                       disabled=("!has_data",))
        with html.Div(id="cmap-box", style="width: 130px"):
            v3.VSelect(v_model=("cmap",), items=("cmaps",), label="colour map",
                       density="compact", hide_details=True, id="cmap-select")
        with html.Div(id="range-mode-box", style="width: 120px"):
            v3.VSelect(v_model=("range_mode",), items=("range_modes",), label="range",
                       density="compact", hide_details=True, id="range-mode")
        v3.VTextField(v_model=("range_min",), label="min", density="compact",
                      hide_details=True, id="range-min", style="max-width: 104px")
        v3.VTextField(v_model=("range_max",), label="max", density="compact",
                      hide_details=True, id="range-max", style="max-width: 104px")
        v3.VBtn("Set", size="small", id="range-apply",
                click=(dash.set_range, "[range_min, range_max]"),
                disabled=("!has_data",))
        with html.Div(classes="text-body-2", style="display: none"):
            html.B("{{ scalar_bar_title }}", id="scalar-bar-title")
        v3.VSwitch(v_model=("tube",), label="tube", color="primary", density="compact",
                   hide_details=True, id="tube-switch", style="flex: 0 0 auto")
        v3.VBtn(icon="mdi-camera-retake-outline", size="small", id="reset-camera",
                title="reset the camera", click=(dash.reset_camera,), disabled=("!has_data",))
        v3.VSpacer()
        with v3.VMenu():
            with v3.Template(v_slot_activator="{ props }"):
                v3.VBtn("Download", size="small", prepend_icon="mdi-download",
                        id="download-menu", v_bind="props", disabled=("!has_data",))
            with v3.VList(density="compact"):
                v3.VListItem(title="diagnostics.csv", href=("dl_csv",), id="dl-csv",
                             v_if="dl_csv", raw_attrs=["download"])
                v3.VListItem(title="state.h5", href=("dl_h5",), id="dl-h5", v_if="dl_h5",
                             raw_attrs=["download"])
                v3.VListItem(title="the whole folder (.zip)", href=("dl_zip",), id="dl-zip",
                             v_if="dl_zip", raw_attrs=["download"])
        v3.VBtn("Make movie", id="movie-button", prepend_icon="mdi-movie-open", size="small",
                disabled=("!has_data || movie_busy",), click=(dash.runs.make_movie,))
        v3.VProgressCircular(v_if="movie_busy", model_value=("movie_progress",), size=24)
        v3.VBtn("{{ movie_name }}", v_if="movie_url", href=("movie_url",), size="small",
                raw_attrs=[':download="movie_name"'], id="download-movie",
                prepend_icon="mdi-download", variant="tonal")


def _single_user(dash):
    """Covers the page of every tab but the one that drives the dashboard."""
    client.ClientTriggers(mounted=f"me = Math.random().toString(36).slice(2, 12); "
                                  f"trigger('{dash.server.trigger_name(dash.claim)}', [me])")
    with html.Div(v_if="driver && me && driver !== me", id="single-user",
                  style="position: fixed; inset: 0; z-index: 3000; display: flex; "
                        "align-items: center; justify-content: center; "
                        "background: rgba(10, 12, 16, 0.78)"):
        with v3.VCard(max_width=520, classes="pa-4"):
            v3.VCardTitle("This dashboard is single-user")
            v3.VCardText("Every browser tab or window shows the same dashboard, and another "
                         "one drives it now: what you see here follows it. Drive it from "
                         "this tab instead (the other tab then shows this notice)?")
            with v3.VCardActions():
                v3.VBtn("Drive from this tab", color="primary", id="take-over",
                        click=(dash.claim, "[me]"))


def build_ui(server, dash) -> SinglePageWithDrawerLayout:
    """The page of ``server``, wired to the handlers of ``dash`` (a :class:`.Dashboard`)."""
    config = {"theme": {"defaultTheme": "dark"}}
    with SinglePageWithDrawerLayout(server, width=300, vuetify_config=config) as layout:
        layout.title.set_text("filvtk")
        with layout.toolbar:
            v3.VSpacer()
            html.Div("{{ source }}", classes="text-body-2 mr-4", id="source")
        with layout.drawer:
            _sources(dash)
        with layout.content:
            client.Style(CSS)
            _single_user(dash)
            with v3.VContainer(fluid=True, classes="pa-2"):
                _run_bar(dash)
                v3.VAlert(text=("message",), type=("message_type",), v_show="message",
                          density="compact", variant="tonal", closable=False, id="message",
                          classes="my-1 py-1")
                with v3.VTabs(v_model=("tab",), density="compact", id="tabs"):
                    v3.VTab("Scene", value="scene", id="tab-scene")
                    v3.VTab("View", value="view", id="tab-view")
                    v3.VTab("Compare", value="compare", id="tab-compare")
                    v3.VTab("Sweep", value="sweep", id="tab-sweep", v_show="sweep")
                with html.Div(v_if="tab == 'scene'"):
                    scene_tab(dash)
                with html.Div(v_if="tab == 'view'"):
                    view_tab(dash, remote_view)
                with html.Div(v_if="tab == 'compare'"):
                    compare_tab(dash, remote_view)
                with html.Div(v_if="tab == 'sweep'"):
                    sweep_tab(dash)
                with html.Div(v_if="tab == 'view' || tab == 'compare'"):
                    _controls(dash)
    return layout
