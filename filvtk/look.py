"""How a picture of the filaments looks: colour map, colour range, camera, background.

:class:`Look` gathers the choices of ``filvtk render`` (``--cmap``, ``--clim``, ``--camera``,
``--azimuth``, ``--elevation``, ``--zoom``, ``--background``) and of the dashboard, checked
here so that a bad one is a one-line :class:`~filvtk.errors.SceneError` naming the option
before any window is made.  :class:`filvtk.render.SeriesView` draws with it.  Imports numpy
(and matplotlib's colour tables when a colour is checked), nothing of VTK.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import SceneError

__all__ = ["Look", "ColourRange", "Camera", "VIEWS", "DEFAULT_BACKGROUND", "automatic_range",
           "text_colour"]

#: a mid grey: viridis's dark end and coolwarm's light middle both stay visible on it
DEFAULT_BACKGROUND = "#4b525d"
#: named views: the direction from the filaments to the camera, and the picture's up
VIEWS = {
    "iso": ((1.0, -1.4, 0.9), (0.0, 0.0, 1.0)),
    "front": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "back": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "bottom": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
}


def automatic_range(lo: float, hi: float) -> tuple[tuple[float, float], str]:
    """Colour limits and map for values in [lo, hi]: a range symmetric about 0 with a diverging
    map when the values change sign, else [lo, hi] with viridis (widened when lo == hi)."""
    if lo < 0.0 < hi:
        m = max(-lo, hi)
        return (-m, m), "coolwarm"
    if hi - lo <= 1e-12 * max(1.0, abs(hi)):
        if hi == 0.0:
            return (0.0, 1.0), "viridis"                 # e.g. no contact anywhere
        pad = 0.05 * abs(hi)
        return (lo - pad, hi + pad), "viridis"
    return (lo, hi), "viridis"


@dataclass(frozen=True)
class ColourRange:
    """Which values the colour map spans.

    ``mode`` is ``"series"`` (min to max over every frame: one scale for the whole movie),
    ``"frame"`` (min to max of the frame shown), ``"fixed"`` (``low`` to ``high``) or
    ``"percentile"`` (the ``low``-th to ``high``-th percentile of every value of every frame:
    a few extreme points do not wash the picture out).  Except "fixed", values that change
    sign get a range symmetric about 0 (:func:`automatic_range`).
    """

    mode: str = "series"
    low: float | None = None
    high: float | None = None

    @classmethod
    def parse(cls, text: str) -> ColourRange:
        """``series``, ``frame``, ``LO,HI`` (fixed) or ``pLO,pHI`` (percentiles, e.g.
        ``p2,p98``; ``p2`` means ``p2,p98``).

        Raises
        ------
        SceneError
            with key ``--clim`` for anything else.
        """
        t = str(text).strip().lower()
        if t in ("series", "frame"):
            return cls(t)
        parts = [p.strip() for p in t.split(",")]
        try:
            if all(p.startswith("p") for p in parts) and len(parts) in (1, 2):
                lo = float(parts[0][1:])
                hi = float(parts[1][1:]) if len(parts) == 2 else 100.0 - lo
                if 0.0 <= lo < hi <= 100.0:
                    return cls("percentile", lo, hi)
            elif len(parts) == 2:
                lo, hi = float(parts[0]), float(parts[1])
                if math.isfinite(lo) and math.isfinite(hi) and lo < hi:
                    return cls("fixed", lo, hi)
        except ValueError:
            pass
        raise SceneError("expected 'series', 'frame', LO,HI with LO < HI (e.g. -2,2) or "
                         "percentiles pLO,pHI from 0 to 100 (e.g. p2,p98)", key="--clim",
                         value=text)

    def limits(self, series: tuple[float, float], frame: np.ndarray,
               values: np.ndarray | None = None) -> tuple[tuple[float, float], str]:
        """(colour limits, automatic colour map) given the series' (min, max), the values of
        the frame shown and, for "percentile", every finite value of the series."""
        if self.mode == "fixed":
            return (self.low, self.high), "coolwarm" if self.low < 0.0 < self.high else \
                "viridis"
        if self.mode == "frame":
            finite = frame[np.isfinite(frame)]
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
        elif self.mode == "percentile" and values is not None and values.size:
            lo, hi = (float(v) for v in np.percentile(values, [self.low, self.high]))
        else:
            lo, hi = series
        return automatic_range(lo, hi)


@dataclass(frozen=True)
class Camera:
    """A named view (:data:`VIEWS`) turned by ``azimuth`` degrees about the picture's up
    axis, then by ``elevation`` degrees towards it, and ``zoom`` times closer than the
    distance at which every frame fits."""

    view: str = "iso"
    azimuth: float = 0.0
    elevation: float = 0.0
    zoom: float = 1.0

    def __post_init__(self):
        if self.view not in VIEWS:
            raise SceneError(f"must be one of {', '.join(VIEWS)}", key="--camera",
                             value=self.view)
        for key, value in (("--azimuth", self.azimuth), ("--elevation", self.elevation)):
            if not math.isfinite(value):
                raise SceneError("must be a finite number of degrees", key=key, value=value)
        if not (math.isfinite(self.zoom) and self.zoom > 0):
            raise SceneError("must be a positive factor (2: twice as close)", key="--zoom",
                             value=self.zoom)

    def orientation(self) -> tuple[np.ndarray, np.ndarray]:
        """(unit vector from the focal point to the camera, unit up vector)."""
        view, up = (np.asarray(v, dtype=float) for v in VIEWS[self.view])
        view /= np.linalg.norm(view)
        view = _rotate(view, up, math.radians(self.azimuth))
        right = np.cross(up, view)
        right /= np.linalg.norm(right)
        view = _rotate(view, right, -math.radians(self.elevation))
        up = np.cross(view, right)
        return view / np.linalg.norm(view), up / np.linalg.norm(up)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` turned by ``angle`` (radians) about the unit vector ``axis`` (Rodrigues)."""
    axis = axis / np.linalg.norm(axis)
    return (v * math.cos(angle) + np.cross(axis, v) * math.sin(angle)
            + axis * np.dot(axis, v) * (1.0 - math.cos(angle)))


def _check_colour(colour: str) -> str:
    from matplotlib.colors import to_hex

    try:
        return to_hex(colour)
    except ValueError:
        raise SceneError("not a colour: give a name (black, white, navy) or #rrggbb",
                         key="--background", value=colour) from None


def text_colour(background: str) -> str:
    """Light text on a dark background, dark text on a light one."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(background)
    return "#f2f2f2" if 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.5 else "#1a1a1a"


@dataclass(frozen=True)
class Look:
    """Colour map (None: viridis, or coolwarm for values that change sign), colour range,
    camera and background colour of a picture.

    Raises
    ------
    SceneError
        an unknown colour map (``--cmap``), camera (``--camera``...) or colour
        (``--background``).
    """

    cmap: str | None = None
    clim: ColourRange = field(default_factory=ColourRange)
    camera: Camera = field(default_factory=Camera)
    background: str = DEFAULT_BACKGROUND

    def __post_init__(self):
        if self.cmap is not None:
            from matplotlib import colormaps

            if self.cmap not in colormaps:
                close = [m for m in sorted(colormaps) if re.sub(r"_r$", "", m).lower()
                         == self.cmap.lower().removesuffix("_r")][:1]
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise SceneError(f"{hint}not a matplotlib colour map; e.g. viridis, plasma, "
                                 "coolwarm, RdBu_r, twilight", key="--cmap", value=self.cmap)
        object.__setattr__(self, "background", _check_colour(self.background))

    @property
    def foreground(self) -> str:
        """The colour of the text on this background."""
        return text_colour(self.background)

    @classmethod
    def from_options(cls, cmap: str | None = None, clim: str = "series", camera: str = "iso",
                     azimuth: float = 0.0, elevation: float = 0.0, zoom: float = 1.0,
                     background: str = DEFAULT_BACKGROUND) -> Look:
        """A Look from the command line's texts and numbers (each checked)."""
        return cls(cmap, ColourRange.parse(clim), Camera(camera, azimuth, elevation, zoom),
                   background)
