"""What a scan is compared with: the design depth of a recipe (or a depth TIFF), its mask's gray
levels, and the depth the forward model predicts for that mask.

All maps are on the design grid (row 0 at the top, before ``mirror``): pixel (r, c) samples
x = (c + 0.5) p, y = H − (r + 0.5) p.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..errors import GrayLithoError, MeasurementError, ScanError

if TYPE_CHECKING:
    from ..geometry.scene import Scene

#: Most samples of the fine raster a recipe's design is sampled on along a line.
MAX_LINE_SAMPLES = 4_000_000


@dataclass
class Expected:
    """The design side of a comparison.

    Attributes
    ----------
    depth : (rows, cols) ndarray
        Design depth, µm (or the depth map given).
    pixel : float
        Pixel size, µm.
    gray : ndarray or None
        The mask's gray levels, when known (a recipe, or a mask file given).
    predicted : ndarray or None
        Predicted developed depth, µm, when a calibration or PSF was given.
    info : dict
        Provenance for the report: files, sha256, calibration, psf.
    """

    depth: np.ndarray
    pixel: float
    gray: np.ndarray | None = None
    predicted: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    model: object = None  # the ForwardModel that gave ``predicted`` (or could), if any
    g_max: int = 255
    #: The recipe's scene, max_depth and polarity: the design itself, sampled anywhere.
    scene: Scene | None = None
    max_depth: float = 0.0
    polarity: Literal["resist", "mold"] = "resist"

    def design_along(self, line, u: np.ndarray) -> np.ndarray | None:
        """Design depth, µm, of the recipe itself at distances ``u`` (uniform, µm) along
        ``line``; None for a depth map (only its pixels are known).

        The scene is rasterized on a fine grid over the line's bounding box, the grid's step
        that of ``u`` (coarser only where a slanted line's box would need more than
        :data:`MAX_LINE_SAMPLES` samples): a horizontal or vertical line is sampled exactly at
        its points, so a wall stays a wall instead of the half-pixel ramp of the pixel raster.
        """
        if self.scene is None:
            return None
        from scipy.ndimage import map_coordinates

        from ..design.canvas import Grid
        from ..exposure.mask import depth_from_heights
        from ..raster.zbuffer import Plan

        u = np.asarray(u, dtype=np.float64)
        step = float(u[1] - u[0]) if u.size > 1 else self.pixel / 4
        xmin, xmax = sorted((line.x0, line.x1))
        ymin, ymax = sorted((line.y0, line.y1))
        w, h = xmax - xmin, ymax - ymin
        if (w / step + 1) * (h / step + 1) > MAX_LINE_SAMPLES:
            step = max(step, float(np.sqrt(w * h / MAX_LINE_SAMPLES)) * 1.01)
        cols = int(np.ceil(w / step - 1e-9)) + 1
        rows = int(np.ceil(h / step - 1e-9)) + 1
        grid = Grid(x0=xmin - step / 2, y_top=ymax + step / 2, step=step, rows=rows, cols=cols)
        heights = Plan(self.scene.placements, grid).heights()
        depth = depth_from_heights(heights, max_depth=self.max_depth, polarity=self.polarity)
        x, y = line.points(u)
        return map_coordinates(depth, [(ymax - y) / step, (x - xmin) / step], order=1,
                               mode="nearest")

    @property
    def height(self) -> float:
        """Canvas height, µm."""
        return self.depth.shape[0] * self.pixel

    @property
    def width(self) -> float:
        return self.depth.shape[1] * self.pixel


def _sha256(path: Path) -> str:
    from ..files import read_input

    return hashlib.sha256(read_input(path, what="design")).hexdigest()


def _read_mask(path: Path, shape) -> np.ndarray:
    from ..io.mask_read import read_image

    try:
        gray, _ = read_image(path)
    except GrayLithoError as error:
        raise ScanError(f"mask {error}") from None
    if gray.shape != tuple(shape) or not np.issubdtype(gray.dtype, np.integer):
        raise MeasurementError(f"mask {path}: must be {shape[1]} x {shape[0]} integer gray "
                               f"levels like the depth map, not {gray.shape[::-1]} {gray.dtype}")
    return gray


def load_expected(design: str | os.PathLike, *, calibration: str | None = None,
                  psf=None, mask: str | os.PathLike | None = None,
                  predict: bool | None = None, machine=None) -> Expected:
    """The design depth (and gray levels, prediction) of a recipe YAML or a depth TIFF.

    Parameters
    ----------
    design : path
        A recipe (``.yaml``/``.yml``), rendered in memory; or a float32 depth TIFF (µm, pixel size
        from its resolution tags), e.g. a design depth or a predicted depth.
    calibration : str, optional
        The calibration the mask was exposed with (name or path) for the prediction; the recipe's
        own by default.
    psf : str or mapping, optional
        Point spread for the prediction (``"gaussian 1.5 um"``, or any ``psf:`` a recipe
        takes); the recipe's, else the machine's, by default.
    mask : path, optional
        The mask that was exposed: for a recipe, the file written (e.g. a corrected mask; the
        recipe's ``mirror`` is undone), which replaces the recipe's own levels in the prediction;
        for a depth TIFF, its mask on the same grid before ``mirror``. Used for recalibration and
        PSF fits too.
    predict : bool, optional
        Predict the developed depth; by default when a calibration or PSF is given (or, with a
        recipe, a mask). A recipe's prediction blurs with ``psf`` or else the recipe's own.
    """
    from ..exposure.calibration.calibrations import load_calibration
    from ..exposure.forward.model import ForwardModel
    from ..exposure.psf.spread import parse_psf

    path = Path(design)
    if not path.is_file():
        raise ScanError(f"design {path} does not exist")
    the_psf = parse_psf(psf, where="--psf") if psf is not None else None
    info: dict = {"design": {"file": path.name, "sha256": _sha256(path)}}
    profile = _machine(machine)
    if path.suffix.lower() in (".yaml", ".yml"):
        from ..design.recipe import load_recipe
        from ..pipeline.render_recipe import render

        recipe = load_recipe(path)
        if profile is None and recipe.machine:
            from ..pipeline.machine_outputs import machine_for

            profile = machine_for(recipe)
        rendering = render(recipe, keep=("depth",), machine=profile)
        depth, gray = rendering.depth, rendering.gray
        assert depth is not None  # kept above
        scene: dict = dict(scene=rendering.scene, max_depth=recipe.max_depth,
                           polarity=recipe.polarity)  # Expected's keywords, of three types
        pixel = recipe.canvas.pixel
        if mask is not None:
            gray = _unmirrored(_read_mask(Path(mask), depth.shape), recipe.mirror)
            info["mask"] = {"file": Path(mask).name, "sha256": _sha256(Path(mask))}
        cal = rendering.calibration
        if calibration is not None:
            cal = load_calibration(calibration, max_depth=recipe.max_depth, g_max=recipe.g_max,
                                   base_dir=path.parent)
        if mask is not None and predict is None:
            predict = True  # the mask exposed, not the recipe's own levels
        from ..pipeline.render_recipe import forward_model_for

        recipe_model = forward_model_for(recipe, cal, psf=psf, machine=profile)
        the_psf = recipe_model.psf
        tone = recipe.tone
        info["design"].update(kind="recipe", max_depth=recipe.max_depth)
    else:
        from .scan import read_height_map

        depth_map = read_height_map(path)
        depth, pixel = depth_map.z, depth_map.pixel
        scene = {}
        if np.any(np.isnan(depth)):
            raise MeasurementError(f"design {path}: the depth map has NaN pixels")
        info["design"].update(kind="depth map")
        gray = None
        if mask is not None:
            gray = _read_mask(Path(mask), depth.shape)
            info["mask"] = {"file": Path(mask).name, "sha256": _sha256(Path(mask))}
        tone = "positive"
        cal = None
        if calibration is not None:
            g_max = 65535 if gray is not None and gray.dtype == np.uint16 else 255
            cal = load_calibration(calibration, max_depth=float(np.max(depth)) or 1.0,
                                   g_max=g_max)
        if the_psf is None and profile is not None:
            the_psf = profile.psf()
    predict = (calibration is not None or psf is not None) if predict is None else predict
    info["design"]["pixel"] = pixel
    model = None
    if scene:
        model = recipe_model
        info["calibration"] = cal.describe() if cal is not None else None
    elif cal is not None:
        response = profile.response(cal.g_max) if profile is not None else None
        model = ForwardModel(cal, pixel, psf=the_psf, response=response, tone=tone)
        info["calibration"] = cal.describe()
    info["machine"] = _machine_info(profile)
    if model is not None:
        info["response"] = model.gray_response.describe()
    if the_psf is not None:
        info["psf"] = the_psf.describe()
    predicted = None
    if predict:
        if model is None:
            raise MeasurementError("a prediction needs the calibration the mask was exposed "
                                   "with: give --calibration")
        if gray is None:
            raise MeasurementError(f"design {path}: a prediction needs the mask's gray levels: "
                                   f"give --mask MASK.tif")
        predicted = model.predict(gray)
    return Expected(depth=np.asarray(depth, dtype=np.float64), pixel=float(pixel), gray=gray,
                    predicted=predicted, info=info, model=model,
                    g_max=cal.g_max if cal is not None else 255, **scene)


def _machine(spec):
    """The machine profile of ``--machine`` (a name, a path or a profile), or None."""
    if spec is None:
        return None
    from ..machines.profile import MachineProfile, load_machine

    if isinstance(spec, MachineProfile):
        return spec
    return load_machine(spec, base_dir=Path.cwd(), where="--machine")


def _machine_info(profile) -> dict:
    """What a report says of the machine: its name and file, or that none was given (the
    response then linear, e = g / g_max, and the PSF the recipe's or the option's)."""
    if profile is None:
        return {"name": None, "note": "no machine profile: the gray response is linear "
                                      "(e = g / g_max) unless stated otherwise"}
    out = {"name": profile.name, "file": Path(profile.file).name if profile.file else None}
    if profile.file and Path(profile.file).is_file():
        out["sha256"] = hashlib.sha256(Path(profile.file).read_bytes()).hexdigest()
    for key in ("response", "psf"):
        if key in profile.sources:
            out[f"{key}_source"] = profile.sources[key]
    return out


def _unmirrored(gray: np.ndarray, mirror: str) -> np.ndarray:
    """A written mask back in design orientation (undoing the recipe's ``mirror``)."""
    if mirror == "x":
        return gray[:, ::-1]
    if mirror == "y":
        return gray[::-1]
    return gray
