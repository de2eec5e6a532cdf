"""pvpython: the source's generated properties follow the scene file; a longer End Time
continues the run.

    pvpython check_properties.py --clover C --plectoneme P --vortex V --end E --every D --out STEM

Records the raw element lists of every scene property and the ``SceneValues`` report:
created with the clover; after setting ContactStiffness and choosing the plectoneme; after
choosing the vortex pair; and then, on a second source of the clover (no tube), the frames
computed up to E - 2D, after raising End Time to E (with the fetched centerline at E), and
after lowering it to E - D.
"""

from __future__ import annotations

import argparse
import json

from pvhelpers import info, paraview_simple, polydata_arrays, save


def elements(source, names: list[str]) -> dict:
    out = {}
    for name in names:
        prop = source.SMProxy.GetProperty(name)
        out[name] = [prop.GetElement(i) for i in range(prop.GetNumberOfElements())]
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    for name in ("clover", "plectoneme", "vortex", "out"):
        parser.add_argument(f"--{name}", required=True)
    parser.add_argument("--end", type=float, required=True)
    parser.add_argument("--every", type=float, required=True)
    args = parser.parse_args()

    simple = paraview_simple()
    src = simple.filvtkSimulation(SceneFile=args.clover)
    names, it = [], src.SMProxy.NewPropertyIterator()
    it.Begin()
    while not it.IsAtEnd():
        names.append(it.GetKey())
        it.Next()
    scene_names = [n for n in names if src.SMProxy.GetProperty(n).IsA("vtkSMVectorProperty")
                   and not src.SMProxy.GetProperty(n).GetInformationOnly()
                   and n not in ("SceneFile", "Tube")]
    scalars: dict = {"names": names, "tube": src.Tube[0] if hasattr(src.Tube, "__getitem__")
                     else src.Tube}

    def record(label: str) -> None:
        scalars[label] = {"values": elements(src, scene_names),
                          "report": json.loads(info(src, "SceneValues")[0])}

    record("clover")
    src.ContactStiffness = 50.0
    src.SceneFile = args.plectoneme
    src.UpdatePipelineInformation()
    record("plectoneme")
    src.SceneFile = args.vortex
    src.UpdatePipelineInformation()
    record("vortex")

    ext = simple.filvtkSimulation(SceneFile=args.clover, EndTime=args.end - 2 * args.every,
                                  OutputInterval=args.every, Tube=0)
    steps = []
    arrays: dict = {}
    for label, end in (("shorter", args.end - 2 * args.every), ("longer", args.end),
                       ("lowered", args.end - args.every)):
        ext.EndTime = end
        ext.UpdatePipelineInformation()
        ext.UpdatePipeline(end)
        if label == "longer":
            arrays.update(polydata_arrays(simple.servermanager.Fetch(ext), f"{label}/"))
        steps.append({"label": label, "times": list(ext.TimestepValues),
                      "frames": info(ext, "FramesComputed")[0],
                      "runs": info(ext, "RunsStarted")[0],
                      "data_time": ext.GetDataInformation().DataInformation.GetTime()})
    scalars["extension"] = steps
    save(args.out, arrays, scalars)


if __name__ == "__main__":
    main()
