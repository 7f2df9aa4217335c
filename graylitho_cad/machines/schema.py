"""The reference of machine profiles, from the constants the profile loader validates with.

Every key :func:`~graylitho_cad.machines.profile.profile_from_dict` accepts, with its type,
unit, default, bounds and meaning, as rows for the reference page (``docs/schema.md``) and as
JSON Schema for editors (``graylitho schema machine``). The keys, and whether each is plain text,
a mapping of objectives or a ``{value, source}`` entry, are read from the loader's tuples
(:data:`~graylitho_cad.machines.profile.TEXT_KEYS`, ``MAPPING_KEYS``, ``VALUE_KEYS``,
``ENTRY_KEYS``); the choices and bounds from its constants (``KINDS``, ``FORMATS``, ``MIRRORS``,
``BITS``) and defaults from :class:`~graylitho_cad.machines.profile.MachineProfile`. What a key
*means* is written once below (:data:`DESCRIPTIONS`); :func:`undocumented` lists every accepted
key that still lacks a meaning or a type, and every meaning of a key the loader does not accept.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..design.schema import LENGTH_STRING, REQUIRED, SCHEMA_URL, Key

#: What each key of a machine profile means (types, bounds and defaults come from the loader).
DESCRIPTIONS = {
    "name": "Name of the machine (default: the file's stem).",
    "description": "One line on the machine, shown by graylitho machines.",
    "kind": "dmd: a micromirror array projects whole frames; laser-writer: a focused spot or "
            "image frames written over the stage; mask-aligner: a chrome photomask printed by "
            "contact, proximity or projection (binary: gray levels become halftone openings).",
    "objective": "The objective in use, one of objectives (default: the only one, when there "
                 "is one); it sets the pixel size.",
    "notes": "Free text kept with the profile.",
    "template": "Free text on how to fill in a template (not read otherwise: a profile is a "
                "template when a value is blank).",
    "objectives": "Each objective's name to the pixel size it gives on the resist, as "
                  "{value: PIXEL, source: \"...\"}.",
    "frame": "[columns, rows] of one exposure frame (a DMD's mirror array, a writer's field); "
             "a larger canvas needs fields: in the recipe.",
    "bits": "Bits per gray level of the files the machine reads.",
    "gray_range": "[lowest, highest] gray level the machine uses (default 0 to 2^bits - 1).",
    "response": "[[gray, relative exposure], ...]: the machine's gray response, interpolated "
                "linearly between the points (default linear, e = g / g_max).",
    "formats": "Mask formats the machine accepts (a list, or one).",
    "mirror": "How the optics flip the image: none, x (left-right) or y (top-bottom).",
    "irradiance": "Irradiance at full gray; with time, the dose E = P t e(g) (mJ/cm²).",
    "time": "Exposure time of one mask.",
    "psf": "Point spread of the exposure: 'gaussian SIGMA' or a mapping {kind: "
           "gaussian|lorentzian|sum|image, ...}, as a recipe's psf.",
    "max_vertices": "Vertices per polygon the machine's software reads in GDSII and DXF files "
                    "(default: GDSII's 8190, never more in GDSII; DXF unbounded); longer "
                    "polygons are fractured along pixel grid lines and listed in the sidecar.",
    "reduction": "How many times the photomask is larger than its image on the wafer: 1 for "
                 "contact and proximity aligners, 5 for a 5x projection stepper (default 1); a "
                 "halftone mask is written at that scale.",
    "min_feature": "Smallest opening and smallest chrome line the mask shop writes, on the "
                   "mask; a halftone mask respects it (what cannot be written is clipped and "
                   "counted). The render option overrides it.",
    "address": "The mask shop's address unit (writing grid), on the mask; the halftone mask's "
               "grid (default a quarter of the design pixel). The render option overrides it.",
    "layer_names": "DXF layer name of each gray level, a pattern with {level} (the gray value) "
                   "and {layer} (its GDSII layer), e.g. \"GRAY_{level:03d}\" (default "
                   "\"{level}\").",
}
#: What each key of a ``{value, source}`` entry means.
ENTRY_DESCRIPTIONS = {
    "value": "The value (see its key). null, \"\" or [] leaves a blank to fill in: the profile "
             "is then a template, refused for rendering until every blank is filled or "
             "deleted.",
    "source": "Where the value comes from: paper and section, datasheet and page, a "
              "measurement and its date. Required with a value; may be empty in a blank.",
}

_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_PIXEL = {"anyOf": [_POSITIVE, {"$ref": "#/$defs/length_string"}]}


def _value_types() -> dict[str, tuple[str, str, str, dict]]:
    """key -> (type, unit, bounds, JSON Schema of the value) of each ``{value, source}`` key
    and of an objective's pixel, from the loader's constants."""
    from ..exposure.psf import KINDS as PSF_KINDS
    from .profile import BITS, FORMATS, MIN_VERTICES, MIRRORS

    low, high = BITS
    pair = {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2,
            "maxItems": 2}
    choices = " | ".join(FORMATS)
    return {
        "objectives": ("length", "µm", "> 0", _PIXEL),
        "frame": ("[integer, integer]", "px", "each >= 1",
                  {**pair, "items": {"type": "integer", "minimum": 1}}),
        "bits": ("integer", "", f">= {low}, <= {high}",
                 {"type": "integer", "minimum": low, "maximum": high}),
        "gray_range": ("[integer, integer]", "", "0 <= lowest < highest <= 2^bits - 1", pair),
        "response": ("list of [integer, number]", "", "at least 2; grays rise strictly from 0 "
                     "to the highest level, exposures rise from 0 to 1",
                     {"type": "array", "minItems": 2, "items": {
                         "type": "array", "minItems": 2, "maxItems": 2,
                         "prefixItems": [{"type": "number", "minimum": 0},
                                         {"type": "number", "minimum": 0, "maximum": 1}]}}),
        "formats": (f"list of {choices}, or one", "", "",
                    {"anyOf": [{"enum": list(FORMATS)},
                               {"type": "array", "items": {"enum": list(FORMATS)}}]}),
        "mirror": (" | ".join(MIRRORS), "", "", {"enum": list(MIRRORS)}),
        "irradiance": ("number", "mW/cm²", "> 0", _POSITIVE),
        "time": ("number", "s", "> 0", _POSITIVE),
        "reduction": ("number", "", ">= 1", {"type": "number", "minimum": 1}),
        "min_feature": ("length", "µm", "> 0", _PIXEL),
        "address": ("length", "µm", "> 0", _PIXEL),
        "max_vertices": ("integer", "", f">= {MIN_VERTICES}",
                         {"type": "integer", "minimum": MIN_VERTICES}),
        "layer_names": ("text", "", "uses only {level} and {layer}",
                        {"type": "string", "minLength": 1}),
        "psf": ("text or mapping", "µm", "", {"anyOf": [
            {"type": "string", "pattern": r"^\s*gaussian\s+\S"},
            {"type": "object", "properties": {"kind": {"enum": list(PSF_KINDS)}},
             "required": ["kind"]}]}),
    }


def _text_types() -> dict[str, tuple[str, Any, str, dict]]:
    """key -> (type, default, bounds, JSON Schema) of the plain-text keys."""
    from .profile import KINDS, MachineProfile

    defaults = {f.name: f.default for f in dataclasses.fields(MachineProfile)}
    return {
        "name": ("text", None, "", {"type": "string"}),
        "description": ("text", defaults["description"], "", {"type": "string"}),
        "kind": (" | ".join(KINDS), defaults["kind"], "", {"enum": list(KINDS)}),
        "objective": ("text or null", defaults["objective"], "one of objectives",
                      {"type": ["string", "null"]}),
        "notes": ("text", defaults["notes"], "", {"type": "string"}),
        "template": ("text", None, "", {"type": "string"}),
    }


def _sourced(name: str) -> str:
    """The type of a ``{value, source}`` entry whose value is ``name``."""
    return f"{{value: {name}, source}}"


def _entry_schema(value: dict) -> dict:
    """JSON Schema of a ``{value, source}`` entry: a blank, or a value with a source."""
    return {"allOf": [{"$ref": "#/$defs/entry"}, {"anyOf": [
        {"$ref": "#/$defs/blank"},
        {"properties": {"value": value, "source": {"pattern": r"\S"}},
         "required": ["source"]}]}]}


def machine_keys() -> list[Key]:
    """Every top-level key of a machine profile, from the loader's key tuples and in their
    order; a key there that is not described here has type ``?``."""
    from . import profile

    texts, values = _text_types(), _value_types()
    keys = []
    for name in (*profile.TEXT_KEYS, *profile.MAPPING_KEYS, *profile.VALUE_KEYS):
        text = DESCRIPTIONS.get(name, "")
        if name in profile.TEXT_KEYS and name in texts:
            kind, default, bounds, schema = texts[name]
            keys.append(Key(name, kind, "", default, bounds, text, schema))
        elif name in profile.MAPPING_KEYS and name in values:
            kind, unit, bounds, value = values[name]
            keys.append(Key(name, f"{{NAME: {_sourced(kind)}}}", unit, None,
                            f"at least 1; each {bounds}", text,
                            {"anyOf": [{"type": "object", "minProperties": 1,
                                        "additionalProperties": _entry_schema(value)},
                                       {"type": "null"}]}))
        elif name in profile.VALUE_KEYS and name in values:
            kind, unit, bounds, value = values[name]
            keys.append(Key(name, _sourced(kind), unit, None, bounds, text,
                            _entry_schema(value)))
        else:
            keys.append(Key(name, "?", "", None, "", text, {}))
    return keys


def entry_keys() -> list[Key]:
    """The keys of a ``{value, source}`` entry (:data:`~.profile.ENTRY_KEYS`)."""
    from .profile import ENTRY_KEYS

    kinds = {"value": ("see its key", REQUIRED, {}),
             "source": ("text", None, {"type": "string"})}
    keys = []
    for name in ENTRY_KEYS:
        kind, default, schema = kinds.get(name, ("?", None, {}))
        keys.append(Key(name, kind, "", default, "", ENTRY_DESCRIPTIONS.get(name, ""), schema))
    return keys


def machine_schema() -> dict:
    """JSON Schema of a machine profile YAML."""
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
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad machine profile", "type": "object",
            "properties": props, "additionalProperties": False,
            "$defs": {"length_string": LENGTH_STRING, "entry": entry, "blank": blank}}


def undocumented() -> list[str]:
    """Every key the profile loader accepts that has no meaning or no type here, and every
    meaning written here for a key it does not accept."""
    from .profile import known_fields

    missing = [f"machine: {k.path}" for k in machine_keys()
               if not k.description or k.type == "?"]
    missing += [f"machine entry: {k.path}" for k in entry_keys()
                if not k.description or k.type == "?"]
    missing += [f"machine: {name} is described but not accepted" for name in DESCRIPTIONS
                if name not in known_fields()]
    return missing
