"""Exact column heights (library/columns.py) against the triangle path and against closed forms.

The two paths must agree within the tessellation tolerance on every shape with a column form,
every boolean kind and rotated arrays. Near a wall or a footprint edge the triangle path moves the
edge by up to the tolerance, so each sample of one path is compared with the range of the other
over its 3 x 3 neighbourhood (a test of Hausdorff distance on the grid, which a wrong height, a
misplaced or a missing shape fails). Where a ramp runs into a vertical wall (the optics shapes,
cuts), the centres within the tolerance of the wall are left out (see near_walls).
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy import ndimage

from graylitho_cad import Recipe, Shape
from graylitho_cad.geometry.scene import ColumnPlacement, Placement, Scene
from graylitho_cad.library import REGISTRY, columns
from graylitho_cad.library.registry import Length, shape
from graylitho_cad.pipeline import prepare, render, render_prepared
from graylitho_cad.raster.zbuffer import Window

W, H, PIXEL, D = 60.0, 40.0, 0.25, 12.0
TOL = 0.005  # the recipes' tessellation tolerance, µm

SOLIDS = {
    "cube": dict(size=[20, 12, 5]),
    "cylinder": dict(radius=9, height=6),
    "cone": dict(radius=12, height=8, top_radius=3),
    "pyramid": dict(base=22, height=7, top=6),
    "hemisphere": dict(radius=10),
    "lens": dict(diameter=24, sag=6),
    "ramp": dict(size=[30, 14], height=6),
    "stairs": dict(size=[30, 14], steps=4, height=8),
    "sinusoid": dict(size=[36, 26], period=[12, 17], amplitude=2, offset=3),
    "asphere": dict(diameter=24, radius_of_curvature=16, conic=-1.5, coefficients=[1e-5]),
    "cylindrical_lens": dict(size=[20, 30], radius_of_curvature=12, conic=-1),
    "fresnel": dict(lens={"type": "lens", "diameter": 30, "sag": 6}, zone_height=1.5),
    "axicon": dict(radius=12, angle=25),
    "blazed_grating": dict(size=[36, 26], period=7, depth=2.5),
    "spiral_phase_plate": dict(radius=14, charge=3, height=2),
    "diffuser": dict(size=[30, 24], rms=0.4, correlation_length=4, seed=3, modes=64),
    "surface": dict(size=[30, 24], height="2 + sin(x / 3) * cos(y / 4)"),
}


def _bump(x, y):
    """A surface given as a Python function of x and y (µm)."""
    return 1.5 + np.cos(np.hypot(x, y) / 3)


#: More cases of the closed forms whose parameters take other branches.
VARIANTS = {
    "asphere-oblate": ("asphere", dict(diameter=20, curvature=1 / 14, conic=0.5)),
    "cylindrical_lens-sag": ("cylindrical_lens", dict(size=[16, 28], sag=4)),
    "fresnel-asphere": ("fresnel", dict(lens={"type": "asphere", "diameter": 26,
                                              "radius_of_curvature": 9, "conic": -1},
                                        wavelength=0.633, refractive_index=1.5)),
    "fresnel-axicon": ("fresnel", dict(lens={"type": "axicon", "radius": 13, "angle": 20},
                                       zone_height=1.2)),
    "axicon-deflection": ("axicon", dict(radius=11, deflection=10, refractive_index=1.45)),
    "blazed_grating-steps": ("blazed_grating", dict(size=[36, 26], period=7, depth=2.5,
                                                    steps=4)),
    "blazed_grating-minus-x": ("blazed_grating", dict(size=[30, 26], period=6, depth=2,
                                                      direction="-x")),
    "blazed_grating-plus-y-steps": ("blazed_grating", dict(size=[30, 26], period=8, depth=3,
                                                           steps=3, direction="+y")),
    "blazed_grating-minus-y-order-2": ("blazed_grating", dict(
        size=[28, 30], period=9, wavelength=0.633, refractive_index=1.5, order=2,
        direction="-y")),
    "spiral_phase_plate-negative": ("spiral_phase_plate", dict(
        radius=13, charge=-2, wavelength=0.633, refractive_index=1.5)),
    "surface-phase": ("surface", dict(size=[26, 22], phase="2 + cos(r / 2) + x / 20",
                                      wavelength=0.633, refractive_index=1.5)),
    "surface-callable": ("surface", dict(size=[26, 22], height=_bump)),
}
#: Every case of a closed form: name -> (shape type, parameters).
CASES = {**{name: (name, params) for name, params in SOLIDS.items()}, **VARIANTS}

CUBE = {"type": "cube", "size": [30, 20, 8]}
BOOLEANS = {
    "union": Shape.of("union", at=(31, 19), rotate=20, z=0.5, shapes=[
        CUBE, {"type": "hemisphere", "radius": 9, "at": [8, 0], "z": 2}]),
    "difference": Shape.of("difference", at=(30, 20), rotate=-15, base=CUBE, minus=[
        {"type": "cylinder", "radius": 6, "height": 4, "z": 2, "at": [-6, 0]},
        {"type": "cone", "radius": 7, "height": 5, "z": 5, "at": [7, 2]}]),
    "intersection": Shape.of("intersection", at=(30, 20), shapes=[
        {"type": "cube", "size": [24, 24, 8], "rotate": 30},
        {"type": "hemisphere", "radius": 14, "at": [3, 0]}]),
    "array": Shape.of("array", at=(30, 20), rotate=25, pitch=[9.3, 8.1], count=[5, 4],
                      packing="hex", of={"type": "cone", "radius": 4, "height": 6, "rotate": 7,
                                         "at": [0.4, -0.2]}),
    "lens_array": Shape.of("lens_array", at=(30.1, 19.9), rotate=-35,
                           lens={"diameter": 8, "sag": 2.5}, pitch=8, count=[6, 5]),
    "plate_minus_array": Shape.of("difference", at=(30, 20), rotate=4, base=CUBE, minus=[
        {"type": "array", "pitch": 7, "count": [4, 3], "packing": "hex",
         "of": {"type": "cylinder", "radius": 2.5, "height": 6, "z": 3}}]),
}


def both_paths(shapes, antialias=1):
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, antialias=antialias,
                           shapes=shapes)
    exact, triangles = prepare(recipe), prepare(recipe, exact=False)
    assert any(isinstance(p, ColumnPlacement) for p in exact.scene.placements)
    assert not any(isinstance(p, ColumnPlacement) for p in triangles.scene.placements)
    return exact.plan.heights(), triangles.plan.heights()


def near_walls(node, reach=2 * TOL):
    """(near, slope) at the pixel centres, from the exact top of ``node`` a distance ``reach``
    away in 8 directions: ``near`` the centres within reach · cos 22.5° of a vertical wall (the
    top moves by more than a slope of 10 allows), ``slope`` the steepest slope seen there.

    Near a wall the triangle path may stand on its other side, and a ramp running into the wall
    (a Fresnel zone, a grating tooth, a spiral's step, a cut) leaves no neighbour of the same
    height to compare with; the slope, taken on the surface itself rather than across the
    pixels, gives the allowance in z of a tolerance that is a distance."""
    x, y = (a.ravel() for a in grid_xy())
    here = columns.top_heights(node, x, y)
    near = np.zeros(here.shape, bool)
    slope = np.zeros(here.shape)
    for angle in np.arange(8) * np.pi / 4:
        moved = columns.top_heights(node, x + reach * np.cos(angle), y + reach * np.sin(angle))
        rise = np.abs(moved - here) / reach
        near |= rise > 10
        slope = np.maximum(slope, np.where(rise > 10, 0.0, rise))
    return near.reshape(160, 240), slope.reshape(160, 240)


def assert_agree(a, b, tol=TOL, walls=None):
    """``tol`` is a distance to the surface: on a slope g it allows tol·sqrt(1 + g²) in z.
    ``walls``: (samples left out, slope there), from near_walls."""
    if walls is None:
        slope, skip = np.hypot(*np.gradient(a, PIXEL)), np.zeros(a.shape, bool)
    else:
        skip, slope = walls
        assert skip.mean() < 0.1, "the walls leave too little to compare"
        tol *= 1.05  # the profile meshers bound the distance at dense samples of the profile
    allowed = tol * np.sqrt(1 + np.minimum(ndimage.maximum_filter(slope, size=3), 10) ** 2)
    for one, other in ((a, b), (b, a)):
        low = ndimage.minimum_filter(other, size=3, mode="nearest") - allowed
        high = ndimage.maximum_filter(other, size=3, mode="nearest") + allowed
        bad = ((one < low) | (one > high)) & ~skip
        assert not bad.any(), f"{bad.sum()} samples differ by more than {tol} µm"


def closed_forms(*modules: str) -> list[str]:
    """The registered shapes that declare a closed form (of those modules of the library)."""
    return sorted(name for name, spec in REGISTRY.items() if spec.form is not None and
                  (not modules or spec.build.__module__.rsplit(".", 1)[1] in modules))


OPTICS_MODULES = ("lenses", "diffractive", "freeform")


def test_every_case_is_a_closed_form():
    # Every closed form is rendered from both paths against its own height in
    # test_shapes_accuracy.py; these cases add turned and lifted placements of the library's.
    assert set(SOLIDS) <= set(closed_forms()) and "lens" in SOLIDS


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("rotate", [0.0, 33.0])
def test_solid_paths_agree(name, rotate):
    kind, params = CASES[name]
    node = Shape.of(kind, at=(30.13, 19.91), rotate=rotate, z=1.5, **params)
    exact, triangles = both_paths([node])
    assert exact.max() > 1.5
    assert_agree(exact, triangles, walls=near_walls(node))


@pytest.mark.parametrize("name", sorted(BOOLEANS))
def test_boolean_and_array_paths_agree(name):
    exact, triangles = both_paths([BOOLEANS[name]])
    assert exact.max() > 0
    assert_agree(exact, triangles)


#: The optics shapes at a size that tiles on the canvas: name -> parameters.
SMALL = {
    "asphere": dict(diameter=12, radius_of_curvature=8, conic=-1),
    "cylindrical_lens": dict(size=[10, 14], sag=2.5),
    "fresnel": dict(lens={"type": "lens", "diameter": 12, "sag": 4}, zone_height=1.1),
    "axicon": dict(radius=6, angle=30),
    "blazed_grating": dict(size=[12, 10], period=3, depth=1.5, steps=4, direction="-y"),
    "spiral_phase_plate": dict(radius=6, charge=2, height=2.5),
    "diffuser": dict(size=[12, 10], rms=0.3, correlation_length=3, seed=1, modes=32),
    "surface": dict(size=[12, 10], height="1 + 0.5 * sin(x) * cos(y / 2)"),
}


def in_boolean(kind, name):
    """``name`` (at its SOLIDS parameters) inside a ``kind`` of the library's other shapes."""
    own = {"type": name, **SOLIDS[name]}
    if kind == "union":
        return Shape.of("union", at=(31, 19), rotate=20, z=0.5, shapes=[
            own, {"type": "cube", "size": [6, 30, 2.5], "at": [9, 1]}])
    if kind == "difference":
        return Shape.of("difference", at=(30, 20), rotate=-15, base=own, minus=[
            {"type": "cylinder", "radius": 6, "height": 20, "z": 1, "at": [-3, 2]},
            {"type": "cube", "size": [4, 40, 20], "z": 1.8, "at": [8, 0]}])
    if kind == "intersection":
        return Shape.of("intersection", at=(30, 20), shapes=[
            own, {"type": "cube", "size": [20, 18, 2.2], "rotate": 30, "at": [2, 1]}])
    return Shape.of("array", at=(30.2, 19.8), rotate=25, pitch=[13, 14], count=[3, 2],
                    packing="hex", of={"type": name, "rotate": 10, "at": [0.3, -0.2],
                                       **SMALL[name]})


def test_every_optics_shape_has_a_small_case():
    assert sorted(SMALL) == closed_forms(*OPTICS_MODULES)


@pytest.mark.parametrize("name", sorted(SMALL))
@pytest.mark.parametrize("kind", ["union", "difference", "intersection", "array"])
def test_optics_shapes_in_booleans_and_arrays_agree(name, kind):
    node = in_boolean(kind, name)
    exact, triangles = both_paths([node])
    assert exact.max() > 0.5
    assert_agree(exact, triangles, walls=near_walls(node))


@pytest.mark.parametrize("name", ["asphere", "cylindrical_lens", "fresnel", "axicon", "lens"])
def test_lens_arrays_of_every_lens_type_agree(name):
    lens = {"type": name, **(SMALL.get(name) or {"diameter": 12, "sag": 3})}
    node = Shape.of("lens_array", at=(29.9, 20.2), rotate=-35, lens=lens, pitch=[12.5, 13],
                    count=[3, 2], packing="hex")
    assert columns.supported(node)
    exact, triangles = both_paths([node])
    assert exact.max() > 1.0
    assert_agree(exact, triangles, walls=near_walls(node))


JITTERED = {
    "classic-hex": Shape.of("lens_array", at=(30.1, 19.8), rotate=-20, packing="hex",
                            lens={"diameter": 8, "sag": 2.5}, pitch=[8.5, 8], count=[6, 4],
                            jitter=2.5, seed=11),
    "asphere-overlapping": Shape.of("lens_array", at=(29.8, 20.3), rotate=30, lens={
        "type": "asphere", "diameter": 11, "radius_of_curvature": 7, "conic": -1,
        "at": [0.4, -0.3]}, pitch=[9, 9.5], count=[5, 3], jitter=1.7, seed=3),
    "in-a-difference": Shape.of("difference", at=(30, 20), rotate=8, base={
        "type": "lens_array", "lens": {"type": "axicon", "radius": 4.5, "angle": 35},
        "pitch": 9, "count": [5, 4], "jitter": 3, "seed": 5},
        minus=[{"type": "cube", "size": [12, 44, 9], "z": 1.5, "at": [6, 0]}]),
}


@pytest.mark.parametrize("name", sorted(JITTERED))
def test_jittered_lens_arrays_agree(name):
    node = JITTERED[name]
    assert columns.supported(node)
    exact, triangles = both_paths([node])
    assert exact.max() > 1.0
    assert_agree(exact, triangles, walls=near_walls(node))
    # The stamped members (the whole array) and the point-by-point evaluation (in a boolean)
    # are one and the same set of members.
    x, y = grid_xy()
    direct = columns.top_heights(node, x.ravel(), y.ravel()).reshape(x.shape)
    np.testing.assert_allclose(exact, direct, atol=1e-6, rtol=0)


def test_a_jittered_array_box_holds_its_members():
    node = JITTERED["classic-hex"]
    plain = Shape.of("lens_array", at=(30.1, 19.8), rotate=-20, packing="hex",
                     lens={"diameter": 8, "sag": 2.5}, pitch=[8.5, 8], count=[6, 4])
    x, y = (a.ravel() for a in np.meshgrid(np.linspace(0, 60, 1201), np.linspace(0, 40, 801)))
    x0, y0, x1, y1 = columns.box(node)
    covered = columns.top_heights(node, x, y) > 0
    assert x[covered].min() >= x0 and x[covered].max() <= x1
    assert y[covered].min() >= y0 and y[covered].max() <= y1
    # The jitter moves the lenses: not the lattice's heights.
    assert not np.allclose(columns.top_heights(plain, x, y)[covered],
                           columns.top_heights(node, x, y)[covered], atol=0.1)


def test_antialias_samples_agree_and_are_exact():
    node = Shape.of("cone", radius=12, height=8, at=(30.1, 20.05))
    exact, triangles = both_paths([node], antialias=3)
    assert exact.shape == (3 * 160, 3 * 240)
    assert_agree(exact, triangles)
    # The sub-samples lie at their own centres: a cone written here, not by the library.
    x = (np.arange(3 * 240) + 0.5) * PIXEL / 3
    y = H - (np.arange(3 * 160) + 0.5) * PIXEL / 3
    r = np.hypot(x[None, :] - 30.1, y[:, None] - 20.05)
    np.testing.assert_allclose(exact, np.where(r <= 12, 8 * (12 - r) / 12, 0.0), atol=1e-12)


def heights_of(node):
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, shapes=[node])
    return render(recipe).heights


def grid_xy():
    x = (np.arange(240) + 0.5) * PIXEL
    y = H - (np.arange(160) + 0.5) * PIXEL
    return np.broadcast_arrays(x[None, :], y[:, None])


def test_difference_is_exact_on_several_intervals():
    """A cube [0, 8] minus [2, 5] keeps [0, 2] and [5, 8]; minus [6, 9] too leaves [5, 6]."""
    node = Shape.of("difference", at=(30, 20), base={"type": "cube", "size": [40, 30, 8]},
                    minus=[{"type": "cylinder", "radius": 10, "height": 3, "z": 2},
                           {"type": "cube", "size": [10, 40, 3], "z": 6, "at": [8, 0]}])
    x, y = grid_xy()
    in_box = (np.abs(x - 30) <= 20) & (np.abs(y - 20) <= 15)
    in_bar = (np.abs(x - 38) <= 5) & in_box
    # The cylinder leaves the top at 8; where the bar cuts [6, 9] the top falls to 6, and to 6
    # also inside the cylinder (the upper interval [5, 8] becomes [5, 6]).
    expected = np.where(in_bar, 6.0, np.where(in_box, 8.0, 0.0))
    np.testing.assert_array_equal(heights_of(node), expected)
    lone = Shape.of("difference", at=(30, 20), base={"type": "cube", "size": [40, 30, 8]},
                    minus=[{"type": "cylinder", "radius": 10, "height": 9, "z": 4}])
    r = np.hypot(x - 30, y - 20)
    np.testing.assert_array_equal(heights_of(lone),
                                  np.where(r <= 10, 4.0, np.where(in_box, 8.0, 0.0)))


def test_intersection_and_union_are_exact():
    x, y = grid_xy()
    r2 = (x - 30) ** 2 + (y - 20) ** 2
    dome = np.sqrt(np.maximum(144 - r2, 0))
    meet = Shape.of("intersection", at=(30, 20), shapes=[
        {"type": "hemisphere", "radius": 12}, {"type": "cube", "size": [60, 60, 5]}])
    np.testing.assert_allclose(heights_of(meet), np.where(r2 <= 144, np.minimum(dome, 5), 0),
                               atol=1e-12)
    joined = Shape.of("union", at=(30, 20), shapes=[
        {"type": "hemisphere", "radius": 12}, {"type": "cube", "size": [4, 40, 11], "z": 0.5}])
    bar = (np.abs(x - 30) <= 2) & (np.abs(y - 20) <= 20)
    np.testing.assert_allclose(heights_of(joined), np.where(bar, np.maximum(dome, 11.5), np.where(
        r2 <= 144, dome, 0)), atol=1e-12)


def test_imports_and_unknown_shapes_take_the_triangle_path(tmp_path):
    @shape()
    def test_only_block(*, side: Length):
        """A block with no column form (stands for a shape added later)."""
        from build123d import Align, Box

        return Box(side, side, side, align=(Align.CENTER, Align.CENTER, Align.MIN))

    try:
        block = Shape.of("test_only_block", side=6, at=(52, 33))
        cone = Shape.of("cone", radius=5, height=4, at=(40, 20))
        assert not columns.supported(block)
        cut = Shape.of("difference", base={"type": "cube", "size": [20, 20, 8], "at": [20, 20]},
                       minus=[{**block.to_dict(), "at": [20, 20], "z": 5}])
        scene = Scene.build([block, cone, cut], cache=False)
        kinds = [type(p) for item in scene.items for p in item.placements]
        assert kinds == [Placement, ColumnPlacement, Placement]
        x, y = grid_xy()
        expected = np.where((np.abs(x - 40) ** 2 + (y - 20) ** 2) <= 25,
                            4 * (5 - np.hypot(x - 40, y - 20)) / 5, 0.0)
        inner = (np.abs(x - 20) <= 3) & (np.abs(y - 20) <= 3)
        plate = (np.abs(x - 20) <= 10) & (np.abs(y - 20) <= 10)
        alone = (np.abs(x - 52) <= 3) & (np.abs(y - 33) <= 3)
        expected = np.maximum(expected, np.where(inner, 5.0, np.where(plate, 8.0, 0.0)))
        expected = np.maximum(expected, np.where(alone, 6.0, 0.0))
        got = render(Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D,
                                   shapes=[block, cone, cut])).heights
        # Flat tops: equal away from the block's walls (the triangle path ties edges its own way).
        walls = ndimage.binary_dilation(np.abs(np.diff(expected, axis=0, prepend=0)) +
                                        np.abs(np.diff(expected, axis=1, prepend=0)) > 0.5)
        np.testing.assert_allclose(got[~walls], expected[~walls], atol=TOL)
    finally:
        del REGISTRY["test_only_block"]


def test_windows_workers_and_reruns_give_the_same_numbers():
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, antialias=2,
                           shapes=list(BOOLEANS.values()))
    whole = render(recipe)
    plan = prepare(recipe).plan
    out = np.zeros((2 * 160, 2 * 240))
    for r in range(0, 320, 37):
        for c in range(0, 480, 53):
            window = Window(r, c, min(37, 320 - r), min(53, 480 - c))
            out[r:r + window.rows, c:c + window.cols] = plan.heights(window)
    assert np.array_equal(out.reshape(160, 2, 240, 2).mean(axis=(1, 3)), whole.heights)
    assert np.array_equal(render_prepared(prepare(recipe), workers=2).gray, whole.gray)
    assert np.array_equal(render(recipe).gray, whole.gray)


@pytest.mark.parametrize("name", ["array", "lens_array"])
def test_arrays_are_stamped_per_phase_at_exact_heights(monkeypatch, name):
    import graylitho_cad.raster.zbuffer as zbuffer

    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, shapes=[BOOLEANS[name]])
    plan = prepare(recipe).plan
    assert plan.groups and all(isinstance(g, zbuffer.ExactGroup) for g in plan.groups)
    stamped = plan.heights()
    x, y = grid_xy()
    direct = columns.top_heights(BOOLEANS[name], x.ravel(), y.ravel()).reshape(x.shape)
    # Phases are quantized to 2^-24 of a sample: exact to far below the tolerance.
    np.testing.assert_allclose(stamped, direct, atol=1e-6, rtol=0)
    monkeypatch.setattr(zbuffer, "STAMP_MEMBERS", 1)  # the compiled stamp, same numbers
    assert zbuffer.stamped(1)
    assert np.array_equal(prepare(recipe).plan.heights(), stamped)
    monkeypatch.setattr(zbuffer, "PATCH_CACHE_BYTES", 0)  # member by member into windows
    plan = prepare(recipe).plan
    out = np.vstack([np.hstack([plan.heights(Window(r, c, 40, 60)) for c in range(0, 240, 60)])
                     for r in range(0, 160, 40)])
    assert np.array_equal(out, stamped)


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_unturned_solids_on_rows_and_columns_equal_point_by_point(name):
    node = Shape.of(name, at=(30.13, 19.91), z=0.5, **SOLIDS[name])
    (placement,) = Scene.build([Shape.of("union", at=(0.25, -0.5), z=1, shapes=[node])],
                               cache=False).placements
    x, y = grid_xy()
    grid = placement.grid_heights(x[0], y[:, 0])
    assert grid is not None and grid.max() > 1.5
    points = placement.heights_at(x.ravel(), y.ravel()).reshape(x.shape)
    if name == "diffuser":  # on a grid, cos(a + b) = cos a cos b − sin a sin b: to rounding
        assert np.array_equal(grid > 0, points > 0)
        np.testing.assert_allclose(grid, points, rtol=0, atol=1e-13)
    else:
        assert np.array_equal(grid, points)
    turned = Scene.build([Shape.of(name, rotate=5, at=(30, 20), **SOLIDS[name])]).placements[0]
    grid = turned.grid_heights(x[0], y[:, 0])
    if name == "diffuser":  # its turned wave vectors on rows and columns
        points = turned.heights_at(x.ravel(), y.ravel()).reshape(x.shape)
        assert np.array_equal(grid > 0, points > 0) and grid.max() > 1.5
        np.testing.assert_allclose(grid, points, rtol=0, atol=1e-13)
    else:
        assert grid is None


def test_a_diffuser_on_rows_and_columns_gives_the_same_numbers_in_any_window():
    """Its row and column factors are summed mode by mode: each value is the same whatever
    the rows and columns evaluated with it."""
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, antialias=2, shapes=[
        Shape.of("diffuser", at=(30.13, 19.91), **SOLIDS["diffuser"]),
        Shape.of("diffuser", at=(20.3, 10.1), rotate=40, z=4, **SMALL["diffuser"]),
        Shape.of("array", at=(30, 20), pitch=14, count=[3, 2], z=3, of={
            "type": "diffuser", **SMALL["diffuser"]})])
    plan = prepare(recipe).plan
    whole = plan.heights()
    out = np.zeros_like(whole)
    for r in range(0, 320, 37):
        for c in range(0, 480, 53):
            window = Window(r, c, min(37, 320 - r), min(53, 480 - c))
            out[r:r + window.rows, c:c + window.cols] = plan.heights(window)
    assert whole.max() > 3 and np.array_equal(out, whole)


OPTICS_RECIPE = """\
    canvas: {size: [120, 80], pixel: 0.5}
    max_depth: 10
    shapes:
      - {type: lens_array, at: [30, 20], lens: {type: asphere, diameter: 8,
         radius_of_curvature: 6, conic: -1}, pitch: 9, count: 3, rotate: 10}
      - {type: cylindrical_lens, at: [70, 20], size: [10, 20], sag: 2}
      - {type: fresnel, at: [95, 20], lens: {type: lens, diameter: 16, sag: 4}, zone_height: 1}
      - {type: axicon, at: [15, 60], radius: 8, angle: 20}
      - {type: blazed_grating, at: [40, 60], size: [20, 16], period: 4, depth: 1, steps: 4,
         direction: -y, rotate: 15}
      - {type: spiral_phase_plate, at: [65, 60], radius: 8, charge: 2, height: 1.5}
      - {type: diffuser, at: [90, 60], size: [14, 14], rms: 0.3, correlation_length: 2}
      - {type: difference, base: {type: surface, at: [110, 60], size: [14, 30],
                                  phase: "2 + cos(r)", wavelength: 633 nm,
                                  refractive_index: 1.5},
         minus: [{type: cylinder, at: [110, 60], radius: 3, height: 9, z: 1}]}
    """


@pytest.mark.parametrize("shapes", ["classic", "optics"])
def test_analytic_render_imports_neither_build123d_nor_numba(tmp_path, shapes):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(textwrap.dedent("""\
        canvas: {size: [60, 40], pixel: 0.5}
        max_depth: 10
        shapes:
          - {type: lens_array, at: [30, 20], lens: {diameter: 8, sag: 2}, pitch: 9, count: 5}
          - {type: difference, base: {type: cube, at: [10, 10], size: 8},
             minus: [{type: cylinder, at: [10, 10], radius: 2, height: 9, z: 2}]}
        """) if shapes == "classic" else textwrap.dedent(OPTICS_RECIPE))
    probe = ("import sys; from graylitho_cad.cli import main; "
             "status = main(sys.argv[1:]); "
             "print(sorted(m for m in ('build123d', 'numba', 'OCP', 'manifold3d') "
             "if m in sys.modules)); sys.exit(status)")
    done = subprocess.run([sys.executable, "-c", probe, "render", str(recipe), "-o",
                           str(tmp_path / "m.tif"), "-q"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    assert (tmp_path / "m.tif").stat().st_size > 0


def test_rotated_box_holds_the_footprint():
    node = Shape.of("cube", size=[10, 4, 1], at=(5, 5), rotate=30)
    x0, y0, x1, y1 = columns.box(node)
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    corners = [(5 + c * u - s * v, 5 + s * u + c * v) for u in (-5, 5) for v in (-2, 2)]
    assert math.isclose(x0, min(p[0] for p in corners))
    assert math.isclose(y1, max(p[1] for p in corners))


def test_an_off_grid_lens_array_is_bounded_by_the_path_that_renders_it():
    """A lens array at a pitch that is no multiple of the sample puts each lens on its own
    sub-pixel phase. Meshed, that is phases x triangles of a lens (refused); from the closed
    form it is samples, and it renders: each pixel the spherical cap of the nearest lens,
    computed here from the cap's formula."""
    from graylitho_cad.design.budget import check_raster_budget
    from graylitho_cad.errors import ShapeError

    diameter, sag, pitch, n, side = 9.0, 1.5, 10.31, 26, 280
    recipe = Recipe.create(size=(side, side), pixel=0.5, max_depth=2, tolerance=1e-4, shapes=[
        Shape.of("lens_array", at=(side / 2, side / 2), pitch=pitch, count=n,
                 lens={"diameter": diameter, "sag": sag})])
    with pytest.raises(ShapeError, match="rasterizing them means about .* triangles"):
        check_raster_budget(recipe.shapes, step=0.5, tolerance=1e-4, exact=False)
    check_raster_budget(recipe.shapes, step=0.5, tolerance=1e-4)  # exact: a few samples
    heights = render(recipe).heights
    x = (np.arange(2 * side) + 0.5) * 0.5
    y = side - (np.arange(2 * side) + 0.5) * 0.5  # row 0 at the top
    centres = side / 2 + (np.arange(n) - (n - 1) / 2) * pitch
    dx = x[None, :, None] - centres[None, None, :]
    dy = y[:, None, None] - centres[None, None, :]
    ix = np.argmin(np.abs(dx), axis=2)
    iy = np.argmin(np.abs(dy), axis=2)
    r2 = np.take_along_axis(dx, ix[..., None], 2)[..., 0] ** 2 + \
        np.take_along_axis(dy, iy[..., None], 2)[..., 0] ** 2
    radius = ((diameter / 2) ** 2 + sag ** 2) / (2 * sag)
    cap = np.where(r2 <= (diameter / 2) ** 2, np.sqrt(np.maximum(radius ** 2 - r2, 0))
                   - (radius - sag), 0.0)
    np.testing.assert_allclose(heights, np.maximum(cap, 0.0), rtol=0, atol=1e-7)
