"""The interactive view: one self-contained HTML page (no server, no network) with the design
depth, the mask and the predicted relief as 2-D maps (pan, zoom, µm axes, cursor readout), a 3-D
relief (orbit, zoom, vertical exaggeration), a profile tool and the render's facts.

The maps are embedded compactly: each is quantized (16 bits over its own range for depths, the
levels themselves for the mask), differenced along its rows, deflated and base64-encoded; the
page (``view.html`` and its script ``view.js`` beside this module, a few hundred lines of plain
JavaScript with WebGL2) inflates them with the browser's ``DecompressionStream``. Maps above
:data:`MAX_MAP_PIXELS` keep every ``stride``-th pixel; the 3-D mesh keeps at most
:data:`MESH_SIDE` samples a side. The same arrays give the same bytes.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
import zlib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from .atomic import write_bytes

#: Maps up to this many pixels are embedded at full resolution; larger ones are decimated.
MAX_MAP_PIXELS = 4_200_000
#: The 3-D relief keeps at most this many samples along its longer side.
MESH_SIDE = 400


def map_stride(shape: tuple[int, int], max_pixels: int = MAX_MAP_PIXELS) -> int:
    """The smallest stride that keeps a map of ``shape`` within ``max_pixels``.

    >>> map_stride((1080, 1920)), map_stride((20000, 20000))
    (1, 10)
    """
    return max(1, math.ceil(math.sqrt(shape[0] * shape[1] / max_pixels)))


def encode_map(values: np.ndarray, *, stride: int = 1, levels: bool = False) -> dict:
    """One map for the page: ``values`` (row 0 at the top) kept every ``stride``-th pixel,
    quantized, row-differenced, deflated and base64-encoded.

    Levels (``levels=True``) are kept exactly (8 or 16 bits); other values become 16-bit steps
    of (max − min) / 65535 from their minimum (0.23 nm for a 15 µm range).
    """
    kept = np.asarray(values)[::stride, ::stride]
    q: np.ndarray  # the quantized values, 8 or 16 bits
    if levels:
        bits = 8 if kept.dtype.itemsize == 1 else 16
        q, scale, offset = kept.astype(np.uint8 if bits == 8 else np.uint16), 1.0, 0.0
    else:
        kept = kept.astype(np.float64)
        bits, offset = 16, float(kept.min()) if kept.size else 0.0
        span = float(kept.max()) - offset if kept.size else 0.0
        scale = span / 65535 if span > 0 else 1.0
        q = np.rint((kept - offset) / scale).astype(np.uint16)
    delta = q.copy()
    delta[:, 1:] = q[:, 1:] - q[:, :-1]  # unsigned: wraps, and the page adds back mod 2^bits
    raw = delta.astype("<u2" if bits == 16 else "u1").tobytes()
    return {"rows": int(kept.shape[0]), "cols": int(kept.shape[1]), "stride": int(stride),
            "bits": bits, "scale": scale, "offset": offset,
            "data": base64.b64encode(zlib.compress(raw, 9)).decode("ascii")}


def view_data(*, pixel: float, max_depth: float, polarity: str, g_max: int,
              design: np.ndarray | None = None, gray: np.ndarray | None = None,
              predicted: np.ndarray | None = None, reach: float | None = None,
              fields: Sequence[tuple[float, float, float, float]] = (),
              facts: Sequence[tuple[str, str]] = (), title: str = "",
              sampled: tuple[int, tuple[int, int]] | None = None,
              scan: dict | None = None) -> dict:
    """The page's data: the maps (each optional, all on one grid, row 0 at the top) and what
    the page prints about them.

    Parameters
    ----------
    pixel : float, > 0
        Pixel size, µm.
    max_depth : float, > 0
        The design's deepest depth, µm: the colour range of depth maps starts at 0 and ends here
        (or at the deepest value shown, if deeper).
    polarity : "resist" or "mold"
        How depth becomes the 3-D surface (``max_depth − depth`` or ``depth``).
    g_max : int
        Largest gray level.
    design, predicted : (rows, cols) ndarray, optional
        Design and predicted depth, µm.
    gray : (rows, cols) ndarray, optional
        The mask's levels, as rendered (not mirrored).
    reach : float, optional
        The calibration's deepest depth, µm, marked on the colour bar.
    fields : list of (x0, y0, x1, y1)
        Exposure fields, µm, drawn as a grid.
    facts : list of (str, str)
        Name and value of each fact, shown in a table.
    sampled : (stride, (rows, cols)), optional
        The maps are already every ``stride``-th pixel of a canvas of (rows, cols) pixels
        (a mask too large to hold its prediction whole); by default they are the whole canvas,
        decimated here when larger than :data:`MAX_MAP_PIXELS`.
    scan : dict, optional
        A measured profile: its ``line`` (x0, y0, x1, y1; µm) and, along it, distances ``u``
        and measured ``depth`` (µm), drawn in the profile when that line is shown.
    """
    shown = [a for a in (design, gray, predicted) if a is not None]
    if not shown:
        raise ValueError("view_data needs at least one map")
    shape = np.shape(shown[0])
    if sampled is None:
        (rows, cols), stride, step = shape, map_stride(shape), map_stride(shape)
    else:
        stride, (rows, cols) = sampled
        step = 1
    maps = {}
    for name, values in (("design", design), ("gray", gray), ("predicted", predicted)):
        if values is not None:
            if np.shape(values) != shape:
                raise ValueError(f"view_data: the {name} map is {np.shape(values)}, not "
                                 f"{shape}")
            maps[name] = encode_map(values, stride=step, levels=name == "gray")
            maps[name]["stride"] = int(stride)
    deepest = max(float(np.max(a)) for a in (design, predicted) if a is not None) \
        if design is not None or predicted is not None else 0.0
    return {"pixel": pixel, "rows": rows, "cols": cols, "width": cols * pixel,
            "height": rows * pixel, "max_depth": max_depth, "polarity": polarity,
            "g_max": g_max, "reach": reach, "depth_top": max(max_depth, deepest),
            "fields": [list(map(float, f)) for f in fields], "mesh_side": MESH_SIDE,
            "facts": [[str(k), str(v)] for k, v in facts], "title": title, "maps": maps,
            "scan": scan}




def view_html(data: dict) -> bytes:
    """The page for :func:`view_data`'s ``data``, as UTF-8 bytes."""
    here = resources.files(__package__)
    page = here.joinpath("view.html").read_text(encoding="utf-8")
    script = here.joinpath("view.js").read_text(encoding="utf-8")
    text = json.dumps(data, separators=(",", ":"), sort_keys=True, ensure_ascii=True)
    # Inside <script>, "</script" ends the element and "<!--" with "<script" changes how the
    # rest is read: the JSON carries no "<" (nor ">", "&") at all, only their escapes.
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    title = html.escape(data.get("title") or "graylitho view")
    # One pass, so that nothing substituted is substituted again.
    parts = {"@TITLE@": title, "@DATA@": text, "@SCRIPT@": script}
    return re.sub("@(TITLE|DATA|SCRIPT)@", lambda m: parts[m.group(0)], page).encode("utf-8")


def write_view(path: str | os.PathLike, data: dict, *, force: bool = False) -> Path:
    """Write :func:`view_html` of ``data`` to ``path`` atomically."""
    return write_bytes(path, view_html(data), force=force)
