"""One output frame: the filaments' point fields and the model's diagnostics at a time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: point arrays every model writes (interface section 3); ``contact_force`` only with contact
POINT_ARRAYS = ("curvature", "kappa1", "kappa2", "twist", "arclength", "tangent", "velocity")


class Deferred:
    """Diagnostics computed when a frame is resolved (:meth:`Frame.resolve`), not when it is made.

    ``fn(*args)`` returns a dict holding the values of ``names``; a model puts the same Deferred
    under each of those names, so the columns keep their order.  :func:`filvtk.run` hands its
    frames unresolved to the background writer, which resolves them, so that an O(N^2)
    diagnostic such as the writhe costs the stepping nothing.  ``fn`` and ``args`` must pickle
    (a module-level function and arrays).
    """

    def __init__(self, names, fn, *args):
        self.names, self.fn, self.args = tuple(names), fn, args

    def __call__(self) -> dict:
        values = self.fn(*self.args)
        return {name: values[name] for name in self.names}


@dataclass
class Frame:
    """State of all filaments at one output time.

    Attributes
    ----------
    time : simulated time
    step : number of time steps taken to reach it
    filaments : one dict per filament with ``X`` (N, 3) and the point arrays of
        interface section 3 (``curvature``, ``kappa1``, ``kappa2``, ``twist``, ``arclength``
        (N,), ``tangent``, ``velocity`` (N, 3), and ``contact_force`` (N, 3) when contact is on)
    closed : per filament, True for a closed loop, False for a z-periodic (open) piece
    diagnostics : scalars or per-filament lists (``length`` always; ``energy``,
        ``total_twist``, ``writhe``, ``link``, ``min_separation`` where the model defines them);
        :class:`Deferred` placeholders until :meth:`resolve` (a Simulation's frames come
        resolved unless asked otherwise)
    """

    time: float
    step: int
    filaments: list[dict[str, np.ndarray]]
    closed: tuple[bool, ...]
    diagnostics: dict[str, float | list[float]] = field(default_factory=dict)

    def resolve(self) -> Frame:
        """Compute the :class:`Deferred` diagnostics in place (idempotent); returns the frame."""
        pending = {id(v): v for v in self.diagnostics.values() if isinstance(v, Deferred)}
        for deferred in pending.values():
            self.diagnostics.update(deferred())
        return self

    def to_pyvista(self, tube: bool = False, radius: float = 0.07, sides: int = 16):
        """The centerline (or, with ``tube=True``, the tube surface) as ``pyvista.PolyData``.

        The meshes of the ``.vtp`` files (:func:`filvtk.mesh.centerline_mesh`,
        :func:`filvtk.mesh.tube_mesh`); pyvista is imported here, on first use.
        """
        from .mesh import centerline_mesh, tube_mesh

        if tube:                             # as output.tube.radius and .sides allow them
            if isinstance(radius, bool) or not isinstance(radius, (int, float, np.number)) \
                    or not math.isfinite(radius) or radius <= 0:
                raise ValueError(f"to_pyvista(radius=...): a number > 0, not {radius!r}")
            if isinstance(sides, bool) or not isinstance(sides, (int, np.integer)) \
                    or not 3 <= sides <= 256:
                raise ValueError(f"to_pyvista(sides=...): an integer from 3 to 256, not "
                                 f"{sides!r}")
        center = centerline_mesh(self)
        return (tube_mesh(center, self, radius, sides) if tube else center).to_pyvista()
