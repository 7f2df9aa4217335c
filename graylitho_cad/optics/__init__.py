"""What a relief does to light: thin-element scalar optics by angular-spectrum propagation.

The element is a height map h (µm) on the canvas grid; a plane wave at normal incidence leaves it
with phase 2π (n − n_medium) h / λ and unit amplitude, and is propagated by the angular spectrum
through the medium. :func:`analyse` reports the focus (axial intensity maximum, spot FWHM,
Strehl ratio against an aberration-free element of the same aperture) and, for periodic
elements, the power in each diffraction order.
"""

from .analyse import MODEL, OpticsResult, analyse
from .propagate import AngularSpectrum, transmitted_field

__all__ = ["MODEL", "AngularSpectrum", "OpticsResult", "analyse", "transmitted_field"]
