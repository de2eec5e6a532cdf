"""Motion by curvature: known solutions, the length law, an independent x-y-z solver, orders,
the kappa -> 0 hard case, and conservation of Lk = Tw + Wr."""

from __future__ import annotations

import numpy as np
import pytest

from filvtk.errors import RunEnded, UnstableRun
from filvtk.scene import scene_from_dict
from filvtk.simulation import Simulation
from filvtk.spectral import Grid

THESIS = {"shape": "thesis_curve"}


def make_scene(filament, points=256, dt=1e-3, end=1.0, every=0.1, **time):
    return scene_from_dict({
        "model": "curvature_flow", "grid": {"points": points},
        "time": {"dt": dt, "end": end, **time}, "filament": [filament],
        "output": {"every": every, "checkpoint_every": every}})


def run_frames(scene):
    sim = Simulation(scene, progress=False)
    return sim, list(sim.frames())


def thesis_xyz(a):
    return np.stack([np.sin(2 * a), np.cos(a), np.sin(a) + 2 * np.cos(2 * a)], axis=-1)


# --- an independent explicit solver: X_t = kappa N + W T in x, y, z (RK4) ------------------------
def xyz_rate(g, x):
    """Motion by curvature with the equal-arclength tangential velocity (mean zero)."""
    xa = g.deriv(x.T).T
    sa = np.linalg.norm(xa, axis=1)
    t = xa / sa[:, None]
    kn = g.deriv(t.T).T / sa[:, None]
    rate = sa * np.sum(kn * kn, axis=1)
    w, _ = g.antideriv(rate)                 # W_a = s_a k^2 - <s_a k^2>
    w -= w.mean()                            # the grid's slide along the curve: mean zero
    return kn + w[:, None] * t


def xyz_solve(x, t_end, dt):
    g = Grid(x.shape[0])
    for _ in range(round(t_end / dt)):
        k1 = xyz_rate(g, x)
        k2 = xyz_rate(g, x + 0.5 * dt * k1)
        k3 = xyz_rate(g, x + 0.5 * dt * k2)
        k4 = xyz_rate(g, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def hausdorff(a, b):
    from scipy.spatial import cKDTree

    return max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max())


# --- tests ---------------------------------------------------------------------------------------
def test_shrinking_circle_exact_radius():
    r0 = 1.3
    t_end = 0.9 * r0**2 / 2
    scene = make_scene({"shape": "circle", "radius": r0}, points=32, dt=t_end / 3200,
                       end=t_end, every=t_end / 8)
    _, frames = run_frames(scene)
    for fr in frames:
        exact = np.sqrt(r0**2 - 2 * fr.time)
        assert abs(fr.diagnostics["length"][0] / (2 * np.pi) - exact) < 1e-8
        x = fr.filaments[0]["X"]
        assert np.max(np.abs(np.linalg.norm(x - x.mean(axis=0), axis=1) - exact)) < 1e-8
        assert np.linalg.norm(x.mean(axis=0)) < 1e-7            # the centre stays put
        assert np.max(np.abs(fr.filaments[0]["curvature"] - 1 / exact)) < 1e-6 / exact


def test_extinction_stops_cleanly():
    scene = make_scene({"shape": "circle", "radius": 1.0}, points=32, dt=1e-3, end=0.6,
                       every=0.05)
    sim, frames = run_frames(scene)
    assert "extinction at t ~ 0.5" in sim.message
    assert 0.45 <= frames[-1].time < 0.5
    assert frames[-1].diagnostics["closure_error"] < 3e-3       # the last state is accurate
    assert frames[-1].diagnostics["length"][0] < 2 * np.pi * 0.33


def test_length_law_along_a_run():
    """L(t2) - L(t1) = -int oint kappa^2 ds dt (Simpson in time over the frames)."""
    scene = make_scene(THESIS, points=128, dt=1e-3, end=0.5, every=0.01)
    _, frames = run_frames(scene)
    t = np.array([f.time for f in frames])
    length = np.array([f.diagnostics["length"][0] for f in frames])
    rate = np.array([np.mean(f.filaments[0]["curvature"] ** 2) * f.diagnostics["length"][0]
                     for f in frames])                      # oint kappa^2 ds = L <kappa^2>
    from scipy.integrate import simpson

    assert np.all(np.diff(length) < 0)
    assert abs((length[-1] - length[0]) + simpson(rate, x=t)) < 1e-6 * length[0]


@pytest.mark.slow
@pytest.mark.parametrize("gauge", ["uniform", "lambda3"])
def test_agrees_with_independent_xyz_solver(gauge):
    n = 256
    scene = make_scene(THESIS, points=n, dt=5e-4, end=1.0, every=0.5, gauge=gauge)
    _, frames = run_frames(scene)
    x = frames[0].filaments[0]["X"]
    t_prev = 0.0
    for fr in frames[1:]:
        x = xyz_solve(x, fr.time - t_prev, 2e-5 if fr.time > 0.6 else 5e-5)
        t_prev = fr.time
        g = Grid(n)
        length_xyz = np.mean(np.linalg.norm(g.deriv(x.T).T, axis=1)) * 2 * np.pi
        assert abs(fr.diagnostics["length"][0] - length_xyz) < 1e-6
        assert hausdorff(fr.filaments[0]["X"], x) < 1e-6


def test_sbdf_orders_on_length():
    """Richardson: the error of L(1.0) against a fine-dt run falls like dt^p for SBDFp."""
    def length_at_end(scheme, steps):
        scene = make_scene(THESIS, points=128, dt=1.0 / steps, end=1.0, every=1.0,
                           scheme=scheme)
        return run_frames(scene)[1][-1].diagnostics["length"][0]

    ref = length_at_end("sbdf4", 6400)
    for order, scheme in enumerate(["sbdf1", "sbdf2", "sbdf3", "sbdf4"], start=1):
        # SBDF1 at 200 steps lets the curve open (closure error 0.08 near t = 0.9): the guard
        # stops it as unresolved; from 400 steps on it stays below 0.05
        steps = [400, 800, 1600] if order == 1 else [200, 400, 800]
        err = [abs(length_at_end(scheme, m) - ref) for m in steps]
        slope = -np.polyfit(np.log(steps), np.log(err), 1)[0]
        assert abs(slope - order) < 0.3, (scheme, err, slope)


@pytest.mark.slow
def test_curvature_through_zero_k1k2w_passes_ktau_fails():
    scene = make_scene(THESIS, points=256, dt=0.00125, end=1.1, every=0.00125)
    _, frames = run_frames(scene)
    t = np.array([f.time for f in frames])
    kmin = np.array([f.diagnostics["min_curvature"] for f in frames])
    near = (t > 0.95) & (t < 1.03)
    assert kmin[near].min() < 0.02                      # kappa passes through zero
    assert 1.0 < t[np.argmin(kmin)] < 1.02
    assert frames[-1].time == pytest.approx(1.1)         # ... and k1k2w goes on
    assert np.all(np.isfinite(frames[-1].filaments[0]["kappa1"]))
    for dt in (0.0025, 0.0005):
        ktau = make_scene(THESIS, points=256, dt=dt, end=1.1, every=0.005, formulation="ktau")
        with pytest.raises(UnstableRun) as err:
            run_frames(ktau)
        assert 0.95 < err.value.time < 1.03
        assert "kappa" in err.value.quantity or "tau" in err.value.quantity


@pytest.mark.slow
def test_k1k2w_reaches_extinction():
    scene = make_scene(THESIS, points=256, dt=5e-4, end=1.6, every=0.05)
    sim, frames = run_frames(scene)
    assert "extinction" in sim.message
    assert 1.4 < frames[-1].time < 1.5


def test_link_conserved_and_writhe_relaxes():
    scene = make_scene(THESIS, points=128, dt=2e-3, end=1.2, every=0.1)
    _, frames = run_frames(scene)
    link = np.array([f.diagnostics["link"] for f in frames])
    writhe = np.array([f.diagnostics["writhe"] for f in frames])
    assert np.max(np.abs(link - link[0])) < 1e-3
    assert abs(link[0] - round(link[0])) < 1e-3
    assert abs(writhe[0]) > 0.5 and abs(writhe[-1]) < abs(writhe[0]) / 3


def test_writhe_and_link_are_deferred_to_the_writer():
    """The O(N^2) writhe is computed when the frame is resolved (in run()'s writer process,
    not in the stepping one), in its column, equal to computing it at once."""
    import pickle

    from filvtk import invariants
    from filvtk.frame import Deferred

    sim = Simulation(make_scene(THESIS, points=128, dt=2e-3, end=0.2), progress=False)
    sim.advance(20)
    lazy = sim.frame(resolve=False)
    names = list(lazy.diagnostics)
    assert [n for n, v in lazy.diagnostics.items() if isinstance(v, Deferred)] == \
        ["writhe", "link"]
    d = pickle.loads(pickle.dumps(lazy)).resolve().diagnostics    # as the writer gets it
    assert list(d) == names and sim.frame().diagnostics == d
    assert d["writhe"] == invariants.writhe(lazy.filaments[0]["X"]) and abs(d["writhe"]) > 0.5
    assert d["link"] == d["total_twist"] + d["writhe"]


def test_cartesian_baseline_stops_when_resolution_lost():
    scene = make_scene(THESIS, points=128, dt=2e-5, end=1.2, every=0.05,
                       formulation="cartesian", scheme="rk4")
    with pytest.raises(UnstableRun) as err:
        run_frames(scene)
    assert "resolution" in err.value.quantity
    assert 0.5 < err.value.time < 1.2


def test_run_ended_is_not_an_instability():
    assert not issubclass(RunEnded, UnstableRun)


@pytest.mark.parametrize("steps,end", [(26, 1.0), (70, 1.4)])
def test_large_time_steps_stay_stable(steps, end):
    """Issue 3's bound at N = 256: dt = 1/26 >= 0.0375 to t = 1.0 and dt = 0.02 to t = 1.4
    stay bounded and smooth (the thesis's Table 2.4 reaches 0.0375 to t = 1)."""
    from filvtk.bench.dtmax import outcome

    assert outcome("k1k2w", 256, steps, end) == "stable"
