"""The invariant guards (filvtk/guards.py, theory 7.6): runs whose invariants break stop with
exit 3 naming the quantity, never "ok"; good runs are not stopped.

The two wrong answers of issue 14 are reproduced: a uniformly twisted ring at 64 points with
SBDF2 (its curve stops closing, Lk drifts from 3 to -0.96) and the clover with SBDF3 at
dt = 0.01.  The link guard works on a Deferred diagnostic: it is checked in the writer
process, and must stop the run all the same.
"""

from __future__ import annotations

import math

import h5py
import pytest
from conftest import EXAMPLES

from filvtk import Simulation, cli, load_scene
from filvtk.errors import UnstableRun
from filvtk.frame import Frame
from filvtk.guards import CLOSURE_LIMIT, LINK_TOLERANCE, Guard, Invariant, _Check
from filvtk.output.diagnostics import read_diagnostics_csv

CLOVER = EXAMPLES / "clover.toml"
#: issue 14, point 7: the clover changed to a uniformly twisted ring at 64 points
TWISTED = ["grid.points=64", "time.dt=0.002", 'time.scheme="sbdf2"', "time.end=10",
           "filament.0.twist.total=3.0", 'filament.0.twist.profile="uniform"',
           "filament.0.perturbation.mode=2", "filament.0.perturbation.amplitude=0.02",
           "physics.drag.translational=1.0", "physics.drag.rotational=1.0"]


def _run(capsys, out, *sets) -> tuple[int, str]:
    code = cli.main(["run", str(CLOVER), "--out", str(out), "--quiet",
                     *[x for s in sets for x in ("--set", s)]])
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    return code, err.strip()


def _frames_claimed(line: str) -> int:
    return int(line.split("; ")[-1].split(" frame")[0])


@pytest.mark.parametrize("background", ["1", "0"], ids=["background", "in-process"])
def test_the_twisted_ring_that_stops_closing_is_stopped(tmp_path, capsys, monkeypatch,
                                                        background):
    monkeypatch.setenv("FILVTK_BACKGROUND_OUTPUT", background)
    out = tmp_path / "out"
    code, line = _run(capsys, out, *TWISTED)
    assert code == 3 and "closure_error" in line and f"> {CLOSURE_LIMIT:g}" in line, line
    assert "unstable at t = 0.9" in line                # exit 0 at t = 10 before
    times = read_diagnostics_csv(out / "diagnostics.csv")["time"]
    assert _frames_claimed(line) == len(times) == 9     # what it says it wrote, it wrote
    closure = read_diagnostics_csv(out / "diagnostics.csv")["closure_error"]
    assert closure.max() <= CLOSURE_LIMIT               # no bad frame was written
    with h5py.File(out / "state.h5", "r") as h5:
        assert len(h5["time"]) == 9


def test_the_clover_with_sbdf3_at_dt_0_01_is_stopped(tmp_path, capsys):
    code, line = _run(capsys, tmp_path / "out", "time.dt=0.01", "time.end=12")
    assert code == 3 and "closure_error = 0.315 > 0.05" in line and "t = 0.7" in line, line


@pytest.mark.parametrize("background", ["1", "0"], ids=["background", "in-process"])
def test_the_link_guard_stops_a_rod_whose_strands_pass_through_each_other(
        tmp_path, capsys, monkeypatch, background):
    """The clover at 64 points: contact cannot hold the strands apart, Lk jumps by -1.1 at
    t = 1.4 (link is a Deferred diagnostic: with a writer process, that process checks it)."""
    monkeypatch.setenv("FILVTK_BACKGROUND_OUTPUT", background)
    out = tmp_path / "out"
    code, line = _run(capsys, out, "grid.points=64", "time.end=3")
    assert code == 3 and "unstable at t = 1.4: link = " in line, line
    assert f"more than {LINK_TOLERANCE:g}" in line and "pass through each other, which " \
        "contact forbids: the solution is no longer resolved; reduce time.dt or increase " \
        "grid.points; " in line                     # the invariant's meaning, then its advice
    link = read_diagnostics_csv(out / "diagnostics.csv")["link"]
    assert len(link) == _frames_claimed(line) == 14
    assert abs(link - 5).max() < LINK_TOLERANCE


def test_the_guard_stops_simulation_frames_too():
    scene = load_scene(CLOVER, overrides={"time.dt": 0.01, "time.end": 1.0})
    with pytest.raises(UnstableRun) as err:
        for frame in Simulation(scene, progress=False).frames():
            assert frame.diagnostics["closure_error"] <= CLOSURE_LIMIT
    assert err.value.quantity.startswith("closure_error") and err.value.time == pytest.approx(0.7)


@pytest.mark.parametrize("example", ["clover.toml", "plectoneme.toml", "vortex_pair.toml",
                                     "thesis_curve.toml"])
def test_the_examples_early_frames_pass_the_guards(example):
    scene = load_scene(EXAMPLES / example, overrides={"time.end": 0.5})
    sim = Simulation(scene, progress=False)
    frames = list(sim.frames())
    assert frames[-1].time == pytest.approx(0.5) and sim.guard.checks


# --------------------------------------------------------------------------- the rules
def _frame(t: float, **diagnostics) -> Frame:
    return Frame(t, 0, [], (True,), diagnostics)


def _guard(*invariants: Invariant) -> Guard:
    return Guard(_Check(inv, inv.limit) for inv in invariants)


def test_at_most_and_at_least_and_nan():
    guard = _guard(Invariant("closure_error", "at_most", "m", limit=0.05),
                   Invariant("elastic_energy", "at_least", "m", tolerance=1e-3, limit=3.0))
    guard.check(_frame(0.0, closure_error=0.01, elastic_energy=3.0))
    guard.check(_frame(0.1, closure_error=0.05, elastic_energy=2.998))     # within 1e-3
    for bad in ({"closure_error": 0.051}, {"closure_error": math.nan},
                {"elastic_energy": 2.99}):
        with pytest.raises(UnstableRun) as err:
            guard.check(_frame(0.2, **{"closure_error": 0.0, "elastic_energy": 3.1, **bad}))
        assert err.value.time == 0.2 and err.value.detail == "m"


def test_a_value_that_is_not_a_number_is_said_so_with_the_advice_apart():
    """NaN breaks every rule, at the first frame too, where nothing has drifted yet; the
    advice is the message's end and travels apart (the initial state's error leaves it out),
    also through pickling (the writer process sends it)."""
    import pickle

    guard = _guard(Invariant("link", "conserved", "Lk is conserved", advice="reduce time.dt",
                             tolerance=0.1))
    with pytest.raises(UnstableRun) as err:
        guard.check(_frame(0.0, link=math.nan))
    assert str(err.value) == "unstable at t = 0: link = nan is not a number: Lk is conserved: " \
        "reduce time.dt"
    back = pickle.loads(pickle.dumps(err.value))
    assert (back.quantity, back.detail, back.advice) == ("link = nan is not a number",
                                                         "Lk is conserved", "reduce time.dt")
    assert str(back) == str(err.value)
    assert str(UnstableRun(1.0, "q", advice="a")) == "unstable at t = 1: q: a"


def test_conserved_with_and_without_modulo():
    strict = _guard(Invariant("link", "conserved", "m", tolerance=0.1))
    passing = _guard(Invariant("link", "conserved", "m", tolerance=0.1, modulo=2.0))
    for guard in (strict, passing):
        guard.check(_frame(0.0, link=3.0))
        guard.check(_frame(0.1, link=3.09))
    with pytest.raises(UnstableRun, match="drifted by -2"):
        strict.check(_frame(0.2, link=0.98))
    passing.check(_frame(0.2, link=1.02))               # a strand passage: Lk - 2
    with pytest.raises(UnstableRun, match=r"modulo 2"):
        passing.check(_frame(0.3, link=2.0))


def test_non_increasing_per_filament_and_restore():
    inv = Invariant("length", "non_increasing", "m", tolerance=1e-6)
    guard = _guard(inv)
    guard.check(_frame(0.0, length=[2.0, 4.0]))
    guard.check(_frame(0.1, length=[1.5, 3.0]))
    with pytest.raises(UnstableRun, match="length_1 = 3.5 rose by 0.5"):
        guard.check(_frame(0.2, length=[1.4, 3.5]))     # the second filament grew
    resumed = _guard(inv)                               # from the csv rows kept
    resumed.restore([{"time": 0.0, "length_0": 2.0, "length_1": 4.0},
                     {"time": 0.1, "length_0": 1.5, "length_1": 3.0}])
    with pytest.raises(UnstableRun, match="length_1"):
        resumed.check(_frame(0.2, length=[1.4, 3.5]))
    resumed.check(_frame(0.2, length=[1.4, 3.0 + 1e-6]))   # within 1e-6 of 4


def test_a_deferred_value_is_left_to_whoever_resolves_the_frame():
    from filvtk.frame import Deferred

    guard = _guard(Invariant("link", "conserved", "m", tolerance=0.1))
    guard.check(_frame(0.0, link=3.0))
    later = Deferred(("link",), lambda: {"link": 9.0})
    guard.check(_frame(0.1, link=later))                # not computed: not checked
    with pytest.raises(UnstableRun):
        guard.check(_frame(0.1, link=later).resolve())


def test_the_models_declare_their_invariants():
    rod = Simulation(load_scene(CLOVER, overrides={"time.end": 0.1}), progress=False)
    assert list(rod.guard.checks) == ["closure_error", "link", "energy", "elastic_energy"]
    assert rod.guard.checks["elastic_energy"].limit == pytest.approx(math.pi)  # 2 pi^2 A / L
    loose = Simulation(load_scene(CLOVER, overrides={"time.end": 0.1,
                                                     "effects.contact.enabled": False}),
                       progress=False)
    assert loose.guard.checks["link"].invariant.modulo == 2.0      # strands may pass
    flow = Simulation(load_scene(EXAMPLES / "thesis_curve.toml"), progress=False)
    assert list(flow.guard.checks) == ["closure_error", "length", "link"]


def test_the_energy_guard_does_not_move_with_the_scene():
    """The energy's body-force potential -f . oint X ds grows with the distance from the
    origin: the same rise of 0.05 was a stop at the origin and passed 1e6 above it (1e-6 of
    an energy of 6e7).  The rise is now measured against the first elastic energy, which does
    not move with the scene."""
    from filvtk.guards import ENERGY_DISSIPATES

    for offset in (0.0, 6.283e7):
        guard = _guard(ENERGY_DISSIPATES)
        guard.check(_frame(0.0, energy=9.47 + offset, elastic_energy=3.2))
        guard.check(_frame(0.1, energy=9.40 + offset, elastic_energy=3.19))
        guard.check(_frame(0.2, energy=9.40 + 3e-6 + offset, elastic_energy=3.19))   # 1e-6
        with pytest.raises(UnstableRun, match="of the first elastic_energy 3.2"):
            guard.check(_frame(0.3, energy=9.45 + offset, elastic_energy=3.19))
    resumed = _guard(ENERGY_DISSIPATES)                    # the scale from the csv rows too
    resumed.restore([{"time": 0.0, "energy": 9.47 + 6.283e7, "elastic_energy": 3.2}])
    with pytest.raises(UnstableRun, match="elastic_energy 3.2"):
        resumed.check(_frame(0.3, energy=9.52 + 6.283e7, elastic_energy=3.19))
