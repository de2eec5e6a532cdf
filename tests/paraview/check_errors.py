"""pvpython: feed one "filvtk Simulation" source bad scenes and bad values, then a good one.

    pvpython check_errors.py --cases CASES.json --out STEM

CASES.json is a list of ``[name, {property: value}, time]``; each case gets a new source (as
from the Sources menu: no scene file yet), but the case named ``recovered`` and those named
``then_...`` reuse the one before (its run, extended or restarted); ``@@case NAME`` is written
to stderr so that the messages of each case can be told apart.  Records, per case, the size of
both outputs and their time.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pvhelpers import paraview_simple, save


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cases", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    simple = paraview_simple()
    results = {}
    for name, props, time in json.loads(Path(args.cases).read_text()):
        print(f"@@case {name}", file=sys.stderr, flush=True)
        if name != "recovered" and not name.startswith("then_"):
            src = simple.filvtkSimulation(Tube=0)
        for prop, value in props.items():
            setattr(src, prop, value)
        src.UpdatePipelineInformation()
        src.UpdatePipeline(time)
        poly = simple.servermanager.Fetch(src)
        table = simple.servermanager.Fetch(src, idx=1)
        time_value = poly.GetFieldData().GetArray("TimeValue")
        results[name] = {"points": poly.GetNumberOfPoints(), "rows": table.GetNumberOfRows(),
                         "time": time_value.GetValue(0) if time_value else None,
                         "steps": list(src.TimestepValues)}
    print("@@end", file=sys.stderr, flush=True)
    save(args.out, {}, results)


if __name__ == "__main__":
    main()
