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
seconds of wall time during the run.  It costs about 25 ms per panel (matplotlib's tick
artists; a constrained layout doubled it), plus matplotlib's import (0.3 s) the first time.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import time as _time
from pathlib import Path

import numpy as np

from ..frame import Frame
from .atomic import atomic_write_bytes, atomic_write_text, fsync_path, remove_temp_files

__all__ = ["DiagnosticsWriter", "read_diagnostics_csv", "flatten_diagnostics", "plot_diagnostics"]

_TOL = 1e-9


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
    """
    with open(path, newline="") as fh:
        text = fh.read()
    rows = list(csv.reader(text[:text.rfind("\n") + 1].splitlines()))
    if not rows:
        return {}
    header, body = rows[0], [r for r in rows[1:] if r]
    return {name: np.array([float(r[j]) if j < len(r) and r[j] else math.nan for r in body])
            for j, name in enumerate(header)}


def _panels(columns: list[str]) -> dict[str, list[str]]:
    """Group ``length_0, length_1`` into one panel ``length``; every other column its own."""
    panels: dict[str, list[str]] = {}
    for col in columns:
        if col == "time":
            continue
        match = re.fullmatch(r"(.+)_(\d+)", col)
        panels.setdefault(match.group(1) if match else col, []).append(col)
    return panels


def plot_diagnostics(table: dict[str, np.ndarray], dpi: int = 90) -> bytes | None:
    """A PNG with one small panel per quantity against time; None when there is none."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = _panels(list(table))
    if not panels or "time" not in table:
        return None
    ncols = min(3, len(panels))
    nrows = -(-len(panels) // ncols)
    width, height = 3.3 * ncols, 2.3 * nrows
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.6 / width, right=1 - 0.15 / width, bottom=0.45 / height,
                        top=1 - 0.3 / height, wspace=0.35, hspace=0.55)
    time = table["time"]
    for k, (name, cols) in enumerate(panels.items()):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        for col in cols:
            label = f"filament {col.rsplit('_', 1)[1]}" if col != name else None
            ax.plot(time, table[col], marker="." if len(time) < 30 else None, label=label)
        ax.set_title(name.replace("_", " "), loc="left", y=1.0)   # fixed: no layout pass
        offset = ax.yaxis.get_offset_text()              # "1e-8 + 1" goes top right instead
        offset.set_x(1.0)
        offset.set_horizontalalignment("right")
        if k + ncols >= len(panels):                     # the lowest panel of its column
            ax.set_xlabel("time")
        ax.locator_params(nbins=4)                       # tick artists are the cost: few
        ax.grid(alpha=0.3)
        if len(cols) > 1:
            ax.legend(fontsize="x-small")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


class DiagnosticsWriter:
    """Append to ``diagnostics.csv`` after every frame, write ``diagnostics.png`` now and then.

    Parameters
    ----------
    out_dir : the output folder
    resume_time : keep the rows of an existing csv with time <= resume_time (+1e-9), drop the
        rest, and continue after them; None starts a new (header-only) csv
    plot_interval : least wall time, in seconds, between two plots during the run (default 30:
        a short run is plotted once, at close; each plot costs ~0.2 s, the first +0.3 s import)
    """

    def __init__(self, out_dir: str | os.PathLike, resume_time: float | None = None,
                 plot_interval: float = 30.0):
        self.csv_path = Path(out_dir) / "diagnostics.csv"
        self.png_path = Path(out_dir) / "diagnostics.png"
        self.plot_interval = plot_interval
        self.columns: list[str] = ["time"]
        self.rows: list[dict[str, float]] = []
        self._csv = None
        for name in (self.csv_path.name, self.png_path.name):
            remove_temp_files(out_dir, name)            # left by a killed run
        if resume_time is not None and self.csv_path.exists():
            table = read_diagnostics_csv(self.csv_path)
            if table:
                keep = table["time"] <= resume_time + _TOL
                self.columns = list(table)
                self.rows = [{c: float(table[c][i]) for c in table} for i in np.flatnonzero(keep)]
        elif resume_time is None:
            self.png_path.unlink(missing_ok=True)       # a fresh run: no stale plot
        self._rewrite()
        self._last_plot = _time.monotonic()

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
        self.rows.append(row)
        new = [c for c in row if c not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
        else:
            self._csv.write(self._format(row))
            self._csv.flush()
        if _time.monotonic() - self._last_plot >= self.plot_interval:
            self.plot()

    def table(self) -> dict[str, np.ndarray]:
        """The rows so far as columns (NaN where a row lacks a column)."""
        return {c: np.array([row.get(c, math.nan) for row in self.rows]) for c in self.columns}

    def plot(self) -> None:
        """Write ``diagnostics.png`` now (atomically), if there is anything to plot."""
        self._last_plot = _time.monotonic()
        if self.rows:
            png = plot_diagnostics(self.table())
            if png is not None:
                atomic_write_bytes(self.png_path, png, fsync=False)

    def close(self) -> None:
        """Close (and fsync) the csv and write the final plot (idempotent)."""
        if self._csv is not None:
            self._csv.close()
            self._csv = None
            fsync_path(self.csv_path)
            self.plot()
