"""What the mission export produces (`UAVMission`, `MissionSet`), the route read back
from items (`Route`) and the export's errors."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs_planner.result import FlightTrack
from gcs_planner.schedule import MAX_ACCEPTANCE_RADIUS_M  # noqa: F401 (re-exported)
from gcs_planner.schedule import Route as ScheduleRoute
from mission_export.items import MissionItemInt


class MissionBuildError(ValueError):
    """Paths that cannot become a mission; the message names the UAV and the numbers."""


class WindowGapError(MissionBuildError):
    """The fleet's time windows do not meet and mission.window_gap is "refuse"."""


@dataclass(frozen=True)
class UAVMission:
    """One UAV's mission.

    items: item 0 = home. speed_mps: the commanded speed (DO_CHANGE_SPEED param2;
    equivalent airspeed for fixed wing). ground_speed_mps: mean cruise ground speed.
    arrival_s: the target reached at its acceptance radius (timing model, from the items).
    length_m: the flown polyline from home to the target, takeoff climb included.
    track: the timed local polyline the items encode (cruise_start_index = end of the
    climb; a hold is a repeated vertex); it ends at the target point, which it reaches
    `acceptance_radius_m / ground speed` after `arrival_s`.
    time_window_s: [earliest, latest] arrival for the scenario's speed range.
    loiter_s: seconds held at the end of the climb (0 when the windows meet).
    """

    uav_id: str
    items: list[MissionItemInt]
    speed_mps: float
    ground_speed_mps: float
    arrival_s: float
    length_m: float
    track: FlightTrack
    time_window_s: tuple[float, float]
    loiter_s: float
    takeoff_alt_m: float
    acceptance_radius_m: float
    home_alt_amsl_m: float
    autopilot: str = "ardupilot"  # whose conventions the items follow ("ardupilot", "px4")


@dataclass(frozen=True)
class MissionSet:
    """The fleet's missions.

    arrival_time_s: T*. arrival_spread_s: max - min of the arrivals computed from the
    items with the timing model. residual_uncertainty_s: what the model leaves out
    (docs/missions.md "Residual uncertainty"), the worst UAV's. loiter_s: per UAV, the
    hold absorbing a gap between windows. common_window_s: the windows' intersection,
    None when they do not meet.
    """

    missions: list[UAVMission]
    arrival_time_s: float
    arrival_spread_s: float
    residual_uncertainty_s: float
    loiter_s: dict[str, float]
    common_window_s: tuple[float, float] | None
    vehicle_type: str
    altitude_frame: str
    notes: list[str] = field(default_factory=list)

    def mission(self, uav_id: str) -> UAVMission:
        for m in self.missions:
            if m.uav_id == uav_id:
                return m
        raise KeyError(uav_id)


@dataclass(frozen=True)
class Route(ScheduleRoute):
    """A mission's items read back as the flown route (`gcs_planner.schedule.Route`, what
    the timing model needs) and what its DO_CHANGE_SPEED says.

    points_km: (M, 3) home, end of climb, [hold repeat], waypoints (terrain-following
    segments sampled every <= 100 m), target. hold_s: (M-1,) per segment.
    speed_mps, speed_type: the first DO_CHANGE_SPEED's param2 and param1 (None: none).
    """

    speed_mps: float | None = None
    speed_type: float | None = None

