"""The scene: shape nodes become meshes placed by rigid transforms.

Each unique solid is tessellated once at the origin (footprint centred, base on z = 0) and placed
by transforms ``(cos θ, sin θ, tx, ty, tz)``. Arrays and unions stay sets of instances: the top
view of a union is the maximum of the instances' heights, so no boolean is needed. Difference and
intersection are evaluated exactly with manifold3d and become one new mesh.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import ShapeError
from .library import Shape, lookup
from .library.arrays import grid_positions
from .mesh import TriMesh, from_manifold, to_manifold
from .tessellate import DEFAULT_TOLERANCE, tessellate

IDENTITY = np.array([[1.0, 0.0, 0.0, 0.0, 0.0]])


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


@dataclass(frozen=True, eq=False)
class Item:
    """A top-level shape of the scene, expanded into placements."""

    shape: Shape
    placements: tuple[Placement, ...]

    @property
    def label(self) -> str:
        return self.shape.where or self.shape.type

    def footprint(self) -> np.ndarray:
        """[[xmin, ymin], [xmax, ymax]] of the exact footprint, µm."""
        lows, highs = [], []
        for placement in self.placements:
            hull = placement.mesh.footprint_hull
            t = placement.transforms
            # Instances that share a rotation share the turned hull's extent: add translations.
            turns, which = np.unique(t[:, :2], axis=0, return_inverse=True)
            for k, (c, s) in enumerate(turns):
                x = c * hull[:, 0] - s * hull[:, 1]
                y = s * hull[:, 0] + c * hull[:, 1]
                moves = t[which.ravel() == k, 2:4]
                lows.append(moves.min(axis=0) + [x.min(), y.min()])
                highs.append(moves.max(axis=0) + [x.max(), y.max()])
        return np.array([np.min(lows, axis=0), np.max(highs, axis=0)])

    def top(self) -> float:
        """Highest z of the shape, µm."""
        return max(float(p.mesh.bounds[1, 2] + p.transforms[:, 4].max()) for p in self.placements
                   if len(p.mesh.triangles))

    def triangle_count(self) -> int:
        return sum(len(p.mesh.triangles) * p.count for p in self.placements)


@dataclass
class Scene:
    """Placed meshes of a list of top-level shapes, each unique solid tessellated once."""

    items: list[Item] = field(default_factory=list)
    tolerance: float = DEFAULT_TOLERANCE
    cache: bool = True
    #: Seconds spent building solids, tessellating them and evaluating booleans.
    timings: dict = field(default_factory=lambda: {"build": 0.0, "tessellate": 0.0,
                                                   "boolean": 0.0})
    _meshes: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, shapes: list[Shape], *, tolerance: float = DEFAULT_TOLERANCE,
              cache: bool = True) -> Scene:
        """Expand and tessellate ``shapes`` (top-level shapes are united).

        Parameters
        ----------
        shapes : list of Shape
        tolerance : float, > 0
            Largest distance between a curved surface and its triangles, µm.
        cache : bool
            Load and store tessellations in the on-disk cache (:mod:`graylitho_cad.cache`).
        """
        scene = cls(tolerance=tolerance, cache=cache)
        for node in shapes:
            placements = tuple(p for p in scene._expand(node) if len(p.mesh.triangles))
            if not placements:
                raise ShapeError(f"{node.where or node.type}: the shape is empty")
            scene.items.append(Item(shape=node, placements=placements))
        return scene

    @property
    def placements(self) -> list[Placement]:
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
        if not self.cache or _has_part(node):
            return make(node)
        from . import cache

        description = {k: v for k, v in node.to_dict().items() if k not in ("at", "rotate", "z")}
        key = cache.mesh_key(description, self.tolerance)
        mesh = cache.load_mesh(key)
        if mesh is None:
            mesh = make(node)
            cache.store_mesh(key, mesh)
        return mesh

    def _solid_mesh(self, node: Shape) -> TriMesh:
        start = time.perf_counter()
        if node.type == "part":
            part = node.params.part
        else:
            spec = lookup(node.type)
            if spec.mesher is not None:
                mesh = spec.mesher(**dict(node.params), tolerance=self.tolerance)
                self.timings["tessellate"] += time.perf_counter() - start
                return mesh
            part = spec.build(**dict(node.params))
        built = time.perf_counter()
        self.timings["build"] += built - start
        mesh = tessellate(part, tolerance=self.tolerance)
        if node.type == "part":
            mesh = _centred(mesh)
        self.timings["tessellate"] += time.perf_counter() - built
        return mesh

    def _expand(self, node: Shape) -> list[Placement]:
        """Placements of ``node`` in its parent's frame."""
        here = transform(at=node.at, rotate=node.rotate, z=node.z)
        if node.type == "part":
            return [Placement(self._mesh(node), here)]
        spec = lookup(node.type)
        params = node.params
        if spec.kind == "solid":
            return [Placement(self._mesh(node), here)]
        if spec.kind == "array":
            positions = grid_positions(pitch=params.pitch, count=params.count,
                                       packing=params.packing)
            grid = np.column_stack([np.ones(len(positions)), np.zeros(len(positions)),
                                    positions, np.zeros(len(positions))])
            if node.type == "lens_array":
                lens = Shape.of("lens", diameter=params.lens.diameter, sag=params.lens.sag)
                inner = [Placement(self._mesh(lens), IDENTITY)]
            else:
                inner = self._expand(params.of)
            outer = compose(here, grid)
            return [Placement(p.mesh, compose(outer, p.transforms)) for p in inner]
        if node.type == "union":
            return [Placement(p.mesh, compose(here, p.transforms))
                    for child in params.shapes for p in self._expand(child)]
        key = (node.type, node.params)
        if key not in self._meshes:
            self._meshes[key] = self._cached(node, self._boolean)
        return [Placement(self._meshes[key], here)]

    def _boolean(self, node: Shape) -> TriMesh:
        import manifold3d

        def solid(children) -> manifold3d.Manifold:
            parts = []
            for child in children:
                for p in self._expand(child):
                    base = to_manifold(p.mesh, label=child.where or child.type)
                    for t in p.transforms:
                        c, s, tx, ty, tz = t
                        matrix = [[c, -s, 0.0, tx], [s, c, 0.0, ty], [0.0, 0.0, 1.0, tz]]
                        parts.append(base.transform(matrix))
            if len(parts) == 1:
                return parts[0]
            return manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)

        params = node.params
        if node.type == "difference":
            base, minus = solid([params.base]), solid(params.minus)
            start = time.perf_counter()
            result = base - minus
        else:
            operands = [solid([child]) for child in params.shapes]
            start = time.perf_counter()
            result = operands[0]
            for other in operands[1:]:
                result = result ^ other
        mesh = from_manifold(result)
        self.timings["boolean"] += time.perf_counter() - start
        return mesh


def _has_part(node: Shape) -> bool:
    """Whether a custom build123d part is in ``node``'s tree (it has no stable cache key)."""
    if node.type == "part":
        return True
    for _, value in node.params:
        members = value if isinstance(value, tuple) else (value,)
        if any(isinstance(m, Shape) and _has_part(m) for m in members):
            return True
    return False


def _centred(mesh: TriMesh) -> TriMesh:
    """A custom part moved so its footprint is centred on the origin and its base is z = 0."""
    low, high = mesh.bounds
    shift = np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
    return TriMesh(mesh.vertices - shift, mesh.triangles)
