"""Wafer step-and-repeat: a die recipe placed on every site of the usable wafer.

A wafer file is a YAML mapping with one key ``wafer`` (and an optional ``version``)::

    wafer:
      diameter: 100 mm          # of the wafer
      die: fig5-lens-array.yaml # the die's recipe (relative to this file)
      pitch: [1000, 600]        # step between die centres, µm (default: the die's canvas)
      exclusion: 3 mm           # edge exclusion: no part of a die closer to the edge
      offset: [0, 0]            # centre of the die at site (0, 0), from the wafer's centre

Sites are the die centres ``offset + (i · pitch_x, j · pitch_y)`` whose die canvas lies wholly
inside the usable circle of radius ``diameter / 2 − exclusion`` around the wafer's centre, which
is the origin of the wafer's coordinates (µm, x right, y up). Site (row, col) counts rows from
the top (largest y) and columns from the left, as the images do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError
from pydantic_core import PydanticCustomError

from ..errors import GrayLithoError, RecipeError
from ..hints import key_hint
from ..library.registry import Coordinate, Length, Length0

#: Sites a wafer may have at most.
MAX_SITES = 10_000_000


@dataclass(frozen=True)
class Wafer:
    """A validated wafer: lengths in µm; ``die`` the die recipe's path."""

    diameter: float
    die: Path
    pitch: tuple[float, float] | None
    exclusion: float
    offset: tuple[float, float]
    source: Path | None = None

    @property
    def usable_radius(self) -> float:
        return self.diameter / 2 - self.exclusion

    def sites(self, die_size: tuple[float, float]) -> np.ndarray:
        """(n, 4) array of row, col, x, y (die centres, µm) of every site, in reading order
        (rows from the top, then columns from the left)."""
        width, height = die_size
        px, py = self.pitch or (width, height)
        radius = self.usable_radius
        ox, oy = self.offset
        ni = math.ceil((radius + abs(ox)) / px) + 1
        nj = math.ceil((radius + abs(oy)) / py) + 1
        if (2 * ni + 1) * (2 * nj + 1) > MAX_SITES:
            raise RecipeError(f"{self.where}pitch {px:g} x {py:g} µm on a {self.diameter:g} µm "
                              f"wafer gives more than {MAX_SITES:,} sites; use a larger pitch")
        i = np.arange(-ni, ni + 1)
        j = np.arange(-nj, nj + 1)
        x = ox + i * px
        y = oy + j * py
        xx, yy = np.meshgrid(x, y)
        # The farthest corner of each die from the centre must be within the usable radius.
        far = np.hypot(np.abs(xx) + width / 2, np.abs(yy) + height / 2)
        inside = far <= radius * (1 + 1e-12)
        rows_used = np.flatnonzero(inside.any(axis=1))
        cols_used = np.flatnonzero(inside.any(axis=0))
        if not len(rows_used):
            return np.zeros((0, 4))
        out = []
        top = rows_used.max()
        left = cols_used.min()
        for jj in rows_used[::-1]:
            for ii in np.flatnonzero(inside[jj]):
                out.append((top - jj, ii - left, xx[jj, ii], yy[jj, ii]))
        return np.array(out, dtype=np.float64)

    @property
    def where(self) -> str:
        return f"{self.source}: " if self.source else ""


def is_wafer_file(data) -> bool:
    """Whether a loaded YAML mapping is a wafer file (it has a ``wafer`` key)."""
    return isinstance(data, dict) and "wafer" in data


def _problem(message: str) -> PydanticCustomError:
    return PydanticCustomError("wafer", "{message}", {"message": message})


def _length(value: Any, *, zero: bool = False) -> float:
    from ..units import parse_length

    try:
        number = parse_length(value)
    except GrayLithoError:
        raise _problem(f"{value!r} must be a length (µm, or with a unit such as "
                       f"'100 mm')") from None
    if not (number >= 0 if zero else number > 0):
        raise _problem(f"{value!r} must be {'>= 0' if zero else '> 0'}")
    return number


def _positive(value: Any) -> float:
    return _length(value)


def _nonnegative(value: Any) -> float:
    return _length(value, zero=True)


def _pitch(value: Any) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise _problem("must be [x, y], µm")
    return (_length(value[0]), _length(value[1]))


def _offset(value: Any) -> tuple[float, float]:
    from ..units import parse_length

    if not isinstance(value, list) or len(value) != 2:
        raise _problem("must be [x, y], µm")
    try:
        return (float(parse_length(value[0])), float(parse_length(value[1])))
    except GrayLithoError:
        raise _problem(f"{value!r} must be two lengths") from None


def _die(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _problem("must be the path of the die's recipe")
    return value


class WaferModel(BaseModel):
    """``wafer:`` of a wafer file, lengths in µm (``die`` as written, relative to the file)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    diameter: Annotated[Length, BeforeValidator(_positive)] = Field(
        description="Diameter of the wafer.")
    die: Annotated[Path, BeforeValidator(_die)] = Field(
        description="The die's recipe (a render recipe), relative to the wafer file.")
    pitch: Annotated[tuple[Length, Length] | None, BeforeValidator(
        _pitch, json_schema_input_type=tuple[Length, Length])] = Field(
        default=None, description="Step between die centres in x and y (default: the die's "
                                  "canvas).")
    exclusion: Annotated[Length0, BeforeValidator(_nonnegative)] = Field(
        default=0.0, description="Edge exclusion: no part of a die is closer to the wafer's "
                                 "edge; less than diameter / 2.")
    offset: Annotated[tuple[Coordinate, Coordinate], BeforeValidator(_offset)] = Field(
        default=(0.0, 0.0), description="Centre of the die at site (0, 0), from the wafer's "
                                        "centre.")


#: The keys of a wafer file's ``wafer`` mapping.
WAFER_KEYS = tuple(WaferModel.model_fields)


def _wafer_mapping(data: dict, source: Path) -> dict:
    """The ``wafer`` mapping of a wafer file, its top level checked."""
    lines = getattr(data, "key_lines", {}) or {}
    for key in data:
        if key not in ("wafer", "version"):
            raise RecipeError(f"{source}, line {lines.get(key, '?')}: unknown key {key!r} in a "
                              f"wafer file (it has wafer: and an optional version:)")
    if data.get("version", 1) != 1:
        raise RecipeError(f"{source}: version {data['version']!r} must be 1")
    spec = data["wafer"]
    if not isinstance(spec, dict):
        raise RecipeError(f"{source}, line {lines.get('wafer', '?')}: wafer: must be a mapping "
                          f"of {', '.join(WAFER_KEYS)}")
    return spec


#: Which problem of several is reported: unknown keys, then missing ones, then values.
_FIRST = {"extra_forbidden": 0, "missing": 1}


def parse_wafer(data: dict, *, source: str | Path) -> Wafer:
    """Validate a loaded wafer file; each error names the file, line and key."""
    source = Path(source)
    spec = _wafer_mapping(data, source)
    keys = getattr(spec, "key_lines", {}) or {}
    wafer_line = (getattr(data, "key_lines", {}) or {}).get("wafer", "?")

    def at(key: Any) -> str:
        return f"{source}, line {keys.get(key, wafer_line)}: wafer.{key}"

    try:
        model = WaferModel.model_validate(spec)
    except ValidationError as error:
        first = min(error.errors(), key=lambda e: _FIRST.get(e["type"], 2))
        key = first["loc"][0]
        if first["type"] == "missing":
            raise RecipeError(f"{source}: wafer: needs {key}") from None
        if first["type"] == "extra_forbidden":
            raise RecipeError(f"{at(key)}: unknown key {key!r}{key_hint(key, WAFER_KEYS)} "
                              f"(known: {', '.join(WAFER_KEYS)})") from None
        raise RecipeError(f"{at(key)}: {first['msg']}") from None
    if model.exclusion * 2 >= model.diameter:
        raise RecipeError(f"{at('exclusion')}: {model.exclusion:g} µm leaves nothing of a "
                          f"{model.diameter:g} µm wafer")
    path = model.die if model.die.is_absolute() else source.parent / model.die
    if not path.is_file():
        raise RecipeError(f"{at('die')}: the die recipe {path} does not exist")
    return Wafer(model.diameter, path, model.pitch, model.exclusion, model.offset, source)


def wafer_keys() -> list:
    """Rows of the reference page for ``wafer:``, from :class:`WaferModel` (meanings from its
    fields' descriptions)."""
    from .recipe_reference import model_keys

    return model_keys(WaferModel, descriptions={}, prefix="wafer.")
