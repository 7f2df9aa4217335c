"""Every command's outputs are one committed set: SIGKILL at random moments and at every rename
or removal of an output, and two writers at once, leave no file beside another it does not
belong with.

The judge is written apart from the commit code: each command runs twice without interruption
(inputs A and B) into folders of their own, and those reference sets are checked on their own
(a sidecar's sha256 against the bytes of its mask, a chip manifest's gray levels against the
mask's pixels, a wafer's site count against its CSV). A killed run starts from a copy of one
reference set and writes the other; afterwards every file in the folder must be byte for byte a
file of one of the two runs, a sidecar only beside its whole set (and no stale file of the other
run), a companion (manifest, preview, plot, map) only beside the mask of its own run.

The kill at the n-th rename or removal of an output is made by a small wrapper that runs the CLI
in a child process and sends itself SIGKILL just before the n-th ``os.replace`` or
``os.unlink`` whose target is an output name in the folder (no code of the project is changed).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import tifffile

pytestmark = pytest.mark.slow

#: Runs the CLI, killing itself before the KILL_AT-th replace/unlink of an output in KILL_DIR;
#: with KILL_COUNT, writes the number of such calls there at exit.
WRAPPER = r"""
import atexit, os, signal, sys
folder = os.path.realpath(os.environ["KILL_DIR"])
at = int(os.environ.get("KILL_AT", "0"))
calls = [0]
def hit(path):
    p = os.path.realpath(os.fspath(path))
    if os.path.dirname(p) == folder and not os.path.basename(p).startswith("."):
        calls[0] += 1
        if calls[0] == at:
            os.kill(os.getpid(), signal.SIGKILL)
real_replace, real_unlink = os.replace, os.unlink
def replace(src, dst, **kw):
    hit(dst)
    return real_replace(src, dst, **kw)
def unlink(path, **kw):
    hit(path)
    return real_unlink(path, **kw)
os.replace, os.unlink, os.remove = replace, unlink, unlink
if os.environ.get("KILL_COUNT"):
    atexit.register(lambda: open(os.environ["KILL_COUNT"], "w").write(str(calls[0])))
from graylitho_cad.cli import main
sys.exit(main(sys.argv[1:]))
"""

ROOT = Path(__file__).resolve().parents[2]


def env(extra=None):
    e = dict(os.environ, PYTHONPATH=str(ROOT), GRAYLITHO_CACHE="off")
    e.update(extra or {})
    return e


def start(argv, folder: Path, **extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", WRAPPER, *argv], cwd=folder,
                            env=env({"KILL_DIR": str(folder), **extra}),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def run(argv, folder: Path, **extra) -> tuple[int, str]:
    proc = start(argv, folder, **extra)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err.decode()


@dataclass
class Group:
    """A mask, the companions that may stand only beside it, and its sidecar (if any)."""
    mask: str
    companions: tuple[str, ...] = ()
    sidecar: str | None = None


@dataclass
class Case:
    name: str
    a: list[str]
    b: list[str]
    groups_a: list[Group]
    groups_b: list[Group]
    check: object = None  # check(folder, groups) of a reference set, independent of the code
    refs: dict = field(default_factory=dict)
    #: Kills at random moments, and rounds of two writers at once (fewer for the slower or
    #: simpler commands: a handful of kills each, besides those at every rename).
    random_kills: int = 4
    writer_rounds: int = 2


def files_of(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()
            if p.is_file() and not p.name.startswith(".")}


def names(groups: list[Group]) -> set[str]:
    return {n for g in groups for n in (g.mask, *g.companions, g.sidecar) if n}


def mismatches(folder: Path, case: Case) -> list[str]:
    """What is wrong with the files in ``folder`` (empty: a consistent state)."""
    here = files_of(folder)
    runs = {"A": (case.refs["A"], case.groups_a), "B": (case.refs["B"], case.groups_b)}
    problems = []
    origin = {n: {k for k, (ref, _) in runs.items() if ref.get(n) == data}
              for n, data in here.items()}
    problems += [f"{n} is a file of neither run" for n, o in origin.items() if not o]
    sidecars = [n for n in here for _, groups in runs.values()
                for g in groups if g.sidecar == n]
    for s in dict.fromkeys(sidecars):
        ok = False
        for k in origin[s]:
            ref, groups = runs[k]
            whole = all(here.get(n) == ref[n] for g in groups for n in (g.mask, *g.companions))
            alone = all(k in origin[n] and n in names(groups) for n in here)
            ok = ok or (whole and alone)
        if not ok:
            problems.append(f"sidecar {s} stands beside files of another set")
    for k, (_, groups) in runs.items():
        for g in groups:
            for c in g.companions:
                if c not in here or k not in origin[c]:
                    continue
                if g.mask not in here:
                    problems.append(f"{c} of run {k} stands without its mask {g.mask}")
                elif not origin[g.mask] & origin[c]:
                    problems.append(f"{c} of run {k} beside {g.mask} of another run")
    return problems


def check_sidecar_hash(folder: Path, sidecar: str, key_path: tuple[str, ...], mask: str):
    data = json.loads((folder / sidecar).read_text())
    for key in key_path:
        data = data[key]
    assert data == hashlib.sha256((folder / mask).read_bytes()).hexdigest(), sidecar


def check_chip(folder: Path, groups: list[Group]) -> None:
    """Each manifest's gray at each square's centre is the mask's pixel there; the sidecar's
    sha256 is the mask's."""
    import csv

    for g in groups:
        image = tifffile.imread(folder / g.mask)
        pixel = json.loads((folder / g.sidecar).read_text())["chip"]["pixel_um"] \
            if g.sidecar else 0.5  # the --pixel of the free layout
        rows = list(csv.DictReader((folder / g.companions[0]).read_text().splitlines()))
        assert rows
        for row in rows:
            x, y, size = (float(row[k]) for k in ("x_um", "y_um", "size_um"))
            # (x, y) is the centre; the level is printed in the top-left corner
            r = int(image.shape[0] - (y - size * 0.3) / pixel)
            c = int((x + size * 0.3) / pixel)
            assert image[r, c] == int(row["gray"]), (g.mask, row)
        if g.sidecar:
            check_sidecar_hash(folder, g.sidecar, ("chip", "sha256"), g.mask)


def check_simulate(folder: Path, groups: list[Group]) -> None:
    side = json.loads((folder / "pred.json").read_text())
    assert side["predicted_sha256"] == hashlib.sha256((folder / "pred.tif").read_bytes()
                                                      ).hexdigest()
    assert side["mask_sha256"] == hashlib.sha256(
        (folder.parent / "in" / side["mask_file"]).read_bytes()).hexdigest()


def check_wafer(folder: Path, groups: list[Group]) -> None:
    side = json.loads((folder / "w.json").read_text())
    rows = (folder / "w.sites.csv").read_text().splitlines()[1:]
    assert side["wafer"]["sites"] == len(rows) > 0
    check_sidecar_hash(folder, "w.json", ("image", "sha256"), "w.tif")
    assert side["wafer"]["sites_sha256"] == hashlib.sha256(
        (folder / "w.sites.csv").read_bytes()).hexdigest()


def check_sweep(folder: Path, groups: list[Group]) -> None:
    """The sidecar's sha256 is the mask's; the manifest it names stands and lists its cells."""
    import csv

    side = json.loads((folder / "s.json").read_text())
    check_sidecar_hash(folder, "s.json", ("image", "sha256"), "s.tif")
    assert side["manifest_file"] == "s.cells.csv"
    rows = list(csv.DictReader((folder / "s.cells.csv").read_text().splitlines()))
    assert [r["id"] for r in rows] == [c["id"] for c in side["cells"]] and rows


def check_report_and_plot(report: str, plot: str):
    """A JSON report that parses, and a PNG beside it."""
    def check(folder: Path, groups: list[Group]) -> None:
        json.loads((folder / report).read_text())
        assert (folder / plot).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return check


def chip_groups(stem: str, count: int, preview: bool) -> list[Group]:
    ks = [""] if count == 1 else [f"_{k}" for k in range(1, count + 1)]
    return [Group(f"{stem}{k}.tif", (f"{stem}{k}.csv", *([f"{stem}{k}.png"] if preview else [])),
                  f"{stem}{k}.json") for k in ks]


DIE = """\
canvas: {size: [60, 40], pixel: 0.5}
max_depth: 4
shapes:
  - {type: cube, at: [%s, 5], size: [10, 8, 3]}
"""
WAFER = """\
wafer:
  diameter: %s mm
  die: %s
  pitch: [100, 80]
"""
SWEEP = """\
canvas: {size: [100, 60], pixel: 1}
max_depth: 8
base: {type: cone, radius: 3, height: 5}
sweep:
  params:
    radius: %s
layout: {cell: auto, labels: false}
"""
RECIPE = """\
canvas: {size: [40, 30], pixel: 0.5}
max_depth: 5
shapes:
  - {type: cone, at: [20, 15], radius: %s, height: 4}
"""


def make_inputs(folder: Path) -> None:
    folder.mkdir()
    for k, x in (("a", 5), ("b", 30)):
        (folder / f"die_{k}.yaml").write_text(DIE % x)
        (folder / f"w_{k}.yaml").write_text(WAFER % ({"a": 2, "b": 1.5}[k],
                                                     folder / f"die_{k}.yaml"))
        (folder / f"r_{k}.yaml").write_text(RECIPE % {"a": 8, "b": 12}[k])
    chip = [sys.executable, "-m", "graylitho_cad.cli", "chip", "--canvas", "60", "40",
            "--size", "8", "--gap", "2", "--pixel", "0.5", "--count", "6"]
    subprocess.run([*chip, "-o", str(folder / "m_a.tif")], check=True, env=env(),
                   stdout=subprocess.DEVNULL)
    subprocess.run([*chip, "--levels", "40:240", "-o", str(folder / "m_b.tif")], check=True,
                   env=env(), stdout=subprocess.DEVNULL)
    _measured_inputs(folder)
    rng = np.random.default_rng(7)
    for k, scale in (("a", 20.0), ("b", 12.0)):
        g = np.arange(0, 256, 8)
        d = scale * (1 - np.exp(-g / 90)) + rng.normal(0, 0.05, g.size)
        (folder / f"c_{k}.csv").write_text("gray,depth_um\n" + "".join(
            f"{a},{max(b, 0):.3f}\n" for a, b in zip(g, d)))


def _measured_inputs(folder: Path) -> None:
    """Sweeps, a response chip's filled manifests (two fillings), two line scans of a ramp
    (the second 10 % shallower) and their compare reports."""
    import csv

    for k, radii in (("a", "[2, 3, 4]"), ("b", "[3, 5]")):
        (folder / f"sw_{k}.yaml").write_text(SWEEP % radii)
    for k, top in (("a", 1.8), ("b", 2.1)):
        sub = folder / f"resp_{k}"
        sub.mkdir()
        subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "chip", "-o",
                        str(sub / "rc.tif"), "--canvas", "200", "100", "--size", "20", "--gap",
                        "5", "--count", "4", "--response", "100,200"], check=True, env=env(),
                       stdout=subprocess.DEVNULL)
        for name in ("rc.csv", "rc.response.csv"):
            rows = list(csv.DictReader((sub / name).read_text().splitlines()))
            for row in rows:  # squares linear in gray; cells within the squares' depths
                g = int(row["gray"])
                row["depth_um"] = f"{g / 255 * 5:.3f}" if "coverage" not in row else \
                    f"{top + float(row['coverage']) * g / 255 * 2.5:.3f}"
            with open(sub / name, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
    sys.path.insert(0, str(ROOT / "tests" / "measure"))
    import test_recalibrate as ramp

    ramp.ramp_compare_report(folder)  # ramp.yaml, s.csv (scan A), r.json
    lines = (folder / "s.csv").read_text().splitlines()
    (folder / "s_b.csv").write_text("\n".join([lines[0], *(
        f"{x},{float(z) * 0.9:.2f}" for x, z in (row.split(",") for row in lines[1:]))]) + "\n")
    subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "compare", str(folder / "s_b.csv"),
                    "--design", str(folder / "ramp.yaml"), "--line", ramp.LINE, "-o",
                    str(folder / "r_b.json"), "-q", "--psf", "gaussian 1.5 um"], check=True,
                   env=env(), stdout=subprocess.DEVNULL)


def cases(inputs: Path) -> list[Case]:
    i = str(inputs)
    return [
        Case("chip", ["chip", "-o", "c.tif", "--preview", "c.png", "--force"],
             ["chip", "-o", "c.tif", "--count", "10", "--preview", "c.png", "--force"],
             chip_groups("c", 2, True), chip_groups("c", 1, True), check_chip),
        Case("chip --canvas",
             ["chip", "-o", "p.tif", "--canvas", "60", "40", "--size", "8", "--gap", "2",
              "--count", "5", "--response", "100,200", "--preview", "p.png", "--force"],
             ["chip", "-o", "p.tif", "--canvas", "60", "40", "--size", "8", "--gap", "2",
              "--levels", "10,20,30", "--preview", "p.png", "--force"],
             [Group("p.tif", ("p.csv", "p.response.csv", "p.png"))],
             [Group("p.tif", ("p.csv", "p.png"))], check_chip),
        Case("simulate",
             ["simulate", f"{i}/m_a.tif", "-o", "pred.tif", "--calibration", "linear",
              "--max-depth", "5", "--psf", "gaussian 1 um", "--force"],
             ["simulate", f"{i}/m_b.tif", "-o", "pred.tif", "--calibration", "linear",
              "--max-depth", "5", "--psf", "gaussian 2 um", "--force"],
             [Group("pred.tif", (), "pred.json")], [Group("pred.tif", (), "pred.json")],
             check_simulate),
        Case("wafer", ["render", f"{i}/w_a.yaml", "-o", "w.tif", "--preview", "w.png",
                       "--force", "-q"],
             ["render", f"{i}/w_b.yaml", "-o", "w.tif", "--preview", "w.png", "--force", "-q"],
             [Group("w.tif", ("w.sites.csv", "w.png"), "w.json")],
             [Group("w.tif", ("w.sites.csv", "w.png"), "w.json")], check_wafer),
        Case("calibrate", ["calibrate", f"{i}/c_a.csv", "-o", "fit.yaml", "--plot", "fit.png",
                           "--model", "pchip", "--force"],
             ["calibrate", f"{i}/c_b.csv", "-o", "fit.yaml", "--plot", "fit.png",
              "--model", "pchip", "--force"],
             [Group("fit.yaml", ("fit.png",))], [Group("fit.yaml", ("fit.png",))]),
        Case("render", ["render", f"{i}/r_a.yaml", "-o", "r.tif", "--depth", "r.depth.tif",
                        "--preview", "r.png", "--force", "-q"],
             ["render", f"{i}/r_b.yaml", "-o", "r.tif", "--depth", "r.depth.tif",
              "--preview", "r.png", "--force", "-q"],
             [Group("r.tif", ("r.depth.tif", "r.png"), "r.json")],
             [Group("r.tif", ("r.depth.tif", "r.png"), "r.json")]),
        *measured_cases(inputs),
    ]


def measured_cases(inputs: Path) -> list[Case]:
    """compare, recalibrate, sweep, response, view and optics."""
    i = str(inputs)
    compare = ["--design", f"{i}/ramp.yaml", "--line", "20,15,380,15", "--psf",
               "gaussian 1.5 um", "-o", "rep.json", "--plot", "rep.png", "--force", "-q"]
    optics = ["-o", "o.json", "--plot", "o.png", "--wavelength", "633nm", "--index", "1.5",
              "--padding", "20", "--force", "-q"]
    view = ["-o", "v.html", "--calibration", "linear", "--max-depth", "5", "--force", "-q"]
    few = {"random_kills": 2, "writer_rounds": 1}
    return [
        Case("compare", ["compare", f"{i}/s.csv", *compare], ["compare", f"{i}/s_b.csv", *compare],
             [Group("rep.json", ("rep.png",))], [Group("rep.json", ("rep.png",))],
             check_report_and_plot("rep.json", "rep.png"), **few),
        Case("recalibrate", ["recalibrate", f"{i}/r.json", "-o", "new.yaml", "--plot", "new.png",
                             "--margin", "3", "--force"],
             ["recalibrate", f"{i}/r_b.json", "-o", "new.yaml", "--plot", "new.png",
              "--margin", "3", "--force"],
             [Group("new.yaml", ("new.png",))], [Group("new.yaml", ("new.png",))], **few),
        Case("sweep", ["sweep", f"{i}/sw_a.yaml", "-o", "s.tif", "--preview", "s.png",
                       "--force", "-q"],
             ["sweep", f"{i}/sw_b.yaml", "-o", "s.tif", "--preview", "s.png", "--force", "-q"],
             [Group("s.tif", ("s.cells.csv", "s.png"), "s.json")],
             [Group("s.tif", ("s.cells.csv", "s.png"), "s.json")], check_sweep, **few),
        Case("response", ["response", f"{i}/resp_a/rc.csv", "-o", "p.yaml", "--force"],
             ["response", f"{i}/resp_b/rc.csv", "-o", "p.yaml", "--force"],
             [Group("p.yaml")], [Group("p.yaml")], **few),
        Case("view", ["view", f"{i}/m_a.tif", *view], ["view", f"{i}/m_b.tif", *view],
             [Group("v.html")], [Group("v.html")], **few),
        Case("optics", ["optics", f"{i}/r_a.yaml", *optics], ["optics", f"{i}/r_b.yaml", *optics],
             [Group("o.json", ("o.png",))], [Group("o.json", ("o.png",))],
             check_report_and_plot("o.json", "o.png"), **few),
    ]


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """The inputs, and each case's two reference sets (checked on their own)."""
    base = tmp_path_factory.mktemp("sets")
    make_inputs(base / "in")
    out = []
    for case in cases(base / "in"):
        for key, argv, groups in (("A", case.a, case.groups_a), ("B", case.b, case.groups_b)):
            folder = base / f"{case.name.replace(' ', '_')}_{key}"
            folder.mkdir()
            code, err = run(argv, folder)
            assert code == 0, (case.name, err)
            assert set(files_of(folder)) == names(groups), (case.name, sorted(files_of(folder)))
            if case.check:
                case.check(folder, groups)
            case.refs[key] = files_of(folder)
            case.refs[key + "_dir"] = folder
        out.append(case)
    return base, out


def fresh(base: Path, case: Case, key: str, tag: str) -> Path:
    folder = base / f"work_{case.name.replace(' ', '_')}_{tag}"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(case.refs[key + "_dir"], folder)
    return folder


TALLY = {"kill runs": 0, "mismatched": 0, "two-writer rounds": 0, "mixed": 0}


def test_sigkill_at_every_rename_and_removal_leaves_a_consistent_set(prepared):
    base, all_cases = prepared
    bad = []
    for case in all_cases:
        # Both ways for the chips (one chip over two and two over one), one way for the rest.
        ways = (("A", case.b), ("B", case.a)) if case.name.startswith("chip") else \
            (("A", case.b),)
        for start_key, argv in ways:
            folder = fresh(base, case, start_key, "count")
            code, err = run(argv, folder, KILL_COUNT=str(base / "count"))
            assert code == 0, err
            total = int((base / "count").read_text())
            assert total >= min(2, len(names(case.groups_b))), case.name
            for n in range(1, total + 1):
                folder = fresh(base, case, start_key, f"at{n}")
                code, _ = run(argv, folder, KILL_AT=str(n))
                assert code == -signal.SIGKILL, (case.name, n, code)
                TALLY["kill runs"] += 1
                problems = mismatches(folder, case)
                if problems:
                    TALLY["mismatched"] += 1
                    bad.append((case.name, start_key, n, problems))
                shutil.rmtree(folder)
                # The next run over what the killed one left commits a whole set.
            folder = fresh(base, case, start_key, "after")
            run(argv, folder, KILL_AT=str(total))
            code, err = run(argv, folder)
            assert code == 0, err
            target = case.refs["B" if start_key == "A" else "A"]
            assert files_of(folder) == target, case.name
            assert not [p for p in folder.iterdir() if p.name.startswith(".")], case.name
    print(f"\nkill at renames: {TALLY}")
    assert not bad, bad


def test_sigkill_at_random_moments_leaves_a_consistent_set(prepared):
    base, all_cases = prepared
    rng = random.Random(29)
    bad, runs = [], 0
    for case in all_cases:
        folder = fresh(base, case, "A", "timing")
        t0 = time.monotonic()
        run(case.b, folder)
        duration = time.monotonic() - t0
        folder = fresh(base, case, "A", "random")
        for k in range(case.random_kills):
            argv = case.a if k % 2 else case.b
            proc = start(argv, folder)
            time.sleep(rng.uniform(0.4, 1.1) * duration)
            proc.send_signal(signal.SIGKILL)
            proc.communicate(timeout=300)
            runs += 1
            problems = mismatches(folder, case)
            if problems:
                bad.append((case.name, k, problems))
    TALLY["kill runs"] += runs
    TALLY["mismatched"] += len(bad)
    print(f"\nrandom kills: {runs} runs, {len(bad)} mismatched")
    assert not bad, bad


def test_two_writers_at_once_leave_one_whole_set(prepared):
    base, all_cases = prepared
    mixed = []
    for case in all_cases:
        for round_ in range(case.writer_rounds):
            folder = fresh(base, case, "A" if round_ % 2 else "B", f"two{round_}")
            procs = [start(case.a, folder), start(case.b, folder)]
            for proc in procs:
                _, err = proc.communicate(timeout=300)
                assert proc.returncode == 0, (case.name, err.decode())
            TALLY["two-writer rounds"] += 1
            here = files_of(folder)
            if here not in (case.refs["A"], case.refs["B"]):
                mixed.append((case.name, round_, mismatches(folder, case), sorted(here)))
            assert not [p for p in folder.iterdir() if p.name.startswith(".")], case.name
    TALLY["mixed"] = len(mixed)
    print(f"\ntwo writers: {TALLY}")
    assert not mixed, mixed


def test_the_judge_sees_a_mismatched_set(prepared):
    """The checker itself: a sidecar of one run beside the mask of the other, a stale chip file
    beside a whole set, and a plot beside another fit are all found."""
    base, all_cases = prepared
    by = {c.name: c for c in all_cases}
    sim = by["simulate"]
    folder = fresh(base, sim, "A", "judge1")
    shutil.copy(sim.refs["B_dir"] / "pred.json", folder / "pred.json")
    assert mismatches(folder, sim)
    chip = by["chip"]
    folder = fresh(base, chip, "B", "judge2")
    shutil.copy(chip.refs["A_dir"] / "c_1.tif", folder / "c_1.tif")
    assert mismatches(folder, chip)
    cal = by["calibrate"]
    folder = fresh(base, cal, "A", "judge3")
    shutil.copy(cal.refs["B_dir"] / "fit.png", folder / "fit.png")
    assert mismatches(folder, cal)
    folder = fresh(base, cal, "A", "judge4")
    (folder / "fit.yaml").unlink()
    assert mismatches(folder, cal)
