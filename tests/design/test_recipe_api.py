"""The typed Python surface of a recipe: one property per render option, read from the validated
model, and Recipe.create's keyword options, the recipe's top-level keys by name."""

from __future__ import annotations

import typing

import pytest

from graylitho_cad import Recipe, shapes
from graylitho_cad.design.recipe import FieldsInput, RecipeOptions, RenderOptions, Settings
from graylitho_cad.errors import RecipeError

CUBE = shapes.cube(size=(4, 4, 3), at=(10, 5))
#: Every option set to something other than its default (no machine: no file to read).
GIVEN = {"description": "typed", "polarity": "mold", "tone": "negative", "mirror": "x",
         "antialias": 2, "calibration": "linear", "levels": 16, "clip": True,
         "dither": "floyd-steinberg", "bits": 16, "tolerance": "20 nm",
         "psf": "gaussian 1.5 um", "correction": True, "fields": {"overlap": 2}}


def create(**options) -> Recipe:
    return Recipe.create(size=(20, 10), pixel=1, max_depth="5 um", shapes=[CUBE], **options)


def test_every_render_option_is_a_property_of_settings():
    options = set(RenderOptions.model_fields) - {"canvas"}  # the canvas is the Canvas itself
    properties = {name for name, value in vars(Settings).items() if isinstance(value, property)}
    assert properties == options | {"g_max"}


def test_the_properties_read_the_validated_options():
    recipe = create(**GIVEN)
    expected = {"version": 1, "description": "typed", "max_depth": 5.0, "polarity": "mold",
                "tone": "negative", "mirror": "x", "antialias": 2, "calibration": "linear",
                "levels": 16, "clip": True, "dither": "floyd-steinberg", "bits": 16,
                "g_max": 65535, "tolerance": 0.02, "psf": "gaussian 1.5 um", "correction": True,
                "machine": None}
    assert {name: getattr(recipe, name) for name in expected} == expected
    assert recipe.fields is not None and recipe.fields.overlap == 2.0 and \
        recipe.fields.blend == "linear"
    assert create().polarity == "resist" and create().g_max == 255 and create().fields is None
    with pytest.raises(AttributeError, match="no attribute 'polarty'"):
        _ = recipe.polarty  # type: ignore[attr-defined]


def test_the_keyword_options_are_the_recipe_keys():
    assert set(RecipeOptions.__annotations__) == \
        set(RenderOptions.model_fields) - {"canvas", "max_depth"}
    assert RecipeOptions.__required_keys__ == frozenset()
    assert set(FieldsInput.__annotations__) == set(
        typing.get_type_hints(RenderOptions)["fields"].__args__[0].model_fields)
    for name in ("polarity", "tone", "mirror", "dither", "bits"):
        assert typing.get_args(typing.get_type_hints(RecipeOptions)[name]) == \
            typing.get_args(RenderOptions.model_fields[name].annotation), name


def test_only_the_options_given_are_recorded_as_given():
    recipe = create(polarity="mold")
    assert recipe.raw == {"canvas": {"size": [20, 10], "pixel": 1}, "max_depth": "5 um",
                          "shapes": [CUBE.to_dict()], "polarity": "mold"}


@pytest.mark.parametrize(("options", "message"), [
    ({"polarity": "positive"}, "recipe: polarity='positive' must be one of 'resist' or 'mold'; "
                               "for a positive/negative resist pass tone='positive' or "
                               "tone='negative'"),
    ({"antialias": True}, "recipe: antialias=True must be a whole number"),
    ({"levels": 1}, "recipe: levels=1 must be >= 2"),
    ({"polarty": "mold"}, "recipe: unknown key 'polarty'; did you mean 'polarity'?"),
])
def test_bad_options_get_the_yaml_messages(options, message):
    with pytest.raises(RecipeError) as caught:
        create(**options)
    assert str(caught.value).startswith(message)
