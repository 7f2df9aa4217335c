"""Pages of the reference generated from the code as the build starts.

- ``reference/cli.md``: every command of ``graylitho``, walked from the argparse parser
  (:func:`graylitho_cad.cli.build_parser`), with its help as ``graylitho COMMAND --help`` prints it;
- ``reference/shapes.md``: the constructor of every registered shape (the function whose
  signature is the shape's schema), documented by autodoc.

A page is rewritten only when its text changes, so a rebuild does not re-read it.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

# Docstrings are written as plain text with formulas in it: |dx| is an absolute value, not a
# reStructuredText substitution, and x ** 2 a power, not the start of strong emphasis.
_ABSOLUTE = re.compile(r"\|(?=[^\s|])([^|]*?[^\s|\\])\|")
_POWER = re.compile(r"(?<=\s)\*\*(?=[\s,.;:)]|$)")


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name) or "", sub


def cli_page() -> str:
    """The CLI reference as MyST Markdown."""
    from graylitho_cad.cli import build_parser

    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "80"  # argparse wraps its help to the terminal's width
    try:
        parser = build_parser()
        lines = ["# Command line", "",
                 "Generated from the parser of `graylitho` (`graylitho_cad.cli.build_parser`): "
                 "each section is what `graylitho COMMAND --help` prints. Every command also "
                 "takes `--confine DIR` ([](../how-to/confine.md)). Bad input ends with one "
                 "sentence on stderr and exit status 2.", "",
                 "```text", parser.format_help().rstrip(), "```", ""]
        for name, help, sub in _subcommands(parser):
            lines += [f"## `graylitho {name}`", "", (help[:1].upper() + help[1:] + ".")
                      if help else "", "", "```text", sub.format_help().rstrip(), "```", ""]
    finally:
        if previous is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = previous
    return "\n".join(lines)


def shapes_page() -> str:
    """Every shape constructor of ``graylitho_cad.shapes``, grouped by kind, for autodoc."""
    from graylitho_cad.library import REGISTRY

    lines = ["# Shape constructors", "",
             "`graylitho_cad.shapes` has one typed, keyword-only constructor for every shape "
             "of the library (`from graylitho_cad import shapes; shapes.lens(diameter=38, "
             "sag=6)`), returning the `Shape` that `Recipe.create(shapes=[...])` takes. Its "
             "keywords are the shape's schema (the keys of `docs/schema.md`, which a recipe's "
             "`{type: NAME, ...}` validates against the same way), plus the placement `at`, "
             "`rotate` and `z`; every length is µm, or a string with its unit (`\"250 nm\"`). "
             "The stub `graylitho_cad/shapes.pyi` gives editors and mypy every parameter, so a "
             "misspelt keyword or shape name is an error before anything runs. Generated from "
             "`graylitho_cad.library.REGISTRY`.", ""]
    kinds = {"solid": "Solids and surfaces", "array": "Arrays", "boolean": "Booleans"}
    for kind, title in kinds.items():
        lines += [f"## {title}", ""]
        for name in sorted(REGISTRY):
            if REGISTRY[name].kind != kind:
                continue
            lines += [f"### `{name}`", "", "```{eval-rst}",
                      f".. autofunction:: graylitho_cad.shapes.{name}",
                      "```", ""]
    return "\n".join(lines)


def _plain_formulas(app, what, name, obj, options, lines) -> None:
    """Escape the formulas of plain-text docstrings, outside inline literals and doctests."""
    for i, line in enumerate(lines):
        if line.lstrip().startswith((">>>", "...")):
            continue
        parts = line.split("`")
        for k in range(0, len(parts), 2):  # the even parts are outside backticks
            parts[k] = _POWER.sub(r"\\*\\*", _ABSOLUTE.sub(r"\\|\1\\|", parts[k]))
        lines[i] = "`".join(parts)


def _generate(app) -> None:
    src = Path(app.srcdir)
    _write(src / "reference" / "cli.md", cli_page())
    _write(src / "reference" / "shapes.md", shapes_page())
    _pictures(src)


#: The pictures of docs/reference/pictures.md, drawn by docs/pictures.py at every build.
PICTURES = "_static/pictures"


def _pictures(src: Path) -> None:
    """Draw every kind of picture graylitho makes into ``_static/pictures`` (docs/pictures.py,
    in a process of its own: it runs the commands a user runs)."""
    import subprocess
    import sys

    out = src / PICTURES
    done = subprocess.run([sys.executable, str(src / "pictures.py"), str(out)],
                          capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"docs/pictures.py failed:\n{done.stdout}{done.stderr}")
    view = ("![The HTML view of the lens-array figure](../_static/pictures/view.png)\n"
            if (out / "view.png").exists() else
            "(No screenshot here: these pages were built where Debian's chromium or Playwright "
            "is missing.)\n")
    _write(src / "reference" / "view-picture.md", view)


def setup(app):
    app.connect("builder-inited", _generate)
    app.connect("autodoc-process-docstring", _plain_formulas)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}


class LabOrder:
    """The gallery's examples in the order a lab meets the tasks (sphinx-gallery sort key)."""

    ORDER = ["plot_first_mask.py", "plot_calibration_chip.py", "plot_correction.py",
             "plot_compare_scan.py", "plot_lens_array_focal_length.py", "plot_blazed_grating.py",
             "plot_sweep.py", "plot_wafer.py", "plot_halftone.py"]

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __repr__(self) -> str:
        return f"<{type(self).__name__}>"

    def __call__(self, filename: str):
        name = os.path.basename(filename)
        return (self.ORDER.index(name) if name in self.ORDER else len(self.ORDER), name)
