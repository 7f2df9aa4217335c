"""The ``psf:`` of a recipe, a machine profile or the command line, as one model per ``kind``.

    "gaussian 1.5 um"                                   # the shorthand of a Gaussian
    {kind: gaussian, sigma: 1.5}                        # GaussianSpec
    {kind: lorentzian, gamma: 0.8, radius: 6}           # LorentzianSpec
    {kind: sum, terms: [{weight: 0.8, kind: gaussian, sigma: 1}, ...]}   # SumSpec
    {kind: image, file: psf.tif, pixel: 0.25}           # ImageSpec

:data:`PSF_SPEC` validates any of them, chosen by ``kind`` (a discriminated union); the terms of
a sum are the same models with a ``weight``. :func:`refusal` turns the first of a
:class:`pydantic.ValidationError`'s errors into the one sentence the user reads. A validated
spec becomes the :class:`~graylitho_cad.exposure.psf.spread.PSF` that blurs in
:func:`~graylitho_cad.exposure.psf.spread.parse_psf`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal, cast

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    TypeAdapter,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from ...design.schema_json import LENGTH_JSON, plain_schema
from ...errors import GrayLithoError, InputFileError, shorten
from ...units import parse_length
from .image import read_kernel_image

#: What a psf is, for the messages that refuse one.
KINDS = ("gaussian", "lorentzian", "sum", "image")
KIND_LIST = ", ".join(KINDS)

#: JSON Schema of the shorthand ``"gaussian SIGMA"``.
SHORTHAND_JSON = {"type": "string", "pattern": r"^\s*gaussian\s+\S"}


def _refuse(kind: str, body: str = "", **context: Any) -> PydanticCustomError:
    return PydanticCustomError(kind, "{body}", {"body": body, **context})


def _width(value: Any) -> float:
    """A length > 0, µm."""
    try:
        length = parse_length(value)
    except GrayLithoError as error:
        raise _refuse("unit", str(error)) from None
    if not length > 0:
        raise _refuse("not_positive")
    return length


def _weight(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not value > 0:
        raise _refuse("weight")
    return float(value)


Width = Annotated[float, BeforeValidator(_width), WithJsonSchema(LENGTH_JSON)]
Weight = Annotated[float, BeforeValidator(_weight),
                   WithJsonSchema({"type": "number", "exclusiveMinimum": 0})]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    @classmethod
    def takes(cls) -> list[str]:
        """The keys of this kind besides ``kind`` (and a term's ``weight``), sorted."""
        return sorted(set(cls.model_fields) - {"kind", "weight"})


class GaussianSpec(_Spec):
    """A Gaussian of standard deviation sigma."""

    kind: Literal["gaussian"]
    sigma: Width = Field(description="Standard deviation of the Gaussian.")



class LorentzianSpec(_Spec):
    """A Lorentzian 1 / (1 + r²/γ²), truncated to the disc r <= radius."""

    kind: Literal["lorentzian"]
    gamma: Width = Field(description="Half width at half maximum, γ.")
    radius: Width = Field(description="Radius beyond which the kernel is 0.")



class ImageSpec(_Spec):
    """A measured kernel: an image (TIFF, PNG, ...) of cells pixel wide, centred."""

    kind: Literal["image"]
    file: str = Field(description="The image, relative to the recipe or profile that names it.")
    pixel: Width = Field(description="Cell size of the image.")

    @field_validator("file", mode="before")
    @classmethod
    def _readable(cls, value: Any, info: ValidationInfo) -> str:
        base = (info.context or {}).get("base_dir")
        file = Path(str(value))
        if not file.is_absolute() and base is not None:
            file = Path(base) / file
        try:
            read_kernel_image(file)
        except InputFileError as error:
            raise _refuse("file", f"file {shorten(str(value))!r} {error.reason}") from None
        except GrayLithoError as error:  # refused in the image reader's own words
            raise _refuse("whole", str(error), error=error) from None
        return str(file)



class GaussianTerm(GaussianSpec):
    weight: Weight = Field(description="Relative weight of the term.")


class LorentzianTerm(LorentzianSpec):
    weight: Weight = Field(description="Relative weight of the term.")


class ImageTerm(ImageSpec):
    weight: Weight = Field(description="Relative weight of the term.")


def _term(value: Any) -> Any:
    """A term is a mapping with a weight, checked before its kind."""
    if not isinstance(value, dict) or "weight" not in value:
        raise _refuse("term")
    _weight(value["weight"])
    return value


Term = Annotated[GaussianTerm | LorentzianTerm | ImageTerm, Discriminator("kind"),
                 BeforeValidator(_term)]


class SumSpec(_Spec):
    """A weighted sum of PSFs (e.g. a double Gaussian); the weights are relative."""

    kind: Literal["sum"]
    terms: list[Term] = Field(min_length=1, description="The PSFs, each with a weight.")

    @model_validator(mode="after")
    def _finite(self) -> SumSpec:
        if not math.isfinite(sum(t.weight for t in self.terms)):
            raise _refuse("total")
        return self



def _shorthand(spec: Any) -> Any:
    """``"gaussian SIGMA"`` as the mapping it stands for; a mapping's ``weight`` left out."""
    if isinstance(spec, str):
        kind, _, width = spec.strip().partition(" ")
        if kind != "gaussian" or not width.strip():
            raise _refuse("shorthand")
        return {"kind": "gaussian", "sigma": width.strip()}
    if isinstance(spec, dict):
        return {k: v for k, v in spec.items() if k != "weight"}
    return spec


PsfModel = Annotated[GaussianSpec | LorentzianSpec | SumSpec | ImageSpec, Discriminator("kind")]
#: A ``psf:`` value: the shorthand or one of the kinds' mappings.
PsfSpec = Annotated[PsfModel, BeforeValidator(_shorthand)]
PSF_SPEC: TypeAdapter[Any] = TypeAdapter(cast(Any, PsfSpec))
SPECS: dict[str, type[_Spec]] = {"gaussian": GaussianSpec, "lorentzian": LorentzianSpec,
                                 "sum": SumSpec, "image": ImageSpec}


# ----------------------------------------------------------------------------- messages


def _rank(error: Any) -> tuple:
    """Errors in the order the rules read: term by term, then the term's mapping and weight,
    its kind, its unknown keys, its missing keys (by name), its values."""
    loc = error["loc"]
    term = loc[2] if len(loc) > 2 and loc[:2] == ("sum", "terms") else -1
    inner = loc[4:] if term >= 0 else loc[1:]  # past the kind
    order = {"term": 0, "weight": 1, "union_tag_invalid": 2, "union_tag_not_found": 2,
             "extra_forbidden": 3, "invalid_key": 3, "missing": 4}
    rank = order.get(error["type"], 5)
    return term, rank, str(inner[0]) if rank in (3, 4) and inner else ""


def first_error(errors: list) -> Any:
    """The error reported of several: the first by :func:`_rank`."""
    return sorted(errors, key=_rank)[0]


def refusal(errors: list, spec: Any, where: str) -> str:
    """The sentence for the first of the pydantic ``errors`` of ``spec`` (by :func:`_rank`)."""
    first = first_error(errors)
    loc = first["loc"]
    if len(loc) > 2 and loc[:2] == ("sum", "terms"):
        return _scoped(first, loc[3:], spec["terms"][loc[2]], f"{where}.terms[{loc[2]}]",
                       term=True)
    if first["type"] == "shorthand":
        return f"{where}: {spec!r} must read 'gaussian SIGMA' (e.g. 'gaussian 1.5 um'), or be " \
               f"a mapping with kind: {KIND_LIST}"
    if loc == ("sum", "terms") and first["type"] != "missing":
        return f"{where}: terms must be a non-empty list of PSFs with weights"
    if loc == ("sum",) and first["type"] == "total":
        return f"{where}: the weights of the terms must add up to a finite number (they are " \
               f"relative: 0.7 and 0.3, or 7 and 3)"
    return _scoped(first, loc, spec, where)


def _scoped(error: Any, inner: tuple, spec: Any, where: str, *, term: bool = False) -> str:
    """The sentence for ``error`` at ``inner`` (the kind, then the key) within the psf (or
    term) ``spec``."""
    kind = error["type"]
    if kind == "term":
        return f"{where}: each term is a mapping with a weight and a kind"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        if term and spec.get("kind") == "sum":
            return f"{where}: a sum cannot hold another sum"
        return f"{where}: kind={spec.get('kind')!r} must be one of {KIND_LIST}"
    if kind == "weight":
        return f"{where}: weight={error['input'].get('weight', error['input'])!r} must be a " \
               f"number > 0"
    if not inner:
        return f"{where}: must be 'gaussian SIGMA' or a mapping with kind: {KIND_LIST}"
    psf, name = inner[0], inner[1] if len(inner) > 1 else ""
    if kind in ("extra_forbidden", "invalid_key"):
        return f"{where}: unknown key {name!r} for a {psf} psf (it takes " \
               f"{', '.join(SPECS[psf].takes())})"
    if kind == "missing":
        return f"{where}: a {psf} psf needs {name}"
    if kind == "unit":
        return f"{where}: {name}: {error['ctx']['body']}"
    if kind == "not_positive":
        return f"{where}: {name}={error['input']!r} must be > 0"
    return f"{where}: {error['ctx']['body'] if 'ctx' in error else error['msg']}"


def psf_json_schema() -> dict:
    """JSON Schema of a ``psf:`` value: ``anyOf`` the shorthand and the kinds, and the
    ``$defs`` of the kinds (``psf_gaussian``, ...); lengths refer to
    ``#/$defs/length_string``."""
    names = {model.__name__: f"psf_{kind}" for kind, model in SPECS.items()}
    names.update({f"{model.__name__.removesuffix('Spec')}Term": f"psf_{kind}_term"
                  for kind, model in SPECS.items()})
    schema = plain_schema(PSF_SPEC.json_schema(ref_template="#/$defs/{model}"))
    text = json.dumps(schema)
    for name, new in names.items():
        text = text.replace(f'"#/$defs/{name}"', f'"#/$defs/{new}"')
    schema = json.loads(text)
    defs = {names[name]: body for name, body in schema.pop("$defs", {}).items()}
    return {"anyOf": [SHORTHAND_JSON, schema], "$defs": defs}
