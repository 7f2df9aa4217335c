"""The optics report of one relief: focus, spot, Strehl ratio and diffraction orders."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import UsageError
from .propagate import AngularSpectrum, default_padding, transmitted_field

#: What the numbers assume, stated in every report.
MODEL = ("thin element, scalar: a unit plane wave at normal incidence leaves the element with "
         "phase 2π (n − n_medium) h / λ and is propagated by the angular spectrum (evanescent "
         "waves dropped); it stops holding for features near the wavelength, steep walls and "
         "high numerical apertures")
#: Planes of the coarse scan along z, and of the refinement around its maximum.
Z_STEPS, Z_REFINE = 60, 21
#: An axial maximum this many times the incident intensity is a focus.
FOCUS_GAIN = 10.0
#: Orders reported, along the grating vector.
ORDERS = (-2, -1, 0, 1, 2)
#: The strongest spatial frequency at least 3 bins from zero (at least 3 periods across the
#: canvas) holds at least this fraction of the power beyond 2 bins from zero (3 x 3 bins about
#: it) for the element to count as periodic.
PERIODIC_FRACTION = 0.1


@dataclass
class OpticsResult:
    """A relief's optics: the report (plain JSON data) and the curves behind it."""

    report: dict
    axial_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    axial_peak: np.ndarray = field(default_factory=lambda: np.zeros(0))
    focal_plane: np.ndarray | None = None  # intensity around the focus
    focal_extent: tuple[float, float, float, float] | None = None  # x0, x1, y0, y1, µm


def analyse(heights: np.ndarray, *, pixel: float, wavelength: float, index: float,
            medium: float = 1.0, z_range: tuple[float, float] | None = None,
            padding: int | None = None, aperture: np.ndarray | None = None) -> OpticsResult:
    """Propagate the element's field and report its focus and orders.

    Parameters
    ----------
    heights : 2-D ndarray
        The element's relief, µm, row 0 at the top.
    pixel, wavelength : float, > 0
        µm.
    index, medium : float
        Refractive indices of the element and of the medium after it (n > n_medium >= 1).
    z_range : (z0, z1), optional
        Distances scanned for the focus, µm; default λ to 4 times the canvas's larger side.
    padding : int, optional
        Pixels of zeros on each side; default half the canvas's larger side.
    aperture : bool ndarray, optional
        Where the element is (for the ideal element of the Strehl ratio); default h > 0.

    Returns
    -------
    OpticsResult
        ``report`` has ``focal_length_um`` (None unless the axial maximum is a focus inside
        the range), ``spot_fwhm_um``, ``strehl``, ``orders`` (None unless periodic) and
        ``sampling``.
    """
    heights = np.asarray(heights, np.float64)
    if not index > medium >= 1.0:
        raise UsageError(f"the element's index {index:g} must exceed the medium's {medium:g} "
                         f"(>= 1)")
    if heights.ndim != 2 or min(heights.shape) < 4:
        raise UsageError(f"the relief must be an image of at least 4 x 4 px, not "
                         f"{' x '.join(map(str, heights.shape))}")
    rows, cols = heights.shape
    padding = default_padding(heights.shape) if padding is None else padding
    if z_range is None:
        z_range = (wavelength, 4 * max(rows, cols) * pixel)
    z0, z1 = z_range
    if not 0 < z0 < z1:
        raise UsageError(f"the z range {z0:g}..{z1:g} µm must satisfy 0 < z0 < z1")
    field0 = transmitted_field(heights, wavelength=wavelength, index=index, medium=medium)
    phase_step = _phase_step(heights, wavelength, index, medium)
    report: dict = {"model": MODEL}
    orders, period = _orders(field0, pixel)
    propagator = AngularSpectrum(field0, pixel=pixel, wavelength=wavelength, medium=medium,
                                 padding=padding)
    zs = np.linspace(z0, z1, Z_STEPS)
    peaks = np.array([propagator.peak(z)[0] for z in zs])
    best = int(np.argmax(peaks))
    focal = None
    fine_step = zs[1] - zs[0]
    result = OpticsResult(report=report, axial_z=zs, axial_peak=peaks)
    if 0 < best < len(zs) - 1 and peaks[best] >= FOCUS_GAIN:
        fine = np.linspace(zs[best - 1], zs[best + 1], Z_REFINE)
        fine_peaks = np.array([propagator.peak(z)[0] for z in fine])
        k = int(np.argmax(fine_peaks))
        focal, fine_step = float(fine[k]), float(fine[1] - fine[0])
        _, row, col = propagator.peak(focal)
        intensity, frow, fcol = propagator.subpixel_peak(focal)
        order = np.argsort(np.concatenate([zs, fine]))
        result.axial_z = np.concatenate([zs, fine])[order]
        result.axial_peak = np.concatenate([peaks, fine_peaks])[order]
        plane = np.abs(propagator.plane(focal, crop=False)) ** 2
        r, c = row + padding, col + padding
        fwhm_x = _fwhm(plane[r, :], c) * pixel
        fwhm_y = _fwhm(plane[:, c], r) * pixel
        x, y = (fcol + 0.5) * pixel, (rows - frow - 0.5) * pixel
        apert = (heights > 0) if aperture is None else np.asarray(aperture, bool)
        strehl = _strehl(field0, apert, frow, fcol, focal, float(zs[1] - zs[0]), pixel=pixel,
                         wavelength=wavelength, medium=medium, padding=padding)
        half = max(8, int(round(3 * max(fwhm_x, fwhm_y, pixel) / pixel)))
        result.focal_plane = plane[max(r - half, 0):r + half + 1, max(c - half, 0):c + half + 1]
        x0 = (max(c - half, 0) - padding) * pixel
        y1 = (rows - (max(r - half, 0) - padding)) * pixel
        result.focal_extent = (x0, x0 + result.focal_plane.shape[1] * pixel,
                               y1 - result.focal_plane.shape[0] * pixel, y1)
        report.update({
            "focal_length_um": focal,
            "focus_xy_um": [x, y],
            "peak_intensity": intensity,
            "spot_fwhm_um": None if fwhm_x is None or fwhm_y is None else (fwhm_x + fwhm_y) / 2,
            "spot_fwhm_xy_um": [fwhm_x, fwhm_y],
            "strehl": strehl,
        })
    else:
        report.update({"focal_length_um": None, "focus_xy_um": None,
                       "peak_intensity": float(peaks[best]), "spot_fwhm_um": None,
                       "spot_fwhm_xy_um": None, "strehl": None})
    report["orders"] = orders
    report["grating_period_um"] = period
    report["sampling"] = {
        "pixel_um": pixel, "canvas_px": [rows, cols], "padding_px": padding,
        "padded_px": [rows + 2 * padding, cols + 2 * padding],
        "z_range_um": [z0, z1], "z_steps": Z_STEPS, "z_step_um": float(zs[1] - zs[0]),
        "z_refined_step_um": fine_step if focal is not None else None,
        "largest_phase_step_rad": phase_step,
    }
    return result


def _phase_step(heights, wavelength, index, medium) -> float:
    """Largest phase difference between neighbouring pixels, radians (walls included): above π
    the pixel does not resolve the phase."""
    scale = 2 * np.pi * (index - medium) / wavelength
    steps = [np.abs(np.diff(heights, axis=a)).max(initial=0.0) for a in (0, 1)]
    return float(scale * max(steps))


def _fwhm(profile: np.ndarray, at: int) -> float | None:
    """Full width at half maximum of the peak at ``at``, pixels (linear interpolation)."""
    half = profile[at] / 2
    left = at
    while left > 0 and profile[left] > half:
        left -= 1
    right = at
    while right < len(profile) - 1 and profile[right] > half:
        right += 1
    if profile[left] > half or profile[right] > half:
        return None
    a = left + (half - profile[left]) / (profile[left + 1] - profile[left])
    b = right - 1 + (profile[right - 1] - half) / (profile[right - 1] - profile[right])
    return float(b - a)


def _strehl(field0, aperture, row, col, focal, step, *, pixel, wavelength, medium,
            padding) -> float | None:
    """Strehl ratio of the part of the aperture under the focus, stopped at its edge: the
    largest intensity on the axis through the focus of that part of the element's field, over
    that of the aberration-free element there, the converging spherical wave
    exp(−i k (√(ρ² + f²) − f)) centred on the focus. Each maximum is searched 10 coarse steps
    either side of f, then refined."""
    from scipy import ndimage

    rows, cols = aperture.shape
    labels, _ = ndimage.label(aperture)
    r, c = min(max(round(row), 0), rows - 1), min(max(round(col), 0), cols - 1)
    if not labels[r, c]:
        return None
    part = labels == labels[r, c]
    yy, xx = np.mgrid[0:rows, 0:cols]
    rho2 = ((xx - col) ** 2 + (yy - row) ** 2) * pixel * pixel
    k = 2 * np.pi * medium / wavelength
    ideal = np.where(part, np.exp(-1j * k * (np.sqrt(rho2 + focal * focal) - focal)), 0.0)
    peaks = []
    for stopped in (np.where(part, field0, 0.0), ideal):
        prop = AngularSpectrum(stopped, pixel=pixel, wavelength=wavelength, medium=medium,
                               padding=padding)

        def intensity(z: float, prop=prop) -> float:
            return abs(prop.value(z, row, col)) ** 2

        coarse = [z for z in focal + step * np.arange(-10, 11) if z > 0]
        best = max(coarse, key=intensity)
        peaks.append(max(intensity(z) for z in np.linspace(best - step, best + step, Z_REFINE)
                         if z > 0))
    return peaks[0] / peaks[1]


def _orders(field0: np.ndarray, pixel: float):
    """Fraction of the transmitted power in orders −2..2 along the grating vector (the
    strongest non-zero spatial frequency, taken as order +1), and the period, µm; (None, None)
    when the element is not periodic."""
    power = np.abs(np.fft.fft2(field0)) ** 2
    total = power.sum()
    rows, cols = power.shape
    fr_all = np.fft.fftfreq(rows, 1.0 / rows).round().astype(int)[:, None]
    fc_all = np.fft.fftfreq(cols, 1.0 / cols).round().astype(int)[None, :]
    reach = np.maximum(np.abs(fr_all), np.abs(fc_all))
    beyond = np.where(reach >= 3, power, 0.0)
    if beyond.sum() <= 1e-9 * total:
        return None, None
    flat = int(np.argmax(beyond))
    pr, pc = divmod(flat, cols)
    fr, fc = int(fr_all[pr, 0]), int(fc_all[0, pc])

    def window(ir: int, ic: int) -> float:
        rr = np.arange(ir - 1, ir + 2) % rows
        cc = np.arange(ic - 1, ic + 2) % cols
        return float(power[np.ix_(rr, cc)].sum())

    if window(fr, fc) < PERIODIC_FRACTION * np.where(reach >= 2, power, 0.0).sum():
        return None, None
    out: dict[str, float | None] = {}
    for m in ORDERS:
        ir, ic = m * fr, m * fc
        if abs(ir) > rows // 2 or abs(ic) > cols // 2:
            out[str(m)] = None
            continue
        fraction = window(ir, ic) / total
        out[str(m)] = fraction if fraction > 1e-12 else 0.0
    frequency = math.hypot(fr / (rows * pixel), fc / (cols * pixel))
    return out, 1.0 / frequency
