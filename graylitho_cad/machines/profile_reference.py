"""The reference of machine profiles, generated from the model the profile loader validates with.

Every field of :class:`~graylitho_cad.machines.profile_model.ProfileModel`, with its type, unit,
default, bounds and meaning, as rows for the reference page (``docs/schema.md``) and as JSON
Schema for editors (``graylitho schema machine``). Types, bounds, defaults and meanings are read
from the model (each field's JSON Schema and ``description``; a ``{value, source}`` entry is a
:class:`~graylitho_cad.machines.profile_model.Sourced` field, and its value's schema is that of
its type argument), so a field added to the model appears here by itself. Only what a JSON
Schema cannot state is written here: the unit of a value that is not a length (:data:`UNITS`)
and the rules the loader checks across values (:data:`RULES`).
"""

from __future__ import annotations

import typing
from typing import Annotated, Any

from pydantic import TypeAdapter

from ..design.recipe_reference import LENGTH_STRING, REQUIRED, SCHEMA_URL, Key
from ..design.schema_json import is_length_json, json_bounds_text, json_type_text

#: Units of the values that are not lengths (a length is µm).
UNITS = {"frame": "px", "irradiance": "mW/cm²", "time": "s", "psf": "µm"}
#: Bounds the loader checks that a JSON Schema does not state.
RULES = {
    "objective": "one of objectives",
    "gray_range": "0 <= lowest < highest <= 2^bits - 1",
    "response": "at least 2; grays rise strictly from 0 to the highest level, exposures rise "
                "from 0 to 1",
    "layer_names": "uses only {level} and {layer}",
}
_NOT_SOURCED = object()


def sourced_type(annotation: Any) -> Any:
    """The ``T`` of a ``Sourced[T]`` field (or of a mapping of them), or ``_NOT_SOURCED``."""
    from .profile_model import Sourced

    if isinstance(annotation, type) and issubclass(annotation, Sourced) \
            and annotation is not Sourced:
        return annotation.__pydantic_generic_metadata__["args"][0]
    for arg in typing.get_args(annotation):
        found = sourced_type(arg)
        if found is not _NOT_SOURCED:
            return found
    return _NOT_SOURCED


def json_of(annotation: Any) -> dict:
    """The JSON Schema of a value of ``annotation``, without titles."""
    from ..design.schema_json import plain_schema

    return plain_schema(TypeAdapter(annotation).json_schema())


def _entry_schema(value: dict) -> dict:
    """JSON Schema of a ``{value, source}`` entry: a blank, or a value with a source."""
    return {"allOf": [{"$ref": "#/$defs/entry"}, {"anyOf": [
        {"$ref": "#/$defs/blank"},
        {"properties": {"value": value, "source": {"pattern": r"\S"}},
         "required": ["source"]}]}]}


def _key(name: str, info: Any) -> Key:
    """The reference row and JSON Schema of one field of the profile model."""
    value = sourced_type(info.annotation)
    default = REQUIRED if info.is_required() else info.default
    text = info.description or ""
    if value is _NOT_SOURCED:
        schema = json_of(Annotated[(info.annotation, *info.metadata)] if info.metadata
                         else info.annotation)
        kind = json_type_text(schema)
        return Key(name, kind, "", default, RULES.get(name, json_bounds_text(schema)), text,
                   schema)
    schema = json_of(value)
    unit = UNITS.get(name, "µm" if is_length_json(schema) else "")
    bounds = RULES.get(name, json_bounds_text(schema))
    kind = f"{{value: {json_type_text(schema)}, source}}"
    if typing.get_origin(_mapping(info.annotation)) is dict:
        return Key(name, f"{{NAME: {kind}}}", unit, default, f"at least 1; each {bounds}", text,
                   {"anyOf": [{"type": "object", "minProperties": 1,
                               "additionalProperties": _entry_schema(schema)},
                              {"type": "null"}]})
    return Key(name, kind, unit, default, bounds, text, _entry_schema(schema))


def _mapping(annotation: Any) -> Any:
    """The ``dict[...]`` inside an optional, annotated mapping field, or None."""
    if typing.get_origin(annotation) is dict:
        return annotation
    return next((m for m in map(_mapping, typing.get_args(annotation)) if m is not None), None)


def machine_keys() -> list[Key]:
    """Every top-level key of a machine profile, in the model's order."""
    from .profile_model import ProfileModel

    return [_key(name, info) for name, info in ProfileModel.model_fields.items()]


def entry_keys() -> list[Key]:
    """The keys of a ``{value, source}`` entry (the fields of :class:`Sourced`)."""
    from .profile_model import Sourced

    kinds = {"value": ("see its key", REQUIRED, {}),
             "source": ("text", None, {"type": "string"})}
    out = []
    for name, info in Sourced.model_fields.items():
        kind, default, schema = kinds.get(name, ("?", None, {}))
        out.append(Key(name, kind, "", default, "", info.description or "", schema))
    return out


def machine_schema() -> dict:
    """JSON Schema of a machine profile YAML."""
    from ..exposure.psf.spec import psf_json_schema

    entries = entry_keys()
    entry = {"type": "object", "properties": {k.path: {"description": k.description, **k.json}
                                              for k in entries},
             "required": [k.path for k in entries if k.required],
             "additionalProperties": False}
    blank: dict[str, Any] = {"properties": {"value": {"enum": [None, "", []]}}}
    props = {}
    for key in machine_keys():
        schema = {"description": key.description, **key.json} if key.description else key.json
        if key.default is not None:
            schema = {**schema, "default": key.default}
        props[key.path] = schema
    psf = psf_json_schema()
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad machine profile", "type": "object",
            "properties": props, "additionalProperties": False,
            "$defs": {"length_string": LENGTH_STRING, "entry": entry, "blank": blank,
                      "psf": {"anyOf": psf["anyOf"]}, **psf["$defs"]}}


def undocumented() -> list[str]:
    """Every field of the profile model that has no meaning or no type here."""
    missing = [f"machine: {k.path}" for k in machine_keys()
               if not k.description or "?" in k.type]
    missing += [f"machine entry: {k.path}" for k in entry_keys()
                if not k.description or k.type == "?"]
    return missing
