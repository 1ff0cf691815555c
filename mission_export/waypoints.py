"""QGC WPL 110 `.waypoints` files (QGroundControl's legacy text format, Mission Planner's).

Layout: the header line `QGC WPL 110`, then one item per line with 12 tab-separated
fields: seq, current, frame, command, param1..param4, latitude (deg), longitude (deg),
altitude (m, in the frame's reference), autocontinue. Line 0 is home (ArduPilot
overwrites it with the arming position). LF line endings.

Latitude and longitude are written with 8 decimals, which keeps MISSION_ITEM_INT's
1e-7 degree exactly (pymavlink's own writer keeps 6: ~5 cm lost). Params and altitudes
are written with the shortest text that reads back to the same float; NaN as `NaN`
(Python, Qt's toDouble and .NET's invariant culture all read it).

The reader is strict: a wrong header, a wrong field count, a non-number, an unknown
frame or command, a sequence gap or an out-of-range coordinate is refused with a
`WaypointsFormatError` naming the line and the field.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import IO

from pymavlink.dialects.v20 import common as mavlink

from mission_export.items import (
    SUPPORTED_FRAMES,
    MissionItemInt,
    deg_to_e7,
)

HEADER = "QGC WPL 110"
FIELDS = (
    "seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
    "latitude", "longitude", "altitude", "autocontinue",
)
KNOWN_COMMANDS = frozenset(mavlink.enums["MAV_CMD"]) - {mavlink.MAV_CMD_ENUM_END}


class WaypointsFormatError(ValueError):
    """A malformed `.waypoints` file or an item that cannot be written.

    line: 1-based line number in the file (None when writing); field: the field name.
    """

    def __init__(self, message: str, *, line: int | None = None, field: str | None = None):
        where = []
        if line is not None:
            where.append(f"line {line}")
        if field is not None:
            where.append(f"field {field}")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)
        self.line = line
        self.field = field


def _num(value: float, field: str) -> str:
    v = float(value)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        raise WaypointsFormatError(f"{v} cannot be written", field=field)
    text = repr(v)
    if "e" in text or "E" in text:  # keep plain decimals for every reader
        text = f"{v:.15f}".rstrip("0")
        text = text + "0" if text.endswith(".") else text
    return text


def _line(item: MissionItemInt) -> str:
    return "\t".join(
        (
            str(int(item.seq)),
            str(int(item.current)),
            str(int(item.frame)),
            str(int(item.command)),
            _num(item.param1, "param1"),
            _num(item.param2, "param2"),
            _num(item.param3, "param3"),
            _num(item.param4, "param4"),
            f"{item.x / 1e7:.8f}",
            f"{item.y / 1e7:.8f}",
            _num(item.z, "altitude"),
            str(int(item.autocontinue)),
        )
    )


def format_waypoints(items: Iterable[MissionItemInt]) -> str:
    """The `.waypoints` text for `items` (item 0 = home), LF line endings."""
    items = list(items)
    for i, item in enumerate(items):
        if item.seq != i:
            raise WaypointsFormatError(f"item {i} has seq {item.seq}; seq must run 0, 1, 2, ...")
        if item.frame not in SUPPORTED_FRAMES:
            raise WaypointsFormatError(f"item {i}: unsupported frame {item.frame}", field="frame")
        if abs(item.x) > 900_000_000 or abs(item.y) > 1_800_000_000:
            raise WaypointsFormatError(
                f"item {i}: latitude {item.x / 1e7} / longitude {item.y / 1e7} out of range",
                field="latitude" if abs(item.x) > 900_000_000 else "longitude",
            )
    return "".join([HEADER, "\n"] + [_line(item) + "\n" for item in items])


def write_waypoints(path_or_file: str | Path | IO[str], items: Iterable[MissionItemInt]) -> None:
    """Write `items` as a QGC WPL 110 file to a path or an open text file."""
    text = format_waypoints(items)
    if isinstance(path_or_file, str | Path):
        with open(path_or_file, "w", encoding="ascii", newline="\n") as f:
            f.write(text)
    else:
        path_or_file.write(text)


def _int(text: str, line: int, field: str, allowed: Iterable[int] | None = None) -> int:
    try:
        if "_" in text:  # Python reads "1_0" as 10; QGroundControl and Mission Planner do not
            raise ValueError(text)
        value = int(text)
    except ValueError:
        raise WaypointsFormatError(f"{text!r} is not an integer", line=line, field=field) from None
    if allowed is not None and value not in allowed:
        raise WaypointsFormatError(f"{value} is not one of {sorted(allowed)}", line=line,
                                   field=field)
    return value


def _float(text: str, line: int, field: str, *, allow_nan: bool) -> float:
    try:
        if "_" in text:  # Python reads "1_5.0" as 15.0; other readers do not
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise WaypointsFormatError(f"{text!r} is not a number", line=line, field=field) from None
    if math.isinf(value) or (math.isnan(value) and not allow_nan):
        raise WaypointsFormatError(f"{text!r} is not a finite number", line=line, field=field)
    return value


def _parse_line(text: str, line: int, expected_seq: int) -> MissionItemInt:
    fields = text.split()
    if len(fields) != len(FIELDS):
        raise WaypointsFormatError(
            f"expected {len(FIELDS)} tab-separated fields ({', '.join(FIELDS)}), "
            f"got {len(fields)}",
            line=line,
        )
    seq = _int(fields[0], line, "seq")
    if seq != expected_seq:
        raise WaypointsFormatError(f"is {seq}, expected {expected_seq} (items must be numbered "
                                   "0, 1, 2, ... in order)", line=line, field="seq")
    current = _int(fields[1], line, "current", (0, 1))
    frame = _int(fields[2], line, "frame")
    if frame not in SUPPORTED_FRAMES:
        name = mavlink.enums["MAV_FRAME"].get(frame)
        known = f" ({name.name})" if name is not None else ""
        raise WaypointsFormatError(
            f"frame {frame}{known} is not a mission frame; supported: "
            + ", ".join(f"{k} {v}" for k, v in sorted(SUPPORTED_FRAMES.items())),
            line=line, field="frame",
        )
    command = _int(fields[3], line, "command")
    if command not in KNOWN_COMMANDS:
        raise WaypointsFormatError(f"{command} is not a MAV_CMD", line=line, field="command")
    params = [_float(fields[4 + k], line, f"param{k + 1}", allow_nan=True) for k in range(4)]
    lat = _float(fields[8], line, "latitude", allow_nan=False)
    lon = _float(fields[9], line, "longitude", allow_nan=False)
    alt = _float(fields[10], line, "altitude", allow_nan=False)
    if not -90.0 <= lat <= 90.0:
        raise WaypointsFormatError(f"{lat} is outside [-90, 90] degrees", line=line,
                                   field="latitude")
    if not -180.0 <= lon <= 180.0:
        raise WaypointsFormatError(f"{lon} is outside [-180, 180] degrees", line=line,
                                   field="longitude")
    autocontinue = _int(fields[11], line, "autocontinue", (0, 1))
    return MissionItemInt(
        seq=seq, frame=frame, command=command, current=current, autocontinue=autocontinue,
        param1=params[0], param2=params[1], param3=params[2], param4=params[3],
        x=deg_to_e7(lat), y=deg_to_e7(lon), z=alt,
    )


def parse_waypoints(text: str) -> list[MissionItemInt]:
    """Items of a QGC WPL 110 text. Blank lines and `#` comment lines are skipped
    (as pymavlink does); CRLF endings (Windows tools) are accepted on reading, and so is
    a leading byte-order mark."""
    lines = text.removeprefix("\ufeff").splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip()[:40] if lines else "an empty file"
        raise WaypointsFormatError(f"the first line must be {HEADER!r}, got {got!r}", line=1)
    items: list[MissionItemInt] = []
    for number, raw in enumerate(lines[1:], start=2):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        items.append(_parse_line(stripped, number, len(items)))
    if not items:
        raise WaypointsFormatError("the file holds no items (line 0 must be home)")
    return items


def read_waypoints(path: str | Path) -> list[MissionItemInt]:
    """Read a `.waypoints` file; errors name the file, the line and the field."""
    p = Path(path)
    try:
        # utf-8-sig: a file saved by a Windows editor may start with a byte-order mark
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise WaypointsFormatError(f"{p}: not a text file ({exc.reason})") from None
    try:
        return parse_waypoints(text)
    except WaypointsFormatError as exc:
        err = WaypointsFormatError(f"{p}: {exc}")
        err.line, err.field = exc.line, exc.field
        raise err from None

