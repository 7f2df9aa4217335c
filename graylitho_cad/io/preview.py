"""PNG pictures of a mask for people: the developed depth in false colour with µm coordinates on
both axes, a depth colour bar and a scale bar (preview), and a cross-section along a line
(profile plot).

Both take plain arrays and are deterministic: the same arrays give the same bytes. Text is drawn
with a font that has µ (DejaVu Sans, found with ``fc-match``); without one, lengths read "um".
"""

from __future__ import annotations

import functools
import io as _io
import math
import os
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import write_bytes

MAX_WIDTH = 1920


def nice_length(target: float) -> float:
    """The 1-2-5 number nearest below ``target``: 100, 200, 500, ..."""
    exponent = math.floor(math.log10(target))
    for mantissa in (5, 2, 1):
        if mantissa * 10 ** exponent <= target:
            return mantissa * 10 ** exponent
    return 10 ** exponent


#: Colour map of depth (viridis, sampled at 0, 1/4, 1/2, 3/4 and 1): shallow dark, deep bright.
COLOURS = np.array([(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)],
                   dtype=np.float64)


@functools.cache
def font_path() -> str | None:
    """A TrueType font file with the µ sign (DejaVu Sans preferred), or None."""
    candidates = []
    try:
        found = subprocess.run(["fc-match", "-f", "%{file}", "DejaVu Sans:charset=b5"],
                               capture_output=True, text=True, timeout=10, check=False)
        candidates.append(found.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    candidates += ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                   "/usr/share/fonts/TTF/DejaVuSans.ttf", "/Library/Fonts/DejaVuSans.ttf"]
    for candidate in candidates:
        if candidate and os.path.isfile(candidate) and candidate.lower().endswith(".ttf"):
            return candidate
    return None


def _font(size: int):
    from PIL import ImageFont

    path = font_path()
    return ImageFont.truetype(path, size) if path else ImageFont.load_default()


def micro() -> str:
    """``µm`` when the preview font has µ, else ``um``."""
    return "µm" if font_path() else "um"


#: Entries of the colour table between 0 and the top value: 256 between each two of
#: :data:`COLOURS`, so that every colour of it is an entry.
STEPS = 256 * (len(COLOURS) - 1)


@functools.cache
def colour_table() -> np.ndarray:
    """(STEPS + 1, 3) uint8: the colour of ``k / STEPS`` of the top value, linear between
    :data:`COLOURS` and rounded."""
    x = np.arange(STEPS + 1) / 256
    i = np.minimum(x.astype(np.int64), len(COLOURS) - 2)
    f = (x - i)[:, None]
    table = np.rint(COLOURS[i] * (1 - f) + COLOURS[i + 1] * f).astype(np.uint8)
    table.flags.writeable = False
    return table


def false_colour(values: np.ndarray, top: float) -> np.ndarray:
    """(rows, cols, 3) uint8: ``values`` from 0 to ``top`` through :data:`COLOURS` (NaN as 0),
    each value the nearest of the :func:`colour_table`'s 1025 steps (within 1/2048 of the
    range: one level of 255 at most)."""
    values = np.asarray(values, dtype=np.float64)
    t = values * (STEPS / top) if top > 0 else values * 0.0
    np.fmax(t, 0.0, out=t)  # NaN and below 0: 0 (fmax takes the number of a NaN pair)
    np.fmin(t, STEPS, out=t)
    t += 0.5
    return np.take(colour_table(), t.astype(np.uint16), axis=0)


def depth_of_levels(gray: np.ndarray, level_table) -> np.ndarray:
    """The depth each gray level develops, µm, from the calibration's (gray, depth) pairs."""
    levels, depths = (np.asarray(a, dtype=np.float64) for a in level_table)
    return np.interp(gray.astype(np.float64), levels, depths)


#: Where the map's top-left pixel sits in a preview: room for the y axis and a margin above.
IMAGE_ORIGIN = (84, 12)


def zoom_factor(size: tuple[int, int], *, width: int = 640, most: int = 8) -> int:
    """The integer magnification that brings a small map to about ``width`` pixels.

    >>> zoom_factor((120, 120)), zoom_factor((1920, 1080)), zoom_factor((20, 10))
    (5, 1, 8)
    """
    return max(1, min(most, width // max(1, size[0]), 2 * width // max(1, size[1])))


def region_window(region: tuple[float, float, float, float], *, pixel: float,
                  shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """(r0, r1, c0, c1) of the pixels whose centres lie in ``region`` (x0, y0, x1, y1; µm).

    >>> region_window((10, 0, 20, 5), pixel=1.0, shape=(10, 40))
    (5, 10, 10, 20)
    """
    rows, cols = shape
    x0, y0, x1, y1 = region
    x0, x1 = sorted((x0, x1))
    y0, y1 = sorted((y0, y1))
    height = rows * pixel
    c0, c1 = max(0, math.ceil(x0 / pixel - 0.5)), min(cols, math.floor(x1 / pixel - 0.5) + 1)
    r0 = max(0, math.ceil((height - y1) / pixel - 0.5))
    r1 = min(rows, math.floor((height - y0) / pixel - 0.5) + 1)
    if c1 <= c0 or r1 <= r0:
        raise ValueError(f"the preview region {x0:g},{y0:g},{x1:g},{y1:g} µm holds no pixel "
                         f"centre of the {cols * pixel:g} x {height:g} µm canvas")
    return r0, r1, c0, c1


def render_preview(gray: np.ndarray, **options) -> bytes:
    """PNG bytes of :func:`preview_page`."""
    image, _ = preview_page(gray, **options)
    buffer = _io.BytesIO()
    image.save(buffer, format="PNG", optimize=False, compress_level=PNG_LEVEL)
    return buffer.getvalue()


def preview_page(gray: np.ndarray, *, pixel: float, g_max: int,
                 level_table: tuple[np.ndarray, np.ndarray], title: str = "",
                 depth: np.ndarray | None = None, calibration: dict | None = None,
                 quantity: str = "developed depth", unit: str | None = None,
                 max_depth: float | None = None, reach: float | None = None,
                 region: tuple[float, float, float, float] | None = None,
                 fields: Sequence[tuple[float, float, float, float]] = (),
                 field_names: Sequence[str] | None = None,
                 colour_top: float | None = None,
                 labels: Sequence[tuple] = ()):
    """The preview as a Pillow image and the box of every text on it: the developed depth in
    false colour with µm coordinates along x (below, "x (µm)") and y (left, growing upwards,
    "y (µm)"), and below it a scale bar, a colour bar titled with what it shows, the
    calibration's name, whether it is illustrative, and its reach (a red mark on the bar, or
    stated beyond it), and the title. No text overlaps another or leaves the picture: a caption
    too long for a line is wrapped, a label too wide for its cell is left out.

    Parameters
    ----------
    gray : (rows, cols) ndarray
        The mask as rendered (row 0 at the top, not mirrored).
    pixel : float, > 0
        Pixel size, µm.
    g_max : int
        Largest gray level.
    level_table : (ndarray, ndarray)
        The calibration's achievable (gray, depth) pairs; without ``depth`` the preview shows
        the depth each pixel's level develops.
    depth : (rows, cols) ndarray, optional
        The design depth, µm, shown instead.
    calibration : dict, optional
        The calibration's ``describe()``: its ``name`` and ``illustrative`` flag are printed.
    quantity, unit : str
        What the colours show and its unit (µm by default), for the colour bar.
    max_depth : float, optional
        The design's deepest depth, µm: the colours' range when nothing deeper than 0 is shown.
        The colours run from 0 to the deepest value shown, so that a shallow design uses the
        whole colour map.
    reach : float, optional
        The calibration's deepest depth, µm, marked on the colour bar (or stated beyond it).
    region : (x0, y0, x1, y1), optional
        Show only the pixels whose centres lie in this rectangle, µm, at native resolution.
    fields : list of (x0, y0, x1, y1)
        Exposure fields, µm, drawn as outlines over the map, each named in its top-left corner
        when the name fits.
    field_names : list of str, optional
        The fields' names (their numbers from 1 by default).
    colour_top : float, optional
        The value of the last colour, whatever else is shown (larger values take it too).
    labels : list of (x, y, text) or (x, y, text, width)
        Text centred at (x, y), µm, white on a dark outline so that it reads on any colour; with
        ``width`` (µm, the cell it names) left out when wider than that cell, and any label that
        would overlap one already drawn is left out too.
    """
    from PIL import Image

    shown = depth_of_levels(gray, level_table) if depth is None else np.asarray(depth, float)
    full_height = shown.shape[0] * pixel
    x_left = y_top = 0.0
    if region is not None:
        r0, r1, c0, c1 = region_window(region, pixel=pixel, shape=shown.shape)
        shown = shown[r0:r1, c0:c1]
        x_left, y_top = c0 * pixel, r0 * pixel
    top = _colour_top(shown, level_table, max_depth=max_depth, colour_top=colour_top)
    picture, scale = _map_picture(shown, top)
    font, um = _font(13), micro()
    unit = um if unit is None else unit
    left, above = IMAGE_ORIGIN
    width = max(left + picture.width + 40, 720)
    captions = _caption_lines(calibration=calibration, reach=reach, top=top, unit=unit,
                              title=title.replace(" um", f" {um}") if title else "")
    captions = [line for text in captions for line in _wrapped(text, font, width - 20)]
    bars = above + picture.height + AXIS_BAND
    height = bars + 58 + 18 * len(captions) + 6
    canvas = Image.new("RGB", (width, height), (40, 40, 40))
    canvas.paste(picture, (left, above))
    page = _Page(canvas)
    um_per_px = pixel / scale
    _axes(page, font, um, box=(left, above, picture.width, picture.height),
          x_left=x_left, y_top=full_height - y_top, um_per_px=um_per_px)
    to_preview = _PreviewPlace(left, above, x_left, full_height - y_top, um_per_px)
    _overlays(page, picture.size, to_preview, fields=fields, field_names=field_names,
              labels=labels)
    _bars(page, font, y=bars, picture_width=picture.width, um_per_px=um_per_px, top=top,
          unit=unit, quantity=quantity, reach=reach)
    for k, line in enumerate(captions):
        page.text((10, bars + 58 + 18 * k), line, fill=(230, 230, 230) if k == 0 else
                  (200, 200, 200), font=font)
    return canvas, page.boxes


#: zlib level of the previews' PNGs: fast (a preview is a picture to look at, not an archive).
PNG_LEVEL = 1
#: Rows under the map for the x axis: tick labels, then "x (µm)".
AXIS_BAND = 46


def _colour_top(shown: np.ndarray, level_table, *, max_depth: float | None,
                colour_top: float | None) -> float:
    """The value of the last colour: ``colour_top``, else the deepest value shown, else (nothing
    shown deeper than 0) ``max_depth`` or the calibration's deepest level."""
    if colour_top is not None:
        return float(colour_top)
    deepest = float(np.nanmax(shown)) if shown.size and np.isfinite(shown).any() else 0.0
    if deepest > 0:
        return deepest
    if max_depth is not None and max_depth > 0:
        return float(max_depth)
    depths = np.asarray(level_table[1])
    return float(depths.max()) if depths.size else 0.0


def _map_picture(shown: np.ndarray, top: float):
    """The false-colour map of ``shown``, reduced to the preview's width by an even whole
    number of pixels (each preview pixel the mean of a block of map pixels: fine periodic
    patterns average to their mean, not to beats) or magnified by whole pixels; with its scale
    (preview pixels per map pixel)."""
    from PIL import Image

    scale = 1.0
    if shown.shape[1] > MAX_WIDTH:
        factor = 2 * math.ceil(shown.shape[1] / (2 * MAX_WIDTH))
        image = Image.fromarray(np.ascontiguousarray(shown, dtype=np.float32), mode="F")
        shown = np.asarray(image.reduce(factor), dtype=np.float64)
        scale = 1.0 / factor
    picture = Image.fromarray(false_colour(shown, top), "RGB")
    zoom = zoom_factor(picture.size)
    if zoom > 1:  # a small region: each pixel an integer square, so pixels stay pixels
        scale = float(zoom)
        picture = picture.resize((picture.width * zoom, picture.height * zoom),
                                 Image.Resampling.NEAREST)
    return picture, scale


@dataclass(frozen=True)
class _PreviewPlace:
    """Where design coordinates (µm) fall on the preview: the map's corner in preview pixels,
    the design coordinates of its left and top edges and the µm per preview pixel."""

    left: int
    above: int
    x_left: float
    y_top: float
    um_per_px: float

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        return (self.left + (x - self.x_left) / self.um_per_px,
                self.above + (self.y_top - y) / self.um_per_px)


class _Page:
    """A Pillow canvas that keeps the box (left, top, right, bottom) of every text drawn on it,
    so that a new text can be checked against them, and the layout tested."""

    def __init__(self, canvas) -> None:
        from PIL import ImageDraw

        self.canvas = canvas
        self.draw = ImageDraw.Draw(canvas)
        self.boxes: list[tuple[str, tuple[int, int, int, int]]] = []

    def box(self, xy, text: str, *, font, anchor: str = "la", stroke_width: int = 0):
        return tuple(int(v) for v in self.draw.textbbox(xy, text, font=font, anchor=anchor,
                                                        stroke_width=stroke_width))

    def free(self, box, within=None) -> bool:
        """Whether ``box`` is inside the canvas (and ``within``) and overlaps no text drawn."""
        x0, y0, x1, y1 = within or (0, 0, self.canvas.width, self.canvas.height)
        if box[0] < x0 or box[1] < y0 or box[2] > x1 or box[3] > y1:
            return False
        return not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                       for _, b in self.boxes)

    def text(self, xy, text: str, *, font, fill, anchor: str = "la", **options) -> None:
        box = self.box(xy, text, font=font, anchor=anchor,
                       stroke_width=options.get("stroke_width", 0))
        self.draw.text(xy, text, fill=fill, font=font, anchor=anchor, **options)
        self.boxes.append((text, box))

    def vertical_text(self, centre, text: str, *, font, fill) -> None:
        """``text`` read bottom to top, centred at ``centre``."""
        from PIL import Image, ImageDraw

        x0, y0, x1, y1 = self.draw.textbbox((0, 0), text, font=font, anchor="lt")
        strip = Image.new("RGB", (int(x1 - x0) + 2, int(y1 - y0) + 2),
                          self.canvas.getpixel((0, 0)))
        ImageDraw.Draw(strip).text((1 - x0, 1 - y0), text, fill=fill, font=font, anchor="lt")
        strip = strip.transpose(Image.Transpose.ROTATE_90)
        left = round(centre[0] - strip.width / 2)
        top = round(centre[1] - strip.height / 2)
        self.canvas.paste(strip, (left, top))
        self.boxes.append((text, (left, top, left + strip.width, top + strip.height)))


def _overlays(page: _Page, size: tuple[int, int], place: _PreviewPlace, *, fields,
              field_names, labels) -> None:
    """Exposure fields (red outlines clipped to the map, each named in its top-left corner
    when the name fits) and text labels over the map (each where it fits)."""
    width, height = size
    left, above = place.left, place.above
    inside = (left, above, left + width, above + height)
    names = list(field_names) if field_names is not None else \
        [str(k) for k in range(1, len(fields) + 1)]
    small = _font(12)
    for (x0, y0, x1, y1), name in zip(fields, names):
        ax, ay = place(x0, y1)
        bx, by = place(x1, y0)
        ax, bx = (min(max(v, left), left + width - 1) for v in (ax, bx))
        ay, by = (min(max(v, above), above + height - 1) for v in (ay, by))
        if bx > ax and by > ay:
            page.draw.rectangle([ax, ay, bx, by], outline=(255, 70, 70), width=2)
            at = (ax + 4, ay + 3)
            box = page.box(at, name, font=small, stroke_width=2)
            if box[2] < bx - 2 and box[3] < by - 2 and page.free(box, inside):
                page.text(at, name, fill=(255, 200, 200), font=small, stroke_width=2,
                          stroke_fill=(0, 0, 0))
    label_font = _font(max(12, min(22, round(width / 60))))
    for label in labels:
        x, y_label, text = label[:3]
        at = place(x, y_label)
        box = page.box(at, text, font=label_font, anchor="mm", stroke_width=2)
        if len(label) > 3 and box[2] - box[0] > label[3] / place.um_per_px - 4:
            continue  # wider than its cell: the sidecar lists the value
        if page.free(box, inside):
            page.text(at, text, fill=(255, 255, 255), font=label_font, anchor="mm",
                      stroke_width=2, stroke_fill=(0, 0, 0))


def _bars(page: _Page, font, *, y: int, picture_width: int, um_per_px: float, top: float,
          unit: str, quantity: str, reach: float | None) -> None:
    """The scale bar (about a fifth of the map's width, rounded to 1-2-5 µm) under the map's
    left edge, and on the right the colour bar from 0 to ``top`` titled with ``quantity`` and
    ``unit``, with the calibration's reach marked in red when it lies on the bar."""
    from PIL import Image

    um = micro()
    white = (230, 230, 230)
    left = IMAGE_ORIGIN[0]
    width = page.canvas.width
    bar_um = nice_length(picture_width * um_per_px / 5)
    bar_px = max(1, round(bar_um / um_per_px))
    page.draw.rectangle([left, y + 20, left + bar_px, y + 26], fill=(255, 255, 255))
    page.text((left, y + 32), f"{bar_um:g} {um}", fill=white, font=font)
    bar_w = 256
    x0 = width - 32 - bar_w
    page.text((x0 + bar_w, y), f"{quantity} ({unit})" if unit else quantity, fill=white,
              font=font, anchor="ra")
    ramp = false_colour(np.tile(np.linspace(0.0, top, bar_w), (12, 1)), top)
    page.canvas.paste(Image.fromarray(ramp, "RGB"), (x0, y + 20))
    for value, anchor in ((0.0, "la"), (top / 2, "ma"), (top, "ra")):
        x = x0 + round(value / top * (bar_w - 1)) if top > 0 else x0
        page.draw.line([x, y + 32, x, y + 36], fill=white)
        page.text((x if anchor == "ma" else (x0 if anchor == "la" else x0 + bar_w), y + 38),
                  f"{value:.3g}", fill=white, font=font, anchor=anchor)
    if reach is not None and top > 0 and reach <= top:
        x = x0 + round(reach / top * (bar_w - 1))
        page.draw.line([x, y + 17, x, y + 35], fill=(255, 80, 80), width=2)


def _caption_lines(*, calibration: dict | None, reach: float | None, top: float, unit: str,
                   title: str) -> list[str]:
    """The calibration's name, whether it was measured and its reach; and the title."""
    lines = []
    reach_text = ""
    if reach is not None:
        where = "red mark on the bar" if top > 0 and reach <= top else "beyond the bar"
        reach_text = f"; reach {reach:.3g} {unit or micro()} ({where})"
    if calibration:
        name = calibration.get("name", calibration.get("kind", "?"))
        if calibration.get("kind") == "linear":
            state = "not measured"
        elif calibration.get("illustrative"):
            state = "illustrative, not a measurement"
        else:
            state = "measured"
        lines.append(f"calibration: {name} ({state}){reach_text}")
    elif reach_text:
        lines.append(f"calibration{reach_text}")
    if title:
        lines.append(title)
    return lines


def _wrapped(text: str, font, width: int) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels."""
    words, lines, line = text.split(" "), [], ""
    for word in words:
        trial = f"{line} {word}" if line else word
        if line and font.getlength(trial) > width:
            lines.append(line)
            line = word
        else:
            line = trial
    return [*lines, line] if line else lines


def _axes(page: _Page, font, um: str, *, box, x_left: float, y_top: float,
          um_per_px: float) -> None:
    """Ticks and µm coordinates along the bottom (x) and the left (y) of the map in ``box``
    (left, top, width, height in preview pixels), "x (µm)" centred under the x labels and
    "y (µm)" read upwards left of the y labels; ``x_left`` and ``y_top`` are the design
    coordinates of the map's left and top edges."""
    left, top, width, height = box
    white = (230, 230, 230)
    span_x, span_y = width * um_per_px, height * um_per_px
    step = nice_length(max(span_x, span_y) / 5)
    while step / um_per_px < 56:  # room for the labels: the next 1-2-5 step
        step = nice_length(step * 2.6)
    for value in _ticks(x_left, x_left + span_x, step):
        x = left + (value - x_left) / um_per_px
        page.draw.line([x, top + height + 1, x, top + height + 5], fill=white)
        page.text((x, top + height + 7), f"{value:g}", fill=white, font=font, anchor="ma")
    for value in _ticks(y_top - span_y, y_top, step):
        y = top + (y_top - value) / um_per_px
        page.draw.line([left - 6, y, left - 2, y], fill=white)
        page.text((left - 8, y), f"{value:g}", fill=white, font=font, anchor="rm")
    page.text((left + width / 2, top + height + 26), f"x ({um})", fill=white, font=font,
              anchor="ma")
    label_half = font.getlength(f"y ({um})") / 2
    page.vertical_text((14, max(top + height / 2, label_half + 2)), f"y ({um})", font=font,
                       fill=white)


def write_preview(path: str | os.PathLike, gray: np.ndarray, *, force: bool = False,
                  **options) -> Path:
    """Write :func:`render_preview` to ``path`` atomically."""
    return write_bytes(path, render_preview(gray, **options), force=force)


def line_samples(values: np.ndarray, line: tuple[float, float, float, float], *,
                 pixel: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance along ``line`` (x0, y0, x1, y1; µm, design coordinates) and the value of the
    pixel under each point, sampled every half pixel; points off the image are NaN."""
    rows, cols = values.shape
    x0, y0, x1, y1 = line
    length = math.hypot(x1 - x0, y1 - y0)
    n = max(2, int(math.ceil(length / (pixel / 2))) + 1)
    t = np.linspace(0.0, 1.0, n)
    x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
    c = np.floor(x / pixel).astype(np.int64)
    r = np.floor((rows * pixel - y) / pixel).astype(np.int64)
    inside = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
    out = np.full(n, np.nan)
    out[inside] = values[r[inside], c[inside]]
    return t * length, out


def render_profile_plot(depth: np.ndarray, **options) -> bytes:
    """PNG bytes of :func:`profile_figure`."""
    from . import plotstyle as style

    return style.png_bytes(profile_figure(depth, **options))


def profile_figure(depth: np.ndarray, *, line: tuple[float, float, float, float],
                   pixel: float, max_depth: float, predicted: np.ndarray | None = None,
                   title: str = ""):
    """A matplotlib Figure in the report plots' style (:mod:`.plotstyle`): the surface along
    ``line`` (minus the depth, the unexposed top at 0) of the design and, if given, of the
    predicted depth, against the distance along the line, µm."""
    from . import plotstyle as style

    u, design = line_samples(depth, line, pixel=pixel)
    x0, y0, x1, y1 = line
    heading = f"{title} from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g}) µm" if title else ""
    fig = style.figure(900 / style.DPI, 420 / style.DPI, title=heading)
    ax = style.axes(fig, 1, 1, 1)
    ax.plot(u, -design, color=style.DESIGN, lw=2.4, label="design")
    if predicted is not None:
        ax.plot(u, -line_samples(predicted, line, pixel=pixel)[1], color=style.PREDICTED,
                lw=1.3, label="predicted")
    ax.axhline(-max_depth, color=style.REACH, lw=0.8, ls=":", label=f"max_depth {max_depth:g} µm")
    if not np.isfinite(design).any():
        style.note(ax, "the line lies off the canvas")
    ax.set_xlim(0, max(float(u[-1]), 1e-9))
    ax.set_xlabel("distance along the line (µm)")
    ax.set_ylabel("surface (µm, unexposed top at 0)")
    ax.legend(loc="lower right")
    return fig


def _ticks(low: float, high: float, step: float | None = None) -> list[float]:
    """About five round tick values between ``low`` and ``high`` (or every ``step``)."""
    if step is None:
        step = nice_length((high - low) / 4) if high > low else 1.0
    first = math.ceil(low / step) * step
    return [round(first + k * step, 10) for k in range(int((high - first) / step + 1e-9) + 1)]


def write_profile_plot(path: str | os.PathLike, depth: np.ndarray, *, force: bool = False,
                       **options) -> Path:
    """Write :func:`render_profile_plot` to ``path`` atomically."""
    return write_bytes(path, render_profile_plot(depth, **options), force=force)
