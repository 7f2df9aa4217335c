"""The ``graylitho chip`` command: a calibration chip of single-gray squares and its manifest.

``register`` adds the subcommand to an argparse ``subparsers`` object and sets ``func`` to its
handler. The handler takes the parsed arguments, returns the exit status and raises a
:class:`~graylitho_cad.errors.GrayLithoError` for bad input (``cli.main`` prints it as one line).
Heavy imports happen inside the handlers.
"""

from __future__ import annotations

import argparse
import math

from ..errors import CalibrationError

#: The machine a chip is sized for when neither --machine nor --canvas is given.
DEFAULT_MACHINE = "smartprint-uv-x10"


def parse_levels(text: str, *, count: int | None) -> list[int]:
    """Levels from ``LO:HI`` (``count`` evenly spaced integers, 50 by default) or ``A,B,C``.

    >>> parse_levels("1:150", count=3)
    [1, 76, 150]
    >>> parse_levels("10,20,30", count=None)
    [10, 20, 30]
    """
    from ..exposure.calibration.chip import default_levels

    def integer(part: str) -> int:
        try:
            value = float(part)
        except ValueError:
            raise CalibrationError(f"--levels: {part.strip()!r} is not a gray level") from None
        if not math.isfinite(value) or value != int(value):
            raise CalibrationError(f"--levels: {part.strip()} is not an integer gray level")
        return int(value)

    if ":" in text:
        lo_text, _, hi_text = text.partition(":")
        lo, hi = integer(lo_text), integer(hi_text)
        if hi < lo:
            raise CalibrationError(f"--levels {text}: the range must rise (LO:HI)")
        return default_levels(50 if count is None else count, lo, hi)
    return [integer(part) for part in text.split(",") if part.strip()]


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho chip``: a calibration-chip mask and its manifest CSV."""
    p = subparsers.add_parser(
        "chip", help="calibration chip: squares of single gray levels + manifest",
        description="Write a calibration chip: squares of single gray levels with an L-shaped "
                    "orientation mark (gray g_max, top-left), and a manifest CSV whose depth_um "
                    "column you fill in after measuring. Lengths take units (default µm).")
    p.add_argument("-o", "--output", required=True, metavar="CHIP.tif", help="mask TIFF")
    p.add_argument("--manifest", metavar="M.csv", help="manifest CSV (default: CHIP.csv)")
    p.add_argument("--count", type=int, help="number of squares (default 50)")
    p.add_argument("--levels", metavar="LO:HI|A,B,...",
                   help="gray levels: a range spread over --count squares (default 1:150) "
                        "or an explicit list")
    p.add_argument("--size", help="square side (default 100 µm; with --response on a machine, "
                                  "the largest multiple of 10 µm up to 100 that fits the "
                                  "squares and cells in one frame)")
    p.add_argument("--gap", default="20", help="space between squares (default 20 µm)")
    p.add_argument("--pixel", help="pixel size (default 0.5 µm, or the machine's)")
    p.add_argument("--canvas", nargs=2, metavar=("W", "H"),
                   help="a free layout on this canvas (grown if the squares do not fit); "
                        f"without it and --machine the chips are sized to {DEFAULT_MACHINE}")
    p.add_argument("--order", default="ascending",
                   help="ascending, descending or shuffled (default ascending)")
    p.add_argument("--seed", type=int, default=0, help="seed of --order shuffled (default 0)")
    p.add_argument("--g-max", type=int,
                   help="largest gray level, the mark's (default 255; > 255 writes 16 bits)")
    p.add_argument("--machine", metavar="NAME|PROFILE.yaml",
                   help="chips for a machine: its pixel, frame and gray range; each chip fits "
                        "one frame (CHIP_1.tif, CHIP_2.tif, ... when the levels need several), "
                        "each square's level printed in it, with a sidecar JSON")
    p.add_argument("--response", metavar="LO:HI|A,B,...",
                   help="also response cells for measuring the machine's gray response: at "
                        "each level (a range spread over 8 levels, or a list) 2 x 2 patterns "
                        "with 1, 2 and 3 of 4 pixels lit, listed in CHIP.response.csv; fit "
                        "them with graylitho response")
    p.add_argument("--preview", metavar="P.png", help="also write a PNG preview")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=chip_command)
    from . import response

    response.register(subparsers)
    return p


def chip_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho chip``."""
    from ..exposure.calibration.chip import make_chip, write_chip
    from ..units import parse_length

    levels = parse_levels(args.levels, count=args.count) if args.levels else None
    cells = parse_levels(args.response, count=8) if args.response else None
    if args.machine:
        return _machine_chip(args, levels, cells)
    if not args.canvas and args.g_max is None:
        # A plain chip is for the machine a lab most likely has: one frame of the default.
        args.machine = DEFAULT_MACHINE
        print(f"chip: no --machine or --canvas: chips of one frame of {DEFAULT_MACHINE}")
        return _machine_chip(args, levels, cells)
    from .options import parse_pixel

    canvas = (parse_length(args.canvas[0]), parse_length(args.canvas[1])) if args.canvas \
        else None
    chip = make_chip(count=args.count, levels=levels, size=parse_length(args.size or "100"),
                     gap=parse_length(args.gap),
                     pixel=parse_pixel(args.pixel or "0.5"),
                     canvas=canvas, order=args.order, seed=args.seed,
                     g_max=255 if args.g_max is None else args.g_max, response=cells)
    preview = None
    if args.preview:
        import numpy as np

        from ..io.preview import write_preview

        g = np.arange(chip.g_max + 1)
        preview = (args.preview, lambda path: write_preview(
            path, chip.image, pixel=chip.pixel, force=True, g_max=chip.g_max,
            level_table=(g, g), quantity="gray level", unit="",
            title="calibration chip: colour = gray level (no calibration yet)"))
    tif, manifest = write_chip(chip, args.output, manifest=args.manifest, preview=preview,
                               force=args.force)
    written = f"{manifest} and {args.preview}" if args.preview else str(manifest)
    grays = [s.gray for s in chip.squares]
    rows, cols = chip.image.shape
    _warn_beyond_default_frame(rows, cols, chip.pixel)
    print(f"chip: {len(grays)} squares of {chip.squares[0].size:g} µm, gray {min(grays)}.."
          f"{max(grays)} ({args.order}), grid {chip.grid[0]} x {chip.grid[1]}, canvas "
          f"{chip.canvas[0]:g} x {chip.canvas[1]:g} µm at {chip.pixel:g} µm ({cols} x {rows} px);"
          f" orientation mark: L at gray {chip.g_max}, top-left")
    _say_cells(chip)
    print(f"wrote {tif} and {written}")
    return 0


def _say_cells(chip) -> None:
    if chip.cells:
        grays = sorted({c.gray for c in chip.cells})
        print(f"chip: {len(chip.cells)} response cells (coverage 1/4, 1/2, 3/4 at gray "
              f"{', '.join(map(str, grays))}) after the squares, listed in the .response.csv "
              f"manifest")


def _warn_beyond_default_frame(rows: int, cols: int, pixel: float) -> None:
    """A free-layout chip larger than the default machine's frame is a warning: that machine
    would have to split it into fields."""
    import sys

    from ..machines.profile import load_machine

    frame = load_machine(DEFAULT_MACHINE).frame
    if frame is not None and (cols > frame[0] or rows > frame[1]):
        print(f"graylitho: warning: the {cols} x {rows} px chip is larger than the "
              f"{frame[0]} x {frame[1]} px frame of {DEFAULT_MACHINE}: give --machine to lay it "
              f"out one frame a chip",
              file=sys.stderr)


def _square_size(profile, levels, cells, count, *, gap: float, pixel: float | None) -> float:
    """The default square side, µm: 100, or with response cells (which must share the squares'
    frame) the largest multiple of 10 µm that fits them all, said on stdout."""
    from ..machines.chip import frame_capacity

    if not cells or profile.frame is None or (pixel or profile.pixel) is None:
        return 100.0
    squares, cell_count = (len(levels) if levels else (count or 50)), 3 * len(set(cells))
    for size in range(100, 9, -10):
        if frame_capacity(profile, size=size, gap=gap,
                          pixel=pixel or profile.pixel) >= squares + cell_count:
            if size < 100:
                print(f"chip: squares of {size} µm, so that the {squares} squares and "
                      f"{cell_count} response cells fit in one frame (--size to choose)")
            return float(size)
    return 100.0


def _machine_chip(args: argparse.Namespace, levels, cells) -> int:
    """``graylitho chip --machine``: chips that each fit one frame of the machine."""
    from ..errors import UsageError
    from ..machines.chip import machine_chips, write_machine_chips
    from ..machines.profile import load_machine
    from ..units import parse_length

    if args.canvas:
        raise UsageError("--canvas and --machine: the machine's frame is the canvas")
    profile = load_machine(args.machine, where="--machine")
    from .options import parse_pixel

    pixel = parse_pixel(args.pixel) if args.pixel else None
    if args.g_max is not None:
        raise UsageError("--g-max and --machine: the machine's gray range gives the levels")
    gap = parse_length(args.gap)
    size = (parse_length(args.size) if args.size
            else _square_size(profile, levels, cells, args.count, gap=gap, pixel=pixel))
    chips = machine_chips(profile, count=args.count, levels=levels, size=size,
                          gap=gap, pixel=pixel, order=args.order,
                          seed=args.seed, response=cells)
    paths = write_machine_chips(chips, profile, args.output, manifest=args.manifest,
                                preview=args.preview, force=args.force)
    for chip, files in zip(chips, paths):
        grays = [s.gray for s in chip.squares]
        rows, cols = chip.image.shape
        print(f"chip {files['tif'].name} for {profile.name}: {len(grays)} squares of "
              f"{chip.squares[0].size:g} µm, gray {min(grays)}..{max(grays)}, grid "
              f"{chip.grid[0]} x {chip.grid[1]}, {cols} x {rows} px at {chip.pixel:g} µm (one "
              f"frame), levels printed at gray 0")
        _say_cells(chip)
    names = [p.name for files in paths for p in files.values() if p]
    if chips[0].cells:
        from ..exposure.calibration.chip import response_manifest_path

        names.insert(2, response_manifest_path(paths[0]["manifest"]).name)
    print(f"wrote {', '.join(names)}")
    return 0
