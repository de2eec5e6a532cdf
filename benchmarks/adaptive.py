"""Adaptive time steps against fixed ones: steps, wall time and error of the three targets of
docs/accuracy.md ("Adaptive steps").

    python benchmarks/adaptive.py [thesis] [clover] [pair] [--tolerances 1e-4,1e-6] [--out DIR]

- thesis: the thesis curve's length L(1.2) (examples/thesis_curve.toml, k1k2w, N = 256):
  time.dt = "auto" with SBDF4 against fixed-step SBDF4 at 1.2/n, n = 300 .. 2400 (dt divides
  output.every = 0.02, as a run needs: n a multiple of 60); reference fixed SBDF4 at n = 19200;
- clover: the clover's final writhe Wr(12) (examples/clover.toml, SBDF3): adaptive against the
  example's fixed step (9600 steps), the reference;
- pair: the vortex pair's collapse time (first time max kappa = 5, as in the accuracy study;
  examples/vortex_pair.toml at N = 256): adaptive SBDF2 against fixed-step CNLF at
  dt = 1.5625e-4 (the reference) and the example's dt = 1.25e-3.

Wall times are of the stepping alone on a shared machine (compare within one run only).
Writes DIR/adaptive.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from filvtk import Simulation, load_scene
from filvtk.bench.models import KAPPA_COLLAPSE, CurvatureProbe
from filvtk.errors import RunEnded, UnstableRun

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CHECK = 8                     # model checks every CHECK steps, as a run does


def march(scene, probe=None) -> dict:
    """Run ``scene`` to its end step by step (model checks every CHECK steps); the result:
    steps, wall seconds, status, the simulation (for its final state) and the stepper's
    rejected steps and restarts (adaptive runs)."""
    sim = Simulation(scene, progress=False)
    st, model = sim.stepper, sim.model
    status, wall = "done", 0.0
    adaptive = scene.adaptive
    if adaptive:
        st.t_stop = scene.end
    with np.errstate(all="ignore"):
        try:
            while (st.t < scene.end) if adaptive else (st.nsteps < sim.total_steps):
                t0 = time.perf_counter()
                st.step()
                if st.nsteps % CHECK == 0:
                    model.check(sim.time, st.u, sim.current_dt)
                wall += time.perf_counter() - t0
                if probe is not None:
                    probe(sim)
        except RunEnded as end:
            status = f"ended: {end}"
        except UnstableRun as err:
            status = f"unstable: {err}"
    return {"sim": sim, "steps": st.nsteps, "wall": wall, "status": status,
            "rejected": getattr(st, "rejected", 0), "restarts": getattr(st, "restarts", 0)}


def _row(label: str, run: dict, value: float, ref: float) -> dict:
    row = {"run": label, "steps": run["steps"], "rejected": run["rejected"],
           "restarts": run["restarts"], "wall": round(run["wall"], 3), "value": value,
           "error": abs(value - ref) if math.isfinite(value) else math.inf,
           "status": run["status"]}
    print(f"  {label:28s} steps {row['steps']:6d} (rejected {row['rejected']:4d}, restarts "
          f"{row['restarts']:3d})  wall {row['wall']:7.2f} s  value {value:.10g}  error "
          f"{row['error']:.2e}  {run['status'][:60]}", flush=True)
    return row


def _auto(tol: float, **extra) -> dict:
    return {"time.dt": "auto", "time.tolerance": tol, **extra}


def thesis(tolerances) -> dict:
    """L(1.2) of the thesis curve."""
    def length(over: dict) -> tuple[dict, float]:
        run = march(load_scene(EXAMPLES / "thesis_curve.toml",
                               overrides={"time.end": 1.2, "output.every": 0.02, **over}))
        return run, float(run["sim"].frame().diagnostics["length"][0])
    _, ref = length({"time.dt": 1.2 / 19200, "output.every": 1.2})
    print(f"thesis curve: L(1.2) reference {ref:.12g} (fixed SBDF4, 19200 steps)")
    rows = [_row(f"fixed sbdf4 n={n}", *length({"time.dt": 0.02 / (n // 60)}), ref)
            for n in (300, 600, 660, 720, 1200, 2400)]
    rows += [_row(f"auto tol={tol:g}", *length(_auto(tol)), ref) for tol in tolerances]
    return {"quantity": "L(1.2)", "reference": ref, "runs": rows}


def clover(tolerances) -> dict:
    """Final writhe of the clover."""
    def writhe(over: dict) -> tuple[dict, float]:
        run = march(load_scene(EXAMPLES / "clover.toml", overrides=over))
        return run, float(run["sim"].frame().diagnostics["writhe"])
    run, ref = writhe({})
    print(f"clover: Wr(12) reference {ref:.12g} (fixed SBDF3, dt = 1.25e-3)")
    rows = [_row("fixed sbdf3 dt=1.25e-3", run, ref, ref)]
    rows += [_row(f"auto tol={tol:g}", *writhe(_auto(tol)), ref) for tol in tolerances]
    return {"quantity": "Wr(12)", "reference": ref, "runs": rows}


def pair(tolerances) -> dict:
    """Collapse time of the vortex pair (N = 256)."""
    def collapse(over: dict) -> tuple[dict, float]:
        probe = CurvatureProbe()
        run = march(load_scene(EXAMPLES / "vortex_pair.toml",
                               overrides={"grid.points": 256, **over}), probe)
        return run, probe.crossing(KAPPA_COLLAPSE)
    run, ref = collapse({"time.dt": 1.5625e-4, "output.every": 0.8})
    print(f"vortex pair: collapse time reference {ref:.10g} (fixed CNLF, dt = 1.5625e-4)")
    rows = [_row("fixed cnlf dt=1.5625e-4", run, ref, ref),
            _row("fixed cnlf dt=1.25e-3", *collapse({"output.every": 0.8}), ref)]
    rows += [_row(f"auto sbdf2 tol={tol:g}", *collapse(_auto(tol, **{"time.scheme": "sbdf2"})),
                  ref) for tol in tolerances]
    return {"quantity": "collapse time", "reference": ref, "runs": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=["thesis", "clover", "pair"])
    ap.add_argument("--tolerances", default="1e-2,1e-3,1e-4,1e-5,1e-6,1e-7,1e-8")
    ap.add_argument("--out", default=".")
    args = ap.parse_args(argv)
    tolerances = [float(x) for x in args.tolerances.split(",")]
    cases = {"thesis": thesis, "clover": clover, "pair": pair}
    result = {name: cases[name](tolerances) for name in args.cases}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "adaptive.json").write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
