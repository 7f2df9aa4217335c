"""The Python constructors of the registered shapes (:mod:`graylitho_cad.shapes`): their
signatures, numpydoc docstrings and the ``.pyi`` stub type checkers read, all from the registry.

Each constructor is ``Shape.of(name, ...)`` with the shape's parameters as keywords; the stub
states what a user may pass (lengths as numbers or unit strings, choices as ``Literal``, nested
shapes as :class:`~graylitho_cad.library.node.Shape`), so that a misspelt keyword or shape name
is a type error. Regenerate the stub after adding or changing a shape, from the repository's
root::

    python -m graylitho_cad.design.shape_api > graylitho_cad/shapes.pyi
"""

from __future__ import annotations

import collections.abc
import inspect
import re
import sys
import textwrap
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel

from ..library import REGISTRY, Shape, ShapeType
from ..library.imports import File
from ..library.registry import describe_type
from .recipe_reference import _flat_metadata, _is_length, _scalar_too, shape_keys
from .schema_text import DESCRIPTIONS

#: The stub, beside the module it describes.
STUB = Path(__file__).resolve().parent.parent / "shapes.pyi"
#: The command that rewrites :data:`STUB`, from the repository's root.
REGENERATE = "python -m graylitho_cad.design.shape_api > graylitho_cad/shapes.pyi"

#: What a length takes: µm, or a string with its unit (``"250 nm"``).
LENGTH = "float | str"


@dataclass(frozen=True)
class Argument:
    """One keyword of a constructor: its name, the type a user passes (stub text), its default
    (``inspect.Parameter.empty`` when required) and its numpydoc entry."""

    name: str
    hint: str
    default: Any
    kind: str
    description: str

    @property
    def required(self) -> bool:
        return self.default is inspect.Parameter.empty


def arguments(spec: ShapeType) -> list[Argument]:
    """The keywords of the constructor of ``spec``: its parameters, then ``at``, ``rotate``
    and ``z``."""
    described = {key.path: key.description for key in shape_keys(spec.name)}
    out = []
    for name, info in spec.params.model_fields.items():
        default = inspect.Parameter.empty if info.is_required() else info.default
        kind = describe_type(info.annotation, info.metadata)
        annotation, metadata = _flat_metadata(info.annotation, info.metadata)
        if _scalar_too(metadata):  # one value for all: pitch=40 is (40, 40)
            kind = f"{describe_type(typing.get_args(annotation)[0])} or {kind}"
        out.append(Argument(name, hint(info.annotation, info.metadata), default,
                            _kind(kind, default), described[name]))
    placement = DESCRIPTIONS["shape"]
    return [*out,
            Argument("at", f"tuple[{LENGTH}, {LENGTH}]", (0.0, 0.0),
                     _kind("(length, length)", (0.0, 0.0)), placement["at"]),
            Argument("rotate", "float", 0.0, _kind("number", 0.0, unit="degrees"),
                     placement["rotate"]),
            Argument("z", LENGTH, 0.0, _kind("length >= 0", 0.0), placement["z"])]


def _kind(kind: str, default: Any, unit: str = "") -> str:
    """The numpydoc type line: ``length > 0, µm, default 0.0``."""
    unit = unit or ("µm" if "length" in kind else "")
    shown = "" if default is inspect.Parameter.empty else f"default {default!r}"
    return ", ".join(part for part in (kind, unit, shown) if part)


def hint(annotation: Any, metadata: Any = ()) -> str:
    """The type a user passes for a parameter of this annotation, as stub text."""
    annotation, metadata = _flat_metadata(annotation, metadata)
    if annotation is float:
        return LENGTH if _is_length(metadata) else "float"
    if annotation in (bool, int, str) or annotation is type(None):
        return "None" if annotation is type(None) else annotation.__name__
    if annotation is Shape:
        return "Shape"
    if annotation is File:
        return "str | PathLike[str]"
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Literal:
        return f"Literal[{', '.join(repr(a) for a in args)}]"
    if origin in (typing.Union, types.UnionType):
        members = [hint(a) for a in args if a is not type(None)]
        if type(None) in args:
            members.append("None")
        return " | ".join(dict.fromkeys(m for text in members for m in _split(text)))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"Sequence[{hint(args[0])}]"
        fixed = f"tuple[{', '.join(hint(a) for a in args)}]"
        alone = {hint(a) for a in args}
        return f"{alone.pop()} | {fixed}" if _scalar_too(metadata) and len(alone) == 1 \
            else fixed
    if origin is collections.abc.Callable:
        return "Callable[..., object]"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"_{annotation.__name__}"
    raise TypeError(f"no stub type for the parameter annotation {annotation!r}; teach "
                    f"graylitho_cad.design.shape_api.hint about it")


def _split(text: str) -> list[str]:
    """The members of a union's text at its top level (``a | tuple[b | c]`` -> a, tuple[...])."""
    out, depth, start = [], 0, 0
    for i, char in enumerate(text):
        depth += char == "["
        depth -= char == "]"
        if char == "|" and depth == 0:
            out.append(text[start:i].strip())
            start = i + 1
    return [*out, text[start:].strip()]


def docstring(spec: ShapeType, keywords: list[Argument] | None = None) -> str:
    """The numpydoc docstring of the constructor of ``spec`` (``keywords``: its
    :func:`arguments`, when known)."""
    lines = [*_wrap(spec.summary or f"The {spec.name} shape.", 88), "",
             *_wrap(f"Validated as ``Shape.of({spec.name!r}, ...)`` validates it; lengths are "
                    f"µm, or strings with their unit (``\"250 nm\"``).", 88), "",
             "Parameters", "----------"]
    for argument in arguments(spec) if keywords is None else keywords:
        lines.append(f"{argument.name} : {argument.kind}")
        lines += [f"    {line}" for line in _wrap(argument.description, 84) if line]
    lines += ["", "Returns", "-------", "Shape", "", "Raises", "------", "ShapeError",
              "    A parameter out of its bounds, of the wrong type, missing or unknown (the "
              "message", "    names it and the rule)."]
    return "\n".join(lines)


def _wrap(text: str, width: int) -> list[str]:
    return textwrap.wrap(text.strip(), width, break_on_hyphens=False)


def constructor(spec: ShapeType) -> collections.abc.Callable[..., Shape]:
    """``spec``'s constructor: keyword-only, validated exactly as :meth:`Shape.of` validates."""
    name, keywords = spec.name, arguments(spec)

    def make(**values: Any) -> Shape:
        return Shape.of(name, **values)

    make.__name__ = make.__qualname__ = name
    make.__module__ = "graylitho_cad.shapes"
    make.__doc__ = docstring(spec, keywords)
    make.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [inspect.Parameter(a.name, inspect.Parameter.KEYWORD_ONLY, default=a.default,
                           annotation=a.hint) for a in keywords],
        return_annotation="Shape")
    return make


# ------------------------------------------------------------------------------------- the stub


def _models(annotation: Any, found: dict[str, type[BaseModel]]) -> None:
    """Every parameter model nested in ``annotation`` (a lens array's lens), by stub name."""
    annotation, _ = _flat_metadata(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        found[f"_{annotation.__name__}"] = annotation
    for arg in typing.get_args(annotation):
        _models(arg, found)


def _default_text(default: Any) -> str:
    if default is None or isinstance(default, (bool, int, float, str)):
        return repr(default)
    return "..."


def _typed_dict(name: str, model: type[BaseModel]) -> list[str]:
    lines = [f"class {name}(TypedDict):"]
    for key, info in model.model_fields.items():
        text = hint(info.annotation, info.metadata)
        lines.append(f"    {key}: {text if info.is_required() else f'NotRequired[{text}]'}")
    return lines


def stub() -> str:
    """The text of ``graylitho_cad/shapes.pyi``: one typed constructor per registered shape."""
    specs = [REGISTRY[name] for name in sorted(REGISTRY)]
    models: dict[str, type[BaseModel]] = {}
    for spec in specs:
        for info in spec.params.model_fields.values():
            _models(info.annotation, models)
    body = [*textwrap.wrap("__all__ = [" + ", ".join(repr(s.name) for s in specs) + "]", 99,
                           subsequent_indent="    "), "",
            "def __dir__() -> list[str]: ...", ""]
    for name in sorted(models):
        body += ["", *_typed_dict(name, models[name]), ""]
    for spec in specs:
        keywords = arguments(spec)
        params = [f"    {a.name}: {a.hint}" + ("" if a.required else
                                                f" = {_default_text(a.default)}")
                  for a in keywords]
        doc = docstring(spec, keywords).replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
        body += ["", f"def {spec.name}(", "    *,", *(f"{p}," for p in params), ") -> Shape:",
                 *_indent(f'"""{doc}\n"""'), ""]
    text = "\n".join(body)
    imports = [f"from {module} import {', '.join(used)}" for module, names in _IMPORTS
               if (used := [n for n in names if re.search(rf"\b{n}\b", text)])]
    head = ['"""Typed constructors of the registered shapes (generated: do not edit; '
            'regenerate', f'with ``{REGENERATE}``)."""', "", *imports, "",
            "from graylitho_cad.library.node import Shape", "", ""]
    return "\n".join(head).replace("\n\n\n", "\n\n") + text.rstrip("\n") + "\n"


#: What the stub may need from the standard library, by module.
_IMPORTS = (("collections.abc", ("Callable", "Sequence")), ("os", ("PathLike",)),
            ("typing", ("Literal", "NotRequired", "TypedDict")))


def _indent(text: str) -> list[str]:
    return [f"    {line}" if line else "" for line in text.splitlines()]


def main(argv: list[str] | None = None) -> int:
    """Print the stub (redirected into ``graylitho_cad/shapes.pyi`` by :data:`REGENERATE`)."""
    args = sys.argv[1:] if argv is None else argv
    if args:
        print(f"python -m graylitho_cad.design.shape_api takes no arguments; regenerate the "
              f"stub with `{REGENERATE}`", file=sys.stderr)
        return 2
    sys.stdout.write(stub())
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())


__all__ = ["REGENERATE", "STUB", "Argument", "arguments", "constructor", "docstring", "hint",
           "main", "stub"]
