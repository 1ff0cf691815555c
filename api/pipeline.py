"""Scenario -> plan -> missions -> verification on the exported tracks -> files.

Shared by `gcs-planner plan` and the HTTP service's workers (docs/architecture.md,
"The pipeline"). Steps: optimize -> draft the items -> the one schedule
(`gcs_planner.schedule`) on the routes the items fly, with the vehicle's profile ->
the items with that schedule -> the one validity checker (`gcs_planner.validity.
check_plan`) on the tracks the items encode -> the PlanResult, written once from the
schedule and the verification (nothing is overwritten afterwards).

Files (`PlanOutput.files`, keyed by name):
- "plan.json": the PlanResult as indented JSON plus a "missions" section (see
  `plan_document`); deterministic: the same scenario and seed give the same bytes
  except the timing fields in `TIMING_FIELDS`.
- "<uav_id>.waypoints": QGC WPL 110; "<uav_id>.plan": QGroundControl JSON.
- "plot.png": Figures 4 and 5 (only with plot=True; the service draws it on demand).
  `write_outputs` writes it to disk as `plan.png` (see `FILE_NAMES_ON_DISK`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from api.atomic import write_files_atomically
from api.plots import plan_png
from gcs_planner.planner import optimize, plan_result
from gcs_planner.result import FlightTrack, PlanResult
from gcs_planner.scenario import Scenario
from gcs_planner.validity import check_plan
from mission_export.fence import Fence, fence_for, fence_items
from mission_export.missions import MissionSet
from mission_export.missions.sync import draft_missions, finalise_missions, schedule_missions
from mission_export.qgc_plan import format_plan
from mission_export.waypoints import format_waypoints

# plan.json keys (top level) whose values are wall-clock measurements: the only
# bytes that differ between two runs of the same scenario and seed.
TIMING_FIELDS: tuple[str, ...] = ("elapsed_s",)
# `files` key -> file name written by `write_outputs` (the command line names the figure
# plan.png: docs/cli.md).
FILE_NAMES_ON_DISK: dict[str, str] = {"plot.png": "plan.png"}


@dataclass(frozen=True)
class PlanOutput:
    result: PlanResult  # verification and schedule of the exported missions
    missions: MissionSet
    files: dict[str, bytes]  # "plan.json", "plot.png", "<uav_id>.waypoints", "<uav_id>.plan"


def missions_section(missions: MissionSet) -> dict:
    """plan.json's "missions": per UAV what the exported mission commands."""
    return {
        "vehicle_type": missions.vehicle_type,
        "altitude_frame": missions.altitude_frame,
        "arrival_time_s": float(missions.arrival_time_s),
        "arrival_spread_s": float(missions.arrival_spread_s),
        "residual_uncertainty_s": float(missions.residual_uncertainty_s),
        "notes": list(missions.notes),
        "uavs": [
            {
                "uav_id": m.uav_id,
                "speed_mps": float(m.speed_mps),  # DO_CHANGE_SPEED
                "ground_speed_mps": float(m.ground_speed_mps),
                "arrival_s": float(m.arrival_s),
                "time_window_s": [float(t) for t in m.time_window_s],
                "loiter_s": float(m.loiter_s),
                "length_m": float(m.length_m),  # flown: takeoff climb included
                "takeoff_alt_m": float(m.takeoff_alt_m),
                "acceptance_radius_m": float(m.acceptance_radius_m),
                "home_alt_amsl_m": float(m.home_alt_amsl_m),
                "items": len(m.items),
                "files": [f"{m.uav_id}.waypoints", f"{m.uav_id}.plan"],
            }
            for m in missions.missions
        ],
    }


def _finite_or_none(value: Any) -> Any:
    """JSON has no infinity or NaN: such floats become null (a one-UAV fleet's minimum
    separation is infinite), as pydantic's `model_dump_json` writes them."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(v) for v in value]
    return value


def fence_section(fence: Fence) -> dict:
    """plan.json's "fence": what each .plan's geoFence (and an upload) holds."""
    return {
        "items": len(fence_items(fence)),
        "polygons": [{"inclusion": p.inclusion, "vertices": len(p.vertices)}
                     for p in fence.polygons],
        "circles": [{"inclusion": c.inclusion, "center": [c.lat_deg, c.lon_deg],
                     "radius_m": c.radius_m} for c in fence.circles],
        "notes": list(fence.notes),
    }


def plan_document(result: PlanResult, missions: MissionSet, fence: Fence | None = None) -> dict:
    """The content of plan.json: the PlanResult's fields, then "missions" (with the
    geofence every .plan holds and an upload sends, "missions.fence")."""
    doc = result.model_dump(mode="json")
    doc["missions"] = missions_section(missions)
    if fence is not None:
        doc["missions"]["fence"] = fence_section(fence)
    return _finite_or_none(doc)


def plan_json(result: PlanResult, missions: MissionSet, fence: Fence | None = None) -> bytes:
    return (json.dumps(plan_document(result, missions, fence), indent=2, allow_nan=False)
            + "\n").encode()


def tracks_json(missions: MissionSet) -> bytes:
    """The polylines the autopilots will fly, per UAV (the exported missions' tracks):
    `{"uavs": [{"uav_id", "points_km": [[x_km, y_km, z_m], ...], "times_s": [...],
    "cruise_start_index"}]}`. The service stores it beside the mission files so that the
    operator page and the plot drawn on demand show what will be flown."""
    doc = {"uavs": [
        {"uav_id": m.track.uav_id,
         "points_km": np.asarray(m.track.points_km, dtype=np.float64).round(6).tolist(),
         "times_s": np.asarray(m.track.times_s, dtype=np.float64).round(3).tolist(),
         "cruise_start_index": int(m.track.cruise_start_index)}
        for m in missions.missions]}
    return json.dumps(_finite_or_none(doc), separators=(",", ":")).encode()


def tracks_from_json(data: bytes) -> list[FlightTrack]:
    """The inverse of `tracks_json`."""
    return [FlightTrack(uav_id=u["uav_id"], points_km=np.asarray(u["points_km"], dtype=float),
                        times_s=np.asarray(u["times_s"], dtype=float),
                        cruise_start_index=int(u["cruise_start_index"]))
            for u in json.loads(data)["uavs"]]


def run_pipeline(
    scenario: Scenario,
    *,
    algorithm: str | None = None,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    plot: bool = True,
) -> PlanOutput:
    """Plan `scenario`, export its missions, verify the exported tracks, render the files.

    algorithm, seed: override the scenario's planner settings.
    progress(iteration, total): called once per optimizer iteration.
    plot: render "plot.png" (the slowest file; off when the caller does not need it).
    """
    found = optimize(scenario, algorithm=algorithm, seed=seed, progress=progress)
    draft = draft_missions(scenario, {u.id: path for u, path in zip(
        scenario.fleet, found.paths.tolist(), strict=True)})
    schedule = schedule_missions(draft)  # the one schedule, on the routes the items fly
    missions = finalise_missions(draft, schedule)
    tracks = [m.track for m in missions.missions]
    verification = check_plan(scenario, tracks, schedule=schedule, profile=draft.profile,
                              profiles=draft.profiles)
    result = plan_result(scenario, found, schedule, verification)
    fence = fence_for(scenario, tracks)
    files: dict[str, bytes] = {"plan.json": plan_json(result, missions, fence)}
    for m in missions.missions:
        files[f"{m.uav_id}.waypoints"] = format_waypoints(m.items).encode()
        # as mission_export.files.write_mission_files: cruise (fixed wing) or hover
        # (multirotor) speed = the commanded speed
        files[f"{m.uav_id}.plan"] = format_plan(
            m.items, vehicle_type=missions.vehicle_type,  # type: ignore[arg-type]
            cruise_speed_mps=m.speed_mps, hover_speed_mps=m.speed_mps,
            firmware=m.autopilot, fence=fence).encode()  # type: ignore[arg-type]
    if plot:
        files["plot.png"] = plan_png(scenario, result, tracks)
    return PlanOutput(result=result, missions=missions, files=files)


def write_outputs(output: PlanOutput, out_dir: Path) -> list[Path]:
    """Write every file of `output` into `out_dir` (created if needed); return the paths.

    Every file is first written under a temporary name, and only when all are written
    are they renamed into place: a reader never sees half a file, and a failure while
    writing (disk full, permissions) leaves the files of an earlier plan untouched.
    Nothing else in `out_dir` is deleted.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_files_atomically({out_dir / FILE_NAMES_ON_DISK.get(name, name): data
                                   for name, data in output.files.items()})
