"""Kirchhoff rod benchmarks: the clover run's cost, its largest usable time step, and the O(N)
cost of the self-contact force.

1. ``full_run``: wall and CPU time of ``filvtk.run`` on examples/clover.toml (t = 0 .. 12,
   dt = 0.00125, output every 0.1: centerline, tube, state.h5, diagnostics; median of 3
   runs), and the time per step of the stepper alone.  Target: <= 5 s (PyElastica needs about
   40 s per simulated time unit for its plectoneme example on this machine).  CPU time is the
   run's process only: the background writer process works on the other core.
2. ``dt_sweep``: the clover run without output at dt = 0.00125 ... 0.01, with the scene's scheme
   and with SBDF2 and SBDF1; a run "reaches the same final state" when its final writhe is
   within 0.02 and its final centreline within 0.05 (largest distance between corresponding
   nodes) of the scene's run at dt = 0.00125.  Target: the largest such dt >= 0.005.
3. ``contact``: cost of one contact evaluation (Verlet list reused) and of one neighbour-list
   rebuild (the compiled cell list; a k-d tree without numba) for N = 256 ... 4096 nodes: a
   rod at the clover's node spacing whose two strands lie 6.5 spacings apart along its
   length, so the pairs per node stay constant: O(N).

Prints one JSON document; writes ``rod.png`` (contact cost against N, the dt sweep).

    python benchmarks/rod.py [--quick] [--out DIR]

Runtime: two to three minutes (--quick: no full run with output, the scene's scheme only,
dt <= 0.005: about 30 s).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from filvtk import load_scene
from filvtk.bench.performance import full_runs
from filvtk.effects.contact import ContactForce
from filvtk.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
CLOVER = ROOT / "examples" / "clover.toml"


def full_run(repeats: int = 3) -> dict:
    """filvtk.run of the clover example with all output (``repeats`` times: this machine's
    speed drifts by 10-20 % from minute to minute, so the median is the measure), and the
    stepper's cost per step in self-contact."""
    walls, cpus, result = full_runs(load_scene(CLOVER), repeats)
    sim = Simulation(load_scene(CLOVER, overrides={"time.end": 4.0}), progress=False)
    for _ in range(2400):                   # into self-contact (t = 3)
        sim.stepper.step()
    start = time.process_time()
    for _ in range(400):
        sim.stepper.step()
    per_step = (time.process_time() - start) / 400
    wall = float(np.median(walls))
    return {"wall_s": wall, "wall_s_runs": walls, "cpu_s_runs": cpus, "steps": result.steps,
            "frames": result.frames, "stepper_us_per_step_in_contact": 1e6 * per_step,
            "target_s": 5.0, "meets_target": wall <= 5.0}


def final_state(dt: float, scheme: str | None = None) -> dict:
    over = {"time.dt": dt, "output.every": 12.0, "output.checkpoint_every": 12.0}
    if scheme:
        over["time.scheme"] = scheme
    scene = load_scene(CLOVER, overrides=over)
    sim = Simulation(scene, progress=False)
    start = time.process_time()
    try:
        last = list(sim.frames())[-1]
    except Exception as err:                # an unstable run: UnstableRun or a start-up failure
        return {"dt": dt, "scheme": scene.scheme, "ok": False, "error": str(err)}
    return {"dt": dt, "scheme": scene.scheme, "ok": True, "cpu_s": time.process_time() - start,
            "writhe": last.diagnostics["writhe"], "link": last.diagnostics["link"],
            "energy": last.diagnostics["energy"], "X": last.filaments[0]["X"]}


def dt_sweep(dts: list[float], schemes: list[str | None]) -> dict:
    """Final states against dt, for the scene's scheme (None) and the other given schemes;
    all compared with the scene's scheme at the smallest dt."""
    ref = final_state(dts[0])
    runs, largest = [], {}
    for scheme in schemes:
        for dt in dts:
            r = ref if (scheme is None and dt == dts[0]) else final_state(dt, scheme)
            if r["ok"]:
                r["writhe_error"] = abs(r["writhe"] - ref["writhe"])
                r["shape_error"] = float(np.max(np.linalg.norm(r["X"] - ref["X"], axis=1)))
                r["same_final_state"] = r["writhe_error"] < 0.02 and r["shape_error"] < 0.05
                if r["same_final_state"]:
                    largest[r["scheme"]] = max(largest.get(r["scheme"], 0.0), dt)
            runs.append({k: v for k, v in r.items() if k != "X"})
    return {"runs": runs, "largest_dt_same_final_state": largest, "target_dt": 0.005}


def racetrack(n: int, ds: float, gap: float) -> np.ndarray:
    """Closed curve of n nodes ds apart: two straight strands gap apart, joined by half-circles
    (a long rod in self-contact along most of its length, like a plectoneme's strands)."""
    r = 0.5 * gap
    straight = 0.5 * (n * ds - 2 * np.pi * r)
    s = ds * np.arange(n)
    ends = np.cumsum([straight, np.pi * r, straight, np.pi * r])
    X = np.zeros((n, 3))
    for i, si in enumerate(s):
        if si < ends[0]:
            X[i] = (si, -r, 0)
        elif si < ends[1]:
            phi = (si - ends[0]) / r
            X[i] = (straight + r * np.sin(phi), -r * np.cos(phi), 0)
        elif si < ends[2]:
            X[i] = (straight - (si - ends[1]), r, 0)
        else:
            phi = (si - ends[2]) / r
            X[i] = (-r * np.sin(phi), r * np.cos(phi), 0)
    return X


def contact_cost(sizes: list[int]) -> dict:
    """Per-evaluation and per-rebuild cost of the contact force of the clover scene on a rod of
    N nodes at the clover's node spacing, its two strands 6.5 spacings apart (the thickness the
    contact holds): the pairs per node stay constant, so the cost should be O(N)."""
    contact = load_scene(CLOVER).effects["contact"]
    ds = 2 * np.pi / 256
    rows = []
    for n in sizes:
        X = racetrack(n, ds, 6.5 * ds)
        force = ContactForce(contact, n, n * ds)
        res = force.evaluate(X)
        reps = max(20, 40000 // n)
        start = time.perf_counter()
        for _ in range(reps):
            force.evaluate(X)
        evaluate = (time.perf_counter() - start) / reps
        builds = max(5, reps // 10)
        start = time.perf_counter()
        for _ in range(builds):
            force._built_at = None
            force.candidates(X)
        rebuild = (time.perf_counter() - start) / builds
        rows.append({"N": n, "active_pairs": res.pairs, "evaluate_us": 1e6 * evaluate,
                     "rebuild_us": 1e6 * rebuild, "evaluate_ns_per_node": 1e9 * evaluate / n})
    n = np.log([r["N"] for r in rows])
    slope = np.polyfit(n, np.log([r["evaluate_us"] for r in rows]), 1)[0]
    slope_build = np.polyfit(n, np.log([r["rebuild_us"] for r in rows]), 1)[0]
    return {"sizes": rows, "evaluate_cost_exponent": float(slope),
            "rebuild_cost_exponent": float(slope_build)}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    rows = result["contact"]["sizes"]
    n = np.array([r["N"] for r in rows])
    ax1.loglog(n, [r["evaluate_us"] for r in rows], "o-", label="evaluate (list reused)")
    ax1.loglog(n, [r["rebuild_us"] for r in rows], "s-",
               label="list rebuild (cell list; k-d tree without numba)")
    ax1.loglog(n, rows[0]["evaluate_us"] * n / n[0], "k:", label="O(N)")
    ax1.set(xlabel="N", ylabel="time [us]", title="self-contact cost, two strands in contact")
    _label_ticks(ax1, n)
    ax1.legend()
    runs = result["dt_sweep"]["runs"]
    for scheme in dict.fromkeys(r["scheme"] for r in runs):
        ok = [r for r in runs if r["scheme"] == scheme and r["ok"]]
        line, = ax2.semilogx([r["dt"] for r in ok], [r["writhe"] for r in ok], "o-", label=scheme)
        bad = [r["dt"] for r in runs if r["scheme"] == scheme and not r["ok"]]
        ax2.semilogx(bad, [np.nan if not ok else ok[0]["writhe"]] * len(bad), "x",
                     color=line.get_color(), ms=10)
    ax2.set(xlabel="dt", ylabel="final writhe (t = 12)",
            title="clover: final state against dt (x: unstable)")
    _label_ticks(ax2, sorted({r["dt"] for r in runs}))
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _label_ticks(ax, values) -> None:
    """Ticks at the measured values of a log x axis, labelled plainly (no minor labels)."""
    from matplotlib.ticker import NullLocator

    ax.set_xticks(list(values), [f"{v:g}" for v in values])
    ax.xaxis.set_minor_locator(NullLocator())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=".")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dts = [0.00125, 0.0025, 0.005] if args.quick else [0.00125, 0.0025, 0.005, 0.01]
    schemes = [None] if args.quick else [None, "sbdf2", "sbdf1"]
    result = {"scene": str(CLOVER.relative_to(ROOT))}
    if not args.quick:
        result["full_run"] = full_run()
    result["dt_sweep"] = dt_sweep(dts, schemes)
    result["contact"] = contact_cost([256, 512, 1024, 2048, 4096])
    plot(result, out / "rod.png")
    print(json.dumps(result, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
