"""Cells of the text tables labs write: one reader for contrast curves, chip manifests and scans.

A lab PC writes a table the way its locale and its software like: commas between cells, or
semicolons with decimal commas (a European locale), or tabs, with or without quotes around the
cells and the header names. :func:`sniff` reads the *dialect* of a file from its lines once, and
:meth:`Dialect.cells` splits every line the same way, a decimal comma turned into a point in a
numeric cell. The rules:

- semicolons between the cells (``0;1,5``): the separator is ``;`` and a comma is a decimal
  comma;
- else tabs (``0<TAB>1,5``): the separator is a tab, and a comma is a decimal comma when no line
  has a decimal point;
- else commas: the separator (a decimal comma then needs quotes: ``"0,5","1,2"``);
- else runs of spaces;

and quotes around cells (``"gray";"depth (µm)"``) are read as CSV quotes with that separator.
``Dialect.describe()`` says in words how the file was read, for a command's report.

>>> d = sniff(["gray;depth_um", "0;0,0", "50;1,5"])
>>> d.describe()
'semicolon-separated, decimal commas'
>>> d.cells("50;1,5")
['50', '1.5']
>>> sniff(['"gray","depth_um"', '"0","0.0"']).cells('"gray","depth_um"')
['gray', 'depth_um']
"""

from __future__ import annotations

import csv
import re
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import TableError

_NUMBER_WITH_COMMA = re.compile(r"^\s*[-+]?\d*,\d+([eE][-+]?\d+)?\s*$")
_NAMES = {",": "comma-separated", ";": "semicolon-separated", "\t": "tab-separated",
          " ": "space-separated"}


@dataclass(frozen=True)
class Dialect:
    """How the cells of a table are written.

    Attributes
    ----------
    delimiter : {',', ';', '\\t', ' '}
        Between the cells (``' '`` is a run of spaces).
    decimal : {'.', ','}
        The decimal mark of the numbers.
    quoted : bool
        Whether cells are quoted (read as CSV quotes).
    """

    delimiter: str = ","
    decimal: str = "."
    quoted: bool = False

    def cells(self, line: str) -> list[str]:
        """The cells of one line, stripped, quotes removed, a decimal comma of a number turned
        into a point (``'1,5'`` -> ``'1.5'``); empty cells are kept between separators, not at
        the ends of a space-separated line."""
        text = line.strip()
        if self.delimiter == " ":
            cells = text.split()
        elif self.quoted or '"' in text:
            cells = next(csv.reader([text], delimiter=self.delimiter), [])
        else:
            cells = text.split(self.delimiter)
        limit = csv.field_size_limit()
        if any(len(c) > limit for c in cells):
            raise csv.Error(f"field larger than field limit ({limit})")
        cells = [c.strip() for c in cells]
        if self.decimal == ",":
            cells = [c.replace(",", ".") if _NUMBER_WITH_COMMA.match(c) else c for c in cells]
        return cells

    def describe(self) -> str:
        """The dialect in words: ``'semicolon-separated, decimal commas'``."""
        words = _NAMES[self.delimiter]
        if self.quoted:
            words += ", quoted cells"
        if self.decimal == ",":
            words += ", decimal commas"
        return words


def sniff(lines: Iterable[str]) -> Dialect:
    """The dialect of a table from its lines (comment lines starting with ``#`` and blank lines
    are ignored). See the module doc for the rules."""
    body = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    quoted = any('"' in ln for ln in body)
    unquoted = [re.sub(r'"[^"]*"', "x", ln) for ln in body]  # separators outside quotes
    if any(";" in ln for ln in unquoted):
        delimiter = ";"
    elif any("\t" in ln for ln in unquoted):
        delimiter = "\t"
    elif any("," in ln for ln in unquoted):
        delimiter = ","
    else:
        delimiter = " " if not quoted or not body else ","
    decimal = "."
    if delimiter in (";", "\t"):
        cells = [c for ln in body for c in Dialect(delimiter, ".", quoted).cells(ln)]
        with_comma = any(_NUMBER_WITH_COMMA.match(c) for c in cells)
        with_point = delimiter == "\t" and any(re.search(r"\d\.\d", ln) for ln in body)
        if with_comma and not with_point:
            decimal = ","
    elif delimiter == "," and quoted:
        cells = [c for ln in body for c in Dialect(",", ".", True).cells(ln)]
        if any(_NUMBER_WITH_COMMA.match(c) for c in cells):
            decimal = ","
    return Dialect(delimiter=delimiter, decimal=decimal, quoted=quoted)


def read_rows(text: str, *, source: str = "the table"
              ) -> tuple[Dialect, list[tuple[int, list[str]]]]:
    """The dialect and the (line number, cells) of every line of a table that is neither blank
    nor a ``#`` comment, numbered from 1.

    Raises
    ------
    TableError
        For a line that cannot be split (a cell beyond the CSV field limit, a broken quote);
        the message names ``source`` and the line.
    """
    lines = text.splitlines()
    dialect = sniff(lines)
    rows = []
    for n, line in enumerate(lines, start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            try:
                rows.append((n, dialect.cells(line)))
            except csv.Error as error:
                raise TableError(f"{source} line {n}: malformed CSV ({error})") from None
    return dialect, rows


def read_records(text: str, *, source: str = "the table"
                 ) -> tuple[Dialect, list[str], list[tuple[int, dict[str, str]]]]:
    """The dialect, the header (the first row) and each further row as a mapping of header name
    to cell, with its line number; a short row gets ``''`` for its missing cells."""
    dialect, rows = read_rows(text, source=source)
    if not rows:
        return dialect, [], []
    header = rows[0][1]
    records = [(n, dict(zip(header, cells + [""] * (len(header) - len(cells)))))
               for n, cells in rows[1:]]
    return dialect, header, records
