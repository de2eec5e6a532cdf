"""Sweep benchmarks: the throughput of ``filvtk sweep`` on this machine's cores, its scheduling
overhead per point, and the memory of a worker.

1. ``throughput``: the 8 points of examples/sweeps/supercoil.toml (two twist profiles x four
   total twists of the clover: N = 256, t = 0 .. 12, full output each) run one after another
   with ``filvtk.run`` in one process (its background writer on the other core), against
   ``filvtk.sweep`` on a local cluster of one worker process per core: end to end (validation
   of every point and the cluster's start included), on a cluster already running (its
   workers fresh: each loads the compiled kernels in its first point) and again on the same
   cluster (``ratio_again_on_running_cluster``: workers that have run points before).  Target:
   a ratio >= 1.8 on two cores.  A run's background writer already uses part of the second
   core (``serial_cores_used``), so the same points are also run one after another on one core
   (each writing in its own process, as a sweep's worker does: ``serial_one_core_s``), and
   the CPU the sweep's processes used gives ``ratio_bound``, the most that CPU allows on these
   cores (serial wall / (CPU / cores)): the ratio's distance to it is the sweep's overhead.
2. ``overhead``: the scheduling overhead per point, the mean gap on a worker between the end
   of one point and the start of the next (Dask's round trip: the result to the client, the
   next task to the worker), for the 8 points above and for 16 tiny points (a 32-node rod to
   t = 0.05); and the whole wall time the workers spend outside the points,
   ``(workers x sweep wall - sum of the points' wall_s) / points``, which adds the start of
   the first point, the idle tail of the sweep, ``sweep.csv`` and ``phase.png``.
3. ``memory``: resident memory of each worker after the sweep (and its peak), and of the
   client process (which also runs the scheduler of a local cluster).

Prints one JSON document.

    python benchmarks/sweep.py [--quick] [--workers N]

Runtime: about four minutes on two cores (--quick: t = 0 .. 3, about two).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import filvtk
from filvtk.output.background import ENV_VAR as BACKGROUND
from filvtk.sweeps.engine import connect, default_workers
from filvtk.sweeps.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
SUPERCOIL = ROOT / "examples" / "sweeps" / "supercoil.toml"
TINY = f"""base = "{ROOT / 'examples' / 'clover.toml'}"
[parameters]
"filament.0.twist.total" = [3, 4, 5, 6]
"physics.twisting" = [0.8, 0.9, 1.0, 1.1]
[set]
"grid.points" = 32
"time.end" = 0.05
"output.every" = 0.05
"effects.contact.enabled" = false
"""


def cpu_s(who: int = resource.RUSAGE_SELF) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def serial(path: Path, out: Path, overrides: dict, background: bool = True) -> dict:
    """Wall and CPU seconds (this process and its writers) of the sweep's points run one after
    another with filvtk.run; ``background=False``: each run writes in its own process, on one
    core (``FILVTK_BACKGROUND_OUTPUT=0``), as a sweep's worker does."""
    plan = load_sweep(path, overrides)
    os.environ[BACKGROUND] = "1" if background else "0"
    try:
        start, cpu = time.perf_counter(), cpu_s() + cpu_s(resource.RUSAGE_CHILDREN)
        for p in plan.points:
            filvtk.run(filvtk.load_scene(plan.base, overrides=p.overrides), out / p.label,
                       progress=False)
        wall = time.perf_counter() - start
        return {"wall_s": wall, "cores_used": (cpu_s() + cpu_s(resource.RUSAGE_CHILDREN)
                                               - cpu) / wall}
    finally:
        del os.environ[BACKGROUND]


def _cli(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "filvtk", *args, "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)


def _sets(overrides: dict) -> list[str]:
    return [arg for key, value in overrides.items()
            for arg in ("--set", f"{key}={json.dumps(value)}")]


def command_line(path: Path, out: Path, overrides: dict) -> dict:
    """Wall seconds of the points run one after another as from a shell, ``filvtk run BASE
    --set ...`` each (the interpreter's start and imports included), and of ``filvtk sweep``
    on the same points, end to end."""
    plan = load_sweep(path, overrides)
    start = time.perf_counter()
    for p in plan.points:
        _cli("run", str(plan.base), "--out", str(out / "runs" / p.label), *_sets(p.overrides))
    runs = time.perf_counter() - start
    start = time.perf_counter()
    _cli("sweep", str(path), "--out", str(out / "sweep"), *_sets(overrides))
    sweep = time.perf_counter() - start
    return {"runs_one_after_another_s": runs, "sweep_s": sweep, "ratio": runs / sweep}


def workers_cpu_s(client) -> float:
    """CPU seconds the cluster's worker processes have used so far."""
    return sum(client.run(cpu_s).values())


def overhead(result, workers: int) -> dict:
    """Seconds per point between two points on a worker, and outside the points at all."""
    by_worker: dict[str, list] = {}
    for r in result.rows:
        by_worker.setdefault(r["worker"], []).append((r["started"], r["finished"]))
    gaps = [b[0] - a[1] for runs in by_worker.values()
            for a, b in zip(sorted(runs)[:-1], sorted(runs)[1:], strict=True)]
    busy = sum(r["wall_s"] for r in result.rows)
    return {"gap_between_points_s": sum(gaps) / len(gaps) if gaps else None,
            "outside_points_s_per_point": (workers * result.wall_s - busy) / len(result.rows)}


def memory(client) -> dict:
    """Resident and peak memory (MB) of each worker and of this process."""
    def rss():
        import psutil

        return {"rss_mb": psutil.Process().memory_info().rss / 2**20,
                "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    import psutil

    return {"workers": list(client.run(rss).values()),
            "client_and_scheduler_rss_mb": psutil.Process().memory_info().rss / 2**20}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="t = 0 .. 3 instead of 12")
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scene key for every point, as for filvtk run --set "
                             "(e.g. output.every=4)")
    args = parser.parse_args()
    overrides = {"time.end": 3.0} if args.quick else {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = json.loads(value)
    n = args.workers
    report = {"workers": n, "cores": default_workers(), "load_average": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cli = command_line(SUPERCOIL, tmp / "cli", overrides)
        one_core = serial(SUPERCOIL, tmp / "serial1", overrides, background=False)
        runs = serial(SUPERCOIL, tmp / "serial", overrides)
        t_serial = runs["wall_s"]
        start = time.perf_counter()
        end_to_end = filvtk.sweep(SUPERCOIL, tmp / "e2e", workers=n, overrides=overrides,
                                  progress=False)
        t_e2e = time.perf_counter() - start
        start = time.perf_counter()
        with connect(workers=n) as client:
            t_cluster = time.perf_counter() - start
            address = client.scheduler.address
            own = cpu_s()                    # this process: the client and the scheduler
            start, cpu = time.perf_counter(), workers_cpu_s(client) + own
            warm = filvtk.sweep(SUPERCOIL, tmp / "warm", scheduler=address,
                                overrides=overrides, progress=False)
            t_warm = time.perf_counter() - start
            own = cpu_s() - own
            cpu = workers_cpu_s(client) + cpu_s() - cpu
            start = time.perf_counter()      # the same points again: workers that have run
            filvtk.sweep(SUPERCOIL, tmp / "again", scheduler=address,  # points before
                         overrides=overrides, progress=False)
            t_again = time.perf_counter() - start
            (tmp / "tiny.toml").write_text(TINY)
            tiny = filvtk.sweep(tmp / "tiny.toml", tmp / "tiny", scheduler=address,
                                progress=False)
            mem = memory(client)
    cores = default_workers()
    report["throughput"] = {
        "points": len(warm.rows), "serial_s": t_serial,
        "serial_cores_used": runs["cores_used"],
        "sweep_end_to_end_s": t_e2e, "ratio_end_to_end": t_serial / t_e2e,
        "cluster_start_s": t_cluster, "sweep_on_running_cluster_s": t_warm,
        "ratio_on_running_cluster": t_serial / t_warm,
        "sweep_again_on_running_cluster_s": t_again,
        "ratio_again_on_running_cluster": t_serial / t_again,
        "sweep_cores_used": cpu / t_warm,
        "client_and_scheduler_cpu_s": own,
        "sweep_cpu_s_per_point": cpu / len(warm.rows),
        "serial_cpu_s_per_point": runs["cores_used"] * t_serial / len(warm.rows),
        "one_core_cpu_s_per_point": one_core["cores_used"] * one_core["wall_s"]
        / len(warm.rows),
        # the most a sweep of this CPU can give on these cores: serial wall / (CPU / cores)
        "ratio_bound": t_serial / (cpu / cores),
        "serial_one_core_s": one_core["wall_s"],
        "ratio_to_one_core_end_to_end": one_core["wall_s"] / t_e2e,
        "ratio_to_one_core_on_running_cluster": one_core["wall_s"] / t_warm,
        "point_wall_s": [r["wall_s"] for r in warm.rows],
        "statuses": sorted({r["status"] for r in end_to_end.rows + warm.rows}),
        "target_ratio": 1.8, "meets_target": t_serial / t_e2e >= 1.8,
        "command_line": cli}
    report["overhead"] = {
        "clover_points": overhead(warm, n),
        "tiny_points": {"points": len(tiny.rows), **overhead(tiny, n),
                        "point_wall_s_mean": sum(r["wall_s"] for r in tiny.rows) / len(tiny.rows),
                        "sweep_s": tiny.wall_s}}
    report["memory"] = mem
    report["shapes"] = {f"{r['filament.0.twist.profile']} Tw={r['filament.0.twist.total']}":
                        [r.get("shape"), round(r["writhe"], 3)] for r in warm.rows}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
