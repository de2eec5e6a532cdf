"""The ``filvtk`` command line (interface section 2).

Exit codes: 0 success, 2 bad input (one line on stderr, no traceback), 3 unstable run (or a
frame that breaks the model's invariants), 4 the output could not be written (a full disk, a
permission, an I/O error, the background writer died: one line naming the file and the error),
130 stopped by SIGINT/SIGTERM (``run``: cleanly, between steps, with a checkpoint) or
interrupted (``render`` takes SIGTERM as SIGINT: the movie's temporary file goes).
``--events`` writes one JSON line per event (:class:`filvtk.events.EventStream`).
``filvtk sweep``: 0 when every point ran (each point's own outcome is in sweep.csv), 1 when
dask.distributed is missing.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from pathlib import Path

from .errors import OutputError, SceneError, UnstableRun

EXIT_BAD_INPUT, EXIT_UNSTABLE, EXIT_OUTPUT, EXIT_INTERRUPTED = 2, 3, 4, 130
EXIT_BROKEN_PIPE = 141                   # 128 + SIGPIPE: stdout closed by its reader


def _load(args):
    from .scene import load_scene, parse_overrides

    return load_scene(args.scene, overrides=parse_overrides(getattr(args, "set", None) or []))


def _events(args):
    """The EventStream of ``--events`` (None without it)."""
    from .events import EventStream

    if not getattr(args, "events", None):
        return None
    try:
        return EventStream.open(args.events)
    except OSError as err:
        raise SceneError(f"cannot write the events ({err.strerror or err}); give '-' "
                         "(stdout), an open file descriptor or a file", key="--events",
                         value=args.events) from None


def _ended(events, status: str, code: int, message: str = "", **fields) -> int:
    if events is not None:
        events.end(status, code, message, **fields)
    return code


def _with_events(body, args) -> int:
    """``body(args, events)`` with ``--events``' end line for every way it can end."""
    events = _events(args)
    try:
        return body(args, events)
    except SceneError as err:
        _ended(events, "bad input", EXIT_BAD_INPUT, str(err))
        raise
    except OutputError as err:
        _ended(events, "output failed", EXIT_OUTPUT, str(err))
        raise
    except KeyboardInterrupt:
        _ended(events, "interrupted", EXIT_INTERRUPTED, "interrupted")
        raise
    except Exception as err:
        _ended(events, "failed", 1, f"{type(err).__name__}: {err}")
        raise


def cmd_run(args) -> int:
    return _with_events(_run, args)


def _run(args, events) -> int:
    """``filvtk run``: SIGINT and SIGTERM request a clean stop between steps (exit 130, with
    a checkpoint that ``--resume`` continues); a second one interrupts at once."""
    from .events import StopRequest

    scene = _load(args)
    out = Path(args.out) if args.out else Path("out") / scene.name
    progress = False if args.quiet else (True if args.progress else None)
    if events is not None:
        events.extra = {"name": scene.name, "out": str(out)}
    stop = StopRequest()
    # the background writer, forked inside, inherits the handlers: it outlives a SIGTERM to the
    # process group and writes what the run still sends it; they stay while the run reports,
    # so that a SIGTERM just after the run (its folder complete) ends nothing half-said
    with stop.on_signals(signal.SIGINT, signal.SIGTERM):
        return _run_and_say(args, events, scene, out, progress, stop)


def _run_and_say(args, events, scene, out: Path, progress, stop) -> int:
    """The run of :func:`_run` and its last line (and exit code)."""
    from .simulation import run

    try:
        result = run(scene, out, resume=args.resume, progress=progress,
                     callbacks=[events] if events is not None else (), stop=stop,
                     overwrite=args.overwrite)
    except UnstableRun as err:
        kept = _kept(getattr(err, "output", None), out)
        failed = getattr(err, "output_error", None)
        if isinstance(failed, OutputError):
            message = f"{failed} (the run was also {err}); {kept}"
            print(f"filvtk: {scene.name}: {message}", file=sys.stderr)
            return _ended(events, "output failed", EXIT_OUTPUT, message, time=err.time)
        print(f"filvtk: {scene.name}: {err}; {kept}", file=sys.stderr)
        return _ended(events, "unstable", EXIT_UNSTABLE, str(err), time=err.time)
    except OutputError as err:
        again = "run the same command with --resume to continue" \
            if (out / "checkpoint.h5").is_file() else "there is no checkpoint yet: run again " \
            "with --overwrite"
        message = f"{err}; {_kept(getattr(err, 'output', None), out)}; fix the cause (e.g. " \
                  f"make room) and {again}"
        print(f"filvtk: {scene.name}: {message}", file=sys.stderr)
        return _ended(events, "output failed", EXIT_OUTPUT, message)
    if result.stopped:
        where = (f"stopped by {stop.reason} at t = {result.time:.6g} (step "
                 f"{round(result.time / scene.dt)}), before t = {scene.end:g}")
        print(f"filvtk: {scene.name}: {where}; checkpoint written to {out / 'checkpoint.h5'}: "
              "run the same command with --resume to continue", file=sys.stderr)
        return _ended(events, "stopped", EXIT_INTERRUPTED, where, time=result.time)
    if result.message:
        print(f"filvtk: {scene.name}: stopped at {result.message}", file=sys.stderr)
    if not args.quiet:
        print(f"{scene.name}: {result.frames} frames, {result.steps} steps to t = "
              f"{result.time:.6g} in {result.wall_time:.2f} s ({result.steps_per_second:.0f} "
              f"steps/s) -> {out}", file=sys.stderr)
    return _ended(events, "done", 0, result.message, time=result.time, frames=result.frames)


def _kept(status: dict | None, out: Path) -> str:
    """What the output folder holds, for the last line of a failed run (from the writer's own
    account: never a frame it did not write)."""
    if status is None:                    # the writer died, or the folder was not opened
        return f"what was written stays readable in {out}"
    if not status["frames"]:
        return f"no frame was written to {out}"
    ckpt = status["checkpoint_time"]
    last = (f"the checkpoint at t = {ckpt:.6g}" if ckpt is not None else "no checkpoint")
    frames = status["frames"]
    return (f"{frames} frame{'s' if frames > 1 else ''} up to t = {status['last_time']:.6g} and "
            f"{last} are in {out}")


def cmd_sweep(args) -> int:
    from .scene import parse_overrides
    from .sweeps import sweep
    from .sweeps.engine import MissingDask

    progress = False if args.quiet else (True if args.progress else None)
    try:
        result = sweep(args.sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                       resume=args.resume, overwrite=args.overwrite,
                       overrides=parse_overrides(args.set or []), progress=progress)
    except MissingDask as err:
        print(f"filvtk: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:
        folder = getattr(err, "sweep_folder", None)
        if folder is None:
            print("filvtk: interrupted before the sweep started: nothing was written",
                  file=sys.stderr)
        elif not (folder / "sweep.csv").exists():
            print(f"filvtk: interrupted: the sweep's cluster is closed; no point had finished "
                  f"yet: --resume continues the points in {folder}", file=sys.stderr)
        else:
            print(f"filvtk: interrupted: the sweep's cluster is closed; the points that "
                  f"finished are in {folder / 'sweep.csv'}, --resume continues the others",
                  file=sys.stderr)
        return 130
    if not args.quiet:
        print(result.summary(), file=sys.stderr)
    return 0


def cmd_validate(args) -> int:
    from .simulation import validate

    scene = _load(args)
    validate(scene)
    last = scene.end if scene.adaptive else scene.steps * scene.dt
    end = f"{last:g}" if abs(last - scene.end) <= 1e-9 * scene.end else \
        f"{last:g} (time.end = {scene.end:g} rounded up to whole steps)"
    print(f"{args.scene}: ok ({scene.model}, {len(scene.filaments)} filament(s), "
          f"N = {scene.points}, dt = {scene.dt:g}, t to {end}, {scene.scheme})")
    return 0


def cmd_keys(args) -> int:
    from .keys import PAGE, reference

    text = reference(args.part)
    print(PAGE + text if args.markdown else text)
    return 0


def cmd_info(args) -> int:
    target = Path(args.target)
    if target.is_dir():
        from .output.reader import read_run

        data = read_run(target)
        times = data.times
        if not len(times):
            print(f"{target}: 0 frames (the run wrote none: it was stopped or failed before "
                  "its first frame)")
            return 0
        print(f"{target}: {len(times)} frames, t = {times[0]:g} .. {times[-1]:g}")
        for name, values in data.diagnostics.items():
            if name != "time" and len(values):
                print(f"  {name:>16}: {values[0]:.6g} -> {values[-1]:.6g}")
        return 0
    from .scene import load_scene

    scene = load_scene(target)
    print(scene.to_toml(), end="")
    return 0


def _add_look_options(p) -> None:
    """Colour map, colour range, camera and background of ``filvtk render``."""
    p.add_argument("--cmap", default=None, metavar="NAME",
                   help="matplotlib colour map, e.g. plasma, RdBu_r (default: viridis, or "
                        "coolwarm for a field that changes sign)")
    p.add_argument("--clim", default="series", metavar="SPEC",
                   help="colour range: 'series' (min to max over every frame, the default), "
                        "'frame' (each frame's own), LO,HI (fixed, e.g. -2,2) or percentiles "
                        "of the whole series pLO,pHI (e.g. p2,p98)")
    p.add_argument("--camera", default="iso",
                   help="view: iso (default), front, back, left, right, top, bottom")
    p.add_argument("--azimuth", type=float, default=0.0, metavar="DEG",
                   help="turn the view about the vertical by DEG degrees")
    p.add_argument("--elevation", type=float, default=0.0, metavar="DEG",
                   help="raise the view by DEG degrees")
    p.add_argument("--zoom", type=float, default=1.0, metavar="F",
                   help="F times closer than where every frame fits (default: 1)")
    p.add_argument("--background", default="#4b525d", metavar="COLOUR",
                   help="background colour, a name or #rrggbb (default: #4b525d, a mid grey)")


def cmd_render(args) -> int:
    return _with_events(_render, args)


def _render(args, events) -> int:
    """``filvtk render``: SIGINT and SIGTERM stop it before its next frame, as Ctrl-C does
    (exit 130, "interrupted", the movie's temporary file removed), so that a command killed
    politely does not end where it stands; a second one at once.  A request that the render
    polls: a KeyboardInterrupt raised while VTK calls back into Python is lost there."""
    from .events import StopRequest

    stop = StopRequest()
    with stop.on_signals(signal.SIGINT, signal.SIGTERM):
        return _render_movie(args, events, stop)


def _render_movie(args, events, stop) -> int:
    from .look import Look
    from .movie import parse_size, render_movie

    size = parse_size(args.size)
    look = Look.from_options(args.cmap, args.clim, args.camera, args.azimuth, args.elevation,
                             args.zoom, args.background)
    progress = False if args.quiet else (True if args.progress else None)
    if events is not None:               # the movie's frames as progress lines
        def progress(done, total):
            events.emit("progress", step=done, total=total)
    result = render_movie(args.dir, args.movie, field=args.field, size=size, fps=args.fps,
                          png_every=args.png_every, tube=not args.centerline, progress=progress,
                          look=look, stop=stop)
    _ended(events, "done", 0, str(result.movie), frames=result.frames)
    if not args.quiet:
        stills = f", {len(result.stills)} stills in {result.stills[0].parent}" if result.stills \
            else ""
        print(f"{result.movie}: {result.frames} frames {size[0]}x{size[1]} in "
              f"{result.seconds:.1f} s ({result.seconds_per_frame:.3f} s/frame){stills}",
              file=sys.stderr)
    return 0


def cmd_serve(args) -> int:
    from .app import serve

    return serve(data=args.data, host=args.host, port=args.port, quick=args.quick,
                 token=True if args.token else None)


def cmd_bench(args) -> int:
    """Run the benchmark chosen on the command line; exit code 0 (1: a stability verdict
    failed)."""
    out = Path(args.out)
    try:                                  # the benchmark's files go there: a bad folder now
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        from .output.folder import folder_problem

        raise SceneError(f"cannot make the benchmark's folder ({folder_problem(err)}): give a "
                         "folder", key="--out", value=str(out)) from None
    if args.benchmark == "accuracy":
        from .bench.accuracy import run_from_args
    elif args.benchmark == "stability":
        from .bench.stability import run_from_args
    else:
        from .bench.performance import run_from_args
    return run_from_args(args)


def _add_progress_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--progress", action="store_true",
                   help="show the progress bar even when stderr is not a terminal")
    p.add_argument("--events", metavar="FD|-|FILE",
                   help="write one JSON object per line for each event (start, progress, "
                        "frame, end with status, exit_code and message) to the open file "
                        "descriptor FD, to stdout ('-') or to FILE: for programs that follow "
                        "the command")


def _port(text: str) -> int:
    """A TCP port number for ``--port`` (0: any free port)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number: allowed 0..65535")
    return port


def _folder(text: str) -> str:
    """An --out folder: any path but the empty one (which would silently mean the default)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path: give a folder, or leave --out out for "
                                         "the default out/<name>")
    return text


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line errors of the other bad inputs (exit 2, no usage block)."""

    def error(self, message: str):
        command = self.prog.removeprefix("filvtk").strip()
        self.exit(EXIT_BAD_INPUT, f"filvtk: error: {command + ': ' if command else ''}"
                  f"{message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(
        prog="filvtk",
        description="Simulate 3-D filaments (curvature flow, Kirchhoff rods, vortex filaments) "
                    "with the stiffness-free kappa1-kappa2-omega-L method; VTK output.")
    parser.add_argument("--version", action="version", version=f"filvtk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=_Parser)

    p = sub.add_parser("run", help="run a scene and write its output folder",
                       description="Run SCENE.toml; write centerline/tube .pvd series, state.h5, "
                                   "diagnostics and checkpoints to --out (default out/NAME).")
    p.add_argument("scene", metavar="SCENE.toml")
    p.add_argument("--out", metavar="DIR", type=_folder,
                   help="output folder (default: out/<scene name>)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append",
                   help="override a scene key, VALUE in TOML syntax (e.g. time.dt=0.01); "
                        "repeatable")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="continue from DIR/checkpoint.h5 (exit 2 when there is none), e.g. "
                            "after Ctrl-C (SIGINT or SIGTERM stop the run between steps with a "
                            "checkpoint, exit 130; a second one interrupts at once) or a full "
                            "disk (exit 4); the folder is cut back to the checkpoint's frames")
    again.add_argument("--overwrite", action="store_true",
                       help="replace the run DIR holds (without it a folder that holds a run "
                            "is refused, exit 2)")
    _add_progress_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "sweep", help="run many scenes (a parameter sweep) on dask.distributed",
        description="Run every point of SWEEP.toml (a base scene and lists of values of its "
                    "keys; docs/sweeps.md) as an ordinary run into DIR/points/NNNN/, on a "
                    "local Dask cluster (one worker process per core) or on a running one "
                    "(--scheduler). Every point is validated first. Writes DIR/sweep.toml, "
                    "DIR/sweep.csv and, for two parameters, DIR/phase.png.")
    p.add_argument("sweep", metavar="SWEEP.toml")
    p.add_argument("--out", metavar="DIR", type=_folder,
                   help="sweep folder (default: out/<sweep name>)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="tcp://HOST:PORT of a running Dask scheduler (default: start a local "
                        "cluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local cluster: worker processes (default: one per core; 1 .. 4 per "
                        "core); with --scheduler: wait for N workers before starting (default: "
                        "1); never more than the sweep's points")
    p.add_argument("--set", metavar="KEY=VALUE", action="append",
                   help="override a scene key for every point (e.g. time.end=4); repeatable")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR: finished points are kept, the others "
                        "continue from their checkpoints")
    p.add_argument("--overwrite", action="store_true",
                   help="start again in a DIR that holds a sweep (deletes its points)")
    _add_progress_options(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("validate", help="check a scene without running it",
                       description="Load and validate SCENE.toml (and --set overrides).")
    p.add_argument("scene", metavar="SCENE.toml")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", help="override a scene key")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("keys", help="every scene key, its default and meaning",
                       description="Print the scene keys: all of them (common keys, shapes, "
                                   "each model's and each registered effect's), or those of "
                                   "one model or effect.")
    p.add_argument("part", nargs="?", metavar="MODEL|EFFECT",
                   help="only this model's or effect's keys (e.g. kirchhoff, contact)")
    p.add_argument("--markdown", action="store_true",
                   help="the whole page docs/scenes.md (with its introduction)")
    p.set_defaults(func=cmd_keys)

    p = sub.add_parser("info", help="summary of a scene or of a finished run",
                       description="For a scene file: print the fully resolved scene. For an "
                                   "output folder: times and diagnostics (first -> last).")
    p.add_argument("target", metavar="DIR|SCENE")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser(
        "render", help="off-screen movie (and PNG stills) of an output folder",
        description="Render every frame of the output folder DIR off-screen (EGL/OSMesa, no "
                    "display needed) into an h264 mp4 or an animated GIF: tubes coloured by "
                    "--field (one colour range for the whole series unless --clim says "
                    "otherwise), a scalar bar, the simulated time, a camera framed on all "
                    "frames.")
    p.add_argument("dir", metavar="DIR", help="an output folder of 'filvtk run'")
    p.add_argument("--movie", metavar="FILE.mp4|FILE.gif",
                   help="the movie to write, by its suffix an h264 mp4 or a GIF (default: "
                        "DIR/<scene name>.mp4)")
    p.add_argument("--field", default="curvature",
                   help="point array to colour by (default: curvature), e.g. twist, kappa1, "
                        "arclength; a vector array (contact_force, velocity) by its length")
    p.add_argument("--size", default="1280x720", metavar="WxH",
                   help="picture size in pixels, even numbers (default: 1280x720)")
    p.add_argument("--fps", type=float, default=24.0,
                   help="frames per second: 0.01 to 240 (.mp4), to 50 (.gif); default: 24")
    p.add_argument("--png-every", type=int, default=0, metavar="K",
                   help="also write every K-th frame as DIR/stills/<name>_NNNNNN.png "
                        "(default: 0, none)")
    p.add_argument("--centerline", action="store_true",
                   help="draw the centerlines instead of the tubes")
    _add_look_options(p)
    _add_progress_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser(
        "serve", help="the trame dashboard (run scenes, play them, make movies)",
        description="Serve the filvtk dashboard: pick a bundled example or an output folder "
                    "under --data, run scenes in the background, play the frames in a "
                    "server-rendered 3-D view (no display needed), plot the diagnostics, make "
                    "movies. It reads and writes only inside --data.")
    p.add_argument("--port", type=_port, default=8080,
                   help="TCP port (default: 8080; 0 picks a free one, printed at start)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default: 127.0.0.1, this machine only; 0.0.0.0 "
                        "exposes the dashboard to the network, behind a random access token "
                        "printed in the URL at start)")
    p.add_argument("--token", action="store_true",
                   help="require the access token on a loopback address too")
    p.add_argument("--data", default="out", metavar="DIR",
                   help="the data folder: runs are written to DIR/<scene name>, output "
                        "folders under it are listed (default: ./out, created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="for tests and demos: every run started from the page is cut short "
                        "(time.end capped at 8 output intervals, grid.points at 128)")
    p.set_defaults(func=cmd_serve)

    from .bench.options import add_bench_commands

    p = sub.add_parser(
        "bench", help="benchmarks: accuracy against cost, the stability suite, performance",
        description="Benchmarks (they take minutes; --quick for a short version): 'accuracy "
                    "MODEL' (work-precision of every scheme), 'stability' (the hard cases, "
                    "each with a verdict and a picture), 'performance' (time split of one "
                    "step, speed targets). Results go to --out as JSON and PNG.")
    add_bench_commands(p)
    p.set_defaults(func=cmd_bench)
    return parser


#: options whose value may begin with a minus sign that argparse would take for an option
#: (``--clim -2,2``: "-2,2" is not a number to argparse)
SIGNED_VALUES = ("--clim",)


def _signed_values(argv: list[str]) -> list[str]:
    """``--clim -2,2`` as ``--clim=-2,2`` (a value that begins with "-" and a digit or ".")."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        value = argv[i + 1] if i + 1 < len(argv) else ""
        if arg in SIGNED_VALUES and len(value) > 1 and value[0] == "-" and \
                (value[1].isdigit() or value[1] == "."):
            out.append(f"{arg}={value}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.formatwarning = lambda message, *args, **kw: f"filvtk: warning: {message}\n"
    parser = build_parser()
    args = parser.parse_args(_signed_values(sys.argv[1:] if argv is None else list(argv)))
    try:
        return args.func(args)
    except SceneError as err:
        print(f"filvtk: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OutputError as err:
        print(f"filvtk: error: {err}", file=sys.stderr)
        return EXIT_OUTPUT
    except KeyboardInterrupt:
        print("filvtk: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # stdout's reader went away (`filvtk info | head`): no traceback, and the exit code a
        # shell gives a process that SIGPIPE ends
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def entry() -> None:
    """The ``filvtk`` command (and ``python -m filvtk``): :func:`main`, its exit handlers, then
    the end of the process without the interpreter's teardown, which after a compiled run
    only frees memory, for 0.15-0.2 s (every command has closed its files, and joined its
    writer process, before it returns).  A process with other threads alive (a sweep's
    cluster; tqdm's monitor of the progress bar does not count) ends the usual way, after
    them."""
    code = main()
    from .events import other_threads

    if other_threads():
        sys.exit(code)
    import atexit
    import os

    atexit._run_exitfuncs()               # what sys.exit would run: e.g. multiprocessing's
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
