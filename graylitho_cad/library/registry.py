"""The shape registry: one declaration per shape, read by Python, YAML, the CLI and sweeps.

A shape is a function with keyword-only, annotated parameters. :func:`shape` registers it under its
name and derives a pydantic model from its signature, so the signature *is* the schema:

    @shape(kind="solid")
    def cone(*, radius: Length, height: Length, top_radius: Length0 = 0.0) -> Part:
        ...

Solid shapes return a build123d ``Part`` whose footprint is centred on the origin and whose base
stands on z = 0. A solid shape may also name a ``mesher``: a function with the same parameters plus
``tolerance`` that returns the closed triangle mesh of the same solid directly, for surfaces that
OCP tessellates slowly (a sinusoid at 0.005 µm chord tolerance takes BRepMesh over 15 s).
Composite shapes (arrays, booleans) are declared the same way and expanded by the scene.

A declaration is the one home of everything the package knows of a shape type: besides the
builder and the mesher, its closed form (``form``), its work estimate (``triangles``), a bound of
its own (``limit``), and for composites its members, positions and boolean operation (see
:mod:`~graylitho_cad.library.form`). The budget, the scene, the column evaluator and the
rasterizer ask the :class:`ShapeType`; none of them names a shape.
"""

from __future__ import annotations

import inspect
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model

from ..errors import ShapeError, shorten
from ..hints import key_hint
from ..units import parse_length
from .form import ColumnForm


def _length(value: object) -> float:
    return parse_length(value)


#: A length in µm, > 0. Strings with units are accepted: ``"250 nm"``.
Length = Annotated[float, BeforeValidator(_length), Field(gt=0)]
#: A length in µm, >= 0.
Length0 = Annotated[float, BeforeValidator(_length), Field(ge=0)]
#: Any length in µm (may be negative), e.g. an offset.
Coordinate = Annotated[float, BeforeValidator(_length)]

Kind = Literal["solid", "array", "boolean"]
#: How a boolean combines its members.
Op = Literal["union", "difference", "intersection"]


class Params(BaseModel):
    """Base of every shape's parameter model: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True,
                              defer_build=True)

    if TYPE_CHECKING:
        # The fields are made at registration from each builder's signature (``shape``), so a
        # type checker cannot list them: a parameter read from a Params is typed as Any.
        def __getattr__(self, name: str) -> Any: ...


@dataclass(frozen=True)
class ShapeType:
    """A registered shape: its name, builder, parameter model and documentation."""

    name: str
    kind: Kind
    build: Callable[..., Any]
    params: type[Params]
    check: Callable[[Params], str | None] | None = None
    mesher: Callable[..., Any] | None = None
    top: Callable[[Params], float] | None = None
    summary: str = ""
    units: dict[str, str] = field(default_factory=dict)
    #: The exact top view (None: the shape is meshed and rasterized).
    form: ColumnForm | None = None
    #: (params, tolerance) -> about how many triangles its mesh has (None: too few to count).
    triangles: Callable[[Params, float], float] | None = None
    #: (params) -> a problem with the work it asks for, or None (checked by the budget).
    limit: Callable[[Params], str | None] | None = None
    #: (params) -> the member shapes of a composite, in order.
    members: Callable[[Params], list[Any]] | None = None
    #: (params) -> the (n, 2) centres of an array's members in its own frame, µm.
    positions: Callable[[Params], Any] | None = None
    #: How a boolean combines its members.
    op: Op | None = None
    #: Its meshes may be cached on disk (False for a solid given in Python: no stable key).
    cacheable: bool = True
    #: A solid made outside the library (a Python part, a STEP file): its tessellation is
    #: estimated before OCP meshes it.
    foreign: bool = False
    #: A lens: a lens array takes it as its lens.
    lens: bool = False
    #: (params) -> (half-aperture a, sag s(r) from the vertex) of a rotationally symmetric
    #: lens, which a Fresnel lens can fold into zones.
    sag: Callable[[Params], tuple[float, Callable[[Any], Any]]] | None = None
    #: Its mesh is moved after tessellation so its footprint is centred on the origin and its
    #: base is z = 0 (a Python part may stand anywhere).
    centred_after: bool = False

    def validate(self, values: dict[str, Any], *, base: str | None = None,
                 files: Any = None) -> Params:
        """Validate raw parameters (µm or unit strings) into the shape's parameter model.

        ``base`` is the folder that relative file paths (imports) are relative to: the recipe
        file's, or the working folder when None. ``files`` is the store
        (:class:`~graylitho_cad.library.imports.LoadedFiles`) the files named are read into (a
        new one for each file when None). Raises pydantic's ``ValidationError`` for the
        schema and :class:`ShapeError` for rules that tie parameters together.
        """
        params = self.params.model_validate(values, context={"base": base, "files": files})
        if self.check is not None:
            problem = self.check(params)
            if problem:
                raise ShapeError(f"{self.name}: {problem}")
        return params

    def members_of(self, params: Params) -> list[Any]:
        """The member shapes of a composite with these parameters (none for a solid)."""
        return [] if self.members is None else self.members(params)

    def positions_of(self, params: Params) -> Any:
        """The (n, 2) centres of an array's members in its own frame, µm."""
        if self.positions is None:
            raise TypeError(f"a {self.name} is not an array")
        return self.positions(params)

    def parameters(self) -> list[tuple[str, str, Any]]:
        """(name, type, default) of each parameter, for ``graylitho shapes``."""
        rows = []
        for name, info in self.params.model_fields.items():
            default = "required" if info.is_required() else info.default
            rows.append((name, _type_name(info), default))
        return rows


REGISTRY: dict[str, ShapeType] = {}


def shape(*, kind: Kind = "solid", check: Callable[[Params], str | None] | None = None,
          mesher: Callable[..., Any] | None = None,
          top: Callable[[Params], float] | None = None, form: ColumnForm | None = None,
          triangles: Callable[[Params, float], float] | None = None,
          limit: Callable[[Params], str | None] | None = None,
          members: Callable[[Params], list[Any]] | None = None,
          positions: Callable[[Params], Any] | None = None,
          op: Op | None = None, foreign: bool = False,
          lens: bool = False,
          sag: Callable[[Params], tuple[float, Callable[[Any], Any]]] | None = None,
          ) -> Callable[[Callable], Callable]:
    """Register a shape function under its own name; duplicates are refused.

    ``top`` gives the highest z of the solid from its parameters (µm), so that a shape taller
    than ``max_depth`` is refused before it is meshed; a shape with a ``form`` has its form's
    height as its top. The other keywords are described in :mod:`~graylitho_cad.library.form`.
    """
    if form is not None:
        top = form.height

    def register(func: Callable) -> Callable:
        name = func.__name__
        if name in REGISTRY:
            raise ValueError(f"shape {name!r} is registered twice")
        hints = typing.get_type_hints(func, localns={"Part": Any}, include_extras=True)
        fields: dict[str, Any] = {}
        for pname, parameter in inspect.signature(func).parameters.items():
            if parameter.kind is not inspect.Parameter.KEYWORD_ONLY:
                raise TypeError(f"shape {name}: parameter {pname} must be keyword-only")
            default = ... if parameter.default is inspect.Parameter.empty else parameter.default
            fields[pname] = (hints[pname], default)
        model = create_model(f"{name}_params", __base__=Params, **fields)
        summary = (inspect.getdoc(func) or "").split("\n\n")[0].replace("\n", " ")
        REGISTRY[name] = ShapeType(name=name, kind=kind, build=func, params=model, check=check,
                                   mesher=mesher, top=top, summary=summary, form=form,
                                   triangles=triangles, limit=limit, members=members,
                                   positions=positions, op=op, foreign=foreign, lens=lens,
                                   sag=sag)
        return func

    return register


def lookup(name: object) -> ShapeType:
    """The registered shape called ``name``; an unknown name gets "did you mean …?"."""
    if not isinstance(name, str) or name not in REGISTRY:
        known = ", ".join(sorted(REGISTRY))
        raise ShapeError(f"unknown shape type {shorten(repr(name))}{key_hint(name, REGISTRY)} "
                         f"(known: {known})")
    return REGISTRY[name]


def _type_name(info) -> str:
    return describe_type(info.annotation, info.metadata)


def describe_type(annotation: Any, metadata: list | tuple = ()) -> str:
    """A reader's name for a parameter type: ``length > 0``, ``[length > 0, length > 0]``, ..."""
    if typing.get_origin(annotation) is Annotated:
        inner, *extra = typing.get_args(annotation)
        flat = [m for e in extra for m in (getattr(e, "metadata", None) or [e])]
        return describe_type(inner, [*metadata, *flat])
    bounds = [(op, getattr(meta, attr)) for meta in metadata
              for attr, op in (("gt", ">"), ("ge", ">=")) if getattr(meta, attr, None) is not None]
    bound = f" {bounds[0][0]} {bounds[0][1]}" if bounds else ""
    if annotation is float:
        lengthy = any(isinstance(m, BeforeValidator) for m in metadata)
        return ("length" if lengthy else "number") + bound
    if annotation is int:
        return "integer" + bound
    if annotation is str:
        return "text"
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Literal:
        return " | ".join(str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        named = [describe_type(a) for a in args if a is not type(None)]
        return " or ".join(named) + (" or null" if type(None) in args else "")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {describe_type(args[0])}"
        return "[" + ", ".join(describe_type(a) for a in args) + "]"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "{" + ", ".join(annotation.model_fields) + "}"
    return getattr(annotation, "__name__", str(annotation)).lower()
