"""A sweep folder (``filvtk sweep``) as the dashboard shows it: its phase diagram, each point
a marker the page can click to open that point's run.

The folder's layout (written by :mod:`filvtk.sweeps`)::

    DIR/sweep.csv        one row per point: point, <parameter keys>, status, exit_code,
                         message, wall_s, t_end, the final diagnostics, shape, ...
    DIR/sweep.toml       the resolved sweep (its [parameters] name the swept keys)
    DIR/phase.png        the sweep's own phase diagram
    DIR/points/NNNN/     one ordinary run folder per point

Only ``sweep.csv`` is needed; the parameters are its columns between ``point`` and ``status``.
:func:`phase_figure` computes the diagram for the page (SVG units): one marker per point at
(x parameter, y parameter), an axis numeric when all its values are numbers and categorical
otherwise, the marker's shape from the point's ``shape`` class, its colour from a numeric
column (viridis), unstable and failed points as crosses.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import SceneError

__all__ = ["Sweep", "is_sweep", "read_sweep", "phase_figure", "TABLE", "POINTS"]

TABLE, RESOLVED, PHASE, POINTS = "sweep.csv", "sweep.toml", "phase.png", "points"
#: sweep.csv's columns after the parameters that are not diagnostics
LEADING = ("status", "exit_code", "message", "wall_s", "t_end")
NOT_NUMERIC = ("status", "message", "shape", "worker")
#: the marker of each shape class (SVG path builders below)
MARKERS = {"circle": "circle", "figure8": "square", "clover": "triangle",
           "plectoneme": "diamond", "other": "plus"}
W, H, LEFT, RIGHT, TOP, BOTTOM, R = 560.0, 430.0, 86.0, 24.0, 16.0, 56.0, 9.0


def is_sweep(path: Path) -> bool:
    """Whether ``path`` is a sweep folder (it holds ``sweep.csv``)."""
    return (Path(path) / TABLE).is_file()


def _value(text: str) -> object:
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


@dataclass
class Sweep:
    """What a sweep folder holds: its ``rows`` (sweep.csv, numbers as floats), the swept
    ``parameters`` and the ``numeric`` columns (the diagnostics, t_end, wall_s, ...)."""

    path: Path
    parameters: list[str]
    rows: list[dict]
    numeric: list[str]

    @property
    def name(self) -> str:
        return self.path.name

    def point_folder(self, point: int) -> Path:
        return self.path / POINTS / f"{point:04d}"

    def row(self, point: int) -> dict | None:
        return next((r for r in self.rows if r.get("point") == point), None)

    def describe(self, point: int) -> str:
        """``point 0003: key = value, ...: status``."""
        row = self.row(point) or {}
        values = ", ".join(f"{k} = {_text(row.get(k))}" for k in self.parameters)
        return f"point {point:04d}: {values}: {row.get('status', '?')}"


def _text(v: object) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def read_sweep(path: Path) -> Sweep:
    """Read the sweep folder ``path``.

    Raises
    ------
    SceneError
        when ``sweep.csv`` is missing, unreadable or has no ``point`` and ``status`` columns.
    """
    table = Path(path) / TABLE
    try:
        with open(table, newline="", encoding="utf-8") as stream:
            reader = csv.reader(stream)
            header = next(reader, [])
            lines = [row for row in reader if row]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise SceneError(f"cannot read the sweep table ({err})", file=str(table)) from None
    if "point" not in header or "status" not in header:
        raise SceneError("not a sweep table: no 'point' and 'status' columns", file=str(table))
    parameters = header[header.index("point") + 1: header.index("status")]
    rows = []
    for line in lines:
        row = {name: _value(cell) for name, cell in zip(header, line, strict=False)}
        if isinstance(row.get("point"), float):
            row["point"] = int(row["point"])
            rows.append(row)
    numeric = [c for c in header if c not in ("point", *parameters, *NOT_NUMERIC)
               and any(isinstance(r.get(c), float) for r in rows)]
    return Sweep(Path(path), parameters, rows, numeric)


class _Axis:
    """Position of a value along one axis (SVG units) and its ticks."""

    def __init__(self, values: list, lo_px: float, hi_px: float):
        from .plot import ticks

        self.numeric = all(isinstance(v, float) and math.isfinite(v) for v in values if
                           v is not None) and any(v is not None for v in values)
        self.lo_px, self.hi_px = lo_px, hi_px
        if self.numeric:
            finite = [v for v in values if v is not None]
            lo, hi = min(finite), max(finite)
            pad = 0.08 * (hi - lo) if hi > lo else max(0.5, 0.1 * abs(hi))
            self.lo, self.hi = lo - pad, hi + pad
            self.ticks = [(self.at(v), t) for v, t in ticks(self.lo, self.hi, 5)]
        else:
            self.labels = list(dict.fromkeys(_text(v) for v in values))
            self.lo, self.hi = -0.5, len(self.labels) - 0.5
            self.ticks = [(self.at(v), v) for v in self.labels]

    def at(self, value: object) -> float | None:
        if value is None:
            return None
        if not self.numeric:
            value = self.labels.index(_text(value))
        frac = (value - self.lo) / (self.hi - self.lo)
        return self.lo_px + frac * (self.hi_px - self.lo_px)


def _marker(kind: str, x: float, y: float, r: float = R) -> str:
    """SVG path data of a marker centred at (x, y)."""
    if kind == "square":
        s = 0.85 * r
        return f"M{x - s:.1f},{y - s:.1f}h{2 * s:.1f}v{2 * s:.1f}h{-2 * s:.1f}z"
    if kind == "triangle":
        return f"M{x:.1f},{y - r:.1f}L{x + r:.1f},{y + 0.8 * r:.1f}L{x - r:.1f},{y + 0.8 * r:.1f}z"
    if kind == "diamond":
        return f"M{x:.1f},{y - r:.1f}L{x + r:.1f},{y:.1f}L{x:.1f},{y + r:.1f}L{x - r:.1f},{y:.1f}z"
    if kind in ("plus", "cross"):
        s = 0.8 * r
        if kind == "cross":
            return (f"M{x - s:.1f},{y - s:.1f}L{x + s:.1f},{y + s:.1f}"
                    f"M{x - s:.1f},{y + s:.1f}L{x + s:.1f},{y - s:.1f}")
        return f"M{x - r:.1f},{y:.1f}H{x + r:.1f}M{x:.1f},{y - r:.1f}V{y + r:.1f}"
    return f"M{x - r:.1f},{y:.1f}a{r:.1f},{r:.1f} 0 1,0 {2 * r:.1f},0a{r:.1f},{r:.1f} 0 1,0 " \
           f"{-2 * r:.1f},0"


def _colour(frac: float) -> str:
    from matplotlib import colormaps

    r, g, b, _ = colormaps["viridis"](min(1.0, max(0.0, frac)))
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def phase_figure(sweep: Sweep, x: str, y: str, colour: str | None) -> dict:
    """The diagram of ``sweep`` with column ``x`` across, ``y`` up and markers coloured by
    the numeric column ``colour`` (None: grey); a dict of plain values for the page."""
    rows = sweep.rows
    xa = _Axis([r.get(x) for r in rows], LEFT, W - RIGHT)
    ya = _Axis([r.get(y) for r in rows], H - BOTTOM, TOP)
    values = [r.get(colour) for r in rows if isinstance(r.get(colour), float)
              and math.isfinite(r.get(colour))] if colour else []
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    points = []
    for r in rows:
        px, py = xa.at(r.get(x)), ya.at(r.get(y))
        if px is None or py is None:
            continue
        finished = r.get("status") == "done"
        c = r.get(colour) if colour else None
        fill = _colour((c - lo) / (hi - lo) if hi > lo else 0.5) \
            if finished and isinstance(c, float) and math.isfinite(c) else "#9aa0a6"
        kind = MARKERS.get(r.get("shape"), "circle") if finished else "cross"
        cross = kind in ("plus", "cross")
        extra = f", {colour} = {_text(c)}" if colour and c is not None else ""
        points.append({"point": r["point"], "x": round(px, 1), "y": round(py, 1),
                       "d": _marker(kind, px, py),
                       "fill": "none" if cross else fill,
                       "stroke": ("#ff6b6b" if not finished else fill) if cross else "#101216",
                       "title": f"{sweep.describe(r['point'])}"
                                f"{', ' + str(r['shape']) if r.get('shape') else ''}{extra}"})
    return {"width": W, "height": H, "points": points,
            "x0": LEFT, "x1": W - RIGHT, "y0": TOP, "y1": H - BOTTOM,
            "xticks": [{"x": round(p, 1), "text": t} for p, t in xa.ticks],
            "yticks": [{"y": round(p, 1), "text": t} for p, t in ya.ticks],
            "xlabel": x, "ylabel": y,
            "colour": {"name": colour, "lo": f"{lo:.4g}", "hi": f"{hi:.4g}",
                       "stops": [_colour(k / 4) for k in range(5)]} if values else None,
            "shapes": sorted({str(r.get("shape")) for r in rows if r.get("shape")})}
