"""What a render reports, typed: the depth error, the prediction, the correction and the sidecar.

Each is a frozen dataclass whose ``to_dict()`` is the JSON the sidecar holds, key for key (the
sidecar's bytes are written from it), and whose ``from_dict()`` reads that JSON back.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

__all__ = ["CorrectionReport", "DepthError", "ImageInfo", "Prediction", "Sidecar"]


@dataclass(frozen=True)
class DepthError:
    """A predicted (or measured) depth against the designed one, over the pixels compared.

    Attributes
    ----------
    rms : float
        Root mean square of the error, µm (error = predicted − designed: too deep is positive).
    max_abs : float
        Largest absolute error, µm.
    fraction_off : float
        Fraction of the pixels (0..1) off by more than 5 % of ``max_depth``.
    pixels : int
        Pixels compared.
    """

    rms: float
    max_abs: float
    fraction_off: float
    pixels: int

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DepthError:
        """From the sidecar's form (``rms_um``, ``max_abs_um``, ``fraction_off``, ``pixels``)."""
        return cls(rms=data["rms_um"], max_abs=data["max_abs_um"],
                   fraction_off=data["fraction_off"], pixels=data["pixels"])

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's form of the error."""
        return {"rms_um": self.rms, "max_abs_um": self.max_abs,
                "fraction_off": self.fraction_off, "pixels": self.pixels}


def _error(data: Mapping[str, Any] | None) -> DepthError | None:
    return None if data is None else DepthError.from_dict(data)


@dataclass(frozen=True)
class CorrectionReport:
    """How proximity correction changed the mask.

    Attributes
    ----------
    method : str
        The optimiser, in words.
    iterations : int
        Iterations run.
    stopped : str
        Why it stopped (``"converged"``, a limit reached, ...).
    tolerance : float
        The relative change of the objective it stops below.
    before, after : DepthError
        The blurred prediction's error of the uncorrected and of the corrected levels.
    unrounded : DepthError
        The error of the corrected exposure before it is rounded to levels.
    gain : float or None
        ``before.rms / after.rms`` (None when ``after.rms`` is 0).
    out_of_reach_pixels : int
        Pixels whose design depth no level reaches.
    notes : tuple of str
        What the correction found worth saying.
    """

    method: str
    iterations: int
    stopped: str
    tolerance: float
    before: DepthError
    after: DepthError
    unrounded: DepthError
    gain: float | None
    out_of_reach_pixels: int
    notes: tuple[str, ...] = ()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CorrectionReport:
        """From the sidecar's form (``prediction.correction``)."""
        return cls(method=data["method"], iterations=data["iterations"],
                   stopped=data["stopped"], tolerance=data["tolerance"],
                   before=DepthError.from_dict(data["before"]),
                   after=DepthError.from_dict(data["after"]),
                   unrounded=DepthError.from_dict(data["unrounded"]), gain=data["gain"],
                   out_of_reach_pixels=data["out_of_reach_pixels"],
                   notes=tuple(data["notes"]))

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's form of the correction."""
        return {"method": self.method, "iterations": self.iterations, "stopped": self.stopped,
                "tolerance": self.tolerance, "before": self.before.to_dict(),
                "after": self.after.to_dict(), "unrounded": self.unrounded.to_dict(),
                "gain": self.gain, "out_of_reach_pixels": self.out_of_reach_pixels,
                "notes": list(self.notes)}


#: The forward model a prediction states, in words.
MODEL = ("d = f(K * e(g)): e the relative exposure of each level, K the psf, f the calibration "
         "interpolated between levels in exposure")


@dataclass(frozen=True)
class Prediction:
    """What the forward model predicts the written levels develop, against the design.

    Attributes
    ----------
    without_blur : DepthError
        The levels' own depths (the calibration at each level) against the design depth.
    with_blur : DepthError or None
        The same under the point spread; None without a PSF (or when not computed).
    psf : mapping or None
        The point spread's description (None without one).
    response : mapping or None
        The gray response's description (None in a sidecar that does not state it).
    model : str or None
        The forward model, in words (None in a sidecar that does not state it).
    correction : CorrectionReport or None
        How proximity correction changed the levels, when it ran.
    with_blur_note : str or None
        Why ``with_blur`` is None although a PSF is known (a tiled render).
    """

    without_blur: DepthError
    with_blur: DepthError | None = None
    psf: Mapping[str, Any] | None = None
    response: Mapping[str, Any] | None = None
    model: str | None = MODEL
    correction: CorrectionReport | None = None
    with_blur_note: str | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Prediction:
        """From the sidecar's form (``prediction``); keys it lacks are None."""
        correction = data.get("correction")
        return cls(without_blur=DepthError.from_dict(data["without_blur"]),
                   with_blur=_error(data.get("with_blur")), psf=data.get("psf"),
                   response=data.get("response"), model=data.get("model"),
                   correction=None if correction is None
                   else CorrectionReport.from_dict(correction),
                   with_blur_note=data.get("with_blur_note"))

    def to_dict(self) -> dict[str, Any]:
        """The sidecar's form: ``model``, ``psf``, ``response``, ``without_blur``,
        ``with_blur``, and ``correction`` and ``with_blur_note`` when they are set."""
        out: dict[str, Any] = {
            "model": self.model, "psf": None if self.psf is None else dict(self.psf),
            "response": None if self.response is None else dict(self.response),
            "without_blur": self.without_blur.to_dict(),
            "with_blur": None if self.with_blur is None else self.with_blur.to_dict()}
        if self.correction is not None:
            out["correction"] = self.correction.to_dict()
        if self.with_blur_note is not None:
            out["with_blur_note"] = self.with_blur_note
        return out


@dataclass(frozen=True)
class ImageInfo:
    """The written mask's image, as its sidecar records it.

    Attributes
    ----------
    file : str or None
        The mask's file name (None for a set of exposure fields: each has its own).
    layout : str
        How the image is stored (strips, tiles, cells, fields, a binary photomask).
    sha256 : str or None
        SHA-256 of the mask file (None for exposure fields: the manifest holds theirs).
    rows, cols : int or None
        Size, pixels (None for a wafer: the die's sidecar has them).
    bits : int or None
        Bits a pixel: 8 or 16 (1 for a halftone photomask).
    pixel : float or None
        Pixel side, µm (on the mask for a halftone photomask of a reducing aligner).
    gray_min, gray_max : int or None
        Darkest and brightest level written.
    """

    file: str | None
    layout: str
    sha256: str | None = None
    rows: int | None = None
    cols: int | None = None
    bits: int | None = None
    pixel: float | None = None
    gray_min: int | None = None
    gray_max: int | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ImageInfo:
        """From the sidecar's ``image``."""
        return cls(file=data.get("file"), layout=data["layout"], sha256=data.get("sha256"),
                   rows=data.get("rows"), cols=data.get("cols"), bits=data.get("bits"),
                   pixel=data.get("pixel_um"), gray_min=data.get("gray_min"),
                   gray_max=data.get("gray_max"))


def _frozen(value: Any) -> Any:
    """A read-only view of JSON-like content (mappings become mapping proxies, lists tuples)."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    return value


def _thawed(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _thawed(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_thawed(v) for v in value]
    return copy.copy(value)


@dataclass(frozen=True)
class Sidecar:
    """The provenance JSON a render wrote beside its mask, as it was written.

    The sections every kind of output shares are typed attributes; ``content`` holds the whole
    JSON (read-only), and ``to_dict()`` gives it back as plain dicts and lists, the very
    content of the file.

    Attributes
    ----------
    path : Path
        Where the sidecar was written.
    content : mapping
        The whole JSON, read-only (mappings and tuples).
    """

    path: Path
    content: Mapping[str, Any] = field(repr=False)

    @classmethod
    def of(cls, path: str | Path, payload: Mapping[str, Any]) -> Sidecar:
        """The sidecar at ``path`` holding ``payload`` (copied, read-only)."""
        return cls(path=Path(path), content=_frozen(payload))

    def to_dict(self) -> dict[str, Any]:
        """The JSON the sidecar file holds, as plain dicts and lists (a copy)."""
        out = _thawed(self.content)
        assert isinstance(out, dict)
        return out

    def __getitem__(self, key: str) -> Any:
        return self.content[key]

    def get(self, key: str, default: Any = None) -> Any:
        """A section of the JSON (read-only), or ``default``."""
        return self.content.get(key, default)

    def __contains__(self, key: object) -> bool:
        return key in self.content

    @property
    def image(self) -> ImageInfo:
        """The written image (see :class:`ImageInfo`)."""
        return ImageInfo.from_dict(self.content["image"])

    @property
    def warnings(self) -> tuple[str, ...]:
        """The warnings of the render, as recorded."""
        return tuple(self.content.get("warnings", ()))

    @property
    def calibration(self) -> Mapping[str, Any] | None:
        """The calibration's description (None for a wafer's layout)."""
        return self.content.get("calibration")

    @property
    def prediction(self) -> Prediction | None:
        """The predicted depth error of a gray mask (None when the sidecar records none, or a
        halftone's, see :class:`~graylitho_cad.pipeline.halftone_outputs.HalftonePrediction`)."""
        data = self.content.get("prediction")
        if not data or "without_blur" not in data:
            return None
        return Prediction.from_dict(data)
