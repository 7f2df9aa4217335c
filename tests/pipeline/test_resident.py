"""Resident mode: many recipes in one process, and a watch that re-renders on every save."""

from __future__ import annotations

import hashlib
import json
import os
import queue
import threading
import time
from pathlib import Path

import pytest

from graylitho_cad.cli import main
from graylitho_cad.cli.watch import Outcome, _named_files, summary, watch_recipe
from graylitho_cad.geometry import warm

ROOT = Path(__file__).resolve().parents[2]

RECIPE = """\
canvas: {size: [60, 30], pixel: 0.5}
max_depth: 10
polarity: mold
shapes:
  - {type: sinusoid, at: [30, 15], size: [40, 20], period: [10, 10], amplitude: AMP}
"""


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write(path: Path, amplitude="4", replace=None) -> Path:
    text = RECIPE.replace("AMP", amplitude)
    for old, new in (replace or {}).items():
        text = text.replace(old, new)
    path.write_text(text)
    return path


# --- batch ----------------------------------------------------------------------------------------


def test_a_batch_writes_what_single_renders_write(tmp_path, capsys):
    a, b = write(tmp_path / "a.yaml"), write(tmp_path / "b.yaml", "2")
    single = tmp_path / "single"
    single.mkdir()
    for recipe in (a, b):
        assert main(["render", str(recipe), "-o", str(single / f"{recipe.stem}.tif"), "-q"]) == 0
    out = tmp_path / "out"
    out.mkdir()
    assert main(["render", str(a), str(b), "-o", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in printed] == [
        f"wrote {out / 'a.tif'}", "predicted depth error", f"wrote {out / 'b.tif'}",
        "predicted depth error"]
    assert sorted(p.name for p in out.iterdir()) == ["a.json", "a.tif", "b.json", "b.tif"]
    for name in ("a.tif", "b.tif"):
        assert sha(out / name) == sha(single / name)
    # One recipe with a folder ending in / is a batch too.
    assert main(["render", str(a), "-o", f"{tmp_path / 'out'}/", "--force", "-q"]) == 0


def test_a_batch_checks_everything_before_writing(tmp_path, capsys):
    a, b = write(tmp_path / "a.yaml"), write(tmp_path / "b.yaml", "-1")
    out = tmp_path / "out"
    out.mkdir()
    assert main(["render", str(a), str(b), "-o", str(out)]) == 2
    assert "b.yaml, line 5: shapes[0] (sinusoid): amplitude=-1 must be > 0" in \
        capsys.readouterr().err
    assert list(out.iterdir()) == []
    write(b)
    (out / "b.tif").write_bytes(b"keep")
    assert main(["render", str(a), str(b), "-o", str(out)]) == 2
    assert "b.tif exists; pass --force" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["b.tif"]
    other = tmp_path / "other"
    other.mkdir()
    write(other / "a.yaml")
    assert main(["render", str(a), str(other / "a.yaml"), "-o", str(out)]) == 2
    assert "would both write" in capsys.readouterr().err
    assert main(["render", str(a), str(b), "-o", str(tmp_path / "no" / "none")]) == 2
    assert "no does not exist: create it first (mkdir -p" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()
    # A missing folder inside an existing one is made once every recipe is read.
    assert main(["render", str(a), str(b), "-o", str(tmp_path / "made"), "-q",
                 "--preview", f"{tmp_path / 'shown'}/"]) == 0
    assert sorted(p.name for p in (tmp_path / "made").iterdir()) == ["a.json", "a.tif",
                                                                     "b.json", "b.tif"]
    assert sorted(p.name for p in (tmp_path / "shown").iterdir()) == ["a.png", "b.png"]
    assert main(["render", str(a), str(b), "-o", str(out), "--preview", "p.png"]) == 2
    assert "--preview names one file: render one recipe at a time" in capsys.readouterr().err
    assert main(["render", str(a), str(b), "-o", str(out), "--depth", "d.tif", "--predicted",
                 "p.tif"]) == 2
    assert "--depth and --predicted name one file each" in capsys.readouterr().err


def test_the_bundled_figures_render_identically_in_one_batch(tmp_path):
    recipes = sorted((ROOT / "shapes").glob("fig3-*.yaml"))
    out = tmp_path / "batch"
    out.mkdir()
    assert main(["render", *map(str, recipes), "-o", str(out), "-q"]) == 0
    for recipe in recipes[:1]:
        single = tmp_path / f"{recipe.stem}.tif"
        assert main(["render", str(recipe), "-o", str(single), "-q"]) == 0
        assert sha(single) == sha(out / f"{recipe.stem}.tif")


# --- the warm mesh store ----------------------------------------------------------------------


def test_meshes_are_kept_only_inside_a_block():
    assert warm.recall("k") is None
    with warm.keep_meshes():
        warm.remember("k", "mesh")
        with warm.keep_meshes():
            assert warm.recall("k") == "mesh"
        assert warm.recall("k") == "mesh"
    assert warm.recall("k") is None
    warm.remember("k", "mesh")
    assert warm.recall("k") is None


# --- watch --------------------------------------------------------------------------------------


def touch(path: Path, text: str, stamp: list[int]) -> None:
    """Save ``text`` in one step (as editors that save through a temporary file do), with a
    modification time strictly later than the last one."""
    tmp = path.with_suffix(".part")
    tmp.write_text(text)
    stamp[0] += 1_000_000_000
    os.utime(tmp, ns=(stamp[0], stamp[0]))
    os.replace(tmp, path)


def test_watch_renders_each_save_and_survives_a_bad_one(tmp_path):
    recipe, mask = write(tmp_path / "r.yaml"), tmp_path / "m.tif"
    stamp = [time.time_ns()]
    outcomes: queue.Queue = queue.Queue()
    thread = threading.Thread(target=watch_recipe, args=(recipe, mask),
                              kwargs={"interval": 0.01, "max_renders": 4,
                                      "report": outcomes.put, "preview": tmp_path / "p.png"},
                              daemon=True)
    thread.start()

    def next_outcome() -> Outcome:
        return outcomes.get(timeout=60)

    first = next_outcome()
    assert first.ok and first.message.startswith("r.yaml (") and f"wrote {mask}: 120 x 60 px" \
        in first.message
    digests = [sha(mask)]
    touch(recipe, RECIPE.replace("AMP", "3"), stamp)                 # edit 1: valid
    second = next_outcome()
    assert second.ok, second.message
    digests.append(sha(mask))
    assert json.loads((tmp_path / "m.json").read_text())["recipe"]["shapes"][0]["amplitude"] == 3
    touch(recipe, RECIPE.replace("AMP", "-3"), stamp)                # edit 2: invalid
    third = next_outcome()
    assert not third.ok
    assert third.message == (f"graylitho: error: {recipe}, line 5: shapes[0] (sinusoid): "
                             f"amplitude=-3 must be > 0")
    assert sha(mask) == digests[-1]  # the last good mask stays
    touch(recipe, RECIPE.replace("AMP", "4.5"), stamp)               # edit 3: valid again
    fourth = next_outcome()
    assert fourth.ok, fourth.message
    thread.join(timeout=60)
    assert not thread.is_alive()
    digests.append(sha(mask))
    assert len(set(digests)) == 3
    # The watch's masks are the masks a fresh render writes.
    fresh = tmp_path / "fresh.tif"
    assert main(["render", str(recipe), "-o", str(fresh), "-q"]) == 0
    assert sha(fresh) == digests[-1]


def test_watch_also_follows_the_calibration_a_recipe_names(tmp_path):
    calibration = tmp_path / "curve.csv"
    calibration.write_text("gray,depth_um\n0,0\n50,4\n100,8\n150,11\n200,12\n")
    recipe = write(tmp_path / "r.yaml", replace={"polarity: mold": "polarity: mold\n"
                                                                   "calibration: curve.csv"})
    assert _named_files(recipe) == (calibration,)
    (tmp_path / "curve.meta.yaml").write_text("name: curve\n")
    assert _named_files(recipe) == (calibration, tmp_path / "curve.meta.yaml")
    recipe.write_text("shapes: [")
    assert _named_files(recipe) is None


def test_watch_renders_again_when_the_calibration_changes(tmp_path):
    calibration = tmp_path / "curve.csv"
    curve = "gray,depth_um\n0,0\n50,4\n100,8\n150,11\n200,12\n"
    calibration.write_text(curve)
    recipe = write(tmp_path / "r.yaml", replace={"polarity: mold": "polarity: mold\n"
                                                                   "calibration: curve.csv"})
    mask, stamp = tmp_path / "m.tif", [time.time_ns()]
    outcomes: queue.Queue = queue.Queue()
    thread = threading.Thread(target=watch_recipe, args=(recipe, mask),
                              kwargs={"interval": 0.01, "max_renders": 2,
                                      "report": outcomes.put}, daemon=True)
    thread.start()
    assert outcomes.get(timeout=60).ok
    first = sha(mask)
    touch(calibration, curve.replace("100,8", "100,9"), stamp)
    second = outcomes.get(timeout=60)
    assert second.ok and "calibration curve" in second.message
    thread.join(timeout=60)
    assert sha(mask) != first


def test_watch_command_stops_after_max_renders(tmp_path, capsys):
    recipe, mask = write(tmp_path / "r.yaml"), tmp_path / "m.tif"
    assert main(["watch", str(recipe), "-o", str(mask), "--max-renders", "1"]) == 0
    assert f"wrote {mask}: 120 x 60 px at 0.5 µm" in capsys.readouterr().out
    assert main(["watch", str(recipe), "-o", str(mask), "--max-renders", "1"]) == 2
    assert "m.tif exists; pass --force" in capsys.readouterr().err
    assert main(["watch", str(recipe), "-o", str(mask), "--max-renders", "1", "--force"]) == 0
    assert main(["watch", str(recipe), "-o", str(mask), "--interval", "0"]) == 2
    assert "--interval 0 must be > 0" in capsys.readouterr().err


IMAGE = {"image": {"cols": 4, "rows": 2, "pixel_um": 0.5, "bits": 8, "gray_min": 0,
                   "gray_max": 9}, "polarity": "resist", "calibration": {"name": "linear"}}
WROTE = "wrote m.tif: 4 x 2 px at 0.5 µm, 8-bit, gray 0..9, resist, calibration linear"
STATS = {"rms_um": 0.0123456, "max_abs_um": 0.05, "fraction_off": 0.0, "pixels": 8}


@pytest.mark.parametrize("sidecar, line", [
    ({**IMAGE, "prediction": {"without_blur": STATS, "with_blur": None}},
     f"{WROTE}; predicted depth error: as written RMS 0.0123 µm, max 0.05 µm, 0 % of pixels "
     f"off by > 5 %"),
    ({**IMAGE, "prediction": {"without_blur": STATS, "with_blur": {**STATS, "rms_um": 0.4}}},
     f"{WROTE}; predicted depth error: as written RMS 0.0123 µm, max 0.05 µm, 0 % of pixels "
     f"off by > 5 %; with psf RMS 0.4 µm, max 0.05 µm, 0 % of pixels off by > 5 %"),
    (IMAGE, WROTE),
])
def test_watch_prints_the_prediction_when_the_sidecar_has_one(sidecar, line):
    assert summary("m.tif", sidecar) == line


def test_watch_renders_a_save_made_during_a_render_again_and_reports_only_that(tmp_path,
                                                                              monkeypatch):
    from graylitho_cad.cli import watch

    recipe, mask = write(tmp_path / "r.yaml"), tmp_path / "m.tif"
    stamp = [time.time_ns()]
    real = watch.render_once
    calls: list[float] = []

    def render_once(*args, **kwargs):
        outcome = real(*args, **kwargs)
        calls.append(json.loads((tmp_path / "m.json").read_text())["recipe"]["shapes"][0]
                     ["amplitude"])
        if len(calls) == 2:  # the second save lands while the first edit renders
            touch(recipe, RECIPE.replace("AMP", "2"), stamp)
        return outcome

    monkeypatch.setattr(watch, "render_once", render_once)
    outcomes: queue.Queue = queue.Queue()
    thread = threading.Thread(target=watch_recipe, args=(recipe, mask),
                              kwargs={"interval": 0.01, "max_renders": 2,
                                      "report": outcomes.put}, daemon=True)
    thread.start()
    assert outcomes.get(timeout=60).ok
    touch(recipe, RECIPE.replace("AMP", "3"), stamp)
    second = outcomes.get(timeout=60)
    thread.join(timeout=60)
    assert second.ok and not thread.is_alive()
    # Amplitude 3 was rendered (its mask written at once) but not reported: 2 was saved meanwhile.
    assert calls == [4, 3, 2]
    fresh = tmp_path / "fresh.tif"
    assert main(["render", str(recipe), "-o", str(fresh), "-q"]) == 0
    assert sha(fresh) == sha(mask)


WATCH_LOADS_COMPILED = """
import hashlib, json, os, sys, threading, time
from pathlib import Path
import graylitho_cad.pipeline.windows as windows
from graylitho_cad.cli.watch import watch_recipe

took = []  # per window: whether the compiled pass rendered it
plain = windows.calibrate_window
def recorded(*args, **kwargs):
    out = plain(*args, **kwargs)
    took.append(out is not None)
    return out
windows.calibrate_window = recorded
recipe, mask = Path(sys.argv[1]), Path(sys.argv[2])
texts = [recipe.read_text(), recipe.read_text().replace("amplitude: 4", "amplitude: 3")]
outputs, per_render, stamp = [], [], [time.time_ns()]
def report(outcome):
    assert outcome.ok, outcome.message
    side = json.loads(mask.with_suffix(".json").read_text())
    outputs.append((hashlib.sha256(mask.read_bytes()).hexdigest(), side["prediction"]))
    per_render.append(sorted(set(took)))
    took.clear()
    if len(outputs) == 1:  # let the compiled pass finish loading before the next save
        for thread in threading.enumerate():
            if thread.name == "graylitho-load-compiled":
                thread.join()
    if len(outputs) < 3:
        stamp[0] += 1_000_000_000
        tmp = recipe.with_suffix(".part")
        tmp.write_text(texts[len(outputs) % 2])
        os.utime(tmp, ns=(stamp[0], stamp[0]))
        os.replace(tmp, recipe)
watch_recipe(recipe, mask, interval=0.01, max_renders=3, report=report)
print(json.dumps({"took": per_render, "same": outputs[0] == outputs[2],
                  "moved": outputs[0][0] != outputs[1][0]}))
"""


def test_watch_loads_the_compiled_pass_after_its_first_render(tmp_path):
    import subprocess
    import sys

    recipe = write(tmp_path / "r.yaml")
    done = subprocess.run([sys.executable, "-c", WATCH_LOADS_COMPILED, str(recipe),
                           str(tmp_path / "m.tif")], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    # The first render in numpy, the next two compiled; the third is the first recipe again,
    # with the same mask and predicted error to the last digit.
    assert result == {"took": [[False], [True], [True]], "same": True, "moved": True}
