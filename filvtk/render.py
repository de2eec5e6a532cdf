"""The 3-D scene of an output folder's frames, for ``filvtk render`` (:mod:`filvtk.movie`) and
the dashboard.

:class:`SeriesView` is one pyvista scene of a series of frames: the tubes (or centerlines)
coloured by a point field, a scalar bar titled with the field's name, the simulated time in a
corner (text sizes follow the picture's height) and a camera framed once on the bounds of all
frames, so that nothing jumps.  Its :class:`~filvtk.look.Look` chooses the colour map, the
colour range (the whole series by default; per frame, fixed, or percentiles), the camera (a
named view turned and zoomed) and the background.  :func:`filvtk.movie.render_movie` drives it
through every frame into an mp4 or a GIF (and PNG stills); the dashboard drives the same object
through its remote view.

Rendering needs no display: the ``vtk`` wheel renders through EGL (or OSMesa) on Mesa; unless
``VTK_DEFAULT_OPENGL_WINDOW`` is set, this module sets it to ``vtkEGLRenderWindow`` (or
``vtkOSOpenGLRenderWindow`` when only OSMesa is installed) before anything renders.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib



def _offscreen_window() -> str | None:
    """The VTK window class for rendering without a display: EGL when libEGL is there, else
    OSMesa (both Mesa); None to leave VTK's own choice."""
    import ctypes.util

    if ctypes.util.find_library("EGL"):
        return "vtkEGLRenderWindow"
    if ctypes.util.find_library("OSMesa"):
        return "vtkOSOpenGLRenderWindow"
    return None


if "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ and _offscreen_window():
    os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = _offscreen_window()

import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402

from .errors import SceneError  # noqa: E402
from .look import DEFAULT_BACKGROUND, Look, automatic_range  # noqa: E402
from .output.reader import RunData  # noqa: E402

__all__ = ["DEFAULT_FIELD", "SeriesView", "SeriesStats", "Look", "field_names",
           "field_title", "field_values", "check_field", "series_stats", "series_values",
           "default_movie_path", "scene_name"]

DEFAULT_FIELD = "curvature"
#: point arrays that are geometry, not physics: never offered as colour fields
HIDDEN_ARRAYS = ("TubeNormals", "Normals")
#: fields offered first, in this order, when present
PREFERRED_FIELDS = ("curvature", "twist", "contact_force", "kappa1", "kappa2")
VALUES = "_filvtk_colour"            # the display mesh's array holding the coloured values
FREE = (-1.0, 0.64, -1.0, 0.8)       # where the filaments go, in [-1, 1] picture coordinates
#                                      (x0, x1, y0, y1): left of the scalar bar, below the caption
SAMPLE_POINTS = 1024                 # points per frame the camera is fitted to
MARGIN = 1.08                        # distance factor: room around the filaments
# the default background (a gradient would cost 7 ms a frame on llvmpipe at 1280x720)
BACKGROUND, FOREGROUND = DEFAULT_BACKGROUND, "#f2f2f2"
TIME_FORMAT = "{name}   t = {time:.3f}"
#: text sizes at a picture 720 pixels high, and the least (they scale with the height); the
#: caption's is pyvista's add_text size (twice as many pixels), the scalar bar's VTK's
CAPTION_SIZE, TITLE_SIZE, LABEL_SIZE = (14, 6), (20, 11), (16, 10)

BAR_CENTRE = 0.91     # the scalar bar's box (0.14 wide) is centred here, in the picture's width
VERT = r"$\vert$"    # '|' in VTK text (a bare '|' separates the columns of VTK's math text)


# --------------------------------------------------------------------------- fields
def _field_key(name: str) -> str:
    """``'|contact_force|'`` -> ``'contact_force'``: a vector may be named by its magnitude."""
    return name[1:-1] if len(name) > 2 and name[0] == name[-1] == "|" else name


def field_names(mesh: pv.PolyData) -> list[str]:
    """The colour fields of a mesh: its point arrays but normals, the preferred ones first."""
    names = [n for n in mesh.point_data.keys() if n not in HIDDEN_ARRAYS and n != VALUES]
    first = [n for n in PREFERRED_FIELDS if n in names]
    return first + sorted(n for n in names if n not in first)


def field_title(mesh: pv.PolyData, name: str) -> str:
    """The scalar-bar title of a field: its name, ``|name|`` for a vector (coloured by length)."""
    key = _field_key(name)
    return f"|{key}|" if np.ndim(mesh.point_data[key]) == 2 else key


def check_field(mesh: pv.PolyData, name: str, where: str | None = None) -> None:
    """Raise a one-line :class:`SceneError` (key ``--field``) when ``mesh`` has no such field.

    The message lists the fields that are available.
    """
    if _field_key(name) not in field_names(mesh):
        raise SceneError("no such point array; available: " + ", ".join(field_names(mesh)),
                         file=where, key="--field", value=name)


def _frame_with(data: RunData, i: int, field: str, tube: bool) -> pv.PolyData:
    """Frame ``i`` of the series, which must have ``field`` as frame 0 has (a one-line
    SceneError naming the frame's file otherwise: a folder mixed or edited by hand)."""
    frame = data.load_frame(i, tube=tube)
    if _field_key(field) not in field_names(frame):
        path = (data.tube_files if tube else data.centerline_files)[i]
        raise SceneError(f"this frame has no such point array (frame 0 has it): re-run the "
                         f"scene into {data.path} with --overwrite", file=str(path),
                         key="--field", value=field)
    return frame


def field_values(mesh: pv.PolyData, name: str) -> np.ndarray:
    """The values a field is coloured by: the array itself, or the length of a vector array."""
    a = np.asarray(mesh.point_data[_field_key(name)], dtype=np.float64)
    return np.sqrt(np.einsum("ij,ij->i", a, a)) if a.ndim == 2 else a


# --------------------------------------------------------------------------- series statistics
@dataclass
class SeriesStats:
    """What fixes the view of a whole series: the union of the frames' bounds and, per field,
    the (min, max) over every point of every frame (NaN-free); ``sample``: up to
    ``SAMPLE_POINTS`` points of each frame, which the camera is fitted to."""

    bounds: tuple[float, float, float, float, float, float]
    ranges: dict[str, tuple[float, float]]
    sample: np.ndarray


_STATS_CACHE: dict[tuple, SeriesStats] = {}


def _series_key(data: RunData, tube: bool) -> tuple:
    """What the caches of a series are keyed on: its folder, its number of frames and its last
    frame's modification time."""
    files = data.tube_files if tube else data.centerline_files
    if not files or not files[-1].is_file():
        data.load_frame(-1, tube=tube)            # raises the reader's one-line SceneError
    last = files[-1]
    return str(last.parent), len(files), last.stat().st_mtime_ns


def series_stats(data: RunData, tube: bool = True) -> SeriesStats:
    """Bounds and field ranges over every frame of ``data`` (one pass; cached per file list).

    Raises
    ------
    SceneError
        when the folder has no such series or no frame, or a frame's file is missing or
        damaged.
    """
    key = _series_key(data, tube)
    if key not in _STATS_CACHE:
        _STATS_CACHE[key] = _compute_stats(data, tube)
    return _STATS_CACHE[key]


def _compute_stats(data: RunData, tube: bool) -> SeriesStats:
    lo = np.full(3, np.inf)
    hi = -lo
    ranges: dict[str, list[float]] = {}
    sample = []
    for i in range(data.n_frames):
        mesh = data.load_frame(i, tube=tube)
        points = np.asarray(mesh.points)
        sample.append(points[:: max(1, len(points) // SAMPLE_POINTS)])
        lo, hi = np.minimum(lo, points.min(axis=0)), np.maximum(hi, points.max(axis=0))
        for name in field_names(mesh):
            values = field_values(mesh, name)
            values = values[np.isfinite(values)]
            if values.size:
                r = ranges.setdefault(name, [math.inf, -math.inf])
                r[0], r[1] = min(r[0], float(values.min())), max(r[1], float(values.max()))
    bounds = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
    return SeriesStats(tuple(float(b) for b in bounds),
                       {k: (v[0], v[1]) for k, v in ranges.items()}, np.concatenate(sample))


colour_range = automatic_range      # the rule of the default colour range (filvtk.look)

_VALUES_CACHE: dict[tuple, np.ndarray] = {}


def series_values(data: RunData, field: str, tube: bool = True) -> np.ndarray:
    """Every finite value of ``field`` over every frame (for percentile colour ranges; cached
    per file list)."""
    key = (*_series_key(data, tube), field)
    if key not in _VALUES_CACHE:
        parts = [field_values(_frame_with(data, i, field, tube), field)
                 for i in range(data.n_frames)]
        values = np.concatenate(parts)
        _VALUES_CACHE.clear()
        _VALUES_CACHE[key] = values[np.isfinite(values)]
    return _VALUES_CACHE[key]


def scene_name(data: RunData) -> str:
    """The scene's ``name`` from ``scene.toml``, else the folder's name."""
    if data.scene_text:
        try:
            name = tomllib.loads(data.scene_text).get("name")
        except tomllib.TOMLDecodeError:
            name = None
        if isinstance(name, str) and name:
            return name
    return data.path.resolve().name


# --------------------------------------------------------------------------- the scene
def _first_frame(data: RunData, field: str, tube: bool) -> pv.PolyData:
    """Frame 0 of the series, once the folder is known to have frames and the field."""
    if data.n_frames == 0:
        raise SceneError("the output folder holds no frames yet", file=str(data.path))
    first = data.load_frame(0, tube=tube)
    check_field(first, field, str(data.path))
    return first


class SeriesView:
    """A pyvista scene of the frames of an output folder.

    Parameters
    ----------
    data : the output folder, as read by :func:`filvtk.output.read_run`
    field : the point array colouring the filaments (a vector array: by its length)
    tube : show the tube surfaces (True) or the centerlines (False)
    size : window size in pixels (width, height)
    plotter : an existing off-screen plotter to draw into (default: a new one)
    look : colour map, colour range, camera and background (default: :class:`Look`'s)

    Raises
    ------
    SceneError
        when the folder has no frames, no such field (the message lists the available ones),
        or a frame's file is missing or damaged.
    """

    def __init__(self, data: RunData, field: str = DEFAULT_FIELD, tube: bool = True,
                 size: tuple[int, int] = (1280, 720), plotter: pv.Plotter | None = None,
                 look: Look | None = None):
        _first_frame(data, field, tube)          # bad input fails before a window is made,
        series_stats(data, tube)                 # and so does a missing or damaged frame
        self.look = look or Look()
        self.plotter = plotter or pv.Plotter(off_screen=True, window_size=list(size))
        self.plotter.ren_win.SetMultiSamples(0)   # MSAA costs 10x on llvmpipe (Mesa)
        self.mesh = pv.PolyData()
        self.actor = self.bar = self.text = None
        self.index = 0
        self.data, self.field, self.tube = data, field, tube
        self.reload(data, field, tube)

    # --- state -------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of frames of the series."""
        return self.data.n_frames

    @property
    def time(self) -> float:
        """Simulated time of the frame shown."""
        return float(self.data.times[self.index])

    @property
    def scalar_bar_title(self) -> str:
        """The title the scalar bar shows (read back from the VTK actor, markup undone)."""
        return self.bar.GetTitle().replace(VERT, "|") if self.bar is not None else ""

    @property
    def clim(self) -> tuple[float, float]:
        """The colour limits of the frame shown."""
        return tuple(self.actor.mapper.scalar_range)

    # --- changes -----------------------------------------------------------------------------
    def set_look(self, look: Look, reframe: bool = True) -> None:
        """Draw with another :class:`Look` (``reframe=False`` keeps the camera)."""
        self.look = look
        self.reload(reframe=reframe)

    def reload(self, data: RunData | None = None, field: str | None = None,
               tube: bool | None = None, reframe: bool = True) -> None:
        """Show another (or a grown) series, field or representation; keeps the frame index
        when it still exists.  ``reframe=False`` keeps the camera (e.g. a running series)."""
        data = self.data if data is None else data
        field = self.field if field is None else field
        tube = self.tube if tube is None else tube
        first = _first_frame(data, field, tube)
        self.data, self.field, self.tube = data, _field_key(field), tube
        self.stats = series_stats(data, tube)
        self.title = field_title(first, field)
        self.name = scene_name(data)
        self.index = min(self.index, data.n_frames - 1)
        self._load(self.index)
        self._build_actors()
        if reframe:
            self.frame_camera()

    def _load(self, i: int) -> None:
        frame = _frame_with(self.data, i, self.field, self.tube)
        values = field_values(frame, self.field)
        self.mesh.copy_from(frame)
        self.mesh.point_data[VALUES] = values
        self.mesh.set_active_scalars(VALUES)
        self.index = i % self.n_frames

    def _limits(self) -> tuple[tuple[float, float], str]:
        """(colour limits, colour map) for the frame loaded."""
        clim = self.look.clim
        values = series_values(self.data, self.field, self.tube) \
            if clim.mode == "percentile" else None
        limits, cmap = clim.limits(self.stats.ranges.get(self.field, (0.0, 1.0)),
                                   np.asarray(self.mesh.point_data[VALUES]), values)
        return limits, self.look.cmap or cmap

    def _points(self, size: tuple[int, int]) -> int:
        """A text size (at 720 pixels, least) scaled to this picture's height."""
        return max(size[1], round(size[0] * self.plotter.window_size[1] / 720))

    def _title_points(self) -> int:
        """The scalar bar's title size: :data:`TITLE_SIZE`, smaller for a title too long for
        the room it is centred in (the bar's box centre to the picture's right edge, twice:
        about 0.6 of a point per character), so that ``|obstacle_force|`` is not cut."""
        room = 2 * (1.0 - BAR_CENTRE) * self.plotter.window_size[0]
        return max(6, min(self._points(TITLE_SIZE), int(room / (0.62 * len(self.title)))))

    def _build_actors(self) -> None:
        p = self.plotter
        p.set_background(self.look.background)
        colour = self.look.foreground
        clim, cmap = self._limits()
        for actor in (self.actor, self.bar, self.text):
            if actor is not None:
                p.remove_actor(actor)
        style = {} if self.tube else {"line_width": 5, "render_lines_as_tubes": True}
        self.actor = p.add_mesh(self.mesh, scalars=VALUES, clim=clim, cmap=cmap,
                                show_scalar_bar=False, smooth_shading=False, specular=0.3,
                                nan_color="#808080", **style)
        self.actor.prop.interpolation = "gouraud"   # with the tube's normals: smooth, and no
        #                                             copy of the mesh (smooth_shading makes one)
        p.scalar_bars.clear()
        self.bar = p.add_scalar_bar(self.title.replace("|", VERT), mapper=self.actor.mapper,
                                    n_labels=5, color=colour, fmt="%.3g", vertical=True,
                                    position_x=BAR_CENTRE - 0.07, position_y=0.1,
                                    width=0.14, height=0.72,
                                    title_font_size=self._title_points(),
                                    label_font_size=self._points(LABEL_SIZE),
                                    unconstrained_font_size=True)
        self.bar.SetVerticalTitleSeparation(self._points((8, 4)))
        self.bar.SetBarRatio(0.22)                # a thin bar in a box wide enough for titles
        self.text = p.add_text(self._caption(), position=(0.02, 0.97), viewport=True,
                               font_size=self._points(CAPTION_SIZE), color=colour,
                               name="filvtk_time")
        self.text.GetTextProperty().SetVerticalJustificationToTop()   # never off the top

    def _caption(self) -> str:
        return TIME_FORMAT.format(name=self.name, time=self.time)

    def frame_camera(self) -> None:
        """Point the camera at the centre of all frames' bounds from the look's camera
        direction, at the distance where every frame fits in the ``FREE`` part of the picture
        (left of the scalar bar, below the caption), shifted there; then zoom."""
        b = np.asarray(self.stats.bounds).reshape(3, 2)
        centre = b.mean(axis=1)
        view, up = self.look.camera.orientation()
        right = np.cross(up, view)
        points = self.stats.sample - centre
        x, y, z = np.abs(points @ right), np.abs(points @ up), points @ view
        camera = self.plotter.camera
        x0, x1, y0, y1 = FREE
        tan_v = math.tan(math.radians(camera.view_angle) / 2)
        width, height = self.plotter.window_size
        tan_h = tan_v * width / height * (x1 - x0) / 2
        tan_v *= (y1 - y0) / 2
        distance = max(1e-9, float(np.max(z + np.maximum(x / tan_h, y / tan_v)))) * MARGIN
        distance /= self.look.camera.zoom
        camera.focal_point = centre
        camera.position = centre + distance * view
        camera.up = up
        camera.SetWindowCenter(-(x0 + x1) / 2, -(y0 + y1) / 2)
        self.plotter.renderer.ResetCameraClippingRange()

    def show(self, i: int) -> None:
        """Show frame ``i`` (negative counts from the end) and render."""
        self._load(i)
        if self.look.clim.mode == "frame":
            self.actor.mapper.scalar_range = self._limits()[0]
        self.text.SetInput(self._caption())
        self.plotter.render()

    def image(self) -> np.ndarray:
        """The rendered picture, (height, width, 3) uint8."""
        return self.plotter.screenshot(return_img=True)

    def close(self) -> None:
        """Release the render window."""
        self.plotter.close()


def default_movie_path(data: RunData) -> Path:
    """``DIR/<scene name>.mp4``."""
    return data.path / f"{scene_name(data)}.mp4"
