"""One reader of lab tables for every command: commas, semicolons with decimal commas, tabs,
quoted headers; the same file read by ``calibrate``, ``compare`` and the chip manifests."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from graylitho_cad.cli import main
from graylitho_cad.io.table import Dialect, read_records, sniff

GRAY = [0, 50, 100, 150, 200, 255]
DEPTH = [0.0, 1.5, 3.25, 5.125, 7.0, 9.0]  # exact in binary: the reference is these numbers


def _write(path, header, rows, *, sep, decimal=".", quote=False):
    def cell(v):
        text = repr(v) if isinstance(v, float) else str(v)
        text = text.replace(".", decimal)
        return f'"{text}"' if quote else text

    lines = [sep.join(f'"{h}"' if quote else h for h in header)]
    lines += [sep.join(cell(v) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


DIALECTS = {
    "comma": dict(sep=","),
    "semicolon, decimal comma": dict(sep=";", decimal=","),
    "tab": dict(sep="\t"),
    "tab, decimal comma": dict(sep="\t", decimal=","),
    "quoted header and cells": dict(sep=",", quote=True),
    "quoted, semicolon, decimal comma": dict(sep=";", decimal=",", quote=True),
}


@pytest.mark.parametrize("name", DIALECTS)
def test_calibrate_reads_every_dialect(tmp_path, capsys, name):
    src = _write(tmp_path / "points.csv", ["gray", "depth (µm)"], zip(GRAY, DEPTH),
                 **DIALECTS[name])
    assert main(["calibrate", str(src), "-o", str(tmp_path / "fit.yaml")]) == 0
    fitted = yaml.safe_load((tmp_path / "fit.yaml").read_text(encoding="utf-8"))
    assert fitted["points"]["gray"] == GRAY
    assert fitted["points"]["depth_um"] == DEPTH
    out = capsys.readouterr().out
    if name != "comma":  # the report says how the file was read
        words = {"semicolon": "semicolon-separated", "tab": "tab-separated",
                 "quoted": "quoted cells", "decimal comma": "decimal commas"}
        for key, said in words.items():
            if key in name:
                assert said in out, out


def test_compare_and_calibrate_read_the_same_semicolon_file(tmp_path, capsys):
    """The file that ``compare`` read and ``calibrate`` refused: both read it now."""
    src = _write(tmp_path / "lab.csv", ["gray", "depth_um"], zip(GRAY, DEPTH), sep=";",
                 decimal=",")
    assert main(["calibrate", str(src), "-o", str(tmp_path / "fit.yaml")]) == 0
    scan = _write(tmp_path / "scan.csv", ["x (um)", "z (um)"],
                  [(float(x), -1.5 if 20 <= x < 60 else 0.0) for x in range(0, 80)], sep=";",
                  decimal=",")
    recipe = tmp_path / "trench.yaml"
    recipe.write_text("canvas: {size: [80, 10], pixel: 1}\nmax_depth: 3\npolarity: mold\n"
                      "shapes:\n  - {type: cube, at: [40, 5], size: [40, 10, 1.5]}\n",
                      encoding="utf-8")
    assert main(["compare", str(scan), "--design", str(recipe), "--line", "0,5,80,5",
                 "-o", str(tmp_path / "r.json")]) == 0
    assert "semicolon-separated, decimal commas" in capsys.readouterr().out


def test_sniff_rules():
    assert sniff(["a;b", "1;2,5"]) == Dialect(";", ",", False)
    assert sniff(["a\tb", "1\t2.5", "2\t3,0"]).decimal == "."  # a point on a line: commas are not
    assert sniff(["a b", "1 2.5"]) == Dialect(" ", ".", False)
    assert sniff(['"x","y"', '"1,5","2"']) == Dialect(",", ",", True)
    dialect, header, records = read_records("# a comment\nid;gray;depth_um\n1;10;0,25\n2;20;\n")
    assert header == ["id", "gray", "depth_um"]
    assert [(n, r["depth_um"]) for n, r in records] == [(3, "0.25"), (4, "")]


def test_chip_manifest_written_with_semicolons_is_read(tmp_path, capsys):
    """A chip manifest re-saved by a spreadsheet with a European locale pools like the original."""
    rows = [(i + 1, g, 10.0 * i, 5.0, 4.0, d) for i, (g, d) in enumerate(zip(GRAY, DEPTH))]
    src = _write(tmp_path / "chip.csv", ["id", "gray", "x_um", "y_um", "size_um", "depth_um"],
                 rows, sep=";", decimal=",")
    assert main(["calibrate", str(src), "-o", str(tmp_path / "fit.yaml")]) == 0
    fitted = yaml.safe_load((tmp_path / "fit.yaml").read_text(encoding="utf-8"))
    np.testing.assert_array_equal(fitted["points"]["depth_um"], DEPTH)
