"""How good a fit is, in words: the warnings of ``calibrate``, ``recalibrate`` and ``response``.

A fit is written even when its data are poor (a lab may have nothing better yet), but it says
so, with the numbers. :func:`curve_warnings` looks at a contrast curve's points and its fit:

- **steps against the direction**: neighbouring levels whose depths go the wrong way (down on
  a rising curve) by more than their spread: twice the combined ``std_um`` of the two points
  (``2 √(s₁² + s₂²)``), or, without a ``std_um`` column, :data:`SPREAD_SHARE` of the reach (a
  profilometer's repeatability on a flat square);
- **cross-validated error** larger than :data:`CV_SHARE` of the reach: the curve predicts a
  depth no better than that;
- **data that cannot support the model**: a model that could not be cross-validated (its error
  unknown), fewer than :data:`MIN_RISING` points on the rising part of the curve, or a gap
  between neighbouring levels across which the depth changes by more than :data:`GAP_SHARE` of
  the reach (the fit there is the model's guess), or a curve whose lowest measured level
  already develops depth (below it the curve is extrapolated to 0 at gray 0).

:func:`response_warnings` does the same for a fitted gray response.
"""

from __future__ import annotations

import math

import numpy as np

#: Without ``std_um``, a step against the curve's direction beyond this share of the reach is
#: beyond the spread of a measurement.
SPREAD_SHARE = 0.05
#: A cross-validated RMS beyond this share of the reach is warned about.
CV_SHARE = 0.10
#: A change of depth between neighbouring measured levels beyond this share of the reach.
GAP_SHARE = 0.25
#: Fewest points between the threshold and the reach a curve's shape needs.
MIN_RISING = 5
#: A fitted response whose cells disagree by more than this RMS, relative exposure.
RESPONSE_RMS = 0.05
#: Fewest readable response cells for a table that the cells (not the smoothing) shape.
RESPONSE_CELLS = 6
#: A response whose cells inform no level below this share of g_max is extrapolated there.
EXTRAPOLATED_SHARE = 0.25


def _levels(gray) -> str:
    return f"{float(gray):g}"


def contradictions(gray, depth, std=None, *, direction: str = "rising") -> tuple[list, float]:
    """The steps between neighbouring levels against ``direction`` beyond their spread:
    ``[(g1, g2, d1, d2, spread), ...]``, and the spread used without ``std`` (µm)."""
    g = np.asarray(gray, dtype=np.float64)
    d = np.asarray(depth, dtype=np.float64)
    reach = float(np.max(d) - np.min(d)) if d.size else 0.0
    fallback = SPREAD_SHARE * reach
    s = None if std is None else np.asarray(std, dtype=np.float64)
    found = []
    for i in range(d.size - 1):
        against = d[i] - d[i + 1] if direction == "rising" else d[i + 1] - d[i]
        if s is not None and np.isfinite(s[i]) and np.isfinite(s[i + 1]):
            spread = 2.0 * math.hypot(float(s[i]), float(s[i + 1]))
        else:
            spread = fallback
        if against > spread and against > 0:
            found.append((float(g[i]), float(g[i + 1]), float(d[i]), float(d[i + 1]), spread))
    return found, fallback


def curve_warnings(gray, depth, std, *, direction: str, reach: float, model: str,
                   cv: dict | None, source: str, scored: bool = True) -> list[str]:
    """The warnings of a fitted contrast curve (module doc), each one sentence with numbers.

    Parameters
    ----------
    gray, depth, std : sequences
        The measured points (``std`` None, or NaN where not given), sorted by gray; depths µm.
    direction : {'rising', 'falling'}
        The fitted curve's direction.
    reach : float
        The depth range the curve develops, µm.
    model : str
        The model fitted.
    cv : dict or None
        Its cross-validated ``{rms_um, max_um}``, None when it could not be cross-validated.
    scored : bool
        Whether the models were cross-validated at all (a curve refitted by a dose scale is
        the old curve's, not scored).
    source : str
        The points' file, for the messages.

    >>> warnings = curve_warnings([0, 50, 100, 150, 200, 255], [0, 3, 1, 8, 2, 9], None,
    ...                           direction="rising", reach=9.0, model="pchip",
    ...                           cv={"rms_um": 4.61}, source="up-down.csv")
    >>> print(warnings[0].split(" (")[0])
    up-down.csv: 2 of 5 steps go down beyond the points' spread
    """
    gray = np.asarray(gray, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    std_array = None if std is None else np.asarray(
        [math.nan if v is None else v for v in std], dtype=np.float64)
    out = []
    reach = float(reach) if reach > 0 else float(np.ptp(depth)) if depth.size else 0.0
    steps, fallback = contradictions(gray, depth, std_array, direction=direction)
    if steps:
        given = std_array is not None and bool(np.any(np.isfinite(std_array)))
        listed = "; ".join(f"gray {_levels(a)} -> {_levels(b)}: {da:.3g} -> {db:.3g} µm"
                           for a, b, da, db, _ in steps[:4])
        more = f"; and {len(steps) - 4} more" if len(steps) > 4 else ""
        spread = ("twice their combined std_um" if given else
                  f"{fallback:.3g} µm, {SPREAD_SHARE:.0%} of the {reach:.3g} µm reach, as no "
                  f"std_um is given")
        way = "down" if direction == "rising" else "up"
        out.append(f"{source}: {len(steps)} of {depth.size - 1} steps go {way} beyond the "
                   f"points' spread ({listed}{more}; the spread is {spread}): a contrast curve "
                   f"is monotone, so these levels contradict each other; re-measure them (the "
                   f"fit passes between them)")
    if cv is not None and reach > 0 and cv.get("rms_um", 0.0) > CV_SHARE * reach:
        out.append(f"{source}: the cross-validated error of the {model} fit is "
                   f"{cv['rms_um']:.3g} µm RMS, {cv['rms_um'] / reach:.0%} of the "
                   f"{reach:.3g} µm reach: depths from this curve are uncertain by about that "
                   f"much (measure more levels, or with std_um)")
    out.extend(_support(gray, depth, reach=reach, model=model, cv=cv, source=source,
                        direction=direction, scored=scored))
    return out


def _support(gray, depth, *, reach: float, model: str, cv: dict | None, source: str,
             direction: str = "rising", scored: bool = True) -> list[str]:
    """Warnings that the points cannot support the model."""
    out = []
    if cv is None and scored:
        out.append(f"{source}: the {model} fit could not be cross-validated with {gray.size} "
                   f"points: its error between the points is unknown (measure more levels, or "
                   f"let the auto model choose)")
    if reach <= 0:
        return out
    low, high = np.min(depth), np.max(depth)
    rising = int(np.count_nonzero((depth > low + 0.02 * reach) & (depth < high - 0.02 * reach)))
    if rising + 2 < MIN_RISING:  # the two ends count
        out.append(f"{source}: only {rising} point(s) lie between the threshold and the reach: "
                   f"the curve's shape there is the {model} model's, not measured (measure at "
                   f"least {MIN_RISING - 2} levels where the depth rises)")
    first = int(np.argmin(gray))
    if direction == "rising" and gray[first] > 0 and depth[first] > SPREAD_SHARE * reach:
        out.append(f"{source}: no level below gray {_levels(gray[first])} is measured, and it "
                   f"already develops {depth[first]:.3g} µm: below it the curve is extrapolated "
                   f"to depth 0 at gray 0 (measure the threshold, and gray 0)")
    jumps = np.abs(np.diff(depth))
    if jumps.size:
        i = int(np.argmax(jumps))
        if jumps[i] > GAP_SHARE * reach and gray[i + 1] - gray[i] > 1:
            out.append(f"{source}: between gray {_levels(gray[i])} and {_levels(gray[i + 1])} "
                       f"the depth changes by {jumps[i]:.3g} µm ({jumps[i] / reach:.0%} of the "
                       f"reach) with no point between: the fit there is the {model} model's "
                       f"guess (measure levels in between)")
    return out


def response_warnings(fit, square_gray, square_depth) -> list[str]:
    """The warnings of a fitted gray response
    (:class:`~graylitho_cad.exposure.calibration.response_fit.
    ResponseFit`) and the squares it read the cells against, each one sentence."""
    g = np.asarray(square_gray, dtype=np.float64)
    d = np.asarray(square_depth, dtype=np.float64)
    ok = np.isfinite(g) & np.isfinite(d)
    order = np.argsort(g[ok])
    g, d = g[ok][order], d[ok][order]
    out = []
    steps, fallback = contradictions(g, d)
    if steps:
        listed = "; ".join(f"gray {_levels(a)} -> {_levels(b)}: {da:.3g} -> {db:.3g} µm"
                           for a, b, da, db, _ in steps[:4])
        out.append(f"{len(steps)} of {d.size - 1} steps between the uniform squares go down by "
                   f"more than {fallback:.3g} µm ({SPREAD_SHARE:.0%} of their range: {listed}): "
                   f"the levels the cells are read against contradict each other; re-measure "
                   f"those squares")
    if fit.rms > RESPONSE_RMS:
        out.append(f"the response cells disagree with the fitted e(g) by {fit.rms:.2g} RMS in "
                   f"relative exposure (more than {RESPONSE_RMS:g}): the cells are not read "
                   f"consistently (the scan's origin, or levelling?)")
    informed = getattr(fit, "informed", None)
    g_max = getattr(getattr(fit, "response", None), "g_max", None)
    if informed is not None and g_max and informed[0] > EXTRAPOLATED_SHARE * g_max:
        out.append(f"the cells inform e(g) from gray {informed[0]:.0f} to {informed[1]:.0f} "
                   f"only: below gray {informed[0]:.0f} the table is extrapolated to e(0) = 0 "
                   f"(lay out response cells at lower levels too)")
    if fit.used < RESPONSE_CELLS:
        out.append(f"only {fit.used} response cells could be read: between their levels the "
                   f"table follows the smoothing, not the measurement (at least "
                   f"{RESPONSE_CELLS} are needed to shape it)")
    return out
