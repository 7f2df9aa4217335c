"""Every solid the library makes tessellates to a closed manifold of the right volume."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad.geometry.scene import Scene
from graylitho_cad.library import REGISTRY, Shape
from graylitho_cad.library.mesh import to_manifold

LENS_R = (10**2 + 4**2) / (2 * 4)  # diameter 20, sag 4



def _import_files() -> Path:
    """A 10 x 6 x 4 box as STL and STEP, and a 4 x 3 px height map of ones."""
    import tifffile
    import trimesh
    from build123d import Align, Box, Unit, export_step

    folder = Path(tempfile.mkdtemp(prefix="graylitho-test-imports-"))
    trimesh.creation.box(extents=(10, 6, 4)).export(folder / "box.stl")
    export_step(Box(10, 6, 4, align=(Align.MIN, Align.MIN, Align.MIN)), folder / "box.step",
                unit=Unit.MC)
    tifffile.imwrite(folder / "ones.tif", np.ones((3, 4), np.float32))
    return folder


FILES = _import_files()

#: (parameters, analytic volume µm³) for each solid shape.
SOLIDS = {
    "mesh": ({"file": str(FILES / "box.stl")}, 240.0),
    "step": ({"file": str(FILES / "box.step")}, 240.0),
    "heightmap": ({"file": str(FILES / "ones.tif"), "pixel": 2, "height": 5}, 8 * 6 * 5),
    "cube": ({"size": [10, 6, 4]}, 240.0),
    "cylinder": ({"radius": 5, "height": 3}, math.pi * 25 * 3),
    "cone": ({"radius": 5, "height": 6, "top_radius": 2},
             math.pi * 6 / 3 * (25 + 10 + 4)),
    "pyramid": ({"base": 10, "height": 6, "top": 4}, 6 / 3 * (100 + 40 + 16)),
    "hemisphere": ({"radius": 5}, 2 / 3 * math.pi * 125),
    "lens": ({"diameter": 20, "sag": 4}, math.pi * 16 * (3 * LENS_R - 4) / 3),
    "ramp": ({"size": [20, 10], "height": 5}, 20 * 10 * 5 / 2),
    "stairs": ({"size": [20, 10], "steps": 4, "height": 8}, 5 * 10 * (2 + 4 + 6 + 8)),
    "sinusoid": ({"size": [40, 20], "period": [20, 10], "amplitude": 2, "offset": 3},
                 40 * 20 * 3),
    # A paraboloid r² / 10 over r <= 10: ∫ 2πr (100 − r²) / 10 dr = π 10⁴ / 20.
    "asphere": ({"diameter": 20, "radius_of_curvature": 5, "conic": -1}, math.pi * 1e4 / 20),
    "cylindrical_lens": ({"size": [20, 30], "sag": 4},
                         30 * (LENS_R ** 2 * math.acos((LENS_R - 4) / LENS_R)
                               - (LENS_R - 4) * math.sqrt(2 * LENS_R * 4 - 16))),
    "blazed_grating": ({"size": [40, 30], "period": 8, "depth": 1.2, "direction": "-x"}, 720.0),
    "axicon": ({"radius": 5, "angle": 30}, math.pi * 25 * 5 * math.tan(math.radians(30)) / 3),
    # Zones of 4 µm of the paraboloid s = r² / 10 (u = s, r dr = 5 du):
    # 10π ∫₀^10 (4 − mod(u, 4)) du = 10π (8 + 8 + 6) = 220π.
    "fresnel": ({"lens": {"type": "asphere", "diameter": 20, "radius_of_curvature": 5,
                          "conic": -1}, "zone_height": 4}, 220 * math.pi),
    "spiral_phase_plate": ({"radius": 5, "charge": 2, "height": 1.5}, math.pi * 25 * 1.5 / 2),
    # 1 + x² / 100 over 20 x 10: 200 + ∫x² dx · 10 / 100 = 200 + (2 · 10³ / 3) / 10.
    "surface": ({"size": [20, 10], "height": "1 + x ** 2 / 100"}, 200 + 2000 / 30),
    "diffuser": ({"size": [20, 16], "rms": 0.3, "correlation_length": 3, "seed": 2},
                 None),  # computed from its cosines below
}


def _diffuser_volume(size, rms, correlation_length, seed, offset=None):
    """offset · area + rms √(2/M) Σ cos φ · 2 sin(kx sx/2)/kx · 2 sin(ky sy/2)/ky."""
    from graylitho_cad.library.optics import diffuser_modes

    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length)
    sx, sy = size
    terms = np.cos(phase) * (2 * np.sin(kx * sx / 2) / kx) * (2 * np.sin(ky * sy / 2) / ky)
    return (4 * rms if offset is None else offset) * sx * sy + \
        rms * math.sqrt(2 / len(kx)) * terms.sum()


SOLIDS["diffuser"] = (SOLIDS["diffuser"][0], _diffuser_volume((20, 16), 0.3, 3, 2))


def test_every_solid_shape_without_a_closed_form_has_a_case():
    # A shape with a closed form has its mesh checked against its own height in
    # test_shapes_accuracy.py; one whose mesh is all there is (imports) needs its volume here.
    solids = {name for name, spec in REGISTRY.items() if spec.kind == "solid"}
    meshed_only = {name for name in solids if REGISTRY[name].form is None}
    assert meshed_only <= set(SOLIDS) <= solids and "mesh" in meshed_only


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_tessellation_is_a_closed_manifold_of_the_analytic_volume(name):
    params, volume = SOLIDS[name]
    scene = Scene.build([Shape.of(name, **params)], cache=False, exact=False)
    (placement,) = scene.placements
    mesh = placement.mesh
    manifold = to_manifold(mesh, label=name)  # raises unless manifold3d accepts it
    assert manifold.volume() == pytest.approx(volume, rel=2e-3)
    assert mesh.volume() == pytest.approx(volume, rel=2e-3)
    # Inscribed tessellations lose a little volume, never gain it beyond rounding (a random
    # surface, concave and convex in turn, is off both ways; one that curves up lies under
    # its chords).
    if name not in ("diffuser", "surface"):
        assert mesh.volume() <= volume * (1 + 1e-9)
    low, high = mesh.bounds
    assert low[2] == pytest.approx(0, abs=1e-9)  # the base stands on z = 0
    # The footprint is centred, to within the chord tolerance of an inscribed rim polygon.
    assert (low[0] + high[0]) / 2 == pytest.approx(0, abs=scene.tolerance)
    assert (low[1] + high[1]) / 2 == pytest.approx(0, abs=scene.tolerance)


def test_an_open_custom_solid_is_refused_by_name():
    from build123d import Face, Rectangle

    from graylitho_cad.errors import ShapeError

    sheet = Face(Rectangle(10, 10).wire())  # a face, not a closed solid
    with pytest.raises(ShapeError, match=r"flat sheet: the tessellated solid is not a closed "
                                         r"manifold"):
        Scene.build([Shape.from_part(sheet, name="flat sheet", at=(20, 20))], cache=False)
