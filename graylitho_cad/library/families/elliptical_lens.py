"""The elliptical (anamorphic) lens: a spherical cap stretched along y, with two focal lengths.

Its top is the cap of a sphere of radius R = (a² + s²) / (2 s) over the disk of radius
a = sx / 2, stretched along y by sy / sx: at (u, v),

    z(u, v) = sqrt(R² − ρ²) − (R − s),   ρ² = u² + (v · sx / sy)²,   for ρ <= a.

Along x its radius of curvature at the vertex is R; along y it is R · (sy / sx)².
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..form import ColumnForm, half_size, segments
from ..mesh import TriMesh
from ..profiles import chord_nodes, revolved_mesh, segments_for
from ..registry import Length, Params, shape
from ..solids import Size2, lens_radius

if TYPE_CHECKING:
    from build123d import Part


def _check(p: Params) -> str | None:
    if p.sag > p.size[0] / 2:
        return f"sag={p.sag:g} must be <= size[0]/2={p.size[0] / 2:g}"
    return None


def _cap(radius: float, sag: float):
    """The cap's height at distance ρ from its axis (0 beyond its rim)."""
    return lambda r: np.maximum(np.sqrt(np.maximum(radius * radius - r * r, 0.0))
                                - (radius - sag), 0.0)


def _columns(p, u, v):
    sx, sy = p.size
    rho = np.hypot(u, v * (sx / sy))
    return np.where(rho <= sx / 2, _cap(lens_radius(sx, p.sag), p.sag)(rho), np.nan)


def elliptical_lens_mesh(*, size, sag: float, tolerance: float) -> TriMesh:
    """Closed mesh of the lens: the revolved cap of diameter sx within the tolerance, its y
    stretched by sy / sx (a stretch along y moves no point up or down, so every height stays
    within the tolerance)."""
    sx, sy = size
    half = sx / 2
    r, z = chord_nodes(_cap(lens_radius(sx, sag), sag), 0.0, half, tolerance / 2,
                       cluster_end=True)
    mesh = revolved_mesh(r, z, segments_for(r, z, tolerance))
    return TriMesh(mesh.vertices * np.array([1.0, sy / sx, 1.0]), mesh.triangles)


@shape(check=_check, mesher=elliptical_lens_mesh, lens=True,
       form=ColumnForm(half_size, lambda p: p.sag, _columns),
       triangles=lambda p, tolerance: segments(lens_radius(p.size[0], p.sag), tolerance) ** 2)
def elliptical_lens(*, size: Size2, sag: Length) -> Part:
    """Elliptical microlens: a spherical cap of diameter sx and that sag, stretched along y to
    sy (an anamorphic lens: vertex radii R along x and R (sy/sx)² along y).

    size : [sx, sy], > 0
        Diameters of the elliptical footprint along x and y, µm.
    sag : float, > 0 and <= sx/2
        Height of the vertex, µm.
    """
    from build123d import scale

    from ..solids import lens

    sx, sy = size
    return scale(lens(diameter=sx, sag=sag), by=(1.0, sy / sx, 1.0))
