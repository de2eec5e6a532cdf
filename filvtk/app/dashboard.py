"""The dashboard's logic: what happens when the page asks for something.

:class:`Dashboard` owns the trame state, the server-side pyvista scene
(:class:`filvtk.render.SeriesView`, the same code as ``filvtk render``), the background jobs
(:class:`.jobs.Job`) and the data directory (:class:`.paths.DataDir`).  Its handlers never
raise into trame: a user mistake becomes a one-line message on the page.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path
from urllib.parse import quote

from .. import render
from ..errors import SceneError
from ..output.atomic import atomic_write_text
from ..output.reader import RunData, read_run
from .jobs import Job
from .paths import DataDir, bundled_examples, safe_name
from .plot import DiagnosticsPlot, diagnostics_plot

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Dashboard", "QUICK_FRAMES", "QUICK_POINTS"]

QUICK_FRAMES = 8          # --quick: time.end capped at this many output intervals
QUICK_POINTS = 128        # --quick: grid.points capped
PLAY_FPS = 8.0            # frames per second of "play"
POLL_SECONDS = 0.5        # how often running jobs are looked at
PLOT_SECONDS = 2.0        # at most one diagnostics plot per this while a run grows
SCENES = "scenes"         # where edited and uploaded scenes are saved, in the data directory


class Dashboard:
    """The state and handlers of one dashboard server.

    Parameters
    ----------
    server : the trame server
    data : the data directory
    quick : cut every run short (``QUICK_FRAMES`` frames, at most ``QUICK_POINTS`` nodes)
    """

    def __init__(self, server, data: DataDir, quick: bool = False):
        import pyvista as pv

        self.server, self.state, self.data, self.quick = server, server.state, data, quick
        self.examples = {e.name: e for e in bundled_examples()}
        self.plotter = pv.Plotter(off_screen=True, window_size=[960, 640])
        self.plotter.set_background(render.BACKGROUND)
        self.plotter.add_text("pick an example or an output folder", position="upper_left",
                              font_size=12, color=render.FOREGROUND, name="intro")
        self.series: render.SeriesView | None = None
        self.run_data: RunData | None = None
        self.plot: DiagnosticsPlot | None = None
        self.run_job: Job | None = None
        self.run_out: Path | None = None
        self.stopped_job: Job | None = None     # the run stopped last: Resume continues it
        self.movie_job: Job | None = None
        self.movie_path: Path | None = None
        self.view_update = lambda: None        # set by the UI: push the picture to the page
        self._plot_time = 0.0
        self._play_task = None
        self._init_state()
        self._bind()

    # --- state ---------------------------------------------------------------------------------
    def _init_state(self) -> None:
        s = self.state
        s.update({
            "examples": [{"title": e.title, "value": e.name} for e in self.examples.values()],
            "folders": self.data.output_folders(), "data_root": str(self.data.root),
            "quick": self.quick, "source": "", "scene_label": "", "scene_text": "",
            "message": "", "message_type": "info", "run_busy": False, "run_progress": 0.0,
            "run_status": "", "can_resume": False, "has_data": False, "frame": 0, "n_frames": 1,
            "time_text": "",
            "playing": False, "field": render.DEFAULT_FIELD, "fields": [], "tube": True,
            "scalar_bar_title": "", "plot_src": "", "marker_left": 0.0, "movie_busy": False,
            "movie_progress": 0.0, "movie_url": "", "movie_name": "", "folder_path": "",
            "upload": None,
        })

    def _bind(self) -> None:
        s = self.state
        s.change("frame")(self.on_frame)
        s.change("playing")(self.on_playing)
        s.change("field")(self.on_field)
        s.change("tube")(self.on_tube)
        s.change("upload")(self.on_upload)

    def say(self, text: str, kind: str = "info") -> None:
        """Show one line on the page (``kind``: info, success, warning, error)."""
        self.state.message, self.state.message_type = text, kind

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
            self.say(f"example {example.title}: press Run to simulate it"
                     + (" (quick mode: a short run)" if self.quick else ""))
            out = self.data.root / example.name
            if out.is_dir() and (out / "diagnostics.csv").exists():
                self._open(out, quiet=True)

    def open_folder(self, relative: str | None = None) -> None:
        """Show an output folder given relative to the data directory (the page's text field
        or its folder list)."""
        relative = self.state.folder_path if relative is None else relative
        with self.state:
            try:
                path = self.data.resolve(str(relative or "").strip(), must_exist=True)
                self._open(path, scene=True)
            except SceneError as err:
                self.say(str(err), "error")

    def _open(self, path: Path, quiet: bool = False, reframe: bool = True,
              scene: bool = False) -> None:
        """Show the output folder ``path``; ``scene``: its scene into the editor too."""
        data = read_run(path)
        if data.n_frames == 0:
            self.run_data = data
            return
        field = self.state.field
        if self.series is None:
            self.plotter.remove_actor("intro")
            self.series = render.SeriesView(data, render.DEFAULT_FIELD, self.state.tube,
                                            plotter=self.plotter)
        if field not in [f["value"] for f in self._fields(data)]:
            field = render.DEFAULT_FIELD
        self.series.reload(data, field=field, reframe=reframe)
        self.run_data = data
        s = self.state
        s.field, s.has_data, s.fields = field, True, self._fields(data)
        s.n_frames = data.n_frames
        s.source = f"folder {self.data.relative(path)}"
        if scene or not s.scene_text:
            s.scene_text, s.scene_label = data.scene_text, render.scene_name(data)
        s.folder_path = self.data.relative(path)
        self._refresh_plot(force=True)
        self._show(min(int(s.frame), data.n_frames - 1) if not reframe else 0)
        if not quiet:
            self.say(f"{self.data.relative(path)}: {data.n_frames} frames, t = "
                     f"{data.times[0]:g} .. {data.times[-1]:g}")

    def _fields(self, data: RunData) -> list[dict]:
        mesh = data.load_frame(0, tube=self.state.tube)
        return [{"title": render.field_title(mesh, n), "value": n}
                for n in render.field_names(mesh)]

    def _show(self, i: int) -> None:
        """Show frame ``i``: the picture, the slider, the time, the plot marker."""
        if self.series is None:
            return
        self.series.show(i)
        s = self.state
        s.frame = self.series.index
        s.time_text = (f"frame {self.series.index + 1} / {self.series.n_frames}   "
                       f"t = {self.series.time:.4g}")
        s.scalar_bar_title = self.series.scalar_bar_title
        s.marker_left = self.plot.marker(self.series.time) if self.plot else 0.0
        self.view_update()

    def _refresh_plot(self, force: bool = False) -> None:
        import time

        if not force and time.monotonic() - self._plot_time < PLOT_SECONDS:
            return
        self._plot_time = time.monotonic()
        self.plot = diagnostics_plot(self.run_data.diagnostics) if self.run_data else None
        self.state.plot_src = self.plot.src if self.plot else ""

    # --- state change handlers -----------------------------------------------------------------
    def on_frame(self, frame, **_):
        if self.series is not None and int(frame) != self.series.index:
            self._show(int(frame))

    def on_field(self, field, **_):
        self._reload(field=field)

    def on_tube(self, tube, **_):
        self._reload(tube=bool(tube))

    def _reload(self, **change) -> None:
        if self.series is None:
            return
        try:
            self.series.reload(reframe=False, **change)
        except SceneError as err:
            return self.say(str(err), "error")
        self.state.fields = self._fields(self.series.data)
        self._show(self.series.index)

    def on_playing(self, playing, **_):
        if playing and self._play_task is None:
            self._play_task = asyncio.ensure_future(self._play())

    async def _play(self) -> None:
        """Advance one frame per 1/PLAY_FPS s up to the last frame (from the first if playing
        starts at the end), then stop."""
        try:
            if self.series is not None and self.series.index >= self.series.n_frames - 1:
                with self.state:
                    self._show(0)
            while self.state.playing and self.series is not None:
                await asyncio.sleep(1.0 / PLAY_FPS)
                if not self.state.playing:
                    break
                with self.state:
                    self._show(min(self.series.index + 1, self.series.n_frames - 1))
                    if self.series.index >= self.series.n_frames - 1:
                        self.state.playing = False
        finally:
            self._play_task = None

    def on_upload(self, upload, **_):
        """A scene file chosen in the page: into the editor (validated when it is run)."""
        if not upload:
            return
        item = upload[0] if isinstance(upload, list) else upload
        content = item.get("content") or b""
        content = b"".join(content) if isinstance(content, list) else content
        with self.state:
            try:
                text = content.decode("utf-8") if isinstance(content, bytes) else str(content)
            except UnicodeDecodeError:
                return self.say(f"{item.get('name')}: not a text file (UTF-8 TOML expected)",
                                "error")
            stem = Path(str(item.get("name") or "uploaded")).stem
            self.state.scene_text, self.state.scene_label = text, stem
            self.state.source = f"uploaded {item.get('name')}"
            self.say(f"{item.get('name')}: loaded into the editor; press Validate or Run")

    # --- scenes and runs -----------------------------------------------------------------------
    def _scene_file(self) -> Path:
        """The scene file for the editor's text: the bundled example when unchanged, else the
        text saved (atomically) as ``DATA/scenes/<label>.toml``."""
        s = self.state
        example = self.examples.get(s.scene_label)
        if example is not None and example.path.read_text(encoding="utf-8") == s.scene_text:
            return example.path
        label = safe_name(s.scene_label or "scene", "scene name")
        folder = self.data.resolve(SCENES)
        try:
            raw = tomllib.loads(s.scene_text)
        except tomllib.TOMLDecodeError:
            raw = {}                        # load_scene reports the syntax error
        self.data.check_curve_files(raw, folder, f"{label}.toml")
        folder.mkdir(exist_ok=True)
        path = self.data.resolve(f"{SCENES}/{label}.toml")
        atomic_write_text(path, s.scene_text)
        return path

    def _load(self):
        """(scene file, --set overrides, validated scene) for the editor's text."""
        from ..scene import load_scene

        path = self._scene_file()
        scene = load_scene(path)
        overrides = {}
        if self.quick:
            overrides["time.end"] = min(scene.end, QUICK_FRAMES * scene.output.every)
            if scene.points > QUICK_POINTS:
                overrides["grid.points"] = QUICK_POINTS
            scene = load_scene(path, overrides=overrides)
        return path, overrides, scene

    def validate_scene(self) -> None:
        """Check the editor's scene as ``filvtk validate`` does; say what it holds."""
        with self.state:
            try:
                _, _, scene = self._load()
            except SceneError as err:
                return self.say(str(err), "error")
            self.say(f"{scene.name}: ok ({scene.model}, {len(scene.filaments)} filament(s), "
                     f"N = {scene.points}, dt = {scene.dt:g}, t to {scene.end:g}, "
                     f"{scene.scheme})", "success")

    def run_scene(self) -> None:
        """Validate the editor's scene and run it in the background into ``DATA/<name>``."""
        with self.state:
            if self.run_job is not None and self.run_job.running:
                return self.say("a run is already going; stop it first", "warning")
            try:
                path, overrides, scene = self._load()
                out = self.data.resolve(safe_name(scene.name, "name"))
            except SceneError as err:
                return self.say(str(err), "error")
            args = ["run", str(path), "--out", str(out), "--overwrite"]   # Run: afresh
            for key, value in overrides.items():
                args += ["--set", f"{key}={value!r}"]
            self._start_run(args, scene.name, out, f"running {scene.name} to t = {scene.end:g}")
            self.say(f"{scene.name}: running to t = {scene.end:g} into "
                     f"{self.data.relative(out)}")

    def _start_run(self, args: list[str], label: str, out: Path, status: str) -> None:
        self.run_job, self.run_out, self.stopped_job = Job(args, label), out, None
        s = self.state
        s.run_busy, s.run_progress, s.playing, s.can_resume = True, 0.0, False, False
        s.run_status = status

    def stop_run(self) -> None:
        """Ask the run to stop between steps (it writes a checkpoint; Resume continues it)."""
        job = self.run_job
        if job is not None and job.running:
            with self.state:
                job.stop()
                self.state.run_status = job.summary

    def resume_run(self) -> None:
        """Continue the run stopped last (its command line with ``--resume``)."""
        with self.state:
            if self.run_job is not None and self.run_job.running:
                return self.say("a run is already going; stop it first", "warning")
            stopped = self.stopped_job
            if stopped is None or self.run_out is None:
                return self.say("no stopped run to resume", "warning")
            args = stopped.args if "--resume" in stopped.args else \
                [a for a in stopped.args if a != "--overwrite"] + ["--resume"]
            self._start_run(args, stopped.label, self.run_out, f"resuming {stopped.label}")
            self.say(f"{stopped.label}: resuming in {self.data.relative(self.run_out)}")

    # --- movies --------------------------------------------------------------------------------
    def make_movie(self) -> None:
        """Render the series shown into ``DIR/<name>.mp4`` with ``filvtk render``."""
        with self.state:
            if self.series is None:
                return self.say("nothing to render: open an output folder first", "warning")
            if self.movie_job is not None and self.movie_job.running:
                return self.say("a movie is already being made", "warning")
            data = self.series.data
            self.movie_path = render.default_movie_path(data)
            args = ["render", str(data.path), "--movie", str(self.movie_path), "--field",
                    self.series.field]
            if not self.series.tube:
                args.append("--centerline")
            self.movie_job = Job(args, self.movie_path.name)
            s = self.state
            s.movie_busy, s.movie_progress, s.movie_url = True, 0.0, ""
            self.say(f"making {self.data.relative(self.movie_path)}")

    def movie_link(self, path: Path) -> str:
        """The page's download URL of a file in the data directory."""
        version = path.stat().st_mtime_ns
        return f"download/{quote(self.data.relative(path))}?v={version}"

    # --- background polling --------------------------------------------------------------------
    async def poll(self) -> None:
        """Forever: follow the running jobs (progress, new frames, the end)."""
        while True:
            await asyncio.sleep(POLL_SECONDS)
            try:
                with self.state:
                    self._poll_run()
                    self._poll_movie()
            except Exception as err:       # keep polling; say what went wrong
                self.say(f"internal error: {type(err).__name__}: {err}", "error")

    def _poll_run(self) -> None:
        job = self.run_job
        if job is None:
            return
        s = self.state
        s.run_progress = 100.0 * job.progress
        done = not job.running
        if self.run_out is not None and (self.run_out / "diagnostics.csv").exists():
            self._follow(self.run_out, final=done)
        if not done:
            s.run_status = job.summary
            return
        self.run_job = None
        s.run_busy = False
        s.folders = self.data.output_folders()
        status = job.status
        if status == "done":
            n = self.run_data.n_frames if self.run_data else 0
            s.run_status = f"{job.label}: done, {n} frames"
            self.say(f"{job.label}: done, {n} frames in "
                     f"{self.data.relative(self.run_out)}", "success")
        elif status == "stopped":
            self.stopped_job, s.can_resume = job, True
            s.run_status = f"{job.label}: stopped"
            self.say(f"{job.label}: {job.message}; press Resume to continue", "warning")
        else:
            s.run_status = f"{job.label}: {status}"
            self.say(job.message or f"{job.label}: {status}", "error")

    def _follow(self, out: Path, final: bool) -> None:
        """Show the frames a run has written so far (its newest one while it runs)."""
        data = read_run(out)
        if data.n_frames == 0:
            return
        showing = self.series is not None and self.series.data.path == out
        if not showing or final:
            self._open(out, quiet=True, reframe=True)
            return
        if data.n_frames != self.series.n_frames:
            self.series.reload(data, reframe=False)
            self.run_data = data
            self.state.n_frames = data.n_frames
            self._refresh_plot()
            if not self.state.playing:
                self._show(data.n_frames - 1)

    def _poll_movie(self) -> None:
        job = self.movie_job
        if job is None:
            return
        s = self.state
        s.movie_progress = 100.0 * job.progress
        if job.running:
            return
        self.movie_job = None
        s.movie_busy = False
        if job.status == "done" and self.movie_path is not None and self.movie_path.exists():
            s.movie_url = self.movie_link(self.movie_path)
            s.movie_name = self.movie_path.name
            self.say(f"{self.data.relative(self.movie_path)} is ready", "success")
        else:
            self.say(job.message or f"movie: {job.status}", "error")

    def shutdown(self) -> None:
        """Stop the jobs this server started."""
        for job in (self.run_job, self.movie_job):
            if job is not None:
                job.cancel()
        self.plotter.close()
