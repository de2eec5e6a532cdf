"""The stability case ``rough_curve``: a noisy polyline file through the real scene loader.

The curve must be smoothed (faithfully) or rejected with a clear one-line message; see
:func:`run` and :func:`classify_rough`.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..scene import load_scene
from .common import pyplot, record, save, verdict_of

__all__ = ["run", "RUNS", "noisy_loop", "classify_rough", "FAITHFUL_DISTANCE",
           "RESOLVED_CLOSURE"]


def noisy_loop(path: Path, noise: float, points: int = 200, seed: int = 1) -> np.ndarray:
    """Write a unit circle with Gaussian noise of size ``noise`` as a legacy VTK polyline."""
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * np.arange(points) / points
    P = np.stack([np.cos(a), np.sin(a), 0 * a], axis=1) + noise * rng.standard_normal((points, 3))
    lines = ["# vtk DataFile Version 3.0", "noisy loop", "ASCII", "DATASET POLYDATA",
             f"POINTS {points} double", *(" ".join(f"{x:.17g}" for x in p) for p in P),
             f"LINES 1 {points + 2}", " ".join(map(str, [points + 1, *range(points), 0]))]
    Path(path).write_text("\n".join(lines) + "\n")
    return P


_REMEDY = re.compile(r"time\.dt|reduce dt|grid\.points|smooth|formulation|points")


#: a smoothed curve must stay this close to the input points (the flow shrinks the unit
#: circle by 0.01 by t = 0.01), and its initial state must close to this accuracy
FAITHFUL_DISTANCE, RESOLVED_CLOSURE = 0.05, 1e-3


def classify_rough(outcome: dict) -> str:
    """The outcome of one rough-curve run (see :func:`rough_curve`).

    ``rejected clearly``: a SceneError, or an UnstableRun whose one line names a remedy;
    ``unclear failure``: any other stop; ``smoothed``: the run ends with max kappa < 2 and
    below a tenth of its start, close to the input points (FAITHFUL_DISTANCE) from a
    resolved initial state (frame closure < RESOLVED_CLOSURE); ``smoothed a different
    curve``: smooth at the end but not faithful; ``not smoothed``: still rough.
    """
    if outcome["status"] == "scene_error":
        return "rejected clearly" if "\n" not in outcome["message"] else "unclear failure"
    if outcome["status"] == "unstable":
        one_line = "\n" not in outcome["message"]
        return "rejected clearly" if one_line and _REMEDY.search(outcome["message"]) \
            else "unclear failure"
    k = outcome["max_curvature"]
    if not (k[-1] < 2.0 and k[-1] < 0.1 * k[0]):
        return "not smoothed"
    faithful = (outcome["distance"] < FAITHFUL_DISTANCE
                and outcome["closure_error"] < RESOLVED_CLOSURE)
    return "smoothed" if faithful else "smoothed a different curve"


def _distance_to(points: np.ndarray, X: np.ndarray) -> float:
    """Largest distance from a point of ``points`` to the nearest node of the curve X."""
    d = np.linalg.norm(points[:, None, :] - X[None, :, :], axis=2)
    return float(d.min(axis=1).max())


def _rough_scene(folder: Path, curve: str, dt: float, end: float) -> Path:
    """A scene file next to the curve file: curvature flow at N = 256."""
    toml = folder / "rough.toml"
    toml.write_text(f'name = "rough"\nmodel = "curvature_flow"\n[grid]\npoints = 256\n'
                    f'[time]\ndt = {dt!r}\nend = {end!r}\n[[filament]]\nshape = "file"\n'
                    f'path = "{curve}"\n[output]\nevery = {end / 10!r}\n')
    return toml


#: (noise, N, dt, end) of the rough-curve runs
RUNS = ((0.003, 256, 1e-3, 0.1), (0.003, 256, 1e-5, 0.01), (0.01, 256, 1e-3, 0.1),
        (0.01, 256, 1e-5, 0.01), (0.003, 1024, 1e-5, 0.01))


def run(quick: bool, out: Path, log=print) -> dict:
    """A noisy polyline through the real loader: smoothed, or a clear one-line rejection.

    A unit circle of 200 points with noise of 0.3 % and 1 % of the radius, at N = 256 with the
    scene default dt = 1e-3 and with dt = 1e-5, and the 0.3 % curve at N = 1024 (see
    :data:`RUNS`); each outcome is classified by :func:`classify_rough`.  The verdict passes
    when every outcome is "smoothed" or "rejected clearly".
    """
    outcomes, shapes = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for noise, n, dt, end in RUNS:
            name = f"noisy_{noise:g}.vtk"
            if noise not in shapes:
                shapes[noise] = noisy_loop(folder / name, noise)
            o = {"noise": noise, "dt": dt, "N": n}
            try:
                r = record(load_scene(_rough_scene(folder, name, dt, end),
                                      overrides={"grid.points": n}), lambda f: {
                    "max_curvature": f.diagnostics["max_curvature"],
                    "closure": f.diagnostics["closure_error"], "X": f.filaments[0]["X"]})
                o.update(status=r["status"], message=r["message"], time=r["time"], t=r["t"],
                         max_curvature=r["max_curvature"], X=r["X"][[0, -1]],
                         closure_error=r["closure"][0],
                         distance=_distance_to(shapes[noise], r["X"][-1]))
            except SceneError as err:
                o.update(status="scene_error", message=str(err))
            o["outcome"] = classify_rough(o)
            outcomes.append(o)
    checks = {f"noise {o['noise']:g}, N {o['N']}, dt {o['dt']:g}: {o['outcome']}":
              o["outcome"] in ("smoothed", "rejected clearly") for o in outcomes}
    _plot_rough(outcomes, shapes, out / "stability_rough_curve.png")
    summary = "; ".join(
        f"noise {o['noise']:g} N {o['N']} dt {o['dt']:g}: {o['outcome']}"
        + (f" (max kappa {o['max_curvature'][0]:.3g} -> {o['max_curvature'][-1]:.3g}, "
           f"initial closure error {o['closure_error']:.2g}, {o['distance']:.2g} from the "
           f"input)" if "X" in o and o["status"] != "unstable" else f" ({o['message']})")
        for o in outcomes)
    table = [{k: v for k, v in o.items() if k not in ("t", "max_curvature", "X")}
             for o in outcomes]
    return {"verdict": verdict_of(checks), "checks": checks, "runs": table,
            "picture": "stability_rough_curve.png", "summary": summary}


def _plot_rough(outcomes: list, shapes: dict, path: Path) -> None:
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 4.6))
    for noise, P in shapes.items():
        a.plot(P[:, 0], P[:, 1], ".", ms=3, label=f"polyline, noise {noise:g}")
    for o in outcomes:
        label = f"noise {o['noise']:g}, N {o['N']}, dt {o['dt']:g}: {o['outcome']}"
        if "X" in o:
            b.semilogy(o["t"], o["max_curvature"], "o-", ms=3, label=label)
            if o["status"] == "ok":
                for X, when in ((o["X"][0], 0.0), (o["X"][-1], o["time"])):
                    a.plot(*np.vstack([X, X[:1]])[:, :2].T, lw=1.2,
                           label=f"solver's curve at t = {when:g} (noise {o['noise']:g}, "
                                 f"N {o['N']})")
        else:
            b.plot([], [], " ", label=label)
    a.set(aspect="equal", title="the noisy input (x, y) and the solver's curve")
    b.set(xlabel="t", ylabel="max curvature", title="max curvature of each run (to its stop)")
    for ax in (a, b):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path)
