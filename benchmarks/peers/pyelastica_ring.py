"""PyElastica 1.0 model of filvtk's twisted-ring examples (clover.toml, plectoneme.toml).

Runs in the peers' own environment (``sh benchmarks/peers/setup.sh``), not in filvtk's.

Closed rod (``CosseratRod.ring_rod``), L = 2 pi (R = 1), bending and twisting stiffness
EI = GJ = 1, overdamped by ``AnalyticalLinearDamper``: translational drag eta1 per length on
the nodes, spin drag eta2 per length on omega_3 and a small drag eta_b per length on omega_1,
omega_2 (the Kirchhoff rod of filvtk has no bending-rotation drag).  Mass and spin inertia per
length 0.1 (m / eta = 1e-2), stretch and shear stiffness 2e4 (strains below 1e-3).  Twist
Tw = 5 set in the initial directors with filvtk's profiles ('localized': the clover, 2.105;
'sine': the plectoneme), rest curvature 0.

Two pitfalls of PyElastica 1.0 with a ring, fixed here:

- ``ring_rod``'s finalize copies the initial curvature and twist into the rest state when
  ``rest_kappa`` is all zero (the twisted ring would be stress-free): one entry is 1e-300;
- the stock ``RodSelfContact`` treats the two elements at the seam of a ring as distant and
  drops the closing element: ``ring_contact.py`` excludes neighbours around the ring.

Contact: ``ring`` (PyElastica's own force law, ring-aware), ``ramp`` (filvtk's ramp law on
the nodes), ``stock`` (``RodSelfContact`` as shipped) or ``none``.  Writes OUT.npz (frames:
t, X, d1, writhe, twist) and OUT.json (settings, timings, summary); prints the summary.

    .venv/bin/python pyelastica_ring.py --profile localized --contact ring --out runs/pe

Adapted from the model the issue's measurements used (shared peers folder).
"""

import argparse
import json
import os
import sys
import time

import elastica as ea
import numpy as np
from elastica.callback_functions import CallBackBaseClass
from elastica.contact_forces import RodSelfContact

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ring_contact import _ring_ramp_contact, _ring_self_contact  # noqa: E402
from topo import twist_polygon, writhe_polygon  # noqa: E402


def arguments():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--N", type=int, default=256, help="elements (= nodes for a ring)")
    p.add_argument("--dt", type=float, default=5e-5)
    p.add_argument("--tend", type=float, default=12.0)
    p.add_argument("--every", type=float, default=0.1, help="output interval")
    p.add_argument("--tw", type=float, default=5.0, help="total twist in turns")
    p.add_argument("--profile", default="localized", choices=["localized", "uniform", "sine"])
    p.add_argument("--radius", type=float, default=3 * 2 * np.pi / 256, help="contact radius")
    p.add_argument("--mu", type=float, default=0.1, help="mass per length")
    p.add_argument("--j3", type=float, default=0.1, help="spin inertia per length")
    p.add_argument("--S", type=float, default=2e4, help="stretch and shear stiffness")
    p.add_argument("--eta1", type=float, default=10.0, help="translational drag per length")
    p.add_argument("--eta2", type=float, default=10.0, help="spin drag per length")
    p.add_argument("--etab", type=float, default=0.01, help="drag on omega_1, omega_2")
    p.add_argument("--contact", default="ring", choices=["ring", "stock", "ramp", "none"])
    p.add_argument("--k", type=float, default=1e3, help="contact stiffness (PyElastica law)")
    p.add_argument("--nu", type=float, default=0.0, help="contact damping (PyElastica law)")
    p.add_argument("--ramp", type=float, nargs=3, default=[100.0, 10.0, 20.0],
                   metavar=("K", "DC_DS", "EXCLUDE"),
                   help="filvtk's ramp law: stiffness, cut-off in ds, excluded index gap")
    p.add_argument("--out", required=True)
    p.add_argument("--quiet", action="store_true")
    return p.parse_args()


def twist_angle(profile: str, tw: float, s: np.ndarray, length: float) -> np.ndarray:
    """Rotation of the directors about the tangent along the ring (filvtk's twist profiles)."""
    x = 2 * np.pi * s / length
    if profile == "uniform":
        return tw * x
    if profile == "localized":       # filvtk twist.py (2.105): omega ~ 5 + 4 sech^2(3 (x - pi))
        mean1 = (4.0 / 3.0) * 2 * np.tanh(3 * np.pi) / (2 * np.pi)
        F = 5 * x + (4.0 / 3.0) * (np.tanh(3 * (x - np.pi)) + np.tanh(3 * np.pi))
        return tw * F / (5 + mean1)   # phi(2 pi) = 2 pi Tw
    return tw * (x + 0.8 * (1 - np.cos(x)))      # 'sine': omega ~ 1 + 0.8 sin x


def ring_rod(a):
    """The twisted ring as a CosseratRod with the stiffness, inertia and rest state above."""
    N, L = a.N, 2 * np.pi
    r, dl = a.radius, L / a.N
    I1 = np.pi * r**4 / 4
    th = 2 * np.pi * np.arange(N) / N
    normal, direction = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    binormal = np.cross(direction, normal)
    pos = np.outer(binormal, np.cos(th)) + np.outer(direction, np.sin(th))
    edge = np.roll(pos, -1, axis=1) - pos
    tang = edge / np.linalg.norm(edge, axis=0)
    u = normal[:, None] - np.sum(normal[:, None] * tang, axis=0) * tang
    u /= np.linalg.norm(u, axis=0)
    v = np.cross(tang.T, u.T).T
    phi = twist_angle(a.profile, a.tw, (np.arange(N) + 0.5) * dl, L)
    d1 = np.cos(phi) * u + np.sin(phi) * v
    directors = np.stack([d1, np.cross(tang.T, d1.T).T, tang])
    rest_kappa = np.zeros((3, N))
    rest_kappa[0, 0] = 1e-300      # else finalize copies the initial kappa into the rest state
    rod = ea.CosseratRod.ring_rod(N, np.zeros(3), direction, normal, L, r,
                                  a.mu / (np.pi * r**2), youngs_modulus=1.0 / I1,
                                  shear_modulus=1.0 / (2 * I1), position=pos.copy(),
                                  directors=directors, rest_kappa=rest_kappa)
    for i in range(3):
        rod.shear_matrix[i, i, :] = a.S
    J = rod.mass_second_moment_of_inertia
    J[2, 2, :] = a.j3 * rod.rest_lengths
    for k in range(N):
        rod.inv_mass_second_moment_of_inertia[..., k] = np.linalg.inv(J[..., k])
    return rod


class RingSelfContact(RodSelfContact):
    """PyElastica's self-contact force law with the neighbours excluded around the ring."""

    def apply_contact(self, system_one, system_two, time=0.0):
        s = system_one
        _ring_self_contact(s.position_collection, s.radius, s.lengths, s.tangents,
                           s.velocity_collection, s.external_forces, self.k, self.nu)


class RingRampContact(RodSelfContact):
    """filvtk's ramp law on the nodes of the ring (ring_contact._ring_ramp_contact)."""

    def __init__(self, K, dc, exclude, ds):
        super().__init__(k=K, nu=0.0)
        self.K, self.dc, self.exclude, self.ds = K, dc, int(exclude), ds

    def apply_contact(self, system_one, system_two, time=0.0):
        _ring_ramp_contact(system_one.position_collection, system_one.external_forces,
                           self.K, self.dc, self.exclude, self.ds, self.ds)


class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping, ea.CallBacks,
          ea.Contact):
    pass


class Record(CallBackBaseClass):
    def __init__(self, step_skip, store):
        super().__init__()
        self.every, self.store = step_skip, store

    def make_callback(self, system, time, current_step):
        if current_step % self.every == 0:
            record(self.store, time, system)


def record(store, t, rod):
    store["t"].append(float(t))
    store["X"].append(rod.position_collection.T.copy())
    store["d1"].append(rod.director_collection[0].T.copy())
    store["stretch"].append(float(np.max(np.abs(rod.sigma[2]))))
    store["shear"].append(float(np.max(np.hypot(rod.sigma[0], rod.sigma[1]))))


def crossing(t, w, level):
    """First time w reaches level (linear interpolation between frames), or None."""
    i = np.nonzero(w >= level)[0]
    if len(i) == 0:
        return None
    i = i[0]
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - w[i - 1]) * (t[i] - t[i - 1]) / (w[i] - w[i - 1]))


def main():
    a = arguments()
    dl = 2 * np.pi / a.N
    rod = ring_rod(a)
    sim = Sim()
    sim.append(rod)
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, translational_damping_constant=a.eta1 * dl,
                          rotational_damping_constant=np.array([[a.etab * dl], [a.etab * dl],
                                                                [a.eta2 * dl]]),
                          time_step=a.dt)
    if a.contact == "ring":
        sim.detect_contact_between(rod, rod).using(RingSelfContact, k=a.k, nu=a.nu)
    elif a.contact == "ramp":
        sim.detect_contact_between(rod, rod).using(RingRampContact, K=a.ramp[0],
                                                   dc=a.ramp[1] * dl, exclude=a.ramp[2], ds=dl)
    elif a.contact == "stock":
        sim.detect_contact_between(rod, rod).using(RodSelfContact, k=a.k, nu=a.nu)
    every = max(1, int(round(a.every / a.dt)))
    store = {k: [] for k in ("t", "X", "d1", "stretch", "shear")}
    sim.collect_diagnostics(rod).using(Record, step_skip=every, store=store)
    t0 = time.perf_counter()
    sim.finalize()                 # also records the initial state
    t_fin = time.perf_counter() - t0
    stepper, nsteps, tt, done, blew = ea.PositionVerlet(), int(round(a.tend / a.dt)), 0.0, 0, None
    t1, c1 = time.perf_counter(), time.process_time()
    while done < nsteps:
        m = min(every, nsteps - done)
        for _ in range(m):
            tt = stepper.step(sim, tt, a.dt)
        done += m
        X = rod.position_collection
        if not np.all(np.isfinite(X)) or np.abs(X).max() > 10:
            blew = float(tt)
            break
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    if abs(store["t"][-1] - tt) > 0.5 * a.dt:
        record(store, tt, rod)
    t = np.array(store["t"])
    X, D1 = np.array(store["X"]), np.array(store["d1"])
    ok = np.array([np.all(np.isfinite(x)) for x in X])
    wr = np.array([writhe_polygon(x) if g else np.nan for x, g in zip(X, ok, strict=True)])
    tw = np.array([twist_polygon(x, d) if g else np.nan
                   for x, d, g in zip(X, D1, ok, strict=True)])
    lk = tw + wr
    summary = {"args": vars(a), "finalize_s": t_fin, "steps": done, "loop_wall_s": wall,
               "loop_cpu_s": cpu, "steps_per_s": done / wall,
               "s_per_time_unit": wall / (done * a.dt), "cpu_s_per_time_unit": cpu / (done * a.dt),
               "t_reached": float(tt), "blew_up_at": blew, "writhe_final": float(wr[ok][-1]),
               "twist_final": float(tw[ok][-1]), "link0": float(lk[0]),
               "max_link_change": float(np.nanmax(np.abs(lk - lk[0]))),
               "t_writhe_2": crossing(t, wr, 2.0), "t_writhe_2_5": crossing(t, wr, 2.5),
               "max_stretch": float(np.nanmax(store["stretch"])),
               "max_shear": float(np.nanmax(store["shear"]))}
    np.savez(a.out + ".npz", t=t, X=X, d1=D1, writhe=wr, twist=tw)
    with open(a.out + ".json", "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps({k: v for k, v in summary.items() if k != "args"}))


if __name__ == "__main__":
    main()
