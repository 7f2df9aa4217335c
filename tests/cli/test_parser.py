"""The parser a run builds: its own command in full, the others by name and help alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import graylitho_cad
from graylitho_cad.cli import build_parser

# The source under test, for the processes started in a temporary folder.
SOURCE = str(Path(graylitho_cad.__file__).resolve().parent.parent)

# Every command of `graylitho --help`, in its order (written out here, apart from the CLI).
COMMANDS = ("render", "shapes", "sweep", "chip", "response", "calibrate", "simulate", "compare",
            "recalibrate", "optics", "machines", "watch", "view", "schema")


def _subcommands(parser):
    return next(a for a in parser._actions if a.dest == "command")


def test_the_full_parser_lists_every_command_in_order():
    assert tuple(_subcommands(build_parser()).choices) == COMMANDS


@pytest.mark.parametrize("argv", [[], ["--help"], ["--version"], ["rendr"]]
                         + [[name, "--help"] for name in COMMANDS])
def test_the_help_of_a_run_is_that_of_the_full_parser(argv):
    full, run = build_parser(), build_parser(argv)
    assert run.format_help() == full.format_help()
    assert tuple(_subcommands(run).choices) == COMMANDS
    if argv and argv[0] in COMMANDS:  # the command itself is built in full
        name = argv[0]
        assert (_subcommands(run).choices[name].format_help()
                == _subcommands(full).choices[name].format_help())
        assert _subcommands(run).choices[name].get_default("func") is not None


def test_a_render_imports_no_other_command():
    probe = ("import sys; from graylitho_cad.cli import build_parser; "
             "build_parser(['render', 'r.yaml']); "
             "print(sorted(m.rsplit('.', 1)[1] for m in sys.modules "
             "if m.startswith('graylitho_cad.cli.')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": SOURCE})
    assert done.stdout.strip() == "['render', 'render_common']", done.stderr


RENDER_PROBE = """
import sys
from pydantic import BaseModel
from graylitho_cad.cli import main

status = main(["render", "r.yaml", "-o", "m.tif", "-q"])

def models(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from models(sub)

print(status)
print(sorted({m.__name__ for m in models(BaseModel) if m.__pydantic_complete__}))
print(sorted(m for m in sys.modules if m.startswith("graylitho_cad.")))
"""


def test_a_plain_render_builds_and_imports_only_what_it_uses(tmp_path):
    (tmp_path / "r.yaml").write_text("canvas: {size: [20, 10], pixel: 1}\nmax_depth: 5\n"
                                     "shapes:\n  - {type: cone, at: [10, 5], radius: 4, "
                                     "height: 5}\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-c", RENDER_PROBE], capture_output=True, text=True,
                          cwd=tmp_path, env={**os.environ, "PYTHONPATH": SOURCE})
    status, built, modules = done.stdout.splitlines()
    assert status == "0" and (tmp_path / "m.tif").is_file(), done.stderr
    # The recipe's models and the one shape's parameters: no other shape, sweep or wafer.
    assert eval(built) == ["_CanvasModel", "_FieldsModel", "_RecipeModel", "cone_params"]
    unused = {"graylitho_cad.design.wafer", "graylitho_cad.design.sweep",
              "graylitho_cad.design.sweep_models", "graylitho_cad.machines.profile",
              "graylitho_cad.machines.profile_model", "graylitho_cad.exposure.psf.spec",
              "graylitho_cad.cli.watch", "graylitho_cad.cli.view", "graylitho_cad.cli.chip",
              "graylitho_cad.cli.sweep", "graylitho_cad.cli.schema"}
    assert not unused & set(eval(modules))
