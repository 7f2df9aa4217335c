"""Every ``graylitho`` command the README quotes works as written.

The commands are taken from the README's ``sh`` code blocks (continuation lines joined,
comments dropped) and from its inline code spans. A command made of real words only (no
placeholder such as ``RECIPE.yaml``, ``NAME``, ``[--force]``, ``A|B`` or ``...``) whose input
files exist is run as written, in a fresh folder holding the repository's ``shapes/``; every
command, synopsis or not, names only options its subcommand has.
"""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from graylitho_cad.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def readme_commands() -> list[tuple[int, str]]:
    """(line, command) of every ``graylitho`` command in the README's sh blocks and code
    spans, in order."""
    lines = README.read_text(encoding="utf-8").splitlines()
    found: list[tuple[int, str]] = []
    block = None
    pending = ""
    for number, line in enumerate(lines, start=1):
        if line.startswith("```"):
            block = line[3:].strip() if block is None else None
            continue
        if block in ("sh", "bash", "shell", "console"):
            text = pending + " " + line.split(" #", 1)[0].strip() if pending else \
                line.split(" #", 1)[0].strip()
            if text.endswith("\\"):
                pending = text[:-1].strip()
                continue
            pending = ""
            for part in text.split("&&"):
                part = part.strip()
                if part.startswith("graylitho "):
                    found.append((number, part))
        elif block is None:
            found.extend((number, span) for span in re.findall(r"`(graylitho [^`]+)`", line))
    return found


_PLACEHOLDER = re.compile(r"[A-Z][A-Z0-9_]*(\.[a-z0-9]+)?|[A-Z0-9]+(,[A-Z0-9]+)+")


def is_placeholder(token: str) -> bool:
    """Whether a word stands for something the reader supplies (``RECIPE.yaml``, ``NAME``,
    ``calibrations/NAME.yaml``, ``X0,Y0,X1,Y1``, ``[--force]``, ``dots|diffusion``, ``...``)."""
    if re.search(r"[\[\]|]|\.\.\.", token):
        return True
    return any(_PLACEHOLDER.fullmatch(part) for part in token.split("/") if part)


def _words(command: str) -> list[str]:
    try:
        return shlex.split(command)
    except ValueError:
        return command.split()


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser([name])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _inputs_exist(words: list[str], sub: argparse.ArgumentParser) -> bool:
    """Whether the files the command reads (its positional words that look like files) exist
    in the repository."""
    takes_value = {o for a in sub._actions if a.option_strings and a.nargs != 0
                   for o in a.option_strings}
    skip = False
    for word in words[2:]:
        if skip:
            skip = False
            continue
        if word in takes_value:
            skip = True
            continue
        if not word.startswith("-") and re.search(r"\.(yaml|yml|csv|tif|txt|json)$", word) \
                and not (ROOT / word).exists():
            return False
    return True


COMMANDS = readme_commands()


def test_the_readme_has_commands():
    assert len(COMMANDS) > 30
    assert any("chip --response 80:255 -o chip.tif" in c for _, c in COMMANDS)


@pytest.mark.parametrize("line,command", COMMANDS, ids=[f"line{n}" for n, _ in COMMANDS])
def test_every_option_the_readme_names_exists(line, command):
    words = _words(command)
    sub = _subparser(words[1])
    known = {o for a in sub._actions for o in a.option_strings}
    for word in words[2:]:
        option = word.strip("[]").split("=", 1)[0]
        if option.startswith("--") and not is_placeholder(option.strip("-")):
            assert option in known, f"README line {line}: {words[1]} has no option {option}"


RUNNABLE = [(n, c) for n, c in COMMANDS
            if not any(is_placeholder(w) for w in _words(c)[1:])
            and _inputs_exist(_words(c), _subparser(_words(c)[1]))]


def test_the_chip_and_first_render_commands_are_run():
    runnable = [c for _, c in RUNNABLE]
    assert "graylitho chip --response 80:255 -o chip.tif" in runnable
    assert any(c.startswith("graylitho render shapes/fig3-sinusoid.yaml") for c in runnable)


@pytest.mark.slow
@pytest.mark.parametrize("line,command", RUNNABLE, ids=[f"line{n}" for n, _ in RUNNABLE])
def test_the_readme_command_runs_as_written(tmp_path, monkeypatch, capsys, line, command):
    (tmp_path / "shapes").symlink_to(ROOT / "shapes")
    monkeypatch.chdir(tmp_path)
    code = main(_words(command)[1:])
    err = capsys.readouterr().err
    assert code == 0, f"README line {line}: {command}\n{err}"
