"""The scene form on the page, kept in step with the TOML editor.

Every change of the editor's text rebuilds the form's fields from the text (:mod:`.form`);
every value set in the form is checked by the schema and written into the text, which the
editor then shows.  A text that is not TOML leaves the form as it was, greyed, with the error.
"""

from __future__ import annotations

import sys

from ..errors import SceneError
from .form import Field, form_fields, lookup, parse_value, set_key

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["SceneForm"]

_PREFIXES = ("physics.", "effects.")
_NONE = object()


def _label(field: Field) -> str:
    key = field.key
    if key.startswith("filament."):
        return key.split(".", 2)[2]
    for prefix in _PREFIXES:
        if key.startswith(prefix):
            return key[len(prefix):]
    return key


def _text(value: object) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _widget(field: Field, raw: dict) -> dict:
    """What the page needs to draw one field."""
    value = lookup(raw, field.key)
    default = field.spec.default
    kind = {"float": "text", "int": "text", "str": "text", "dt": "text"}.get(field.kind, field.kind)
    shown = value if kind in ("bool", "choice") else _text(value)
    if kind == "bool":
        shown = bool(value if value is not None else default)
    hint = field.spec.doc + (f" (default {_text(default)})" if default not in (None, "") else "")
    return {"key": field.key, "label": _label(field), "kind": kind, "items": field.items(),
            "value": shown, "hint": hint, "placeholder": _text(default), "set": value is not None,
            "id": "form-" + field.key.replace(".", "-")}


class SceneForm:
    """The form of one dashboard (``dash``: the :class:`.dashboard.Dashboard`)."""

    def __init__(self, dash):
        self.dash, self.state = dash, dash.state
        self.fields: dict[str, Field] = {}
        self._refused: dict[str, object] = {}     # key -> the text's value when refused
        self.state.update({"form_groups": [], "form_error": "", "form_errors": {}})
        self.state.change("scene_text")(dash.shield(self.on_text))
        self.state.change("source")(dash.shield(self.on_source))

    def on_source(self, **_):
        """Another scene in the editor: no field errors of the one before."""
        self.state.form_errors, self._refused = {}, {}

    def on_text(self, scene_text, **_):
        """Rebuild the fields from the editor's text."""
        try:
            raw = tomllib.loads(scene_text or "")
        except tomllib.TOMLDecodeError as err:
            self.state.form_error = f"the editor's text is not TOML: {err}"
            return
        except RecursionError:
            self.state.form_error = "the editor's text is not TOML: nested too deep"
            return
        fields = form_fields(raw) if scene_text else []
        self.fields = {f.key: f for f in fields}
        groups: dict[str, list] = {}
        for f in fields:
            groups.setdefault(f.group, []).append(_widget(f, raw))
        self.state.form_groups = [{"title": k, "fields": v} for k, v in groups.items()]
        self.state.form_error = ""
        if self.state.form_errors:                 # kept while the text's value stays
            self.state.form_errors = {k: v for k, v in self.state.form_errors.items()
                                      if self._refused.get(k, _NONE) == lookup(raw, k)}

    def _value(self, key: str) -> object:
        try:
            return lookup(tomllib.loads(self.state.scene_text or ""), key)
        except (tomllib.TOMLDecodeError, RecursionError):
            return None

    def set(self, key: str, value: object, text: str | None = None) -> None:
        """The page set ``key`` to ``value`` (text of a text box, a bool, a choice, None for a
        cleared one): check it, write it into the editor's text (``text``: as the page sent
        it)."""
        with self.state:
            if isinstance(text, str) and text != self.state.scene_text:
                self.state.scene_text = text
                self.on_text(text)
            field = self.fields.get(key)
            if field is None:
                return
            try:
                checked = parse_value(field, value)
                text = set_key(self.state.scene_text, key, checked)
            except SceneError as err:
                self.dash.say(str(err), "error")
                self.state.form_errors = {**self.state.form_errors, key: str(err)}
                self._refused[key] = self._value(key)
                return
            self.state.form_errors = {k: v for k, v in self.state.form_errors.items()
                                      if k != key}
            self.state.scene_text = text
            self.on_text(text)
            if self.state.message_type == "error" and key in self.state.message:
                self.dash.say(f"{key} set")
