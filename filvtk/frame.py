"""One output frame: the filaments' point fields and the model's diagnostics at a time."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: point arrays every model writes (INTERFACE section 3); ``contact_force`` only with contact
POINT_ARRAYS = ("curvature", "kappa1", "kappa2", "twist", "arclength", "tangent", "velocity")


@dataclass
class Frame:
    """State of all filaments at one output time.

    Attributes
    ----------
    time : simulated time
    step : number of time steps taken to reach it
    filaments : one dict per filament with ``X`` (N, 3) and the point arrays of
        INTERFACE section 3 (``curvature``, ``kappa1``, ``kappa2``, ``twist``, ``arclength``
        (N,), ``tangent``, ``velocity`` (N, 3), and ``contact_force`` (N, 3) when contact is on)
    closed : per filament, True for a closed loop, False for a z-periodic (open) piece
    diagnostics : scalars or per-filament lists (``length`` always; ``energy``,
        ``total_twist``, ``writhe``, ``link``, ``min_separation`` where the model defines them)
    """

    time: float
    step: int
    filaments: list[dict[str, np.ndarray]]
    closed: tuple[bool, ...]
    diagnostics: dict[str, float | list[float]] = field(default_factory=dict)

    def to_pyvista(self, tube: bool = False, radius: float = 0.07, sides: int = 16):
        """The centerline (or, with ``tube=True``, the tube surface) as ``pyvista.PolyData``."""
        from .output.vtk_series import centerline_polydata, tube_polydata

        poly = centerline_polydata(self)
        return tube_polydata(poly, self, radius, sides) if tube else poly
