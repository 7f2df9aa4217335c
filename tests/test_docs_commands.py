"""Every command and Python block of the tutorials runs, in order, in one folder per page.

A page's fenced blocks are taken as a reader takes them: a ``yaml`` block whose first line is a
comment ``# NAME`` is saved as NAME; each line of a ``sh`` or ``console`` block is a command
(``graylitho`` is this Python's CLI); a ``python`` block runs as a script. ``text`` blocks are
syntax summaries with placeholders and are not run.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = ["first-mask", "calibrating-a-resist", "design-to-relief", "micro-optics"]
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)


def blocks(page: Path) -> list[tuple[str, str]]:
    """The (language, text) of each fenced block of a page, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(page.read_text(encoding="utf-8"))]


def run(command: list[str], folder: Path, what: str) -> None:
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{what} failed ({done.returncode}):\n{done.stderr[-2000:]}"


def test_every_tutorial_has_commands_to_run():
    for name in TUTORIALS:
        languages = {language for language, _ in blocks(ROOT / "docs" / "tutorials" /
                                                        f"{name}.md")}
        assert languages & {"sh", "console", "python"}, name


@pytest.mark.slow
@pytest.mark.parametrize("name", TUTORIALS)
def test_the_tutorial_runs(name, tmp_path):
    for language, text in blocks(ROOT / "docs" / "tutorials" / f"{name}.md"):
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
        elif language == "python":
            run([sys.executable, "-c", text], tmp_path, f"python block of {name}:\n{text}")
    assert any(tmp_path.iterdir())
