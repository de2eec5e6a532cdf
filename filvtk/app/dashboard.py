"""The dashboard's logic: what happens when the page asks for something.

:class:`Dashboard` owns the trame state, the main 3-D view (:class:`.view.View`), the data
directory (:class:`.paths.DataDir`) and the parts that handle one concern each: the runs and
movies (:class:`.runs.Runs`), the scene form (:class:`.scene_form.SceneForm`), the comparison
of two runs and the sweep folders (:mod:`.panels`).  Its handlers never raise into trame: a
user mistake becomes a one-line message on the page.

The page is single-user: every browser tab shows the same state.  The tab that loaded last
(or pressed "Drive from this tab") drives; the others say so and cover their controls, so two
tabs never steer each other unnoticed.
"""

from __future__ import annotations

import asyncio
import functools
import sys
import traceback
from pathlib import Path
from urllib.parse import quote

from .. import render
from ..errors import SceneError
from ..output.reader import RunData, read_run
from .panels import Compare, SweepPanel
from .paths import DataDir, bundled_examples
from .plot import figure, pick_columns, plottable_columns
from .runs import Runs
from .scene_form import SceneForm
from .sweep import is_sweep
from .view import COLOUR_MAPS, RANGE_MODES, View

__all__ = ["Dashboard"]

PLAY_FPS = 8.0            # frames per second of "play"
POLL_SECONDS = 0.5        # how often running jobs are looked at
PLOT_SECONDS = 2.0        # at most one diagnostics plot per this while a run grows
FOLDER_POLLS = 6          # the data directory's folders are listed again every 6 polls
INTRO = "pick an example or an output folder"
#: what reading a damaged or foreign output folder may raise besides SceneError
UNSHOWN = (SceneError, OSError, ValueError, KeyError, RuntimeError)
#: the dashboard's and the runs' methods the page calls (:meth:`Dashboard.shield` wraps them)
PAGE_CALLS = ("select_example", "open_folder", "plot_seek", "set_range", "reset_camera",
              "claim")
RUN_CALLS = ("validate", "run", "stop", "resume", "make_movie")


class Dashboard:
    """The state and handlers of one dashboard server.

    Parameters
    ----------
    server : the trame server
    data : the data directory
    quick : cut every run short (``runs.QUICK_FRAMES`` frames, at most ``QUICK_POINTS`` nodes)
    """

    def __init__(self, server, data: DataDir, quick: bool = False):
        self.server, self.state, self.data, self.quick = server, server.state, data, quick
        self.examples = {e.name: e for e in bundled_examples()}
        self.view = View(INTRO)
        self.plot_figure = None
        self._plot_time = 0.0
        self._play_task = None
        self._poll_task = None
        self._init_state()
        self.runs = Runs(self)
        self.form = SceneForm(self)
        self.compare = Compare(self)
        self.sweeps = SweepPanel(self)
        for part, names in ((self, PAGE_CALLS), (self.runs, RUN_CALLS), (self.form, ("set",)),
                            (self.sweeps, ("open_point",))):
            for name in names:             # what the page calls, shielded (the UI binds these)
                setattr(part, name, self.shield(getattr(part, name)))
        self._bind()

    def shield(self, handler):
        """``handler`` as the page calls it: whatever it raises becomes a line on the page
        (with a bug's traceback on stderr), never an exception raised into trame."""
        @functools.wraps(handler)
        def shielded(*args, **kwargs):
            try:
                return handler(*args, **kwargs)
            except SceneError as err:
                self.say(str(err), "error")
            except Exception as err:       # noqa: BLE001 - the page must keep working
                traceback.print_exc(file=sys.stderr)
                self.say(f"cannot do that ({type(err).__name__}: {err})", "error")
        return shielded

    # --- state ---------------------------------------------------------------------------------
    def _init_state(self) -> None:
        s = self.state
        s.update({
            "examples": [{"title": e.title, "value": e.name} for e in self.examples.values()],
            "folders": [], "run_folders": [], "data_root": str(self.data.root),
            "quick": self.quick, "source": "", "scene_label": "", "scene_text": "",
            "message": "", "message_type": "info", "run_busy": False, "run_progress": 0.0,
            "run_status": "", "can_resume": False, "tab": "view", "has_data": False,
            "frame": 0, "n_frames": 1, "time_text": "", "time_now": 0.0, "playing": False,
            "field": render.DEFAULT_FIELD, "fields": [], "tube": True, "scalar_bar_title": "",
            "cmap": "auto", "cmaps": list(COLOUR_MAPS), "range_mode": "series",
            "range_modes": list(RANGE_MODES), "range_min": "", "range_max": "",
            "plot": None, "plot_columns": [], "plot_items": [], "plot_readout": [],
            "movie_busy": False, "movie_progress": 0.0, "movie_url": "", "movie_name": "",
            "dl_csv": "", "dl_h5": "", "dl_zip": "", "folder_path": "", "upload": None,
            "driver": "", "me": "",
        })
        s.client_only("me")
        self.list_folders()

    def list_folders(self) -> None:
        """The folders of the data directory (all, and the run folders: no sweeps)."""
        folders = self.data.output_folders()
        if folders != self.state.folders:
            self.state.folders = folders
            self.state.run_folders = [f for f in folders if not is_sweep(self.data.root / f)]

    def _bind(self) -> None:
        s, shield = self.state, self.shield
        s.change("frame")(shield(self.on_frame))
        s.change("playing")(shield(self.on_playing))
        s.change("field")(shield(self.on_field))
        s.change("tube")(shield(self.on_tube))
        s.change("cmap", "range_mode")(shield(self.on_colours))
        s.change("plot_columns")(shield(self.on_plot_columns))
        s.change("upload")(shield(self.on_upload))

    def say(self, text: str, kind: str = "info") -> None:
        """Show one line on the page (``kind``: info, success, warning, error)."""
        self.state.message, self.state.message_type = text, kind

    def claim(self, client: str) -> None:
        """The tab ``client`` (its random id) drives the dashboard from now on."""
        self.state.driver = str(client)

    # --- choosing what to show -----------------------------------------------------------------
    def select_example(self, name: str) -> None:
        """Put a bundled example into the scene editor; show its output if it has one."""
        example = self.examples.get(name)
        if example is None:
            return self.say(f"no bundled example {name!r}", "error")
        with self.state:
            self.state.scene_text = example.path.read_text(encoding="utf-8")
            self.state.scene_label = example.name
            self.state.source = f"example {example.title}"
            self.state.tab = "scene"
            self.say(f"example {example.title}: press Run to simulate it"
                     + (" (quick mode: a short run)" if self.quick else ""))
            out = self.data.root / example.name
            if out.is_dir() and (out / "diagnostics.csv").exists() and not self.runs.busy:
                try:
                    self._open(out, quiet=True)
                except UNSHOWN:
                    pass                  # no frame yet, or damaged: the example is still here

    def open_folder(self, relative: str | None = None) -> None:
        """Show an output folder (or a sweep folder's phase diagram) given relative to the
        data directory (the page's text field or its folder list)."""
        relative = self.state.folder_path if relative is None else relative
        with self.state:
            try:
                path = self.data.resolve(str(relative or "").strip(), must_exist=True)
            except SceneError as err:
                return self.say(str(err), "error")
            if is_sweep(path):
                return self._try_open(path, sweep=True)
            self.open_run(path)

    def open_run(self, path: Path, note: str = "") -> None:
        """Show the run folder ``path`` in the main view (e.g. a point of a sweep); a run
        going into it is followed."""
        self.runs.following = path if self.runs.busy and path == self.runs.run_out else None
        if self._try_open(path, scene=True, quiet=bool(note)):
            if note:
                self.say(note)
            self.state.tab = "view"

    def _try_open(self, path: Path, sweep: bool = False, **how) -> bool:
        """:meth:`_open` (or the sweep panel's), saying on the page why a folder cannot be
        shown (a damaged or foreign file raises more than SceneError); whether it was."""
        try:
            self.sweeps.open(path) if sweep else self._open(path, **how)
            return True
        except SceneError as err:
            self.say(str(err), "error")
        except UNSHOWN as err:
            self.say(f"{self.data.relative(path)}: cannot be shown "
                     f"({type(err).__name__}: {err})", "error")
        return False

    def _open(self, path: Path, quiet: bool = False, frame: str = "first",
              scene: bool = False) -> None:
        """Show the output folder ``path``; ``frame``: "first" (and fit the camera), "keep"
        (the frame shown) or "last"; ``scene``: its scene into the editor too."""
        data = read_run(path)
        s = self.state
        if data.n_frames == 0:
            raise SceneError("the output folder holds no frames (yet)", file=str(path))
        new = self.view.data is None or self.view.data.path != data.path
        fields = self._fields(data)
        field = s.field if s.field in [f["value"] for f in fields] else render.DEFAULT_FIELD
        keep = self.view.series.index if self.view.series is not None else 0
        self.view.open(data, field, bool(s.tube), reframe=(frame == "first"))
        s.field, s.has_data, s.fields = field, True, fields
        s.n_frames = data.n_frames
        s.source = f"folder {self.data.relative(path)}"
        if scene or not s.scene_text:
            s.scene_text, s.scene_label = data.scene_text, render.scene_name(data)
        s.folder_path = self.data.relative(path)
        if new:
            self.offer_movie(render.default_movie_path(data), only_fresh=True)
            s.plot_items = plottable_columns(data.diagnostics)
            s.plot_columns = pick_columns(data.diagnostics)
        self._downloads(data)
        self._refresh_plot(force=True)
        index = {"first": 0, "last": data.n_frames - 1}.get(frame, min(keep, data.n_frames - 1))
        self._show(index)
        if not quiet:
            self.say(f"{self.data.relative(path)}: {data.n_frames} frames, t = "
                     f"{data.times[0]:g} .. {data.times[-1]:g}")

    def _fields(self, data: RunData) -> list[dict]:
        mesh = data.load_frame(0, tube=self.state.tube)
        return [{"title": render.field_title(mesh, n), "value": n}
                for n in render.field_names(mesh)]

    def _show(self, i: int) -> None:
        """Show frame ``i``: the picture, the slider, the time, the plot marker, the second
        run of a comparison at the same time."""
        series = self.view.series
        if series is None:
            return
        self.view.show(i)
        s = self.state
        s.frame = series.index
        s.time_now = series.time
        s.time_text = f"frame {series.index + 1} / {series.n_frames}   t = {series.time:.4g}"
        s.scalar_bar_title = self.view.title
        self._range_text()
        self.compare.sync(series.time)
        s.plot_readout = self.compare.readout(series.index)

    # --- the diagnostics plot ------------------------------------------------------------------
    def _refresh_plot(self, force: bool = False) -> None:
        import time

        if not force and time.monotonic() - self._plot_time < PLOT_SECONDS:
            return
        self._plot_time = time.monotonic()
        runs = self.compare.runs()
        self.plot_figure = figure(runs, list(self.state.plot_columns)) if runs else None
        self.state.plot = self.plot_figure.data if self.plot_figure else None

    def on_plot_columns(self, plot_columns, **_):
        if not isinstance(plot_columns, list):
            self.state.plot_columns = []          # none chosen (the page sent no list)
        self._refresh_plot(force=True)

    def plot_seek(self, x: float) -> None:
        """A click on the plot at ``x`` (SVG units): show the frame nearest to that time."""
        if self.plot_figure is not None and self.view.series is not None:
            with self.state:
                self.state.playing = False
                self._show(self.view.data.frame_index(self.plot_figure.time_at(float(x))))

    # --- links ---------------------------------------------------------------------------------
    def link(self, path: Path) -> str:
        """The page's download URL of a file (or, ``zip/``, a folder) in the data directory."""
        if path.is_dir():
            return f"zip/{quote(self.data.relative(path))}"
        return f"download/{quote(self.data.relative(path))}?v={path.stat().st_mtime_ns}"

    def _downloads(self, data: RunData) -> None:
        s = self.state
        csv, h5 = data.path / "diagnostics.csv", data.path / "state.h5"
        s.dl_csv = self.link(csv) if csv.is_file() else ""
        s.dl_h5 = self.link(h5) if h5.is_file() else ""
        s.dl_zip = self.link(data.path)

    def offer_movie(self, path: Path, only_fresh: bool = False) -> None:
        """Offer the movie ``path`` for download, or no movie: when it does not exist, or
        (``only_fresh``) is older than the frames of its folder (a stale movie)."""
        s = self.state
        s.movie_url = s.movie_name = ""
        if not path.is_file():
            return
        csv = path.parent / "diagnostics.csv"
        if only_fresh and csv.exists() and path.stat().st_mtime_ns < csv.stat().st_mtime_ns:
            return
        s.movie_url, s.movie_name = self.link(path), path.name

    # --- state change handlers -----------------------------------------------------------------
    def on_frame(self, frame, **_):
        series = self.view.series
        if series is None:
            return
        try:
            i = int(frame)
        except (TypeError, ValueError, OverflowError):
            return self.say(f"frame {frame!r}: a frame number is a whole number", "error")
        i = min(max(i, 0), series.n_frames - 1)          # the slider's range
        if i != series.index:
            self._show(i)

    def on_field(self, field, **_):
        if field not in [f["value"] for f in self.state.fields]:
            return self.say(f"no point array {field!r} in this run; its arrays: "
                            + ", ".join(f["value"] for f in self.state.fields), "error")
        self._reload(field=field)

    def on_tube(self, tube, **_):
        self._reload(tube=bool(tube))

    def _reload(self, **change) -> None:
        series = self.view.series
        if series is None:
            return
        field, tube = change.get("field", self.state.field), change.get("tube", series.tube)
        try:
            self.view.open(series.data, field, tube, reframe=False)
            self.compare.restyle()
        except SceneError as err:
            return self.say(str(err), "error")
        self.state.fields = self._fields(series.data)
        self._show(series.index)

    def on_colours(self, **_):
        s = self.state
        if s.cmap not in COLOUR_MAPS or s.range_mode not in RANGE_MODES:
            bad, allowed = (s.cmap, COLOUR_MAPS) if s.cmap not in COLOUR_MAPS else \
                (s.range_mode, RANGE_MODES)
            return self.say(f"{bad!r}: allowed {', '.join(allowed)}", "error")
        self.view.cmap, self.view.range_mode = s.cmap, s.range_mode
        self.compare.restyle()
        self._range_text()

    def set_range(self, low: str | None = None, high: str | None = None) -> None:
        """The page's min and max (as sent with the click) as the colour range (range mode
        "manual")."""
        with self.state:
            try:
                lo = float(self.state.range_min if low is None else low)
                hi = float(self.state.range_max if high is None else high)
            except (TypeError, ValueError):
                return self.say("colour range: min and max must be numbers", "error")
            if not hi > lo:
                return self.say("colour range: max must be larger than min", "error")
            self.view.manual, self.view.range_mode = (lo, hi), "manual"
            self.state.range_mode = "manual"
            self.on_colours()

    def _range_text(self) -> None:
        if self.view.series is not None:
            lo, hi = self.view.clim
            self.state.range_min, self.state.range_max = f"{lo:.4g}", f"{hi:.4g}"

    def reset_camera(self) -> None:
        """Put the camera of both views back where a freshly opened series has it."""
        self.view.reset_camera()
        self.compare.view.reset_camera()

    def on_playing(self, playing, **_):
        if playing and self._play_task is None:
            self._play_task = asyncio.ensure_future(self._play())

    async def _play(self) -> None:
        """Advance one frame per 1/PLAY_FPS s up to the last frame (from the first if playing
        starts at the end), then stop."""
        try:
            series = self.view.series
            if series is not None and series.index >= series.n_frames - 1:
                with self.state:
                    self._show(0)
            while self.state.playing and self.view.series is not None:
                await asyncio.sleep(1.0 / PLAY_FPS)
                series = self.view.series
                if not self.state.playing or series is None:
                    break
                with self.state:
                    self._show(min(series.index + 1, series.n_frames - 1))
                    if series.index >= series.n_frames - 1:
                        self.state.playing = False
        finally:
            self._play_task = None

    def on_upload(self, upload, **_):
        """A scene file chosen in the page: into the editor (validated when it is run)."""
        if not upload:
            return
        item = upload[0] if isinstance(upload, list) else upload
        if not isinstance(item, dict):
            return self.say("the upload is not a file", "error")
        content = item.get("content") or b""
        if isinstance(content, list):         # the page sends a file in chunks
            if not all(isinstance(c, bytes) for c in content):
                return self.say("the upload is not a file", "error")
            content = b"".join(content)
        with self.state:
            try:
                text = content.decode("utf-8") if isinstance(content, bytes) else str(content)
            except UnicodeDecodeError:
                return self.say(f"{item.get('name')}: not a text file (UTF-8 TOML expected)",
                                "error")
            stem = Path(str(item.get("name") or "uploaded")).stem
            self.state.scene_text, self.state.scene_label = text, stem
            self.state.source, self.state.tab = f"uploaded {item.get('name')}", "scene"
            self.say(f"{item.get('name')}: loaded into the editor; press Validate or Run")

    # --- background polling --------------------------------------------------------------------
    def start_polling(self) -> None:
        self._poll_task = asyncio.ensure_future(self.poll())

    async def poll(self) -> None:
        """Forever: follow the running jobs (progress, new frames, the end) and the folders
        of the data directory."""
        polls = 0
        while True:
            await asyncio.sleep(POLL_SECONDS)
            polls += 1
            try:
                with self.state:
                    self.runs.poll_run()
                    self.runs.poll_movie()
                    if polls % FOLDER_POLLS == 0:
                        self.list_folders()
            except Exception as err:       # keep polling; say what went wrong
                self.say(f"internal error: {type(err).__name__}: {err}", "error")

    def shutdown(self) -> None:
        """Stop the jobs this server started."""
        self.runs.shutdown()
        self.view.close()
        self.compare.view.close()
