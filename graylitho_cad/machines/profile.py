"""Machine profiles: what a maskless lithography machine takes, each value with its source.

A profile is a YAML file, bundled by name (the top-level ``machines/`` folder, installed as
``graylitho_cad/machines/profiles``) or given by path::

    name: smartprint-uv-x10
    description: Smart Print UV (Microlight 3D), DMD projection, x10 objective
    kind: dmd
    objective: x10
    frame: {value: [1920, 1080], source: "seed paper, 2.3: image dimensions 1920x1080 pixels"}
    objectives:
      x10: {value: 0.5, source: "seed paper, 2.3: 960x540 µm² working area in 1920x1080 px"}
    bits: {value: 8, source: "seed paper, 2.3: grayscale TIFF (8-bit, uncompressed)"}

Every measured value is a mapping ``{value: ..., source: "..."}``: the source says where the
number comes from (a paper and its section, a datasheet, a measurement and its date). A value
nobody measured is left out, not guessed. A value given as ``null`` is a blank still to be filled
in: a profile with blanks is a template and is refused for rendering until they are filled.

Fields (all optional): ``frame`` [columns, rows] in pixels; ``objectives`` {name: pixel µm} and
``objective`` (the one used, by default the only one); ``bits``; ``gray_range`` [lowest, highest]
level; ``response`` [[gray, relative exposure], ...] (see
:class:`~graylitho_cad.exposure.response.GrayResponse`); ``formats`` (tiff, png, bmp, gds);
``mirror`` (none, x, y: how the optics flip the image); ``irradiance`` (mW/cm² at full gray) and
``time`` (s); ``psf`` (see :func:`~graylitho_cad.exposure.psf.parse_psf`); the rules of the
vector files the machine reads (:meth:`MachineProfile.writer_rules`): ``max_vertices`` per
polygon, ``layer_names`` (the DXF layer of each level, a pattern with ``{level}``); for a mask
aligner, ``reduction`` (1 for contact and proximity printing, 5 for a 5x stepper) and the mask
shop's ``min_feature`` and ``address`` (µm on the mask) that a halftone mask respects.
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import GrayLithoError, MachineError, locate

#: The bundled profiles (graylitho_cad/machines/profiles).
BUNDLED_DIR = Path(__file__).resolve().parent / "profiles"

#: Keys of a profile that are plain text, not measured values.
TEXT_KEYS = ("name", "description", "kind", "objective", "notes", "template")
#: Keys whose value is ``{value, source}``.
VALUE_KEYS = ("frame", "bits", "gray_range", "response", "formats", "mirror", "irradiance",
              "time", "psf", "max_vertices", "layer_names", "reduction", "min_feature",
              "address")
#: Keys whose value maps names to ``{value, source}`` entries.
MAPPING_KEYS = ("objectives",)
#: The keys of a ``{value, source}`` entry.
ENTRY_KEYS = ("value", "source")
KINDS = ("dmd", "laser-writer", "mask-aligner")
#: Largest side of a frame, pixels (each exposure field is written at the full frame).
MAX_FRAME_SIDE = 1_000_000
FORMATS = ("tiff", "png", "bmp", "gds", "oas", "dxf")
#: Fewest vertices a polygon limit may allow (a rectangle has 4).
MIN_VERTICES = 4
MIRRORS = ("none", "x", "y")
#: Fewest and most bits per gray level.
BITS = (1, 16)
#: Keys that belong elsewhere in a profile, with where.
ELSEWHERE = {"pixel": "objectives: {NAME: {value: PIXEL, source: \"...\"}}"}


def known_fields() -> tuple[str, ...]:
    """Every top-level key a profile may have, in the order the reference lists them."""
    return (*TEXT_KEYS, *MAPPING_KEYS, *VALUE_KEYS)


@dataclass(frozen=True)
class MachineProfile:
    """A machine profile, validated; lengths in µm.

    ``values`` maps each field given to its value and ``sources`` to its source; ``objectives``
    maps objective names to pixel sizes; ``blanks`` lists the fields still to be filled in.
    """

    name: str
    description: str = ""
    kind: str = "dmd"
    file: str = ""
    values: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    objectives: dict = field(default_factory=dict)
    objective: str | None = None
    blanks: tuple[str, ...] = ()
    notes: str = ""

    # ------------------------------------------------------------------------- the values
    @property
    def is_template(self) -> bool:
        return bool(self.blanks)

    @property
    def frame(self) -> tuple[int, int] | None:
        """(columns, rows) of the frame, pixels, or None if not stated."""
        value = self.values.get("frame")
        return None if value is None else (int(value[0]), int(value[1]))

    @property
    def pixel(self) -> float | None:
        """Pixel size of the objective in use, µm, or None."""
        return self.objectives.get(self.objective) if self.objective else None

    @property
    def bits(self) -> int | None:
        return self.values.get("bits")

    @property
    def gray_range(self) -> tuple[int, int] | None:
        value = self.values.get("gray_range")
        if value is not None:
            return int(value[0]), int(value[1])
        return None if self.bits is None else (0, 2 ** self.bits - 1)

    @property
    def formats(self) -> tuple[str, ...] | None:
        value = self.values.get("formats")
        return None if value is None else tuple(value)

    @property
    def mirror(self) -> str | None:
        return self.values.get("mirror")

    def response(self, g_max: int | None = None):
        """The :class:`~graylitho_cad.exposure.response.GrayResponse` of the machine (linear
        up to ``g_max`` when the profile gives no table)."""
        from ..exposure.response import GrayResponse

        table = self.values.get("response")
        top = g_max or (self.gray_range[1] if self.gray_range else None) \
            or (int(table[-1][0]) if table else 255)
        try:
            return GrayResponse(top, table=tuple(map(tuple, table)) if table else None)
        except GrayLithoError as error:
            raise MachineError(f"{self.label('response')}: {error}") from None

    def dose(self):
        """The :class:`~graylitho_cad.exposure.response.DoseScale` (irradiance and time), or
        None unless both are stated."""
        from ..exposure.response import DoseScale

        if self.values.get("irradiance") is None or self.values.get("time") is None:
            return None
        return DoseScale(float(self.values["irradiance"]), float(self.values["time"]))

    def psf(self):
        """The machine's :class:`~graylitho_cad.exposure.psf.PSF`, or None."""
        from ..exposure.psf import parse_psf

        spec = self.values.get("psf")
        if spec is None:
            return None
        base = Path(self.file).parent if self.file else None
        try:
            return parse_psf(spec, where=self.label("psf"), base_dir=base)
        except GrayLithoError as error:
            raise MachineError(str(error)) from None

    def writer_rules(self):
        """The :class:`~graylitho_cad.io.gds.WriterRules` of the GDSII and DXF files the machine
        reads: its ``max_vertices`` and ``layer_names`` where the profile states them, the
        formats' defaults elsewhere."""
        from ..io.gds import WriterRules

        return WriterRules(max_vertices=self.values.get("max_vertices"),
                           layer_names=self.values.get("layer_names", "{level}"))

    @property
    def reduction(self) -> float:
        """How many times larger the mask is than its image on the wafer (1 unless stated)."""
        return float(self.values.get("reduction", 1.0))

    # ------------------------------------------------------------------------- use
    def label(self, key: str | None = None) -> str:
        where = f"machine {self.name}"
        return f"{where}: {key}" if key else where

    def require_complete(self) -> None:
        """Refuse a template (a profile with blanks) for rendering."""
        if self.blanks:
            raise MachineError(
                f"{self.label()} is a template: fill in {', '.join(self.blanks)} (each value "
                f"with its source, or delete what nobody measured) in "
                f"{Path(self.file).name or 'the profile'} before rendering for it")

    def describe(self) -> dict:
        """The profile as plain data: each value with its source (for sidecars and listings)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description,
                               "kind": self.kind,
                               "file": Path(self.file).name if self.file else None}
        if self.objectives:
            out["objective"] = self.objective
            out["objectives"] = {k: {"pixel_um": v, "source": self.sources[f"objectives.{k}"]}
                                 for k, v in self.objectives.items()}
        for key in VALUE_KEYS:
            if key in self.values:
                out[key] = {"value": self.values[key], "source": self.sources[key]}
        if self.blanks:
            out["blanks"] = list(self.blanks)
        return out


# ----------------------------------------------------------------------------- loading
def known_machines() -> list[str]:
    """Names of the bundled profiles, sorted."""
    return sorted(p.stem for p in BUNDLED_DIR.glob("*.yaml"))


def machine_path(spec: str, *, base_dir: str | os.PathLike | None = None,
                 where: str = "machine") -> Path:
    """The profile file a name or path refers to (a path is relative to ``base_dir``)."""
    text = str(spec).strip()
    looks_like_path = text.endswith((".yaml", ".yml")) or "/" in text or os.sep in text
    if looks_like_path:
        path = Path(text)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        if not path.exists():  # a folder or device is refused by the reader, in its words
            raise MachineError(f"{where}: machine profile {path} does not exist")
        return path
    path = BUNDLED_DIR / f"{text}.yaml"
    if not path.is_file():
        known = known_machines()
        close = difflib.get_close_matches(text, known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise MachineError(f"{where}: unknown machine {text!r}{hint} (bundled: "
                           f"{', '.join(known)}; or give a path to a profile .yaml)")
    return path


def load_machine(spec: str | MachineProfile, *, base_dir: str | os.PathLike | None = None,
                 where: str = "machine") -> MachineProfile:
    """A :class:`MachineProfile` by bundled name or path; errors name the file and line.

    >>> load_machine("smartprint-uv-x10").frame
    (1920, 1080)
    """
    if isinstance(spec, MachineProfile):
        return spec
    from ..design.recipe import parse_yaml_mapping, read_text

    path = machine_path(spec, base_dir=base_dir, where=where)
    try:
        data = parse_yaml_mapping(read_text(path, what="machine profile"), source=str(path),
                                  what="a machine profile is a mapping of fields")
    except GrayLithoError as error:
        raise MachineError(str(error)) from None
    return profile_from_dict(data, source=str(path))


def _at(data: Any, key: Any, source: str) -> str:
    line = locate(data, (key,))[1]
    return f"{source}, line {line}: {key}" if line else f"{source}: {key}"


def _entry(data: dict, key: str, source: str, sources: dict, blanks: list, name: str | None = None):
    """The value of a ``{value, source}`` entry (None if blank), its source recorded."""
    entry = data[key]
    name = name or key
    where = _at(data, key, source)
    unknown = sorted(map(str, set(entry) - set(ENTRY_KEYS))) if isinstance(entry, dict) else []
    close = difflib.get_close_matches(unknown[0], ENTRY_KEYS, n=1) if unknown else []
    if close:
        raise MachineError(f"{where}: unknown key {unknown[0]!r}; did you mean {close[0]!r}? "
                           f"(every value is a mapping {{value: ..., source: \"...\"}})")
    if not isinstance(entry, dict) or unknown or "value" not in entry:
        raise MachineError(f"{where}: must be a mapping {{value: ..., source: \"...\"}} (every "
                           f"value names its source; leave out what nobody measured)")
    value, origin = entry["value"], entry.get("source")
    if value is None or value == "" or value == []:
        blanks.append(name)
        return None
    if not isinstance(origin, str) or not origin.strip():
        raise MachineError(f"{where}: the value {value!r} has no source; say where it comes "
                           f"from (paper and section, datasheet, measurement)")
    sources[name] = origin.strip()
    return value


def _ints(value, count: int, where: str, what: str, low: int = 0) -> list[int]:
    if not (isinstance(value, list) and len(value) == count
            and all(isinstance(v, int) and not isinstance(v, bool) and v >= low for v in value)):
        raise MachineError(f"{where}: must be {what}")
    return list(value)


def _positive(value, where: str) -> float:
    from ..units import parse_length

    try:
        number = parse_length(value) if isinstance(value, str) else float(value)
    except (GrayLithoError, TypeError, ValueError):
        raise MachineError(f"{where}: {value!r} must be a number > 0") from None
    if isinstance(value, bool) or not number > 0:
        raise MachineError(f"{where}: {value!r} must be a number > 0")
    return number


def _layer_pattern(value, where: str) -> str:
    """A DXF layer name pattern, checked on a sample level."""
    from ..io.dxf import layer_names

    if not isinstance(value, str) or not value.strip():
        raise MachineError(f"{where}: {value!r} must be a layer name pattern such as "
                           f"\"{{level}}\" or \"GRAY_{{level:03d}}\"")
    try:
        layer_names({1: 1, 255: 255}, value)
    except GrayLithoError as error:
        raise MachineError(f"{where}: {error}") from None
    return value


def profile_from_dict(data: dict, *, source: str = "machine profile") -> MachineProfile:
    """Validate a loaded profile mapping (see the module doc)."""
    for key in data:
        known = known_fields()
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            hint = f"; did you mean {ELSEWHERE[key]}?" if key in ELSEWHERE else hint
            raise MachineError(f"{_at(data, key, source)}: unknown field {key!r}{hint} (known: "
                               f"{', '.join(known)})")
    name = str(data.get("name") or Path(source).stem)
    kind = data.get("kind", "dmd")
    if kind not in KINDS:
        raise MachineError(f"{_at(data, 'kind', source)}: {kind!r} must be one of "
                           f"{', '.join(KINDS)}")
    values: dict = {}
    sources: dict = {}
    blanks: list = []
    for key in VALUE_KEYS:
        if key not in data:
            continue
        value = _entry(data, key, source, sources, blanks)
        if value is None:
            continue
        where = _at(data, key, source)
        if key == "frame":
            value = _ints(value, 2, where, "[columns, rows] in pixels, each >= 1", low=1)
            if max(value) > MAX_FRAME_SIDE:
                raise MachineError(f"{where}: {value} has a side of more than "
                                   f"{MAX_FRAME_SIDE:,} pixels (is it in pixels, not nm?)")
        elif key == "bits":
            if not isinstance(value, int) or isinstance(value, bool) \
                    or not BITS[0] <= value <= BITS[1]:
                raise MachineError(f"{where}: {value!r} must be a whole number of bits, "
                                   f"{BITS[0]}..{BITS[1]}")
        elif key == "gray_range":
            value = _ints(value, 2, where, "[lowest, highest] gray level")
            if value[0] >= value[1]:
                raise MachineError(f"{where}: {value} must rise ([lowest, highest])")
        elif key == "formats":
            value = [value] if isinstance(value, str) else value
            if not isinstance(value, list) or not all(v in FORMATS for v in value):
                raise MachineError(f"{where}: {value!r} must be a list of {', '.join(FORMATS)}")
        elif key == "mirror":
            if value not in MIRRORS:
                raise MachineError(f"{where}: {value!r} must be {', '.join(MIRRORS[:-1])} or "
                                   f"{MIRRORS[-1]}")
        elif key in ("irradiance", "time", "min_feature", "address"):
            value = _positive(value, where)
        elif key == "reduction":
            value = _positive(value, where)
            if value < 1:
                raise MachineError(f"{where}: {value!r} must be >= 1 (the mask is that many "
                                   f"times the image on the wafer)")
        elif key == "max_vertices":
            if not isinstance(value, int) or isinstance(value, bool) or value < MIN_VERTICES:
                raise MachineError(f"{where}: {value!r} must be a whole number of vertices "
                                   f">= {MIN_VERTICES}")
        elif key == "layer_names":
            value = _layer_pattern(value, where)
        values[key] = value
    if "bits" in values and "gray_range" in values and values["gray_range"][1] > \
            2 ** values["bits"] - 1:
        raise MachineError(f"{_at(data, 'gray_range', source)}: {values['gray_range']} does not "
                           f"fit in {values['bits']} bits")
    objectives: dict = {}
    given = data.get("objectives")
    if given is not None:
        if not isinstance(given, dict) or not given:
            raise MachineError(f"{_at(data, 'objectives', source)}: must map each objective's "
                               f"name to {{value: PIXEL, source: \"...\"}}")
        for objective in given:
            value = _entry(given, objective, source, sources, blanks,
                           name=f"objectives.{objective}")
            if value is not None:
                objectives[str(objective)] = _positive(value, _at(given, objective, source))
    objective = data.get("objective")
    if objective is None and len(objectives) == 1:
        objective = next(iter(objectives))
    if objective is not None and objectives and str(objective) not in objectives:
        raise MachineError(f"{_at(data, 'objective', source)}: {objective!r} is not one of the "
                           f"objectives ({', '.join(objectives)})")
    profile = MachineProfile(name=name, description=str(data.get("description") or ""),
                             kind=kind, file=source, values=values, sources=sources,
                             objectives=objectives,
                             objective=str(objective) if objective is not None else None,
                             blanks=tuple(blanks), notes=str(data.get("notes") or ""))
    if not blanks:
        if "response" in values:
            profile.response()  # validate the table now, with the file in the message
        if "psf" in values:
            profile.psf()
        if "irradiance" in values and "time" in values:
            profile.dose()
    return profile
