"""The package type-checks no worse than before: a ratchet on mypy's error count.

mypy runs on ``graylitho_cad`` with the configuration of ``[tool.mypy]`` in pyproject.toml, and
its errors are counted per subpackage (``design``, ``exposure``, ...; the top-level modules
count as ``graylitho_cad``). ``tests/data/mypy-baseline.json`` records the count each may have:

- more errors than recorded in a subpackage fails, printing the errors of that subpackage;
- fewer errors than recorded also fails, so that the gain is kept: lower the baseline with
  ``GRAYLITHO_UPDATE_MYPY_BASELINE=1 python -m pytest tests/test_typing.py``, which writes the
  current counts where they are lower and never raises a recorded count. Do not edit the file
  by hand to raise a number; fix or annotate the new error instead.

The counts for ``design``, ``exposure``, ``library`` and ``pipeline`` are meant to stay 0.
mypy's cache goes to a temporary folder, so each run checks from scratch (about 25 s).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
BASELINE = REPO / "tests" / "data" / "mypy-baseline.json"
# "graylitho_cad/design/sweep.py:172: error: message  [code]"
ERROR = re.compile(r"^graylitho_cad[/\\](?P<path>[^:]+\.pyi?):(?P<line>\d+): error: (?P<text>.*)$")

pytest.importorskip("mypy", reason="mypy is in the test extras")


def subpackage(path: str) -> str:
    """The subpackage a file of graylitho_cad belongs to, from its path inside the package."""
    parts = re.split(r"[/\\]", path)
    return parts[0] if len(parts) > 1 else "graylitho_cad"


@pytest.fixture(scope="module")
def errors(tmp_path_factory) -> dict[str, list[str]]:
    """mypy's error lines on the package, per subpackage."""
    cache = tmp_path_factory.mktemp("mypy-cache")
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(cache), "--no-color-output",
         "--no-error-summary", "--config-file", str(REPO / "pyproject.toml"), "graylitho_cad"],
        cwd=REPO, capture_output=True, text=True, timeout=600)
    # 0: no errors, 1: errors found; anything else is mypy failing to run.
    assert done.returncode in (0, 1), done.stdout + done.stderr
    found: dict[str, list[str]] = {}
    for line in done.stdout.splitlines():
        match = ERROR.match(line)
        if match:
            found.setdefault(subpackage(match["path"]), []).append(line)
    if done.returncode == 1:
        assert found, f"mypy failed without an error line it could attribute:\n{done.stdout}"
    return found


def test_subpackage_names_come_from_the_path():
    assert subpackage("design/sweep.py") == "design"
    assert subpackage("machines/profiles/x.py") == "machines"
    assert subpackage("units.py") == "graylitho_cad"
    line = "graylitho_cad/exposure/psf/spread.py:89: error: Unsupported operand  [operator]"
    assert ERROR.match(line)["path"] == "exposure/psf/spread.py"
    assert not ERROR.match("graylitho_cad/exposure/psf/spread.py:89: note: See the docs")


def test_no_subpackage_has_more_mypy_errors_than_recorded(errors):
    baseline = json.loads(BASELINE.read_text(encoding="utf-8"))
    risen = {name: lines for name, lines in errors.items() if len(lines) > baseline.get(name, 0)}
    report = "\n".join(
        f"{name}: {len(lines)} mypy errors, {baseline.get(name, 0)} recorded in "
        f"{BASELINE.name}:\n" + "\n".join("  " + line for line in lines)
        for name, lines in sorted(risen.items()))
    assert not risen, "new type errors (fix or annotate them):\n" + report


def test_the_baseline_records_the_gains(errors):
    baseline = json.loads(BASELINE.read_text(encoding="utf-8"))
    counts = Counter({name: len(lines) for name, lines in errors.items()})
    lowered = {name: min(count, counts[name]) for name, count in baseline.items()}
    if os.environ.get("GRAYLITHO_UPDATE_MYPY_BASELINE") and lowered != baseline:
        BASELINE.write_text(json.dumps(dict(sorted(lowered.items())), indent=2) + "\n",
                            encoding="utf-8")
        baseline = lowered
    stale = {name: (count, counts[name]) for name, count in baseline.items()
             if counts[name] < count}
    assert not stale, (
        "fewer mypy errors than recorded (recorded, now): "
        f"{stale}; lower the baseline with GRAYLITHO_UPDATE_MYPY_BASELINE=1 "
        "python -m pytest tests/test_typing.py")
