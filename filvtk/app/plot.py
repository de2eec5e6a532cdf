"""The dashboard's diagnostics plot: stacked panels of ``diagnostics.csv`` columns against time,
one line per run (a comparison overlays two), drawn by the page as SVG.

:func:`figure` computes everything the page draws, in the SVG's own units (a ``viewBox`` of
``width`` x ``height``): each panel's lines as polyline point lists, its tick labels and the
time axis.  The page draws a marker at the time shown and turns a click into a time
(:meth:`Figure.time_at`), which the dashboard seeks to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Figure", "figure", "pick_columns", "plottable_columns", "ticks", "RUN_COLOURS"]

#: the columns plotted first, in this order, when present
PREFERRED = ("energy", "length", "length_0", "total_twist", "writhe", "link", "min_separation",
             "max_curvature", "min_curvature")
DEFAULT_PANELS = 4
MAX_PANELS = 6
MAX_POINTS = 1500                 # per line; longer series are thinned
#: line colour of the first run and of the run it is compared with
RUN_COLOURS = ("#7fc8f8", "#ffb86b")
LEFT, RIGHT, TOP, GAP, BOTTOM = 62.0, 16.0, 8.0, 10.0, 32.0


def _finite(values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v[np.isfinite(v)]


def plottable_columns(*tables: dict[str, np.ndarray]) -> list[str]:
    """Every column of the tables but ``time``, the preferred ones first."""
    names: list[str] = []
    for table in tables:
        names += [n for n in table if n != "time" and n not in names]
    return [n for n in PREFERRED if n in names] + [n for n in names if n not in PREFERRED]


def pick_columns(diagnostics: dict[str, np.ndarray], n: int = DEFAULT_PANELS) -> list[str]:
    """Up to ``n`` columns worth plotting: the preferred ones, then the others, skipping
    columns that are constant or not finite."""
    def varies(name: str) -> bool:
        v = _finite(diagnostics[name])
        return v.size > 1 and float(np.ptp(v)) > 1e-6 * max(1.0, float(np.abs(v).max()))

    return [c for c in plottable_columns(diagnostics) if varies(c)][:n]


def ticks(lo: float, hi: float, n: int = 4) -> list[tuple[float, str]]:
    """About ``n`` round values in [lo, hi] with labels that tell them apart."""
    span = hi - lo
    if not span > 0:
        return [(lo, f"{lo:.6g}")]
    raw = span / n
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw * (1 - 1e-9))
    first = math.ceil(lo / step - 1e-9) * step
    values = [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]
    digits = max(0, -math.floor(math.log10(step) + 1e-12))
    big = max(abs(lo), abs(hi))

    def label(v: float) -> str:
        if digits > 6 or big >= 1e6:
            return f"{v:.3e}"
        return f"{v:.{digits}f}"

    return [(v, label(v)) for v in values]


@dataclass
class Figure:
    """A computed plot: ``data`` (what the page draws, a dict of plain values) and its time
    axis: times ``t0`` .. ``t1`` at x = ``x0`` .. ``x1`` (SVG units)."""

    data: dict
    t0: float
    t1: float
    x0: float
    x1: float

    def x_of(self, time: float) -> float:
        return self.x0 + (time - self.t0) / (self.t1 - self.t0) * (self.x1 - self.x0)

    def time_at(self, x: float) -> float:
        """The simulated time under x (SVG units), clamped to the axis."""
        frac = min(1.0, max(0.0, (x - self.x0) / (self.x1 - self.x0)))
        return self.t0 + frac * (self.t1 - self.t0)


def _polylines(t, v, fig: Figure, lo: float, hi: float, top: float, bottom: float):
    """Point lists of the finite stretches of (t, v), thinned to MAX_POINTS."""
    stride = max(1, math.ceil(len(t) / MAX_POINTS))
    t, v = np.asarray(t, dtype=float)[::stride], np.asarray(v, dtype=float)[::stride]
    scale = (bottom - top) / (hi - lo)
    ok = np.isfinite(v) & np.isfinite(t)
    lines, current = [], []
    for ti, vi, good in zip(t, v, ok, strict=True):
        if good:
            current.append(f"{fig.x_of(ti):.1f},{bottom - (vi - lo) * scale:.1f}")
        elif current:
            lines.append(" ".join(current))
            current = []
    if current:
        lines.append(" ".join(current if len(current) > 1 else current * 2))
    return lines


def figure(runs: list[tuple[str, dict[str, np.ndarray]]], columns: list[str],
           width: float = 380.0, panel: float = 92.0) -> Figure | None:
    """The plot of ``columns`` for ``runs`` (label, diagnostics), the first run's lines in
    ``RUN_COLOURS[0]``; None when no run has two frames or no column is given."""
    runs = [(label, d) for label, d in runs if len(d.get("time", ())) > 1]
    columns = [c for c in columns if any(c in d for _, d in runs)][:MAX_PANELS]
    if not runs or not columns:
        return None
    t0 = min(float(np.nanmin(d["time"])) for _, d in runs)
    t1 = max(float(np.nanmax(d["time"])) for _, d in runs)
    if not t1 > t0:
        return None
    height = TOP + len(columns) * (panel + GAP) - GAP + BOTTOM
    fig = Figure({}, t0, t1, LEFT, width - RIGHT)
    panels = []
    for k, name in enumerate(columns):
        top = TOP + k * (panel + GAP)
        bottom = top + panel
        values = np.concatenate([_finite(d[name]) for _, d in runs if name in d] or [[]])
        lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-12)
        lo, hi = lo - pad, hi + pad
        lines = [{"points": pts, "colour": RUN_COLOURS[i % len(RUN_COLOURS)]}
                 for i, (_, d) in enumerate(runs) if name in d
                 for pts in _polylines(d["time"], d[name], fig, lo, hi, top, bottom)]
        yticks = [{"y": round(bottom - (v - lo) / (hi - lo) * panel, 1), "text": text}
                  for v, text in ticks(lo, hi, 3)]
        panels.append({"name": name, "top": top, "bottom": bottom, "mid": (top + bottom) / 2,
                       "lines": lines, "yticks": yticks})
    xticks = [{"x": round(fig.x_of(v), 1), "text": text} for v, text in ticks(t0, t1, 6)]
    fig.data = {"width": width, "height": height, "x0": fig.x0, "x1": fig.x1, "t0": t0,
                "t1": t1, "panels": panels, "xticks": xticks,
                "axis_y": height - BOTTOM, "label_y": height - 4,
                "legend": [{"label": label, "colour": RUN_COLOURS[i % len(RUN_COLOURS)]}
                           for i, (label, _) in enumerate(runs)] if len(runs) > 1 else []}
    return fig
