"""The thin element's transmitted field and its angular-spectrum propagation."""

from __future__ import annotations

import math

import numpy as np


def transmitted_field(heights: np.ndarray, *, wavelength: float, index: float,
                      medium: float = 1.0) -> np.ndarray:
    """exp(i 2π (n − n_medium) h / λ): a unit plane wave at normal incidence just after the
    element (heights and wavelength in µm)."""
    phase = 2 * np.pi * (index - medium) / wavelength * np.asarray(heights, np.float64)
    return np.exp(1j * phase)


class AngularSpectrum:
    """Propagates a field sampled every ``pixel`` µm by the angular spectrum in a medium of
    index ``medium``: U(z) = F⁻¹[F(U₀) exp(i z k_z)], k_z = √(k² − k_x² − k_y²), k = 2π n / λ;
    evanescent waves are dropped. The field is zero-padded by ``padding`` pixels on every side so
    that light leaving the canvas does not wrap around.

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
        self.pixel, self.padding = pixel, padding
        self.shape = field.shape
        padded = np.pad(np.asarray(field, np.complex128), padding)
        self.spectrum = np.fft.fft2(padded)
        ky = 2 * np.pi * np.fft.fftfreq(padded.shape[0], d=pixel)
        kx = 2 * np.pi * np.fft.fftfreq(padded.shape[1], d=pixel)
        k = 2 * np.pi * medium / wavelength
        kz2 = k * k - ky[:, None] ** 2 - kx[None, :] ** 2
        self.propagating = kz2 > 0
        self.kz = np.sqrt(np.where(self.propagating, kz2, 0.0))

    def plane(self, z: float, *, crop: bool = True) -> np.ndarray:
        """The complex field at distance ``z`` µm after the element (on the canvas when
        ``crop``, else on the padded grid)."""
        transfer = np.where(self.propagating, np.exp(1j * z * self.kz), 0.0)
        out = np.fft.ifft2(self.spectrum * transfer)
        if crop and self.padding:
            p = self.padding
            out = out[p:p + self.shape[0], p:p + self.shape[1]]
        return out

    def value(self, z: float, row: float, col: float) -> complex:
        """The band-limited field at distance ``z`` at a fractional (row, col) of the canvas
        (the inverse transform evaluated at that point)."""
        n0, n1 = self.spectrum.shape
        r, c = row + self.padding, col + self.padding
        er = np.exp(2j * np.pi * np.fft.fftfreq(n0) * n0 * r / n0)
        ec = np.exp(2j * np.pi * np.fft.fftfreq(n1) * n1 * c / n1)
        transfer = np.where(self.propagating, np.exp(1j * z * self.kz), 0.0)
        return complex(er @ (self.spectrum * transfer) @ ec / (n0 * n1))

    def subpixel_peak(self, z: float) -> tuple[float, float, float]:
        """The largest intensity at ``z`` between pixel centres: a paraboloid through the log
        intensity of the 3 x 3 pixels about the brightest one locates it, and the field is
        evaluated there. Returns (intensity, row, col), fractional."""
        intensity = np.abs(self.plane(z, crop=False)) ** 2
        flat = int(np.argmax(intensity))
        r, c = divmod(flat, intensity.shape[1])
        best = (float(intensity[r, c]), float(r - self.padding), float(c - self.padding))
        if not (0 < r < intensity.shape[0] - 1 and 0 < c < intensity.shape[1] - 1):
            return best
        log = np.log(np.maximum(intensity[r - 1:r + 2, c - 1:c + 2], 1e-300))
        dr = (log[0, 1] - log[2, 1]) / (2 * (log[0, 1] - 2 * log[1, 1] + log[2, 1]) or 1)
        dc = (log[1, 0] - log[1, 2]) / (2 * (log[1, 0] - 2 * log[1, 1] + log[1, 2]) or 1)
        dr, dc = float(np.clip(dr, -0.5, 0.5)), float(np.clip(dc, -0.5, 0.5))
        row, col = r - self.padding + dr, c - self.padding + dc
        value = abs(self.value(z, row, col)) ** 2
        return (value, row, col) if value > best[0] else best

    def peak(self, z: float) -> tuple[float, int, int]:
        """Largest intensity at ``z`` over the padded grid and where it is (row, col of the
        canvas, which may lie in the padding)."""
        intensity = np.abs(self.plane(z, crop=False)) ** 2
        flat = int(np.argmax(intensity))
        row, col = divmod(flat, intensity.shape[1])
        return float(intensity.flat[flat]), row - self.padding, col - self.padding


def default_padding(shape: tuple[int, int]) -> int:
    """Half the larger side of the canvas, pixels: a focus inside the canvas and the light that
    reaches it stay clear of the wrap-around."""
    return int(math.ceil(max(shape) / 2))
