"""The schema engine of scene files: typed keys, their checks, tables, TOML text.

A schema is a nested dict whose leaves are :class:`Key` objects.  :func:`check_table` checks
a table read from TOML against one and returns it with every default filled in; every
mistake raises :class:`filvtk.errors.SceneError`, one line naming the file, the dotted key and
the value and saying what is allowed.  The keys themselves are declared beside the code they
configure: the common ones in :mod:`filvtk.scene`, the shapes' in :mod:`filvtk.shapes`, each
model's and each effect's on its class (:mod:`filvtk.parts`).

Imports nothing of filvtk but its errors.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import NoReturn

from .errors import SceneError

__all__ = ["toml_value", "Key", "Ctx", "Shown", "Params", "check_table", "did_you_mean", "freeze",
           "positive", "walk", "to_toml", "register_check", "apply_overrides", "plain", "allows"]


@dataclass(frozen=True)
class Key:
    """One scene key.

    ``default`` None means required or computed (the doc says which).  ``kind`` names a check
    of :data:`CHECKS`: float, int, bool, str, choice, vector (``size`` numbers), formats,
    pairs, coeffs, points, matrix (``size`` x ``size``); ``low`` is the smallest allowed
    number (excluded when ``strict``), ``high`` the largest (included).
    """

    default: object
    doc: str
    kind: str = "float"
    low: float | None = None
    strict: bool = False
    choices: tuple = ()
    size: int = 0
    even: bool = False
    high: float | None = None


#: the largest magnitude of any number in a scene (squares and products stay finite)
MAX_NUMBER = 1e100


def positive(default: float, doc: str) -> Key:
    """A float key that must be > 0."""
    return Key(default, doc, low=0.0, strict=True)


# --- errors -------------------------------------------------------------------------------------
class Ctx:
    """Where the checked values come from (the file named in errors)."""

    def __init__(self, file: str | None):
        self.file = file

    def fail(self, key: str | None, value: object, message: str) -> NoReturn:
        raise SceneError(" ".join(message.split()), self.file, key, Shown.wrap(value))


class Shown:
    """A value whose repr is cut short, so an error stays one readable line."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text

    @classmethod
    def wrap(cls, value: object) -> object:
        text = repr(value)
        return value if len(text) <= 60 and "\n" not in text else cls(text[:57] + "...")


def did_you_mean(word: str, options) -> str:
    """``"did you mean 'x'? "`` for the closest of ``options``, else ``""``."""
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    close = close or [o for o in options if len(word) >= 3 and o.startswith(word)][:1]
    return f"did you mean {close[0]!r}? " if close else ""


# --- checks of one value ------------------------------------------------------------------------
def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _bound(key: Key) -> str:
    low = "" if key.low is None else f" {'>' if key.strict else '>='} {key.low:g}"
    high = "" if key.high is None else f"{' and' if low else ''} <= {key.high:g}"
    return low + high


def _number(key: Key, v: object, name: str, ctx: Ctx, what: str = "a number") -> float:
    if not _is_number(v):
        ctx.fail(name, v, f"must be {what}{_bound(key)}")
    if isinstance(v, int) and abs(v) > MAX_NUMBER:       # before float(v) overflows
        digits = int(abs(v).bit_length() * 0.30103) + 1     # str() refuses 4300 digits
        ctx.fail(name, Shown(f"an integer of about {digits} digits"), "out of range: "
                 f"numbers in a scene are at most {MAX_NUMBER:g} in magnitude")
    if not math.isfinite(v):
        ctx.fail(name, v, "must be finite")
    if abs(v) > MAX_NUMBER:
        ctx.fail(name, v, f"out of range: numbers in a scene are at most {MAX_NUMBER:g} in "
                 "magnitude")
    if key.low is not None and (v < key.low or (key.strict and v == key.low)):
        ctx.fail(name, v, f"out of range: must be{_bound(key)}")
    if key.high is not None and v > key.high:
        ctx.fail(name, v, f"out of range: must be{_bound(key)}")
    return float(v)


def _numbers(key: Key, v: object, name: str, ctx: Ctx, size: int = 0) -> list[float]:
    what = f"a list of {size} numbers" if size else "a list of numbers"
    if not isinstance(v, list) or (size and len(v) != size) or not v:
        ctx.fail(name, v, f"must be {what}")
    return [_number(key, x, name, ctx, what) for x in v]


def _check_float(key, v, name, ctx):
    return _number(key, v, name, ctx)


def _check_int(key, v, name, ctx):
    if not isinstance(v, int) or isinstance(v, bool):
        ctx.fail(name, v, f"must be an integer{_bound(key)}{' and even' if key.even else ''}")
    _number(key, v, name, ctx)
    if key.even and v % 2:
        ctx.fail(name, v, "must be even")
    return v


def _check_bool(key, v, name, ctx):
    if not isinstance(v, bool):
        ctx.fail(name, v, "must be true or false")
    return v


def _check_str(key, v, name, ctx):
    if not isinstance(v, str) or not v.strip():
        ctx.fail(name, v, "must be a non-empty string")
    return v


def _check_choice(key, v, name, ctx):
    if not isinstance(v, str) or v not in key.choices:
        hint = did_you_mean(v, key.choices) if isinstance(v, str) else ""
        ctx.fail(name, v, f"{hint}must be one of {', '.join(map(repr, key.choices))}")
    return v


def _check_formats(key, v, name, ctx):
    allowed = ", ".join(map(repr, key.choices))
    if (not isinstance(v, list) or not v or len(set(map(str, v))) != len(v)
            or any(f not in key.choices for f in v)):
        ctx.fail(name, v, f"must be a non-empty list of distinct formats from {allowed}")
    return list(v)


def _check_vector(key, v, name, ctx):
    return _numbers(key, v, name, ctx, key.size)


def _check_matrix(key, v, name, ctx):
    n = key.size
    if not isinstance(v, list) or len(v) != n or not all(isinstance(r, list) for r in v):
        ctx.fail(name, v, f"must be a {n} x {n} matrix: a list of {n} rows of {n} numbers")
    return [_numbers(key, r, name, ctx, n) for r in v]


def _check_pairs(key, v, name, ctx):
    if not isinstance(v, list) or not v or not all(isinstance(p, list) for p in v):
        ctx.fail(name, v, "must be a list of [distance, strength] pairs")
    pairs = [_numbers(Key(0, "", low=0.0), p, name, ctx, 2) for p in v]
    if any(d <= 0 for d, _ in pairs):
        ctx.fail(name, v, "distances must be > 0")
    return pairs


def _check_coeffs(key, v, name, ctx):
    c = _numbers(key, v, name, ctx)
    if len(c) % 2 == 0:
        ctx.fail(name, v, "must have odd length: [c0, a1, b1, a2, b2, ...]")
    return c


#: the check of each Key.kind: (key, value, dotted name, ctx) -> the checked value
CHECKS: dict[str, Callable] = {
    "float": _check_float, "int": _check_int, "bool": _check_bool, "str": _check_str,
    "choice": _check_choice, "formats": _check_formats, "vector": _check_vector,
    "matrix": _check_matrix, "pairs": _check_pairs, "coeffs": _check_coeffs}


def register_check(kind: str, check: Callable) -> None:
    """Add a Key kind (e.g. ``points``, whose check lives with the shapes)."""
    CHECKS[kind] = check


# --- tables -------------------------------------------------------------------------------------
def check_table(schema: dict, raw: object, where: str, ctx: Ctx, label: str = "",
                unknown: str = "") -> dict:
    """Check a table against its schema; return it with every default filled in.

    ``label`` is added to "unknown key" (e.g. " for shape 'circle'"); ``unknown`` replaces the
    list of allowed keys in that message when the schema is empty.
    """
    if not isinstance(raw, dict):
        ctx.fail(where or None, raw, "must be a table")
    dotted = f"{where}." if where else ""
    for name in raw:
        if name not in schema:
            allowed = f"allowed keys: {', '.join(schema)}" if schema else \
                (unknown or "this table takes no keys")
            ctx.fail(dotted + name, raw[name],
                     f"unknown key{label}; {did_you_mean(name, schema)}{allowed}")
    out = {}
    for name, spec in schema.items():
        if isinstance(spec, dict):
            out[name] = check_table(spec, raw.get(name, {}), dotted + name, ctx, label)
        elif name in raw:
            out[name] = CHECKS[spec.kind](spec, raw[name], dotted + name, ctx)
        elif spec.default is not None:
            out[name] = copy.deepcopy(spec.default)
    return out


def walk(schema: dict, prefix: str = "") -> Iterator[tuple[str, Key]]:
    """(dotted name, Key) of every leaf of a schema, in order."""
    for name, spec in schema.items():
        if isinstance(spec, dict):
            yield from walk(spec, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", spec


def freeze(v: object) -> object:
    """Lists as tuples, recursively (immutable values for the typed scene)."""
    return tuple(freeze(x) for x in v) if isinstance(v, list) else v


class Params(Mapping):
    """A resolved table, read-only: ``p["drag"]["translational"]`` or ``p.drag.translational``.

    Sub-tables are Params, lists are tuples.  Compares equal to a Params (or dict) with the
    same items.
    """

    def __init__(self, data: Mapping | None = None):
        items = {} if data is None else data
        object.__setattr__(self, "_d", {k: Params(v) if isinstance(v, Mapping) else freeze(v)
                                        for k, v in items.items()})

    def __getitem__(self, key: str):
        return self._d[key]

    def __iter__(self):
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __getattr__(self, name: str):
        try:
            return self._d[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("scene parameters are read-only")

    def __repr__(self) -> str:
        return f"Params({self._d!r})"

    def __hash__(self) -> int:
        return hash(tuple(self._d.items()))

    def __reduce__(self):
        return Params, (self.to_dict(),)

    def to_dict(self) -> dict:
        """A plain nested dict (tuples stay tuples)."""
        return {k: v.to_dict() if isinstance(v, Params) else v for k, v in self._d.items()}


# --- overrides ----------------------------------------------------------------------------------
#: deepest nesting of tables and lists a scene may have
MAX_DEPTH = 32


def plain(value: object, ctx: Ctx, name: str | None = None, depth: int = 0) -> object:
    """A value given from Python as TOML would give it: numpy scalars as Python numbers,
    numpy arrays and tuples as lists, tables with string keys only (a SceneError else)."""
    if depth > MAX_DEPTH:
        ctx.fail(name, Shown("<nested tables>"), f"nested more than {MAX_DEPTH} levels deep")
    np = sys.modules.get("numpy")            # numpy's values exist only once it is imported
    if np is not None and isinstance(value, np.generic):
        return value.item()
    if (np is not None and isinstance(value, np.ndarray)) or isinstance(value, (tuple, list)):
        items = value.tolist() if np is not None and isinstance(value, np.ndarray) else value
        return [plain(v, ctx, name, depth + 1) for v in items]
    if isinstance(value, dict):
        bad = next((k for k in value if not isinstance(k, str)), None)
        if bad is not None:
            ctx.fail(f"{name}.{bad!r}" if name else repr(bad), value.get(bad),
                     "a key must be a string (a TOML name)")
        return {k: plain(v, ctx, f"{name}.{k}" if name else k, depth + 1)
                for k, v in value.items()}
    return value


def allows(key: Key, value: object) -> bool:
    """Whether ``key`` allows ``value`` (given from Python, :func:`plain`), by the scene's own
    check of its kind: for a setting that is not read from a scene (a display's)."""
    ctx = Ctx(None)
    try:
        CHECKS[key.kind](key, plain(value, ctx), "", ctx)
    except SceneError:
        return False
    return True


def apply_overrides(raw: dict, overrides: dict[str, object], ctx: Ctx) -> None:
    """Set dotted keys in a raw scene (``{"time.dt": 0.01}``); ``filament.KEY`` sets KEY on
    every [[filament]], ``filament.I.KEY`` on the I-th (0-based); a table value sets its keys
    in the table already there (``time = {end = 2}`` keeps the other time keys), also in an
    item of a list of tables (``filament.1 = {radius = 2}``, ``effects.obstacle.0 = {...}``)
    or in every filament (``filament = {...}``)."""
    if not isinstance(overrides, dict) or not all(isinstance(k, str) for k in overrides):
        raise TypeError(f"overrides map dotted scene keys to values, e.g. {{'time.dt': 0.01}}; "
                        f"got {Shown.wrap(overrides)!r}")
    for dotted, value in overrides.items():
        value = plain(value, ctx, dotted)
        parts = dotted.split(".")
        targets, rest = [raw], parts
        if parts[0] == "filament":
            fils = raw.get("filament", [])
            fils = [fils] if isinstance(fils, dict) else fils
            if not isinstance(fils, list) or not fils:
                ctx.fail(dotted, value, "the scene has no [[filament]] to set")
            targets, rest = fils, parts[1:]
            if rest and LIST_INDEX.fullmatch(rest[0]):
                targets, rest = [_item(fils, rest[0], "filament", dotted, value, ctx)], rest[1:]
            if not rest and all(parts):                 # filament(.I) = {table}: its keys
                for fil in targets:
                    _merge_keys(fil, value, "filament", dotted, ctx)
                continue
        if not rest or not all(rest):
            ctx.fail(dotted, value, "not a key: use dotted names like time.dt or "
                     "filament.0.radius")
        for table in targets:
            _set(table, rest, value, dotted, ctx)


#: a list index in a dotted key (``filament.0.radius``, ``effects.obstacle.1.kind``)
LIST_INDEX = re.compile(r"[+-]?\d+")


def _item(items: list, index: str, name: str, dotted: str, value: object, ctx: Ctx) -> object:
    """``items[index]`` of the list of tables ``name``, or a one-line error."""
    i = int(index)
    if not 0 <= i < len(items):
        ctx.fail(dotted, value, f"{name} index {i} out of range: the scene has {len(items)} "
                 f"[[{name}]] table(s), 0..{len(items) - 1}")
    return items[i]


def _set(table: object, parts: list[str], value: object, dotted: str, ctx: Ctx) -> None:
    for k, part in enumerate(parts[:-1]):
        if LIST_INDEX.fullmatch(part):                    # an item of a list of tables
            where = ".".join(parts[:k]) or "the scene"
            if not isinstance(table, list):
                ctx.fail(dotted, value, f"{where} is not a list of tables ([[{where}]]): no "
                         f"index {part} to set")
            table = _item(table, part, where, dotted, value, ctx)
            continue
        if not isinstance(table, dict):
            break
        table = table.setdefault(part, {})
    if LIST_INDEX.fullmatch(parts[-1]):           # obstacle.0 = {table}: an item's keys
        where = ".".join(parts[:-1])
        if not isinstance(table, list) or not all(isinstance(t, dict) for t in table):
            ctx.fail(dotted, value, f"{where} is not a list of tables ([[{where}]]): no "
                     f"index {parts[-1]} to set")
        _merge_keys(_item(table, parts[-1], where, dotted, value, ctx), value, where, dotted, ctx)
        return
    if not isinstance(table, dict):
        ctx.fail(dotted, value, f"cannot set: {'.'.join(parts[:-1])} is not a table")
    _merge(table, parts[-1], copy.deepcopy(value))


def _merge_keys(item: object, value: object, name: str, dotted: str, ctx: Ctx) -> None:
    """The keys of the table ``value`` set in ``item``, a table of the list ``name``."""
    if not isinstance(value, dict) or not isinstance(item, dict):
        ctx.fail(dotted, value, f"an item of [[{name}]] is a table: give a table of the keys "
                 f"to set (e.g. {dotted} = {{ KEY = VALUE }}), or set one as {dotted}.KEY")
    for k, v in value.items():
        _merge(item, k, copy.deepcopy(v))


def _merge(table: dict, key: str, value: object) -> None:
    """``table[key] = value``; a table value into a table sets its keys one by one (``time =
    {end = 2}`` is ``time.end = 2``: the file's other time keys stay)."""
    old = table.get(key)
    if isinstance(value, dict) and isinstance(old, dict):
        for k, v in value.items():
            _merge(old, k, v)
    else:
        table[key] = value



# --- TOML text ----------------------------------------------------------------------------------
def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def toml_value(v: object) -> str:
    """``v`` (bool, number, string, list, inline table) as TOML text that ``tomllib`` reads back
    equal (non-finite floats as ``nan``/``inf``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else str(v)
    if isinstance(v, str):
        return json.dumps(v).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML: {v!r}")


def _is_table_array(v: object) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit_table(lines: list[str], path: list[str], table: dict, array: bool = False) -> None:
    """Scalars (and, inside an array of tables, nested tables inline), then sub-tables."""
    if path:
        name = ".".join(map(_toml_key, path))
        lines += ["", f"[[{name}]]" if array else f"[{name}]"]
    subs = [k for k, v in table.items() if (isinstance(v, dict) and not array)
            or _is_table_array(v)]
    lines += [f"{_toml_key(k)} = {toml_value(v)}" for k, v in table.items() if k not in subs]
    for k in subs:
        v = table[k]
        for item in v if isinstance(v, list) else [v]:
            _emit_table(lines, [*path, k], item, isinstance(v, list))


def to_toml(data: dict) -> str:
    """TOML text of a nested dict: tables, arrays of tables, inline arrays."""
    lines: list[str] = []
    _emit_table(lines, [], data)
    return "\n".join(lines).lstrip("\n") + "\n"
