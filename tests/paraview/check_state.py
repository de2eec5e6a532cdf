"""pvpython (plugin from PV_PLUGIN_PATH): load a saved state and report where it reopened.

    pvpython check_state.py --state S.pvsm --out STEM

Records the animation time, the time keeper's time steps, the view's time, the source's time
steps and End Time, and the data time after the view updates (what it shows).
"""

from __future__ import annotations

import argparse

from pvhelpers import save


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--state", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    from paraview import simple

    simple.LoadState(args.state)
    source = simple.FindSource("filvtkSimulation1")
    view = simple.GetActiveView()
    scalars = {"animation_time": simple.GetAnimationScene().AnimationTime,
               "timekeeper_values": list(simple.GetTimeKeeper().TimestepValues),
               "view_time": view.ViewTime, "source_values": list(source.TimestepValues),
               "end_time": source.EndTime}
    view.Update()
    scalars["data_time"] = source.GetDataInformation().DataInformation.GetTime()
    save(args.out, {}, scalars)


if __name__ == "__main__":
    main()
