"""compare: scans read in every form, aligned with the design, residuals per segment.

Synthetic scans are made here from the real rendered design with a known shift, tilt, offset and
noise, written as the files an instrument would export, and read back through the CLI.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad.cli import main
from graylitho_cad.errors import MeasurementError, ScanError
from graylitho_cad.measure.compare import (
    auto_segments,
    compare_profile,
    parse_reference,
    parse_segments,
)
from graylitho_cad.measure.profile import parse_line, sample_bilinear, tip_dilate
from graylitho_cad.measure.scan import read_profile, read_scan

DATA = Path(__file__).resolve().parents[1] / "data"
STAIRS = """\
canvas: {size: [200, 20], pixel: 0.5}
max_depth: 10
polarity: mold
calibration: linear
shapes:
  - {type: stairs, at: [100, 10], size: [150, 20], steps: 5, height: 10}
"""
LINE = "10,10,190,10"
PIXEL = 0.5


@pytest.fixture(scope="module")
def stairs(tmp_path_factory):
    """The stairs recipe and its rendered design depth."""
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline.render_recipe import render

    folder = tmp_path_factory.mktemp("stairs")
    recipe = folder / "stairs.yaml"
    recipe.write_text(STAIRS)
    depth = render(load_recipe(recipe), keep=("depth",)).depth
    return recipe, depth


def synthetic_scan(depth, line, *, shift, tilt, offset, noise, step=0.2, seed=0, tip=0.0,
                   truth=None):
    """Scan positions and heights of the design surface along ``line``, moved by ``shift``:
    ``truth(u)`` (depth, µm) if given, else the design raster sampled bilinearly."""
    fine = np.linspace(0.0, line.length, int(line.length / 0.025) + 1)
    exact = truth(fine) if truth is not None else sample_bilinear(depth, PIXEL, line, fine)
    surface = tip_dilate(-exact, fine[1] - fine[0], tip)
    x = np.arange(0.0, line.length + shift, step)
    u = x - shift
    x, u = x[(u >= 0) & (u <= line.length)], u[(u >= 0) & (u <= line.length)]
    rng = np.random.default_rng(seed)
    z = np.interp(u, fine, surface) + offset + tilt * u + rng.normal(0.0, noise, u.size)
    return x, z


def write_dektak(path, x, z):
    """A Dektak-style CSV: header block, positions in µm, heights in Å, a footer."""
    lines = ["Dektak XT Export", "Scan Length (µm),180.000", "Stylus Radius (µm),2.0", "",
             "Lateral (µm),Total Profile (Å)"]
    lines += [f"{a:.4f},{b * 1e4:.2f}" for a, b in zip(x, z)]
    lines += ["", "End of data"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_plain(path, x, z):
    """Two plain columns, positions in mm and heights in nm."""
    path.write_text("".join(f"{a / 1e3:.7f}\t{b * 1e3:.3f}\n" for a, b in zip(x, z)))


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# ----------------------------------------------------------------------------------- readers


def test_bundled_dektak_sample():
    scan = read_profile(DATA / "dektak-trench.csv")
    assert scan.units == {"x": "µm", "z": "Å"}
    assert scan.x.size == 121 and scan.x[0] == 0.0 and scan.x[-1] == pytest.approx(60.0)
    # 2 µm trench from x = 20 to 40 µm, 25 nm roughness.
    inside = (scan.x >= 21) & (scan.x < 39)
    assert np.mean(scan.z[inside]) == pytest.approx(-2.0, abs=0.01)
    assert np.max(np.abs(scan.z[scan.x < 19])) <= 0.025 + 1e-12


def test_units_from_header_and_flags(tmp_path):
    path = tmp_path / "scan.txt"
    path.write_text("x [nm]\tz [A]\n0\t10\n500\t20\n1000\t30\n")
    scan = read_profile(path)
    assert scan.x.tolist() == pytest.approx([0.0, 0.5, 1.0])
    assert scan.z.tolist() == pytest.approx([0.001, 0.002, 0.003])
    flagged = read_profile(path, x_unit="um", z_unit="nm")  # flags win
    assert flagged.x.tolist() == [0.0, 500.0, 1000.0]
    assert flagged.z.tolist() == pytest.approx([0.01, 0.02, 0.03])


def test_levelled_column_of_an_export(tmp_path):
    path = tmp_path / "three.csv"
    path.write_text("Lateral (um),Raw (nm),Normal (A)\n0,5,10\n1,6,20\n2,7,30\n")
    assert read_scan(path).z.tolist() == pytest.approx([0.005, 0.006, 0.007])
    assert read_scan(path, z_column=3).z.tolist() == pytest.approx([0.001, 0.002, 0.003])
    with pytest.raises(ScanError, match=r"three\.csv line 2: --z-column 4 must be 2\.\.3"):
        read_scan(path, z_column=4)


def test_decimal_commas_with_semicolons(tmp_path):
    path = tmp_path / "eu.csv"
    path.write_text("Lateral (µm);Profile (nm)\n0,0;1,5\n0,5;2,5\n1,0;-3\n")
    scan = read_profile(path)
    assert scan.x.tolist() == [0.0, 0.5, 1.0]
    assert scan.z.tolist() == pytest.approx([0.0015, 0.0025, -0.003])


def test_backwards_scan_is_reversed(tmp_path):
    path = tmp_path / "back.csv"
    path.write_text("x (um),z (um)\n2,0.2\n1,0.1\n0,0\n")
    scan = read_profile(path)
    assert scan.x.tolist() == [0.0, 1.0, 2.0] and scan.z.tolist() == [0.0, 0.1, 0.2]


MALFORMED = [
    ("header only\nLateral (um),Height (nm)\n", r"scan\.csv: no numeric rows"),
    ("x (um)\n1\n2\n3\n", r"scan\.csv line 2: a scan needs at least 2 columns .*has 1"),
    ("x (um),z (mil)\n0,1\n1,2\n", r"scan\.csv line 1: the height column: unknown unit 'mil'"),
    ("x (um),z (nm)\n0,1\n1,nan\n2,3\n", r"scan\.csv line 3: 'nan' is not a finite number"),
    ("x (um),z (nm)\n0,1\n1,2\n0.5,3\n", r"scan\.csv line 4: position 0\.5 does not increase"),
    ("x (um),z (nm)\n0,1\n1,2x\n", r"scan\.csv line 3: '2x' is not a number"),
    ("0,1\n1,2\n", r"scan\.csv line 1: no unit for the position column.*--x-unit"),
]


@pytest.mark.parametrize("text, message", MALFORMED)
def test_malformed_scan_is_one_clear_error(tmp_path, stairs, capsys, text, message):
    scan = tmp_path / "scan.csv"
    scan.write_text(text)
    with pytest.raises(ScanError, match=message):
        read_scan(scan)
    out = tmp_path / "report.json"
    code, stdout, err = run(["compare", scan, "--design", stairs[0], "--line", LINE, "-o", out],
                            capsys)
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("graylitho: error: ")
    assert __import__("re").search(message, err)
    assert not out.exists()


# --------------------------------------------------------------------------------- geometry


def test_tip_dilation_of_a_narrow_trench():
    """A trench narrower than the tip: the tip's lowest point reaches R − sqrt(R² − (w/2)²)."""
    step, radius, width = 0.01, 2.0, 2.0
    u = np.arange(0, 20 + step / 2, step)
    z = np.where(np.abs(u - 10) < width / 2, -5.0, 0.0)
    tipped = tip_dilate(z, step, radius)
    assert tipped.min() == pytest.approx(-(radius - math.sqrt(radius**2 - 1.0)), abs=2e-3)
    # Far from the trench the tip rides the surface.
    assert np.all(tipped[np.abs(u - 10) > width / 2 + radius] == 0.0)
    assert np.all(tipped >= z)


def test_auto_segments_of_stairs_and_ramp():
    u = np.linspace(0, 100, 801)
    stairs = -np.where((u >= 20) & (u < 80), np.where(u < 50, 2.0, 4.0), 0.0)
    segments, outer = auto_segments(u, stairs, pixel=0.5, skip_edge=2.0)
    names = [s.name for s in segments]
    assert names == ["top 1", "level 1", "level 2", "top 2"]
    assert segments[1].start == pytest.approx(20 + 2.0, abs=0.2)
    assert segments[1].stop == pytest.approx(50 - 2.0, abs=0.2)
    assert outer == [pytest.approx(20, abs=0.2), pytest.approx(80, abs=0.2)]
    ramp = -np.clip((u - 20) / 60 * 6.0, 0, None) * (u < 80)
    segments, _ = auto_segments(u, ramp, pixel=0.5, skip_edge=0.0)
    thirds = [s for s in segments if s.name.startswith("ramp 1")]
    assert [s.name for s in thirds] == ["ramp 1 1/3", "ramp 1 2/3", "ramp 1 3/3"]
    assert [round(s.stop - s.start, 6) for s in thirds] == [pytest.approx(20, abs=0.2)] * 3


def test_parse_errors():
    with pytest.raises(MeasurementError, match="four numbers"):
        parse_line("1,2,3")
    with pytest.raises(MeasurementError, match="length 0"):
        parse_line("5,5,5,5")
    assert parse_line("0,0,0.1 mm,0").length == 100.0
    with pytest.raises(MeasurementError, match="name:start:stop"):
        parse_segments("floor:1")
    with pytest.raises(MeasurementError, match="stop must be greater"):
        parse_segments("floor:5:1")


# -------------------------------------------------------------------------------- alignment


@pytest.mark.parametrize("shift, tilt, offset", [(7.3, 2e-3, 1.5), (-4.13, -1.5e-3, -0.8),
                                                 (0.11, 0.0, 0.0)])
def test_recovers_shift_tilt_offset(stairs, shift, tilt, offset):
    _, depth = stairs
    line = parse_line(LINE)
    x, z = synthetic_scan(depth, line, shift=shift, tilt=tilt, offset=offset, noise=0.03,
                          seed=int(abs(shift) * 100))
    report = compare_profile(x, z, line, design=depth, pixel=PIXEL, skip_edge=2.0)
    assert abs(report["shift"] - shift) < PIXEL / 2
    assert abs(report["shift"] - shift) < 0.05  # in fact far better than half a pixel
    assert report["tilt"] == pytest.approx(tilt, abs=1e-4)
    assert report["offset"] == pytest.approx(offset, abs=0.02)
    assert report["rms"] == pytest.approx(0.03, rel=0.15)
    levels = [s for s in report["segments"] if s["name"].startswith("level")]
    assert [s["design_depth_mid"] for s in levels] == pytest.approx([2, 4, 6, 8, 10])
    assert all(s["rms"] < 0.05 for s in report["segments"])


def test_both_file_kinds_give_the_same_report(stairs, tmp_path, capsys):
    recipe, depth = stairs
    x, z = synthetic_scan(depth, parse_line(LINE), shift=5.37, tilt=1e-3, offset=0.6,
                          noise=0.02, seed=3, truth=stairs_truth)
    write_dektak(tmp_path / "scan.csv", x, z)
    write_plain(tmp_path / "scan.txt", x, z)
    reports = []
    for name, flags in (("scan.csv", []), ("scan.txt", ["--x-unit", "mm", "--z-unit", "nm"])):
        out = tmp_path / f"{name}.json"
        code, stdout, err = run(["compare", tmp_path / name, "--design", recipe, "--line", LINE,
                                 "--skip-edge", 2, "-o", out, *flags], capsys)
        assert code == 0, err
        assert stdout.startswith("compare: shift 5.")
        reports.append(json.loads(out.read_text()))
    a, b = reports
    assert a.pop("scan")["units"] == {"x": "µm", "z": "Å"}
    assert b.pop("scan")["units"] == {"x": "mm", "z": "nm"}
    assert a == b
    for key in ("shift", "offset", "tilt", "rms", "max_abs", "n_points", "segments"):
        assert key in a
    assert {"name", "start", "stop", "rms"} <= set(a["segments"][0])
    assert abs(a["shift"] - 5.37) < 0.2  # the scan's step: walls are sharp
    assert a["design_sampling"] == "design"


def test_a_locale_export_gives_the_same_report_and_says_how_it_was_read(stairs, tmp_path,
                                                                        capsys):
    """A Dektak 150 export in a comma-decimal locale (semicolons, heights in nm, a units line
    below the names) is the same scan as the Dektak XT CSV; the CLI says how each was read."""
    recipe, depth = stairs
    x, z = synthetic_scan(depth, parse_line(LINE), shift=3.1, tilt=0.0, offset=0.2, noise=0.02,
                          seed=5, truth=stairs_truth)
    write_dektak(tmp_path / "xt.csv", x, z)
    lines = ["Dektak 150 Profildaten", "Scanlänge;180,000;µm", "", "Horz. Pos.;Rohdaten",
             "µm;nm"] + [f"{a:.4f};{b * 1e3:.3f}".replace(".", ",") for a, b in zip(x, z)]
    (tmp_path / "de.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    reports = []
    for name in ("xt.csv", "de.csv"):
        code, stdout, err = run(["compare", tmp_path / name, "--design", recipe, "--line", LINE,
                                 "-o", tmp_path / f"{name}.json"], capsys)
        assert code == 0, err
        report = json.loads((tmp_path / f"{name}.json").read_text())
        said = stdout.splitlines()[-1]
        assert said == f"compare: read {name}: {report['scan']['read_as']}"
        reports.append(report)
    a, b = reports
    assert "Dektak export (comma-separated): 4 header lines" in a["scan"]["read_as"]
    assert b["scan"]["read_as"] == (f"Dektak export (semicolon-separated, decimal commas): 4 "
                                    f"header lines, {len(x)} rows from line 6 to {len(x) + 5}; "
                                    f"x 'Horz. Pos.' in µm (header), z 'Rohdaten' in nm "
                                    f"(header)")
    for key in ("shift", "offset", "tilt", "rms", "max_abs"):  # heights rounded to 10 pm
        assert b[key] == pytest.approx(a[key], abs=1e-5), key
    assert [s["rms"] for s in b["segments"]] == pytest.approx([s["rms"] for s in a["segments"]],
                                                              abs=1e-5)
    assert abs(a["shift"] - 3.1) < 0.2 and a["n_points"] == b["n_points"]


def test_report_is_deterministic_and_never_overwritten(stairs, tmp_path, capsys):
    recipe, depth = stairs
    x, z = synthetic_scan(depth, parse_line(LINE), shift=2.0, tilt=0.0, offset=0.0, noise=0.02)
    write_dektak(tmp_path / "scan.csv", x, z)
    args = ["compare", tmp_path / "scan.csv", "--design", recipe, "--line", LINE]
    assert run([*args, "-o", tmp_path / "a.json", "--plot", tmp_path / "a.png"], capsys)[0] == 0
    assert run([*args, "-o", tmp_path / "b.json", "--plot", tmp_path / "b.png"], capsys)[0] == 0
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    before = (tmp_path / "a.json").read_bytes()
    code, _, err = run([*args, "-o", tmp_path / "a.json", "--tip-radius", 2], capsys)
    assert code == 2 and "exists; pass --force" in err
    assert (tmp_path / "a.json").read_bytes() == before
    assert run([*args, "-o", tmp_path / "a.json", "--force", "-q"], capsys)[0] == 0


def test_tip_radius_explains_the_walls(stairs):
    _, depth = stairs
    line = parse_line(LINE)
    x, z = synthetic_scan(depth, line, shift=3.0, tilt=0.0, offset=0.0, noise=0.01, tip=2.0)
    plain = compare_profile(x, z, line, design=depth, pixel=PIXEL)
    tipped = compare_profile(x, z, line, design=depth, pixel=PIXEL, tip_radius=2.0)
    assert tipped["rms"] < 0.02 < plain["rms"]
    assert tipped["max_abs"] < 0.1 < 1.0 < plain["max_abs"]
    assert abs(tipped["shift"] - 3.0) < 0.05


def test_given_segments(stairs):
    _, depth = stairs
    line = parse_line(LINE)
    x, z = synthetic_scan(depth, line, shift=1.0, tilt=0.0, offset=0.0, noise=0.0)
    z = z + np.where((x - 1.0 > 30) & (x - 1.0 < 40), 0.3, 0.0)  # a bump on level 1
    report = compare_profile(x, z, line, design=depth, pixel=PIXEL, shift=1.0,
                             segments=parse_segments("bumped:30:40,clean:50:60"))
    bumped, clean = report["segments"]
    assert (bumped["name"], bumped["start"], bumped["stop"]) == ("bumped", 30.0, 40.0)
    assert bumped["rms"] == pytest.approx(0.3 - report["offset"], abs=0.03)
    assert clean["rms"] < bumped["rms"]


def test_depth_tiff_and_height_maps(stairs, tmp_path, capsys):
    """A depth TIFF as the design; a float TIFF height map and x y z text as the scan."""
    from graylitho_cad.io.tiff import write_tiff

    recipe, depth = stairs
    write_tiff(tmp_path / "depth.tif", depth.astype(np.float32), pixel=PIXEL)
    # The measured map: the surface moved 3 pixels (1.5 µm) in +x, 0.2 µm higher.
    surface = np.zeros_like(depth)
    surface[:, 3:] = -depth[:, :-3]
    surface += 0.2
    write_tiff(tmp_path / "map.tif", surface.astype(np.float32), pixel=PIXEL)
    rows, cols = surface.shape
    with open(tmp_path / "map.xyz", "w") as f:
        f.write("x (um) y (um) z (nm)\n")
        for r in range(rows):
            for c in range(cols):
                f.write(f"{(c + 0.5) * PIXEL:g} {(rows - r - 0.5) * PIXEL:g} "
                        f"{surface[r, c] * 1e3:.3f}\n")
    shifts, origins = [], []
    for scan in ("map.tif", "map.xyz"):
        out = tmp_path / f"{scan}.json"
        code, _, err = run(["compare", tmp_path / scan, "--design", tmp_path / "depth.tif",
                            "--line", LINE, "-o", out, "-q"], capsys)
        assert code == 0, err
        report = json.loads(out.read_text())
        assert report["scan"]["kind"] == "map"
        assert report["design"]["kind"] == "depth map"
        assert report["offset"] == pytest.approx(0.2, abs=1e-6)
        assert report["rms"] == pytest.approx(0.0, abs=1e-6)
        # Where the design appears in the map's own coordinates: shift less origin.
        shifts.append(report["shift"] - report["origin"]["value"][0])
        origins.append(report["origin"]["from"])
    assert shifts == [pytest.approx(1.5, abs=1e-3)] * 2
    assert origins == ["alignment", "file"]  # a TIFF says nothing of where it lies


def test_usage_errors(stairs, tmp_path, capsys):
    recipe, _ = stairs
    (tmp_path / "s.csv").write_text("x (um),z (um)\n0,0\n1,0\n2,0\n")
    base = ["compare", tmp_path / "s.csv", "--design", recipe, "-o", tmp_path / "r.json"]
    code, _, err = run([*base, "--line", "10,10,290,10"], capsys)
    assert code == 2 and "(290, 10) lies outside the 200 x 20 µm canvas" in err
    code, _, err = run(base, capsys)
    assert code == 2 and "s.csv: a profile scan needs --line" in err
    code, _, err = run([*base, "--line", LINE, "--fit-psf", "gaussian", "--design",
                        tmp_path / "s.csv"], capsys)
    assert code == 2 and err.count("\n") == 1


# -------------------------------------------------------------------------------- manifests


def test_sweep_manifest_report(tmp_path, capsys):
    manifest = tmp_path / "lens.cells.csv"
    head = ("id,row,column,shape,lens.sag,polarity,calibration,x_um,y_um,xmin_um,ymin_um,"
            "xmax_um,ymax_um,top_um,measured_height_um,measured_top_diameter_um,notes\n")
    rows = ["A1,1,1,lens_array,3,resist,linear,65,475,1,411,129,539,3,2.7,29.5,",
            "A2,1,2,lens_array,5,resist,linear,215,475,151,411,279,539,5,4.5,,",
            "A3,1,3,lens_array,7,resist,linear,365,475,301,411,429,539,7,6.3,,ok",
            "B1,2,1,lens_array,9,resist,linear,65,325,1,261,129,389,9,,,"]
    manifest.write_text(head + "\n".join(rows) + "\n")
    out, plot = tmp_path / "r.json", tmp_path / "r.png"
    code, stdout, err = run(["compare", "--manifest", manifest, "-o", out, "--plot", plot],
                            capsys)
    assert code == 0, err
    assert "3 of 4 cells measured" in stdout
    report = json.loads(out.read_text())
    assert report["kind"] == "sweep" and report["parameters"] == ["lens.sag"]
    assert [c["error"] for c in report["cells"]] == pytest.approx([-0.3, -0.5, -0.7])
    assert report["summary"]["response"] == {"slope": pytest.approx(0.9),
                                             "intercept": pytest.approx(0.0, abs=1e-9)}
    assert [p["value"] for p in report["per_parameter"]["lens.sag"]] == ["3", "5", "7"]
    assert report["cells"][0]["measured_top_diameter"] == 29.5
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest.write_text(head + rows[0].replace(",2.7,", ",2.7um,") + "\n")
    code, _, err = run(["compare", "--manifest", manifest, "-o", tmp_path / "x.json"], capsys)
    assert code == 2
    assert "lens.cells.csv line 2: measured_height_um='2.7um' is not a number" in err


def test_chip_manifest_report(tmp_path, capsys):
    manifest = tmp_path / "chip.csv"
    manifest.write_text("id,gray,x_um,y_um,size_um,depth_um\n1,51,60,60,100,2.1\n"
                        "2,102,180,60,100,3.9\n3,153,300,60,100,\n")
    out = tmp_path / "r.json"
    code, stdout, err = run(["compare", "--manifest", manifest, "-o", out, "--calibration",
                             "linear", "--plot", tmp_path / "p.png"], capsys)
    assert code == 0, err
    report = json.loads(out.read_text())
    assert report["kind"] == "chip" and report["summary"]["cells_measured"] == 2
    # linear with max_depth 1: gray g develops g / 255 µm.
    assert [c["expected_depth"] for c in report["cells"]] == pytest.approx([0.2, 0.4])
    assert [c["error"] for c in report["cells"]] == pytest.approx([1.9, 3.5])


BLOCKS = """\
canvas: {size: [100, 40], pixel: 0.5}
max_depth: 6
polarity: mold
shapes:
  - {type: cube, at: [30, 20], size: [30, 16, 4]}
  - {type: cube, at: [70, 15], size: [16, 10, 6]}
"""


def test_height_map_over_its_area(tmp_path, capsys):
    """A map moved by (1.5, -1.0) µm, tilted and raised: recovered from the whole area."""
    from scipy.ndimage import shift as move

    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.io.tiff import write_tiff
    from graylitho_cad.pipeline.render_recipe import render

    recipe = tmp_path / "blocks.yaml"
    recipe.write_text(BLOCKS)
    depth = render(load_recipe(recipe), keep=("depth",)).depth
    rows, cols = depth.shape
    # Bilinear motion of the design surface: +1.5 µm in x is +3 columns, -1 µm in y +2 rows.
    surface = move(-depth, (2.0, 3.0), order=1, mode="nearest")
    y, x = np.mgrid[0:rows, 0:cols]
    xs, ys = (x + 0.5) * PIXEL - 1.5, (rows - y - 0.5) * PIXEL + 1.0
    surface = surface + 0.3 + 2e-3 * xs - 1e-3 * ys
    surface += np.random.default_rng(4).normal(0, 0.01, surface.shape)
    write_tiff(tmp_path / "map.tif", surface.astype(np.float32), pixel=PIXEL)
    out = tmp_path / "area.json"
    code, stdout, err = run(["compare", tmp_path / "map.tif", "--design", recipe, "-o", out],
                            capsys)
    assert code == 0, err
    assert stdout.startswith("compare: over the area: shift")
    report = json.loads(out.read_text())
    assert report["area"] is True and report["line"] is None
    # A TIFF says nothing of where it lies: found by alignment, over the whole design.
    assert report["origin"]["from"] == "alignment" and not report["warnings"]
    placed = np.subtract(report["shift"], report["origin"]["value"])
    assert placed.tolist() == [pytest.approx(1.5, abs=0.05), pytest.approx(-1.0, abs=0.05)]
    assert report["tilt"] == [pytest.approx(2e-3, abs=1e-4), pytest.approx(-1e-3, abs=1e-4)]
    assert report["offset"] == pytest.approx(0.3, abs=0.02)
    levels = [s["depth"] for s in report["segments"]]
    assert levels == [0.0, 4.0, 6.0]
    assert report["rms"] < 0.2
    code, _, err = run(["compare", tmp_path / "map.tif", "--design", recipe, "-o",
                        tmp_path / "b.json", "--tip-radius", 2], capsys)
    assert code == 2 and "apply along a --line" in err


LENSES = """\
canvas: {size: [140, 40], pixel: 0.5}
max_depth: 8
shapes:
  - {type: lens_array, at: [70, 20], lens: {diameter: 30, sag: 7}, pitch: [32, 32],
     count: [4, 1]}
"""


def test_each_lens_is_a_segment(tmp_path):
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline.render_recipe import render

    recipe = tmp_path / "lenses.yaml"
    recipe.write_text(LENSES)
    depth = render(load_recipe(recipe), keep=("depth",)).depth
    line = parse_line("2,20,138,20")
    x, z = synthetic_scan(depth, line, shift=1.0, tilt=0.0, offset=0.0, noise=0.02)
    with pytest.raises(MeasurementError, match=r"unexposed top .* give --reference START:STOP"):
        compare_profile(x, z, line, design=depth, pixel=PIXEL)
    # No resist is left untouched along this line: level on the exposed floor at both ends.
    report = compare_profile(x, z, line, design=depth, pixel=PIXEL,
                             reference=parse_reference("0:4,132:136"))
    assert report["levelling"]["on"] == "reference"
    assert report["levelling"]["design_depth"] == pytest.approx(8.0)
    names = [s["name"] for s in report["segments"]]
    assert names == ["level 1", "shape 1", "level 2", "shape 2", "level 3", "shape 3",
                     "level 4", "shape 4", "level 5"]
    lenses = [s for s in report["segments"] if s["name"].startswith("shape")]
    # Lenses 30 µm wide at 32 µm pitch, the first from x = 7 µm (u = 5).
    assert [s["start"] for s in lenses] == pytest.approx([5, 37, 69, 101], abs=2 * PIXEL)
    assert [s["stop"] - s["start"] for s in lenses] == pytest.approx([30] * 4, abs=2 * PIXEL)
    # The apex of each lens is 1 µm deep (8 µm of resist, sag 7).
    assert [s["design_depth_mid"] for s in lenses] == pytest.approx([1.0] * 4, abs=0.05)
    assert abs(report["shift"] - 1.0) < 0.05


# ------------------------------------------------------------------ levelling on the top only


def stairs_truth(u, *, scale=1.0, extra=0.0):
    """The STAIRS recipe along LINE in closed form, as the resist came out: mold polarity, five
    30 µm steps from x = 25 µm, step k at depth 2 (k + 1) µm, times ``scale`` plus ``extra``;
    the unexposed top (depth 0) outside."""
    x = np.asarray(u) + 10.0
    inside = (x >= 25) & (x < 175)
    k = np.floor((x - 25) / 30)
    return np.where(inside, scale * 2 * (k + 1) + extra, 0.0)


def stylus(x_fine, z_fine, x, radius):
    """A spherical stylus of ``radius`` riding over the surface (brute force, the test's own)."""
    out = np.empty(x.size)
    for i, xi in enumerate(x):
        near = np.abs(x_fine - xi) < radius
        dx = x_fine[near] - xi
        out[i] = np.max(z_fine[near] + np.sqrt(radius**2 - dx**2)) - radius
    return out


def truth_scan(*, scale=1.0, extra=0.0, shift=2.3, tilt=1e-3, offset=0.4, noise=0.02):
    fine = np.arange(0.0, 180.0, 0.02)
    x = np.arange(0.0, 180.0 + shift, 0.25)
    x = x[(x - shift >= 0) & (x - shift <= 180.0)]
    z = stylus(fine, -stairs_truth(fine, scale=scale, extra=extra), x - shift, 2.0)
    z += offset + tilt * (x - shift) + np.random.default_rng(11).normal(0, noise, x.size)
    return x, z


@pytest.mark.parametrize("scale, extra", [(1.0, 1.0), (1.07, 0.0), (0.95, 0.0)])
def test_a_depth_error_is_reported_not_absorbed(stairs, scale, extra):
    # Before, a free offset and tilt over the whole line took up most of it: a uniform 1 µm
    # read as 0.2 µm per level, 7 % of depth as 0.04..0.24 µm instead of 0.14..0.70.
    _, depth = stairs
    line = parse_line(LINE)
    x, z = truth_scan(scale=scale, extra=extra)
    report = compare_profile(x, z, line, design=depth, pixel=PIXEL, tip_radius=2.0,
                             skip_edge=3.0)
    assert report["levelling"]["on"] == "top" and report["levelling"]["tilt_fitted"]
    assert report["tilt"] == pytest.approx(1e-3, abs=5e-5)
    assert report["offset"] == pytest.approx(0.4, abs=0.02)
    levels = [s for s in report["segments"] if s["name"].startswith("level")]
    true_error = [abs((scale - 1) * 2 * (k + 1) + extra) for k in range(5)]
    assert [s["rms"] for s in levels] == pytest.approx(true_error, abs=0.03)
    # Too deep is positive: measured depth - designed depth.
    signed = np.mean([(scale - 1) * 2 * (k + 1) + extra for k in range(5)])
    assert report["mean_error"] == pytest.approx(signed, abs=0.05)


def test_reference_option_and_refusal(tmp_path, capsys):
    recipe = tmp_path / "lenses.yaml"
    recipe.write_text(LENSES)
    # The lens array along y = 20: 30 µm lenses, the floor at 8 µm between them; no top.
    u = np.arange(0.0, 136.0, 0.25)
    x = u + 2.0
    centres = 7.0 + 15.0 + 32.0 * np.arange(4)
    rad = (15.0**2 + 7.0**2) / 14.0
    height = np.zeros_like(x)
    for c in centres:
        r2 = (x - c) ** 2
        height = np.maximum(height, np.where(r2 < 225, np.sqrt(np.maximum(rad**2 - r2, 0))
                                             - (rad - 7.0), 0.0))
    z = -(8.0 - height) + 0.5  # the floor 8 µm down, the scan 0.5 µm high
    (tmp_path / "s.txt").write_text("x (um) z (um)\n"
                                    + "".join(f"{a:.4f} {b:.5f}\n" for a, b in zip(u, z)))
    base = ["compare", tmp_path / "s.txt", "--design", recipe, "--line", "2,20,138,20"]
    code, _, err = run([*base, "-o", tmp_path / "a.json"], capsys)
    assert code == 2 and err.count("\n") == 1 and "give --reference START:STOP" in err
    assert not (tmp_path / "a.json").exists()
    code, out, err = run([*base, "--reference", "0:4,132:136", "-o", tmp_path / "b.json"],
                         capsys)
    assert code == 0, err
    assert "levelled on stretches of design depth 8 µm" in err
    report = json.loads((tmp_path / "b.json").read_text())
    assert report["levelling"]["stretches"] == [[0.0, 4.0], [132.0, 136.0]]
    assert report["offset"] == pytest.approx(0.5, abs=0.01)
    code, _, err = run([*base, "--reference", "5:2", "-o", tmp_path / "c.json"], capsys)
    assert code == 2 and "--reference" in err and "stop must be greater" in err


def test_height_map_depth_error_is_reported(tmp_path, capsys):
    """BLOCKS in closed form, both blocks 0.8 µm too deep, on a tilted, raised map."""
    from graylitho_cad.io.tiff import write_tiff

    recipe = tmp_path / "blocks.yaml"
    recipe.write_text(BLOCKS)
    rows, cols = 80, 200
    y, x = np.mgrid[0:rows, 0:cols]
    xs, ys = (x + 0.5) * PIXEL, (rows - y - 0.5) * PIXEL
    depth = np.where((np.abs(xs - 30) < 15) & (np.abs(ys - 20) < 8), 4.8, 0.0)
    depth = np.where((np.abs(xs - 70) < 8) & (np.abs(ys - 15) < 5), 6.8, depth)
    surface = -depth + 0.3 + 2e-3 * xs - 1e-3 * ys
    write_tiff(tmp_path / "map.tif", surface.astype(np.float32), pixel=PIXEL)
    out = tmp_path / "area.json"
    code, _, err = run(["compare", tmp_path / "map.tif", "--design", recipe, "-o", out], capsys)
    assert code == 0, err
    report = json.loads(out.read_text())
    assert report["levelling"]["tilt_fitted"]
    assert report["offset"] == pytest.approx(0.3, abs=0.01)
    assert report["mean_error"] == pytest.approx(0.8, abs=0.02)  # 0.8 µm too deep
    blocks = [s for s in report["segments"] if s["depth"] > 0]
    assert [s["rms"] for s in blocks] == pytest.approx([0.8, 0.8], abs=0.02)
    code, _, err = run(["compare", tmp_path / "map.tif", "--design", recipe, "-o", out,
                        "--force", "--line", "5,20,95,20", "--reference", "0:3"], capsys)
    assert code == 0, err
    code, _, err = run(["compare", tmp_path / "map.tif", "--design", recipe, "-o", out,
                        "--force", "--reference", "0:3"], capsys)
    assert code == 2 and "--reference gives stretches along a --line" in err


# ------------------------------------------------- the design itself, the mask that was exposed


def test_expected_profile_is_the_design_not_its_raster(stairs, tmp_path, capsys):
    """Walls of the closed-form stairs, scanned finely: against the design itself the residual
    is the noise; the bilinear pixel raster would put a half-pixel ramp at every wall."""
    recipe, _ = stairs
    u = np.arange(0.0, 180.0, 0.05)
    z = -stairs_truth(u) + np.random.default_rng(5).normal(0, 0.01, u.size)
    (tmp_path / "s.txt").write_text("x (um) z (um)\n"
                                    + "".join(f"{a:.4f} {b:.5f}\n" for a, b in zip(u, z)))
    out = tmp_path / "r.json"
    code, _, err = run(["compare", tmp_path / "s.txt", "--design", recipe, "--line", LINE,
                        "--shift", 0, "-o", out], capsys)
    assert code == 0, err
    report = json.loads(out.read_text())
    assert report["design_sampling"] == "design"
    # 8 walls, each 2 µm high: a point or two each may straddle one, nothing more.
    on_wall = np.abs(np.asarray(report["profile"]["residual"])) > 0.1
    assert on_wall.sum() <= 8
    assert max(s["rms"] for s in report["segments"]) < 0.015


PSF_STAIRS = """\
canvas: {size: [120, 16], pixel: 0.5}
max_depth: 6
polarity: mold
calibration: linear
psf: gaussian 1.5 um
shapes:
  - {type: stairs, at: [60, 8], size: [80, 16], steps: 4, height: 6}
"""


def test_compare_predicts_the_mask_given(tmp_path, capsys):
    """A corrected mask, exposed through the test's own blur and a linear resist: compared with
    --mask it matches its prediction; the recipe's own uncorrected levels would not."""
    import tifffile
    from scipy.ndimage import gaussian_filter

    recipe = tmp_path / "stairs.yaml"
    recipe.write_text(PSF_STAIRS)
    mask = tmp_path / "corrected.tif"
    code, _, err = run(["render", recipe, "-o", mask, "--correct", "-q"], capsys)
    assert code == 0, err
    gray = tifffile.imread(mask).astype(np.float64)
    # The test's exposure: a Gaussian of 3 pixels on the fine grid of 5 samples a pixel.
    fine = np.kron(gray / 255.0, np.ones((5, 5)))
    exposure = gaussian_filter(fine, 15.0, mode="constant", cval=0.0)
    depth = 6.0 * exposure
    row = depth[depth.shape[0] // 2]
    x = (np.arange(row.size) + 0.5) * 0.1
    keep = (x >= 5) & (x <= 115)
    u, z = x[keep] - 5, -row[keep] + np.random.default_rng(2).normal(0, 0.005, keep.sum())
    (tmp_path / "s.txt").write_text("x (um) z (um)\n"
                                    + "".join(f"{a:.4f} {b:.5f}\n" for a, b in zip(u, z)))
    base = ["compare", tmp_path / "s.txt", "--design", recipe, "--line", "5,8,115,8",
            "--shift", 0]
    code, _, err = run([*base, "--mask", mask, "-o", tmp_path / "m.json"], capsys)
    assert code == 0, err
    with_mask = json.loads((tmp_path / "m.json").read_text())
    assert with_mask["expected"] == "predicted" and with_mask["mask"]["file"] == "corrected.tif"
    code, _, err = run([*base, "--psf", "gaussian 1.5 um", "-o", tmp_path / "p.json"], capsys)
    assert code == 0, err
    own = json.loads((tmp_path / "p.json").read_text())
    assert with_mask["rms"] < 0.03 < own["rms"], (with_mask["rms"], own["rms"])


def blocks_truth(xs, ys):
    """BLOCKS in closed form: depth of the two cubes (mold), 0 elsewhere."""
    depth = np.where((np.abs(xs - 30) < 15) & (np.abs(ys - 20) < 8), 4.0, 0.0)
    return np.where((np.abs(xs - 70) < 8) & (np.abs(ys - 15) < 5), 6.0, depth)


def test_a_cropped_height_map_is_found_where_it_lies(tmp_path, capsys):
    """A TIFF of part of the design, 40..95 x 3..37 µm, with noise: found over the whole design;
    a wrong --origin is warned about, and a line through it is compared where it lies."""
    from graylitho_cad.io.tiff import write_tiff

    recipe = tmp_path / "blocks.yaml"
    recipe.write_text(BLOCKS)
    rows, cols = 68, 110
    y, x = np.mgrid[0:rows, 0:cols]
    xs, ys = 40 + (x + 0.5) * PIXEL, 3 + (rows - y - 0.5) * PIXEL
    surface = -blocks_truth(xs, ys) + 0.1 + np.random.default_rng(8).normal(0, 0.01, xs.shape)
    write_tiff(tmp_path / "crop.tif", surface.astype(np.float32), pixel=PIXEL)
    out = tmp_path / "r.json"
    code, _, err = run(["compare", tmp_path / "crop.tif", "--design", recipe, "-o", out],
                       capsys)
    assert code == 0 and "warning" not in err, err
    report = json.loads(out.read_text())
    placed = np.subtract(report["origin"]["value"], report["shift"])
    assert placed.tolist() == [pytest.approx(40, abs=0.05), pytest.approx(3, abs=0.05)]
    assert report["rms"] < 0.05
    code, _, err = run(["compare", tmp_path / "crop.tif", "--design", recipe, "-o", out,
                        "--force", "--origin", "0,0"], capsys)
    wrong = json.loads(out.read_text())
    assert code == 0 and wrong["origin"] == {"value": [0.0, 0.0], "from": "option"}
    code, _, err = run(["compare", tmp_path / "crop.tif", "--design", recipe, "-o", out,
                        "--force", "--origin", "40,3"], capsys)
    assert code == 0 and "warning" not in err, err
    # Along a line, the map is placed first, then the profile compared.
    code, _, err = run(["compare", tmp_path / "crop.tif", "--design", recipe, "-o", out,
                        "--force", "--line", "41,16,94,16", "--skip-edge", 1], capsys)
    assert code == 0 and "warning" not in err, err
    line = json.loads(out.read_text())
    assert line["origin"]["from"] == "alignment"
    assert line["origin"]["value"] == [pytest.approx(40, abs=0.05), pytest.approx(3, abs=0.05)]
    assert abs(line["shift"]) < 0.1
    assert all(s["rms"] < 0.05 for s in line["segments"])  # the map's walls are pixels wide


def test_a_poor_alignment_is_a_warning(tmp_path, capsys):
    """A map of another design altogether: the best fit is poor, and said so."""
    from graylitho_cad.io.tiff import write_tiff

    recipe = tmp_path / "blocks.yaml"
    recipe.write_text(BLOCKS)
    rows, cols = 60, 60
    y, x = np.mgrid[0:rows, 0:cols]
    surface = -3.0 * (np.hypot(x - 30, y - 30) < 12) + 0.01 * np.sin(x)
    write_tiff(tmp_path / "other.tif", surface.astype(np.float32), pixel=PIXEL)
    code, _, err = run(["compare", tmp_path / "other.tif", "--design", recipe, "-o",
                        tmp_path / "r.json"], capsys)
    assert "warning: " in err and "--origin X,Y" in err, err
    if code == 0:
        assert json.loads((tmp_path / "r.json").read_text())["alignment"]["poor"]


def write_gsf(path, z_m, pixel_m, *, extra=""):
    """A Gwyddion Simple Field as the format's description gives it, written here byte by byte:
    the magic line, Key = Value lines, NUL padding to a multiple of 4, little-endian float32."""
    rows, cols = z_m.shape
    head = (f"Gwyddion Simple Field 1.0\nXRes = {cols}\nYRes = {rows}\n"
            f"XReal = {cols * pixel_m!r}\nYReal = {rows * pixel_m!r}\nXYUnits = m\nZUnits = m\n"
            f"Title = test{extra}\n").encode()
    head += b"\0" * (4 - len(head) % 4)
    path.write_bytes(head + np.asarray(z_m, dtype="<f4").tobytes())


def test_gwyddion_simple_field_height_map(tmp_path, capsys):
    """The cropped BLOCKS map as a .gsf (metres): read, placed by alignment and compared."""
    recipe = tmp_path / "blocks.yaml"
    recipe.write_text(BLOCKS)
    rows, cols = 68, 110
    y, x = np.mgrid[0:rows, 0:cols]
    xs, ys = 40 + (x + 0.5) * PIXEL, 3 + (rows - y - 0.5) * PIXEL
    surface = -blocks_truth(xs, ys) + 0.1
    write_gsf(tmp_path / "crop.gsf", surface * 1e-6, PIXEL * 1e-6)
    scan = read_scan(tmp_path / "crop.gsf")
    assert scan.kind == "map" and scan.pixel == pytest.approx(PIXEL)
    assert scan.z == pytest.approx(surface, abs=1e-6)
    out = tmp_path / "r.json"
    code, _, err = run(["compare", tmp_path / "crop.gsf", "--design", recipe, "-o", out],
                       capsys)
    assert code == 0 and "warning" not in err, err
    report = json.loads(out.read_text())
    placed = np.subtract(report["origin"]["value"], report["shift"])
    assert placed.tolist() == [pytest.approx(40, abs=0.05), pytest.approx(3, abs=0.05)]
    (tmp_path / "bad.gsf").write_bytes(b"Gwyddion Simple Field 1.0\nXRes = 4\n\0\0")
    code, _, err = run(["compare", tmp_path / "bad.gsf", "--design", recipe, "-o",
                        tmp_path / "b.json"], capsys)
    assert code == 2 and "bad.gsf: the header lacks YRes" in err


@pytest.mark.slow
def test_a_dose_drift_is_fitted_over_every_scan_point(tmp_path, capsys):
    """The mask exposed 5 % over the dose the calibration expects, through the test's own blur
    and linear resist: --fit-dose finds k = 1.05 from the whole scan, walls included."""
    import tifffile
    from scipy.ndimage import gaussian_filter

    recipe = tmp_path / "stairs.yaml"
    recipe.write_text(PSF_STAIRS.replace("height: 6", "height: 5"))
    mask = tmp_path / "mask.tif"
    code, _, err = run(["render", recipe, "-o", mask, "-q"], capsys)
    assert code == 0, err
    gray = tifffile.imread(mask).astype(np.float64)
    exposure = gaussian_filter(np.kron(gray / 255.0, np.ones((5, 5))), 15.0, mode="constant")
    depth = 6.0 * np.minimum(1.05 * exposure, 1.0)
    row = depth[depth.shape[0] // 2]
    x = (np.arange(row.size) + 0.5) * 0.1
    keep = (x >= 5) & (x <= 115)
    u, z = x[keep] - 5, -row[keep] + np.random.default_rng(3).normal(0, 0.005, keep.sum())
    (tmp_path / "s.txt").write_text("x (um) z (um)\n"
                                    + "".join(f"{a:.4f} {b:.5f}\n" for a, b in zip(u, z)))
    out = tmp_path / "d.json"
    code, stdout, err = run(["compare", tmp_path / "s.txt", "--design", recipe, "--line",
                             "5,8,115,8", "--shift", 0, "--fit-dose", "-o", out], capsys)
    assert code == 0, err
    fit = json.loads(out.read_text())["dose_fit"]
    assert fit["scale"] == pytest.approx(1.05, abs=0.005)
    assert fit["rms"] < 0.02 < fit["rms_at_1"]
    assert "dose fit: k = 1.05" in stdout or "dose fit: k = 1.04" in stdout
    # A linear resist through 0: k e develops exactly k times the depth, a curve 5 % too
    # deep would read the same, and that is said.
    assert fit["separable"] is False and fit["explained"] > 0.999
    assert "cannot be told from an error of the curve" in err
    # Recalibrated by that scale: the old (linear) curve's levels now develop 5 % more.
    from graylitho_cad.exposure.calibration.contrast import read_fit

    (tmp_path / "lin.csv").write_text("gray,depth_um\n" + "".join(
        f"{g},{6.0 * g / 255:.6f}\n" for g in range(0, 256, 5)))
    code, stdout, err = run(["recalibrate", out, "-o", tmp_path / "new.yaml", "--base",
                             tmp_path / "lin.csv"], capsys)
    assert code == 0, err
    assert "by the dose scale k = 1.05" in stdout
    # k e passes full exposure above 255 / 1.05: the new curve ends at 242, with a warning.
    assert "warning: above gray 242 k e leaves what lin.csv measured" in err
    assert "cannot tell the dose scale k from an error of the curve" in err
    new = read_fit(tmp_path / "new.yaml")
    g = np.arange(1, 240)
    assert new.evaluate(g) == pytest.approx(6.0 * 1.05 * g / 255, abs=0.03)
    assert new.metadata["refitted"]["dose_scale"] == pytest.approx(1.05, abs=0.005)


def test_a_shift_fitted_against_sharp_walls_is_warned_and_the_prediction_removes_its_bias(
        tmp_path, capsys):
    """A ramp (0 to 10 µm over 120 µm, then a wall) exposed through the illustrative curve and
    a 3 µm Gaussian, scanned 3.0 µm shifted without noise. Against the sharp design the fitted
    shift is biased (about 2.3 µm: the blurred wall leans); against the blurred prediction it is
    the truth, 3.0 µm."""
    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf
    from graylitho_cad.measure.profile import parse_line, sample_bilinear
    from graylitho_cad.pipeline.render_recipe import render

    recipe = tmp_path / "ramp.yaml"
    recipe.write_text("canvas: {size: [200, 30], pixel: 1}\nmax_depth: 10\npolarity: mold\n"
                      "calibration: illustrative-thick-positive\nshapes:\n"
                      "  - {type: ramp, at: [100, 15], size: [120, 30], height: 10}\n",
                      encoding="utf-8")
    rendering = render(load_recipe(recipe), keep=("depth",))
    predicted = ForwardModel(rendering.calibration, 1.0,
                             psf=parse_psf("gaussian 3 um")).predict(rendering.gray)
    line = parse_line("10,15,190,15")
    fine = np.linspace(0, line.length, int(line.length / 0.02) + 1)
    surface = -sample_bilinear(predicted, 1.0, line, fine)
    truth = 3.0
    x = np.arange(0, line.length + truth, 0.2)
    on = (x - truth >= 0) & (x - truth <= line.length)
    z = np.interp(x[on] - truth, fine, surface)
    scan = tmp_path / "scan.csv"
    scan.write_text("Lateral (µm),Total Profile (Å)\n" + "".join(
        f"{a:.4f},{b * 1e4:.2f}\n" for a, b in zip(x[on], z)), encoding="utf-8")
    base = ["compare", str(scan), "--design", str(recipe), "--line", "10,15,190,15", "-q"]
    assert main([*base, "-o", str(tmp_path / "sharp.json")]) == 0
    err = capsys.readouterr().err
    sharp = json.loads((tmp_path / "sharp.json").read_text())["shift"]
    assert abs(sharp - truth) > 0.3  # the known bias
    assert f"the shift {sharp:.4g} µm was fitted against the design's sharp walls" in err
    assert "--psf" in err
    assert main([*base, "-o", str(tmp_path / "blurred.json"), "--psf", "gaussian 3 um"]) == 0
    assert "sharp walls" not in capsys.readouterr().err
    assert json.loads((tmp_path / "blurred.json").read_text())["shift"] == pytest.approx(
        truth, abs=0.05)
