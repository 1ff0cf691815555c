"""The operator page at `/` and the JSON it draws from.

- `GET /`: the page (static files of `api/static`, served under `/static`).
- `GET /config`: what the page needs of the settings (tile layer, vehicle names).
- `POST /terrain/grid`, `GET /plan/{id}/terrain`: the terrain height on a grid of the
  bounds, from whatever terrain model the scenario has (`gcs_planner.terrain.terrain_for`:
  analytic or a DEM), for the page's relief map and 3-D surface.
- `POST /scenarios/validate`: the scenario as the service plans it (local points).
- `GET /plan/{id}/paths`: per UAV the planned waypoints, the flown track and what its
  mission commands; `GET /plan/{id}/scenario`: the scenario as submitted.
- `GET /plan/{id}/events`: server-sent events with the job's status and progress.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Annotated, get_args

import numpy as np
from fastapi import APIRouter, Body, Query, Request
from fastapi.responses import FileResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool

from api.deps import EventsDep, SettingsDep, StoreDep
from api.jobs import TRACKS_FILE
from api.routes.plans import MAX_WAIT_S, SCENARIO_EXAMPLES, _done_record, _record
from api.schemas import PageConfig, PlanPaths, Problem, TerrainGrid, UAVPaths
from api.store import JobStore
from gcs_planner.scenario import Algorithm, Scenario, parse_scenario
from gcs_planner.terrain import terrain_for

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
DEFAULT_GRID = 121
MAX_GRID = 401
# An event stream ends after this long (the browser's EventSource reconnects), so an
# abandoned connection never holds the server, and a restart never waits on it.
STREAM_S = 25.0
STREAM_POLL_S = 0.5  # progress is written at most 5 times a second; 2 reads a second
HEARTBEAT_S = 15.0

router = APIRouter(tags=["operator page"])

GridSize = Annotated[int, Query(ge=2, le=MAX_GRID, description="grid nodes per side")]


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-cache"})


@router.get("/config", response_model=PageConfig, summary="Settings the operator page uses")
def page_config(settings: SettingsDep) -> PageConfig:
    return PageConfig(
        tile_url=settings.tile_url, tile_attribution=settings.tile_attribution,
        uploads_enabled=settings.token is not None, vehicles=sorted(settings.vehicles),
        max_fleet=settings.max_fleet, max_wait_s=MAX_WAIT_S,
        algorithms=list(get_args(Algorithm)))


def terrain_grid(scenario: Scenario, n: int) -> TerrainGrid:
    """The scenario's terrain height (m) on n x n nodes spanning its bounds (the one
    terrain interface: the analytic model or a DEM)."""
    x = np.linspace(*scenario.bounds.x_km, n)
    y = np.linspace(*scenario.bounds.y_km, n)
    xx, yy = np.meshgrid(x, y)
    z = np.asarray(terrain_for(scenario).height(xx, yy), dtype=np.float64)
    return TerrainGrid(x_km=x.round(6).tolist(), y_km=y.round(6).tolist(),
                       z_m=z.round(2).tolist(), z_min_m=float(z.min()), z_max_m=float(z.max()))


@router.post("/terrain/grid", response_model=TerrainGrid,
             summary="Terrain grid of a scenario", responses={422: {"model": Problem}})
def scenario_terrain(
    scenario: Annotated[Scenario, Body(openapi_examples=SCENARIO_EXAMPLES)],
    n: GridSize = DEFAULT_GRID,
) -> TerrainGrid:
    """For a scenario being edited (not submitted yet)."""
    return terrain_grid(scenario, n)


@router.post("/scenarios/validate", responses={422: {"model": Problem}},
             summary="A scenario as the service plans it")
def validate_scenario(
    scenario: Annotated[Scenario, Body(openapi_examples=SCENARIO_EXAMPLES)],
) -> dict:
    """The validated scenario: geodetic starts and targets made local, a derived origin
    and bounds filled in, defaults written out; 422 like `POST /plan`. The page edits
    this form."""
    return scenario.model_dump(mode="json")


def _scenario_of(store: JobStore, job_id: str) -> Scenario:
    return parse_scenario(_record(store, job_id).scenario_json)


@router.get("/plan/{job_id}/terrain", response_model=TerrainGrid,
            responses={404: {"model": Problem}}, summary="Terrain grid of a job's scenario")
def job_terrain(job_id: str, store: StoreDep, n: GridSize = DEFAULT_GRID) -> TerrainGrid:
    return terrain_grid(_scenario_of(store, job_id), n)


@router.get("/plan/{job_id}/scenario", responses={404: {"model": Problem}},
            summary="The scenario of a job, as submitted")
def job_scenario(job_id: str, store: StoreDep) -> dict:
    return json.loads(_record(store, job_id).scenario_json)


@router.get("/plan/{job_id}/paths", response_model=PlanPaths,
            responses={404: {"model": Problem}, 409: {"model": Problem}},
            summary="Planned waypoints and flown tracks per UAV")
def job_paths(job_id: str, store: StoreDep) -> PlanPaths:
    record = _done_record(store, job_id)
    scenario = parse_scenario(record.scenario_json)
    result = json.loads(record.result_json or "{}")
    plan_file = store.file(job_id, "plan.json")
    missions = json.loads(plan_file.data).get("missions", {}) if plan_file else {}
    by_mission = {m["uav_id"]: m for m in missions.get("uavs", [])}
    tracks_file = store.file(job_id, TRACKS_FILE)
    tracks = ({t["uav_id"]: t for t in json.loads(tracks_file.data)["uavs"]}
              if tracks_file else {})
    uavs = []
    for uav, planned in zip(scenario.fleet, result.get("uavs", []), strict=True):
        track = tracks.get(uav.id)
        uavs.append(UAVPaths(
            id=uav.id, start=uav.start, target=uav.target,
            waypoints_km=planned["waypoints_km"],
            # a job stored before tracks were kept: the planned polyline
            track_km=track["points_km"] if track else planned["waypoints_km"],
            times_s=track["times_s"] if track else [],
            mission=by_mission.get(uav.id, {})))
    return PlanPaths(id=job_id, origin=scenario.origin.model_dump(),
                     bounds={k: list(v) for k, v in scenario.bounds.model_dump().items()},
                     vehicle_type=missions.get("vehicle_type"), uavs=uavs)


def _event(name: str, data: dict) -> str:
    return f"event: {name}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n"


@router.get("/plan/{job_id}/events", responses={404: {"model": Problem}},
            response_class=StreamingResponse,
            summary="Server-sent events: status and progress until the job finishes")
async def job_events(job_id: str, request: Request, store: StoreDep,
                     events: EventsDep) -> StreamingResponse:
    """`event: progress` with `{status, iteration, total, attempts}` on every change,
    then `event: end` with the final status. A stream lasts at most STREAM_S; the
    browser's EventSource then reconnects."""
    await run_in_threadpool(_record, store, job_id)
    loop = asyncio.get_running_loop()

    async def not_yet() -> bool:
        return False

    async def stream():  # noqa: ANN202 - an async generator of SSE text
        last = None
        started = last_sent = loop.time()
        yield "retry: 1000\n\n"
        while True:
            record = await run_in_threadpool(store.get, job_id)
            if record is None:
                yield _event("end", {"status": "deleted"})
                return
            state = {"status": record.status, "iteration": record.iteration,
                     "total": record.total, "attempts": record.attempts}
            if state != last:
                yield _event("progress", state)
                last, last_sent = state, loop.time()
            if record.finished:
                yield _event("end", {"status": record.status, "error": record.error})
                return
            now = loop.time()
            if now - started > STREAM_S or await request.is_disconnected():
                return
            if now - last_sent > HEARTBEAT_S:
                yield ": keep-alive\n\n"
                last_sent = now
            await events.wait_finished(job_id, STREAM_POLL_S, not_yet)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

