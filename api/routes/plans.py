"""/plan: submit a scenario, follow the job, fetch its files, cancel it, upload it."""

from __future__ import annotations

import json
import threading
from contextlib import ExitStack
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Query, Response, status
from starlette.concurrency import run_in_threadpool

from api.deps import EventsDep, MetricsDep, PoolDep, SettingsDep, StoreDep, UploadAuthDep
from api.jobs import PlanJob, media_type
from api.plot_cache import plot_png
from api.pool import PoolClosed, QueueFull
from api.problems import problem
from api.schemas import (
    CancelInfo,
    CancelResult,
    JobStatus,
    PlanAccepted,
    PlanLinks,
    PlanList,
    PlanPublic,
    PlanSummary,
    Problem,
    Progress,
    UploadRequest,
    UploadResponse,
    VehicleUpload,
    case1_example,
)
from api.store import JobRecord, JobStore
from gcs_planner.result import PlanResult
from gcs_planner.scenario import Algorithm, Scenario
from mission_export.fence import fence_items
from mission_export.qgc_plan import parse_plan
from mission_export.upload import UploadOptions, upload_missions
from mission_export.waypoints import parse_waypoints

router = APIRouter(prefix="/plan", tags=["plans"])

MISSION_SUFFIXES = (".waypoints", ".plan")
_CASE1 = case1_example()
SCENARIO_EXAMPLES: dict[str, Any] = (
    {"paper-case1": {"summary": "The paper's Case 1 (Table 2): 3 UAVs", "value": _CASE1}}
    if _CASE1 else {}
)


def _fleet_ids(record: JobRecord) -> list[str]:
    return [uav["id"] for uav in json.loads(record.scenario_json)["fleet"]]


def _links(record: JobRecord) -> PlanLinks:
    base = f"/plan/{record.id}"
    if record.status != "done":
        return PlanLinks(self=base)
    ids = _fleet_ids(record)
    return PlanLinks(
        self=base, plot=f"{base}/plot.png", plan_json=f"{base}/plan.json",
        upload=f"{base}/upload",
        waypoints={u: f"{base}/missions/{u}.waypoints" for u in ids},
        plans={u: f"{base}/missions/{u}.plan" for u in ids},
    )


def _public(record: JobRecord) -> PlanPublic:
    cancel = None
    if record.status == "cancelled" and record.cancel_requested_while:
        cancel = CancelInfo(requested_while=record.cancel_requested_while,
                            outcome=record.cancel_outcome or "")
    result = (PlanResult.model_validate_json(record.result_json)
              if record.status == "done" and record.result_json else None)
    return PlanPublic(
        id=record.id, status=record.status, scenario=record.scenario_name,
        algorithm=record.algorithm, seed=record.seed, created_at=record.created_at,
        started_at=record.started_at, finished_at=record.finished_at,
        progress=Progress(iteration=record.iteration, total=record.total),
        attempts=record.attempts, error=record.error, cancel=cancel, result=result,
        links=_links(record),
    )


def _record(store: JobStore, job_id: str) -> JobRecord:
    record = store.get(job_id)
    if record is None:
        raise problem(404, f"no plan job {job_id!r}")
    return record


def _done_record(store: JobStore, job_id: str) -> JobRecord:
    record = _record(store, job_id)
    if record.status != "done":
        why = f": {record.error}" if record.error else ""
        raise problem(409, f"plan {job_id} is {record.status}{why}; files exist once it is done")
    return record


_ERRORS = {
    404: {"model": Problem, "description": "No such job"},
    409: {"model": Problem, "description": "The job is not done"},
}


def _job_link(operation_id: str, description: str) -> dict[str, Any]:
    return {"operationId": operation_id, "parameters": {"job_id": "$response.body#/id"},
            "description": description}


# OpenAPI links from the accepted job to what can be done with it (clients and
# stateful API testers follow them).
ACCEPTED_LINKS = {
    "GetPlan": _job_link("get_plan_plan__job_id__get", "status, progress and result"),
    "CancelPlan": _job_link("cancel_plan_plan__job_id__delete", "cancel the job"),
    "GetPlot": _job_link("get_plot_plan__job_id__plot_png_get", "the figure, once done"),
    "GetPlanJson": _job_link("get_plan_json_plan__job_id__plan_json_get",
                             "plan.json, once done"),
    "UploadPlan": _job_link("upload_plan_plan__job_id__upload_post",
                            "upload the missions, once done"),
}


@router.post(
    "", status_code=status.HTTP_202_ACCEPTED, response_model=PlanAccepted,
    summary="Plan a scenario",
    responses={
        202: {"links": ACCEPTED_LINKS},
        400: {"model": Problem, "description": "Malformed JSON"},
        413: {"model": Problem, "description": "Body larger than GCS_PLANNER_MAX_BODY_BYTES"},
        422: {"model": Problem, "description": "Invalid scenario: one line per field"},
        429: {"model": Problem, "description": "Queue full; see Retry-After"},
    },
)
def create_plan(
    scenario: Annotated[Scenario, Body(openapi_examples=SCENARIO_EXAMPLES)],
    response: Response,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
    algorithm: Annotated[Algorithm | None, Query(description="override planner.algorithm")
                         ] = None,
    seed: Annotated[int | None, Query(ge=0, le=2**63 - 1,
                                      description="override planner.seed")] = None,
) -> PlanAccepted:
    """Validate the scenario and queue it; the answer's `links.self` is where to poll."""
    if len(scenario.fleet) > settings.max_fleet:
        raise problem(422, "fleet too large", [
            f"fleet: {len(scenario.fleet)} UAVs; this server plans at most"
            f" {settings.max_fleet} (GCS_PLANNER_MAX_FLEET)"])
    if pool.in_flight >= pool.capacity:  # cheap early answer; submit() checks again
        raise _queue_full(pool.in_flight, pool.capacity, pool.retry_after_s())
    record = store.create(
        scenario_name=scenario.name, scenario_json=scenario.model_dump_json(),
        algorithm=algorithm, seed=seed, total=scenario.planner.iterations)
    try:
        pool.submit(PlanJob(record.id, record.scenario_json, algorithm, seed))
    except QueueFull as exc:
        store.discard(record.id)
        raise _queue_full(pool.in_flight, pool.capacity, exc.retry_after_s) from None
    except PoolClosed as exc:
        store.discard(record.id)
        raise problem(503, str(exc), headers={"Retry-After": "5"}) from None
    response.headers["Location"] = f"/plan/{record.id}"
    return PlanAccepted(id=record.id, status="queued", links=_links(record))


def _queue_full(in_flight: int, capacity: int, retry_after_s: int) -> HTTPException:
    return problem(429, f"queue full: {in_flight} jobs queued or running, capacity {capacity};"
                        f" retry in {retry_after_s} s", headers={"Retry-After": str(retry_after_s)})


# SQLite's OFFSET is a signed 64-bit integer.
MAX_OFFSET = 2**63 - 1


@router.get("", response_model=PlanList, summary="List plan jobs, newest first")
def list_plans(
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_OFFSET)] = 0,
    status_: Annotated[JobStatus | None, Query(alias="status")] = None,
) -> PlanList:
    records, count = store.list_jobs(limit=limit, offset=offset, status=status_)
    return PlanList(count=count, data=[
        PlanSummary(id=r.id, status=r.status, scenario=r.scenario_name,
                    created_at=r.created_at, links=_links(r)) for r in records])


MAX_WAIT_S = 60.0


@router.get("/{job_id}", response_model=PlanPublic, responses=_ERRORS,
            summary="Status, progress and result of a plan job")
async def get_plan(
    job_id: str,
    store: StoreDep,
    events: EventsDep,
    wait_s: Annotated[float, Query(ge=0.0, le=MAX_WAIT_S, description=(
        "long poll: answer when the job finishes (done, failed, cancelled) or after"
        " this many seconds, whichever comes first"))] = 0.0,
) -> PlanPublic:
    record = await run_in_threadpool(_record, store, job_id)
    if wait_s > 0 and not record.finished:
        async def finished() -> bool:
            current = await run_in_threadpool(store.get, job_id)
            return current is None or current.finished

        await events.wait_finished(job_id, wait_s, finished)
        record = await run_in_threadpool(_record, store, job_id)
    return await run_in_threadpool(_public, record)


@router.delete("/{job_id}", response_model=CancelResult, responses=_ERRORS,
               summary="Cancel a plan job")
def cancel_plan(
    job_id: str, store: StoreDep, pool: PoolDep,
    purge: Annotated[bool, Query(description=(
        "remove a finished job (done, failed, cancelled) and its files from the store;"
        " 409 while it is queued or running (cancel it first)"))] = False,
) -> CancelResult:
    """Queued: it never runs. Running: the worker stops at its next optimizer iteration
    (a result that still arrives is discarded). `outcome` says which. With `purge`, a
    finished job is deleted instead."""
    record = _record(store, job_id)
    if purge:
        removed = store.delete(job_id)
        if removed is None:
            raise problem(409, f"plan {job_id} is {record.status}; cancel it before"
                               " deleting it (DELETE without purge)")
        return CancelResult(id=job_id, status=record.status, previous_status=record.status,
                            outcome=f"deleted with its {removed} files")
    if record.status == "cancelled":
        return CancelResult(id=job_id, status="cancelled",
                            previous_status=record.cancel_requested_while or "cancelled",
                            outcome=record.cancel_outcome or "")
    previous = pool.cancel(job_id)
    if previous is None:
        record = _record(store, job_id)
        raise problem(409, f"plan {job_id} is already {record.status}; nothing to cancel")
    record = _record(store, job_id)
    return CancelResult(id=job_id, status="cancelled", previous_status=previous,
                        outcome=record.cancel_outcome or "")


def _file_response(store: JobStore, job_id: str, name: str, *, download: bool) -> Response:
    stored = store.file(job_id, name)
    if stored is None:
        raise problem(404, f"plan {job_id} has no file {name!r}")
    headers = {"Content-Disposition": f'attachment; filename="{name}"'} if download else {}
    return Response(stored.data, media_type=media_type(name), headers=headers)


@router.get("/{job_id}/missions/{filename}", response_class=Response, responses={
    **_ERRORS,
    200: {"content": {"text/plain": {}, "application/json": {}},
          "description": "`<uav>.waypoints` (QGC WPL 110) or `<uav>.plan` (QGroundControl)"},
}, summary="A UAV's mission file")
def get_mission_file(job_id: str, filename: str, store: StoreDep) -> Response:
    suffix = next((s for s in MISSION_SUFFIXES if filename.endswith(s)), None)
    if suffix is None:
        raise problem(404, f"no mission file {filename!r}: use <uav>.waypoints or <uav>.plan")
    uav = filename.removesuffix(suffix)
    record = _record(store, job_id)
    ids = _fleet_ids(record)
    if uav not in ids:
        raise problem(404, f"no UAV {uav!r} in plan {job_id} (its fleet: {', '.join(ids)})")
    _done_record(store, job_id)
    return _file_response(store, job_id, filename, download=True)


@router.get("/{job_id}/plot.png", response_class=Response, responses={
    **_ERRORS, 200: {"content": {"image/png": {}}}}, summary="3-D view, map and convergence")
def get_plot(job_id: str, store: StoreDep) -> Response:
    """Drawn on the first request and stored; later requests read it back."""
    return Response(plot_png(store, _done_record(store, job_id)), media_type="image/png")


@router.get("/{job_id}/plan.json", response_class=Response, responses={
    **_ERRORS, 200: {"content": {"application/json": {}}}}, summary="plan.json as written")
def get_plan_json(job_id: str, store: StoreDep) -> Response:
    _done_record(store, job_id)
    return _file_response(store, job_id, "plan.json", download=True)


# One upload at a time per configured vehicle (a second one would interleave the
# mission protocol on the same link).
_vehicle_locks: dict[str, threading.Lock] = {}
_vehicle_locks_guard = threading.Lock()


def _vehicle_lock(name: str) -> threading.Lock:
    with _vehicle_locks_guard:
        return _vehicle_locks.setdefault(name, threading.Lock())


@router.post("/{job_id}/upload", response_model=UploadResponse, responses={
    **_ERRORS,
    401: {"model": Problem, "description": "No bearer token"},
    403: {"model": Problem, "description": "Wrong token"},
    422: {"model": Problem, "description": "Unknown UAV or unconfigured vehicle name"},
    502: {"model": Problem, "description": "The uploader failed as a whole"},
    503: {"model": Problem, "description": "Uploads disabled: no token configured"},
}, summary="Upload the missions to configured vehicles")
def upload_plan(
    job_id: str,
    body: Annotated[UploadRequest, Body(openapi_examples={
        "two": {"summary": "UAV id -> configured vehicle name",
                "value": {"vehicles": {"uav1": "sitl1", "uav2": "sitl2"}}}})],
    _auth: UploadAuthDep,
    store: StoreDep,
    settings: SettingsDep,
    metrics: MetricsDep,
) -> UploadResponse:
    """Uploads each UAV's mission to the vehicle named for it in GCS_PLANNER_VEHICLES
    and reads it back; one result per vehicle."""
    record = _done_record(store, job_id)
    ids = _fleet_ids(record)
    errors = []
    for uav, name in body.vehicles.items():
        if uav not in ids:
            errors.append(f"vehicles.{uav}: no such UAV in plan {job_id} (its fleet:"
                          f" {', '.join(ids)})")
        if name not in settings.vehicles:
            known = ", ".join(sorted(settings.vehicles)) or "none"
            errors.append(f"vehicles.{uav}: vehicle {name!r} is not configured on this server"
                          f" (configured: {known})")
    names = list(body.vehicles.values())
    for name in sorted({n for n in names if names.count(n) > 1}):
        errors.append(f"vehicles: vehicle {name!r} is given to more than one UAV")
    if errors:
        raise problem(422, "invalid upload request", errors)

    missions = {}
    fences = {}
    for uav in body.vehicles:
        stored = store.file(job_id, f"{uav}.waypoints")
        if stored is None:
            raise problem(404, f"plan {job_id} has no mission for {uav!r}")
        missions[uav] = parse_waypoints(stored.data.decode("utf-8"))
        plan_file = store.file(job_id, f"{uav}.plan")
        if plan_file is not None:  # its geoFence goes up with the mission
            fence = parse_plan(plan_file.data.decode("utf-8")).fence
            if fence:
                fences[uav] = fence_items(fence)
    connections = {uav: settings.vehicles[name] for uav, name in body.vehicles.items()}

    with ExitStack() as held:
        for name in sorted(set(names)):
            lock = _vehicle_lock(name)
            if not lock.acquire(blocking=False):
                raise problem(409, f"vehicle {name!r} is busy with another upload; try again")
            held.callback(lock.release)
        try:
            results = upload_missions(
                missions, connections,
                options=UploadOptions(total_timeout_s=settings.upload_timeout_s),
                fences=fences)
        except Exception as exc:  # the uploader reports per vehicle; this is a total failure
            metrics.uploads.labels("error").inc()
            raise problem(502, f"upload failed: {type(exc).__name__}: {exc}") from exc

    out = {}
    for uav, name in body.vehicles.items():
        r = results.get(uav)
        if r is None:
            out[uav] = VehicleUpload(uav_id=uav, vehicle=name, accepted=False, verified=False,
                                     items=0, elapsed_s=0.0, error="no result from uploader")
            continue
        out[uav] = VehicleUpload(
            uav_id=uav, vehicle=name, accepted=bool(r.accepted), verified=bool(r.verified),
            items=int(r.items), elapsed_s=float(r.elapsed_s), autopilot=r.autopilot,
            error=r.error, error_code=r.error_code, stage=r.stage,
            warnings=[str(w) for w in r.warnings], fence_items=int(r.fence_items),
            fence_verified=bool(r.fence_verified))
    ok = all(v.accepted and v.verified and v.error is None for v in out.values())
    for v in out.values():
        metrics.uploads.labels("verified" if v.accepted and v.verified and v.error is None
                               else "failed").inc()
    return UploadResponse(id=job_id, ok=ok, results=out)

