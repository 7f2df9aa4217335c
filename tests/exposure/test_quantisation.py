"""Too few levels for a structure's slope: render says how many, and what they cost."""

from __future__ import annotations

import re

import numpy as np
import pytest

from graylitho_cad.cli import main

# 12 periods of an 8-step blazed grating one wave deep (633 nm, n 1.5): steps of 1.266 / 8 µm.
# The linear calibration with max_depth 63.75 develops 0.25 µm a gray level, so the nearest
# levels of the steps are gray round(d / 0.25): 0, 1, 1, 2, 3, 3, 4, 4 (4 lit levels).
GRATING = """\
canvas: {size: [300, 60], pixel: 0.5}
max_depth: 63.75
polarity: mold
calibration: linear
shapes:
  - {type: blazed_grating, at: [150, 30], size: [240, 40], period: 20, wavelength: 633 nm,
     refractive_index: 1.5, steps: 8, direction: +x}
"""


def first_order(heights, *, wavelength=0.633, index=1.5):
    """Power in order +1 of a grating of equal steps ``heights`` (µm) over one period: the
    Fourier coefficient of exp(i φ) integrated step by step, closed form."""
    n = len(heights)
    k = np.arange(n)
    step = np.exp(-2j * np.pi * k / n) * (1 - np.exp(-2j * np.pi / n)) / (2j * np.pi)
    phase = 2 * np.pi * (index - 1) * np.asarray(heights) / wavelength
    return float(abs(np.sum(np.exp(1j * phase) * step)) ** 2)


def test_a_grating_on_four_levels_is_warned_with_its_loss(tmp_path, capsys):
    recipe = tmp_path / "grating.yaml"
    recipe.write_text(GRATING, encoding="utf-8")
    assert main(["render", str(recipe), "-o", str(tmp_path / "g.tif")]) == 0
    err = capsys.readouterr().err
    design = np.arange(8) * 0.633 / 0.5 / 8
    quantised = np.rint(design / 0.25) * 0.25
    assert np.unique(quantised[quantised > 0]).size == 4
    assert "fall on only 4 lit levels (gray 1, 2, 3, 4)" in err
    rms = float(np.sqrt(np.mean((quantised - design) ** 2)))
    said = float(re.search(r"quantisation alone costs ([\d.]+) µm RMS", err).group(1))
    assert said == pytest.approx(rms, rel=0.02)
    kept = float(re.search(r"keeps about (\d+)% of the design", err).group(1)) / 100
    assert first_order(design) == pytest.approx(0.95, abs=0.005)  # the 8-step grating
    assert kept == pytest.approx(first_order(quantised) / first_order(design), abs=0.01)


def test_enough_levels_are_no_warning(tmp_path, capsys):
    """With max_depth 15 a gray level is 0.059 µm: the 8 steps get 7 distinct lit levels, one
    each besides the top (gray round(d / 0.0588): 0, 3, 5, 8, 11, 13, 16, 19)."""
    recipe = tmp_path / "grating.yaml"
    recipe.write_text(GRATING.replace("63.75", "15"), encoding="utf-8")
    assert main(["render", str(recipe), "-o", str(tmp_path / "g.tif")]) == 0
    assert "lit level" not in capsys.readouterr().err
