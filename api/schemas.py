"""HTTP request and response bodies (input and output schemas kept apart)."""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from api.settings import BUNDLED_SCENARIOS, VEHICLE_NAME_PATTERN
from gcs_planner.result import PlanResult
from gcs_planner.scenario import UAV_ID_PATTERN

JobStatus = Literal["queued", "running", "done", "failed", "cancelled"]


class _Out(BaseModel):
    model_config = ConfigDict(frozen=True)


class Problem(_Out):
    """Every error answer: `detail` says what is wrong; `errors` lists one
    `field.path: reason` line per problem for invalid input."""

    detail: str
    errors: list[str] = []


class Progress(_Out):
    iteration: int
    total: int


class CancelInfo(_Out):
    requested_while: str  # "queued" or "running"
    outcome: str  # "never ran ...", "stopped: ... at iteration i of n", "result discarded ..."


class PlanLinks(_Out):
    self: str
    plot: str | None = None
    plan_json: str | None = None
    upload: str | None = None
    waypoints: dict[str, str] = {}  # UAV id -> .waypoints URL
    plans: dict[str, str] = {}  # UAV id -> .plan URL


class PlanAccepted(_Out):
    """The answer to POST /plan (202)."""

    id: str
    status: JobStatus
    links: PlanLinks


class PlanSummary(_Out):
    id: str
    status: JobStatus
    scenario: str
    created_at: float  # Unix seconds
    links: PlanLinks


class PlanPublic(_Out):
    """GET /plan/{id}: where the job is and, once done, its result with its verification."""

    id: str
    status: JobStatus
    scenario: str
    algorithm: str | None
    seed: int | None
    created_at: float
    started_at: float | None
    finished_at: float | None
    progress: Progress
    attempts: int
    error: str | None = None  # why it failed
    cancel: CancelInfo | None = None
    result: PlanResult | None = None
    links: PlanLinks


class PlanList(_Out):
    data: list[PlanSummary]
    count: int


class CancelResult(_Out):
    id: str
    status: JobStatus
    previous_status: str
    outcome: str


class UploadRequest(BaseModel):
    """UAV id -> the name of a vehicle configured on the server (GCS_PLANNER_VEHICLES).
    Connection strings are never taken from a request."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    vehicles: Annotated[
        dict[Annotated[str, Field(pattern=UAV_ID_PATTERN)],
             Annotated[str, Field(pattern=VEHICLE_NAME_PATTERN)]],
        Field(min_length=1, max_length=64),
    ]


class VehicleUpload(_Out):
    uav_id: str
    vehicle: str
    accepted: bool
    verified: bool
    items: int
    elapsed_s: float
    autopilot: str | None = None  # "ardupilotmega", "px4", "generic", ...
    error: str | None = None
    error_code: str | None = None  # a MAV_MISSION_RESULT name for refusals by the vehicle
    stage: str | None = None  # where it failed: connect, upload, read-back, ...
    warnings: list[str] = []
    fence_items: int = 0  # geofence items accepted (0: no fence sent)
    fence_verified: bool = False  # the fence read back matched


class UploadResponse(_Out):
    id: str
    ok: bool  # every vehicle accepted and verified its mission
    results: dict[str, VehicleUpload]  # by UAV id


class ScenarioSummary(_Out):
    name: str
    uavs: int | None
    link: str
    error: str | None = None  # the bundled file does not validate


class ScenarioList(_Out):
    data: list[ScenarioSummary]
    count: int


class Health(_Out):
    status: Literal["ok", "degraded"]
    database: bool
    workers: int
    in_flight: int
    capacity: int
    pool_renewals: int


def case1_example() -> dict[str, Any] | None:
    """The paper's Case 1 (Table 2) as the POST /plan example."""
    try:
        return json.loads((BUNDLED_SCENARIOS / "paper-case1.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class PageConfig(_Out):
    """What the operator page needs to know of the server's settings (never a
    connection string or the token)."""

    tile_url: str | None  # GCS_PLANNER_TILE_URL: an XYZ template, None without one
    tile_attribution: str
    uploads_enabled: bool  # a token is configured
    vehicles: list[str]  # configured vehicle names, for the upload form
    max_fleet: int
    max_wait_s: float  # the long poll's limit
    algorithms: list[str]


class TerrainGrid(_Out):
    """Terrain height on a regular grid of the scenario's bounds (the model the
    scenario has, through gcs_planner's terrain height): `z_m[j][i]` at
    (`x_km[i]`, `y_km[j]`), rows south to north."""

    x_km: list[float]
    y_km: list[float]
    z_m: list[list[float]]
    z_min_m: float
    z_max_m: float


class UAVPaths(_Out):
    """One UAV's geometry for the page, local `[x_km, y_km, z_m]`."""

    id: str
    start: tuple[float, float, float]
    target: tuple[float, float, float]
    waypoints_km: list[tuple[float, float, float]]  # the planned ones: start, P1..Pn, target
    track_km: list[tuple[float, float, float]]  # what the autopilot flies (takeoff included)
    times_s: list[float]  # at each track vertex
    mission: dict[str, Any]  # plan.json's "missions" entry (speed, holds, items, ...)


class PlanPaths(_Out):
    id: str
    origin: dict[str, float]
    bounds: dict[str, list[float]]
    vehicle_type: str | None
    uavs: list[UAVPaths]
