"""The benchmarked models, one :class:`Entry` each: how to build a run at (N, dt, method), the
quantity of interest, the schemes that apply, the sweeps and the reference settings.

- ``curvature_flow``: the thesis curve (theory 3.5) to t* = 0.75, before the kappa-tau
  breakdown, so all three formulations compare: L(t*) and the shape X(t*) (largest distance
  after Fourier interpolation to the reference grid, same base point X(0));
- ``vortex``: the anti-parallel pair of ``examples/vortex_pair.toml`` (theory 6.2): the collapse
  time, i.e. the time at which the largest curvature reaches KAPPA_COLLAPSE (about 0.02
  before the run stops at the resolution-limited collapse);
- ``kirchhoff``: the clover rod of ``examples/clover.toml`` (theory 5.4): Wr and the shape at
  t* = 0.75, while the ring writhes (Wr ~ 0.73) and before self-contact acts;
- ``kirchhoff_contact``: the same clover in self-contact to its end, t = 12, with the rod's
  radius fixed in length units (``effects.contact.radius``, the clover's contact range at
  N = 256), so that every N simulates the same rod: the final Wr and shape.

An entry whose example file is missing reports itself unavailable (:attr:`Entry.available`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..curve import TWO_PI, resample_equal_arclength
from ..scene import load_scene, scene_from_dict
from ..spectral import Grid, ifft, shift_multipliers
from .common import Run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

__all__ = ["Method", "Sweep", "Entry", "ENTRIES", "get_entry", "EXAMPLES", "KAPPA_COLLAPSE",
           "CURVATURE_FLOW", "VORTEX", "KIRCHHOFF", "KIRCHHOFF_CONTACT", "CONTACT_RADIUS"]


@dataclass(frozen=True)
class Method:
    """A time scheme in a formulation (curvature_flow: k1k2w, ktau or cartesian)."""

    scheme: str
    formulation: str = "k1k2w"

    @property
    def label(self) -> str:
        return self.scheme if self.formulation == "k1k2w" else f"{self.formulation} {self.scheme}"


@dataclass(frozen=True)
class Sweep:
    """Grid sizes and step counts (dt = end / steps) to run, every combination."""

    points: tuple[int, ...]
    steps: tuple[int, ...]


@dataclass(frozen=True)
class Reference:
    """The reference run: grid size, step count and method."""

    points: int
    steps: int
    method: Method


@dataclass(frozen=True)
class Entry:
    """One benchmarked model.

    ``scene(points, steps, method)`` builds the scene of one run (to ``end``);
    ``quantity(run)`` measures the quantity of interest of a finished run (a dict; None when
    the run never reached it); ``errors(q, q_ref)`` gives the named errors (``primary`` first);
    ``probe`` makes a per-step probe when the quantity is found during the run.
    ``sweeps`` and ``quick`` map a formulation to its :class:`Sweep`.
    """

    name: str
    title: str
    quantity_doc: str
    end: float
    scene: Callable[[int, int, Method], object]
    quantity: Callable[[Run], dict | None]
    errors: Callable[[dict, dict], dict[str, float]]
    methods: tuple[Method, ...]
    sweeps: dict[str, Sweep]
    quick: dict[str, Sweep]
    reference: Reference
    quick_reference: Reference
    example: Path | None = None
    probe: Callable[[], Callable] | None = None
    tail_limit: float | None = None     # the explicit baseline's resolution guard
    notes: dict = field(default_factory=dict)

    @property
    def available(self) -> bool:
        """False when the example file the entry runs is not there (yet)."""
        return self.example is None or self.example.is_file()

    def sweep(self, method: Method, quick: bool) -> Sweep:
        table = self.quick if quick else self.sweeps
        return table.get(method.label, table[method.formulation])


def _max_distance(X: np.ndarray, Y: np.ndarray) -> float:
    return float(np.sqrt(((X - Y) ** 2).sum(axis=1)).max())


def _slid_distance(X: np.ndarray, Y: np.ndarray) -> float:
    """max |X(a_j) - Y(a_j + d)| at the slide d along Y that brings them closest (Y
    trigonometrically interpolated; least squares in d): the distance of two curves given at
    equal arclength from base points that are different material points (the k-tau and
    x-y-z formulations pin the tangential velocity at the base point, k1k2w takes it with mean
    zero, so their base points slide apart along the curve)."""
    from scipy.optimize import minimize_scalar

    n = Y.shape[0]
    h = TWO_PI / n
    coef = np.fft.rfft(Y, axis=0)

    def slid(d: float) -> np.ndarray:
        return np.fft.irfft(coef * shift_multipliers(n, np.array([[d]]))[0][:, None], n,
                            axis=0)

    d0 = h * int(np.argmin(((Y - X[0]) ** 2).sum(axis=1)))
    best = minimize_scalar(lambda d: float(((X - slid(d)) ** 2).sum()), method="bounded",
                           bounds=(d0 - 2 * h, d0 + 2 * h), options={"xatol": 1e-13})
    return _max_distance(X, slid(best.x))


# --- curvature flow -----------------------------------------------------------------------------
T_STAR = 0.75
CF_REF_POINTS = 512


def _cf_scene(points: int, steps: int, method: Method):
    return scene_from_dict({
        "name": "bench_curvature_flow", "model": "curvature_flow", "grid": {"points": points},
        "time": {"dt": T_STAR / steps, "end": T_STAR, "scheme": method.scheme,
                 "formulation": method.formulation},
        "filament": [{"shape": "thesis_curve"}], "output": {"every": T_STAR}})


def _cf_quantity(run: Run) -> dict | None:
    """L(t*) and X(t*) at CF_REF_POINTS points at equal arclength from the base point."""
    frame = run.sim.frame()
    X = frame.filaments[0]["X"]
    n = X.shape[0]
    grid = Grid(n)
    if run.sim.scene.formulation == "cartesian":      # not at equal arclength: resample
        dense = grid.refine(X.T, max(16 * n, 4096)).T
        X = resample_equal_arclength(dense, CF_REF_POINTS)[0]
    else:
        X = grid.refine(X.T, CF_REF_POINTS).T
    return {"length": float(frame.diagnostics["length"][0]), "X": X,
            "slides": run.sim.scene.formulation != "k1k2w"}


def _cf_errors(q: dict, ref: dict) -> dict[str, float]:
    shape = _slid_distance(q["X"], ref["X"]) if q["slides"] else _max_distance(q["X"], ref["X"])
    return {"shape": shape, "length": abs(q["length"] - ref["length"])}


#: spectral tail above which an explicit run counts as unstable (as in filvtk.bench.dtmax)
TAIL_LIMIT = 1e-3


_IMEX = ("sbdf1", "sbdf2", "sbdf3", "sbdf4", "cnab2", "mcnab2", "cnlf")

CURVATURE_FLOW = Entry(
    name="curvature_flow",
    title="motion by curvature of the thesis curve, to t* = 0.75",
    quantity_doc="shape: max |X - X_ref| at t* (Fourier-interpolated to the reference grid, "
                 "same base point; k-tau and x-y-z, whose base point is another material "
                 "point: at the slide along the curve that brings them closest); length: "
                 "|L(t*) - L_ref(t*)|",
    end=T_STAR, scene=_cf_scene, quantity=_cf_quantity, errors=_cf_errors,
    methods=tuple(Method(s) for s in _IMEX) + (Method("sbdf4", "ktau"), Method("sbdf2", "ktau"),
                                               Method("rk4", "cartesian")),
    sweeps={"k1k2w": Sweep((64, 128, 256), (15, 30, 60, 120, 240, 480, 960, 1920)),
            "ktau": Sweep((64, 128, 256), (15, 30, 60, 120, 240, 480, 960, 1920)),
            "cartesian": Sweep((64, 128), (750, 1500, 3000, 6000, 12000))},
    quick={"k1k2w": Sweep((64, 128), (60, 120, 240, 480, 960)),
           "ktau": Sweep((64, 128), (60, 120, 240, 480, 960)),
           "cartesian": Sweep((64,), (750, 1500, 3000))},
    reference=Reference(CF_REF_POINTS, 6000, Method("sbdf4")),
    quick_reference=Reference(256, 3000, Method("sbdf4")),
    tail_limit=TAIL_LIMIT,
    notes={"t_star": T_STAR, "curve": "X(a) = (sin 2a, cos a, sin a + 2 cos 2a)"},
)


# --- vortex pair --------------------------------------------------------------------------------
KAPPA_COLLAPSE = 5.0
VORTEX_END = 0.8


def _vortex_scene(points: int, steps: int, method: Method):
    return load_scene(EXAMPLES / "vortex_pair.toml", overrides={
        "grid.points": points, "time.dt": VORTEX_END / steps, "time.end": VORTEX_END,
        "time.scheme": method.scheme, "output.every": VORTEX_END})


class CurvatureProbe:
    """Largest curvature of all filaments after every step (one inverse FFT of psi)."""

    def __init__(self):
        self.t: list[float] = []
        self.kappa: list[float] = []

    def __call__(self, sim) -> None:
        model, st = sim.model, sim.stepper
        phat = st._u[st.nsteps % st.scheme.steps][model.layout["psi"]]
        self.t.append(sim.time)
        self.kappa.append(float(np.abs(ifft(phat.reshape(model.nf, model.n))).max()))

    def crossing(self, level: float) -> float:
        """First time the largest curvature reaches ``level`` (NaN if it never does): inverse
        cubic interpolation of t against log(kappa) through the 4 samples around it."""
        y = np.log(np.asarray(self.kappa)) - np.log(level)
        above = np.flatnonzero(y >= 0.0)
        if above.size == 0 or above[0] < 2 or above[0] + 1 >= y.size:
            return float("nan")
        sl = slice(above[0] - 2, above[0] + 2)
        t = np.asarray(self.t)[sl]
        return float(t[1] + np.polyval(np.polyfit(y[sl], t - t[1], 3), 0.0))


def _vortex_quantity(run: Run) -> dict | None:
    tc = run.probe.crossing(KAPPA_COLLAPSE)
    return None if not np.isfinite(tc) else {"collapse_time": tc}


def _vortex_errors(q: dict, ref: dict) -> dict[str, float]:
    return {"collapse_time": abs(q["collapse_time"] - ref["collapse_time"])}


_VORTEX_SCHEMES = ("cnlf", "mcnab2", "cnab2", "sbdf1", "sbdf2", "sbdf3", "sbdf4")

VORTEX = Entry(
    name="vortex",
    title="anti-parallel vortex pair (examples/vortex_pair.toml) to collapse",
    quantity_doc=f"collapse_time: first time the largest curvature reaches {KAPPA_COLLAPSE:g} "
                 "(the run itself stops at the resolution-limited collapse about 0.01 later)",
    end=VORTEX_END, scene=_vortex_scene, quantity=_vortex_quantity, errors=_vortex_errors,
    methods=tuple(Method(s) for s in _VORTEX_SCHEMES),
    sweeps={"k1k2w": Sweep((256, 512), (160, 320, 640, 1280, 2560))},
    quick={"k1k2w": Sweep((256,), (320, 640, 1280))},
    reference=Reference(1024, 5120, Method("cnlf")),
    quick_reference=Reference(512, 5120, Method("cnlf")),
    example=EXAMPLES / "vortex_pair.toml", probe=CurvatureProbe,
    notes={"kappa_collapse": KAPPA_COLLAPSE},
)

# --- Kirchhoff rod -------------------------------------------------------------------------------
T_ROD = 0.75            # Wr ~ 0.73; contact (range 10 grid spacings) starts after t ~ 0.8
ROD_REF_POINTS = 512


def _rod_scene(points: int, steps: int, method: Method):
    return load_scene(EXAMPLES / "clover.toml", overrides={
        "grid.points": points, "time.dt": T_ROD / steps, "time.end": T_ROD,
        "time.scheme": method.scheme, "output.every": T_ROD})


def _rod_quantity(run: Run) -> dict | None:
    """Wr(t*) and X(t*) on ROD_REF_POINTS points (the rod is inextensible: alpha labels
    material points, X(0) is the same material point in every run)."""
    frame = run.sim.frame()
    X = frame.filaments[0]["X"]
    return {"writhe": float(frame.diagnostics["writhe"]),
            "X": Grid(X.shape[0]).refine(X.T, ROD_REF_POINTS).T}


def _rod_errors(q: dict, ref: dict) -> dict[str, float]:
    return {"writhe": abs(q["writhe"] - ref["writhe"]), "shape": _max_distance(q["X"], ref["X"])}


KIRCHHOFF = Entry(
    name="kirchhoff",
    title=f"clover rod (examples/clover.toml), Tw = 5, to t* = {T_ROD:g} (writhing)",
    quantity_doc=f"writhe: |Wr(t*) - Wr_ref(t*)| at t* = {T_ROD:g}, while the ring writhes "
                 "(Wr ~ 0.73) and before self-contact acts (its range is 10 grid spacings, "
                 "so with contact the model itself changes with N); shape: max |X - X_ref| "
                 "(Fourier-interpolated, same material base point)",
    end=T_ROD, scene=_rod_scene, quantity=_rod_quantity, errors=_rod_errors,
    methods=tuple(Method(s) for s in ("sbdf1", "sbdf2", "sbdf3", "sbdf4", "cnab2", "mcnab2",
                                      "cnlf")),
    sweeps={"k1k2w": Sweep((256, 512), (75, 150, 300, 600, 1200, 2400))},
    quick={"k1k2w": Sweep((256,), (150, 300, 600, 1200))},
    reference=Reference(ROD_REF_POINTS, 4800, Method("sbdf3")),
    quick_reference=Reference(ROD_REF_POINTS, 2400, Method("sbdf3")),
    example=EXAMPLES / "clover.toml",
    notes={"t_star": T_ROD},
)

# --- Kirchhoff rod in self-contact, at a fixed rod radius -----------------------------------------
T_CONTACT = 12.0
#: the clover's contact range at N = 256, 10 grid spacings of 2 pi / 256, is twice this radius
CONTACT_RADIUS = 5.0 * 2.0 * np.pi / 256


def _rod_contact_scene(points: int, steps: int, method: Method):
    return load_scene(EXAMPLES / "clover.toml", overrides={
        "grid.points": points, "time.dt": T_CONTACT / steps, "time.end": T_CONTACT,
        "time.scheme": method.scheme, "output.every": T_CONTACT,
        "effects.contact.radius": CONTACT_RADIUS})


def _aligned_distance(X: np.ndarray, Y: np.ndarray) -> float:
    """max |R X + c - Y| over corresponding points after the best rigid superposition
    (Kabsch): the difference of the shapes, whatever rigid motion separates them."""
    Xc, Yc = X - X.mean(axis=0), Y - Y.mean(axis=0)
    u, _, vt = np.linalg.svd(Xc.T @ Yc)
    d = np.sign(np.linalg.det(u @ vt))
    R = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    return _max_distance(Xc @ R.T, Yc)


def _rod_contact_errors(q: dict, ref: dict) -> dict[str, float]:
    return {"writhe": abs(q["writhe"] - ref["writhe"]),
            "shape": _aligned_distance(q["X"], ref["X"]),
            "position": _max_distance(q["X"], ref["X"])}


KIRCHHOFF_CONTACT = Entry(
    name="kirchhoff_contact",
    title=f"clover rod in self-contact to t = {T_CONTACT:g}, rod radius {CONTACT_RADIUS:.4f}",
    quantity_doc=f"writhe: |Wr(t) - Wr_ref(t)| at the end, t = {T_CONTACT:g} (Wr ~ 2.66), of the "
                 f"clover with effects.contact.radius = {CONTACT_RADIUS:.4f} (its contact range "
                 "at N = 256, fixed in length: the same rod at every N); shape: max |X - X_ref| "
                 "after the best rigid superposition (Fourier-interpolated, corresponding "
                 "material points); position: the same without superposition (a rod in "
                 "contact drifts, docs/rod.md)",
    end=T_CONTACT, scene=_rod_contact_scene, quantity=_rod_quantity, errors=_rod_contact_errors,
    methods=(Method("sbdf3"),),
    # SBDF3 is unstable for the clover at dt >= 0.0025 (eta1 = 10): dt = 0.00125, 0.000625
    sweeps={"k1k2w": Sweep((128, 256), (9600, 19200))},
    quick={"k1k2w": Sweep((256,), (9600,))},
    reference=Reference(ROD_REF_POINTS, 19200, Method("sbdf3")),
    quick_reference=Reference(ROD_REF_POINTS, 9600, Method("sbdf3")),
    example=EXAMPLES / "clover.toml",
    notes={"t_end": T_CONTACT, "contact_radius": CONTACT_RADIUS},
)

#: every benchmarked model by name
ENTRIES: dict[str, Entry] = {e.name: e for e in (CURVATURE_FLOW, VORTEX, KIRCHHOFF,
                                                 KIRCHHOFF_CONTACT)}


def get_entry(name: str) -> Entry:
    """The entry called ``name`` (ValueError listing the names otherwise)."""
    try:
        return ENTRIES[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}: allowed are {', '.join(ENTRIES)}") from None
