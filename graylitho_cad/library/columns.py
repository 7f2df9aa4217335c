"""Exact column intervals of library shapes: the top view without triangles.

Every library solid is z-simple: a vertical line through (x, y) meets it in one interval
[z0(x, y), z1(x, y)]. Each shape type declares its closed form in its own frame (footprint
centred on the origin, base on z = 0), the ``form`` of its registration
(:class:`~graylitho_cad.library.form.ColumnForm`): the local half-extent of its footprint, its
highest point and a vectorised top ``top(params, u, v)`` that is NaN outside the footprint.
Composites declare their members (and arrays their positions, booleans their operation); this
module asks the shape type for them and never names one.

:func:`intervals` evaluates a whole shape tree at points of its parent's frame, with placement
(``at``, ``rotate``, ``z``), arrays, unions, differences and intersections. A column is a set of
intervals held as layers ``lo, hi`` of shape (K, N); an empty layer is (+inf, −inf). Unions add
intervals, differences and intersections are exact on the intervals (a column may hold several
after a difference): the height is the top of the top interval. This is exact to floating point.

A shape type without a form (imports, custom build123d parts, shapes added without a
closed form) is not :func:`supported`: the scene tessellates it and the z-buffer rasterizes it,
and so is any boolean or array that involves it.

>>> import numpy as np
>>> from graylitho_cad.library import Shape
>>> cone = Shape.of("cone", radius=2, height=4, at=(10, 0))
>>> float(top_heights(cone, np.array([10.0, 11.0, 13.0]), np.zeros(3))[1])
2.0
"""

from __future__ import annotations

import math

import numpy as np

from .form import ColumnForm
from .node import Shape

#: Slack, relative to the footprint's size, of the footprint boxes that select the points a
#: shape is evaluated at (so a point on the edge of a turned footprint is never dropped).
BOX_SLACK = 1e-9


def form(node: Shape) -> ColumnForm | None:
    """The closed form of ``node``'s own type (None for composites and meshed shapes)."""
    return node.spec.form


def supported(node: Shape) -> bool:
    """Whether ``node`` and everything in it has exact column intervals."""
    spec = node.spec
    if spec.form is not None:
        return True
    if spec.members is None:
        return False
    return all(supported(child) for child in children(node))


def children(node: Shape) -> list[Shape]:
    """The member shapes of a composite node (a lens array's lens as a shape)."""
    return node.spec.members_of(node.params)


def _is_array(node: Shape) -> bool:
    return node.spec.kind == "array"


def _radius(node: Shape) -> float | None:
    """The radius of a round footprint about the shape's origin (None: it is not round)."""
    own = node.spec.form
    return float(own.extent(node.params)[0]) if own is not None and own.round else None


def _turn(node: Shape):
    angle = math.radians(node.rotate)
    return math.cos(angle), math.sin(angle)


def to_local(node: Shape, x, y):
    """Points of the parent frame in ``node``'s own frame."""
    dx = x - node.at[0] if node.at[0] else x
    dy = y - node.at[1] if node.at[1] else y
    if not node.rotate:
        return dx, dy
    c, s = _turn(node)
    return c * dx + s * dy, -s * dx + c * dy


def _own_box(node: Shape) -> tuple[float, float, float, float]:
    """[x0, y0, x1, y1] of the footprint in the node's own frame, µm (of a solid or a boolean;
    an array's members are bounded one by one, see :func:`box`)."""
    own = form(node)
    if own is not None:
        ax, ay = own.extent(node.params)
        return (-ax, -ay, ax, ay)
    boxes = np.array([box(child) for child in children(node)])
    op = node.spec.op
    if op == "difference":
        return tuple(boxes[0])
    if op == "intersection":
        return (*boxes[:, :2].max(axis=0), *boxes[:, 2:].min(axis=0))
    return (*boxes[:, :2].min(axis=0), *boxes[:, 2:].max(axis=0))


def box(node: Shape) -> tuple[float, float, float, float]:
    """[x0, y0, x1, y1] bounding the footprint of ``node`` in its parent's frame, µm.

    A round shape's box does not grow when it turns; an array's bounds its members' boxes
    (or disks), each where the array puts it, rather than the box of their lattice.
    """
    grow = 0.0
    radius = _radius(node)
    if radius is not None:
        grow = radius
        points = np.zeros((1, 2))
    elif _is_array(node):
        points, grow = _member_outline(node)
    else:
        x0, y0, x1, y1 = _own_box(node)
        points = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    c, s = _turn(node)
    px = c * points[:, 0] - s * points[:, 1] + node.at[0]
    py = s * points[:, 0] + c * points[:, 1] + node.at[1]
    return (float(px.min() - grow), float(py.min() - grow), float(px.max() + grow),
            float(py.max() + grow))


def _member_outline(node: Shape) -> tuple[np.ndarray, float]:
    """(points, radius) in an array's own frame: its members' footprints lie within ``radius``
    of the points' bounding box (disk centres of round members, else their boxes' corners)."""
    p = node.params
    if getattr(p, "jitter", None):
        centres = node.spec.positions_of(p)
    else:  # a row's members lie on a line: its two ends bound it in every direction
        (offx, offy), _, (px, py), (nx, ny), hexed = _lattice(node)
        j = np.repeat(np.arange(ny), 2)
        i = np.tile([0, nx - 1], ny)
        centres = np.column_stack([i * px + (j % 2) * (px / 2 if hexed else 0.0) - offx,
                                   j * py - offy]).astype(np.float64)
    unit = children(node)[0]
    radius = _radius(unit)
    if radius is not None:
        return centres + np.array(unit.at), radius
    x0, y0, x1, y1 = box(unit)
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return (centres[:, None, :] + corners[None]).reshape(-1, 2), 0.0


def height(node: Shape) -> float:
    """Highest z of ``node`` in its parent's frame (of a difference: of its base), µm."""
    spec = node.spec
    if spec.form is not None:
        own = float(spec.form.height(node.params))
    elif spec.op == "intersection":
        own = min(height(child) for child in children(node))
    elif spec.op == "difference":
        own = height(children(node)[0])
    else:
        own = max(height(child) for child in children(node))
    return node.z + own


def _lattice(node: Shape):
    """((offx, offy), (xmax, ymax), pitch, count, hex) of an array's grid (see grid_positions:
    centre (i·px + (j mod 2)·px/2 − offx, j·py − offy))."""
    p = node.params
    (px, py), (nx, ny) = p.pitch, p.count
    hexed = p.packing == "hex"
    xmax = (nx - 1) * px + (px / 2 if hexed and ny > 1 else 0.0)
    ymax = (ny - 1) * py
    return (xmax / 2, ymax / 2), (xmax, ymax), (px, py), (nx, ny), hexed


# --- interval sets ---------------------------------------------------------------------------

def empty(n: int, layers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    return np.full((layers, n), np.inf), np.full((layers, n), -np.inf)


def _canonical(lo, hi):
    """Empty intervals as (+inf, −inf), then non-empty layers first, all-empty layers dropped."""
    void = ~(hi > lo)
    lo, hi = np.where(void, np.inf, lo), np.where(void, -np.inf, hi)
    if lo.shape[0] > 1:
        order = np.argsort(void, axis=0, kind="stable")
        lo, hi = np.take_along_axis(lo, order, 0), np.take_along_axis(hi, order, 0)
        keep = max(1, int((~void).sum(axis=0).max(initial=0)))
        lo, hi = lo[:keep], hi[:keep]
    return lo, hi


def _add(lo, hi, idx, mlo, mhi):
    """Union of the set (lo, hi) with intervals (mlo, mhi) at points ``idx``; returns the set.

    Each interval joins the first layer that is empty there or that it overlaps (merging them),
    else a new layer: layers may overlap one another, which neither height nor the booleans mind.
    """
    for a, b in zip(mlo, mhi):
        pending = b > a
        k = 0
        while pending.any():
            if k == lo.shape[0]:
                more_lo, more_hi = empty(lo.shape[1])
                lo, hi = np.vstack([lo, more_lo]), np.vstack([hi, more_hi])
            sl, sh = lo[k, idx], hi[k, idx]
            take = pending & (~(sh > sl) | ((a <= sh) & (b >= sl)))
            lo[k, idx] = np.where(take, np.minimum(sl, a), sl)
            hi[k, idx] = np.where(take, np.maximum(sh, b), sh)
            pending &= ~take
            k += 1
    return lo, hi


def _minus(lo, hi, blo, bhi):
    """(lo, hi) with every interval of (blo, bhi) cut away, exactly."""
    for cut_lo, cut_hi in zip(blo, bhi):
        cut = cut_hi > cut_lo
        below = (lo, np.minimum(hi, cut_lo))
        above = (np.where(cut, np.maximum(lo, cut_hi), np.inf), np.where(cut, hi, -np.inf))
        lo, hi = _canonical(np.vstack([below[0], above[0]]), np.vstack([below[1], above[1]]))
    return lo, hi


def _meet(lo, hi, blo, bhi):
    """Intersection of two interval sets, exactly."""
    out_lo = np.maximum(lo[:, None], blo[None, :]).reshape(-1, lo.shape[1])
    out_hi = np.minimum(hi[:, None], bhi[None, :]).reshape(-1, lo.shape[1])
    return _canonical(out_lo, out_hi)


def _select(node: Shape, x, y):
    """Indices of the points inside ``node``'s footprint box."""
    x0, y0, x1, y1 = box(node)
    slack = BOX_SLACK * max(x1 - x0, y1 - y0, 1.0)
    return np.flatnonzero((x >= x0 - slack) & (x <= x1 + slack) & (y >= y0 - slack) &
                          (y <= y1 + slack))


def intervals(node: Shape, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column intervals (lo, hi), each (K, N), of ``node`` at points (x, y) of its parent frame.

    Parameters
    ----------
    node : Shape
        A :func:`supported` shape tree.
    x, y : (N,) ndarray
        Points, µm.
    """
    x, y = np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel()
    u, v = to_local(node, x, y)
    spec = node.spec
    if spec.form is not None:
        top = spec.form.top(node.params, u, v)
        inside = top >= 0
        lo = np.where(inside, node.z, np.inf)[None]
        hi = np.where(inside, node.z + np.where(inside, top, 0.0), -np.inf)[None]
        return _canonical(lo, hi)
    if spec.kind == "array":
        lo, hi = _array(node, u, v)
    elif spec.op == "union":
        lo, hi = empty(len(u))
        for child in children(node):
            idx = _select(child, u, v)
            if len(idx):
                lo, hi = _add(lo, hi, idx, *intervals(child, u[idx], v[idx]))
    else:
        members = children(node)
        lo, hi = _restricted(members[0], u, v)
        for child in members[1:]:
            clo, chi = _restricted(child, u, v)
            lo, hi = _minus(lo, hi, clo, chi) if spec.op == "difference" else \
                _meet(lo, hi, clo, chi)
    return _canonical(lo + node.z, hi + node.z)


def _restricted(node: Shape, u, v):
    """Intervals of ``node`` at all points, evaluated only inside its footprint box."""
    lo, hi = empty(len(u))
    idx = _select(node, u, v)
    if len(idx):
        lo, hi = _add(lo, hi, idx, *intervals(node, u[idx], v[idx]))
    return lo, hi


def _array(node: Shape, u, v):
    """Union of an array's members at points (u, v) of its own frame.

    Each point is evaluated only against the grid members whose footprint box can hold it: a
    few candidate rows and columns of the lattice, found by division, not a loop over members.
    """
    unit = children(node)[0]
    lo, hi = empty(len(u))
    for ok, du, dv in _members(node, u, v):
        idx = np.arange(len(u)) if ok is None else ok
        lo, hi = _add(lo, hi, idx, *intervals(unit, du, dv))
    return lo, hi


def top_heights(node: Shape, x, y) -> np.ndarray:
    """Height of the top of ``node`` at points (x, y) of its parent frame, 0 where it is empty."""
    top = _tops(node, np.asarray(x, np.float64).ravel(), np.asarray(y, np.float64).ravel())
    return np.where(top > -np.inf, top, 0.0)


def _tops(node: Shape, x, y) -> np.ndarray:
    """Top of the top interval at each point (−inf where the column is empty).

    The same numbers as the top of :func:`intervals`, found without interval layers where none
    are needed: a union's top is the maximum of its members' tops.
    """
    spec = node.spec
    if spec.op in ("difference", "intersection"):
        lo, hi = intervals(node, x, y)
        return hi.max(axis=0)
    u, v = to_local(node, x, y)
    if spec.form is not None:
        top = spec.form.top(node.params, u, v)
        return np.where(top >= 0, node.z + np.where(top >= 0, top, 0.0), -np.inf)
    out = np.full(len(u), -np.inf)
    if spec.op == "union":
        for child in children(node):
            idx = _select(child, u, v)
            if len(idx) == len(u):
                np.maximum(out, _tops(child, u, v), out=out)
            elif len(idx):
                out[idx] = np.maximum(out[idx], _tops(child, u[idx], v[idx]))
    else:
        unit = children(node)[0]
        for ok, du, dv in _members(node, u, v):
            if ok is None:
                np.maximum(out, _tops(unit, du, dv), out=out)
            else:
                out[ok] = np.maximum(out[ok], _tops(unit, du, dv))
    return out + node.z


def _members(node: Shape, u, v):
    """(which, du, dv) per candidate lattice member: the points that member's footprint box may
    hold (None: all of them) and those points in the member's frame."""
    if getattr(node.params, "jitter", None):  # members off the lattice, each at its own place
        yield from _jittered_members(node, u, v)
        return
    unit = children(node)[0]
    bx0, by0, bx1, by1 = box(unit)
    (offx, offy), _, (px, py), (nx, ny), hexed = _lattice(node)
    slack = BOX_SLACK * max(bx1 - bx0, by1 - by0, 1.0)
    j_first = np.ceil((v + offy - by1 - slack) / py)
    rows = int(math.floor((by1 - by0 + 2 * slack) / py)) + 1
    cols = int(math.floor((bx1 - bx0 + 2 * slack) / px)) + 1
    for dj in range(rows):
        j = j_first + dj
        cy = j * py - offy
        in_row = (j >= 0) & (j <= ny - 1) & (v - cy <= by1 + slack)
        shift = (np.mod(j, 2) * (px / 2)) if hexed else 0.0
        i_first = np.ceil((u + offx - shift - bx1 - slack) / px)
        for di in range(cols):
            i = i_first + di
            cx = i * px + shift - offx
            ok = in_row & (i >= 0) & (i <= nx - 1) & (u - cx <= bx1 + slack) & \
                (u - cx >= bx0 - slack)
            count = int(np.count_nonzero(ok))
            if count == len(u):
                yield None, u - cx, v - cy
            elif count:
                idx = np.flatnonzero(ok)
                yield idx, u[idx] - cx[idx], v[idx] - cy[idx]


def _jittered_members(node, u, v):
    """(which, du, dv) per candidate member of a jittered lens array, as :func:`_members`
    gives them for a lattice: the indices of the points that member's footprint box may hold
    and those points in the member's frame.

    The members are where the mesh path puts them (:func:`~graylitho_cad.library.arrays.
    lens_positions`, the seed's PCG64 stream); each lies within ``jitter`` of its lattice point,
    so the candidates are found on the lattice with the box grown by the jitter, then each point
    is checked against its candidate's own box.
    """
    bx0, by0, bx1, by1 = box(children(node)[0])
    (offx, offy), _, (px, py), (nx, ny), hexed = _lattice(node)
    jitter = node.params.jitter
    centres = node.spec.positions_of(node.params)
    slack = BOX_SLACK * max(bx1 - bx0, by1 - by0, 1.0)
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
