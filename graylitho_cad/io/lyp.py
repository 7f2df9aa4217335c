"""KLayout layer properties (``.lyp``) for a GDSII or OASIS mask: one entry a layer, named by its
gray level and the depth that level develops, filled solid in a colour of a ramp.

``MASK.gds`` gets ``MASK.lyp`` beside it (:func:`lyp_path`); KLayout reads it with *File > Load
Layer Properties* (or ``klayout MASK.gds -l MASK.lyp``), so the mask shows as a picture of its
depths, not as one arbitrary colour per level. With the depths known the colours are the
previews' depth ramp (viridis: shallow dark, deep bright); without, a gray ramp of the level
(level 0 black, the largest white). The same layers give the same bytes.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from xml.sax.saxutils import escape

from .atomic import write_bytes


def lyp_path(mask: str | os.PathLike) -> Path:
    """``MASK.lyp`` beside ``MASK.gds`` (or ``MASK.oas``)."""
    return Path(mask).with_suffix(".lyp")


def _hex(rgb) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(round(v)) for v in rgb))


def layer_colour(level: int, *, depth: float | None, top: float, g_max: int) -> str:
    """``#rrggbb`` of a layer: its depth on the depth ramp (0..``top``), else its gray level on
    a gray ramp (0..``g_max``).

    >>> layer_colour(255, depth=None, top=0.0, g_max=255), layer_colour(0, depth=0.0, top=1.0,
    ...                                                                  g_max=255)
    ('#ffffff', '#440154')
    """
    import numpy as np

    from .preview import false_colour

    if depth is None:
        value = 255 * level / g_max if g_max > 0 else 0
        return _hex((value, value, value))
    return _hex(false_colour(np.array([depth], dtype=np.float64), top)[0])


def lyp_text(layers: Mapping[int, int], *, depths: Mapping[int, float] | None = None,
             g_max: int = 255, datatype: int = 0) -> str:
    """The ``.lyp`` XML of gray level -> GDSII layer ``layers`` (each level's developed depth,
    µm, in ``depths`` when known)."""
    shown = {level: depths.get(level) for level in layers} if depths else {}
    known = [d for d in shown.values() if d is not None]
    top = max(known, default=0.0)
    lines = ['<?xml version="1.0" encoding="utf-8"?>', "<layer-properties>"]
    for level, layer in sorted(layers.items()):
        depth = shown.get(level)
        colour = layer_colour(level, depth=depth, top=top, g_max=g_max)
        name = f"gray {level}" + (f": {depth:.4g} µm deep" if depth is not None else "")
        lines += [" <properties>",
                  f"  <frame-color>{colour}</frame-color>",
                  f"  <fill-color>{colour}</fill-color>",
                  "  <frame-brightness>0</frame-brightness>",
                  "  <fill-brightness>0</fill-brightness>",
                  "  <dither-pattern>I0</dither-pattern>",
                  "  <line-style/>",
                  "  <valid>true</valid>",
                  "  <visible>true</visible>",
                  "  <transparent>false</transparent>",
                  "  <width>1</width>",
                  "  <marked>false</marked>",
                  "  <xfill>false</xfill>",
                  "  <animation>0</animation>",
                  f"  <name>{escape(name)}</name>",
                  f"  <source>{int(layer)}/{int(datatype)}@1</source>",
                  " </properties>"]
    lines += ["</layer-properties>", ""]
    return "\n".join(lines)


def level_depths(levels, calibration) -> dict[int, float]:
    """The depth, µm, each gray level of ``levels`` develops under ``calibration``."""
    import numpy as np

    levels = sorted(int(v) for v in levels)
    if not levels:
        return {}
    depth = calibration.gray_to_depth(np.array(levels, dtype=np.int64))
    return {level: round(float(d), 6) for level, d in zip(levels, np.atleast_1d(depth))}


def write_lyp(path: str | os.PathLike, layers: Mapping[int, int], *,
              depths: Mapping[int, float] | None = None, g_max: int = 255,
              force: bool = False) -> Path:
    """Write :func:`lyp_text` to ``path`` atomically."""
    return write_bytes(path, lyp_text(layers, depths=depths, g_max=g_max).encode("utf-8"),
                       force=force)
