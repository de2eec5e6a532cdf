"""The speed targets of the curve models (issue 18), each also as a ratio to an FFT yardstick.

Measured in one process, interleaved, so that the machine's drift hits every figure alike:

- ``yardstick``: one 256-point complex FFT round trip, ``numpy.fft.ifft(numpy.fft.fft(x))``
  (numpy's own FFT, whatever filvtk uses, so that the yardstick does not move with filvtk);
- ``curvature_flow``: microseconds per step of examples/thesis_curve.toml (N = 256, SBDF4),
  the stepper with its stability checks (``Simulation.advance``), a quarter into the run;
- ``vortex_pair``: the same for examples/vortex_pair.toml (N = 1024, CNLF, KMD);
- ``clover``: the same for examples/clover.toml (N = 256, SBDF3, in self-contact at t = 3);
- ``biot_savart``: one evaluation of the full Biot-Savart velocity of a closed ring,
  N = 4096 (``BiotSavart.induced_velocity``);
- ``vortex_pair_run``, ``clover_run`` (not with ``--quick``): ``filvtk.run`` of the whole
  example with its output into a temporary folder, set-up included.

Every figure is the median over ``--rounds`` rounds (each round times every case once, in
turn) with its min and max; ``cpu_ratio_to_yardstick`` is the median of the per-round
ratios to the yardstick measured in the same round, in process CPU time (a loaded machine
stretches wall time much more than CPU time).  The first round, which pays numba's compiling or
loading of its cache when numba is used, is reported on its own (``first``) and not in the
medians.  Targets: curvature flow >= 50 000 steps/s, vortex pair >= 3000 steps/s and its run
<= 0.6 s, Biot-Savart >= 5x faster than before issue 18, the clover <= 100 us a step in contact
and its run <= 1.5 s.

    python benchmarks/targets.py [--rounds 7] [--quick]

Prints one JSON document.  Runtime: about a minute (--quick: 20 s).  Run it with
``PYTHONPATH`` at another source tree to measure that tree under the same yardstick.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def yardstick(repeats: int = 2000) -> tuple[float, float]:
    """Wall and CPU seconds of one 256-point complex FFT round trip (numpy), the best of 5."""
    x = np.exp(1j * np.arange(256.0))
    best, best_cpu = np.inf, np.inf
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(repeats):
            np.fft.ifft(np.fft.fft(x))
        best = min(best, (time.perf_counter() - t0) / repeats)
        best_cpu = min(best_cpu, (time.process_time() - c0) / repeats)
    return best, best_cpu


class Stepping:
    """Seconds per step of an example's simulation, a quarter into its run."""

    def __init__(self, example: str, steps: int):
        from filvtk import load_scene
        from filvtk.simulation import Simulation

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.sim = Simulation(load_scene(EXAMPLES / f"{example}.toml"), progress=False)
        self.sim.advance(self.sim.total_steps // 4)
        self.start = self.sim.state_dict()
        self.steps = steps

    def __call__(self) -> tuple[float, float]:
        sim = self.sim
        sim.load_state(self.start)
        t0, c0 = time.perf_counter(), time.process_time()
        sim.advance(sim.step + self.steps)
        return ((time.perf_counter() - t0) / self.steps,
                (time.process_time() - c0) / self.steps)


class RingVelocity:
    """Seconds of one full Biot-Savart velocity evaluation on a ring of N points."""

    def __init__(self, n: int = 4096, radius: float = 1.0, core: float = 0.05):
        from filvtk.effects.biot_savart import BiotSavart

        a = 2 * np.pi * np.arange(n) / n
        self.X = np.stack([radius * np.cos(a), radius * np.sin(a), 0 * a], axis=-1)[None]
        self.T = np.stack([-np.sin(a), np.cos(a), 0 * a], axis=-1)[None]
        self.kb = np.stack([0 * a, 0 * a, np.ones(n) / radius], axis=-1)[None]
        self.lengths = np.array([2 * np.pi * radius])
        self.bs = BiotSavart([1.0], core, n, self.lengths)

    def __call__(self) -> tuple[float, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        self.u = self.bs.induced_velocity(self.X, self.T, self.kb, self.lengths)
        return time.perf_counter() - t0, time.process_time() - c0


def full_run(example: str) -> tuple[float, float]:
    """Wall and CPU seconds (this process) of filvtk.run of examples/EXAMPLE.toml with its
    output (the background writer's process not counted in CPU)."""
    from filvtk import load_scene
    from filvtk.simulation import run

    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        run(load_scene(EXAMPLES / f"{example}.toml"), Path(tmp) / "run", progress=False)
        return time.perf_counter() - t0, time.process_time() - c0


def summary(values: list[float], scale: float = 1.0) -> dict:
    v = [scale * x for x in values]
    return {"median": statistics.median(v), "min": min(v), "max": max(v)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="fewer steps, no full run")
    args = parser.parse_args(argv)
    import filvtk

    try:
        from filvtk.jit import backend as jit_backend
    except ImportError:                      # a tree from before filvtk.jit
        def jit_backend():
            return "numpy"

    t_import = time.perf_counter()
    cases = {"curvature_flow": lambda: Stepping("thesis_curve", 200 if args.quick else 800),
             "vortex_pair": lambda: Stepping("vortex_pair", 40 if args.quick else 120),
             "clover": lambda: Stepping("clover", 100 if args.quick else 400),
             "biot_savart": RingVelocity}
    built, first = {}, {}
    for name, make in cases.items():
        t0 = time.perf_counter()
        built[name] = make()
        first[name] = {"build_seconds": time.perf_counter() - t0, "first_call": built[name]()}
    setup = time.perf_counter() - t_import
    if not args.quick:
        for example in ("vortex_pair", "clover"):
            built[f"{example}_run"] = lambda example=example: full_run(example)
            first[f"{example}_run"] = built[f"{example}_run"]()
    times = {name: [] for name in built}
    cpus = {name: [] for name in built}
    ratios = {name: [] for name in built}
    yard, yard_cpu = [], []
    for _ in range(args.rounds):
        y, yc = yardstick()
        yard.append(y)
        yard_cpu.append(yc)
        for name, case in built.items():
            t, c = case()
            times[name].append(t)
            cpus[name].append(c)
            ratios[name].append(c / yc)
    result = {"filvtk": str(Path(filvtk.__file__).parent), "jit": jit_backend(),
              "setup_seconds": setup, "rounds": args.rounds,
              "yardstick_fft256_roundtrip_us": summary(yard, 1e6),
              "yardstick_cpu_us": summary(yard_cpu, 1e6), "first": first}
    for name in built:
        entry = {"seconds": summary(times[name]), "cpu_seconds": summary(cpus[name]),
                 "cpu_ratio_to_yardstick": summary(ratios[name])}
        if name in ("curvature_flow", "vortex_pair", "clover"):
            entry["steps_per_second"] = summary([1.0 / t for t in times[name]])
            entry["steps_per_cpu_second"] = summary([1.0 / t for t in cpus[name]])
        result[name] = entry
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
