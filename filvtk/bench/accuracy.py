"""What accuracy costs in time: work-precision of every applicable scheme, per model.

For a model entry (:mod:`filvtk.bench.models`) and each of its methods (scheme, formulation),
every (N, dt) of the method's sweep is run and timed (stepping only); the error of the
quantity of interest is measured against a reference run at much finer resolution, whose own
uncertainty is estimated from two check runs (half the steps; half the points).  A run that
goes unstable is a missing point, never a made-up error.

Observed orders come from self-convergence at the largest N of the sweep: the slope of
|q(dt) - q(dt/2)| against dt (the spatial error cancels), over the finest differences that
are well above the reference's own uncertainty.

    filvtk bench accuracy MODEL [--quick] [--out DIR]     (MODEL: curvature_flow, vortex, ..., all)

writes DIR/accuracy_MODEL.json and DIR/accuracy_MODEL.png (work-precision diagrams, one line
per scheme: its cheapest runs for each error level, and the self-convergence panel).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .common import (
    cached_initial_curves,
    observed_order,
    pyplot,
    save,
    scene_or_error,
    timed_run,
    write_json,
)
from .models import ENTRIES, Entry, Method
from .options import ACCURACY, accuracy_arguments

__all__ = ["measure", "run_entry", "pareto", "recommend", "plot", "main", "run_from_args",
           "BUDGETS"]

#: error budgets for which the cheapest run is reported
BUDGETS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def measure(entry: Entry, points: int, steps: int, method: Method,
            min_time: float = 0.3) -> tuple[dict, dict | None]:
    """Run one (N, steps, method) of ``entry``: (a JSON row, the quantity or None)."""
    row = {"method": method.label, "scheme": method.scheme, "formulation": method.formulation,
           "N": points, "steps": steps, "dt": entry.end / steps}
    scene, error = scene_or_error(lambda: entry.scene(points, steps, method))
    if scene is None:
        row.update(status="refused", message=error)
        return row, None
    try:
        run = timed_run(scene, probe=entry.probe, tail_limit=entry.tail_limit, min_time=min_time)
    except Exception as err:  # a model bug must not end the study: a missing point, reported
        row.update(status="error", message=f"{type(err).__name__}: {err}")
        return row, None
    row.update(run.summary())
    if not run.ok:
        return row, None
    quantity = entry.quantity(run)
    if quantity is None:
        row.update(status="no_quantity", message="the run ended before the quantity of "
                   f"interest was reached: {run.message or 'end time'}")
    return row, quantity


def _reference(entry: Entry, quick: bool, log: Callable) -> tuple[dict, dict]:
    ref = entry.quick_reference if quick else entry.reference
    log(f"{entry.name}: reference N = {ref.points}, {ref.steps} steps, {ref.method.label}")
    row, q_ref = measure(entry, ref.points, ref.steps, ref.method, min_time=0.0)
    if q_ref is None:
        raise RuntimeError(f"{entry.name}: the reference run failed: {row['message']}")
    checks = {}
    for what, (n, s) in {"half_steps": (ref.points, ref.steps // 2),
                         "half_points": (ref.points // 2, ref.steps)}.items():
        crow, q = measure(entry, n, s, ref.method, min_time=0.0)
        checks[what] = {"N": n, "steps": s, "errors": entry.errors(q, q_ref) if q else None,
                        "status": crow["status"]}
    uncertainty = {k: float(np.nanmax([(c["errors"] or {}).get(k, np.nan)
                                       for c in checks.values()] + [0.0]))
                   for k in entry.errors(q_ref, q_ref)}
    info = {**row, "checks": checks, "uncertainty": uncertainty}
    return info, q_ref


def _orders(entry: Entry, rows: list[dict], qs: list, floors: dict) -> dict:
    """Self-convergence orders of every error name at the largest N of the method's rows."""
    good = [(r, q) for r, q in zip(rows, qs, strict=True) if q is not None]
    if not good:
        return {}
    n_max = max(r["N"] for r, _ in good)
    series = sorted(((r["dt"], q) for r, q in good if r["N"] == n_max), key=lambda x: -x[0])
    out: dict = {"N": n_max}
    pairs = [(a[0], entry.errors(a[1], b[1]))
             for a, b in zip(series[:-1], series[1:], strict=True) if np.isclose(a[0], 2 * b[0])]
    for name in floors:
        dts = [dt for dt, _ in pairs]
        diffs = [e[name] for _, e in pairs]
        out[name] = observed_order(dts, diffs, floors[name])
        out[f"{name}_differences"] = [[dt, d] for dt, d in zip(dts, diffs, strict=True)]
    return out


def run_entry(entry: Entry, quick: bool = False, methods: list[str] | None = None,
              log: Callable = print) -> dict:
    """The whole study of one model: reference, every run, orders, recommendations.

    ``methods`` restricts the study to these method labels (e.g. ``["sbdf4", "ktau sbdf4"]``).
    """
    if not entry.available:
        raise FileNotFoundError(f"{entry.name}: {entry.example} is missing")
    t0 = time.perf_counter()
    with cached_initial_curves() as setup:
        ref_info, q_ref = _reference(entry, quick, log)
        noise = ref_info["checks"]["half_steps"]["errors"] or {}    # differences at tiny dt
        floors = {k: float(np.nan_to_num(noise.get(k, 0.0))) for k in ref_info["uncertainty"]}
        chosen = [m for m in entry.methods if methods is None or m.label in methods]
        rows, orders = [], {}
        for method in chosen:
            mrows, orders[method.label] = _sweep(entry, method, quick, q_ref, floors)
            rows += mrows
            log(f"  {method.label:>16}: {sum(r['errors'] is not None for r in mrows)}/"
                f"{len(mrows)} runs measured, orders "
                + ", ".join(f"{k} {v:.2f}" for k, v in orders[method.label].items()
                            if isinstance(v, float)))
    return {"model": entry.name, "title": entry.title, "quantity": entry.quantity_doc,
            "primary": next(iter(floors)), "errors": list(floors), "notes": entry.notes,
            "quick": quick, "reference": ref_info, "runs": rows, "orders": orders,
            "recommendations": {name: recommend(rows, name) for name in floors},
            "initial_resampling_seconds": setup, "seconds": time.perf_counter() - t0}


def _sweep(entry: Entry, method: Method, quick: bool, q_ref: dict, floors: dict):
    sweep = entry.sweep(method, quick)
    rows, qs = [], []
    for n in sweep.points:
        for steps in sweep.steps:
            row, q = measure(entry, n, steps, method, min_time=0.05 if quick else 0.3)
            row["errors"] = entry.errors(q, q_ref) if q is not None else None
            rows.append(row)
            qs.append(q)
    return rows, _orders(entry, rows, qs, floors)


# --- analysis -----------------------------------------------------------------------------------
def _num(x) -> float:
    """A float, NaN for None (results read back from JSON hold null for NaN)."""
    return float("nan") if x is None else float(x)


def _measured(rows: list[dict], name: str, method: str | None = None) -> list[dict]:
    return [r for r in rows if r.get("errors") and np.isfinite(_num(r["errors"].get(name)))
            and (method is None or r["method"] == method)]


def pareto(rows: list[dict], name: str, method: str) -> list[dict]:
    """The runs of ``method`` that no cheaper run of it beats in error ``name`` (by wall)."""
    front, best = [], np.inf
    for r in sorted(_measured(rows, name, method), key=lambda r: r["wall"]):
        if r["errors"][name] < best:
            front.append(r)
            best = r["errors"][name]
    return front


def recommend(rows: list[dict], name: str, budgets=BUDGETS) -> dict:
    """For each error budget: the cheapest measured run (any method) that meets it."""
    out = {}
    for budget in budgets:
        ok = [r for r in _measured(rows, name) if r["errors"][name] <= budget]
        if ok:
            r = min(ok, key=lambda r: r["wall"])
            out[f"{budget:g}"] = {k: r[k] for k in ("method", "N", "dt", "wall")}
            out[f"{budget:g}"]["error"] = r["errors"][name]
        else:
            out[f"{budget:g}"] = None
    return out


# --- figures ------------------------------------------------------------------------------------
_LINES = {"k1k2w": "-", "ktau": "--", "cartesian": ":"}
_MARKERS = "osD^v<>ph*"


def _styles(results: dict) -> dict:
    labels = list(results["orders"])
    forms = {r["method"]: r["formulation"] for r in results["runs"]}
    return {m: {"color": f"C{i % 10}", "marker": _MARKERS[i % len(_MARKERS)],
                "linestyle": _LINES.get(forms.get(m, "k1k2w"), "-")}
            for i, m in enumerate(labels)}


def plot(results: dict, path: Path) -> Path:
    """Work-precision panels (one per error) and the self-convergence panel."""
    plt = pyplot()
    names, styles = results["errors"], _styles(results)
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(5.2 * (len(names) + 1), 4.6))
    for ax, name in zip(axes, names, strict=False):
        for m, st in styles.items():
            pts = _measured(results["runs"], name, m)
            ax.loglog([r["wall"] for r in pts], [r["errors"][name] for r in pts],
                      st["marker"], color=st["color"], alpha=0.25, ms=3)
            front = pareto(results["runs"], name, m)
            if front:
                ax.loglog([r["wall"] for r in front], [r["errors"][name] for r in front],
                          color=st["color"], marker=st["marker"], linestyle=st["linestyle"],
                          ms=4, label=m)
        floor = _num(results["reference"]["uncertainty"].get(name))
        if np.isfinite(floor) and floor > 0:
            ax.axhline(floor, color="k", lw=0.8, ls=":", label="reference uncertainty")
        ax.set_xlabel("wall time of the stepping (s)")
        ax.set_ylabel(f"{name} error")
        ax.set_title(f"work-precision: {name}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    from matplotlib.ticker import LogLocator, NullFormatter, NullLocator

    for ax in axes:                          # minor tick labels of a short log axis overlap
        lo, hi = ax.get_xlim()               # 1, 2, 5 labelled over up to 2.5 decades, else 1
        labelled = (1.0, 2.0, 5.0) if lo <= 0 or np.log10(hi / lo) <= 2.5 else (1.0,)
        ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=labelled))
        ax.xaxis.set_major_formatter(lambda x, _: f"{x:g}")
        ax.xaxis.set_minor_locator(NullLocator() if len(labelled) > 1 else
                                   LogLocator(base=10.0, subs=(2.0, 5.0)))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax = axes[-1]
    primary = results["primary"]
    for m, st in styles.items():
        o = results["orders"].get(m, {})
        diffs = np.array([[_num(a), _num(b)] for a, b in o.get(f"{primary}_differences", [])])
        keep = np.isfinite(diffs[:, 1]) & (diffs[:, 1] > 0) if diffs.size else []
        if diffs.size and np.any(keep):
            order = _num(o.get(primary))
            ax.loglog(diffs[keep, 0], diffs[keep, 1], color=st["color"], marker=st["marker"],
                      linestyle=st["linestyle"], ms=4,
                      label=f"{m}: order {order:.2f}" if np.isfinite(order) else m)
    if not ax.lines:                         # fewer than two stable halvings: no order
        from matplotlib.ticker import AutoLocator, ScalarFormatter

        ax.xaxis.set_major_locator(AutoLocator())
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.text(0.5, 0.5, "no self-convergence:\nfewer than three stable dt", ha="center",
                va="center", transform=ax.transAxes, fontsize=9)
    ax.set_xlabel("dt")
    ax.set_ylabel(f"|q(dt) - q(dt/2)|, {primary}")
    n_o = {o.get("N") for o in results["orders"].values() if o.get("N")}
    ax.set_title(f"self-convergence at N = {', '.join(map(str, sorted(n_o)))}", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(results["title"] + (" (quick)" if results["quick"] else ""), fontsize=11)
    fig.tight_layout()
    return save(fig, path)


# --- command line -------------------------------------------------------------------------------
def run_from_args(args) -> int:
    """Run ``filvtk bench accuracy`` (options: :mod:`filvtk.bench.options`); exit code."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(ENTRIES) if args.model == "all" else [args.model]
    for name in names:
        entry = ENTRIES.get(name)
        if entry is None or not entry.available:
            why = (f"examples/{entry.example.name} is not in the tree yet" if entry else
                   "no benchmark entry yet (its example, examples/clover.toml, was missing "
                   "when the benchmark was written)")
            print(f"filvtk bench accuracy: {name}: skipped: {why}", file=sys.stderr)
            if args.model != "all":
                return 2
            continue
        res = run_entry(entry, quick=args.quick)
        write_json(out / f"accuracy_{name}.json", res)
        plot(res, out / f"accuracy_{name}.png")
        print(f"{name}: {out / f'accuracy_{name}.json'}, {out / f'accuracy_{name}.png'} "
              f"({res['seconds']:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``benchmarks/accuracy.py``: the same as ``filvtk bench accuracy``."""
    parser = argparse.ArgumentParser(prog="benchmarks/accuracy.py", description=ACCURACY)
    accuracy_arguments(parser)
    return run_from_args(parser.parse_args(argv))
