"""Every command and code block of the tutorials runs, in order, in one folder per page; every
``graylitho`` command written anywhere in the documentation names only options it has.

A page's fenced blocks are taken as a reader takes them, in a fresh folder holding the
repository's ``shapes/``: a ``yaml`` block whose first line is a comment ``# NAME`` is saved as
NAME; each line of a ``sh`` or ``console`` block is a command (``graylitho`` is this Python's
CLI); a ``python`` block runs as a script. A tutorial block that is not run is in
:data:`NOT_RUN` with the reason.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from graylitho_cad.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = ["first-mask", "calibrating-a-resist", "design-to-relief", "micro-optics"]
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)
#: Tutorial blocks that are not run, by (page, first line of the block): why not.
NOT_RUN: dict[tuple[str, str], str] = {}
#: Pages written by the build itself (from the parser and the registry), not by hand.
GENERATED = {"reference/cli.md", "reference/shapes.md", "reference/view-picture.md"}


def blocks(page: Path) -> list[tuple[str, str]]:
    """The (language, text) of each fenced block of a page, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(page.read_text(encoding="utf-8"))]


def runs(language: str, text: str) -> bool:
    """Whether the tutorial test runs (or saves) a block."""
    first = text.splitlines()[0] if text.strip() else ""
    return language in ("sh", "console", "python") or (
        language == "yaml" and re.fullmatch(r"# [\w.-]+\.ya?ml", first) is not None)


def run(command: list[str], folder: Path, what: str) -> None:
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{what} failed ({done.returncode}):\n{done.stderr[-2000:]}"


def test_every_tutorial_block_is_run_or_says_why_not():
    skipped = set()
    for name in TUTORIALS:
        page = DOCS / "tutorials" / f"{name}.md"
        languages = set()
        for language, text in blocks(page):
            languages.add(language)
            if not runs(language, text):
                key = (name, text.splitlines()[0])
                assert key in NOT_RUN, f"{name}: a {language} block is neither run nor listed"
                skipped.add(key)
        assert languages & {"sh", "console", "python"}, name
    assert skipped == set(NOT_RUN)  # no stale entry


def _documented_commands() -> list[tuple[str, str]]:
    """(page, command) of every ``graylitho`` line in the hand-written pages' sh, console and
    text blocks (continuation lines joined, comments dropped) and of their code spans."""
    found = []
    for page in sorted(DOCS.rglob("*.md")):
        name = page.relative_to(DOCS).as_posix()
        if name in GENERATED or name.startswith(("_build/", "auto_examples/")):
            continue
        prose = " ".join(FENCE.sub("", page.read_text(encoding="utf-8")).split())
        found.extend((name, span) for span in re.findall(r"`(graylitho [a-z][^`]*)`", prose))
        for language, text in blocks(page):
            if language not in ("sh", "console", "text"):
                continue
            pending = ""
            for line in text.splitlines():
                line = (pending + " " + line.split(" #", 1)[0].strip()).strip()
                if line.endswith("\\"):
                    pending = line[:-1]
                    continue
                pending = ""
                line = line.removeprefix("$ ")
                if line.startswith("graylitho "):
                    found.append((name, line))
    return found


def _options(command: str) -> set[str]:
    parser = build_parser([command])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {o for a in sub.choices[command]._actions for o in a.option_strings}


DOCUMENTED = _documented_commands()


def test_the_pages_have_commands():
    assert len(DOCUMENTED) > 60
    assert ("how-to/machines.md", "graylitho chip --response 80:255 -o chip.tif") in DOCUMENTED


@pytest.mark.parametrize("page,command", DOCUMENTED,
                         ids=[f"{p}:{i}" for i, (p, _) in enumerate(DOCUMENTED)])
def test_every_option_a_page_names_exists(page, command):
    words = command.split()
    known = _options(words[1])
    for word in words[2:]:
        option = word.strip("[]").split("=", 1)[0]
        if option.startswith("--") and option != "--":
            assert option in known, f"{page}: {words[1]} has no option {option}"


@pytest.mark.slow
@pytest.mark.parametrize("name", TUTORIALS)
def test_the_tutorial_runs(name, tmp_path):
    (tmp_path / "shapes").symlink_to(ROOT / "shapes")
    ran = 0
    for language, text in blocks(DOCS / "tutorials" / f"{name}.md"):
        first = text.splitlines()[0] if text.strip() else ""
        if language == "yaml" and re.fullmatch(r"# [\w.-]+\.ya?ml", first):
            (tmp_path / first[2:]).write_text(text, encoding="utf-8")
        elif language in ("sh", "console"):
            for line in text.splitlines():
                line = line.removeprefix("$ ").strip()
                if not line or line.startswith("#"):
                    continue
                words = shlex.split(line)
                if words[0] == "graylitho":
                    words = [sys.executable, "-m", "graylitho_cad.cli", *words[1:]]
                run(words, tmp_path, line)
                ran += 1
        elif language == "python":
            run([sys.executable, "-c", text], tmp_path, f"python block of {name}:\n{text}")
            ran += 1
    assert ran >= 3 and any(p.name != "shapes" for p in tmp_path.iterdir())
