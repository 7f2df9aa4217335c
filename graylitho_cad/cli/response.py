"""The ``graylitho response`` command: the machine's gray response fitted from a scan of a chip
with response cells (``graylitho chip --response``), stored in a machine profile.

``register`` adds the subcommand to an argparse ``subparsers`` object (``cli.chip`` calls it);
the handler returns the exit status and raises a
:class:`~graylitho_cad.errors.GrayLithoError` for bad input.
"""

from __future__ import annotations

import argparse


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``graylitho response``."""
    p = subparsers.add_parser(
        "response", help="fit the machine's gray response from a scan of a chip's response cells",
        description="Read the depth of each uniform square and response cell of a chip made "
                    "with `graylitho chip --response` from a height map of it, fit the gray "
                    "response e(g) they imply (monotone, e(0) = 0, e(g_max) = 1), and write a "
                    "machine profile: the base machine's with that response, its source the "
                    "scan.")
    p.add_argument("scan", metavar="SCAN", help="height map of the chip: float TIFF (µm), x y z "
                                               "text or Gwyddion .gsf, in chip coordinates; "
                                               "or the chip's manifest CHIP.csv with depth_um "
                                               "filled in, and CHIP.response.csv beside it")
    p.add_argument("--chip", metavar="CHIP.tif",
                   help="the chip mask, for a height map; its manifests CHIP.csv and "
                        "CHIP.response.csv beside it")
    p.add_argument("--manifest", metavar="M.csv", help="the squares' manifest (default CHIP.csv)")
    p.add_argument("-o", "--output", required=True, metavar="PROFILE.yaml",
                   help="machine profile to write")
    p.add_argument("--machine", default="smartprint-uv-x10", metavar="NAME|PROFILE.yaml",
                   help="the machine the chip was exposed on (default smartprint-uv-x10)")
    p.add_argument("--name", help="name of the new profile (default the machine's)")
    p.add_argument("--origin", metavar="X,Y",
                   help="where the map's lower-left corner lies on the chip (default from the "
                        "file, else 0,0)")
    p.add_argument("--margin", default="5", help="distance from edges of the regions read "
                                                 "(default 5 µm)")
    p.add_argument("--pixel", help="pixel size of a TIFF map without resolution tags")
    p.add_argument("--z-unit", help="unit of the map's heights (default µm, or the file's)")
    p.add_argument("--x-unit", help="unit of x and y in x y z text (default µm)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=response_command)
    return p


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def profile_text(base_path, *, table: list, source: str, name: str | None = None) -> str:
    """The YAML text of the base profile with ``response: {value: table, source}``."""
    import yaml

    from ..design.recipe import parse_yaml_mapping, read_text

    data = _plain(parse_yaml_mapping(read_text(base_path, what="machine profile"),
                                     source=str(base_path),
                                     what="a machine profile is a mapping of fields"))
    if name:
        data["name"] = name
    data["response"] = {"value": table, "source": source}
    head = (f"# {data.get('name', 'machine')}: {base_path.name} with its gray response "
            f"fitted by graylitho response\n")
    return head + yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=96)


def response_command(args: argparse.Namespace) -> int:
    """Handler of ``graylitho response``."""
    import hashlib
    from pathlib import Path

    import numpy as np

    from ..errors import UsageError
    from ..exposure.calibration.chip import response_manifest_path
    from ..exposure.calibration.response_fit import fit_response
    from ..files import read_input
    from ..io.atomic import check_writable
    from ..machines.profile import load_machine, machine_path

    check_writable(args.output, force=args.force)
    base = machine_path(args.machine, where="--machine")
    profile = load_machine(str(base), where="--machine")
    filled = _filled_manifests(Path(args.scan))
    if filled is None and not args.chip:
        raise UsageError(f"{args.scan}: a height map needs --chip CHIP.tif (where its squares "
                         f"and cells are)")
    if filled is not None:
        depths, chip = filled, Path(args.scan)
    else:
        depths, chip = _scan_depths(args), Path(args.chip)
    if filled is not None:
        _check_filled(Path(args.scan), depths)
    g_max = profile.gray_range[1] if profile.gray_range else 255
    fit = fit_response(depths.square_gray, depths.square_depth, depths.cell_gray,
                       depths.cell_coverage, depths.cell_depth, g_max=g_max)
    if filled is not None:
        digest = hashlib.sha256(read_input(args.scan, what="chip manifest") + read_input(
            response_manifest_path(args.scan), what="response manifest")).hexdigest()
        what = (f"the filled chip manifests {Path(args.scan).name} and "
                f"{response_manifest_path(args.scan).name} (sha256 of both {digest})")
    else:
        digest = hashlib.sha256(read_input(args.scan, what="scan")).hexdigest()
        what = f"the chip scan {Path(args.scan).name} (sha256 {digest}) of {chip.name}"
    source = (f"fitted by graylitho response from {what}: {fit.used} response cells read "
              f"against {int(np.isfinite(depths.square_depth).sum())} uniform squares, RMS "
              f"{fit.rms:.2g} in relative exposure")
    _warn_about_fit(fit, depths)
    return _write(args, base, profile, fit, source)


def _check_filled(path, depths) -> None:
    """A chip manifest whose depths are not filled in yet is refused with what to do."""
    import numpy as np

    from ..errors import MeasurementError
    from ..exposure.calibration.chip import response_manifest_path

    empty = [name for name, values in ((path.name, depths.square_depth),
                                       (response_manifest_path(path).name, depths.cell_depth))
             if not np.isfinite(values).any()]
    if empty:
        raise MeasurementError(f"{' and '.join(empty)}: no depth_um is filled in yet; measure "
                               f"each square and response cell and fill in the depth_um column "
                               f"of {path.name} and {response_manifest_path(path).name} (or give "
                               f"a height map of the chip with --chip CHIP.tif)")


def _warn_about_fit(fit, depths) -> None:
    """Print on stderr what the squares and cells say about the fit's quality (see
    :func:`~graylitho_cad.exposure.calibration.fit_warnings.response_warnings`)."""
    import sys

    from ..exposure.calibration.fit_warnings import response_warnings

    for warning in response_warnings(fit, depths.square_gray, depths.square_depth):
        print(f"graylitho: warning: response: {warning}", file=sys.stderr)


def _scan_depths(args: argparse.Namespace):
    """The depths of a chip's squares and cells, read from a height map of it."""
    from pathlib import Path

    from ..errors import UsageError
    from ..exposure.calibration.chip import response_manifest_path
    from ..io.mask_read import read_image
    from ..measure.chip_scan import chip_depths, read_manifest
    from ..measure.scan import read_height_map
    from ..units import parse_length
    from .options import parse_pixel

    map_pixel = parse_pixel(args.pixel) if args.pixel else None  # the options before any file
    chip = Path(args.chip)
    manifest = Path(args.manifest) if args.manifest else chip.with_suffix(".csv")
    cells_path = response_manifest_path(manifest)
    if not cells_path.exists():
        raise UsageError(f"{cells_path} does not exist: the chip has no response cells (lay "
                         f"them out with graylitho chip --response)")
    image, pixel = read_image(chip)
    if pixel is None:
        raise UsageError(f"{chip}: the chip mask has no pixel size in its tags")
    columns = ("gray", "x_um", "y_um", "size_um")
    squares = read_manifest(manifest, columns)
    cells = read_manifest(cells_path, (*columns, "coverage"))
    scan = read_height_map(args.scan, x_unit=args.x_unit, z_unit=args.z_unit,
                           pixel=map_pixel)
    if args.origin:
        from dataclasses import replace

        try:
            ox, oy = (parse_length(v) for v in args.origin.split(","))
        except ValueError:
            raise UsageError(f"--origin {args.origin}: give X,Y in µm") from None
        scan = replace(scan, origin=(ox, oy))
    return chip_depths(scan, image, pixel, squares, cells, margin=parse_length(args.margin),
                       where=str(args.scan))


def _filled_manifests(path):
    """The depths of a filled chip manifest and its response manifest, or None when ``path``
    is not a chip manifest (a height map)."""
    import numpy as np

    from ..errors import UsageError
    from ..exposure.calibration.chip import MANIFEST_COLUMNS, response_manifest_path
    from ..files import read_input_text
    from ..measure.chip_scan import ChipDepths, read_manifest

    if path.suffix.lower() != ".csv":
        return None
    from ..io.table import read_records

    header = read_records(read_input_text(path, what="chip manifest or scan"),
                          source=str(path))[1]
    if header != list(MANIFEST_COLUMNS):
        return None
    cells_path = response_manifest_path(path)
    if not cells_path.exists():
        raise UsageError(f"{cells_path} does not exist: the chip has no response cells (lay "
                         f"them out with graylitho chip --response)")
    columns = ("gray", "x_um", "y_um", "size_um")
    squares = read_manifest(path, columns)
    cells = read_manifest(cells_path, (*columns, "coverage"))
    return ChipDepths(
        square_gray=np.array([r["gray"] for r in squares]),
        square_depth=np.array(_depths(path, len(squares))),
        cell_gray=np.array([r["gray"] for r in cells]),
        cell_coverage=np.array([r["coverage"] for r in cells]),
        cell_depth=np.array(_depths(cells_path, len(cells))), levelled_on=0)


def _depths(path, count: int) -> list[float]:
    """The depth_um column of a manifest, NaN where empty."""
    from ..errors import MeasurementError
    from ..files import read_input_text
    from ..io.table import read_records

    out = []
    for line, row in read_records(read_input_text(path, what="chip manifest"),
                                   source=str(path))[2]:
        text = (row.get("depth_um") or "").strip()
        try:
            out.append(float(text) if text else float("nan"))
        except ValueError:
            raise MeasurementError(f"{path} line {line}: depth_um {text!r} is not a "
                                   f"number") from None
    return out[:count]


def _write(args: argparse.Namespace, base, profile, fit, source: str) -> int:
    from pathlib import Path

    from ..design.recipe import parse_yaml_mapping
    from ..errors import MachineError
    from ..io.atomic import write_bytes
    from ..machines.profile import profile_from_dict

    text = profile_text(base, table=fit.table(), source=source, name=args.name)
    out = Path(args.output)
    try:
        profile_from_dict(parse_yaml_mapping(text, source=str(out), what="a machine profile"),
                          source=str(out))
    except MachineError as error:
        raise MachineError(f"the profile with the fitted response is not valid: {error}") \
            from None
    write_bytes(out, text.encode("utf-8"), force=args.force)
    print(f"response: e(g) fitted from {fit.used} of {fit.used + fit.skipped} response cells "
          f"({fit.skipped} outside the depths of the squares), RMS {fit.rms:.2g} in relative "
          f"exposure, about a gamma of {fit.gamma:.2f}")
    print(f"wrote {out} ({profile.name} with the measured response)")
    return 0
