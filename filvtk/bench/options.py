"""Command-line options of ``filvtk bench`` (argparse only: cheap to import for ``--help``).

The same definitions serve ``filvtk bench ...`` (:mod:`filvtk.cli`) and the thin scripts
``benchmarks/accuracy.py``, ``benchmarks/stability.py`` and ``benchmarks/performance.py``.
This module imports no benchmark: the benchmarks import it for their options and help texts,
and the command line calls each one's ``run_from_args`` (:func:`filvtk.cli.cmd_bench`).
"""

from __future__ import annotations

import argparse

#: models of ``filvtk bench accuracy`` (the keys of filvtk.bench.models.ENTRIES)
MODELS = ("curvature_flow", "vortex", "kirchhoff", "kirchhoff_contact")
#: cases of ``filvtk bench stability`` (the keys of filvtk.bench.stability.CASES)
CASES = ("curvature_zero", "extinction", "large_dt", "rod_long", "vortex_collapse",
         "rough_curve", "n4096")
DEFAULT_OUT = "out/benchmarks"

ACCURACY = ("Work-precision of every applicable scheme for MODEL: each (N, dt) of a sweep is "
            "run and timed (stepping only), the error of the model's quantity of interest "
            "is measured against a much finer reference run, and a scheme's run that goes "
            "unstable is a missing point. Writes DIR/accuracy_MODEL.json (every run, the "
            "observed orders, the cheapest run per error budget) and DIR/accuracy_MODEL.png "
            "(error against wall time, log-log, one line per scheme; self-convergence).")
STABILITY = ("The hard cases, each with a pass/fail verdict and a picture: curvature through "
             "zero, extinction, the largest stable dt per scheme and N (with the thesis's "
             "Table 2.4), the clover rod to t = 50, the vortex pair's collapse, a rough user "
             "curve, N = 4096. Writes DIR/stability.json, DIR/stability.png (dt_max against "
             "N) and DIR/stability_CASE.png. Exit code 1 when a verdict is fail or error.")
PERFORMANCE = ("Where the time of one step goes, per model at its example's N (FFT, explicit "
               "terms, tension solve, contact search, reconstruction, stepper, output), and "
               "the speed targets: curvature flow >= 3000 steps/s at N = 256, vortex pair "
               ">= 500 steps/s at N = 1024, clover full run <= 5 s. Writes "
               "DIR/performance.json.")


def _common(parser: argparse.ArgumentParser, quick: str | None) -> None:
    if quick:
        parser.add_argument("--quick", action="store_true", help=quick)
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help=f"folder for the JSON and PNG files (default: {DEFAULT_OUT})")


def accuracy_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", choices=[*MODELS, "all"],
                        help="the model: curvature_flow (thesis curve, L and shape at "
                             "t* = 0.75), vortex (pair, collapse time), kirchhoff (clover "
                             "rod, writhe), or all (every available one)")
    _common(parser, "fewer grids and time steps and a cheaper reference (about a minute "
                    "per model; the full study takes several minutes)")


def stability_arguments(parser: argparse.ArgumentParser) -> None:
    _common(parser, "smaller grids and shorter runs (about a minute; full: about 15 minutes)")
    parser.add_argument("--case", action="append", choices=CASES, metavar="NAME",
                        help=f"run only this case (repeatable; the other cases' results in "
                             f"DIR/stability.json are kept): {', '.join(CASES)}")


def performance_arguments(parser: argparse.ArgumentParser) -> None:
    _common(parser, "fewer profiled steps (about 20 s)")


def add_bench_commands(parser: argparse.ArgumentParser) -> None:
    """The ``accuracy``, ``stability`` and ``performance`` sub-commands of ``filvtk bench``."""
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK", required=True)
    accuracy_arguments(sub.add_parser("accuracy", help="what accuracy costs in time, per "
                                      "scheme (work-precision diagram)", description=ACCURACY))
    stability_arguments(sub.add_parser("stability", help="the hard-case stability suite "
                                       "(verdicts and pictures)", description=STABILITY))
    performance_arguments(sub.add_parser("performance", help="time split of one step per "
                                         "model; speed targets", description=PERFORMANCE))

