"""The Python API speaks Python: errors name keyword arguments, a missing folder is its own
error, warnings go through :mod:`warnings`, and the README example and the design script run
twice in a row."""

from __future__ import annotations

import os
import re
import runpy
import warnings
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.cli import main
from graylitho_cad.errors import (
    GrayLithoError,
    GrayLithoWarning,
    OutputExistsError,
    OutputFolderError,
)
from graylitho_cad.pipeline import write_outputs

ROOT = Path(__file__).resolve().parents[2]


def small_recipe(**options) -> Recipe:
    shapes = [Shape.of("cone", radius=5, height=4, at=(20, 10))]
    return Recipe.create(size=(40, 20), pixel=0.5, max_depth=5, shapes=shapes, **options)


def test_an_existing_output_names_the_keyword_in_python(tmp_path):
    rendering = render(small_recipe())
    write_outputs(rendering, tmp_path / "m.tif")
    with pytest.raises(OutputExistsError, match=r"m\.tif exists; pass force=True to "
                                                r"overwrite it$") as error:
        write_outputs(rendering, tmp_path / "m.tif")
    assert "--force" not in str(error.value)
    assert isinstance(error.value, FileExistsError)
    write_outputs(rendering, tmp_path / "m.tif", force=True)


def test_the_command_line_names_its_flag(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [40, 20], pixel: 0.5}\nmax_depth: 5\nshapes:\n"
                      "  - {type: cone, at: [20, 10], radius: 5, height: 4}\n")
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err
    assert err == f"graylitho: error: {tmp_path / 'm.tif'} exists; pass --force to overwrite it\n"


def test_a_missing_folder_is_its_own_error(tmp_path, capsys):
    rendering = render(small_recipe())
    with pytest.raises(OutputFolderError, match=r"folder .*nowhere does not exist \(create it "
                                                r"first\)$") as error:
        write_outputs(rendering, tmp_path / "nowhere" / "m.tif")
    assert not isinstance(error.value, OutputExistsError)
    assert isinstance(error.value, FileNotFoundError) and isinstance(error.value, GrayLithoError)
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [40, 20], pixel: 0.5}\nmax_depth: 5\nshapes:\n"
                      "  - {type: cone, at: [20, 10], radius: 5, height: 4}\n")
    assert main(["render", str(recipe), "-o", str(tmp_path / "nowhere" / "m.tif")]) == 2
    assert "nowhere does not exist (create it first)" in capsys.readouterr().err


def test_render_warnings_reach_python_through_warnings():
    recipe = Recipe.create(size=(40, 20), pixel=0.5, max_depth=5,
                           shapes=[Shape.of("cone", radius=5, height=4, at=(2, 10))])
    with pytest.warns(GrayLithoWarning, match=r"crosses the canvas edge and is clipped"):
        rendering = render(recipe)
    assert len(rendering.warnings) == 1


def test_the_command_line_prints_each_warning_once(tmp_path, capfd):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("canvas: {size: [40, 20], pixel: 0.5}\nmax_depth: 5\nshapes:\n"
                      "  - {type: cone, at: [2, 10], radius: 5, height: 4}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning leaking out of the CLI would raise here
        assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    err = capfd.readouterr().err
    assert err.count("crosses the canvas edge") == 1
    assert err.startswith("graylitho: warning: ") and "GrayLithoWarning" not in err


def readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    return block


def test_the_readme_example_gives_the_same_files_twice(tmp_path, monkeypatch):
    code = compile(readme_example(), "README.md", "exec")
    files = []
    for run in ("first", "second"):  # force=False: each run in a folder of its own
        (tmp_path / run).mkdir()
        monkeypatch.chdir(tmp_path / run)
        names: dict = {}
        exec(code, names)
        files.append({p.name: p.read_bytes() for p in (tmp_path / run).iterdir()})
        with pytest.raises(FileExistsError, match="lenses.tif exists"):
            exec(code, {})  # the example's force=False refuses its own outputs
    assert sorted(files[0]) == ["lenses-depth.tif", "lenses.json", "lenses.png", "lenses.tif"]
    assert files[1] == files[0]
    mask = names["mask"]
    assert mask.dtype == np.uint8 and mask.shape == (1080, 1920)
    # 20 x 10 lenses of 38 µm at 40.3 µm pitch centred on (480, 270), in resist (the default)
    # through the linear curve: depth = 8 − height, gray = round(255 depth / 8). The vertex of
    # the lower-left lens is 6 µm high (gray 64), the bare corner developed to 8 µm (gray 255).
    x0, y0 = 480 - 9.5 * 40.3, 270 - 4.5 * 40.3
    row, col = int((540 - y0) / 0.5), int(x0 / 0.5)  # its pixel (0.5 µm, row 0 on top)
    assert mask[row, col] == round(255 * 2 / 8) and mask[0, 0] == 255


@pytest.mark.slow
def test_the_design_script_runs_twice_in_a_row(tmp_path, capsys):
    script = runpy.run_path(str(ROOT / "shapes" / "design_script.py"), run_name="design")
    folder = tmp_path / "out"  # made by the script
    assert script["main"]([str(folder)]) == 0
    first = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert script["main"]([str(folder)]) == 0
    assert sorted(first) == ["design-depth.tif", "design-preview.png", "design.json",
                             "design.tif"]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == first
    assert capsys.readouterr().out.count("wrote ") == 2


def test_python_messages_name_no_command_line_flag():
    # Messages raised to Python callers name keyword arguments; the flags belong to cli/.
    package = ROOT / "graylitho_cad"
    offenders = []
    for path in sorted(package.rglob("*.py")):
        if path.parent.name in ("cli", "measure"):
            continue  # measure/ is the engine of compare and recalibrate: it names their options
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"[\"'](?:[^\"']*[ (])?--[a-z]", line) and "replace(" not in line:
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert offenders == []


def test_overwriting_keeps_the_old_file_until_the_new_one_is_complete(tmp_path):
    rendering = render(small_recipe())
    mask = tmp_path / "m.tif"
    write_outputs(rendering, mask)
    inode = os.stat(mask).st_ino
    write_outputs(render(small_recipe(antialias=2)), mask, force=True)
    assert os.stat(mask).st_ino != inode  # replaced by rename, never rewritten in place
