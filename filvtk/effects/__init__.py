"""The effects: extra terms a scene lists under ``[effects]`` (:class:`filvtk.parts.Effect`).

:data:`BUILTIN` names the built-in effects for the registry :data:`filvtk.parts.EFFECTS`, with
the models each applies to and the selector key that chooses it, so that a scene can be
checked without importing an effect it does not list (a test holds these entries to the
classes' own declarations).  Each effect is one module and one class.
"""

from ..parts import Entry

#: effect name -> where its class lives, the models it applies to, its selector key
BUILTIN = {
    "kmd": Entry("filvtk.effects.kmd:KMDInteraction", ("vortex",), "interaction"),
    "biot_savart": Entry("filvtk.effects.biot_savart:BiotSavart", ("vortex",), "interaction"),
    "contact": Entry("filvtk.effects.contact:ContactForce", ("kirchhoff",)),
    "obstacle": Entry("filvtk.effects.obstacle:Obstacle", ("kirchhoff",)),
    "body_force": Entry("filvtk.effects.body_force:BodyForce", ("kirchhoff",)),
    "flow": Entry("filvtk.effects.flow:Flow", ("curvature_flow", "kirchhoff", "vortex")),
}
