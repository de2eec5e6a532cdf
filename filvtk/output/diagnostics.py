"""``diagnostics.csv`` (one row per frame) and ``diagnostics.png`` (one panel per quantity).

The csv header is ``time`` followed by every diagnostic of the frames, a per-filament list
``length`` becoming ``length_0, length_1, ...``.  Values are written with ``repr`` (they read
back bit for bit).  The file is written atomically once (header and the rows kept on resume),
then each frame appends its row with one ``write`` and a flush; :func:`read_diagnostics_csv`
ignores a last line without its newline, so a reader never sees a half row.  A diagnostic that
appears only in later frames gets a new column, empty (NaN) before: the file is then rewritten
atomically once more.  At close the file is fsynced.

The plot is drawn with matplotlib's object API on the Agg canvas (no pyplot, nothing global,
nothing at import time), written atomically at close and at most every ``plot_interval``
seconds of wall time during the run; a constant ``dt`` (a fixed step) gets no panel.
:class:`DiagnosticsWriter` keeps one
:class:`DiagnosticsFigure` and only updates its lines from plot to plot: 0.15 s for the
clover's 13 panels (matplotlib's tick labels, then 18 ms of PNG encoding), where a new figure
(:func:`plot_diagnostics`, and the writer's first plot) takes 0.25 s, plus matplotlib's import
(0.3 s) the first time.  A closed writer leaves its figure to the process's next writer with
the same columns (a sweep's worker runs point after point), and only the lowest panel of a
column labels the time axis (the tick labels are most of a draw: a fifth less).
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import threading
import time as _time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_write_bytes, atomic_write_text, fsync_path, remove_temp_files

if TYPE_CHECKING:
    from ..frame import Frame

__all__ = ["DiagnosticsWriter", "DiagnosticsFigure", "read_diagnostics_csv", "flatten_diagnostics",
           "plot_diagnostics", "plotted"]

_TOL = 1e-9

#: zlib level of ``diagnostics.png`` (saved as RGB).  The clover's 13 panels: level 3 encodes
#: in 18 ms to 90 kB; PIL's default 6 in 24 ms to 83 kB (RGBA, as matplotlib saves it: 28 ms,
#: 92 kB); 1 and 2 save no time over 3; 4 and above cost 4 to 75 ms more.
PNG_LEVEL = 3


def flatten_diagnostics(frame: Frame) -> dict[str, float]:
    """``{"time": t, name: value, name_k: value_k ...}`` for the frame's diagnostics."""
    row = {"time": float(frame.time)}
    for name, value in frame.diagnostics.items():
        if np.ndim(value):
            row.update({f"{name}_{k}": float(v) for k, v in enumerate(np.ravel(value))})
        else:
            row[name] = float(value)
    return row


def read_diagnostics_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of a ``diagnostics.csv`` as float64 arrays, in header order.

    Empty cells read as NaN; an empty file (or only a header) gives empty arrays.  A last line
    without its newline (a row being appended right now) is ignored.

    Raises
    ------
    ValueError
        when the file is not such a csv (a header not starting with ``time``, a cell that is
        not a number, a row longer than the header, not UTF-8): the message says where.
    """
    with open(path, newline="", encoding="utf-8") as fh:
        text = fh.read()
    rows = list(csv.reader(text[:text.rfind("\n") + 1].splitlines()))
    if not rows:
        return {}
    header, body = rows[0], [(i, r) for i, r in enumerate(rows[1:], start=2) if r]
    if header[:1] != ["time"]:
        raise ValueError(f"not a filvtk diagnostics.csv (its header starts {header[:2]})")
    table = {name: np.empty(len(body)) for name in header}
    for k, (line, row) in enumerate(body):
        if len(row) > len(header):
            raise ValueError(f"line {line} has {len(row)} cells, the header {len(header)}")
        for j, name in enumerate(header):
            cell = row[j] if j < len(row) else ""
            try:
                table[name][k] = float(cell) if cell else math.nan
            except ValueError:
                raise ValueError(f"line {line}, column {name!r}: {cell[:40]!r} is not a "
                                 "number") from None
    return table


def _kept_rows(times: np.ndarray, resume_time: float, keep: int | None) -> range:
    """The rows a resumed csv keeps: the first ``keep`` (checked to end at ``resume_time``), or
    without ``keep`` those up to ``resume_time``."""
    if keep is None:
        return range(int(np.count_nonzero(times <= resume_time + _TOL)))
    if len(times) < keep:
        raise ValueError(f"it holds {len(times)} rows, the checkpoint needs {keep}")
    if keep and abs(times[keep - 1] - resume_time) > _TOL * max(1.0, abs(resume_time)):
        raise ValueError(f"its row {keep} is at t = {times[keep - 1]!r}, the checkpoint's at "
                         f"t = {resume_time!r}")
    return range(keep)


def _panels(columns: list[str]) -> dict[str, list[str]]:
    """Group ``length_0, length_1`` into one panel ``length``; every other column its own."""
    panels: dict[str, list[str]] = {}
    for col in columns:
        if col == "time":
            continue
        match = re.fullmatch(r"(.+)_(\d+)", col)
        panels.setdefault(match.group(1) if match else col, []).append(col)
    return panels


def plotted(table: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The columns of ``table`` that get a panel: all but a constant ``dt`` (a fixed-step run's
    time step is a flat line; an adaptive run's is shown)."""
    dt = table.get("dt")
    if dt is not None and len(dt) and np.all(dt == dt[0]):
        return {name: values for name, values in table.items() if name != "dt"}
    return table


def plot_diagnostics(table: dict[str, np.ndarray], dpi: int = 90) -> bytes | None:
    """A PNG with one small panel per quantity against time (:func:`plotted`); None when there
    is none.

    A new :class:`DiagnosticsFigure` each call: to plot a growing table again and again, keep
    one and :meth:`~DiagnosticsFigure.update` it (as :class:`DiagnosticsWriter` does).
    """
    table = plotted(table)
    if "time" not in table or not _panels(list(table)):
        return None
    return DiagnosticsFigure(table, dpi).png()


class DiagnosticsFigure:
    """The diagnostics plot of a table, one matplotlib figure to keep and update.

    One panel per quantity against time (``length_0, length_1`` share one, with a legend).
    :meth:`update` shows a new table with the same columns (the same table, grown): it replaces
    the lines' data and rescales the axes to them, giving the limits a new figure of that table
    has; the axes, ticks and texts are reused, so that :meth:`png` then costs 0.15 s instead of
    0.25 s for the clover's 13 panels.

    Parameters
    ----------
    table : the columns (csv header order) and their values: ``"time"`` and at least one
        quantity
    dpi : the PNG's resolution (a panel is 3.3 x 2.3 inches)

    Raises
    ------
    ValueError
        When ``table`` holds no ``"time"`` or nothing else.
    """

    def __init__(self, table: dict[str, np.ndarray], dpi: int = 90):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.columns = list(table)
        panels = _panels(self.columns)
        if "time" not in table or not panels:
            raise ValueError(f"nothing to plot against time in the columns {self.columns}")
        ncols = min(3, len(panels))
        nrows = -(-len(panels) // ncols)
        width, height = 3.3 * ncols, 2.3 * nrows
        self.figure = Figure(figsize=(width, height), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.figure.subplots_adjust(left=0.6 / width, right=1 - 0.15 / width,
                                    bottom=0.45 / height, top=1 - 0.3 / height,
                                    wspace=0.35, hspace=0.55)
        self.lines = {}                                   # column -> its Line2D
        self._legend_axes = []
        for k, (name, cols) in enumerate(panels.items()):
            ax = self.figure.add_subplot(nrows, ncols, k + 1)
            for col in cols:
                label = f"filament {col.rsplit('_', 1)[1]}" if col != name else None
                (self.lines[col],) = ax.plot(table["time"], table[col], label=label)
            _style_panel(ax, name, lowest=k + ncols >= len(panels))
            if len(cols) > 1:
                self._legend_axes.append(ax)
        self._dots: bool | None = None
        self._style_lines(len(table["time"]))

    def _style_lines(self, n_rows: int) -> None:
        """Dots on the lines while the points are few; the legends (which copy that style)."""
        dots = n_rows < 30
        if dots != self._dots:
            self._dots = dots
            for line in self.lines.values():
                line.set_marker("." if dots else "None")
            for ax in self._legend_axes:
                ax.legend(fontsize="x-small")

    def update(self, table: dict[str, np.ndarray]) -> None:
        """Show ``table`` instead, whose columns are :attr:`columns` (in order)."""
        if list(table) != self.columns:
            raise ValueError(f"the table's columns {list(table)} are not the figure's "
                             f"{self.columns}")
        for col, line in self.lines.items():
            line.set_data(table["time"], table[col])
        self._style_lines(len(table["time"]))
        for ax in self.figure.axes:
            ax.relim()                                    # what ax.plot does for a new line
            ax.autoscale_view()

    def png(self) -> bytes:
        """Draw the figure; its PNG (RGB, zlib level :data:`PNG_LEVEL`)."""
        from PIL import Image

        self.canvas.draw()
        image = Image.fromarray(np.asarray(self.canvas.buffer_rgba())).convert("RGB")
        buffer = io.BytesIO()                             # opaque: the alpha is all 255
        image.save(buffer, format="png", compress_level=PNG_LEVEL)
        return buffer.getvalue()


def _style_panel(ax, name: str, lowest: bool) -> None:
    """Title, offset text, x label (on the lowest panel of a column), ticks and grid."""
    ax.set_title(name.replace("_", " "), loc="left", y=1.0)   # fixed: no layout pass
    offset = ax.yaxis.get_offset_text()                   # "1e-8 + 1" goes top right instead
    offset.set_x(1.0)
    offset.set_horizontalalignment("right")
    if lowest:
        ax.set_xlabel("time")
    else:                                                 # one time axis per column: the
        ax.tick_params(axis="x", labelbottom=False)       # texts are the cost of a draw
    ax.locator_params(nbins=4)                            # tick artists are the cost: few
    ax.ticklabel_format(axis="y", scilimits=(-3, 4))      # "2" and "1e-4", not "0.0002"
    ax.grid(alpha=0.3)


#: the figure of the last closed writer, for the next writer of this process whose columns are
#: the same (a sweep's worker runs point after point: a new figure costs 0.2 s); one at most
_spare: list[DiagnosticsFigure] = []
_spare_lock = threading.Lock()


def _spare_figure(columns: list[str]) -> DiagnosticsFigure | None:
    """The spare figure, taken (no two writers share one), if its columns are ``columns``."""
    with _spare_lock:
        if _spare and _spare[0].columns == columns:
            return _spare.pop()
    return None


def _keep_spare(figure: DiagnosticsFigure | None) -> None:
    if figure is not None:
        with _spare_lock:
            _spare[:] = [figure]


class DiagnosticsWriter:
    """Append to ``diagnostics.csv`` after every frame, write ``diagnostics.png`` now and then.

    Parameters
    ----------
    out_dir : the output folder
    resume_time : keep the first rows of an existing csv, up to the one at ``resume_time``,
        drop the rest, and continue after them; None starts a new (header-only) csv
    keep : how many rows to keep when resuming (the checkpoint's number of frames); None:
        those with time <= resume_time (+1e-9)
    plot_interval : least wall time, in seconds, between two plots during the run, counted from
        the writer's start to the first plot (default 30: a short run is plotted once, at
        close; on the clover a plot costs 0.15 s, the first 0.25 s plus matplotlib's import 0.3 s)

    Raises
    ------
    ValueError
        when resuming from a csv that is damaged (:func:`read_diagnostics_csv`) or does not
        hold the rows to keep; OSError (naming the file) from the writes.

    Notes
    -----
    ``plot_interval`` is a plain attribute, which may be changed at any time: the background
    writer's process makes it infinite and plots by :meth:`plot_if_new` when it waits for the
    run (:mod:`.background`).  One :class:`DiagnosticsFigure` is kept from plot to
    plot (a new one when a diagnostic appears later and adds a column); :meth:`close` drops it.
    """

    def __init__(self, out_dir: str | os.PathLike, resume_time: float | None = None,
                 plot_interval: float = 30.0, keep: int | None = None):
        self.csv_path = Path(out_dir) / "diagnostics.csv"
        self.png_path = Path(out_dir) / "diagnostics.png"
        self.plot_interval = plot_interval
        self.columns: list[str] = ["time"]
        self.rows: list[dict[str, float]] = []
        self._csv = None
        self._figure: DiagnosticsFigure | None = None
        for name in (self.csv_path.name, self.png_path.name):
            remove_temp_files(out_dir, name)            # left by a killed run
        if resume_time is not None and self.csv_path.exists():
            table = read_diagnostics_csv(self.csv_path)
            if not table and keep:
                raise ValueError(f"it is empty; the checkpoint needs its first {keep} rows")
            if table:
                self.columns = list(table)
                self.rows = [{c: float(table[c][i]) for c in table}
                             for i in _kept_rows(table["time"], resume_time, keep)]
        elif resume_time is not None and keep:
            raise ValueError("it is missing; the checkpoint needs its first "
                             f"{keep} rows")
        elif resume_time is None:
            self.png_path.unlink(missing_ok=True)       # a fresh run: no stale plot
        self._rewrite()
        self._start = _time.monotonic()
        self._last_plot: float | None = None            # monotonic time of the last plot
        self._plotted = 0                               # the rows it showed

    def _format(self, row: dict[str, float]) -> str:
        return ",".join(repr(row[c]) if c in row else "" for c in self.columns) + "\n"

    def _rewrite(self) -> None:
        """Replace the csv (header and every row) atomically and reopen it for appending."""
        if self._csv is not None:
            self._csv.close()
        atomic_write_text(self.csv_path, ",".join(self.columns) + "\n"
                          + "".join(self._format(row) for row in self.rows), fsync=False)
        self._csv = open(self.csv_path, "a", encoding="utf-8", newline="")

    def write(self, frame: Frame) -> None:
        """Append the frame's row to the csv, and replot if the interval has passed."""
        row = flatten_diagnostics(frame)
        new = [c for c in row if c not in self.columns]
        try:
            if new:
                self.rows.append(row)
                self.columns += new
                self._rewrite()
            else:
                self._csv.write(self._format(row))
                self._csv.flush()
                self.rows.append(row)
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(self.csv_path)) from err
        if self._plot_due():
            self.plot()

    def _plot_due(self) -> bool:
        """Whether :meth:`write` plots now (``plot_interval``)."""
        since = self._start if self._last_plot is None else self._last_plot
        return _time.monotonic() - since >= self.plot_interval

    def plot_if_new(self, interval: float) -> bool:
        """Plot now when rows came since the last plot and ``interval`` seconds have passed
        since it (or there was none); whether it did.  The background writer's process calls
        it when it has nothing to write, with ``plot_interval`` infinite (:mod:`.background`)."""
        if len(self.rows) <= self._plotted or (
                self._last_plot is not None and _time.monotonic() - self._last_plot < interval):
            return False
        self.plot()
        return True

    def table(self) -> dict[str, np.ndarray]:
        """The rows so far as columns (NaN where a row lacks a column)."""
        return {c: np.array([row.get(c, math.nan) for row in self.rows]) for c in self.columns}

    def plot(self) -> None:
        """Write ``diagnostics.png`` now (atomically), if there is anything to plot."""
        self._last_plot, self._plotted = _time.monotonic(), len(self.rows)
        table = plotted(self.table())
        if not self.rows or not _panels(list(table)):
            return
        if self._figure is None or self._figure.columns != list(table):
            self._figure = _spare_figure(list(table))         # the first plot, or new columns
        if self._figure is None:
            self._figure = DiagnosticsFigure(table)
        else:
            self._figure.update(table)
        atomic_write_bytes(self.png_path, self._figure.png(), fsync=False)

    def close(self) -> None:
        """Close (and fsync) the csv and write the final plot (idempotent)."""
        if self._csv is not None:
            csv_file, self._csv = self._csv, None
            try:
                csv_file.close()
                fsync_path(self.csv_path)
            except OSError as err:
                raise OSError(err.errno, err.strerror, str(self.csv_path)) from err
            try:
                self.plot()
            finally:
                _keep_spare(self._figure)               # for the process's next run
                self._figure = None
