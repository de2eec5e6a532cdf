"""``DIR/phase.png``: the phase diagram of a sweep over two parameters.

One marker per point at (first parameter, second parameter), an axis being numeric when every
value of its parameter is a number and categorical (one tick per value) when they are strings
or booleans (e.g. ``filament.0.twist.profile``); parameters with other values (vectors,
tables) are not drawn.  The marker is the point's shape class as the marker
(rods), or a circle for any finished point of another model; the final writhe as the colour
(or, for a model without writhe, ``t_end``); unstable and failed points as crosses.  When the
axes are a rod's total twist and one of its stiffnesses (``physics.twisting`` C or
``physics.bending`` A), Michell's threshold ``Tw_c = sqrt(3) A / C`` is drawn: a uniformly
twisted ring is stable on its low-twist side and writhes on the other.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np

from .spec import SweepPlan

__all__ = ["PHASE", "MARKERS", "plottable", "michell_axes", "phase_plot"]

#: the file, in the sweep folder
PHASE = "phase.png"

#: marker of each shape class (and of a point without one)
MARKERS = {"circle": "o", "figure8": "s", "clover": "^", "plectoneme": "D", "other": "P",
           None: "o"}

_TWIST = re.compile(r"filament(\.\d+)?\.twist\.total$")
_STIFF = ("physics.twisting", "physics.bending")


def _number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numeric(values: list) -> bool:
    return all(_number(v) for v in values)


def _categorical(values: list) -> bool:
    return all(isinstance(v, (str, bool)) for v in values)


def plottable(plan: SweepPlan) -> bool:
    """Two parameters, each with numbers only or with strings (booleans) only."""
    return len(plan.parameters) == 2 and all(_numeric(vs) or _categorical(vs)
                                             for vs in plan.parameters.values())


def _axis(values: list):
    """Position of a value on its axis, and the (ticks, labels) of a categorical one."""
    if _numeric(values):
        return float, None
    labels = list(dict.fromkeys(values))                 # in order of appearance
    return labels.index, (list(range(len(labels))), [str(v) for v in labels])


def michell_axes(plan: SweepPlan) -> tuple[int, str] | None:
    """(axis of the twist, the stiffness key on the other axis), or None."""
    keys = list(plan.parameters)
    for twist_axis in (0, 1):
        if _TWIST.match(keys[twist_axis]) and keys[1 - twist_axis] in _STIFF:
            return twist_axis, keys[1 - twist_axis]
    return None


def _michell(ax, plan: SweepPlan, physics: dict, axes: tuple[int, str]):
    """Draw Michell's threshold over the swept range; return its line (None: not in range)."""
    twist_axis, stiff = axes
    keys = list(plan.parameters)
    s = np.linspace(min(plan.parameters[stiff]), max(plan.parameters[stiff]), 200)
    if stiff == "physics.twisting":
        tw = math.sqrt(3) * physics["bending"] / s
        label = rf"Michell: $Tw_c = \sqrt{{3}}\,A/C$ (A = {physics['bending']:g})"
    else:
        tw = math.sqrt(3) * s / physics["twisting"]
        label = rf"Michell: $Tw_c = \sqrt{{3}}\,A/C$ (C = {physics['twisting']:g})"
    lo, hi = min(plan.parameters[keys[twist_axis]]), max(plan.parameters[keys[twist_axis]])
    pad = 0.05 * (hi - lo or 1.0)
    inside = (tw >= lo - pad) & (tw <= hi + pad)
    if not inside.any():                  # the threshold is outside the swept twists
        return None
    xy = (tw, s) if twist_axis == 0 else (s, tw)
    return ax.plot(xy[0][inside], xy[1][inside], "k--", lw=1.2, label=label)[0]


def phase_plot(path: Path, plan: SweepPlan, rows: list[dict], physics: dict | None = None,
               dpi: int = 110) -> Path:
    """Draw the phase diagram of ``rows`` (flat rows of :func:`.table.flat_row`) to ``path``.

    ``physics``: the base scene's resolved ``physics`` table (for Michell's threshold).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    xkey, ykey = plan.parameters
    xpos, xticks = _axis(plan.parameters[xkey])
    ypos, yticks = _axis(plan.parameters[ykey])
    fig = Figure(figsize=(7.2, 5.8), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ok = [r for r in rows if r["status"] == "done"]
    by_writhe = any("writhe" in r for r in ok)
    cname = "writhe" if by_writhe else "t_end"
    values = [r.get(cname, math.nan) for r in ok]
    finite = [v for v in values if math.isfinite(v)]
    vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
    if vmax - vmin < 1e-12:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    scatter, handles = None, []
    for shape, marker in MARKERS.items():
        group = [r for r in ok if r.get("shape") == shape]
        if not group:
            continue
        scatter = ax.scatter([xpos(r[xkey]) for r in group], [ypos(r[ykey]) for r in group],
                             c=[r.get(cname, math.nan) for r in group], cmap="viridis",
                             vmin=vmin, vmax=vmax, marker=marker, s=110, edgecolors="k",
                             linewidths=0.6, zorder=3)
        handles.append(Line2D([], [], ls="", marker=marker, ms=9, mfc="0.8", mec="k",
                              label=shape or "done"))
    for status, colour in (("unstable", "tab:red"), ("error", "k")):
        group = [r for r in rows if r["status"] == status]
        if group:
            ax.scatter([xpos(r[xkey]) for r in group], [ypos(r[ykey]) for r in group], marker="x",
                       s=90, c=colour, zorder=3)
            handles.append(Line2D([], [], ls="", marker="x", ms=9, mec=colour, label=status))
    if xticks:
        ax.set_xticks(*xticks)
        ax.set_xlim(-0.5, len(xticks[0]) - 0.5)
    if yticks:
        ax.set_yticks(*yticks)
        ax.set_ylim(-0.5, len(yticks[0]) - 0.5)
    axes = michell_axes(plan)
    if axes is not None and physics is not None and not (xticks or yticks):
        line = _michell(ax, plan, physics, axes)
        if line is not None:
            handles.append(line)
    if scatter is not None:
        bar = fig.colorbar(scatter, ax=ax)
        bar.set_label(f"final {cname}" if by_writhe else "t_end (time of the last frame)")
    ax.set_xlabel(xkey)
    ax.set_ylabel(ykey)
    ax.set_title(f"{plan.name}: {len(rows)} points")
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12),
              ncol=min(len(handles), 5), fontsize=8, frameon=False)
    fig.tight_layout()
    from ..output import atomic_write_bytes

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue(), fsync=False)
    return path
