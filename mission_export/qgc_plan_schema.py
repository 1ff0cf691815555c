"""The QGroundControl `.plan` file as pydantic models: what `qgc_plan.parse_plan` accepts.

QGroundControl's schema (fileType "Plan", version 1; mission version 2 with
plannedHomePosition and SimpleItems; geoFence and rallyPoints sections). Types are
strict (a bool is not a number, a string is not an int); keys QGroundControl writes
and this project does not read are kept and ignored. `validate_plan(data)` raises
`ValueError` with the first problem as `path: reason` (e.g.
`mission.items[2].params: expected 7 values ...`).
"""

from __future__ import annotations

from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    field_validator,
)

from mission_export.items import SUPPORTED_FRAMES
from mission_export.waypoints import KNOWN_COMMANDS

Number = StrictInt | StrictFloat


class _Model(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)


class SimpleItem(_Model):
    type: StrictStr
    command: StrictInt
    frame: StrictInt
    autoContinue: StrictBool  # noqa: N815 (QGroundControl's key)
    params: list[Number | None]
    doJumpId: StrictInt  # noqa: N815

    @field_validator("type")
    @classmethod
    def _simple(cls, v: str) -> str:
        if v != "SimpleItem":
            raise ValueError(f"{v!r} is not supported (only SimpleItem; survey and other "
                             "ComplexItems are not)")
        return v

    @field_validator("command")
    @classmethod
    def _command(cls, v: int) -> int:
        if v not in KNOWN_COMMANDS:
            raise ValueError(f"{v} is not a MAV_CMD")
        return v

    @field_validator("frame")
    @classmethod
    def _frame(cls, v: int) -> int:
        if v not in SUPPORTED_FRAMES:
            raise ValueError(f"{v} is not a mission frame")
        return v

    @field_validator("params")
    @classmethod
    def _seven(cls, v: list[float | None]) -> list[float | None]:
        if len(v) != 7:
            raise ValueError(f"expected 7 values (param1-4, lat, lon, alt), got {len(v)}")
        return v


class Mission(_Model):
    version: StrictInt
    firmwareType: StrictInt  # noqa: N815
    vehicleType: StrictInt  # noqa: N815
    cruiseSpeed: Number  # noqa: N815
    hoverSpeed: Number  # noqa: N815
    plannedHomePosition: list[Number]  # noqa: N815
    items: list[SimpleItem]

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != 2:
            raise ValueError(f"only 2 is supported, got {v}")
        return v

    @field_validator("plannedHomePosition")
    @classmethod
    def _home(cls, v: list[float]) -> list[float]:
        if len(v) != 3:
            raise ValueError(f"expected [lat, lon, alt], got {len(v)} values")
        lat, lon, _ = v
        if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
            raise ValueError(f"lat {lat} / lon {lon} out of range")
        return v


class PlanFile(_Model):
    fileType: StrictStr  # noqa: N815
    version: StrictInt
    groundStation: StrictStr  # noqa: N815
    mission: Mission
    geoFence: dict[str, Any]  # noqa: N815 (read by mission_export.fence)
    rallyPoints: dict[str, Any]  # noqa: N815

    @field_validator("fileType")
    @classmethod
    def _plan(cls, v: str) -> str:
        if v != "Plan":
            raise ValueError(f"must be 'Plan', got {v!r}")
        return v

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != 1:
            raise ValueError(f"only version 1 is supported, got {v}")
        return v


_TYPE_NAMES = {"int_type": "int", "string_type": "str", "bool_type": "bool",
               "list_type": "list", "dict_type": "dict", "model_type": "a JSON object"}


def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("int", "float") or "[" in str(part):  # union member tags
            continue
        else:
            out += f".{part}" if out else str(part)
    return out or "the file"


def _reason(error: dict[str, Any]) -> str:
    kind, value = error["type"], error.get("input")
    if kind == "missing":
        return "missing"
    if kind == "value_error":
        return str(error["ctx"]["error"])
    if kind in ("float_type", "int_type") and error["loc"][-1] in ("int", "float"):
        return f"expected a number, got {value!r}"
    if kind in _TYPE_NAMES:
        return f"expected {_TYPE_NAMES[kind]}, got {type(value).__name__}"
    return error["msg"]


def validate_plan(data: Any) -> PlanFile:
    """`data` (parsed JSON) as a PlanFile; ValueError("path: reason") for the first
    problem."""
    try:
        return PlanFile.model_validate(data)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        loc = tuple(error["loc"])
        # a number-or-null that is neither: one reason, not one per union member
        raise ValueError(f"{_path(loc)}: {_reason(error)}") from None
