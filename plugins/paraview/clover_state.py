"""Run the clover rod in ParaView: tubes coloured by twist, saved as a screenshot.

A pvpython script (the screenshot needs an X display; headless, use Xvfb)::

    xvfb-run -a -s "-screen 0 1280x1024x24" pvpython plugins/paraview/clover_state.py \\
        [--scene examples/clover.toml] [--time T] [--end T] [--out clover.png] [--state S.pvsm]

It loads the filvtk plugin next to this file, creates the "filvtk Simulation" source for the
scene, computes up to ``--time`` (default: the scene's end; ``--end`` shortens the run), shows
the tube surface coloured by ``twist`` and saves the picture (and, with ``--state``, a ParaView
state to open in the GUI once the plugin is loaded).  Runtime: pvpython start-up (about a
second) plus the simulation up to that time.

When ParaView loads every ``.py`` of this folder as a plugin (``PV_PLUGIN_PATH``) this file
does nothing: it only runs as a script.
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLUGIN = HERE / "filvtk_plugin.py"
CLOVER = HERE.parents[1] / "examples" / "clover.toml"


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=str(CLOVER), help="scene file (default: %(default)s)")
    parser.add_argument("--time", type=float, default=None,
                        help="simulated time to show (default: the end)")
    parser.add_argument("--end", type=float, default=0.0,
                        help="override time.end (default: the scene's)")
    parser.add_argument("--out", default="clover.png", help="screenshot (default: %(default)s)")
    parser.add_argument("--state", default=None, help="also save a ParaView state (.pvsm)")
    parser.add_argument("--size", type=int, nargs=2, default=(1280, 960), metavar=("W", "H"))
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    if not hasattr(inspect, "getargspec"):       # Debian's ParaView 5.11 with Python 3.11
        inspect.getargspec = inspect.getfullargspec
    from paraview import simple

    simple.LoadPlugin(str(PLUGIN), ns=vars(simple))
    source = simple.filvtkSimulation(SceneFile=str(Path(args.scene).resolve()),
                                     EndTime=args.end, Tube=1)
    source.UpdatePipelineInformation()
    times = list(source.TimestepValues)
    if not times:
        print(f"clover_state: no output times for {args.scene} (see the error above)")
        return 2
    time = times[-1] if args.time is None else args.time
    source.UpdatePipeline(time)

    view = simple.GetActiveViewOrCreate("RenderView")
    view.ViewSize = list(args.size)
    view.ViewTime = time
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
    simple.SaveScreenshot(args.out, view, ImageResolution=list(args.size))
    print(f"clover_state: {args.out} (t = {time:.6g})")
    if args.state:
        simple.SaveState(args.state)
    return 0


if __name__ == "__main__":
    # sys.exit after rendering makes Debian's pvpython fail its X teardown (GLXBadContext,
    # exit status 1): exit explicitly only on failure
    status = main()
    if status:
        raise SystemExit(status)
