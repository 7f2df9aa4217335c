"""Side by side: a cold `graylitho render` process against the published Blender workflow.

    python benchmarks/bench_blender.py --blender-python VENV/bin/python [--repeat 3]
                                       [--cases sinusoid,h220,h5600] [--tree SRC]
                                       [--empty-caches] [--instancing nodes|objects]
                                       [--emission-sampling none|auto] [--keep DIR]
                                       [--settings tuned|paper]

The Blender workflow is the one of the Blender paper (Figure 3g): a 3D model of the part, shaded
by its Z coordinate through the calibration curve, seen from straight above by an orthographic
camera over the 960 x 540 µm working area and rendered to a 1920 x 1080 px, 8-bit grayscale,
uncompressed TIFF. Each Blender run is one process of the ``bpy`` module (Blender 4.2 as a
Python wheel, in a virtual environment of its own: ``--blender-python`` is that environment's
python) running a scene script this benchmark writes: start-up, scene build, render and TIFF
written are all timed, as ``graylitho render RECIPE -o m.tif -q --force`` is (the source tree
on ``PYTHONPATH``, compiled to bytecode first as ``pip install`` leaves a package; see
``source_trees.py``). Both start from an empty state the same way every run: the scene from
Blender's factory settings, graylitho from its caches as a user has them after one render (one
unreported run of each first; ``--empty-caches`` gives every graylitho run empty tessellation
and numba caches instead).

The scene, 1 Blender unit = 1 µm:

- material: Geometry/Position -> Separate XYZ -> Map Range (0..max_depth to 0..1, clamped) ->
  ColorRamp (linear) -> Emission (strength 1). The ramp is the inverted, normalised contrast
  curve of the recipe's calibration (the bundled ``illustrative-thick-positive``): the level
  table of ``graylitho_cad``'s calibration, inverted by interpolation over depth and sampled into
  Blender's 32 stops (depth 0 -> gray 0, the first level that removes material at half its
  depth, then every max_depth / 30). Stop values are scene-linear: gray / 255 through the sRGB
  decoding, so that the "Standard" view transform writes level ``gray`` to the file.
- colour management reset: display sRGB, view transform "Standard" (Blender 4.2 defaults to
  AgX), no look, exposure 0, gamma 1, and no dither (Blender dithers 8-bit output by default);
- the working area: a plane at z = 0 over 0..960 x 0..540 µm with the same material, on a black
  world;
- orthographic camera at the canvas centre looking down -z, ``ortho_scale`` = the canvas width;
- the sinusoid (``shapes/fig3-sinusoid.yaml``, read for its footprint, period, amplitude and
  offset): a grid subdivided at the mask's pixel (0.5 µm: 501 x 501 vertices, 250 000 quads),
  each vertex displaced by the closed form (the mesh filled from numpy arrays, the fastest way
  bpy offers);
- hemispheres: one UV sphere (64 segments, 32 rings) cut at z = 0, instanced at the array's
  centres, not joined: by default with geometry nodes (Grid -> Instance on Points of the
  hemisphere, not realized), or with ``--instancing objects`` as linked duplicates (one object
  each, all sharing the mesh), which Cycles syncs object by object: about 4x slower for 5600.

Renderer: Cycles on the CPU, 1 sample a pixel, no denoising, no adaptive sampling, no bounces, a
box pixel filter 0.01 px wide (the one sample falls at the pixel centre, as graylitho samples),
and the material's emission sampling off (it is seen by the camera and lights nothing: with
Blender's default, ``--emission-sampling auto``, Cycles makes every emissive triangle a light
and builds a light tree over them, which took the sinusoid from about 3 s to 7 s on a busy
machine). That gives a clean, noise-free emission image. Eevee is not used: it needs an OpenGL
context, and headless it fails (``EGL_BAD_MATCH``). Workbench is not used: it does not evaluate
shader nodes, so it cannot show the emission colour the ramp gives. With ``--settings paper``
only what the paper sets is set (colour management, size, format, camera, the ramp) and Cycles
keeps Blender's own defaults: up to 4096 adaptive samples, denoising, a 1.5 px Blackman-Harris
filter, 12 bounces and emission sampling auto (unless ``--emission-sampling none``). That is the
workflow as published, run with Cycles since Eevee cannot run here.

Cases, each over a 1920 x 1080 px frame (960 x 540 µm at 0.5 µm), mold polarity (depth =
height, 0 to 15 µm), calibration ``illustrative-thick-positive``:

- ``sinusoid``: ``shapes/fig3-sinusoid.yaml``;
- ``h220``: 20 x 11 hemispheres of 15 µm radius at 48 µm pitch;
- ``h5600``: 80 x 70 hemispheres of 3.5 µm radius at 12 x 7.5 µm pitch.

First the start-up alone is timed (median): a process that imports bpy and resets it to the
factory settings, ``python -c pass``, and the floor of any render process: one that imports
numpy, pydantic, PyYAML and tifffile and validates one pydantic model (:data:`FLOOR`). The
summary sets that floor beside the budget the target leaves (Blender's time / 5). Then the runs
alternate (Blender, graylitho) so that both see the same load; the load average is printed
before and after each case. Printed per case: every run (Blender's split into start-up and scene
build, and render and write, as its script measured them), the medians and the ratio Blender /
graylitho with PASS when >= 5 (the target); then the check of the TIFFs: the Blender file must
be 1920 x 1080, 8-bit, one sample a pixel, uncompressed; its mean gray beside graylitho's
mask's, and the share of pixels at the same level and within one level (a sanity check that both
show the same part; they need not be equal).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import tifffile
import yaml
from source_trees import compiled

ROOT = Path(__file__).resolve().parent.parent
TARGET = 5.0

H220 = """\
description: 220 hemispheres of 15 µm radius (20 x 11 at 48 µm pitch) in a 1920 x 1080 px frame
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
shapes:
  - type: array
    at: [480, 270]
    of: {type: hemisphere, radius: 15}
    pitch: [48, 48]
    count: [20, 11]
"""

H5600 = """\
description: 5600 hemispheres of 3.5 µm radius (80 x 70 at 12 x 7.5 µm pitch) in a 1920 x 1080 px
  frame
canvas: {size: [960, 540], pixel: 0.5}
max_depth: 15
polarity: mold
calibration: illustrative-thick-positive
shapes:
  - type: array
    at: [480, 270]
    of: {type: hemisphere, radius: 3.5}
    pitch: [12, 7.5]
    count: [80, 70]
"""

# The scene script, run by the bpy environment's python with one JSON argument after "--".
SCENE = r'''
import json
import math
import sys
import time

T0 = time.perf_counter()
import bpy  # noqa: E402
import bmesh  # noqa: E402  (needs bpy first)
import numpy as np  # noqa: E402

job = json.loads(sys.argv[sys.argv.index("--") + 1])
W, H, PIXEL, D = job["width"], job["height"], job["pixel"], job["max_depth"]

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene

# Colour management reset: no AgX or filmic, no look, no exposure, no dither.
scene.display_settings.display_device = "sRGB"
scene.view_settings.view_transform = "Standard"
scene.view_settings.look = "None"
scene.view_settings.exposure = 0.0
scene.view_settings.gamma = 1.0
scene.render.dither_intensity = 0.0

scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
if job["settings"] == "tuned":  # one sample at the pixel centre, emission only
    scene.cycles.samples = 1
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
scene.render.film_transparent = False
world = bpy.data.worlds.new("black")
world.color = (0.0, 0.0, 0.0)
scene.world = world

# Output: 1920 x 1080 px, 8-bit grayscale, uncompressed TIFF.
scene.render.resolution_x = round(W / PIXEL)
scene.render.resolution_y = round(H / PIXEL)
scene.render.resolution_percentage = 100
scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
out = scene.render.image_settings
out.file_format = "TIFF"
out.color_mode = "BW"
out.color_depth = "8"
out.tiff_codec = "NONE"
scene.render.filepath = job["output"]
scene.render.use_file_extension = False

# Orthographic camera straight down over the working area (1 Blender unit = 1 µm).
lens = bpy.data.cameras.new("top")
lens.type = "ORTHO"
lens.sensor_fit = "HORIZONTAL"
lens.ortho_scale = W
lens.clip_start = 1.0
lens.clip_end = 10.0 * D + 100.0
camera = bpy.data.objects.new("top", lens)
camera.location = (W / 2, H / 2, 2.0 * D + 10.0)
scene.collection.objects.link(camera)
scene.camera = camera

# Height to gray: Position -> Separate XYZ -> Map Range 0..D -> ColorRamp -> Emission.
mat = bpy.data.materials.new("height")
mat.use_nodes = True
mat.cycles.emission_sampling = job["emission_sampling"]  # NONE: seen, lights nothing
nodes, links = mat.node_tree.nodes, mat.node_tree.links
nodes.clear()
geometry = nodes.new("ShaderNodeNewGeometry")
xyz = nodes.new("ShaderNodeSeparateXYZ")
span = nodes.new("ShaderNodeMapRange")
span.inputs["From Min"].default_value = 0.0
span.inputs["From Max"].default_value = D
span.inputs["To Min"].default_value = 0.0
span.inputs["To Max"].default_value = 1.0
span.clamp = True
ramp = nodes.new("ShaderNodeValToRGB")
ramp.color_ramp.interpolation = "LINEAR"
stops = job["ramp"]  # [[position 0..1, scene-linear value], ...]
elements = ramp.color_ramp.elements
while len(elements) > 1:
    elements.remove(elements[-1])
elements[0].position = stops[0][0]
elements[0].color = (stops[0][1],) * 3 + (1.0,)
for position, value in stops[1:]:
    elements.new(position).color = (value,) * 3 + (1.0,)
emission = nodes.new("ShaderNodeEmission")
emission.inputs["Strength"].default_value = 1.0
output = nodes.new("ShaderNodeOutputMaterial")
links.new(geometry.outputs["Position"], xyz.inputs["Vector"])
links.new(xyz.outputs["Z"], span.inputs["Value"])
links.new(span.outputs["Result"], ramp.inputs["Fac"])
links.new(ramp.outputs["Color"], emission.inputs["Color"])
links.new(emission.outputs["Emission"], output.inputs["Surface"])


def add(name, mesh, location=(0.0, 0.0, 0.0)):
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    scene.collection.objects.link(obj)
    return obj


def finish(bm, name):
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.append(mat)
    return mesh


# The planar working area at z = 0.
bm = bmesh.new()
bm.faces.new([bm.verts.new(v) for v in ((0, 0, 0), (W, 0, 0), (W, H, 0), (0, H, 0))])
add("working area", finish(bm, "working area"))

if job["case"] == "sinusoid":
    # A grid of quads with a vertex at every pixel pitch, displaced by the closed form.
    s = job["sinusoid"]
    (cx, cy), (sx, sy), (px, py) = s["at"], s["size"], s["period"]
    nx, ny = round(sx / PIXEL), round(sy / PIXEL)
    u, v = np.meshgrid(np.linspace(0, sx, nx + 1), np.linspace(0, sy, ny + 1))
    u, v = u.ravel(), v.ravel()  # from the footprint's -x, -y corner
    wave_u = np.sin(2 * math.pi * u / px) if px else 1.0
    wave_v = np.sin(2 * math.pi * v / py) if py else 1.0
    co = np.stack([cx - sx / 2 + u, cy - sy / 2 + v,
                   s["offset"] + s["amplitude"] * wave_u * wave_v], axis=1)
    corner = (np.arange(nx)[None, :] + (nx + 1) * np.arange(ny)[:, None]).ravel()
    quads = np.stack([corner, corner + 1, corner + nx + 2, corner + nx + 1], axis=1)
    mesh = bpy.data.meshes.new("sinusoid")
    mesh.vertices.add(len(co))
    mesh.vertices.foreach_set("co", co.ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.ravel().astype(np.int32))
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    mesh.update()
    mesh.materials.append(mat)
    add("sinusoid", mesh)
else:
    h = job["hemispheres"]
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=64, v_segments=32, radius=h["radius"])
    bmesh.ops.delete(bm, geom=[v for v in bm.verts if v.co.z < -1e-6 * h["radius"]],
                     context="VERTS")
    mesh = finish(bm, "hemisphere")
    (cx, cy), (px, py), (nx, ny) = h["at"], h["pitch"], h["count"]
    x0, y0 = cx - (nx - 1) * px / 2, cy - (ny - 1) * py / 2
    if job["instancing"] == "objects":  # linked duplicates: one object each, one mesh
        for j in range(ny):
            for i in range(nx):
                add(f"hemisphere {i} {j}", mesh, (x0 + i * px, y0 + j * py, 0.0))
    else:  # geometry nodes: Grid -> Instance on Points of the hemisphere, not realized
        unit = bpy.data.objects.new("hemisphere", mesh)
        tree = bpy.data.node_groups.new("array", "GeometryNodeTree")
        tree.interface.new_socket(name="Geometry", in_out="OUTPUT",
                                  socket_type="NodeSocketGeometry")
        grid = tree.nodes.new("GeometryNodeMeshGrid")
        grid.inputs["Size X"].default_value = (nx - 1) * px
        grid.inputs["Size Y"].default_value = (ny - 1) * py
        grid.inputs["Vertices X"].default_value = nx
        grid.inputs["Vertices Y"].default_value = ny
        info = tree.nodes.new("GeometryNodeObjectInfo")
        info.inputs["Object"].default_value = unit
        place = tree.nodes.new("GeometryNodeInstanceOnPoints")
        result = tree.nodes.new("NodeGroupOutput")
        tree.links.new(grid.outputs["Mesh"], place.inputs["Points"])
        tree.links.new(info.outputs["Geometry"], place.inputs["Instance"])
        tree.links.new(place.outputs["Instances"], result.inputs["Geometry"])
        carrier = add("array", bpy.data.meshes.new("array"), (cx, cy, 0.0))
        carrier.modifiers.new("array", "NODES").node_group = tree

T1 = time.perf_counter()
bpy.ops.render.render(write_still=True)
T2 = time.perf_counter()
print(f"SCENE {T1 - T0:.4f} RENDER {T2 - T1:.4f}", file=sys.stderr)
'''

HOWTO = """\
The Blender side needs Blender's Python module `bpy` in a virtual environment of its own
(bpy 4.2 is built for Python 3.11; keep it out of the package's environment, whose numpy it
would replace):

    python3.11 -m venv ~/venv-bpy
    ~/venv-bpy/bin/pip install bpy==4.2.0       # ~520 MB

then run  python benchmarks/bench_blender.py --blender-python ~/venv-bpy/bin/python"""


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def srgb_to_linear(value: np.ndarray) -> np.ndarray:
    """The sRGB decoding (IEC 61966-2-1): the scene-linear value "Standard" writes as ``value``."""
    return np.where(value <= 0.04045, value / 12.92, ((value + 0.055) / 1.055) ** 2.4)


def ramp_stops(recipe: dict, base_dir: Path) -> list[list[float]]:
    """The ColorRamp: (position = depth / max_depth, scene-linear gray / g_max), 32 stops."""
    from graylitho_cad.exposure.calibration.calibrations import load_calibration

    depth_max = float(recipe["max_depth"])
    calibration = load_calibration(recipe["calibration"], max_depth=depth_max,
                                   base_dir=base_dir)
    gray, depth = calibration.developed_table()
    first = int(np.argmax(depth > 0))  # the first level that removes material
    rising = np.concatenate([[True], np.diff(depth[first:]) > 0])
    level_depth, level = depth[first:][rising], gray[first:][rising].astype(float)
    if level_depth[-1] < depth_max:
        raise SystemExit(f"calibration {recipe['calibration']!r} does not reach "
                         f"{depth_max} µm")
    at = np.concatenate([[0.0, level_depth[0] / 2], np.linspace(0, depth_max, 31)[1:]])
    levels = np.concatenate([[0.0], np.interp(at[1:], level_depth, level)])
    value = srgb_to_linear(levels / calibration.g_max)
    return [[float(p), float(v)] for p, v in zip(at / depth_max, value)]


def cases(folder: Path) -> dict[str, Path]:
    (folder / "h220.yaml").write_text(H220)
    (folder / "h5600.yaml").write_text(H5600)
    return {"sinusoid": ROOT / "shapes" / "fig3-sinusoid.yaml", "h220": folder / "h220.yaml",
            "h5600": folder / "h5600.yaml"}


def blender_job(recipe_path: Path, output: Path, instancing: str = "nodes",
                emission_sampling: str = "none", settings: str = "tuned") -> dict:
    """The Blender scene of a recipe (a sinusoid, or an array of hemispheres)."""
    recipe = yaml.safe_load(recipe_path.read_text())
    (width, height), pixel = recipe["canvas"]["size"], recipe["canvas"]["pixel"]
    if recipe.get("polarity") != "mold":
        raise SystemExit(f"{recipe_path.name}: the Blender scene models mold polarity only")
    job = {"width": width, "height": height, "pixel": pixel, "max_depth": recipe["max_depth"],
           "output": str(output), "ramp": ramp_stops(recipe, recipe_path.parent),
           "instancing": instancing, "emission_sampling": emission_sampling.upper(),
           "settings": settings}
    (shape,) = recipe["shapes"]
    if shape["type"] == "sinusoid":
        job["case"] = "sinusoid"
        job["sinusoid"] = {"at": shape["at"], "size": shape["size"], "period": shape["period"],
                           "amplitude": shape["amplitude"],
                           "offset": shape.get("offset", shape["amplitude"])}
    elif shape["type"] == "array" and shape["of"]["type"] == "hemisphere":
        job["case"] = "hemispheres"
        job["hemispheres"] = {"at": shape["at"], "radius": shape["of"]["radius"],
                              "pitch": shape["pitch"], "count": shape["count"]}
    else:
        raise SystemExit(f"{recipe_path.name}: no Blender scene for a {shape['type']}")
    return job


def run_blender(python: str, script: Path, job: dict) -> tuple[float, float, float]:
    """Whole process, s; and the scene build (start-up included) and render + write it timed."""
    output = Path(job["output"])
    output.unlink(missing_ok=True)
    start = time.perf_counter()
    done = subprocess.run([python, str(script), "--", json.dumps(job)], capture_output=True,
                          text=True, cwd=output.parent)
    elapsed = time.perf_counter() - start
    timed = [line.split() for line in done.stderr.splitlines() if line.startswith("SCENE ")]
    if done.returncode != 0 or not timed or not output.exists():
        raise SystemExit(f"Blender render of {job['case']} failed:\n{done.stderr[-2000:]}")
    return elapsed, float(timed[-1][1]), float(timed[-1][3])


def run_graylitho(tree: Path, recipe: Path, output: Path, empty: bool) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    with tempfile.TemporaryDirectory() as caches:
        if empty:
            env["GRAYLITHO_CACHE"] = str(Path(caches) / "tessellation")
            env["NUMBA_CACHE_DIR"] = str(Path(caches) / "numba")
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "graylitho_cad.cli", "render", str(recipe),
                               "-o", str(output), "-q", "--force"], env=env,
                              capture_output=True, text=True, cwd=output.parent)
        elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"graylitho render of {recipe.name} failed: {done.stderr.strip()}")
    return elapsed


#: The least a render process does before its own work: import the libraries every render needs
#: (numpy, pydantic, PyYAML, tifffile) and validate a first pydantic model.
FLOOR = """\
import numpy, pydantic, tifffile, yaml
class Canvas(pydantic.BaseModel):
    size: tuple[float, float]
    pixel: float
Canvas.model_validate(yaml.safe_load("{size: [960, 540], pixel: 0.5}"))
"""
FLOOR_NAME = "python importing numpy, pydantic, PyYAML, tifffile and validating one model"


def start_up(python: str, repeat: int) -> tuple[str, float]:
    """Median seconds of the empty processes: bpy imported and reset, plain python, and the
    floor of a render process (:data:`FLOOR`); and that floor."""
    commands = {"Blender (import bpy, factory settings)":
                [python, "-c", "import bpy; bpy.ops.wm.read_factory_settings(use_empty=True)"],
                "python -c pass": [sys.executable, "-c", "pass"],
                FLOOR_NAME: [sys.executable, "-c", FLOOR]}
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeat):
        for name, command in commands.items():
            start = time.perf_counter()
            subprocess.run(command, capture_output=True, check=True)
            times[name].append(time.perf_counter() - start)
    medians = {name: statistics.median(t) for name, t in times.items()}
    return ", ".join(f"{name} {m:.2f} s" for name, m in medians.items()), medians[FLOOR_NAME]


def check(blender: Path, mask: Path) -> str:
    with tifffile.TiffFile(blender) as tif:
        page = tif.pages[0]
        shape, dtype = page.shape, page.dtype
        layout = (f"{page.imagewidth} x {page.imagelength} px, {page.bitspersample}-bit, "
                  f"{page.samplesperpixel} sample/px, compression {page.compression.name}")
        ok = (page.imagewidth, page.imagelength, page.bitspersample, page.samplesperpixel,
              page.compression) == (1920, 1080, 8, 1, tifffile.COMPRESSION.NONE)
        theirs = page.asarray().astype(np.int64)
    ours = tifffile.imread(mask).astype(np.int64)
    lines = [f"  Blender TIFF {layout} {'OK' if ok else 'NOT the expected 1920 x 1080 8-bit'}"]
    if theirs.shape != ours.shape:
        return "\n".join(lines + [f"  shapes differ: Blender {shape} {dtype}, graylitho "
                                  f"{ours.shape}"])
    diff = np.abs(theirs - ours)
    lines.append(f"  mean gray: Blender {theirs.mean():.3f}, graylitho {ours.mean():.3f}; "
                 f"pixels at the same level {100 * np.mean(diff == 0):.2f} %, within one "
                 f"level {100 * np.mean(diff <= 1):.2f} %, largest difference {diff.max()}")
    return "\n".join(lines)


def blender_python(path: str | None) -> str:
    if not path:
        raise SystemExit(f"--blender-python is missing.\n\n{HOWTO}")
    try:
        done = subprocess.run([path, "-c", "import bpy; print(bpy.app.version_string)"],
                              capture_output=True, text=True)
    except OSError as error:
        raise SystemExit(f"{path}: {error.strerror}.\n\n{HOWTO}") from None
    if done.returncode != 0:
        raise SystemExit(f"{path} cannot import bpy.\n\n{HOWTO}")
    return done.stdout.strip().splitlines()[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--blender-python", default=os.environ.get("GRAYLITHO_BLENDER_PYTHON"),
                        help="python of a virtual environment with bpy installed (default "
                             "$GRAYLITHO_BLENDER_PYTHON)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cases", default="sinusoid,h220,h5600")
    parser.add_argument("--tree", type=Path, default=ROOT,
                        help="source tree of graylitho-cad to time (default: this one)")
    parser.add_argument("--empty-caches", action="store_true",
                        help="every graylitho run with empty tessellation and numba caches")
    parser.add_argument("--instancing", choices=("nodes", "objects"), default="nodes",
                        help="hemispheres as geometry-node instances (default) or as linked "
                             "duplicates")
    parser.add_argument("--emission-sampling", choices=("none", "auto"),
                        help="Cycles' emission sampling of the material: none (default of "
                             "--settings tuned; it lights nothing) or Blender's default, auto "
                             "(default of --settings paper)")
    parser.add_argument("--settings", choices=("tuned", "paper"), default="tuned",
                        help="Cycles' sampling: tuned (default; 1 sample at the pixel centre, "
                             "no denoising, no bounces) or paper (Blender's defaults: only what "
                             "the paper sets is set, and emission sampling is auto unless "
                             "--emission-sampling none)")
    parser.add_argument("--keep", type=Path, help="folder to keep both TIFFs of each case in")
    args = parser.parse_args()
    if args.emission_sampling is None:
        args.emission_sampling = "none" if args.settings == "tuned" else "auto"
    version = blender_python(args.blender_python)
    tree = compiled(args.tree.resolve())  # bytecode, as an installed package has it
    sys.path.insert(0, str(tree))  # its calibration gives the ramp
    print(f"Blender {version} ({args.blender_python}; {args.settings} Cycles settings, "
          f"instancing {args.instancing}, emission sampling {args.emission_sampling}) against "
          f"graylitho of {tree}; "
          f"{'empty caches' if args.empty_caches else 'caches as after one render'}")
    alone, floor = start_up(args.blender_python, args.repeat)
    print(f"start-up alone, median of {args.repeat}: {alone}")
    summary = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        script = folder / "blender_scene.py"
        script.write_text(SCENE)
        recipes = cases(folder)
        for name in args.cases.split(","):
            recipe = recipes[name]
            job = blender_job(recipe, folder / f"{name}-blender.tif", args.instancing,
                              args.emission_sampling, args.settings)
            mask = folder / f"{name}-graylitho.tif"
            print(f"\n## {name}: {yaml.safe_load(recipe.read_text())['description']}")
            print(f"  whole processes, median of {args.repeat}, alternating; {load()}")
            run_blender(args.blender_python, script, job)  # not counted: files in the disk cache
            run_graylitho(tree, recipe, mask, args.empty_caches)  # and the caches as a user's
            blender, ours = [], []
            for i in range(args.repeat):
                total, scene, render = run_blender(args.blender_python, script, job)
                blender.append(total)
                mine = run_graylitho(tree, recipe, mask, args.empty_caches)
                ours.append(mine)
                print(f"  run {i + 1}: Blender {total:6.2f} s (start-up + scene {scene:5.2f}, "
                      f"render + write {render:5.2f}), graylitho {mine:6.2f} s", flush=True)
            theirs, mine = statistics.median(blender), statistics.median(ours)
            ratio = theirs / mine
            verdict = "PASS" if ratio >= TARGET else f"FAIL (target >= {TARGET:g}x)"
            print(f"  median Blender {theirs:.2f} s, graylitho {mine:.2f} s, ratio "
                  f"{ratio:.2f}x {verdict}")
            print(check(Path(job["output"]), mask))
            print(f"  {load()}")
            summary.append((name, theirs, mine, ratio, verdict))
            if args.keep:
                args.keep.mkdir(parents=True, exist_ok=True)
                for path in (Path(job["output"]), mask):
                    (args.keep / path.name).write_bytes(path.read_bytes())
    print(f"\n{'case':10s} {'Blender s':>10s} {'graylitho s':>12s} {'ratio':>7s} "
          f"{'budget s':>9s}")
    for name, theirs, mine, ratio, verdict in summary:
        print(f"{name:10s} {theirs:10.2f} {mine:12.2f} {ratio:6.2f}x {theirs / TARGET:9.3f} "
              f"{verdict}")
    print(f"budget: the whole graylitho process {TARGET:g}x faster than Blender would take; "
          f"the floor of any render process (the libraries imported, one model validated) is "
          f"{floor:.3f} s")


if __name__ == "__main__":
    main()
