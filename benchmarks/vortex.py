"""Speed of the vortex-filament model; prints one JSON document.

* ``pair``: steps per second of the thesis's anti-parallel pair (examples/vortex_pair.toml,
  N = 1024, CNLF, kmd interaction): the bare time stepping, and a whole run through
  ``Simulation.frames()`` (frames every 8 steps, collapse checks included).  Target: >= 500
  steps/s for the bare stepping.
* ``biot_savart``: the cost of one evaluation of the desingularized Biot-Savart velocity
  against N, for the z-periodic pair (images) and for one closed ring, with the steps per
  second of the model using it.  Algorithm: direct summation, the kernel factored into BLAS
  products (u_i = (G A)_i x x_i - (G (A x X))_i - ...), O((nf N)^2) per image: 3 windowed
  images at full resolution for z-periodic filaments (1 for closed ones), the images
  2..8 on a 64-point subgrid (O((nf 64)^2) each), straight-line tails beyond (O(nf^2 N)).
  Expect the time to grow like N^2 once N >~ 256.

Usage: ``python benchmarks/vortex.py [--quick]`` (``--quick``: fewer steps and sizes, ~10 s).
Runtime: about a minute.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from filvtk.effects.biot_savart import BiotSavart  # noqa: E402
from filvtk.scene import load_scene, scene_from_dict  # noqa: E402
from filvtk.simulation import Simulation, build_model  # noqa: E402
from filvtk.spectral import backend  # noqa: E402
from filvtk.timesteppers import Stepper  # noqa: E402

PAIR = ROOT / "examples" / "vortex_pair.toml"


def steps_per_second(model, scheme: str, dt: float, steps: int, warmup: int = 4) -> float:
    """Bare stepping rate of a model (start-up steps excluded)."""
    stepper = Stepper(scheme, model, dt, 0.0, model.initial_state())
    for _ in range(warmup):
        stepper.step()
    start = time.perf_counter()
    for _ in range(steps):
        stepper.step()
    return steps / (time.perf_counter() - start)


def bench_pair(steps: int, end: float) -> dict:
    scene = load_scene(PAIR)
    bare = steps_per_second(build_model(scene), scene.scheme, scene.dt, steps)
    run_scene = load_scene(PAIR, overrides={"time.end": end})
    sim = Simulation(run_scene, progress=False)
    start = time.perf_counter()
    frames = sum(1 for _ in sim.frames())
    wall = time.perf_counter() - start
    return {"N": scene.points, "filaments": len(scene.filaments), "scheme": scene.scheme,
            "dt": scene.dt, "steps_per_second": round(bare, 1),
            "run": {"end": end, "steps": sim.step, "frames": frames,
                    "steps_per_second": round(sim.step / wall, 1)},
            "target_steps_per_second": 500}


def _helix_pair_scene(n: int) -> dict:
    def fil(cx, gamma):
        return {"shape": "helix", "periodic": True, "radius": 0.3, "pitch": 2 * np.pi,
                "center": [cx, 0.0, 0.0], "circulation": gamma}

    return {"model": "vortex", "grid": {"points": n}, "time": {"dt": 0.00125, "end": 1.0},
            "filament": [fil(-0.5, 1.0), fil(0.5, -1.0)],
            "effects": {"interaction": "biot_savart"}, "physics": {"core_size": 0.05}}


def _ring_scene(n: int) -> dict:
    return {"model": "vortex", "grid": {"points": n}, "time": {"dt": 0.01, "end": 1.0},
            "filament": [{"shape": "circle", "radius": 1.0, "circulation": 1.0}],
            "effects": {"interaction": "biot_savart"}, "physics": {"core_size": 0.05}}


def _time_call(fn, args: tuple, repeats: int) -> float:
    """Best wall time of fn(*args) over ``repeats`` calls (after one warm-up call)."""
    fn(*args)
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - start)
    return best


def bench_biot_savart(sizes, steps: int) -> list[dict]:
    rows = []
    for kind, make in (("periodic pair", _helix_pair_scene), ("closed ring", _ring_scene)):
        for n in sizes:
            scene = scene_from_dict(make(n))
            model = build_model(scene)
            bs: BiotSavart = model.interaction
            rec = model.curves(model.u0)
            X = np.stack([r.X for r in rec])
            frames = np.stack([r.frame for r in rec])
            T = frames[:, :, 0]
            kb = np.zeros_like(X)
            lengths = model.u0[model.layout["L"]].real
            per_call = _time_call(bs.induced_velocity, (X, T, kb, lengths),
                                  repeats=3 if n >= 512 else 10)
            rate = steps_per_second(model, scene.scheme, scene.dt, max(2, steps * 64 // n))
            rows.append({"case": kind, "N": n, "filaments": len(scene.filaments),
                         "ms_per_evaluation": round(1e3 * per_call, 3),
                         "steps_per_second": round(rate, 2)})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and sizes")
    args = parser.parse_args(argv)
    sizes = (64, 128, 256) if args.quick else (64, 128, 256, 512, 1024)
    result = {
        "benchmark": "vortex",
        "python": platform.python_version(), "numpy": np.__version__, "fft": backend(),
        "pair": bench_pair(steps=100 if args.quick else 400, end=0.1 if args.quick else 0.5),
        "biot_savart": {
            "algorithm": "direct summation, BLAS-factored kernel; O((nf N)^2) per near image "
                         "(3 windowed images z-periodic, 1 closed), far images 2..8 on a "
                         "64-point subgrid, straight-line tails beyond",
            "complexity": "O(N^2)",
            "rows": bench_biot_savart(sizes, steps=4 if args.quick else 16),
        },
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
