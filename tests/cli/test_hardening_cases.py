"""Each input that once ended in a traceback is one sentence on stderr and exit status 2:
hand-edited compare reports, impossible dates, bad profiles and layer patterns, pixels of 0, a
chip too large to allocate, 7- and 12-bit scans, a damaged PLY, outputs named like inputs, and
messages that quote too much, a memory address, an option the command lacks or raw escapes."""

from __future__ import annotations

import copy
import json
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad.cli import main
from graylitho_cad.exposure.calibration.calibrations import BUNDLED_DIR

PROFILES = Path(__file__).resolve().parents[2] / "graylitho_cad" / "machines" / "profiles"
SMALL = "canvas: {size: [30, 20], pixel: 0.5}\nmax_depth: 5\n"
CUBE = SMALL + "shapes:\n  - {type: cube, at: [15, 10], size: [4, 4, 3]}\n"


def one_sentence(argv, capfd, *, cwd=None) -> str:
    """Run the CLI: exit status 2, one line on stderr, no traceback; the line."""
    capfd.readouterr()
    code = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    assert code == 2, (argv, out, err)
    assert err.count("\n") == 1 and err.startswith("graylitho: error: "), err
    assert "Traceback" not in err and "\x1b" not in err and " object at 0x" not in err, err
    return err


@pytest.fixture
def mask(tmp_path):
    path = tmp_path / "m.tif"
    assert main(["chip", "-o", str(path), "--canvas", "60", "40", "--size", "8", "--gap", "2",
                 "--count", "4"]) == 0
    return path


# ----------------------------------------------------------------------------- pixels, chips

@pytest.mark.parametrize("pixel", ["0", "-1", "1e-9", "1e999", "nan", "inf", "-inf"])
@pytest.mark.parametrize("command", ["view", "simulate"])
def test_a_pixel_of_zero_or_too_small_is_one_sentence(mask, tmp_path, capfd, pixel, command):
    out = tmp_path / ("v.html" if command == "view" else "p.tif")
    err = one_sentence([command, mask, "-o", out, f"--pixel={pixel}", "--calibration", "linear",
                        "--max-depth", "5"], capfd)
    assert err.startswith("graylitho: error: --pixel: ") and \
        err.endswith("must lie in 0.001..10000 µm\n"), err
    assert not out.exists()


@pytest.mark.parametrize("pixel", ["1e999", "nan", "inf", "0"])
def test_every_pixel_option_names_itself_and_its_rule(tmp_path, capfd, pixel):
    """chip, compare and response parse --pixel as view and simulate do, before any file."""
    scan = tmp_path / "s.tif"
    for argv in (["chip", "-o", tmp_path / "c.tif", "--canvas", "60", "40"],
                 ["compare", scan, "--design", tmp_path / "r.yaml", "-o", tmp_path / "c.json"],
                 ["response", scan, "--chip", tmp_path / "c.tif", "-o", tmp_path / "p.yaml"]):
        err = one_sentence([*argv, f"--pixel={pixel}"], capfd)
        assert err.startswith("graylitho: error: --pixel: ") and \
            err.endswith("must lie in 0.001..10000 µm\n"), (argv[0], err)
    assert list(tmp_path.iterdir()) == []


def test_chip_of_size_zero_is_one_sentence(tmp_path, capfd):
    err = one_sentence(["chip", "-o", tmp_path / "c.tif", "--size", "0", "--gap", "0"], capfd)
    assert "size=0 must be > 0" in err
    err = one_sentence(["chip", "-o", tmp_path / "c.tif", "--size", "0", "--gap", "0",
                        "--canvas", "60", "40"], capfd)
    assert "size=0 must be > 0" in err


def test_a_chip_too_large_for_memory_is_refused_before_it_is_made(tmp_path, capfd):
    """1e9 x 540 µm at 0.5 µm: 2e9 x 1080 px, 2.16e12 bytes = 1.96 TiB."""
    err = one_sentence(["chip", "-o", tmp_path / "c.tif", "--canvas", "1e9", "540"], capfd)
    assert "2,000,000,000 x 1,080 px chip would take 1.96 TiB of memory" in err
    assert "smaller canvas or a coarser pixel" in err
    assert list(tmp_path.iterdir()) == []


def test_old_numbered_chips_leave_with_a_new_single_chip(tmp_path, capfd):
    out = tmp_path / "c.tif"
    assert main(["chip", "-o", str(out)]) == 0  # two frames: c_1.*, c_2.*
    assert {p.name for p in tmp_path.iterdir()} == {
        f"c_{k}.{e}" for k in (1, 2) for e in ("tif", "csv", "json")}
    one_sentence(["chip", "-o", out, "--count", "10"], capfd)  # the old ones exist: --force
    assert main(["chip", "-o", str(out), "--count", "10", "--force"]) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"c.tif", "c.csv", "c.json"}


# ------------------------------------------------------------------------ dates, profiles

@pytest.mark.parametrize("where", ["recipe", "profile", "metadata"])
def test_an_impossible_date_is_text_not_an_error(tmp_path, capfd, where):
    if where == "recipe":
        path = tmp_path / "r.yaml"
        path.write_text(CUBE + "description: 2025-02-30\n")
        assert main(["render", str(path), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
        path.write_text(CUBE.replace("cube,", "cube, z: 2025-02-30,"))
        err = one_sentence(["render", path, "-o", tmp_path / "n.tif"], capfd)
        assert "2025-02-30" in err
    elif where == "profile":
        path = tmp_path / "p.yaml"
        path.write_text((PROFILES / "generic-dmd-1080p.yaml").read_text()
                        + "notes: 2025-02-30\n")
        assert main(["machines", str(path)]) == 0
        path.write_text((PROFILES / "generic-dmd-1080p.yaml").read_text()
                        + "bits: {value: 2025-02-30, source: me}\n")
        one_sentence(["machines", path], capfd)
    else:
        shutil.copy(BUNDLED_DIR / "illustrative-thick-positive.csv", tmp_path / "c.csv")
        meta = (BUNDLED_DIR / "illustrative-thick-positive.meta.yaml").read_text()
        (tmp_path / "c.meta.yaml").write_text(meta.replace('date: "2025-01-01"',
                                                           "date: 2025-02-30"))
        assert main(["calibrate", str(tmp_path / "c.csv"), "--meta",
                     str(tmp_path / "c.meta.yaml"), "-o", str(tmp_path / "f.yaml")]) == 0
        assert "date: '2025-02-30'" in (tmp_path / "f.yaml").read_text()


@pytest.mark.parametrize("response", ["x", "{value: x, source: me}", "{value: 5, source: me}",
                                      "{value: [[0, x]], source: me}",
                                      "{value: [[0, 0], [255, 1e999]], source: me}"])
def test_a_profile_response_that_is_no_table_is_one_sentence(tmp_path, capfd, response):
    path = tmp_path / "p.yaml"
    path.write_text((PROFILES / "generic-dmd-1080p.yaml").read_text()
                    + f"response: {response}\n")
    err = one_sentence(["machines", path], capfd)
    assert "response" in err


def test_escape_sequences_in_a_profile_name_never_reach_the_terminal(tmp_path, capfd):
    path = tmp_path / "p.yaml"
    path.write_text((PROFILES / "generic-dmd-1080p.yaml").read_text().replace(
        "name: generic-dmd-1080p", 'name: "evil\\e[2J\\e[31m"'))
    err = one_sentence(["machines", path], capfd)
    assert "name: must be printable text; it holds the control character U+001B" in err


@pytest.mark.parametrize("pattern", ["{level:>4000000000}", "{level.__class__}", "{level[0]}",
                                     "{level!r}", "{x}", "{level:{layer}}", "{", "{0}",
                                     "{level:>100}", "{layer.real}"])
def test_layer_name_formats_with_more_than_the_fields_are_refused(tmp_path, capfd, pattern):
    path = tmp_path / "p.yaml"
    path.write_text((PROFILES / "generic-dmd-1080p.yaml").read_text()
                    + f"layer_names: {{value: {json.dumps(pattern)}, source: me}}\n")
    err = one_sentence(["machines", path], capfd)
    assert "may use {level} and {layer} only" in err


@pytest.mark.parametrize("pattern, names", [("GRAY_{level:03d}", ["GRAY_001", "GRAY_255"]),
                                            ("L{layer:>4}", ["L   1", "L 255"]),
                                            ("{level}", ["1", "255"])])
def test_the_documented_layer_fields_still_work(pattern, names):
    from graylitho_cad.io.dxf import layer_names

    assert list(layer_names({1: 1, 255: 255}, pattern).values()) == names


# ---------------------------------------------------------------------------- files read

def packed_tiff(path: Path, bits: int, rows: int = 20, cols: int = 30) -> None:
    """An uncompressed one-channel TIFF of ``bits``-bit samples, packed MSB first, written
    here from the TIFF 6.0 layout (tifffile cannot write them without imagecodecs)."""
    values = np.arange(rows * cols) % (1 << bits)
    data = bytearray()
    for r in range(rows):
        acc = n = 0
        for v in values[r * cols:(r + 1) * cols]:
            acc, n = (acc << bits) | int(v), n + bits
            while n >= 8:
                n -= 8
                data.append((acc >> n) & 0xFF)
        if n:
            data.append((acc << (8 - n)) & 0xFF)
    entries = [(256, 3, cols), (257, 3, rows), (258, 3, bits), (259, 3, 1), (262, 3, 1),
               (273, 4, None), (277, 3, 1), (278, 3, rows), (279, 4, len(data))]
    start = 8 + 2 + 12 * len(entries) + 4
    out = bytearray(b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", len(entries)))
    for tag, kind, value in entries:
        value = start if value is None else value
        out += struct.pack("<HHI", tag, kind, 1) + (struct.pack("<HH", value, 0) if kind == 3
                                                     else struct.pack("<I", value))
    path.write_bytes(bytes(out + struct.pack("<I", 0) + data))


@pytest.mark.parametrize("bits", [7, 12])
def test_7_and_12_bit_tiff_scans_are_one_sentence(tmp_path, capfd, bits):
    scan = tmp_path / "s.tif"
    packed_tiff(scan, bits)
    (tmp_path / "r.yaml").write_text(CUBE)
    err = one_sentence(["compare", scan, "--design", tmp_path / "r.yaml", "--pixel", "0.5",
                        "-o", tmp_path / "rep.json"], capfd)
    assert f"the height map has {bits}-bit samples; save it with 8 or 16 bits" in err
    err = one_sentence(["simulate", scan, "-o", tmp_path / "p.tif", "--calibration", "linear",
                        "--max-depth", "3", "--pixel", "0.5"], capfd)
    assert f"has {bits}-bit samples" in err


def test_a_ply_face_index_out_of_range_is_one_sentence(tmp_path, capfd):
    (tmp_path / "bad.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0\n10 0 0\n0 10 0\n0 0 10\n3 0 1 2\n3 0 1 3\n3 0 2 3\n3 1 2 99\n")
    (tmp_path / "r.yaml").write_text(
        SMALL.replace("max_depth: 5", "max_depth: 12")
        + "shapes:\n  - {type: mesh, file: bad.ply, at: [15, 10]}\n")
    err = one_sentence(["render", tmp_path / "r.yaml", "-o", tmp_path / "m.tif"], capfd)
    assert "has a face with vertex index 99, but only 4 vertices" in err


def test_a_height_map_pillow_cannot_identify_names_no_memory_address(tmp_path, capfd):
    (tmp_path / "h.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40)
    (tmp_path / "r.yaml").write_text(
        CUBE.replace("{type: cube, at: [15, 10], size: [4, 4, 3]}",
                     "{type: heightmap, file: h.png, at: [15, 10], pixel: 1, height: 2}"))
    err = one_sentence(["render", tmp_path / "r.yaml", "-o", tmp_path / "m.tif"], capfd)
    assert "h.png" in err


# ----------------------------------------------------------------- outputs never inputs

def test_an_output_never_replaces_an_input_even_with_force(tmp_path, capfd):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(CUBE)
    before = recipe.read_bytes()
    rule = "is an input of this command; an output never replaces an input, not even with " \
           "--force"
    assert rule in one_sentence(["render", recipe, "-o", tmp_path / "m.tif", "--depth", recipe,
                                 "--force"], capfd)
    assert rule in one_sentence(["view", recipe, "-o", recipe, "--force"], capfd)
    (tmp_path / "link.yaml").symlink_to(recipe)
    assert rule in one_sentence(["view", tmp_path / "link.yaml", "-o", recipe, "--force"], capfd)
    assert recipe.read_bytes() == before
    shutil.copy(BUNDLED_DIR / "illustrative-thick-positive.csv", tmp_path / "c.csv")
    csv_before = (tmp_path / "c.csv").read_bytes()
    assert rule in one_sentence(["calibrate", tmp_path / "c.csv", "-o", tmp_path / "f.yaml",
                                 "--plot", tmp_path / "c.csv", "--force"], capfd)
    assert (tmp_path / "c.csv").read_bytes() == csv_before and not (tmp_path / "f.yaml").exists()
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "-q"]) == 0
    assert rule in one_sentence(["simulate", tmp_path / "m.tif", "-o", tmp_path / "m.tif",
                                 "--calibration", "linear", "--max-depth", "5", "--force"],
                                capfd)


# --------------------------------------------------------------------------- expressions

SURFACE = SMALL + ("shapes:\n  - type: surface\n    at: [15, 10]\n    size: [8, 6]\n"
                   "    height: \"EXPR\"\n")


@pytest.mark.parametrize("expression, says", [
    ("(" * 300 + "x" + ")" * 300, "nests more than 50 levels deep"),
    ("-" * 400 + "x", "nests more than 50 levels deep"),
    ("1 + ٣", "unexpected '٣' at column 5"),
    ("x + " * 100 + "q", "unknown name 'q'"),
    ("x" + " + x" * 150 + " +", "ends too early"),
])
def test_expression_errors_quote_at_most_24_characters(tmp_path, capfd, expression, says):
    import re

    (tmp_path / "r.yaml").write_text(SURFACE.replace("EXPR", expression))
    err = one_sentence(["render", tmp_path / "r.yaml", "-o", tmp_path / "m.tif"], capfd)
    assert says in err and "r.yaml, line 4: shapes[0] (surface): height: " in err, err
    quoted = re.findall(r"'([^']*)'", err.split("height:")[-1])
    assert quoted and max(len(q) for q in quoted) <= 25, quoted  # 24 and the ellipsis


# ------------------------------------------------------------------ reports for recalibrate

@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A real compare report: a ramp's mask, exposed through a known curve and PSF by the
    forward model, scanned along a line and compared with its recipe."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "measure"))
    import test_recalibrate as t

    folder = tmp_path_factory.mktemp("report")
    out = t.ramp_compare_report(folder)
    assert main(["recalibrate", str(out), "-o", str(folder / "ok.yaml"), "--margin", "3"]) == 0
    return json.loads(out.read_text())


#: Where a hand edit lands (a path into the report) and what it writes there.
EDITS = [("g_max",), ("length",), ("tip_radius",), ("psf",), ("psf", "sigma"), ("psf", "kind"),
         ("response",), ("response", "g_max"), ("response", "table"), ("scan",),
         ("scan", "file"), ("design",), ("profile",), ("profile", "u"), ("profile", "z"),
         ("profile", "gray"), ("profile", "gray", 5), ("profile", "depth", 0),
         ("profile", "edge_distance"), ("profile", "exposure", 3), ("dose_fit",)]
VALUES = ["x", -1, 0, 1e999, None, [], {}, True, [[0, "x"]], 1e308]


def _edited(report: dict, path: tuple, value):
    data = copy.deepcopy(report)
    where = data
    for key in path[:-1]:
        where = where[key]
    where[path[-1]] = value
    return data


@pytest.mark.slow
def test_recalibrate_on_hand_edited_reports_is_one_sentence_or_a_fit(report, tmp_path, capfd):
    """Every edit of EDITS x VALUES (210 reports): exit 0 with a fit, or 2 with one sentence
    naming the report; never a traceback."""
    counts = {0: 0, 2: 0}
    for path in EDITS:
        for value in VALUES:
            text = json.dumps(_edited(report, path, value)).replace("Infinity", "1e999")
            (tmp_path / "h.json").write_text(text)
            capfd.readouterr()
            code = main(["recalibrate", str(tmp_path / "h.json"), "-o", str(tmp_path / "h.yaml"),
                         "--margin", "3", "--force"])
            out, err = capfd.readouterr()
            assert code in (0, 2), (path, value)
            if code == 2:
                assert err.count("\n") == 1 and "h.json" in err and "Traceback" not in err, \
                    (path, value, err)
            counts[code] += 1
    print(f"\nrecalibrate on hand-edited reports: {sum(counts.values())} cases, "
          f"{counts[2]} one sentence, {counts[0]} fits")
    assert counts[2] >= 150


def test_recalibrate_names_the_edited_field(report, tmp_path, capfd):
    for path, value, says in [(("g_max",), "x", "g_max: must be an integer (it is 'x')"),
                              (("profile", "gray", 3), 1e999,
                               "profile.gray[3]: must be an integer (it is 'inf')"),
                              (("psf", "sigma"), "x", "psf.sigma: must be a number"),
                              (("profile", "u"), [1, 2], "z has 1798 values but u has 2"),
                              (("dose_fit",), {"scale": -1}, "dose_fit.scale")]:
        (tmp_path / "h.json").write_text(json.dumps(_edited(report, path, value)).replace(
            "Infinity", "1e999"))
        err = one_sentence(["recalibrate", tmp_path / "h.json", "-o", tmp_path / "h.yaml",
                            "--margin", "3"], capfd)
        assert says in err, err


def _impossible(report: dict, how: str) -> tuple[dict, str]:
    """A report edited so that its readings cannot be of its 10 µm relief, and what the
    refusal must say of them."""
    data = copy.deepcopy(report)
    profile = data["profile"]
    if how == "one level at -2336 um":  # the top level's points, hand-edited
        profile["z"] = [-2336.0 if g == 255 else z for g, z in zip(profile["gray"], profile["z"])]
        return data, "gray 255 reads a depth of 2336 µm, beyond ±100 µm"
    profile["z"] = [z * 1000 for z in profile["z"]]  # nm written as µm
    return data, f"gray {min(g for g in profile['gray'] if g > 0)} reads a depth of "


@pytest.mark.parametrize("how", ["one level at -2336 um", "heights in nm read as µm"])
def test_recalibrate_refuses_impossible_readings_before_fitting(report, tmp_path, how):
    """Such a report once made the fit run for minutes: now exit 2 and one sentence naming
    the report, the level and the bound (10 times the design's max_depth of 10 µm), the
    height unit to check; no output. The timeout only guards against a hang."""
    import subprocess
    import sys

    assert report["design"]["max_depth"] == 10
    data, says = _impossible(report, how)
    (tmp_path / "h.json").write_text(json.dumps(data))
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "recalibrate",
                           str(tmp_path / "h.json"), "-o", str(tmp_path / "h.yaml"), "--margin",
                           "3"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith(f"graylitho: error: {tmp_path / 'h.json'}: "), done.stderr
    assert says in done.stderr and "(10 times the relief's thickness of 10 µm)" in done.stderr \
        and "--z-unit" in done.stderr, done.stderr
    assert not (tmp_path / "h.yaml").exists()


# ------------------------------------------------------------------------------ response

@pytest.fixture
def response_chip(tmp_path):
    chip = tmp_path / "rc.tif"
    assert main(["chip", "-o", str(chip), "--canvas", "200", "100", "--size", "20", "--gap",
                 "5", "--count", "4", "--response", "100,200"]) == 0
    return chip


def test_response_on_a_scan_that_misses_the_squares_is_one_sentence(tmp_path, capfd,
                                                                      response_chip):
    import tifffile

    scan = tmp_path / "s.tif"
    tifffile.imwrite(scan, np.zeros((40, 40), np.float32), resolution=(1e4, 1e4),
                     resolutionunit="CENTIMETER")
    err = one_sentence(["response", scan, "--chip", response_chip, "-o", tmp_path / "p.yaml",
                        "--machine", "generic-dmd-1080p"], capfd)
    assert "0 of 4 uniform squares have a depth" in err


def test_response_with_a_gray_of_1e999_is_one_sentence(tmp_path, capfd, response_chip):
    manifest = tmp_path / "rc.csv"
    lines = manifest.read_text().splitlines()
    first = lines[1].split(",")
    first[1] = "1e999"
    manifest.write_text("\n".join([lines[0], ",".join(first), *lines[2:]]) + "\n")
    err = one_sentence(["response", tmp_path / "scan.tif", "--chip", response_chip, "-o",
                        tmp_path / "p.yaml", "--machine", "generic-dmd-1080p"], capfd)
    assert "rc.csv line 2: gray '1e999' must be a finite number" in err


@pytest.mark.parametrize("bad, says", [("0 - 5", "the surface dips to -4 µm at x=0.05"),
                                       ("log(0 - 1)", "the surface's expression is not a finite "
                                                      "number at x=0.05")])
def test_a_surface_is_checked_at_every_pixel_that_renders(tmp_path, capfd, bad, says):
    """A band 0.01 µm wide at x = 0.05 µm from the centre: the 401-point probe of the
    validation (every 0.02 µm from -4 µm: ..., 0.04, 0.06, ...) misses it, the pixel centred
    there (0.1 µm pixels) does not."""
    (tmp_path / "r.yaml").write_text(
        "canvas: {size: [30, 20], pixel: 0.1}\nmax_depth: 5\nshapes:\n  - type: surface\n"
        "    at: [15, 10]\n    size: [8, 6]\n"
        f"    height: \"1 + where(abs(x - 0.05) < 0.005, {bad}, 0)\"\n")
    err = one_sentence(["render", tmp_path / "r.yaml", "-o", tmp_path / "m.tif"], capfd)
    assert says in err and "between the points it was checked at" in err, err
    assert not (tmp_path / "m.tif").exists()


def test_a_diffuser_near_its_cell_bound_refuses_at_once(tmp_path, capfd):
    """19990² µm at ℓ = 10 µm: 3.996e6 cells, under the 4e6 bound; × 256 modes = 1.02e9
    cell-modes, beyond the 2e7 validated in about a minute: refused before any sampling."""
    import time

    (tmp_path / "r.yaml").write_text(
        "canvas: {size: [20000, 20000], pixel: 10}\nmax_depth: 5\nshapes:\n"
        "  - {type: diffuser, at: [10000, 10000], size: [19990, 19990], rms: 0.3, "
        "correlation_length: 10}\n")
    start = time.perf_counter()
    err = one_sentence(["render", tmp_path / "r.yaml", "-o", tmp_path / "m.tif"], capfd)
    assert time.perf_counter() - start < 30
    assert "holds 4e+06 correlation cells; with 256 modes that is 1.02e+09 cell-modes" in err


def test_a_canvas_of_many_gigabytes_states_its_size_before_it_starts(tmp_path):
    """60000² px at 8 bits and a float32 depth map: 3.6e9 + 14.4e9 bytes, said on stderr
    before any work (the render is stopped once it is said)."""
    import os
    import subprocess
    import sys

    (tmp_path / "r.yaml").write_text("canvas: {size: [60000, 60000], pixel: 1}\nmax_depth: 5\n"
                                     "shapes:\n  - {type: cube, at: [15, 10], size: [4, 4, 3]}\n")
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-m", "graylitho_cad.cli", "render",
                             str(tmp_path / "r.yaml"), "-o", str(tmp_path / "m.tif"), "--depth",
                             str(tmp_path / "d.tif")], cwd=tmp_path, stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONPATH": str(root)})
    try:
        line = proc.stderr.readline()
    finally:
        proc.kill()
        proc.wait(timeout=60)
    free = __import__("shutil").disk_usage(tmp_path).free
    if free > 18e9:
        assert line.startswith("render: 60,000 x 60,000 px: writing about 18 GB"), line
    else:
        assert "take about 18 GB but the disk of" in line, line


# ------------------------------------------------------------------ library noise, full disk

def _ascii_box_stl(path: Path) -> Path:
    """A 10 x 6 x 4 µm box as ASCII STL whose first facet normal is MSVC's NaN ("-1.#IND00"),
    as some exporters write it: the mesh is whole, only that normal is unreadable."""
    import re

    import trimesh

    box = trimesh.creation.box(extents=(10, 6, 4))
    text = trimesh.exchange.stl.export_stl_ascii(box)
    text = re.sub(r"facet normal [^\n]*", "facet normal -1.#IND00 -1.#IND00 -1.#IND00", text,
                  count=1)
    path.write_text(text)
    return path


def test_an_stl_render_prints_no_traceback_and_no_library_log(tmp_path):
    import io
    import logging
    import subprocess
    import sys

    import tifffile
    import trimesh

    stl = _ascii_box_stl(tmp_path / "box.stl")
    # The premise: read on its own, trimesh logs a warning with a traceback for this file.
    records = []
    handler = logging.Handler()
    handler.emit = records.append
    logging.getLogger("trimesh").addHandler(handler)
    try:
        trimesh.load(io.BytesIO(stl.read_bytes()), file_type="stl", force="mesh")
    finally:
        logging.getLogger("trimesh").removeHandler(handler)
    assert any(r.exc_info for r in records), [r.getMessage() for r in records]

    (tmp_path / "r.yaml").write_text("canvas: {size: [30, 20], pixel: 0.5}\nmax_depth: 5\n"
                                     "polarity: mold\nshapes:\n"
                                     "  - {type: mesh, file: box.stl, at: [15, 10]}\n")
    # Logging configured to show everything, as an application embedding the CLI may do.
    code = ("import logging, sys; logging.basicConfig(level=logging.DEBUG); "
            "from graylitho_cad.cli import main; sys.exit(main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", code, "render", str(tmp_path / "r.yaml"), "-o",
                           str(tmp_path / "m.tif"), "-q", "--no-cache"], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "trimesh" not in done.stderr \
        and "face_normals" not in done.stderr, done.stderr
    gray = tifffile.imread(tmp_path / "m.tif")
    # The box, 4 of 5 µm high in a mold, is lit over its 10 x 6 µm footprint (20 x 12 px).
    lit = np.argwhere(gray > 0)
    assert gray.shape == (40, 60) and lit.size
    rows, cols = np.ptp(lit[:, 0]) + 1, np.ptp(lit[:, 1]) + 1
    assert (rows, cols) == (12, 20), (rows, cols)


@pytest.mark.parametrize("command", ["render", "chip"])
def test_a_full_disk_keeps_the_old_set_whole(tmp_path, command):
    """A file-size limit (RLIMIT_FSIZE, in the child only) makes every write beyond 4 KB fail
    as a full disk does: the command says so in one sentence and the set written before stays
    byte for byte, with no temporary left beside it."""
    import resource
    import subprocess
    import sys

    (tmp_path / "a.yaml").write_text(CUBE)
    (tmp_path / "b.yaml").write_text(CUBE.replace("[30, 20]", "[200, 150]"))

    def argv(k: str) -> list[str]:
        if command == "render":
            return ["render", str(tmp_path / f"{k}.yaml"), "-o", str(tmp_path / "m.tif"),
                    "--depth", str(tmp_path / "d.tif"), "--preview", str(tmp_path / "p.png"),
                    "-q", "--no-cache", "--force"]
        return ["chip", "-o", str(tmp_path / "m.tif"), "--size", "8", "--gap", "2", "--force",
                *(["--canvas", "60", "40", "--count", "4"] if k == "a" else
                  ["--canvas", "300", "200", "--count", "9"])]

    first = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", *argv("a")],
                           capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.suffix != ".yaml"}
    assert {"m.tif", "m.json" if command == "render" else "m.csv"} <= set(before)

    def limit() -> None:
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", *argv("b")],
                          capture_output=True, text=True, timeout=300, preexec_fn=limit)
    assert done.returncode == 2, done.stderr
    assert re.fullmatch(r"graylitho: error: cannot write \S+ and the files beside it: the "
                        r"(disk is full|file is larger than the file system or a file size "
                        r"limit allows).*\n", done.stderr), done.stderr
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.suffix != ".yaml"}
    assert after == before


def test_a_chip_manifest_row_without_its_gray_is_one_sentence(tmp_path, capfd):
    """A measured square whose gray cell was emptied (once a TypeError traceback)."""
    manifest = tmp_path / "chip.csv"
    manifest.write_text("id,gray,x_um,y_um,size_um,depth_um\n1,,20,20,8,1.5\n2,51,30,20,8,2\n")
    err = one_sentence(["compare", "--manifest", manifest, "-o", tmp_path / "r.json"], capfd)
    assert f"{manifest} line 2: gray is empty" in err, err
    assert not (tmp_path / "r.json").exists()


def test_a_single_file_output_removes_the_temporaries_of_dead_writers(tmp_path):
    """A writer killed before its rename leaves ``.NAME.PID.XXXXXXXX.part``: the next write of
    that name removes it (a process id beyond Linux's largest is dead), not a live one's."""
    from graylitho_cad.io.atomic import write_bytes

    dead = tmp_path / f".v.html.{2 ** 22 + 1}.abcdefgh.part"
    alive = tmp_path / f".v.html.{__import__('os').getpid()}.abcdefgh.part"
    other = tmp_path / f".w.html.{2 ** 22 + 1}.abcdefgh.part"
    for path in (dead, alive, other):
        path.write_bytes(b"half")
    write_bytes(tmp_path / "v.html", b"<html>", force=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [alive.name, other.name, "v.html"])
