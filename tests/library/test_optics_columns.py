"""Exact heights of the optics shapes at pixel centres against their closed forms, written here.

Each rendered height (the exact path, no triangles) must equal the textbook formula to 1e-12 µm
at every pixel centre, turned and not, except on a vertical wall (where the two sides differ and
rounding picks one): points within 1e-9 µm of a wall or of the footprint's edge are left out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graylitho_cad import Recipe, Shape
from graylitho_cad.geometry.scene import ColumnPlacement
from graylitho_cad.library import REGISTRY, columns
from graylitho_cad.pipeline import prepare

W, H, PIXEL, D = 60.0, 40.0, 0.25, 12.0
AT = (30.07, 19.93)
EDGE = 1e-9  # µm: a point this close to a wall or an edge is not compared


def centres():
    x = (np.arange(round(W / PIXEL)) + 0.5) * PIXEL
    y = H - (np.arange(round(H / PIXEL)) + 0.5) * PIXEL
    return np.broadcast_arrays(x[None, :], y[:, None])


def local(rotate):
    """Pixel centres in the frame of a shape at AT turned ``rotate`` degrees."""
    x, y = centres()
    c, s = math.cos(math.radians(rotate)), math.sin(math.radians(rotate))
    dx, dy = x - AT[0], y - AT[1]
    return c * dx + s * dy, -s * dx + c * dy


def rendered(shape):
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, shapes=[shape])
    prepared = prepare(recipe)
    assert all(isinstance(p, ColumnPlacement) for p in prepared.scene.placements)
    return prepared.plan.heights()


def even_sag(r, c, k=0.0, a=()):
    """c r² / (1 + √(1 − (1 + k) c² r²)) + Σ a_i r^(2i), i from 2."""
    out = c * r * r / (1 + np.sqrt(1 - (1 + k) * c * c * r * r))
    return out + sum(ai * r ** (2 * i) for i, ai in enumerate(a, start=2))


def near_integer(f):
    return np.abs(f - np.round(f)) < EDGE


# --- the closed forms: (top in the footprint, NaN outside; points not compared) -------------

def asphere(u, v, *, diameter, c, k=0.0, a=()):
    r, half = np.hypot(u, v), diameter / 2
    inside = r <= half
    h = even_sag(half, c, k, a) - even_sag(np.minimum(r, half), c, k, a)
    return np.where(inside, h, np.nan), np.abs(r - half) < EDGE


def cylindrical(u, v, *, width, length, c, k=0.0):
    inside = (np.abs(u) <= width / 2) & (np.abs(v) <= length / 2)
    h = even_sag(width / 2, c, k) - even_sag(np.minimum(np.abs(u), width / 2), c, k)
    edge = (np.abs(np.abs(u) - width / 2) < EDGE) | (np.abs(np.abs(v) - length / 2) < EDGE)
    return np.where(inside, h, np.nan), edge


def fresnel_sphere(u, v, *, diameter, sag, zone):
    """zone − mod(s(r), zone), s the sag of the spherical cap from its vertex."""
    R, r = (diameter ** 2 / 4 + sag ** 2) / (2 * sag), np.hypot(u, v)
    s = R - np.sqrt(R * R - np.minimum(r, diameter / 2) ** 2)
    h = zone - np.mod(s, zone)
    return np.where(r <= diameter / 2, h, np.nan), near_integer(s / zone) | \
        (np.abs(r - diameter / 2) < EDGE)


def axicon(u, v, *, radius, alpha):
    r = np.hypot(u, v)
    return np.where(r <= radius, (radius - r) * math.tan(math.radians(alpha)), np.nan), \
        np.abs(r - radius) < EDGE


def grating(u, v, *, size, period, depth, steps=None, direction="+x"):
    """depth · frac(t / period) (or floor(N frac) / N), t from the edge opposite direction."""
    sx, sy = size
    t = {"+x": u + sx / 2, "-x": sx / 2 - u, "+y": v + sy / 2, "-y": sy / 2 - v}[direction]
    f = t / period - np.floor(t / period)
    level = f if steps is None else np.floor(steps * f) / steps
    inside = (np.abs(u) <= sx / 2) & (np.abs(v) <= sy / 2)
    edge = near_integer(t / period * (steps or 1)) | \
        (np.abs(np.abs(u) - sx / 2) < EDGE) | (np.abs(np.abs(v) - sy / 2) < EDGE)
    return np.where(inside, depth * level, np.nan), edge


def spiral(u, v, *, radius, charge, height):
    """height · frac(charge · θ / 2π), θ in [0, 2π) counter-clockwise from +x."""
    theta = np.mod(np.arctan2(v, u), 2 * np.pi)
    f = charge * theta / (2 * np.pi)
    r = np.hypot(u, v)
    edge = near_integer(f) | (r < EDGE) | (np.abs(r - radius) < EDGE)
    return np.where(r <= radius, height * (f - np.floor(f)), np.nan), edge


def diffuser(u, v, *, size, rms, ell, seed, modes, offset):
    from graylitho_cad.library.optics import diffuser_modes  # the pinned stream of the seed

    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=ell, count=modes)
    inside = (np.abs(u) <= size[0] / 2) & (np.abs(v) <= size[1] / 2)
    h = np.full(u.shape, np.nan)
    arg = u[inside][:, None] * kx + v[inside][:, None] * ky + phase
    h[inside] = offset + rms * math.sqrt(2 / modes) * np.cos(arg).sum(axis=1)
    edge = (np.abs(np.abs(u) - size[0] / 2) < EDGE) | (np.abs(np.abs(v) - size[1] / 2) < EDGE)
    return h, edge


def free_form(u, v, *, size, fn):
    inside = (np.abs(u) <= size[0] / 2) & (np.abs(v) <= size[1] / 2)
    edge = (np.abs(np.abs(u) - size[0] / 2) < EDGE) | (np.abs(np.abs(v) - size[1] / 2) < EDGE)
    return np.where(inside, fn(u, v), np.nan), edge


WAVE = 0.633 / (1.5 - 1)  # one wave at 633 nm, n = 1.5, µm
CASES = {
    "asphere": ({"type": "asphere", "diameter": 30, "radius_of_curvature": 18, "conic": -2.5,
                 "coefficients": [-2e-5, 1e-8]},
                lambda u, v: asphere(u, v, diameter=30, c=1 / 18, k=-2.5, a=(-2e-5, 1e-8))),
    "asphere-curvature-oblate": ({"type": "asphere", "diameter": 24, "curvature": 1 / 16,
                                  "conic": 0.5},
                                 lambda u, v: asphere(u, v, diameter=24, c=1 / 16, k=0.5)),
    "cylindrical_lens": ({"type": "cylindrical_lens", "size": [24, 34],
                          "radius_of_curvature": 15, "conic": -1},
                         lambda u, v: cylindrical(u, v, width=24, length=34, c=1 / 15, k=-1)),
    "cylindrical_lens-sag": ({"type": "cylindrical_lens", "size": [20, 30], "sag": 4},
                             lambda u, v: cylindrical(u, v, width=20, length=30,
                                                      c=2 * 4 / (100 + 16))),
    "fresnel": ({"type": "fresnel", "lens": {"type": "lens", "diameter": 34, "sag": 8},
                 "zone_height": 1.3},
                lambda u, v: fresnel_sphere(u, v, diameter=34, sag=8, zone=1.3)),
    "axicon": ({"type": "axicon", "radius": 15, "angle": 20},
               lambda u, v: axicon(u, v, radius=15, alpha=20)),
    "axicon-deflection": ({"type": "axicon", "radius": 14, "deflection": 12,
                           "refractive_index": 1.45},
                          lambda u, v: axicon(u, v, radius=14, alpha=math.degrees(math.atan(
                              math.sin(math.radians(12)) / 0.45)))),
    "spiral_phase_plate": ({"type": "spiral_phase_plate", "radius": 16, "charge": 3,
                            "height": 2},
                           lambda u, v: spiral(u, v, radius=16, charge=3, height=2)),
    "spiral_phase_plate-negative": ({"type": "spiral_phase_plate", "radius": 15, "charge": -2,
                                     "wavelength": 0.633, "refractive_index": 1.5},
                                    lambda u, v: spiral(u, v, radius=15, charge=-2,
                                                        height=WAVE)),
    "diffuser": ({"type": "diffuser", "size": [36, 28], "rms": 0.4, "correlation_length": 3,
                  "seed": 7, "modes": 96, "offset": 2},
                 lambda u, v: diffuser(u, v, size=(36, 28), rms=0.4, ell=3, seed=7, modes=96,
                                       offset=2)),
    "surface-height": ({"type": "surface", "size": [34, 26],
                        "height": "2 + sin(x / 3) * cos(y / 4) + where(r < 5, 1, 0)"},
                       lambda u, v: free_form(u, v, size=(34, 26), fn=lambda x, y: 2 + np.sin(
                           x / 3) * np.cos(y / 4) + (np.hypot(x, y) < 5))),
    "surface-phase": ({"type": "surface", "size": [30, 24], "phase": "1.5 + cos(r / 2)",
                       "wavelength": 0.633, "refractive_index": 1.5},
                      lambda u, v: free_form(u, v, size=(30, 24), fn=lambda x, y: WAVE * (
                          1.5 + np.cos(np.hypot(x, y) / 2)))),
    "surface-callable": ({"type": "surface", "size": [30, 24],
                          "height": lambda x, y: 1 + x * x / 400 + y / 50},
                         lambda u, v: free_form(u, v, size=(30, 24),
                                                fn=lambda x, y: 1 + x * x / 400 + y / 50)),
}
for _direction in ("+x", "-x", "+y", "-y"):
    for _steps in (None, 5):
        CASES[f"blazed_grating{_direction}-{_steps or 'ramp'}"] = (
            {"type": "blazed_grating", "size": [38, 30], "period": 6.3, "depth": 2.2,
             "steps": _steps, "direction": _direction},
            lambda u, v, d=_direction, n=_steps: grating(u, v, size=(38, 30), period=6.3,
                                                         depth=2.2, steps=n, direction=d))
CASES["blazed_grating-wave-order-2"] = (
    {"type": "blazed_grating", "size": [36, 30], "period": 8, "wavelength": 0.633,
     "refractive_index": 1.5, "order": 2, "steps": 4, "direction": "-y"},
    lambda u, v: grating(u, v, size=(36, 30), period=8, depth=2 * WAVE, steps=4,
                         direction="-y"))


@pytest.mark.parametrize("rotate", [0.0, 27.0])
@pytest.mark.parametrize("name", sorted(CASES))
def test_exact_heights_are_the_closed_form(name, rotate):
    spec, closed = CASES[name]
    z = 0.75
    shape = Shape.of(spec["type"], at=AT, rotate=rotate, z=z,
                     **{k: val for k, val in spec.items() if k != "type"})
    expected, edge = closed(*local(rotate))
    expected = np.where(np.isnan(expected), 0.0, expected + z)  # NaN: outside the footprint
    got = rendered(shape)
    keep = ~edge
    assert keep.mean() > 0.9 and (expected[keep] > z).mean() > 0.15
    np.testing.assert_allclose(got[keep], expected[keep], rtol=0, atol=1e-12)


def test_every_optics_form_has_a_case():
    optics = {name for name, spec in REGISTRY.items() if spec.form is not None and
              spec.build.__module__.endswith((".lenses", ".diffractive", ".freeform"))}
    assert {spec["type"] for spec, _ in CASES.values()} == optics


FOOTPRINTS = {  # name -> (params, kind of footprint, half-extents)
    "asphere": (dict(diameter=20, radius_of_curvature=12), "disk", (10, 10)),
    "cylindrical_lens": (dict(size=[12, 30], sag=3), "rect", (6, 15)),
    "fresnel": (dict(lens={"type": "lens", "diameter": 22, "sag": 5}, zone_height=1),
                "disk", (11, 11)),
    "axicon": (dict(radius=9, angle=30), "disk", (9, 9)),
    "blazed_grating": (dict(size=[30, 10], period=4, depth=1, direction="+y"), "rect", (15, 5)),
    "spiral_phase_plate": (dict(radius=11, charge=1, height=1), "disk", (11, 11)),
    "diffuser": (dict(size=[26, 8], rms=0.2, correlation_length=2, modes=16), "rect", (13, 4)),
    "surface": (dict(size=[8, 28], height="1 + x / 100"), "rect", (4, 14)),
}


@pytest.mark.parametrize("name", sorted(FOOTPRINTS))
def test_boxes_hold_the_footprints_and_heights_are_the_tops(name):
    params, kind, (ax, ay) = FOOTPRINTS[name]
    flat = Shape.of(name, at=(3, -2), **params)
    assert columns.supported(flat)
    assert np.allclose(columns.box(flat), (3 - ax, -2 - ay, 3 + ax, -2 + ay))
    turned = Shape.of(name, at=(3, -2), rotate=35, z=0.5, **params)
    c, s = math.cos(math.radians(35)), math.sin(math.radians(35))
    if kind == "disk":  # a turned disk is the same disk
        hx, hy = ax, ay
    else:  # the box of the turned rectangle
        hx, hy = abs(c) * ax + abs(s) * ay, abs(s) * ax + abs(c) * ay
    x0, y0, x1, y1 = columns.box(turned)
    if kind == "disk":  # and its box as tight
        assert np.allclose((x0, y0, x1, y1), (3 - ax, -2 - ay, 3 + ax, -2 + ay))
    assert x0 <= 3 - hx + 1e-9 and x1 >= 3 + hx - 1e-9
    assert y0 <= -2 - hy + 1e-9 and y1 >= -2 + hy - 1e-9
    # Every point the turned shape covers lies in its box.
    x, y = np.meshgrid(np.linspace(-40, 40, 801), np.linspace(-40, 40, 801))
    top = columns.top_heights(turned, x.ravel(), y.ravel())
    covered = top > 0
    assert covered.sum() > 1000
    assert x.ravel()[covered].min() >= x0 and x.ravel()[covered].max() <= x1
    assert y.ravel()[covered].min() >= y0 and y.ravel()[covered].max() <= y1
    # A diffuser's and a surface's declared top is their maximum on a sampling grid (ℓ / 16,
    # 401 x 401): it may fall short of the true maximum by a little.
    slack = 1e-3 if name in ("diffuser", "surface") else 1e-12
    assert top.max() <= columns.height(turned) * (1 + slack)


@pytest.mark.parametrize("spec, top", [
    (dict(type="asphere", diameter=20, radius_of_curvature=12, conic=-1), 100 / 24),
    (dict(type="axicon", radius=9, angle=30), 9 * math.tan(math.radians(30))),
    (dict(type="fresnel", lens={"type": "lens", "diameter": 22, "sag": 5}, zone_height=1.25),
     1.25),
    (dict(type="blazed_grating", size=[30, 10], period=4, depth=1.5, steps=6), 1.5 * 5 / 6),
    (dict(type="blazed_grating", size=[30, 10], period=4, depth=1.5), 1.5),
    (dict(type="spiral_phase_plate", radius=11, charge=-4, height=1.7), 1.7),
])
def test_heights_of_the_analytic_shapes(spec, top):
    node = Shape.of(spec.pop("type"), z=0.3, **spec)
    assert columns.height(node) == pytest.approx(0.3 + top, abs=1e-9)


@pytest.mark.parametrize("lens, radius", [
    ({"type": "axicon", "radius": 4, "angle": 30, "at": [0.5, -1]}, 4.0),
    ({"diameter": 7, "sag": 2}, 3.5),
])
def test_a_turned_array_box_bounds_its_members_not_its_lattice(lens, radius):
    """Hex lattice 9 x 8 µm, 4 x 3, turned 25°: the box of the members' disks, each where the
    lattice puts it (centres' bounding box centred on ``at``, odd rows shifted +px/2)."""
    node = Shape.of("lens_array", at=(10, 5), rotate=25, packing="hex", lens=lens, pitch=[9, 8],
                    count=[4, 3])
    offset = lens.get("at", [0, 0])
    local = np.array([(i * 9 + 4.5 * (j % 2) - 15.75 + offset[0], j * 8 - 8 + offset[1])
                      for j in range(3) for i in range(4)])
    c, s = math.cos(math.radians(25)), math.sin(math.radians(25))
    x = 10 + c * local[:, 0] - s * local[:, 1]
    y = 5 + s * local[:, 0] + c * local[:, 1]
    expected = (x.min() - radius, y.min() - radius, x.max() + radius, y.max() + radius)
    assert np.allclose(columns.box(node), expected, atol=1e-12)


def test_a_turned_array_of_boxes_bounds_its_members_boxes():
    """Square lattice 7 x 6 µm, 5 x 4, turned 20°, of 4 x 2 µm cubes turned 30° at [1, 0]: the
    box of every member's box (that of its turned corners in the array's frame), turned."""
    node = Shape.of("array", at=(-3, 8), rotate=20, pitch=[7, 6], count=[5, 4],
                    of={"type": "cube", "size": [4, 2, 1], "rotate": 30, "at": [1, 0]})
    c1, s1 = math.cos(math.radians(30)), math.sin(math.radians(30))
    c2, s2 = math.cos(math.radians(20)), math.sin(math.radians(20))
    turned = [(1 + c1 * a - s1 * b, c1 * b + s1 * a) for a in (-2, 2) for b in (-1, 1)]
    ux, uy = [p[0] for p in turned], [p[1] for p in turned]
    corners = [(a, b) for a in (min(ux), max(ux)) for b in (min(uy), max(uy))]
    points = [(i * 7 - 14 + cx, j * 6 - 9 + cy) for i in range(5) for j in range(4)
              for cx, cy in corners]
    x = [-3 + c2 * px - s2 * py for px, py in points]
    y = [8 + s2 * px + c2 * py for px, py in points]
    assert np.allclose(columns.box(node), (min(x), min(y), max(x), max(y)), atol=1e-12)


def test_on_a_wall_the_top_is_the_higher_side():
    """A column through a vertical wall holds the wall face up to its top edge."""
    def top(spec, x, y):
        return columns.top_heights(Shape.of(spec.pop("type"), **spec), np.array(x, float),
                                   np.array(y, float))

    # Teeth from u = −6: walls at u = −3, 0, 3; a tooth's foot at the first edge is 0.
    ramp = dict(type="blazed_grating", size=[12, 4], period=3, depth=1.5)
    np.testing.assert_array_equal(top(dict(ramp), [-3, 0, 3, -6, -1.5], [0] * 5),
                                  [1.5, 1.5, 1.5, 0, 0.75])
    stairs = dict(ramp, steps=3)  # levels 0, 0.5, 1 a tooth; the step walls at u = −5, −4
    np.testing.assert_array_equal(top(stairs, [-5, -4, -3, 0], [0] * 4), [0.5, 1, 1, 1])
    # Ramps rise counter-clockwise from +x; on the walls (θ = 0, π) and the axis: the height.
    plate = dict(type="spiral_phase_plate", radius=5, charge=2, height=0.8)
    np.testing.assert_array_equal(top(plate, [2, -2, 0, 0], [0, 0, 0, 2]), [0.8, 0.8, 0.8, 0.4])
    # A cap of R = 5 (diameter 8, sag 2) folded every 1 µm: s(3) = 5 − 4 = 1, a zone's wall.
    folded = dict(type="fresnel", lens={"type": "lens", "diameter": 8, "sag": 2},
                  zone_height=1)
    np.testing.assert_array_equal(top(folded, [3, 0], [0, 3]), [1.0, 1.0])


def test_the_diffuser_on_a_grid_is_its_sum_of_cosines():
    """Row and column factors over more columns than one block: the cosines summed point by
    point (written here) to rounding, and each value the same in any sub-grid."""
    from graylitho_cad.library.freeform import diffuser_grid_height
    from graylitho_cad.library.optics import diffuser_modes

    kw = dict(rms=0.3, correlation_length=2.0, seed=9, offset=1.0, modes=40)
    xs, ys = np.linspace(-60, 60, 1100), np.linspace(-5, 5, 7)
    kx, ky, phase = diffuser_modes(seed=9, correlation_length=2.0, count=40)
    arg = xs[None, :, None] * kx + ys[:, None, None] * ky + phase
    expected = 1.0 + 0.3 * math.sqrt(2 / 40) * np.cos(arg).sum(axis=-1)
    grid = diffuser_grid_height(xs, ys, **kw)
    np.testing.assert_allclose(grid, expected, rtol=0, atol=1e-12)
    assert np.array_equal(diffuser_grid_height(xs[700:], ys[2:5], **kw), grid[2:5, 700:])
    c, s = math.cos(0.4), math.sin(0.4)
    turned = diffuser_grid_height(xs, ys, turn=(c, s), **kw)
    u, v = c * xs[None, :] + s * ys[:, None], -s * xs[None, :] + c * ys[:, None]
    arg = u[..., None] * kx + v[..., None] * ky + phase
    np.testing.assert_allclose(turned, 1.0 + 0.3 * math.sqrt(2 / 40) * np.cos(arg).sum(-1),
                               rtol=0, atol=1e-12)
