"""The effects' cost: a scene pays nothing for an effect it does not list, what it pays for one
it lists, and the contact between several rods in O(total points).

1. ``absence``: stepper time per step of the examples that list none of the effects of
   issue 16 (clover with its contact, the clover without contact, the thesis curve, the vortex
   ring with Biot-Savart, the vortex pair at N = 256): process time of the stepping only, the
   fastest of REPEATS blocks of STEPS steps.  With ``--baseline DIR`` (another checkout of
   filvtk, e.g. the commit before the effects) every measurement runs in two fresh processes,
   this tree's and the baseline's, one after the other and repeated in turn (A B A B ...), and
   the ratio is taken pair by pair: the machine's speed drifts, pairing cancels it.
2. ``presence``: the same per-step time with each new effect added to a scene of its model
   (body_force, an obstacle plane, a flow; for curvature flow and vortices the flow).
3. ``rods``: the contact between R rods of N = 256 nodes each (R = 2 ... 16 straight rods side
   by side, neighbours 6.5 spacings apart along their whole length, so the pairs per node stay
   constant): one evaluation and one list rebuild against the total number of points R N.

    python benchmarks/effects.py absence [--baseline DIR] [--repeats 5]
    python benchmarks/effects.py presence
    python benchmarks/effects.py rods
    python benchmarks/effects.py pictures [--runs DIR] [--out docs/img]   (runs the examples)
    python benchmarks/effects.py speed EXAMPLE [KEY=VALUE ...]     (one measurement, JSON)

Prints JSON.  Runtime: absence about 2 minutes (4 with a baseline), presence 1, rods 1.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

#: scenes without the new effects: (label, example, overrides, steps)
ABSENT = [
    ("clover (contact)", "clover.toml", {}, 800),
    ("clover, no contact", "clover.toml", {"effects.contact.enabled": False}, 800),
    ("thesis curve", "thesis_curve.toml", {}, 2000),
    ("vortex ring (biot_savart)", "vortex_ring.toml", {}, 400),
    ("vortex pair (kmd), N = 256", "vortex_pair.toml", {"grid.points": 256}, 800),
]
#: the same models with one new effect each
PRESENT = [
    ("clover + body_force", "clover.toml", {"effects.body_force.force": [0.0, 0.0, -0.1]}, 800),
    ("clover + flow", "clover.toml", {"effects.flow.velocity": [0.1, 0.0, 0.0]}, 800),
    ("clover, no contact + body_force", "clover.toml",
     {"effects.contact.enabled": False, "effects.body_force.force": [0.0, 0.0, -0.1]}, 800),
    ("thesis curve + flow", "thesis_curve.toml", {"effects.flow.velocity": [0.1, 0.0, 0.0]},
     2000),
    ("vortex ring + flow", "vortex_ring.toml", {"effects.flow.velocity": [0.1, 0.0, 0.0]}, 400),
]
REPEATS = 5


def speed(example: str, overrides: dict, steps: int, repeats: int = 3) -> dict:
    """Process time per step of the stepper (the fastest of ``repeats`` blocks of ``steps``
    after 50 warm-up steps) of an example with overrides."""
    from filvtk import load_scene
    from filvtk.simulation import Simulation

    scene = load_scene(EXAMPLES / example, overrides={"time.end": 1e5, **overrides})
    sim = Simulation(scene, progress=False)
    for _ in range(50):
        sim.stepper.step()
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(steps):
            sim.stepper.step()
        best = min(best, (time.process_time() - start) / steps)
    import filvtk

    return {"us_per_step": 1e6 * best, "steps_per_second": 1.0 / best,
            "filvtk": str(Path(filvtk.__file__).parent)}


def _in_process(tree: Path, example: str, overrides: dict, steps: int) -> dict:
    """:func:`speed` in a fresh interpreter that imports filvtk from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    args = [sys.executable, str(Path(__file__).resolve()), "speed", example,
            *(f"{k}={json.dumps(v)}" for k, v in overrides.items()), "--steps", str(steps)]
    out = subprocess.run(args, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout)


def absence(baseline: Path | None, repeats: int) -> dict:
    """Per-step time of the scenes without the new effects (paired with ``baseline``)."""
    rows = []
    for label, example, overrides, steps in ABSENT:
        row = {"scene": label, "steps": steps}
        if baseline is None:
            row.update(speed(example, overrides, steps))
        else:
            pairs = []
            for _ in range(repeats):
                a = _in_process(ROOT, example, overrides, steps)["us_per_step"]
                b = _in_process(baseline, example, overrides, steps)["us_per_step"]
                pairs.append((a, b))
            ratios = [a / b for a, b in pairs]
            row.update(us_per_step=float(np.median([a for a, _ in pairs])),
                       baseline_us_per_step=float(np.median([b for _, b in pairs])),
                       ratio_median=float(np.median(ratios)), ratio_min=float(min(ratios)),
                       ratio_max=float(max(ratios)))
        rows.append(row)
    return {"absence": rows, "baseline": None if baseline is None else str(baseline)}


def presence() -> dict:
    """Per-step time with one new effect added, against the same scene without it."""
    base = {e: speed(e, o, s) for _, e, o, s in ABSENT if not o}
    rows = []
    for label, example, overrides, steps in PRESENT:
        plain = speed(example, {k: v for k, v in overrides.items() if "contact" in k}, steps)
        with_it = speed(example, overrides, steps)
        rows.append({"scene": label, "us_per_step": with_it["us_per_step"],
                     "without_us_per_step": plain["us_per_step"],
                     "added_us": with_it["us_per_step"] - plain["us_per_step"]})
    return {"presence": rows, "plain": {k: v["us_per_step"] for k, v in base.items()}}


def parallel_rods(rods: int, n: int, ds: float, gap: float) -> np.ndarray:
    """R straight rods of n nodes ds apart, side by side gap apart in a plane: every rod in
    contact with its neighbours along its whole length, the same pairs per node for any R."""
    i = np.arange(n) * ds
    return np.concatenate([np.stack([i, np.full(n, k * gap), 0 * i], axis=1)
                           for k in range(rods)])


def rods_cost(counts=(2, 4, 8, 16), n: int = 256) -> dict:
    """Contact evaluation and rebuild against the total number of points (module doc, 3)."""
    from filvtk import load_scene
    from filvtk.effects.contact import ContactForce

    contact = load_scene(EXAMPLES / "clover.toml").effects["contact"]
    ds = 2 * np.pi / 256
    rows = []
    for r in counts:
        X = parallel_rods(r, n, ds, 6.5 * ds)
        force = ContactForce(contact, n, n * ds if r == 1 else [n * ds] * r)
        res = force.evaluate(X)
        reps = max(10, 20000 // (r * n))
        start = time.perf_counter()
        for _ in range(reps):
            force.evaluate(X)
        evaluate = (time.perf_counter() - start) / reps
        builds = max(3, reps // 5)
        start = time.perf_counter()
        for _ in range(builds):
            force._built_at = None
            force.candidates(X)
        rebuild = (time.perf_counter() - start) / builds
        rows.append({"rods": r, "points": r * n, "active_pairs": res.pairs,
                     "evaluate_us": 1e6 * evaluate, "rebuild_us": 1e6 * rebuild,
                     "evaluate_ns_per_pair": 1e9 * evaluate / res.pairs})
    m = np.log([row["points"] for row in rows])
    return {"rods": rows,
            "evaluate_cost_exponent": float(np.polyfit(m, np.log([x["evaluate_us"]
                                                                  for x in rows]), 1)[0]),
            "rebuild_cost_exponent": float(np.polyfit(m, np.log([x["rebuild_us"]
                                                                 for x in rows]), 1)[0])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    a = sub.add_parser("absence")
    a.add_argument("--baseline", type=Path, default=None)
    a.add_argument("--repeats", type=int, default=REPEATS)
    sub.add_parser("presence")
    sub.add_parser("rods")
    pics = sub.add_parser("pictures")
    pics.add_argument("--runs", type=Path, default=Path("out/effects"))
    pics.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    s = sub.add_parser("speed")
    s.add_argument("example")
    s.add_argument("overrides", nargs="*", help="KEY=JSON")
    s.add_argument("--steps", type=int, default=800)
    args = parser.parse_args(argv)
    if args.what == "absence":
        result = absence(args.baseline, args.repeats)
    elif args.what == "presence":
        result = presence()
    elif args.what == "rods":
        result = rods_cost()
    elif args.what == "pictures":
        result = pictures(args.runs, args.out)
    else:
        over = dict(item.split("=", 1) for item in args.overrides)
        result = speed(args.example, {k: json.loads(v) for k, v in over.items()}, args.steps)
    print(json.dumps(result, indent=1))
    return 0



# --- pictures of docs/effects.md ----------------------------------------------------------------
def _sheet(run_dir: Path, times, path: Path, field: str = "twist", extra=(), size=(560, 420),
           view=None) -> Path:
    """The tubes of a run at ``times`` side by side (filvtk.render's camera and colours), with
    ``extra`` meshes (obstacles) drawn semi-transparent."""
    from PIL import Image

    from filvtk.output.reader import read_run
    from filvtk.render import SeriesView

    data = read_run(run_dir)
    shown = SeriesView(data, field, size=size)
    for mesh in extra:
        shown.plotter.add_mesh(mesh, color="#c8c8c8", opacity=0.45, smooth_shading=True)
    if view is not None:
        shown.plotter.camera.position = view
    images = []
    for t in times:
        shown.show(int(np.argmin(np.abs(np.asarray(data.times) - t))))
        images.append(shown.image())
    shown.close()
    Image.fromarray(np.concatenate(images, axis=1)).save(path, optimize=True)
    return path


def _run(example: str, out: Path, overrides: dict | None = None) -> Path:
    """The output folder of an example (run now when it is not there)."""
    from filvtk import load_scene, run

    if not (out / "diagnostics.csv").exists():
        run(load_scene(EXAMPLES / example, overrides=overrides or {}), out)
    return out


def pictures(runs: Path, out: Path) -> list[str]:
    """docs/img/effects_*.png from the examples' runs (made in ``runs`` when missing)."""
    import pyvista as pv

    import filvtk.render  # noqa: F401  (off-screen rendering set up first)

    out.mkdir(parents=True, exist_ok=True)
    made = []
    rings = _run("linked_rings.toml", runs / "linked_rings")
    made.append(_sheet(rings, (0.0, 5.0, 12.0), out / "effects_linked_rings.png"))
    wall = _run("ring_on_wall.toml", runs / "ring_on_wall")
    plane = pv.Plane(center=(0.0, 0.0, 0.0), direction=(0, 0, 1), i_size=4.0, j_size=4.0)
    made.append(_sheet(wall, (0.0, 4.0, 8.0, 24.0), out / "effects_ring_on_wall.png",
                       extra=[plane]))
    from filvtk import run
    from filvtk.scene import scene_from_dict

    ball = runs / "ring_on_sphere"
    if not (ball / "diagnostics.csv").exists():
        run(scene_from_dict({
            "name": "ring_on_sphere", "model": "kirchhoff", "grid": {"points": 64},
            "time": {"dt": 2e-3, "end": 8.0, "scheme": "sbdf3"},
            "filament": [{"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 1.0]}],
            "physics": {"drag": {"translational": 1.0, "rotational": 1.0}},
            "effects": {"body_force": {"force": [0.0, 0.0, -1.0]},
                        "obstacle": [{"kind": "sphere", "radius": 1.25, "rod_radius": 0.05}]},
            "output": {"every": 0.1, "tube": {"radius": 0.05}}}), ball)
    sphere = pv.Sphere(radius=1.25, theta_resolution=60, phi_resolution=60)
    made.append(_sheet(ball, (0.0, 0.3, 8.0), out / "effects_ring_on_sphere.png",
                       field="obstacle_force", extra=[sphere]))
    leap = _run("leapfrog.toml", runs / "leapfrog")
    made.append(_sheet(leap, (0.0, 0.6, 1.6, 2.5), out / "effects_leapfrog.png",
                       field="curvature"))
    made.append(_leapfrog_plot(leap, out / "effects_leapfrog_model.png"))
    strain = _run("ring_in_strain.toml", runs / "ring_in_strain")
    made.append(_strain_plot(strain, out / "effects_ring_in_strain.png"))
    return [str(p) for p in made]


def _rings(run_dir: Path):
    """(times, radii (F, nf), axial positions (F, nf)) of the rings of a run."""
    from filvtk.output.reader import read_run

    data = read_run(run_dir)
    radii, heights = [], []
    for i in range(data.n_frames):
        mesh = data.load_frame(i, tube=False)
        ids = np.asarray(mesh.point_data["filament_id"])
        pts = np.asarray(mesh.points)
        r, z = [], []
        for k in range(ids.max() + 1):
            X = pts[ids == k]
            c = X.mean(axis=0)
            r.append(np.linalg.norm(X[:, :2] - c[:2], axis=1).mean())
            z.append(c[2])
        radii.append(r)
        heights.append(z)
    return np.asarray(data.times), np.array(radii), np.array(heights)


def _leapfrog_plot(run_dir: Path, path: Path) -> Path:
    """Radii and positions of the two rings: the run against the axisymmetric model."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_leapfrog import axisymmetric_rings

    from filvtk.bench.common import pyplot, save

    t, r, z = _rings(run_dir)
    model = axisymmetric_rings([(1.0, 0.0), (1.0, 0.4)], 1.0, 0.05, float(t[-1]))
    ts = np.linspace(0, t[-1], 1400)
    y = model.sol(ts)
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 3.8))
    for k in range(2):
        a.plot(ts, y[2 * k], f"C{k}", lw=1, label=f"ring {k}: axisymmetric model")
        a.plot(t[::4], r[::4, k], f"C{k}o", ms=3, label=f"ring {k}: filvtk (N = 128)")
        b.plot(ts, y[2 * k + 1], f"C{k}", lw=1)
        b.plot(t[::4], z[::4, k], f"C{k}o", ms=3)
    error = max(np.abs(r - model.sol(t)[0::2].T).max(), np.abs(z - model.sol(t)[1::2].T).max())
    a.set(xlabel="t", ylabel="radius R", title="leapfrogging rings: radii")
    b.set(xlabel="t", ylabel="axial position z",
          title=f"positions (largest difference {error:.1e})")
    a.legend(fontsize=7)
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def _strain_plot(run_dir: Path, path: Path) -> Path:
    """The ring in the axisymmetric strain: radius and position against the closed forms."""
    from scipy.integrate import solve_ivp

    from filvtk.bench.common import pyplot, save
    from filvtk.effects.biot_savart import ring_speed

    t, r, z = _rings(run_dir)
    e = 0.5
    ode = solve_ivp(lambda s, y: [e * y[0] + ring_speed(np.exp(-e * s / 2), 0.05, 1.0)],
                    (0.0, float(t[-1])), [0.2], rtol=1e-12, atol=1e-14, dense_output=True)
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 3.8))
    ts = np.linspace(0, t[-1], 400)
    a.plot(ts, np.exp(-e * ts / 2), "k", lw=1, label="R0 exp(-e t / 2)")
    a.plot(t[::2], r[::2, 0], "C0o", ms=3, label="filvtk")
    b.plot(ts, ode.sol(ts)[0], "k", lw=1, label="z_t = e z + V(R(t))")
    b.plot(t[::2], z[::2, 0], "C1o", ms=3, label="filvtk")
    a.set(xlabel="t", ylabel="radius", title=f"ring in strain: radius (max error "
          f"{np.abs(r[:, 0] - np.exp(-e * t / 2)).max():.1e})")
    b.set(xlabel="t", ylabel="axial position", title=f"position (max error "
          f"{np.abs(z[:, 0] - ode.sol(t)[0]).max():.1e})")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, path)


if __name__ == "__main__":
    sys.exit(main())
