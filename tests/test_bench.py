"""The fast subset of the benchmarks (filvtk.bench): observed orders and stability verdicts.

The full studies are ``filvtk bench accuracy MODEL`` and ``filvtk bench stability``; these tests
run their quick settings (or a few runs of them) and check physical facts: convergence orders of
the IMEX schemes, the collapse time of the vortex pair, the hard cases' verdicts.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from filvtk.bench import hard_cases, options, rough_case, stability
from filvtk.bench.accuracy import measure, pareto, recommend, run_entry
from filvtk.bench.common import observed_order
from filvtk.bench.models import (
    CURVATURE_FLOW,
    ENTRIES,
    KIRCHHOFF,
    VORTEX,
    CurvatureProbe,
    Method,
)


# --- helpers ------------------------------------------------------------------------------------
def test_observed_order_recovers_a_power_law_and_ignores_the_floor():
    dts = 0.1 / 2.0 ** np.arange(6)
    errors = 3.0 * dts**4
    assert observed_order(dts, errors) == pytest.approx(4.0, abs=1e-9)
    floored = np.maximum(errors, 1e-9)                    # the two finest hit a floor of 1e-9
    assert observed_order(dts, floored, floor=1e-9) == pytest.approx(4.0, abs=1e-9)
    assert np.isnan(observed_order(dts[:1], errors[:1]))


def test_curvature_probe_finds_the_crossing_of_a_blow_up():
    """kappa = 1 / (0.8 - t) reaches 5 at t = 0.6 exactly; samples every 1e-3."""
    probe = CurvatureProbe()
    probe.t = list(np.arange(0.0, 0.7, 1e-3))
    probe.kappa = [1.0 / (0.8 - t) for t in probe.t]
    assert probe.crossing(5.0) == pytest.approx(0.6, abs=1e-9)
    assert np.isnan(probe.crossing(100.0))                 # never reached


def test_extinction_time_is_read_from_the_run_ended_message():
    msg = "t = 1.49: the curve has shrunk to a point (L = 0.157); extinction at t ~ 1.493"
    assert hard_cases.extinction_estimate(msg) == 1.493
    assert np.isnan(hard_cases.extinction_estimate("something else"))


def test_rough_outcomes_are_classified():
    k = np.array([40.0, 3.0, 1.2])
    base = {"status": "ok", "max_curvature": k, "distance": 0.01, "closure_error": 1e-6}
    assert rough_case.classify_rough(base) == "smoothed"
    assert rough_case.classify_rough({**base, "closure_error": 0.3}) == \
        "smoothed a different curve"
    assert rough_case.classify_rough({**base, "max_curvature": k[::-1]}) == "not smoothed"
    unstable = {"status": "unstable", "message": "unstable at t = 0: length L = -3 <= 0"}
    assert rough_case.classify_rough(unstable) == "unclear failure"
    assert rough_case.classify_rough({**unstable, "message": "... reduce time.dt"}) == \
        "rejected clearly"


def test_command_line_choices_match_the_registries():
    assert tuple(stability.CASES) == options.CASES
    assert tuple(ENTRIES) == options.MODELS


# --- accuracy -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def curvature_flow_study():
    return run_entry(CURVATURE_FLOW, quick=True, methods=["sbdf1", "sbdf2", "sbdf4"],
                     log=lambda *a: None)


def test_sbdf_orders_on_the_thesis_curve(curvature_flow_study):
    """Self-convergence at N = 128: SBDF1, SBDF2 at orders 1 and 2; SBDF4 above 3 by dt ~ 3e-3
    (it reaches 4 only below dt ~ 1e-3 on this curve: see docs/accuracy.md)."""
    orders = curvature_flow_study["orders"]
    assert orders["sbdf1"]["length"] == pytest.approx(1.0, abs=0.2)
    assert orders["sbdf2"]["length"] == pytest.approx(2.0, abs=0.3)
    assert orders["sbdf2"]["shape"] == pytest.approx(2.0, abs=0.3)
    assert orders["sbdf4"]["shape"] > 3.2
    assert orders["sbdf4"]["length"] > 3.2


def test_work_precision_favours_the_high_order_scheme(curvature_flow_study):
    runs = curvature_flow_study["runs"]
    assert all(r["status"] == "ok" for r in runs if r["method"] != "sbdf1")   # none unstable
    coarse = [r for r in runs if r["method"] == "sbdf1" and r["status"] != "ok"]
    assert coarse and all("closure_error" in r["message"] and r["dt"] > 6e-3 for r in coarse)
    best = recommend(runs, "length")
    assert best["1e-05"] is not None and best["1e-05"]["method"] != "sbdf1"
    fronts = {m: pareto(runs, "shape", m) for m in ("sbdf1", "sbdf4")}
    assert min(r["errors"]["shape"] for r in fronts["sbdf4"]) < \
        1e-2 * min(r["errors"]["shape"] for r in fronts["sbdf1"])


def test_spatial_convergence_is_spectral(curvature_flow_study):
    """At the smallest dt, doubling N from 64 to 128 cuts the SBDF4 shape error 30-fold."""
    runs = [r for r in curvature_flow_study["runs"] if r["method"] == "sbdf4"]
    finest = max(r["steps"] for r in runs)
    err = {r["N"]: r["errors"]["shape"] for r in runs if r["steps"] == finest}
    assert err[128] < err[64] / 30


def test_a_curve_compared_from_another_base_point_is_the_same_curve():
    """The slid distance finds the shift along the curve between two base points."""
    from filvtk.bench.models import _max_distance, _slid_distance

    a = np.linspace(0, 2 * np.pi, 256, endpoint=False)

    def curve(s):
        return np.stack([np.sin(2 * s), np.cos(s), np.sin(s) + 2 * np.cos(2 * s)], axis=1)

    assert _max_distance(curve(a + 0.3), curve(a)) > 0.5
    assert _slid_distance(curve(a + 0.3), curve(a)) < 1e-10
    bumped = curve(a + 0.3) + [0.0, 0.0, 1e-3]
    assert _slid_distance(bumped, curve(a)) == pytest.approx(1e-3, rel=1e-3)


def test_k_tau_is_measured_against_the_same_curve():
    """k-tau pins the tangential velocity at the base point (k1k2w: mean zero): compared
    after the slide along the curve, its shape at t* is that of the reference to the
    spatial error of N = 128 (it read 0.74 compared point by point)."""
    study = run_entry(CURVATURE_FLOW, quick=True, methods=["ktau sbdf4"], log=lambda *a: None)
    runs = [r for r in study["runs"] if r["N"] == 128 and r["status"] == "ok"]
    finest = max(runs, key=lambda r: r["steps"])
    assert finest["errors"]["shape"] < 1e-3
    assert study["orders"]["ktau sbdf4"]["shape"] > 2.5         # 2.9 quick, 3.86 in full


def test_a_run_whose_last_frame_breaks_an_invariant_is_a_missing_point():
    """The clover rod with SBDF3 at dt = 0.01 reaches t* with a writhe off by 5 but a curve
    that no longer closes: unstable, as filvtk run says (exit 3), not an error value."""
    from filvtk.bench.accuracy import measure
    from filvtk.bench.models import KIRCHHOFF, Method

    row, quantity = measure(KIRCHHOFF, 256, 75, Method("sbdf3"))
    assert row["status"] == "unstable" and quantity is None
    assert "closure_error = 0.929 > 0.05" in row["message"]
    row, quantity = measure(KIRCHHOFF, 256, 300, Method("sbdf3"))     # the example's dt
    assert row["status"] == "ok" and abs(quantity["writhe"] - 0.7317) < 1e-3


def test_vortex_collapse_time_converges_at_second_order():
    """CNLF, N = 256: the time the curvature reaches 5 converges to about 0.7729, at order
    ~2 by dt ~ 6e-4 (1.8 measured; 1.1 between dt = 2.5e-3 and 1.25e-3)."""
    times = {}
    for steps in (640, 1280, 2560):
        row, q = measure(VORTEX, 256, steps, Method("cnlf"), min_time=0.0)
        assert row["status"] == "ended", row["message"]            # a clean collapse stop
        times[steps] = q["collapse_time"]
    d1, d2 = abs(times[640] - times[1280]), abs(times[1280] - times[2560])
    assert 1.5 < np.log2(d1 / d2) < 2.5
    assert times[2560] == pytest.approx(0.7729, abs=1e-3)


def test_clover_writhe_converges_at_second_order_with_sbdf2():
    """The clover rod at N = 256: Wr(0.75) ~ 0.7317 (writhing, before contact), SBDF2's
    self-convergence order ~2 between dt = 1.25e-3 and 6.25e-4 (1.96 measured)."""
    wr = {}
    for steps in (300, 600, 1200):
        row, q = measure(KIRCHHOFF, 256, steps, Method("sbdf2"), min_time=0.0)
        assert row["status"] == "ok", row["message"]
        wr[steps] = q["writhe"]
    d1, d2 = abs(wr[300] - wr[600]), abs(wr[600] - wr[1200])
    assert 1.5 < np.log2(d1 / d2) < 2.5
    assert wr[1200] == pytest.approx(0.7317, abs=1e-3)


def test_the_rod_in_contact_entry_simulates_the_same_rod_at_every_n():
    """kirchhoff_contact: at N = 128, 256, 512 the contact range is 2 radius and the excluded
    arclength the same (20 x 2 radius / 10), the clover's range at N = 256."""
    from filvtk.bench.models import CONTACT_RADIUS, KIRCHHOFF_CONTACT
    from filvtk.simulation import Simulation

    assert CONTACT_RADIUS == pytest.approx(5 * 2 * np.pi / 256)
    for n in (128, 256, 512):
        sim = Simulation(KIRCHHOFF_CONTACT.scene(n, 9600, Method("sbdf3")), progress=False)
        contact = sim.model.effects[0]
        assert contact.cutoff == pytest.approx(2 * CONTACT_RADIUS)
        assert contact.exclude == 20 * n // 256
        assert sim.scene.end == 12.0 and sim.dt == pytest.approx(12.0 / 9600)


# --- stability ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("stability")
    cases = ["curvature_zero", "extinction", "rod_long", "vortex_collapse", "rough_curve",
             "n4096"]
    return stability.run_suite(quick=True, out=out, cases=cases, log=lambda *a: None), out


def test_curvature_passes_through_zero_in_both_gauges(suite):
    case = suite[0]["cases"]["curvature_zero"]
    assert case["verdict"] == "pass", case["checks"]
    assert case["runs"]["ktau"]["status"] == "unstable"           # the Frenet baseline stops
    assert case["runs"]["ktau"]["time"] < hard_cases.KTAU_BREAKDOWN + 0.01


def test_extinction_stops_cleanly_at_r2_slope_minus_two(suite):
    case = suite[0]["cases"]["extinction"]
    for key, ok in case["checks"].items():
        if "lambda3" not in key:
            assert ok, key
    circle = case["runs"]["circle r0 = 1"]
    assert circle["extinction_message"] == pytest.approx(0.5, abs=5e-3)
    lam = case["runs"]["thesis curve, lambda3 gauge"]
    assert lam["status"] in ("ended", "unstable")                 # never a silent wrong end


def test_clover_rod_keeps_its_link_and_its_thickness(suite):
    """Quick: the clover to t = 5 (writhing and contact): Lk = 5 held, energy monotone."""
    case = suite[0]["cases"]["rod_long"]
    assert case["verdict"] == "pass", case["summary"]
    assert case["link_drift"] < 0.05
    assert case["writhe_end"] > 2.0                   # it has writhed into the clover


def test_vortex_pair_collapses_without_blowing_up(suite):
    case = suite[0]["cases"]["vortex_collapse"]
    assert case["verdict"] == "pass", case["summary"]


def test_rough_curve_is_smoothed_or_flagged(suite):
    runs = {(r["noise"], r["N"], r["dt"]): r for r in suite[0]["cases"]["rough_curve"]["runs"]}
    assert runs[(0.003, 1024, 1e-5)]["outcome"] == "smoothed"
    # at N = 256 the 0.3 % noise is not resolved (its frames do not close): never "smoothed"
    assert runs[(0.003, 256, 1e-5)]["outcome"] in ("smoothed a different curve",
                                                   "rejected clearly")
    assert all(r["outcome"] != "not smoothed" for r in runs.values())


def test_n4096_runs_at_the_n256_time_step(suite):
    case = suite[0]["cases"]["n4096"]
    assert case["verdict"] == "pass", case["summary"]
    assert case["length_difference"] < 1e-6


def test_suite_writes_json_and_pictures(suite):
    results, out = suite
    data = json.loads((out / "stability.json").read_text())
    assert data["verdicts"] == results["verdicts"]
    assert data["thesis_table_2_4"]["N"] == [128, 256, 512]
    assert data["speed"]["steps_per_second"] > 0
    for case in results["cases"].values():
        assert (out / case["picture"]).stat().st_size > 10_000


def test_explicit_dt_max_scales_like_h2_while_k1k2w_does_not():
    """Largest stable dt to t = 0.5: RK4 in x, y, z loses a factor ~4 per doubling of N;
    k1k2w SBDF4 stays at its largest tried dt (0.5 / 8) on both grids.  (N = 32 does not
    resolve the explicit solution at t = 0.5 at any dt.)"""
    from filvtk.bench import dtmax

    explicit = [{"N": n, "dt_max": dtmax.largest_stable_dt(
        "cartesian", n, 0.5, *dtmax.search_start("cartesian", n, 0.5))[0]} for n in (64, 128)]
    assert -3.0 <= dtmax.scaling_exponent(explicit) <= -1.5
    for n in (64, 128):
        dt, why = dtmax.largest_stable_dt("k1k2w", n, 0.5, *dtmax.search_start("k1k2w", n, 0.5))
        assert (dt, why) == (0.5 / dtmax.MIN_STEPS, "lower bound")
    assert 0.5 / dtmax.MIN_STEPS > 40 * explicit[1]["dt_max"]


def test_a_stable_dt_whose_curve_no_longer_closes_is_not_one_a_run_accepts():
    """To t = 1 (the curvature's zero at t = 1.015) eight k1k2w SBDF4 steps stay bounded and
    smooth (stable), but the curve rebuilt from the curvatures misses closing by far, which
    the run's closure guard stops (exit 3): "unresolved" when guarded.  The largest dt a run
    accepts there is about 0.02, still hundreds of times the explicit method's (2.9e-5)."""
    from filvtk.bench import dtmax

    assert dtmax.outcome("k1k2w", 128, 8, 1.0) == "stable"
    assert dtmax.outcome("k1k2w", 128, 8, 1.0, guarded=True) == "unresolved"
    assert dtmax.outcome("k1k2w", 128, 64, 1.0, guarded=True) == "stable"
    dt, why = dtmax.largest_stable_dt("k1k2w", 128, 1.0, *dtmax.search_start("k1k2w", 128, 1.0),
                                      guarded=True)
    assert 0.015 < dt < 0.03 and why == "unresolved"


def test_bench_command_line_runs_a_case_and_reports_its_verdict(tmp_path, capsys):
    from filvtk.cli import main

    assert main(["bench", "stability", "--quick", "--case", "n4096", "--out",
                 str(tmp_path)]) == 0
    data = json.loads((tmp_path / "stability.json").read_text())
    assert data["verdicts"] == {"n4096": "pass"}
    assert (tmp_path / "stability_n4096.png").is_file()
    assert "n4096 pass" in capsys.readouterr().out


@pytest.mark.parametrize("argv,benchmark", [
    (["accuracy", "vortex", "--quick"], "accuracy"),
    (["stability", "--case", "extinction"], "stability"),
    (["performance", "--quick"], "performance"),
])
def test_bench_command_line_hands_its_arguments_to_the_chosen_benchmark(
        argv, benchmark, tmp_path, monkeypatch):
    """``filvtk bench NAME`` calls filvtk.bench.NAME.run_from_args with the parsed options and
    returns its exit code (the benchmarks themselves are not run here)."""
    import importlib

    from filvtk.cli import main

    calls = []
    for name in ("accuracy", "stability", "performance"):
        module = importlib.import_module(f"filvtk.bench.{name}")
        monkeypatch.setattr(module, "run_from_args",
                            lambda args, name=name: calls.append((name, args)) or 7)
    assert main(["bench", *argv, "--out", str(tmp_path)]) == 7
    assert [name for name, _ in calls] == [benchmark]
    args = calls[0][1]
    assert args.benchmark == benchmark and args.out == str(tmp_path)
    assert getattr(args, "quick", False) == ("--quick" in argv)
