"""Every command and code block of the README works as written.

The README's fenced blocks are taken as a reader takes them, in order, in one fresh folder
holding the repository's ``shapes/``: a ``yaml`` block whose first line is a comment ``# NAME``
is saved as NAME; each line of a ``sh`` block is a command, its parts joined by ``&&`` run one
after the other (``graylitho`` is this Python's CLI); the ``python`` block is run by
``tests/cli/test_python_api.py``. A part that is not run here is in :data:`NOT_RUN` with the
reason. The ``graylitho`` commands of the inline code spans name only options their subcommand
has.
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
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)

#: The parts of the README's commands that are not run here, and why.
NOT_RUN = {
    "python3 -m pip install .": "installs the package; .ci/run installs it in a fresh venv",
    'python3 -m pip install ".[test]"': "installs the test extras; .ci/run runs it as written",
    "python3 -P -m pytest": "the test suite itself; .ci/run runs it as written",
}


def readme_blocks() -> list[tuple[str, str]]:
    """The (language, text) of each fenced block of the README, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(README.read_text(encoding="utf-8"))]


def command_parts() -> list[str]:
    """Every command of the README's sh blocks, its ``&&`` parts apart, in order."""
    parts = []
    for language, text in readme_blocks():
        if language == "sh":
            for line in text.splitlines():
                parts.extend(p.strip() for p in line.split("&&") if p.strip())
    return parts


def inline_commands() -> list[str]:
    """The ``graylitho`` commands of the README's code spans outside its blocks."""
    text = FENCE.sub("", README.read_text(encoding="utf-8"))
    return re.findall(r"`(graylitho [^`]+)`", " ".join(text.split()))


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser([name])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_every_file_the_readme_links_to_exists():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README.read_text(encoding="utf-8"))
    assert len(links) > 20
    assert [link for link in links if not (ROOT / link).is_file()] == []


def test_the_set_up_commands_are_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    sh = [text.strip() for language, text in readme_blocks() if language == "sh"]
    assert sh[0] == ("python3 -m pip install . && graylitho render shapes/fig3-sinusoid.yaml "
                     "-o sinusoid.tif --preview sinusoid.png")
    assert sh[1] == 'python3 -m pip install ".[test]" && python3 -P -m pytest'
    assert sh[1] in ci


def test_every_command_is_run_or_says_why_not():
    parts = command_parts()
    assert set(NOT_RUN) <= set(parts)
    others = [p for p in parts if p not in NOT_RUN]
    assert others and all(p.startswith("graylitho ") for p in others), others
    languages = [language for language, _ in readme_blocks()]
    assert languages.count("python") == 1 and set(languages) <= {"sh", "yaml", "python"}


@pytest.mark.parametrize("command", inline_commands())
def test_every_option_an_inline_command_names_exists(command):
    words = command.split()
    if words[1] == "COMMAND":
        return
    known = {o for a in _subparser(words[1])._actions for o in a.option_strings}
    for word in words[2:]:
        if word.startswith("--"):
            assert word.split("=", 1)[0] in known, f"{words[1]} has no option {word}"


def test_the_readme_blocks_run_in_order(tmp_path, monkeypatch, capsys):
    (tmp_path / "shapes").symlink_to(ROOT / "shapes")
    monkeypatch.chdir(tmp_path)
    ran = []
    for language, text in readme_blocks():
        first = text.splitlines()[0]
        if language == "yaml" and re.fullmatch(r"# [\w.-]+\.ya?ml", first):
            (tmp_path / first[2:]).write_text(text, encoding="utf-8")
        elif language == "sh":
            for line in text.splitlines():
                for part in (p.strip() for p in line.split("&&")):
                    if part and part not in NOT_RUN:
                        code = main(shlex.split(part)[1:])
                        assert code == 0, f"{part}\n{capsys.readouterr().err}"
                        ran.append(part)
    assert len(ran) == 5
    # What the text says of the outputs.
    assert {"sinusoid.tif", "sinusoid.json", "sinusoid.png", "first.tif", "first.json",
            "first-depth.tif", "first.png", "first.gds", "first.lyp",
            "first.html"} <= {p.name for p in tmp_path.iterdir()}
    import tifffile

    assert tifffile.imread(tmp_path / "sinusoid.tif").shape == (1080, 1920)
    assert tifffile.imread(tmp_path / "first.tif").shape == (240, 400)
