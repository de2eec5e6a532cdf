"""One 3-D view of the dashboard: an off-screen pyvista plotter showing a series of frames
(:class:`filvtk.render.SeriesView`, the code of ``filvtk render``), drawn with the page's
colour map and colour range (a :class:`filvtk.look.Look`), and a camera that can be reset.

The dashboard has two: the main view, and the second run of a comparison, which shares the
main view's colour range.
"""

from __future__ import annotations

from .. import render
from ..look import DEFAULT_BACKGROUND, ColourRange, Look, automatic_range, text_colour
from ..output.reader import RunData

__all__ = ["View", "COLOUR_MAPS", "RANGE_MODES", "PERCENTILES"]

#: the colour maps offered ("auto": viridis, or coolwarm for fields that change sign)
COLOUR_MAPS = ("auto", "viridis", "plasma", "inferno", "magma", "cividis", "turbo", "coolwarm",
               "RdBu_r", "twilight", "gray")
#: colour range: over every frame of the series (the default, nothing jumps), of the frame
#: shown, between percentiles of every value of the series, or the page's min and max
RANGE_MODES = ("series", "frame", "percentile", "manual")
PERCENTILES = (2.0, 98.0)
#: where the scalar bar's title ends (its right edge, viewport fractions)
TITLE_AT = (0.985, 0.83)
FOREGROUND = text_colour(DEFAULT_BACKGROUND)


class View:
    """A plotter and the series it shows (None until a folder with frames is opened).

    Parameters
    ----------
    intro : the text shown before any series
    size : initial window size (the remote view resizes it to the page's element)
    """

    def __init__(self, intro: str, size: tuple[int, int] = (960, 640)):
        import pyvista as pv

        self.plotter = pv.Plotter(off_screen=True, window_size=list(size))
        self.plotter.set_background(DEFAULT_BACKGROUND)
        self._intro(intro)
        self.series: render.SeriesView | None = None
        self.update = lambda: None          # set by the page: push the picture
        self.cmap, self.range_mode = "auto", "series"
        self.manual: tuple[float, float] = (0.0, 1.0)
        self.shared: tuple[float, float] | None = None   # a range shared with another view
        self.title, self.title_actor = "", None
        self._fitted = None                  # (window size, camera) of the last camera fit
        self.plotter.ren_win.AddObserver("StartEvent", self._refit)

    def _intro(self, text: str) -> None:
        self.plotter.add_text(text, position="upper_left", font_size=12, color=FOREGROUND,
                              name="intro")

    @property
    def data(self) -> RunData | None:
        return self.series.data if self.series is not None else None

    def look(self) -> Look:
        """The look of the page's choices (a shared range is fixed to the union of both)."""
        mode = self.range_mode
        if mode == "manual":
            clim = ColourRange("fixed", *self.manual)
        elif mode == "percentile":
            clim = ColourRange("percentile", *PERCENTILES)
        elif mode == "series" and self.shared is not None:
            clim = ColourRange("fixed", *automatic_range(*self.shared)[0])
        else:
            clim = ColourRange(mode)
        return Look(cmap=None if self.cmap == "auto" else self.cmap, clim=clim)

    def open(self, data: RunData, field: str, tube: bool, reframe: bool = True) -> None:
        """Show ``data`` (keeps the frame index when it exists; ``reframe``: fit the camera)."""
        if self.series is None:
            self.plotter.remove_actor("intro")
            self.series = render.SeriesView(data, field, tube, plotter=self.plotter,
                                            look=self.look())
        else:
            self.series.look = self.look()
            self.series.reload(data, field=field, tube=tube, reframe=reframe)
        self._style_bar()
        if reframe or self._fitted is None:
            self._remember()

    def close_series(self, intro: str) -> None:
        """Show nothing but ``intro`` again."""
        if self.series is not None:
            for actor in (self.series.actor, self.series.bar, self.series.text,
                          self.title_actor):
                self.plotter.remove_actor(actor)
            self.plotter.scalar_bars.clear()
            self.series = None
        self._intro(intro)
        self.update()

    def _style_bar(self) -> None:
        """The scalar bar's title as a text of its own, right-aligned at the picture's edge
        above the bar: the bar's own title is centred on the bar and ran out of narrow views
        (the remote view resizes the window to the page's element)."""
        bar = self.series.bar
        self.title = self.series.scalar_bar_title
        bar.SetTitle(" ")                    # keeps the bar's layout, draws nothing
        actor = self.plotter.add_text(self.title.replace("|", render.VERT), position=TITLE_AT,
                                      viewport=True, color=self.series.look.foreground,
                                      name="filvtk_bar_title")
        size, least = render.TITLE_SIZE                 # the bar's title size, as the series
        height = self.plotter.window_size[1]            # scales it with the picture
        actor.GetTextProperty().SetFontSize(max(least, round(size * height / 720)))
        actor.GetTextProperty().SetJustificationToRight()
        self.title_actor = actor

    def field_range(self) -> tuple[float, float]:
        """(min, max) of the field shown over the whole series."""
        s = self.series
        return s.stats.ranges.get(s.field, (0.0, 1.0))      # s.field: the array's name

    @property
    def clim(self) -> tuple[float, float]:
        """The colour limits of the frame shown."""
        return self.series.clim if self.series is not None else (0.0, 1.0)

    def show(self, i: int) -> None:
        """Show frame ``i`` and push the picture."""
        if self.series is not None:
            self.series.show(i)
            self.update()

    def show_time(self, time: float) -> None:
        """Show the frame nearest to simulated time ``time``."""
        if self.series is not None:
            self.show(self.series.data.frame_index(time))

    def refresh(self) -> None:
        """Draw again with the page's colour choices."""
        if self.series is not None:
            self.series.set_look(self.look(), reframe=False)
            self._style_bar()
            self.plotter.render()
            self.update()

    # --- the camera ----------------------------------------------------------------------------
    def _camera(self) -> tuple:
        c = self.plotter.camera
        return tuple(round(float(v), 9) for v in (*c.position, *c.focal_point, *c.up))

    def _remember(self) -> None:
        self._fitted = (tuple(self.plotter.window_size), self._camera())

    def _refit(self, *_) -> None:
        """Before a render: when the page resized the window and the camera is still the
        fitted one (not turned by the user), fit it to the new size."""
        if self.series is None or self._fitted is None:
            return
        size, camera = self._fitted
        if tuple(self.plotter.window_size) != size and self._camera() == camera:
            self.series.frame_camera()
            self._remember()

    def reset_camera(self) -> None:
        """The camera of a freshly opened series: every frame fits, nothing moves."""
        if self.series is not None:
            self.series.frame_camera()
            self._remember()
            self.plotter.render()
            self.update()

    def close(self) -> None:
        self.plotter.close()
