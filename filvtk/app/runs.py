"""Runs and movies of the dashboard: the editor's scene validated, run with ``filvtk run`` in a
child process (:class:`.jobs.Job`), followed frame by frame, stopped and resumed; movies made
with ``filvtk render``.  The page's progress bar and status line are fed from the child's
``--events`` lines.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .. import render
from ..errors import SceneError
from ..output.atomic import atomic_write_text
from ..output.folder import holds_run
from ..output.reader import read_run
from .jobs import Job
from .paths import safe_name

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Runs", "QUICK_FRAMES", "QUICK_POINTS", "SCENES"]

QUICK_FRAMES = 8          # --quick: time.end capped at this many output intervals
QUICK_POINTS = 128        # --quick: grid.points capped
SCENES = "scenes"         # where edited and uploaded scenes are saved, in the data directory


class Runs:
    """The run and the movie of one dashboard (``dash``: a :class:`.dashboard.Dashboard`)."""

    def __init__(self, dash):
        self.dash, self.state, self.data, self.quick = dash, dash.state, dash.data, dash.quick
        self.run_job: Job | None = None
        self.run_out: Path | None = None
        self.stopped_job: Job | None = None     # the run stopped last: Resume continues it
        self.movie_job: Job | None = None
        self.movie_path: Path | None = None
        self.following: Path | None = None      # the run folder the main view follows

    # --- the scene -----------------------------------------------------------------------------
    def scene_file(self) -> Path:
        """The scene file for the editor's text: the bundled example when unchanged, else the
        text saved (atomically) as ``DATA/scenes/<label>.toml``."""
        s = self.state
        example = self.dash.examples.get(s.scene_label)
        if example is not None and example.path.read_text(encoding="utf-8") == s.scene_text:
            return example.path
        label = safe_name(s.scene_label or "scene", "scene name")
        folder = self.data.resolve(SCENES)
        try:
            raw = tomllib.loads(s.scene_text)
        except (tomllib.TOMLDecodeError, RecursionError):
            raw = {}                        # load_scene reports the syntax error
        self.data.check_curve_files(raw, folder, f"{label}.toml")
        folder.mkdir(exist_ok=True)
        path = self.data.resolve(f"{SCENES}/{label}.toml")
        atomic_write_text(path, s.scene_text)
        return path

    def load(self):
        """(scene file, --set overrides, validated scene) for the editor's text."""
        from ..scene import load_scene

        path = self.scene_file()
        scene = load_scene(path)
        overrides = {}
        if self.quick:
            overrides["time.end"] = min(scene.end, QUICK_FRAMES * scene.output.every)
            if scene.points > QUICK_POINTS:
                overrides["grid.points"] = QUICK_POINTS
            scene = load_scene(path, overrides=overrides)
        return path, overrides, scene

    def validate(self, text: str | None = None) -> None:
        """Check the editor's scene (``text``: as the page sent it) as ``filvtk validate``
        does; say what it holds."""
        with self.state:
            self._take(text)
            try:
                _, _, scene = self.load()
            except SceneError as err:
                return self.dash.say(str(err), "error")
            self.dash.say(f"{scene.name}: ok ({scene.model}, {len(scene.filaments)} "
                          f"filament(s), N = {scene.points}, dt = {scene.dt:g}, t to "
                          f"{scene.end:g}, {scene.scheme})", "success")

    # --- running -------------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        return self.run_job is not None and self.run_job.running

    def _take(self, text: str | None) -> None:
        """The editor's text as the page sent it with the click (its state update may come
        after the click)."""
        if isinstance(text, str):
            self.state.scene_text = text

    def run(self, text: str | None = None) -> None:
        """Validate the editor's scene (``text``: as the page sent it) and run it in the
        background into ``DATA/<name>``."""
        with self.state:
            self._take(text)
            if self.busy:
                return self.dash.say("a run is already going; stop it first", "warning")
            try:
                path, overrides, scene = self.load()
                out = self.data.resolve(safe_name(scene.name, "name"))
            except SceneError as err:
                return self.dash.say(str(err), "error")
            args = ["run", str(path), "--out", str(out)]
            for key, value in overrides.items():
                args += ["--set", f"{key}={value!r}"]
            again = bool(holds_run(out))
            args.append("--overwrite")                   # Run replaces the folder's run
            self._start(args, scene.name, out, f"{scene.name}: starting")
            self.dash.say(f"{scene.name}: running to t = {scene.end:g} into "
                          f"{self.data.relative(out)}" + (" (replacing the run there)"
                                                         if again else ""))

    def _start(self, args: list[str], label: str, out: Path, status: str) -> None:
        self.run_job, self.run_out, self.stopped_job = Job(args, label), out, None
        s = self.state
        s.run_busy, s.run_progress, s.playing, s.can_resume = True, 0.0, False, False
        s.run_status, s.tab = status, "view"
        self.following = out                          # show it as it grows; its movie is
        shown = self.dash.view.data                   # stale from now on
        if shown is not None and shown.path == out:
            s.movie_url = s.movie_name = ""

    def stop(self) -> None:
        """Ask the run to stop between steps (it writes a checkpoint; Resume continues it)."""
        job = self.run_job
        if job is not None and job.running:
            with self.state:
                job.stop()
                self.state.run_status = job.summary

    def resume(self) -> None:
        """Continue the run stopped last (its command line with ``--resume``)."""
        with self.state:
            if self.busy:
                return self.dash.say("a run is already going; stop it first", "warning")
            stopped = self.stopped_job
            if stopped is None or self.run_out is None:
                return self.dash.say("no stopped run to resume", "warning")
            args = [a for a in stopped.args if a != "--overwrite"]
            args = args if "--resume" in args else [*args, "--resume"]
            self._start(args, stopped.label, self.run_out, f"{stopped.label}: resuming")
            self.dash.say(f"{stopped.label}: resuming in {self.data.relative(self.run_out)}")

    def poll_run(self) -> None:
        """Progress, new frames and the end of the run (called every POLL_SECONDS)."""
        job = self.run_job
        if job is None:
            return
        s = self.state
        s.run_progress = 100.0 * job.progress
        done = not job.running
        if self.run_out is not None and (self.run_out / "diagnostics.csv").exists():
            self.grown(self.run_out, final=done)
        if not done:
            s.run_status = job.summary
            return
        self.run_job = None
        s.run_busy = False
        self.dash.list_folders()
        status = job.status
        if status == "done":
            n = read_run(self.run_out).n_frames
            s.run_status = f"{job.label}: done, {n} frames"
            self.dash.say(f"{job.label}: done, {n} frames in "
                          f"{self.data.relative(self.run_out)}", "success")
        elif status == "stopped" or (status == "output failed" and
                                     (self.run_out / "checkpoint.h5").is_file()):
            self.stopped_job, s.can_resume = job, True      # a full disk: Resume once freed
            s.run_status = f"{job.label}: {status}"
            said = f"{job.label}: {job.message}" if status == "stopped" else job.message
            self.dash.say(f"{said}; press Resume to continue", "warning")
        else:
            s.run_status = f"{job.label}: {status}"
            self.dash.say(job.message or f"{job.label}: {status}", "error")

    def grown(self, out: Path, final: bool) -> None:
        """The run into ``out`` wrote frames: show the newest while it runs (unless playing or
        looking at an earlier frame); at its end, reload and keep the frame shown (no jump
        back to the first)."""
        if self.following != out:
            return
        data = read_run(out)
        if data.n_frames == 0:
            return
        dash, view, s = self.dash, self.dash.view, self.state
        if view.data is None or view.data.path != out:
            dash._open(out, quiet=True, frame="last", scene=False)
            return
        if data.n_frames == view.series.n_frames and not final:
            return
        newest = not s.playing and view.series.index == view.series.n_frames - 1
        view.open(data, s.field, bool(s.tube), reframe=False)
        if dash.compare.view.series is not None:
            dash.compare.restyle()                   # the union of the ranges grew
        s.n_frames = data.n_frames
        dash._downloads(data)
        dash._refresh_plot(force=final)
        dash._show(data.n_frames - 1 if newest else view.series.index)
        if final:
            self.following = None

    # --- movies --------------------------------------------------------------------------------
    def make_movie(self) -> None:
        """Render the series shown into ``DIR/<name>.mp4`` with ``filvtk render``."""
        view = self.dash.view
        with self.state:
            if view.series is None:
                return self.dash.say("nothing to render: open an output folder first",
                                     "warning")
            if self.movie_job is not None and self.movie_job.running:
                return self.dash.say("a movie is already being made", "warning")
            data = view.series.data
            self.movie_path = render.default_movie_path(data)
            args = ["render", str(data.path), "--movie", str(self.movie_path), "--field",
                    view.series.field]
            if not view.series.tube:
                args.append("--centerline")
            self.movie_job = Job(args, self.movie_path.name)
            s = self.state
            s.movie_busy, s.movie_progress, s.movie_url = True, 0.0, ""
            self.dash.say(f"making {self.data.relative(self.movie_path)}")

    def poll_movie(self) -> None:
        job = self.movie_job
        if job is None:
            return
        s = self.state
        s.movie_progress = 100.0 * job.progress
        if job.running:
            return
        self.movie_job = None
        s.movie_busy = False
        shown = self.dash.view.data
        if job.status == "done" and self.movie_path is not None and self.movie_path.exists():
            if shown is not None and shown.path == self.movie_path.parent:
                self.dash.offer_movie(self.movie_path)
            self.dash.say(f"{self.data.relative(self.movie_path)} is ready", "success")
        else:
            self.dash.say(job.message or f"movie: {job.status}", "error")

    def shutdown(self) -> None:
        """Stop the jobs this server started."""
        for job in (self.run_job, self.movie_job):
            if job is not None:
                job.cancel()
