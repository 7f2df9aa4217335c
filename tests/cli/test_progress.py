"""Progress of long work: a bar on stderr only when it is a terminal (and only for work longer
than the delay), silenced by --quiet or progress=False, a callback for Python callers."""

from __future__ import annotations

import io

import pytest

from graylitho_cad import progress as progress_module
from graylitho_cad.cli import main
from graylitho_cad.progress import counted, meter, reporting

RECIPE = """\
canvas: {size: [40, 30], pixel: 0.5}
max_depth: 10
calibration: linear
psf: gaussian 1 um
shapes:
  - {type: stairs, at: [20, 15], size: [30, 20], steps: 3, height: 8}
"""


class Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def on_terminal(monkeypatch) -> Terminal:
    """stderr replaced by a terminal (inside the test: pytest sets its own around fixtures)."""
    stream = Terminal()
    monkeypatch.setattr("sys.stderr", stream)
    monkeypatch.setattr(progress_module, "DELAY", 0.0)  # show even short work
    return stream


def test_bar_on_a_terminal_only(monkeypatch):
    terminal = on_terminal(monkeypatch)
    with meter("counting things", 5, unit="thing") as m:
        for _ in range(3):
            m.step()
        assert "counting things" in terminal.getvalue() and "/5" in terminal.getvalue()
    plain = io.StringIO()  # not a terminal: nothing
    monkeypatch.setattr("sys.stderr", plain)
    with meter("counting things", 5) as m:
        m.step()
    assert plain.getvalue() == ""


def test_the_default_delay_hides_short_work(monkeypatch):
    stream = Terminal()
    monkeypatch.setattr("sys.stderr", stream)
    assert progress_module.DELAY >= 0.5
    assert list(counted([1, 2, 3], "quick")) == [1, 2, 3]
    assert stream.getvalue() == ""


def test_silenced_and_callback(monkeypatch):
    terminal = on_terminal(monkeypatch)
    with reporting(False), meter("hidden", 4) as m:
        m.step()
    assert terminal.getvalue() == ""
    seen = []
    with reporting(lambda *a: seen.append(a)):
        assert list(counted(["a", "b"], "letters")) == ["a", "b"]
    assert seen == [("letters", 1, 2), ("letters", 2, 2)] and terminal.getvalue() == ""
    with pytest.raises(TypeError, match="progress must be None, True, False or a callable"), \
            reporting("yes"):
        pass


def test_render_reports_the_correction_to_a_callback(tmp_path):
    from graylitho_cad import load_recipe, render

    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    seen = []
    rendering = render(load_recipe(recipe), correct=True,
                       progress=lambda *a: seen.append(a))
    assert rendering.correction is not None and seen
    what, done, total = seen[-1]
    assert what.startswith("correcting")
    assert [d for _, d, _ in seen] == list(range(1, len(seen) + 1)) and done <= total
    assert done == rendering.correction.iterations or total == len(seen)


def test_cli_bar_and_quiet(tmp_path, monkeypatch):
    terminal = on_terminal(monkeypatch)
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    out = [str(recipe), "-o", str(tmp_path / "m.gds"), "--correct", "--force"]
    assert main(["render", *out, "-q"]) == 0
    assert "correcting" not in terminal.getvalue() and "GDSII" not in terminal.getvalue()
    assert main(["render", *out]) == 0
    text = terminal.getvalue()
    assert "correcting" in text and "GDSII levels" in text
