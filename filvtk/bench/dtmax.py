"""Largest stable time step against N for motion by curvature of the thesis curve.

Compares the explicit x-y-z RK4 method (dt ~ h^2), the kappa1-kappa2-omega-L method with SBDF4
(dt ~ h, or N-independent) and the Frenet kappa-tau-L method, with the thesis's Table 2.4
drawn beside (theory 3.5); then every other IMEX scheme in the k1k2w formulation to t = 1.0.
Also measures steps per second of k1k2w SBDF4 at N = 256.

What "stable" means (:func:`is_stable`): the run reaches its end with finite values and a
bounded, smooth result -- inside the ball that held the initial curve (the maximum principle
of motion by curvature), 0 < L <= L(0), and the top third of the Fourier spectrum of X below
TAIL_LIMIT of its largest mode.  The smoothness test matters: an explicit run above its limit
does not always overflow, its high modes can saturate into a rough curve of the wrong length.
Stable is not accurate: ``guarded=True`` asks, besides, that the frames keep the invariants
``filvtk run`` checks (:mod:`filvtk.guards`; above all, that the curve rebuilt from its
curvatures closes), which gives the largest dt a run accepts ("dt_run" in :func:`dt_table`):
a k1k2w run to t = 1 is stable at 8 steps, with a curve that misses closing by 1.9, which a
run stops with exit 3.
The explicit method is measured to t = 0.5 (all N) and t = 1.0 (N <= 256): by t = 1 its
clustered grid no longer resolves the curve at N = 128 whatever dt (theory 3.3).  The largest
stable dt is bracketed geometrically and bisected on the number of steps to 5 %
(:func:`largest_stable_dt`), which also says what sets the limit: an instability ("unstable",
"unbounded", "rough"), the extinction guard of the curvature-flow model ("ended": it stops a
run whose dt is too large for the shrinking radius, r^2 < 36 dt), or "lower bound" (stable at
MIN_STEPS steps, the fewest tried for a multistep scheme).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..errors import RunEnded, UnstableRun
from ..scene import scene_from_dict
from .common import build, pyplot, save
from .models import TAIL_LIMIT

__all__ = ["THESIS_TABLE", "METHODS", "SCHEME_METHODS", "RUNS", "TAIL_LIMIT", "MIN_STEPS",
           "thesis_scene", "outcome", "is_stable", "largest_stable_dt", "search_start", "dt_table",
           "steps_per_second", "scaling_exponent", "verdict", "plot", "printable",
           "from_printable"]

THESIS_TABLE = {"N": [128, 256, 512], "explicit": [1.25e-4, 3.125e-5, 6.25e-6],
                "k1k2w": [0.075, 0.0375, 0.02]}
#: the methods of Table 2.4 (and the Frenet baseline)
METHODS = {"cartesian": {"formulation": "cartesian", "scheme": "rk4"},
           "k1k2w": {"formulation": "k1k2w", "scheme": "sbdf4"},
           "ktau": {"formulation": "ktau", "scheme": "sbdf4"}}
#: every other IMEX scheme of the k1k2w formulation (to t = 1.0)
SCHEME_METHODS = {f"k1k2w {s}": {"formulation": "k1k2w", "scheme": s}
                  for s in ("sbdf1", "sbdf2", "sbdf3", "cnab2", "mcnab2", "cnlf")}
ALL_METHODS = {**METHODS, **SCHEME_METHODS}
#: (method, end time, largest N) of the table
RUNS = (("cartesian", 0.5, 10**9), ("cartesian", 1.0, 256), ("k1k2w", 0.5, 10**9),
        ("k1k2w", 1.0, 10**9), ("k1k2w", 1.4, 10**9), ("ktau", 1.0, 10**9),
        ("ktau", 1.4, 10**9), *((m, 1.0, 10**9) for m in SCHEME_METHODS))
MIN_STEPS = 8


def thesis_scene(n: int, steps: int, end: float, **time_keys):
    """The thesis curve at N = n, dt = end / steps, one frame at the end."""
    return scene_from_dict({
        "name": "stability", "model": "curvature_flow", "grid": {"points": n},
        "time": {"dt": end / steps, "end": end, **time_keys},
        "filament": [{"shape": "thesis_curve"}], "output": {"every": end}})


def spectral_tail(X: np.ndarray) -> float:
    """Largest Fourier mode of X in the top third of the spectrum, relative to the largest."""
    c = np.abs(np.fft.rfft(X.T, axis=-1))
    return float(c[:, X.shape[0] // 3:].max() / c[:, 1:].max())


def _extent(frame) -> tuple[np.ndarray, float, float]:
    """(centroid, radius of the ball about it holding the curve, length) of a frame."""
    X = frame.filaments[0]["X"]
    c = X.mean(axis=0)
    return c, float(np.sqrt(((X - c) ** 2).sum(axis=1)).max()), frame.diagnostics["length"][0]


def outcome(method: str, n: int, steps: int, end: float, guarded: bool = False) -> str:
    """How a run to ``end`` with ``steps`` steps goes: "stable" (reached ``end`` bounded and
    smooth; with ``guarded`` its invariants held too), "unstable" (UnstableRun), "ended" (the
    extinction guard stopped it early: dt too large for the shrinking curve), "unresolved"
    (``guarded``: the last frame breaks an invariant the run checks, :mod:`filvtk.guards`,
    e.g. the curve rebuilt from its curvatures no longer closes: ``filvtk run`` stops it with
    exit 3), "unbounded" (outside the initial ball, or L grew) or "rough" (spectral tail above
    TAIL_LIMIT).

    The explicit method's own resolution guard runs at TAIL_LIMIT (it stops a growing run
    early).  Bounded is the maximum principle of motion by curvature: the curve stays in the
    ball about its initial centroid that held it at t = 0, and 0 < L <= L(0).
    """
    sim, _ = build(thesis_scene(n, steps, end, **ALL_METHODS[method]), tail_limit=TAIL_LIMIT)
    guard, start = sim.guard.copy(), sim.frame()
    center, radius, length = _extent(start)
    with np.errstate(all="ignore"):
        try:
            if guarded:
                guard.check(start)
            sim.advance(sim.total_steps)
        except UnstableRun:
            return "unstable"
        except RunEnded:
            return "ended"
        frame = sim.frame()
        X = frame.filaments[0]["X"]
        if not np.all(np.isfinite(X)):
            return "unstable"
        if guarded:
            try:
                guard.check(frame)
            except UnstableRun:
                return "unresolved"
    inside = np.sqrt(((X - center) ** 2).sum(axis=1)).max() <= radius * (1 + 1e-6)
    if not (inside and 0.0 < frame.diagnostics["length"][0] <= length * (1 + 1e-9)):
        return "unbounded"
    return "stable" if spectral_tail(X) < TAIL_LIMIT else "rough"


def is_stable(method: str, n: int, steps: int, end: float, guarded: bool = False) -> bool:
    """True when :func:`outcome` is "stable"."""
    return outcome(method, n, steps, end, guarded) == "stable"


def largest_stable_dt(method: str, n: int, end: float, guess_steps: int,
                      max_steps: int, min_steps: int = 1, guarded: bool = False
                      ) -> tuple[float, str]:
    """(the largest stable dt = end / steps to 5 %, what limits it; ``guarded``: the largest
    that a run accepts, :func:`outcome`).

    The limit is the :func:`outcome` just above dt_max ("unstable", "ended", ...), or
    "lower bound" when even ``min_steps`` steps are stable; dt_max is NaN when no run up to
    ``max_steps`` steps is stable.  Bracket geometrically from ``guess_steps`` (halve the
    steps while stable; else double them until stable), then bisect on log(steps).  Unstable
    runs usually stop early, so the cost is a few stable runs at about the limit.
    """
    steps = max(min_steps, int(guess_steps))
    first = outcome(method, n, steps, end, guarded)
    if first == "stable":
        why = "lower bound"
        while steps // 2 >= min_steps:
            why = outcome(method, n, steps // 2, end, guarded)
            if why != "stable":
                break
            steps //= 2
        if why == "lower bound" or steps // 2 < min_steps:
            return end / steps, "lower bound"
        lo, hi = steps // 2, steps                       # lo not stable, hi stable
    else:
        why = first
        while True:
            if 2 * steps > max_steps:
                return float("nan"), why                 # not stable at any dt tried
            result = outcome(method, n, 2 * steps, end, guarded)
            if result == "stable":
                break
            steps, why = 2 * steps, result
        lo, hi = steps, 2 * steps
    while hi - lo > max(1, lo // 20):                    # 5 % resolution in dt
        mid = min(max(int(math.sqrt(lo * hi)), lo + 1), hi - 1)
        result = outcome(method, n, mid, end, guarded)
        if result == "stable":
            hi = mid
        else:
            lo, why = mid, result
    return end / hi, why


def search_start(method: str, n: int, end: float) -> tuple[int, int, int]:
    """(first step count to try, largest, smallest) per method.

    Explicit: the estimate dt ~ 2.8 (min s_alpha h / pi)^2 of theory 3.3 with min s_alpha =
    0.4 (its value at t = 0.5), which is the thesis's 1.25e-4 at N = 128; implicit: MIN_STEPS.
    """
    if ALL_METHODS[method]["formulation"] == "cartesian":
        guess = 2.8 * (0.4 * 2 * np.pi / n / np.pi) ** 2
        return max(1, int(end / guess)), int(64 * end / guess), 1
    return MIN_STEPS, int(8000 * end), MIN_STEPS


def dt_table(ns, log=print, quick: bool = False) -> dict:
    """{(method, end): [{"N", "dt_max", "limited_by", "seconds"}]} for every entry of
    :data:`RUNS` (``quick``: without the explicit method to t = 1, the slowest entry); the
    implicit methods' rows also hold "dt_run" and "run_limited_by", the largest dt a run
    accepts (``guarded``; the explicit method's limit is its instability either way)."""
    table = {}
    for method, end, n_max in RUNS:
        if quick and (method, end) == ("cartesian", 1.0):
            continue
        rows = []
        for n in (n for n in ns if n <= n_max):
            t0 = time.perf_counter()
            start = search_start(method, n, end)
            dt, why = largest_stable_dt(method, n, end, *start)
            row = {"N": n, "dt_max": dt, "limited_by": why}
            if ALL_METHODS[method]["formulation"] != "cartesian":
                row["dt_run"], row["run_limited_by"] = largest_stable_dt(method, n, end, *start,
                                                                         guarded=True)
            rows.append({**row, "seconds": time.perf_counter() - t0})
        log(f"  dt_max {method} to t = {end}: " + ", ".join(
            f"N={r['N']}: {r['dt_max']:.3g} ({r['limited_by']})"
            + (f", run {r['dt_run']:.3g} ({r['run_limited_by']})" if "dt_run" in r else "")
            for r in rows))
        table[(method, end)] = rows
    return table


def steps_per_second(n: int = 256, steps: int = 3000) -> dict:
    """Speed of k1k2w SBDF4 on the thesis curve (the stepper alone, after 10 warm-up steps).

    The steps span t = 0 .. 1.4, before the extinction near t = 1.49 (stepping past it
    would time arithmetic on a blown-up state).
    """
    sim, _ = build(thesis_scene(n, steps + 10, 1.4))
    for _ in range(10):
        sim.stepper.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.stepper.step()
    wall = time.perf_counter() - t0
    return {"N": n, "steps_per_second": steps / wall, "microseconds_per_step": 1e6 * wall / steps}


def scaling_exponent(rows: list[dict]) -> float:
    """p in dt_max ~ N^p, least squares over the finite rows (NaN with fewer than two)."""
    pts = [(r["N"], r["dt_max"]) for r in rows if np.isfinite(r["dt_max"])]
    if len(pts) < 2:
        return float("nan")
    n, dt = np.log(np.array(pts)).T
    return float(np.polyfit(n, dt, 1)[0])


def verdict(table: dict) -> dict:
    """Pass when the explicit dt_max (to t = 0.5) falls like h^2 or faster (exponent <= -1.5;
    measured -2.5: the weak growth of the marginal modes over the more numerous steps of a
    finer grid must also stay below the TAIL_LIMIT),
    the k1k2w SBDF4 one (to t = 1.0) like h or better (exponent > -1.3), their ratio (to
    t = 0.5) grows with N, and, when the explicit method was measured to t = 1 (not in
    --quick), k1k2w's dt_max to t = 1 is at least 100 times the explicit one at N >= 128."""
    def ratios(end: float) -> tuple[np.ndarray, np.ndarray]:
        imp = {r["N"]: r["dt_max"] for r in table[("k1k2w", end)]}
        rows = table.get(("cartesian", end), [])
        return (np.array([imp[r["N"]] / r["dt_max"] for r in rows]),
                np.array([r["N"] for r in rows]))

    p_exp = scaling_exponent(table[("cartesian", 0.5)])
    p_imp = scaling_exponent(table[("k1k2w", 1.0)])
    r05, _ = ratios(0.5)
    checks = {"explicit dt_max (t = 0.5) ~ h^2 or faster": bool(p_exp <= -1.5),
              "k1k2w dt_max (t = 1) ~ h or N-independent": bool(p_imp > -1.3),
              "k1k2w / explicit (t = 0.5) grows with N": bool(np.all(np.diff(r05) > 0))}
    r1, n1 = ratios(1.0)
    if r1.size:
        big = n1 >= 128
        checks["k1k2w >= 100 x explicit (t = 1, N >= 128)"] = bool(
            big.any() and np.all(r1[big] >= 100.0))
    return {"verdict": "pass" if all(checks.values()) else "fail", "checks": checks,
            "exponent_explicit": p_exp, "exponent_k1k2w": p_imp,
            "ratio_k1k2w_explicit_t05": r05.tolist(), "ratio_k1k2w_explicit_t1": r1.tolist()}


_STYLES = {"cartesian": ("C0", "explicit RK4 (x, y, z)"), "k1k2w": ("C1", "k1-k2-w-L SBDF4"),
           "ktau": ("C2", "k-tau-L SBDF4")}


def plot(table: dict, path: Path) -> Path:
    """dt_max against N per method, with Table 2.4; the other schemes in thin grey-blue."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.6, 5.2))
    for i, ((method, end), rows) in enumerate(table.items()):
        ns = [r["N"] for r in rows if np.isfinite(r["dt_max"])]
        dts = [r["dt_max"] for r in rows if np.isfinite(r["dt_max"])]
        if not ns:
            continue
        if method in _STYLES:
            color, label = _STYLES[method]
            style = {0.5: "^-.", 1.0: "o-"}.get(end, "s--")
        else:
            color, label, style = f"C{3 + i % 7}", method, ".-"
        line, = ax.loglog(ns, dts, style, color=color, lw=1.5 if method in _STYLES else 0.8,
                          label=f"{label}, to t = {end}")
        hollow = [(r["N"], r["dt_max"]) for r in rows if np.isfinite(r["dt_max"])
                  and r.get("limited_by") in ("ended", "lower bound")]
        if hollow:
            ax.plot(*zip(*hollow, strict=True), "o", ms=9, mfc="none", color=color)
        run = [(r["N"], r["dt_run"]) for r in rows if np.isfinite(r.get("dt_run", np.nan))]
        if method == "k1k2w" and end == 1.0 and run:
            ax.loglog(*zip(*run, strict=True), "D:", color=color, lw=1.2,
                      label=f"{label}, to t = {end}: the largest dt filvtk run accepts")
    ax.loglog(THESIS_TABLE["N"], THESIS_TABLE["explicit"], "x:", color="C0",
              label="thesis Table 2.4, explicit")
    ax.loglog(THESIS_TABLE["N"], THESIS_TABLE["k1k2w"], "x:", color="C1",
              label="thesis Table 2.4, k1-k2-w-L")
    ax.set_xlabel("N (grid points)")
    ax.set_ylabel("largest stable dt")
    ax.set_title("Motion by curvature of the thesis curve: stability\n"
                 "(circled: limited by the extinction guard, or a lower bound)", fontsize=10)
    ns = sorted({r["N"] for rows in table.values() for r in rows})
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return save(fig, path)


def printable(table: dict) -> dict:
    """The table with string keys, as in stability.json: "METHOD to t=END"."""
    return {f"{m} to t={e}": rows for (m, e), rows in table.items()}


def from_printable(data: dict) -> dict:
    """The inverse of :func:`printable` (for a table read back from stability.json; null
    dt_max and dt_run read as NaN)."""
    def number(x):
        return float("nan") if x is None else x

    table = {}
    for key, rows in data.items():
        method, _, end = key.rpartition(" to t=")
        table[(method, float(end))] = [
            {**r, "dt_max": number(r["dt_max"]),
             **({"dt_run": number(r["dt_run"])} if "dt_run" in r else {})} for r in rows]
    return table
