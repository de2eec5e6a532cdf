"""Run the clover rod in ParaView: tubes coloured by twist, saved as a screenshot.

A pvpython script (the screenshot needs an X display; headless, use Xvfb)::

    xvfb-run -a -s "-screen 0 1280x1024x24" pvpython \\
        plugins/paraview/filvtk_paraview/clover_state.py [--scene examples/clover.toml] \\
        [--time T] [--end T] [--out clover.png] [--state S.pvsm]

It loads the filvtk plugin (``plugins/paraview/filvtk_plugin.py``), creates the "filvtk
Simulation" source for the scene, computes up to ``--time`` (default: the scene's end;
``--end`` shortens the run), shows the tube surface coloured by ``twist`` with the animation
at that time, and saves the picture (``--no-picture``: none; no X display needed then) and,
with ``--state``, a ParaView state that reopens at that time with the scene's time steps
(load the plugin first: ``PV_PLUGIN_PATH=plugins/paraview``).  Runtime: pvpython start-up (about
a second) plus the simulation up to that time.
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLUGIN = HERE.parent / "filvtk_plugin.py"
CLOVER = HERE.parents[2] / "examples" / "clover.toml"


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=str(CLOVER), help="scene file (default: %(default)s)")
    parser.add_argument("--time", type=float, default=None,
                        help="simulated time to show (default: the end)")
    parser.add_argument("--end", type=float, default=None,
                        help="override time.end (default: the scene's)")
    parser.add_argument("--out", default="clover.png", help="screenshot (default: %(default)s)")
    parser.add_argument("--no-picture", action="store_true",
                        help="no screenshot (then no X display is needed)")
    parser.add_argument("--state", default=None, help="also save a ParaView state (.pvsm)")
    parser.add_argument("--size", type=int, nargs=2, default=(1280, 960), metavar=("W", "H"))
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if not hasattr(inspect, "getargspec"):       # Debian's ParaView 5.11 with Python 3.11
        inspect.getargspec = inspect.getfullargspec
    from paraview import simple

    simple.LoadPlugin(str(PLUGIN), ns=vars(simple))
    shorter = {"EndTime": args.end} if args.end else {}
    source = simple.filvtkSimulation(SceneFile=str(Path(args.scene).resolve()), Tube=1,
                                     **shorter)
    source.UpdatePipelineInformation()
    times = list(source.TimestepValues)
    if not times:
        print(f"clover_state: no output times for {args.scene} (see the error above)")
        return 2
    time = times[-1] if args.time is None else args.time
    animation = simple.GetAnimationScene()        # the toolbar's time steps: the source's,
    animation.UpdateAnimationUsingDataTimeSteps()   # saved with the state
    animation.AnimationTime = time                # also moves the views' time

    view = simple.GetActiveViewOrCreate("RenderView")
    view.ViewSize = list(args.size)
    view.OrientationAxesVisibility = 1
    display = simple.Show(source, view)
    simple.ColorBy(display, ("POINTS", "twist"))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    label = simple.Text(Text=f"{Path(args.scene).stem}   t = {time:.4g}")
    simple.Show(label, view).FontSize = 14
    view.ResetCamera()
    view.GetActiveCamera().Elevation(35.0)
    view.ResetCamera()
    if not args.no_picture:
        simple.SaveScreenshot(args.out, view, ImageResolution=list(args.size))
    print(f"clover_state: {'no picture' if args.no_picture else args.out} (t = {time:.6g})")
    if args.state:
        simple.SaveState(args.state)
    return 0


if __name__ == "__main__":
    # sys.exit after rendering makes Debian's pvpython fail its X teardown (GLXBadContext,
    # exit status 1): exit explicitly only on failure
    status = main()
    if status:
        raise SystemExit(status)
