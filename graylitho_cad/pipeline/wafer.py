"""A wafer written as GDSII or OASIS: the die once, as a cell, placed on every site (or, for a
raster machine, the die's mask once and the list of sites it is stepped to).

The die recipe becomes one cell: hierarchical (its arrays as cells, see
:mod:`graylitho_cad.pipeline.hierarchy`) when it can be, else its flat mask's polygons. The top
cell places it on every site of :meth:`~graylitho_cad.design.wafer.Wafer.sites`, one AREF per
row of sites, in wafer coordinates (µm, origin at the wafer's centre). A wafer map (PNG) shows
the wafer, the usable circle and the sites.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..design.wafer import Wafer

#: Side of the wafer map, pixels.
MAP_SIDE = 1000


def die_cell(library, die, *, rules=None, cache: bool = True) -> tuple:
    """The die recipe as a cell ``DIE`` of ``library`` and what it holds."""
    from ..exposure.mask import mirrored
    from ..io.gds import WriterRules, layer_map, level_polygons, level_rectangles
    from .hierarchy import build_cells, why_flat
    from .render_recipe import prepare, render_prepared

    prepared = prepare(die, cache=cache)
    reason = why_flat(prepared)
    if reason is None:
        cell, info = build_cells(library, prepared, name="DIE", rules=rules)
        return cell, {"written": "hierarchical", **_plain(info)}
    rules = rules or WriterRules()
    rendering = render_prepared(prepared, keep=())
    gray = mirrored(rendering.gray, die.mirror)
    cell = library.new_cell("DIE")
    levels, rects = level_rectangles(gray)
    split, count = [], 0
    table = layer_map(gray)
    for level, layer in table.items():
        a, b = np.searchsorted(levels, [level, level + 1])
        splits: list = []
        polygons = level_polygons(rects[a:b], rows=gray.shape[0], pixel=die.canvas.pixel,
                                  layer=layer, max_vertices=rules.limit("gds"),
                                  simple=rules.simple, splits=splits)
        cell.add(*polygons)
        count += len(polygons)
        split += [{"level": level, **s} for s in splits]
    return cell, {"written": f"flat ({reason})", "layers": {str(k): v for k, v in table.items()},
                  "polygons": count, "split": split, "warnings": rendering.warnings}


def _plain(info: dict) -> dict:
    return {**{k: v for k, v in info.items() if k != "layers"},
            "layers": {str(k): v for k, v in info["layers"].items()}}


def wafer_map(wafer: Wafer, sites: np.ndarray, die_size: tuple[float, float]) -> bytes:
    """PNG of the wafer (outline), the usable circle (dashed grey) and each site (filled)."""
    import io

    from PIL import Image, ImageDraw

    scale = (MAP_SIDE - 20) / wafer.diameter
    centre = MAP_SIDE / 2

    def px(x, y):
        return centre + x * scale, centre - y * scale

    image = Image.new("RGB", (MAP_SIDE, MAP_SIDE), "white")
    draw = ImageDraw.Draw(image)
    r = wafer.diameter / 2 * scale
    draw.ellipse([centre - r, centre - r, centre + r, centre + r], outline="black", width=2)
    u = wafer.usable_radius * scale
    draw.ellipse([centre - u, centre - u, centre + u, centre + u], outline=(150, 150, 150))
    w, h = die_size
    for _, _, x, y in sites.tolist():
        x0, y1 = px(x - w / 2, y - h / 2)
        x1, y0 = px(x + w / 2, y + h / 2)
        gap = "white" if w * scale >= 4 and h * scale >= 4 else None  # each die seen apart
        draw.rectangle([x0, y0, max(x0, x1 - 1), max(y0, y1 - 1)], fill=(70, 110, 190),
                       outline=gap)
    out = io.BytesIO()
    image.save(out, format="PNG")
    return out.getvalue()


def write_wafer(wafer: Wafer, mask, *, preview=None, rules=None, force: bool = False,
                cache: bool = True) -> dict:
    """Write the wafer's GDSII or OASIS file (and its wafer map), with a sidecar listing every
    site; returns the sidecar's content."""
    import gdstk

    from .._version import __version__
    from ..design.recipe import load_recipe
    from ..io.atomic import atomic_path, write_bytes
    from ..io.commit import OutputSet
    from ..io.sidecar import file_sha256, write_sidecar
    from .hierarchy import new_library, save_library
    from .render_recipe import sidecar_path

    die = load_recipe(wafer.die)
    size = (die.canvas.width, die.canvas.height)
    sites = wafer.sites(size)
    library = new_library()
    cell, info = die_cell(library, die, rules=rules, cache=cache)
    top = library.new_cell("WAFER")
    w, h = size
    rows = []
    for row in np.unique(sites[:, 0]).astype(int).tolist():
        members = sites[sites[:, 0] == row]
        x0, y = members[0, 2] - w / 2, members[0, 3] - h / 2
        step = (members[1, 2] - members[0, 2]) if len(members) > 1 else 0.0
        top.add(gdstk.Reference(cell, (x0, y), columns=len(members), rows=1,
                                spacing=(step, 0.0)))
        rows.append(len(members))
    with OutputSet(mask, sidecar=sidecar_path(mask), others=(preview,), force=force) as out:
        with atomic_path(out.part(mask), force=True) as tmp:
            save_library(library, Path(mask), tmp)
        if preview:
            write_bytes(out.part(preview), wafer_map(wafer, sites, size), force=True)
        payload: dict[str, Any] = {
            "graylitho_cad": __version__,
            "recipe_file": wafer.source.name if wafer.source else None,
            "wafer": {"diameter_um": wafer.diameter, "exclusion_um": wafer.exclusion,
                      "usable_radius_um": wafer.usable_radius,
                      "pitch_um": list(wafer.pitch or size), "offset_um": list(wafer.offset),
                      "origin": "the wafer's centre, x right, y up, µm"},
            "die": {"file": wafer.die.name, "sha256": file_sha256(wafer.die),
                    "size_um": list(size), "cell": cell.name, **info},
            "image": {"file": Path(mask).name, "sha256": file_sha256(out.part(mask)),
                      "layout": "hierarchical: the die once, one AREF per row of sites"},
            "preview_file": Path(preview).name if preview else None,
            "sites": {"count": len(sites), "rows": len(rows),
                      "columns": "site (row, col): rows from the top, columns from the left",
                      "each": [{"row": int(r), "col": int(c), "x": round(float(x), 6),
                                "y": round(float(y), 6)} for r, c, x, y in sites.tolist()]},
        }
        payload["warnings"] = list(info.get("warnings", []))
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return payload


def sites_text(sites: np.ndarray, *, file: str) -> str:
    """``STEM.sites.csv``: one row a site, in the columns of an exposure-field manifest
    (``field,row,col,file,x,y``; x, y the die's centre on the wafer, µm)."""
    lines = ["field,row,col,file,x,y"]
    for number, (row, col, x, y) in enumerate(sites.tolist(), start=1):
        lines.append(f"{number},{int(row)},{int(col)},{file},{x:.6g},{y:.6g}")
    return "\n".join(lines) + "\n"


def write_wafer_raster(wafer: Wafer, mask, *, preview=None, force: bool = False,
                       cache: bool = True) -> dict:
    """A wafer for a raster machine: the die's mask once (``mask``, any image format) and
    ``STEM.sites.csv``, where the machine steps it (one row a site), with the wafer map and a
    sidecar listing the sites; returns the sidecar's content."""
    from ..design.recipe import load_recipe
    from ..io.atomic import check_outputs_writable
    from ..io.sidecar import file_sha256
    from .render_recipe import check_outputs, render, write_outputs

    mask = Path(mask)
    manifest = mask.with_name(f"{mask.stem}.sites.csv")
    check_outputs(mask, force=force)
    check_outputs_writable([mask, manifest, *([preview] if preview else [])], force=force,
                           names="the die's mask, the site list and the wafer map")
    die = load_recipe(wafer.die)
    size = (die.canvas.width, die.canvas.height)
    sites = wafer.sites(size)
    rendering = render(die, keep=(), cache=cache)
    extra = {manifest: sites_text(sites, file=mask.name).encode()}
    if preview:
        extra[Path(preview)] = wafer_map(wafer, sites, size)

    def amend(payload: dict, part) -> None:
        # The mask, site list, map and this sidecar are one committed set.
        payload["wafer"] = {"file": wafer.source.name if wafer.source else None,
                            "diameter_um": wafer.diameter, "exclusion_um": wafer.exclusion,
                            "usable_radius_um": wafer.usable_radius,
                            "pitch_um": list(wafer.pitch or size),
                            "offset_um": list(wafer.offset),
                            "die_file": wafer.die.name, "die_sha256": file_sha256(wafer.die),
                            "origin": "the wafer's centre, x right, y up, µm",
                            "sites_file": manifest.name,
                            "sites_sha256": file_sha256(part(manifest)), "sites": len(sites)}
        payload["preview_file"] = Path(preview).name if preview else None
        payload["warnings"] = list(rendering.warnings)

    return write_outputs(rendering, mask, force=force, extra=extra, amend=amend)
