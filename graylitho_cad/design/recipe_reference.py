"""The recipe reference, generated from the models the loaders validate with.

Every key a render recipe, a sweep recipe or a shape takes, with its type, unit, default, bounds
and meaning, as rows for the reference page (``docs/schema.md``) and as JSON Schema for editors
(``graylitho schema recipe|sweep|shapes``). Types, defaults and bounds are read from the pydantic
models (:mod:`graylitho_cad.design.recipe`, :mod:`graylitho_cad.design.sweep_models`, the shape
registry), so a key added to a loader appears here without an edit (a key a before-validator
reads documents the input type it declares); what a key *means* is written once below
(:data:`DESCRIPTIONS`, or a field's own ``description``), and :func:`undocumented` lists every
accepted key that still lacks a meaning.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator
from pydantic_core import PydanticUndefined

from .schema_text import DESCRIPTIONS

#: Marks a key that has no default.
REQUIRED = "required"

#: JSON Schema of a length string with a unit ("250 nm", "12.5 um", "0.25 mm").
LENGTH_STRING = {"type": "string", "pattern": r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*"
                                              r"(nm|um|µm|μm|mm)?\s*$"}


#: JSON Schema of a length (a number of µm or a string with a unit).
LENGTH = {"anyOf": [{"type": "number"}, {"$ref": "#/$defs/length_string"}]}


@dataclass(frozen=True)
class Key:
    """One key of a section: where it goes and what it takes."""

    path: str
    type: str
    unit: str
    default: Any
    bounds: str
    description: str
    json: dict = field(repr=False, default_factory=dict)

    @property
    def required(self) -> bool:
        return isinstance(self.default, str) and self.default == REQUIRED


# ------------------------------------------------------------------------- types of the models


def _flat_metadata(annotation: Any, metadata=()) -> tuple[Any, list]:
    """The annotation without ``Annotated`` and every constraint on it."""
    metadata = list(metadata)
    while typing.get_origin(annotation) is Annotated:
        annotation, *extra = typing.get_args(annotation)
        metadata += [m for e in extra for m in (getattr(e, "metadata", None) or [e])]
    return annotation, metadata


def _input_type(annotation: Any, metadata) -> tuple[Any, list]:
    """What a key takes as written: the input type a before-validator declares
    (``json_schema_input_type``, e.g. ``auto`` or a pair read as None or a tuple), else the
    annotation itself."""
    for m in metadata:
        given = getattr(m, "json_schema_input_type", PydanticUndefined)
        if isinstance(m, BeforeValidator) and given is not PydanticUndefined:
            return given, []
    return annotation, list(metadata)


def _is_length(metadata) -> bool:
    return any(isinstance(m, BeforeValidator) and getattr(m.func, "__name__", "") == "_length"
               for m in metadata)


def _scalar_too(metadata) -> bool:
    """A pair or triple that also takes one number for all (``pitch: 32``, ``size: 5``)."""
    return any(isinstance(m, BeforeValidator) and getattr(m.func, "__name__", "") in
               ("_pair", "_triple") for m in metadata)


_BOUNDS = (("gt", ">", "exclusiveMinimum"), ("ge", ">=", "minimum"),
           ("lt", "<", "exclusiveMaximum"), ("le", "<=", "maximum"))


def bounds_of(annotation: Any, metadata=()) -> str:
    """``> 0``, ``>= 1, <= 16``, ``each > 0``: the bounds of a value, as a reader writes them."""
    annotation, metadata = _flat_metadata(annotation, metadata)
    own = [f"{op} {getattr(m, attr):g}" for m in metadata for attr, op, _ in _BOUNDS
           if getattr(m, attr, None) is not None]
    own += [f"at least {m.min_length}" for m in metadata
            if getattr(m, "min_length", None) is not None]
    own += ["whole pixels" for m in metadata if isinstance(m, AfterValidator) and
            getattr(m.func, "__name__", "") == "_whole_pixels"]
    if own:
        return ", ".join(own)
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        inner = {bounds_of(a) for a in args if a is not type(None)} - {""}
        return ", ".join(sorted(inner))
    if origin is tuple:
        inner = {bounds_of(a) for a in args if a is not Ellipsis} - {""}
        return "each " + ", ".join(sorted(inner)) if inner else ""
    return ""


def type_of(annotation: Any, metadata=()) -> str:
    """A reader's name for a type, without bounds: ``length``, ``[length, length]``, ..."""
    from ..library.node import Shape

    annotation, metadata = _flat_metadata(annotation, metadata)
    scalar = _scalar_too(metadata)
    if annotation is float:
        return "length" if _is_length(metadata) else "number"
    if annotation is bool:
        return "boolean"
    if annotation is int:
        return "integer"
    if annotation is str:
        return "text"
    if annotation is Shape:
        return "shape"
    if annotation is Any:
        return "see below"
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Literal:
        return " | ".join(str(a).lower() if isinstance(a, bool) else str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        named = [type_of(a) for a in args if a is not type(None)]
        return " or ".join(named) + (" or null" if type(None) in args else "")
    if origin is dict:
        return f"mapping of {type_of(args[1])}"
    if origin in (tuple, list):
        if args[:1] == (Any,):
            return "list"
        if origin is list or (len(args) == 2 and args[1] is Ellipsis):
            return f"list of {type_of(args[0])}"
        text = "[" + ", ".join(type_of(a) for a in args) + "]"
        return f"{type_of(args[0])} or {text}" if scalar else text
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "{" + ", ".join(annotation.model_fields) + "}"
    return getattr(annotation, "__name__", str(annotation)).lower()


def json_of(annotation: Any, metadata=()) -> dict:
    """The JSON Schema of a value of ``annotation`` (lengths also as unit strings)."""
    from ..library.node import Shape

    annotation, metadata = _flat_metadata(annotation, metadata)
    limits = {key: getattr(m, attr) for m in metadata for attr, _, key in _BOUNDS
              if getattr(m, attr, None) is not None}
    if annotation is float:
        number = {"type": "number", **limits}
        return {"anyOf": [number, {"$ref": "#/$defs/length_string"}]} if _is_length(metadata) \
            else number
    if annotation is bool:
        return {"type": "boolean"}
    if annotation is int:
        return {"type": "integer", **limits}
    if annotation is str:
        return {"type": "string"}
    if annotation is Shape:
        return {"$ref": "#/$defs/shape"}
    if annotation is Any:
        return {}
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Literal:
        return {"enum": list(args)}
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [json_of(a) if a is not type(None) else {"type": "null"}
                          for a in args]}
    if origin is dict:
        return {"type": "object", "additionalProperties": json_of(args[1])}
    if origin in (tuple, list):
        lengths = {k: getattr(m, k) for m in metadata for k in ("min_length", "max_length")
                   if getattr(m, k, None) is not None}
        if origin is list or (len(args) == 2 and args[1] is Ellipsis):
            out: dict[str, Any] = {"type": "array", "items": json_of(args[0])}
            if "min_length" in lengths:
                out["minItems"] = lengths["min_length"]
            return out
        out = {"type": "array", "prefixItems": [json_of(a) for a in args],
               "minItems": len(args), "maxItems": len(args)}
        return {"anyOf": [json_of(args[0]), out]} if _scalar_too(metadata) else out
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return object_schema(model_keys(annotation, descriptions={}))
    return {}


def _default(info) -> Any:
    if info.is_required():
        return REQUIRED
    return info.default


def model_keys(model: type[BaseModel], *, descriptions: dict, prefix: str = "",
               units: dict | None = None) -> list[Key]:
    """A :class:`Key` for every field of ``model`` (and of the models nested in it)."""
    keys = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        annotation, metadata = _input_type(info.annotation, info.metadata)
        _, flat = _flat_metadata(annotation, metadata)
        unit = (units or {}).get(name, "µm" if _is_length(flat) or _has_length(annotation)
                                 else "")
        keys.append(Key(path=path, type=type_of(annotation, metadata), unit=unit,
                        default=_default(info), bounds=bounds_of(annotation, metadata),
                        description=info.description or descriptions.get(path, ""),
                        json=json_of(annotation, metadata)))
        inner = annotation if isinstance(annotation, type) and issubclass(annotation,
                                                                          BaseModel) else None
        if inner is not None:
            keys += model_keys(inner, descriptions=descriptions, prefix=f"{path}.")
    return keys


def _has_length(annotation: Any) -> bool:
    annotation, metadata = _flat_metadata(annotation)
    if _is_length(metadata):
        return True
    return any(_has_length(a) for a in typing.get_args(annotation)
               if a is not type(None) and a is not Ellipsis)


def object_schema(keys: list[Key], *, extra: dict | None = None) -> dict:
    """A closed JSON Schema object of the top-level keys in ``keys`` (nested ones included)."""
    top = [k for k in keys if "." not in k.path]
    props = {}
    for key in top:
        sub = [k for k in keys if k.path.startswith(key.path + ".")]
        schema = object_schema([_strip(k, key.path) for k in sub]) if sub else dict(key.json)
        if key.description:
            schema = {"description": key.description, **schema}
        if not key.required:
            schema["default"] = key.default
        props[key.path] = schema
    out = {"type": "object", "properties": props, "additionalProperties": False}
    required = [k.path for k in top if k.required]
    if required:
        out["required"] = required
    return {**out, **(extra or {})}


def _strip(key: Key, prefix: str) -> Key:
    return Key(path=key.path[len(prefix) + 1:], type=key.type, unit=key.unit,
               default=key.default, bounds=key.bounds, description=key.description,
               json=key.json)


# -------------------------------------------------------------------------------- the sections


def recipe_keys() -> list[Key]:
    """Every key of a render recipe, from the model the recipe loader validates with."""
    from .recipe import _RecipeModel

    keys = model_keys(_RecipeModel, descriptions=DESCRIPTIONS["recipe"])
    return [_shapes_key(k) if k.path == "shapes" else k for k in keys]


def _shapes_key(key: Key) -> Key:
    return Key(path=key.path, type="list of shape", unit="", default=REQUIRED,
               bounds="at least 1", description=key.description,
               json={"type": "array", "items": {"$ref": "#/$defs/shape"}, "minItems": 1})


def sweep_keys() -> list[Key]:
    """Every key of a sweep recipe: the top level, ``sweep``, ``layout`` and
    ``layout.labels``, from the models the sweep loader validates with
    (:mod:`graylitho_cad.design.sweep_models`)."""
    from . import sweep_models as models

    shared = DESCRIPTIONS["recipe"]
    own = DESCRIPTIONS["sweep"]
    keys = []
    for key in model_keys(models._OptionsModel, descriptions={**shared, **own}):
        if key.path in ("base", "sweep", "layout") or \
                key.path.split(".")[0] in models.RECIPE_ONLY:
            continue
        if key.path == "polarity" or key.path == "calibration":
            key = Key(key.path, key.type, key.unit, key.default, key.bounds,
                      key.description + " The value of cells that do not sweep it.", key.json)
        keys.append(key)
    placed_by_layout = {"allOf": [{"$ref": "#/$defs/shape"}, {"not": {"required": ["at"]}}]}
    keys.append(Key("base", "shape (without at) or list of shape", "", REQUIRED, "",
                    own.get("base", ""), {"anyOf": [placed_by_layout, {
                        "type": "array", "items": placed_by_layout, "minItems": 1}]}))
    for name, model in (("sweep", models.SweepSection), ("layout", models.LayoutModel)):
        keys.append(Key(name, type_of(model), "", REQUIRED, "", own.get(name, ""), {}))
        keys += model_keys(model, descriptions=own, prefix=f"{name}.")
    return keys + model_keys(models.LabelsModel, descriptions=own, prefix="layout.labels.")


def range_keys() -> list[Key]:
    """The keys of a range of values in ``sweep.params``, from its model."""
    from .sweep_models import RangeModel

    return model_keys(RangeModel, descriptions=DESCRIPTIONS["sweep"], prefix="range.")


@dataclass(frozen=True)
class ShapeKeys:
    """The keys of one registered shape: its parameters, then the placement keys."""

    name: str
    kind: str
    summary: str
    keys: list[Key]


def shape_sections() -> list[ShapeKeys]:
    """Every registered shape with its parameters, from the registry."""
    from ..library import REGISTRY

    return [ShapeKeys(name, REGISTRY[name].kind, REGISTRY[name].summary, shape_keys(name))
            for name in sorted(REGISTRY)]


def shape_keys(name: str) -> list[Key]:
    """The parameters of shape ``name`` (from its model; meanings from its docstring) and the
    placement keys every shape takes."""
    from ..library import REGISTRY

    spec = REGISTRY[name]
    documented = parameter_docs(spec.build)
    keys = []
    for key in model_keys(spec.params, descriptions={}):
        if "." in key.path:
            continue
        spec_text, text = documented.get(key.path, ("", ""))
        comma = outside_brackets(spec_text).find(",")
        stated = spec_text[comma + 1:].strip() if comma >= 0 else ""
        keys.append(Key(key.path, key.type, key.unit, key.default, stated or key.bounds, text,
                        key.json))
    return keys + placement_keys()


def placement_keys() -> list[Key]:
    """``at``, ``rotate`` and ``z``: what every shape takes besides its parameters."""
    shape = DESCRIPTIONS["shape"]
    return [Key("at", "[length, length]", "µm", [0.0, 0.0], "", shape["at"],
                {"type": "array", "prefixItems": [LENGTH, LENGTH], "minItems": 2,
                 "maxItems": 2}),
            Key("rotate", "number", "degrees", 0.0, "", shape["rotate"], {"type": "number"}),
            Key("z", "length", "µm", 0.0, ">= 0", shape["z"],
                {"anyOf": [{"type": "number", "minimum": 0},
                           {"$ref": "#/$defs/length_string"}]})]


def outside_brackets(text: str) -> str:
    """``text`` with the commas inside brackets blanked (``[px, py], > 0`` -> one comma)."""
    out, depth = [], 0
    for char in text:
        depth += char in "[{("
        depth -= char in "]})"
        out.append(" " if depth and char == "," else char)
    return "".join(out)


_PARAM = re.compile(r"^(\w+) : (.*)$")


def parameter_docs(function) -> dict[str, tuple[str, str]]:
    """``name -> (type line, description)`` of the numpydoc-style parameters in a docstring."""
    doc = inspect.getdoc(function) or ""
    found: dict[str, tuple[str, list[str]]] = {}
    current = None
    for line in doc.splitlines():
        match = _PARAM.match(line)
        if match:
            current = match.group(1)
            found[current] = (match.group(2).strip(), [])
        elif current and line.startswith("    ") and line.strip():
            found[current][1].append(line.strip())
        elif not line.strip():
            current = None
    return {name: (spec, " ".join(lines)) for name, (spec, lines) in found.items()}


# ----------------------------------------------------------------------------- JSON Schemas


def _shape_defs() -> dict:
    """``$defs`` for shapes: one closed object per registered shape, and ``shape`` (any)."""
    defs = {}
    for section in shape_sections():
        keys = [Key("type", "text", "", REQUIRED, "", DESCRIPTIONS["shape"]["type"],
                    {"const": section.name}), *section.keys]
        defs[f"shape_{section.name}"] = object_schema(keys, extra={"title": section.name,
                                                                   "description":
                                                                       section.summary})
    defs["shape"] = {"oneOf": [{"$ref": f"#/$defs/shape_{name}"} for name in
                               sorted(s.name for s in shape_sections())]}
    return defs


def _defs(**extra) -> dict:
    return {"length_string": LENGTH_STRING, **_shape_defs(), **extra}


SCHEMA_URL = "https://json-schema.org/draft/2020-12/schema"


def recipe_schema() -> dict:
    """JSON Schema of a render recipe."""
    body = object_schema(recipe_keys())
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad recipe", **body, "$defs": _defs()}


def sweep_schema() -> dict:
    """JSON Schema of a sweep recipe."""
    keys = sweep_keys()
    body = object_schema([k for k in keys if not k.path.startswith("layout.labels.")])
    labels = object_schema([_strip(k, "layout.labels") for k in keys
                            if k.path.startswith("layout.labels.")])
    ranges = object_schema([_strip(k, "range") for k in range_keys()],
                           extra={"required": ["start", "stop"]})
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad sweep recipe", **body,
            "$defs": _defs(labels=labels, range=ranges)}


def shapes_schema() -> dict:
    """JSON Schema of one shape mapping (any registered shape)."""
    return {"$schema": SCHEMA_URL, "title": "graylitho-cad shape", "$ref": "#/$defs/shape",
            "$defs": _defs()}


def properties_of(schema: dict, path: str = "") -> set[str]:
    """Every dotted key a JSON Schema object lists (nested objects included)."""
    out = set()
    for name, sub in schema.get("properties", {}).items():
        here = f"{path}{name}"
        out.add(here)
        out |= properties_of(sub, f"{here}.")
    return out


def undocumented() -> list[str]:
    """Every key the recipe and sweep loaders accept that has no meaning or no type here."""
    missing = [f"recipe: {k.path}" for k in recipe_keys() if not k.description]
    missing += [f"sweep: {k.path}" for k in [*sweep_keys(), *range_keys()]
                if not k.description or k.type == "?"]
    for section in shape_sections():
        missing += [f"shape {section.name}: {k.path}" for k in section.keys
                    if not k.description]
    return missing
