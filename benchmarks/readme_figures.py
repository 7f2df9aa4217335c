"""Every figure the optics page quotes, regenerated, next to the page's value.

    python benchmarks/readme_figures.py [--timings] [--repeat 3] [--check]

Deterministic figures (focal lengths, spots, Strehl ratios, diffraction efficiencies, the
correction's gain) come from the same commands a reader runs; each is compared with the
number the README prints, within its noise: half a unit of the README's last digit, plus
:data:`RELATIVE_NOISE` of the value (FFTs and optimisers differ in their last bits from machine
to machine). ``--check`` exits 1 when one differs by more (``tests/test_readme_figures.py``
runs the same check). ``--timings`` also times the whole processes whose seconds the README
quotes, as medians of ``--repeat`` runs, printed with the load average they ran under: those are
measurements of this machine, never checked.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The page that quotes the figures (its table of the bundled optics examples).
README = ROOT / "docs" / "explanation" / "optics.md"
#: Noise of a deterministic figure beyond the README's rounding, relative.
RELATIVE_NOISE = 0.003

MLA = "shapes/optics-aspheric-mla.yaml"
MLA_OPTIONS = ["--z-range", "20,90", "--window", "400,190,560,350"]
GRATING = "shapes/optics-blazed-grating-8-level.yaml"
GRATING_OPTIONS = ["--window", "360,150,600,390"]
OPTICS = ["--wavelength", "633nm", "--index", "1.5"]
PSF = "gaussian 1.5 um"


@dataclass(frozen=True)
class Figure:
    """Figures the README prints: the keys of the computed values, in the order of the groups
    of ``pattern`` (searched in the README, multi-line)."""

    keys: tuple[str, ...]
    pattern: str


FIGURES = (
    Figure(("mla.design.focus", "mla.design.spot", "mla.design.strehl",
            "mla.predicted.focus", "mla.predicted.spot", "mla.predicted.strehl"),
           r"^\| `shapes/optics-aspheric-mla\.yaml`.*\| focus ([\d.]+) µm, spot ([\d.]+) µm, "
           r"Strehl ([\d.]+) \| focus ([\d.]+) µm, spot ([\d.]+) µm, Strehl ([\d.]+) \|$"),
    Figure(("grating.design.+1",),
           r"^\| `shapes/optics-blazed-grating-8-level\.yaml`.*orders −1/0/\+1/\+2: 0 / 0 / "
           r"([\d.]+) % / 0 \|"),
    Figure(("grating.predicted.-1", "grating.predicted.0", "grating.predicted.+1",
            "grating.predicted.+2", "grating.predicted.-2"),
           r"\| −1/0/\+1/\+2: ([\d.]+) % / ([\d.]+) % / ([\d.]+) % / ([\d.]+) % "
           r"\(−2: ([\d.]+) %\) \|$"),
    Figure(("grating.levels.+1",), r"quantisation alone gives order \+1 ([\d.]+) %"),
    Figure(("mla.focus_shift",), r"focus (\d+) µm short"),
)


def _optics(recipe: str | Path, options: list[str], folder: Path, name: str,
            extra: tuple[str, ...] = ()) -> dict:
    """The JSON report of ``graylitho optics`` on ``recipe``."""
    from graylitho_cad.cli import main

    out = folder / f"{name}.json"
    code = main(["optics", str(recipe), *OPTICS, *options, *extra, "-o", str(out), "-q",
                 "--force"])
    if code:
        raise SystemExit(f"optics {recipe} failed ({code})")
    return json.loads(out.read_text(encoding="utf-8"))


def deterministic() -> dict[str, float]:
    """The deterministic figures, computed."""
    from graylitho_cad.cli import main

    values: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        mla = _optics(ROOT / MLA, MLA_OPTIONS, folder, "mla", ("--psf", PSF))
        for part in ("design", "predicted"):
            r = mla[part]
            values[f"mla.{part}.focus"] = r["focal_length_um"]
            values[f"mla.{part}.spot"] = r["spot_fwhm_um"]
            values[f"mla.{part}.strehl"] = r["strehl"]
        values["mla.focus_shift"] = values["mla.design.focus"] - values["mla.predicted.focus"]
        grating = _optics(ROOT / GRATING, GRATING_OPTIONS, folder, "grating", ("--psf", PSF))
        values["grating.design.+1"] = 100 * grating["design"]["orders"]["1"]
        for order in ("-1", "0", "1", "2", "-2"):
            key = "+" + order if not order.startswith("-") and order != "0" else order
            values[f"grating.predicted.{key}"] = 100 * grating["predicted"]["orders"][order]
        # Quantisation alone: the relief the written mask develops through the curve, no blur.
        mask = folder / "grating.tif"
        if main(["render", str(ROOT / GRATING), "-o", str(mask), "-q", "--force"]):
            raise SystemExit("render of the grating failed")
        levels = _optics(mask, GRATING_OPTIONS, folder, "levels",
                         ("--calibration", "illustrative-thick-positive"))
        values["grating.levels.+1"] = 100 * levels["design"]["orders"]["1"]
    return values


def readme_values(text: str | None = None) -> dict[str, tuple[float, str]]:
    """The figures as the README prints them: key -> (value, the text of the number)."""
    text = README.read_text(encoding="utf-8") if text is None else text
    found: dict[str, tuple[float, str]] = {}
    for figure in FIGURES:
        match = re.search(figure.pattern, text, flags=re.MULTILINE)
        if match is None:
            raise SystemExit(f"README: no figure matches {figure.pattern!r}")
        for key, number in zip(figure.keys, match.groups()):
            found[key] = (float(number), number)
    return found


def tolerance(written: str, value: float) -> float:
    """The noise a README number allows: half a unit of its last digit, plus
    :data:`RELATIVE_NOISE` of the value."""
    decimals = len(written.split(".")[1]) if "." in written else 0
    return 0.5 * 10.0 ** -decimals + RELATIVE_NOISE * abs(value)


def compare(values: dict[str, float], written: dict[str, tuple[float, str]]) -> list[str]:
    """One line per figure; lines of figures off by more than their noise start with DRIFT."""
    lines = []
    for key, (readme, text) in written.items():
        got = values[key]
        allowed = tolerance(text, readme)
        status = "ok   " if abs(got - readme) <= allowed else "DRIFT"
        lines.append(f"{status} {key:24s} README {text:>7s}  measured {got:9.4g}  "
                     f"(noise {allowed:.3g})")
    return lines


def _load() -> str:
    try:
        return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    except OSError:
        return "load average unknown"


def _seconds(argv: list[str], repeat: int) -> tuple[float, str]:
    """The median wall time of a whole ``graylitho`` process, and the load it ran under."""
    times = []
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            loads.append(_load())
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "graylitho_cad.cli", *argv, "--force", "-q"],
                           cwd=tmp, check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
            times.append(time.perf_counter() - start)
    return statistics.median(times), loads[-1]


def timings(repeat: int) -> list[str]:
    """The timings the README quotes, measured here."""
    lines = []
    correct, load = _seconds(["render", str(ROOT / "shapes/fig5-lens-array.yaml"), "-o",
                              "lens.tif", "--correct", "--psf", PSF], repeat)
    lines.append(f"render --correct of the 1920 x 1080 lens-array frame under {PSF}: median "
                 f"{correct:.1f} s of {repeat}, whole process ({load})")
    for name in (MLA, GRATING):
        optics, load = _seconds(["optics", str(ROOT / name), *OPTICS, "--psf", PSF, "-o",
                                 "o.json", *(MLA_OPTIONS if name == MLA else GRATING_OPTIONS)],
                                repeat)
        lines.append(f"optics {Path(name).name} with {PSF}: median {optics:.1f} s ({load})")
    lines.append("watch: python benchmarks/bench_watch.py (save of a one-number edit to the new "
                 "mask); test tiers: time python -P -m pytest -m 'not slow'")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timings", action="store_true",
                        help="also time the processes whose seconds the README quotes")
    parser.add_argument("--repeat", type=int, default=3, help="runs a timing (default 3)")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when a deterministic figure drifted beyond its noise")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    lines = compare(deterministic(), readme_values())
    print("\n".join(lines))
    if args.timings:
        print("\n".join(timings(args.repeat)))
    drift = [line for line in lines if line.startswith("DRIFT")]
    return 1 if args.check and drift else 0


if __name__ == "__main__":
    sys.exit(main())
