"""graylitho_cad.shapes: one keyword-only constructor per registered shape, validated exactly as
Shape.of validates, documented from the parameter model, and its stub, shapes.pyi, judged
against the registry's models."""

from __future__ import annotations

import ast
import inspect
import re
import subprocess
import sys
import typing
from pathlib import Path
from typing import Annotated, Any

import pytest
from pydantic import TypeAdapter

from graylitho_cad import shapes
from graylitho_cad.design import shape_api
from graylitho_cad.errors import ShapeError
from graylitho_cad.library import REGISTRY, Shape

REPO = Path(__file__).resolve().parents[1]
STUB = REPO / "graylitho_cad" / "shapes.pyi"
PLACEMENT = {"at": (0.0, 0.0), "rotate": 0.0, "z": 0.0}
NAMES = sorted(REGISTRY)


def model_fields(name: str) -> dict[str, Any]:
    return dict(REGISTRY[name].params.model_fields)


def test_one_constructor_per_registered_shape():
    assert shapes.__all__ == NAMES
    assert set(NAMES) <= set(dir(shapes))
    assert all(callable(getattr(shapes, name)) for name in NAMES)
    assert "REGISTRY" not in dir(shapes) and "constructor" not in dir(shapes)


@pytest.mark.parametrize("name", NAMES)
def test_the_signature_is_the_model_keyword_only(name):
    parameters = inspect.signature(getattr(shapes, name)).parameters
    fields = model_fields(name)
    assert list(parameters) == [*fields, *PLACEMENT]
    assert {p.kind for p in parameters.values()} == {inspect.Parameter.KEYWORD_ONLY}
    for key, info in fields.items():
        expected = inspect.Parameter.empty if info.is_required() else info.default
        assert parameters[key].default == expected, key
    assert {key: parameters[key].default for key in PLACEMENT} == PLACEMENT


def test_the_contract_example_builds_the_shape_shape_of_builds():
    lenses = shapes.lens_array(at=(480, 270), pitch=(40.3, 40.3), count=(20, 10),
                               lens=shapes.lens(diameter=38, sag=6))
    assert lenses == Shape.of("lens_array", at=(480, 270), pitch=(40.3, 40.3), count=(20, 10),
                              lens=Shape.of("lens", diameter=38, sag=6))
    assert lenses.at == (480.0, 270.0) and lenses.params.count == (20, 10)
    assert lenses.params.lens.params.diameter == 38.0
    assert shapes.cone(radius="10 um", height="0.015 mm", rotate=30, z=2) == \
        Shape(type="cone", params=REGISTRY["cone"].params(radius=10, height=15), rotate=30.0,
              z=2.0)


def error_of(call) -> str:
    with pytest.raises(ShapeError) as caught:
        call()
    return str(caught.value)


@pytest.mark.parametrize("name", NAMES)
def test_bad_calls_fail_as_shape_of_fails(name):
    constructor = getattr(shapes, name)
    unknown = error_of(lambda: constructor(wrong_key=1))
    assert unknown == error_of(lambda: Shape.of(name, wrong_key=1))
    assert "unknown key 'wrong_key'" in unknown
    missing = [key for key, info in model_fields(name).items() if info.is_required()]
    if missing:
        assert error_of(constructor) == error_of(lambda: Shape.of(name)) == \
            f"{name}: {missing[0]} is required"
    assert error_of(lambda: constructor(z=-1)) == error_of(lambda: Shape.of(name, z=-1))


def test_a_misspelt_keyword_is_told_the_right_one():
    message = error_of(lambda: shapes.lens(diameter=38, sagg=6))
    assert message.startswith("lens: unknown key 'sagg'") and "did you mean 'sag'?" in message
    with pytest.raises(TypeError):
        shapes.lens(38, 6)  # keyword-only


@pytest.mark.parametrize("name", NAMES)
def test_the_docstring_documents_every_keyword(name):
    doc = getattr(shapes, name).__doc__
    spec = REGISTRY[name]
    assert doc.split("\n")[0] == spec.summary.split("\n")[0][:len(doc.split("\n")[0])]
    entries = dict(re.findall(r"^(\w+) : (.*)$", doc, flags=re.M))
    assert list(entries) == [*model_fields(name), *PLACEMENT]
    for key, info in model_fields(name).items():
        from graylitho_cad.library.registry import describe_type

        line = entries[key]
        assert describe_type(info.annotation, info.metadata) in line, key
        assert ("µm" in line.split(", ")) == ("length" in line), key
        if not info.is_required():
            assert line.endswith(f"default {info.default!r}"), key
    assert "Returns\n-------\nShape" in doc


def test_importing_shapes_imports_no_cad_kernel():
    code = ("import sys; from graylitho_cad import shapes; shapes.lens(diameter=2, sag=1); "
            "import graylitho_cad; assert graylitho_cad.shapes is shapes; "
            "print('build123d' in sys.modules, 'OCP' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.split() == ["False", "False"]


def test_the_package_root_loads_shapes_lazily():
    code = ("import sys, graylitho_cad; print('graylitho_cad.shapes' in sys.modules); "
            "print(graylitho_cad.shapes.cube(size=2).type, 'shapes' in dir(graylitho_cad))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.split() == ["False", "cube", "True"]


# ----------------------------------------------------------------------------------- the stub


def test_the_stub_is_what_the_registry_generates():
    assert STUB.read_text(encoding="utf-8") == shape_api.stub(), (
        f"graylitho_cad/shapes.pyi is out of date with the shape registry; regenerate it with "
        f"`{shape_api.REGENERATE}`")


def stub_functions() -> dict[str, ast.FunctionDef]:
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    return {node.name: node for node in tree.body if isinstance(node, ast.FunctionDef)
            and not node.name.startswith("__")}


def stub_all() -> list[str]:
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "__all__":
            return ast.literal_eval(node.value)
    raise AssertionError("shapes.pyi has no __all__")


def members(annotation: ast.expr) -> list[str]:
    """The top-level members of a stub annotation's union, as source text."""
    if isinstance(annotation, ast.BinOp) and isinstance(annotation.op, ast.BitOr):
        return members(annotation.left) + members(annotation.right)
    return [ast.unparse(annotation)]


def accepts(annotation: Any, metadata: list, value: Any) -> bool:
    """Whether the registry's model of one field takes ``value`` (pydantic, not the stub)."""
    try:
        TypeAdapter(Annotated[annotation, *metadata] if metadata else annotation) \
            .validate_python(value)
    except Exception:
        return False
    return True


def test_the_stub_names_every_shape_and_nothing_else():
    assert stub_all() == NAMES
    assert sorted(stub_functions()) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_the_stub_signature_follows_the_model(name):
    function = stub_functions()[name]
    args = function.args
    assert not args.args and not args.posonlyargs and args.vararg is None and \
        args.kwarg is None, "keyword-only"
    keywords = {arg.arg: (arg.annotation, default)
                for arg, default in zip(args.kwonlyargs, args.kw_defaults)}
    fields = model_fields(name)
    assert list(keywords) == [*fields, *PLACEMENT]
    assert ast.unparse(function.returns) == "Shape"
    for key, info in fields.items():
        annotation, default = keywords[key]
        if info.is_required():
            assert default is None, f"{key} is required"
        elif isinstance(default, ast.Constant) and default.value is not Ellipsis:
            assert default.value == info.default and type(default.value) is \
                type(info.default), key
        else:  # shown as ...: a default no literal spells
            assert isinstance(default, ast.Constant) and not isinstance(
                info.default, (int, float, str, type(None))), key
        union = members(annotation)
        # What the model takes, the stub lets through (and None only where the model takes it,
        # or where it is the default: a digest filled in from the file).
        assert ("None" in union) == (info.default is None or
                                     accepts(info.annotation, info.metadata, None)), key
        takes_units = accepts(info.annotation, info.metadata, "2 um")
        if takes_units:
            assert any(m == "str" for m in union), f"{key} takes unit strings"
        origin = typing.get_origin(info.annotation)
        if origin is typing.Literal:
            literal = ast.parse(union[0], mode="eval").body
            assert ast.unparse(literal.value) == "Literal"
            shown = ast.literal_eval(literal.slice)
            assert set(shown if isinstance(shown, tuple) else (shown,)) == \
                set(typing.get_args(info.annotation)), key
        if "Shape" in union:
            assert accepts(info.annotation, info.metadata, Shape.of("lens", diameter=2,
                                                                    sag=1)), key
    placement = {key: ast.unparse(keywords[key][0]) for key in PLACEMENT}
    assert placement == {"at": "tuple[float | str, float | str]", "rotate": "float",
                         "z": "float | str"}


def test_the_stub_ships_with_the_package():
    from graylitho_cad.design.shape_api import STUB as installed

    # The package imported (installed or editable) holds the stub, the same text as the
    # checkout's.
    assert installed.name == "shapes.pyi" and installed.parent.name == "graylitho_cad"
    assert installed.read_text(encoding="utf-8") == STUB.read_text(encoding="utf-8")
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    line = next(line for line in text.splitlines() if line.startswith('"graylitho_cad" = '))
    assert "*.pyi" in line and "py.typed" in line


def test_the_generator_prints_the_stub_and_takes_no_arguments(capsys):
    assert shape_api.main([]) == 0
    assert capsys.readouterr().out == STUB.read_text(encoding="utf-8")
    assert shape_api.main(["shapes.pyi"]) == 2
    assert capsys.readouterr().err == (
        "python -m graylitho_cad.design.shape_api takes no arguments; regenerate the stub with "
        "`python -m graylitho_cad.design.shape_api > graylitho_cad/shapes.pyi`\n")
