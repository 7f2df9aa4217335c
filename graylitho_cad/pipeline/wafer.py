"""A wafer written as GDSII or OASIS: the die once, as a cell, placed on every site (or, for a
raster machine, the die's mask once and the list of sites it is stepped to).

The die recipe becomes one cell: hierarchical (its arrays as cells, see
:mod:`graylitho_cad.pipeline.hierarchy`) when it can be, else its flat mask's polygons. The top
cell places it on every site of :meth:`~graylitho_cad.design.wafer.Wafer.sites`, one AREF per
row of sites, in wafer coordinates (µm, origin at the wafer's centre). A wafer map (PNG) shows
the wafer, the usable circle and the sites.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..design.wafer import Wafer
from ..machines.profile import MachineProfile
from .results import Sidecar

#: Side of the wafer map, pixels.
MAP_SIDE = 1000


def die_cell(library, die, *, rules=None, cache: bool = True, flat: bool = False) -> tuple:
    """The die recipe as a cell ``DIE`` of ``library``, what it holds and its calibration: its
    arrays as cells when it allows it and not ``flat``, else its flat mask's polygons."""
    from ..exposure.mask import mirrored
    from ..io.gds import WriterRules, layer_map, level_polygons, level_rectangles
    from .hierarchy import build_cells, why_flat
    from .render_recipe import prepare, render_prepared

    prepared = prepare(die, cache=cache)
    reason = "asked for flat" if flat else why_flat(prepared)
    if reason is None:
        cell, info = build_cells(library, prepared, name="DIE", rules=rules)
        return cell, {"written": "hierarchical", **_plain(info)}, prepared.calibration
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
                  "polygons": count, "split": split, "warnings": rendering.warnings}, \
        prepared.calibration


def _plain(info: dict) -> dict:
    return {**{k: v for k, v in info.items() if k != "layers"},
            "layers": {str(k): v for k, v in info["layers"].items()}}


def wafer_map(wafer: Wafer, sites: np.ndarray, die_size: tuple[float, float]) -> bytes:
    """PNG bytes of :func:`wafer_figure`."""
    from ..io import plotstyle as style

    return style.png_bytes(wafer_figure(wafer, sites, die_size))


def wafer_figure(wafer: Wafer, sites: np.ndarray, die_size: tuple[float, float]):
    """A matplotlib Figure of the wafer in µm (origin at its centre): its outline with the
    notch at the bottom, the usable circle (dashed), each site's die (filled, labelled "row,col"
    as the sidecar lists them when the label fits the die), and the site count and die size in
    the title."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    from ..io import plotstyle as style

    w, h = die_size
    radius = wafer.diameter / 2
    side = MAP_SIDE / style.DPI
    fig = style.figure(side, side, title=(
        f"{wafer.source.name if wafer.source else 'wafer'}: {len(sites)} sites of "
        f"{w:g} x {h:g} µm dies ({wafer.die.name}) on a {wafer.diameter / 1000:g} mm wafer, "
        f"edge exclusion {wafer.exclusion:g} µm"))
    ax = style.axes(fig, 1, 1, 1)
    ax.set_aspect("equal")
    notch = radius * 0.025
    ax.add_patch(Circle((0, 0), radius, fill=False, lw=1.4, color="#222222", label="wafer"))
    ax.add_patch(Polygon([(-notch, -radius), (0, -radius + notch * 1.5), (notch, -radius)],
                         closed=True, color="white", ec="#222222", lw=1.0,
                         label="notch (bottom)"))
    ax.add_patch(Circle((0, 0), wafer.usable_radius, fill=False, ls="--", lw=0.9,
                        color="#888888", label=f"usable (r = {wafer.usable_radius:g} µm)"))
    for k, (_, _, x, y) in enumerate(sites.tolist()):
        ax.add_patch(Rectangle((x - w / 2, y - h / 2), w, h, fc="#4668be", ec="white", lw=0.4,
                               label="die" if k == 0 else "_die"))
    margin = radius * 1.06
    ax.set_xlim(-margin, margin)
    ax.set_ylim(-margin, margin)
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    ax.grid(False)
    _site_labels(fig, ax, sites, (w, h))
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _site_labels(fig, ax, sites: np.ndarray, die_size: tuple[float, float]) -> None:
    """Each site's "row,col" in its die, when the longest label fits the die drawn."""
    if not len(sites):
        return
    w, h = die_size
    fig.canvas.draw()
    (x0, y0), (x1, y1) = ax.transData.transform([(0, 0), (w, h)])
    width_px, height_px = abs(x1 - x0), abs(y1 - y0)
    longest = max(len(f"{int(r)},{int(c)}") for r, c, _, _ in sites.tolist())
    size = min(8.0, height_px * 0.5 * 72 / fig.dpi)
    if size < 4 or longest * 0.62 * size * fig.dpi / 72 > width_px * 0.9:
        return  # too small to read: the sidecar lists every site
    for r, c, x, y in sites.tolist():
        ax.text(x, y, f"{int(r)},{int(c)}", ha="center", va="center", fontsize=size,
                color="white")


def write_wafer(wafer: Wafer, mask, *, preview=None, rules=None, force: bool = False,
                cache: bool = True, flat: bool = False) -> Sidecar:
    """Write the wafer's GDSII or OASIS file (and its wafer map), with a sidecar listing every
    site; returns the sidecar written. The die is one cell placed on every site; ``flat``
    writes its polygons in it, not its arrays as cells."""
    import gdstk

    from .._version import __version__
    from ..design.recipe import load_recipe
    from ..io.atomic import atomic_path, write_bytes
    from ..io.commit import OutputSet
    from ..io.sidecar import file_sha256, write_sidecar
    from .hierarchy import new_library, save_library
    from .outputs import layer_properties, write_layer_properties
    from .render_recipe import sidecar_path

    die = load_recipe(wafer.die)
    size = (die.canvas.width, die.canvas.height)
    sites = wafer.sites(size)
    library = new_library()
    cell, info, calibration = die_cell(library, die, rules=rules, cache=cache,
                                       flat=flat)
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
    with OutputSet(mask, sidecar=sidecar_path(mask),
                   others=(preview, *layer_properties(mask)), force=force) as out:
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
        write_layer_properties(out, mask, {int(k): v for k, v in info["layers"].items()},
                               calibration, payload)
        write_sidecar(out.part(sidecar_path(mask)), payload, force=True)
    return Sidecar.of(sidecar_path(mask), payload)


def sites_text(sites: np.ndarray, *, file: str) -> str:
    """``STEM.sites.csv``: one row a site, in the columns of an exposure-field manifest
    (``field,row,col,file,x,y``; x, y the die's centre on the wafer, µm)."""
    lines = ["field,row,col,file,x,y"]
    for number, (row, col, x, y) in enumerate(sites.tolist(), start=1):
        lines.append(f"{number},{int(row)},{int(col)},{file},{x:.6g},{y:.6g}")
    return "\n".join(lines) + "\n"


def write_wafer_raster(wafer: Wafer, mask, *, preview=None, force: bool = False,
                       cache: bool = True) -> Sidecar:
    """A wafer for a raster machine: the die's mask once (``mask``, any image format) and
    ``STEM.sites.csv``, where the machine steps it (one row a site), with the wafer map and a
    sidecar listing the sites; returns the sidecar written."""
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


@dataclass(frozen=True)
class WaferRendering:
    """A wafer ready to write (see :func:`render_wafer`): the die is rendered by
    :meth:`write` in the form the output's format takes (cells placed on every site for GDSII
    or OASIS; the die's mask once and its site list for an image).

    Attributes
    ----------
    wafer : Wafer
        The wafer: its diameter, die recipe, pitch, edge exclusion and offset, µm.
    machine : MachineProfile or None
        The machine profile whose writer rules bound a GDSII or OASIS wafer's polygons.
    flat : bool
        Write the die's polygons in its cell, not its arrays as cells.
    cache : bool
        Reuse tessellations from the on-disk cache.
    """

    wafer: Wafer
    machine: MachineProfile | None = None
    flat: bool = False
    cache: bool = True

    def write(self, path: str | Path, *, preview: str | Path | None = None,
              force: bool = False) -> Sidecar:
        """Write the wafer as ``graylitho render WAFER.yaml -o PATH`` does, as one set:
        a ``.gds`` or ``.oas`` path gets the die once as a cell placed on every site; an image
        (``.tif``, ``.png``, ``.bmp``) gets the die's mask and ``STEM.sites.csv``, where a
        raster machine steps it. ``preview`` is the wafer map (PNG).

        ``flat`` applies to GDSII and OASIS alone.

        Raises
        ------
        UsageError
            A ``.dxf`` path (a wafer is not written as DXF).
        OutputExistsError
            An output exists and ``force`` is False, or an output is an input.
        """
        from ..io.mask_file import mask_format
        from .render_recipe import check_outputs

        wafer = self.wafer
        check_wafer_output(wafer.source if wafer.source is not None else "the wafer", path)
        check_outputs(path, preview=preview, force=force)
        if mask_format(path) not in ("gds", "oas"):  # an image: the die's own mask
            return write_wafer_raster(self.wafer, path, preview=preview, force=force,
                                      cache=self.cache)
        rules = self.machine.writer_rules() if self.machine is not None else None
        return write_wafer(self.wafer, path, preview=preview, rules=rules, force=force,
                           cache=self.cache, flat=self.flat)


def check_wafer_output(where: str | Path, mask: str | Path) -> None:
    """Refuse a DXF wafer (``where`` names the wafer file): GDSII or OASIS, or an image for a
    raster machine."""
    from ..errors import UsageError
    from ..io.mask_file import mask_format

    if mask_format(mask) == "dxf":
        raise UsageError(f"{where}: a wafer is written as GDSII or OASIS (-o WAFER.gds or "
                         f"WAFER.oas), or for a raster machine as the die's image and its site "
                         f"list (-o DIE.tif), not .dxf")


def load_wafer(path: str | Path) -> Wafer:
    """The wafer of a wafer file (a YAML mapping with a ``wafer:`` key), validated."""
    from ..design.recipe import parse_yaml_mapping, read_text
    from ..design.wafer import parse_wafer

    return parse_wafer(parse_yaml_mapping(read_text(path), source=str(path),
                                          what="a wafer file is a mapping"), source=path)


def render_wafer(wafer: Wafer | str | Path, *,
                 machine: MachineProfile | str | None = None, flat: bool = False,
                 cache: bool = True) -> WaferRendering:
    """A wafer of dies, from a :class:`~graylitho_cad.design.wafer.Wafer` or the path of a
    wafer file; ``.write(path)`` renders the die and writes the wafer as ``graylitho render
    WAFER.yaml`` does (GDSII/OASIS by suffix, or an image and its site list).

    Parameters
    ----------
    wafer : Wafer or path
    machine : MachineProfile or str, optional
        A profile (or its name or path), checked complete, whose writer rules bound the
        polygons of a GDSII or OASIS wafer.
    flat : bool
        Write the die's polygons in one cell, not its arrays as cells.
    cache : bool
        Reuse tessellations from the on-disk cache.
    """
    from .machine_outputs import machine_for

    if not isinstance(wafer, Wafer):
        wafer = load_wafer(wafer)
    profile = machine if isinstance(machine, MachineProfile) else \
        machine_for(_NoMachine(), machine)
    if profile is not None:
        profile.require_complete()
    return WaferRendering(wafer=wafer, machine=profile, flat=flat, cache=cache)


class _NoMachine:
    """Settings that name no machine (a wafer file names none: only ``machine=`` does)."""

    machine = None
