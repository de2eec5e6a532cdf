"""``diagnostics.png`` (filvtk/output/diagnostics.py): the kept figure shows what a new one shows.

The table has what the runs give: a per-filament quantity (two lines and a legend), a constant
one (a singular range, widened by matplotlib), one that starts later (NaN before), and grows
past the 30 rows at which the lines lose their dots.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from PIL import Image

from filvtk.frame import Frame
from filvtk.output import diagnostics
from filvtk.output.diagnostics import DiagnosticsFigure, DiagnosticsWriter, plot_diagnostics

DPI = 90
ROWS = 45


def table(n: int = ROWS, late: bool = True) -> dict[str, np.ndarray]:
    """The first ``n`` rows of a run's diagnostics."""
    t = 0.1 * np.arange(ROWS)
    columns = {"time": t, "length_0": 6.28 - 0.01 * t, "length_1": 3.0 + 0.3 * np.sin(t),
               "energy": np.exp(-t), "link": np.full(ROWS, 5.0)}
    if late:
        columns["min_separation"] = np.where(t < 1.0, np.nan, 1e-4 * (1 + t))
    return {name: values[:n] for name, values in columns.items()}


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def limits(figure: DiagnosticsFigure) -> list[tuple]:
    return [(ax.get_xlim(), ax.get_ylim()) for ax in figure.figure.axes]


def frame(t: float, **extra: float) -> Frame:
    fil = {"X": np.zeros((4, 3))}
    return Frame(t, round(t * 1000), [fil], (True,), {"length": [6.0 + t], "energy": 1.0 - t,
                                                      **extra})


def shown(figure: DiagnosticsFigure, rows: dict[str, np.ndarray]) -> bytes:
    figure.update(rows)
    return figure.png()


def test_an_updated_figure_has_the_limits_and_pixels_of_a_new_one():
    kept = DiagnosticsFigure(table(1), DPI)                # a single point (singular limits)
    kept.png()
    for n in (2, 12, 29, 30, 44):                          # few points, dotted, then more
        shown(kept, table(n))
    for n in (ROWS, 25):                                   # ... and back to fewer: dots again
        png = shown(kept, table(n))
        new = DiagnosticsFigure(table(n), DPI)             # ax.plot's own autoscale
        fresh = new.png()
        assert limits(kept) == limits(new)
        assert np.array_equal(pixels(png), pixels(fresh))
        assert fresh == plot_diagnostics(table(n), DPI)


def test_the_limits_follow_the_data():
    kept = DiagnosticsFigure(table(10), DPI)
    kept.png()
    before = limits(kept)
    shown(kept, table())
    assert all(a != b for a, b in zip(limits(kept), before, strict=True))  # longer in time
    for ax, ((x0, x1), (y0, y1)) in zip(kept.figure.axes, limits(kept), strict=True):
        for line in ax.get_lines():
            x, y = line.get_xdata(), line.get_ydata()
            finite = np.isfinite(y)                        # a NaN is no point
            assert x0 < x[finite].min() <= x[finite].max() < x1
            assert y0 < y[finite].min() <= y[finite].max() < y1


@pytest.mark.parametrize("n_panels", [1, 3, 4, 7])
def test_the_png_is_valid_with_one_panel_per_quantity(n_panels):
    columns = {"time": np.arange(5.0)} | {f"q{k}": np.arange(5.0) * k for k in range(n_panels)}
    png = plot_diagnostics(columns, DPI)
    image = Image.open(io.BytesIO(png))
    image.verify()                                # a well-formed PNG (its checksums)
    image = Image.open(io.BytesIO(png))
    ncols = min(3, n_panels)
    nrows = -(-n_panels // ncols)
    assert image.format == "PNG" and image.mode == "RGB"
    assert image.size == (round(3.3 * ncols * DPI), round(2.3 * nrows * DPI))
    assert len(DiagnosticsFigure(columns, DPI).figure.axes) == n_panels


def test_per_filament_columns_share_a_panel_with_a_legend():
    figure = DiagnosticsFigure(table(), DPI)
    titles = [ax.get_title(loc="left") for ax in figure.figure.axes]
    assert titles == ["length", "energy", "link", "min separation"]
    length = figure.figure.axes[0]
    assert len(length.get_lines()) == 2 and length.get_legend() is not None
    assert [t.get_text() for t in length.get_legend().get_texts()] == ["filament 0",
                                                                      "filament 1"]
    assert all(ax.get_legend() is None for ax in figure.figure.axes[1:])
    assert [bool(ax.get_xlabel()) for ax in figure.figure.axes] == [False, True, True, True]


def test_nothing_to_plot():
    assert plot_diagnostics({"time": np.arange(3.0)}) is None
    assert plot_diagnostics({"energy": np.arange(3.0)}) is None
    with pytest.raises(ValueError):
        DiagnosticsFigure({"time": np.arange(3.0)})
    figure = DiagnosticsFigure(table())
    with pytest.raises(ValueError, match="columns"):
        figure.update(table(late=False))


def test_the_writer_keeps_its_figure_until_a_new_column(tmp_path):
    diag = DiagnosticsWriter(tmp_path, plot_interval=0.0)         # a plot per frame
    diag.write(frame(0.0))
    first = diag._figure
    assert first is not None and first.columns == ["time", "length_0", "energy"]
    diag.write(frame(0.1))
    assert diag._figure is first                                   # updated, not rebuilt
    assert Image.open(diag.png_path).size == (round(3.3 * 2 * DPI), round(2.3 * DPI))
    diag.write(frame(0.2, link=5.0))                               # a new column: new panels
    assert diag._figure is not first and diag._figure.columns[-1] == "link"
    assert len(diag._figure.figure.axes) == 3
    assert Image.open(diag.png_path).size == (round(3.3 * 3 * DPI), round(2.3 * DPI))
    kept = diag._figure
    diag.write(frame(0.3, link=5.0))
    assert diag._figure is kept
    diag.close()
    assert diag._figure is None                                    # dropped at close
    new = DiagnosticsFigure(diag.table()).png()
    assert np.array_equal(pixels(diag.png_path.read_bytes()), pixels(new))


def test_plot_if_new_plots_new_rows_at_most_once_an_interval(tmp_path):
    diag = DiagnosticsWriter(tmp_path, plot_interval=math.inf)
    assert not diag.plot_if_new(0.0) and not diag.png_path.exists()   # no row yet
    diag.write(frame(0.0))
    assert not diag.png_path.exists()                              # not from write()
    assert diag.plot_if_new(3600)                                  # the first: at once
    inode = diag.png_path.stat().st_ino
    assert not diag.plot_if_new(0.0)                               # nothing new since
    diag.write(frame(0.1))
    assert not diag.plot_if_new(3600)                              # not again before 3600 s
    assert diag.png_path.stat().st_ino == inode
    assert diag.plot_if_new(0.0)                                   # the new row, now
    assert diag.png_path.stat().st_ino != inode
    diag.close()
    (tmp_path / "quiet").mkdir()
    quiet = DiagnosticsWriter(tmp_path / "quiet", plot_interval=3600)
    quiet.write(frame(0.0))
    assert not quiet.png_path.exists()                             # the default: at close
    quiet.close()
    assert quiet.png_path.exists()


def test_the_next_writer_of_the_process_reuses_the_figure_and_shows_its_own_data(tmp_path):
    def run(folder, times, **extra):
        folder.mkdir()
        diag = DiagnosticsWriter(folder)                          # plots once, at close
        for t in times:
            diag.write(frame(t, **extra))
        diag.close()
        return diag, diagnostics._spare[0]

    _, figure = run(tmp_path / "a", np.arange(40) * 0.1)          # a long run: no dots
    second, reused = run(tmp_path / "b", [0.0, 0.05, 0.2])         # a short one: dots
    assert reused is figure
    new = DiagnosticsFigure(second.table()).png()
    assert np.array_equal(pixels(second.png_path.read_bytes()), pixels(new))
    third, other = run(tmp_path / "c", [0.0, 0.1], link=5.0)       # other columns: a new one
    assert other is not figure
    assert np.array_equal(pixels(third.png_path.read_bytes()),
                          pixels(DiagnosticsFigure(third.table()).png()))


def test_a_fixed_time_step_gets_no_panel_and_an_adaptive_one_does(tmp_path):
    writer = DiagnosticsWriter(tmp_path)
    for k in range(5):                                     # a fixed step: dt stays in the csv
        writer.write(frame(0.1 * k, dt=0.01))
    writer.plot()
    assert writer.columns[-1] == "dt" and len(writer._figure.figure.axes) == 2
    writer.write(frame(0.5, dt=0.02))                      # the step changes: a dt panel
    writer.plot()
    titles = [ax.get_title(loc="left") for ax in writer._figure.figure.axes]
    assert titles == ["length", "energy", "dt"]
    writer.close()
