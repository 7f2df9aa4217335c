"""Point spread: how the light of one pixel spreads sideways in the resist.

``psf:`` in a recipe, a machine profile or on the command line is one of::

    "gaussian 1.5 um"                                   # a string: kind and width
    {kind: gaussian, sigma: 1.5}
    {kind: lorentzian, gamma: 0.8, radius: 6}           # truncated at radius
    {kind: sum, terms: [{weight: 0.8, kind: gaussian, sigma: 1},
                        {weight: 0.2, kind: gaussian, sigma: 4}]}
    {kind: image, file: psf.tif, pixel: 0.25}           # a measured kernel, centred

Each pixel is a uniform square emitter: kernel entry (i, j) is the PSF integrated over the pixel
at offset (i·p, j·p), ``∫∫ PSF`` over [(i − ½) p, (i + ½) p] x [(j − ½) p, (j + ½) p], the whole
normalised to sum 1. So a PSF narrower than a pixel is what it is (a blur of about one pixel),
not a delta or a spike that sampling at pixel centres would make of it.

- A Gaussian is integrated exactly (differences of erf) on the square |i|, |j| <= ceil(4 σ / p);
  it is separable, and blurred by two 1-D passes.
- A Lorentzian ``1 / (1 + r²/γ²)``, truncated to the disc r <= radius, is averaged over a fine
  grid of sub-samples in each pixel (:data:`SUBSAMPLE_STEP` γ apart, at least 3 x 3).
- A measured image is a grid of cells of its own pixel, its centre cell at offset 0: each
  kernel entry is the image's area-weighted sum over the pixel (area binning).

Outside the canvas the exposure is 0 (the projector is dark there).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np

from ...errors import CalibrationError, GrayLithoError
from .image import read_kernel_image as _read_kernel_image

#: A Gaussian is sampled out to this many sigmas.
GAUSSIAN_TRUNCATE = 4.0
#: Largest kernel half-width, pixels (a wider PSF than this is almost certainly a unit mistake).
MAX_RADIUS_PX = 2048
KINDS = ("gaussian", "lorentzian", "sum", "image")
#: Sub-samples of a Lorentzian are at most this many gammas apart.
SUBSAMPLE_STEP = 0.1
#: ... and at most this many a pixel side.
MAX_SUBSAMPLES = 63


T = TypeVar("T")


def _given(value: T | None) -> T:
    """A field the PSF's kind requires, which ``parse_psf`` always sets."""
    assert value is not None, "parse_psf sets every field of the kind"
    return value


def _gaussian_1d(sigma: float, pixel: float, r: int) -> np.ndarray:
    """The Gaussian of ``sigma`` integrated over each pixel -r..r (µm), normalised."""
    from scipy.special import erf

    edges = (np.arange(-r, r + 2) - 0.5) * pixel / (sigma * math.sqrt(2.0))
    k = np.diff(erf(edges)) / 2
    return k / k.sum()


def _overlap(n_out: int, pixel: float, n_in: int, cell: float) -> np.ndarray:
    """(n_out, n_in) lengths, µm, shared by output pixels (centred, ``pixel`` wide) and input
    cells (centred, ``cell`` wide)."""
    out_lo = (np.arange(n_out) - (n_out - 1) / 2 - 0.5) * pixel
    in_lo = (np.arange(n_in) - (n_in - 1) / 2 - 0.5) * cell
    lo = np.maximum(out_lo[:, None], in_lo[None, :])
    hi = np.minimum(out_lo[:, None] + pixel, in_lo[None, :] + cell)
    return np.maximum(hi - lo, 0.0)


@dataclass(frozen=True)
class PSF:
    """A point spread function, lengths in µm.

    Build one with :func:`parse_psf`. ``terms`` holds ``(weight, PSF)`` pairs of a sum.
    """

    kind: str
    sigma: float | None = None
    gamma: float | None = None
    radius: float | None = None
    terms: tuple = ()
    file: str | None = None
    pixel: float | None = None

    # ------------------------------------------------------------------------------ geometry

    def reach(self) -> float:
        """Half-width, µm, of the kernel (before rounding to pixels)."""
        if self.kind == "gaussian":
            return GAUSSIAN_TRUNCATE * _given(self.sigma)
        if self.kind == "lorentzian":
            return _given(self.radius)
        if self.kind == "sum":
            return max(term.reach() for _, term in self.terms)
        image = _read_kernel_image(self.file)
        return max(image.shape) / 2 * self.pixel

    def radius_px(self, pixel: float) -> int:
        """Half-width of the kernel in pixels: the halo a tile needs."""
        r = math.ceil(self.reach() / pixel - 1e-9)
        if r > MAX_RADIUS_PX:
            raise CalibrationError(f"psf {self.label()}: {self.reach():g} µm is {r} pixels of "
                                   f"{pixel:g} µm, more than {MAX_RADIUS_PX}; check its units")
        return r

    def separable(self, pixel: float) -> list[tuple[float, np.ndarray]] | None:
        """``[(weight, 1-D kernel), ...]`` when the kernel is a weighted sum of outer products
        ``k ⊗ k`` (Gaussians and sums of them), each ``k`` summing to 1; else None."""
        if self.kind == "gaussian":
            return [(1.0, _gaussian_1d(_given(self.sigma), pixel, self.radius_px(pixel)))]
        if self.kind == "sum" and all(t.kind == "gaussian" for _, t in self.terms):
            r = self.radius_px(pixel)
            total = sum(w for w, _ in self.terms)
            return [(w / total, _gaussian_1d(term.sigma, pixel, r)) for w, term in self.terms]
        return None

    def kernel(self, pixel: float) -> np.ndarray:
        """The 2-D kernel: the PSF integrated over the pixel at each offset, (2R+1) x (2R+1),
        summing to 1.

        >>> k = parse_psf("gaussian 1 um").kernel(0.5)
        >>> k.shape, round(float(k.sum()), 12), bool(k[8, 8] == k.max())
        ((17, 17), 1.0, True)
        """
        with np.errstate(all="ignore"):  # a kernel that overflows is refused just below
            k = self._kernel(pixel)
        if not (np.all(np.isfinite(k)) and abs(float(k.sum()) - 1.0) < 1e-6):
            raise CalibrationError(f"psf {self.label()}: its kernel at {pixel:g} µm pixels is "
                                   f"not a finite spread that sums to 1; check its numbers")
        return k

    def _kernel(self, pixel: float) -> np.ndarray:
        sep = self.separable(pixel)
        if sep is not None:
            return cast(np.ndarray, sum(w * np.outer(k, k) for w, k in sep))
        r = self.radius_px(pixel)
        if self.kind == "lorentzian":
            k = self._lorentzian(pixel, r)
        elif self.kind == "sum":
            total = sum(w for w, _ in self.terms)
            k = np.zeros((2 * r + 1, 2 * r + 1))
            for w, term in self.terms:
                part = term.kernel(pixel)
                pr = (part.shape[0] - 1) // 2
                k[r - pr:r + pr + 1, r - pr:r + pr + 1] += (w / total) * part
        else:
            k = self._image(pixel, r)
        return k / k.sum()

    def _lorentzian(self, pixel: float, r: int) -> np.ndarray:
        gamma, radius = _given(self.gamma), _given(self.radius)
        n = int(min(MAX_SUBSAMPLES, max(3, math.ceil(pixel / (SUBSAMPLE_STEP * gamma)))))
        n += 1 - n % 2  # odd: the centre sub-sample at the pixel centre
        sub = (np.arange(n) - (n - 1) / 2) * (pixel / n)
        x = (np.arange(-r, r + 1)[:, None] * pixel + sub[None, :]).reshape(-1)
        rr = x[:, None] ** 2 + x[None, :] ** 2
        k = np.where(rr <= radius**2 * (1 + 1e-12), 1.0 / (1.0 + rr / gamma**2), 0.0)
        side = 2 * r + 1
        return k.reshape(side, n, side, n).mean(axis=(1, 3))

    def _image(self, pixel: float, r: int) -> np.ndarray:
        image = _read_kernel_image(self.file)
        rows = _overlap(2 * r + 1, pixel, image.shape[0], _given(self.pixel))
        cols = _overlap(2 * r + 1, pixel, image.shape[1], _given(self.pixel))
        k = rows @ image @ cols.T
        if not k.sum() > 0:
            raise CalibrationError(f"psf image {self.file}: sampled at {pixel:g} µm pixels the "
                                   f"kernel is empty")
        return k

    # ------------------------------------------------------------------------------ applying

    def blur(self, exposure: np.ndarray, pixel: float, *, transpose: bool = False) -> np.ndarray:
        """K ⊛ e (or, with ``transpose``, its adjoint K^T ⊛ e), the exposure 0 outside."""
        from scipy import ndimage

        e = np.asarray(exposure, dtype=np.float64)
        sep = self.separable(pixel)
        if sep is not None:  # symmetric: the adjoint is the same operation
            out: np.ndarray | None = None
            for w, k in sep:
                part = ndimage.correlate1d(e, k, axis=0, mode="constant", cval=0.0)
                part = ndimage.correlate1d(part, k, axis=1, mode="constant", cval=0.0)
                out = w * part if out is None else out + w * part
            return cast(np.ndarray, out)
        from scipy.signal import fftconvolve

        k = self.kernel(pixel)
        if transpose:
            k = k[::-1, ::-1]
        return fftconvolve(e, k, mode="same")

    # --------------------------------------------------------------------------- describing

    def label(self) -> str:
        if self.kind == "gaussian":
            return f"gaussian {self.sigma:g} um"
        if self.kind == "lorentzian":
            return f"lorentzian gamma {self.gamma:g} um, radius {self.radius:g} um"
        if self.kind == "sum":
            return " + ".join(f"{w:g} x ({t.label()})" for w, t in self.terms)
        return f"image {Path(_given(self.file)).name} at {self.pixel:g} um"

    def describe(self) -> dict:
        """JSON-ready description (for sidecars and machine profiles)."""
        out: dict = {"kind": self.kind}
        if self.kind == "gaussian":
            out["sigma"] = self.sigma
        elif self.kind == "lorentzian":
            out.update(gamma=self.gamma, radius=self.radius)
        elif self.kind == "sum":
            out["terms"] = [{"weight": w, **t.describe()} for w, t in self.terms]
        else:
            import hashlib

            from ...files import read_input

            out.update(file=str(self.file), pixel=self.pixel,
                       sha256=hashlib.sha256(read_input(_given(self.file), what="psf image"))
                       .hexdigest())
        return out


def parse_psf(spec: Any, *, where: str = "psf",
              base_dir: str | os.PathLike | None = None) -> PSF:
    """A :class:`PSF` from a recipe's ``psf:`` value (string or mapping, see the module doc),
    validated by the model of its kind (:data:`~graylitho_cad.exposure.psf.spec.PSF_SPEC`).

    >>> parse_psf("gaussian 1.5 um").sigma
    1.5
    >>> parse_psf({"kind": "lorentzian", "gamma": "500 nm", "radius": 4}).gamma
    0.5
    """
    if isinstance(spec, PSF):
        return spec
    from pydantic import ValidationError

    from .spec import PSF_SPEC, first_error, refusal

    try:
        model = PSF_SPEC.validate_python(spec, context={"base_dir": base_dir})
    except ValidationError as problem:
        errors = problem.errors()
        original = first_error(errors).get("ctx", {}).get("error")
        if isinstance(original, GrayLithoError):
            raise original from None
        raise CalibrationError(refusal(errors, spec, where)) from None
    return _from_spec(model)


def _from_spec(spec: Any) -> PSF:
    """The :class:`PSF` of a validated spec (:mod:`~graylitho_cad.exposure.psf.spec`)."""
    if spec.kind == "sum":
        return PSF("sum", terms=tuple((t.weight, _from_spec(t)) for t in spec.terms))
    return PSF(**spec.model_dump(exclude={"weight"}))
