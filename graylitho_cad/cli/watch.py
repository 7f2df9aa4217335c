"""The ``graylitho watch`` command: re-render a recipe on every save, in one warm process.

    graylitho watch RECIPE.yaml -o MASK.tif [--preview P.png] [--depth D.tif] [--view]
    graylitho watch RECIPE.yaml -o MASK.gds --klayout

Renders once, then polls the modification times of the recipe and of the files it names (a
calibration file, imported meshes or images) every ``--interval`` seconds and renders again as
soon as one changes; the render is reported once the files have stayed as it read them for one
interval, and rendered again if they changed meanwhile. Imports, compiled kernels and meshes
stay loaded (:mod:`graylitho_cad.geometry.warm`), so a one-number edit costs only the work it
changes. Each render prints one line: the predicted depth error when the sidecar has one, else
the usual summary; a bad edit prints its one-line error and the watch waits for the next save.
Outputs that exist before the watch starts are refused without ``--force``; after that the watch
rewrites its own outputs. With ``--view`` the HTML view (:mod:`graylitho_cad.io.view`) is served
on 127.0.0.1 and follows every render in place (:mod:`graylitho_cad.cli.live`). With
``--klayout`` (a GDSII or OASIS mask) a running KLayout reloads the mask after every render
(klive's protocol, :mod:`graylitho_cad.io.klive`); without one listening, one warning line is
printed and the watch goes on. Ctrl-C ends it.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path


def register(commands) -> argparse.ArgumentParser:
    watch = commands.add_parser(
        "watch", help="re-render a recipe on every save",
        description="Render a recipe, then render it again each time it (or a file it names, "
                    "such as a calibration) is saved, keeping everything loaded in between.")
    watch.add_argument("recipe", help="recipe YAML file")
    watch.add_argument("-o", "--output", required=True,
                       help="mask file (.tif, .png, .bmp, .gds, .oas)")
    watch.add_argument("--depth", metavar="DEPTH.tif", help="also write the depth map")
    watch.add_argument("--preview", metavar="PREVIEW.png", help="also write a PNG preview")
    watch.add_argument("--force", action="store_true",
                       help="overwrite outputs that exist before the watch starts")
    watch.add_argument("--interval", type=float, default=0.05, metavar="S",
                       help="seconds between checks of the files (default 0.05)")
    watch.add_argument("--max-renders", type=int, metavar="N",
                       help="stop after N renders, failed ones included (default: never)")
    watch.add_argument("--no-cache", action="store_true",
                       help="neither read nor write the tessellation cache")
    watch.add_argument("--view", action="store_true",
                       help="serve the interactive view on 127.0.0.1 (the port is printed); "
                            "it follows every render, keeping the camera where it is")
    watch.add_argument("--port", type=int, default=0, metavar="N",
                       help="port of --view (default: a free one)")
    watch.add_argument("--klayout", action="store_true",
                       help="reload the mask (-o .gds or .oas) in a running KLayout after every "
                            "render (the klive plugin, 127.0.0.1 port 8082 or "
                            "GRAYLITHO_KLIVE_PORT)")
    from .render_common import psf_argument

    watch.add_argument("--psf", type=psf_argument,
                       help="point spread of the view's prediction: 'gaussian 1.5 um', a "
                            "mapping as in a recipe or a YAML file of one (default: the "
                            "recipe's)")
    watch.set_defaults(func=watch_command)
    return watch


@dataclass(frozen=True)
class Outcome:
    """What one render of a watch gave: ``ok`` and the line printed for it."""

    ok: bool
    message: str
    seconds: float
    #: The recipe (or a file it names) changed while it was read: nothing was written.
    changed: bool = False


class _ChangedWhileRead(Exception):
    """Raised between parsing and rendering when the files changed since they were stamped."""


def watch_command(args: argparse.Namespace) -> int:
    from ..errors import UsageError
    from ..pipeline.render_recipe import check_outputs

    if not args.interval > 0:
        raise UsageError(f"--interval {args.interval:g} must be > 0")
    if args.max_renders is not None and args.max_renders < 1:
        raise UsageError(f"--max-renders {args.max_renders} must be >= 1")
    check_outputs(args.output, depth=args.depth, preview=args.preview, force=args.force)
    if args.klayout and Path(args.output).suffix.lower() not in (".gds", ".oas"):
        raise UsageError(f"--klayout shows a GDSII or OASIS mask in KLayout: give -o MASK.gds "
                         f"or MASK.oas, not {Path(args.output).name}")
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port} must be in 0..65535")
    live = None
    if args.view:
        from .live import LiveView

        try:
            live = LiveView(args.port)
        except OSError as error:
            raise UsageError(f"--view: cannot listen on 127.0.0.1 port {args.port} "
                             f"({error.strerror or error})") from None
        print(f"view at {live.url} (127.0.0.1 only)", flush=True)

    klayout = _KLayout(args.output) if args.klayout else None

    def report(outcome: Outcome) -> None:
        if live is not None:
            if outcome.ok:
                outcome = _publish(live, args, outcome)
            else:
                live.fail(outcome.message)
        stream = sys.stdout if outcome.ok else sys.stderr
        print(outcome.message, file=stream, flush=True)
        if klayout is not None and outcome.ok:
            klayout.show()

    try:
        watch_recipe(args.recipe, args.output, depth=args.depth, preview=args.preview,
                     cache=not args.no_cache, interval=args.interval,
                     max_renders=args.max_renders, report=report)
    except KeyboardInterrupt:
        return 0
    finally:
        if live is not None:
            live.close()
    return 0


class _KLayout:
    """The mask shown in a running KLayout after each render; the first failure to reach it is
    one warning line, later ones are silent until it answers again."""

    def __init__(self, mask) -> None:
        self.mask, self.warned = Path(mask), False

    def show(self) -> None:
        from ..io.klive import show

        problem = show(self.mask)
        if problem is None:
            self.warned = False
        elif not self.warned:
            print(f"graylitho: warning: {problem}", file=sys.stderr, flush=True)
            self.warned = True


def _publish(live, args: argparse.Namespace, outcome: Outcome) -> Outcome:
    """Hand the live view the new render (rendered again in memory, meshes warm)."""
    from ..errors import GrayLithoError
    from .view import recipe_view

    options = argparse.Namespace(input=args.recipe, psf=args.psf, no_cache=args.no_cache,
                                 correct=False)
    try:
        live.publish(recipe_view(options))
    except (GrayLithoError, RecursionError, MemoryError, OSError) as error:
        message = f"graylitho: error: {failure_text(error, Path(args.recipe))}"
        live.fail(message)
        return Outcome(False, message, outcome.seconds)
    return outcome


def failure_text(error: BaseException, recipe: Path) -> str:
    """One line for a render that failed: the error's own sentence (which names the file and
    line), or for an error of Python's the recipe and what it means."""
    from . import error_text

    return error_text(error, recipe)


def watch_recipe(recipe: str | Path, output: str | Path, *, depth=None, preview=None,
                 cache: bool = True, interval: float = 0.05, max_renders: int | None = None,
                 report: Callable[[Outcome], None] = print,
                 sleep: Callable[[float], None] = time.sleep) -> int:
    """Render ``recipe`` to ``output`` now and after every change of it or the files it names.

    Parameters
    ----------
    recipe, output : path
        The recipe YAML and the mask it renders to (rewritten on every render).
    depth, preview : path, optional
        Also write the depth map and the preview.
    cache : bool
        Use the on-disk tessellation cache (and keep meshes in memory).
    interval : float, > 0
        Seconds between checks of the modification times.
    max_renders : int, optional
        Return after this many renders (failed ones included); never by default.
    report : callable
        Called with the :class:`Outcome` of each render.
    sleep : callable
        Waits between checks (``time.sleep``).

    Returns
    -------
    int
        The number of renders.
    """
    from ..geometry.warm import WarmMeshes, keep_meshes
    from ..library.imports import LoadedFiles

    recipe = Path(recipe)
    watched: tuple[Path, ...] = (recipe,)
    renders = 0
    files = LoadedFiles()  # the files the recipe names, parsed once per content
    with keep_meshes(WarmMeshes()):  # this command owns the stores
        while True:
            named = _named_files(recipe)
            if named is not None:  # else keep following what the last readable recipe named
                watched = (recipe, *named)
            before = _stamps(watched)  # before rendering: a save during the render is seen
            seen = time.perf_counter()

            def unchanged(w: tuple[Path, ...] = watched, b: dict = before) -> bool:
                return _stamps(w) == b

            outcome = render_once(recipe, output, depth=depth, preview=preview, cache=cache,
                                  unchanged=unchanged, files=files)
            if not outcome.changed:
                # Reported once the files have stayed as they were read for one interval (a
                # save may take several writes); the mask is already written by then.
                rest = interval - (time.perf_counter() - seen)
                if rest > 0 and (not outcome.ok or _stamps(watched) == before):
                    sleep(rest)
            if outcome.changed or _stamps(watched) != before:
                _settle(watched, interval, sleep)
                continue  # read while being saved: render what the save ends with
            renders += 1
            if renders == 1 and outcome.ok:
                # Between renders, load the compiled heights-to-levels pass for the next ones.
                from ..exposure.fused import load_in_background

                load_in_background()
            report(outcome)
            if max_renders is not None and renders >= max_renders:
                return renders
            while _stamps(watched) == before:
                sleep(interval)


def _settle(paths, interval: float, sleep) -> None:
    """Wait until the files stop changing for one interval (an editor's save may take several
    writes)."""
    seen = _stamps(paths)
    while True:
        sleep(interval)
        now = _stamps(paths)
        if now == seen:
            return
        seen = now


def render_once(recipe: Path, output, *, depth=None, preview=None, cache: bool = True,
                unchanged: Callable[[], bool] | None = None, files=None) -> Outcome:
    """Render ``recipe`` once, overwriting the outputs, and say how it went. ``unchanged`` is
    asked once the recipe is parsed: when it says no, nothing is rendered or written (the
    recipe was read while being saved) and the outcome is ``changed``. The files the recipe
    names are read into ``files`` (a :class:`~graylitho_cad.library.imports.LoadedFiles`, the
    caller's across renders; the recipe's own when None)."""
    import json

    from ..errors import GrayLithoError
    from ..files import inputs_kept
    from ..pipeline.render_recipe import sidecar_path
    from .render import render_command

    start = time.perf_counter()
    argv = ["render", str(recipe), "-o", str(output), "--force", "-q",
            *(["--depth", str(depth)] if depth else []),
            *(["--preview", str(preview)] if preview else []),
            *([] if cache else ["--no-cache"])]
    args = _parser().parse_args(argv)  # every option at its default, as the CLI sets it
    args.recipe = str(recipe)
    args.loaded_files = files
    if unchanged is not None:
        def after_parse(_recipe) -> None:
            if not unchanged():
                raise _ChangedWhileRead

        args.after_parse = after_parse
    try:
        with inputs_kept():  # each render is a command of its own: its inputs are its own
            render_command(args)
    except _ChangedWhileRead:
        return Outcome(False, "", time.perf_counter() - start, changed=True)
    except (GrayLithoError, RecursionError, MemoryError, OSError) as error:
        seconds = time.perf_counter() - start
        return Outcome(False, f"graylitho: error: {failure_text(error, recipe)}", seconds)
    seconds = time.perf_counter() - start
    sidecar = json.loads(sidecar_path(output).read_text(encoding="utf-8"))
    return Outcome(True, f"{recipe.name} ({seconds:.2f} s): {summary(output, sidecar)}",
                   seconds)


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """The CLI's parser, built once a process (parsing gives a new namespace every time)."""
    from . import build_parser

    return build_parser()


def summary(output, sidecar: dict) -> str:
    """What was written, and the predicted depth error when the sidecar has one."""
    from .render import prediction_line

    image = sidecar["image"]
    line = (f"wrote {output}: {image['cols']} x {image['rows']} px at {image['pixel_um']:g} µm, "
            f"{image['bits']}-bit, gray {image['gray_min']}..{image['gray_max']}, "
            f"{sidecar.get('polarity', '')}, calibration "
            f"{sidecar.get('calibration', {}).get('name', '')}")
    prediction = sidecar.get("prediction")
    return f"{line}; {prediction_line(prediction)}" if prediction else line


def _named_files(recipe: Path) -> tuple[Path, ...] | None:
    """The files a recipe names that exist: its calibration file and every ``file:`` value
    (relative paths from the recipe's folder). None when the recipe cannot be read."""
    from ..design.recipe import parse_yaml_mapping
    from ..errors import GrayLithoError
    from ..files import read_input_text

    try:
        data = parse_yaml_mapping(read_input_text(recipe), source=str(recipe),
                                  what="a recipe is a mapping")
    except (GrayLithoError, OSError, UnicodeDecodeError):
        return None
    found = []
    calibration = data.get("calibration")
    if isinstance(calibration, str) and calibration != "linear":
        found += _calibration_files(calibration, recipe.parent)
    found += [recipe.parent / value for value in _file_values(data)]
    return tuple(dict.fromkeys(p for p in found if p.is_file()))


def _calibration_files(spec: str, base: Path) -> list[Path]:
    from ..errors import GrayLithoError
    from ..exposure.calibration.calibrations import resolve_calibration
    from ..exposure.calibration.contrast import sidecar_path

    try:
        path = resolve_calibration(spec, base_dir=base)
    except GrayLithoError:
        return []
    return [path, sidecar_path(path)] if path.suffix == ".csv" else [path]


def _file_values(data) -> Iterable[str]:
    if isinstance(data, dict):
        for key, value in data.items():
            if key == "file" and isinstance(value, str):
                yield value
            else:
                yield from _file_values(value)
    elif isinstance(data, list):
        for item in data:
            yield from _file_values(item)


def _stamps(paths: Iterable[Path]) -> dict[Path, tuple[int, int] | None]:
    out: dict[Path, tuple[int, int] | None] = {}
    for path in paths:
        try:
            stat = path.stat()
            out[path] = (stat.st_mtime_ns, stat.st_size)
        except OSError:
            out[path] = None
    return out
