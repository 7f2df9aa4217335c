"""The thin element's transmitted field and its angular-spectrum propagation."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: Largest phase error dq z (radians) of the binned axial spectrum at the end of its range: the
#: linear sharing between bins errs by at most (dq z)² / 8 of each wave's amplitude.
AXIAL_PHASE = 0.05
#: The bins of the axial samples are this many times wider (the golden-section search uses the
#: fine ones).
COARSE = 4
#: Bytes per padded pixel: the spectrum and one plane (complex64 each), the waves' phase rate
#: and a plane's phases, cosines and sines (float32 each).
PLANE_BYTES = 32


def transmitted_field(heights: np.ndarray, *, wavelength: float, index: float,
                      medium: float = 1.0) -> np.ndarray:
    """exp(i 2π (n − n_medium) h / λ): a unit plane wave at normal incidence just after the
    element (heights and wavelength in µm); complex64, the phase reduced modulo 2π in double
    precision first."""
    phase = 2 * np.pi * (index - medium) / wavelength * np.asarray(heights, np.float64)
    phase = np.remainder(phase, 2 * np.pi).astype(np.float32)
    field = np.empty(phase.shape, np.complex64)
    field.real, field.imag = np.cos(phase), np.sin(phase)
    return field


def load_kernels_in_background() -> None:
    """Start loading the compiled kernels (:mod:`.kernels`: numba, its compiler and one
    kernel's cached machine code, about 0.8 s in a fresh process) in a daemon thread, unless
    they are loaded: the relief's passes and Fourier transforms before the first kernel is
    called release the interpreter's lock, and the loading goes on beside them. The first
    kernel called waits only for what is left; a failure here is left for it to meet."""
    import sys

    from ..processors import in_background

    if f"{__package__}.kernels" in sys.modules:
        return

    def load() -> None:
        from .kernels import brightest

        brightest(np.zeros((1, 1), np.complex64), 0, 1)

    in_background(load, "graylitho-load-optics")


def bands(rows: int, count: int = 8) -> list[tuple[int, int]]:
    """A fixed partition of ``rows`` into up to ``count`` bands (the same on any thread count)."""
    edges = np.linspace(0, rows, min(count, rows) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _threads() -> int:
    from ..processors import idle

    return idle()


def _run(kernel, rows: int, *args):
    """``kernel(*args, r0, r1)`` over the fixed bands of ``rows``, in threads when processors
    are idle; the bands' results in band order."""
    parts = bands(rows)
    threads = min(_threads(), len(parts))
    if threads <= 1:
        return [kernel(*args, r0, r1) for r0, r1 in parts]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(lambda band: kernel(*args, *band), parts))


class AngularSpectrum:
    """Propagates a field sampled every ``pixel`` µm by the angular spectrum in a medium of
    index ``medium``: U(z) = F⁻¹[F(U₀) exp(i z k_z)], k_z = √(k² − k_x² − k_y²), k = 2π n / λ;
    evanescent waves are dropped. The field is zero-padded by ``padding`` pixels on every side so
    that light leaving the canvas does not wrap around. The spectrum and the planes are held in
    single precision (complex64), phases are computed in double.

    Parameters
    ----------
    field : 2-D complex ndarray
        The field on the canvas, row 0 at the top.
    pixel : float, > 0
        µm.
    wavelength : float, > 0
        Vacuum wavelength, µm.
    medium : float, >= 1
        Refractive index of the medium it propagates in.
    padding : int, >= 0
        Pixels of zeros added on each side.
    """

    def __init__(self, field: np.ndarray, *, pixel: float, wavelength: float,
                 medium: float = 1.0, padding: int = 0) -> None:
        import scipy.fft

        from .kernels import phase_rate

        self.pixel, self.padding = pixel, padding
        self.shape = field.shape
        rows, cols = field.shape
        padded = np.zeros((rows + 2 * padding, cols + 2 * padding), np.complex64)
        padded[padding:padding + rows, padding:padding + cols] = field
        self.spectrum = scipy.fft.fft2(padded, overwrite_x=True, workers=_threads())
        ky = 2 * np.pi * np.fft.fftfreq(padded.shape[0], d=pixel)
        kx = 2 * np.pi * np.fft.fftfreq(padded.shape[1], d=pixel)
        self.k = 2 * np.pi * medium / wavelength
        self.rate = np.empty(self.spectrum.shape, np.float32)
        _run(phase_rate, padded.shape[0], self.spectrum, ky, kx, self.k, self.rate)

    def plane(self, z: float, *, crop: bool = True) -> np.ndarray:
        """The complex field at distance ``z`` µm after the element, times exp(−i k z) (a phase
        common to all of it, which no intensity sees), on the canvas when ``crop``, else on the
        padded grid; complex64."""
        import scipy.fft

        out = np.empty_like(self.spectrum)
        _run(_transfer, out.shape[0], self.spectrum, self.rate, np.float32(z), out)
        out = scipy.fft.ifft2(out, overwrite_x=True, workers=_threads())
        if crop and self.padding:
            p = self.padding
            out = out[p:p + self.shape[0], p:p + self.shape[1]]
        return out

    def _phases(self, row: float, col: float) -> tuple[np.ndarray, np.ndarray]:
        n0, n1 = self.spectrum.shape
        r, c = row + self.padding, col + self.padding
        return (np.exp(2j * np.pi * np.fft.fftfreq(n0) * r),
                np.exp(2j * np.pi * np.fft.fftfreq(n1) * c))

    def value(self, z: float, row: float, col: float) -> complex:
        """The band-limited field at distance ``z`` at a fractional (row, col) of the canvas
        (the inverse transform evaluated at that point), times exp(−i k z) as :meth:`plane`."""
        from .kernels import point

        er, ec = self._phases(row, col)
        parts = _run(point, self.spectrum.shape[0], self.spectrum, self.rate, float(z), er, ec)
        return complex(sum(parts, 0j) / self.spectrum.size)

    def axial(self, row: float, col: float, z_max: float) -> Axial:
        """The field along the line through (row, col) of the canvas parallel to the axis, for
        0 <= z <= ``z_max`` (see :class:`Axial`)."""
        from .kernels import axial_bins

        dq = AXIAL_PHASE / z_max
        count = int(self.k / dq) + 2
        er, ec = self._phases(row, col)
        parts = _run(_binned, self.spectrum.shape[0], axial_bins, count, self.spectrum,
                     self.rate, self.k, er, ec, dq)
        total = parts[0]
        for part in parts[1:]:
            total += part
        return Axial(total / self.spectrum.size, dq)

    def subpixel_peak(self, z: float, plane: np.ndarray | None = None,
                      near: tuple[int, int] | None = None,
                      exact: bool = True) -> tuple[float, float, float]:
        """The largest intensity at ``z`` between pixel centres: a paraboloid through the log
        intensity of the 3 x 3 pixels about the brightest one (or the local maximum reached
        uphill from ``near``, padded-grid indices) locates it, and the field is evaluated there.
        ``plane`` is the padded plane at ``z`` when already computed; without ``exact`` the
        intensity is the paraboloid's. Returns (intensity, row, col), fractional, of the
        canvas."""
        if plane is None:
            plane = self.plane(z, crop=False)
        if near is None:
            _, flat = brightest_of(plane)
            r, c = divmod(flat, plane.shape[1])
        else:
            r, c = uphill(plane, *near)
        intensity = np.abs(plane[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
                           .astype(np.complex128)) ** 2
        value0 = abs(complex(plane[r, c])) ** 2
        best = (value0, float(r - self.padding), float(c - self.padding))
        if not (0 < r < plane.shape[0] - 1 and 0 < c < plane.shape[1] - 1):
            return best
        log = np.log(np.maximum(intensity, 1e-300))
        dr = (log[0, 1] - log[2, 1]) / (2 * (log[0, 1] - 2 * log[1, 1] + log[2, 1]) or 1)
        dc = (log[1, 0] - log[1, 2]) / (2 * (log[1, 0] - 2 * log[1, 1] + log[1, 2]) or 1)
        dr, dc = float(np.clip(dr, -0.5, 0.5)), float(np.clip(dc, -0.5, 0.5))
        row, col = r - self.padding + dr, c - self.padding + dc
        if not exact:
            fitted = log[1, 1] + (dr * (log[2, 1] - log[0, 1]) + dc * (log[1, 2] - log[1, 0])) / 4
            return float(np.exp(fitted)), row, col
        value = abs(self.value(z, row, col)) ** 2
        return (value, row, col) if value > best[0] else best

    def peak(self, z: float) -> tuple[float, int, int]:
        """Largest intensity at ``z`` over the padded grid and where it is (row, col of the
        canvas, which may lie in the padding)."""
        plane = self.plane(z, crop=False)
        value, flat = brightest_of(plane)
        row, col = divmod(flat, plane.shape[1])
        return value, row - self.padding, col - self.padding


def _transfer(spectrum, rate, z, out, r0, r1):
    """out = spectrum exp(i z rate) over rows [r0, r1), the phase in single precision: a band's
    phases, cosines and sines at a time, so that no array of the whole grid is made for them."""
    from .kernels import combine

    phase = rate[r0:r1] * z
    cos, sin = np.cos(phase), np.sin(phase, out=phase)
    combine(spectrum[r0:r1], cos, sin, out[r0:r1], 0, r1 - r0)


def _binned(kernel, count, spectrum, rate, k, er, ec, dq, r0, r1):
    out = np.zeros(count, np.complex128)
    kernel(spectrum, rate, k, er, ec, dq, out, r0, r1)
    return out


class Axial:
    """The field on one line parallel to the axis, U(z) = Σ_b H_b exp(i b dq z): the angular
    spectrum's waves binned by k_z (exact to (dq z)² / 8 of each wave's amplitude). Only
    intensities are asked for, so the empty bins at either end are dropped (the first kept
    one's phase exp(i b₀ dq z) is common to all)."""

    def __init__(self, bins: np.ndarray, dq: float) -> None:
        used = np.flatnonzero(bins)
        if len(used):
            bins = bins[used[0]:used[-1] + 1]
        self.bins, self.dq = np.ascontiguousarray(bins), dq

    def intensity(self, z: float) -> float:
        """|U(z)|²."""
        from .kernels import polynomial

        w = complex(math.cos(self.dq * z), math.sin(self.dq * z))
        return float(abs(polynomial(self.bins, w)) ** 2)

    def samples(self, z0: float, z1: float, step: float) -> tuple[np.ndarray, np.ndarray]:
        """|U|² at every multiple of a spacing <= ``step`` in [z0, z1], with z0 and z1
        themselves: by one FFT of the bins shared again into bins :data:`COARSE` times wider
        (exact to (COARSE dq z)² / 8, enough to bracket the maximum)."""
        import scipy.fft

        coarse = self.coarse()
        dq = self.dq * COARSE
        size = scipy.fft.next_fast_len(max(len(coarse),
                                           int(math.ceil(2 * math.pi / (dq * step)))))
        spacing = 2 * math.pi / (size * dq)
        first, last = int(math.ceil(z0 / spacing)), int(math.floor(z1 / spacing))
        field = scipy.fft.ifft(coarse, n=size)[first:last + 1] * size
        zs = np.concatenate([[z0], np.arange(first, last + 1) * spacing, [z1]])
        values = np.concatenate([[self.intensity(z0)], np.abs(field) ** 2,
                                 [self.intensity(z1)]])
        keep = np.concatenate([[True], np.diff(zs) > 0])
        return zs[keep], values[keep]

    def coarse(self) -> np.ndarray:
        """The bins shared linearly into bins :data:`COARSE` times wider."""
        from .kernels import rebin

        return rebin(self.bins, COARSE)

    def maximum(self, a: float, b: float, tolerance: float) -> tuple[float, float]:
        """(z, |U(z)|²) of the largest intensity in [a, b], by golden-section search (the
        bracket holds one maximum)."""
        ratio = (math.sqrt(5) - 1) / 2
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        fc, fd = self.intensity(c), self.intensity(d)
        while b - a > tolerance:
            if fc >= fd:
                b, d, fd = d, c, fc
                c = b - ratio * (b - a)
                fc = self.intensity(c)
            else:
                a, c, fc = c, d, fd
                d = a + ratio * (b - a)
                fd = self.intensity(d)
        z = (a + b) / 2
        return z, self.intensity(z)


def brightest_of(plane: np.ndarray) -> tuple[float, int]:
    """(largest |plane|², its flat index; the first of equals)."""
    from .kernels import brightest

    parts = _run(brightest, plane.shape[0], plane)
    value, flat = parts[0]
    for v, f in parts[1:]:
        if v > value:
            value, flat = v, f
    return float(value), int(flat)


def uphill(plane: np.ndarray, row: int, col: int, steps: int = 64) -> tuple[int, int]:
    """The local maximum of |plane|² reached from (row, col) by steps to the brightest of the
    3 x 3 pixels about it."""
    rows, cols = plane.shape
    for _ in range(steps):
        r0, c0 = max(row - 1, 0), max(col - 1, 0)
        block = np.abs(plane[r0:row + 2, c0:col + 2].astype(np.complex128)) ** 2
        dr, dc = divmod(int(np.argmax(block)), block.shape[1])
        nr, nc = r0 + dr, c0 + dc
        if (nr, nc) == (row, col):
            break
        row, col = nr, nc
    return row, col


def default_padding(shape: tuple[int, int]) -> int:
    """Half the larger side of the canvas, pixels: a focus inside the canvas and the light that
    reaches it stay clear of the wrap-around."""
    return int(math.ceil(max(shape) / 2))
