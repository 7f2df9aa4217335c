"""The lab's loop, end to end, against an exposure model and a stylus written here.

chip -> calibrate -> render --correct -> expose -> profilometer scan -> compare -> recalibrate
-> render again, through the real command line. Exposure, development and measurement are this
module's own, not the project's forward model:

- a hidden contrast curve in exposure, :func:`true_depth` (threshold, saturating);
- a DMD's gray response e = (g / 255)^gamma (gamma 1 or 1.3), and a dose factor (1, or 0.95
  after a 5 % drop);
- light: each mirror a square of uniform exposure, spread by 0.85 G(1.3 µm) + 0.15 G(4.0 µm),
  on a grid of a quarter pixel (so the kernel is integrated over each pixel), dark beyond the
  canvas;
- a stylus of 2 µm tip radius (the envelope of a sphere over the surface along the line), 20 nm
  noise, an offset, a tilt and a lateral shift, written as a Dektak export.

The inner RMS of each structure is the developed depth (noise-free, as the model develops it)
minus the design depth of the structure's closed form, over its footprint away from its outer
walls. Each case prints it per iteration.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import convolve1d
from scipy.special import erf

from graylitho_cad.cli import main

pytestmark = pytest.mark.slow

PIXEL = 1.0
SUB = 4                     # exposure samples per pixel, each way
FINE = PIXEL / SUB
SIZE = 160.0                # canvas, µm
DEPTH = 6.0                 # designed depth of every structure, µm
TIP = 2.0                   # stylus tip radius, µm
NOISE = 0.02                # stylus noise, µm
PSF = ((0.85, 1.3), (0.15, 4.0))   # (weight, sigma µm)


def true_depth(e):
    """The resist's hidden curve: developed depth (µm) at relative exposure ``e``."""
    e = np.asarray(e, dtype=np.float64)
    return np.where(e > 0.05, 9.0 * (1.0 - np.exp(-(e - 0.05) / 0.6)), 0.0)


def kernel_1d(sigma: float) -> np.ndarray:
    """A Gaussian integrated over each fine cell, normalised to sum 1."""
    r = int(np.ceil(4.5 * sigma / FINE))
    edges = (np.arange(-r, r + 2) - 0.5) * FINE
    w = np.diff(0.5 * erf(edges / (np.sqrt(2.0) * sigma)))
    return w / w.sum()


def expose(gray: np.ndarray, *, gamma: float, dose: float) -> np.ndarray:
    """Developed depth (µm) on the fine grid (row 0 at the top) of a mask of gray levels."""
    e = dose * (gray.astype(np.float64) / 255.0) ** gamma
    fine = np.repeat(np.repeat(e, SUB, axis=0), SUB, axis=1)
    light = np.zeros_like(fine)
    for weight, sigma in PSF:
        k = kernel_1d(sigma)
        light += weight * convolve1d(convolve1d(fine, k, axis=0, mode="constant"), k, axis=1,
                                     mode="constant")
    return true_depth(light)


def stylus(depth: np.ndarray, y: float, height: float, *, seed: int, shift: float = 1.3,
           offset: float = 0.35, tilt: float = -1.5e-3):
    """A left-to-right scan along the row at design height ``y`` (µm): positions and heights."""
    row = int(round((height - y) / FINE - 0.5))
    surface = -depth[row]
    u = (np.arange(surface.size) + 0.5) * FINE
    r = int(np.ceil(TIP / FINE))
    s = np.arange(-r, r + 1) * FINE
    bowl = TIP - np.sqrt(np.clip(TIP**2 - s**2, 0, None))
    padded = np.pad(surface, r, mode="edge")
    apex = np.max(np.stack([padded[r + j: r + j + surface.size] - bowl[r + j]
                            for j in range(-r, r + 1)]), axis=0)
    rng = np.random.default_rng(seed)
    x = u + shift
    z = apex + offset + tilt * x + rng.normal(0.0, NOISE, x.size)
    return x, z


def write_scan(path: Path, x, z) -> Path:
    rows = [f"{a:.4f},{b * 1e4:.1f}" for a, b in zip(x, z)]
    path.write_text("Lateral (µm),Total Profile (Å)\n" + "\n".join(rows) + "\n",
                    encoding="utf-8")
    return path


# -------------------------------------------------------------------------- the structures

def _fine_xy():
    c = (np.arange(int(SIZE / FINE)) + 0.5) * FINE
    return np.meshgrid(c, SIZE - c)


def stairs_design():
    x, y = _fine_xy()
    inside = (np.abs(x - 80) <= 60) & (np.abs(y - 80) <= 30)
    step = np.clip(np.floor((x - 20) / 20), 0, 5)
    inner = (np.abs(x - 80) <= 55) & (np.abs(y - 80) <= 25)
    return np.where(inside, DEPTH * (step + 1) / 6, 0.0), inner


def ramp_design():
    x, y = _fine_xy()
    inside = (np.abs(x - 80) <= 60) & (np.abs(y - 80) <= 30)
    inner = (np.abs(x - 80) <= 55) & (np.abs(y - 80) <= 25)
    return np.where(inside, DEPTH * np.clip((x - 20) / 120, 0, 1), 0.0), inner


def lenses_design():
    x, y = _fine_xy()
    sag, radius = DEPTH, 15.0
    big = (radius**2 + sag**2) / (2 * sag)
    depth = np.zeros_like(x)
    inner = np.zeros(x.shape, dtype=bool)
    for cx in 32 + 32 * np.arange(4):
        for cy in 32 + 32 * np.arange(4):
            r2 = (x - cx) ** 2 + (y - cy) ** 2
            cap = np.sqrt(np.clip(big**2 - r2, 0, None)) - (big - sag)
            depth = np.maximum(depth, np.where(r2 <= radius**2, cap, 0.0))
            inner |= r2 <= (radius - 3) ** 2
    return depth, inner


STRUCTURES = {
    "stairs": ("{type: stairs, at: [80, 80], size: [120, 60], steps: 6, height: 6}",
               stairs_design, 80.0),
    "ramp": ("{type: ramp, at: [80, 80], size: [120, 60], height: 6}", ramp_design, 80.0),
    "lenses": ("{type: lens_array, at: [80, 80], lens: {diameter: 30, sag: 6}, "
               "pitch: [32, 32], count: [4, 4]}", lenses_design, 64.0),
}


# ---------------------------------------------------------------------------- the loop

def run(*argv) -> str:
    code = main([str(a) for a in argv])
    assert code == 0, argv
    return ""


def machine_file(folder: Path, gamma: float) -> Path:
    """The machine: its response (measured: the model's own gamma, at 18 levels) and PSF."""
    grays = np.unique(np.round(np.linspace(0, 255, 18)).astype(int))
    table = ", ".join(f"[{g}, {(g / 255) ** gamma:.6f}]" for g in grays)
    path = folder / f"dmd-{gamma:g}.yaml"
    path.write_text(
        f"name: test-dmd-{gamma:g}\nkind: dmd\nbits: {{value: 8, source: test}}\n"
        f"response: {{value: [{table}], source: measured with chip cells}}\n"
        "psf:\n  value: {kind: sum, terms: [{weight: 0.85, kind: gaussian, sigma: 1.3}, "
        "{weight: 0.15, kind: gaussian, sigma: 4.0}]}\n  source: fitted to scans\n",
        encoding="utf-8")
    return path


def chip_calibration(folder: Path, machine: Path, *, gamma: float) -> Path:
    """The chip, exposed and read square by square with the stylus, and its calibration."""
    chip = folder / "chip.tif"
    run("chip", "-o", chip, "--count", 24, "--levels", "10:250", "--size", 30, "--gap", 10,
        "--pixel", PIXEL, "--canvas", 240, 240, "--force")
    import tifffile

    gray = tifffile.imread(chip)
    pad = 30
    framed = np.pad(gray, pad)
    depth = expose(framed, gamma=gamma, dose=1.0)
    height = framed.shape[0] * PIXEL
    rows = []
    with open(folder / "chip.csv", newline="", encoding="utf-8") as f:
        squares = list(csv.DictReader(f))
    for i, sq in enumerate(squares):
        cx, cy, side = float(sq["x_um"]) + pad, float(sq["y_um"]) + pad, float(sq["size_um"])
        x, z = stylus(depth, cy, height, seed=100 + i)
        u = x - 1.3                    # a lab finds the square from the scan itself
        top = (u < pad - 5) | (u > framed.shape[1] * PIXEL - pad + 5)
        tilt, offset = np.polyfit(x[top], z[top], 1)
        levelled = z - offset - tilt * x
        centre = np.abs(u - cx) <= side / 4
        rows.append((int(sq["gray"]), float(-np.median(levelled[centre]))))
    measured = folder / "chip-measured.csv"
    measured.write_text("gray,depth_um\n" + "".join(f"{g},{d:.4f}\n" for g, d in rows))
    cal = folder / "cal-0.yaml"
    run("calibrate", measured, "-o", cal, "--force")
    return cal


def recipe_file(folder: Path, name: str, cal: Path, machine: Path) -> Path:
    shape = STRUCTURES[name][0]
    path = folder / f"{name}-{cal.stem}.yaml"
    path.write_text(f"canvas: {{size: [{SIZE:g}, {SIZE:g}], pixel: {PIXEL:g}}}\n"
                    f"max_depth: {DEPTH:g}\npolarity: mold\ncalibration: {cal.name}\n"
                    f"machine: {machine.name}\nshapes:\n  - {shape}\n", encoding="utf-8")
    return path


def iteration(folder: Path, cal: Path, machine: Path, *, gamma: float, dose: float, tag: str,
              fit_dose: bool = False):
    """Render each structure corrected with ``cal``, expose, scan and compare it: the inner
    RMS of each and the reports."""
    import tifffile

    rms, reports = {}, []
    for n, (name, (_, design, y)) in enumerate(STRUCTURES.items()):
        recipe = recipe_file(folder, name, cal, machine)
        mask = folder / f"{name}-{tag}.tif"
        run("render", recipe, "-o", mask, "--correct", "--force")
        gray = tifffile.imread(mask)
        depth = expose(gray, gamma=gamma, dose=dose)
        want, inner = design()
        rms[name] = float(np.sqrt(np.mean((depth - want)[inner] ** 2)))
        x, z = stylus(depth, y, SIZE, seed=7 * n + len(tag))
        scan = write_scan(folder / f"{name}-{tag}.csv", x, z)
        report = folder / f"{name}-{tag}.json"
        run("compare", scan, "--design", recipe, "--mask", mask, "--line",
            f"5,{y:g},155,{y:g}", "--tip-radius", TIP, "-o", report, "--force", "-q",
            *(["--fit-dose"] if fit_dose else []))
        check_report(json.loads(report.read_text(encoding="utf-8")), machine)
        reports.append(report)
    return rms, reports


def check_report(report: dict, machine: Path) -> None:
    """Every report names the machine, the gray response and the PSF it used, and its sign."""
    assert report["machine"]["file"] == machine.name
    assert report["response"]["kind"] == "table"
    assert report["psf"]["kind"] == "sum"
    assert report["sign"].startswith("error = measured depth - designed")


def loop(folder: Path, *, gamma: float, rounds: int = 2):
    machine = machine_file(folder, gamma)
    cal = chip_calibration(folder, machine, gamma=gamma)
    history = []
    for i in range(rounds + 1):
        rms, reports = iteration(folder, cal, machine, gamma=gamma, dose=1.0, tag=f"i{i}")
        history.append(rms)
        print(f"gamma {gamma:g}, iteration {i} ({cal.name}): inner RMS "
              + ", ".join(f"{k} {v:.4f}" for k, v in rms.items()) + " µm")
        if i < rounds:
            new = folder / f"cal-{i + 1}.yaml"
            run("recalibrate", *reports, "-o", new, "--base", cal, "--force")
            from graylitho_cad.exposure.calibration.contrast import read_fit

            made = read_fit(new).metadata
            assert made["machine"] == f"test-dmd-{gamma:g}"
            assert made["response"]["kind"] == "table"
            cal = new
    return history, folder


@pytest.mark.parametrize("gamma", [1.0, 1.3])
def test_two_recalibrations_keep_an_accurate_calibration(tmp_path, gamma, capsys):
    history, _ = loop(tmp_path, gamma=gamma)
    with capsys.disabled():
        for i, rms in enumerate(history):
            print(f"\ngamma {gamma:g} iteration {i}: " + ", ".join(
                f"{k} {v:.4f}" for k, v in rms.items()))
    for name in STRUCTURES:
        start = history[0][name]
        assert start < 0.15, name
        for rms in history[1:]:
            assert rms[name] <= 1.25 * start + 0.01, (name, [h[name] for h in history])


def test_a_dose_drop_is_fitted_on_exposure_and_undone(tmp_path, capsys):
    gamma = 1.3
    machine = machine_file(tmp_path, gamma)
    cal = chip_calibration(tmp_path, machine, gamma=gamma)
    start, _ = iteration(tmp_path, cal, machine, gamma=gamma, dose=1.0, tag="i0")
    drifted, reports = iteration(tmp_path, cal, machine, gamma=gamma, dose=0.95, tag="d0",
                                 fit_dose=True)
    fitted = [json.loads(r.read_text(encoding="utf-8")) for r in reports]
    new = tmp_path / "cal-k.yaml"
    run("recalibrate", *reports, "-o", new, "--base", cal, "--force")
    back, _ = iteration(tmp_path, new, machine, gamma=gamma, dose=0.95, tag="d1")
    with capsys.disabled():
        for what, rms in (("start", start), ("5 % dose drop", drifted),
                          ("after recalibrate --base", back)):
            print(f"\ngamma {gamma:g}, {what}: " + ", ".join(
                f"{k} {v:.4f}" for k, v in rms.items()))
        print("k fitted: " + ", ".join(f"{f['dose_fit']['scale']:.4f}" for f in fitted))
    for report in fitted:
        # The drop is found on exposure (k e, the model's own 0.95), and it made the relief
        # shallower: a negative error.
        assert report["dose_fit"]["scale"] == pytest.approx(0.95, abs=0.01)
        assert report["mean_error"] < 0
    assert max(drifted.values()) > max(start.values()) + 0.05  # the drop mattered
    for name in STRUCTURES:
        assert back[name] <= start[name] + 0.05, (name, start[name], back[name])
