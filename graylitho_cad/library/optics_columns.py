"""Closed-form columns of the micro-optical shapes, for :mod:`~graylitho_cad.library.columns`.

Each top is the very closed form its mesh is built from (the sag profiles of
:mod:`~graylitho_cad.library.lenses`, the folded, sawtooth and spiral reliefs of
:mod:`~graylitho_cad.library.diffractive`, the cosines and expressions of
:mod:`~graylitho_cad.library.freeform`), evaluated at the points asked for, in the shape's own
frame (footprint centred on the origin, base on z = 0), NaN outside the footprint. Their highest
point is the one the shape declares (``top`` of its registration), which the depth check uses.

On a vertical wall (a Fresnel zone's edge, a grating's tooth, a spiral plate's radial step) a
column meets the wall face up to its upper edge: the top there is that of the higher side, as
for every closed solid.

:data:`OPTICS_FORMS` maps each shape type to ``(extent, height, top)`` (and for the diffuser
``turned_grid``), the fields of a :class:`~graylitho_cad.library.columns.ColumnForm`.
"""

from __future__ import annotations

import math

import numpy as np

from .arrays import lens_positions
from .diffractive import axicon_angle, fresnel_height, lens_sag, spiral_height
from .freeform import _surface_fn, checked_surface, diffuser_grid_height, diffuser_height
from .lenses import profile_height, wave_height
from .registry import lookup


def _rect(u, v, ax, ay):
    return (np.abs(u) <= ax) & (np.abs(v) <= ay)


def _inside_only(inside, u, v, fn):
    """``fn(u, v)`` where ``inside`` holds, NaN elsewhere (``fn`` sees only those points)."""
    inside, u, v = np.broadcast_arrays(inside, u, v)
    out = np.full(inside.shape, np.nan)
    if inside.any():
        out[inside] = fn(u[inside], v[inside])
    return out


# --- lenses ----------------------------------------------------------------------------------

def _asphere_top(p, u, v):
    half = p.diameter / 2
    r = np.hypot(u, v)
    return np.where(r <= half, profile_height(p, half)(np.minimum(r, half)), np.nan)


def _cylindrical_top(p, u, v):
    width, length = p.size
    half = width / 2
    height = profile_height(p, half)(np.minimum(np.abs(u), half))
    return np.where(_rect(u, v, half, length / 2), height, np.nan)


def _fresnel_extent(p):
    half = lens_sag(p.lens)[0]
    return half, half


def _fresnel_top(p, u, v):
    half, sag = lens_sag(p.lens)
    zone = lookup("fresnel").top(p)
    r = np.hypot(u, v)
    return np.where(r <= half, fresnel_height(sag, zone)(np.minimum(r, half)), np.nan)


def _axicon_top(p, u, v):
    r = np.hypot(u, v)
    slope = math.tan(math.radians(axicon_angle(p)))
    return np.where(r <= p.radius, slope * (p.radius - r), np.nan)


# --- diffractive -----------------------------------------------------------------------------

def _grating_top(p, u, v):
    """depth · frac(t / period) (or its staircase), t from the edge opposite ``direction``."""
    sx, sy = p.size
    along, half = (u, sx / 2) if p.direction[1] == "x" else (v, sy / 2)
    t = along + half if p.direction[0] == "+" else half - along
    depth = _grating_depth(p)
    rest = np.mod(t, p.period)
    level = rest / p.period
    if p.steps is not None:
        level = np.floor(p.steps * level) / p.steps
    # On a tooth's back wall the column holds the wall up to the previous tooth's top.
    wall = (rest == 0) & (t > 0)
    level = np.where(wall, 1.0 if p.steps is None else (p.steps - 1) / p.steps, level)
    return np.where(_rect(u, v, sx / 2, sy / 2), depth * level, np.nan)


def _grating_depth(p) -> float:
    return wave_height(height=p.depth, wavelength=p.wavelength,
                       refractive_index=p.refractive_index, order=p.order)


def _spiral_top(p, u, v):
    height = lookup("spiral_phase_plate").top(p)
    ramp = spiral_height(np.arctan2(v, u), charge=p.charge, height=height)
    # On a radial wall (and on the axis, where the ramps meet) the column holds the wall.
    ramp = np.where(ramp == 0, height, ramp)
    return np.where(u * u + v * v <= p.radius * p.radius, ramp, np.nan)


# --- free-form -------------------------------------------------------------------------------

def _diffuser_top(p, u, v):
    """The diffuser's cosines inside its footprint: on rows and columns (an unturned diffuser)
    as products of row and column factors, else point by point."""
    sx, sy = p.size
    axes = _grid_axes(u, v)
    if axes is None:
        return _inside_only(_rect(u, v, sx / 2, sy / 2), u, v, lambda a, b: diffuser_height(
            a, b, rms=p.rms, correlation_length=p.correlation_length, seed=p.seed,
            offset=p.offset, modes=p.modes))
    cols, rows = axes
    out = np.full((len(rows), len(cols)), np.nan)
    j = np.flatnonzero(np.abs(cols) <= sx / 2)
    i = np.flatnonzero(np.abs(rows) <= sy / 2)
    if len(i) and len(j):
        out[i[0]:i[-1] + 1, j[0]:j[-1] + 1] = diffuser_grid_height(
            cols[j[0]:j[-1] + 1], rows[i[0]:i[-1] + 1], rms=p.rms,
            correlation_length=p.correlation_length, seed=p.seed, offset=p.offset,
            modes=p.modes)
    out = np.where((np.abs(rows) <= sy / 2)[:, None] & (np.abs(cols) <= sx / 2), out, np.nan)
    return np.broadcast_to(out, np.broadcast_shapes(np.shape(u), np.shape(v)))


def _diffuser_turned_grid(p, dx, dy, c, s):
    """The top of the diffuser turned by (c, s) on the grid of columns ``dx`` and rows ``dy``
    (µm from its centre, in the unturned frame): the same cosines, with turned wave vectors,
    as row and column factors; NaN outside the turned footprint."""
    sx, sy = p.size
    ddx, ddy = np.broadcast_arrays(dx[None, :], dy[:, None])
    u, v = c * ddx + s * ddy, -s * ddx + c * ddy
    inside = _rect(u, v, sx / 2, sy / 2)
    out = np.full(inside.shape, np.nan)
    i, j = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    if len(i):
        rows, cols = slice(i[0], i[-1] + 1), slice(j[0], j[-1] + 1)
        out[rows, cols] = diffuser_grid_height(
            dx[cols], dy[rows], rms=p.rms, correlation_length=p.correlation_length,
            seed=p.seed, offset=p.offset, modes=p.modes, turn=(c, s))
    return np.where(inside, out, np.nan)


def _grid_axes(u, v):
    """(columns, rows) when the points are the rows and columns of a grid (u along the last
    axis only, v along the first only), else None."""
    if np.ndim(u) != 2 or np.ndim(v) != 2:
        return None
    u, v = np.asarray(u), np.asarray(v)
    if (u.shape[0] > 1 and not np.array_equal(u, np.broadcast_to(u[:1], u.shape))) or \
            (v.shape[1] > 1 and not np.array_equal(v, np.broadcast_to(v[:, :1], v.shape))):
        return None
    return u[0], v[:, 0]


def _surface_top(p, u, v):
    sx, sy = p.size
    return _inside_only(_rect(u, v, sx / 2, sy / 2), u, v, checked_surface(_surface_fn(p)))


def _half_size(p):
    return p.size[0] / 2, p.size[1] / 2


def _declared(name):
    """The highest point a shape declares (its registration's ``top``), µm."""
    return lambda p: lookup(name).top(p)


#: Shape type -> (extent, height, top[, turned_grid]) of its column form (see
#: columns.ColumnForm).
OPTICS_FORMS = {
    "asphere": ((lambda p: (p.diameter / 2, p.diameter / 2)), _declared("asphere"),
                _asphere_top),
    "cylindrical_lens": (_half_size, _declared("cylindrical_lens"), _cylindrical_top),
    "fresnel": (_fresnel_extent, _declared("fresnel"), _fresnel_top),
    "axicon": ((lambda p: (p.radius, p.radius)), _declared("axicon"), _axicon_top),
    "blazed_grating": (_half_size, _declared("blazed_grating"), _grating_top),
    "spiral_phase_plate": ((lambda p: (p.radius, p.radius)), _declared("spiral_phase_plate"),
                           _spiral_top),
    "diffuser": (_half_size, _declared("diffuser"), _diffuser_top, _diffuser_turned_grid),
    "surface": (_half_size, _declared("surface"), _surface_top),
}

#: Those of them whose footprint is a disk of radius extent[0].
OPTICS_ROUND = ("asphere", "fresnel", "axicon", "spiral_phase_plate")


# --- jittered lens arrays --------------------------------------------------------------------

def jittered_members(node, u, v, unit_box, lattice, box_slack):
    """(which, du, dv) per candidate member of a jittered lens array, as
    :func:`~graylitho_cad.library.columns._members` gives them for a lattice: the indices of
    the points that member's footprint box may hold and those points in the member's frame.

    The members are where the mesh path puts them (:func:`~graylitho_cad.library.arrays.
    lens_positions`, the seed's PCG64 stream); each lies within ``jitter`` of its lattice point,
    so the candidates are found on the lattice with the box grown by the jitter, then each point
    is checked against its candidate's own box.

    ``unit_box``: the member's footprint box in its frame; ``lattice``: the array's
    (see ``columns._lattice``); ``box_slack``: the boxes' slack relative to their size.
    """
    bx0, by0, bx1, by1 = unit_box
    (offx, offy), _, (px, py), (nx, ny), hexed = lattice
    jitter = node.params.jitter
    centres = lens_positions(node.params)
    slack = box_slack * max(bx1 - bx0, by1 - by0, 1.0)
    reach = jitter + slack
    j_first = np.ceil((v + offy - by1 - reach) / py)
    rows = int(math.floor((by1 - by0 + 2 * reach) / py)) + 1
    cols = int(math.floor((bx1 - bx0 + 2 * reach) / px)) + 1
    for dj in range(rows):
        j = j_first + dj
        in_row = (j >= 0) & (j <= ny - 1)
        shift = (np.mod(j, 2) * (px / 2)) if hexed else 0.0
        i_first = np.ceil((u + offx - shift - bx1 - reach) / px)
        for di in range(cols):
            i = i_first + di
            idx = np.flatnonzero(in_row & (i >= 0) & (i <= nx - 1))
            if not len(idx):
                continue
            k = (j[idx] * nx + i[idx]).astype(np.int64)
            du, dv = u[idx] - centres[k, 0], v[idx] - centres[k, 1]
            hit = (du >= bx0 - slack) & (du <= bx1 + slack) & (dv >= by0 - slack) & \
                (dv <= by1 + slack)
            if hit.any():
                yield idx[hit], du[hit], dv[hit]
