"""[effects.flow]: a background flow U(x) = velocity + gradient . x for all three models.  Against
exact answers: a curve moving by curvature in a uniform or straining flow (a circle: its radius
and centre in closed form; any curve: the run without the flow, moved by the flow's rigid
motion); a vortex ring in a uniform flow and in the axisymmetric strain (its radius
R0 exp(-e t / 2), its axial position from the ODE of its self-induced speed); a rod in a rigid
rotation flow (the run without the flow, turned with the flow)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from filvtk.effects.biot_savart import ring_speed
from filvtk.errors import SceneError
from filvtk.scene import scene_from_dict
from filvtk.simulation import Simulation

E = 0.8
STRAIN = [[-E / 2, 0.0, 0.0], [0.0, -E / 2, 0.0], [0.0, 0.0, E]]
UNIFORM = [0.3, -0.2, 0.5]
OMEGA = np.array([0.0, 0.0, 0.7])                       # rotation about z


def rotation_gradient(w) -> list:
    """G with G x = w x x (a rigid rotation at angular velocity w)."""
    return [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]


def frames(data):
    return list(Simulation(scene_from_dict(data), progress=False).frames())


def centre_and_radius(X):
    c = X.mean(axis=0)
    return c, np.linalg.norm(X - c, axis=1)


# --- motion by curvature --------------------------------------------------------------------------
def curve_scene(filament, flow=None, gauge="uniform", points=64, end=0.3, dt=1e-3):
    data = {"model": "curvature_flow", "grid": {"points": points},
            "time": {"dt": dt, "end": end, "gauge": gauge}, "filament": [filament],
            "output": {"every": 0.1}}
    if flow:
        data["effects"] = {"flow": flow}
    return data


@pytest.mark.parametrize("gauge", ["uniform", "lambda3"])
@pytest.mark.parametrize("flow", ["uniform", "strain"])
def test_a_shrinking_circle_is_carried_by_the_flow(gauge, flow):
    """X_t = kappa N + U: in the uniform flow the centre moves at U while R^2 = R0^2 - 2t; in the
    strain the centre c_i follows exp(G_ii t) and (R^2)_t = -2 - e R^2, so
    R^2 = (R0^2 + 2/e) exp(-e t) - 2/e."""
    c0 = np.array([0.1, 0.2, 0.5])
    table = {"velocity": UNIFORM} if flow == "uniform" else {"gradient": STRAIN}
    out = frames(curve_scene({"shape": "circle", "radius": 1.0, "center": c0.tolist()}, table,
                             gauge))
    for fr in out:
        t = fr.time
        c, r = centre_and_radius(fr.filaments[0]["X"])
        if flow == "uniform":
            c_exact, r_exact = c0 + np.asarray(UNIFORM) * t, np.sqrt(1.0 - 2.0 * t)
        else:
            c_exact = c0 * np.exp(np.diag(STRAIN) * t)
            r_exact = np.sqrt((1.0 + 2.0 / E) * np.exp(-E * t) - 2.0 / E)
        assert np.abs(c - c_exact).max() < 1e-7
        assert np.abs(r - r_exact).max() < 1e-7
        assert fr.diagnostics["length"][0] == pytest.approx(2 * np.pi * r_exact, abs=1e-7)


@pytest.mark.parametrize("gauge", ["uniform", "lambda3"])
def test_any_curve_in_a_rotation_flow_is_the_run_without_it_turned(gauge):
    """Motion by curvature commutes with rotations: in U = w x x the thesis curve at time t
    is R(w t) applied to the curve without the flow.  The flow's tangential part slides the
    points along the curve: both runs are at equal arclength, so they differ by a shift of the
    parameter, found by Fourier interpolation.  (N = 256: at N = 128 the curve's first
    transient is under-resolved and the two runs differ by 1e-5.)"""
    free = frames(curve_scene({"shape": "thesis_curve"}, None, gauge, points=256, end=0.2))
    turned = frames(curve_scene({"shape": "thesis_curve"},
                                {"gradient": rotation_gradient(OMEGA)}, gauge, points=256,
                                end=0.2))
    for a, b in zip(free, turned, strict=True):
        R = Rotation.from_rotvec(OMEGA * a.time).as_matrix()
        Xa, Xb = a.filaments[0]["X"] @ R.T, b.filaments[0]["X"]
        gap = np.abs(Xb - slid(Xa, Xb)).max()
        assert gap < 1e-7, (a.time, gap)
        assert b.diagnostics["length"][0] == pytest.approx(a.diagnostics["length"][0], rel=1e-9)
        assert b.diagnostics["writhe"] == pytest.approx(a.diagnostics["writhe"], abs=1e-8)


def slid(X, target):
    """X(alpha + sigma) (Fourier interpolation) for the sigma that brings it closest to target."""
    n = len(X)
    k = np.fft.rfftfreq(n, 1.0 / n)
    hat = np.fft.rfft(X, axis=0)

    def shifted(sigma):
        return np.fft.irfft(hat * np.exp(1j * k * sigma)[:, None], n=n, axis=0)

    best = minimize_scalar(lambda sg: float(np.sum((shifted(sg) - target) ** 2)),
                           bracket=(-0.05, 0.0, 0.05), tol=1e-14)
    return shifted(best.x)


def test_the_flow_needs_the_k1k2w_formulation():
    data = curve_scene({"shape": "circle"}, {"velocity": UNIFORM})
    data["time"].update(formulation="ktau", scheme="sbdf4")
    with pytest.raises(SceneError, match="k1k2w"):
        frames(data)


# --- vortex filaments -----------------------------------------------------------------------------
def ring_scene(flow, interaction="biot_savart", dt=0.0025, end=1.0, points=64):
    return {"model": "vortex", "grid": {"points": points}, "time": {"dt": dt, "end": end},
            "filament": [{"shape": "circle", "radius": 1.0, "center": [0.0, 0.0, 0.2]}],
            "physics": {"core_size": 0.05},
            "effects": {"interaction": interaction, "flow": flow}, "output": {"every": 0.25}}


@pytest.mark.parametrize("interaction", ["biot_savart", "none"])
def test_a_vortex_ring_in_a_uniform_flow_moves_at_the_flow_plus_its_own_speed(interaction):
    """Its own speed: the Rosenhead-Moore ring speed (biot_savart) or Gamma / R (LIA)."""
    speed = ring_speed(1.0, 0.05, 1.0) if interaction == "biot_savart" else 1.0
    for fr in frames(ring_scene({"velocity": UNIFORM}, interaction)):
        c, r = centre_and_radius(fr.filaments[0]["X"])
        exact = np.array([0.0, 0.0, 0.2]) + (np.asarray(UNIFORM) + [0.0, 0.0, speed]) * fr.time
        assert np.abs(c - exact).max() < 1e-6
        np.testing.assert_allclose(r, 1.0, atol=1e-12)


@pytest.mark.parametrize("interaction", ["biot_savart", "none"])
def test_a_vortex_ring_in_the_axisymmetric_strain_keeps_its_self_induced_motion(interaction):
    """In U = diag(-e/2, -e/2, e) x the ring stays a circle of radius R0 exp(-e t / 2) and its
    centre moves as z_t = e z + V(R(t)), V its own speed at its current radius."""
    e = 0.5
    gradient = [[-e / 2, 0.0, 0.0], [0.0, -e / 2, 0.0], [0.0, 0.0, e]]
    if interaction == "biot_savart":
        def speed(R):
            return ring_speed(R, 0.05, 1.0)
    else:
        def speed(R):
            return 1.0 / R
    ode = solve_ivp(lambda t, z: [e * z[0] + speed(np.exp(-e * t / 2))], (0.0, 1.0), [0.2],
                    rtol=1e-12, atol=1e-14, dense_output=True)
    for fr in frames(ring_scene({"gradient": gradient}, interaction, dt=0.00125)):
        c, r = centre_and_radius(fr.filaments[0]["X"])
        np.testing.assert_allclose(r, np.exp(-e * fr.time / 2), atol=1e-7)
        assert np.abs(c[:2]).max() < 1e-10
        assert c[2] == pytest.approx(ode.sol(fr.time)[0], abs=1e-6)


# --- rods ----------------------------------------------------------------------------------------
def rod_scene(filament, flow=None, end=1.0, eta1=2.0, points=64):
    data = {"model": "kirchhoff", "grid": {"points": points},
            "time": {"dt": 1e-3, "end": end, "scheme": "sbdf3"}, "filament": [filament],
            "physics": {"drag": {"translational": eta1, "rotational": 1.0}},
            "output": {"every": 0.25}}
    if flow:
        data["effects"] = {"flow": flow}
    return data


def test_a_rod_in_a_rigid_rotation_flow_turns_rigidly_with_it():
    """The drag eta1 (U - X_t) with U = w x x, w normal to the twisted ring at rest: it turns
    rigidly, X = R(w t) X0, at velocity w x X."""
    ring = {"shape": "circle", "radius": 1.0, "center": [0.5, 0.0, 0.0],
            "twist": {"total": 1.0}}
    out = frames(rod_scene(ring, {"gradient": rotation_gradient(OMEGA)}))
    X0 = out[0].filaments[0]["X"]
    for fr in out:
        R = Rotation.from_rotvec(OMEGA * fr.time).as_matrix()
        X = fr.filaments[0]["X"]
        assert np.abs(X - X0 @ R.T).max() < 1e-9
        np.testing.assert_allclose(fr.filaments[0]["velocity"], np.cross(OMEGA, X), atol=1e-9)
        assert fr.diagnostics["total_twist"] == pytest.approx(1.0, abs=1e-12)


def test_a_relaxing_rod_in_a_rotation_flow_is_the_run_without_it_turned():
    """An untwisted planar ellipse relaxing towards a circle, in U = w x x with w normal to
    it: the run without the flow turned by R(w t).  Its shape agrees to 1e-8 (N = 128); its
    position to the time error of the multistep start in the fast first relaxation (a rigid
    offset, 2.6e-5 at dt = 1e-3, 5.7e-6 at dt = 5e-4).  (A w along the rod's tangent turns the
    centreline against the rod's spin drag, which is taken against the lab: docs/effects.md.)"""
    ellipse = {"shape": "ellipse", "axes": [1.4, 0.7]}
    free = frames(rod_scene(ellipse, points=128))
    turned = frames(rod_scene(ellipse, {"gradient": rotation_gradient(OMEGA)}, points=128))
    moved = 0.0
    for a, b in zip(free, turned, strict=True):
        R = Rotation.from_rotvec(OMEGA * a.time).as_matrix()
        error = b.filaments[0]["X"] - a.filaments[0]["X"] @ R.T
        assert np.abs(error - error.mean(axis=0)).max() < 1e-8
        assert np.abs(error).max() < 3e-5
        moved = max(moved, np.abs(a.filaments[0]["X"] - free[0].filaments[0]["X"]).max())
    assert moved > 0.1


def test_a_rod_in_a_uniform_flow_drifts_with_it():
    ring = {"shape": "circle", "radius": 1.0, "twist": {"total": 1.0}}
    out = frames(rod_scene(ring, {"velocity": UNIFORM}))
    X0 = out[0].filaments[0]["X"]
    for fr in out:
        assert np.abs(fr.filaments[0]["X"] - X0 - np.asarray(UNIFORM) * fr.time).max() < 1e-9


def test_a_periodic_filament_needs_a_flow_periodic_in_z():
    data = {"model": "vortex", "grid": {"points": 64},
            "filament": [{"shape": "helix", "periodic": True, "radius": 0.3}],
            "effects": {"flow": {"gradient": STRAIN}}}
    with pytest.raises(SceneError, match="periodic in z"):
        frames(data)
    data["effects"]["flow"] = {"gradient": rotation_gradient(OMEGA), "velocity": UNIFORM}
    out = frames({**data, "time": {"dt": 0.01, "end": 0.02}, "output": {"every": 0.01}})
    assert np.isfinite(out[-1].filaments[0]["X"]).all()
