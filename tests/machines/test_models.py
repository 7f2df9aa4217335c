"""Machine profiles and point spreads as models: what they accept agrees with their JSON Schemas
(checked by jsonschema, an independent validator), errors name the line of the key in
multi-line YAML, and a profile describes exactly the values and sources its file states."""

from __future__ import annotations

import math

import jsonschema
import numpy as np
import pydantic
import pytest
import tifffile
import yaml

from graylitho_cad.cli.schema import json_schema
from graylitho_cad.errors import CalibrationError, MachineError
from graylitho_cad.exposure.psf.spread import parse_psf
from graylitho_cad.machines.profile import (
    BUNDLED_DIR,
    VALUE_KEYS,
    load_machine,
    profile_from_dict,
)
from graylitho_cad.machines.profile_model import ProfileModel


def line_of(text: str, key: str) -> int:
    """The 1-based line on which ``key:`` is first written."""
    return next(i for i, line in enumerate(text.splitlines(), 1)
                if line.strip().startswith(f"{key}:"))


# --- machine profiles --------------------------------------------------------------------------


@pytest.mark.parametrize("path", sorted(BUNDLED_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_a_profile_describes_the_values_and_sources_its_file_states(path):
    written = yaml.safe_load(path.read_text(encoding="utf-8"))
    described = load_machine(str(path)).describe()
    stated = {key: entry for key, entry in written.items() if key in VALUE_KEYS
              and entry["value"] not in (None, "", [])}
    assert {k: v for k, v in described.items() if k in VALUE_KEYS} == \
        {k: {"value": e["value"], "source": e["source"].strip()} for k, e in stated.items()}
    pixels = {name: e["value"] for name, e in (written.get("objectives") or {}).items()
              if e["value"] not in (None, "", [])}
    assert {k: v["pixel_um"] for k, v in described.get("objectives", {}).items()} == pixels


@pytest.mark.parametrize("text, key, message", [
    ("name: p\nbits:\n  value: 8\n  sorce: datasheet\n", "bits",
     "bits: unknown key 'sorce'; did you mean 'source'? (every value is a mapping"),
    ("name: p\nkind: dmd\nmirror:\n  value: z\n  source: datasheet\n", "mirror",
     "mirror: 'z' must be none, x or y"),
    ("name: p\nobjectives:\n  x5:\n    value: 1\n    source: a\n  x20:\n    value: -2\n"
     "    source: b\n", "x20", "x20: -2 must be a number > 0"),
    ("name: p\nframe:\n  value: [1, 1]\n  source: a\nrotate: fast\n", "rotate",
     "rotate: unknown field 'rotate'"),
    ("name: p\nbits:\n  value: 4\n  source: a\ngray_range:\n  value: [0, 16]\n  source: a\n",
     "gray_range", "gray_range: [0, 16] does not fit in 4 bits"),
])
def test_profile_errors_name_the_line_of_their_key_in_multi_line_yaml(tmp_path, text, key,
                                                                      message):
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MachineError) as raised:
        load_machine(str(path))
    assert str(raised.value).startswith(f"{path}, line {line_of(text, key)}: {message}")


def test_the_profile_model_is_frozen():
    model = ProfileModel.model_validate({"bits": {"value": 8, "source": "datasheet"}})
    assert model.bits is not None and model.bits.value == 8
    with pytest.raises(pydantic.ValidationError):
        model.bits.value = 16  # type: ignore[misc]
    with pytest.raises(pydantic.ValidationError):
        model.kind = "laser-writer"  # type: ignore[misc]


@pytest.mark.parametrize("entry, valid", [
    ({"frame": {"value": [1920, 1080], "source": "s"}}, True),
    ({"frame": {"value": [1_000_001, 1080], "source": "s"}}, False),
    ({"frame": {"value": [0, 1080], "source": "s"}}, False),
    ({"frame": None}, False),  # a key without an entry is not a blank
    ({"bits": {"value": "", "source": ""}}, True),  # a blank
    ({"bits": {"value": True, "source": "s"}}, False),
    ({"formats": {"value": ["tiff", "gds"], "source": "s"}}, True),
    ({"formats": {"value": ["TIFF"], "source": "s"}}, False),
    ({"irradiance": {"value": 0, "source": "s"}}, False),
    ({"reduction": {"value": 5, "source": "s"}}, True),
    ({"reduction": {"value": 0.5, "source": "s"}}, False),
    ({"max_vertices": {"value": 3, "source": "s"}}, False),
    ({"layer_names": {"value": "GRAY_{level:03d}", "source": "s"}}, True),
    ({"layer_names": {"value": " ", "source": "s"}}, False),
    ({"min_feature": {"value": "250 nm", "source": "s"}}, True),
    ({"psf": {"value": {"kind": "lorentzian", "gamma": 1, "radius": 4}, "source": "s"}}, True),
    ({"psf": {"value": {"kind": "lorentzian", "gamma": 1}, "source": "s"}}, False),
    ({"objectives": {}}, False),
    ({"objectives": None}, True),
])
def test_the_machine_schema_and_the_model_take_the_same_entries(entry, valid):
    validator = jsonschema.Draft202012Validator(json_schema("machine"))
    assert (not list(validator.iter_errors(entry))) is valid
    if valid:
        profile_from_dict(entry, source="p.yaml")
    else:
        with pytest.raises(MachineError):
            profile_from_dict(entry, source="p.yaml")


# --- point spreads ------------------------------------------------------------------------------


@pytest.mark.parametrize("spec, valid", [
    ("gaussian 1.5 um", True),
    (" gaussian 500 nm ", True),
    ("gaussian", False),
    ("lorentzian 1 um", False),
    ({"kind": "gaussian", "sigma": "0.4 um"}, True),
    ({"kind": "gaussian", "sigma": 0}, False),
    ({"kind": "gaussian", "sigma": 1, "gamma": 1}, False),
    ({"kind": "lorentzian", "gamma": 0.5, "radius": "6 um"}, True),
    ({"kind": "lorentzian", "radius": 6}, False),
    ({"kind": "image", "file": "k.tif", "pixel": 0.25}, True),
    ({"kind": "image", "file": "k.tif"}, False),
    ({"kind": "sum", "terms": [{"weight": 0.8, "kind": "gaussian", "sigma": 1},
                               {"weight": 0.2, "kind": "image", "file": "k.tif", "pixel": 1}]},
     True),
    ({"kind": "sum", "terms": []}, False),
    ({"kind": "sum", "terms": [{"kind": "gaussian", "sigma": 1}]}, False),
    ({"kind": "sum", "terms": [{"weight": 1, "kind": "sum", "terms": []}]}, False),
    ({"kind": "sum", "terms": [{"weight": -1, "kind": "gaussian", "sigma": 1}]}, False),
    ({"kind": "airy", "radius": 1}, False),
    (5, False),
])
def test_the_psf_schema_and_the_models_take_the_same_specs(tmp_path, spec, valid):
    tifffile.imwrite(tmp_path / "k.tif", np.ones((3, 3), np.float32))
    validator = jsonschema.Draft202012Validator(json_schema("psf"))
    assert (not list(validator.iter_errors(spec))) is valid
    recipe = jsonschema.Draft202012Validator(json_schema("recipe"))
    recipe_errors = [e for e in recipe.iter_errors({"psf": spec}) if e.path and e.path[0] == "psf"]
    assert (not recipe_errors) is valid
    if valid:
        parse_psf(spec, base_dir=tmp_path)
    else:
        with pytest.raises(CalibrationError):
            parse_psf(spec, base_dir=tmp_path)


def test_the_shorthand_and_the_mapping_are_the_same_gaussian():
    short, mapping = parse_psf("gaussian 1.5 um"), parse_psf({"kind": "gaussian", "sigma": 1.5})
    assert short == mapping and short.sigma == 1.5
    k = short.kernel(0.5)
    r = (k.shape[0] - 1) // 2
    # Each row's share is the Gaussian integrated over that row of pixels, 0.5 µm high.
    edges = [math.erf((i - 0.5) * 0.5 / (1.5 * math.sqrt(2))) for i in range(-r, r + 2)]
    rows = np.diff(edges) / (edges[-1] - edges[0])
    assert np.allclose(k.sum(axis=1), rows, atol=1e-12)


def test_a_sum_keeps_its_weights_and_terms():
    psf = parse_psf({"kind": "sum", "terms": [
        {"weight": 3, "kind": "gaussian", "sigma": "1 um"},
        {"weight": 1, "kind": "lorentzian", "gamma": 0.5, "radius": 2}]})
    (w1, g), (w2, lo) = psf.terms
    assert (w1, w2) == (3.0, 1.0) and g.sigma == 1.0 and (lo.gamma, lo.radius) == (0.5, 2.0)
    assert psf.describe() == {"kind": "sum", "terms": [
        {"weight": 3.0, "kind": "gaussian", "sigma": 1.0},
        {"weight": 1.0, "kind": "lorentzian", "gamma": 0.5, "radius": 2.0}]}


@pytest.mark.parametrize("text", [
    "psf:\n  value:\n    kind: sum\n    terms:\n      - weight: 1\n        kind: sum\n"
    "        terms: []\n  source: s\n",
])
def test_a_profile_psf_is_refused_in_the_psf_models_words(tmp_path, text):
    path = tmp_path / "p.yaml"
    path.write_text("name: p\n" + text, encoding="utf-8")
    with pytest.raises(MachineError, match=r"^machine p: psf\.terms\[0\]: a sum cannot hold "
                                           r"another sum$"):
        load_machine(str(path))


@pytest.mark.parametrize("kind", [[], {}, ["gaussian"]])
def test_a_kind_that_is_not_a_name_is_one_sentence(kind):
    # The hand check looked the kind up in a dict and raised TypeError (unhashable) for these.
    with pytest.raises(CalibrationError, match=r"^psf: kind=.* must be one of gaussian, "
                                               r"lorentzian, sum, image$"):
        parse_psf({"kind": kind, "sigma": 1})
