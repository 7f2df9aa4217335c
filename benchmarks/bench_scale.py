"""Speed and scale of graylitho-cad against its targets.

    python benchmarks/bench_scale.py            # the full set (about 5 to 10 min on 2 cores)
    python benchmarks/bench_scale.py --quick    # a small subset (about 1 min)
    python benchmarks/bench_scale.py --sections raster,process --repeat 5

Four sections, each printed as a table of medians over ``--repeat`` runs, with the commands that
produced them and a PASS / FAIL line per target:

1. ``raster``: the project's z-buffer (``raster.rasterize``) against trimesh ray casting with
   embreex on the same triangles and grid (the sinusoid figure, the 8 x 8 lens-array figure's
   concatenated mesh and, in the full set, a 32 x 32 array of 14 µm lenses); their maximum
   difference and the speed ratio (target >= 20x). Needs ``pip install trimesh embreex``;
   skipped with a note when they are missing.
2. ``lenses``: lens arrays of 14 µm lenses (5 µm sag) at 16 µm pitch, 10 to 1000 per side
   (10^2 to 10^6 lenses) on a canvas that just fits them at 0.5 µm: time of each stage, µs per
   lens, ns per pixel and peak RSS, each count in a fresh process.
3. ``canvas``: the same lens array on 2 to 400 Mpx canvases rendered by the CLI
   (``graylitho render ... -q``, a tiled BigTIFF above 64 Mpx) with 1 and 2 workers: wall time,
   ns per pixel, peak RSS (target: ns/pixel within 30% from 2 to 400 Mpx; 20000 x 20000 px in
   at most 60 s on 2 workers with peak RSS at most 1.5 GB).
4. ``process``: the whole ``graylitho render shapes/fig3-sinusoid.yaml`` process warm (caches
   filled; target <= 1.0 s) and cold (empty tessellation and numba caches; target <= 6 s), and
   the start-up of ``graylitho --help`` and ``graylitho shapes`` (target well under 1 s).

Every measurement runs in a fresh subprocess. The tessellation cache ($GRAYLITHO_CACHE) and
numba's cache (NUMBA_CACHE_DIR) point into a temporary folder, filled by an unreported warm-up
run except in the cold measurements; nothing is written to the repository or the user's caches.
Masks go to the temporary folder (``--tmp DIR`` to choose where; 1 GB free is needed for the full
set) and are deleted after each run.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SINUSOID = ROOT / "shapes" / "fig3-sinusoid.yaml"
LENS_FIGURE = ROOT / "shapes" / "fig5-lens-array.yaml"
PITCH, DIAMETER, SAG, PIXEL = 16.0, 14.0, 5.0, 0.5
SECTIONS = ("raster", "lenses", "canvas", "process")

# Sizes of each section, full and quick.
FULL = {"raster": ["sinusoid", "lens-figure", "lens-32x32"], "lenses": [10, 32, 100, 316, 1000],
        "canvas": [2, 8, 32, 100, 400], "workers": [1, 2], "warm": 5, "cold": 3, "raster_repeat": 7}
QUICK = {"raster": ["sinusoid"], "lenses": [10, 32, 100], "canvas": [2, 8, 32],
         "workers": [1, 2], "warm": 3, "cold": 1, "raster_repeat": 2}


def lens_recipe(side_px: int, count: int | None = None) -> str:
    """A square canvas of ``side_px`` pixels holding as many 16 µm-pitch lenses as fit."""
    size = side_px * PIXEL
    count = count or int(size // PITCH)
    return (f"description: {count} x {count} lenses of {DIAMETER:g} µm at {PITCH:g} µm pitch, "
            f"{side_px} x {side_px} px (bench_scale)\n"
            f"canvas: {{size: [{size:g}, {size:g}], pixel: {PIXEL:g}}}\n"
            "max_depth: 15\npolarity: resist\ncalibration: linear\nshapes:\n"
            f"  - {{type: lens_array, at: [{size / 2:g}, {size / 2:g}], "
            f"lens: {{diameter: {DIAMETER:g}, sag: {SAG:g}}}, pitch: {PITCH:g}, "
            f"count: {count}}}\n")


def lens_recipe_for_count(count: int) -> str:
    """``count`` x ``count`` lenses on a canvas of exactly count·16 µm."""
    return lens_recipe(round(count * PITCH / PIXEL), count)


# --------------------------------------------------------------------------------------------
# Measurements that run inside a fresh subprocess (python bench_scale.py --child KIND ARG).

def _peak_mb() -> dict:
    import resource

    return {"self_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "children_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}


def _warm_numba() -> None:
    """Load (or compile) the z-buffer once, so that it is not counted as rasterization."""
    import numpy as np

    from graylitho_cad.design.canvas import Grid
    from graylitho_cad.geometry.scene import IDENTITY, Placement
    from graylitho_cad.library.mesh import TriMesh
    from graylitho_cad.raster.zbuffer import rasterize

    tri = TriMesh(np.array([[0, 0, 1.0], [1, 0, 1], [0, 1, 1]]), np.array([[0, 1, 2]]))
    rasterize([Placement(tri, IDENTITY)], Grid(0, 1, 0.5, 2, 2))


def _case_mesh(case: str):
    """The canvas-frame mesh and grid of a rasterizer comparison case."""
    import numpy as np

    from graylitho_cad.design.recipe import Recipe, load_recipe
    from graylitho_cad.geometry.scene import apply
    from graylitho_cad.library.mesh import TriMesh
    from graylitho_cad.pipeline import prepare

    if case == "sinusoid":
        recipe = load_recipe(SINUSOID)
    elif case == "lens-figure":
        recipe = load_recipe(LENS_FIGURE)
    elif case == "lens-32x32":
        import yaml

        data = yaml.safe_load(lens_recipe_for_count(32))
        recipe = Recipe.create(size=data["canvas"]["size"], pixel=data["canvas"]["pixel"],
                               max_depth=data["max_depth"], shapes=data["shapes"])
    else:
        raise SystemExit(f"unknown case {case}")
    scene = prepare(recipe).scene
    vertices, triangles, offset = [], [], 0
    for placement in scene.placements:
        moved = apply(placement.transforms, placement.mesh.vertices)  # (n, V, 3)
        n, v = moved.shape[:2]
        vertices.append(moved.reshape(-1, 3))
        triangles.append((placement.mesh.triangles[None, :, :] +
                          (offset + v * np.arange(n))[:, None, None]).reshape(-1, 3))
        offset += n * v
    mesh = TriMesh(np.concatenate(vertices), np.concatenate(triangles))
    return mesh, recipe.canvas.grid(), len(scene.placements[0].transforms)


def child_raster(case: str, repeat: int) -> dict:
    """Ours against trimesh + embreex on one case."""
    import numpy as np

    from graylitho_cad.geometry.scene import IDENTITY, Placement
    from graylitho_cad.raster.zbuffer import rasterize

    mesh, grid, instances = _case_mesh(case)
    _warm_numba()
    placed = [Placement(mesh, IDENTITY)]
    start = time.perf_counter()
    ours = rasterize(placed, grid)
    ours_first = time.perf_counter() - start
    ours_times = []
    for _ in range(repeat):
        start = time.perf_counter()
        ours = rasterize(placed, grid)
        ours_times.append(time.perf_counter() - start)

    import trimesh

    start = time.perf_counter()
    tm = trimesh.Trimesh(mesh.vertices, mesh.triangles)
    ctor = time.perf_counter() - start
    intersector = type(tm.ray).__module__ + "." + type(tm.ray).__name__
    xs = grid.x0 + (np.arange(grid.cols) + 0.5) * grid.step
    ys = grid.y_top - (np.arange(grid.rows) + 0.5) * grid.step
    x, y = np.meshgrid(xs, ys)
    above = float(mesh.vertices[:, 2].max()) + 1.0
    origins = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, above)])
    directions = np.broadcast_to(np.array([0.0, 0.0, -1.0]), origins.shape).copy()

    def cast() -> np.ndarray:
        locations, ray_index, _ = tm.ray.intersects_location(origins, directions,
                                                             multiple_hits=False)
        top = np.zeros(x.size)
        np.maximum.at(top, ray_index, locations[:, 2])
        return top.reshape(x.shape)

    start = time.perf_counter()
    theirs = cast()  # builds the embree BVH
    embree_first = time.perf_counter() - start
    embree_times, embree_cpu = [], []
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        theirs = cast()
        embree_times.append(time.perf_counter() - start)
        embree_cpu.append(time.process_time() - cpu)
    diff = np.abs(ours - theirs)
    hit_ours, hit_theirs = ours > 0, theirs > 0
    return {"case": case, "triangles": int(len(mesh.triangles)), "instances": instances,
            "rows": grid.rows, "cols": grid.cols, "ours_first": ours_first,
            "ours": statistics.median(ours_times), "trimesh_ctor": ctor,
            "embree_first": embree_first, "embree": statistics.median(embree_times),
            "embree_cpu": statistics.median(embree_cpu),
            "intersector": intersector, "max_diff": float(diff.max()),
            "n_diff": int((diff > 1e-9).sum()),
            "n_hit_mismatch": int((hit_ours != hit_theirs).sum()),
            "p9999_diff": float(np.percentile(diff, 99.99)), **_peak_mb()}


def child_lenses(count: int, folder: str) -> dict:
    """Stages of one lens array in this process: import, scene, plan, rasterize, mask."""
    times = {}
    start = time.perf_counter()
    import gc

    from graylitho_cad.design.recipe import load_recipe
    from graylitho_cad.pipeline import prepare, render_tiled
    from graylitho_cad.raster.tiles import tile_windows

    _warm_numba()
    times["import"] = time.perf_counter() - start
    path = Path(folder) / f"lenses-{count}.yaml"
    path.write_text(lens_recipe_for_count(count))
    recipe = load_recipe(path)
    prepared = prepare(recipe)
    times["scene"] = prepared.timings["scene"]
    times["plan"] = prepared.timings["plan"]
    rows, cols = recipe.canvas.shape
    start = time.perf_counter()
    top = 0.0
    for window in tile_windows(rows, cols, 1024):
        top = max(top, float(prepared.plan.heights(window).max()))
    times["rasterize"] = time.perf_counter() - start
    raster_peak = _peak_mb()["self_mb"]
    groups = len(prepared.plan.groups)
    del prepared
    gc.collect()
    mask = Path(folder) / f"lenses-{count}.tif"
    start = time.perf_counter()
    render_tiled(recipe, mask, tile=1024, workers=1, force=True)
    times["mask"] = time.perf_counter() - start
    for written in (mask, mask.with_suffix(".json")):
        written.unlink(missing_ok=True)
    return {"count": count, "lenses": count * count, "pixels": rows * cols, "groups": groups,
            "top": top, "times": times, "raster_peak_mb": raster_peak, **_peak_mb()}


def child_measure(command: list[str], env: dict) -> dict:
    """Run ``command``, timing it and sampling the RSS of its whole process tree."""
    import resource

    def tree_rss(root: int) -> int:
        parents = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as handle:
                        fields = handle.read().rsplit(")", 1)[1].split()
                    parents[int(entry)] = (int(fields[1]), int(fields[21]))  # ppid, rss pages
                except (OSError, IndexError, ValueError):
                    pass
        total, todo = 0, [root]
        while todo:
            pid = todo.pop()
            total += parents.get(pid, (0, 0))[1]
            todo.extend(p for p, (ppid, _) in parents.items() if ppid == pid)
        return total * os.sysconf("SC_PAGE_SIZE")

    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    peak = [0]
    done = threading.Event()

    def sample():
        while not done.wait(0.05):
            peak[0] = max(peak[0], tree_rss(process.pid))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, err = process.communicate()
    wall = time.perf_counter() - start
    done.set()
    sampler.join()
    if process.returncode:
        raise SystemExit(f"{shlex.join(command)} failed ({process.returncode}):\n"
                         f"{err.decode()[-2000:]}")
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"wall": wall, "children_mb": children.ru_maxrss / 1024,
            "tree_mb": peak[0] / 2**20, "cpu": children.ru_utime + children.ru_stime}


# --------------------------------------------------------------------------------------------
# The parent: runs children and prints tables.

def run_child(*args: str, env: dict) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *args], check=False,
                         capture_output=True, text=True, cwd=ROOT, env=env)
    if out.returncode:
        raise SystemExit(f"child {args} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(command: list[str], env: dict) -> dict:
    """Wall time and peak RSS of ``command`` run by a fresh measuring process."""
    return run_child("measure", json.dumps(command), env=env)


def median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def env_with(base: Path, **extra: str) -> dict:
    env = dict(os.environ)
    env.update({"GRAYLITHO_CACHE": str(base / "graylitho-cache"),
                "NUMBA_CACHE_DIR": str(base / "numba-cache")})
    env.update(extra)
    return env


def section_raster(cfg: dict, repeat: int, env: dict) -> None:
    repeat = max(repeat, cfg["raster_repeat"])  # calls are cheap; casts vary a lot run to run
    print("\n== 1. rasterizer vs trimesh + embreex, same triangles and grid ==")
    try:
        subprocess.run([sys.executable, "-c", "import trimesh, embreex"], check=True,
                       capture_output=True)
    except subprocess.CalledProcessError:
        print("skipped: pip install trimesh embreex (comparison only, not a dependency)")
        return
    print("ours:   raster.rasterize([Placement(mesh, IDENTITY)], canvas.grid()) after a warm-up "
          "call (numba compile/load excluded)\n"
          "theirs: trimesh.Trimesh(vertices, faces).ray.intersects_location(origins, -z, "
          "multiple_hits=False), rays from above at every pixel centre, max z per pixel\n"
          f"        (mesh = the recipe's placements concatenated in canvas coordinates; "
          f"medians of {repeat} calls in one fresh process per case)")
    print(f"{'case':12s}{'Mtri':>6s}{'grid':>11s}{'ours s':>8s}{'1st':>7s}{'ctor s':>8s}"
          f"{'BVH+cast':>9s}{'cast s':>8s}{'cpu s':>7s}{'ratio':>7s}{'ratio1':>7s}"
          f"{'max|dz| um':>12s}"
          f"{'px>1e-9':>8s}")
    ratios = []
    for case in cfg["raster"]:
        r = run_child("raster", case, str(repeat), env=env)
        ratio = r["embree"] / r["ours"]
        ratio_first = (r["trimesh_ctor"] + r["embree_first"]) / r["ours"]
        ratios.append(ratio)
        print(f"{case:12s}{r['triangles'] / 1e6:6.2f}{r['cols']:>6d}x{r['rows']:<4d}"
              f"{r['ours']:8.3f}{r['ours_first']:7.3f}{r['trimesh_ctor']:8.2f}"
              f"{r['embree_first']:9.2f}{r['embree']:8.3f}{r['embree_cpu']:7.2f}{ratio:7.1f}{ratio_first:7.0f}"
              f"{r['max_diff']:12.2e}{r['n_diff']:8d}", flush=True)
        if r["intersector"] != "trimesh.ray.ray_pyembree.RayMeshIntersector":
            print(f"  WARNING: trimesh used {r['intersector']}, not embree")
        if r["n_hit_mismatch"]:
            print(f"  {r['n_hit_mismatch']} pixels hit by one method only")
    print("ratio = trimesh warm cast / ours; ratio1 = (Trimesh() + first cast, which builds the "
          "BVH) / ours; 1st = our first call on this mesh;\n"
          "cpu s = process CPU time of one warm cast (> cast s: embree used several threads; "
          "ours is single-threaded)")
    print(f"target rasterizer >= 20x faster than trimesh+embree (warm casts): "
          f"min ratio {min(ratios):.1f}x  {verdict(min(ratios) >= 20)}")


def section_lenses(cfg: dict, repeat: int, env: dict, tmp: Path) -> None:
    print("\n== 2. scaling in lens count (14 µm lenses, 16 µm pitch, canvas count·16 µm at "
          "0.5 µm) ==")
    print(f"per count, {repeat} fresh processes: python benchmarks/bench_scale.py --child "
          "lenses COUNT TMP, which times\n"
          "  import (+numba load), prepare(recipe) [scene, plan], plan.heights() over every "
          "1024 px tile serially [rasterize],\n"
          "  then render_tiled(recipe, mask.tif, tile=1024, workers=1) [mask: the whole render "
          "again, to a tiled BigTIFF]")
    run_child("lenses", "10", str(tmp), env=env)  # fill the tessellation and numba caches
    stages = ("import", "scene", "plan", "rasterize", "mask")
    print(f"{'lenses':>9s}{'Mpx':>8s}" + "".join(f"{s:>10s}" for s in stages) +
          f"{'us/lens':>9s}{'ns/px':>7s}{'mask ns/px':>11s}{'peak MB':>9s}{'raster MB':>10s}")
    rows = []
    for count in cfg["lenses"]:
        runs = [run_child("lenses", str(count), str(tmp), env=env) for _ in range(repeat)]
        med = {s: statistics.median(r["times"][s] for r in runs) for s in stages}
        lenses, pixels = runs[0]["lenses"], runs[0]["pixels"]
        per_lens = (med["scene"] + med["plan"]) / lenses * 1e6
        ns_px = med["rasterize"] / pixels * 1e9
        mask_ns = med["mask"] / pixels * 1e9
        peak = median(runs, "self_mb")
        rows.append((lenses, ns_px, mask_ns))
        print(f"{lenses:9d}{pixels / 1e6:8.1f}" + "".join(f"{med[s]:10.3f}" for s in stages) +
              f"{per_lens:9.2f}{ns_px:7.2f}{mask_ns:11.2f}{peak:9.0f}"
              f"{median(runs, 'raster_peak_mb'):10.0f}", flush=True)
    print("us/lens = (scene + plan) / lenses; ns/px = rasterize / pixels; mask ns/px = mask / "
          "pixels; peak MB = ru_maxrss of the process (raster MB: before the mask pass)")
    spread = max(r[1] for r in rows) / min(r[1] for r in rows)
    print(f"rasterize ns/px max/min over lens counts: {spread:.2f}")


def section_canvas(cfg: dict, repeat: int, env: dict, tmp: Path) -> None:
    print("\n== 3. scaling in canvas (lens array, 16 µm pitch, 14 µm lenses, 0.5 µm pixels), "
          "whole CLI process ==")
    sizes = {mpx: round((mpx * 1e6) ** 0.5) for mpx in cfg["canvas"]}
    sizes = {mpx: side + side % 2 for mpx, side in sizes.items()}  # whole µm canvas
    recipes = {}
    for mpx, side in sizes.items():
        recipes[mpx] = tmp / f"canvas-{mpx}mpx.yaml"
        recipes[mpx].write_text(lens_recipe(side))
    recipes[0] = tmp / "canvas-baseline.yaml"
    recipes[0].write_text(lens_recipe(32))  # one lens on 32 x 32 px: the fixed cost
    exe = str(Path(sys.executable).with_name("graylitho"))
    mask = tmp / "canvas.tif"

    def command(mpx, workers):
        return [exe, "render", str(recipes[mpx]), "-o", str(mask), "-q", "--force",
                "--workers", str(workers)]

    print(f"command: GRAYLITHO_CACHE={env['GRAYLITHO_CACHE']} NUMBA_CACHE_DIR="
          f"{env['NUMBA_CACHE_DIR']} \\\n  {shlex.join(command(max(sizes), 2))}  (per size and "
          f"--workers N; {repeat} runs each, medians; recipes: {tmp}/canvas-*.yaml)")
    measure(command(0, 1), env)  # fill the caches
    print(f"{'canvas':>8s}{'px side':>9s}{'lenses':>8s}{'layout':>8s}{'workers':>8s}{'wall s':>8s}"
          f"{'cpu s':>7s}{'ns/px':>7s}{'net ns/px':>10s}{'maxrss MB':>10s}{'tree MB':>9s}")
    results = {}
    for workers in cfg["workers"]:
        base = [measure(command(0, workers), env) for _ in range(repeat)]
        fixed = median(base, "wall")
        print(f"{'baseline':>8s}{32:9d}{1:8d}{'strips':>8s}{workers:8d}{fixed:8.3f}"
              f"{median(base, 'cpu'):7.2f}{'':7s}{'':10s}{median(base, 'children_mb'):10.0f}"
              f"{median(base, 'tree_mb'):9.0f}", flush=True)
        for mpx, side in sizes.items():
            runs = [measure(command(mpx, workers), env) for _ in range(repeat)]
            for written in (mask, mask.with_suffix(".json")):
                written.unlink(missing_ok=True)
            wall, pixels = median(runs, "wall"), side * side
            count = int(side * PIXEL // PITCH)
            results[mpx, workers] = r = {"wall": wall, "ns": wall / pixels * 1e9,
                                         "net": (wall - fixed) / pixels * 1e9,
                                         "maxrss": median(runs, "children_mb"),
                                         "tree": median(runs, "tree_mb")}
            layout = "tiled" if pixels > 64_000_000 else "strips"
            print(f"{mpx:>5d}Mpx{side:9d}{count * count:8d}{layout:>8s}{workers:8d}{wall:8.2f}"
                  f"{median(runs, 'cpu'):7.2f}{r['ns']:7.1f}{r['net']:10.1f}{r['maxrss']:10.0f}"
                  f"{r['tree']:9.0f}", flush=True)
    print("ns/px = wall / pixels; net ns/px = (wall - baseline wall) / pixels; maxrss = "
          "largest ru_maxrss of one process of the tree (RUSAGE_CHILDREN);\n"
          "tree MB = peak of the summed RSS of the CLI and its workers, sampled every 50 ms; "
          "cpu s = user + system of the tree")
    lo, hi = min(cfg["canvas"]), max(cfg["canvas"])
    for workers in cfg["workers"]:
        ns = [results[m, workers]["ns"] for m in cfg["canvas"]]
        net = [results[m, workers]["net"] for m in cfg["canvas"]]
        print(f"workers {workers}: ns/px max/min {lo}..{hi} Mpx = {max(ns) / min(ns):.2f} "
              f"(net {max(net) / min(net):.2f}); target <= 1.30  "
              f"{verdict(max(ns) / min(ns) <= 1.3)}")
    if (400, 2) in results:
        r = results[400, 2]
        print(f"20000 x 20000 px on 2 workers: {r['wall']:.1f} s (target <= 60 s) "
              f"{verdict(r['wall'] <= 60)}; peak RSS {r['tree']:.0f} MB summed over the tree, "
              f"{r['maxrss']:.0f} MB largest process (target <= 1536 MB) "
              f"{verdict(r['tree'] <= 1536)}")
        if (400, 1) in results:
            print(f"speed-up of 2 workers over 1 at 400 Mpx: "
                  f"{results[400, 1]['wall'] / r['wall']:.2f}x")


def section_process(cfg: dict, env: dict, tmp: Path) -> None:
    print("\n== 4. whole process: graylitho render shapes/fig3-sinusoid.yaml, start-up ==")
    exe = str(Path(sys.executable).with_name("graylitho"))
    mask = tmp / "sinusoid.tif"
    render = [exe, "render", str(SINUSOID), "-o", str(mask), "-q", "--force"]
    print(f"warm: GRAYLITHO_CACHE={env['GRAYLITHO_CACHE']} NUMBA_CACHE_DIR="
          f"{env['NUMBA_CACHE_DIR']} {shlex.join(render)}  (after one unreported run)")
    print(f"cold: the same with GRAYLITHO_CACHE and NUMBA_CACHE_DIR set to new empty folders "
          f"under {tmp}")
    measure(render, env)
    warm = [measure(render, env) for _ in range(cfg["warm"])]
    cold = []
    for k in range(cfg["cold"]):
        empty = tmp / f"cold-{k}"
        cold_env = env_with(empty)
        cold.append(measure(render, cold_env))
        shutil.rmtree(empty, ignore_errors=True)
    startup = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "graylitho --help": [exe, "--help"],
        "graylitho shapes": [exe, "shapes"],
        "graylitho shapes lens": [exe, "shapes", "lens"],
    }
    print(f"{'command':34s}{'runs':>5s}{'median s':>10s}{'min s':>8s}{'max s':>8s}"
          f"{'maxrss MB':>10s}  target")
    rows = [("render sinusoid, warm caches", warm, 1.0), ("render sinusoid, cold caches", cold,
                                                          6.0)]
    for name, command in startup.items():
        rows.append((name, [measure(command, env) for _ in range(cfg["warm"])],
                     None if name.startswith("python") else 0.5))
    verdicts = []
    for name, runs, target in rows:
        walls = [r["wall"] for r in runs]
        med = statistics.median(walls)
        mark = ""
        if target is not None:
            mark = f"<= {target:g} s {verdict(med <= target)}"
            verdicts.append((name, med, target))
        print(f"{name:34s}{len(runs):5d}{med:10.3f}{min(walls):8.3f}{max(walls):8.3f}"
              f"{median(runs, 'children_mb'):10.0f}  {mark}", flush=True)
    print("(start-up target 'well under 1 s' is judged here as <= 0.5 s)")
    for written in (mask, mask.with_suffix(".json")):
        written.unlink(missing_ok=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small subset (about 1 min)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement (median)")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help=f"comma-separated subset of {','.join(SECTIONS)}")
    parser.add_argument("--tmp", help="folder for caches and masks (default: a new temp dir)")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        kind, *rest = args.child
        if kind == "raster":
            result = child_raster(rest[0], int(rest[1]))
        elif kind == "lenses":
            result = child_lenses(int(rest[0]), rest[1])
        else:
            result = child_measure(json.loads(rest[0]), dict(os.environ))
        print(json.dumps(result))
        return
    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        parser.error(f"unknown sections {sorted(unknown)}")
    cfg = QUICK if args.quick else FULL
    repeat = 2 if args.quick and args.repeat == 3 else args.repeat
    tmp = Path(tempfile.mkdtemp(prefix="bench-scale-", dir=args.tmp))
    env = env_with(tmp)
    started = time.perf_counter()
    import platform

    git = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                         capture_output=True, text=True).stdout.strip() or "unknown"
    print(f"bench_scale ({'quick' if args.quick else 'full'}), tree {git}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, {platform.machine()}; medians of {repeat} runs "
          f"unless stated; scratch {tmp}")
    try:
        for section in sections:
            print(f"\n[load average before section {section}: "
                  f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}]")
            if section == "raster":
                section_raster(cfg, repeat, env)
            elif section == "lenses":
                section_lenses(cfg, repeat, env, tmp)
            elif section == "canvas":
                section_canvas(cfg, repeat, env, tmp)
            else:
                section_process(cfg, env, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\ntotal {time.perf_counter() - started:.0f} s; load average at the end "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
