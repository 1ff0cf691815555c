"""Planned paths + the fleet's common arrival time -> synchronised MAVLink missions.

Per UAV the items are (docs/missions.md):
  0 home: the UAV's start, MAV_FRAME_GLOBAL, altitude AMSL. A start below the model
    terrain (the paper's z = 0 starts lie up to 2.2 m under eq. (1)) is on the ground:
    home takes the terrain height there.
  1 NAV_TAKEOFF to `takeoff_alt_m` above home, always in GLOBAL_RELATIVE_ALT (ArduPlane
    takes the takeoff altitude relative to home whatever the frame). Its lat/lon is where
    the timing model puts the end of the climb: for a plane, the measured takeoff
    distance along the bearing to the first waypoint (ArduPlane ignores lat/lon and
    climbs along its launch heading: launch towards the first waypoint); for a
    multirotor, above home.
  2 DO_CHANGE_SPEED (frame MISSION as QGroundControl writes it; ArduPilot stores it as 0):
    param1 0 airspeed (fixed wing) / 1 ground speed (multirotor), param2 the synchronised
    speed, param3 -1 (throttle unchanged).
  [NAV_LOITER_TIME at the end of the climb, for a UAV that would arrive early when the
    time windows do not meet (mission.window_gap "loiter")]
  the waypoints P1..Pn (NAV_WAYPOINT), the target (NAV_WAYPOINT, param2 = acceptance
  radius, set explicitly), the end action (none, NAV_LOITER_UNLIM, RTL, NAV_LAND).

Altitude frames (mission.altitude_frame): "relative" GLOBAL_RELATIVE_ALT (3), altitude
above home; "amsl" GLOBAL (0); "terrain" GLOBAL_TERRAIN_ALT (10), altitude above the
scenario's model terrain (meaningful on a vehicle only where the model is the real
terrain). The plain frames, not the *_INT twins (ArduPilot normalises 6 -> 3 anyway).

Synchronisation: every UAV's route is first turned into items and read back
(`route_from_items`); its arrival window for the scenario's speed range comes from the
timing model (`gcs_planner.timing`) on that route, takeoff included. T* is the
earliest time in the intersection of the windows; each UAV's speed solves
arrival(v) = T* (v = L / T* when takeoff and acceptance radius are zero). Where the
windows do not meet, T* is the latest earliest arrival and the early UAVs fly their
slowest speed and hold the rest at the end of the climb, or the build is refused
(window_gap "refuse") with the numbers. Every figure reported (arrivals, spread, length,
track) is computed from the items, so it is what the files encode.

The package: `build` (path -> items), `route` (items -> flown route and its timing),
`sync` (T*, speeds, holds; `build_missions`), `checks` (takeoff climb),
`model` (the result types and errors). Its public names are re-exported here.
"""

from mission_export.missions.build import (
    ALTITUDE_FRAMES,
    START_ABOVE_GROUND_NOTE_M,
    TAKEOFF_MARGIN_M,
    TAKEOFF_MAX_FRACTION,
)
from mission_export.missions.checks import (
    CLIMB_CLEARANCE_FRACTION,
    CLIMB_SAMPLE_M,
    takeoff_climb_reasons,
)
from mission_export.missions.model import (
    MAX_ACCEPTANCE_RADIUS_M,
    MissionBuildError,
    MissionSet,
    Route,
    UAVMission,
    WindowGapError,
)
from mission_export.missions.route import (
    TERRAIN_SAMPLE_M,
    route_from_items,
    times_from_route,
    track_from_items,
)
from mission_export.missions.sync import build_missions, build_missions_from_plan

__all__ = [
    "ALTITUDE_FRAMES", "CLIMB_CLEARANCE_FRACTION", "CLIMB_SAMPLE_M",
    "MAX_ACCEPTANCE_RADIUS_M", "START_ABOVE_GROUND_NOTE_M",
    "TAKEOFF_MARGIN_M", "TAKEOFF_MAX_FRACTION", "TERRAIN_SAMPLE_M", "MissionBuildError",
    "MissionSet", "Route", "UAVMission", "WindowGapError", "build_missions",
    "build_missions_from_plan",
    "route_from_items", "takeoff_climb_reasons", "times_from_route", "track_from_items",
]
