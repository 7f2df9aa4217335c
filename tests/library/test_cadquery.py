"""cadquery Workplanes, shapes and assemblies as parts (``Shape.from_part``), against closed forms.

These need the ``cadquery`` extra (cadquery 2.8 with build123d 0.12, both on OCP 7.9), which
the base install does not bring: where cadquery is not importable the module is skipped with
the reason, except under ``GRAYLITHO_CADQUERY=required`` (the second venv of ``.ci/run``), where
that is a failure. ``pytest -m cadquery`` runs just these.
"""

from __future__ import annotations

import math
import os
import re
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import cadquery as cq
except ImportError as error:  # an OCP of another build fails with ImportError too
    if os.environ.get("GRAYLITHO_CADQUERY") == "required":
        raise
    pytest.skip(f"cadquery is not importable ({error}); install the extra: "
                f"pip install '.[cadquery]'", allow_module_level=True)

from graylitho_cad import Recipe, Shape, render
from graylitho_cad.errors import PartError

pytestmark = pytest.mark.cadquery


def centres(width, height, pixel):
    """x and y of every pixel centre (SPEC: x = (c + 0.5) p, y = H - (r + 0.5) p)."""
    xs = (np.arange(round(width / pixel)) + 0.5) * pixel
    ys = height - (np.arange(round(height / pixel)) + 0.5) * pixel
    return np.meshgrid(xs, ys)


def heights(shapes, size, pixel):
    recipe = Recipe.create(size=size, pixel=pixel, max_depth=10, polarity="mold", shapes=shapes)
    return render(recipe).heights


def plate_with_a_hole():
    """A 20 x 12 x 3 plate, built centred on the origin, with a hole of radius 2 through it
    4 µm right of its centre."""
    return cq.Workplane("XY").box(20, 12, 3).faces(">Z").workplane().center(4, 0).hole(4)


def test_a_cadquery_plate_with_a_hole_and_a_build123d_box_render_at_their_heights():
    from build123d import Box

    pixel, plate_at, box_at = 0.25, (14.0, 10.0), (33.0, 10.0)
    h = heights([Shape.from_part(plate_with_a_hole(), name="plate", at=plate_at, z=1.5),
                 Shape.from_part(Box(6, 4, 5), name="box", at=box_at)], (40, 20), pixel)
    x, y = centres(40, 20, pixel)
    dx, dy = x - plate_at[0], y - plate_at[1]
    r = np.hypot(dx - 4, dy)  # the hole, 4 µm right of the footprint's centre
    in_plate = (np.abs(dx) < 10 - pixel) & (np.abs(dy) < 6 - pixel)
    solid = in_plate & (r > 2 + pixel)
    hole = r < 2 - pixel
    in_box = (np.abs(x - box_at[0]) < 3 - pixel) & (np.abs(y - box_at[1]) < 2 - pixel)
    near_box = (np.abs(x - box_at[0]) < 3 + pixel) & (np.abs(y - box_at[1]) < 2 + pixel)
    outside = ~((np.abs(dx) < 10 + pixel) & (np.abs(dy) < 6 + pixel)) & ~near_box
    assert solid.sum() > 3000 and hole.sum() > 150 and in_box.sum() > 300
    assert np.allclose(h[solid], 1.5 + 3, rtol=0, atol=1e-9)
    assert np.all(h[hole] == 0) and np.all(h[outside] == 0)
    assert np.allclose(h[in_box], 5, rtol=0, atol=1e-9)


def test_a_cadquery_solid_keeps_its_volume_as_a_part():
    from build123d import Solid

    solid = plate_with_a_hole().val().Solids()[0]  # a cq.Solid, of the Workplane's Compound
    plate = Shape.from_part(solid, name="plate")
    assert isinstance(plate.params.part, Solid) and plate.params.part.wrapped.IsSame(solid.wrapped)
    assert plate.params.part.volume == pytest.approx(20 * 12 * 3 - math.pi * 2 ** 2 * 3,
                                                     rel=1e-9)


def test_a_filleted_block_has_the_fillet_profile_and_volume():
    side, tall, radius, pixel, at = 10.0, 4.0, 1.5, 0.25, (10.0, 10.0)
    block = cq.Workplane("XY").box(side, side, tall).edges(">Z").fillet(radius)
    h = heights([Shape.from_part(block, name="filleted block", at=at)], (20, 20), pixel)
    x, y = centres(20, 20, pixel)
    # Distance in from the nearer side wall of x and of y; along an edge the top falls on a
    # quarter circle of the fillet radius, and where two fillets meet the lower one holds.
    u, v = side / 2 - np.abs(x - at[0]), side / 2 - np.abs(y - at[1])

    def profile(d):
        d = np.clip(d, 0, radius)
        return tall - radius + np.sqrt(np.maximum(radius ** 2 - (radius - d) ** 2, 0))

    expected = np.where((u > 0) & (v > 0), np.minimum(profile(u), profile(v)), 0.0)
    flat = (u > radius) & (v > radius)
    assert flat.sum() > 700 and ((u > 0) & (v > 0) & ~flat).sum() > 800
    assert np.allclose(h[flat], tall, rtol=0, atol=1e-9)
    # Every pixel within the chord tolerance (0.005 µm) of the fillet, below it (the triangles'
    # chords lie inside a convex surface), and nothing outside the footprint.
    assert np.abs(h - expected).max() <= 0.005 and (h - expected).max() < 1e-9
    # The removed volume: each edge's cross-section r^2 (1 - pi/4) along its length, less what
    # two fillets remove twice at each corner, r^3 (5/3 - pi/2).
    volume = side * side * tall - 4 * side * radius ** 2 * (1 - math.pi / 4) \
        + 4 * radius ** 3 * (5 / 3 - math.pi / 2)
    part = Shape.from_part(block, name="filleted block").params.part
    assert part.volume == pytest.approx(volume, rel=1e-7)


def test_a_cadquery_assembly_is_placed_by_its_locations():
    pixel, at = 0.25, (15.0, 10.0)
    assembly = (cq.Assembly()
                .add(cq.Workplane("XY").box(4, 4, 2), name="low", loc=cq.Location((-5, 0, 1)))
                .add(cq.Workplane("XY").box(6, 2, 4), name="turned",
                     loc=cq.Location((5, 0, 2), (0, 0, 1), 90)))
    h = heights([Shape.from_part(assembly, name="assembly", at=at)], (30, 20), pixel)
    x, y = centres(30, 20, pixel)
    dx, dy = x - at[0], y - at[1]  # the footprint, x -7..6 as built, is centred on at
    dx = dx - 0.5
    low = (np.abs(dx + 5) < 2 - pixel) & (np.abs(dy) < 2 - pixel)
    turned = (np.abs(dx - 5) < 1 - pixel) & (np.abs(dy) < 3 - pixel)  # 6 x 2 turned by 90°
    near = ((np.abs(dx + 5) < 2 + pixel) & (np.abs(dy) < 2 + pixel)) | \
        ((np.abs(dx - 5) < 1 + pixel) & (np.abs(dy) < 3 + pixel))
    assert low.sum() > 150 and turned.sum() > 100
    assert np.allclose(h[low], 2, rtol=0, atol=1e-9)
    assert np.allclose(h[turned], 4, rtol=0, atol=1e-9)
    assert np.all(h[~near] == 0)
    part = Shape.from_part(assembly, name="assembly").params.part
    assert part.volume == pytest.approx(4 * 4 * 2 + 6 * 2 * 4, rel=1e-9)


@pytest.mark.parametrize("value, message", [
    (lambda: cq.Workplane("XY"), r"^empty: the cadquery Workplane is empty \(no shape on its "
                                 r"stack\); pass it after an operation that makes a solid"),
    (lambda: cq.Workplane("XY").rect(4, 3), r"^flat: the cadquery Workplane is 2-D \(it holds "
                                            r"wires and no solid\); extrude\(\)"),
    (lambda: cq.Workplane("XY").box(4, 4, 1).faces(">Z"), r"^flat: .* 2-D \(it holds faces"),
    (lambda: cq.Workplane("XY").rect(4, 3).val(), r"^flat: the cadquery Wire is 2-D"),
    (lambda: cq.Sketch().rect(4, 3), r"^flat: a cadquery Sketch is 2-D; place it on a "
                                     r"Workplane and extrude\(\) it"),
    (lambda: cq.Assembly(), r"^empty: the cadquery Assembly is empty"),
    (lambda: cq.Vector(1, 2, 3), r"^odd: from_part takes a cadquery Workplane, Shape \(Solid, "
                                 r"Compound\) or Assembly, not a cadquery Vector$"),
])
def test_a_cadquery_object_without_a_solid_is_one_sentence(value, message):
    name = message[1:message.index(":")]
    with pytest.raises(PartError, match=message) as raised:
        Shape.from_part(value(), name=name)
    assert "\n" not in str(raised.value) and str(raised.value).count(". ") == 0


def test_a_build123d_part_does_not_import_cadquery():
    code = ("import sys\nfrom build123d import Box\nfrom graylitho_cad import Shape\n"
            "Shape.from_part(Box(1, 1, 1))\nprint('cadquery' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_the_cadquery_script_renders_both_parts_at_their_heights(tmp_path, capsys):
    root = Path(__file__).resolve().parents[2]
    script = runpy.run_path(str(root / "shapes" / "cadquery_script.py"), run_name="example")
    assert script["main"]([str(tmp_path)]) == 0
    # The plate's top is 4 µm, its hole 0, the box's top 6 µm (the script's comments).
    assert capsys.readouterr().out.splitlines() == ["plate: 4 µm", "hole: 0 µm", "box: 6 µm"]
    assert {p.name for p in tmp_path.iterdir()} == {"cadquery.tif", "cadquery.json",
                                                    "cadquery-preview.png"}


def test_the_documented_example_renders_both_parts_at_their_heights():
    root = Path(__file__).resolve().parents[2]
    page = root / "docs" / "how-to" / "imports.md"
    text = page.read_text(encoding="utf-8")
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
               if "import cadquery" in b]
    names: dict = {}
    exec(compile(code, str(page), "exec"), names)
    h, pixel = names["heights"], 0.5
    x, y = centres(160, 100, pixel)
    r = np.hypot(x - 65, y - 50)  # the hole: 15 µm right of the plate's centre, radius 5
    plate = (np.abs(x - 50) < 30 - pixel) & (np.abs(y - 50) < 20 - pixel) & (r > 5 + pixel)
    box = (np.abs(x - 120) < 10 - pixel) & (np.abs(y - 50) < 10 - pixel)
    near = ((np.abs(x - 50) < 30 + pixel) & (np.abs(y - 50) < 20 + pixel)) | \
        ((np.abs(x - 120) < 10 + pixel) & (np.abs(y - 50) < 10 + pixel))
    assert plate.sum() > 8000 and (r < 5 - pixel).sum() > 250 and box.sum() > 1400
    assert np.allclose(h[plate], 4, rtol=0, atol=1e-9) and np.all(h[r < 5 - pixel] == 0)
    assert np.allclose(h[box], 6, rtol=0, atol=1e-9) and np.all(h[~near] == 0)
