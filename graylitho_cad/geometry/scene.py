"""The scene: shape nodes become meshes placed by rigid transforms.

Each unique solid is tessellated once at the origin (footprint centred, base on z = 0) and placed
by transforms ``(cos θ, sin θ, tx, ty, tz)``. Arrays and unions stay sets of instances: the top
view of a union is the maximum of the instances' heights, so no boolean is needed. Difference and
intersection are evaluated exactly with manifold3d and become one new mesh; when their operands
are large (a plate minus a million holes) they are evaluated cell by cell, only in the cells a
render needs, over the instances that touch each cell (:class:`RegionalBoolean`).

A shape whose whole tree has closed-form column intervals (:mod:`graylitho_cad.library.columns`:
every library solid, and arrays and booleans of them) is not tessellated at all: it becomes a
:class:`ColumnPlacement`, whose heights the rasterizer evaluates exactly at each sample. Imports,
custom build123d parts and booleans involving them keep the triangles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import ShapeError
from ..library import Shape, columns
from ..library.mesh import TriMesh, from_manifold, to_manifold
from .cache import DiskCache
from .tessellate import DEFAULT_TOLERANCE, tessellate
from .warm import WarmMeshes

IDENTITY = np.array([[1.0, 0.0, 0.0, 0.0, 0.0]])
#: Booleans whose operands hold more triangles than this are evaluated cell by cell.
REGIONAL_TRIANGLES = 2_000_000
#: Side, µm, of the fixed cells (in the boolean's own frame) of a regional boolean.
BOOLEAN_CELL = 200.0
#: Cells of a regional boolean kept evaluated at once.
CELLS_KEPT = 64


def transform(*, at=(0.0, 0.0), rotate: float = 0.0, z: float = 0.0) -> np.ndarray:
    """The (1, 5) transform that turns by ``rotate`` degrees, then moves to ``at`` and ``z``."""
    angle = math.radians(rotate)
    return np.array([[math.cos(angle), math.sin(angle), at[0], at[1], z]])


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """Every ``outer[i] ∘ inner[j]``, as an (n·m, 5) array ordered by i then j."""
    oc, os_, ox, oy, oz = (outer[:, k, None] for k in range(5))
    ic, is_, ix, iy, iz = (inner[None, :, k] for k in range(5))
    out = np.stack([oc * ic - os_ * is_, os_ * ic + oc * is_, oc * ix - os_ * iy + ox,
                    os_ * ix + oc * iy + oy, oz + iz], axis=-1)
    return out.reshape(-1, 5)


def apply(transforms: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (P, 3) moved by each transform, as (n, P, 3)."""
    c, s, tx, ty, tz = (transforms[:, k, None] for k in range(5))
    x, y, z = points[None, :, 0], points[None, :, 1], points[None, :, 2]
    return np.stack([c * x - s * y + tx, s * x + c * y + ty, z + tz], axis=-1)


@dataclass(frozen=True, eq=False)
class Placement:
    """One mesh and the transforms of its instances."""

    mesh: TriMesh
    transforms: np.ndarray

    @property
    def count(self) -> int:
        return len(self.transforms)

    def footprint(self) -> np.ndarray:
        """[[xmin, ymin], [xmax, ymax]] over all instances, µm."""
        boxes = self.instance_boxes
        return np.array([boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)])

    @cached_property
    def instance_boxes(self) -> np.ndarray:
        """(n, 4) [xmin, ymin, xmax, ymax] of each instance's exact footprint, µm."""
        t = self.transforms
        boxes = np.empty((len(t), 4))
        # Instances that share a rotation share the turned mesh's extent: add translations.
        turns, which = np.unique(t[:, :2], axis=0, return_inverse=True)
        which = which.ravel()
        for k, (c, s) in enumerate(turns):
            rows = which == k
            boxes[rows] = t[rows][:, [2, 3, 2, 3]] + self.mesh.turned_extent(c, s)
        return boxes

    def top(self) -> float:
        return float(self.mesh.bounds[1, 2] + self.transforms[:, 4].max())

    def moved(self, outer: np.ndarray) -> Placement:
        return Placement(self.mesh, compose(outer, self.transforms))

    def triangle_count(self) -> int:
        return len(self.mesh.triangles) * self.count


@dataclass(frozen=True, eq=False)
class Item:
    """A top-level shape of the scene, expanded into placements."""

    shape: Shape
    placements: tuple[AnyPlacement, ...]

    @property
    def label(self) -> str:
        return self.shape.where or self.shape.type

    def footprint(self) -> np.ndarray:
        """[[xmin, ymin], [xmax, ymax]] of the footprint, µm (of a regional boolean: of its
        base, or of what all its operands share)."""
        boxes = np.array([p.footprint() for p in self.placements])
        return np.array([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])

    def top(self) -> float:
        """Highest z of the shape, µm (of a regional boolean: of its base)."""
        return max(p.top() for p in self.placements)

    def triangle_count(self) -> int:
        return sum(p.triangle_count() for p in self.placements)


@dataclass
class Scene:
    """Placed meshes of a list of top-level shapes, each unique solid tessellated once."""

    items: list[Item] = field(default_factory=list)
    tolerance: float = DEFAULT_TOLERANCE
    #: Where meshes are cached on disk (folder None: not on disk); None: not cached at all.
    cache: DiskCache | None = None
    #: Evaluate shapes with closed-form column intervals exactly, without triangles.
    exact: bool = True
    #: Seconds spent building solids, tessellating them and evaluating booleans.
    timings: dict = field(default_factory=lambda: {"build": 0.0, "tessellate": 0.0,
                                                   "boolean": 0.0})
    _meshes: dict = field(default_factory=dict, repr=False)
    #: Meshes kept between renders (:class:`~graylitho_cad.geometry.warm.WarmMeshes`); None: the
    #: store of the open :func:`~graylitho_cad.geometry.warm.keep_meshes` block, if any.
    warm: WarmMeshes | None = field(default=None, repr=False)

    @classmethod
    def build(cls, shapes: list[Shape], *, tolerance: float = DEFAULT_TOLERANCE,
              cache: bool | DiskCache = True, exact: bool = True,
              warm: WarmMeshes | None = None) -> Scene:
        """Expand and tessellate ``shapes`` (top-level shapes are united).

        Parameters
        ----------
        shapes : list of Shape
        tolerance : float, > 0
            Largest distance between a curved surface and its triangles, µm.
        cache : bool or DiskCache
            Load and store tessellations in this on-disk cache (see
            :mod:`graylitho_cad.geometry.cache`; True: the one the environment names, read here;
            False: none, nor kept in memory).
        exact : bool
            Evaluate shapes that have closed-form column intervals exactly (the default); False
            tessellates every shape, as imports always are.
        warm : WarmMeshes, optional
            Recall and keep meshes in this store (default: that of the open ``keep_meshes``
            block, if any).
        """
        disk = DiskCache.from_environment() if cache is True else (cache or None)
        scene = cls(tolerance=tolerance, cache=disk, exact=exact, warm=warm)
        for node in shapes:
            placements = tuple(p for p in scene._expand(node, exact)
                               if p.triangle_count() or isinstance(p, ColumnPlacement))
            if not placements:
                raise ShapeError(f"{node.where or node.type}: the shape is empty")
            scene.items.append(Item(shape=node, placements=placements))
        return scene

    @property
    def placements(self) -> list[AnyPlacement]:
        return [p for item in self.items for p in item.placements]

    def unique_meshes(self) -> int:
        return len(self._meshes)

    def _mesh(self, node: Shape) -> TriMesh:
        key = (node.type, node.params)
        if key not in self._meshes:
            self._meshes[key] = self._cached(node, self._solid_mesh)
        return self._meshes[key]

    def _cached(self, node: Shape, make) -> TriMesh:
        """``make(node)``, through the on-disk cache (custom build123d parts are not cached)."""
        if self.cache is None or _has_part(node):
            return make(node)
        from . import cache, warm

        description = {k: v for k, v in node.to_dict().items() if k not in ("at", "rotate", "z")}
        key = cache.mesh_key(description, self.tolerance)
        store = self.warm if self.warm is not None else warm.current()
        mesh = store.recall(key) if store is not None else None
        if mesh is None:
            mesh = self.cache.load(key)
        if mesh is None:
            mesh = make(node)
            self.cache.store(key, mesh)
        if store is not None:
            store.remember(key, mesh)
        return mesh

    def _solid_mesh(self, node: Shape) -> TriMesh:
        start = time.perf_counter()
        spec = node.spec
        if spec.mesher is not None:
            mesh = spec.mesher(**dict(node.params), tolerance=self.tolerance)
            self.timings["tessellate"] += time.perf_counter() - start
            return mesh
        try:
            part = spec.build(**dict(node.params))
        except ShapeError as error:  # found while building (a STEP file's content)
            label = node.where or node.type
            if str(error).startswith(label):
                raise
            raise ShapeError(f"{label}: {error}") from None
        built = time.perf_counter()
        self.timings["build"] += built - start
        mesh = tessellate(part, tolerance=self.tolerance, label=node.where or node.type,
                          estimate=spec.foreign)
        # OCP meshes each face on its own: the welded result must be one closed manifold.
        to_manifold(mesh, label=node.where or node.type)
        if spec.centred_after:
            mesh = _centred(mesh)
        self.timings["tessellate"] += time.perf_counter() - built
        return mesh

    def _expand(self, node: Shape, exact: bool = True) -> list[AnyPlacement]:
        """Placements of ``node`` in its parent's frame (``exact``: as column intervals where
        the whole tree has them; members of a triangle boolean or array never are)."""
        spec = node.spec
        if exact and spec.op != "union" and columns.supported(node):
            return [ColumnPlacement(node, IDENTITY)]
        here = transform(at=node.at, rotate=node.rotate, z=node.z)
        if spec.kind == "solid":
            return [Placement(self._mesh(node), here)]
        children = columns.children(node)
        if spec.kind == "array":
            grid = _lattice_transforms(spec.positions_of(node.params))
            inner = self._meshed(node, children[0])
            outer = compose(here, grid)
            return [p.moved(outer) for p in inner]
        if spec.op == "union":
            return [p.moved(here) for child in children for p in self._expand(child, exact)]
        key = (node.type, node.params)
        if key in self._meshes:
            return [Placement(self._meshes[key], here)]
        operands = [self._meshed(node, child) for child in children]
        if spec.op == "difference":
            operands = [operands[0], [p for group in operands[1:] for p in group]]
        size = sum(p.triangle_count() for group in operands for p in group)
        if size > REGIONAL_TRIANGLES:
            return [RegionalPlacement(RegionalBoolean(node, operands), here)]
        self._meshes[key] = self._cached(node, lambda _: self._boolean(node, operands))
        return [Placement(self._meshes[key], here)]

    def _meshed(self, node: Shape, member: Shape) -> list[Placement]:
        """The meshes of a member of an array or boolean ``node`` (repeated or combined as
        triangles, so a member that is itself a boolean evaluated cell by cell is refused)."""
        placements = self._expand(member, exact=False)
        meshed = [p for p in placements if isinstance(p, Placement)]
        if len(meshed) != len(placements):
            raise ShapeError(f"{node.where or node.type}: a member is a boolean of over "
                             f"{REGIONAL_TRIANGLES:,} triangles, too large to repeat or combine; "
                             f"give its parts to the array or boolean instead")
        return meshed

    def _boolean(self, node: Shape, operands: list[list[Placement]]) -> TriMesh:
        start = time.perf_counter()
        mesh = evaluate_boolean(str(node.spec.op), operands, label=node.where or node.type)
        self.timings["boolean"] += time.perf_counter() - start
        return mesh


def evaluate_boolean(kind: str, operands: list[list[Placement]], *, label: str,
                     box: tuple[float, float, float, float] | None = None) -> TriMesh:
    """The mesh of ``difference`` (first operand minus the others) or ``intersection``.

    Each operand is the union of its placed instances; with ``box`` (xmin, ymin, xmax, ymax) the
    result is clipped to that vertical prism and only instances touching it take part.
    """
    import manifold3d

    def solid(placements: list[Placement]):
        parts = []
        for p in placements:
            transforms = p.transforms
            if box is not None:
                b = p.instance_boxes
                transforms = transforms[(b[:, 0] <= box[2]) & (b[:, 2] >= box[0]) &
                                        (b[:, 1] <= box[3]) & (b[:, 3] >= box[1])]
            if not len(transforms):
                continue
            base = to_manifold(p.mesh, label=label)
            for c, s, tx, ty, tz in transforms:
                parts.append(base.transform([[c, -s, 0.0, tx], [s, c, 0.0, ty],
                                             [0.0, 0.0, 1.0, tz]]))
        if not parts:
            return manifold3d.Manifold()
        return parts[0] if len(parts) == 1 else \
            manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)

    try:
        solids = [solid(group) for group in operands]
        if box is not None:
            top = max((p.top() for group in operands for p in group), default=0.0)
            clip = manifold3d.Manifold.cube([box[2] - box[0], box[3] - box[1], top + 2.0]) \
                .translate([box[0], box[1], -1.0])
            solids[0] = solids[0] ^ clip
        result = solids[0]
        for other in solids[1:]:
            result = result - other if kind == "difference" else result ^ other
        return from_manifold(result)
    except getattr(manifold3d, "ManifoldError", ()) as error:  # manifold3d 4 raises, 3.x did not
        raise ShapeError(f"{label}: the {kind} failed in manifold3d ({error})") from None


class RegionalBoolean:
    """A large difference or intersection, evaluated only in the cells that a render needs.

    Cells are squares of :data:`BOOLEAN_CELL` µm fixed in the boolean's own frame, so the numbers
    rendered never depend on how a canvas is split into tiles. Each cell takes only the operand
    instances that touch it and is clipped to its prism, so its top surface is exactly that of
    the whole boolean there.
    """

    def __init__(self, node: Shape, operands: list[list[Placement]]) -> None:
        self.node, self.operands = node, operands
        self.label = node.where or node.type
        boxes = [np.array([p.footprint() for p in group]) for group in operands]
        spans = [np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)]) for b in boxes if len(b)]
        self.op = str(node.spec.op)
        if self.op == "difference":
            self.bounds = spans[0]
            self.top = max(p.top() for p in operands[0])
        else:
            self.bounds = np.array([np.max([s[0] for s in spans], axis=0),
                                    np.min([s[1] for s in spans], axis=0)])
            self.top = min(max(p.top() for p in group) for group in operands)
        self.triangles = sum(p.triangle_count() for group in operands for p in group)
        self._cells: dict[tuple[int, int], TriMesh | None] = {}

    def cells(self, box: np.ndarray) -> list[tuple[int, int]]:
        """Cells that meet ``box`` [[xmin, ymin], [xmax, ymax]] (boolean frame) and the bounds."""
        low = np.maximum(box[0], self.bounds[0])
        high = np.minimum(box[1], self.bounds[1])
        if np.any(low > high):
            return []
        (i0, j0), (i1, j1) = np.floor(low / BOOLEAN_CELL), np.floor(high / BOOLEAN_CELL)
        return [(i, j) for j in range(int(j0), int(j1) + 1) for i in range(int(i0), int(i1) + 1)]

    def cell(self, index: tuple[int, int]) -> TriMesh | None:
        """The boolean clipped to one cell (None where it is empty)."""
        if index not in self._cells:
            if len(self._cells) >= CELLS_KEPT:
                self._cells.pop(next(iter(self._cells)))
            x0, y0 = index[0] * BOOLEAN_CELL, index[1] * BOOLEAN_CELL
            mesh = evaluate_boolean(self.op, self.operands, label=self.label,
                                    box=(x0, y0, x0 + BOOLEAN_CELL, y0 + BOOLEAN_CELL))
            self._cells[index] = mesh if len(mesh.triangles) else None
        return self._cells[index]


@dataclass(frozen=True, eq=False)
class RegionalPlacement:
    """A regional boolean placed by one transform."""

    regional: RegionalBoolean
    transforms: np.ndarray

    @property
    def count(self) -> int:
        return 1

    def footprint(self) -> np.ndarray:
        (x0, y0), (x1, y1) = self.regional.bounds
        corners = apply(self.transforms, np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0],
                                                   [x0, y1, 0.0]]))[0, :, :2]
        return np.array([corners.min(axis=0), corners.max(axis=0)])

    def top(self) -> float:
        return self.regional.top + float(self.transforms[0, 4])

    def moved(self, outer: np.ndarray) -> RegionalPlacement:
        return RegionalPlacement(self.regional, compose(outer, self.transforms))

    def triangle_count(self) -> int:
        return self.regional.triangles

    def meshes_for(self, box: np.ndarray) -> list[TriMesh]:
        """Cell meshes that cover ``box`` [[xmin, ymin], [xmax, ymax]] in canvas µm."""
        c, s, tx, ty, _ = self.transforms[0]
        corners = np.array([[box[0, 0], box[0, 1]], [box[1, 0], box[0, 1]],
                            [box[1, 0], box[1, 1]], [box[0, 0], box[1, 1]]]) - [tx, ty]
        local = np.column_stack([c * corners[:, 0] + s * corners[:, 1],
                                 -s * corners[:, 0] + c * corners[:, 1]])
        cells = self.regional.cells(np.array([local.min(axis=0), local.max(axis=0)]))
        return [m for m in (self.regional.cell(i) for i in cells) if m is not None]


@dataclass(frozen=True, eq=False)
class ColumnPlacement:
    """A shape evaluated exactly as column intervals, placed by one transform (a union's)."""

    node: Shape
    transforms: np.ndarray

    @property
    def count(self) -> int:
        return 1

    def moved(self, outer: np.ndarray) -> ColumnPlacement:
        return ColumnPlacement(self.node, compose(outer, self.transforms))

    def footprint(self) -> np.ndarray:
        x0, y0, x1, y1 = columns.box(self.node)
        corners = apply(self.transforms, np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0],
                                                   [x0, y1, 0.0]]))[0, :, :2]
        return np.array([corners.min(axis=0), corners.max(axis=0)])

    def top(self) -> float:
        return columns.height(self.node) + float(self.transforms[0, 4])

    def triangle_count(self) -> int:
        return 0

    def members(self) -> tuple[ClosedForm, np.ndarray] | None:
        """An array of one closed-form solid as (that solid's closed form, (n, 5) transforms of
        its members in the canvas frame), for the rasterizer to evaluate once per sub-sample
        phase; None for any other shape."""
        node = self.node
        spec = node.spec
        if spec.kind != "array":
            return None
        unit = columns.children(node)[0]
        if unit.spec.form is None:
            return None
        grid = _lattice_transforms(spec.positions_of(node.params))
        outer = compose(compose(self.transforms, transform(at=node.at, rotate=node.rotate,
                                                           z=node.z)), grid)
        return ClosedForm(unit), compose(outer, transform(at=unit.at, rotate=unit.rotate,
                                                          z=unit.z))

    def grid_heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """Exact heights, µm, on the grid of columns ``x`` and rows ``y`` (canvas µm), as
        (len(y), len(x)), for a closed-form solid not turned in the canvas (its top is evaluated
        on broadcast rows and columns, the same numbers as :meth:`heights_at`), or turned by
        its own ``rotate`` when its form has a ``turned_grid`` (to rounding); else None."""
        node = self.node
        c, s, tx, ty, tz = self.transforms[0]
        form = columns.form(node)
        turned = form.turned_grid if form is not None and node.rotate else None
        if form is None or (node.rotate and turned is None) or (c, s) != (1.0, 0.0):
            return None
        if tx:
            x = 1.0 * (x - tx) + 0.0
        if ty:
            y = 1.0 * (y - ty) + 0.0
        if turned is not None:  # a turned shape whose form evaluates it on rows and columns
            top = turned(node.params, x - node.at[0], y - node.at[1], *columns._turn(node))
        else:
            u, v = columns.to_local(node, x[None, :], y[:, None])
            top = form.top(node.params, u, v)
        top = np.broadcast_to(top, (len(y), len(x)))
        lifted = np.where(top >= 0, node.z + np.where(top >= 0, top, 0.0), 0.0)
        return np.where(lifted > 0, lifted + tz, 0.0) if tz else lifted

    def heights_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Exact heights, µm, at canvas points (x, y)."""
        c, s, tx, ty, tz = self.transforms[0]
        if (c, s, tx, ty) != (1.0, 0.0, 0.0, 0.0):
            x, y = c * (x - tx) + s * (y - ty), -s * (x - tx) + c * (y - ty)
        lifted = columns.top_heights(self.node, x, y)
        return np.where(lifted > 0, lifted + tz, 0.0) if tz else lifted


class ClosedForm:
    """The top of one closed-form solid in its own frame, as the rasterizer takes it: the
    half-extent ``extent`` (ax, ay) of its footprint and its ``top(u, v)``, NaN outside."""

    def __init__(self, node: Shape) -> None:
        form = node.spec.form
        if form is None:
            raise TypeError(f"a {node.type} has no closed form")
        self.node, self.form = node, form
        self.extent = form.extent(node.params)

    def top(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.form.top(self.node.params, u, v)


def _lattice_transforms(positions: np.ndarray) -> np.ndarray:
    """(n, 5) transforms that move without turning to each of ``positions`` (n, 2)."""
    return np.column_stack([np.ones(len(positions)), np.zeros(len(positions)), positions,
                            np.zeros(len(positions))])


#: Any placement the scene makes.
AnyPlacement = Placement | ColumnPlacement | RegionalPlacement


def _has_part(node: Shape) -> bool:
    """Whether a custom build123d part or a Python function is in ``node``'s tree (neither
    has a stable cache key)."""
    if not node.spec.cacheable:
        return True
    for _, value in node.params:
        if callable(value) and not isinstance(value, (Shape, type)):
            return True  # a Python function: no stable cache key either
        members = value if isinstance(value, tuple) else (value,)
        if any(isinstance(m, Shape) and _has_part(m) for m in members):
            return True
    return False


def _centred(mesh: TriMesh) -> TriMesh:
    """A custom part moved so its footprint is centred on the origin and its base is z = 0."""
    low, high = mesh.bounds
    shift = np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
    return TriMesh(mesh.vertices - shift, mesh.triangles)
