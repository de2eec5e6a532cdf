"""The reference of every scene key: the common keys, the shapes', and per model and per
effect, as registered (``filvtk keys``; docs/scenes.md is this module's :data:`PAGE` +
:func:`reference`)."""

from __future__ import annotations

import json
import textwrap

from .errors import SceneError
from .parts import EFFECTS, MODELS, accepted_effects
from .scene import COMMON, FILAMENT
from .schema import walk
from .shapes import CURVE_FORMATS, PERIODIC_SHAPES, SHAPES

__all__ = ["PAGE", "reference"]


def _rows(schema: dict, prefix: str) -> list[str]:
    return [f"{key:<40} {json.dumps(spec.default):<18} {spec.doc}"
            for key, spec in walk(schema, prefix)]


PAGE = """# Scene keys

Every key of a scene file, its default and what it means, per model and per effect. This page
is generated: `filvtk keys --markdown > docs/scenes.md` (`tests/test_docs.py` checks that it is
current); `filvtk keys MODEL` or `filvtk keys EFFECT` prints one block. Keys of a
`[[filament]]` table depend on its `shape` (and its model); a key a scene does not give takes
the default shown (`null`: required, or computed as the text says). An effect is simulated only
when the scene lists it under `[effects]` (an `[effects.NAME]` table, or a selector key such as
`effects.interaction = "kmd"`); an effect that is not listed is not even imported.

**Curve files.** `shape = "file"` reads the curve from `path` (relative to the scene's folder):

""" + "".join(textwrap.fill(kind, 98, initial_indent="- ", subsequent_indent="  ") + "\n"
              for kind in CURVE_FORMATS) + """
A polyline is taken as closed: one whose cells do not come back to its first point (an open
curve) is closed by the chord from its last point to its first, as a point list is, and the
periodic spline then rounds the two corners. A file that holds no closed curve (empty, without
line cells, fewer than 4 distinct points, points all on one line, coordinates that are not
finite or larger than 1e100) is refused with one line naming it.

"""


def reference(only: str | None = None) -> str:
    """Every scene key with its default and meaning, one line each: the common keys, the
    shapes', then per model and per effect (Markdown headings between the blocks); ``only``:
    the block of one model or effect."""
    blocks = [("Every scene", _rows(COMMON, "") + _rows(FILAMENT, "filament."))]
    shapes = [r for s, k in SHAPES.items() for r in _rows(k, f"filament({s}).")]
    shapes += [r for s, k in PERIODIC_SHAPES.items() for r in _rows(k, f"filament(periodic {s}).")]
    blocks.append(("Shapes", shapes))
    for name in MODELS.names():
        cls = MODELS.get(name)
        forms = ", ".join(map(repr, cls.formulations)) or "'k1k2w'"
        head = [f"# {cls.summary}", f"# formulations: {forms}; default scheme: "
                f"{cls.default_scheme(next(iter(cls.formulations), 'k1k2w'))!r}; filaments: "
                f"{cls.filaments[0]}..{cls.filaments[1] or 'any'}; effects: "
                f"{', '.join(map(repr, accepted_effects(name))) or 'none'}"]
        rows = (_rows(cls.physics, "physics.") + _rows(cls.time_keys, "time.")
                + _rows(cls.filament_keys, "filament."))
        blocks.append((f"Model `{name}`", head + rows))
    for name in EFFECTS.names():
        ecls = EFFECTS.get(name)
        adds = ecls.contributes if isinstance(ecls.contributes, str) else " or a ".join(
            f"{kind} ({', '.join(m for m in ecls.models if ecls.contributes[m] == kind)})"
            for kind in dict.fromkeys(ecls.contributes.values()))
        head = [f"# {ecls.summary}", f"# models: {', '.join(map(repr, ecls.models))}; adds "
                f"a {adds}" + (f"; arrays: {', '.join(ecls.point_arrays)}"
                                           if ecls.point_arrays else "")
                + (f"; columns: {', '.join(ecls.diagnostics)}" if ecls.diagnostics else "")]
        if ecls.selector:
            rows = [f"{'effects.' + ecls.selector:<40} {name!r:<18} chooses this effect"]
        else:
            table = f"effects.{name}" + ("[]" if ecls.many else "")
            rows = _rows(ecls.table(), f"{table}.")
        blocks.append((f"Effect `{name}`", head + rows))
    if only is not None:
        blocks = [b for b in blocks if f"`{only}`" in b[0]]
        if not blocks:
            raise SceneError(f"no model or effect of that name; models: "
                             f"{', '.join(MODELS.names())}; effects: "
                             f"{', '.join(EFFECTS.names())}", None, "keys", only)
    return "\n\n".join(f"### {title}\n\n```\n" + "\n".join(rows) + "\n```"
                       for title, rows in blocks)
