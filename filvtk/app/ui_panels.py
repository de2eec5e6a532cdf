"""The tabs of the dashboard's page: the scene (form and TOML editor), the 3-D view with the
diagnostics plot, the comparison of two runs and a sweep's phase diagram.

The plot and the phase diagram are SVG drawn by the page from what :mod:`.plot` and
:mod:`.sweep` computed (in the SVG's own units); a click on them goes to the server as a
position in those units.
"""

from __future__ import annotations

from trame.widgets import html
from trame.widgets import vuetify3 as v3
from trame_client.widgets.core import HtmlElement

__all__ = ["scene_tab", "view_tab", "compare_tab", "sweep_tab"]

MONO = "font-family: monospace; font-size: 12px;"
PANEL_HEIGHT = "calc(100vh - 250px)"
COMPARE_HEIGHT = "calc(100vh - 400px)"
TEXT = 'fill="#d8d8d8"'


def svg(tag: str, children=None, **kwargs) -> HtmlElement:
    """An SVG element of the page (``raw_attrs`` for its attributes)."""
    return HtmlElement(tag, children, **kwargs)


def _click_x(dash, handler) -> str:
    """``@click`` of an SVG: the click's x in the SVG's units, to ``handler``."""
    name = dash.server.trigger_name(handler)
    return (f'@click="trigger(\'{name}\', [($event.clientX - $event.currentTarget'
            f'.getBoundingClientRect().left) * plot.width / $event.currentTarget'
            f'.getBoundingClientRect().width])"')


# --------------------------------------------------------------------------- scene
def _field(dash):
    """One field of the form (inside ``v-for="f in g.fields"``); a change goes to the server
    with the editor's text as the page has it."""
    setter = dash.server.trigger_name(dash.form.set)

    def on(event: str, value: str) -> list[str]:
        return [f'@{event}="trigger(\'{setter}\', [f.key, {value}, scene_text])"']

    common = dict(density="compact", hide_details="auto", label=("f.label",),
                  hint=("f.hint",), persistent_hint=False, id=("f.id",),
                  disabled=("!!form_error",), classes="mb-1",
                  error_messages=("form_errors[f.key] || []",))
    v3.VTextField(v_if="f.kind == 'text'", model_value=("f.value",),
                  placeholder=("f.placeholder",), persistent_placeholder=True,
                  raw_attrs=on("change", "$event.target.value"), **common)
    v3.VSelect(v_if="f.kind == 'choice'", model_value=("f.value",), items=("f.items",),
               clearable=True, placeholder=("f.placeholder || 'default'",),
               persistent_placeholder=True, raw_attrs=on("update:model-value", "$event"),
               **common)
    v3.VSwitch(v_if="f.kind == 'bool'", model_value=("f.value",), color="primary",
               raw_attrs=on("update:model-value", "$event"), **common)


def scene_tab(dash):
    with v3.VRow(dense=True, classes="ma-0"):
        with v3.VCol(cols=5, classes="pa-1"):
            with html.Div(id="scene-form",
                          style=f"height: {PANEL_HEIGHT}; overflow-y: auto; padding-right: 6px"):
                html.Div("{{ form_error }}", v_if="form_error", id="form-error",
                         classes="text-caption text-error mb-2")
                html.Div("pick an example, open a folder or upload a scene",
                         v_if="!form_groups.length", classes="text-caption")
                with html.Div(v_for="g in form_groups", key="g.title"):
                    html.Div("{{ g.title }}", classes="text-overline")
                    with html.Div(v_for="f in g.fields", key="f.key"):
                        _field(dash)
        with v3.VCol(cols=7, classes="pa-1"):
            html.Div("{{ scene_label }}.toml  ({{ source }})", classes="text-caption")
            v3.VTextarea(v_model=("scene_text",), no_resize=True, hide_details=True,
                         density="compact", variant="outlined", id="scene-text",
                         spellcheck="false", rows=20)


# --------------------------------------------------------------------------- the plot
def _plot(dash, element_id: str):
    """The diagnostics plot: one panel per chosen column, the marker at the time shown."""
    with html.Div(id=element_id, style="position: relative;"):
        v3.VAutocomplete(v_model=("plot_columns",), items=("plot_items",), multiple=True,
                         chips=True, closable_chips=True, label="columns", density="compact",
                         hide_details=True, id=f"{element_id}-columns",
                         auto_select_first=True, clear_on_select=True)
        html.Div("no diagnostics to plot yet", v_if="!plot", classes="text-caption pa-2")
        with html.Svg(v_if="plot", id=f"{element_id}-svg", style="width: 100%; display: block;"
                      " cursor: crosshair;",
                      raw_attrs=[':viewBox="\'0 0 \' + plot.width + \' \' + plot.height"',
                                 _click_x(dash, dash.plot_seek)]):
            with svg("g", v_for="p in plot.panels", key="p.name"):
                svg("rect", raw_attrs=[':x="plot.x0"', ':y="p.top"', 'fill="#262a31"',
                                       ':width="plot.x1 - plot.x0"', 'stroke="#5a5f67"',
                                       ':height="p.bottom - p.top"'])
                svg("polyline", v_for="(l, j) in p.lines", key="j",
                    raw_attrs=[':points="l.points"', ':stroke="l.colour"', 'fill="none"',
                               'stroke-width="1.6"', 'class="plot-line"'])
                svg("text", "{{ t.text }}", v_for="t in p.yticks", key="t.y",
                    raw_attrs=[':x="plot.x0 - 5"', ':y="t.y + 3.5"', 'text-anchor="end"',
                               'font-size="10"', TEXT])
                svg("text", "{{ p.name }}", classes="plot-panel-name",
                    raw_attrs=[':transform="\'translate(12,\' + p.mid + \') rotate(-90)\'"',
                               'text-anchor="middle"', 'font-size="11"', TEXT])
            svg("text", "{{ t.text }}", v_for="t in plot.xticks", key="t.x",
                raw_attrs=[':x="t.x"', ':y="plot.axis_y + 14"', 'text-anchor="middle"',
                           'font-size="10"', TEXT])
            svg("text", "t", raw_attrs=[':x="(plot.x0 + plot.x1) / 2"', ':y="plot.label_y"',
                                        'text-anchor="middle"', 'font-size="11"', TEXT])
            svg("line", id=f"{element_id}-marker",
                raw_attrs=[':x1="plot.x0 + (time_now - plot.t0) / (plot.t1 - plot.t0) * '
                           '(plot.x1 - plot.x0)"',
                           ':x2="plot.x0 + (time_now - plot.t0) / (plot.t1 - plot.t0) * '
                           '(plot.x1 - plot.x0)"',
                           ':y1="8"', ':y2="plot.axis_y"', 'stroke="#ff6b6b"',
                           'stroke-width="1.5"'])
        with html.Div(v_if="plot && plot.legend.length", classes="d-flex text-caption px-2"):
            with html.Span(v_for="l in plot.legend", key="l.label", classes="mr-3"):
                html.Span("\u2014 ", style=("{color: l.colour, fontWeight: 'bold'}",))
                html.Span("{{ l.label }}")
        html.Div("{{ line }}", v_for="line in plot_readout", key="line", style=MONO,
                 classes="px-2", id=f"{element_id}-readout")


def view_tab(dash, remote_view):
    with v3.VRow(dense=True, classes="ma-0"):
        with v3.VCol(cols=8, classes="pa-1"):
            remote_view(dash.view, "view")
        with v3.VCol(cols=4, classes="pa-1",
                     style=f"max-height: calc({PANEL_HEIGHT} - 60px); overflow-y: auto"):
            _plot(dash, "plot")


def compare_tab(dash, remote_view):
    with html.Div(classes="d-flex align-center px-1"):
        with html.Div(id="cmp-select-box", style="width: 420px"):
            v3.VSelect(v_model=("cmp_path",), items=("run_folders",), clearable=True,
                       label="compare the run shown with", density="compact",
                       hide_details=True, id="cmp-select")
        html.Div("{{ folder_path }}  vs  {{ cmp_path || '(none)' }}",
                 classes="text-caption ml-4")
    with v3.VRow(dense=True, classes="ma-0"):
        with v3.VCol(cols=4, classes="pa-1"):
            remote_view(dash.view, "view", COMPARE_HEIGHT)
            html.Div("{{ time_text }}", style=MONO)
        with v3.VCol(cols=4, classes="pa-1"):
            remote_view(dash.compare.view, "cmp-view", COMPARE_HEIGHT)
            html.Div("{{ cmp_text }}", id="cmp-text", style=MONO)
        with v3.VCol(cols=4, classes="pa-1",        # no taller than a view and its text line
                     style=f"max-height: calc({COMPARE_HEIGHT} + 26px); overflow-y: auto"):
            _plot(dash, "cmp-plot")


# --------------------------------------------------------------------------- sweeps
def sweep_tab(dash):
    opener = dash.server.trigger_name(dash.sweeps.open_point)
    with html.Div(classes="d-flex align-center px-1", style="gap: 8px"):
        html.Div("{{ sweep_name }}: {{ sweep_info }}", classes="text-body-2", id="sweep-info")
        v3.VSpacer()
        for key, items, label, width in (("sweep_x", "sweep_axes", "across", 240),
                                         ("sweep_y", "sweep_axes", "up", 240),
                                         ("sweep_colour", "sweep_colours", "colour", 180)):
            name = key.replace("_", "-")
            with html.Div(id=f"{name}-box", style=f"width: {width}px"):
                v3.VSelect(v_model=(key,), items=(items,), label=label, density="compact",
                           hide_details=True, id=name)
    with v3.VRow(dense=True, classes="ma-0"):
        with v3.VCol(cols=7, classes="pa-1"):
            with html.Svg(v_if="sweep", id="sweep-svg", style="width: 100%; display: block;",
                          raw_attrs=[':viewBox="\'0 0 \' + sweep.width + \' \' + sweep.height"']):
                svg("rect", raw_attrs=[':x="sweep.x0"', ':y="sweep.y0"', 'fill="#262a31"',
                                       ':width="sweep.x1 - sweep.x0"', 'stroke="#5a5f67"',
                                       ':height="sweep.y1 - sweep.y0"'])
                svg("text", "{{ t.text }}", v_for="t in sweep.xticks", key="'x' + t.x",
                    raw_attrs=[':x="t.x"', ':y="sweep.y1 + 16"', 'text-anchor="middle"',
                               'font-size="11"', TEXT])
                svg("text", "{{ t.text }}", v_for="t in sweep.yticks", key="'y' + t.y",
                    raw_attrs=[':x="sweep.x0 - 6"', ':y="t.y + 4"', 'text-anchor="end"',
                               'font-size="11"', TEXT])
                svg("text", "{{ sweep.xlabel }}", raw_attrs=[
                    ':x="(sweep.x0 + sweep.x1) / 2"', ':y="sweep.height - 8"',
                    'text-anchor="middle"', 'font-size="12"', TEXT])
                svg("text", "{{ sweep.ylabel }}", raw_attrs=[
                    ':transform="\'translate(14,\' + (sweep.y0 + sweep.y1) / 2 + \') '
                    'rotate(-90)\'"', 'text-anchor="middle"', 'font-size="12"', TEXT])
                with svg("path", v_for="p in sweep.points", key="p.point",
                         id=("'sweep-point-' + p.point",), classes="sweep-point",
                         style="cursor: pointer",
                         raw_attrs=[':d="p.d"', ':fill="p.fill"', ':stroke="p.stroke"',
                                    'stroke-width="2"',
                                    f'@click="trigger(\'{opener}\', [p.point])"']):
                    svg("title", "{{ p.title }}")
            with html.Div(v_if="sweep && sweep.colour", classes="d-flex align-center px-2 "
                          "text-caption flex-wrap", style="gap: 6px", id="sweep-legend"):
                html.Span("{{ sweep.colour.name }}: {{ sweep.colour.lo }}",
                          style="white-space: nowrap")
                html.Span(style=("{width: '160px', height: '10px', background: "
                                 "'linear-gradient(90deg, ' + sweep.colour.stops.join(', ') + "
                                 "')'}",))
                html.Span("{{ sweep.colour.hi }}")
                html.Span("markers: circle, square figure8, triangle clover, diamond "
                          "plectoneme, + other, x unstable or failed", classes="ml-4")
        with v3.VCol(cols=5, classes="pa-1"):
            html.Div("phase.png of the sweep", v_if="sweep_png", classes="text-caption")
            html.Img(v_if="sweep_png", src=("sweep_png",), id="sweep-png",
                     style="width: 100%; display: block; background: white")
