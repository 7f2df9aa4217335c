"""The sections of a sweep recipe as frozen pydantic models: ``sweep`` (:class:`SweepSection`),
a range of values (:class:`RangeModel`), ``layout`` (:class:`LayoutModel`) and
``layout.labels`` (:class:`LabelsModel`).

The models are what the loader validates with and what :mod:`graylitho_cad.design.recipe_reference`
reads types, defaults and bounds from. Lengths are µm; sizes, gaps, origins, strokes and
clearances are snapped to whole pixels of the ``pixel`` in the validation context (a value that
is not a whole number of pixels is an error). :func:`raise_first` turns the first problem of a
validation into one :class:`~graylitho_cad.errors.SweepError` naming the file, line and section.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal, NoReturn

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ..errors import SweepError, at_line
from ..hints import key_hint
from ..library.registry import Coordinate, Length, _length
from .recipe import (
    POLARITY_IS_NOT_TONE,
    TONES,
    Polarity,
    RenderOptions,
    _CanvasModel,
    shape_keys,
)

#: Space between cells by default, µm.
DEFAULT_GAP = 10.0
#: Most values one range may produce.
MAX_RANGE_VALUES = 10_000
POLARITIES = ("resist", "mold")


class _OptionsModel(RenderOptions):
    """The top level of a sweep recipe: the settings every recipe takes; ``base``, ``sweep``
    and ``layout`` are validated by the loader (the shape registry and the models below)."""

    base: Any
    sweep: Any
    layout: Any = None


#: Keys of a render recipe that a sweep does not take: its cells are rendered as designed,
#: one chip in one piece.
RECIPE_ONLY = ("psf", "correction", "fields")
TOP_LEVEL_KEYS = tuple(k for k in _OptionsModel.model_fields if k not in RECIPE_ONLY)


# ------------------------------------------------------------------------------------ problems


def problem(message: str, *at: Any) -> PydanticCustomError:
    """A problem with the value being validated (``at`` empty), or with the key ``at`` below
    it (a trailing ``None``: the mapping itself)."""
    return PydanticCustomError("sweep", "{message}", {"message": message, "at": at})


def _show(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(value)


_OPS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
        "less_than_equal": "<="}


def describe(error: Any, model: Any = None, name: str = "") -> tuple[tuple, str]:
    """The location (below the validated value; a trailing ``None`` is a mapping itself) and
    the sentence of one pydantic error. ``model`` may override sentences (its ``messages``);
    ``name`` is the key when the location holds none (the items of a pair)."""
    loc = tuple(error["loc"])
    kind, given, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    if kind == "sweep":
        return loc + tuple(ctx["at"]), ctx["message"]
    key = next((str(p) for p in reversed(loc) if isinstance(p, str)), name)
    own = getattr(model, "messages", {}).get((key, kind))
    if own:
        return loc, own.format(input=given, **ctx)
    if kind == "whole_pixels":
        return loc, (f"{key}={ctx['value']:g} µm is not a whole number of {ctx['pixel']:g} µm "
                     f"pixels ({ctx['count']:.6g})")
    if kind in _OPS:
        return loc, f"{key}={_show(given)} must be {_OPS[kind]} {next(iter(ctx.values()))}"
    if kind.startswith("int_"):
        return loc, f"{key}={_show(given)} must be a whole number"
    if kind == "value_error":
        return loc, f"{key}: {ctx.get('error', error['msg'])}"
    if kind == "literal_error":
        return loc, f"{key}={_show(given)} must be one of {ctx.get('expected')}"
    if kind == "missing":
        return loc, f"{key} is required"
    return loc, f"{key}={_show(given)}: {error['msg']}"


def _nested(model: type[BaseModel], value: Any, info: ValidationInfo, *at: Any) -> Any:
    """``value`` validated by ``model``; its first problem re-raised at ``at`` below here."""
    try:
        return model.model_validate(value, context=info.context)
    except ValidationError as error:
        where, message = describe(error.errors()[0], model)
        raise problem(message, *at, *where) from None


def raise_first(error: ValidationError, data: Any, section: str, model: Any) -> NoReturn:
    """Raise the first problem of validating ``data`` (the mapping of ``section``, as loaded)
    as a :class:`SweepError` naming the file, line and (sub)section."""
    at, message = describe(error.errors()[0], model)
    holder, label = data, section  # the label names the mapping that holds the last key
    for part in at[:-1]:
        if not (isinstance(holder, dict) and part in holder):
            break
        label, holder = f"{label}.{part}", holder[part]
    raise SweepError(f"{at_line(label, data, at)}: {message}") from None


# ------------------------------------------------------------------------------ value types


def _whole_pixels(value: float, info: ValidationInfo) -> float:
    """``value`` as a whole number of the context's pixels (unchecked without one)."""
    pixel = (info.context or {}).get("pixel")
    if pixel is None:
        return value
    count = value / pixel
    if abs(count - round(count)) > 1e-9 * max(1.0, abs(count)):
        raise PydanticCustomError("whole_pixels", "not a whole number of pixels",
                                  {"value": value, "pixel": pixel, "count": count})
    return round(count) * pixel


def _pair(value: Any) -> Any:
    """One length for both, or the pair as given."""
    return value if isinstance(value, (list, tuple)) else (value, value)


WHOLE = AfterValidator(_whole_pixels)
#: A length > 0 / >= 0 in whole pixels, µm.
Size = Annotated[float, BeforeValidator(_length), Field(gt=0), WHOLE]
Size0 = Annotated[float, BeforeValidator(_length), Field(ge=0), WHOLE]
Pair = Annotated[tuple[Size, Size], BeforeValidator(_pair)]
Pair0 = Annotated[tuple[Size0, Size0], BeforeValidator(_pair)]



def _adapter(kind: Any) -> TypeAdapter[Any]:
    return TypeAdapter(kind)


_PAIRS = {"cell": _adapter(Pair), "origin": _adapter(Pair0)}


def _pair_or_word(value: Any, info: ValidationInfo, words: tuple[str, ...]) -> Any:
    name = str(info.field_name)
    if isinstance(value, str) and value in words:
        return None
    if isinstance(value, (list, tuple)) and len(value) != 2:
        raise problem(f"{name}={value!r} must be a pair [x, y]")
    try:
        return _PAIRS[name].validate_python(value, context=info.context)
    except ValidationError as error:
        raise problem(describe(error.errors()[0], name=name)[1]) from None


def _cell(value: Any, info: ValidationInfo) -> Any:
    return _pair_or_word(value, info, ("auto",))


def _origin(value: Any, info: ValidationInfo) -> Any:
    return _pair_or_word(value, info, ("centre", "center"))


def _columns(value: Any) -> Any:
    if isinstance(value, str) and value == "auto":
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise problem(f"columns={value!r} must be a whole number >= 1 or auto")
    return value


def given(kind: Any) -> BeforeValidator:
    """For an optional key of type ``kind`` (None when absent): an explicit null is refused
    as ``kind`` refuses it; the key documents ``kind``."""
    adapter = _adapter(kind)

    def _given(value: Any, info: ValidationInfo) -> Any:
        if value is None:
            try:
                adapter.validate_python(None, context=info.context)
            except ValidationError as error:
                raise problem(describe(error.errors()[0], name=str(info.field_name))[1]) \
                    from None
        return value

    return BeforeValidator(_given, json_schema_input_type=kind)


def _values(spec: Any, key: Any, *at: Any, what: str = "a list of values") -> tuple:
    """A non-empty list of values as given (``at``: the key below the validated value)."""
    if isinstance(spec, (list, tuple)):
        if not spec:
            raise problem(f"{key}: empty list of values (give at least one)", *at)
        return tuple(spec)
    raise problem(f"{key}={spec!r} must be {what}", *at)


# ------------------------------------------------------------------------------------ models


class _Section(BaseModel):
    """A closed section: an unknown key names the section and suggests the same key in another
    section, or a close spelling."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: Dotted path of the section (for "did you mean" across sections); None: no hints from
    #: other sections.
    section: ClassVar[str | None] = None
    #: Sentences that replace the standard ones, by (field, pydantic error type).
    messages: ClassVar[dict[tuple[str, str], str]] = {}

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            known = tuple(cls.model_fields)
            for key in data:
                if key not in known:
                    elsewhere = {} if cls.section is None else \
                        {path: keys for path, keys in sections().items() if path != cls.section}
                    raise problem(f"unknown key {key!r}{key_hint(key, known, elsewhere)} "
                                  f"(known: {', '.join(known)})", key)
            cls._check_given(data)
        return data

    @classmethod
    def _check_given(cls, data: dict) -> None:
        """Checks of the keys given, before their values (none by default)."""


Count = Annotated[int, Field(strict=True, ge=1, le=MAX_RANGE_VALUES)]


class RangeModel(_Section):
    """Evenly spaced values: ``{start, stop, num}`` or ``{start, stop, step}``, stop included
    (when the steps reach it)."""

    start: Coordinate
    stop: Coordinate
    num: Annotated[Count | None, given(Count)] = None
    step: Annotated[Coordinate | None, given(Coordinate)] = None
    messages = {("num", "greater_than_equal"): "empty range: num={input} gives no values "
                                               "(num must be >= 1)",
                ("num", "less_than_equal"): "num={input} is more than {le} values"}

    @classmethod
    def _check_given(cls, data: dict) -> None:
        if "start" not in data or "stop" not in data:
            raise problem("a range needs start and stop (and num or step)", None)
        if ("num" in data) == ("step" in data):
            raise problem("a range needs exactly one of num or step", None)

    @model_validator(mode="after")
    def _count(self) -> RangeModel:
        if self.step is None:
            return self
        if self.step == 0:
            raise problem("step=0 must not be 0", "step")
        count = self.count
        if count < 1:
            raise problem(f"empty range: start={self.start:g} to stop={self.stop:g} in steps of "
                          f"{self.step:g} gives no values", "step")
        if count > MAX_RANGE_VALUES:
            raise problem(f"the range gives {count} values, more than {MAX_RANGE_VALUES}",
                          "step")
        return self

    @property
    def count(self) -> int:
        if self.step is None:
            return self.num or 0
        return math.floor((self.stop - self.start) / self.step + 1e-9) + 1

    def values(self) -> tuple[float, ...]:
        """The values, in order, µm."""
        start, stop, count = self.start, self.stop, self.count
        if self.step is not None:
            return tuple(clean(start + self.step * i) for i in range(count))
        if count == 1:
            return (start,)
        return tuple(clean(start + (stop - start) * i / (count - 1)) for i in range(count))


def clean(value: float) -> float:
    """Drop the last bits of float noise (2.5 + 0.1·3 is 2.8, not 2.8000000000000003)."""
    return float(f"{value:.12g}")


def _check_path(tree: dict, name: str, key: Any, base_label: str) -> None:
    """Refuse a parameter path that the base shape does not have, with "did you mean"."""
    parts = name.split(".")
    if parts[0] == "at":
        raise problem("'at' is set by the layout and cannot be swept", key)
    if parts[0] == "type":
        raise problem("to sweep the shape type, give base a list of shapes", key)
    node: Any = tree
    for depth, part in enumerate(parts):
        here = ".".join(parts[:depth + 1])
        above = ".".join(parts[:depth])
        if isinstance(node, dict):
            known = [".".join([*parts[:depth], k]) for k in node if k != "type"]
            if part not in node or part == "type":
                raise problem(f"unknown parameter {here!r} of {base_label} ({tree['type']})"
                              f"{key_hint(here, known)} (known: {', '.join(known)})", key)
            node = node[part]
        elif isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise problem(f"parameter {here!r} of {base_label} ({tree['type']}): {above} is "
                              f"a list of {len(node)}; use an index 0..{len(node) - 1}", key)
            node = node[int(part)]
        else:
            raise problem(f"parameter {here!r} of {base_label} ({tree['type']}): {above} is a "
                          f"single value with no parts", key)


def _params(value: Any, info: ValidationInfo) -> dict[str, Any]:
    """Each parameter path (checked against every base shape of the context) to its values."""
    if not isinstance(value, dict):
        raise problem(f"params must be a mapping (parameter path: values), not "
                      f"{type(value).__name__} {value!r}")
    if not value:
        raise problem("params is empty")
    context = info.context or {}
    for path in value:
        for tree, label in zip(context.get("base", ()), context.get("base_labels", ())):
            _check_path(tree, str(path), path, label)
    out = {}
    for path, spec in value.items():
        if isinstance(spec, dict):
            out[str(path)] = _nested(RangeModel, spec, info, path).values()
        else:
            out[str(path)] = _values(spec, path, path, what="a list of values or a range {start, "
                                                      "stop, num} or {start, stop, step}")
    return out


def _polarities(value: Any) -> tuple:
    values = _values(value, "polarity")
    for one in values:
        if one not in POLARITIES:
            tone = f"; {POLARITY_IS_NOT_TONE}" if one in TONES else ""
            raise problem(f"polarity={one!r} must be one of 'resist' or 'mold'{tone}")
    return values


def _calibrations(value: Any) -> tuple:
    values = _values(value, "calibration")
    for one in values:
        if not isinstance(one, str):
            raise problem(f"calibration={one!r} must be a name or a path")
    return values


NonEmpty = Field(min_length=1)


class SweepSection(_Section):
    """``sweep:``: what varies and how the axes combine."""

    section = "sweep"
    combine: Literal["product", "zip"] = "product"
    params: Annotated[dict[str, tuple] | None, BeforeValidator(
        _params, json_schema_input_type=Annotated[
            dict[str, Annotated[list[Any], NonEmpty] | RangeModel], NonEmpty])
    ] = None
    polarity: Annotated[tuple[Polarity, ...] | None, BeforeValidator(
        _polarities, json_schema_input_type=Annotated[list[Polarity], NonEmpty])
    ] = None
    calibration: Annotated[tuple[str, ...] | None, BeforeValidator(
        _calibrations, json_schema_input_type=Annotated[list[str], NonEmpty])
    ] = None


class LabelsModel(_Section):
    """``layout.labels``: dot width, groove depth, clearance to cells, orientation mark (µm);
    ``enabled`` is False for ``labels: false``."""

    section = "layout.labels"
    stroke: Annotated[Size | None, given(Size)] = None
    depth: Annotated[Length | None, given(Length)] = None
    clearance: Annotated[Size | None, given(Size)] = None
    mark: Annotated[bool, Field(strict=True)] = True
    messages = {("mark", "bool_type"): "mark={input!r} must be true or false"}
    _enabled: bool = PrivateAttr(default=True)

    @property
    def enabled(self) -> bool:
        return self._enabled

    def as_dict(self) -> dict[str, Any]:
        """The options with ``enabled`` first (for sidecars)."""
        return {"enabled": self.enabled, **self.model_dump()}


def _labels(value: Any, info: ValidationInfo) -> LabelsModel:
    if isinstance(value, bool):
        labels = LabelsModel()
        labels._enabled = value
        return labels
    if not isinstance(value, dict):
        raise problem(f"labels must be a mapping (true, false or {{stroke, depth, clearance, "
                      f"mark}}), not {type(value).__name__} {value!r}")
    return _nested(LabelsModel, value, info)


class LayoutModel(_Section):
    """``layout:``: ``cell`` None is ``auto``, ``columns`` None is ``auto``, ``origin`` None is
    centred; lengths in µm, whole pixels."""

    section = "layout"
    cell: Annotated[tuple[float, float] | None, BeforeValidator(
        _cell, json_schema_input_type=Pair | Literal["auto"])]
    gap: Size0 = DEFAULT_GAP
    columns: Annotated[int | None, BeforeValidator(
        _columns, json_schema_input_type=Annotated[int, Field(ge=1)] | Literal["auto"])
    ] = Field(default="auto", validate_default=True)
    origin: Annotated[tuple[float, float] | None, BeforeValidator(
        _origin, json_schema_input_type=Pair0 | Literal["centre", "center"])
    ] = Field(default="centre", validate_default=True)
    labels: Annotated[LabelsModel, BeforeValidator(
        _labels, json_schema_input_type=bool | LabelsModel)
    ] = Field(default=True, validate_default=True)
    messages = {("cell", "missing"): "cell is required: a size s, [w, h] or auto"}

    def as_dict(self) -> dict[str, Any]:
        """Every option with its default filled in, µm (for sidecars)."""
        return {"cell": list(self.cell) if self.cell else "auto", "gap": self.gap,
                "columns": self.columns or "auto",
                "origin": list(self.origin) if self.origin else "centre",
                "labels": self.labels.as_dict()}


def sections() -> dict[str, tuple]:
    """The keys of each section of a sweep recipe, by dotted path ("" is the top level)."""
    return {"": TOP_LEVEL_KEYS, "canvas": tuple(_CanvasModel.model_fields),
            "sweep": tuple(SweepSection.model_fields), "layout": tuple(LayoutModel.model_fields),
            "layout.labels": tuple(LabelsModel.model_fields), "base": shape_keys()}
