"""The machine's gray response measured on the chip: response cells, the fit, the closed loop.

The judge is an independent model written here: a hidden DMD response e(g) = (g / 255) ** 1.3,
a Gaussian point spread (scipy's filter on the pixel grid, dark outside the canvas) and a hidden
contrast curve of exposure. The chip is exposed through it, "scanned" (levelled off by a tilted
plane and an offset, with noise), and the corrected masks are exposed through it again.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import tifffile
from scipy.ndimage import gaussian_filter

from graylitho_cad.cli import main
from graylitho_cad.errors import CalibrationError
from graylitho_cad.exposure.calibration.chip import make_chip, response_manifest_text
from graylitho_cad.exposure.calibration.response_fit import fit_response

SIGMA = 1.5
PIXEL = 1.0


def f_hidden(exposure):
    """The resist's hidden contrast curve: threshold at 8 % exposure, saturating to 14 µm."""
    e = np.asarray(exposure, dtype=np.float64)
    return np.where(e > 0.08, 14.0 * (1.0 - np.exp(-(e - 0.08) / 0.5)), 0.0)


def expose(gray, gamma):
    """Developed depth (µm) of a mask through the hidden machine and resist."""
    e = (np.asarray(gray, dtype=np.float64) / 255.0) ** gamma
    return f_hidden(gaussian_filter(e, SIGMA / PIXEL, mode="constant", truncate=5.0))


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------------------ the cells

def test_response_cells_hold_their_coverage():
    chip = make_chip(levels=[50, 100, 150], size=10, gap=4, pixel=1.0, canvas=(120, 60),
                     response=[200, 100])
    assert [c.id for c in chip.cells] == list(range(4, 10))
    assert [(c.gray, c.coverage) for c in chip.cells] == [
        (100, 0.25), (100, 0.5), (100, 0.75), (200, 0.25), (200, 0.5), (200, 0.75)]
    height = chip.canvas[1]
    for cell in chip.cells:
        r0 = int(round(height - cell.y - cell.size / 2))
        c0 = int(round(cell.x - cell.size / 2))
        block = chip.image[r0:r0 + 10, c0:c0 + 10]
        assert set(np.unique(block).tolist()) == {0, cell.gray}
        # Every 2 x 2 tile has the same number of lit pixels: 1, 2 or 3 of 4.
        tiles = (block == cell.gray).reshape(5, 2, 5, 2).sum(axis=(1, 3))
        assert np.all(tiles == round(4 * cell.coverage)), cell
        # A checkerboard's lit neighbours touch by corners only: finest pattern.
        if cell.coverage == 0.5:
            lit = block == cell.gray
            assert not np.any(lit[:, 1:] & lit[:, :-1]) and not np.any(lit[1:] & lit[:-1])
        # Nothing else lit within a gap of it.
        ring = chip.image[r0 - 2:r0 + 12, c0 - 2:c0 + 12].copy()
        ring[2:12, 2:12] = 0
        assert not ring.any()
    lines = response_manifest_text(chip).splitlines()
    assert lines[0] == "id,gray,coverage,x_um,y_um,size_um,depth_um"
    assert lines[1].startswith("4,100,0.25,") and lines[1].endswith(",10,")
    # Without response cells there are none (and only the squares and the mark are lit).
    plain = make_chip(levels=[50, 100, 150], size=10, gap=4, pixel=1.0, canvas=(120, 60))
    assert plain.cells == [] and set(np.unique(plain.image).tolist()) == {0, 50, 100, 150, 255}
    # With them, the default squares span the whole range (the cells are read against them).
    assert make_chip(count=5, response=[255]).squares[-1].gray == 255


@pytest.mark.parametrize("response, message", [
    ([100, 100], "chip: response level 100 is given twice; response levels must be distinct"),
    ([0], r"chip: response level 0 is outside 1\.\.255"),
])
def test_response_cell_errors(response, message):
    with pytest.raises(CalibrationError, match=message):
        make_chip(count=3, response=response)


# -------------------------------------------------------------------------------- the fit

def chip_points(response, *, noise=0.0, seed=0):
    """Depths of squares and cells through ``response`` and the hidden curve, no blur needed
    (a pattern finer than the spread is its mean exposure)."""
    rng = np.random.default_rng(seed)
    sg = np.arange(5, 256, 10)
    cg = np.repeat([80, 105, 130, 155, 180, 205, 230, 255], 3)
    cc = np.tile([0.25, 0.5, 0.75], 8)
    sd = f_hidden(response(sg)) + rng.normal(0, noise, sg.size)
    cd = f_hidden(cc * response(cg)) + rng.normal(0, noise, cg.size)
    return sg, sd, cg, cc, cd


@pytest.mark.parametrize("name, response", [
    ("gamma 1.3", lambda g: (np.asarray(g) / 255.0) ** 1.3),
    ("gamma 0.8", lambda g: (np.asarray(g) / 255.0) ** 0.8),
    ("linear", lambda g: np.asarray(g) / 255.0),
    ("s-shaped", lambda g: 3 * (np.asarray(g) / 255.0) ** 2 - 2 * (np.asarray(g) / 255.0) ** 3),
])
def test_fit_recovers_the_response(name, response):
    g = np.arange(256)
    for noise in (0.0, 0.02):
        fit = fit_response(*chip_points(response, noise=noise, seed=4), g_max=255)
        error = fit.response.exposure(g) - response(g)
        # Above the levels no cell can inform (their exposure under the threshold)...
        assert np.abs(error[40:]).max() < 0.02, (name, noise, np.abs(error[40:]).max())
        # ... and below them the table stays a monotone bridge from 0.
        assert np.abs(error).max() < 0.05, (name, noise)
        assert np.all(np.diff(fit.response.levels()) >= 0)
        assert fit.used >= 18
    table = fit.table()
    assert table[0] == [0, 0.0] and table[-1] == [255, 1.0]


def test_fit_gamma_summary():
    fit = fit_response(*chip_points(lambda g: (np.asarray(g) / 255.0) ** 1.3), g_max=255)
    assert fit.gamma == pytest.approx(1.3, abs=0.03)
    assert fit.rms < 1e-3


def test_fit_needs_readable_cells():
    sg, sd, cg, cc, cd = chip_points(lambda g: np.asarray(g) / 255.0)
    with pytest.raises(CalibrationError, match="gray response: only 1 of 2 response cells "
                                               "developed a depth within the range of the "
                                               "uniform squares"):
        fit_response(sg, sd, cg[:2], cc[:2], cd[:2])
    with pytest.raises(CalibrationError, match="gray response: 2 of 2 uniform squares have a "
                                               "depth"):
        fit_response(sg[:2], sd[:2], cg, cc, cd)


# ------------------------------------------------------------------------- the closed loop

LENS = """\
canvas: {size: [64, 64], pixel: 1}
max_depth: 8
calibration: cal.yaml
shapes:
  - type: lens_array
    at: [32, 32]
    lens: {diameter: 30, sag: 6}
    pitch: [32, 32]
    count: [2, 2]
"""
BASE = """\
name: test-dmd
kind: dmd
objective: x1
frame: {value: [400, 400], source: "test frame"}
objectives:
  x1: {value: 1.0, source: "test objective"}
bits: {value: 8, source: "test"}
gray_range: {value: [0, 255], source: "test"}
psf: {value: "gaussian 1.5 um", source: "a fit of the test spread"}
"""


def loop(folder: Path, gamma: float, measured: bool, capsys) -> tuple[float, str]:
    """design -> chip -> scan -> (response fit) -> corrected lens array -> its RMS error (µm)
    through the hidden model, and the render's stderr."""
    folder.mkdir()
    os.chdir(folder)
    assert run(["chip", "-o", "chip.tif", "--canvas", 300, 250, "--count", 26, "--size", 20,
                "--gap", 10, "--pixel", 1, "--g-max", 255, "--response", "80:255"],
               capsys)[0] == 0
    depth = expose(tifffile.imread("chip.tif"), gamma)
    rows, cols = depth.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    noise = np.random.default_rng(3).normal(0, 0.01, depth.shape)
    from graylitho_cad.io.tiff import write_tiff

    write_tiff("scan.tif", (-depth + 0.3 + 1e-3 * xx - 5e-4 * yy + noise).astype(np.float32),
               pixel=PIXEL)
    # The lab measures each square's depth at its centre and fills in the manifest.
    lines = Path("chip.csv").read_text().splitlines()
    filled = [lines[0]]
    for line in lines[1:]:
        ident, gray, x, y, size, _ = line.split(",")
        r, c = int(rows - float(y)), int(float(x))
        filled.append(f"{ident},{gray},{x},{y},{size},{depth[r - 3:r + 3, c - 3:c + 3].mean():.4f}")
    Path("filled.csv").write_text("\n".join(filled) + "\n")
    assert run(["calibrate", "filled.csv", "-o", "cal.yaml"], capsys)[0] == 0
    Path("base.yaml").write_text(BASE)
    machine = "base.yaml"
    if measured:
        code, out, err = run(["response", "scan.tif", "--chip", "chip.tif", "--machine",
                              "base.yaml", "-o", "measured.yaml"], capsys)
        assert code == 0, err
        assert "response: e(g) fitted from " in out and "wrote measured.yaml" in out
        machine = "measured.yaml"
    Path("lens.yaml").write_text(LENS)
    code, _, err = run(["render", "lens.yaml", "-o", "lens.tif", "--depth", "design.tif",
                        "--correct", "--machine", machine], capsys)
    assert code == 0, err
    got = expose(tifffile.imread("lens.tif"), gamma)
    design = tifffile.imread("design.tif")
    return float(np.sqrt(np.mean((got - design) ** 2))), err


@pytest.mark.slow
def test_closed_loop_with_a_hidden_gamma(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    reference, _ = loop(tmp_path / "linear", 1.0, False, capsys)   # the machine is linear
    assumed, warned = loop(tmp_path / "assumed", 1.3, False, capsys)
    measured, quiet = loop(tmp_path / "measured", 1.3, True, capsys)
    # Measured: reference 0.141 µm, gamma 1.3 assumed linear 0.446 µm, measured 0.141 µm.
    assert measured <= reference + 0.1
    assert measured <= reference + 0.01
    assert assumed > reference + 0.1  # what the measurement fixes
    # While the response is unmeasured, --correct says so in one line; once measured, not.
    warning = [line for line in warned.splitlines() if "gray response is not measured" in line]
    assert len(warning) == 1 and warning[0].startswith("graylitho: warning: ")
    assert "gray response is not measured" not in quiet

    from graylitho_cad.machines.profile import load_machine

    profile = load_machine(str(tmp_path / "measured" / "measured.yaml"))
    assert profile.name == "test-dmd" and profile.psf() is not None
    source = profile.sources["response"]
    assert "chip scan scan.tif (sha256 " in source and "of chip.tif" in source
    g = np.arange(256)
    error = profile.response(255).exposure(g) - (g / 255.0) ** 1.3
    assert np.abs(error[40:]).max() < 0.01 and np.abs(error).max() < 0.03


def test_response_command_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(["chip", "-o", "plain.tif", "--canvas", 200, 100, "--count", 4, "--size", 20,
                "--gap", 10, "--pixel", 1, "--g-max", 255], capsys)[0] == 0
    from graylitho_cad.io.tiff import write_tiff

    write_tiff("scan.tif", np.zeros((100, 200), dtype=np.float32), pixel=1.0)
    code, _, err = run(["response", "scan.tif", "--chip", "plain.tif", "-o", "m.yaml"], capsys)
    assert code == 2 and "plain.response.csv does not exist: the chip has no response cells" \
        in err and err.count("\n") == 1
    assert run(["chip", "-o", "c.tif", "--canvas", 300, 100, "--count", 4, "--size", 20,
                "--gap", 10, "--pixel", 1, "--g-max", 255, "--response", "200,255"],
               capsys)[0] == 0
    assert Path("c.response.csv").read_text().count("\n") == 7
    write_tiff("flat.tif", np.zeros((100, 300), dtype=np.float32), pixel=1.0)
    code, _, err = run(["response", "flat.tif", "--chip", "c.tif", "-o", "m.yaml"], capsys)
    assert code == 2 and "gray response: the uniform squares do not develop rising depths" in err
    assert not Path("m.yaml").exists()
    Path("m.yaml").write_text("kept")
    code, _, err = run(["response", "flat.tif", "--chip", "c.tif", "-o", "m.yaml"], capsys)
    assert code == 2 and "--force" in err and Path("m.yaml").read_text() == "kept"


def test_machine_chip_with_response_cells(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["chip", "--machine", "smartprint-uv-x10", "-o", "c.tif", "--count",
                          12, "--size", 60, "--gap", 15, "--response", "64:255"], capsys)
    assert code == 0, err
    assert "24 response cells" in out and "c.response.csv" in out
    assert not Path("c_1.tif").exists() and Path("c.response.csv").exists()
    image = tifffile.imread("c.tif")
    assert image.shape == (1080, 1920)
    import json

    sidecar = json.loads(Path("c.json").read_text())
    assert len(sidecar["response_cells"]) == 24
    assert sidecar["response_manifest_file"] == "c.response.csv"
    code, _, err = run(["chip", "--machine", "smartprint-uv-x10", "-o", "d.tif",
                        "--response", "1:255", "--size", 100, "--force"], capsys)
    assert code == 2 and "response cells do not fit in one frame" in err


def test_chip_with_response_cells_as_the_readme_writes_it(tmp_path, capsys, monkeypatch):
    """``graylitho chip --response 80:255 -o chip.tif``: without --size the squares shrink to
    the largest multiple of 10 µm whose grid holds the 50 squares, the 24 cells and the mark in
    one 960 x 540 µm frame: (960 - 20) // (s + 20) columns by (540 - 20) // (s + 20) rows, 91
    cells at 50 µm, 66 at 60 µm."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run(["chip", "--response", "80:255", "-o", "chip.tif"], capsys)
    assert code == 0, err
    assert "squares of 50 µm" in out
    assert Path("chip.response.csv").exists()


def test_response_from_filled_manifests(tmp_path, capsys, monkeypatch):
    """A lab with a stylus profilometer fills in depth_um of both manifests instead."""
    monkeypatch.chdir(tmp_path)
    assert run(["chip", "-o", "chip.tif", "--canvas", 300, 250, "--count", 26, "--size", 20,
                "--gap", 10, "--pixel", 1, "--g-max", 255, "--response", "80:255"],
               capsys)[0] == 0
    depth = expose(tifffile.imread("chip.tif"), 1.3)
    rows = depth.shape[0]
    for name in ("chip.csv", "chip.response.csv"):
        lines = Path(name).read_text().splitlines()
        out = [lines[0]]
        for line in lines[1:]:
            cells = line.split(",")
            x, y = float(cells[-4]), float(cells[-3])
            r, c = int(rows - y), int(x)
            out.append(",".join(cells[:-1] + [f"{depth[r - 3:r + 3, c - 3:c + 3].mean():.3f}"]))
        Path(name.replace("chip", "filled")).write_text("\n".join(out) + "\n")
    Path("base.yaml").write_text(BASE)
    code, out, err = run(["response", "filled.csv", "--machine", "base.yaml", "-o", "m.yaml"],
                         capsys)
    assert code == 0, err
    from graylitho_cad.machines.profile import load_machine

    profile = load_machine(str(tmp_path / "m.yaml"))
    assert "filled chip manifests filled.csv and filled.response.csv" in \
        profile.sources["response"]
    g = np.arange(256)
    error = profile.response(255).exposure(g) - (g / 255.0) ** 1.3
    assert np.abs(error[40:]).max() < 0.01
    code, _, err = run(["response", "scan.tif", "--machine", "base.yaml", "-o", "n.yaml"],
                       capsys)
    assert code == 2 and "a height map needs --chip CHIP.tif" in err
