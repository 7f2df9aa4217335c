"""Simulating a mask: its predicted depth tile by tile, each tile with a halo as wide as the
kernel, so that the numbers equal those of one piece."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .model import ForwardModel


def predict_tiles(gray: np.ndarray, model: ForwardModel, *,
                  tile: int) -> Iterator[tuple[tuple[int, int], np.ndarray]]:
    """``((r0, c0), predicted tile)`` for every ``tile`` x ``tile`` window in row-major order.

    Each window is predicted from the mask around it out to the kernel's reach (the canvas is
    dark beyond its edges), so the tiles agree with :meth:`ForwardModel.predict` of the whole.
    """
    rows, cols = gray.shape
    halo = model.halo
    for r0 in range(0, rows, tile):
        for c0 in range(0, cols, tile):
            r1, c1 = min(rows, r0 + tile), min(cols, c0 + tile)
            a0, b0 = max(0, r0 - halo), max(0, c0 - halo)
            a1, b1 = min(rows, r1 + halo), min(cols, c1 + halo)
            part = model.predict(gray[a0:a1, b0:b1])
            yield (r0, c0), part[r0 - a0:r1 - a0, c0 - b0:c1 - b0]


def predict(gray: np.ndarray, model: ForwardModel, *, tile: int | None = None) -> np.ndarray:
    """The predicted depth of a whole mask, in one piece or assembled from tiles."""
    if tile is None:
        return model.predict(gray)
    out = np.empty(gray.shape)
    for (r0, c0), part in predict_tiles(gray, model, tile=tile):
        out[r0:r0 + part.shape[0], c0:c0 + part.shape[1]] = part
    return out


def shape_errors(predicted: np.ndarray, design: np.ndarray, items, *, pixel: float,
                 height: float, max_depth: float) -> list[dict]:
    """RMS and largest error inside each scene item's footprint (its bounding box), µm."""
    from .model import depth_error

    rows, cols = design.shape
    out = []
    for item in items:
        (x0, y0), (x1, y1) = item.footprint()
        c0, c1 = max(0, int(np.floor(x0 / pixel))), min(cols, int(np.ceil(x1 / pixel)))
        r0, r1 = max(0, int(np.floor((height - y1) / pixel))), \
            min(rows, int(np.ceil((height - y0) / pixel)))
        if r1 <= r0 or c1 <= c0:
            continue
        stats = depth_error(predicted[r0:r1, c0:c1], design[r0:r1, c0:c1], max_depth=max_depth)
        out.append({"shape": item.label, "footprint_um": [float(x0), float(y0), float(x1),
                                                         float(y1)], **stats})
    return out
