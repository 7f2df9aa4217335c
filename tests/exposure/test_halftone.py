"""Halftone binary photomasks: read back as 1-bit TIFF, GDSII (KLayout) and a reduction stepper's
reticle; openings and chrome lines within the minimum feature; and the relief the aligner makes
of them, predicted by a model written here (box average of the openings, a Gaussian blur from
scipy, the linear calibration's closed form), close to the 8-bit mask's."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import tifffile
from scipy import ndimage

from graylitho_cad.cli import main
from graylitho_cad.machines.profile import load_machine

RECIPE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 10
shapes:
  - {type: lens_array, at: [20, 20], lens: {diameter: 9, sag: 3}, pitch: [10, 10],
     count: [3, 3], packing: hex}
  - {type: stairs, at: [46, 20], size: [20, 30], steps: 4, height: 8}
"""
PSF = "gaussian 1.5 um"
SIGMA_PX = 3.0  # 1.5 µm at 0.5 µm pixels


def run(tmp_path, out, *options) -> int:
    recipe = tmp_path / "r.yaml"
    if not recipe.exists():
        recipe.write_text(RECIPE)
    return main(["render", str(recipe), "-o", str(tmp_path / out), "-q", *options])


def gray_mask(tmp_path) -> np.ndarray:
    if not (tmp_path / "gray.tif").exists():
        assert run(tmp_path, "gray.tif") == 0
    return tifffile.imread(tmp_path / "gray.tif")


def runs(line: np.ndarray):
    """(value, length, touches an end) of each run of equal values along a 1-D array."""
    change = np.flatnonzero(np.diff(line.astype(np.int8))) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [line.size]))
    for a, b in zip(starts, stops):
        yield bool(line[a]), int(b - a), a == 0 or b == line.size


def narrowest(binary: np.ndarray) -> tuple[int, int]:
    """The narrowest opening and the narrowest chrome line between openings, address units,
    along every row and column (chrome at the image's edge is not between openings)."""
    opening = chrome = 10 ** 9
    for image in (binary, binary.T):
        for line in image:
            for value, length, edge in runs(line):
                if value:
                    opening = min(opening, length)
                elif not edge:
                    chrome = min(chrome, length)
    return opening, chrome


def relief(exposure: np.ndarray, max_depth: float = 10.0) -> np.ndarray:
    """The linear calibration's relief of an exposure blurred by the aligner (dark outside)."""
    blurred = ndimage.gaussian_filter(exposure, SIGMA_PX, mode="constant", cval=0.0)
    return max_depth * np.clip(blurred, 0.0, 1.0)


@pytest.mark.parametrize("method, options", [
    ("dots", ["--cell", "2um", "--min-feature", "0.25um"]),
    ("diffusion", ["--min-feature", "0.5um"]),
])
def test_halftone_predicts_the_relief_of_the_gray_mask(tmp_path, method, options):
    gray = gray_mask(tmp_path)
    assert run(tmp_path, "chrome.tif", "--halftone", method, *options, "--psf", PSF) == 0
    with tifffile.TiffFile(tmp_path / "chrome.tif") as tif:
        page = tif.pages[0]
        assert page.bitspersample == 1 and page.photometric == tifffile.PHOTOMETRIC.MINISBLACK
        x_resolution = page.tags["XResolution"].value
        binary = page.asarray()
    assert binary.dtype == bool and binary.shape == (4 * gray.shape[0], 4 * gray.shape[1])
    assert 1e4 * x_resolution[1] / x_resolution[0] == pytest.approx(0.125)  # µm a pixel
    fill = binary.reshape(gray.shape[0], 4, gray.shape[1], 4).mean(axis=(1, 3))
    halftone, eight_bit = relief(fill), relief(gray / 255.0)
    rms = float(np.sqrt(np.mean((halftone - eight_bit) ** 2)))
    one_level = 10.0 / 255
    sidecar = json.loads((tmp_path / "chrome.json").read_text())
    prediction = sidecar["prediction"]
    print(f"\n{method}: halftone vs 8-bit RMS {rms:.4f} µm (one level {one_level:.4f} µm), "
          f"max {np.abs(halftone - eight_bit).max():.3f} µm; reported "
          f"{prediction['halftone_vs_gray_mask']}")
    # The same relief as the 8-bit mask within a level and the halftone's own error (here a
    # few levels: the dots' area steps and the diffusion's grain, blurred).
    assert rms < 6 * one_level
    # The sidecar's prediction is the model's: it agrees with the one written here.
    assert prediction["halftone_vs_gray_mask"]["rms_um"] == pytest.approx(rms, abs=0.01)
    assert prediction["one_level_um"] == pytest.approx(one_level, abs=1e-6)
    assert sidecar["image"]["bits"] == 1 and sidecar["halftone"]["method"] == method
    # Open area matches the 8-bit mask's mean exposure.
    assert binary.mean() == pytest.approx((gray / 255.0).mean(), abs=0.01)


@pytest.mark.parametrize("method, options, feature", [
    ("dots", ["--cell", "2um", "--min-feature", "0.8um"], 7),  # 0.8 / 0.125 rounded up
    ("diffusion", ["--min-feature", "0.5um"], 4),
])
def test_openings_and_chrome_lines_respect_the_min_feature(tmp_path, method, options, feature):
    assert run(tmp_path, "m.tif", "--halftone", method, *options) == 0
    binary = tifffile.imread(tmp_path / "m.tif")
    opening, chrome = narrowest(binary)
    assert opening >= feature and chrome >= feature, (opening, chrome)
    sidecar = json.loads((tmp_path / "m.json").read_text())
    if method == "dots":
        # Fill fractions a 2 µm cell cannot take with 0.8 µm rules were clipped and counted.
        assert sidecar["halftone"]["clipped_cells"] > 0
        assert sidecar["halftone"]["clipped_opened"] > 0  # fills above (2 - 0.8)² / 2²
        assert sidecar["halftone"]["fill_error_max"] > 0.1


def test_halftone_gds_read_by_klayout_is_the_bitmap(tmp_path):
    db = pytest.importorskip("klayout.db")
    options = ["--halftone", "dots", "--cell", "2um", "--min-feature", "0.25um"]
    assert run(tmp_path, "m.tif", *options) == 0
    assert run(tmp_path, "m.gds", *options) == 0
    binary = tifffile.imread(tmp_path / "m.tif")
    layout = db.Layout()
    layout.read(str(tmp_path / "m.gds"))
    assert [layout.get_info(i).layer for i in layout.layer_indexes()] == [1]
    region = db.Region(layout.top_cell().begin_shapes_rec(layout.layer_indexes()[0]))
    rows, cols = binary.shape
    area = np.array(region.rasterize(db.Point(0, 0), db.Vector(125, 125), cols, rows))[::-1]
    assert np.array_equal(area > 0.5 * 125 ** 2, binary)
    first = hashlib.sha256((tmp_path / "m.tif").read_bytes()).hexdigest()
    assert run(tmp_path, "m.tif", *options, "--force") == 0
    assert hashlib.sha256((tmp_path / "m.tif").read_bytes()).hexdigest() == first


def filled(name: str, tmp_path: Path, values: dict) -> str:
    text = Path(load_machine(name).file).read_text()
    for key, value in values.items():
        old = f"{key}: {{value: null, source: \"\"}}"
        assert old in text, key
        text = text.replace(old, f"{key}: {{value: {value}, source: \"test\"}}")
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def test_a_5x_stepper_reticle_is_the_wafer_pattern_five_times_larger(tmp_path):
    db = pytest.importorskip("klayout.db")
    common = {"formats": "[gds, tiff]", "max_vertices": 8190, "irradiance": 10, "time": 1,
              "psf": "gaussian 1.5 um"}
    stepper = filled("template-projection-stepper-5x", tmp_path,
                     {**common, "min_feature": 1.25, "address": 0.625})
    contact = filled("template-contact-aligner", tmp_path,
                     {**common, "min_feature": 0.25, "address": 0.125})
    assert run(tmp_path, "reticle.gds", "--halftone", "dots", "--cell", "10um",
               "--machine", stepper) == 0
    assert run(tmp_path, "mask.tif", "--halftone", "dots", "--cell", "2um",
               "--machine", contact) == 0
    binary = tifffile.imread(tmp_path / "mask.tif")
    layout = db.Layout()
    layout.read(str(tmp_path / "reticle.gds"))
    region = db.Region(layout.top_cell().begin_shapes_rec(layout.layer_indexes()[0]))
    rows, cols = binary.shape
    step = round(0.625 / layout.dbu)  # one address unit on the reticle
    area = np.array(region.rasterize(db.Point(0, 0), db.Vector(step, step), cols, rows))[::-1]
    assert np.array_equal(area > 0.5 * step ** 2, binary)  # the same openings, 5x larger
    sidecar = json.loads((tmp_path / "reticle.gds.json").read_text())
    assert sidecar["halftone"]["reduction"] == 5
    assert sidecar["halftone"]["min_feature_um"] == pytest.approx(1.25)
    assert sidecar["halftone"]["on_wafer"]["min_feature_um"] == pytest.approx(0.25)
    assert sidecar["machine"]["name"] == "template-projection-stepper-5x"


@pytest.mark.parametrize("options, message", [
    (["-o", "m.tif", "--cell", "2um"], "--cell, --min-feature and --address describe a halftone "
                                       "mask; give --halftone dots"),
    (["-o", "m.tif", "--halftone", "dots", "--min-feature", "1um"], "halftone dots need "
                                                                    "cell="),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "2um"], "a halftone needs min_feature"),
    (["-o", "m.png", "--halftone", "diffusion", "--min-feature", "1um"],
     "a halftone mask is written as .tif (1-bit), .gds or .dxf, not .png"),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "0.7um", "--min-feature", "0.2um"],
     "cell=0.7 µm must be a whole number of design pixels (0.5 µm)"),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "2um", "--min-feature", "0.2um",
      "--address", "0.3um"], "address=0.3 µm must divide the design pixel 0.5 µm"),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "2um", "--min-feature", "0.2um",
      "--depth", "d.tif"], "--depth does not apply to a halftone mask"),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "2um", "--min-feature", "fast"],
     "--min-feature fast: "),
    (["-o", "m.tif", "--halftone", "dots", "--cell", "2um", "--machine",
      "template-contact-aligner"], "machine template-contact-aligner is a template: fill in"),
])
def test_bad_halftone_requests_are_one_sentence(tmp_path, capsys, options, message):
    (tmp_path / "r.yaml").write_text(RECIPE)
    args = ["render", str(tmp_path / "r.yaml"), *options]
    args[args.index("-o") + 1] = str(tmp_path / args[args.index("-o") + 1])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not list(tmp_path.glob("m.*"))


def test_correct_chooses_the_fill_factors_for_the_blurred_relief(tmp_path):
    options = ["--halftone", "diffusion", "--min-feature", "0.5um", "--psf", PSF]
    assert run(tmp_path, "plain.tif", *options) == 0
    assert run(tmp_path, "corrected.tif", *options, "--correct") == 0
    design = None
    errors = {}
    for name in ("plain", "corrected"):
        binary = tifffile.imread(tmp_path / f"{name}.tif")
        fill = binary.reshape(80, 4, 120, 4).mean(axis=(1, 3))
        if design is None:
            assert run(tmp_path, "d.tif", "--depth", str(tmp_path / "depth.tif")) == 0
            design = tifffile.imread(tmp_path / "depth.tif")
        errors[name] = float(np.sqrt(np.mean((relief(fill) - design) ** 2)))
    print(f"\nhalftone relief RMS against the design: {errors}")
    assert errors["corrected"] < 0.98 * errors["plain"]  # light cannot go below 0 at steps
    side = json.loads((tmp_path / "corrected.json").read_text())
    assert "proximity-corrected" in side["halftone"]["source_levels"]


def test_simulate_predicts_a_1_bit_mask_on_its_own_grid(tmp_path):
    options = ["--halftone", "dots", "--cell", "2um", "--min-feature", "0.25um"]
    assert run(tmp_path, "chrome.tif", *options) == 0
    assert main(["simulate", str(tmp_path / "chrome.tif"), "--calibration", "linear",
                 "--max-depth", "10", "--psf", PSF, "-o", str(tmp_path / "pred.tif"),
                 "-q"]) == 0
    predicted = tifffile.imread(tmp_path / "pred.tif")
    binary = tifffile.imread(tmp_path / "chrome.tif")
    assert predicted.shape == binary.shape  # on the mask's 0.125 µm address grid
    coarse = predicted.reshape(80, 4, 120, 4).mean(axis=(1, 3))
    fill = binary.reshape(80, 4, 120, 4).mean(axis=(1, 3))
    # Blurring the openings on their own grid and averaging is averaging, then blurring, to
    # within half a gray level (10 µm / 255 / 2; the kernels are sampled on different grids).
    assert float(np.sqrt(np.mean((coarse - relief(fill)) ** 2))) < 0.5 * 10 / 255
    # The recipe's grid is not the mask's: compared with the design in render's sidecar.
    assert main(["simulate", str(tmp_path / "chrome.tif"), "--recipe", str(tmp_path / "r.yaml"),
                 "-o", str(tmp_path / "p2.tif")]) == 2


def test_halftone_dxf_read_by_ezdxf_is_the_bitmap(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    options = ["--halftone", "dots", "--cell", "2um", "--min-feature", "0.5um"]
    assert run(tmp_path, "m.tif", *options) == 0
    assert run(tmp_path, "m.dxf", *options) == 0
    binary = tifffile.imread(tmp_path / "m.tif")
    rows, cols = binary.shape
    count = np.zeros(binary.shape, np.int64)
    doc = ezdxf.readfile(str(tmp_path / "m.dxf"))
    assert {e.dxf.layer for e in doc.modelspace()} == {"1"}
    for entity in doc.modelspace():
        points = np.rint(np.array([(x, y) for x, y in entity.get_points("xy")]) / 0.125)
        toggle = np.zeros((rows, cols + 1), np.int64)  # even-odd over vertical edges
        for (x0, y0), (x1, y1) in zip(points, np.roll(points, -1, axis=0)):
            if x0 == x1 and y0 != y1:
                lo, hi = sorted((int(y0), int(y1)))
                toggle[rows - hi:rows - lo, int(x0)] ^= 1
        count += np.cumsum(toggle, axis=1)[:, :cols] % 2
    assert np.array_equal(count, binary.astype(np.int64))


@pytest.mark.parametrize("per_pixel, per_cell", [(4, 4), (4, 6), (4, 3), (3, 8), (6, 2)])
def test_diffusion_elements_and_fills_are_the_block_means_of_the_address_grid(per_pixel,
                                                                               per_cell):
    """The elements' mean exposure and the pixels' open fraction, read from the coarse grids,
    are (to the bit) the block means of the address grid filled out in memory, partial blocks
    at the right and bottom edges averaged over their part."""
    from graylitho_cad.exposure.halftone.kernels import element_means, pixel_fill

    def block_means(fine, n):
        rows, cols = fine.shape
        out = np.empty((-(-rows // n), -(-cols // n)))
        for i in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[i, j] = fine[i * n:(i + 1) * n, j * n:(j + 1) * n].astype(np.float64).mean()
        return out

    rng = np.random.default_rng(3)
    exposure = (rng.integers(0, 256, (13, 17)) / 255).astype(np.float32)
    shape = (13 * per_pixel, 17 * per_pixel)
    fine = np.repeat(np.repeat(exposure, per_pixel, 0), per_pixel, 1)
    assert element_means(exposure, per_pixel, per_cell, *shape).tobytes() == \
        block_means(fine, per_cell).tobytes()
    index = rng.integers(0, 2, (-(-shape[0] // per_cell), -(-shape[1] // per_cell)))
    binary = np.repeat(np.repeat(index, per_cell, 0), per_cell, 1)[:shape[0], :shape[1]]
    assert pixel_fill(index, per_cell, per_pixel, *shape).tobytes() == \
        block_means(binary, per_pixel).tobytes()
