"""Micro-optical elements: aspheric and cylindrical lenses, Fresnel lenses, blazed gratings,
axicons, spiral phase plates, diffusers and free-form surfaces.

One family a module: lenses and the parameters the others share in
:mod:`~graylitho_cad.library.lenses`, Fresnel lenses, axicons, gratings and spiral phase plates in
:mod:`~graylitho_cad.library.diffractive`, diffusers and expression surfaces in
:mod:`~graylitho_cad.library.freeform`; this module registers them in that order and keeps their
names importable from one place.

Heights are those of the relief: a lens's vertex is its top and its rim stands on z = 0, so the
height is h(r) = s(a) − s(r), s the sag from the vertex and a the half-aperture.
"""

from __future__ import annotations

from . import surfaces  # noqa: F401  (registers its sinusoid first, as it always has been)
from .diffractive import (
    axicon,
    axicon_angle,
    blazed_grating,
    blazed_grating_mesh,
    foldable,
    fresnel,
    fresnel_height,
    fresnel_mesh,
    fresnel_zones,
    grating_profile,
    lens_sag,
    spiral_height,
    spiral_phase_plate,
    spiral_phase_plate_mesh,
)
from .freeform import (
    DIFFUSER_MODES,
    SURFACE_VARIABLES,
    diffuser,
    diffuser_height,
    diffuser_mesh,
    diffuser_modes,
    surface,
    surface_mesh,
)
from .lenses import (
    Angle,
    Coefficients,
    Conic,
    Curvature,
    Index,
    asphere,
    asphere_mesh,
    curvature_of,
    cylindrical_lens,
    cylindrical_lens_mesh,
    profile_height,
    wave_height,
)

__all__ = ["asphere", "axicon", "blazed_grating", "cylindrical_lens", "diffuser", "fresnel",
           "spiral_phase_plate", "surface"]

#: The other names kept importable from here (helpers and parameter types of the families).
HELPERS = (Angle, Coefficients, Conic, Curvature, Index, DIFFUSER_MODES,
           SURFACE_VARIABLES, asphere_mesh, axicon_angle, blazed_grating_mesh, curvature_of,
           cylindrical_lens_mesh, diffuser_height, diffuser_mesh, diffuser_modes, foldable,
           fresnel_height, fresnel_mesh, fresnel_zones, grating_profile, lens_sag, profile_height,
           spiral_height, spiral_phase_plate_mesh, surface_mesh, wave_height)
