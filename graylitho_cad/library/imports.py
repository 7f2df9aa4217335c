"""Imported shapes: triangle meshes (STL, OBJ, PLY, 3MF), STEP solids and height-map images.

They place, tile and boolean like any other shape: the footprint is centred on ``at`` and the
base stands on ``z``. A relative ``file`` is relative to the recipe file it is written in (to
the working folder for shapes made in Python). Validation reads the file once, records the
sha256 of its bytes in the ``sha256`` parameter (so sidecars and the tessellation cache know the
content, and a recipe may pin it) and parses it; a missing, unreadable or malformed file is one
error naming the recipe line. The bytes and parsed contents are kept by path and content hash
in a :class:`LoadedFiles` store: the one passed to the recipe loader (``graylitho watch`` and a
batch render own one across their renders), else one per recipe (or per file of a shape made in
Python), so a file named by several shapes of a recipe is read and parsed once.
"""

from __future__ import annotations

import hashlib
import io
import math
import os
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, ValidationInfo

from ..errors import InputFileError, ShapeError, excerpt
from ..files import check_image_header, check_pixels, read_input
from .mesh import DEFAULT_TOLERANCE, TriMesh, heightfield
from .registry import Length, Params, shape

if TYPE_CHECKING:
    from build123d import Part

#: File suffixes read by trimesh.
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".3mf")
#: Largest number of grid nodes of a height map's mesh after refinement (see :func:`heightmap`).
HEIGHTMAP_NODES = 4_000_000
#: Most pixels of a height map (each becomes two triangles at least: the triangle bound).
HEIGHTMAP_PIXELS = 10_000_000
_HEIGHTMAP_HINT = "resample it to fewer, larger pixels"
#: Most triangles of an imported mesh (trimesh takes about 0.5 KB a triangle to read one).
MESH_TRIANGLES = 5_000_000
#: Largest coordinate of a mesh file, in its own units.
MESH_EXTENT = 1e8
#: Parsed files kept in memory by one store.
LOADED_KEPT = 8


class LoadedFiles:
    """The bytes and parsed contents (meshes, STEP parts, height-map images) of files named by
    shapes, keyed by (kind, absolute path, sha256); the least recently used dropped beyond
    ``kept`` entries. Owned by whoever validates and builds the shapes: a pickled store arrives
    empty (a job sent to another process carries no cached bytes; it reads the file again,
    checked against its hash, if it needs it)."""

    def __init__(self, kept: int = LOADED_KEPT) -> None:
        self.kept = kept
        self._kept: OrderedDict = OrderedDict()

    def __len__(self) -> int:
        return len(self._kept)

    def __reduce__(self):
        return (LoadedFiles, (self.kept,))

    def entries(self) -> list[tuple]:
        """The (kind, absolute path, sha256) of every entry, least recently used first."""
        return list(self._kept)

    def holds(self, absolute: Path, digest: str) -> bool:
        """Whether the bytes or a parsed content of this path and hash are kept."""
        return any(key[1:] == (str(absolute), digest) for key in self._kept)

    def remember(self, key: tuple, value: Any) -> Any:
        """Keep ``value`` under ``key`` (most recently used); returns it."""
        self._kept[key] = value
        self._kept.move_to_end(key)
        while len(self._kept) > self.kept:
            self._kept.popitem(last=False)
        return value

    def bytes_of(self, file: File, digest: str) -> bytes:
        """The bytes of ``file``, kept or read again (and checked against ``digest``)."""
        key = ("bytes", str(file.absolute), digest)
        if key in self._kept:
            return self._kept[key]
        try:
            data = read_input(file.absolute)
        except InputFileError as error:
            raise ShapeError(str(error)) from None
        if hashlib.sha256(data).hexdigest() != digest:
            raise ShapeError(f"{file.absolute} has changed since the recipe was read")
        return self.remember(key, data)

    def parsed(self, kind: str, file: File, digest: str, load) -> Any:
        """``load(file, digest)``, once per kind, path and content hash (its bytes dropped once
        parsed)."""
        key = (kind, str(file.absolute), digest)
        if key in self._kept:
            self._kept.move_to_end(key)
            return self._kept[key]
        value = load(file, digest)
        self._kept.pop(("bytes", str(file.absolute), digest), None)  # parsed: the bytes can go
        return self.remember(key, value)


class File(str):
    """A file named in a recipe: the text is the path as given (what sidecars record);
    ``absolute`` is where it was found, ``digest`` the sha256 of its bytes and ``store`` the
    :class:`LoadedFiles` they were read into (where the shape finds them when it is built)."""

    absolute: Path
    digest: str
    store: LoadedFiles

    @classmethod
    def __get_pydantic_core_schema__(cls, source: Any, handler: Any):
        from pydantic_core import core_schema

        return core_schema.with_info_plain_validator_function(_resolve_file)

    @classmethod
    def __get_pydantic_json_schema__(cls, schema: Any, handler: Any) -> dict:
        return {"type": "string", "description": "file path, relative to the recipe file"}


def _resolve_file(value: Any, info: ValidationInfo) -> File:
    """A path (relative to ``info.context["base"]``) checked to be a readable file; its bytes go
    to ``info.context["files"]`` (a :class:`LoadedFiles`; a new one when not given)."""
    if isinstance(value, File):
        return value
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{value!r} must be a file path")
    context = info.context or {}
    base = context.get("base")
    path = Path(value).expanduser()
    absolute = Path(os.path.abspath(path if path.is_absolute() else Path(base or ".") / path))
    try:
        data = read_input(absolute)
    except InputFileError as error:
        raise ValueError(f"{value} {error.reason} (looked for {absolute})") from None
    out = File(value)
    out.absolute = absolute
    out.digest = hashlib.sha256(data).hexdigest()
    store = context.get("files")
    out.store = store if store is not None else LoadedFiles()
    if not out.store.holds(absolute, out.digest):  # else already read (or parsed) there
        out.store.remember(("bytes", str(absolute), out.digest), data)
    return out


def _fill_digest(value: Any, info: ValidationInfo) -> Any:
    """The file's sha256 when not given; a given one must match the file."""
    file = info.data.get("file")
    if not isinstance(file, File):
        return value
    if value is None:
        return file.digest
    if not isinstance(value, str) or value.lower() != file.digest:
        raise ValueError(f"{value} is not the sha256 of {file.absolute} ({file.digest}): the "
                         f"file has changed")
    return file.digest


#: Any file path; relative paths are relative to the recipe file.
FilePath = File
#: The sha256 of the file's bytes: filled in when omitted, checked when given.
Digest = Annotated[str | None, BeforeValidator(_fill_digest), Field(validate_default=True)]
#: A plain factor, > 0.
Factor = Annotated[float, Field(gt=0)]


def _store(file: File) -> LoadedFiles:
    """The store ``file`` was read into (a new one for a File made without validation)."""
    store = getattr(file, "store", None)
    if store is None:
        store = file.store = LoadedFiles()
    return store


def _file_bytes(file: File, digest: str) -> bytes:
    """The bytes of ``file``, from its store or read again (and checked against ``digest``)."""
    return _store(file).bytes_of(file, digest)


def _loaded(kind: str, file: File, digest: str, load) -> Any:
    """``load(file, digest)``, once per path and content hash in the file's store."""
    return _store(file).parsed(kind, file, digest, load)


# --- meshes --------------------------------------------------------------------------------------

def _read_mesh(file: File, digest: str) -> TriMesh:
    """The closed mesh in ``file`` (file units), outward normals; open meshes are errors."""
    import trimesh

    suffix = file.absolute.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ShapeError(f"{file}: unknown mesh format {suffix or '(no suffix)'!r} (use .stl, "
                         f".obj, .ply or .3mf)")
    data = _file_bytes(file, digest)
    count = _stated_triangles(file, suffix, data)
    if count > MESH_TRIANGLES:
        raise ShapeError(f"the mesh {file} holds {count:,} triangles, more than the "
                         f"{MESH_TRIANGLES:,} an imported mesh may have; decimate it first")
    try:
        with warnings.catch_warnings():
            # Notes of numpy or trimesh to their developers (e.g. numpy 2.0's "could not be read
            # to its end" on a malformed OBJ) are not about the file: its errors still raise.
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", FutureWarning)
            loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh",
                                  process=False)
    except ModuleNotFoundError as error:
        raise ShapeError(f"reading {file} needs the Python package {error.name} "
                         f"(pip install 'graylitho-cad[3mf]')") from None
    except Exception as error:  # trimesh raises many kinds for a malformed file
        raise ShapeError(f"cannot read the mesh {file}: "
                         f"{str(error) or type(error).__name__}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ShapeError(f"{file} holds no triangles")
    if len(loaded.faces) > MESH_TRIANGLES:
        raise ShapeError(f"the mesh {file} holds {len(loaded.faces):,} triangles, more than the "
                         f"{MESH_TRIANGLES:,} an imported mesh may have; decimate it first")
    vertices = np.asarray(loaded.vertices)
    faces = np.asarray(loaded.faces)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        bad = int(faces.max()) if faces.max() >= len(vertices) else int(faces.min())
        raise ShapeError(f"the mesh {file} has a face with vertex index {bad:,}, but only "
                         f"{len(vertices):,} vertices (indices 0..{len(vertices) - 1:,}): it "
                         f"is damaged")
    if not np.isfinite(vertices).all():
        raise ShapeError(f"the mesh {file} has vertices that are not finite numbers (NaN or "
                         f"infinite coordinates)")
    if np.abs(vertices).max() > MESH_EXTENT:
        raise ShapeError(f"the mesh {file} has a coordinate of {np.abs(vertices).max():.3g} "
                         f"file units, beyond ±{MESH_EXTENT:g}")
    loaded.process()  # vertices merged, as trimesh does by default
    if not loaded.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(loaded.edges_sorted, require_count=1))
        raise ShapeError(f"the mesh {file} is not closed (watertight): {open_edges} edges "
                         f"belong to one triangle only; close its holes first")
    if not loaded.is_winding_consistent:
        raise ShapeError(f"the mesh {file} has inconsistently oriented triangles")
    mesh = TriMesh(np.asarray(loaded.vertices), np.asarray(loaded.faces))
    if mesh.volume() < 0:
        mesh = TriMesh(mesh.vertices, mesh.triangles[:, ::-1])
    return mesh


def _stated_triangles(file: File, suffix: str, data: bytes) -> int:
    """The triangles a mesh file says it holds, read before it is parsed (0 when it does not
    say); a binary STL whose size does not match its count is refused."""
    if suffix == ".stl" and len(data) >= 84 and not data[:84].lstrip().lower().startswith(
            b"solid"):
        count = int.from_bytes(data[80:84], "little")
        if 84 + 50 * count != len(data):
            raise ShapeError(f"the binary STL {file} says it holds {count:,} triangles, which "
                             f"take 84 + 50 x {count:,} = {84 + 50 * count:,} bytes, but it has "
                             f"{len(data):,} bytes: it is truncated or damaged")
        return count
    if suffix == ".stl":
        return data.count(b"facet normal")
    if suffix == ".obj":
        return data.count(b"\nf ")
    if suffix == ".ply":
        head = data[:4096].split(b"end_header")[0]
        for line in head.splitlines():
            words = line.split()
            if words[:2] == [b"element", b"face"] and len(words) > 2 and words[2].isdigit():
                return int(words[2])
    return 0


def _centred(vertices: np.ndarray) -> np.ndarray:
    """Vertices moved so the footprint is centred on the origin and the base is on z = 0."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    return vertices - [(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]]


def mesh_mesh(*, file: File, scale: float = 1.0, sha256: str | None = None,
              tolerance: float = DEFAULT_TOLERANCE) -> TriMesh:
    """The imported mesh scaled to µm, footprint centred, base on z = 0 (used as it is:
    ``tolerance`` does not apply, the file's facets are the surface)."""
    loaded = _loaded("mesh", file, sha256 or file.digest, _read_mesh)
    return TriMesh(_centred(loaded.vertices * scale), loaded.triangles)


def _check_mesh(p: Params) -> str | None:
    try:
        loaded = _loaded("mesh", p.file, p.sha256, _read_mesh)
    except ShapeError as error:
        return str(error)
    reach = float(np.abs(loaded.vertices).max()) * p.scale
    if not reach <= MESH_EXTENT:
        return (f"with scale={p.scale:g} the mesh {p.file} reaches {reach:.3g} µm from its "
                f"origin, beyond ±{MESH_EXTENT:g} µm")
    return None


@shape(check=_check_mesh, mesher=mesh_mesh)
def mesh(*, file: FilePath, scale: Factor = 1.0, sha256: Digest = None) -> Part:
    """A closed triangle mesh from an STL, OBJ, PLY or 3MF file (read by trimesh).

    file : path
        The mesh; relative to the recipe file. It must be closed (watertight).
    scale : float, > 0
        µm per file unit (an STL drawn in mm needs 1000).
    sha256 : text, optional
        The file's sha256; filled in when omitted, an error when the file differs.

    The footprint (bounding box in x, y) is centred on ``at`` and the lowest point stands on
    ``z``; the facets are used as they are, so the accuracy is the file's own.
    """
    return _solid_of(mesh_mesh(file=file, scale=scale, sha256=sha256))


# --- STEP ----------------------------------------------------------------------------------------

#: Seconds the CAD kernel may take to read a STEP file.
STEP_SECONDS = 120
#: Address space (bytes) of the process that reads a STEP file: this much, plus 64 bytes a byte
#: of the file (the kernel and its libraries take about 1 GB before they read anything).
STEP_MEMORY = 4 << 30

#: The process that reads a STEP file: OCCT crashes (SIGSEGV) on some malformed or truncated
#: files, so it reads them in a child of its own, bounded in time and memory, and hands the
#: solids back as a BREP file (OCCT's own format, read back exactly). Exit 3: the kernel raised
#: (its message in OUT.error); 4: out of memory.
_STEP_CHILD = """
import resource, sys
step, out, limit = sys.argv[1], sys.argv[2], int(sys.argv[3])
hard = resource.getrlimit(resource.RLIMIT_AS)[1]
if hard != resource.RLIM_INFINITY:
    limit = min(limit, hard)
resource.setrlimit(resource.RLIMIT_AS, (limit, hard if hard != resource.RLIM_INFINITY
                                        else limit))
try:
    from build123d import export_brep, import_step
    part = import_step(step)
    if part.solids():
        export_brep(part, out)
except MemoryError:
    sys.exit(4)
except Exception as error:
    open(out + ".error", "w").write(str(error) or type(error).__name__)
    sys.exit(3)
"""


def _read_step(file: File, digest: str):
    """The solids of a STEP file, in µm (OCCT converts the file's length unit to mm), read in a
    child process bounded by :data:`STEP_SECONDS` and :data:`STEP_MEMORY` (see
    :data:`_STEP_CHILD`): a file that crashes the kernel or takes it too long is one error."""
    import signal
    import subprocess
    import sys
    import tempfile

    from build123d import import_brep

    # OCCT reads a path, not bytes: the bytes that were hashed are copied to a private file and
    # that copy is imported, so the solids always belong to ``digest`` whatever happens on disk.
    data = _file_bytes(file, digest)
    with tempfile.TemporaryDirectory(prefix="graylitho-step-") as folder:
        copy, brep = Path(folder) / "part.step", Path(folder) / "part.brep"
        log = Path(folder) / "kernel.log"
        copy.write_bytes(data)
        limit = STEP_MEMORY + 64 * len(data)
        failure = None
        with open(log, "wb") as said_file:
            try:
                done = subprocess.run([sys.executable, "-c", _STEP_CHILD, str(copy), str(brep),
                                       str(limit)], stdin=subprocess.DEVNULL, stdout=said_file,
                                      stderr=said_file, timeout=STEP_SECONDS, check=False)
            except subprocess.TimeoutExpired:
                raise ShapeError(f"the CAD kernel took more than {STEP_SECONDS} s to read the "
                                 f"STEP file {file}: it is damaged or too large (simplify it, "
                                 f"or export the part as an STL mesh)") from None
        said = _kernel_said(log)
        why = f" (the CAD kernel says: {excerpt(said[0], 120)})" if said else ""
        code = done.returncode
        if code < 0:
            name = signal.Signals(-code).name if -code in signal.valid_signals() else -code
            raise ShapeError(f"the CAD kernel crashed ({name}) reading the STEP file {file}: "
                             f"it is malformed or truncated; export it again{why}")
        if code == 4:
            raise ShapeError(f"reading the STEP file {file} needs more than {limit / 2**30:.1f} "
                             f"GiB of memory: simplify it, or export the part as an STL mesh")
        if code == 3:
            failure = (Path(str(brep) + ".error").read_text(errors="replace")
                       or "the kernel gave up")
            raise ShapeError(f"cannot read the STEP file {file}: {excerpt(failure, 120)}{why}")
        if code != 0:
            raise ShapeError(f"cannot read the STEP file {file}: the kernel's process ended "
                             f"with status {code}{why}")
        if not brep.exists():
            raise ShapeError(f"the STEP file {file} holds no solid{why}")
        part = import_brep(str(brep))
    if not part.solids():
        raise ShapeError(f"the STEP file {file} holds no solid{why}")
    return part.scale(1000.0)  # mm -> µm


def _kernel_said(log: Path) -> list[str]:
    """The first error line the CAD kernel printed to ``log``, without its colour codes."""
    import re

    try:
        text = log.read_text(errors="replace")
    except OSError:
        return []
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    lines = [" ".join(line.replace("*", " ").split()) for line in text.splitlines()]
    return [line for line in lines if "ERR" in line or "rror" in line][:1]


def _check_step(p: Params) -> str | None:
    # Only the header: parsing needs the CAD kernel, which a re-render from the tessellation
    # cache never loads otherwise; the solids are read when the shape is first built.
    try:
        head = _file_bytes(p.file, p.sha256)[:64].lstrip()
    except ShapeError as error:
        return str(error)
    if not head.startswith(b"ISO-10303-21"):
        return f"{p.file} is not a STEP file (it does not start with ISO-10303-21)"
    return None


@shape(check=_check_step, foreign=True)
def step(*, file: FilePath, scale: Factor = 1.0, sha256: Digest = None) -> Part:
    """The solids of a STEP file (build123d's ``import_step``; cadquery models export to STEP).

    file : path
        The STEP file; relative to the recipe file. Its length unit is honoured: a part drawn in
        mm comes in at 1000 µm per mm (build123d's ``export_step`` writes mm unless given
        ``unit=Unit.MC``).
    scale : float, > 0
        Extra factor on the converted lengths.
    sha256 : text, optional
        The file's sha256; filled in when omitted, an error when the file differs.

    The footprint is centred on ``at`` and the lowest point stands on ``z``.
    """
    from build123d import Location

    part = _loaded("step", file, sha256 or file.digest, _read_step)
    if scale != 1.0:
        part = part.scale(scale)
    box = part.bounding_box()
    return Location((-(box.min.X + box.max.X) / 2, -(box.min.Y + box.max.Y) / 2,
                     -box.min.Z)) * part


# --- height maps ---------------------------------------------------------------------------------

def _read_image(file: File, digest: str) -> np.ndarray:
    """The single-channel image in ``file`` as float64 (row 0 at the top), checked."""
    data = _file_bytes(file, digest)
    suffix = file.absolute.suffix.lower()
    try:
        if suffix in (".tif", ".tiff"):
            import tifffile

            from ..io.tiff import check_page_bits

            with tifffile.TiffFile(io.BytesIO(data)) as tif:
                check_pixels(tif.pages[0].shape, what="the height map", path=file,
                             limit=HEIGHTMAP_PIXELS, hint=_HEIGHTMAP_HINT)
                check_page_bits(tif.pages[0], path=file, what="height map")
                values = tif.pages[0].asarray()
        else:
            from PIL import Image

            check_image_header(data[:32], what="the height map", path=file,
                               limit=HEIGHTMAP_PIXELS, hint=_HEIGHTMAP_HINT)
            with Image.open(io.BytesIO(data)) as image:
                check_pixels(image.size[::-1], what="the height map", path=file,
                             limit=HEIGHTMAP_PIXELS, hint=_HEIGHTMAP_HINT)
                if image.mode not in ("1", "L", "I", "F") and not image.mode.startswith("I;16"):
                    raise ShapeError(f"the height map {file} is a {image.mode} image; use a "
                                     f"single-channel (grayscale) image")
                values = np.array(image)
    except ShapeError:
        raise
    except InputFileError as error:
        raise ShapeError(str(error)) from None
    except Exception as error:  # Pillow and tifffile raise many kinds for a malformed file
        raise ShapeError(f"cannot read the height map {file}: {error}") from None
    values = np.asarray(values)
    if values.ndim == 3 and values.shape[-1] == 1:
        values = values[..., 0]
    if values.ndim != 2 or min(values.shape) < 1:
        raise ShapeError(f"the height map {file} must be one 2-D channel, not an array of "
                         f"shape {values.shape}")
    values = values.astype(np.float64)
    if not np.isfinite(values).all():
        raise ShapeError(f"the height map {file} holds NaN or infinite values")
    if values.min() < 0:
        raise ShapeError(f"the height map {file} holds negative values (min {values.min():g}); "
                         f"heights are measured up from its zero")
    if values.max() <= 0:
        raise ShapeError(f"the height map {file} is zero everywhere")
    return values


def _bilinear_nodes(values: np.ndarray, k: int) -> np.ndarray:
    """``values`` resampled by exact bilinear interpolation at k nodes per sample step."""
    for axis in (0, 1):
        n = values.shape[axis]
        t = np.arange((n - 1) * k + 1) / k
        i0 = np.minimum(np.floor(t).astype(np.intp), max(n - 2, 0))
        f = t - i0
        a = np.take(values, i0, axis=axis)
        b = np.take(values, np.minimum(i0 + 1, n - 1), axis=axis)
        shape = [1, 1]
        shape[axis] = len(t)
        f = f.reshape(shape)
        values = a * (1 - f) + b * f
    return values


def heightmap_mesh(*, file: File, pixel: float, height: float, sha256: str | None = None,
                   tolerance: float = DEFAULT_TOLERANCE) -> TriMesh:
    """Closed mesh of the height map's solid; its top is within ``tolerance`` of the bilinear
    interpolation of the samples (see :func:`heightmap`)."""
    values = _loaded("image", file, sha256 or file.digest, _read_image)
    rows, cols = values.shape
    # Grid index i runs along +x (columns), j along +y (rows from the bottom of the image).
    grid = values[::-1, :].T * (height / values.max())
    twist = 0.0
    if cols > 1 and rows > 1:
        twist = float(np.abs(grid[1:, 1:] - grid[1:, :-1] - grid[:-1, 1:] + grid[:-1, :-1]).max())
    k = max(1, math.ceil(math.sqrt(twist / (4 * tolerance)))) if twist > 0 else 1
    budget = max(1, int(math.sqrt(HEIGHTMAP_NODES / (cols * rows))))
    k = min(k, budget)
    fine = _bilinear_nodes(grid, k)
    xs = ((np.arange(fine.shape[0]) / k) + 0.5 - cols / 2) * pixel
    ys = ((np.arange(fine.shape[1]) / k) + 0.5 - rows / 2) * pixel
    # Half a pixel of constant border: the footprint is the whole image, cols x rows pixels.
    xs = np.concatenate([[-cols * pixel / 2], xs, [cols * pixel / 2]])
    ys = np.concatenate([[-rows * pixel / 2], ys, [rows * pixel / 2]])
    fine = np.pad(fine, 1, mode="edge")
    return heightfield(xs, ys, fine)


def _check_heightmap(p: Params) -> str | None:
    try:
        _loaded("image", p.file, p.sha256, _read_image)
    except ShapeError as error:
        return str(error)
    return None


@shape(check=_check_heightmap, mesher=heightmap_mesh)
def heightmap(*, file: FilePath, pixel: Length, height: Length, sha256: Digest = None) -> Part:
    """A height map image (8 or 16-bit, or a float TIFF) as a solid over its footprint.

    file : path
        One channel, row 0 at the top (the design seen from above); values >= 0. Relative to
        the recipe file.
    pixel : float, > 0
        Side of one image pixel, µm; the footprint is cols·pixel by rows·pixel.
    height : float, > 0
        Height of the image's largest value, µm; a value v stands at height·v / max (0 at 0).
    sha256 : text, optional
        The file's sha256; filled in when omitted, an error when the file differs.

    Sample (r, c) sits at the centre of its pixel, dx = (c + 0.5 − cols/2)·pixel,
    dy = (rows/2 − r − 0.5)·pixel. Between centres the surface is the bilinear interpolation of
    the four neighbours, held constant across the half-pixel border. The mesh resamples that
    bilinear surface on a grid k times finer (k = ceil(sqrt(t / (4·tolerance))) for the largest
    cell twist t = |h00 − h10 − h01 + h11|) and splits each fine cell along one diagonal; the
    rasterizer interpolates those triangles linearly, so the rendered top is within
    t / (4 k²) <= tolerance of the bilinear surface (unless k is capped to keep the mesh
    within 4 million nodes, for large noisy maps).
    """
    return _solid_of(heightmap_mesh(file=file, pixel=pixel, height=height, sha256=sha256))


# --- build123d solids of meshes ------------------------------------------------------------------

def _solid_of(mesh: TriMesh):
    """A polyhedral build123d solid of a closed mesh (for export and custom booleans; slow for
    meshes of many triangles, which the scene never needs: it uses the mesh directly)."""
    from build123d import Face, Shell, Solid, Wire

    faces = [Face(Wire.make_polygon([tuple(v) for v in mesh.vertices[t]], close=True))
             for t in mesh.triangles
             if np.linalg.norm(np.cross(*(mesh.vertices[t[1:]] - mesh.vertices[t[0]]))) > 0]
    return Solid(Shell(faces))
