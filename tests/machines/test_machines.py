"""Machine profiles: bundled values and their sources, templates, bad profiles, pre-flight."""

from __future__ import annotations

from pathlib import Path

import pytest

from graylitho_cad.cli import main
from graylitho_cad.errors import MachineError
from graylitho_cad.exposure.calibration.response import DoseScale, GrayResponse
from graylitho_cad.machines.preflight import check_limits, limits_broken
from graylitho_cad.machines.profile import known_machines, load_machine

RECIPE = """\
canvas: {size: [40, 30], pixel: 0.25}
max_depth: 10
machine: MACHINE
shapes:
  - {type: cone, at: [20, 15], radius: 10, height: 8}
"""


def test_bundled_profiles():
    assert known_machines() == ["generic-dmd-1080p", "smartprint-uv-x10",
                                "template-contact-aligner", "template-direct-laser-writer",
                                "template-maskless-aligner", "template-projection-stepper-5x"]
    seed = load_machine("smartprint-uv-x10")
    assert seed.frame == (1920, 1080) and seed.pixel == 0.5 and seed.objective == "x10"
    assert seed.bits == 8 and seed.gray_range == (0, 255) and seed.formats == ("tiff",)
    assert seed.dose() == DoseScale(1920.0, 5.0)
    assert seed.response() == GrayResponse(255)  # no table stated: linear
    assert seed.psf() is None and seed.mirror is None
    described = seed.describe()
    for key in ("frame", "bits", "gray_range", "formats", "irradiance", "time"):
        assert described[key]["source"].startswith("seed paper, section")
    assert "1920 mW/cm²" in described["irradiance"]["source"]
    generic = load_machine("generic-dmd-1080p")
    assert generic.frame == (1920, 1080) and generic.pixel is None and generic.bits is None


@pytest.mark.parametrize("name", ["template-direct-laser-writer", "template-maskless-aligner"])
def test_templates_are_refused_until_filled(name, tmp_path):
    profile = load_machine(name)
    assert profile.is_template and "frame" in profile.blanks
    with pytest.raises(MachineError, match=rf"machine {name} is a template: fill in frame, "):
        profile.require_complete()
    (tmp_path / "r.yaml").write_text(RECIPE.replace("MACHINE", name))
    assert main(["render", str(tmp_path / "r.yaml"), "-o", str(tmp_path / "m.tif")]) == 2
    assert not (tmp_path / "m.tif").exists()


def test_filled_template_loads(tmp_path):
    text = Path(load_machine("template-maskless-aligner").file).read_text()
    for key, value in (("frame", "[1024, 768]"), ("WRITE_HEAD", "1.0"), ("bits", "8"),
                       ("gray_range", "[0, 255]"), ("response", "[[0, 0], [128, 0.4], [255, 1]]"),
                       ("formats", "[tiff, png]"), ("mirror", "x"), ("irradiance", "100"),
                       ("time", "2"), ("psf", "gaussian 0.8 um")):
        text = text.replace(f"{key}: {{value: null, source: \"\"}}",
                            f"{key}: {{value: {value}, source: \"datasheet p. 3\"}}")
    path = tmp_path / "mla.yaml"
    path.write_text(text)
    profile = load_machine(str(path))
    profile.require_complete()
    assert profile.frame == (1024, 768) and profile.pixel == 1.0 and profile.mirror == "x"
    assert profile.response().exposure([128]).tolist() == [0.4]
    assert profile.psf().sigma == 0.8


@pytest.mark.parametrize("body, message", [
    ("frame: [1920, 1080]\n", r"p.yaml, line 2: frame: must be a mapping \{value: ..., source"),
    ("frame: {value: [1920, 1080]}\n", r"line 2: frame: the value \[1920, 1080\] has no source"),
    ("fram: {value: [1, 1], source: x}\n", r"line 2: fram: unknown field 'fram'; did you mean "
                                           r"'frame'\?"),
    ("bits: {value: 12.5, source: x}\n", r"bits: 12.5 must be a whole number of bits"),
    ("bits: {value: 8, source: x}\ngray_range: {value: [0, 1023], source: x}\n",
     r"line 3: gray_range: \[0, 1023\] does not fit in 8 bits"),
    ("formats: {value: [jpeg], source: x}\n", r"formats: \['jpeg'\] must be a list of tiff"),
    ("response: {value: [[0, 0], [255, 0.9]], source: x}\n",
     r"machine p: response: gray response: table must run from"),
    ("objectives: {x5: {value: 1, source: x}}\nobjective: x10\n",
     r"line 3: objective: 'x10' is not one of the objectives \(x5\)"),
])
def test_bad_profiles(tmp_path, body, message):
    path = tmp_path / "p.yaml"
    path.write_text("name: p\n" + body)
    with pytest.raises(MachineError, match=message):
        load_machine(str(path))


def test_unknown_machine_in_recipe_names_the_line(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("MACHINE", "smartprint-uv-x01"))
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{recipe}, line 3: machine: unknown machine 'smartprint-uv-x01'; did you mean " \
           f"'smartprint-uv-x10'?" in err


def test_preflight_reports_every_limit_at_once():
    seed = load_machine("smartprint-uv-x10")
    broken = limits_broken(seed, rows=1480, cols=2200, pixel=0.25, bits=16, gray_low=1,
                           gray_high=65535, file_format="png", mirror="x")
    assert len(broken) == 5
    with pytest.raises(MachineError) as caught:
        check_limits(seed, rows=1480, cols=2200, pixel=0.25, bits=16, gray_low=1,
                     gray_high=65535, file_format="png")
    text = str(caught.value)
    assert text.startswith("the mask breaks 5 limits of machine smartprint-uv-x10: ")
    for part in ("2200 x 1480 px, larger than the 1920 x 1080 px frame",
                 "pixel is 0.25 µm, not the 0.5 µm of objective x10",
                 "16-bit levels, the machine takes 8-bit", "gray level 65535 is above",
                 "format png is not accepted (it takes tiff)"):
        assert part in text
    assert limits_broken(seed, rows=1080, cols=1920, pixel=0.5, bits=8, gray_low=1,
                         gray_high=255, file_format="tiff") == []


def test_render_preflight_fails_before_writing(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("MACHINE", "smartprint-uv-x10").replace(
        "max_depth: 10", "max_depth: 10\nbits: 16"))
    out = tmp_path / "m.png"
    assert main(["render", str(recipe), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "breaks 4 limits" in err
    assert "pixel is 0.25 µm" in err and "16-bit" in err and "format png" in err
    assert "gray level 65535 is above" in err
    assert list(tmp_path.iterdir()) == [recipe]


def test_render_for_the_machine_and_machines_command(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("MACHINE", "smartprint-uv-x10").replace("0.25", "0.5"))
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    import json

    sidecar = json.loads((tmp_path / "m.json").read_text())
    assert sidecar["resolved"]["machine"] == "smartprint-uv-x10"
    assert main(["machines"]) == 0
    listing = capsys.readouterr().out
    assert "smartprint-uv-x10" in listing and "1920 x 1080 px" in listing
    assert main(["machines", "smartprint-uv-x10"]) == 0
    shown = capsys.readouterr().out
    assert "objective x10 (in use): 0.5 µm per pixel" in shown
    assert "not stated (left out, not guessed): response, mirror, psf" in shown


def test_python_render_checks_the_machine_name(tmp_path):
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline.render_recipe import render

    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("MACHINE", "nowhere/profile.yaml"))
    with pytest.raises(MachineError, match=r"r.yaml, line 3: machine: machine profile .*"
                                           r"nowhere/profile.yaml does not exist"):
        render(load_recipe(recipe))


def test_sweep_preflight(tmp_path, capsys):
    shapes = Path(__file__).resolve().parents[2] / "shapes"
    profile = tmp_path / "tiny.yaml"
    profile.write_text("name: tiny\nframe: {value: [100, 100], source: test}\n")
    out = tmp_path / "s.tif"
    assert main(["sweep", str(shapes / "sweep-lens-sag.yaml"), "-o", str(out), "--machine",
                 str(profile)]) == 2
    err = capsys.readouterr().err
    assert "s.tif breaks a limit of machine tiny: the mask is " in err
    assert "larger than the 100 x 100 px frame" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


@pytest.mark.parametrize("line, message", [
    ("machine: 5", r"r.yaml, line 3: machine=5: Input should be a valid string"),
    ("machine: ''", r"r.yaml, line 3: machine='': String should have at least 1 character"),
    ("fields: {overlap: -2}", r"r.yaml, line 3: fields.overlap=-2 must be >= 0"),
    ("fields: {overlp: 2}", r"r.yaml, line 3: unknown key 'fields.overlp'"),
])
def test_recipe_keys_are_validated_at_load(line, message):
    from graylitho_cad.design.recipe import parse_recipe
    from graylitho_cad.errors import RecipeError

    text = RECIPE.replace("machine: MACHINE", line)
    with pytest.raises(RecipeError, match=message):
        parse_recipe(text, source="r.yaml")
