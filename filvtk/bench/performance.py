"""Where the time of one step goes, per model at its example's N, and the speed targets.

For each example (thesis_curve, vortex_pair, clover when it exists):

- ``steps_per_second``: the stepper alone, a quarter into the run (past the start-up, in its
  typical state: the clover's strands are in contact by then), fastest of 3 timed batches
  from the same restored state, no profiler;
- ``split``: a cProfile of the same steps (checks included, as in a real run), every
  function's own time attributed to a part of the code by the file it lives in -- numpy and
  builtin calls count for the filvtk function that made them.  Parts: FFT (spectral.py),
  explicit terms (the model), tension solve, contact, interaction, reconstruction
  (curve.py), invariants, stepper (timesteppers/), guards (``check``).  The profiler's own
  overhead inflates code that makes many small calls; the shares are indicative, the steps/s
  are not profiled;
- ``output``: one frame (``Simulation.frame``) and writing it (pvd + h5), per frame and
  amortized per step at the example's output interval;
- ``full_run_seconds``: ``filvtk.run`` of the whole example with its output (temp folder).

Targets (issue 9): curvature flow >= 3000 steps/s at N = 256, vortex pair >= 500 steps/s at
N = 1024, the clover example's full run <= 5 s.
"""

from __future__ import annotations

import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np

from ..scene import load_scene
from .common import build, write_json
from .models import EXAMPLES

__all__ = ["EXAMPLES_PROFILED", "TARGETS", "speed", "split", "output_cost", "full_runs",
           "profile_example", "run_from_args", "main"]

#: example file -> the speed target: ("steps_per_second", minimum) or ("full_run_seconds", max)
TARGETS = {"thesis_curve": ("steps_per_second", 3000.0),
           "vortex_pair": ("steps_per_second", 500.0),
           "clover": ("full_run_seconds", 5.0)}
EXAMPLES_PROFILED = tuple(TARGETS)

_PARTS = (("spectral.py", "FFT (spectral.py)"), ("/timesteppers/", "stepper (timesteppers/)"),
          ("effects/contact.py", "contact search + force"),
          ("effects/interaction.py", "interaction"), ("effects/biot_savart.py", "interaction"),
          ("curve.py", "reconstruction (curve.py)"), ("invariants.py", "invariants"),
          ("twist.py", "explicit terms (model)"), ("/output/", "output"),
          ("simulation.py", "loop (simulation.py)"), ("/bench/", "loop (simulation.py)"),
          ("/models/", "explicit terms (model)"))


def _part(func: tuple) -> str | None:
    """The part of filvtk a profiled function belongs to (None: numpy, builtins, ...)."""
    path, _, name = func
    path = path.replace("\\\\", "/")
    if "/filvtk/" not in path:
        return None
    if "/models/" in path and name == "check":
        return "guards (check)"
    if "kirchhoff.py" in path and ("solve" in name or "Tension" in name):
        return "tension solve"
    for key, part in _PARTS:
        if key in path:
            return part
    return "other filvtk"


def split(stats: pstats.Stats) -> dict[str, float]:
    """Seconds per part: each function's own time, and that of the non-filvtk functions it
    called (split over their callers in proportion to the time spent for each)."""
    raw = stats.stats
    memo: dict = {}

    def shares(func, depth=0) -> dict[str, float]:
        """How the time of ``func`` divides over parts (fractions summing to 1)."""
        part = _part(func)
        if part is not None:
            return {part: 1.0}
        if func in memo or depth > 30:
            return memo.get(func, {"numpy / other": 1.0})
        memo[func] = {"numpy / other": 1.0}            # cycle guard
        callers = raw[func][4]
        total = sum(edge[2] for edge in callers.values())
        out: dict[str, float] = {}
        if total <= 0:
            return memo[func]
        for caller, edge in callers.items():
            for p, f in shares(caller, depth + 1).items():
                out[p] = out.get(p, 0.0) + f * edge[2] / total
        memo[func] = out
        return out

    seconds: dict[str, float] = {}
    for func, (_, _, own, _, _) in raw.items():
        for p, f in shares(func).items():
            seconds[p] = seconds.get(p, 0.0) + own * f
    return dict(sorted(seconds.items(), key=lambda kv: -kv[1]))


def speed(sim, steps: int) -> float:
    """Steps per second of the stepper alone: the fastest of 3 batches of ``steps``, each
    from the same state (restored exactly), so the run does not go past its end."""
    start, best = sim.state_dict(), float("inf")
    for _ in range(3):
        sim.load_state(start)
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.stepper.step()
        best = min(best, time.perf_counter() - t0)
    sim.load_state(start)
    return steps / best


def output_cost(sim, scene) -> dict:
    """Seconds for one frame (fields) and for writing it (pvd + h5 into a temporary folder)."""
    from ..output import OutputWriter

    with tempfile.TemporaryDirectory() as tmp:
        writer = OutputWriter(Path(tmp), scene.to_toml(), formats=("pvd", "h5"),
                              tube_radius=scene.output.tube_radius,
                              tube_sides=scene.output.tube_sides, version="bench")
        with writer:
            writer.write(sim.frame())                 # the first write opens the files
            sim.stepper.step()
            t0 = time.perf_counter()
            frame = sim.frame()
            t1 = time.perf_counter()
            writer.write(frame)
            t2 = time.perf_counter()
    return {"frame_fields": t1 - t0, "frame_write": t2 - t1,
            "per_step_amortized": (t2 - t0) / sim.steps_per_frame}


def full_runs(scene, repeats: int = 1) -> tuple[list[float], list[float], object]:
    """Wall and CPU seconds of ``repeats`` runs of ``filvtk.run`` of ``scene`` with its output
    (temporary folders), and the last RunResult.  Take the median: this machine's speed
    drifts by 10-20 % over minutes."""
    from ..simulation import run

    walls, cpus = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            wall, cpu = time.perf_counter(), time.process_time()
            result = run(scene, Path(tmp) / "run", progress=False)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
    return walls, cpus, result


def profile_example(name: str, quick: bool = False) -> dict:
    """Profile the example ``name`` (examples/NAME.toml) at its own N and dt."""
    scene = load_scene(EXAMPLES / f"{name}.toml")
    sim, setup = build(scene)
    steps = max(20, min(sim.total_steps // 4, 100 if quick else 400))
    sim.advance(sim.total_steps // 4)              # a quarter in: past the start-up,
    #                                                       in the run's typical state (contact)
    sps = speed(sim, steps)
    prof = cProfile.Profile()
    prof.enable()
    sim.advance(sim.step + steps)
    prof.disable()
    seconds = split(pstats.Stats(prof))
    total = sum(seconds.values())
    result = {"N": scene.points, "dt": scene.dt, "scheme": scene.scheme, "setup": setup,
              "steps_profiled": steps, "steps_per_second": sps,
              "microseconds_per_step": 1e6 / sps,
              "split_percent": {k: 100 * v / total for k, v in seconds.items()},
              "output": output_cost(sim, scene)}
    kind, limit = TARGETS[name]
    walls, _, _ = full_runs(scene, 3 if kind == "full_run_seconds" else 1)
    result["full_run_seconds"] = float(np.median(walls))
    value = result[kind]
    ok = value >= limit if kind == "steps_per_second" else value <= limit
    result["target"] = {"quantity": kind, "limit": limit, "value": value, "met": bool(ok)}
    return result


def run_from_args(args) -> int:
    """Run ``filvtk bench performance``; exit code 0."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in EXAMPLES_PROFILED:
        if not (EXAMPLES / f"{name}.toml").is_file():
            results[name] = {"skipped": f"examples/{name}.toml is not in the tree yet"}
            print(f"{name}: skipped (no examples/{name}.toml)")
            continue
        r = results[name] = profile_example(name, quick=args.quick)
        top = ", ".join(f"{k} {v:.0f} %" for k, v in list(r["split_percent"].items())[:5])
        t = r["target"]
        print(f"{name}: N = {r['N']}, {r['steps_per_second']:.0f} steps/s, full run "
              f"{r['full_run_seconds']:.2f} s; {top}; target "
              f"{t['quantity']} {t['value']:.4g} vs {t['limit']:g}: "
              f"{'met' if t['met'] else 'NOT met'}")
    write_json(out / "performance.json", results)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``benchmarks/performance.py``: the same as ``filvtk bench performance``."""
    import argparse

    from .options import PERFORMANCE, performance_arguments

    parser = argparse.ArgumentParser(prog="benchmarks/performance.py", description=PERFORMANCE)
    performance_arguments(parser)
    return run_from_args(parser.parse_args(argv))
