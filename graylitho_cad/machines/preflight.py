"""Pre-flight: every limit of a machine a mask breaks, found before anything is written.

The checks compare what the profile states (and only that: a limit the profile leaves out is not
checked) with the mask about to be written: its size against the frame, its bit depth and gray
levels against the machine's bits and gray range, its file format against the accepted formats,
its pixel against the objective's, and its mirroring against the optics'. All of them are
reported together, one clause each, in one :class:`~graylitho_cad.errors.MachineError`.
"""

from __future__ import annotations

from ..errors import MachineError
from .profile import MachineProfile

#: Relative tolerance on pixel sizes.
PIXEL_TOLERANCE = 1e-9


def limits_broken(profile: MachineProfile, *, rows: int, cols: int, pixel: float, bits: int,
                  gray_low: int | None = None, gray_high: int | None = None,
                  file_format: str | None = None, mirror: str | None = None) -> list[str]:
    """One sentence for each limit of ``profile`` the mask breaks (empty if none).

    Parameters
    ----------
    rows, cols : int
        Size of each image written, pixels (a field's size when the design is split).
    pixel : float, > 0
        Pixel size of the mask, µm.
    bits : int
        Bits per level of the written file.
    gray_low, gray_high : int, optional
        Lowest non-zero and highest gray level written (0, no light, is always allowed).
    file_format : str, optional
        ``tiff``, ``png``, ``bmp`` or ``gds``.
    mirror : str, optional
        The mask's ``mirror`` (none, x, y).

    >>> from graylitho_cad.machines.profile import load_machine
    >>> limits_broken(load_machine("smartprint-uv-x10"), rows=1080, cols=1920, pixel=0.5, bits=8)
    []
    """
    broken = []
    if profile.frame is not None:
        fcols, frows = profile.frame
        if cols > fcols or rows > frows:
            broken.append(f"the mask is {cols} x {rows} px, larger than the {fcols} x {frows} px "
                          f"frame (split it into exposure fields: fields: {{overlap: ...}})")
    if profile.pixel is not None and abs(pixel - profile.pixel) > PIXEL_TOLERANCE * profile.pixel:
        broken.append(f"the pixel is {pixel:g} µm, not the {profile.pixel:g} µm of objective "
                      f"{profile.objective}")
    if profile.bits is not None and bits > profile.bits:
        broken.append(f"the mask has {bits}-bit levels, the machine takes {profile.bits}-bit")
    if profile.gray_range is not None:
        low, high = profile.gray_range
        if gray_high is not None and gray_high > high:
            broken.append(f"gray level {gray_high} is above the machine's highest level {high}")
        if gray_low is not None and 0 < gray_low < low:
            broken.append(f"gray level {gray_low} is below the machine's lowest level {low}")
    if profile.formats is not None and file_format is not None \
            and file_format not in profile.formats:
        broken.append(f"the format {file_format} is not accepted (it takes "
                      f"{', '.join(profile.formats)})")
    if profile.mirror is not None and mirror is not None and mirror != profile.mirror:
        broken.append(f"the mask is mirrored {mirror!r}, the machine's optics need "
                      f"mirror: {profile.mirror}")
    return broken


def check_limits(profile: MachineProfile, *, what: str = "the mask", **mask) -> None:
    """Raise one :class:`MachineError` listing every limit broken (see :func:`limits_broken`)."""
    broken = limits_broken(profile, **mask)
    if broken:
        count = "a limit" if len(broken) == 1 else f"{len(broken)} limits"
        raise MachineError(f"{what} breaks {count} of {profile.label()}: " + "; ".join(broken)
                           + "; nothing was written")
