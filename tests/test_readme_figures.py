"""The figures of ``docs/explanation/optics.md`` are the benchmarks':
``benchmarks/readme_figures.py`` regenerates every deterministic figure (focal lengths, spots,
Strehl ratios, efficiencies) and this test fails when one differs from the page's by more than
its noise. Timings are measured by the script (``--timings``), never asserted."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    if "readme_figures" in sys.modules:
        return sys.modules["readme_figures"]
    spec = importlib.util.spec_from_file_location("readme_figures",
                                                  ROOT / "benchmarks" / "readme_figures.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_figures"] = module  # a dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def test_every_figure_is_found_in_the_readme():
    figures = _script()
    written = figures.readme_values()
    assert set(written) == {k for f in figures.FIGURES for k in f.keys}
    # Half a unit of the last digit, plus 0.3 % of the value.
    assert figures.tolerance("48.5", 48.5) == pytest.approx(0.05 + 0.003 * 48.5)
    assert figures.tolerance("5", 5.0) == pytest.approx(0.5 + 0.015)


def test_a_drifted_figure_is_caught():
    figures = _script()
    written = {"mla.predicted.focus": (44.7, "44.7")}
    assert figures.compare({"mla.predicted.focus": 43.49}, written)[0].startswith("DRIFT")
    assert figures.compare({"mla.predicted.focus": 44.72}, written)[0].startswith("ok")


@pytest.mark.slow
def test_the_readme_figures_are_what_the_code_computes():
    figures = _script()
    lines = figures.compare(figures.deterministic(), figures.readme_values())
    drift = [line for line in lines if line.startswith("DRIFT")]
    assert not drift, "\n".join(drift) + "\n(run python benchmarks/readme_figures.py)"
