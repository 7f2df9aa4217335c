"""No silent wrong mask, no traceback, no hang, no unbounded work: poisoned caches, YAML 1.1
numbers, interrupted commits, kills, budgets and the one error path."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from graylitho_cad.cli import main
from graylitho_cad.design.recipe import parse_recipe
from graylitho_cad.errors import CacheWarning, one_line, shorten
from graylitho_cad.exposure.calibration import BUNDLED_DIR
from graylitho_cad.geometry import cache
from graylitho_cad.io.sidecar import file_sha256

SMALL = """\
canvas: {size: [20, 10], pixel: 1}
max_depth: 15
"""
CONE = SMALL + "shapes:\n  - {type: hemisphere, at: [10, 5], radius: 4}\n"
CALIBRATIONS = BUNDLED_DIR


def write(tmp_path: Path, text: str, name: str = "recipe.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def render(recipe: Path, out: Path, *extra: str) -> int:
    return main(["render", str(recipe), "-o", str(out), "-q", "--force", *extra])


def failing_replace(folder: Path, fail_at: int, real):
    """``os.replace`` that fails as a full disk would from the ``fail_at``-th commit of a final
    name in ``folder`` on (temporaries are renamed as usual)."""
    calls = []

    def flaky(src, dst):
        if Path(dst).parent == folder and ".part" not in Path(dst).name:
            calls.append(dst)
            if len(calls) > fail_at:
                raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    return flaky


def parts(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name)


# --------------------------------------------------------------------------- tessellation cache


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("GRAYLITHO_CACHE", str(folder))
    return folder


def _entry(folder: Path) -> Path:
    (entry,) = [p for p in folder.iterdir() if p.suffix == ".npz"]
    return entry


def _resave(entry: Path, **arrays) -> None:
    """Rewrite an entry's arrays, keeping its meta (key, inputs and the old content hash)."""
    with np.load(entry) as data:
        stored = {k: data[k] for k in data.files}
    stored.update(arrays)
    with open(entry, "wb") as handle:
        np.savez(handle, **stored)


def meshed(tmp_path: Path, height: float = 4) -> str:
    """A recipe whose shape is tessellated (a height map import: library solids have exact
    column heights and never reach the tessellation cache)."""
    import tifffile

    path = tmp_path / "bump.tif"
    if not path.exists():
        y, x = np.mgrid[-4:5, -4:5]
        tifffile.imwrite(path, np.clip(1 - (x * x + y * y) / 20, 0, 1).astype(np.float32))
    return SMALL + (f"shapes:\n  - {{type: heightmap, at: [10, 5], file: '{path}', pixel: 1, "
                    f"height: {height}}}\n")


POISONS = {
    "z scaled by 0.6": lambda v, t: {"vertices": v * np.array([1, 1, 0.6])},
    "x moved 5 um": lambda v, t: {"vertices": v + np.array([5.0, 0, 0])},
    "winding reversed": lambda v, t: {"triangles": np.ascontiguousarray(t[:, ::-1])},
}


@pytest.mark.parametrize("poison", list(POISONS))
def test_a_poisoned_cache_entry_is_discarded_and_the_mask_unchanged(tmp_path, own_cache, poison,
                                                                    capsys):
    recipe = write(tmp_path, meshed(tmp_path))
    assert render(recipe, tmp_path / "clean.tif", "--no-cache") == 0
    assert render(recipe, tmp_path / "first.tif") == 0
    entry = _entry(own_cache)
    with np.load(entry) as data:
        vertices, triangles = data["vertices"], data["triangles"]
    _resave(entry, **POISONS[poison](vertices, triangles))
    capsys.readouterr()
    assert render(recipe, tmp_path / "again.tif") == 0
    err = capsys.readouterr().err
    assert re.fullmatch(r"graylitho: warning: tessellation cache entry \w+\.npz is damaged "
                        r"\(its content hash does not match\); it was removed and the mesh "
                        r"rebuilt\n", err)
    assert (tmp_path / "again.tif").read_bytes() == (tmp_path / "clean.tif").read_bytes()
    # The rebuilt entry is whole again: the next render is silent.
    assert render(recipe, tmp_path / "third.tif") == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("damage, why", [
    (lambda e: e.write_bytes(b""), "it cannot be read"),
    (lambda e: e.write_bytes(e.read_bytes()[:len(e.read_bytes()) // 2]), "it cannot be read"),
    (lambda e: e.write_bytes(b"PK\x03\x04 not a zip at all"), "it cannot be read"),
    (lambda e: _resave(e, meta=np.frombuffer(b"{]", np.uint8)), "it cannot be read"),
    (lambda e: _resave(e, meta=np.frombuffer(json.dumps({"key": "0" * 64}).encode(), np.uint8)),
     "it was stored for other inputs"),
    (lambda e: _resave(e, vertices=np.zeros((3, 2))), "its arrays have the wrong type"),
])
def test_a_truncated_or_malformed_entry_is_rebuilt_with_a_warning(tmp_path, own_cache, damage,
                                                                 why):
    recipe = parse_recipe(meshed(tmp_path))
    from graylitho_cad.pipeline.render_recipe import render as render_recipe

    clean = render_recipe(recipe, cache=False).gray
    render_recipe(recipe)
    damage(_entry(own_cache))
    with pytest.warns(CacheWarning, match=re.escape(why)):
        again = render_recipe(recipe).gray
    assert np.array_equal(again, clean)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(render_recipe(recipe).gray, clean)


def test_an_entry_copied_under_another_key_is_refused(tmp_path, own_cache):
    from graylitho_cad.pipeline.render_recipe import render as render_recipe

    small = parse_recipe(meshed(tmp_path))
    big = parse_recipe(meshed(tmp_path, height=5))
    clean = render_recipe(big, cache=False).gray
    render_recipe(small)
    small_entry = _entry(own_cache)
    render_recipe(big)
    big_entry = next(p for p in own_cache.iterdir() if p.suffix == ".npz" and p != small_entry)
    big_entry.write_bytes(small_entry.read_bytes())
    with pytest.warns(CacheWarning, match="stored for other inputs"):
        assert np.array_equal(render_recipe(big).gray, clean)


def test_a_fifo_in_the_cache_does_not_hang(tmp_path, own_cache):
    from graylitho_cad.pipeline.render_recipe import render as render_recipe

    recipe = parse_recipe(meshed(tmp_path))
    render_recipe(recipe)
    entry = _entry(own_cache)
    entry.unlink()
    os.mkfifo(entry)
    start = time.perf_counter()
    with pytest.warns(CacheWarning, match="not a regular file"):
        render_recipe(recipe)
    assert time.perf_counter() - start < 30
    assert entry.is_file() and not entry.is_symlink()


def test_failed_cache_writes_leave_no_partial_file(tmp_path, own_cache):
    key = cache.mesh_key({"type": "probe"}, 0.005)
    own_cache.mkdir()
    (own_cache / f"{key}.npz").mkdir()  # the rename onto it fails
    mesh = parse_recipe(meshed(tmp_path)).shapes[0]
    from graylitho_cad.geometry.scene import Scene

    built = Scene.build([mesh], cache=False)._meshes
    cache.store_mesh(key, next(iter(built.values())))
    assert parts(own_cache) == []


def test_stale_cache_parts_of_dead_processes_are_removed(tmp_path, own_cache):
    own_cache.mkdir()
    dead = own_cache / f".{'a' * 64}.{_dead_pid()}.part.npz"
    alive = own_cache / f".{'b' * 64}.{os.getpid()}.part.npz"
    dead.write_bytes(b"x")
    alive.write_bytes(b"x")
    cache._cleaned.clear()
    from graylitho_cad.pipeline.render_recipe import render as render_recipe

    render_recipe(parse_recipe(meshed(tmp_path)))
    assert not dead.exists() and alive.exists()


def test_a_cache_folder_2000_levels_deep_is_as_if_caching_were_off(tmp_path, monkeypatch):
    monkeypatch.setenv("GRAYLITHO_CACHE", str(tmp_path / "/".join(["d"] * 2000)))
    recipe = write(tmp_path, CONE)
    assert render(recipe, tmp_path / "m.tif") == 0


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


# ------------------------------------------------------------------------------ YAML numbers


@pytest.mark.parametrize("text, value", [
    ("015", 15), ("08", 8), ("[012, 08, 010]", [12, 8, 10]), ("0o17", 15), ("0x1F", 31),
    ("1e3", 1000.0), ("-2.5", -2.5), ("1:30", "1:30"), ("1_000", "1_000"), (".inf", np.inf),
])
def test_numbers_are_read_as_yaml_1_2(text, value):
    from graylitho_cad.design.recipe import parse_yaml_mapping

    assert parse_yaml_mapping(f"x: {text}", source="r", what="")["x"] == value


def test_a_leading_zero_max_depth_is_decimal(tmp_path):
    recipe = parse_recipe(CONE.replace("max_depth: 15", "max_depth: 015"))
    assert recipe.max_depth == 15.0


def test_sexagesimal_is_not_a_number(tmp_path, capsys):
    recipe = write(tmp_path, CONE.replace("radius: 4", "radius: 1:30"))
    assert render(recipe, tmp_path / "m.tif") == 2
    assert capsys.readouterr().err == (
        f"graylitho: error: {recipe}, line 4: shapes[0] (hemisphere): radius: '1:30' is not a "
        f"length (write e.g. 12.5, '12.5 um' or '250 nm')\n")


# --------------------------------------------------------------------- outputs kept in step


def _sidecar_matches(mask: Path) -> bool:
    side = mask.with_suffix(".json")
    return json.loads(side.read_text())["image"]["sha256"] == file_sha256(mask)


def test_every_interruption_of_a_commit_leaves_a_consistent_set(tmp_path, monkeypatch):
    recipe_a = write(tmp_path, CONE, "a.yaml")
    recipe_b = write(tmp_path, CONE.replace("radius: 4", "radius: 3"), "b.yaml")
    mask, depth = tmp_path / "m.tif", tmp_path / "d.tif"
    assert render(recipe_a, mask, "--depth", str(depth)) == 0
    old = {p: p.read_bytes() for p in (mask, depth, mask.with_suffix(".json"))}
    real = os.replace
    seen_states = set()
    for fail_at in range(4):
        flaky = failing_replace(tmp_path, fail_at, real)
        for path, data in old.items():
            path.write_bytes(data)
        monkeypatch.setattr("graylitho_cad.io.commit.os.replace", flaky)
        assert render(recipe_b, mask, "--depth", str(depth)) == (2 if fail_at < 3 else 0)
        monkeypatch.setattr("graylitho_cad.io.commit.os.replace", real)
        assert mask.is_file()  # a whole mask, old or new, is always there
        side = mask.with_suffix(".json")
        if side.exists():
            assert _sidecar_matches(mask)
            described = json.loads(side.read_text())["recipe_file"]
            seen_states.add(described)
        if depth.exists():  # a depth map beside a mask belongs to it
            new_mask = mask.read_bytes() != old[mask]
            assert (depth.read_bytes() != old[depth]) == new_mask
        assert parts(tmp_path) == []
    assert seen_states == {"b.yaml"}  # the old sidecar is retired first: never kept beside b


def test_output_set_removes_stale_parts_of_dead_processes_only(tmp_path):
    recipe = write(tmp_path, CONE)
    mask = tmp_path / "m.tif"
    dead = tmp_path / f".m.{_dead_pid()}.abcdefgh.part.tif"
    alive = tmp_path / f".m.{os.getpid()}.abcdefgh.part.tif"
    pid = _dead_pid()
    nested = tmp_path / f"..m.{pid}.abcdefgh.part.tif.{pid}.ijklmnop.part"
    other = tmp_path / f".other.{_dead_pid()}.abcdefgh.part.tif"
    for path in (dead, alive, other, nested):
        path.write_bytes(b"x" * 100)
    assert render(recipe, mask) == 0
    assert not dead.exists() and not nested.exists() and alive.exists() and other.exists()


def test_a_failed_write_leaves_no_part_and_the_old_set_intact(tmp_path, monkeypatch, capsys):
    recipe = write(tmp_path, CONE)
    mask = tmp_path / "m.tif"
    assert render(recipe, mask, "--preview", str(tmp_path / "p.png")) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.suffix != ".yaml"}

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "p.png"))

    monkeypatch.setattr("graylitho_cad.io.preview.write_bytes", full)
    capsys.readouterr()
    assert render(recipe, mask, "--preview", str(tmp_path / "p.png")) == 2
    assert capsys.readouterr().err == (f"graylitho: error: cannot write {mask} and the files "
                                       f"beside it: the disk is full (No space left on "
                                       f"device)\n")
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.suffix != ".yaml"}
    assert after == before


def test_a_real_full_disk_is_one_line_and_leaves_nothing(tmp_path):
    """A file-size limit makes every write beyond 4 KB fail as a full disk would."""
    recipe = write(tmp_path, SMALL.replace("[20, 10]", "[200, 200]") +
                   "shapes:\n  - {type: cone, at: [100, 100], radius: 50, height: 10}\n")
    # Compiled kernels first, without the limit: numba's own cache files are not under test.
    warm = tmp_path / "warm"
    warm.mkdir()
    assert main(["render", str(recipe), "-o", str(warm / "m.tif"), "-q", "--no-cache"]) == 0
    shutil.rmtree(warm)
    code = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
            "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096)); "
            "from graylitho_cad.cli import main; sys.exit(main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", code, "render", str(recipe), "-o",
                           str(tmp_path / "m.tif"), "-q", "--no-cache"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert re.fullmatch(rf"graylitho: error: cannot write {re.escape(str(tmp_path))}/m.tif and "
                        rf"the files beside it: the (disk is full|file is larger than the file "
                        rf"system or a file size limit allows).*\n", done.stderr), done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recipe.yaml"]


@pytest.mark.slow
def test_a_kill_during_a_large_tiled_render_keeps_the_old_set(tmp_path):
    env = {**os.environ, "GRAYLITHO_CACHE": "off"}
    small = write(tmp_path, SMALL.replace("[20, 10]", "[256, 256]") +
                  "shapes:\n  - {type: cone, at: [128, 128], radius: 50, height: 10}\n", "s.yaml")
    large = write(tmp_path, SMALL.replace("[20, 10]", "[6000, 6000]").replace("pixel: 1",
                                                                              "pixel: 0.5") +
                  "shapes:\n  - {type: lens_array, at: [3000, 3000], lens: {diameter: 9, sag: 3},"
                  " pitch: 10, count: 590}\n", "l.yaml")
    mask = tmp_path / "m.tif"
    cmd = [sys.executable, "-m", "graylitho_cad.cli", "render", "-q", "--force", "-o", str(mask),
           "--tile", "256"]
    assert render(small, mask, "--tile", "256", "--no-cache") == 0
    old_mask, old_side = mask.read_bytes(), mask.with_suffix(".json").read_bytes()
    child = subprocess.Popen([*cmd, str(large)], env=env, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    part = None
    while time.monotonic() < deadline and child.poll() is None:
        part = next((p for p in tmp_path.iterdir() if ".part" in p.name), None)
        if part is not None and part.stat().st_size > 200_000:
            break
        time.sleep(0.05)
    assert child.poll() is None, "the large render ended before it could be killed"
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert mask.read_bytes() == old_mask
    assert mask.with_suffix(".json").read_bytes() == old_side
    assert parts(tmp_path)  # the dead process's temporary is still there ...
    assert render(small, mask, "--tile", "256", "--no-cache") == 0
    assert parts(tmp_path) == []  # ... until the next run writing the same outputs
    assert _sidecar_matches(mask)


# ----------------------------------------------------------------------------------- deadlock


def test_a_tiled_render_with_depth_fails_instead_of_hanging(tmp_path):
    recipe = write(tmp_path, f"""\
        canvas: {{size: [200, 200], pixel: 1}}
        max_depth: 30
        calibration: {CALIBRATIONS / 'illustrative-thick-positive.yaml'}
        shapes:
          - {{type: cone, at: [100, 100], radius: 60, height: 30}}
        """)
    done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                           "-o", str(tmp_path / "m.tif"), "--tile", "64", "--depth",
                           str(tmp_path / "d.tif"), "-q"], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "GRAYLITHO_CACHE": "off"})
    assert done.returncode == 2
    assert re.fullmatch(rf"graylitho: error: {re.escape(str(recipe))}, line 3: calibration: "
                        rf"depth 30 µm is beyond what calibration .* reaches \(deepest "
                        rf"reachable depth 25.31 µm\)\n", done.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recipe.yaml"]


# ------------------------------------------------------------------------------------ budgets


def _fails(tmp_path, capsys, text: str, *extra: str) -> str:
    recipe = write(tmp_path, text)
    status = render(recipe, tmp_path / "m.tif", *extra)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("graylitho: error: "), err
    assert not (tmp_path / "m.tif").exists()
    return err


def minus_asphere(shape: str) -> str:
    """A recipe's shapes: ``shape`` minus a small imported height map (bump.tif, written by
    the test), which has no closed-form columns, so the difference and both its operands are
    meshed."""
    return ("shapes:\n  - type: difference\n"
            f"    base: {shape}\n"
            "    minus: [{type: heightmap, at: [3, 3], file: bump.tif, pixel: 0.5, height: 1}]\n")


def write_bump(folder: Path) -> None:
    import tifffile

    tifffile.imwrite(folder / "bump.tif", np.array([[0, 1], [1, 2]], np.float32))


@pytest.mark.parametrize("text, message", [
    ("canvas: {size: [1e6, 1e6], pixel: 0.01}\nmax_depth: 15\nshapes:\n"
     "  - {type: cone, at: [5, 5], radius: 3, height: 5}\n",
     r"line 1: 100000000 x 100000000 = 1e\+16 px is more than the 4e\+09 px a mask may have; "
     r"use a coarser pixel or a smaller canvas"),
    # A count beyond a float's range (found by fuzzing: OverflowError while formatting it).
    ("canvas: {size: [1e6, 1e6], pixel: 1e-300}\nmax_depth: 15\nshapes:\n"
     "  - {type: cone, at: [5, 5], radius: 3, height: 5}\n",
     r"line 1: 1e\+306 x 1e\+306 = 1e\+61\d px is more than the 4e\+09 px a mask may have"),
    ("canvas: {size: [8000, 8000], pixel: 1}\nmax_depth: 15\nantialias: 16\nshapes:\n"
     "  - {type: cone, at: [5, 5], radius: 3, height: 5}\n",
     r"antialias 16 on 6.4e\+07 px is 1.64e\+10 samples, more than 4e\+09; use a smaller "
     r"antialias"),
    (SMALL + "shapes:\n  - {type: lens_array, at: [10, 5], lens: {diameter: 1, sag: 0.1}, "
             "pitch: 1, count: [100000, 100000]}\n",
     r"shapes\[0\] \(lens_array\): the recipe places over 10,000,000 instances"),
    (SMALL + "shapes:\n  - {type: array, at: [5, 5], of: {type: cone, radius: 0.3, height: 5}, "
             "pitch: [1, 1], count: [9223372036854775808, 1]}\n", r"over 10,000,000 instances"),
    (SMALL + "shapes:\n  - {type: hemisphere, at: [10, 5], radius: 20000}\n",
     r"line 4: shapes\[0\] \(hemisphere\): its top at 2e\+04 µm is above max_depth=15 µm"),
    (SMALL + "shapes:\n  - {type: union, shapes: [{type: cube, size: 2, z: 14}]}\n",
     r"shapes\[0\] \(union\): its top at 16 µm is above max_depth=15 µm"),
    (SMALL + "tolerance: 1e-7\nshapes:\n  - {type: hemisphere, at: [10, 5], radius: 3}\n",
     r"line 3: tolerance=1e-07 µm must lie in 0.0001..100 µm"),
    # Meshed (a boolean with a shape that has no closed-form columns), a library solid is
    # bounded by what the CAD kernel can mesh.
    (SMALL + minus_asphere("{type: lens, at: [10, 5], diameter: 10000, sag: 10}"),
     r"meshing it within tolerance=0.005 µm takes about 1.2\de\+09 triangles, more than "
     r"2.5e\+05 the CAD kernel meshes \(OCP\); use a coarser tolerance"),
    # Within the old bound of 2e7 triangles, but OCP ran out of memory or crashed (SIGSEGV).
    ("canvas: {size: [20, 10], pixel: 1}\nmax_depth: 20000\n"
     + minus_asphere("{type: hemisphere, at: [10, 5], radius: 20000}"),
     r"line 5: shapes\[0\]\.base \(hemisphere\): meshing it within tolerance=0.005 µm takes "
     r"about 1.97e\+07 triangles, more than 2.5e\+05 the CAD kernel meshes \(OCP\)"),
    ("canvas: {size: [20, 10], pixel: 1}\nmax_depth: 3000\n"
     + minus_asphere("{type: hemisphere, at: [10, 5], radius: 2500}"),
     r"about 2.47e\+06 triangles"),
    (SMALL + "shapes:\n  - {type: stairs, at: [10, 5], size: [10, 5], steps: 1000000, "
             "height: 5}\n",
     r"shapes\[0\] \(stairs\): 1,000,000 steps are more than the 2,000 a staircase may have"),
    # Evaluated from its closed form: bounded by the samples of its phases, not by triangles.
    (SMALL + "shapes:\n  - {type: array, at: [10, 5], of: {type: sinusoid, size: [40, 40], "
             "period: [1, 1], amplitude: 1}, pitch: [0.37, 0.37], count: [3000, 3000]}\n",
     r"shapes\[0\] \(array\): its instances fall on so many sub-pixel positions that "
     r"evaluating them means about [0-9.]+e\+1\d samples, more than 4e\+09; use a pitch "
     r"that is a multiple of the pixel"),
    (SMALL + "shapes:\n  - {type: pyramid, at: [5, 5], base: 4, height: 3}\n"
             "  - {type: stairs, at: [10, 5], size: [10, 5], steps: 1000000, height: 5}\n",
     r"shapes\[1\] \(stairs\): 1,000,000 steps"),
    (SMALL + "shapes:\n  - {type: union, shapes: [{type: cone, at: [5, 5], radius: 3, height: 5},"
             " {type: cone, at: [1e30, 5], radius: 3, height: 5}]}\n",
     r"shapes\[0\].shapes\[1\] \(cone\): at=1e\+30 µm is beyond ±1e\+08 µm"),
    (SMALL + "shapes:\n  - {type: cube, at: [5, 5], size: 1e-8}\n",
     r"size=1e-08 µm is smaller than 0.001 µm, the smallest length meshed"),
    (SMALL + "shapes:\n  - {type: sinusoid, at: [10, 5], size: [10, 5], period: [1e-300, null], "
             "amplitude: 1}\n", r"period=1e-300 µm is smaller than 0.001 µm"),
    (SMALL + minus_asphere("{type: sinusoid, at: [10, 5], size: [10, 5], "
                           "period: [0.01, 0.01], amplitude: 1}"), r"about 1.97e\+09 triangles"),
])
@pytest.mark.slow
def test_budgets_are_checked_before_any_work(tmp_path, capsys, text, message):
    write_bump(tmp_path)
    start = time.perf_counter()
    assert re.search(message, _fails(tmp_path, capsys, text))
    assert time.perf_counter() - start < 20


def test_library_shapes_of_any_size_render_from_their_closed_forms(tmp_path):
    """What the CAD kernel could not mesh (a 20 mm hemisphere, a 10 mm lens) has exact columns:
    nothing is meshed, and the heights are the closed form's."""
    recipe = write(tmp_path, "canvas: {size: [20, 10], pixel: 1}\nmax_depth: 20000\n"
                   "polarity: mold\nshapes:\n  - {type: hemisphere, at: [10, 5], radius: 20000}\n")
    start = time.perf_counter()
    assert render(recipe, tmp_path / "m.tif", "--depth", str(tmp_path / "d.tif")) == 0
    assert time.perf_counter() - start < 20
    import tifffile

    depth = tifffile.imread(tmp_path / "d.tif").astype(np.float64)
    x, y = np.meshgrid(np.arange(20) + 0.5 - 10, 10 - (np.arange(10) + 0.5) - 5)
    assert np.allclose(depth, np.sqrt(20000.0 ** 2 - x ** 2 - y ** 2), atol=1e-2)


def test_a_huge_tile_is_refused(tmp_path, capsys):
    err = _fails(tmp_path, capsys, CONE, "--tile", "1048576")
    assert err == "graylitho: error: --tile 1048576 is larger than 8192 px; use a smaller tile " \
                  "(1024 is the default)\n"


def test_a_sweep_of_a_million_cells_is_refused(tmp_path, capsys):
    sweep = write(tmp_path, SMALL.replace("[20, 10]", "[2000, 2000]") + """\
        base: {type: cone, radius: 1, height: 1}
        sweep:
          params:
            radius: {start: 1, stop: 2, step: 0.001}
            height: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
          polarity: [resist, mold]
        layout: {cell: 10}
        """.replace("        ", ""))
    status = main(["sweep", str(sweep), "-o", str(tmp_path / "c.tif"), "-q"])
    err = capsys.readouterr().err
    assert status == 2
    assert re.fullmatch(r"graylitho: error: .*: the sweep has 2.002e\+04 cells, more than "
                        r"10,000; sweep fewer values or split it into several chips\n", err)


def test_a_garbage_scheduler_fails_at_once(tmp_path, capsys):
    start = time.perf_counter()
    err = _fails(tmp_path, capsys, CONE, "--scheduler", "garbage")
    assert time.perf_counter() - start < 5
    assert err == ("graylitho: error: --scheduler 'garbage' is not a scheduler address; write "
                   "tcp://host:port (e.g. tcp://127.0.0.1:8786)\n")


@pytest.mark.slow
def test_an_unreachable_scheduler_is_not_reported_as_a_write_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    err = _fails(tmp_path, capsys, CONE, "--tile", "16", "--scheduler", "tcp://127.0.0.1:9")
    assert err.startswith("graylitho: error: --scheduler tcp://127.0.0.1:9: no scheduler "
                          "answers there within 10 s ("), err
    assert "cannot write" not in err


# ----------------------------------------------------------------------- one error path


HEAD = "canvas: {size: [20, 10], pixel: 1}\nmax_depth: 15\n"
OK_SHAPE = "shapes:\n  - {type: cone, at: [5, 5], radius: 3, height: 5}\n"


@pytest.mark.parametrize("text, message", [
    pytest.param(HEAD + OK_SHAPE + "? [1, 2]\n: 3\n", r"line 5: a key must be a name, not a list",
                 id="list-as-key"),
    pytest.param(HEAD + "shapes:\n  - " + "[" * 300 + "]" * 300 + "\n",
                 r"the YAML is nested too deeply", id="nesting-300"),
    pytest.param(HEAD + "shapes:\n  - " + "[" * 70 + "]" * 70 + "\n",
                 r"the YAML is nested more than 64 levels deep", id="nesting-70"),
    pytest.param(HEAD + "description: a\x00b\n" + OK_SHAPE,
                 r"line 3: malformed YAML: the character U\+0000 is not allowed", id="NUL"),
    pytest.param(HEAD + "description: a\x07b\n" + OK_SHAPE,
                 r"line 3: malformed YAML: the character U\+0007 is not allowed", id="BEL"),
    pytest.param(HEAD + "shapes:\n  - {type: cone, at: [5, 5], radius: " + "9" * 4400 +
                 ", height: 5}\n", r"line 4: malformed YAML: an integer of 4400 digits is too "
                                   r"long \(at most 1000\)", id="4400-digits"),
    pytest.param(HEAD + "shapes:\n  - {type: cone, at: [5, 5], radius: " + "9" * 400 +
                 ", height: 5}\n", r"radius: 9{60,}…\(400 characters\) is not a finite length$",
                 id="400-digit-length"),
    pytest.param(HEAD + "shapes:\n  - {type: cone, at: {x: 5, y: 5}, radius: 3, height: 5}\n",
                 r"line 4: shapes\[0\] \(cone\): at=\{'x': 5, 'y': 5\} must be a pair \[x, y\]",
                 id="at-mapping"),
    pytest.param(HEAD + "shapes:\n  - {type: cone, at: !!set {5: null, 6: null}, radius: 3, "
                        "height: 5}\n", r"at=\{5, 6\} must be a pair \[x, y\]", id="at-set"),
    pytest.param("canvas: {size: [20, 10], pixel: 1e30}\nmax_depth: 15\n" + OK_SHAPE,
                 r"line 1: the canvas is 0 x 0 px; it needs at least one pixel", id="pixel-1e30"),
    pytest.param(HEAD + "shapes:\n  - {type: stairs, at: [10, 5], size: [10, 5], levels: []}\n",
                 r"line 4: shapes\[0\] \(stairs\): levels must list at least one height",
                 id="stairs-no-levels"),
    pytest.param(HEAD + "shapes:\n  - {type: " + "c" * 300 + ", at: [5, 5]}\n",
                 r"unknown shape type 'c{40,}…\(302 characters\) \(known: array,", id="name-300"),
    pytest.param(HEAD + "shapes:\n  - &a {type: union, shapes: [*a]}\n",
                 r"line 4: malformed YAML: found unconstructable recursive node",
                 id="alias-cycle"),
    pytest.param(HEAD + "calibration: nosuch\n" + OK_SHAPE,
                 r"recipe.yaml, line 3: calibration: unknown calibration 'nosuch'",
                 id="unknown-calibration"),
])
def test_bad_input_is_one_line(tmp_path, capsys, text, message):
    err = _fails(tmp_path, capsys, text)
    assert re.search(message, err.rstrip("\n")), err
    assert len(err) < 700


def test_an_alias_bomb_is_refused_before_it_expands(tmp_path, capsys):
    lines = [HEAD, "x0: &x0 {type: cone, at: [5, 5], radius: 3, height: 5}\n"]
    for k in range(1, 10):
        lines.append(f"x{k}: &x{k} [" + ", ".join([f"*x{k - 1}"] * 10) + "]\n")
    text = "".join(lines).replace("x0: &x0", "shapes:\n  - &x0") + "shapes2: *x9\n"
    err = _fails(tmp_path, capsys, text)
    assert "values once its aliases are expanded" in err


def test_an_output_name_over_255_characters_is_one_line(tmp_path, capsys):
    recipe = write(tmp_path, CONE)
    status = render(recipe, tmp_path / ("n" * 300 + ".tif"))
    err = capsys.readouterr().err
    assert status == 2 and re.fullmatch(r"graylitho: error: .*…\(\d+ characters\) File name "
                                        r"too long\n", err)


def test_oversized_csv_fields_and_poly_degrees_are_one_line(tmp_path, capsys):
    big = tmp_path / "big.csv"
    big.write_text("gray,depth_um\n1," + "2" * 200_000 + "\n")
    assert main(["calibrate", str(big), "-o", str(tmp_path / "f.yaml")]) == 2
    assert capsys.readouterr().err == (f"graylitho: error: {big} line 2: malformed CSV (field "
                                       f"larger than field limit (131072))\n")
    fitted = (CALIBRATIONS / "illustrative-thick-positive.yaml").read_text()
    for degree in ("1000000000", "1.0e+9", "1000000"):
        (tmp_path / "deg.yaml").write_text(fitted.replace("degree: 4", f"degree: {degree}"))
        recipe = write(tmp_path, CONE.replace("max_depth: 15", "max_depth: 15\ncalibration: "
                                              "deg.yaml"))
        start = time.perf_counter()
        assert render(recipe, tmp_path / "m.tif") == 2
        err = capsys.readouterr().err
        assert re.fullmatch(rf"graylitho: error: {re.escape(str(recipe))}, line 3: calibration: "
                            rf".*deg.yaml: parameters: degree=.* must be a whole number in "
                            rf"1..32\n", err)
        assert time.perf_counter() - start < 10


def test_messages_are_one_line_with_values_shortened():
    assert shorten("x" * 50) == "x" * 50
    assert shorten("x" * 500) == "x" * 63 + "…(500 characters)"
    assert len(shorten("x" * 500)) == 80
    assert one_line("a\nb\x00c " + "y" * 200) == "a b\\x00c " + "y" * 63 + "…(200 characters)"


def test_the_bundled_recipes_have_no_yaml_1_1_numbers():
    """Every number in the bundled recipes reads the same under YAML 1.1 and 1.2."""
    from graylitho_cad.design.recipe import _plain, parse_yaml_mapping

    for path in sorted((Path(__file__).resolve().parents[2] / "shapes").glob("*.yaml")):
        text = path.read_text()
        assert _plain(parse_yaml_mapping(text, source=str(path), what="")) == \
            yaml.safe_load(text), path


def test_a_boolean_of_a_boolean_renders_without_the_cache(tmp_path, capsys):
    """Found by the fuzz tests: manifold3d's result arrays are read-only, and meshing a boolean
    of them again failed with a TypeError."""
    recipe = write(tmp_path, SMALL + """\
        shapes:
          - type: intersection
            at: [10, 5]
            shapes:
              - {type: intersection, shapes: [{type: cube, size: [8, 8, 5]},
                                              {type: cylinder, radius: 3, height: 4}]}
              - {type: cube, size: [5, 5, 3]}
        """.replace("        ", ""))
    assert render(recipe, tmp_path / "m.tif", "--no-cache") == 0
    assert render(recipe, tmp_path / "c.tif") == 0
    assert (tmp_path / "m.tif").read_bytes() == (tmp_path / "c.tif").read_bytes()


def test_a_sweep_cell_error_names_the_file_and_line_of_its_axis(tmp_path, capsys):
    sweep = write(tmp_path, """\
        canvas: {size: [200, 100], pixel: 1}
        max_depth: 15
        base: {type: cone, radius: 3, height: 5}
        sweep:
          params:
            height: [5, 16]
        layout: {cell: 20, gap: 5}
        """)
    assert main(["sweep", str(sweep), "-o", str(tmp_path / "c.tif"), "-q"]) == 2
    assert capsys.readouterr().err == (f"graylitho: error: {sweep}, line 6: cell A2 (cone): its "
                                       f"top at 16 µm is above max_depth=15 µm, so its depth "
                                       f"would be negative\n")


@pytest.mark.parametrize("row, message", [
    ("150,1e300,0.2", r"line 3: depth_um=1e300 is beyond 10000 µm"),
    ("150,25,1e-9", r"line 3: std_um=1e-9 must lie in 1e-06..10000 µm"),
])
def test_curves_with_absurd_depths_or_spreads_are_refused(tmp_path, capsys, row, message):
    curve = tmp_path / "curve.csv"
    curve.write_text("gray,depth_um,std_um\n1,0,0.2\n" + row + "\n60,10,0.2\n90,15,0.2\n")
    assert main(["calibrate", str(curve), "-o", str(tmp_path / "fit.yaml")]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(rf"graylitho: error: {re.escape(str(curve))} {message}\n", err), err


# ------------------------------------------------------------------- exposure fields, one commit

FIELD_MACHINE = """\
name: small-dmd
frame: {value: [64, 48], source: "test frame"}
objectives: {x20: {value: 0.5, source: "test objective"}}
bits: {value: 8, source: "test"}
formats: {value: [tiff], source: "test"}
"""
FIELDS_A = """\
canvas: {size: [70, 50], pixel: 0.5}
max_depth: 10
polarity: mold
machine: small-dmd.yaml
fields: {overlap: 4}
shapes:
  - {type: ramp, at: [30, 25], size: [50, 30], height: 10}
  - {type: cone, at: [60, 40], radius: 6, height: 9}
"""
#: Only the left-hand fields are lit: the right-hand ones are black and not written.
FIELDS_B = FIELDS_A.replace("at: [30, 25], size: [50, 30]", "at: [8, 25], size: [10, 30]") \
    .replace("  - {type: cone, at: [60, 40], radius: 6, height: 9}\n", "")


def _field_names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if re.fullmatch(r"die_r\d\d_c\d\d\.tif", p.name)}


def _fields_consistent(folder: Path) -> str | None:
    """None when the sidecar (if any) describes exactly the field files and manifest on disk."""
    side = folder / "die.json"
    if not side.exists():
        return None
    fields = json.loads(side.read_text())["fields"]
    if fields["sha256"] != file_sha256(folder / "die.fields.csv"):
        return "the manifest is not the sidecar's"
    listed = {f["file"]: f["sha256"] for f in fields["files"]}
    if set(listed) != _field_names(folder):
        return f"field files {sorted(_field_names(folder))} but the sidecar lists {sorted(listed)}"
    for name, digest in listed.items():
        if file_sha256(folder / name) != digest:
            return f"{name} is not the sidecar's"
    return None


def test_every_interruption_of_a_fields_commit_leaves_a_consistent_set(tmp_path, monkeypatch):
    (tmp_path / "small-dmd.yaml").write_text(FIELD_MACHINE)
    recipe_a, recipe_b = write(tmp_path, FIELDS_A, "a.yaml"), write(tmp_path, FIELDS_B, "b.yaml")
    mask = tmp_path / "die.tif"
    assert render(recipe_a, mask) == 0
    old = {p: p.read_bytes() for p in tmp_path.iterdir() if p.name.startswith("die")}
    real = os.replace
    for fail_at in range(12):
        flaky = failing_replace(tmp_path, fail_at, real)
        for path in tmp_path.iterdir():
            if path.name.startswith("die"):
                path.unlink()
        for path, data in old.items():
            path.write_bytes(data)
        monkeypatch.setattr("graylitho_cad.io.commit.os.replace", flaky)
        code = render(recipe_b, mask)
        monkeypatch.setattr("graylitho_cad.io.commit.os.replace", real)
        assert _fields_consistent(tmp_path) is None, (fail_at, _fields_consistent(tmp_path))
        assert parts(tmp_path) == []
        if code == 0:
            break
    assert code == 0 and fail_at > 1  # the commit was interrupted at each of its renames
    assert json.loads((tmp_path / "die.json").read_text())["recipe_file"] == "b.yaml"


def test_fields_no_longer_written_are_removed(tmp_path):
    """A re-render whose right-hand fields are now black leaves no old file under their names
    (the sidecar lists them as skipped)."""
    (tmp_path / "small-dmd.yaml").write_text(FIELD_MACHINE)
    mask = tmp_path / "die.tif"
    assert render(write(tmp_path, FIELDS_A, "a.yaml"), mask) == 0
    before = _field_names(tmp_path)
    assert render(write(tmp_path, FIELDS_B, "b.yaml"), mask) == 0
    side = json.loads((tmp_path / "die.json").read_text())["fields"]
    assert side["skipped_black"] and set(side["skipped_black"]) & before
    assert _field_names(tmp_path) == {f["file"] for f in side["files"]}
    assert _fields_consistent(tmp_path) is None


@pytest.mark.slow
def test_kills_during_a_fields_render_leave_a_consistent_set(tmp_path):
    (tmp_path / "small-dmd.yaml").write_text(FIELD_MACHINE)
    recipe_a, recipe_b = write(tmp_path, FIELDS_A, "a.yaml"), write(tmp_path, FIELDS_B, "b.yaml")
    mask = tmp_path / "die.tif"
    env = {**os.environ, "GRAYLITHO_CACHE": "off"}
    cmd = [sys.executable, "-m", "graylitho_cad.cli", "render", "-q", "--force", "-o", str(mask)]
    assert render(recipe_a, mask) == 0
    for kill in range(6):
        child = subprocess.Popen([*cmd, str(recipe_b if kill % 2 else recipe_a)], env=env,
                                 stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and child.poll() is None and not parts(tmp_path):
            time.sleep(0.001)
        time.sleep(0.002 * kill)
        child.send_signal(signal.SIGKILL)
        child.wait()
        assert _fields_consistent(tmp_path) is None, (kill, _fields_consistent(tmp_path))
    assert render(recipe_a, mask) == 0 and parts(tmp_path) == []
    assert _fields_consistent(tmp_path) is None


def test_two_writers_commit_one_after_the_other(tmp_path, monkeypatch):
    """Two sets written to the same names at once: the commits are serialized by the folder's
    lock, so the mask and its sidecar always come from the same writer."""
    import threading

    from graylitho_cad.io.commit import OutputSet

    real = os.replace

    def slow(src, dst):
        time.sleep(0.1)
        return real(src, dst)

    monkeypatch.setattr("graylitho_cad.io.commit.os.replace", slow)
    mask, side, depth = tmp_path / "m.tif", tmp_path / "m.json", tmp_path / "d.tif"

    def writer(tag: str, with_depth: bool, delay: float):
        time.sleep(delay)
        with OutputSet(mask, sidecar=side, others=[depth if with_depth else None],
                       force=True) as out:
            out.part(mask).write_text(tag)
            if with_depth:
                out.part(depth).write_text(tag)
            out.part(side).write_text(tag)

    threads = [threading.Thread(target=writer, args=("A", True, 0.0)),
               threading.Thread(target=writer, args=("B", False, 0.05))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert mask.read_text() == side.read_text()
    assert parts(tmp_path) == []


# ------------------------------------------------------------------ curves and kernels, finite


def test_a_poly_calibration_of_absurd_coefficients_is_refused(tmp_path, capsys):
    """Coefficients of 1e308 overflow to a meaningless curve: refused, not rendered gray."""
    text = (CALIBRATIONS / "illustrative-thick-positive.yaml").read_text()
    text = re.sub(r"coefficients: \[.*\]", "coefficients: [0.0, 1e308, 1.5e308, 1.7e308, 1.7e308]",
                  text)
    (tmp_path / "big.yaml").write_text(text)
    recipe = write(tmp_path, CONE.replace("max_depth: 15\n", "max_depth: 15\ncalibration: "
                                                              "big.yaml\n"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning on the way
        assert render(recipe, tmp_path / "m.tif") == 2
    err = capsys.readouterr().err
    assert re.fullmatch(r"graylitho: error: .*recipe.yaml, line 3: calibration: .*big.yaml: the "
                        r"poly curve reaches 1.7e\+308 µm, beyond 10000 µm \(or is not a finite "
                        r"number\); check its parameters\n", err), err
    assert not (tmp_path / "m.tif").exists()


def test_psf_weights_that_overflow_are_refused(tmp_path, capsys):
    recipe = write(tmp_path, CONE.replace("max_depth: 15\n", "max_depth: 15\npsf: {kind: sum, "
                                          "terms: [{weight: 1e308, kind: gaussian, sigma: 1}, "
                                          "{weight: 1e308, kind: gaussian, sigma: 2}]}\n"))
    assert render(recipe, tmp_path / "m.tif") == 2
    assert capsys.readouterr().err.endswith(
        "recipe.yaml, line 3: psf: the weights of the terms must add up to a finite number "
        "(they are relative: 0.7 and 0.3, or 7 and 3)\n")
    assert not (tmp_path / "m.tif").exists()


def test_a_kernel_that_is_not_a_finite_spread_is_refused():
    from graylitho_cad.errors import CalibrationError
    from graylitho_cad.exposure.psf import PSF

    bad = PSF("sum", terms=((1e308, PSF("gaussian", sigma=1.0)), (1e308, PSF("lorentzian",
                                                                                gamma=1.0,
                                                                                radius=3.0))))
    with pytest.raises(CalibrationError, match=r"is not a finite spread that sums to 1"):
        bad.kernel(0.5)


# ------------------------------------------------------------------------------ bounded reads

#: How each input kind names its file: (suffix, the command line around the file).
INPUT_KINDS = {
    "recipe": (".yaml", lambda f, t: ["render", f, "-o", t / "m.tif"]),
    "mesh": (".stl", lambda f, t: ["render", _recipe_naming(t, f"{{type: mesh, file: {f}, at: "
                                                              f"[10, 5]}}"), "-o", t / "m.tif"]),
    "step": (".step", lambda f, t: ["render", _recipe_naming(t, f"{{type: step, file: {f}, at: "
                                                                f"[10, 5]}}"), "-o",
                                    t / "m.tif"]),
    "heightmap": (".png", lambda f, t: ["render", _recipe_naming(
        t, f"{{type: heightmap, file: {f}, pixel: 1, height: 2, at: [10, 5]}}"), "-o",
        t / "m.tif"]),
    "psf image": (".tif", lambda f, t: ["render", _recipe_naming(
        t, "{type: cone, at: [10, 5], radius: 3, height: 2}",
        f"psf: {{kind: image, file: {f}, pixel: 1}}\n"), "-o", t / "m.tif"]),
    "calibration csv": (".csv", lambda f, t: ["render", _recipe_naming(
        t, "{type: cone, at: [10, 5], radius: 3, height: 2}", f"calibration: {f}\n"), "-o",
        t / "m.tif"]),
    "calibration yaml": (".yaml", lambda f, t: ["render", _recipe_naming(
        t, "{type: cone, at: [10, 5], radius: 3, height: 2}", f"calibration: {f}\n"), "-o",
        t / "m.tif"]),
    "machine profile": (".yaml", lambda f, t: ["render", _recipe_naming(
        t, "{type: cone, at: [10, 5], radius: 3, height: 2}"), "-o", t / "m.tif", "--machine",
        f]),
    "scan": (".csv", lambda f, t: ["compare", f, "--design", _recipe_naming(
        t, "{type: cone, at: [10, 5], radius: 3, height: 2}"), "--line", "0,5,20,5", "-o",
        t / "r.json"]),
    "simulate mask": (".tif", lambda f, t: ["simulate", f, "--pixel", "1", "-o", t / "p.tif"]),
}
BAD_FILES = {
    "fifo": "is a named pipe (FIFO), not a regular file",
    "/dev/zero": "is a character device, not a regular file",
    "/dev/urandom": "is a character device, not a regular file",
    "folder": "is a folder, not a regular file",
}


def _recipe_naming(tmp_path: Path, shape: str, extra: str = "") -> Path:
    return write(tmp_path, SMALL + extra + f"shapes:\n  - {shape}\n", "naming.yaml")


def _bad_file(tmp_path: Path, bad: str, suffix: str) -> Path:
    path = tmp_path / f"bad{suffix}"
    if bad == "fifo":
        os.mkfifo(path)
    elif bad == "folder":
        path.mkdir()
    else:
        path.symlink_to(bad)  # a device under a name with the kind's suffix
    return path


@pytest.fixture
def no_hang():
    """A read that blocks (a FIFO never written) or never ends fails the test after 20 s."""
    def expired(signum, frame):
        raise TimeoutError("the command hung")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.mark.slow
@pytest.mark.parametrize("bad", list(BAD_FILES))
@pytest.mark.parametrize("kind", list(INPUT_KINDS))
def test_only_regular_files_are_read_for_every_input_kind(tmp_path, capsys, no_hang, kind, bad):
    suffix, command = INPUT_KINDS[kind]
    path = _bad_file(tmp_path, bad, suffix)
    assert main([str(a) for a in command(path, tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("graylitho: error: "), err
    assert f"{path.name} {BAD_FILES[bad]}" in err or \
        f"{path.name}' {BAD_FILES[bad]}" in err, err
    assert not (tmp_path / "m.tif").exists()


def test_an_input_larger_than_its_bound_is_refused_from_its_size(tmp_path, monkeypatch):
    from graylitho_cad import files
    from graylitho_cad.errors import InputFileError

    big = tmp_path / "big.csv"
    big.write_bytes(b"1,2\n" * 300)
    with pytest.raises(InputFileError, match=r"^scan .*big.csv is 1,200 bytes, more than the "
                                             r"1,000 bytes an input file may have$"):
        files.read_input(big, what="scan", limit=1000)
    assert files.read_input(big, limit=1200) == b"1,2\n" * 300


def test_a_psf_error_names_the_psf_not_max_depth(tmp_path, capsys):
    recipe = write(tmp_path, CONE)
    assert render(recipe, tmp_path / "m.tif", "--psf", "gaussian 0 um") == 2
    err = capsys.readouterr().err
    assert err.startswith("graylitho: error: psf: ") and "max_depth" not in err, err


def test_a_profile_line_off_the_canvas_is_refused_before_the_render(tmp_path, capsys,
                                                                     monkeypatch):
    import graylitho_cad.pipeline.render_recipe as pipeline

    recipe = write(tmp_path, CONE)

    def never(*args, **kwargs):
        raise AssertionError("rendered before the line was checked")

    monkeypatch.setattr(pipeline, "render", never)
    assert render(recipe, tmp_path / "m.tif", "--profile", "0,0,1e9,0",
                  str(tmp_path / "p.png")) == 2
    assert capsys.readouterr().err == (
        "graylitho: error: --profile 0,0,1e+09,0: the point (1e+09, 0) lies outside the 20 x 10 "
        "µm canvas of recipe.yaml\n")
    assert not (tmp_path / "m.tif").exists() and not (tmp_path / "p.png").exists()


# ------------------------------------------------------------------------------------- watch

HALF = SMALL + "shapes:\n  - {type: cone, at: [5, 5], radius: 3, height: 5}\n"
FULL = HALF + "  - {type: cone, at: [15, 5], radius: 3, height: 5}\n"


def test_watch_never_renders_a_recipe_saved_while_it_was_read(tmp_path, monkeypatch):
    """The second write of a two-step save lands while the first half is parsed: that half is
    never rendered nor written; the watch settles and renders what the save ends with."""
    import graylitho_cad.design.recipe as recipes
    from graylitho_cad.cli.watch import watch_recipe

    recipe, mask = write(tmp_path, HALF, "r.yaml"), tmp_path / "m.tif"
    real, calls = recipes.load_recipe, []

    def parse_then_second_write(path, *args, **kwargs):
        parsed = real(path, *args, **kwargs)
        calls.append(parsed)
        if len(calls) == 1:
            recipe.write_text(FULL)
            later = recipe.stat().st_mtime_ns + 1_000_000_000
            os.utime(recipe, ns=(later, later))
        return parsed

    monkeypatch.setattr(recipes, "load_recipe", parse_then_second_write)
    outcomes = []
    assert watch_recipe(recipe, mask, max_renders=1, report=outcomes.append,
                        sleep=lambda s: time.sleep(0.001)) == 1
    assert len(calls) == 2 and outcomes[0].ok, outcomes
    assert json.loads(mask.with_suffix(".json").read_text())["scene"]["shapes"] == 2


def test_kept_meshes_are_capped_by_memory(monkeypatch):
    from graylitho_cad.geometry import warm
    from graylitho_cad.library.mesh import TriMesh

    def mesh(n):  # n vertices and n triangles: 24 n + 12 n bytes (float64, int32)
        return TriMesh(np.zeros((n, 3)), np.zeros((n, 3), dtype=np.int32))

    monkeypatch.setattr(warm, "KEPT_BYTES", 1000)
    with warm.keep_meshes():
        warm.remember("a", mesh(16))  # 576 bytes
        warm.remember("b", mesh(16))
        assert warm.recall("a") is None and warm.recall("b") is not None
        warm.remember("c", mesh(100))  # larger than the cap alone: not kept, b stays
        assert warm.recall("c") is None and warm.recall("b") is not None


# ------------------------------------------------------------------ YAML 1.2 core schema, digits


@pytest.mark.parametrize("text, value", [
    ("no", "no"), ("yes", "yes"), ("on", "on"), ("off", "off"), ("y", "y"), ("n", "n"),
    ("true", True), ("False", False), ("TRUE", True),
])
def test_booleans_are_read_as_yaml_1_2(text, value):
    from graylitho_cad.design.recipe import parse_yaml_mapping
    from graylitho_cad.design.yaml_numbers import load_yaml12

    assert parse_yaml_mapping(f"x: {text}", source="r", what="")["x"] == value
    assert load_yaml12(f"x: {text}")["x"] == value


@pytest.mark.parametrize("line, message", [
    ("mirror: no", r"line 3: mirror='no' must be one of"),
    ("antialias: true", r"line 3: antialias"),
])
def test_yaml_1_1_booleans_are_not_booleans(tmp_path, capsys, line, message):
    recipe = write(tmp_path, CONE.replace("max_depth: 15\n", f"max_depth: 15\n{line}\n"))
    assert render(recipe, tmp_path / "m.tif") == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and err.count("\n") == 1, err


def test_a_fitted_calibration_is_read_as_yaml_1_2(tmp_path):
    """In a fitted calibration, measured_gray: [01, 0150] is decimal 1..150 (YAML 1.1 read
    0150 as octal 104)."""
    from graylitho_cad.exposure.contrast import read_fit

    text = (CALIBRATIONS / "illustrative-thick-positive.yaml").read_text()
    text = text.replace("measured_gray: [1, 150]", "measured_gray: [01, 0150]")
    (tmp_path / "c.yaml").write_text(text)
    assert read_fit(tmp_path / "c.yaml").measured_gray == (1, 150)


@pytest.mark.parametrize("digits", ["٣", "３", "۳ um"])
def test_digits_other_than_ascii_are_not_lengths(tmp_path, capsys, digits):
    recipe = write(tmp_path, CONE.replace("radius: 4", f"radius: '{digits}'"))
    assert render(recipe, tmp_path / "m.tif") == 2
    assert "is not a length" in capsys.readouterr().err


def test_a_short_write_says_the_disk_is_full(tmp_path, capsys, monkeypatch):
    """numpy reports a write cut short by a full disk as "4096 requested and 1308 written",
    without an error number: the message says what it means."""
    recipe = write(tmp_path, CONE)

    def short(*args, **kwargs):
        raise OSError("4096 requested and 1308 written")

    monkeypatch.setattr("graylitho_cad.io.preview.write_bytes", short)
    assert render(recipe, tmp_path / "m.tif", "--preview", str(tmp_path / "p.png")) == 2
    assert capsys.readouterr().err.endswith(
        "beside it: the disk is full or a file size limit was reached (a write stopped short: "
        "4096 requested and 1308 written)\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recipe.yaml"]


def test_a_rotation_of_400_digits_is_one_line(tmp_path, capsys):
    """Found by fuzzing: an integer too large for a float was an OverflowError traceback."""
    recipe = write(tmp_path, CONE.replace("radius: 4}", "radius: 4, rotate: " + "9" * 400 + "}"))
    assert render(recipe, tmp_path / "m.tif") == 2
    err = capsys.readouterr().err
    assert "shapes[0] (hemisphere): rotate=999" in err and "must be a number (degrees)" in err


# ------------------------------------------------------------------------------- --confine


def _confined_folder(tmp_path):
    """tmp/box holds the recipe and its files; tmp/secret.csv lies outside it."""
    box = tmp_path / "box"
    box.mkdir()
    (tmp_path / "secret.csv").write_text("password=hunter2-and-the-rest-of-the-line,x\n1,2\n")
    return box


@pytest.mark.parametrize("named", ["../secret.csv", "{tmp}/secret.csv", "link.csv"])
def test_confine_refuses_every_file_outside_the_folder(tmp_path, capsys, named):
    box = _confined_folder(tmp_path)
    (box / "link.csv").symlink_to(tmp_path / "secret.csv")
    named = named.format(tmp=tmp_path)
    recipe = write(box, CONE.replace("max_depth: 15\n", f"max_depth: 15\ncalibration: {named}\n"))
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.tif"), "--confine",
                 str(box)]) == 2
    err = capsys.readouterr().err
    assert f"outside the folder {box} that reading is confined to" in err, err
    assert "hunter2" not in err and err.count("\n") == 1
    assert not (tmp_path / "m.tif").exists()


def test_confine_refuses_imports_outside_and_allows_inside_and_bundled(tmp_path, capsys):
    import trimesh

    box = _confined_folder(tmp_path)
    trimesh.creation.box(extents=(4, 4, 2)).export(tmp_path / "outside.stl")
    trimesh.creation.box(extents=(4, 4, 2)).export(box / "inside.stl")
    shape = "  - {type: mesh, file: NAME, at: [10, 5]}\n"
    text = SMALL + "calibration: illustrative-thick-positive\nshapes:\n" + shape
    outside = write(box, text.replace("NAME", "../outside.stl"), "a.yaml")
    assert main(["render", str(outside), "-o", str(box / "a.tif"), "--confine", str(box)]) == 2
    assert "../outside.stl is outside the folder" in capsys.readouterr().err
    inside = write(box, text.replace("NAME", "inside.stl"), "b.yaml")
    assert main(["render", str(inside), "-o", str(box / "b.tif"), "-q", "--confine",
                 str(box)]) == 0
    assert main(["render", str(outside), "-o", str(box / "a.tif"), "-q"]) == 0  # not confined


def test_a_file_that_is_not_a_calibration_is_quoted_by_a_short_excerpt(tmp_path, capsys):
    box = _confined_folder(tmp_path)
    recipe = write(box, CONE.replace("max_depth: 15\n", "max_depth: 15\ncalibration: "
                                                        "../secret.csv\n"))
    assert render(recipe, tmp_path / "m.tif") == 2
    err = capsys.readouterr().err
    assert "unknown column 'password=hunter2-and-the…'" in err and "rest-of-the-line" not in err


# --------------------------------------------------------- image pixel counts, from the header


def png_header(width: int, height: int) -> bytes:
    """A PNG whose header states ``width`` x ``height`` 8-bit gray pixels, with almost no data
    (a decompression bomb's shape: 100 bytes that would decode to gigabytes)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0,
                                                              0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 64)) + chunk(b"IEND", b""))


@pytest.mark.parametrize("kind, size, message", [
    ("heightmap", 9000, r"the height map .*big.png is 9000 x 9000 px \(81,000,000 values\), "
                        r"more than the 10,000,000 it may have; resample it"),
    ("psf", 100000, r"line 3: psf: file 'big.png' is 100000 x 100000 px \(10,000,000,000 "
                    r"values\), more than the 16,777,216 it may have"),
    ("simulate", 100000, r"image .*big.png is 100000 x 100000 px \(10,000,000,000 values\), "
                         r"more than the 150,000,000 it may have"),
])
def test_image_pixel_counts_are_checked_from_the_header(tmp_path, capsys, kind, size, message):
    (tmp_path / "big.png").write_bytes(png_header(size, size))
    start = time.perf_counter()
    if kind == "simulate":
        argv = ["simulate", str(tmp_path / "big.png"), "--pixel", "1", "-o",
                str(tmp_path / "p.tif")]
    else:
        extra = {"heightmap": "", "psf": "psf: {kind: image, file: big.png, pixel: 1}\n"}[kind]
        shape = ("{type: heightmap, file: big.png, pixel: 1, height: 2, at: [10, 5]}"
                 if kind == "heightmap" else "{type: cone, at: [10, 5], radius: 3, height: 2}")
        recipe = write(tmp_path, SMALL + extra + f"shapes:\n  - {shape}\n")
        argv = ["render", str(recipe), "-o", str(tmp_path / "m.tif")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and err.count("\n") == 1, err
    assert time.perf_counter() - start < 10


def test_correction_without_a_psf_is_refused_before_the_scene_is_built(tmp_path, capsys,
                                                                       monkeypatch):
    from graylitho_cad.geometry.scene import Scene

    def never(*args, **kwargs):
        raise AssertionError("the scene was built before the missing psf was seen")

    monkeypatch.setattr(Scene, "build", never)
    recipe = write(tmp_path, CONE)
    assert render(recipe, tmp_path / "m.tif", "--correct") == 2
    assert "correction needs a psf" in capsys.readouterr().err
    recipe = write(tmp_path, CONE.replace("max_depth: 15\n", "max_depth: 15\ncorrection: true\n"))
    assert render(recipe, tmp_path / "m.tif") == 2
    assert "correction needs a psf" in capsys.readouterr().err


def test_a_scan_is_hashed_from_the_bytes_that_were_parsed(tmp_path, monkeypatch):
    """A scan rewritten while it is parsed: the sha256 in the report is of what was parsed."""
    import hashlib

    import graylitho_cad.measure.readers as readers
    import graylitho_cad.measure.scan as scan

    path = tmp_path / "scan.csv"
    original = b"x,z\n0,0\n1,-1\n2,-2\n"
    path.write_bytes(original)
    real = readers.decode

    def decode_then_rewrite(data):
        path.write_bytes(b"x,z\n0,5\n1,5\n2,5\n")
        return real(data)

    monkeypatch.setattr(readers, "decode", decode_then_rewrite)
    profile = scan.read_profile(path, x_unit="um", z_unit="um")
    assert profile.z.tolist() == [0.0, -1.0, -2.0]
    assert profile.sha256 == hashlib.sha256(original).hexdigest()
