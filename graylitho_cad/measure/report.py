"""The compare report: a scan against a design, as one JSON file.

Keys (SPEC "Measurements"): ``shift``, ``offset``, ``tilt``, ``rms``, ``max_abs``, ``n_points``,
``segments`` (each ``name``, ``start``, ``stop``, ``rms``), all µm except ``tilt`` (µm/µm). Besides
them: ``format``/``version``, ``units``, the files and their sha256 (``scan``, ``design``,
``calibration``, ``psf``), the settings (``line``, ``tip_radius``, ``skip_edge``), ``expected``
(``design`` or ``predicted``), ``g_max`` and ``profile``: the scan points on the line (``u`` along
the line in design coordinates, raw ``z``, the levelled measured ``depth``, ``expected_depth``,
``residual`` and, when the mask is known, its ``gray`` level and ``edge_distance`` to the nearest
change of level), which ``graylitho recalibrate`` reads.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import MeasurementError
from .compare import SIGN, compare_profile
from .profile import Line, check_inside

FORMAT = "graylitho-compare"


def map_profile(height_map, line: Line) -> tuple[np.ndarray, np.ndarray]:
    """A profile along ``line`` through a measured height map (its coordinates taken as the
    design's), sampled at the map's pixel; missing pixels left out."""
    n = max(int(np.ceil(line.length / height_map.pixel)), 1) + 1
    u = np.linspace(0.0, line.length, n)
    z = height_map.sample(*line.points(u))
    ok = np.isfinite(z)
    if ok.sum() < 3:
        raise MeasurementError(f"{height_map.source}: the line crosses fewer than 3 measured "
                               f"pixels of the height map")
    return u[ok], z[ok]


def compare_scan(scan, expected, line: Line | None, *, tip_radius: float = 0.0,
                 skip_edge: float = 0.0, segments=None, max_shift: float | None = None,
                 shift: float | None = None, reference=None, origin=None) -> dict:
    """The full report (with private ``_curves`` for plotting) of a scan against a design.

    Parameters
    ----------
    scan : Profile or HeightMap
        From :func:`graylitho_cad.measure.scan.read_scan`.
    expected : Expected
        From :func:`graylitho_cad.measure.expected.load_expected`.
    line : Line or None
        None compares a height map over its area (see :mod:`graylitho_cad.measure.area`).
    reference : list of Segment, optional
        Stretches along the line to level the scan on instead of the unexposed top.
    origin : (x, y), optional
        Where a height map's lower-left corner lies on the design, µm; by default the file's,
        or (a TIFF) found by a 2-D alignment with the design, with a warning when it is poor.
    """
    from .profile import edge_distance

    if line is None:
        if reference is not None:
            from ..errors import UsageError

            raise UsageError("--reference gives stretches along a --line; over its area a "
                             "height map is levelled on the unexposed top it shows")
        return _compare_area(scan, expected, tip_radius=tip_radius, skip_edge=skip_edge,
                             segments=segments, origin=origin)
    check_inside(line, expected.width, expected.height, where="the design")
    placed = None
    if scan.kind == "map":
        scan, placed = place_map(scan, expected, origin=origin)
        x, z = map_profile(scan, line)
    else:
        if origin is not None:
            from ..errors import UsageError

            raise UsageError("--origin places a height map; a profile scan has none")
        x, z = scan.x, scan.z
    edges = edge_distance(expected.gray, expected.pixel) if expected.gray is not None else None
    result = compare_profile(x, z, line, design=expected.depth, pixel=expected.pixel,
                             predicted=expected.predicted, gray=expected.gray,
                             tip_radius=tip_radius, skip_edge=skip_edge, segments=segments,
                             max_shift=max_shift, shift=shift, edge_dist=edges,
                             reference=reference, design_along=expected.design_along)
    head = {
        "format": FORMAT, "version": 1,
        "units": {"length": "um", "tilt": "um/um"},
        "scan": {"file": Path(scan.source).name, "sha256": scan.sha256, "kind": scan.kind,
                 "units": dict(scan.units), "read_as": scan.read_as},
        **expected.info,
        "expected": "predicted" if expected.predicted is not None else "design",
        "sign": SIGN,
        "g_max": expected.g_max,
        "line": [float(v) for v in line.as_list()], "length": float(round(line.length, 6)),
        "tip_radius": float(tip_radius), "skip_edge": float(skip_edge),
        "model": "z_scan(x) = expected(x - shift) + offset + tilt * (x - shift); offset and "
                 "tilt levelled on the reference (levelling) alone",
    }
    if placed is not None:
        head["origin"] = placed["origin"]
        result["warnings"] = placed["warnings"]
    _add_exposure(result, expected, line, head)
    return {**head, **result}


def _add_exposure(result: dict, expected, line: Line, head: dict) -> None:
    """With the mask and a PSF known, the blurred relative exposure K ⊛ e(g) at each profile
    point (``profile.exposure``) and the gray response it went through (``response``): what
    recalibration reads where the mask is nowhere constant (a corrected mask)."""
    from .profile import sample_bilinear

    model = expected.model
    profile = result.get("profile")
    if expected.gray is None or model is None or model.psf is None or not profile:
        return
    light = model.blur(model.exposure(expected.gray))
    u = np.asarray(profile["u"], dtype=np.float64)
    profile["exposure"] = [float(round(float(v), 7)) for v in
                           sample_bilinear(light, expected.pixel, line, u)]
    head["response"] = model.gray_response.describe()  # the one the exposures went through


def place_map(height_map, expected, *, origin=None):
    """The height map with its origin on the design: ``origin`` given, the file's, or found by
    a 2-D alignment (see :func:`graylitho_cad.measure.area.align_map`); and what the report says
    of it (``origin``: ``value``, ``from``; ``warnings`` when the alignment is poor)."""
    import dataclasses

    if origin is not None:
        placed = dataclasses.replace(height_map, origin=tuple(float(v) for v in origin))
        return placed, {"origin": {"value": [float(v) for v in origin], "from": "option"},
                        "warnings": []}
    if height_map.origin_known:
        return height_map, {"origin": {"value": [float(v) for v in height_map.origin],
                                       "from": "file"}, "warnings": []}
    from .area import align_map

    alignment, _ = align_map(height_map, expected)
    found = (alignment.origin[0] - alignment.shift[0], alignment.origin[1] - alignment.shift[1])
    warning = alignment.warning(str(height_map.source))
    return (dataclasses.replace(height_map, origin=found),
            {"origin": {"value": [float(round(v, 6)) for v in found], "from": "alignment"},
             "warnings": [warning] if warning else []})


def _compare_area(scan, expected, *, tip_radius, skip_edge, segments, origin=None) -> dict:
    from ..errors import UsageError
    from .area import compare_area

    if scan.kind != "map":
        raise UsageError("a profile scan needs --line (only a height map is compared over its "
                         "area)")
    if tip_radius or skip_edge or segments:
        raise UsageError("--tip-radius, --skip-edge and --segments apply along a --line; a "
                         "height map over its area takes none of them")
    result = compare_area(scan, expected, origin=origin)
    head = {
        "format": FORMAT, "version": 1,
        "units": {"length": "um", "tilt": "um/um"},
        "scan": {"file": Path(scan.source).name, "sha256": scan.sha256, "kind": scan.kind,
                 "units": dict(scan.units), "read_as": scan.read_as, "pixel": scan.pixel,
                 "origin": [float(v) for v in scan.origin]},
        **expected.info,
        "expected": "predicted" if expected.predicted is not None else "design",
        "sign": SIGN, "g_max": expected.g_max, "line": None, "area": True,
    }
    return {**head, **result}


def public(report: dict) -> dict:
    """The report without its private plotting arrays."""
    return {k: v for k, v in report.items() if not k.startswith("_")}


def report_text(report: dict) -> str:
    """Deterministic JSON text of a report."""
    return json.dumps(public(report), indent=1, ensure_ascii=False) + "\n"


def write_report(report: dict, path: str | os.PathLike, *, force: bool = False) -> Path:
    """Write a report atomically; refuse an existing file unless ``force``."""
    from ..io.atomic import write_bytes

    return write_bytes(path, report_text(report).encode("utf-8"), force=force)


def read_report(path: str | os.PathLike) -> dict:
    """Read a compare report (for recalibration)."""
    from ..files import read_input_text

    path = Path(path)
    try:
        data = json.loads(read_input_text(path, what="report"))
    except json.JSONDecodeError as error:
        raise MeasurementError(f"{path} line {error.lineno}: not valid JSON") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise MeasurementError(f"{path}: not a compare report (format: {FORMAT} is missing)")
    from .report_model import check_report

    check_report(data, where=path)
    return data
