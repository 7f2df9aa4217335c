"""The ``graylitho`` command line: a thin layer over the library, heavy imports inside commands.

Bad input ends with one sentence on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line like every other error."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"graylitho: error: {message} (see {self.prog} --help)\n")


# The commands in the order of ``graylitho --help``: the module that registers them and the
# one-line help each gives its ``add_parser`` (a test checks the two agree). A run imports only
# the module of its own command; the others are listed by name and help alone.
_COMMANDS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("render", (("render", "render a YAML recipe to a mask"),)),
    ("shapes", (("shapes", "list the shape library"),)),
    ("sweep", (("sweep", "parametric sweep of any shape parameter on one chip"),)),
    ("chip", (("chip", "calibration chip: squares of single gray levels + manifest"),
              ("response", "fit the machine's gray response from a scan of a chip's response "
                           "cells"))),
    ("calibrate", (("calibrate", "fit a measured contrast curve and store it"),)),
    ("simulate", (("simulate", "predict the depth a mask develops"),)),
    ("compare", (("compare", "compare a measured profile or height map with the design"),
                 ("recalibrate", "refit a calibration from compare reports of known masks"))),
    ("optics", (("optics", "focus, spot, Strehl ratio and diffraction orders of the relief"),)),
    ("machines", (("machines", "the machine profiles: frame, pixel, levels, formats, with "
                               "sources"),)),
    ("watch", (("watch", "re-render a recipe on every save"),)),
    ("view", (("view", "write an interactive HTML view of a recipe or a mask"),)),
    ("schema", (("schema", "the reference of every recipe key, or a JSON Schema"),)),
)


def _command_of(argv: list[str]) -> str | None:
    """The command an argument list names: its first word not an option (the top level has
    only flags), or None."""
    return next((word for word in argv if not word.startswith("-")), None)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The CLI's parser; with ``argv``, only the command it names is built in full (the others
    have their name and help, enough for ``graylitho --help`` and a mistyped command)."""
    import importlib

    parser = _Parser(
        prog="graylitho",
        description="Parametric 3D microstructures to calibrated grayscale lithography masks.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = None if argv is None else _command_of(argv)
    for module, names in _COMMANDS:
        if argv is None or any(name == wanted for name, _ in names):
            importlib.import_module(f"{__name__}.{module}").register(commands)
        else:
            for name, help in names:
                commands.add_parser(name, help=help)
    for sub in commands.choices.values():
        sub.add_argument("--confine", metavar="DIR",
                         help="read only files inside DIR (symbolic links resolved; bundled "
                              "calibrations and machines too): for recipes from others")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status."""
    import warnings

    from ..errors import GrayLithoError, GrayLithoWarning
    from ..progress import reporting

    if argv is None:
        argv = sys.argv[1:]
    _quiet_libraries()
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if args.version:
        from .._version import __version__

        print(f"graylitho-cad {__version__}")
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        _refuse_repeats(parser, args, argv)
        with warnings.catch_warnings():
            # Commands print the warnings of a render themselves, one line each; any other
            # Python warning (a discarded cache entry, ...) is one line too.
            warnings.simplefilter("ignore", GrayLithoWarning)
            warnings.showwarning = _show_warning
            # --quiet silences the progress bars too (they appear only on a terminal anyway).
            from ..files import inputs_kept

            with reporting(not getattr(args, "quiet", False)), inputs_kept():
                if getattr(args, "confine", None):
                    from ..files import confined

                    with confined(args.confine):
                        return args.func(args)
                return args.func(args)
    except BrokenPipeError:
        sys.stderr.close()  # the reader went away (e.g. `graylitho shapes | head`)
        return 0
    except (GrayLithoError, RecursionError, OSError) as error:
        # OSError: e.g. a read-only folder or a full disk while writing
        print(f"graylitho: error: {error_text(error)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("graylitho: interrupted", file=sys.stderr)
        return 130


def error_text(error: BaseException, where: str | os.PathLike | None = None) -> str:
    """The one line that says what went wrong, for the errors a command reports instead of a
    traceback: a :class:`~graylitho_cad.errors.GrayLithoError`'s own sentence, input nested
    too deeply, too little memory, or an error of the operating system (its file, else
    ``where``, e.g. the recipe being rendered)."""
    from ..errors import GrayLithoError, one_line, os_error_text

    if isinstance(error, GrayLithoError):
        return one_line(error.for_command_line())
    prefix = f"{where}: " if where is not None else ""
    if isinstance(error, RecursionError):
        return f"{prefix}the input is nested too deeply"
    if isinstance(error, MemoryError):
        return f"{prefix}the render needs more memory than there is"
    assert isinstance(error, OSError)
    if error.filename:
        prefix = f"{error.filename}: "
    return one_line(prefix + os_error_text(error))


def _refuse_repeats(parser: argparse.ArgumentParser, args: argparse.Namespace,
                    argv: list[str]) -> None:
    """An option that takes one value, given twice (``--relief A.stl --relief B.glb``), is an
    error: argparse would keep the last silently."""
    command = getattr(args, "command", None)
    sub = next((a.choices.get(command) for a in parser._actions
                if isinstance(a, argparse._SubParsersAction)), None) if command else None
    if sub is None:
        return
    words = argv[:argv.index("--")] if "--" in argv else argv
    for action in sub._actions:
        if type(action) is not argparse._StoreAction or not action.option_strings:
            continue
        given = [w for w in words for o in action.option_strings
                 if w == o or (o.startswith("--") and w.startswith(o + "="))]
        if len(given) > 1:
            from ..errors import UsageError

            name = max(action.option_strings, key=len)
            raise UsageError(f"{name} is given {len(given)} times; give it once (only one "
                             f"value is used)")


def _quiet_libraries() -> None:
    """tifffile logs its doubts about a file and trimesh logs tracebacks of what it tried and
    recovered from: neither reaches the terminal (a file's fault is our one sentence)."""
    import logging

    for name in ("tifffile", "trimesh"):
        logger = logging.getLogger(name)
        if not any(isinstance(h, logging.NullHandler) for h in logger.handlers):
            logger.addHandler(logging.NullHandler())
        logger.propagate = False


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Python warnings (a discarded cache entry, ...) as one line each."""
    from ..errors import one_line

    print(f"graylitho: warning: {one_line(str(message))}", file=sys.stderr)
