"""Shape nodes: a registered shape with its validated parameters and its placement.

A :class:`Shape` is plain data. It is what a YAML recipe entry becomes, and what a design script
builds in Python; the scene turns a tree of them into placed meshes.

>>> cone = Shape.of("cone", radius=10, height="15 um", at=(150, 270))
>>> cone.params.height, cone.at
(15.0, (150.0, 270.0))
"""

from __future__ import annotations

import math
import os
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from ..errors import GrayLithoError, ShapeError, at_line, shorten
from ..hints import key_hint
from ..units import parse_length
from .registry import Params, ShapeType, lookup

#: Keys every shape takes besides its own parameters.
PLACEMENT_KEYS = ("type", "at", "rotate", "z")
PLACEMENT_DEFAULTS = {"at": (0.0, 0.0), "rotate": 0.0, "z": 0.0}


@dataclass(frozen=True)
class Shape:
    """A shape placed on the canvas (or in its parent's frame).

    Parameters
    ----------
    type : str
        A registered shape name (see ``graylitho shapes``).
    params : Params
        The validated parameters, lengths in µm.
    at : (float, float)
        Centre of the footprint, µm. For union, difference and intersection it is the origin of
        the group's own frame (members are placed in it), default (0, 0).
    rotate : float
        Turn about the vertical axis through ``at``, degrees counter-clockwise seen from above.
    z : float, >= 0
        Elevation of the base, µm.
    where : str
        Where the shape was given (``recipe.yaml, line 7: shapes[1]``), for error messages.
    """

    type: str
    params: Params
    at: tuple[float, float] = (0.0, 0.0)
    rotate: float = 0.0
    z: float = 0.0
    where: str = field(default="", compare=False)

    @classmethod
    def of(cls, type: str, *, at=(0.0, 0.0), rotate: float = 0.0, z: float = 0.0,
           **params: Any) -> Shape:
        """Build a shape from Python values, validated exactly as a recipe entry is."""
        return cls.from_dict({"type": type, "at": at, "rotate": rotate, "z": z, **params},
                             where="")

    @classmethod
    def from_dict(cls, data: Any, *, where: str = "shape", files: Any = None) -> Shape:
        """Validate a mapping such as a YAML entry ``{type: cone, at: [1, 2], radius: 3, ...}``.

        Nested shapes (``of``, ``shapes``, ``base``, ``minus``) are parsed recursively; every
        error names ``where`` with the path of the bad field. Files named (imports) are read
        into ``files``, a :class:`~graylitho_cad.library.imports.LoadedFiles` (a new one for
        each file when None).
        """
        if isinstance(data, Shape):
            return data
        if not isinstance(data, dict):
            raise ShapeError(f"{at_line(where, data)}: a shape must be a mapping with a 'type', "
                             f"not {_describe(data)}")
        if "type" not in data:
            raise ShapeError(f"{at_line(where, data)}: shape has no 'type'")
        try:
            spec = lookup(data["type"])
        except ShapeError as error:
            raise ShapeError(f"{at_line(where, data, 'type')}: {error}") from None
        label = f"{where} ({spec.name})" if where else spec.name
        values = {}
        for key, value in data.items():
            if key in PLACEMENT_KEYS:
                continue
            if key not in spec.params.model_fields:
                known = [*spec.params.model_fields, *PLACEMENT_KEYS[1:]]
                raise ShapeError(f"{at_line(label, data, key)}: unknown key {key!r}"
                                 f"{key_hint(key, known)} "
                                 f"(known: {', '.join(known)})")
            nested = _nested_kind(spec.params.model_fields[key].annotation)
            if nested == "one" or (nested == "either" and isinstance(value, dict)
                                   and "type" in value):
                value = cls.from_dict(value, where=f"{where}.{key}" if where else key,
                                      files=files)
            elif nested == "list":
                if not isinstance(value, (list, tuple)) or not value:
                    raise ShapeError(f"{at_line(label, data, key)}: {key} must be a non-empty "
                                     f"list of shapes")
                value = tuple(cls.from_dict(item, where=f"{where}.{key}[{i}]" if where else
                                            f"{key}[{i}]", files=files)
                              for i, item in enumerate(value))
            values[key] = value
        placement: dict[str, Any] = {}
        readers = (("at", lambda v: _pair(v, "at")), ("rotate", lambda v: _number(v, "rotate")),
                   ("z", _height))
        for key, read in readers:
            try:  # each key checked alone, so the error names its own line
                placement[key] = read(data.get(key, PLACEMENT_DEFAULTS[key]))
            except GrayLithoError as error:
                raise ShapeError(f"{at_line(label, data, key)}: {_strip(error, spec.name)}") \
                    from None
        at, rotate, z = placement["at"], placement["rotate"], placement["z"]
        try:
            params = spec.validate(values, base=_base_folder(data), files=files)
        except ValidationError as error:
            first = error.errors()[0]
            raise ShapeError(f"{at_line(label, data, tuple(first['loc']))}: "
                             f"{pydantic_message(first)}") from None
        except ShapeError as error:
            raise ShapeError(f"{at_line(label, data)}: {_strip(error, spec.name)}") from None
        return cls(type=spec.name, params=params, at=at, rotate=rotate, z=z,
                   where=at_line(label, data))

    @classmethod
    def from_part(cls, part: Any, *, name: str = "part", at=(0.0, 0.0), rotate: float = 0.0,
                  z: float = 0.0) -> Shape:
        """Place a custom build123d or cadquery solid: its footprint is centred on ``at``, its
        base on ``z``.

        Parameters
        ----------
        part : build123d Part or Solid, or cadquery Workplane, Shape, Solid, Compound or Assembly
            Any closed solid, lengths in µm. A cadquery object needs the ``cadquery`` extra
            (cadquery and build123d on one OCP); its solids are taken as they are placed (a
            Workplane's are those on its stack), and one that holds none (an empty Workplane, a
            2-D result) is a :class:`~graylitho_cad.errors.PartError`.
        name : str
            How errors and the sidecar call it.
        """
        from .cadquery_parts import build123d_part, is_cadquery

        if is_cadquery(part):
            part = build123d_part(part, name=name)
        elif not hasattr(part, "wrapped"):
            raise ShapeError(f"{name}: from_part takes a build123d solid or a cadquery "
                             f"Workplane or shape, not {_describe(part)}")
        at = _pair(at, "at")
        z = parse_length(z)
        if z < 0:
            raise ShapeError(f"{name}: z={z:g} must be >= 0")
        return cls(type="part", params=PartParams(part=part, name=name), at=at,
                   rotate=_number(rotate, "rotate"), z=z, where=name)

    @property
    def spec(self) -> ShapeType:
        """What this shape's type is: the registered :class:`ShapeType` (for a custom part,
        :data:`PART`)."""
        return PART if self.type == "part" else lookup(self.type)

    def to_dict(self) -> dict[str, Any]:
        """The resolved recipe entry (lengths in µm), for sidecars and round trips."""
        out: dict[str, Any] = {"type": self.type, "at": list(self.at)}
        if self.rotate:
            out["rotate"] = self.rotate
        if self.z:
            out["z"] = self.z
        if self.type == "part":
            out["name"] = self.params.name
            return out
        for key, value in self.params:
            out[key] = _plain(value)
        return out


class PartParams(Params):
    """A custom build123d solid given in Python; compared and hashed by identity."""

    part: Any
    name: str = "part"

    def __hash__(self) -> int:
        return id(self.part)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PartParams) and other.part is self.part


def _given_part(*, part: Any, name: str = "part") -> Any:
    return part


#: The type of a custom build123d or cadquery solid given in Python (:meth:`Shape.from_part`):
#: not registered (a recipe cannot name it), meshed as it is, never cached.
PART = ShapeType(name="part", kind="solid", build=_given_part, params=PartParams,
                 cacheable=False, foreign=True, centred_after=True)


def pydantic_message(error: Mapping[str, Any]) -> str:
    """One sentence for a pydantic error: ``radius=-3 must be > 0``."""
    loc = ".".join(str(part) for part in error["loc"])
    kind, given, ctx = error["type"], error.get("input"), error.get("ctx", {})
    shown = f"{loc}={_show(given)}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()))
        return f"{shown} must be {op} {bound}"
    if kind == "missing":
        return f"{loc} is required"
    if kind == "extra_forbidden":
        return f"unknown key {loc!r}"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing", "int_from_float"):
        what = "a whole number" if kind.startswith("int") else "a number"
        return f"{shown} must be {what}"
    if kind == "literal_error":
        return f"{shown} must be one of {ctx.get('expected')}"
    if kind == "value_error":
        return f"{loc}: {str(ctx.get('error', error['msg']))}"
    if kind in ("tuple_type", "list_type", "too_short", "too_long"):
        return f"{shown} {error['msg'].lower()}"
    return f"{shown}: {error['msg']}"


def _nested_kind(annotation: Any) -> str | None:
    if annotation is Shape:
        return "one"
    origin = typing.get_origin(annotation)
    if origin in (tuple, list) and typing.get_args(annotation)[:1] == (Shape,):
        return "list"
    if origin in (typing.Union, types.UnionType) and Shape in typing.get_args(annotation):
        return "either"  # a shape when given with a type, else the other member
    return None


def _pair(value: Any, name: str) -> tuple[float, float]:
    if isinstance(value, (int, float, str, dict, set, frozenset)) or \
            not hasattr(value, "__len__") or len(value) != 2:
        raise ShapeError(f"{name}={_show(value)} must be a pair [x, y]")
    return (parse_length(value[0]), parse_length(value[1]))


def _number(value: Any, name: str) -> float:
    try:  # an integer of 400 digits is no float at all
        ok = not isinstance(value, bool) and isinstance(value, (int, float)) and \
            math.isfinite(float(value))
    except OverflowError:
        ok = False
    if not ok:
        raise ShapeError(f"{name}={_show(value)} must be a number (degrees)")
    return float(value)


def _height(value: Any) -> float:
    z = parse_length(value)
    if z < 0:
        raise ShapeError(f"z={z:g} must be >= 0")
    return z


def _base_folder(data: Any) -> str | None:
    """The folder of the recipe file a YAML entry came from (relative imports start there)."""
    source = getattr(data, "source", None)
    return os.path.dirname(os.path.abspath(source)) if source else None


def _strip(error: Exception, name: str) -> str:
    text = str(error)
    return text[len(name) + 2:] if text.startswith(f"{name}: ") else text


def _show(value: Any) -> str:
    return shorten(f"{value:g}" if isinstance(value, float) else repr(value)
                   if isinstance(value, str) else str(value))


def _describe(value: Any) -> str:
    return f"the {type(value).__name__} {shorten(repr(value))}"


def _plain(value: Any) -> Any:
    if isinstance(value, Shape):
        return value.to_dict()
    if callable(value) and not isinstance(value, type):  # a Python function given to the API
        return f"<python function {getattr(value, '__qualname__', repr(value))}>"
    if isinstance(value, Params):
        return {k: _plain(v) for k, v in value}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value
