"""The sweep and wafer sections as models: a problem written on its own line is reported at that
line (found here by searching the text, not by the loader), a failing cell names the line of the
parameter that makes it fail, the reference rows come from the models, and the models are frozen."""

from __future__ import annotations

import pydantic
import pytest

from graylitho_cad.design import recipe_reference as schema
from graylitho_cad.design.sweep import parse_sweep
from graylitho_cad.design.sweep_models import DEFAULT_GAP, MAX_RANGE_VALUES
from graylitho_cad.design.wafer import parse_wafer, wafer_keys
from graylitho_cad.errors import GrayLithoError, RecipeError, SweepError
from graylitho_cad.pipeline.plan_sweep import plan

HEAD = """\
canvas: {size: [400, 200], pixel: 0.5}
max_depth: 15
base:
  type: cone
  radius: 5
  height: 10
"""


def line_of(text: str, needle: str) -> int:
    """1-based line of the first line of ``text`` that contains ``needle``."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize("body, needle, message", [
    ("sweep:\n  params:\n    radius:\n      start: 1\n      stop: 5\n      num: 0\n"
     "layout: {cell: 20}\n", "num: 0",
     "sweep.params.radius: empty range: num=0 gives no values (num must be >= 1)"),
    ("sweep:\n  params:\n    radius:\n      start: 1\n      stop: 5\n      step: 0\n"
     "layout: {cell: 20}\n", "step: 0", "sweep.params.radius: step=0 must not be 0"),
    ("sweep:\n  params:\n    radius:\n      start: 1\n      stop: 5\n      num: 30000\n"
     "layout: {cell: 20}\n", "num: 30000",
     f"sweep.params.radius: num=30000 is more than {MAX_RANGE_VALUES} values"),
    ("sweep:\n  params:\n    radius: [3]\nlayout:\n  cell: 20\n  labels:\n    stroke: 1\n"
     "    gap: 2\n", "gap: 2",
     "layout.labels: unknown key 'gap'; did you mean layout.gap? (known: stroke, depth, "
     "clearance, mark)"),
    ("sweep:\n  params:\n    radius: [3]\nlayout:\n  cell: 20\n  labels:\n    mark: 1\n",
     "mark: 1", "layout.labels: mark=1 must be true or false"),
    ("sweep:\n  params:\n    radius: [3]\nlayout:\n  cell:\n    - 20\n    - 20.25\n",
     "cell:", "layout: cell=20.25 µm is not a whole number of 0.5 µm pixels (40.5)"),
    ("sweep:\n  params:\n    radius: [3]\nlayout:\n  cell: 20\n  columns: 0\n", "columns",
     "layout: columns=0 must be a whole number >= 1 or auto"),
    ("sweep:\n  params:\n    radius: [3]\n  polarity:\n    - resist\n    - positive\n"
     "layout: {cell: 20}\n", "polarity:",
     "sweep: polarity='positive' must be one of 'resist' or 'mold'; for a positive/negative "
     "resist use tone: positive|negative"),
    ("sweep:\n  params:\n    radius: [3]\n    radiu: [4]\nlayout: {cell: 20}\n", "radiu:",
     "sweep.params: unknown parameter 'radiu' of base (cone); did you mean 'radius'?"),
])
def test_a_problem_on_its_own_line_is_reported_there(body, needle, message):
    text = HEAD + body
    with pytest.raises(SweepError) as raised:
        parse_sweep(text, source="s.yaml")
    assert str(raised.value).startswith(f"s.yaml, line {line_of(text, needle)}: {message}")


def test_a_range_without_start_names_the_line_of_its_mapping():
    text = HEAD + "sweep:\n  params:\n    radius:\n      stop: 5\n      num: 3\n" \
                  "layout: {cell: 20}\n"
    with pytest.raises(SweepError, match=rf"^s\.yaml, line {line_of(text, 'stop: 5')}: "
                                         r"sweep\.params\.radius: a range needs start and stop"):
        parse_sweep(text, source="s.yaml")


def test_the_range_values_are_evenly_spaced_and_include_stop():
    sweep = parse_sweep(HEAD + "sweep:\n  params:\n    radius: {start: 2.5, stop: 3.1, "
                               "step: 0.1}\n    height: {start: 5, stop: 15, num: 5}\n"
                               "layout: {cell: auto}\n")
    assert sweep.axes[0].values == (2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 3.1)
    assert sweep.axes[1].values == (5.0, 7.5, 10.0, 12.5, 15.0)


def test_a_failing_cell_names_the_parameter_that_makes_it_fail():
    # top_radius must be < radius; the message names both, and the cell's line is that of the
    # parameter whose value breaks the shape (the radii alone are all valid).
    text = HEAD + "sweep:\n  params:\n    radius: [5, 4]\n    top_radius: [1, 4.5]\n" \
                  "layout: {cell: 20}\n"
    with pytest.raises(GrayLithoError) as raised:
        plan(parse_sweep(text, source="s.yaml"))
    assert str(raised.value).startswith(f"s.yaml, line {line_of(text, 'top_radius:')}: cell B2")
    assert "(swept: radius=4, top_radius=4.5)" in str(raised.value)


def test_a_cell_taller_than_max_depth_names_its_axis():
    text = HEAD + "sweep:\n  params:\n    radius: [3, 4]\n    height: [5, 16]\n" \
                  "layout: {cell: 20}\n"
    with pytest.raises(GrayLithoError) as raised:
        plan(parse_sweep(text, source="s.yaml"))
    assert str(raised.value).startswith(f"s.yaml, line {line_of(text, 'height: [5, 16]')}: ")
    assert "above max_depth=15" in str(raised.value)


def test_layout_defaults_and_the_models_are_frozen():
    sweep = parse_sweep(HEAD + "sweep: {params: {radius: [3]}}\nlayout: {cell: 20, labels: "
                               "false, origin: center}\n")
    layout = sweep.layout
    assert (layout.cell, layout.gap, layout.columns, layout.origin) == \
        ((20.0, 20.0), DEFAULT_GAP, None, None)
    assert layout.labels.enabled is False
    assert sweep.resolved()["layout"] == {
        "cell": [20.0, 20.0], "gap": 10.0, "columns": "auto", "origin": "centre",
        "labels": {"enabled": False, "stroke": None, "depth": None, "clearance": None,
                   "mark": True}}
    with pytest.raises(pydantic.ValidationError):
        layout.gap = 5.0  # type: ignore[misc]


def test_the_reference_rows_come_from_the_models():
    keys = {k.path: k for k in schema.sweep_keys() + schema.range_keys() + wafer_keys()}
    assert keys["layout.gap"].default == DEFAULT_GAP
    assert keys["layout.gap"].bounds == ">= 0, whole pixels" and keys["layout.gap"].unit == "µm"
    assert keys["layout.cell"].type == "length or [length, length] or auto"
    assert keys["layout.columns"].default == "auto"
    assert keys["range.num"].bounds == f">= 1, <= {MAX_RANGE_VALUES}"
    assert keys["sweep.polarity"].type == "list of resist | mold"
    assert keys["wafer.diameter"].bounds == "> 0" and keys["wafer.diameter"].unit == "µm"
    assert all(k.description for k in wafer_keys())


WAFER = "wafer:\n  diameter: 2 mm\n  die: die.yaml\n  pitch: [100, 80]\n  exclusion: 0.2 mm\n"


@pytest.mark.parametrize("change, needle, message", [
    (("pitch: [100, 80]", "pitch: [100, 0]"), "pitch", "wafer.pitch: 0 must be > 0"),
    (("0.2 mm", "-1"), "exclusion", "wafer.exclusion: -1 must be >= 0"),
    (("2 mm", "2 in"), "diameter",
     "wafer.diameter: '2 in' must be a length (µm, or with a unit such as '100 mm')"),
    (("  pitch", "  offset: [1, a]\n  pitch"), "offset",
     "wafer.offset: [1, 'a'] must be two lengths"),
    (("  pitch", "  exclsion: 1\n  pitch"), "exclsion",
     "wafer.exclsion: unknown key 'exclsion'; did you mean 'exclusion'?"),
])
def test_wafer_problems_name_their_line(tmp_path, change, needle, message):
    from graylitho_cad.design.recipe import parse_yaml_mapping

    (tmp_path / "die.yaml").write_text("canvas: {size: [60, 40], pixel: 0.5}\n")
    text = WAFER.replace(*change)
    path = tmp_path / "w.yaml"
    with pytest.raises(RecipeError) as raised:
        parse_wafer(parse_yaml_mapping(text, source=str(path), what="a wafer"), source=path)
    assert str(raised.value).startswith(f"{path}, line {line_of(text, needle + ':')}: {message}")
