"""``DIR/sweep.csv``: one row per point (interface section 6).

Columns, in this order: ``point``; one per parameter, named by its key (a value that is not a
number or a string, e.g. a centre ``[0.5, 0.0, 0.0]``, as TOML text); ``status`` (done,
unstable, error), ``exit_code``, ``message``, ``wall_s`` (the point's last attempt), ``t_end``
(the time of its last frame); the final diagnostics under their ``diagnostics.csv`` names; for a
single closed rod ``shape`` and the numbers it was decided from (``shape_aspect``,
``shape_flatness``, ``shape_crossings``, ``shape_lobes``; :mod:`.shape`); and ``worker``
(host:pid of the process that ran it).  Numbers are written with every digit (``repr``); a
value a point does not have is empty.  The file is rewritten (atomically) as points finish, so
it holds the finished points while a sweep runs.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from .spec import SweepPlan, value_text

__all__ = ["TABLE", "LEADING", "SHAPE_COLUMNS", "columns", "flat_row", "write_table"]

#: the file, in the sweep folder
TABLE = "sweep.csv"

#: the columns after the parameters, before the diagnostics
LEADING = ("status", "exit_code", "message", "wall_s", "t_end")

#: the shape columns (:meth:`.shape.Shape.columns`)
SHAPE_COLUMNS = ("shape", "shape_aspect", "shape_flatness", "shape_crossings", "shape_lobes")


def columns(plan: SweepPlan, rows: list[dict]) -> list[str]:
    """The header for ``rows`` (the diagnostics in the order the first point has them)."""
    names: list[str] = []
    for row in rows:
        names += [n for n in row.get("diagnostics", {}) if n not in names]
    shape = list(SHAPE_COLUMNS) if any("shape" in row for row in rows) else []
    return ["point", *plan.parameters, *LEADING, *names, *shape, "worker"]


def _cell(v: object) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        return repr(v)
    return value_text(v)


def flat_row(plan: SweepPlan, row: dict) -> dict:
    """A point's row (:func:`.point.run_point`) with its parameter values, flattened."""
    point = plan.points[row["point"]]
    return {"point": row["point"], **point.values,
            **{k: v for k, v in row.items() if k not in ("point", "diagnostics")},
            **row.get("diagnostics", {})}


def write_table(folder: Path, plan: SweepPlan, rows: dict[int, dict]) -> Path:
    """Write ``folder/sweep.csv`` for the finished ``rows`` (point index -> row)."""
    from ..output import atomic_write_text

    ordered = [rows[i] for i in sorted(rows)]
    header = columns(plan, ordered)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in ordered:
        flat = flat_row(plan, row)
        writer.writerow([_cell(flat.get(name)) for name in header])
    path = Path(folder) / TABLE
    atomic_write_text(path, buf.getvalue(), fsync=False)
    return path
