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
:class:`~graylitho_cad.exposure.calibration.response.GrayResponse`); ``formats`` (tiff, png, bmp,
gds);
``mirror`` (none, x, y: how the optics flip the image); ``irradiance`` (mW/cm² at full gray) and
``time`` (s); ``psf`` (see :func:`~graylitho_cad.exposure.psf.spread.parse_psf`); the rules of the
vector files the machine reads (:meth:`MachineProfile.writer_rules`): ``max_vertices`` per
polygon, ``layer_names`` (the DXF layer of each level, a pattern with ``{level}``); for a mask
aligner, ``reduction`` (1 for contact and proximity printing, 5 for a 5x stepper) and the mask
shop's ``min_feature`` and ``address`` (µm on the mask) that a halftone mask respects.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import GrayLithoError, MachineError
from ..hints import key_hint
from .profile_model import (  # noqa: F401 (the constants of the format, named here too)
    BITS,
    ELSEWHERE,
    ENTRY_KEYS,
    FORMATS,
    KINDS,
    MAPPING_KEYS,
    MAX_FRAME_SIDE,
    MIN_VERTICES,
    MIRRORS,
    TEXT_KEYS,
    VALUE_KEYS,
    ProfileModel,
    Sourced,
    known_fields,
    refusal,
)

#: The bundled profiles (graylitho_cad/machines/profiles).
BUNDLED_DIR = Path(__file__).resolve().parent / "profiles"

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

    @classmethod
    def from_model(cls, model: ProfileModel, *, file: str) -> MachineProfile:
        """The profile of a validated :class:`ProfileModel` read from ``file``."""
        values: dict[str, Any] = {}
        sources: dict[str, str] = {}
        blanks: list[str] = []
        entries = [(key, getattr(model, key)) for key in type(model).model_fields
                   if key not in (*TEXT_KEYS, *MAPPING_KEYS)]
        entries += [(f"objectives.{k}", v) for k, v in (model.objectives or {}).items()]
        for key, entry in entries:
            if entry is None:
                continue
            if entry.value is None:
                blanks.append(key)
            else:
                values[key], sources[key] = entry.value, entry.source
        pixels = model.pixels()
        objective = model.objective
        if objective is None and len(pixels) == 1:
            objective = next(iter(pixels))
        return cls(name=model.name or Path(file).stem, description=model.description,
                   kind=model.kind, file=file,
                   values={k: v for k, v in values.items() if "." not in k},
                   sources=sources, objectives=pixels, objective=objective,
                   blanks=tuple(blanks), notes=model.notes)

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
        """The :class:`~graylitho_cad.exposure.calibration.response.GrayResponse` of the machine
        (linear
        up to ``g_max`` when the profile gives no table)."""
        from ..exposure.calibration.response import GrayResponse

        table = self.values.get("response")
        try:
            top = g_max or (self.gray_range[1] if self.gray_range else None) \
                or (int(table[-1][0]) if table else 255)
            rows = tuple(map(tuple, table)) if table else None
        except (TypeError, ValueError, IndexError, KeyError, OverflowError):
            raise MachineError(f"{self.label('response')}: must be a table [[gray, relative "
                               f"exposure], ...] of at least two pairs of numbers") from None
        try:
            return GrayResponse(top, table=rows)
        except GrayLithoError as error:
            raise MachineError(f"{self.label('response')}: {error}") from None

    def dose(self):
        """The :class:`~graylitho_cad.exposure.calibration.response.DoseScale` (irradiance and
        time), or
        None unless both are stated."""
        from ..exposure.calibration.response import DoseScale

        if self.values.get("irradiance") is None or self.values.get("time") is None:
            return None
        return DoseScale(float(self.values["irradiance"]), float(self.values["time"]))

    def psf(self):
        """The machine's :class:`~graylitho_cad.exposure.psf.spread.PSF`, or None."""
        from ..exposure.psf.spread import parse_psf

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
        for key, value in self.values.items():
            out[key] = {"value": value, "source": self.sources[key]}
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
        raise MachineError(f"{where}: unknown machine {text!r}{key_hint(text, known)} (bundled: "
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


def profile_from_dict(data: dict, *, source: str = "machine profile") -> MachineProfile:
    """Validate a loaded profile mapping (see the module doc) with :class:`ProfileModel`."""
    try:
        model = ProfileModel.model_validate(data)
    except ValidationError as problem:
        raise MachineError(refusal(problem, data, source)) from None
    profile = MachineProfile.from_model(model, file=source)
    if not profile.blanks:
        if "response" in profile.values:
            profile.response()  # validate the table now, with the file in the message
        if "psf" in profile.values:
            profile.psf()
        if "irradiance" in profile.values and "time" in profile.values:
            profile.dose()
    return profile
