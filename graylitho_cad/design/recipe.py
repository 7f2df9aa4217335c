"""YAML recipes: load, validate and report errors with the file, line and field.

    canvas: {size: [960, 540], pixel: 0.5}
    max_depth: 15
    polarity: resist
    calibration: linear
    shapes:
      - {type: cone, at: [150, 270], radius: 10, height: 15}
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, TypedDict, TypeVar, Unpack, cast

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from ..errors import RecipeError, at_line
from ..hints import key_hint
from ..library import Shape
from ..library.imports import LoadedFiles
from ..library.mesh import DEFAULT_TOLERANCE
from ..library.node import pydantic_message
from ..library.registry import Length, Length0
from .budget import check_canvas_budget, check_structure, check_tolerance
from .canvas import Canvas
from .yaml_lines import LineDict
from .yaml_lines import LineLoader as _Loader


class _CanvasModel(BaseModel):
    model_config = ConfigDict(extra="forbid")
    size: tuple[Length, Length]
    pixel: Length


class _FieldsModel(BaseModel):
    """How the machine's exposure fields overlap (µm) and are blended."""

    model_config = ConfigDict(extra="forbid")
    overlap: Length0 = 0.0
    blend: Literal["linear"] = "linear"


#: Which side the design's heights are (SPEC "Polarity"), the resist's tone, the mask's mirror
#: and its dithering: the values the top-level keys take.
Polarity = Literal["resist", "mold"]
Tone = Literal["positive", "negative"]
Mirror = Literal["none", "x", "y"]
Dither = Literal["none", "floyd-steinberg"]


class RenderOptions(BaseModel):
    """The top-level keys every recipe takes (renders and sweeps alike), validated and frozen:
    the settings of a :class:`Recipe` or sweep, read through it (``recipe.max_depth``).

    Its validator, and those of the recipe's and the sweep's models made from it, is built on
    first use: a render does not build the sweep's."""

    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)
    version: Literal[1] = 1
    description: str = ""
    canvas: _CanvasModel
    max_depth: Length
    polarity: Polarity = "resist"
    tone: Tone = "positive"
    mirror: Mirror = "none"
    antialias: int = Field(default=1, ge=1, le=16, strict=True)  # true is not 1
    calibration: str = "linear"
    levels: int | None = Field(default=None, ge=2, strict=True)
    clip: bool = False
    dither: Dither = "none"
    bits: Literal[8, 16] = 8
    tolerance: Length = DEFAULT_TOLERANCE
    #: The point spread as given (``"gaussian 1.5 um"`` or a mapping), parsed by the exposure
    #: stage.
    psf: Annotated[str | dict | None, AfterValidator(lambda value: _plain(value))] = None
    correction: bool = False
    machine: Annotated[str, Field(min_length=1)] | None = None
    fields: _FieldsModel | None = None

    @property
    def g_max(self) -> int:
        return 2 ** self.bits - 1


class _RecipeModel(RenderOptions):
    shapes: list[Any] = Field(min_length=1)


#: A model of the top-level keys: a recipe's or a sweep's.
Options = TypeVar("Options", bound=RenderOptions)


TOP_LEVEL_KEYS = tuple(_RecipeModel.model_fields)

#: A resist's tone, often written where the polarity goes.
TONES = ("positive", "negative")
POLARITY_IS_NOT_TONE = "for a positive/negative resist use tone: positive|negative"


def shape_keys() -> tuple[str, ...]:
    """Every key some registered shape takes (for "did you mean" across sections)."""
    from ..library import REGISTRY
    from ..library.node import PLACEMENT_KEYS

    return tuple(sorted({*PLACEMENT_KEYS, *(k for spec in REGISTRY.values()
                                            for k in spec.params.model_fields)}))


class FieldsInput(TypedDict, total=False):
    """A recipe's ``fields:``, as given in Python."""

    overlap: float | str
    blend: Literal["linear"]


class RecipeOptions(TypedDict, total=False):
    """The keyword options of :meth:`Recipe.create`: the top-level keys of a recipe besides
    canvas, max_depth and shapes, as given (lengths in µm or with a unit)."""

    version: Literal[1]
    description: str
    polarity: Polarity
    tone: Tone
    mirror: Mirror
    antialias: int
    calibration: str
    levels: int | None
    clip: bool
    dither: Dither
    bits: Literal[8, 16]
    tolerance: float | str
    psf: str | Mapping[str, object] | None
    correction: bool
    machine: str | None
    fields: FieldsInput | None


@dataclass(kw_only=True)
class Settings:
    """A validated recipe or sweep: its settings, the frozen model of its top-level keys
    (``options``, read through: ``recipe.max_depth`` is ``recipe.options.max_depth``), and what
    its file adds; lengths in µm."""

    options: RenderOptions
    canvas: Canvas
    source: Path | None = None
    raw: dict = field(default_factory=dict, repr=False)
    #: The line of each top-level key in the recipe file (empty for recipes made in Python).
    lines: dict = field(default_factory=dict, repr=False, compare=False)
    psf_where: str = "psf"  # the recipe file and line of psf:, for messages
    machine_where: str = "machine"  # the recipe file and line of machine:, for messages

    # The render options, read through from ``options`` (one property each, so that type
    # checkers and editors know them; tests/design/test_recipe_api.py holds them to the model).

    @property
    def version(self) -> Literal[1]:
        """The recipe format's version."""
        return self.options.version

    @property
    def description(self) -> str:
        """Free text, copied into the sidecar."""
        return self.options.description

    @property
    def max_depth(self) -> float:
        """D, the designed thickness of the relief, µm; depths lie in [0, D]."""
        return self.options.max_depth

    @property
    def polarity(self) -> Polarity:
        """Which side the design's heights are: ``resist`` or ``mold``."""
        return self.options.polarity

    @property
    def tone(self) -> Tone:
        """The resist's tone: ``positive`` or ``negative``."""
        return self.options.tone

    @property
    def mirror(self) -> Mirror:
        """The flip of the written mask: ``none``, ``x`` (left-right) or ``y`` (top-bottom)."""
        return self.options.mirror

    @property
    def antialias(self) -> int:
        """N: the depth is averaged over N x N sub-samples per pixel (1 to 16)."""
        return self.options.antialias

    @property
    def calibration(self) -> str:
        """The calibration's name or file."""
        return self.options.calibration

    @property
    def levels(self) -> int | None:
        """N evenly spaced gray levels used alone (a machine with fewer), or None for all."""
        return self.options.levels

    @property
    def clip(self) -> bool:
        """Whether depths beyond the calibration's reach are clipped instead of refused."""
        return self.options.clip

    @property
    def dither(self) -> Dither:
        """How the levels' rounding error is diffused: ``none`` or ``floyd-steinberg``."""
        return self.options.dither

    @property
    def bits(self) -> Literal[8, 16]:
        """Bits per mask pixel."""
        return self.options.bits

    @property
    def g_max(self) -> int:
        """The largest gray level, 2 ** bits - 1."""
        return self.options.g_max

    @property
    def tolerance(self) -> float:
        """Largest distance between a curved surface and its triangles, µm."""
        return self.options.tolerance

    @property
    def psf(self) -> str | dict[str, object] | None:
        """The point spread as given (``"gaussian 1.5 um"`` or a mapping), or None."""
        return self.options.psf

    @property
    def correction(self) -> bool:
        """Whether the levels are proximity-corrected."""
        return self.options.correction

    @property
    def machine(self) -> str | None:
        """The machine profile's name or file, or None."""
        return self.options.machine

    @property
    def fields(self) -> _FieldsModel | None:
        """How a design larger than the machine's frame is split into exposure fields, or None."""
        return self.options.fields

    @staticmethod
    def from_model(model: RenderOptions, canvas: Canvas, data: dict,
                   source: str | None) -> dict:
        """What a validated model and its file give a recipe or sweep, as keyword arguments."""
        return {"options": model, "canvas": canvas, "source": Path(source) if source else None,
                "raw": _plain(data), "lines": dict(getattr(data, "key_lines", {})),
                "psf_where": at_line("psf", data, "psf"),
                "machine_where": at_line("machine", data, "machine") if source else "machine"}

    def resolved_settings(self) -> dict:
        """The settings with every default filled in, lengths in µm (for sidecars)."""
        options = self.options
        optional = {"psf": options.psf, "correction": options.correction,
                    "machine": options.machine,
                    "fields": options.fields.model_dump() if options.fields else None}
        plain = set(RenderOptions.model_fields) - {"canvas", *optional}
        return {**options.model_dump(include=plain),
                "canvas": {"size": [self.canvas.width, self.canvas.height],
                           "pixel": self.canvas.pixel},
                **{key: value for key, value in optional.items()
                   if value is not None and value is not False}}


@dataclass(kw_only=True)
class Recipe(Settings):
    """A validated recipe; every length in µm. Build one from YAML with :func:`load_recipe` or
    in Python with :meth:`Recipe.create`."""

    shapes: list[Shape]

    @classmethod
    def create(cls, *, size: tuple[float | str, float | str], pixel: float | str,
               max_depth: float | str, shapes: Sequence[Shape | Mapping[str, object]],
               **options: Unpack[RecipeOptions]) -> Recipe:
        """A recipe from Python values, validated exactly like YAML.

        Parameters
        ----------
        size : (length, length), µm
            The canvas width and height; whole numbers of pixels.
        pixel : length > 0, µm
            The side of one mask pixel.
        max_depth : length > 0, µm
            D, the designed thickness of the relief; depths lie in [0, D].
        shapes : sequence of Shape or mapping
            :class:`Shape` objects (:mod:`graylitho_cad.shapes`, :meth:`Shape.of`, custom
            build123d parts made with :meth:`Shape.from_part`) and recipe mappings, mixed.
        **options
            Any other top-level key of a recipe, by name (:class:`RecipeOptions`: polarity,
            tone, mirror, antialias, calibration, levels, clip, dither, bits, tolerance, psf,
            correction, machine, fields, description, version), validated as in YAML; what is
            not given keeps its default and is not recorded as given in the sidecar.
        """
        data = {"canvas": {"size": list(size), "pixel": pixel}, "max_depth": max_depth,
                "shapes": list(shapes), **options}
        return recipe_from_dict(data, source=None)

    def resolved(self) -> dict:
        """The recipe with every default filled in and every length in µm."""
        return {**self.resolved_settings(), "shapes": [s.to_dict() for s in self.shapes]}


def read_text(path: str | Path, *, what: str = "recipe") -> str:
    """The UTF-8 text of an input file; a missing or unreadable file is one clear error."""
    from ..files import read_input_text

    return read_input_text(path, what=what)


def parse_yaml_mapping(text: str, *, source: str, what: str) -> dict:
    """YAML text as a :class:`LineDict` (lines recorded for messages); it must be a mapping."""
    try:
        loader = _Loader(text)
    except yaml.reader.ReaderError as error:
        line = text[:error.position].count("\n") + 1 if isinstance(text, str) else 1
        raise RecipeError(f"{source}, line {line}: malformed YAML: the character "
                          f"U+{error.character:04X} is not allowed") from None
    loader.source = source
    try:
        data = loader.get_single_data()
    except RecursionError:
        raise RecipeError(f"{source}: the YAML is nested too deeply") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise RecipeError(f"{source}{where}: malformed YAML: {problem}") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise RecipeError(f"{source}: {what}")
    check_structure(data, source)
    return data


def load_recipe(path: str | Path, *, files: LoadedFiles | None = None) -> Recipe:
    """Read and validate a YAML recipe (``files``: see :func:`recipe_from_dict`)."""
    return parse_recipe(read_text(path), source=str(path), files=files)


def parse_recipe(text: str, *, source: str = "recipe",
                 files: LoadedFiles | None = None) -> Recipe:
    """Validate recipe YAML given as text (``files``: see :func:`recipe_from_dict`)."""
    data = parse_yaml_mapping(text, source=source,
                              what="a recipe is a mapping with canvas, max_depth and shapes")
    return recipe_from_dict(data, source=source, files=files)


def validate_settings(model_class: type[Options], data: dict, label: str,
                      error: type[RecipeError] = RecipeError) -> tuple[Options, Canvas]:
    """Validate ``data`` with ``model_class``; the first problem is raised as ``error`` naming
    the file, line and field. Returns the model and its canvas."""
    if data.get("polarity") in TONES:
        hint = POLARITY_IS_NOT_TONE if isinstance(data, LineDict) else \
            "for a positive/negative resist pass tone='positive' or tone='negative'"
        raise error(f"{at_line(label, data, 'polarity')}: polarity={data['polarity']!r} must "
                    f"be one of 'resist' or 'mold'; {hint}")
    try:
        model = model_class.model_validate(data)
    except ValidationError as problem:
        first = problem.errors()[0]
        raise error(f"{at_line(label, data, tuple(first['loc']))}: "
                    f"{pydantic_message(cast(dict, first))}") from None
    try:
        canvas = Canvas(model.canvas.size[0], model.canvas.size[1], model.canvas.pixel)
    except ValueError as problem:
        raise error(f"{at_line(label, data, 'canvas')}: {problem}") from None
    check_canvas_budget(*canvas.shape, model.antialias, at_line(label, data, "canvas"))
    check_tolerance(model.tolerance, at_line(label, data, "tolerance"))
    return model, canvas


def recipe_from_dict(data: dict, *, source: str | None,
                     files: LoadedFiles | None = None) -> Recipe:
    """Validate a recipe mapping (as loaded from YAML). The files its shapes name are read and
    parsed into ``files`` (kept by whoever renders many recipes, e.g. ``graylitho watch``), or
    into a store of this recipe's own when None."""
    label = "" if isinstance(data, LineDict) else (source or "recipe")
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            hint = key_hint(key, TOP_LEVEL_KEYS, {"canvas": tuple(_CanvasModel.model_fields),
                                                  "shapes[i]": shape_keys()})
            raise RecipeError(f"{at_line(label, data, key)}: unknown key {key!r}{hint} "
                              f"(known: {', '.join(TOP_LEVEL_KEYS)})")
    model, canvas = validate_settings(_RecipeModel, data, label)
    if files is None:
        files = LoadedFiles()
    shapes = [_named(Shape.from_dict(entry, where=f"shapes[{i}]", files=files), i)
              for i, entry in enumerate(model.shapes)]
    return Recipe(shapes=shapes, **Settings.from_model(model, canvas, data, source))


def _named(shape: Shape, index: int) -> Shape:
    """A shape made in Python (labelled by its type alone) gets its place in the list."""
    if shape.where.startswith(f"shapes[{index}]") or ", line " in shape.where:
        return shape
    return dataclasses.replace(shape, where=f"shapes[{index}] ({shape.where})")


def _plain(value: Any) -> Any:
    """The loaded YAML as plain JSON-ready data (for the sidecar)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Shape):
        return value.to_dict()
    return value
