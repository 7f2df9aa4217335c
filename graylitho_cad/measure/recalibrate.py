"""Recalibration: new contrast-curve points from compare reports of known masks.

A compare report holds, at each scan point on the line, the mask's gray level there and the
distance to the nearest change of level (in 2-D, on the mask). Where the mask is locally constant
— farther than a margin, by default 3σ of the PSF, from any edge — the blurred exposure equals the
level's own, so the measured depth there is the depth that level develops. The points of each
level (pooled over every report) give one (gray, depth, std) row (the margin is at least the
stylus tip radius the report used); the rows are fitted into a new
calibration like ``graylitho calibrate`` does, with provenance naming the scans.

A report that holds the blurred exposure K ⊛ e(g) at its points (``compare`` with the mask and
a PSF) keeps, of those points, only the ones whose exposure is their level's within half a
level. A corrected mask changes level from pixel to pixel and has few such regions: when a
report gives fewer than :data:`MIN_LEVELS` levels or a quarter of its lit points that way,
every lit scan point of it is a point of the curve instead: its depth, at the whole level whose
exposure is nearest its blurred exposure (through the gray response the report used), levelled
where no light arrived.

The depth is measured down from the unexposed top: where a report has enough points of level 0
away from edges, spread over the line, the scan is levelled again on them alone (offset and tilt
of the top surface), so that a wrong old curve cannot bias the levelling.

The stylus: a tip of radius R rides on the highest point within R of where it stands, so near a
wall or in a valley narrower than the tip it reads too shallow. Every reading that enters the
curve is therefore one where the tip follows the surface: a constant region's points are
farther than 3σ + R from its edges (the blur's reach, then the tip's), and of the points read at
their blurred exposure only those whose ``tip_gap`` (how far the tip rides above the expected
surface, see :mod:`graylitho_cad.measure.compare`) is below :data:`TIP_GAP`, and that lie
farther than R from any point where it is not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeasurementError

#: Fewest points a level needs, on all reports together, to give a row.
MIN_POINTS = 5
#: Margin from edges, in PSF sigmas.
SIGMAS = 3.0
#: Fewest levels of constant regions a report must give before its exposures are read instead.
MIN_LEVELS = 3
#: ... or a smaller share of its lit points than this.
CONSTANT_SHARE = 0.25
#: A level's step from the old curve is at most this fraction of (the old depth there + a
#: tenth of the old curve's reach): the trust region of one update.
TRUST = 0.1
#: Largest tip gap, µm, of a point whose reading enters a curve (the tip follows the surface).
TIP_GAP = 0.005
#: A level whose mean reading lies farther than this many times the relief's thickness (the
#: design's max_depth, else the deepest expected depth along the line) below or above the top
#: is no reading of that relief (a wrong height unit, a hand edit): it is refused before any
#: fit, which on such a point can take minutes.
READING_LIMIT = 10.0


def _sigma_of(psf: dict | None) -> float | None:
    if not psf:
        return None
    if psf.get("kind") == "gaussian":
        return float(psf["sigma"])
    if psf.get("kind") == "sum":
        return max(_sigma_of(t) or 0.0 for t in psf["terms"]) or None
    if psf.get("kind") == "lorentzian":
        return float(psf["radius"]) / SIGMAS
    return None


def _levelled(report: dict, *, margin: float, where: str, dark=None):
    """gray, edge distance and depth of the report's points, the depth re-levelled on the top
    surface (gray 0 farther than ``margin`` from edges, and where ``dark`` when given) when it
    can be."""
    profile = report.get("profile") or {}
    if "gray" not in profile or "edge_distance" not in profile:
        raise MeasurementError(f"{where}: the report has no gray levels along the line; compare "
                               f"the scan against its recipe (or a depth map with --mask)")
    u = np.asarray(profile["u"], dtype=np.float64)
    z = np.asarray(profile["z"], dtype=np.float64)
    gray = np.asarray(profile["gray"], dtype=np.int64)
    dist = np.asarray(profile["edge_distance"], dtype=np.float64)
    depth = np.asarray(profile["depth"], dtype=np.float64)
    top = (dist > margin) & (gray == 0) & (True if dark is None else dark)
    length = float(report.get("length") or (u.max() - u.min() if u.size else 0.0))
    if top.sum() >= 10 and np.ptp(u[top]) >= 0.2 * length:
        tilt, offset = np.polyfit(u[top], z[top], 1)
        depth = -(z - offset - tilt * u)
    return gray, dist, depth


def level_points(report: dict, *, margin: float, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(gray, depth) of the report's scan points farther than ``margin`` µm from any edge, gray
    level > 0, depths re-levelled on the top surface when it can be."""
    gray, dist, depth = _levelled(report, margin=margin, where=where)
    keep = (dist > margin) & (gray > 0)
    return gray[keep], depth[keep]


def _report_response(report: dict):
    """The gray response the report's exposures went through."""
    from ..exposure.calibration.response import GrayResponse

    described = report.get("response") or {}
    g_max = int(described.get("g_max") or report.get("g_max") or 255)
    table = described.get("table")
    return GrayResponse(g_max, table=tuple(map(tuple, table)) if table else None)


def report_points(report: dict, *, margin: float, where: str, min_points: int = MIN_POINTS
                  ) -> tuple[np.ndarray, np.ndarray, str]:
    """(gray, depth, how) of a report's points of the curve.

    The points of constant level (:func:`level_points`); with the report's blurred exposures,
    only those whose exposure is their level's within half a level. When they give fewer than
    :data:`MIN_LEVELS` levels of ``min_points`` points, or fewer than :data:`CONSTANT_SHARE`
    of the lit points, every lit point at the whole level nearest its blurred exposure instead
    (``how`` says which).
    """
    profile = report.get("profile") or {}
    exposure = profile.get("exposure")
    follows = tip_follows(report)
    if exposure is None:
        gray, depth = level_points(report, margin=margin, where=where)
        if follows is not None:
            _, dist, _ = _levelled(report, margin=margin, where=where)
            ok = follows[(dist > margin) & (np.asarray(profile["gray"]) > 0)]
            gray, depth = gray[ok], depth[ok]
        return gray, depth, "constant levels"
    level = _report_response(report).gray_for(np.asarray(exposure, dtype=np.float64))
    # The top is where no light arrived, not only where the mask is dark.
    gray, dist, depth = _levelled(report, margin=margin, where=where, dark=level < 0.5)
    keep = (dist > margin) & (gray > 0)
    keep &= np.abs(level - gray) <= 0.5
    whole = np.rint(level).astype(np.int64)
    lit = whole >= 1
    if follows is not None:
        keep &= follows
        lit &= follows
    counts = np.unique(gray[keep], return_counts=True)[1]
    if np.count_nonzero(counts >= min_points) >= MIN_LEVELS \
            and keep.sum() >= CONSTANT_SHARE * lit.sum():
        return gray[keep], depth[keep], "constant levels"
    return whole[lit], depth[lit], "blurred exposure"


def tip_follows(report: dict) -> np.ndarray | None:
    """Where the report's stylus tip follows the surface: a tip gap (see
    :mod:`graylitho_cad.measure.compare`) below :data:`TIP_GAP` at the point and at every point
    within the tip radius of it along the line; None when the report has no tip.

    >>> report = {"tip_radius": 1.0, "profile": {"u": [0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5],
    ...           "tip_gap": [0, 0, 0, 0.2, 0, 0, 0, 0]}}
    >>> tip_follows(report).tolist()
    [True, False, False, False, False, False, True, True]
    """
    radius = float(report.get("tip_radius") or 0.0)
    profile = report.get("profile") or {}
    if not radius > 0 or "tip_gap" not in profile:
        return None
    u = np.asarray(profile["u"], dtype=np.float64)
    lifted = np.asarray(profile["tip_gap"], dtype=np.float64) > TIP_GAP
    # Lifted points within R of each point, by prefix sums over the sorted positions.
    order = np.argsort(u, kind="stable")
    us, ls = u[order], np.concatenate(([0], np.cumsum(lifted[order])))
    lo = np.searchsorted(us, us - radius - 1e-9, side="left")
    hi = np.searchsorted(us, us + radius + 1e-9, side="right")
    out = np.empty(u.size, dtype=bool)
    out[order] = (ls[hi] - ls[lo]) == 0
    return out


def _thickness(report: dict) -> float | None:
    """The relief's designed thickness, µm: the design's max_depth, else the deepest expected
    depth along the line (None when the report states neither)."""
    design = report.get("design")
    value = design.get("max_depth") if isinstance(design, dict) else None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and \
            0 < value < float("inf"):
        return float(value)
    try:
        expected = np.asarray((report.get("profile") or {}).get("expected_depth"),
                              dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if expected.ndim != 1:
        return None
    expected = np.abs(expected[np.isfinite(expected)])
    deepest = float(expected.max()) if expected.size else 0.0
    return deepest if deepest > 0 else None


def _check_readings(report: dict, gray: np.ndarray, depth: np.ndarray, *, where: str) -> None:
    """Refuse a level whose mean reading lies beyond :data:`READING_LIMIT` thicknesses of the
    relief from its top."""
    thickness = _thickness(report)
    if thickness is None or not gray.size:
        return
    limit = READING_LIMIT * thickness
    for level in np.unique(gray):
        mean = float(np.mean(depth[gray == level]))
        if not abs(mean) <= limit:
            raise MeasurementError(
                f"{where}: gray {int(level)} reads a depth of {mean:.4g} µm, beyond ±{limit:.4g} "
                f"µm ({READING_LIMIT:g} times the relief's thickness of {thickness:.4g} µm), so "
                f"it is no reading of this relief: check the scan's height unit (compare "
                f"--z-unit) and the report's profile.z")


def recalibration_points(reports: list[tuple[str, dict]], *, psf: dict | None = None,
                         margin: float | None = None, min_points: int = MIN_POINTS) -> dict:
    """Pool the reports' constant-level points into one row per gray level.

    Returns ``{"gray", "depth", "std", "count", "margin", "sources"}``.
    """
    grays, depths, sources = [], [], []
    used_margin = None
    for where, report in reports:
        m = margin
        if m is None:
            sigma = _sigma_of(psf) if psf else _sigma_of(report.get("psf"))
            if sigma is None:
                raise MeasurementError(f"{where}: no PSF is known for the margin from edges; "
                                       f"give --psf or --margin")
            # Beyond the blur's reach, then beyond the tip's: a tip of radius R standing
            # closer than R to a rising wall rests on it.
            m = SIGMAS * sigma + float(report.get("tip_radius") or 0.0)
        used_margin = m if used_margin is None else max(used_margin, m)
        g, d, read = report_points(report, margin=m, where=where, min_points=min_points)
        _check_readings(report, g, d, where=where)
        grays.append(g)
        depths.append(d)
        scan = report.get("scan") or {}
        design = report.get("design") or {}
        sources.append({"report": Path(where).name, "scan": scan.get("file"),
                        "scan_sha256": scan.get("sha256"), "design": design.get("file"),
                        "design_sha256": design.get("sha256"), "margin_um": float(m),
                        "points": int(g.size), "levels": int(np.unique(g).size),
                        "read_from": read})
    gray = np.concatenate(grays) if grays else np.empty(0, dtype=np.int64)
    depth = np.concatenate(depths) if depths else np.empty(0)
    rows_g, rows_d, rows_s, rows_n = [], [], [], []
    for level in np.unique(gray):
        values = depth[gray == level]
        if values.size < min_points:
            continue
        rows_g.append(int(level))
        rows_d.append(max(float(np.mean(values)), 0.0))
        std = float(np.std(values, ddof=1)) if values.size > 1 else float("nan")
        rows_s.append(std if std > 0 else float("nan"))
        rows_n.append(int(values.size))
    if len(rows_g) < 2:
        raise MeasurementError(f"only {len(rows_g)} gray levels have {min_points} or more points "
                               f"farther than {used_margin:g} µm from an edge; scan wider "
                               f"regions of constant level (or lower --margin)")
    return {"gray": rows_g, "depth": rows_d, "std": rows_s, "count": rows_n,
            "margin": used_margin, "sources": sources}


def base_points(spec: str, *, lo: int, hi: int) -> tuple[list, list, list, dict]:
    """The points of an earlier calibration (name, fitted YAML or CSV) outside the gray range
    ``lo..hi`` the scans measured: (gray, depth, std, provenance)."""
    import hashlib
    import math

    from ..exposure.calibration.calibrations import resolve_calibration
    from ..exposure.calibration.contrast import read_curve, read_fit

    path = resolve_calibration(spec)
    if path.suffix == ".csv":
        curve = read_curve(path)
        gray, depth = curve.gray.tolist(), curve.depth.tolist()
        std = [float("nan")] * len(gray) if curve.std is None else curve.std.tolist()
    else:
        points = read_fit(path).points
        if not points.get("gray"):
            raise MeasurementError(f"{path}: the calibration holds no measured points to keep")
        gray, depth = list(points["gray"]), list(points["depth_um"])
        std = [float("nan") if v is None else v for v in (points.get("std_um") or
                                                            [None] * len(gray))]
    keep = [i for i, g in enumerate(gray) if not lo <= g <= hi and g > 0]
    from ..files import read_input

    digest = hashlib.sha256(read_input(path, what="calibration")).hexdigest()
    info = {"file": path.name, "sha256": digest,
            "kept_gray": [int(gray[i]) for i in keep]}
    return ([int(gray[i]) for i in keep], [max(float(depth[i]), 0.0) for i in keep],
            [float(std[i]) if std[i] is not None and not math.isnan(std[i]) else float("nan")
             for i in keep], info)


def recalibrate(paths: list[str], *, psf=None, margin: float | None = None,
                model: str = "auto", name: str = "", g_max: int | None = None,
                min_points: int = MIN_POINTS, base: str | None = None, machine=None):
    """A new fitted curve (:class:`~graylitho_cad.exposure.calibration.contrast.CurveFit`) from
    reports.

    Parameters
    ----------
    paths : list of path
        Compare reports (JSON) of scans of known masks.
    psf : str, optional
        The PSF the margin is taken from (3σ); by default each report's own.
    margin : float, optional
        Distance from edges, µm, instead of 3σ.
    model : str
        Curve model (``auto`` chooses by cross-validated error).
    name : str
        Name of the new calibration.
    g_max : int, optional
        Largest gray level; the reports' by default.
    min_points : int
        Fewest scan points a level needs.
    base : str, optional
        An earlier calibration whose points outside the gray range the scans measured are kept
        (the scans refresh the levels they cover; the old chip extends the curve beyond them).
    machine : str or MachineProfile, optional
        The machine the masks were exposed on: each report must have read its exposures
        through the machine's gray response (``compare --machine``), and its PSF gives the
        margin unless ``psf`` does. By default the reports' own.

    Returns
    -------
    (CurveFit, dict)
        The fit, and the pooled points (see :func:`recalibration_points`).
    """
    from ..exposure.calibration.contrast import ContrastCurve, fit_curve
    from ..exposure.psf.spread import parse_psf
    from .report import read_report

    reports = [(str(p), read_report(p)) for p in paths]
    profile = _same_machine(machine, reports)
    if base is not None and all("dose_fit" in r for _, r in reports):
        fit, points = _rescaled(base, reports, name=name, paths=paths)
        fit.metadata["machine"] = _machine_named(profile, reports)
        return fit, points
    if psf is None and profile is not None:
        psf = profile.psf()
    psf_dict = parse_psf(psf, where="--psf").describe() if psf is not None else None
    points = recalibration_points(reports, psf=psf_dict, margin=margin, min_points=min_points)
    g_max = g_max or int(reports[0][1].get("g_max") or 255)
    exposed = [src["report"] for src in points["sources"]
               if src.get("read_from") == "blurred exposure"]
    metadata = {"name": name, "recalibrated_from": points["sources"],
                "method": f"mean measured depth of each gray level over scan points farther "
                          f"than {points['margin']:g} um from any edge of the mask"
                          + (f" (of {', '.join(exposed)}, with too few regions of constant "
                             f"level: over every scan point, at the level whose exposure is "
                             f"its blurred exposure K * e(g))" if exposed else ""),
                "points_per_level": points["count"],
                "machine": _machine_named(profile, reports),
                "response": _report_response(reports[0][1]).describe()}
    gray, depth, std = list(points["gray"]), list(points["depth"]), list(points["std"])
    lo, hi = min(gray), max(gray)
    metadata["refitted"] = {"gray": [int(lo), int(hi)],
                            "outside": "the base's points" if base is not None else
                            "nothing known: the curve is anchored at (0, 0) below and ends above"}
    if base is not None:
        new, metadata["update"] = damped_update(base, gray, depth, std)
        # The base's own levels between the measured ones move with their neighbours' steps,
        # so that the curve keeps the base's density of points where the scans read few levels.
        g, d, e, _ = base_points(base, lo=0, hi=0)
        measured = set(gray)
        between = [i for i, v in enumerate(g) if lo < v < hi and v not in measured]
        moved = np.interp([g[i] for i in between], gray, metadata["update"]["step_um"])
        depth = new + [max(d[i] + float(m), 0.0) for i, m in zip(between, moved)]
        gray, std = gray + [g[i] for i in between], std + [e[i] for i in between]
        metadata["update"]["moved_base_gray"] = [int(g[i]) for i in between]
        g, d, e, info = base_points(base, lo=lo, hi=hi)
        gray, depth, std = gray + g, depth + d, std + e
        metadata["base"] = info
    order = sorted(range(len(gray)), key=gray.__getitem__)
    gray, depth, std = ([v[i] for i in order] for v in (gray, depth, std))
    curve = ContrastCurve.from_points(gray, depth, std,
                                      g_max=g_max, source=", ".join(Path(p).name for p in paths),
                                      metadata=metadata)
    return fit_curve(curve, model=model, name=name), points


def _same_machine(machine, reports: list):
    """The profile of ``machine`` (or None), refusing a report whose exposures went through
    another gray response than the machine's."""
    if machine is None:
        return None
    from ..machines.profile import MachineProfile, load_machine

    profile = machine if isinstance(machine, MachineProfile) else \
        load_machine(machine, base_dir=Path.cwd(), where="--machine")
    for where, report in reports:
        used = _report_response(report)
        own = profile.response(used.g_max)
        if not np.allclose(used.levels(), own.levels(), atol=1e-6):
            raise MeasurementError(
                f"{where}: its exposures went through a {used.describe()['kind']} gray response, "
                f"not the {own.describe()['kind']} one of {profile.label()}: compare the scan "
                f"again with --machine {machine}")
    return profile


def _machine_named(profile, reports: list):
    """The machine a new calibration names: the one given, else the reports'."""
    if profile is not None:
        return profile.name
    names = {(r.get("machine") or {}).get("name") for _, r in reports}
    return names.pop() if len(names) == 1 else sorted(n or "none" for n in names)


def old_curve(base: str):
    """The fitted curve of an earlier calibration (name, fitted YAML or measured CSV)."""
    from ..exposure.calibration.calibrations import resolve_calibration
    from ..exposure.calibration.contrast import fit_curve, read_curve, read_fit

    path = resolve_calibration(base)
    return fit_curve(read_curve(path), model="auto") if path.suffix == ".csv" else read_fit(path)


def damped_update(base: str, gray: list, depth: list, std: list) -> tuple[list, dict]:
    """The depths of the measured levels, moved from the old curve f_old only as far as the
    measurement supports.

    At level g the scans read m ± s (mean and standard deviation of its n points); the step
    from the old curve, Δ = m − f_old(g), is shrunk by the spread of the points, Δ · Δ² / (Δ²
    + s²) (points that disagree among themselves as much as with the old curve support only
    part of the step; a consistent shift is taken whole), and held within a trust region of
    :data:`TRUST` · (f_old(g) + reach / 10), reach the old curve's deepest depth. A reading
    bias that depends on the curve used (a corrected mask is made with it) thus moves the curve
    a bounded step per round instead of swinging it past the truth; a real change larger than
    the region is followed over a few rounds. Returns the new depths and what the update did
    (for the metadata; ``step_um`` the step at each level, which the base's levels between
    the measured ones follow, interpolated).
    """
    old = old_curve(base)
    g = np.asarray(gray, dtype=np.float64)
    m = np.asarray(depth, dtype=np.float64)
    s = np.nan_to_num(np.asarray(std, dtype=np.float64), nan=0.0)
    top = old.measured_gray[1]
    before = np.clip(old.evaluate(np.clip(g, 0, top)), 0.0, None)
    reach = float(np.max(np.abs(old.evaluate(np.arange(0, top + 1)))))
    delta = m - before
    with np.errstate(invalid="ignore", divide="ignore"):
        shrunk = np.where(delta**2 + s**2 > 0, delta * delta**2 / (delta**2 + s**2), 0.0)
    bound = TRUST * (before + 0.1 * reach)
    step = np.clip(shrunk, -bound, bound)
    limited = [int(v) for v, a, b in zip(g, shrunk, step) if abs(a - b) > 1e-12]
    new = np.maximum(before + step, 0.0)
    return new.tolist(), {
        "rule": f"step = (m - f_old) d^2 / (d^2 + std^2), within +- {TRUST:g} (f_old + "
                f"{reach:.4g} um / 10) of the old curve",
        "largest_step_um": float(round(float(np.max(np.abs(step))) if step.size else 0.0, 6)),
        "largest_wanted_um": float(round(float(np.max(np.abs(delta))) if delta.size else 0.0,
                                         6)),
        "limited_gray": limited,
        "step_um": [float(round(float(v), 6)) for v in step]}


def _rescaled(base: str, reports: list, *, name: str, paths) -> tuple:
    """The base calibration refitted by the reports' dose scale k (the mean of their
    ``dose_fit.scale``, see ``compare --fit-dose``), acting on exposure through the machine's
    gray response r: f_new(e) = f_old(k e), so level g now develops f_old(r⁻¹(k r(g))); at
    every level up to g_max whose k e the old curve measured (a dose rise leaves the top levels
    beyond it: the new curve ends there, and says so); monotone PCHIP through them."""
    import hashlib

    from ..exposure.calibration.calibrations import resolve_calibration
    from ..exposure.calibration.contrast import ContrastCurve, fit_curve, read_curve, read_fit

    scales = [float(r["dose_fit"]["scale"]) for _, r in reports]
    k = float(np.mean(scales))
    path = resolve_calibration(base)
    old = fit_curve(read_curve(path), model="auto") if path.suffix == ".csv" else read_fit(path)
    response = _report_response(reports[0][1])
    if response.g_max != old.g_max:
        response = type(response)(old.g_max, table=None)
    top = float(old.measured_gray[1])
    levels = np.arange(1, old.g_max + 1)
    light = k * response.exposure(levels)
    reading = response.gray_for(light)  # the level that gave that exposure before
    inside = (light <= 1.0 + 1e-12) & (reading <= top + 1e-9)
    gray = levels[inside]
    if gray.size < 4:
        raise MeasurementError(f"a dose scale of {k:.4g} leaves fewer than 4 levels of "
                               f"{path.name} within its measured range")
    depth = old.evaluate(reading[inside])
    ends = int(gray[-1])
    outside = (f"above gray {ends} k e leaves what {path.name} measured (up to gray "
               f"{top:g}): the new curve ends at gray {ends}" if ends < old.g_max else
               f"nothing: every level up to g_max = {old.g_max} reads the old curve at k e")
    confounded = [Path(w).name for w, r in reports
                  if r["dose_fit"].get("separable") is False]
    metadata = {"name": name,
                "recalibrated_from": [{"report": Path(w).name,
                                       "scan": (r.get("scan") or {}).get("file"),
                                       "dose_scale": float(r["dose_fit"]["scale"]),
                                       "separable": r["dose_fit"].get("separable")}
                                      for w, r in reports],
                "method": f"the dose scale k = {k:.5g} fitted over every scan point "
                          f"(compare --fit-dose), applied to {path.name} on exposure through "
                          f"the gray response ({response.describe()['kind']}): f_new(e) = "
                          f"f_old(k e)",
                "refitted": {"dose_scale": round(k, 6), "base": path.name,
                             "gray": [1, ends], "outside": outside,
                             "response": response.describe(),
                             "confounded": confounded,
                             "spread_of_k": float(round(float(np.ptp(scales)), 6))},
                "base": {"file": path.name,
                         "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                         "kept_gray": []}}
    curve = ContrastCurve.from_points(gray, depth, g_max=old.g_max,
                                      source=", ".join(Path(p).name for p in paths),
                                      metadata=metadata)
    points = {"gray": gray.tolist(), "depth": depth.tolist(), "std": [float("nan")] * gray.size,
              "count": [0] * gray.size, "margin": 0.0, "sources": metadata["recalibrated_from"]}
    return fit_curve(curve, model="pchip", name=name, cv=False), points
