"""Arrays: the same shape on a square or hex grid. The scene places instances without fusing
them (the height map's maximum is their union)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field

from .node import Shape
from .registry import REGISTRY, Length, Length0, Params, shape
from .solids import _check_lens

if TYPE_CHECKING:
    from build123d import Part


def _pair(value: object) -> object:
    return (value, value) if isinstance(value, (int, float, str)) else value


#: Centre-to-centre spacing [px, py] (one number for both), µm.
Pitch = Annotated[tuple[Length, Length], BeforeValidator(_pair)]
#: Number of instances [nx, ny] (one number for both), each >= 1.
Count = Annotated[tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]],
                  BeforeValidator(_pair)]
Packing = Literal["square", "hex"]


class LensSpec(Params):
    """A lens of a lens array: diameter and sag, µm."""

    diameter: Length
    sag: Length


def grid_positions(*, pitch: tuple[float, float], count: tuple[int, int],
                   packing: str = "square") -> np.ndarray:
    """(n, 2) centres, row j counted from −y, rows in order; their bounding box is centred on 0.

    ``hex`` shifts odd rows by +px/2.

    >>> grid_positions(pitch=(10, 10), count=(2, 2), packing="hex").tolist()
    [[-7.5, -5.0], [2.5, -5.0], [-2.5, 5.0], [7.5, 5.0]]
    """
    (px, py), (nx, ny) = pitch, count
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    x = i * px + (j % 2) * (px / 2 if packing == "hex" else 0.0)
    y = j * py
    points = np.column_stack([x.ravel(), y.ravel()]).astype(np.float64)
    return points - (points.min(axis=0) + points.max(axis=0)) / 2


def lens_types() -> list[str]:
    """The shapes a lens array takes as its lens (those registered with ``lens=True``)."""
    return [name for name, spec in REGISTRY.items() if spec.lens]


def _check_lens_array(p: Params) -> str | None:
    if isinstance(p.lens, Shape):
        if not p.lens.spec.lens:
            return (f"lens: a lens array takes a lens ({', '.join(lens_types())}), not a "
                    f"{p.lens.type}; use array for other shapes")
        return None
    problem = _check_lens(p.lens)
    return f"lens.{problem}" if problem else None


def jitter_offsets(n: int, *, jitter: float, seed: int) -> np.ndarray:
    """(n, 2) displacements of the members of a jittered array, µm: uniform over a disk of
    radius ``jitter``, from PCG64's raw 64-bit stream of ``seed`` (the same on every machine and
    numpy version).

    >>> bool(np.all(np.hypot(*jitter_offsets(100, jitter=2.0, seed=1).T) <= 2.0))
    True
    """
    raw = np.random.PCG64(seed).random_raw(2 * n)
    u = (raw >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
    radius, angle = jitter * np.sqrt(u[:n]), 2 * np.pi * u[n:]
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


def lens_positions(p: Params | _Jittered) -> np.ndarray:
    """Centres of a lens array's lenses, jittered when asked, µm."""
    positions = grid_positions(pitch=p.pitch, count=p.count, packing=p.packing)
    if p.jitter:
        positions = positions + jitter_offsets(len(positions), jitter=p.jitter, seed=p.seed)
    return positions


def lens_of(p: Params) -> Shape:
    """The member of a lens array: a lens shape given with its type, or the classic
    ``{diameter, sag}`` spherical lens."""
    if isinstance(p.lens, Shape):
        return p.lens
    return Shape.of("lens", diameter=p.lens.diameter, sag=p.lens.sag)


@shape(kind="array", check=_check_lens_array, members=lambda p: [lens_of(p)],
       positions=lens_positions)
def lens_array(*, lens: LensSpec | Shape, pitch: Pitch, count: Count,
               packing: Packing = "square", jitter: Length0 = 0.0,
               seed: Annotated[int, Field(ge=0)] = 0) -> Part:
    """Microlens array: lenses on a grid whose bounding box of centres is centred on `at`.

    lens : {diameter, sag} or shape
        A spherical lens, µm (0 < sag <= diameter/2), or any lens shape with its type (lens,
        asphere, cylindrical_lens, fresnel, axicon); its own `at` offsets it from each grid
        point. Lenses wider than the pitch are clipped to their cell: the relief is the highest
        lens at each point, which for equal lenses is the one whose centre is nearest (100 %
        fill factor, square or hexagonal cells).
    jitter : float, >= 0
        Each lens moved from its grid point by up to this distance, uniformly over a disk, µm;
        0 keeps the grid.
    seed : int, >= 0
        Seed of the jitter: the same seed moves the lenses the same way on every machine.
    pitch : [px, py] or float, > 0
        Centre-to-centre spacing, µm.
    count : [nx, ny] or int, >= 1
        Lenses along x and y.
    packing : square or hex
        hex shifts odd rows (counted from −y) by +px/2.
    """
    from .build import build_part
    from .solids import lens as make_lens

    member = build_part(lens) if isinstance(lens, Shape) else \
        make_lens(diameter=lens.diameter, sag=lens.sag)
    return _placed_copies(member, lens_positions(_Jittered(pitch, count, packing, jitter, seed)))


def _grid_of(p: Params) -> np.ndarray:
    return grid_positions(pitch=p.pitch, count=p.count, packing=p.packing)


@shape(kind="array", members=lambda p: [p.of], positions=_grid_of)
def array(*, of: Shape, pitch: Pitch, count: Count, packing: Packing = "square") -> Part:
    """Any shape tiled on a grid whose bounding box of centres is centred on `at`.

    of : shape
        The tile; its own `at` offsets it from each grid point.
    pitch : [px, py] or float, > 0
        µm.
    count : [nx, ny] or int, >= 1
        Tiles along x and y.
    packing : square or hex
        hex shifts odd rows (counted from −y) by +px/2.
    """
    from .build import build_part

    return _placed_copies(build_part(of), grid_positions(pitch=pitch, count=count,
                                                         packing=packing))


class _Jittered:
    def __init__(self, pitch, count, packing, jitter, seed) -> None:
        self.pitch, self.count, self.packing, self.jitter, self.seed = \
            pitch, count, packing, jitter, seed


def _placed_copies(part, positions: np.ndarray):
    from build123d import Compound, Pos

    return Compound([Pos(float(x), float(y), 0) * part for x, y in positions])
