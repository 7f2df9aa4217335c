"""Fits that say how good they are: calibrate's and response's warnings, with their numbers."""

from __future__ import annotations

import re

import numpy as np
import pytest

from graylitho_cad.cli import main
from graylitho_cad.exposure.calibration.calibrations import BUNDLED_DIR


def _calibrate(tmp_path, capsys, text: str):
    src = tmp_path / "points.csv"
    src.write_text(text, encoding="utf-8")
    code = main(["calibrate", str(src), "-o", str(tmp_path / "fit.yaml")])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


UP_DOWN = "gray,depth_um\n0,0\n50,3\n100,1\n150,8\n200,2\n255,9\n"


def test_points_that_go_up_and_down_are_warned_with_their_numbers(tmp_path, capsys):
    """Depths 0, 3, 1, 8, 2, 9 µm: two steps fall (3 -> 1, 8 -> 2), by 2 and 6 µm, both beyond
    5 % of the 9 µm reach (0.45 µm) without a std_um column."""
    code, _, err = _calibrate(tmp_path, capsys, UP_DOWN)
    assert code == 0  # written (a lab may have nothing better), but said
    assert "2 of 5 steps go down" in err
    assert "gray 50 -> 100: 3 -> 1 µm" in err and "gray 150 -> 200: 8 -> 2 µm" in err
    assert "0.45 µm, 5% of the 9 µm reach" in err
    # The cross-validated error of pchip, by hand: leaving out each interior point, the
    # monotone interpolation of the rest: its RMS is reported as a share of the reach.
    cv = float(re.search(r"error of the pchip fit is ([\d.]+) µm RMS, (\d+)% of", err).group(1))
    assert cv > 0.1 * 9.0
    assert f"{round(100 * cv / 9.0)}% of the 9 µm reach" in err


def test_a_step_within_the_stated_spread_is_no_warning(tmp_path, capsys):
    """A fall of 0.3 µm between two points of std 0.25 µm is within 2 √(0.25² + 0.25²) =
    0.71 µm; the same fall with std 0.05 µm (0.14 µm spread) is not."""
    rows = [(0, 0.0), (40, 1.0), (80, 2.5), (120, 2.2), (160, 5.0), (200, 7.0), (255, 9.0)]

    def text(std):
        return "gray,depth_um,std_um\n" + "".join(f"{g},{d},{std}\n" for g, d in rows)

    assert "steps go down" not in _calibrate(tmp_path, capsys, text(0.25))[2]
    (tmp_path / "b").mkdir()
    err = _calibrate(tmp_path / "b", capsys, text(0.05))[2]
    assert "1 of 6 steps go down" in err and "2.5 -> 2.2 µm" in err
    assert "twice their combined std_um" in err


def test_the_bundled_curve_fits_without_a_warning(tmp_path, capsys):
    code, _, err = _calibrate(tmp_path, capsys, (BUNDLED_DIR / "illustrative-thick-positive.csv")
                              .read_text(encoding="utf-8"))
    assert code == 0 and "warning" not in err


def test_a_gap_the_model_bridges_is_warned(tmp_path, capsys):
    """Nothing measured between gray 40 (0.5 µm) and 220 (8 µm): 7.5 µm of a 9 µm reach."""
    text = "gray,depth_um\n0,0\n10,0.1\n20,0.2\n30,0.3\n40,0.5\n220,8\n240,8.6\n255,9\n"
    err = _calibrate(tmp_path, capsys, text)[2]
    assert "between gray 40 and 220 the depth changes by 7.5 µm (83% of the reach)" in err


def test_a_model_that_cannot_be_cross_validated_says_so(tmp_path, capsys):
    """Five points and the sigmoid (5 parameters' worth): leaving one out leaves too few."""
    src = tmp_path / "five.csv"
    src.write_text("gray,depth_um\n0,0\n60,1\n120,4\n180,7.5\n255,9\n", encoding="utf-8")
    code = main(["calibrate", str(src), "-o", str(tmp_path / "f.yaml"), "--model", "sigmoid"])
    err = capsys.readouterr().err
    assert code == 0 and "could not be cross-validated with 5 points" in err


def test_response_on_an_unfilled_chip_manifest_is_a_sentence(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["chip", "-o", "chip.tif", "--canvas", "300", "250", "--count", "26", "--size",
                 "20", "--gap", "10", "--pixel", "1", "--g-max", "255", "--response",
                 "80:255"]) == 0
    capsys.readouterr()
    code = main(["response", "chip.csv", "-o", "machine.yaml"])
    err = capsys.readouterr().err
    assert code == 2
    assert "no depth_um is filled in yet" in err and "Traceback" not in err
    assert "concatenate" not in err
    assert err.count("\n") == 1


def test_response_warns_of_squares_that_contradict_each_other():
    """The squares fall from 6 to 2 µm between gray 120 and 160: 4 µm, beyond 5 % of 10 µm."""
    from graylitho_cad.exposure.calibration.fit_warnings import response_warnings

    class Fit:
        rms, used = 0.01, 12

    gray = np.array([0, 40, 80, 120, 160, 200, 255])
    depth = np.array([0.0, 1.0, 3.0, 6.0, 2.0, 8.0, 10.0])
    (warning,) = response_warnings(Fit(), gray, depth)
    assert "1 of 6 steps" in warning and "gray 120 -> 160: 6 -> 2 µm" in warning
    assert response_warnings(Fit(), gray, np.maximum.accumulate(depth)) == []


def test_a_curve_extrapolated_below_its_lowest_level_says_so(tmp_path, capsys):
    """The first point, gray 60, already develops 2 µm of a 9 µm reach (22 %): the threshold
    and everything below gray 60 is the model's extrapolation to (0, 0)."""
    err = _calibrate(tmp_path, capsys, "gray,depth_um\n60,2\n100,4\n140,5.5\n180,7\n220,8\n"
                                       "255,9\n")[2]
    assert "no level below gray 60 is measured, and it already develops 2 µm" in err
    assert "extrapolated" in err


def test_a_response_measured_high_up_says_it_is_extrapolated_below():
    """Cells at gray 200..255 of a gamma-1.3 machine (depth 10 e(g) µm): the lowest level they
    inform is the one whose square matches the 1/4 cell at gray 200, h = 200 · 0.25^(1/1.3)
    = 68.9: below it e(g) is extrapolated to e(0) = 0."""
    from graylitho_cad.exposure.calibration.fit_warnings import response_warnings
    from graylitho_cad.exposure.calibration.response_fit import fit_response

    def e(g):
        return (np.asarray(g, dtype=np.float64) / 255) ** 1.3

    squares = np.arange(0, 256, 5)
    cells = np.repeat([200, 230, 255], 3)
    coverage = np.tile([0.25, 0.5, 0.75], 3)
    fit = fit_response(squares, 10 * e(squares), cells, coverage, 10 * coverage * e(cells))
    low = 200 * 0.25 ** (1 / 1.3)
    assert fit.informed[0] == pytest.approx(low, abs=0.5)
    warnings = response_warnings(fit, squares, 10 * e(squares))
    assert any(f"from gray {low:.0f} to 255 only: below gray {low:.0f} the table is "
               f"extrapolated" in w for w in warnings), warnings
