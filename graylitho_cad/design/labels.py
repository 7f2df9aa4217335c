"""Labels a chip carries in its own relief: text and an orientation mark made of cubes.

Every label is geometry the lithography reproduces: each lit dot of a 5 x 7 bitmap font becomes
part of a :func:`~graylitho_cad.library.Shape.of` ``cube`` (dots that touch along a row are one
cube), ``stroke`` µm wide and ``depth`` µm tall, so labels go through the same scene, rasterizer
and calibration as the shapes they name. Glyphs are 5 dots wide and 7 tall with one dot of space
between characters; the text is drawn exactly the same way every time.

>>> text_size("B12", stroke=2.0)
(34.0, 14.0)
>>> GLYPHS["L"][-1]
'#####'
"""

from __future__ import annotations

from dataclasses import dataclass

from ..library import Shape

#: Dots across and down one glyph.
GLYPH_COLUMNS, GLYPH_ROWS = 5, 7

#: A classic 5 x 7 font: digits, capitals and a few signs. Row 0 is the top of the glyph.
GLYPHS: dict[str, tuple[str, ...]] = {
    "0": (".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."),
    "1": ("..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "2": (".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"),
    "3": ("#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."),
    "4": ("...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."),
    "5": ("#####", "#....", "####.", "....#", "....#", "#...#", ".###."),
    "6": ("..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."),
    "7": ("#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."),
    "8": (".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."),
    "9": (".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."),
    "A": (".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "B": ("####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."),
    "C": (".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."),
    "D": ("###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."),
    "E": ("#####", "#....", "#....", "####.", "#....", "#....", "#####"),
    "F": ("#####", "#....", "#....", "####.", "#....", "#....", "#...."),
    "G": (".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"),
    "H": ("#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "I": (".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "J": ("..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."),
    "K": ("#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"),
    "L": ("#....", "#....", "#....", "#....", "#....", "#....", "#####"),
    "M": ("#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"),
    "N": ("#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"),
    "O": (".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."),
    "P": ("####.", "#...#", "#...#", "####.", "#....", "#....", "#...."),
    "Q": (".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"),
    "R": ("####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"),
    "S": (".####", "#....", "#....", ".###.", "....#", "....#", "####."),
    "T": ("#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."),
    "U": ("#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."),
    "V": ("#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."),
    "W": ("#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."),
    "X": ("#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"),
    "Y": ("#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."),
    "Z": ("#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"),
    "-": (".....", ".....", ".....", "#####", ".....", ".....", "....."),
    ".": (".....", ".....", ".....", ".....", ".....", ".##..", ".##.."),
    " ": (".....",) * 7,
}


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle [x0, x1] x [y0, y1], µm (y up)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def gap_to(self, other: Box) -> float:
        """Distance between the two rectangles, µm (0 if they touch or overlap)."""
        dx = max(other.x0 - self.x1, self.x0 - other.x1, 0.0)
        dy = max(other.y0 - self.y1, self.y0 - other.y1, 0.0)
        return (dx * dx + dy * dy) ** 0.5

    def as_list(self) -> list[float]:
        return [self.x0, self.y0, self.x1, self.y1]


def row_name(index: int) -> str:
    """Spreadsheet-style name of the row ``index`` (0-based): A..Z, AA, AB, ...

    >>> [row_name(i) for i in (0, 25, 26, 27, 701, 702)]
    ['A', 'Z', 'AA', 'AB', 'ZZ', 'AAA']
    """
    if index < 0:
        raise ValueError(f"row index {index} must be >= 0")
    name = ""
    index += 1
    while index:
        index, rest = divmod(index - 1, 26)
        name = chr(ord("A") + rest) + name
    return name


def text_size(text: str, *, stroke: float) -> tuple[float, float]:
    """Width and height, µm, of ``text`` drawn with dots ``stroke`` µm wide."""
    if not text:
        return 0.0, 0.0
    return (len(text) * (GLYPH_COLUMNS + 1) - 1) * stroke, GLYPH_ROWS * stroke


def text_boxes(text: str, *, x0: float, y_top: float, stroke: float) -> list[Box]:
    """The cubes' footprints of ``text`` whose top-left corner is (x0, y_top), µm.

    Lit dots that touch along a glyph row are merged into one box, left to right, top to bottom,
    character by character.
    """
    boxes = []
    for k, char in enumerate(text.upper()):
        glyph = GLYPHS.get(char)
        if glyph is None:
            known = "".join(sorted(GLYPHS)).strip()
            raise ValueError(f"label text {text!r}: no glyph for {char!r} (known: {known})")
        left = x0 + k * (GLYPH_COLUMNS + 1) * stroke
        for r, line in enumerate(glyph):
            c = 0
            while c < GLYPH_COLUMNS:
                if line[c] != "#":
                    c += 1
                    continue
                start = c
                while c < GLYPH_COLUMNS and line[c] == "#":
                    c += 1
                boxes.append(Box(left + start * stroke, y_top - (r + 1) * stroke,
                                 left + c * stroke, y_top - r * stroke))
    return boxes


def mark_boxes(*, x0: float, y_top: float, long: float, short: float,
               stroke: float) -> list[Box]:
    """An L-shaped orientation mark with its corner at the top-left (x0, y_top), µm.

    The long arm runs ``long`` µm along the top (+x), the short arm ``short`` µm down the left
    (−y), both ``stroke`` wide. Arms of unequal length make the L chiral: no rotation or mirror
    image of the chip looks like another.
    """
    if not long > short > stroke:
        raise ValueError(f"mark: need long={long:g} > short={short:g} > stroke={stroke:g}")
    return [Box(x0, y_top - stroke, x0 + long, y_top),
            Box(x0, y_top - short, x0 + stroke, y_top - stroke)]


def cubes(boxes: list[Box], *, depth: float) -> list[Shape]:
    """Each box as a ``cube`` shape ``depth`` µm tall standing on z = 0."""
    return [Shape.of("cube", size=[b.x1 - b.x0, b.y1 - b.y0, depth],
                     at=((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2)) for b in boxes]
