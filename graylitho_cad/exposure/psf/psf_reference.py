"""The reference of a point spread (``psf:``), generated from its models.

One table per ``kind`` (the fields of :data:`~graylitho_cad.exposure.psf.spec.SPECS`, with the
types and bounds of their JSON Schemas and their ``description``), the JSON Schema of a
``psf:`` value (``graylitho schema psf``), and the recipe's ``psf`` key typed by it.
"""

from __future__ import annotations

from pydantic import BaseModel

from ...design.recipe_reference import LENGTH_STRING, REQUIRED, SCHEMA_URL, Key
from ...design.schema_json import is_length_json, json_bounds_text, json_type_text
from .spec import SPECS, psf_json_schema


def psf_defs() -> dict:
    """``$defs`` of a point spread: ``psf`` (any kind, or the shorthand) and one per kind."""
    schema = psf_json_schema()
    return {"psf": {"anyOf": schema["anyOf"]}, **schema["$defs"]}


def psf_key(key: Key) -> Key:
    """``key`` typed by the point-spread models when it is a recipe's ``psf`` (the recipe keeps
    the text or mapping as written; :func:`~graylitho_cad.exposure.psf.spread.parse_psf` validates
    it with :data:`~graylitho_cad.exposure.psf.spec.PSF_SPEC`)."""
    if key.path != "psf":
        return key
    return Key(path=key.path, type="psf (see Point spread) or null", unit="µm",
               default=key.default, bounds="", description=key.description,
               json={"anyOf": [{"$ref": "#/$defs/psf"}, {"type": "null"}]})


def typed_psf(schema: dict) -> dict:
    """A recipe's (or sweep's) JSON Schema with its ``psf`` typed by the models."""
    props = dict(schema["properties"])
    if "psf" not in props:
        return schema
    props["psf"] = {**{k: v for k, v in props["psf"].items() if k in ("description", "default")},
                    **psf_key(Key("psf", "", "", None, "", "")).json}
    return {**schema, "properties": props, "$defs": {**schema.get("$defs", {}), **psf_defs()}}


def psf_keys(kind: str) -> list[Key]:
    """The keys of a psf of ``kind`` (a term of a sum also takes ``weight``)."""
    from ...design.schema_json import plain_schema

    model = SPECS[kind]
    properties = plain_schema(model.model_json_schema())["properties"]
    keys = []
    for name, info in model.model_fields.items():
        schema = properties[name]
        unit = "µm" if is_length_json(schema) else ""
        kind_text = json_type_text(schema)
        if name == "terms":  # each a psf of one of the kinds a term may be, with a weight
            kinds = schema["items"]["discriminator"]["mapping"]
            kind_text = f"list of {{weight, kind: {' | '.join(kinds)}, ...}}"
        keys.append(Key(name, kind_text, unit,
                        REQUIRED if info.is_required() else info.default,
                        json_bounds_text(schema),
                        info.description or (model.__doc__ or "").split("\n")[0]
                        if name == "kind" else info.description or "", schema))
    if kind == "sum":
        from .spec import GaussianTerm

        weight = GaussianTerm.model_fields["weight"]
        schema = properties_of_term(GaussianTerm)["weight"]
        keys.append(Key("terms[i].weight", json_type_text(schema), "", REQUIRED,
                        json_bounds_text(schema), weight.description or "", schema))
    return keys


def properties_of_term(model: type[BaseModel]) -> dict:
    """The JSON Schema of each field of a term model."""
    from ...design.schema_json import plain_schema

    return plain_schema(model.model_json_schema())["properties"]


def psf_schema() -> dict:
    """JSON Schema of a ``psf:`` value."""
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad point spread",
            "anyOf": psf_defs()["psf"]["anyOf"],
            "$defs": {"length_string": LENGTH_STRING, **psf_defs()}}


def undocumented() -> list[str]:
    """Every key of a psf model that has no meaning or no type."""
    return [f"psf {kind}: {k.path}" for kind in SPECS for k in psf_keys(kind)
            if not k.description or "?" in k.type]
