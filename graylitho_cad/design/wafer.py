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

import numpy as np

from ..errors import GrayLithoError, RecipeError

#: The keys of a wafer file's ``wafer`` mapping.
WAFER_KEYS = ("diameter", "die", "pitch", "exclusion", "offset")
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


def _length(value, where: str, *, zero: bool = False) -> float:
    from ..units import parse_length

    try:
        number = parse_length(value)
    except GrayLithoError:
        raise RecipeError(f"{where}: {value!r} must be a length (µm, or with a unit such as "
                          f"'100 mm')") from None
    if not (number >= 0 if zero else number > 0):
        raise RecipeError(f"{where}: {value!r} must be {'>= 0' if zero else '> 0'}")
    return number


def parse_wafer(data: dict, *, source: str | Path) -> Wafer:
    """Validate a loaded wafer file; each error names the file, line and key."""
    import difflib

    source = Path(source)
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
    keys = getattr(spec, "key_lines", {}) or {}

    def at(key):
        return f"{source}, line {keys.get(key, lines.get('wafer', '?'))}: wafer.{key}"

    for key in spec:
        if key not in WAFER_KEYS:
            close = difflib.get_close_matches(str(key), WAFER_KEYS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise RecipeError(f"{at(key)}: unknown key {key!r}{hint} (known: "
                              f"{', '.join(WAFER_KEYS)})")
    for key in ("diameter", "die"):
        if key not in spec:
            raise RecipeError(f"{source}: wafer: needs {key}")
    diameter = _length(spec["diameter"], at("diameter"))
    exclusion = _length(spec.get("exclusion", 0), at("exclusion"), zero=True)
    if exclusion * 2 >= diameter:
        raise RecipeError(f"{at('exclusion')}: {exclusion:g} µm leaves nothing of a "
                          f"{diameter:g} µm wafer")
    pitch = None
    if "pitch" in spec:
        given = spec["pitch"]
        if not isinstance(given, list) or len(given) != 2:
            raise RecipeError(f"{at('pitch')}: must be [x, y], µm")
        pitch = (_length(given[0], at("pitch")), _length(given[1], at("pitch")))
    offset = spec.get("offset", [0, 0])
    if not isinstance(offset, list) or len(offset) != 2:
        raise RecipeError(f"{at('offset')}: must be [x, y], µm")
    from ..units import parse_length

    try:
        offset = (float(parse_length(offset[0])), float(parse_length(offset[1])))
    except GrayLithoError:
        raise RecipeError(f"{at('offset')}: {offset!r} must be two lengths") from None
    die = spec["die"]
    if not isinstance(die, str) or not die.strip():
        raise RecipeError(f"{at('die')}: must be the path of the die's recipe")
    path = Path(die)
    if not path.is_absolute():
        path = source.parent / path
    if not path.is_file():
        raise RecipeError(f"{at('die')}: the die recipe {path} does not exist")
    return Wafer(diameter, path, pitch, exclusion, offset, source)


#: What each key of ``wafer:`` means, with its type, unit, default and bounds.
DESCRIPTIONS = {
    "diameter": ("length", "µm", "required", "> 0", "Diameter of the wafer."),
    "die": ("path", "", "required", "a render recipe",
            "The die's recipe, relative to the wafer file."),
    "pitch": ("[length, length]", "µm", "the die's canvas", "each > 0",
              "Step between die centres in x and y."),
    "exclusion": ("length", "µm", "0", ">= 0, < diameter / 2",
                  "Edge exclusion: no part of a die is closer to the wafer's edge."),
    "offset": ("[length, length]", "µm", "[0, 0]", "",
               "Centre of the die at site (0, 0), from the wafer's centre."),
}


def wafer_keys() -> list:
    """Rows of the reference page for ``wafer:``, one per key of :data:`WAFER_KEYS` (a key
    without a description fails here)."""
    from .schema import REQUIRED, Key

    rows = []
    for name in WAFER_KEYS:
        kind, unit, default, bounds, text = DESCRIPTIONS[name]
        rows.append(Key(f"wafer.{name}", kind, unit, REQUIRED if default == "required"
                        else default, bounds, text))
    return rows
