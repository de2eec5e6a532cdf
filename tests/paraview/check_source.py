"""pvbatch: drive the "filvtk Simulation" source like the animation toolbar does, record it all.

    pvbatch check_source.py --scene S --end E --every D --times T... --back T... --out STEM

Forward through ``--times``, back through ``--back`` (cached), then with the tube, then with a
doubled output interval (a property change); after each update, the fetched outputs (both
ports), the counters ``FramesComputed``/``RunsStarted`` and the progress events.
"""

from __future__ import annotations

import argparse

from pvhelpers import info, paraview_simple, polydata_arrays, save, table_arrays


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scene", required=True)
    parser.add_argument("--end", type=float, required=True)
    parser.add_argument("--every", type=float, required=True)
    parser.add_argument("--times", type=float, nargs="+", required=True)
    parser.add_argument("--back", type=float, nargs="+", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    simple = paraview_simple()
    src = simple.filvtkSimulation(SceneFile=args.scene, EndTime=args.end,
                                  OutputInterval=args.every, Tube=0)
    src.UpdatePipelineInformation()
    animation = simple.GetAnimationScene()
    animation.UpdateAnimationUsingDataTimeSteps()
    scalars = {"timestep_values": list(src.TimestepValues),
               "timekeeper_values": list(simple.GetTimeKeeper().TimestepValues),
               "data_time": [], "frames": [], "runs": [], "progress_events": []}
    arrays: dict = {}
    progress: list[float] = []
    algorithm = src.GetClientSideObject()
    algorithm.AddObserver("ProgressEvent", lambda obj, _: progress.append(obj.GetProgress()))

    def update(label: str, time: float) -> None:
        progress.clear()
        src.UpdatePipeline(time)
        arrays.update(polydata_arrays(simple.servermanager.Fetch(src), f"{label}/"))
        arrays.update(table_arrays(simple.servermanager.Fetch(src, idx=1), f"{label}/table/"))
        scalars["data_time"].append(src.GetDataInformation().DataInformation.GetTime())
        scalars["frames"].append(info(src, "FramesComputed")[0])
        scalars["runs"].append(info(src, "RunsStarted")[0])
        scalars["progress_events"].append(list(progress))

    for i, time in enumerate(args.times):
        update(f"fwd{i}", time)
    for i, time in enumerate(args.back):
        update(f"back{i}", time)
    src.Tube = 1
    update("tube", args.times[-1])
    src.Tube = 0
    src.OutputInterval = 2 * args.every
    src.UpdatePipelineInformation()
    scalars["timestep_values_changed"] = list(src.TimestepValues)
    update("changed", args.times[-1])
    save(args.out, arrays, scalars)


if __name__ == "__main__":
    main()
