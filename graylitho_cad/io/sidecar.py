"""The provenance sidecar: a deterministic JSON beside each mask."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .atomic import write_bytes


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def sidecar_for(mask: str | os.PathLike) -> Path:
    """Where the provenance JSON of a mask goes, beside it: ``MASK.json`` for a ``.tif`` mask,
    ``MASK.EXT.json`` for any other (``o.png.json``, ``o.bmp.json``, ``o.tiff.json``), so masks
    of one stem in several formats each keep their own sidecar."""
    mask = Path(mask)
    if mask.suffix.lower() == ".tif":
        return mask.with_suffix(".json")
    return mask.with_name(mask.name + ".json")


def write_sidecar(path: str | os.PathLike, payload: dict, *, force: bool = False) -> Path:
    """Write ``payload`` as sorted, indented JSON (no timestamps: reruns give the same bytes)."""
    text = json.dumps(payload, indent=2, sort_keys=True, ensure_ascii=False, default=str)
    return write_bytes(path, (text + "\n").encode("utf-8"), force=force)
