"""filvtk and PyElastica 1.0 side by side on the twisted-ring clover and plectoneme.

Runs (in filvtk's environment):

1. PyElastica (``pyelastica_ring.py`` in ``benchmarks/peers/.venv``, created by ``setup.sh``
   when missing), for each example with its own contact law (``ring``: RodSelfContact's law,
   ring-aware) and with filvtk's ramp law (``ramp``), N = 256, dt 5e-5 (its largest stable
   step, set by the zig-zag shear mode), t = 0 .. 12; results are reused from ``--runs`` when
   present (``--rerun`` runs them again);
2. filvtk: examples/clover.toml and plectoneme.toml through ``Simulation.frames()`` (no
   output files), frames every 0.1: at the example's dt (1.25e-3) and, as PyElastica, at its
   largest stable step (:data:`LARGEST_DT`: the largest dt = 0.1 / k that reaches t = 12 but
   one, a notch of margin).

Reported per case (filvtk at both steps): wall and CPU seconds of the stepping per simulated
time unit, the time to writhe 2 and 2.5, the final writhe, the largest change of Lk = Tw + Wr,
the shape distance of the final centrelines after alignment (largest node distance, over all
cyclic relabellings and proper rotations, Kabsch), and the ratios.  Writhe and twist of both
codes' centrelines are also computed with the same polygon code (``topo.py``).

    python benchmarks/peers/compare.py [--runs DIR] [--rerun] [--out DIR]

Runtime: PyElastica about 40 s (ramp) and 330 s (its own contact) per example on a quiet
machine; filvtk a few seconds each.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from topo import writhe_polygon  # noqa: E402

EXAMPLES = {"clover": "localized", "plectoneme": "sine"}
LAWS = ("ramp", "ring")
#: filvtk's largest stable step of each example (SBDF3, N = 256), one notch of dt = 0.1 / k
#: below the edge (measured: the clover reaches t = 12 at 0.1 / 49 and stops at 0.1 / 48, the
#: plectoneme reaches it at 0.1 / 54 and stops at 0.1 / 53: docs/performance.md)
LARGEST_DT = {"clover": 0.1 / 50, "plectoneme": 0.1 / 55}


def pyelastica(example: str, law: str, runs: Path, rerun: bool, run: bool = True
               ) -> dict | None:
    """Summary and frames of one PyElastica run (run now if missing or ``rerun``; None when
    missing and not ``run``)."""
    out = runs / f"pe_{EXAMPLES[example]}_{law}"
    if not run and not out.with_suffix(".json").is_file():
        return None
    if rerun or not out.with_suffix(".json").is_file():
        python = HERE / ".venv" / "bin" / "python"
        if not python.is_file():
            subprocess.run(["sh", str(HERE / "setup.sh"), sys.executable], check=True)
        subprocess.run([str(python), str(HERE / "pyelastica_ring.py"), "--profile",
                        EXAMPLES[example], "--contact", law, "--out", str(out)], check=True)
    summary = json.loads(out.with_suffix(".json").read_text())
    frames = np.load(out.with_suffix(".npz"))
    return {"summary": summary, "t": frames["t"], "X": frames["X"], "writhe": frames["writhe"]}


def filvtk_run(example: str, dt: float | None = None) -> dict:
    """Frames (t, X, writhe, link) and the stepping's wall and CPU seconds of one example (at
    its own dt, or at ``dt``)."""
    from filvtk import load_scene
    from filvtk.simulation import Simulation

    overrides = {} if dt is None else {"time.dt": dt}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(load_scene(ROOT / "examples" / f"{example}.toml", overrides),
                         progress=False)
    t, X, wr, lk = [], [], [], []
    wall = cpu = 0.0
    w0, c0 = time.perf_counter(), time.process_time()
    for frame in sim.frames(resolve=False):
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
        frame.resolve()
        t.append(frame.time)
        X.append(frame.filaments[0]["X"].copy())
        wr.append(float(frame.diagnostics["writhe"]))
        lk.append(float(frame.diagnostics["link"]))
        w0, c0 = time.perf_counter(), time.process_time()
    return {"t": np.array(t), "X": np.array(X), "writhe": np.array(wr), "link": np.array(lk),
            "wall": wall, "cpu": cpu, "steps": sim.step, "dt": sim.dt}


def crossing(t, w, level):
    """First time w reaches level (linear interpolation between frames), or None."""
    i = np.nonzero(np.asarray(w) >= level)[0]
    if len(i) == 0:
        return None
    i = int(i[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - w[i - 1]) * (t[i] - t[i - 1]) / (w[i] - w[i - 1]))


def aligned_distance(A: np.ndarray, B: np.ndarray) -> float:
    """Largest node distance between closed curves A, B (N, 3) after the best cyclic
    relabelling and direction of B and the best proper rotation and translation (Kabsch)."""
    A = A - A.mean(axis=0)
    best = np.inf
    for C in (B, B[::-1]):
        C = C - C.mean(axis=0)
        for k in range(len(C)):
            D = np.roll(C, k, axis=0)
            U, _, Vt = np.linalg.svd(D.T @ A)
            S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
            R = U @ S @ Vt
            best = min(best, float(np.max(np.linalg.norm(D @ R - A, axis=1))))
    return best


def summary(fv: dict) -> dict:
    """The reported figures of one filvtk run (:func:`filvtk_run`)."""
    units = fv["steps"] * fv["dt"]
    return {"dt": fv["dt"], "steps": fv["steps"], "wall_s_per_time_unit": fv["wall"] / units,
            "cpu_s_per_time_unit": fv["cpu"] / units,
            "t_writhe_2": crossing(fv["t"], fv["writhe"], 2.0),
            "t_writhe_2_5": crossing(fv["t"], fv["writhe"], 2.5),
            "writhe_final": float(fv["writhe"][-1]),
            "polygon_writhe_final": writhe_polygon(fv["X"][-1]),
            "max_link_change": float(np.max(np.abs(fv["link"] - fv["link"][0])))}


def against(pe: dict, fv: dict, ours: dict, suffix: str) -> dict:
    """A PyElastica run against one filvtk run (:func:`filvtk_run`, its :func:`summary`):
    shape distance and the ratios of CPU, wall time and steps, keys ending in ``suffix``."""
    s = pe["summary"]
    return {f"shape_distance_to_filvtk{suffix}": aligned_distance(fv["X"][-1], pe["X"][-1]),
            f"cpu_ratio_to_filvtk{suffix}":
                s["cpu_s_per_time_unit"] / ours["cpu_s_per_time_unit"],
            f"wall_ratio_to_filvtk{suffix}": s["s_per_time_unit"] / ours["wall_s_per_time_unit"],
            f"steps_ratio_to_filvtk{suffix}": s["steps"] / fv["steps"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="out/bench/peers", help="PyElastica results")
    parser.add_argument("--rerun", action="store_true", help="run PyElastica again")
    parser.add_argument("--no-run", action="store_true",
                        help="report missing PyElastica results as missing, do not run them")
    parser.add_argument("--out", default="out/bench")
    args = parser.parse_args(argv)
    runs = Path(args.runs)
    runs.mkdir(parents=True, exist_ok=True)
    report = {}
    for example in EXAMPLES:
        fv, fl = filvtk_run(example), filvtk_run(example, LARGEST_DT[example])
        ours, largest = summary(fv), summary(fl)
        largest["shape_distance_to_example_dt"] = aligned_distance(fv["X"][-1], fl["X"][-1])
        entry = {"filvtk": ours, "filvtk_largest_dt": largest}
        for law in LAWS:
            pe = pyelastica(example, law, runs, args.rerun, not args.no_run)
            if pe is None:
                entry[f"pyelastica_{law}"] = "missing"
                continue
            s = pe["summary"]
            dt = s["args"]["dt"]
            entry[f"pyelastica_{law}"] = {
                "dt": dt, "steps": s["steps"], "wall_s_per_time_unit": s["s_per_time_unit"],
                "cpu_s_per_time_unit": s["cpu_s_per_time_unit"],
                "t_writhe_2": s["t_writhe_2"], "t_writhe_2_5": s["t_writhe_2_5"],
                "writhe_final": s["writhe_final"], "max_link_change": s["max_link_change"],
                **against(pe, fv, ours, ""), **against(pe, fl, largest, "_largest_dt")}
        report[example] = entry
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "peers.json").write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
