"""What mypy sees of the Python API, from a lab's script: the shape constructors of shapes.pyi,
Recipe.create, render and its result, with a misspelt keyword or shape name an error and no Any
in what a user's values are typed as.

mypy runs once, on a script in a temporary folder with the package first on the path (as an
installed package is checked, its own errors not reported); each test reads its output.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
pytest.importorskip("mypy", reason="mypy is in the test extras")

REPO = Path(__file__).resolve().parents[1]

#: The script: each line a test looks at ends with a marker comment ``# <name>``.
SCRIPT = textwrap.dedent("""\
    import graylitho_cad as gc
    from graylitho_cad import shapes

    lens = shapes.lens(diameter=38, sag="6 um")
    lenses = shapes.lens_array(at=(480, 270), pitch=(40.3, 40.3), count=(20, 10), lens=lens)
    plain = shapes.lens_array(pitch=40.3, count=20, lens={"diameter": 38, "sag": 6})
    recipe = gc.Recipe.create(size=(960, 540), pixel=0.5, max_depth=8, shapes=[lenses],
                              polarity="mold", psf="gaussian 1.5 um")
    rendering = gc.render(recipe, progress=False)
    mask = rendering.mask
    sidecar = rendering.write("lenses.tif", depth="lenses-depth.tif", preview="lenses.png")
    reveal_type(mask)  # mask
    reveal_type(rendering.depth)  # depth
    reveal_type(sidecar)  # sidecar
    reveal_type(lenses)  # constructor
    reveal_type(recipe)  # create
    reveal_type(rendering)  # render
    reveal_type(rendering.gray)  # gray
    reveal_type(recipe.max_depth)  # max_depth
    reveal_type(recipe.polarity)  # polarity
    reveal_type(recipe.psf)  # psf
    reveal_type(gc.render)  # render_signature
    reveal_type(gc.Recipe.create)  # create_signature
    reveal_type(shapes.lens_array)  # lens_array_signature
    shapes.lens(diameter=38, sagg=6)  # misspelt_keyword
    shapes.lense_array(pitch=40, count=2, lens=lens)  # misspelt_shape
    shapes.lens_array(pitch=40, count=2, lens=lens, packing="hexagonal")  # bad_choice
    shapes.cone(radius=10, height=[15])  # bad_type
    gc.Recipe.create(size=(9, 9), pixel=1, max_depth=1, shapes=[lens], polarty="mold")  # bad_option
    gc.Recipe.create(size=(9, 9), pixel=1, max_depth=1, shapes=[lens], tone="neg")  # bad_tone
    gc.render(recipe, progress="yes")  # bad_progress
    shapes.Shape  # not_exported
    """)
if importlib.util.find_spec("distributed") is not None:  # the cluster extra
    SCRIPT += textwrap.dedent("""\
        import distributed


        def on_cluster(client: distributed.Client) -> gc.Rendering:
            return gc.render(recipe, scheduler=client)  # dask_client
        """)

LINE = re.compile(r"^script\.py:(?P<line>\d+): (?P<level>error|note): (?P<text>.*?)"
                  r"(?:  \[(?P<code>[\w-]+)\])?$")


def marker_lines() -> dict[str, int]:
    return {line.rsplit("# ", 1)[1]: number
            for number, line in enumerate(SCRIPT.splitlines(), start=1) if "  # " in line}


@pytest.fixture(scope="module")
def mypy(tmp_path_factory) -> dict[str, list[tuple[str, str, str | None]]]:
    """(level, text, code) of each message, by the marker of its line."""
    folder = tmp_path_factory.mktemp("lab")
    (folder / "script.py").write_text(SCRIPT, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(folder / "cache"), "--no-color-output",
         "--no-error-summary", "--show-error-codes", "--python-version", "3.11", "script.py"],
        cwd=folder, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode in (0, 1), done.stdout + done.stderr
    names = {number: name for name, number in marker_lines().items()}
    found: dict[str, list[tuple[str, str, str | None]]] = {}
    for line in done.stdout.splitlines():
        match = LINE.match(line)
        assert match, f"a line mypy wrote that is not about the script:\n{line}"
        number = int(match["line"])
        found.setdefault(names.get(number, f"line {number}"), []).append(
            (match["level"], match["text"], match["code"]))
    return found


def revealed(mypy, name: str) -> str:
    notes = [text for level, text, _ in mypy[name] if text.startswith("Revealed type is")]
    assert len(notes) == 1, mypy.get(name)
    return notes[0].removeprefix("Revealed type is ").strip('"')


def errors(mypy, name: str) -> list[tuple[str, str | None]]:
    return [(text, code) for level, text, code in mypy.get(name, []) if level == "error"]


def test_only_the_wrong_lines_are_errors(mypy):
    wrong = {"misspelt_keyword", "misspelt_shape", "bad_choice", "bad_type", "bad_option",
             "bad_tone", "bad_progress", "not_exported"}
    assert {name for name in mypy if errors(mypy, name)} == wrong


def test_a_misspelt_keyword_is_an_error(mypy):
    assert errors(mypy, "misspelt_keyword") == [
        ('Unexpected keyword argument "sagg" for "lens"; did you mean "sag"?', "call-arg")]
    assert errors(mypy, "bad_option") == [
        ('Unexpected keyword argument "polarty" for "create" of "Recipe"; did you mean '
         '"polarity"?', "call-arg")]


def test_a_misspelt_shape_name_is_an_error(mypy):
    assert errors(mypy, "misspelt_shape") == [
        ('Module has no attribute "lense_array"; maybe "lens_array"?', "attr-defined")]
    assert [code for _, code in errors(mypy, "not_exported")] == ["attr-defined"]


def test_choices_and_types_are_checked(mypy):
    for name in ("bad_choice", "bad_type", "bad_tone", "bad_progress"):
        assert [code for _, code in errors(mypy, name)] == ["arg-type"], mypy[name]
    assert "Literal['square', 'hex']" in errors(mypy, "bad_choice")[0][0]


@pytest.mark.parametrize(("name", "expected"), [
    ("constructor", "graylitho_cad.library.node.Shape"),
    ("create", "graylitho_cad.design.recipe.Recipe"),
    ("render", "graylitho_cad.pipeline.rendering.Rendering"),
    ("max_depth", "float"),
    ("polarity", "Literal['resist'] | Literal['mold']"),
    ("psf", "str | dict[str, object] | None"),
])
def test_what_a_user_holds_is_typed(mypy, name, expected):
    assert revealed(mypy, name) == expected


@pytest.mark.parametrize("name", ["render_signature", "create_signature",
                                  "lens_array_signature"])
def test_no_parameter_a_user_passes_is_any(mypy, name):
    signature = revealed(mypy, name)
    assert signature.startswith("def ") and not re.search(r"\bAny\b", signature), signature


@pytest.mark.parametrize("name", ["gray", "mask", "depth", "sidecar"])
def test_the_maps_and_the_written_set_are_typed(mypy, name):
    shown = revealed(mypy, name)
    assert not re.search(r"\bAny\b", shown), shown
    if name in ("gray", "mask"):  # two axes of unsigned integers
        assert shown.startswith("numpy.ndarray[tuple[int, int], ") and \
            "unsignedinteger[numpy._typing._nbit_base._8Bit]" in shown, shown
