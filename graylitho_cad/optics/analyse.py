"""The optics report of one relief: focus, spot, Strehl ratio and diffraction orders."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import UsageError
from .propagate import (
    AXIAL_PHASE,
    PLANE_BYTES,
    AngularSpectrum,
    brightest_of,
    default_padding,
    transmitted_field,
    uphill,
)

#: What the numbers assume, stated in every report.
MODEL = ("thin element, scalar: a unit plane wave at normal incidence leaves the element with "
         "phase 2π (n − n_medium) h / λ and is propagated by the angular spectrum (evanescent "
         "waves dropped); it stops holding for features near the wavelength, steep walls and "
         "high numerical apertures")
#: Planes of the scan for a bright point when the element has no converging curvature.
SCAN_PLANES = 8
#: Axial samples a wavelength (the finest axial structure is about λ / (1 − cos θ) >= λ / 2).
AXIAL_SAMPLES = 4
#: The golden-section search for the axial maximum stops at this fraction of the sample spacing.
GOLDEN_TOLERANCE = 1e-2
#: The default range reaches this multiple of the paraxial focus.
PARAXIAL_REACH = 2.5
#: A paraxial focus beyond this many canvas sides is no converging curvature (a flat phase, to
#: rounding).
PARAXIAL_LIMIT = 100
#: How to ask for less, in a refusal of :func:`check_budget`.
HINT = "give a smaller padding, a part of the relief, a coarser pixel or a shorter z_range"
#: Largest estimated memory of an analysis, bytes.
MAX_BYTES = 4 * 2 ** 30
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

    The focus is searched on one line parallel to the axis: through the stationary point of the
    element's converging phase (a lens's vertex), or, without one, through the brightest pixel
    of a few planes. Its intensity is sampled a quarter wavelength apart (from the angular
    spectrum binned by k_z, one pass over the spectrum), the largest sample refined by
    golden-section search; the plane there gives the spot, the focus between pixel centres and
    the line through it, searched again. A focus brighter elsewhere in that plane moves the line
    there once.

    Parameters
    ----------
    heights : 2-D ndarray
        The element's relief, µm, row 0 at the top.
    pixel, wavelength : float, > 0
        µm.
    index, medium : float
        Refractive indices of the element and of the medium after it (n > n_medium >= 1).
    z_range : (z0, z1), optional
        Distances searched for the focus, µm; default λ to 2.5 times the paraxial focus of the
        element's phase curvature (without a converging curvature, 4 times the canvas's larger
        side).
    padding : int, optional
        Pixels of zeros on each side; default half the canvas's larger side.
    aperture : bool ndarray, optional
        Where the element is (for the ideal element of the Strehl ratio); default h > 0.

    Returns
    -------
    OpticsResult
        ``report`` has ``focal_length_um`` (None unless the axial maximum is a focus inside
        the range), ``spot_fwhm_um``, ``strehl``, ``orders`` (None unless periodic),
        ``paraxial_focus_um``, ``note`` (why there is no focus, when the intensity still rises
        at an end of the range) and ``sampling``.
    """
    from .propagate import load_kernels_in_background

    heights = np.asarray(heights, np.float64)
    if not index > medium >= 1.0:
        raise UsageError(f"the element's index {index:g} must exceed the medium's {medium:g} "
                         f"(>= 1)")
    if heights.ndim != 2 or min(heights.shape) < 4:
        raise UsageError(f"the relief must be an image of at least 4 x 4 px, not "
                         f"{' x '.join(map(str, heights.shape))}")
    load_kernels_in_background()  # beside the relief's passes and transforms below
    rows, cols = heights.shape
    padding = default_padding(heights.shape) if padding is None else padding
    paraxial, axis = _paraxial(heights, pixel=pixel, wavelength=wavelength, index=index,
                               medium=medium)
    if z_range is None:
        far = PARAXIAL_REACH * paraxial if paraxial else 4 * max(rows, cols) * pixel
        z_range = (wavelength, max(far, 2 * wavelength))
    z0, z1 = z_range
    if not 0 < z0 < z1:
        raise UsageError(f"the z range {z0:g}..{z1:g} µm must satisfy 0 < z0 < z1")
    check_budget(heights.shape, padding=padding, z_max=z1, wavelength=wavelength,
                 medium=medium)
    field0 = transmitted_field(heights, wavelength=wavelength, index=index, medium=medium)
    phase_step = _phase_step(heights, wavelength, index, medium)
    report: dict = {"model": MODEL}
    orders, period = _orders(field0, pixel)
    propagator = AngularSpectrum(field0, pixel=pixel, wavelength=wavelength, medium=medium,
                                 padding=padding)
    step = wavelength / medium / AXIAL_SAMPLES
    if axis is None:  # no vertex: the brightest pixel of a few planes
        scans = [propagator.peak(z) for z in np.linspace(z0, z1, SCAN_PLANES + 2)[1:-1]]
        _, r, c = max(scans, key=lambda s: s[0])
        axis = (float(r), float(c))
    search = _Search(propagator, z0, z1, step)
    z, value, zs, curve = search.along(*axis)
    result = OpticsResult(report=report, axial_z=zs, axial_peak=curve)
    focal, note = None, _note(zs, curve, value, z0, z1, paraxial=paraxial)
    if note is None:
        plane = propagator.plane(z, crop=False)
        near = (int(round(axis[0])) + padding, int(round(axis[1])) + padding)  # padded grid
        near = (min(max(near[0], 0), plane.shape[0] - 1), min(max(near[1], 0),
                                                            plane.shape[1] - 1))
        local = uphill(plane, *near)
        top, flat = brightest_of(plane)
        if top > MOVE_FACTOR * abs(complex(plane[local])) ** 2:  # brighter elsewhere: go there
            local = divmod(flat, plane.shape[1])
        _, frow, fcol = propagator.subpixel_peak(z, plane, near=local, exact=False)
        moved = max(abs(frow - axis[0]), abs(fcol - axis[1])) > SAME_LINE
        if moved:
            z, value, zs, curve = search.along(frow, fcol)
            result.axial_z, result.axial_peak = zs, curve
            note = _note(zs, curve, value, z0, z1, paraxial=paraxial)
        if note is None:
            focal = z
            intensity = value
            r = min(max(int(round(frow)) + padding, 0), plane.shape[0] - 1)
            c = min(max(int(round(fcol)) + padding, 0), plane.shape[1] - 1)
            r, c = uphill(plane, r, c, steps=2)
            fwhm_x, fwhm_y = _spot(plane, r, c, pixel)
            if fwhm_x and fwhm_y and abs(focal - search.first) > \
                    REPLANE * ((fwhm_x + fwhm_y) / 2) ** 2 / (0.26 * wavelength / medium):
                plane = propagator.plane(focal, crop=False)  # the first plane is too far
                r, c = uphill(plane, r, c, steps=2)
                fwhm_x, fwhm_y = _spot(plane, r, c, pixel)
            x, y = (fcol + 0.5) * pixel, (rows - frow - 0.5) * pixel
            apert = (heights > 0) if aperture is None else np.asarray(aperture, bool)
            strehl = _strehl(field0, apert, frow, fcol, focal, (z1 - z0) / 6, pixel=pixel,
                             wavelength=wavelength, medium=medium, padding=padding)
            half = max(8, int(round(3 * max(fwhm_x or 0, fwhm_y or 0, pixel) / pixel)))
            top_row, left = max(r - half, 0), max(c - half, 0)
            crop = plane[top_row:r + half + 1, left:c + half + 1].astype(np.complex128)
            result.focal_plane = np.abs(crop) ** 2
            x0 = (left - padding) * pixel
            y1 = (rows - (top_row - padding)) * pixel
            result.focal_extent = (x0, x0 + result.focal_plane.shape[1] * pixel,
                                   y1 - result.focal_plane.shape[0] * pixel, y1)
            report.update({
                "focal_length_um": focal,
                "focus_xy_um": [x, y],
                "peak_intensity": intensity,
                "spot_fwhm_um": None if fwhm_x is None or fwhm_y is None
                else (fwhm_x + fwhm_y) / 2,
                "spot_fwhm_xy_um": [fwhm_x, fwhm_y],
                "strehl": strehl,
            })
    if focal is None:
        report.update({"focal_length_um": None, "focus_xy_um": None,
                       "peak_intensity": float(max(curve.max(initial=0.0), value)),
                       "spot_fwhm_um": None, "spot_fwhm_xy_um": None, "strehl": None})
    report["paraxial_focus_um"] = paraxial
    report["note"] = note
    report["orders"] = orders
    report["grating_period_um"] = period
    report["sampling"] = {
        "pixel_um": pixel, "canvas_px": [rows, cols], "padding_px": padding,
        "padded_px": [rows + 2 * padding, cols + 2 * padding],
        "z_range_um": [z0, z1], "z_steps": int(len(zs)),
        "z_step_um": float(np.median(np.diff(zs))) if len(zs) > 1 else None,
        "z_refined_step_um": step * GOLDEN_TOLERANCE if focal is not None else None,
        "largest_phase_step_rad": phase_step,
    }
    result.axial_z, result.axial_peak = _decimate(result.axial_z, result.axial_peak)
    return result


#: A focus within this many pixels of the line searched lies on it (no second search).
SAME_LINE = 0.1
#: A pixel of the focal plane this many times brighter than the focus found moves the axis there.
MOVE_FACTOR = 1.1
#: Axial samples kept for the plot (the largest of each run of samples).
PLOT_SAMPLES = 2000


#: The spot is measured again in the plane of the focus when the first plane lies further from
#: it than this fraction of the depth of focus λ / NA² (NA from the spot, FWHM 0.51 λ / NA).
REPLANE = 0.1


def _spot(plane, r, c, pixel):
    """FWHM along x and y, µm, through pixel (r, c) of a plane (None where not found)."""
    fwhm_x = _fwhm(np.abs(plane[r, :].astype(np.complex128)) ** 2, c)
    fwhm_y = _fwhm(np.abs(plane[:, c].astype(np.complex128)) ** 2, r)
    return (None if fwhm_x is None else fwhm_x * pixel,
            None if fwhm_y is None else fwhm_y * pixel)


class _Search:
    """The axial maximum over [z0, z1] on lines through given points of the canvas."""

    def __init__(self, propagator: AngularSpectrum, z0: float, z1: float, step: float):
        self.propagator, self.z0, self.z1, self.step = propagator, z0, z1, step
        self.first: float | None = None

    def along(self, row: float, col: float):
        """(z of the maximum, its intensity, sampled z, sampled intensity)."""
        axial = self.propagator.axial(row, col, self.z1)
        zs, curve = axial.samples(self.z0, self.z1, self.step)
        best = int(np.argmax(curve))
        if 0 < best < len(zs) - 1:
            z, value = axial.maximum(float(zs[best - 1]), float(zs[best + 1]),
                                     self.step * GOLDEN_TOLERANCE)
            if value < curve[best]:
                z, value = float(zs[best]), float(curve[best])
        else:
            z, value = float(zs[best]), float(curve[best])
        if self.first is None:
            self.first = z
        return z, value, zs, curve


def _note(zs, curve, value, z0, z1, *, paraxial) -> str | None:
    """Why the axial maximum is no focus (None when it is one): too faint, or at an end of the
    range, or the intensity still rising towards an end beyond which the paraxial focus lies
    (the maximum inside is then a side lobe of the focus outside)."""
    best = int(np.argmax(curve))
    if value < FOCUS_GAIN:
        return (f"the axial intensity reaches {value:.3g} times the incident, less than the "
                f"{FOCUS_GAIN:g} of a focus")
    rising_end = len(curve) > 1 and curve[-1] > curve[-2]
    rising_start = len(curve) > 1 and curve[0] > curve[1]
    if best == len(zs) - 1 or (rising_end and paraxial is not None and paraxial > z1):
        return (f"the intensity still rises at the end of the range (z = {z1:.4g} µm); give "
                f"z_range")
    if best == 0 or (rising_start and paraxial is not None and paraxial < z0):
        return (f"the intensity still rises towards the start of the range (z = {z0:.4g} µm); "
                f"give z_range")
    return None


def _decimate(zs: np.ndarray, curve: np.ndarray):
    """At most about :data:`PLOT_SAMPLES` points of the axial curve: the brightest of each run."""
    run = int(math.ceil(len(zs) / PLOT_SAMPLES))
    if run <= 1:
        return zs, curve
    count = len(zs) // run * run
    blocks = curve[:count].reshape(-1, run)
    pick = np.argmax(blocks, axis=1) + np.arange(0, count, run)
    return zs[pick], curve[pick]


def check_budget(shape: tuple[int, int], *, padding: int, z_max: float, wavelength: float,
                 medium: float, hint: str = HINT) -> None:
    """Refuse, before any work, an analysis whose estimated memory exceeds :data:`MAX_BYTES`:
    the padded spectrum and a plane (complex64), the canvas's field, relief and orders, and the
    binned axial spectrum and its samples up to ``z_max``."""
    if padding < 0:
        raise UsageError(f"padding={padding} must be >= 0 pixels")
    rows, cols = shape
    padded = (rows + 2 * padding) * (cols + 2 * padding)
    k = 2 * math.pi * medium / wavelength
    bins = k * z_max / AXIAL_PHASE
    samples = 2 * math.pi * z_max * AXIAL_SAMPLES * medium / (AXIAL_PHASE * wavelength)
    need = PLANE_BYTES * padded + 8 * padded + 64 * rows * cols + 16 * 10 * bins + 32 * samples
    if need > MAX_BYTES:
        raise UsageError(
            f"the optics of a {cols} x {rows} px canvas padded by {padding} px on each side"
            f"{f' searched to z = {z_max:.4g} µm' if bins * 160 > MAX_BYTES / 4 else ''} "
            f"needs about {need / 2 ** 30:.3g} GiB, more than the {MAX_BYTES / 2 ** 30:g} GiB "
            f"an analysis may use; {hint}")


def _paraxial(heights, *, pixel, wavelength, index, medium):
    """(paraxial focus, µm, and the (row, col) of the vertex it is taken at), or (None, None)
    without a converging phase.

    The vertex is first the pixel of least slope among those where the phase curves towards a
    focus (negative Laplacian of the heights, its neighbours inside the element and no wall of
    π / 2 or more between them). A paraboloid h = a + b x + c y + d (x² + y²) is then fitted by
    least squares to the element's pixels within :data:`FIT_REACHES` px of it (those joined to
    it without such a wall), and the reach whose fit leaves the smallest residual relative to
    its sag is taken: the smallest reach for a smooth surface, a wider one where the heights
    are quantised (a gray mask's relief is flat over its top few pixels). Its vertex is the
    paraboloid's, and f = n_medium / ((n − n_medium) |∇²h| / 2) with ∇²h = 4 d (a thin lens's
    phase −k ρ² / (2 f))."""
    from .propagate import _run

    h = np.ascontiguousarray(heights, np.float64)
    wall = np.pi / 2 / (2 * np.pi * (index - medium) / wavelength)
    found = _run(_least_slope, h.shape[0], h, wall)
    slope, r, c = min(found, key=lambda f: f[0])  # the first band of equals
    if not math.isfinite(slope):
        return None, None
    fit = _paraboloid(h, wall, r, c)
    if fit is None:
        return None, None
    laplacian, (vr, vc) = fit
    curvature = laplacian / (pixel * pixel)
    focus = medium / ((index - medium) * -curvature / 2)
    if focus > PARAXIAL_LIMIT * max(h.shape) * pixel:  # flat to rounding: no lens
        return None, None
    return focus, (vr, vc)


def _least_slope(h, wall, r0, r1):
    """Over rows [r0, r1) of the interior of ``h``: the pixel of least slope² among those where
    the surface curves down (negative Laplacian, times pixel²), its four neighbours and itself
    above 0 and no step between them of ``wall`` or more; (slope², row, col), slope² inf when
    there is none; the first in row-major order of equals."""
    rows, cols = h.shape
    i0, i1 = max(r0, 1), min(r1, rows - 1)
    if i1 <= i0 or cols < 3:
        return math.inf, -1, -1
    centre = h[i0:i1, 1:-1]
    up, down = h[i0 - 1:i1 - 1, 1:-1], h[i0 + 1:i1 + 1, 1:-1]
    left, right = h[i0:i1, :-2], h[i0:i1, 2:]
    ok = (centre > 0) & (up > 0) & (down > 0) & (left > 0) & (right > 0)
    for side in (up, down, left, right):
        ok &= np.abs(side - centre) < wall
    ok &= up + down + left + right - 4 * centre < 0
    if not ok.any():
        return math.inf, -1, -1
    slope = np.where(ok, (down - up) ** 2 + (right - left) ** 2, math.inf)
    r, c = divmod(int(np.argmin(slope)), slope.shape[1])
    return float(slope[r, c]), i0 + r, 1 + c


#: Reaches (px) of the paraboloid fitted about the vertex in :func:`_paraxial`.
FIT_REACHES = (2, 3, 4, 6, 8, 12, 16, 24, 32)


def _paraboloid(h: np.ndarray, wall: float, row: int, col: int):
    """(Laplacian ∇²h times pixel², (row, col) of the vertex) of the best paraboloid about
    (row, col), or None when no reach curves down (see :func:`_paraxial`)."""
    rows, cols = h.shape
    reach = FIT_REACHES[-1]
    r0, r1 = max(row - reach, 0), min(row + reach + 1, rows)
    c0, c1 = max(col - reach, 0), min(col + reach + 1, cols)
    sub = h[r0:r1, c0:c1]
    # The element's pixels joined to the vertex without a wall: steps below `wall` only.
    smooth = sub > 0
    joined = np.zeros_like(smooth)
    joined[row - r0, col - c0] = True
    steps_y = np.abs(np.diff(sub, axis=0)) < wall
    steps_x = np.abs(np.diff(sub, axis=1)) < wall
    while True:  # grow through smooth neighbours (small windows: a few dozen passes)
        grown = joined.copy()
        grown[1:] |= joined[:-1] & steps_y
        grown[:-1] |= joined[1:] & steps_y
        grown[:, 1:] |= joined[:, :-1] & steps_x
        grown[:, :-1] |= joined[:, 1:] & steps_x
        grown &= smooth
        if (grown == joined).all():
            break
        joined = grown
    dy, dx = np.mgrid[r0 - row:r1 - row, c0 - col:c1 - col].astype(np.float64)
    best = None
    for reach in FIT_REACHES:
        use = joined & (dx * dx + dy * dy <= reach * reach)
        if use.sum() < 9:
            continue
        x, y, z = dx[use], dy[use], sub[use]
        design = np.column_stack([np.ones_like(x), x, y, x * x + y * y])
        coef, *_ = np.linalg.lstsq(design, z, rcond=None)
        d = coef[3]
        if not d < 0:
            continue
        sag = -d * reach * reach
        residual = float(np.sqrt(np.mean((design @ coef - z) ** 2)))
        relative = residual / sag
        if best is None or relative < best[0] * (1 - 1e-9):
            best = (relative, 4 * d, (row - coef[2] / (2 * d), col - coef[1] / (2 * d)))
    if best is None:
        return None
    return best[1], (float(np.clip(best[2][0], 0, rows - 1)),
                     float(np.clip(best[2][1], 0, cols - 1)))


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


def _strehl(field0, aperture, row, col, focal, reach, *, pixel, wavelength, medium,
            padding) -> float | None:
    """Strehl ratio of the part of the aperture under the focus, stopped at its edge: the
    largest intensity on the axis through the focus of that part of the element's field, over
    that of the aberration-free element there, the converging spherical wave
    exp(−i k (√(ρ² + f²) − f)) centred on the focus. Both are propagated on the part's bounding
    box padded by its larger side (at most ``padding``), and each maximum is searched within
    ``reach`` of f."""
    from .kernels import region

    rows, cols = aperture.shape
    r, c = min(max(round(row), 0), rows - 1), min(max(round(col), 0), cols - 1)
    whole, r0, r1, c0, c1 = region(np.ascontiguousarray(aperture, np.bool_), r, c)
    if r1 == r0:
        return None
    found = (slice(r0, r1), slice(c0, c1))
    part = whole[found]
    box_r, box_c = found
    pad = min(padding, max(part.shape))
    row, col = row - box_r.start, col - box_c.start
    yy, xx = np.mgrid[0:part.shape[0], 0:part.shape[1]]
    rho2 = ((xx - col) ** 2 + (yy - row) ** 2) * pixel * pixel
    k = 2 * np.pi * medium / wavelength
    ideal = np.where(part, np.exp(-1j * k * (np.sqrt(rho2 + focal * focal) - focal)), 0.0)
    z0, z1 = max(focal - reach, wavelength / medium), focal + reach
    step = wavelength / medium / AXIAL_SAMPLES
    peaks = []
    for stopped in (np.where(part, field0[found], 0.0), ideal):
        prop = AngularSpectrum(stopped, pixel=pixel, wavelength=wavelength, medium=medium,
                               padding=pad)
        axial = prop.axial(row, col, z1)
        zs, curve = axial.samples(z0, z1, step)
        best = int(np.argmax(curve))
        value = float(curve[best])
        if 0 < best < len(zs) - 1:
            value = max(value, axial.maximum(float(zs[best - 1]), float(zs[best + 1]),
                                             step * GOLDEN_TOLERANCE)[1])
        peaks.append(value)
    return peaks[0] / peaks[1]


def _orders(field0: np.ndarray, pixel: float):
    """Fraction of the transmitted power in orders −2..2 along the grating vector (the
    strongest non-zero spatial frequency, taken as order +1), and the period, µm; (None, None)
    when the element is not periodic."""
    import scipy.fft

    from .propagate import _threads

    power = np.abs(scipy.fft.fft2(field0, workers=_threads())) ** 2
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
