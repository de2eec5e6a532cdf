"""The scene form: the main keys of the scene in the editor, generated from the scene schema.

:func:`form_fields` reads the editor's TOML and lists, for its model, the scalar keys a user
sets most (name, model, grid, time, output cadence, the model's physics and filament keys, the
shape's numbers, the effects the model accepts), each with its kind, choices, default and doc
as declared on the schema's :class:`~filvtk.schema.Key` (``scene.COMMON``, ``FILAMENT``,
``shapes.SHAPES``, ``Model.physics`` / ``time_keys`` / ``filament_keys``, ``Effect.keys``).
:func:`set_key` writes one value back into the TOML text with :mod:`tomlkit`, which keeps the
file's comments, order and inline tables: the form and the editor show the same scene.
Vectors, lists and tables of tables stay in the editor only.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from ..errors import SceneError
from ..parts import EFFECTS, MODELS, accepted_effects, selectors
from ..schema import CHECKS, Ctx, Key

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Field", "form_fields", "lookup", "parse_value", "set_key", "UNSET"]

SCALARS = ("float", "int", "bool", "str", "choice")
UNSET = object()          # set_key: remove the key (back to its default)


@dataclass(frozen=True)
class Field:
    """One key of the form: dotted ``key`` (filaments by index: ``filament.0.radius``), the
    ``group`` it is shown in, and its schema ``spec`` (``choices`` replaces the spec's where
    the choices come from the registries)."""

    key: str
    group: str
    spec: Key
    choices: tuple = ()

    @property
    def kind(self) -> str:
        return "choice" if self.choices or self.spec.kind == "choice" else self.spec.kind

    def items(self) -> list:
        return list(self.choices or self.spec.choices)

    def check(self, value: object) -> object:
        """``value`` checked as the schema checks it (raises a one-line SceneError)."""
        if self.choices:
            if value not in self.choices:
                raise SceneError(f"must be one of {', '.join(map(repr, self.choices))}",
                                 key=self.key, value=value)
            return value
        return CHECKS[self.spec.kind](self.spec, value, self.key, Ctx(None))


def _scalars(schema: dict, prefix: str, group: str) -> list[Field]:
    out = []
    for name, spec in schema.items():
        if isinstance(spec, dict):
            out += _scalars(spec, f"{prefix}{name}.", group)
        elif spec.kind in SCALARS:
            out.append(Field(f"{prefix}{name}", group, spec))
    return out


def _filaments(raw: dict) -> list:
    fils = raw.get("filament", [])
    fils = [fils] if isinstance(fils, dict) else fils
    return fils if isinstance(fils, list) else []


def form_fields(raw: dict) -> list[Field]:
    """The form's keys for a scene read from TOML (``raw``), in the order shown."""
    from ..scene import ADAPTIVE_KEYS, AUTO, COMMON, FILAMENT, SCHEMES
    from ..shapes import PERIODIC_SHAPES, SHAPES

    model = raw.get("model", COMMON["model"].default)
    cls = MODELS.get(model) if isinstance(model, str) and model in MODELS else None
    fields = [Field("name", "scene", COMMON["name"]),
              Field("model", "scene", COMMON["model"], tuple(MODELS.names())),
              Field("grid.points", "time and grid", COMMON["grid"]["points"]),
              Field("time.dt", "time and grid", COMMON["time"]["dt"]),
              Field("time.end", "time and grid", COMMON["time"]["end"]),
              Field("time.scheme", "time and grid", COMMON["time"]["scheme"], SCHEMES),
              Field("output.every", "time and grid", COMMON["output"]["every"])]
    time = raw.get("time") if isinstance(raw.get("time"), dict) else {}
    if time.get("dt") == AUTO:                          # the error control's keys
        fields[4:4] = [Field(f"time.{k}", "time and grid", COMMON["time"][k])
                       for k in ADAPTIVE_KEYS]
    if cls is None:
        return fields
    if len(cls.formulations) > 1:
        fields.append(Field("time.formulation", "time and grid", COMMON["time"]["formulation"],
                            tuple(cls.formulations)))
    fields += _scalars(cls.time_keys, "time.", "time and grid")
    fields += _scalars(cls.physics, "physics.", "physics")
    for i, fil in enumerate(_filaments(raw)):
        fil = fil if isinstance(fil, dict) else {}
        group = f"filament {i}"
        fields.append(Field(f"filament.{i}.shape", group, FILAMENT["shape"]))
        shapes = PERIODIC_SHAPES if fil.get("periodic") else SHAPES
        fields += _scalars(shapes.get(fil.get("shape"), {}), f"filament.{i}.", group)
        fields += _scalars(cls.filament_keys, f"filament.{i}.", group)
        fields += _scalars(FILAMENT["perturbation"], f"filament.{i}.perturbation.", group)
    effects = raw.get("effects", {}) if isinstance(raw.get("effects"), dict) else {}
    for key, names in selectors(model).items():
        fields.append(Field(f"effects.{key}", "effects",
                            Key("none", f"chooses one of {', '.join(names)}", "choice",
                                choices=("none", *names))))
    for name in accepted_effects(model):
        ecls = EFFECTS.get(name)
        if ecls.selector or ecls.many:
            continue
        fields.append(Field(f"effects.{name}.enabled", "effects",
                            Key(False, f"{ecls.summary}", "bool")))
        table = effects.get(name)
        if isinstance(table, dict) and table.get("enabled", True):
            fields += _scalars(ecls.keys, f"effects.{name}.", "effects")
    return fields


def _parts(dotted: str) -> list:
    parts: list = dotted.split(".")
    if parts[0] == "filament" and len(parts) > 1 and parts[1].isdigit():
        parts[1] = int(parts[1])
    return parts


def lookup(raw: dict, dotted: str, default: object = None) -> object:
    """The value of a dotted key in a scene read from TOML (``default`` when absent)."""
    node: object = raw
    for part in _parts(dotted):
        if isinstance(part, int):
            seq = node if isinstance(node, list) else [node] if isinstance(node, dict) else []
            if part >= len(seq):
                return default
            node = seq[part]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            node = default
            break
    if dotted.startswith("effects.") and dotted.endswith(".enabled") and node is default:
        return isinstance(lookup(raw, dotted.rsplit(".", 1)[0]), dict)   # listed: enabled
    return node


def parse_value(field: Field, text: object) -> object:
    """The value the page gave for ``field`` (a string from a text box, a bool, a choice),
    checked by the schema; ``UNSET`` for an empty text (the key's default).

    Raises
    ------
    SceneError
        one line naming the key, as ``filvtk validate`` would.
    """
    if text is None:
        return UNSET                        # a cleared choice
    if isinstance(text, str) and field.kind in ("float", "int", "str", "dt"):
        text = text.strip()
        if not text:
            return UNSET
        if field.kind == "dt" and text.strip("'\"") == "auto":
            text = "auto"                   # time.dt = "auto": variable steps
        elif field.kind != "str":
            try:
                text = tomllib.loads(f"v = {text}")["v"]
            except tomllib.TOMLDecodeError:
                what = {"float": "a number", "int": "a whole number",
                        "dt": "a number or 'auto'"}[field.kind]
                raise SceneError(f"must be {what}", key=field.key, value=text) from None
    return field.check(text)


def set_key(text: str, dotted: str, value: object) -> str:
    """``text`` (a scene's TOML) with ``dotted`` set to ``value`` (``UNSET``: removed), its
    comments and layout kept; missing tables are created (inline below the top level).

    Raises
    ------
    SceneError
        when the text is not TOML or names no such filament.
    """
    import tomlkit
    from tomlkit.exceptions import TOMLKitError

    try:
        doc = tomlkit.parse(text)
    except TOMLKitError as err:
        raise SceneError(f"TOML syntax error: {err}", key=dotted) from None
    parts = _parts(dotted)
    node, rest = doc, parts
    if parts[0] == "filament":
        seq = doc.get("filament")
        seq = seq if isinstance(seq, list) else [seq] if seq is not None else []
        if len(parts) < 3 or not isinstance(parts[1], int) or parts[1] >= len(seq):
            raise SceneError("the scene has no such [[filament]]", key=dotted)
        node, rest = seq[parts[1]], parts[2:]
    for part in rest[:-1]:
        if part not in node:
            if value is UNSET:
                return text
            node[part] = tomlkit.table() if node is doc else tomlkit.inline_table()
        node = node[part]
    last = rest[-1]
    if value is UNSET:
        if last in node:
            del node[last]
    else:
        node[last] = value
    return tomlkit.dumps(doc)
