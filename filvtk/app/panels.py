"""The analysis panels of the dashboard: a second run compared with the one shown, and a
sweep folder's phase diagram.

:class:`Compare` shows a second output folder in a second 3-D view, always at the simulated
time of the main view, coloured by the same field over the same range (the union of both runs'
ranges), and overlays its diagnostics on the plot.  :class:`SweepPanel` shows a sweep folder
(:mod:`.sweep`) as its phase diagram; a click on a point opens that point's run.
"""

from __future__ import annotations

import numpy as np

from .. import render
from ..errors import SceneError
from ..output.reader import read_run
from .sweep import PHASE, POINTS, Sweep, phase_figure, read_sweep
from .view import View

__all__ = ["Compare", "SweepPanel"]

COMPARE_INTRO = "choose a run to compare with"


class Compare:
    """The run compared with the main one (``dash``: the :class:`.dashboard.Dashboard`)."""

    def __init__(self, dash):
        self.dash, self.state = dash, dash.state
        self.view = View(COMPARE_INTRO)
        self.state.update({"cmp_path": None, "cmp_text": "", "cmp_has": False})
        self.state.change("cmp_path")(dash.shield(self.on_path))

    def on_path(self, cmp_path, **_):
        """The page chose the folder to compare with (None: no comparison)."""
        if not cmp_path:
            return self.clear()
        try:
            path = self.dash.data.resolve(str(cmp_path), must_exist=True)
            data = read_run(path)
            if data.n_frames == 0:
                raise SceneError("the output folder holds no frames (yet)", file=str(path))
            self.view.open(data, self._field(data), bool(self.state.tube), reframe=True)
        except SceneError as err:
            self.state.cmp_path = None
            return self.dash.say(str(err), "error")
        self.state.cmp_has = True
        self.restyle()
        self.dash._refresh_plot(force=True)
        if self.dash.view.series is not None:
            self.dash._show(self.dash.view.series.index)
        self.state.tab = "compare"
        self.dash.say(f"comparing {self.dash.state.folder_path} with {cmp_path}")

    def clear(self) -> None:
        self.view.close_series(COMPARE_INTRO)
        self.dash.view.shared = None
        self.state.cmp_has, self.state.cmp_text = False, ""
        self.dash.view.refresh()
        self.dash._refresh_plot(force=True)

    def _field(self, data) -> str:
        """The main view's field when the second run has it, else the default."""
        mesh = data.load_frame(0, tube=bool(self.state.tube))
        field = self.state.field
        return field if field in render.field_names(mesh) else render.DEFAULT_FIELD

    def restyle(self) -> None:
        """Draw both views with the page's colours; the second with the main view's field
        and representation, and both over the union of their ranges (range mode "series")."""
        main, other = self.dash.view, self.view
        if other.series is None or main.series is None:
            main.shared = None
            main.refresh()
            return
        field, tube = self._field(other.data), bool(self.state.tube)
        if field != other.series.field or tube != other.series.tube:
            other.open(other.data, field, tube, reframe=False)
        other.cmap, other.range_mode, other.manual = main.cmap, main.range_mode, main.manual
        main.shared = other.shared = None
        if other.series.field == main.series.field:
            (a, b), (c, d) = main.field_range(), other.field_range()
            main.shared = other.shared = (min(a, c), max(b, d))
        main.refresh()
        other.refresh()

    def sync(self, time: float) -> None:
        """Show the second run's frame nearest to ``time``."""
        series = self.view.series
        if series is not None:
            self.view.show_time(time)
            self.state.cmp_text = (f"{render.scene_name(series.data)}: frame "
                                   f"{series.index + 1} / {series.n_frames}   "
                                   f"t = {series.time:.4g}")

    def runs(self) -> list[tuple[str, dict]]:
        """(label, diagnostics) of the main run and of the compared one."""
        out = []
        for view in (self.dash.view, self.view):
            if view.data is not None:
                label = self.dash.data.relative(view.data.path)
                out.append((label, view.data.diagnostics))
        return out

    def readout(self, index: int) -> list[str]:
        """The plotted columns at the frame shown (and at the same time in the second run)."""
        main = self.dash.view.data
        if main is None:
            return []
        other = self.view.data
        j = other.frame_index(main.times[index]) if other is not None else None
        lines = [f"t = {main.times[index]:.6g}"]
        for name in self.state.plot_columns:
            values = [_at(main.diagnostics, name, index)]
            if other is not None:
                values.append(_at(other.diagnostics, name, j))
            lines.append(f"{name} = " + " | ".join(values))
        return lines


def _at(table: dict, name: str, i: int) -> str:
    column = table.get(name)
    if column is None or i >= len(column):
        return "-"
    v = float(np.asarray(column)[i])
    return f"{v:.6g}"


class SweepPanel:
    """The sweep folder shown (``dash``: the :class:`.dashboard.Dashboard`)."""

    def __init__(self, dash):
        self.dash, self.state = dash, dash.state
        self.sweep: Sweep | None = None
        self.state.update({"sweep": None, "sweep_name": "", "sweep_x": None, "sweep_y": None,
                           "sweep_colour": None, "sweep_axes": [], "sweep_colours": [],
                           "sweep_png": "", "sweep_info": ""})
        self.state.change("sweep_x", "sweep_y", "sweep_colour")(dash.shield(self.on_axes))

    def open(self, path) -> None:
        """Show the sweep folder ``path`` as its phase diagram."""
        sweep = read_sweep(path)
        self.sweep = sweep
        params, numeric = sweep.parameters, sweep.numeric
        colour = next((c for c in ("writhe", "t_end") if c in numeric), None) \
            or (numeric[0] if numeric else None)
        s = self.state
        s.sweep_axes, s.sweep_colours = params + numeric, numeric
        x = params[0] if params else (numeric[0] if numeric else None)
        y = params[1] if len(params) > 1 else colour
        s.sweep_name = self.dash.data.relative(sweep.path)
        phase = sweep.path / PHASE
        s.sweep_png = self.dash.link(phase) if phase.is_file() else ""
        counts = {}
        for row in sweep.rows:
            counts[row.get("status")] = counts.get(row.get("status"), 0) + 1
        s.sweep_info = f"{len(sweep.rows)} points: " + ", ".join(
            f"{n} {status}" for status, n in counts.items())
        s.sweep_x, s.sweep_y, s.sweep_colour = x, y, colour
        self.draw()
        s.tab, s.source = "sweep", f"sweep {s.sweep_name}"
        self.dash.say(f"sweep {s.sweep_name}: {s.sweep_info}; click a point to open its run")

    def on_axes(self, **_):
        self.draw()

    def draw(self) -> None:
        s = self.state
        if self.sweep is None or not s.sweep_x or not s.sweep_y:
            s.sweep = None
            return
        s.sweep = phase_figure(self.sweep, s.sweep_x, s.sweep_y, s.sweep_colour)

    def open_point(self, point: int) -> None:
        """Open the run of sweep point ``point`` in the main view."""
        if self.sweep is None:
            return
        point = int(point)
        with self.state:
            try:
                folder = self.dash.data.resolve(f"{self.state.sweep_name}/{POINTS}/"
                                                f"{point:04d}", must_exist=True)
            except SceneError as err:
                return self.dash.say(f"{self.sweep.describe(point)}: {err}", "error")
            self.dash.open_run(folder, note=self.sweep.describe(point))
