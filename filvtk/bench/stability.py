"""The hard cases, each with a pass/fail verdict and a picture; and dt_max against N.

    filvtk bench stability [--quick] [--out DIR] [--case NAME ...]

Cases (:data:`CASES`):

- ``curvature_zero``: the thesis curve past t = 1.015, where min kappa passes close to 0, in
  both gauges (k1k2w), with the Frenet kappa-tau run as the contrast;
- ``extinction``: the thesis curve (both gauges) and a circle shrink to a point: a clean stop
  at the right time, r^2 = r0^2 - 2 (t - t0) near the end;
- ``large_dt``: largest stable dt per scheme and N, with the thesis's Table 2.4
  (:mod:`filvtk.bench.dtmax`; the picture is ``stability.png``);
- ``rod_long``: the clover rod (Tw = 5, contact) to t = 50 (when examples/clover.toml exists);
- ``vortex_collapse``: the vortex pair of examples/vortex_pair.toml up to its collapse;
- ``rough_curve``: a noisy polyline file through the real scene loader: smoothed, or rejected
  with a clear one-line message;
- ``n4096``: curvature flow of the thesis curve at N = 4096 with the N = 256 time step.

Writes DIR/stability.json (``dt_max``, ``speed``, ``thesis_table_2_4`` as before, plus
``cases``), DIR/stability.png (dt_max against N, Table 2.4) and DIR/stability_CASE.png.
Runtime: full about 15 minutes (most of it the explicit method's dt_max at N = 512); --quick
about 1 minute.
"""

from __future__ import annotations

import argparse
import json
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from . import dtmax, hard_cases, rough_case
from .common import cached_initial_curves, write_json
from .options import STABILITY, stability_arguments

__all__ = ["CASES", "run_case", "run_suite", "main", "run_from_args"]


# --- the suite ----------------------------------------------------------------------------------
def _large_dt(quick: bool, out: Path, log=print) -> dict:
    ns = (64, 128) if quick else (128, 256, 512)
    table = dtmax.dt_table(ns, log=log, quick=quick)
    dtmax.plot(table, out / "stability.png")
    result = dtmax.verdict(table)
    p_exp, p_imp = result["exponent_explicit"], result["exponent_k1k2w"]
    r05 = ", ".join(f"{r:.0f}" for r in result["ratio_k1k2w_explicit_t05"])
    result["summary"] = (f"dt_max ~ N^{p_exp:.2f} (explicit RK4, to t = 0.5) and N^{p_imp:.2f} "
                         f"(k1k2w SBDF4, to t = 1); k1k2w/explicit to t = 0.5: {r05} at N = "
                         f"{', '.join(map(str, ns))}"
                         + ("; to t = 1: " + ", ".join(
                             f"{r:.0f}" for r in result["ratio_k1k2w_explicit_t1"])
                            if result["ratio_k1k2w_explicit_t1"] else ""))
    result["picture"] = "stability.png"
    result["table"] = dtmax.printable(table)
    return result


#: name -> (title, function(quick, out, log) -> result dict with "verdict" and "summary")
CASES: dict[str, tuple[str, Callable]] = {
    "curvature_zero": ("curvature through zero (thesis curve past t = 1.015, both gauges)",
                       hard_cases.curvature_zero),
    "extinction": ("extinction of a shrinking curve", hard_cases.extinction),
    "large_dt": ("largest stable dt per scheme and N (Table 2.4)", _large_dt),
    "rod_long": ("the clover rod at Tw = 5 with contact to t = 50", hard_cases.rod_long),
    "vortex_collapse": ("near-collapse of the vortex pair", hard_cases.vortex_collapse),
    "rough_curve": ("a rough user curve (noisy polyline file)", rough_case.run),
    "n4096": ("curvature flow at N = 4096 with the N = 256 dt", hard_cases.n4096),
}


def run_case(name: str, quick: bool, out: Path, log=print) -> dict:
    """One case; an exception inside it is a verdict "error" with its message."""
    title, func = CASES[name]
    t0 = time.perf_counter()
    try:
        result = func(quick, out, log=log)
    except Exception as err:  # a broken case must not hide the others
        result = {"verdict": "error", "summary": f"{type(err).__name__}: {err}",
                  "traceback": traceback.format_exc()}
    result = {"title": title, **result, "seconds": time.perf_counter() - t0}
    log(f"[{result['verdict'].upper()}] {name}: {result['summary']}")
    return result


def run_suite(quick: bool = False, out: str | Path = "out/benchmarks",
              cases: list[str] | None = None, log=print) -> dict:
    """Every case (or the named ones); writes stability.json and the pictures into ``out``.

    With named cases, the other cases' results already in ``out/stability.json`` (from a run
    with the same ``quick``) are kept.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict = {"quick": quick, "cases": _previous(out / "stability.json", quick, cases)}
    with cached_initial_curves():
        for name in cases or list(CASES):
            results["cases"][name] = run_case(name, quick, out, log)
        results["speed"] = dtmax.steps_per_second()
    results["cases"] = {k: results["cases"][k] for k in CASES if k in results["cases"]}
    if "large_dt" in results["cases"]:
        results["dt_max"] = results["cases"]["large_dt"].get("table")
    results["thesis_table_2_4"] = dtmax.THESIS_TABLE
    results["verdicts"] = {k: v["verdict"] for k, v in results["cases"].items()}
    results["seconds"] = time.perf_counter() - t0
    write_json(out / "stability.json", results)
    return results


def _previous(path: Path, quick: bool, cases: list[str] | None) -> dict:
    """The cases of an earlier stability.json worth keeping (none for a full suite run)."""
    if not cases or not path.is_file():
        return {}
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return dict(old.get("cases", {})) if old.get("quick") == quick else {}


def run_from_args(args) -> int:
    """Run ``filvtk bench stability`` (options: :mod:`filvtk.bench.options`); exit code 1
    when a verdict is fail or error."""
    results = run_suite(quick=args.quick, out=args.out, cases=args.case)
    print(f"{Path(args.out) / 'stability.json'}: "
          + ", ".join(f"{k} {v}" for k, v in results["verdicts"].items())
          + f" ({results['seconds']:.0f} s)")
    return 1 if any(v in ("fail", "error") for v in results["verdicts"].values()) else 0


def main(argv: list[str] | None = None) -> int:
    """``benchmarks/stability.py``: the same as ``filvtk bench stability``."""
    parser = argparse.ArgumentParser(prog="benchmarks/stability.py", description=STABILITY)
    stability_arguments(parser)
    return run_from_args(parser.parse_args(argv))
