"""The model a machine profile YAML is validated with, and the sentence that refuses one.

:class:`ProfileModel` is frozen and forbids unknown keys; every measured value is a
:class:`Sourced` entry ``{value, source}``. :func:`refusal` turns the first of a
:class:`pydantic.ValidationError`'s errors (in the order the keys are checked) into one sentence
that names the file and line of the key (:func:`graylitho_cad.errors.locate`), with "did you
mean" from :func:`graylitho_cad.design.hints.key_hint`. See :mod:`.profile` for the format.
"""

from __future__ import annotations

from typing import Annotated, Any, Generic, Literal, TypeVar

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ..design.schema_json import LENGTH_JSON
from ..errors import GrayLithoError, locate
from ..hints import key_hint

KINDS = ("dmd", "laser-writer", "mask-aligner")
#: Largest side of a frame, pixels (each exposure field is written at the full frame).
MAX_FRAME_SIDE = 1_000_000
FORMATS = ("tiff", "png", "bmp", "gds", "oas", "dxf")
#: Fewest vertices a polygon limit may allow (a rectangle has 4).
MIN_VERTICES = 4
MIRRORS = ("none", "x", "y")
#: Fewest and most bits per gray level.
BITS = (1, 16)
#: Keys that belong elsewhere in a profile, with where.
ELSEWHERE = {"pixel": "objectives: {NAME: {value: PIXEL, source: \"...\"}}"}
#: What every ``{value, source}`` entry is, for the messages that refuse one.
ENTRY_RULE = "every value is a mapping {value: ..., source: \"...\"}"

T = TypeVar("T")


def _refuse(body: str, kind: str = "machine") -> PydanticCustomError:
    """A pydantic error whose message is ``body`` (after the key's file and line)."""
    return PydanticCustomError(kind, "{body}", {"body": body})


def _is_blank(value: Any) -> bool:
    return value is None or (isinstance(value, (str, list)) and len(value) == 0)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Sourced(_Model, Generic[T]):
    """A measured value with where it comes from: ``{value: ..., source: "..."}``.

    A blank (``value`` null, ``""`` or ``[]``) is a value still to be filled in: its ``value``
    is None and its source may be empty. A value needs a source that is not empty.
    """

    value: T | None = Field(description="The value (see its key). null, \"\" or [] leaves a "
                                        "blank to fill in: the profile is then a template, "
                                        "refused for rendering until every blank is filled or "
                                        "deleted.")
    source: str = Field("", description="Where the value comes from: paper and section, "
                                        "datasheet and page, a measurement and its date. "
                                        "Required with a value; may be empty in a blank.")

    @model_validator(mode="before")
    @classmethod
    def _blank_or_sourced(cls, data: Any) -> Any:
        if not (isinstance(data, dict) and "value" in data and set(data) <= {"value", "source"}):
            return data  # the model's own checks refuse it, in their words
        if _is_blank(data["value"]):
            return {"value": None, "source": str(data.get("source") or "")}
        origin = data.get("source")
        if not isinstance(origin, str) or not origin.strip():
            raise _refuse(f"the value {data['value']!r} has no source; say where it comes "
                          f"from (paper and section, datasheet, measurement)", "no_source")
        return {"value": data["value"], "source": origin.strip()}


def _text(value: Any) -> str:
    """Text shown on a terminal: no control characters (an escape sequence in a name would
    reach the terminal raw), except line breaks and tabs in long text."""
    text = str(value or "")
    bad = next((c for c in text if not c.isprintable() and c not in "\n\t"), None)
    if bad is not None:
        raise _refuse(f"must be printable text; it holds the control character "
                      f"U+{ord(bad):04X}")
    return text


def _name(value: Any) -> Any:
    return None if value is None else str(value)


def _number(value: Any) -> float:
    """A number, or a length with a unit (µm); the bounds are the field's."""
    from ..units import parse_length

    if isinstance(value, bool):
        raise _refuse("not a number", "number")
    try:
        return parse_length(value) if isinstance(value, str) else float(value)
    except (GrayLithoError, TypeError, ValueError, OverflowError):
        raise _refuse("not a number", "number") from None


def _named(value: Any) -> Any:
    return {str(k): v for k, v in value.items()} if isinstance(value, dict) else value


def _listed(value: Any) -> Any:
    return [value] if isinstance(value, str) else value


def _rising(value: list[int]) -> list[int]:
    if value[0] >= value[1]:
        raise _refuse(f"{value} must rise ([lowest, highest])")
    return value


def _layer_pattern(value: str) -> str:
    """A DXF layer name pattern, checked on a sample level."""
    from ..io.dxf import layer_names

    try:
        layer_names({1: 1, 255: 255}, value)
    except GrayLithoError as error:
        raise _refuse(str(error)) from None
    return value


Text = Annotated[str, BeforeValidator(_text)]
Side = Annotated[int, Field(strict=True, ge=1, le=MAX_FRAME_SIDE)]
Frame = Annotated[list[Side], Field(min_length=2, max_length=2)]
Bits = Annotated[int, Field(strict=True, ge=BITS[0], le=BITS[1])]
Level = Annotated[int, Field(strict=True, ge=0)]
GrayRange = Annotated[list[Level], Field(min_length=2, max_length=2), AfterValidator(_rising)]
Vertices = Annotated[int, Field(strict=True, ge=MIN_VERTICES)]
Format = Literal[FORMATS]  # type: ignore[valid-type]
Formats = Annotated[list[Format],
                    BeforeValidator(_listed, json_schema_input_type=Format | list[Format])]
Positive = Annotated[float, BeforeValidator(_number), Field(gt=0),
                     WithJsonSchema({"type": "number", "exclusiveMinimum": 0})]
LengthValue = Annotated[float, BeforeValidator(_number), Field(gt=0), WithJsonSchema(LENGTH_JSON)]
Reduction = Annotated[float, BeforeValidator(_number), Field(gt=0), Field(ge=1),
                      WithJsonSchema({"type": "number", "minimum": 1})]
#: Checked by :class:`~graylitho_cad.exposure.calibration.response.GrayResponse` once the profile is
#: read.
Response = Annotated[Any, WithJsonSchema({
    "type": "array", "minItems": 2, "items": {
        "type": "array", "minItems": 2, "maxItems": 2,
        "prefixItems": [{"type": "number", "minimum": 0},
                        {"type": "number", "minimum": 0, "maximum": 1}]}})]
#: Checked by :func:`~graylitho_cad.exposure.psf.spread.parse_psf` (the models of
#: :mod:`~graylitho_cad.exposure.psf.spec`) once the profile is read.
PsfValue = Annotated[Any, WithJsonSchema({"x-graylitho": "psf"})]
LayerNames = Annotated[str, Field(strict=True, pattern=r"\S"), AfterValidator(_layer_pattern)]
#: Keys of a profile that are plain text, not measured values.
TEXT_KEYS = ("name", "description", "kind", "objective", "notes", "template")
#: Keys whose value maps names to ``{value, source}`` entries.
MAPPING_KEYS = ("objectives",)


class ProfileModel(_Model):
    """A machine profile as written (see the module doc); unknown keys are errors."""

    name: Text | None = Field(None, description="Name of the machine (default: the file's stem).")
    description: Text = Field("", description="One line on the machine, shown by graylitho "
                                              "machines.")
    kind: Literal[KINDS] = Field(  # type: ignore[valid-type]
        "dmd", description="dmd: a micromirror array projects whole frames; laser-writer: a "
                           "focused spot or image frames written over the stage; mask-aligner: "
                           "a chrome photomask printed by contact, proximity or projection "
                           "(binary: gray levels become halftone openings).")
    objective: Annotated[str | None, BeforeValidator(_name)] = Field(
        None, description="The objective in use, one of objectives (default: the only one, "
                          "when there is one); it sets the pixel size.")
    notes: Text = Field("", description="Free text kept with the profile.")
    template: Annotated[Any, WithJsonSchema({"type": "string"})] = Field(
        None, description="Free text on how to fill in a template (not read otherwise: a "
                          "profile is a template when a value is blank).")
    objectives: Annotated[dict[str, Sourced[LengthValue]], Field(min_length=1),
                          BeforeValidator(_named)] | None = Field(
        None, description="Each objective's name to the pixel size it gives on the resist, as "
                          "{value: PIXEL, source: \"...\"}.")
    frame: Sourced[Frame] | None = Field(
        None, description="[columns, rows] of one exposure frame (a DMD's mirror array, a "
                          "writer's field); a larger canvas needs fields: in the recipe.")
    bits: Sourced[Bits] | None = Field(
        None, description="Bits per gray level of the files the machine reads.")
    gray_range: Sourced[GrayRange] | None = Field(
        None, description="[lowest, highest] gray level the machine uses (default 0 to "
                          "2^bits - 1).")
    response: Sourced[Response] | None = Field(
        None, description="[[gray, relative exposure], ...]: the machine's gray response, "
                          "interpolated linearly between the points (default linear, "
                          "e = g / g_max).")
    formats: Sourced[Formats] | None = Field(
        None, description="Mask formats the machine accepts (a list, or one).")
    mirror: Sourced[Literal[MIRRORS]] | None = Field(  # type: ignore[valid-type]
        None, description="How the optics flip the image: none, x (left-right) or y "
                          "(top-bottom).")
    irradiance: Sourced[Positive] | None = Field(
        None, description="Irradiance at full gray; with time, the dose E = P t e(g) "
                          "(mJ/cm²).")
    time: Sourced[Positive] | None = Field(None, description="Exposure time of one mask.")
    psf: Sourced[PsfValue] | None = Field(
        None, description="Point spread of the exposure, as a recipe's psf (see Point "
                          "spread).")
    max_vertices: Sourced[Vertices] | None = Field(
        None, description="Vertices per polygon the machine's software reads in GDSII and DXF "
                          "files (default: GDSII's 8190, never more in GDSII; DXF unbounded); "
                          "longer polygons are fractured along pixel grid lines and listed in "
                          "the sidecar.")
    layer_names: Sourced[LayerNames] | None = Field(
        None, description="DXF layer name of each gray level, a pattern with {level} (the gray "
                          "value) and {layer} (its GDSII layer), e.g. \"GRAY_{level:03d}\" "
                          "(default \"{level}\").")
    reduction: Sourced[Reduction] | None = Field(
        None, description="How many times the photomask is larger than its image on the "
                          "wafer: 1 for contact and proximity aligners, 5 for a 5x projection "
                          "stepper (default 1); a halftone mask is written at that scale.")
    min_feature: Sourced[LengthValue] | None = Field(
        None, description="Smallest opening and smallest chrome line the mask shop writes, on "
                          "the mask; a halftone mask respects it (what cannot be written is "
                          "clipped and counted). The render option overrides it.")
    address: Sourced[LengthValue] | None = Field(
        None, description="The mask shop's address unit (writing grid), on the mask; the "
                          "halftone mask's grid (default a quarter of the design pixel). The "
                          "render option overrides it.")

    @field_validator("*", mode="before")
    @classmethod
    def _entry_given(cls, value: Any, info: ValidationInfo) -> Any:
        if value is None and info.field_name not in (*TEXT_KEYS, *MAPPING_KEYS):
            raise _refuse("no entry", "entry")  # a key written without a value: not an entry
        return value

    @model_validator(mode="after")
    def _agree(self) -> ProfileModel:
        bits, gray = (self.bits.value if self.bits else None), \
            (self.gray_range.value if self.gray_range else None)
        if bits is not None and gray is not None and gray[1] > 2 ** bits - 1:
            raise _refuse(f"{gray} does not fit in {bits} bits", "gray_range")
        pixels = self.pixels()
        if self.objective is not None and pixels and self.objective not in pixels:
            raise _refuse(f"is not one of the objectives ({', '.join(pixels)})", "objective")
        return self

    def pixels(self) -> dict[str, float]:
        """Each objective with a value to its pixel, µm."""
        return {k: v.value for k, v in (self.objectives or {}).items() if v.value is not None}


#: Keys whose value is ``{value, source}``.
VALUE_KEYS = tuple(k for k in ProfileModel.model_fields if k not in (*TEXT_KEYS, *MAPPING_KEYS))
#: The keys of a ``{value, source}`` entry.
ENTRY_KEYS = tuple(Sourced.model_fields)


def known_fields() -> tuple[str, ...]:
    """Every top-level key a profile may have, in the order the reference lists them."""
    return tuple(ProfileModel.model_fields)


# ----------------------------------------------------------------------------- messages
#: The order in which a profile's keys are checked: the first refused is the one reported.
CHECK_ORDER = ("kind", *VALUE_KEYS, "objectives")
#: What a value must be, by key (``{value}`` is the value as written).
MUST = {
    "frame": "must be [columns, rows] in pixels, each >= 1",
    "bits": f"{{value!r}} must be a whole number of bits, {BITS[0]}..{BITS[1]}",
    "gray_range": "must be [lowest, highest] gray level",
    "formats": f"{{listed!r}} must be a list of {', '.join(FORMATS)}",
    "mirror": f"{{value!r}} must be {', '.join(MIRRORS[:-1])} or {MIRRORS[-1]}",
    "positive": "{value!r} must be a number > 0",
    "reduction": "{parsed!r} must be >= 1 (the mask is that many times the image on the wafer)",
    "max_vertices": f"{{value!r}} must be a whole number of vertices >= {MIN_VERTICES}",
    "layer_names": "{value!r} must be a layer name pattern such as \"{{level}}\" or "
                   "\"GRAY_{{level:03d}}\"",
}


def _where(data: Any, loc: tuple, source: str) -> str:
    """``FILE, line N: KEY`` of the key at ``loc`` (the file alone when no line is known)."""
    found, line = locate(data, loc)
    return f"{found or source}, line {line}: {loc[-1]}" if line else f"{source}: {loc[-1]}"


def _rank(error: Any) -> tuple[int, int]:
    """Unknown keys first, then the keys in :data:`CHECK_ORDER`; within an entry, its unknown
    keys before its value."""
    loc = error["loc"]
    unknown = error["type"] in ("extra_forbidden", "invalid_key")
    if not loc or (len(loc) == 1 and unknown):
        return (-1 if loc else len(CHECK_ORDER), 0)
    head = CHECK_ORDER.index(loc[0]) if loc[0] in CHECK_ORDER else len(CHECK_ORDER)
    return head, 0 if unknown else 1


def refusal(problem: ValidationError, data: dict, source: str) -> str:
    """The one sentence that refuses a profile: the first of ``problem``'s errors (in the
    order the keys are checked), at the file and line of its key."""
    errors = sorted(problem.errors(), key=_rank)
    first = errors[0]
    loc, kind = first["loc"], first["type"]
    key: Any
    if not loc:  # the keys disagree with each other
        key = kind
        body = f"{data.get(key)!r} {first['msg']}" if key == "objective" else first["msg"]
        return f"{_where(data, (key,), source)}: {body}"
    if len(loc) == 1 and kind in ("extra_forbidden", "invalid_key"):
        key = loc[0] if kind == "extra_forbidden" else first["input"]
        known = known_fields()
        hint = f"; did you mean {ELSEWHERE[key]}?" if key in ELSEWHERE else key_hint(key, known)
        return f"{_where(data, (key,), source)}: unknown field {key!r}{hint} (known: " \
               f"{', '.join(known)})"
    if loc[0] == "kind":
        return f"{_where(data, loc, source)}: {data['kind']!r} must be one of {', '.join(KINDS)}"
    if loc[0] == "objectives":
        if len(loc) == 1:
            return f"{_where(data, loc[:1], source)}: must map each objective's name to " \
                   f"{{value: PIXEL, source: \"...\"}}"
        return _entry_refusal([e for e in errors if e["loc"][:2] == loc[:2]], data, loc[:2],
                              source)
    return _entry_refusal([e for e in errors if e["loc"][:1] == loc[:1]], data, loc[:1], source)


def _entry_refusal(errors: list, data: dict, at: tuple, source: str) -> str:
    """Why the ``{value, source}`` entry at ``at`` is refused: its errors, first first."""
    where = _where(data, at, source)
    first = errors[0]
    inner = first["loc"][len(at):]
    if first["type"] in ("no_source", "machine"):
        return f"{where}: {first['msg']}"
    if first["type"] == "extra_forbidden" and inner[0] not in ENTRY_KEYS:
        hint = key_hint(inner[0], ENTRY_KEYS)
        if hint:
            return f"{where}: unknown key {inner[0]!r}{hint} ({ENTRY_RULE})"
    if inner[:1] != ("value",) or first["type"] == "missing":
        return f"{where}: must be a mapping {{value: ..., source: \"...\"}} (every value " \
               f"names its source; leave out what nobody measured)"
    value = locate_value(data, at)
    return f"{where}: {_value_refusal(at[0] if len(at) == 1 else 'objectives', value, errors)}"


def locate_value(data: dict, at: tuple) -> Any:
    """The value as written of the entry at ``at``."""
    holder: Any = data
    for part in at:
        holder = holder[part]
    return holder["value"]


def _value_refusal(key: str, value: Any, errors: list) -> str:
    """What the value of ``key`` must be, for the pydantic ``errors`` of its value."""
    kinds = {e["type"] for e in errors}
    if kinds == {"machine"}:
        return errors[0]["msg"]
    if key == "frame" and kinds == {"less_than_equal"}:
        return f"{value} has a side of more than {MAX_FRAME_SIDE:,} pixels (is it in pixels, " \
               f"not nm?)"
    if key == "reduction" and kinds == {"greater_than_equal"} and _number(value) > 0:
        return MUST["reduction"].format(parsed=_number(value))
    if key in ("irradiance", "time", "min_feature", "address", "objectives", "reduction"):
        key = "positive"
    if key not in MUST:
        return f"{value!r}: {errors[0]['msg']}"
    return MUST[key].format(value=value, listed=_listed(value))
