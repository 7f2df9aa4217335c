"""The running depth-error sums of tiled renders, judged by exact sums written out in Python."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graylitho_cad.exposure.forward import model as forward
from graylitho_cad.exposure.forward.model import ErrorSums


def reference(predicted: np.ndarray, design: np.ndarray, max_depth: float) -> dict:
    diff = [p - d for p, d in zip(predicted.ravel().tolist(), design.ravel().tolist())]
    return {"rms": math.sqrt(math.fsum(x * x for x in diff) / len(diff)),
            "max": max(abs(x) for x in diff),
            "off": sum(abs(x) > 0.05 * max_depth for x in diff), "n": len(diff)}


@pytest.mark.parametrize("block", [forward.SUM_BLOCK, 1000, 7])
def test_sums_over_tiles_are_the_sums_of_the_whole(monkeypatch, block):
    monkeypatch.setattr(forward, "SUM_BLOCK", block)
    rng = np.random.default_rng(3)
    design = rng.uniform(0, 15, (300, 257))
    predicted = design + rng.normal(0, 0.4, design.shape)
    predicted[::17, ::5] += 3.0  # some pixels far off
    kept = predicted.copy(), design.copy()
    whole = reference(predicted, design, 15.0)
    sums = ErrorSums(15.0)
    for r0 in range(0, 300, 64):  # bands, one of them transposed (not C-contiguous)
        tile_p, tile_d = predicted[r0:r0 + 64], design[r0:r0 + 64]
        part = ErrorSums(15.0)
        if r0 == 64:
            part.add(tile_p.T, tile_d.T)
        else:
            part.add(tile_p, tile_d)
        sums.merge(part)
    sums.merge(None)
    got = sums.result()
    assert got["pixels"] == whole["n"]
    assert abs(got["rms_um"] - whole["rms"]) <= 5e-7
    assert got["max_abs_um"] == round(whole["max"], 6)
    assert got["fraction_off"] == round(whole["off"] / whole["n"], 6)
    assert whole["off"] > 0
    # The inputs are not touched.
    assert np.array_equal(predicted, kept[0]) and np.array_equal(design, kept[1])


def test_sums_of_nothing_and_of_a_uint8_prediction():
    sums = ErrorSums(10.0)
    sums.add(np.zeros((0, 4)), np.zeros((0, 4)))
    assert sums.result() == {"rms_um": 0.0, "max_abs_um": 0.0, "fraction_off": 0.0, "pixels": 0}
    sums.add(np.array([[3, 5]], dtype=np.uint8), np.array([[3.0, 4.0]]))
    assert sums.result() == {"rms_um": round(math.sqrt(0.5), 6), "max_abs_um": 1.0,
                             "fraction_off": 0.5, "pixels": 2}
