"""The ``graylitho`` command line: a thin layer over the library, heavy imports inside commands.

Bad input ends with one sentence on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line like every other error."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"graylitho: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="graylitho",
        description="Parametric 3D microstructures to calibrated grayscale lithography masks.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    from . import (
        calibrate,
        chip,
        compare,
        machines,
        optics,
        render,
        schema,
        shapes,
        simulate,
        sweep,
        view,
        watch,
    )

    for command in (render, shapes, sweep, chip, calibrate, simulate, compare, optics, machines,
                    watch, view, schema):
        command.register(commands)
    for sub in commands.choices.values():
        sub.add_argument("--confine", metavar="DIR",
                         help="read only files inside DIR (symbolic links resolved; bundled "
                              "calibrations and machines too): for recipes from others")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status."""
    import warnings

    from ..errors import GrayLithoError, GrayLithoWarning, one_line, os_error_text
    from ..progress import reporting

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from .._version import __version__

        print(f"graylitho-cad {__version__}")
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        with warnings.catch_warnings():
            # Commands print the warnings of a render themselves, one line each; any other
            # Python warning (a discarded cache entry, ...) is one line too.
            warnings.simplefilter("ignore", GrayLithoWarning)
            warnings.showwarning = _show_warning
            # --quiet silences the progress bars too (they appear only on a terminal anyway).
            with reporting(not getattr(args, "quiet", False)):
                if getattr(args, "confine", None):
                    from ..files import confined

                    with confined(args.confine):
                        return args.func(args)
                return args.func(args)
    except GrayLithoError as error:
        print(f"graylitho: error: {one_line(error.for_command_line())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RecursionError:
        print("graylitho: error: the input is nested too deeply", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        sys.stderr.close()  # the reader went away (e.g. `graylitho shapes | head`)
        return 0
    except OSError as error:  # e.g. a read-only folder or a full disk while writing
        where = f"{error.filename}: " if error.filename else ""
        print(f"graylitho: error: {one_line(where + os_error_text(error))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("graylitho: interrupted", file=sys.stderr)
        return 130


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Python warnings (a discarded cache entry, ...) as one line each."""
    from ..errors import one_line

    print(f"graylitho: warning: {one_line(str(message))}", file=sys.stderr)
