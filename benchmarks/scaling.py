"""Time per step and memory against N for every model; prints JSON, writes scaling.png.

Cases (each at N = 256, 512, ..., 8192, in a fresh process so that its peak memory is its own):

- ``curvature_flow``: examples/thesis_curve.toml (SBDF4), O(N log N) expected;
- ``vortex_pair``: examples/vortex_pair.toml (CNLF, KMD), O(N log N);
- ``rod``: examples/clover.toml (SBDF3, ramp contact), at t = 1 (800 steps in), when the
  strands are in contact; O(N log N) plus the O(N) contact;
- ``biot_savart``: one full Biot-Savart velocity evaluation on a closed ring
  (``BiotSavart.induced_velocity``), O(N^2).

The steppers run at the example's dt (the stiffness is removed: dt does not depend on N), a
few steps past the start-up, in blocks of CHECK_EVERY steps with their stability check (as a
run steps); ``seconds`` per step is the median of 5 timed batches (min and max
beside it), ``cpu_seconds`` the same in process CPU time (less sensitive to a loaded machine).
Memory: ``traced_peak_bytes`` is the largest memory numpy and Python allocated at once while
stepping (tracemalloc, the model's working memory), ``peak_rss_bytes`` the process's peak
resident memory (interpreter and libraries included, set-up included).  A fitted slope
(log time against log N over the largest sizes) is reported per case.

    python benchmarks/scaling.py [--sizes 256 512 ...] [--cases ...] [--out DIR]

Runtime: a few minutes.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
CASES = {"curvature_flow": "thesis_curve", "vortex_pair": "vortex_pair", "rod": "clover",
         "biot_savart": None}
SIZES = (256, 512, 1024, 2048, 4096, 8192)
HORIZON = 400            # steps measured from the start state before it is loaded again


def _batches(call, batches: int = 5, budget: float = 0.15) -> dict:
    """Median, min and max seconds (wall and CPU) per call over ``batches`` batches."""
    call()
    t0 = time.perf_counter()
    call()
    per = max(time.perf_counter() - t0, 1e-6)
    reps = max(1, int(budget / per))
    wall, cpu = [], []
    for _ in range(batches):
        w, c = time.perf_counter(), time.process_time()
        for _ in range(reps):
            call()
        wall.append((time.perf_counter() - w) / reps)
        cpu.append((time.process_time() - c) / reps)
    return {"seconds": statistics.median(wall), "min": min(wall), "max": max(wall),
            "cpu_seconds": statistics.median(cpu)}


def measure(case: str, n: int) -> dict:
    """One (case, N) in this process."""
    from filvtk import jit, load_scene
    from filvtk.simulation import CHECK_EVERY, Simulation

    t0 = time.perf_counter()
    if case == "biot_savart":
        from filvtk.effects.biot_savart import BiotSavart

        a = 2 * np.pi * np.arange(n) / n
        X = np.stack([np.cos(a), np.sin(a), 0 * a], axis=-1)[None]
        T = np.stack([-np.sin(a), np.cos(a), 0 * a], axis=-1)[None]
        kb, lengths = np.zeros_like(X), np.array([2 * np.pi])
        bs = BiotSavart([1.0], 0.05, n, lengths)

        def call():
            bs.induced_velocity(X, T, kb, lengths)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = load_scene(EXAMPLES / f"{CASES[case]}.toml",
                               overrides={"grid.points": n})
            sim = Simulation(scene, progress=False)
        sim.advance(800 if case == "rod" else 8)     # the rod: t = 1, strands in contact
        start = sim.state_dict()
        # back to the start after at most HORIZON steps: the vortex pair collapses at t = 0.78
        horizon = min(sim.total_steps, sim.step + HORIZON)

        def call():                  # one block of CHECK_EVERY steps, its check included
            if sim.step + 2 * CHECK_EVERY > horizon:
                sim.load_state(start)
            sim.advance(sim.step + CHECK_EVERY)
    setup = time.perf_counter() - t0
    result = {"case": case, "N": n, "jit": jit.backend(), "setup_seconds": setup}
    timing = _batches(call)
    if case != "biot_savart":
        timing = {k: v / CHECK_EVERY for k, v in timing.items()}
    result.update(timing)
    tracemalloc.start()
    call()
    result["traced_peak_bytes"] = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    result["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return result


def slope(rows: list[dict]) -> float:
    """d log(seconds) / d log(N) over the three largest sizes."""
    rows = sorted(rows, key=lambda r: r["N"])[-3:]
    if len(rows) < 2:
        return float("nan")
    return float(np.polyfit(np.log([r["N"] for r in rows]),
                            np.log([r["cpu_seconds"] for r in rows]), 1)[0])


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for case, rows in results.items():
        n = np.array([r["N"] for r in rows], dtype=float)
        t = np.array([r["cpu_seconds"] for r in rows])
        label = f"{case} (slope {slope(rows):.2f})"
        line, = ax.loglog(n, 1e3 * t, "o-", label=label)
        bx.loglog(n, [r["traced_peak_bytes"] / 2**20 for r in rows], "o-",
                  color=line.get_color(), label=case)
    ref = np.array([256.0, 8192.0])
    for p, style in ((1, ":"), (2, "--")):
        ax.loglog(ref, 0.05 * (ref / 256) ** p, "k" + style, lw=0.8, label=f"N^{p}")
    ax.set(xlabel="N (points per filament)", ylabel="ms per step (Biot-Savart: per evaluation)",
           title="time (process CPU, median of 5 batches)")
    bx.set(xlabel="N", ylabel="MiB", title="working memory while stepping (tracemalloc peak)")
    ax.legend(fontsize=8)
    bx.legend(fontsize=8)
    for a in (ax, bx):
        a.grid(True, which="both", alpha=0.3)
        a.set_xticks(SIZES, [str(n) for n in SIZES])
        a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--one", nargs=2, metavar=("CASE", "N"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.one[0], int(args.one[1]))))
        return 0
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                    "")]))
    results: dict[str, list[dict]] = {}
    for case in args.cases:
        for n in args.sizes:
            done = subprocess.run([sys.executable, __file__, "--one", case, str(n)], env=env,
                                  capture_output=True, text=True, check=False)
            if done.returncode:
                print(f"{case} N={n}: failed: {done.stderr.strip().splitlines()[-1:]}",
                      file=sys.stderr)
                continue
            row = json.loads(done.stdout.strip().splitlines()[-1])
            results.setdefault(case, []).append(row)
            print(f"{case} N={n}: {1e3 * row['cpu_seconds']:.3f} ms cpu, "
                  f"{row['traced_peak_bytes'] / 2**20:.1f} MiB traced", file=sys.stderr)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {case: {"slope": slope(rows), "rows": rows} for case, rows in results.items()}
    (out / "scaling.json").write_text(json.dumps(summary, indent=1))
    plot(results, out / "scaling.png")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
