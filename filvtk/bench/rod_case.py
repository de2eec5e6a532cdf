"""The stability case ``rod_long``: the clover rod (Tw = 5, contact) for a long time, t = 50.

Pass when the run reaches t = 50 (quick: 5) without UnstableRun, the linking number stays
within LINK_TOLERANCE of its start (contact keeps the strands from passing), the energy never
grows (the overdamped rod dissipates: dE/dt = -dissipation <= 0) beyond round-off, and the
closest approach of distant strands stays above half a grid spacing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..scene import load_scene
from .common import pyplot, record, save, verdict_of

__all__ = ["run", "LINK_TOLERANCE", "END", "QUICK_END"]

LINK_TOLERANCE = 0.05
END, QUICK_END = 50.0, 5.0
FRAMES = 200


def _quantities(frame) -> dict:
    d = frame.diagnostics
    return {"length": d["length"][0], **{k: float(d[k]) for k in (
        "energy", "writhe", "total_twist", "link", "min_separation")}}


def run(path: Path, quick: bool, out: Path, log=print) -> dict:
    """Run the clover example to END (QUICK_END) and judge it (see the module docstring)."""
    end = QUICK_END if quick else END
    base = load_scene(path)
    every = base.dt * max(1, round(end / FRAMES / base.dt))
    scene = load_scene(path, overrides={"time.end": end, "output.every": every,
                                        "output.checkpoint_every": every})
    r = record(scene, _quantities)
    ds = float(r["length"][0]) / scene.points                  # grid spacing (L is constant)
    energy = r["energy"]
    growth = float(np.max(np.diff(energy), initial=0.0))
    checks = {f"reaches t = {end:g}": r["status"] == "ok",
              f"Lk conserved to {LINK_TOLERANCE:g}": bool(
                  np.max(np.abs(r["link"] - r["link"][0])) < LINK_TOLERANCE),
              "energy non-increasing": bool(growth <= 1e-9 * abs(energy[0])),
              "strands stay > 0.5 grid spacings apart": bool(
                  np.min(r["min_separation"]) > 0.5 * ds)}
    _plot(r, ds, out / "stability_rod_long.png")
    return {"verdict": verdict_of(checks), "checks": checks, "status": r["status"],
            "message": r["message"], "time": r["time"], "wall": r["wall"],
            "steps": r["steps"], "N": scene.points, "dt": scene.dt,
            "link_drift": float(np.max(np.abs(r["link"] - r["link"][0]))),
            "energy_growth": growth, "writhe_end": float(r["writhe"][-1]),
            "min_separation_spacings": float(np.min(r["min_separation"]) / ds),
            "picture": "stability_rod_long.png",
            "summary": f"N = {scene.points}, dt = {scene.dt:g} to t = {end:g}: {r['status']} at "
                       f"t = {r['time']:.4g} ({r['wall']:.0f} s); |dLk| <= "
                       f"{np.max(np.abs(r['link'] - r['link'][0])):.2g}, Wr {r['writhe'][0]:.2f} "
                       f"-> {r['writhe'][-1]:.2f}, closest strands "
                       f"{np.min(r['min_separation']) / ds:.1f} spacings"
                       + (f"; {r['message']}" if r["message"] else "")}


def _plot(r: dict, ds: float, path: Path) -> None:
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 4.2))
    a.plot(r["t"], r["writhe"], "C0", label="Wr")
    a.plot(r["t"], r["total_twist"], "C1", label="Tw")
    a.plot(r["t"], r["link"], "k", label="Lk = Tw + Wr")
    a.set(xlabel="t", title=f"clover rod: {r['status']} at t = {r['time']:.4g}")
    b.semilogy(r["t"], r["energy"], "C3", label="energy")
    b.set(xlabel="t", ylabel="energy")
    c = b.twinx()
    c.plot(r["t"], r["min_separation"] / ds, "C2", label="closest strands / ds")
    c.set_ylabel("closest distant strands (grid spacings)", color="C2")
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8, loc="best")
    b.grid(True, alpha=0.3)
    b.legend(handles=b.get_legend_handles_labels()[0] + c.get_legend_handles_labels()[0],
             fontsize=8, loc="best")
    fig.tight_layout()
    save(fig, path)
