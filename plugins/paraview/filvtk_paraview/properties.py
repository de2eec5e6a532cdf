"""The scene properties of the "filvtk Simulation" source, generated from filvtk's scene schema.

Every scalar key of every registered model (``physics``, its ``[time]`` and ``[[filament]]``
keys) and of every registered effect (its table, or its selector key) becomes one ParaView
property, beside a few common keys (points, time step -- 0 for "auto" --, end time, output
interval, scheme, the tolerance of adaptive steps, tube radius).  A new model or effect
therefore appears in the Properties panel without a change here.  Keys that are lists
(``effects.contact.cutoffs``) stay in the scene file.

A property shows the scene's resolved value (:func:`scene_values`, reported by the source and
copied into the panel by :mod:`.sync`); a value the user sets that differs from the scene's
becomes an override of that key (:func:`overrides`).  Property values are ServerManager
element lists: ``[1.0]``; enumerations by index, booleans as 0/1; a filament key of a model
with several filaments has one element per filament.

Imports filvtk's scene layer (numpy and scipy) and nothing of VTK or ParaView.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

from filvtk import scene as _scene
from filvtk.errors import SceneError
from filvtk.parts import EFFECTS, MODELS
from filvtk.schema import Key, walk

__all__ = ["SceneProperty", "scene_properties", "properties_xml", "scene_values",
           "overrides", "COMMON_NAMES"]

#: the common scene keys shown, under the names the source always had
COMMON_NAMES = {"grid.points": "Points", "time.dt": "TimeStep", "time.end": "EndTime",
                "output.every": "OutputInterval", "time.scheme": "Scheme",
                "time.tolerance": "Tolerance", "output.tube.radius": "TubeRadius"}
#: keys of these kinds become properties (the others are lists: the scene file's); a time
#: step ("dt": a number or "auto") is a double, 0 for "auto"
KINDS = {"float": "double", "dt": "double", "int": "int", "bool": "bool", "choice": "enum",
         "str": "string"}


@dataclass(frozen=True)
class SceneProperty:
    """One property: ``name`` (its ServerManager name, set by ``Set<name>``), the dotted scene
    ``key`` (``filament.KEY`` for a filament key), its ``kind`` (double, int, bool, enum,
    string), the enumeration's ``choices``, the schema ``spec``, the ``models`` it applies to
    (empty: every model), the ``effect`` whose table it belongs to, whether it has one value
    per filament, its panel ``group`` and whether it only changes the display (``view``)."""

    name: str
    key: str
    kind: str
    spec: Key
    models: tuple[str, ...] = ()
    effect: str | None = None
    per_filament: bool = False
    group: str = "Run"
    view: bool = False

    @property
    def choices(self) -> tuple:
        return tuple(self.spec.choices) if self.kind == "enum" else ()

    def applies(self, model: str) -> bool:
        return not self.models or model in self.models

    def to_property(self, value) -> list:
        """A scene value as the property's element list."""
        values = list(value) if self.per_filament else [value]
        if self.spec.kind == "dt":
            return [0.0 if v == _scene.AUTO else float(v) for v in values]
        if self.kind == "enum":
            return [self.choices.index(v) for v in values]
        if self.kind in ("int", "bool"):
            return [int(v) for v in values]
        return [float(v) for v in values] if self.kind == "double" else [str(v) for v in values]

    def to_scene(self, element):
        """One element of the property as a scene value (an enumeration index out of range
        becomes a string the scene rejects, with a message listing what is allowed)."""
        if self.kind == "enum":
            i = int(element)
            return self.choices[i] if 0 <= i < len(self.choices) else f"<choice {i}>"
        if self.spec.kind == "dt" and float(element) == 0.0:
            return _scene.AUTO
        if self.kind == "bool":
            return bool(int(element))
        if self.kind == "int":
            return int(element)
        return float(element) if self.kind == "double" else str(element)


def _camel(parts) -> str:
    return "".join(p[:1].upper() + p[1:] for part in parts for p in part.split("_"))


def _spec(key: str) -> Key:
    """A Key of the common schema by its dotted name."""
    return dict(walk(_scene.COMMON))[key]


def _collect() -> list[SceneProperty]:
    found: dict[str, SceneProperty] = {}

    def add(key, spec, models=(), effect=None, per_filament=False, group="Run", name=None):
        if spec.kind not in KINDS:
            return
        per_filament = per_filament and KINDS[spec.kind] != "enum"   # enumerations: shared
        if key in found:
            old = found[key]
            found[key] = SceneProperty(old.name, key, old.kind, old.spec,
                                       tuple(dict.fromkeys(old.models + tuple(models))),
                                       old.effect, old.per_filament or per_filament, old.group)
            return
        name = name or _camel(key.split(".")[1:])
        if any(p.name == name for p in found.values()):
            name = _camel(key.split("."))
        found[key] = SceneProperty(name, key, KINDS[spec.kind], spec, tuple(models), effect,
                                   per_filament, group, key == "output.tube.radius")

    for key, name in COMMON_NAMES.items():
        add(key, _spec(key), name=name)
    for model in MODELS.names():
        cls = MODELS.get(model)
        several = cls.filaments[1] != 1
        group = f"Model {model}"
        for key, spec in walk(cls.physics, "physics."):
            add(key, spec, (model,), group=group)
        for key, spec in walk(cls.time_keys, "time."):
            add(key, spec, (model,), group=group)
        for key, spec in walk(cls.filament_keys, "filament."):
            add(key, spec, (model,), per_filament=several, group=group)
    for effect in EFFECTS.names():
        ecls = EFFECTS.get(effect)
        entry = EFFECTS.entries[effect]
        if ecls.many:
            continue                     # a list of tables: the scene file's
        if ecls.selector:
            chosen = [n for n, e in EFFECTS.entries.items() if e.selector == ecls.selector]
            spec = Key("none", f"{ecls.selector}: 'none' or the effect it chooses",
                       "choice", choices=("none", *chosen))
            add(f"effects.{ecls.selector}", spec, entry.models, group=f"Effects: {ecls.selector}")
            continue
        for key, spec in walk(ecls.table(), f"effects.{effect}."):
            name = _camel([effect]) if key.endswith(".enabled") else None
            spec = Key(False, f"effect {effect!r} on: {ecls.summary}", "bool") \
                if key.endswith(".enabled") else spec
            add(key, spec, entry.models, effect, group=f"Effect {effect}", name=name)
    return list(found.values())


_PROPERTIES: list[SceneProperty] | None = None


def scene_properties() -> list[SceneProperty]:
    """Every scene property, in panel order (cached: the registries are read once)."""
    global _PROPERTIES
    if _PROPERTIES is None:
        _PROPERTIES = _collect()
    return _PROPERTIES


# --------------------------------------------------------------------------- XML
def _domain(p: SceneProperty) -> str:
    if p.kind == "enum":
        entries = "".join(f"<Entry value={quoteattr(str(i))} text={quoteattr(t)}/>"
                          for i, t in enumerate(p.choices))
        return f'<EnumerationDomain name="enum">{entries}</EnumerationDomain>'
    if p.kind == "bool":
        return '<BooleanDomain name="bool"/>'
    if p.kind in ("int", "double") and p.spec.low is not None:
        kind = "Int" if p.kind == "int" else "Double"
        low = int(p.spec.low) if p.kind == "int" else p.spec.low
        return f'<{kind}RangeDomain name="range" min={quoteattr(str(low))}/>'
    return ""


def _xml_default(p: SceneProperty) -> str:
    d = p.spec.default
    if p.kind == "enum":
        return str(p.choices.index(d) if d in p.choices else 0)
    if p.kind in ("int", "bool"):
        return str(int(d or 0))
    if p.kind == "double":
        return repr(float(d)) if isinstance(d, (int, float)) and math.isfinite(d) else "0.0"
    return str(d or "")


def _doc(p: SceneProperty) -> str:
    where = f"model {' or '.join(map(repr, p.models))}" if p.models else "every model"
    each = " One value per filament (one value: every filament)." if p.per_filament else ""
    view = " Changes only the display: does not restart the simulation." if p.view else ""
    if p.spec.kind == "dt":
        view += ' 0 here is "auto".'
    elif p.key == "time.tolerance":
        view += ' Changing it makes the steps adaptive (time.dt = "auto").'
    return (f"{p.key}: {p.spec.doc} ({where}).{each}{view} Shows the scene file's value; a "
            "value changed here overrides it.")


#: the hidden property holding the scene's model, which shows a model's properties only
MODEL_PROPERTY = ('<StringVectorProperty name="Model" command="SetModel" number_of_elements="1" '
                  'default_values="" panel_visibility="never"><Documentation>The scene\'s model '
                  "(set from the scene file): the panel shows the properties of that model and "
                  "of its effects only.</Documentation></StringVectorProperty>")


def _visibility(p: SceneProperty) -> str:
    """Show a model's (or its effects') property only for a scene of that model."""
    if not p.models:
        return ""
    values = quoteattr(" ".join(p.models))
    return ('<Hints><PropertyWidgetDecorator type="GenericDecorator" mode="visibility" '
            f'property="Model" values={values}/></Hints>')


def property_xml(p: SceneProperty) -> str:
    """The ServerManager XML of one property."""
    tag = {"double": "DoubleVectorProperty", "string": "StringVectorProperty"}.get(
        p.kind, "IntVectorProperty")
    count = ('number_of_elements="1" repeat_command="1" number_of_elements_per_command="1" '
             f'clean_command="Clear{p.name}"' if p.per_filament else 'number_of_elements="1"')
    label = " ".join(w for w in _camel_words(p.name))
    return (f"<{tag} name={quoteattr(p.name)} label={quoteattr(label)} "
            f'command="Set{p.name}" {count} default_values={quoteattr(_xml_default(p))}>'
            f"<Documentation>{escape(' '.join(_doc(p).split()))}</Documentation>"
            f"{_domain(p)}{_visibility(p)}</{tag}>")


def _camel_words(name: str) -> list[str]:
    words, word = [], ""
    for ch in name:
        if ch.isupper() and word:
            words.append(word)
            word = ""
        word += ch
    return [*words, word]


def properties_xml() -> tuple[str, str]:
    """(the properties' XML, in panel order; their PropertyGroup XML, one group per model or
    effect)."""
    props = scene_properties()
    groups: dict[str, list[str]] = {}
    for p in props:
        groups.setdefault(p.group, []).append(p.name)
    group_xml = "".join(f"<PropertyGroup label={quoteattr(label)}>"
                        + "".join(f"<Property name={quoteattr(n)}/>" for n in names)
                        + "</PropertyGroup>" for label, names in groups.items()
                        if label != "Run")
    return MODEL_PROPERTY + "".join(property_xml(p) for p in props), group_xml


# --------------------------------------------------------------------------- values
def _get(data: dict, dotted: str):
    for part in dotted.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def scene_values(scene) -> dict[str, list]:
    """The scene's value of every property that applies to its model (element lists).

    An effect the scene does not list shows as off, with its table's defaults.
    """
    out: dict[str, list] = {}
    data = scene.data
    for p in scene_properties():
        if not p.applies(scene.model):
            continue
        if p.key.startswith("filament."):
            sub = p.key[len("filament."):]
            values = [_get(f, sub) for f in data["filament"]]
            value = values if p.per_filament else values[0]
        elif p.effect is not None and _get(data, f"effects.{p.effect}") is None:
            value = False if p.key.endswith(".enabled") else p.spec.default
        else:
            value = _get(data, p.key)
        if value is None and p.key == "time.tolerance":     # a fixed dt: the default shown
            value = _scene.DEFAULT_TOLERANCE
        if value is None or (p.per_filament and None in value):
            continue
        out[p.name] = p.to_property(value)
    return out


def overrides(scene, own: dict[str, list], user: dict[str, list]) -> dict[str, object]:
    """Scene overrides (dotted key -> value) for the property values ``user`` set that differ
    from the scene's ``own`` (:func:`scene_values` of the scene without overrides).

    Properties that do not apply to the scene's model, and view properties, are ignored.  A
    changed ``Tolerance`` also sets ``time.dt = "auto"`` (TimeStep 0 does that alone).  An
    effect key is given together with the effect's ``enabled`` (so that changing a contact
    parameter of a rod without contact leaves it off).

    Raises
    ------
    SceneError
        a per-filament property with neither one value nor one per filament.
    """
    by_name = {p.name: p for p in scene_properties()}
    out: dict[str, object] = {}
    changed = [by_name[n] for n, v in user.items()
               if n in by_name and n in own and list(v) != own[n] and not by_name[n].view]
    for p in changed:
        values = [p.to_scene(v) for v in user[p.name]]
        if p.per_filament:
            n = len(scene.filaments)
            if len(values) == 1:
                out[p.key] = values[0]
            elif len(values) == n:
                sub = p.key[len("filament."):]
                out.update({f"filament.{i}.{sub}": v for i, v in enumerate(values)})
            else:
                raise SceneError(f"give one value (every filament) or one per filament "
                                 f"({n})", scene.path, p.name, values)
        else:
            out[p.key] = values[0]
    if "time.tolerance" in out and out.get("time.dt", scene.time.dt) != _scene.AUTO:
        out["time.dt"] = _scene.AUTO                 # a tolerance asks for adaptive steps
    for effect in {p.effect for p in changed if p.effect is not None}:
        enabled = f"effects.{effect}.enabled"
        if enabled not in out:
            switch = next(p for p in scene_properties() if p.key == enabled)
            out[enabled] = switch.to_scene(own[switch.name][0])
    return out
