"""Every registered shape against its closed-form top surface, at pixel centres.

The acceptance test of the core pipeline: for each shape type the rendered depth map is compared
with a closed-form height written here, independently of the library, on the pixels where the
surface is not steeper than 60 degrees and no vertical wall lies within 1.5 pixels. There, RMS
error <= 0.02 µm, 99.9th percentile of |error| <= 0.1 µm and the 8-bit mask within one gray level
of floor(255 d / D + 0.5) on >= 99.9 % of the pixels.

A new registered shape without a case here fails ``test_every_registered_shape_has_a_case``.
A shape with a closed form (``form``) is rendered both ways: from its exact column heights, and
from the triangles of its mesh (as it is inside a meshed boolean), each against the same height.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from graylitho_cad import Recipe
from graylitho_cad.design.canvas import Canvas
from graylitho_cad.library import REGISTRY
from graylitho_cad.pipeline import prepare, render_prepared

W, H, PIXEL, D = 80.0, 60.0, 0.25, 15.0
MAX_SLOPE = math.tan(math.radians(60))
WALL_PX = 1.5

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


# --- closed forms, in local coordinates ----------------------------------------------------------

def local(x, y, at, rotate=0.0):
    """(dx, dy) of points in the frame of a shape at ``at`` turned ``rotate`` degrees CCW."""
    c, s = math.cos(math.radians(rotate)), math.sin(math.radians(rotate))
    ex, ey = x - at[0], y - at[1]
    return c * ex + s * ey, -s * ex + c * ey


def inside_rect(dx, dy, sx, sy):
    return (np.abs(dx) <= sx / 2) & (np.abs(dy) <= sy / 2)


def cube_h(sx, sy, sz, at, rotate=0.0) -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        return np.where(inside_rect(dx, dy, sx, sy), sz, 0.0)
    return h


def cylinder_h(radius, height, at, z=0.0) -> HeightFn:
    def h(x, y):
        r = np.hypot(x - at[0], y - at[1])
        return np.where(r <= radius, z + height, 0.0)
    return h


def cone_h(radius, height, at, top_radius=0.0) -> HeightFn:
    def h(x, y):
        r = np.hypot(x - at[0], y - at[1])
        profile = height * (radius - r) / (radius - top_radius)
        return np.clip(profile, 0.0, height)
    return h


def pyramid_h(base, height, at, rotate=0.0, top=0.0) -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        m = np.maximum(np.abs(dx), np.abs(dy))
        return np.clip(height * (base / 2 - m) / (base / 2 - top / 2), 0.0, height)
    return h


def hemisphere_h(radius, at) -> HeightFn:
    def h(x, y):
        r2 = (x - at[0]) ** 2 + (y - at[1]) ** 2
        return np.sqrt(np.clip(radius ** 2 - r2, 0.0, None))
    return h


def lens_h(diameter, sag, at) -> HeightFn:
    a = diameter / 2
    curvature = (a * a + sag * sag) / (2 * sag)

    def h(x, y):
        r2 = (x - at[0]) ** 2 + (y - at[1]) ** 2
        cap = np.sqrt(np.clip(curvature ** 2 - r2, 0.0, None)) - (curvature - sag)
        return np.where(r2 <= a * a, np.clip(cap, 0.0, None), 0.0)
    return h


def elliptical_lens_h(sx, sy, sag, at, rotate=0.0) -> HeightFn:
    """The ellipsoid x²/R² + y²/(kR)² + (z + R − sag)²/R² = 1 above z = 0, k = sy/sx, R the
    radius of the sphere whose cap of diameter sx has that sag."""
    a = sx / 2
    radius = (a * a + sag * sag) / (2 * sag)
    k = sy / sx

    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        inside = 1 - (dx / radius) ** 2 - (dy / (k * radius)) ** 2
        return np.clip(radius * np.sqrt(np.clip(inside, 0.0, None)) - (radius - sag), 0.0, None)
    return h


def ramp_h(length, width, height, at, rotate=0.0) -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        return np.where(inside_rect(dx, dy, length, width), height * (dx + length / 2) / length,
                        0.0)
    return h


def stairs_h(length, width, tops, at, rotate=0.0) -> HeightFn:
    tops = np.asarray(tops, dtype=float)

    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        k = np.clip(np.floor((dx + length / 2) / (length / len(tops))), 0, len(tops) - 1)
        return np.where(inside_rect(dx, dy, length, width), tops[k.astype(int)], 0.0)
    return h


def sinusoid_h(sx, sy, period, amplitude, offset, at, rotate=0.0) -> HeightFn:
    px, py = period

    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        u, v = dx + sx / 2, dy + sy / 2
        fu = np.sin(2 * np.pi * u / px) if px else 1.0
        fv = np.sin(2 * np.pi * v / py) if py else 1.0
        return np.where(inside_rect(dx, dy, sx, sy), offset + amplitude * fu * fv, 0.0)
    return h


def conic_sag(r, c, k=0.0, coefficients=()):
    """Even asphere sag from the vertex: c r² / (1 + sqrt(1 − (1 + k) c² r²)) + Σ a_i r^(2i)."""
    out = c * r ** 2 / (1 + np.sqrt(np.clip(1 - (1 + k) * c * c * r ** 2, 0.0, None)))
    for i, a in enumerate(coefficients, start=2):
        out = out + a * r ** (2 * i)
    return out


def asphere_h(diameter, c, at, k=0.0, coefficients=()) -> HeightFn:
    a = diameter / 2
    rim = conic_sag(a, c, k, coefficients)

    def h(x, y):
        r = np.hypot(x - at[0], y - at[1])
        return np.where(r <= a, rim - conic_sag(np.minimum(r, a), c, k, coefficients), 0.0)
    return h


def cylindrical_h(width, length, c, at, rotate=0.0, k=0.0, coefficients=()) -> HeightFn:
    rim = conic_sag(width / 2, c, k, coefficients)

    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        u = np.minimum(np.abs(dx), width / 2)
        return np.where(inside_rect(dx, dy, width, length),
                        rim - conic_sag(u, c, k, coefficients), 0.0)
    return h


def blazed_h(sx, sy, period, depth, at, rotate=0.0, steps=None, direction="+x") -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        u = {"+x": dx + sx / 2, "-x": sx / 2 - dx, "+y": dy + sy / 2, "-y": sy / 2 - dy}[direction]
        f = np.mod(u / period, 1.0)
        if steps:
            f = np.floor(steps * f) / steps
        return np.where(inside_rect(dx, dy, sx, sy), depth * f, 0.0)
    return h


def sphere_sag(r, diameter, sag):
    radius = ((diameter / 2) ** 2 + sag ** 2) / (2 * sag)
    return radius - np.sqrt(np.clip(radius ** 2 - r ** 2, 0.0, None))


def fresnel_h(sag_of_r, aperture, zone, at, rotate=0.0) -> HeightFn:
    """zone − mod(s(r), zone) inside the aperture radius."""
    def h(x, y):
        r = np.hypot(x - at[0], y - at[1])
        return np.where(r <= aperture, zone - np.mod(sag_of_r(np.minimum(r, aperture)), zone),
                        0.0)
    return h


def spiral_h(radius, charge, height, at, rotate=0.0) -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        theta = np.mod(np.arctan2(dy, dx), 2 * np.pi)
        return np.where(np.hypot(dx, dy) <= radius,
                        height * np.mod(charge * theta / (2 * np.pi), 1.0), 0.0)
    return h


def diffuser_h(sx, sy, rms, modes, offset, at, rotate=0.0) -> HeightFn:
    """offset + rms sqrt(2/M) sum cos(k . (dx, dy) + phase) over the footprint."""
    kx, ky, phase = modes

    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        inside = inside_rect(dx, dy, sx, sy)
        arg = dx[inside][:, None] * kx + dy[inside][:, None] * ky + phase
        out = np.zeros(np.shape(dx))
        out[inside] = offset + rms * np.sqrt(2 / len(kx)) * np.cos(arg).sum(axis=-1)
        return out
    return h


def surface_h(sx, sy, fn, at, rotate=0.0) -> HeightFn:
    def h(x, y):
        dx, dy = local(x, y, at, rotate)
        return np.where(inside_rect(dx, dy, sx, sy), fn(dx, dy), 0.0)
    return h


def grid_centres(at, pitch, count, packing, rotate=0.0):
    """Absolute centres of an array: row j from -y, hex shifts odd rows by +px/2, bbox centred."""
    (px, py), (nx, ny) = pitch, count
    points = [(i * px + (px / 2 if packing == "hex" and j % 2 else 0.0), j * py)
              for j in range(ny) for i in range(nx)]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    c, s = math.cos(math.radians(rotate)), math.sin(math.radians(rotate))
    return [(at[0] + c * (x - cx) - s * (y - cy), at[1] + s * (x - cx) + c * (y - cy))
            for x, y in points]


def maximum(*fns: HeightFn) -> HeightFn:
    def h(x, y):
        return np.maximum.reduce([f(x, y) for f in fns])
    return h


# --- the cases -----------------------------------------------------------------------------------

@dataclass
class Case:
    id: str
    type: str
    shape: dict
    height: HeightFn
    polarity: str = "resist"
    min_cover: float = 0.75  # fraction of the footprint that must be compared


def _import_files() -> Path:
    """Files for the import cases: a finely tessellated hemisphere STL (radius 12), a STEP
    export of the library's cone (radius 14, height 12) and a float TIFF of a sampled sinusoid
    (0.25 µm samples of the 50 x 40 µm, periods 20 x 25 µm, amplitude 2.5, offset 4 surface)."""
    import tifffile
    import trimesh
    from build123d import Unit, export_step

    from graylitho_cad.library import lookup

    folder = Path(tempfile.mkdtemp(prefix="graylitho-test-imports-"))
    theta = np.linspace(0, np.pi / 2, 61)[1:]  # polar angle of each ring, from the pole
    phi = np.linspace(0, 2 * np.pi, 241)[:-1]
    t, f = np.meshgrid(theta, phi, indexing="ij")
    rings = 12 * np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], -1)
    vertices = np.concatenate([[[0, 0, 12.0]], rings.reshape(-1, 3), [[0, 0, 0.0]]])
    n, m = len(theta), len(phi)
    idx = 1 + np.arange(n * m).reshape(n, m)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.column_stack([np.zeros(m, int), idx[0], nxt[0]])]
    faces += [np.column_stack([idx[:-1].ravel(), idx[1:].ravel(), nxt[1:].ravel()]),
              np.column_stack([idx[:-1].ravel(), nxt[1:].ravel(), nxt[:-1].ravel()])]
    faces.append(np.column_stack([np.full(m, len(vertices) - 1), nxt[-1], idx[-1]]))
    trimesh.Trimesh(vertices, np.concatenate(faces), process=False).export(folder / "ball.stl")
    export_step(lookup("cone").build(radius=14, height=12), folder / "cone.step", unit=Unit.MC)
    q = 0.25
    u, v = (np.arange(200) + 0.5) * q, (np.arange(160)[::-1] + 0.5) * q  # row 0 at the top
    wave = 4 + 2.5 * np.sin(2 * np.pi * u[None, :] / 20) * np.sin(2 * np.pi * v[:, None] / 25)
    tifffile.imwrite(folder / "wave.tif", wave.astype(np.float32))
    np.float64(wave.astype(np.float32).max()).tofile(folder / "wave.max")  # the height to give
    return folder


def _cases() -> list[Case]:
    cases = []
    add = cases.append

    at = (37.3, 28.6)
    add(Case("cube-rotated", "cube",
             {"type": "cube", "at": at, "rotate": 25, "size": [30, 20, 8]},
             cube_h(30, 20, 8, at, 25)))
    at = (41.2, 27.7)
    add(Case("cylinder", "cylinder",
             {"type": "cylinder", "at": at, "radius": 12, "height": 9},
             cylinder_h(12, 9, at), polarity="mold"))
    at = (36.9, 31.4)
    add(Case("cone", "cone", {"type": "cone", "at": at, "radius": 14, "height": 12},
             cone_h(14, 12, at)))
    at = (42.6, 29.1)
    add(Case("cone-frustum", "cone",
             {"type": "cone", "at": at, "radius": 15, "height": 10, "top_radius": 5},
             cone_h(15, 10, at, top_radius=5), polarity="mold"))
    at = (38.4, 31.1)
    add(Case("pyramid-rotated", "pyramid",
             {"type": "pyramid", "at": at, "rotate": 30, "base": 30, "height": 10},
             pyramid_h(30, 10, at, rotate=30)))
    at = (41.9, 28.3)
    add(Case("pyramid-truncated", "pyramid",
             {"type": "pyramid", "at": at, "rotate": -12, "base": 32, "height": 9, "top": 10},
             pyramid_h(32, 9, at, rotate=-12, top=10), polarity="mold"))
    at = (36.6, 29.4)
    add(Case("hemisphere", "hemisphere", {"type": "hemisphere", "at": at, "radius": 12},
             hemisphere_h(12, at), min_cover=0.6))
    at = (40.3, 30.2)
    add(Case("lens", "lens", {"type": "lens", "at": at, "diameter": 30, "sag": 7},
             lens_h(30, 7, at)))
    at = (40.1, 29.9)
    add(Case("lens-hemispherical", "lens", {"type": "lens", "at": at, "diameter": 24, "sag": 12},
             lens_h(24, 12, at), polarity="mold", min_cover=0.6))
    at = (40.2, 29.8)
    add(Case("elliptical_lens-rotated", "elliptical_lens",
             {"type": "elliptical_lens", "at": at, "rotate": 20, "size": [30, 44], "sag": 6},
             elliptical_lens_h(30, 44, 6, at, rotate=20)))
    at = (39.1, 30.4)
    add(Case("ramp-rotated", "ramp",
             {"type": "ramp", "at": at, "rotate": -20, "size": [40, 24], "height": 10},
             ramp_h(40, 24, 10, at, rotate=-20)))
    at = (40.7, 29.3)
    add(Case("stairs-rotated", "stairs",
             {"type": "stairs", "at": at, "rotate": 15, "size": [40, 20], "steps": 4,
              "height": 12},
             stairs_h(40, 20, [3, 6, 9, 12], at, rotate=15)))
    at = (38.2, 30.6)
    add(Case("stairs-levels", "stairs",
             {"type": "stairs", "at": at, "size": [36, 24], "levels": [3, 9, 5]},
             stairs_h(36, 24, [3, 9, 5], at), polarity="mold"))
    at = (40.2, 29.9)
    add(Case("sinusoid-rotated", "sinusoid",
             {"type": "sinusoid", "at": at, "rotate": 10, "size": [50, 40], "period": [20, 25],
              "amplitude": 2.5, "offset": 4},
             sinusoid_h(50, 40, (20, 25), 2.5, 4, at, rotate=10)))
    at = (39.6, 30.3)
    add(Case("sinusoid-1d", "sinusoid",
             {"type": "sinusoid", "at": at, "size": [48, 30], "period": [16, None],
              "amplitude": 3},
             sinusoid_h(48, 30, (16, None), 3, 3, at), polarity="mold"))
    at = (40.8, 29.7)
    add(Case("sinusoid-1d-y-rotated", "sinusoid",
             {"type": "sinusoid", "at": at, "rotate": -25, "size": [36, 40],
              "period": [None, 15], "amplitude": 2, "offset": 5},
             sinusoid_h(36, 40, (None, 15), 2, 5, at, rotate=-25)))
    at = (40.1, 30.2)
    centres = grid_centres(at, (14, 14), (4, 3), "square")
    add(Case("lens_array-square", "lens_array",
             {"type": "lens_array", "at": at, "lens": {"diameter": 12, "sag": 3},
              "pitch": [14, 14], "count": [4, 3]},
             maximum(*(lens_h(12, 3, c) for c in centres))))
    at = (39.4, 30.7)
    centres = grid_centres(at, (13, 12), (3, 3), "hex", rotate=20)
    add(Case("lens_array-hex-rotated", "lens_array",
             {"type": "lens_array", "at": at, "rotate": 20, "packing": "hex",
              "lens": {"diameter": 12, "sag": 4}, "pitch": [13, 12], "count": [3, 3]},
             maximum(*(lens_h(12, 4, c) for c in centres)), polarity="mold"))
    at = (40.6, 29.8)
    add(Case("asphere-parabolic", "asphere",
             {"type": "asphere", "at": at, "diameter": 36, "radius_of_curvature": 20,
              "conic": -1},
             asphere_h(36, 1 / 20, at, k=-1)))
    at = (39.7, 30.3)
    add(Case("asphere-hyperbolic-coefficients-rotated", "asphere",
             {"type": "asphere", "at": at, "rotate": 33, "diameter": 30, "curvature": 0.06,
              "conic": -2.5, "coefficients": [-2e-5, 1e-8]},
             asphere_h(30, 0.06, at, k=-2.5, coefficients=(-2e-5, 1e-8)), polarity="mold"))
    at = (40.2, 30.1)
    add(Case("asphere-oblate", "asphere",
             {"type": "asphere", "at": at, "diameter": 24, "radius_of_curvature": 16,
              "conic": 0.5},
             asphere_h(24, 1 / 16, at, k=0.5)))
    at = (39.8, 29.6)
    radius = (12 ** 2 + 5 ** 2) / (2 * 5)
    add(Case("cylindrical_lens-circular-rotated", "cylindrical_lens",
             {"type": "cylindrical_lens", "at": at, "rotate": 30, "size": [24, 40], "sag": 5},
             cylindrical_h(24, 40, 1 / radius, at, rotate=30)))
    at = (40.4, 30.2)
    add(Case("cylindrical_lens-aspheric", "cylindrical_lens",
             {"type": "cylindrical_lens", "at": at, "size": [30, 36],
              "radius_of_curvature": 18, "conic": -1, "coefficients": [1e-5]},
             cylindrical_h(30, 36, 1 / 18, at, k=-1, coefficients=(1e-5,)), polarity="mold"))
    at = (40.3, 30.4)
    centres = grid_centres(at, (14, 12), (4, 3), "hex", rotate=15)
    # Lenses wider than the pitch: each is clipped to its (hexagonal) cell, 100 % fill.
    add(Case("lens_array-asphere-hex-full-fill-rotated", "lens_array",
             {"type": "lens_array", "at": at, "rotate": 15, "packing": "hex",
              "lens": {"type": "asphere", "diameter": 16, "radius_of_curvature": 10,
                       "conic": -1},
              "pitch": [14, 12], "count": [4, 3]},
             maximum(*(asphere_h(16, 1 / 10, c, k=-1) for c in centres))))
    from graylitho_cad.library.arrays import jitter_offsets

    at = (40.2, 29.9)
    offsets = jitter_offsets(12, jitter=1.5, seed=4)  # the seed's displacements, µm
    c, s_ = math.cos(math.radians(12)), math.sin(math.radians(12))
    centres = [(x + c * dx - s_ * dy, y + s_ * dx + c * dy) for (x, y), (dx, dy)
               in zip(grid_centres(at, (15, 14), (4, 3), "square", rotate=12), offsets)]
    add(Case("lens_array-jittered-rotated", "lens_array",
             {"type": "lens_array", "at": at, "rotate": 12, "jitter": 1.5, "seed": 4,
              "lens": {"type": "asphere", "diameter": 13, "radius_of_curvature": 9,
                       "conic": -1},
              "pitch": [15, 14], "count": [4, 3]},
             maximum(*(asphere_h(13, 1 / 9, c, k=-1) for c in centres))))
    at = (40.1, 29.7)
    centres = grid_centres(at, (12, 1), (5, 1), "square", rotate=-10)
    add(Case("lens_array-cylindrical", "lens_array",
             {"type": "lens_array", "at": at, "rotate": -10,
              "lens": {"type": "cylindrical_lens", "size": [12, 40], "sag": 2.5},
              "pitch": [12, 1], "count": [5, 1]},
             maximum(*(cylindrical_h(12, 40, 2 * 2.5 / (36 + 2.5 ** 2), c, rotate=-10)
                       for c in centres)), polarity="mold"))
    at = (40.2, 29.8)
    add(Case("blazed_grating-rotated", "blazed_grating",
             {"type": "blazed_grating", "at": at, "rotate": 20, "size": [44, 34], "period": 7,
              "depth": 2.5},
             blazed_h(44, 34, 7, 2.5, at, rotate=20)))
    at = (39.6, 30.4)
    depth = 2 * 0.633 / (1.5 - 1)  # order 2 at 633 nm, n = 1.5
    add(Case("blazed_grating-8-level-minus-y", "blazed_grating",
             {"type": "blazed_grating", "at": at, "size": [40, 36], "period": 16,
              "wavelength": "633 nm", "refractive_index": 1.5, "order": 2, "steps": 8,
              "direction": "-y"},
             blazed_h(40, 36, 16, depth, at, steps=8, direction="-y"), polarity="mold",
             min_cover=0.6))  # a wall every 2 µm: 1.5 px either side is left out
    at = (40.1, 30.3)
    centres = grid_centres(at, (20, 18), (3, 2), "hex", rotate=-15)
    # sin(8°) = (n − 1) tan(α): the cone's height is radius tan(α).
    cone_height = 8 * math.sin(math.radians(8)) / (1.45 - 1)
    add(Case("axicon-deflection-in-array", "axicon",
             {"type": "array", "at": at, "rotate": -15, "packing": "hex", "pitch": [20, 18],
              "count": [3, 2],
              "of": {"type": "axicon", "radius": 8, "deflection": 8, "refractive_index": 1.45}},
             maximum(*(cone_h(8, cone_height, c) for c in centres))))
    at = (40.4, 29.6)
    add(Case("axicon-angle", "axicon",
             {"type": "axicon", "at": at, "radius": 20, "angle": 25},
             cone_h(20, 20 * math.tan(math.radians(25)), at), polarity="mold"))
    at = (39.9, 30.1)
    add(Case("fresnel-of-lens-rotated", "fresnel",
             {"type": "fresnel", "at": at, "rotate": 40, "zone_height": 1.1,
              "lens": {"type": "lens", "diameter": 40, "sag": 6}},
             fresnel_h(lambda r: sphere_sag(r, 40, 6), 20, 1.1, at), min_cover=0.6))
    at = (40.2, 30.3)
    zone = 0.55 / (1.6 - 1)
    centres = grid_centres(at, (19, 17), (3, 3), "hex", rotate=10)
    add(Case("fresnel-of-asphere-in-lens-array", "fresnel",
             {"type": "lens_array", "at": at, "rotate": 10, "packing": "hex", "pitch": [19, 17],
              "count": [3, 3],
              "lens": {"type": "fresnel", "wavelength": "550 nm", "refractive_index": 1.6,
                       "lens": {"type": "asphere", "diameter": 18, "radius_of_curvature": 12,
                                "conic": -1}}},
             maximum(*(fresnel_h(lambda r: r * r / 24, 9, zone, c) for c in centres)),
             polarity="mold", min_cover=0.55))
    at = (40.3, 29.8)
    add(Case("spiral_phase_plate-rotated", "spiral_phase_plate",
             {"type": "spiral_phase_plate", "at": at, "rotate": 30, "radius": 22,
              "charge": 3, "height": 2.4},
             spiral_h(22, 3, 2.4, at, rotate=30)))
    at = (39.7, 30.2)
    one_wave = 0.633 / (1.46 - 1)
    centres = grid_centres(at, (26, 24), (3, 2), "square")
    add(Case("spiral_phase_plate-negative-in-array", "spiral_phase_plate",
             {"type": "array", "at": at, "pitch": [26, 24], "count": [3, 2],
              "of": {"type": "spiral_phase_plate", "radius": 11, "charge": -1,
                     "wavelength": 0.633, "refractive_index": 1.46}},
             maximum(*(spiral_h(11, -1, one_wave, c) for c in centres)), polarity="mold"))
    from graylitho_cad.library.optics import diffuser_modes

    at = (40.1, 29.9)
    modes = diffuser_modes(seed=7, correlation_length=5, count=24)
    add(Case("diffuser-rotated", "diffuser",
             {"type": "diffuser", "at": at, "rotate": 12, "size": [46, 36], "rms": 0.4,
              "correlation_length": 5, "seed": 7, "modes": 24},
             diffuser_h(46, 36, 0.4, modes, 1.6, at, rotate=12)))
    at = (40.2, 30.1)
    modes = diffuser_modes(seed=11, correlation_length=3, count=16)
    centres = grid_centres(at, (24, 24), (3, 2), "square", rotate=5)
    add(Case("diffuser-in-array", "diffuser",
             {"type": "array", "at": at, "rotate": 5, "pitch": [24, 24], "count": [3, 2],
              "of": {"type": "diffuser", "size": [22, 22], "rms": 0.25, "offset": 1.5,
                     "correlation_length": 3, "seed": 11, "modes": 16}},
             maximum(*(diffuser_h(22, 22, 0.25, modes, 1.5, c, rotate=5) for c in centres)),
             polarity="mold"))
    at = (40.4, 30.1)
    add(Case("surface-expression-rotated", "surface",
             {"type": "surface", "at": at, "rotate": 25, "size": [44, 32],
              "height": "2 + 1.5 * sin(2 * pi * x / 15) * cos(2 * pi * y / 11) + r ** 2 / 400"},
             surface_h(44, 32, lambda u, v: 2 + 1.5 * np.sin(2 * np.pi * u / 15)
                       * np.cos(2 * np.pi * v / 11) + (u * u + v * v) / 400, at, rotate=25)))
    from graylitho_cad.library import Shape

    at = (40.1, 30.2)
    add(Case("surface-python-function-rotated", "surface",
             Shape.of("surface", at=at, rotate=-35, size=[40, 30],
                      height=lambda x, y: 3 + np.cos(x / 5) * np.sin(y / 4)),
             surface_h(40, 30, lambda u, v: 3 + np.cos(u / 5) * np.sin(v / 4), at, rotate=-35),
             polarity="mold"))
    at = (39.8, 29.7)
    centres = grid_centres(at, (22, 22), (3, 2), "square", rotate=-8)
    per_wave = 0.633 / (1.5 - 1)
    add(Case("surface-phase-in-array", "surface",
             {"type": "array", "at": at, "rotate": -8, "pitch": [22, 22], "count": [3, 2],
              "of": {"type": "surface", "size": [20, 20], "wavelength": 0.633,
                     "refractive_index": 1.5,
                     "phase": "where(r < 8, 2 - r ** 2 / 64, 1) + 0.25 * abs(x) / 10"}},
             maximum(*(surface_h(20, 20, lambda u, v: per_wave * (
                 np.where(np.hypot(u, v) < 8, 2 - (u * u + v * v) / 64, 1)
                 + 0.25 * np.abs(u) / 10), c, rotate=-8) for c in centres)), polarity="mold"))
    at = (40.3, 29.6)
    centres = grid_centres(at, (16, 15), (3, 3), "square", rotate=10)
    add(Case("array-pyramid", "array",
             {"type": "array", "at": at, "rotate": 10, "pitch": [16, 15], "count": [3, 3],
              "of": {"type": "pyramid", "rotate": 45, "base": 10, "height": 6, "top": 2}},
             maximum(*(pyramid_h(10, 6, c, rotate=55, top=2) for c in centres))))
    centres = grid_centres((40.2, 30.1), (14, 14), (3, 2), "hex")
    add(Case("array-cone-hex", "array",
             {"type": "array", "at": [40.2, 30.1], "pitch": [14, 14], "count": [3, 2],
              "packing": "hex", "of": {"type": "cone", "radius": 6, "height": 7}},
             maximum(*(cone_h(6, 7, c) for c in centres)), polarity="mold"))
    # Union: its `at` and `rotate` place the group's frame; members are placed in it.
    add(Case("union-cone-cylinder", "union",
             {"type": "union", "at": [40.4, 29.8], "rotate": 90,
              "shapes": [{"type": "cone", "at": [-7, 0], "radius": 13, "height": 11},
                         {"type": "cylinder", "at": [6, 1], "radius": 9, "height": 6}]},
             maximum(cone_h(13, 11, (40.4, 22.8)), cylinder_h(9, 6, (39.4, 35.8)))))
    base_at, hole_at = (38.3, 31.2), (40.6, 29.4)

    def cut(x, y):
        block = cube_h(40, 30, 12, base_at, 8)(x, y)
        hole = np.hypot(x - hole_at[0], y - hole_at[1]) <= 9
        return np.where(hole & (block > 0), 5.0, block)
    add(Case("difference-cube-minus-lifted-cylinder", "difference",
             {"type": "difference",
              "base": {"type": "cube", "at": list(base_at), "rotate": 8, "size": [40, 30, 12]},
              "minus": [{"type": "cylinder", "at": list(hole_at), "radius": 9, "height": 10,
                         "z": 5}]},
             cut))
    frame = (40.3, 29.7)  # the group's frame, turned a quarter: local +x is canvas +y

    def cut_in_frame(x, y):
        block = cube_h(24, 36, 10, frame)(x, y)
        hole = np.hypot(x - frame[0], y - (frame[1] + 8)) <= 6
        return np.where(hole & (block > 0), 4.0, block)
    add(Case("difference-in-rotated-frame", "difference",
             {"type": "difference", "at": list(frame), "rotate": 90,
              "base": {"type": "cube", "size": [36, 24, 10]},
              "minus": [{"type": "cylinder", "at": [8, 0], "radius": 6, "height": 10, "z": 4}]},
             cut_in_frame, polarity="mold"))
    cube_at, ball_at = (38.1, 30.2), (40.4, 30.9)

    def both(x, y):
        block = cube_h(20, 30, 8, cube_at)(x, y)
        ball = hemisphere_h(12, ball_at)(x, y)
        return np.where(block > 0, np.minimum(block, ball), 0.0)
    add(Case("intersection-cube-hemisphere", "intersection",
             {"type": "intersection",
              "shapes": [{"type": "cube", "at": list(cube_at), "size": [20, 30, 8]},
                         {"type": "hemisphere", "at": list(ball_at), "radius": 12}]},
             both, polarity="mold", min_cover=0.6))
    files = _import_files()
    at = (37.2, 30.4)
    add(Case("mesh-stl-hemisphere", "mesh",
             {"type": "mesh", "at": at, "file": str(files / "ball.stl")},
             hemisphere_h(12, at), min_cover=0.6))
    at = (41.3, 28.8)
    add(Case("step-cone", "step", {"type": "step", "at": at, "file": str(files / "cone.step")},
             cone_h(14, 12, at), polarity="mold"))
    at = (40.2, 29.9)
    wave = float(np.fromfile(files / "wave.max")[0])
    add(Case("heightmap-sinusoid-rotated", "heightmap",
             {"type": "heightmap", "at": at, "rotate": 10, "file": str(files / "wave.tif"),
              "pixel": 0.25, "height": wave},
             sinusoid_h(50, 40, (20, 25), 2.5, 4, at, rotate=10)))
    return cases


CASES = _cases()


def test_every_registered_shape_has_a_case():
    covered = {case.type for case in CASES}
    missing = [name for name in sorted(REGISTRY) if name not in covered]
    assert not missing, f"registered shape types without an accuracy case: {missing}"
    unknown = covered - set(REGISTRY)
    assert not unknown, f"cases for unregistered types: {unknown}"


# --- which pixels to compare ---------------------------------------------------------------------

def comparable(height: HeightFn, x: np.ndarray, y: np.ndarray, pixel: float) -> np.ndarray:
    """Pixels where the closed-form surface is at most 60 degrees steep and no wall lies within
    1.5 pixels, from the closed form alone.

    The slope is a central difference of the closed form; a wall (or any slope above 60 degrees)
    nearby shows as a chord steeper than tan 60 degrees from the pixel centre to a probe point
    0.5, 1 or 1.5 pixels away in one of 16 directions. A chord is never steeper than the steepest
    surface along it, so kinks between gentle facets (a cone's tip, a lens's rim) stay in.
    """
    h0 = height(x, y)
    eps = 1e-3
    gx = (height(x + eps, y) - height(x - eps, y)) / (2 * eps)
    gy = (height(x, y + eps) - height(x, y - eps)) / (2 * eps)
    ok = np.hypot(gx, gy) <= MAX_SLOPE
    for radius in pixel * np.array([0.5, 1.0, WALL_PX]):
        for angle in np.arange(16) * (np.pi / 8):
            dx, dy = radius * math.cos(angle), radius * math.sin(angle)
            ok &= np.abs(height(x + dx, y + dy) - h0) <= MAX_SLOPE * radius + 1e-9
    return ok


def test_comparable_drops_walls_and_steep_slopes_only():
    xs, ys = Canvas(W, H, PIXEL).centres()
    x, y = np.meshgrid(xs, ys)
    r = np.hypot(x - 40, y - 30)
    wall = comparable(cylinder_h(10, 5, (40, 30)), x, y, PIXEL)
    assert not wall[np.abs(r - 10) <= 1.4 * PIXEL].any()
    assert wall[np.abs(r - 10) >= 1.6 * PIXEL].all()
    ball = comparable(hemisphere_h(10, (40, 30)), x, y, PIXEL)
    steep = r > 10 * math.sin(math.radians(60))
    assert not ball[steep & (r < 10 + 1.4 * PIXEL)].any()
    assert ball[r < 10 * math.sin(math.radians(60)) - 1.6 * PIXEL].all()
    assert comparable(cone_h(10, 5, (40, 30)), x, y, PIXEL).all()  # tip and rim are kinks


# --- the test ------------------------------------------------------------------------------------

#: (case, path): every case from the path a render takes, and the cases of shapes with a closed
#: form from their triangles as well.
PATHS = [(case, "exact") for case in CASES] + [
    (case, "triangles") for case in CASES if REGISTRY[case.type].form is not None]


@pytest.mark.slow
@pytest.mark.parametrize("case, path", PATHS, ids=[f"{c.id}-{p}" for c, p in PATHS])
def test_depth_matches_closed_form(case: Case, path: str):
    recipe = Recipe.create(size=(W, H), pixel=PIXEL, max_depth=D, shapes=[case.shape],
                           polarity=case.polarity, calibration="linear")
    rendering = render_prepared(prepare(recipe, exact=path == "exact"))
    assert rendering.warnings == []
    xs, ys = Canvas(W, H, PIXEL).centres()
    x, y = np.meshgrid(xs, ys)  # row 0 is the top (largest y)
    heights = case.height(x, y)
    expected = D - heights if case.polarity == "resist" else heights
    assert rendering.depth.shape == expected.shape == (240, 320)

    mask = comparable(case.height, x, y, PIXEL)
    footprint = heights > 0
    cover = (mask & footprint).sum() / footprint.sum()
    assert footprint.sum() > 2000, "the shape must cover a real part of the canvas"
    assert cover >= case.min_cover, f"only {cover:.0%} of the footprint is compared"

    # The statistics are taken over the shape and a 2 µm band around it, so that the flat
    # background does not dilute them; further out the depth must be the background exactly.
    near = ndimage.binary_dilation(footprint, iterations=round(2 / PIXEL))
    far = ~near
    assert np.array_equal(rendering.depth[far], expected[far])
    region = mask & near
    error = rendering.depth[region] - expected[region]
    rms = float(np.sqrt(np.mean(error ** 2)))
    p999 = float(np.percentile(np.abs(error), 99.9))
    gray_expected = np.floor(255 * expected[region] / D + 0.5)
    gray_ok = np.abs(rendering.gray[region].astype(np.int64) - gray_expected) <= 1
    print(f"\n{case.id:38s} rms {rms:.5f} µm  p99.9 {p999:.5f} µm  max {np.abs(error).max():.4f}"
          f" µm  gray ok {gray_ok.mean():.5f}  compared {region.sum()} px "
          f"({cover:.0%} of footprint)")
    assert rms <= 0.02, f"RMS error {rms:.4f} µm"
    assert p999 <= 0.1, f"99.9th percentile of |error| {p999:.4f} µm"
    assert rendering.gray.dtype == np.uint8
    assert gray_ok.mean() >= 0.999, f"gray within 1 level on only {gray_ok.mean():.4%}"
