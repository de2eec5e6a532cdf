"""pvpython: abort the "filvtk Simulation" source in mid-computation, as ParaView's abort does
(``SetAbortExecute(1)`` from a progress observer), then update again; record it all.

    pvpython check_abort.py --scene S --end E --every D --abort-at F --before B --out STEM

The first update asks for the end time E and is aborted once the progress reaches F; then, as
the animation toolbar would, the time B and E again: they continue from where it stopped.
(Asking for E again at once does not execute the source: VTK's pipeline does not repeat a
request it has just answered, so the view after an abort does not restart the computation.)
"""

from __future__ import annotations

import argparse

from pvhelpers import info, paraview_simple, polydata_arrays, save


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scene", required=True)
    parser.add_argument("--end", type=float, required=True)
    parser.add_argument("--every", type=float, required=True)
    parser.add_argument("--abort-at", type=float, required=True)
    parser.add_argument("--before", type=float, required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    simple = paraview_simple()
    src = simple.filvtkSimulation(SceneFile=args.scene, EndTime=args.end,
                                  OutputInterval=args.every, Tube=0)
    src.UpdatePipelineInformation()
    algorithm = src.GetClientSideObject()
    progress: list[float] = []
    aborting = {"on": True, "at": None}

    def observe(obj, _event):
        progress.append(obj.GetProgress())
        if aborting["on"] and aborting["at"] is None and obj.GetProgress() >= args.abort_at:
            aborting["at"] = obj.GetProgress()
            obj.SetAbortExecute(1)

    algorithm.AddObserver("ProgressEvent", observe)
    scalars: dict = {"updates": []}
    arrays: dict = {}
    for label, time in (("aborted", args.end), ("again", args.end), ("before", args.before),
                        ("end", args.end)):
        progress.clear()
        src.UpdatePipeline(time)
        arrays.update(polydata_arrays(simple.servermanager.Fetch(src), f"{label}/"))
        scalars["updates"].append({
            "progress": list(progress), "abort_at": aborting["at"],
            "data_time": src.GetDataInformation().DataInformation.GetTime(),
            "frames": info(src, "FramesComputed")[0], "runs": info(src, "RunsStarted")[0],
            "simulated_time": info(src, "SimulatedTime")[0]})
        aborting["on"] = False
    save(args.out, arrays, scalars)


if __name__ == "__main__":
    main()
