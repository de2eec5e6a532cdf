"""The dashboard's diagnostics plot: stacked panels of ``diagnostics.csv`` against time, drawn
once per series as a PNG; the page moves a marker line over it to the frame shown."""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass

import numpy as np

__all__ = ["DiagnosticsPlot", "diagnostics_plot", "pick_columns"]

#: the columns plotted first, in this order, when present
PREFERRED = ("energy", "length", "length_0", "total_twist", "writhe", "link", "min_separation",
             "max_curvature", "min_curvature")
MAX_PANELS = 4


@dataclass
class DiagnosticsPlot:
    """A rendered plot: ``src`` (a PNG data URL) and where its time axis lies, as fractions of
    the picture's width (``x0``, ``x1``) for times ``t0`` .. ``t1``."""

    src: str
    x0: float
    x1: float
    t0: float
    t1: float
    columns: tuple[str, ...]

    def marker(self, time: float) -> float:
        """Horizontal position of simulated time ``time`` in percent of the picture's width."""
        span = self.t1 - self.t0
        frac = (time - self.t0) / span if span > 0 else 0.0
        return 100.0 * (self.x0 + min(1.0, max(0.0, frac)) * (self.x1 - self.x0))


def pick_columns(diagnostics: dict[str, np.ndarray]) -> list[str]:
    """Up to four columns worth plotting: the preferred ones, then the others, skipping
    ``time`` and columns that are constant or not finite."""
    def varies(name: str) -> bool:
        v = np.asarray(diagnostics[name], dtype=float)
        v = v[np.isfinite(v)]
        return v.size > 1 and float(np.ptp(v)) > 1e-6 * max(1.0, float(np.abs(v).max()))

    names = [n for n in diagnostics if n != "time"]
    ordered = [n for n in PREFERRED if n in names] + [n for n in names if n not in PREFERRED]
    return [n for n in ordered if varies(n)][:MAX_PANELS]


def diagnostics_plot(diagnostics: dict[str, np.ndarray], width: float = 4.2,
                     height: float = 5.6, dpi: int = 96) -> DiagnosticsPlot | None:
    """Draw the diagnostics (inches ``width`` x ``height``); None when there is nothing to
    plot (fewer than two frames)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    t = np.asarray(diagnostics.get("time", []), dtype=float)
    columns = pick_columns(diagnostics) if len(t) > 1 else []
    if not columns:
        return None
    fig = Figure(figsize=(width, height), dpi=dpi, facecolor="#1e2127")
    axes = fig.subplots(len(columns), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, columns, strict=True):
        ax.plot(t, diagnostics[name], color="#7fc8f8", lw=1.5)
        ax.set_ylabel(name, color="#e8e8e8", fontsize=9)
        ax.set_facecolor("#262a31")
        ax.tick_params(colors="#c8c8c8", labelsize=8)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(color="#3a3f47", lw=0.6)
        for spine in ax.spines.values():
            spine.set_color("#5a5f67")
    axes[-1].set_xlabel("t", color="#e8e8e8", fontsize=9)
    axes[-1].set_xlim(t[0], t[-1])
    fig.subplots_adjust(left=0.22, right=0.96, top=0.97, bottom=0.09, hspace=0.12)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor=fig.get_facecolor())
    box = axes[-1].get_position()
    src = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
    return DiagnosticsPlot(src, box.x0, box.x1, float(t[0]), float(t[-1]), tuple(columns))
