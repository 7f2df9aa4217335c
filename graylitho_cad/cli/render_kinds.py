"""The other kinds of ``graylitho render``: a wafer of dies, a hierarchical GDSII/OASIS mask of
cells, a binary halftone photomask (see :mod:`graylitho_cad.cli.render`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .render_common import disk_cache, load_for, prediction_line, split_line


def is_wafer(path) -> bool:
    """Whether ``path`` is a wafer file (a YAML mapping with a ``wafer`` key)."""
    from ..design.recipe import parse_yaml_mapping, read_text

    text = read_text(path)
    if "wafer" not in text:
        return False
    from ..design.wafer import is_wafer_file

    return is_wafer_file(parse_yaml_mapping(text, source=str(path), what="a recipe is a "
                                                                        "mapping"))


def wafer_render(args: argparse.Namespace) -> int:
    """A wafer: the die recipe placed on every site, as GDSII or OASIS and a wafer map."""
    from ..errors import UsageError
    from ..io.mask_file import mask_format
    from ..pipeline.render_recipe import check_outputs
    from ..pipeline.wafer import check_wafer_output, load_wafer, render_wafer

    check_wafer_output(args.recipe, args.output)
    for flag, given in (("--correct", args.correct), ("--tile", args.tile is not None),
                        ("--predicted", args.predicted), ("--depth", args.depth),
                        ("--halftone", args.halftone), ("--profile", args.profile),
                        ("--relief", args.relief or args.predicted_relief)):
        if given:
            raise UsageError(f"{flag} does not apply to a wafer; render the die's recipe "
                             f"for it")
    wafer = load_wafer(args.recipe)
    check_outputs(args.output, preview=args.preview, force=args.force)
    result = render_wafer(wafer, machine=args.machine, flat=args.flat, cache=not args.no_cache)
    start = time.perf_counter()
    sidecar = result.write(args.output, preview=args.preview, force=args.force)
    seconds = time.perf_counter() - start
    for warning in sidecar.warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if args.quiet:
        return 0
    if mask_format(args.output) not in ("gds", "oas"):
        print(f"wrote {args.output} (the die, {wafer.die.name}) and "
              f"{sidecar['wafer']['sites_file']}: {sidecar['wafer']['sites']} sites on a "
              f"{wafer.diameter / 1000:g} mm wafer")
    else:
        size = Path(args.output).stat().st_size
        print(f"wrote {args.output}: {sidecar['sites']['count']} dies of "
              f"{wafer.die.name} on a {wafer.diameter / 1000:g} mm wafer "
              f"({sidecar['die']['written']}; {size / 1e3:.1f} kB) in {seconds:.2f} s")
    if args.preview:
        print(f"wrote {args.preview} (wafer map)")
    return 0


def needs_raster(args: argparse.Namespace) -> str | None:
    """The first option of ``args`` that needs the whole raster (a hierarchical mask is written
    cell by cell), or None."""
    for flag, given in (("--correct", args.correct), ("--tile", args.tile is not None),
                        ("--predicted", args.predicted),
                        ("--relief", args.relief or args.predicted_relief),
                        ("--depth", args.depth)):
        if given:
            return flag
    return None


def hierarchical_render(args: argparse.Namespace, recipe, *, strict: bool = True):
    """A GDSII or OASIS mask of cells placed by AREF/SREF, without rasterizing the canvas.

    With ``strict`` (``--hierarchy``) a design that cannot be written so is refused with the
    reason; without, the exit status and None are returned when it was written, else None and
    the prepared recipe, to be written flat."""
    from ..errors import UsageError
    from ..pipeline.hierarchy import why_flat, write_cells
    from ..pipeline.machine_outputs import machine_for
    from ..pipeline.render_recipe import check_outputs, prepare, streams

    flag = needs_raster(args)
    if flag:
        raise UsageError(f"{flag} needs the whole raster; a hierarchical GDSII/OASIS mask is "
                         f"written cell by cell (leave {flag} out)")
    check_outputs(args.output, force=args.force)
    profile = machine_for(recipe, args.machine)
    if profile is not None:
        profile.require_complete()
    prepared = prepare(recipe, cache=disk_cache(args), psf=args.psf, machine=profile)
    reason = why_flat(prepared)
    if reason is not None and not strict:
        return None, prepared
    if reason is not None:
        big = streams(recipe, None)
        raise UsageError(f"{Path(args.output).name}: cannot be written as cells: {reason}"
                         + ("; and the canvas is too large to render flat in memory (use a .tif "
                            "mask)" if big else "; leave --hierarchy out to write it flat"))
    start = time.perf_counter()
    sidecar = write_cells(prepared, args.output,
                          rules=profile.writer_rules() if profile is not None else None,
                          force=args.force)
    seconds = time.perf_counter() - start
    for warning in sidecar["warnings"]:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        key = "oasis" if "oasis" in sidecar else "gds"
        info = sidecar[key]
        hierarchy = info["hierarchy"]
        size = Path(args.output).stat().st_size
        print(f"wrote {args.output}: {len(hierarchy['cells'])} cells for "
              f"{hierarchy['instances']} instances ({info['polygons']} polygons, "
              f"{size / 1e3:.1f} kB) in {seconds:.2f} s")
        print(prediction_line(sidecar.get("prediction")))
        split = split_line(sidecar)
        if split:
            print(split)
    return 0 if strict else (0, None)


def halftone_render(args: argparse.Namespace) -> int:
    """A binary halftone photomask for a mask aligner, and its predicted relief."""
    from ..errors import GrayLithoError, UsageError
    from ..pipeline.halftone_outputs import (
        check_halftone_machine,
        check_halftone_output,
        render_halftone,
    )
    from ..pipeline.located import calibration_located
    from ..pipeline.machine_outputs import machine_for
    from ..pipeline.render_recipe import check_outputs
    from ..units import parse_length

    for flag, given in (("--tile", args.tile is not None),
                        ("--profile", args.profile), ("--predicted", args.predicted),
                        ("--relief", args.relief or args.predicted_relief),
                        ("--depth", args.depth)):
        if given:
            raise UsageError(f"{flag} does not apply to a halftone mask (--halftone): leave it "
                             f"out, or render the gray mask separately")
    check_halftone_output(args.output)
    check_outputs(args.output, preview=args.preview, force=args.force)
    lengths = {}
    for name in ("cell", "min_feature", "address"):
        value = getattr(args, name)
        if value is not None:
            try:
                lengths[name] = parse_length(value)
            except GrayLithoError as error:
                raise UsageError(f"--{name.replace('_', '-')} {value}: {error}") from None
            if not lengths[name] > 0:
                raise UsageError(f"--{name.replace('_', '-')} {value} must be > 0")
    recipe = load_for(args)
    with calibration_located(recipe):
        profile = machine_for(recipe, args.machine)
        check_halftone_machine(profile, args.output)
        result = render_halftone(recipe, args.halftone, machine=profile, psf=args.psf,
                                 correct=True if args.correct else None, workers=args.workers,
                                 scheduler=args.scheduler, cache=disk_cache(args), **lengths)
        sidecar = result.write(args.output, preview=args.preview, force=args.force)
    for warning in result.rendering.warnings:
        print(f"graylitho: warning: {warning}", file=sys.stderr)
    if result.model.psf is None:
        print("graylitho: warning: no point spread known (--psf, psf: in the recipe or the "
              "machine profile): the halftone mask's relief is predicted without the aligner's "
              "blur, which is what averages its openings", file=sys.stderr)
    if not args.quiet:
        image, ht, pred = sidecar.image, sidecar["halftone"], result.prediction
        size = f"cell {ht['cell_um']:g} µm" if "cell_um" in ht else \
            f"element {ht['element_um']:g} µm"
        print(f"wrote {args.output}: binary {args.halftone} halftone, {image.cols} x "
              f"{image.rows} px at {image.pixel:g} µm on the mask ({size}, min "
              f"feature {ht['min_feature_um']:g} µm, reduction {ht['reduction']:g}), open "
              f"{100 * ht['open_fraction']:.3g} %, {ht['clipped_cells']} cells clipped to the "
              f"min feature")
        a, b = pred.halftone_vs_design, pred.gray_mask_vs_design
        c = pred.halftone_vs_gray_mask
        print(f"predicted depth error: halftone RMS {a.rms:.3g} µm (max "
              f"{a.max_abs:.3g}), 8-bit mask RMS {b.rms:.3g} µm, halftone vs 8-bit "
              f"RMS {c.rms:.3g} µm (one level {pred.one_level:.3g} µm)")
        split = split_line(sidecar)
        if split:
            print(split)
    return 0
