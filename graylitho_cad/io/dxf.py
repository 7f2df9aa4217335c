"""DXF masks for laser writers: one layer per gray level, each a set of closed polylines (ezdxf).

The polygons are those of the GDSII writer (:mod:`graylitho_cad.io.gds`): each level's pixels
united exactly on the pixel grid, in design µm from the lower-left corner of the image as written
(row 0 at the top, after any ``mirror``). DXF has no holes in a polyline, and a GDSII-style
keyhole (a boundary running out to a hole and back along itself) touches itself, which DXF
readers fill wrongly or refuse; so every polygon with a hole, or touching itself at a corner, is
cut along pixel grid lines into simple pieces, each a closed ``LWPOLYLINE`` on its level's layer,
none overlapping another. A machine profile's ``max_vertices`` bounds the vertices of each piece
the same way. The header states micrometres (``$INSUNITS`` 13, ``$MEASUREMENT`` metric); the file
is written with ezdxf's fixed metadata, so the same mask gives the same bytes.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from ..errors import RecipeError, excerpt
from .atomic import atomic_path
from .gds import WriterRules, layer_map, level_polygons, level_rectangles

#: ``$INSUNITS`` of micrometres.
INSUNITS_MICRONS = 13
#: The DXF version written (AutoCAD 2010: LWPOLYLINE, read by every current reader).
DXF_VERSION = "R2010"
#: Where the polylines go in the text of the document.
ENTITIES = "  2\nENTITIES\n"


#: A field's format in a layer name pattern: an optional fill and alignment, a width of at most
#: two digits and an integer type (``{level:03d}``, ``{layer:>4}``, ``{level:x}``).
_LAYER_SPEC = re.compile(r"^(?:.?[<>=^])?0?[0-9]?[0-9]?[dxXob]?$")


def check_layer_pattern(pattern: str) -> None:
    """Refuse a layer name pattern with any field but ``{level}`` and ``{layer}``, an attribute,
    an index or a conversion of them, or a format other than a small width (``{level:>4}``,
    ``{level:03d}``): a pattern is data, never code or a size to allocate."""
    import string

    rule = (f"layer_names {excerpt(pattern)}: a DXF layer name pattern may use {{level}} and "
            f"{{layer}} only, with at most a width of two digits (e.g. L{{level:03d}})")
    try:
        fields = list(string.Formatter().parse(pattern))
    except ValueError:
        raise RecipeError(rule) from None
    for _, name, spec, conversion in fields:
        if name is None:
            continue
        if name not in ("level", "layer") or conversion or not _LAYER_SPEC.match(spec or ""):
            raise RecipeError(rule)


def layer_names(table: dict[int, int], pattern: str) -> dict[int, str]:
    """The DXF layer name of each level (``pattern`` with ``{level}`` and ``{layer}``)."""
    from ezdxf.lldxf.validator import is_valid_layer_name

    check_layer_pattern(pattern)
    names = {}
    for level, layer in table.items():
        name = pattern.format(level=level, layer=layer)
        if not is_valid_layer_name(name):
            raise RecipeError(f"layer_names {excerpt(pattern)} gives {excerpt(name)} for gray "
                              f"level {level}, "
                              f"not a valid DXF layer name (no <>/\\\":;?*|=` characters)")
        names[level] = name
    if len(set(names.values())) < len(names):
        raise RecipeError(f"layer_names {excerpt(pattern)} gives two gray levels the same DXF "
                          f"layer; "
                          f"use {{level}} in it")
    return names


def write_dxf(path: str | os.PathLike, gray: np.ndarray, *, pixel: float,
              layers: dict[int, int] | None = None, include_zero: bool = False,
              force: bool = False, rules: WriterRules | None = None) -> dict:
    """Write gray levels as a DXF file, one layer per level, atomically.

    Parameters
    ----------
    path : path
        Output ``.dxf``.
    gray : (rows, cols) ndarray of unsigned integers
        The mask as written (row 0 at the top).
    pixel : float, > 0
        Pixel size, µm.
    layers : dict, optional
        Gray level -> layer number (``{layer}`` in the layer names).
    include_zero : bool
        Also write level 0 (no light).
    force : bool
        Overwrite an existing file.
    rules : WriterRules, optional
        ``layer_names`` (default the gray level) and ``max_vertices`` (default none).

    Returns
    -------
    dict
        ``layers`` (level -> DXF layer name), ``polygons`` (level -> closed polylines),
        ``units``, ``max_vertices`` and ``split`` (each polygon cut: ``level``, ``vertices``,
        ``pieces``, ``bbox_um``).
    """
    import ezdxf

    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype.kind != "u":
        raise TypeError(f"write_dxf takes a 2-D unsigned integer array, not {gray.ndim}-D "
                        f"{gray.dtype}")
    rules = rules or WriterRules()
    table = layer_map(gray, layers=layers, include_zero=include_zero)
    names = layer_names(table, rules.layer_names)
    saved = ezdxf.options.write_fixed_meta_data_for_testing
    try:
        ezdxf.options.write_fixed_meta_data_for_testing = True  # no dates, no random GUIDs
        return _write(ezdxf, Path(path), gray, pixel=pixel, table=table, names=names,
                      limit=rules.limit("dxf"), force=force)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = saved


def _polyline_head(handle: str, owner: str, layer: str, count: int) -> str:
    """The DXF text of a closed LWPOLYLINE of ``count`` vertices before its vertices (group
    codes as ezdxf writes them)."""
    return (f"  0\nLWPOLYLINE\n  5\n{handle}\n330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n"
            f"100\nAcDbPolyline\n 90\n{count}\n 70\n1\n")


def _lwpolylines(polygons: list, *, handles: list[str], owner: str, layer: str) -> str:
    """The text of a closed LWPOLYLINE (:func:`_polyline_head`, then ``10 x`` and ``20 y`` of
    each vertex) for every polygon, in order, built at once: each distinct
    coordinate is formatted once (a mask's vertices lie on a few grid lines), the text assembled
    by index."""
    if not polygons:
        return ""
    points = [p.points for p in polygons]
    counts = np.array([len(p) for p in points], np.int64)
    every = np.concatenate(points)
    text = np.empty(len(polygons) + 2 * len(every), object)
    heads = np.arange(len(polygons)) + 2 * (np.cumsum(counts) - counts)
    text[heads] = [_polyline_head(h, owner, layer, n) for h, n in zip(handles, counts.tolist())]
    slots = np.ones(len(text), bool)
    slots[heads] = False
    slots = np.flatnonzero(slots)
    for axis, code in ((0, " 10"), (1, " 20")):
        values, where = np.unique(every[:, axis], return_inverse=True)
        formatted = np.array([f"{code}\n{v!r}\n" for v in values.tolist()], object)
        text[slots[axis::2]] = formatted[where.ravel()]
    return "".join(text.tolist())


def _reserve_handles(doc, count: int) -> list[str]:
    """The next ``count`` handles of the document, as ``count`` calls of
    ``doc.entitydb.next_handle()`` give them (skipping those in use)."""
    generator = doc.entitydb.handles
    start = int(str(generator), 16)
    used = {int(h, 16) for h in doc.entitydb.keys()}  # noqa: SIM118 (a database)
    taken = sorted(u for u in used if u >= start)
    if not taken or taken[0] >= start + count:  # the common case: a free run
        generator.reset(f"{start + count:X}")
        return [f"{h:X}" for h in range(start, start + count)]
    return [doc.entitydb.next_handle() for _ in range(count)]


def _write(ezdxf, path: Path, gray: np.ndarray, *, pixel: float, table: dict, names: dict,
           limit: int | None, force: bool) -> dict:
    rows, cols = gray.shape
    doc = ezdxf.new(DXF_VERSION, units=INSUNITS_MICRONS)
    doc.header["$MEASUREMENT"] = 1  # metric
    width, height = cols * pixel, rows * pixel
    for key, corner in (("$EXTMIN", (0.0, 0.0, 0.0)), ("$EXTMAX", (width, height, 0.0)),
                        ("$LIMMIN", (0.0, 0.0)), ("$LIMMAX", (width, height))):
        doc.header[key] = corner
    owner = doc.modelspace().layout_key
    counts, split, entities = {}, [], []
    levels, rects = level_rectangles(gray)
    for level in table:
        doc.layers.add(names[level])
        start, stop = np.searchsorted(levels, [level, level + 1])
        splits: list = []
        polygons = level_polygons(rects[start:stop], rows=rows, pixel=pixel,
                                  max_vertices=limit, simple=True, splits=splits)
        entities.append(_lwpolylines(polygons, handles=_reserve_handles(doc, len(polygons)),
                                     owner=owner, layer=names[level]))
        counts[level] = len(polygons)
        split += [{"level": level, **s} for s in splits]
    _fix_class_order(doc)
    stream = io.StringIO()
    doc.write(stream)  # the document (header, tables, layers, objects) as ezdxf writes it
    text = stream.getvalue()
    # The polylines go into the (empty) ENTITIES section, their handles reserved above.
    head, marker, tail = text.partition(ENTITIES)
    if not marker:
        raise RuntimeError("ezdxf wrote no ENTITIES section")
    with atomic_path(path, force=force) as tmp, \
            open(tmp, "w", encoding=doc.output_encoding, newline="\n") as out:
        out.write(head + marker)
        out.writelines(entities)
        out.write(tail)
    return {"layers": names, "polygons": counts, "units": "µm ($INSUNITS 13)",
            "max_vertices": limit, "split": split}


def _fix_class_order(doc) -> None:
    """Register the document's CLASS definitions in a fixed order before it is written: ezdxf
    adds those of the object types in use in the order of a set of strings, which changes with
    the interpreter's string hashing (the same mask gave two files, LAYOUT and ACDBPLACEHOLDER
    swapped in the CLASSES section); classes already registered keep their place."""
    from ezdxf.sections.classes import REQ_R2004, REQUIRED_CLASSES

    doc.commit_pending_changes()
    for name in REQUIRED_CLASSES.get(doc.dxfversion, REQ_R2004):
        doc.classes.add_class(name)
    for name in sorted(doc.entitydb.dxf_types_in_use()):
        doc.classes.add_class(name)


def describe_dxf(info: dict) -> dict:
    """What a sidecar records of a DXF mask (``info`` from :func:`write_dxf`)."""
    from .gds import describe_split

    return {"layers": {str(k): v for k, v in info["layers"].items()}, "units": info["units"],
            "entities": "closed LWPOLYLINE, simple (holes cut away along pixel grid lines), "
                        "none overlapping",
            "level_0": "not written (no light)",
            "origin": "lower-left corner of the image, x right, y up, µm",
            **describe_split(info)}
