"""`gcs-planner upload DIR --vehicle uav1=udpin:127.0.0.1:14550 ...`

Reads DIR/<vehicle>.waypoints for every --vehicle, uploads them all at once over
MAVLink, reads each back, prints one line per vehicle (then its warnings) and
exits 0 only if every vehicle accepted and verified its mission. Unreadable
files stop everything before any vehicle is contacted: a fleet mission is not
half-uploaded because of a typo.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

from mission_export.items import MissionItemInt
from mission_export.mavlink_link import LinkError, parse_connection
from mission_export.upload import (
    HOME_ITEM_POLICIES,
    MissionUploadError,
    UploadOptions,
    UploadResult,
    upload_missions,
    validate_mission,
)

VEHICLE_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _vehicle_spec(text: str) -> tuple[str, str]:
    name, sep, connection = text.partition("=")
    if not sep or not name or not connection:
        raise argparse.ArgumentTypeError(
            f"--vehicle {text!r}: expected NAME=CONNECTION, e.g. uav1=udpin:127.0.0.1:14550")
    if not VEHICLE_NAME.match(name):
        raise argparse.ArgumentTypeError(
            f"--vehicle {text!r}: name {name!r} may only use letters, digits, '_', '-', '.'")
    try:
        parse_connection(connection)
    except LinkError as exc:
        raise argparse.ArgumentTypeError(f"--vehicle {name}: {exc}") from None
    return name, connection


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a positive number of seconds")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, metavar="DIR",
                        help="directory holding <vehicle>.waypoints (from `gcs-planner plan`)")
    parser.add_argument("--vehicle", dest="vehicles", action="append", type=_vehicle_spec,
                        required=True, metavar="NAME=CONNECTION",
                        help="vehicle and its pymavlink connection (udpin:HOST:PORT, "
                             "udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyACM0[,BAUD]); repeat "
                             "for each vehicle")
    parser.add_argument("--set-speed-limits", action="store_true",
                        help="widen the autopilot's speed limits (e.g. ArduPlane AIRSPEED_MAX) "
                             "to the mission's DO_CHANGE_SPEED instead of refusing")
    parser.add_argument("--timeout", type=_positive_seconds, default=60.0, metavar="S",
                        help="give up on a vehicle after S seconds in all (default 60)")
    parser.add_argument("--heartbeat-timeout", type=_positive_seconds, default=5.0, metavar="S",
                        help="wait at most S seconds for a vehicle's HEARTBEAT (default 5)")
    parser.add_argument("--home-item", choices=HOME_ITEM_POLICIES, default="auto",
                        help="upload item 0 (home): auto = only to ArduPilot (default)")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip reading the mission (and fence) back")
    parser.add_argument("--no-fence", action="store_true",
                        help="upload only the mission, not the geofence of <vehicle>.plan")
    parser.add_argument("--json", action="store_true",
                        help="print the results as JSON instead of lines")


def _read_missions(directory: Path, names: list[str]) -> tuple[dict, list[str]]:
    from mission_export.waypoints import read_waypoints  # lands with the exporter

    missions: dict[str, list[MissionItemInt]] = {}
    problems: list[str] = []
    for name in names:
        path = directory / f"{name}.waypoints"
        try:
            missions[name] = read_waypoints(path)
            validate_mission(missions[name], name)  # e.g. a deleted home line
        except FileNotFoundError:
            problems.append(f"--vehicle {name}: {path} does not exist")
        except (OSError, ValueError) as exc:
            problems.append(f"--vehicle {name}: {exc}")
        except MissionUploadError as exc:
            problems.append(f"--vehicle {name}: {path}: {exc.detail}")
    return missions, problems


def _read_fences(directory: Path, names: list[str]) -> tuple[dict, list[str]]:
    """The fence items of each <vehicle>.plan's geoFence (none without a .plan file)."""
    from mission_export.fence import fence_items
    from mission_export.qgc_plan import PlanFormatError, read_plan

    fences: dict[str, list[MissionItemInt]] = {}
    problems: list[str] = []
    for name in names:
        path = directory / f"{name}.plan"
        if not path.exists():
            continue
        try:
            fence = read_plan(path).fence
        except (OSError, PlanFormatError) as exc:
            problems.append(f"--vehicle {name}: {exc}")
            continue
        if fence:
            fences[name] = fence_items(fence)
    return fences, problems


def format_result(result: UploadResult) -> str:
    """One line: name, OK/FAILED, items, verified, autopilot, time; or the error."""
    if result.ok:
        check = "verified" if result.verified else "not verified"
        fence = ""
        if result.fence_items:
            fence = (f", fence {result.fence_items} items "
                     f"{'verified' if result.fence_verified else 'not verified'}")
        return (f"{result.vehicle}: OK {result.items} items {check}{fence} "
                f"({result.autopilot}, {result.elapsed_s:.2f} s)")
    return f"{result.vehicle}: FAILED {result.error} ({result.elapsed_s:.2f} s)"


def run(args: argparse.Namespace) -> int:
    names = [name for name, _connection in args.vehicles]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        print(f"error: --vehicle {', '.join(duplicates)} given more than once", file=sys.stderr)
        return EXIT_BAD_INPUT
    connections = [connection.strip() for _name, connection in args.vehicles]
    shared = sorted({c for c in connections if connections.count(c) > 1})
    if shared:
        print(f"error: --vehicle connection {', '.join(shared)} given to more than one vehicle",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if not args.dir.is_dir():
        print(f"error: DIR {args.dir} is not a directory", file=sys.stderr)
        return EXIT_BAD_INPUT
    missions, problems = _read_missions(args.dir, names)
    fences: dict = {}
    if not args.no_fence:
        fences, fence_problems = _read_fences(args.dir, names)
        problems += fence_problems
    if problems:
        for problem in problems:
            print(f"error: {problem}", file=sys.stderr)
        print("error: nothing uploaded", file=sys.stderr)
        return EXIT_BAD_INPUT
    options = UploadOptions(total_timeout_s=args.timeout,
                            heartbeat_timeout_s=min(args.heartbeat_timeout, args.timeout),
                            set_speed_limits=args.set_speed_limits,
                            home_item=args.home_item, verify=not args.no_verify)
    results = upload_missions(missions, dict(args.vehicles), options=options, fences=fences)
    if args.json:
        print(json.dumps({"results": [r.to_dict() for r in results.values()]}, indent=2))
    else:
        for result in results.values():
            print(format_result(result))
            for warning in result.warnings:
                print(f"  warning: {warning}")
    return EXIT_OK if all(r.ok for r in results.values()) else EXIT_FAILED
