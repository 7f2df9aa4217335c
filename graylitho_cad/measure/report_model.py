"""What a compare report must hold to be read back (by ``graylitho recalibrate``): the fields
the recalibration reads, each checked for its type and range when the report is read, so a
hand-edited report (``g_max: "x"``, a gray of ``1e999``, lists of different lengths) is one
sentence naming the field, never an error of Python's deep in the arithmetic.

Every other field of a report is kept as it is and not checked: they are for people.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictInt,
    StrictStr,
    ValidationError,
    model_validator,
)

from ..errors import MeasurementError, excerpt

#: Largest gray level of any machine (16 bits).
GRAY_TOP = 65535
#: Most points of a report's profile.
MAX_POINTS = 50_000_000


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError("must be a number")
    if not math.isfinite(value):
        raise ValueError("must be a finite number")
    return float(value)


Number = Annotated[float, BeforeValidator(_number)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Gray = Annotated[StrictInt, Field(ge=0, le=GRAY_TOP)]
Numbers = Annotated[list[Number], Field(max_length=MAX_POINTS)]


class _Part(BaseModel):
    model_config = ConfigDict(extra="allow")


class Profile(_Part):
    u: Numbers
    z: Numbers
    depth: Numbers
    gray: Annotated[list[Gray], Field(max_length=MAX_POINTS)] | None = None
    edge_distance: Numbers | None = None
    exposure: Numbers | None = None

    @model_validator(mode="after")
    def _same_length(self) -> Profile:
        for name in ("gray", "edge_distance", "exposure"):
            if name in self.model_fields_set and getattr(self, name) is None:
                raise ValueError(f"{name} must be a list of numbers, not null")
        n = len(self.u)
        for name in ("z", "depth", "gray", "edge_distance", "exposure"):
            values = getattr(self, name)
            if values is not None and len(values) != n:
                raise ValueError(f"{name} has {len(values)} values but u has {n}: every list "
                                 f"of the profile has one value a point")
        return self


class Response(_Part):
    g_max: Annotated[StrictInt, Field(ge=1, le=GRAY_TOP)] | None = None
    table: list[Annotated[list[Number], Field(min_length=2, max_length=2)]] | None = None


class Psf(_Part):
    kind: StrictStr
    sigma: Positive | None = None
    radius: Positive | None = None
    terms: list[Psf] | None = None

    @model_validator(mode="after")
    def _parameters(self) -> Psf:
        need = {"gaussian": "sigma", "lorentzian": "radius", "sum": "terms"}.get(self.kind)
        if need is not None and getattr(self, need) is None:
            raise ValueError(f"a {self.kind} psf needs {need}")
        return self


class Named(_Part):
    file: StrictStr | None = None
    sha256: StrictStr | None = None


class DoseFit(_Part):
    scale: Positive


class Report(_Part):
    """The fields of a compare report that :mod:`~graylitho_cad.measure.recalibrate` reads."""

    format: StrictStr
    g_max: Annotated[StrictInt, Field(ge=1, le=GRAY_TOP)] | None = None
    length: NonNegative | None = None
    tip_radius: NonNegative | None = None
    psf: Psf | None = None
    response: Response | None = None
    scan: Named | None = None
    design: Named | None = None
    profile: Profile | None = None
    dose_fit: DoseFit | None = None


#: pydantic's words for a wrong type, in ours.
_WORDS = {"int_type": "must be an integer", "int_parsing": "must be an integer",
          "string_type": "must be text", "list_type": "must be a list",
          "model_type": "must be a mapping", "dict_type": "must be a mapping",
          "missing": "is missing"}


def check_report(data: dict, *, where: Any) -> None:
    """Refuse a report whose recalibration fields have the wrong type or range: a
    :class:`~graylitho_cad.errors.MeasurementError` naming the first such field."""
    try:
        Report.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        loc = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in first["loc"])
        loc = loc.replace(".[", "[")
        message = _WORDS.get(first["type"], first["msg"].removeprefix("Value error, "))
        shown = first.get("input")
        value = "" if isinstance(shown, (dict, list)) or shown is None and \
            first["type"] == "missing" else f" (it is {excerpt(str(shown))})"
        raise MeasurementError(f"{where}: {loc or 'the report'}: {message.lower()}{value}; a "
                               f"report is written by graylitho compare (compare the scan "
                               f"again)") from None
