"""The generated reference: it lists exactly the keys the loaders accept (both ways), the
committed page is the generated one, the JSON Schemas validate the bundled files, and "did you
mean" looks across sections."""

from __future__ import annotations

import inspect
import json
import re
from pathlib import Path
from typing import Annotated

import jsonschema
import numpy as np
import pytest
import yaml

from graylitho_cad.cli import main
from graylitho_cad.cli.schema import SECTIONS, json_schema, reference_page
from graylitho_cad.design import recipe as recipe_module
from graylitho_cad.design import recipe_reference as schema
from graylitho_cad.design import sweep as sweep_module
from graylitho_cad.design import sweep_models
from graylitho_cad.design.recipe import parse_recipe
from graylitho_cad.design.sweep import parse_sweep
from graylitho_cad.errors import MachineError, RecipeError, SweepError
from graylitho_cad.exposure.calibration import calibration_reference as calibration_schema
from graylitho_cad.exposure.calibration import contrast
from graylitho_cad.exposure.calibration.calibrations import BUNDLED_DIR as CALIBRATIONS
from graylitho_cad.exposure.calibration.chip import MANIFEST_COLUMNS, make_chip
from graylitho_cad.library import REGISTRY
from graylitho_cad.library.node import PLACEMENT_KEYS
from graylitho_cad.machines import profile as machine_module
from graylitho_cad.machines import profile_reference as machine_schema
from graylitho_cad.machines.profile import BUNDLED_DIR as PROFILES

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "schema.md"


# --- what the loaders accept, read from the code they run ---------------------------------------


def accepted() -> dict[str, set[str]]:
    """Every key each loader accepts, dotted, from the tuples and models the loaders check."""
    canvas = {f"canvas.{k}" for k in recipe_module._CanvasModel.model_fields}
    out = {
        "recipe": {*recipe_module.TOP_LEVEL_KEYS, *canvas},
        "sweep": {*sweep_module.TOP_LEVEL_KEYS, *canvas,
                  *(f"sweep.{k}" for k in sweep_models.SweepSection.model_fields),
                  *(f"layout.{k}" for k in sweep_models.LayoutModel.model_fields)},
        "sweep labels": set(sweep_models.LabelsModel.model_fields),
        "sweep range": set(sweep_models.RangeModel.model_fields),
        "calibration CSV": set(contrast.CSV_COLUMNS),
        "calibration metadata": set(contrast.META_KEYS),
        "chip": set(inspect.signature(make_chip).parameters),
        "chip manifest": set(MANIFEST_COLUMNS),
    }
    for name, spec in REGISTRY.items():
        out[f"shape {name}"] = {*PLACEMENT_KEYS, *spec.params.model_fields}
    return {**out, **machine_accepted()}


def _machine_takes(data: dict, refusal: str = "unknown field") -> bool:
    """Whether the machine loader gets past its key checks for ``data``."""
    try:
        machine_module.profile_from_dict(data, source="p.yaml")
    except MachineError as error:
        return not re.search(refusal, str(error))
    return True


def machine_accepted() -> dict[str, set[str]]:
    """The keys the machine loader takes, found by running it: the keys its refusal of an unknown
    key lists, and the keys the schema lists, each kept only if the loader takes it."""
    try:
        machine_module.profile_from_dict({"no such key": 1}, source="p.yaml")
    except MachineError as error:
        listed = set(re.search(r"\(known: (.*)\)$", str(error)).group(1).split(", "))
    candidates = listed | schema.properties_of(json_schema("machine"))
    entry = set(json_schema("machine")["$defs"]["entry"]["properties"]) | {"value", "source"}
    return {"machine": {k for k in candidates if _machine_takes({k: None})},
            "machine entry": {k for k in entry | set(machine_module.ENTRY_KEYS)
                              if _machine_takes({"frame": {"value": None, k: ""}},
                                                r"unknown key|must be a mapping \{value")}}


def documented() -> dict[str, set[str]]:
    """Every key the generated JSON Schemas (and the reference rows) list, dotted."""
    recipe, sweep = json_schema("recipe"), json_schema("sweep")
    shapes = json_schema("shapes")["$defs"]
    out = {
        "recipe": schema.properties_of(recipe),
        "sweep": schema.properties_of(sweep),
        "sweep labels": set(sweep["$defs"]["labels"]["properties"]),
        "sweep range": set(sweep["$defs"]["range"]["properties"]),
        "calibration CSV": {k.path for k in calibration_schema.csv_keys()},
        "calibration metadata": set(json_schema("calibration-metadata")["properties"]),
        "chip": {k.path for k in calibration_schema.chip_keys()},
        "chip manifest": {k.path for k in calibration_schema.manifest_keys()},
    }
    for name in REGISTRY:
        out[f"shape {name}"] = set(shapes[f"shape_{name}"]["properties"])
    machine = json_schema("machine")
    out["machine"] = schema.properties_of(machine)
    out["machine entry"] = set(machine["$defs"]["entry"]["properties"])
    return out


def mismatches() -> list[str]:
    """Keys a loader accepts that the schema lacks, and keys the schema lists that no loader
    accepts."""
    have, want = documented(), accepted()
    out = []
    for section in sorted(set(have) | set(want)):
        out += [f"{section}: {k} is accepted but not in the schema"
                for k in sorted(want.get(section, set()) - have.get(section, set()))]
        out += [f"{section}: {k} is in the schema but not accepted"
                for k in sorted(have.get(section, set()) - want.get(section, set()))]
    return out


def test_the_schema_lists_exactly_the_keys_the_loaders_accept():
    assert mismatches() == []


def test_every_accepted_key_has_a_type_and_a_meaning():
    assert schema.undocumented() == [], "describe them in graylitho_cad/design/recipe_reference.py"
    assert calibration_schema.undocumented() == [], \
        "describe them in graylitho_cad/exposure/calibration/calibration_reference.py"
    assert machine_schema.undocumented() == [], \
        "describe them in graylitho_cad/machines/profile_reference.py"


def test_the_fitted_calibration_keys_are_what_calibrate_writes():
    curve = contrast.read_curve(CALIBRATIONS / "illustrative-thick-positive.csv")
    written = contrast.fit_curve(curve, model="pchip").to_dict()
    # A negative resist's falling curve writes its direction and depth without light too.
    g = np.arange(0, 200, 10)
    falling = contrast.fit_curve(contrast.ContrastCurve.from_points(g, 20 - 0.1 * g),
                                 model="pchip").to_dict()
    assert {"direction", "top_depth_um"} == set(falling) - set(written)
    assert set(written) | set(falling) == set(json_schema("calibration")["properties"])
    assert set(calibration_schema.FITTED_REQUIRED) <= set(written)


def test_a_key_added_to_a_loader_alone_is_caught(monkeypatch):
    # The render loader checks TOP_LEVEL_KEYS: a key accepted there but not in the model the
    # schema reads is a mismatch.
    monkeypatch.setattr(recipe_module, "TOP_LEVEL_KEYS",
                        (*recipe_module.TOP_LEVEL_KEYS, "spot_size"))
    assert mismatches() == ["recipe: spot_size is accepted but not in the schema"]


def test_a_field_added_to_a_sweep_model_appears_and_is_flagged_undocumented(monkeypatch):
    from pydantic import create_model

    from graylitho_cad.library.registry import Length0

    extended = create_model("_Layout", __base__=sweep_models.LayoutModel, spacing=(Length0, 0.0))
    monkeypatch.setattr(sweep_models, "LayoutModel", extended)
    monkeypatch.setattr(sweep_module, "LayoutModel", extended)
    assert "layout.spacing" in schema.properties_of(json_schema("sweep"))
    assert mismatches() == []
    assert schema.undocumented() == ["sweep: layout.spacing"]
    assert reference_page() != PAGE.read_text(encoding="utf-8")
    spacing = {k.path: k for k in schema.sweep_keys()}["layout.spacing"]
    assert (spacing.type, spacing.unit, spacing.default, spacing.bounds) == \
        ("length", "µm", 0.0, ">= 0")
    layout = parse_sweep(SWEEP.replace("{cell: [40, 40]}", "{cell: [40, 40], spacing: 2 um}"))
    assert layout.layout.spacing == 2.0


def test_a_field_added_to_the_recipe_model_appears_by_itself(monkeypatch):
    from pydantic import Field

    from graylitho_cad.library.registry import Length

    fields = {"correction": (bool, Field(default=False, description="Correct the blur.")),
              "psf_sigma": (Length | None, None)}
    from pydantic import create_model

    extended = create_model("_Extended", __base__=recipe_module._RecipeModel, **fields)
    monkeypatch.setattr(recipe_module, "_RecipeModel", extended)
    monkeypatch.setattr(recipe_module, "TOP_LEVEL_KEYS", tuple(extended.model_fields))
    keys = {k.path: k for k in schema.recipe_keys()}
    assert keys["correction"].description == "Correct the blur."
    assert keys["correction"].default is False and keys["correction"].type == "boolean"
    assert keys["psf_sigma"].unit == "µm" and keys["psf_sigma"].bounds == "> 0"
    assert mismatches() == []
    assert schema.undocumented() == ["recipe: psf_sigma"]


def _extended_profile_model(monkeypatch, **fields):
    """The profile model with ``fields`` added, in place of the loader's own."""
    from pydantic import create_model

    from graylitho_cad.machines import profile_model

    extended = create_model("_Extended", __base__=profile_model.ProfileModel, **fields)
    for module in (profile_model, machine_module):
        monkeypatch.setattr(module, "ProfileModel", extended)
    return extended


def test_a_field_added_to_the_profile_model_appears_by_itself(monkeypatch):
    from pydantic import Field

    from graylitho_cad.machines.profile_model import Sourced

    _extended_profile_model(monkeypatch, spot_size=(
        Sourced[Annotated[float, Field(gt=0)]] | None,
        Field(None, description="Diameter of the writing spot.")))
    profile = machine_module.profile_from_dict({"spot_size": {"value": 2, "source": "x"}})
    assert profile.values["spot_size"] == 2 and profile.sources["spot_size"] == "x"
    keys = {k.path: k for k in machine_schema.machine_keys()}
    assert keys["spot_size"].type == "{value: number, source}"
    assert keys["spot_size"].bounds == "> 0"
    assert keys["spot_size"].description == "Diameter of the writing spot."
    assert mismatches() == []
    assert machine_schema.undocumented() == []
    with pytest.raises(MachineError, match=r"p\.yaml: spot_size: must be a mapping \{value"):
        machine_module.profile_from_dict({"spot_size": 2}, source="p.yaml")


def test_a_machine_field_without_a_meaning_is_flagged_undocumented(monkeypatch):
    from graylitho_cad.machines.profile_model import Sourced

    _extended_profile_model(monkeypatch, spot_size=(Sourced[float] | None, None))
    assert machine_module.profile_from_dict({"spot_size": {"value": 2, "source": "x"}}).name
    assert "spot_size" in json_schema("machine")["properties"]
    assert mismatches() == []
    assert machine_schema.undocumented() == ["machine: spot_size"]
    assert reference_page() != PAGE.read_text(encoding="utf-8")


def test_a_machine_field_whose_type_the_reference_cannot_name_is_flagged(monkeypatch):
    from pydantic import Field

    _extended_profile_model(monkeypatch, stage=(object, Field(None, description="Stage.")))
    assert machine_schema.undocumented() == ["machine: stage"]


def _admitted(bounds: str, value: int) -> bool:
    """Whether ``value`` keeps the bounds as the reference page states them (">= 1, <= 16",
    "each >= 1, <= 1000000")."""
    ops = {">=": lambda a, b: a >= b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
           "<": lambda a, b: a < b}
    parts = bounds.removeprefix("each ").split(", ")
    return all(ops[op](value, int(limit)) for op, limit in (p.split(" ") for p in parts))


@pytest.mark.parametrize("key, entry", [
    ("bits", lambda n: n), ("max_vertices", lambda n: n), ("frame", lambda n: [n, 1]),
    ("frame", lambda n: [1, n])])
def test_the_stated_machine_bounds_are_what_the_loader_takes(key, entry):
    bounds = {k.path: k for k in machine_schema.machine_keys()}[key].bounds
    assert bounds
    for n in (-1, 0, 1, 2, 3, 4, 5, 8, 15, 16, 17, 64, 999_999, 1_000_000, 1_000_001):
        data = {key: {"value": entry(n), "source": "x"}}
        try:
            machine_module.profile_from_dict(data, source="p.yaml")
            taken = True
        except MachineError:
            taken = False
        assert taken is _admitted(bounds, n), (key, n, bounds)


def test_the_machine_keys_state_units_and_defaults():
    keys = {k.path: k for k in machine_schema.machine_keys()}
    assert keys["bits"].bounds == ">= 1, <= 16" and keys["kind"].default == "dmd"
    assert keys["objectives"].unit == "µm" and keys["irradiance"].unit == "mW/cm²"
    assert keys["mirror"].type == "{value: none | x | y, source}"
    assert keys["min_feature"].type == "{value: length, source}"
    with pytest.raises(MachineError, match=r"bits: 13\.0 must be a whole number of bits, "
                                          r"1\.\.16$"):
        machine_module.profile_from_dict({"bits": {"value": 13.0, "source": "x"}})


@pytest.mark.parametrize("path", sorted(PROFILES.glob("*.yaml")), ids=lambda p: p.name)
def test_the_bundled_machine_profiles_are_valid_against_their_schema(path):
    validator = jsonschema.Draft202012Validator(json_schema("machine"))
    assert [e.message for e in validator.iter_errors(yaml.safe_load(path.read_text()))] == []


@pytest.mark.parametrize("profile, valid", [
    ({"frame": {"value": [1920, 1080], "source": "datasheet p. 2"}}, True),
    ({"frame": {"value": None, "source": ""}}, True),  # a blank: a template
    ({"frame": {"value": [1920, 1080]}}, False),  # a value without a source
    ({"frame": {"value": [1920, 1080], "source": " "}}, False),
    ({"frame": {"value": [0, 1080], "source": "x"}}, False),
    ({"frame": [1920, 1080]}, False),
    ({"bits": {"value": 17, "source": "x"}}, False),
    ({"bits": {"value": 8, "sorce": "x"}}, False),
    ({"mirror": {"value": "z", "source": "x"}}, False),
    ({"formats": {"value": "png", "source": "x"}}, True),
    ({"objectives": {"x5": {"value": "0.8 um", "source": "x"}}, "objective": "x5"}, True),
    ({"objectives": {"x5": {"value": -1, "source": "x"}}}, False),
    ({"psf": {"value": "gaussian 0.4 um", "source": "x"}}, True),
    ({"psf": {"value": "airy 0.4", "source": "x"}}, False),
    ({"kind": "stepper"}, False),
    ({"fram": {"value": [1, 1], "source": "x"}}, False),
])
def test_the_machine_schema_agrees_with_the_loader(profile, valid):
    validator = jsonschema.Draft202012Validator(json_schema("machine"))
    assert (not list(validator.iter_errors(profile))) is valid
    if valid:
        machine_module.profile_from_dict(profile, source="p.yaml")
    else:
        with pytest.raises(MachineError):
            machine_module.profile_from_dict(profile, source="p.yaml")


def test_the_committed_page_is_the_generated_one():
    assert PAGE.read_text(encoding="utf-8") == reference_page(), \
        "regenerate it: graylitho schema -o docs/schema.md --force"


def test_the_page_states_types_units_defaults_and_bounds():
    page = reference_page()
    assert "| `version` | 1 |  | 1 |  | Format version" in page
    assert "| `max_depth` | length | µm | required | > 0 |" in page
    assert "| `antialias` | integer |  | 1 | >= 1, <= 16 |" in page
    assert "| `layout` | {cell, gap, columns, origin, labels} |  | required |" in page
    assert "| `offset` | length or null | µm | none | >= amplitude |" in page


@pytest.mark.parametrize("path", sorted((ROOT / "shapes").glob("*.yaml")), ids=lambda p: p.name)
def test_the_bundled_recipes_are_valid_against_their_schema(path):
    section = "sweep" if path.name.startswith("sweep") else "recipe"
    validator = jsonschema.Draft202012Validator(json_schema(section))
    assert [e.message for e in validator.iter_errors(yaml.safe_load(path.read_text()))] == []


@pytest.mark.parametrize("section", SECTIONS)
def test_every_json_schema_is_a_valid_schema(section):
    jsonschema.Draft202012Validator.check_schema(json_schema(section))


@pytest.mark.parametrize("entry, message", [
    ({"type": "cone", "radius": 5, "height": 2, "radus": 1}, "('radus' was unexpected)"),
    ({"type": "cone", "radius": -5, "height": 2}, "not valid under any of the given schemas"),
    ({"type": "cone", "radius": "5 furlongs", "height": 2}, "not valid"),
    ({"type": "sinusoid", "size": [10, 10], "period": [5, None], "amplitude": "250 nm"}, None),
])
def test_the_shape_schema_checks_names_and_values(entry, message):
    shapes = json_schema("shapes")
    validator = jsonschema.Draft202012Validator({**shapes,
                                                 "$ref": f"#/$defs/shape_{entry['type']}"})
    errors = [e.message for e in validator.iter_errors(entry)]
    assert bool(errors) == bool(list(jsonschema.Draft202012Validator(shapes).iter_errors(entry)))
    if message is None:
        assert errors == []
    else:
        assert errors and message in errors[0]


def test_the_sweep_schema_refuses_a_base_with_at_as_the_loader_does():
    validator = jsonschema.Draft202012Validator(json_schema("sweep"))
    data = yaml.safe_load(SWEEP)
    assert list(validator.iter_errors(data)) == []
    data["base"]["at"] = [1, 2]
    assert list(validator.iter_errors(data))
    with pytest.raises(SweepError, match="'at' is set by the layout"):
        parse_sweep(SWEEP.replace("height: 10}", "height: 10, at: [1, 2]}"))


def test_the_recipe_schema_requires_what_the_loader_requires():
    assert set(json_schema("recipe")["required"]) == {"canvas", "max_depth", "shapes"}
    assert set(json_schema("sweep")["required"]) == {"canvas", "max_depth", "base", "sweep",
                                                     "layout"}


def test_schema_command_prints_json_and_the_page(tmp_path, capsys):
    assert main(["schema", "sweep"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["title"] == "graylitho-cad sweep recipe"
    assert "columns" in printed["properties"]["layout"]["properties"]
    assert main(["schema", "-o", str(tmp_path / "s.md")]) == 0
    assert (tmp_path / "s.md").read_text(encoding="utf-8") == reference_page()
    assert main(["schema", "-o", str(tmp_path / "s.md")]) == 2
    assert "s.md exists; pass --force" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["schema", "machines"])
    assert exit_.value.code == 2 and "invalid choice: 'machines'" in capsys.readouterr().err
    assert main(["schema", "machine"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["title"] == "graylitho-cad machine profile"
    assert set(printed["properties"]) == set(machine_module.known_fields())


@pytest.mark.parametrize("text, message", [
    ("fram: {value: [1, 1], source: x}\n",
     r"p\.yaml, line 1: fram: unknown field 'fram'; did you mean 'frame'\?"),
    ("bits: {value: 8, sorce: x}\n",
     r"p\.yaml, line 1: bits: unknown key 'sorce'; did you mean 'source'\? \(every value"),
    ("objectives:\n  x10: {valeu: 0.5, source: x}\n",
     r"line 2: x10: unknown key 'valeu'; did you mean 'value'\?"),
    ("pixel: {value: 0.5, source: x}\n",
     r"line 1: pixel: unknown field 'pixel'; did you mean objectives: \{NAME: \{value: PIXEL"),
])
def test_machine_keys_misspelt_or_misplaced_are_pointed_to(tmp_path, text, message):
    (tmp_path / "p.yaml").write_text(text)
    with pytest.raises(MachineError, match=message):
        machine_module.load_machine(str(tmp_path / "p.yaml"))


# --- did you mean, across sections --------------------------------------------------------------

SWEEP = """\
canvas: {size: [400, 200], pixel: 0.5}
max_depth: 10
base: {type: cone, radius: 5, height: 10}
sweep:
  params: {radius: [2, 4]}
layout: {cell: [40, 40]}
"""
RECIPE = """\
canvas: {size: [100, 50], pixel: 0.5}
max_depth: 15
shapes:
  - {type: cube, at: [50, 25], size: 5}
"""


@pytest.mark.parametrize("text, message", [
    (SWEEP + "columns: 3\n", r"line 7: unknown key 'columns'; did you mean layout\.columns\?"),
    (SWEEP.replace("layout: {cell: [40, 40]}", "layout: {cell: [40, 40], combine: zip}"),
     r"line 6: layout: unknown key 'combine'; did you mean sweep\.combine\?"),
    (SWEEP.replace("  params:", "  max_depth: 3\n  params:"),
     r"line 5: sweep: unknown key 'max_depth'; did you mean max_depth at the top level\?"),
    (SWEEP.replace("layout: {cell: [40, 40]}", "layout: {cell: [40, 40], labels: {gap: 2}}"),
     r"layout\.labels: unknown key 'gap'; did you mean layout\.gap\?"),
    (SWEEP + "stroke: 2\n", r"unknown key 'stroke'; did you mean layout\.labels\.stroke\?"),
    (SWEEP.replace("layout: {cell: [40, 40]}", "layout: {cel: [40, 40]}"),
     r"layout: unknown key 'cel'; did you mean 'cell'\?"),
])
def test_sweep_keys_in_the_wrong_section_are_pointed_to(text, message):
    with pytest.raises(SweepError, match=message):
        parse_sweep(text, source="s.yaml")


@pytest.mark.parametrize("text, message", [
    (RECIPE + "pixel: 0.5\n", r"line 5: unknown key 'pixel'; did you mean canvas\.pixel\?"),
    (RECIPE + "radius: 3\n", r"unknown key 'radius'; did you mean shapes\[i\]\.radius\?"),
    (RECIPE + "max_dept: 3\n", r"unknown key 'max_dept'; did you mean 'max_depth'\?"),
])
def test_recipe_keys_in_the_wrong_section_are_pointed_to(text, message):
    with pytest.raises(RecipeError, match=message):
        parse_recipe(text, source="r.yaml")


def test_polarity_positive_points_to_tone():
    with pytest.raises(RecipeError, match=r"r\.yaml, line 3: polarity='positive' must be one of "
                                          r"'resist' or 'mold'; for a positive/negative resist "
                                          r"use tone: positive\|negative$"):
        parse_recipe(RECIPE.replace("max_depth: 15\n", "max_depth: 15\npolarity: positive\n"),
                     source="r.yaml")
    with pytest.raises(SweepError, match=r"polarity='negative' must be one of 'resist' or "
                                         r"'mold'; for a positive/negative resist use tone"):
        parse_sweep(SWEEP.replace("  params:", "  polarity: [resist, negative]\n  params:"),
                    source="s.yaml")
    assert parse_recipe(RECIPE + "tone: negative\n").tone == "negative"
    from graylitho_cad import Recipe, Shape

    with pytest.raises(RecipeError, match=r"recipe: polarity='positive' must be one of 'resist' "
                                          r"or 'mold'; for a positive/negative resist pass "
                                          r"tone='positive' or tone='negative'$"):
        Recipe.create(size=(10, 10), pixel=0.5, max_depth=2, polarity="positive",
                      shapes=[Shape.of("cube", size=1, at=(5, 5))])


def test_shapes_sinusoid_gives_offset_one_bound(capsys):
    assert main(["shapes", "sinusoid"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.strip().startswith("offset "))
    assert ">=" not in row and "length or null" in row
    assert "offset : float, >= amplitude" in out
    assert ">= 0" not in out.split("offset :")[1]
    with pytest.raises(Exception, match=r"offset=-1 must be >= amplitude=2"):
        parse_recipe(RECIPE.replace("{type: cube, at: [50, 25], size: 5}",
                                    "{type: sinusoid, at: [50, 25], size: [20, 20], "
                                    "period: [10, 10], amplitude: 2, offset: -1}"))
