"""The FastAPI application: `create_app(settings)` wires store, pool, metrics and routes.

Errors always answer with a `Problem` body (`detail`, and `errors` as one
`field.path: reason` line per problem); invalid input is 4xx, never 500.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.events import JobEvents
from api.jobs import JobFunction, PlanJob, run_plan_job
from api.metrics import HTTPMetricsMiddleware, Metrics
from api.pool import (
    MAX_SERVICE_STOPS,
    ExecutorFactory,
    PlanPool,
    ReporterFactory,
    process_pool_factory,
)
from api.problems import problem_body, problem_response
from api.routes import ROUTERS
from api.routes.page import STATIC_DIR
from api.routes.terrain import TERRAIN_UPLOAD_PATHS
from api.schemas import Problem
from api.settings import Settings, get_settings
from api.store import JobStore
from gcs_planner.geography import DEM_STORE
from gcs_planner.scenario import describe_validation_error

log = logging.getLogger(__name__)

DESCRIPTION = """\
Plans cooperative 3-D paths for a UAV fleet with MP-CGWO (Yang, Guo, Liu, IJICIC 2020)
and serves them as MAVLink missions.

`POST /plan` with a scenario (version 1; the example is the paper's Case 1) answers 202
with a job id; poll `GET /plan/{id}` until `status` is `done`, then fetch
`/plan/{id}/missions/<uav>.waypoints` / `.plan`, `/plan/{id}/plot.png`, or
`POST /plan/{id}/upload` to vehicles configured on the server (bearer token).
"""


class _TooLarge(StarletteHTTPException):
    def __init__(self, limit: int) -> None:
        super().__init__(413, problem_body(f"request body larger than {limit} bytes"
                                           " (GCS_PLANNER_MAX_BODY_BYTES)"))


class DemStoreMiddleware:
    """Scenarios validated while serving a request resolve `"dem": {"id"}` in this
    service's DEM store (gcs_planner.geography.DEM_STORE)."""

    def __init__(self, app: ASGIApp, terrain_dir: object) -> None:
        self.app = app
        self.terrain_dir = terrain_dir

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        token = DEM_STORE.set(self.terrain_dir)
        try:
            await self.app(scope, receive, send)
        finally:
            DEM_STORE.reset(token)


class BodyLimitMiddleware:
    """413 for bodies over the limit: at once from Content-Length, or while reading a
    body sent without one (chunked)."""

    def __init__(self, app: ASGIApp, max_bytes: int,
                 path_limits: dict[str, tuple[int, str]] | None = None) -> None:
        self.app = app
        self.max_bytes = max_bytes
        # path -> (its own limit, the setting's name): a DEM upload is larger than a plan
        self.path_limits = path_limits or {}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        max_bytes, setting = self.path_limits.get(
            scope.get("path", ""), (self.max_bytes, "GCS_PLANNER_MAX_BODY_BYTES"))
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None:
            if not length.isdigit():
                await _send_problem(send, 400, "invalid Content-Length header")
                return
            if int(length) > max_bytes:
                await _send_problem(send, 413, f"request body of {int(length)} bytes is larger"
                                    f" than {max_bytes} ({setting})")
                return
        received = 0

        async def limited() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > max_bytes:
                    raise _TooLarge(max_bytes)  # an HTTPException: the app answers 413
            return message

        await self.app(scope, limited, send)


async def _send_problem(send: Send, code: int, detail: str) -> None:
    response = problem_response(code, detail)
    await response({"type": "http"}, _no_receive, send)


async def _no_receive() -> Message:
    return {"type": "http.disconnect"}


class _Errors:
    """Adapter: FastAPI's error list where describe_validation_error wants a
    ValidationError, so HTTP answers read like the command line's."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        self._errors = errors

    def errors(self) -> list[dict[str, Any]]:
        return self._errors


async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = list(exc.errors())
    content_type = request.headers.get("content-type", "")
    if (request.method == "POST" and "json" not in content_type
            and any(tuple(e.get("loc", ())) == ("body",) for e in errors)):
        return problem_response(415, f"send the body as application/json, not"
                                     f" {content_type[:60] or 'no Content-Type'}")
    bad_json = [e for e in errors if e.get("type") == "json_invalid"]
    if bad_json:
        err = bad_json[0]
        where = err["loc"][1] if len(err["loc"]) > 1 else "?"
        reason = (err.get("ctx") or {}).get("error", err.get("msg", "invalid JSON"))
        return problem_response(400, "malformed JSON", [f"body: {reason} at character {where}"])
    cleaned = []
    for err in errors:
        loc = tuple(err.get("loc", ()))
        if loc[:1] == ("body",) and len(loc) > 1:
            loc = loc[1:]
        cleaned.append({**err, "loc": loc})
    lines = describe_validation_error(_Errors(cleaned)).splitlines()  # type: ignore[arg-type]
    return problem_response(422, "invalid request", lines)


# FastAPI's answer when the JSON decoder fails with something other than a syntax
# error (RecursionError on deep nesting, an integer over Python's digit limit,
# bytes that are not UTF-8): it carries no reason of its own.
_FASTAPI_PARSE_FAILURE = "There was an error parsing the body"


async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    if exc.status_code == 400 and exc.detail == _FASTAPI_PARSE_FAILURE:
        return problem_response(400, "malformed JSON", [
            "body: cannot be decoded as JSON: nested too deeply, an integer too long,"
            " or not UTF-8"])
    if isinstance(exc.detail, dict):
        return problem_response(exc.status_code, str(exc.detail.get("detail", "")),
                                list(exc.detail.get("errors", [])), headers=exc.headers)
    return problem_response(exc.status_code, str(exc.detail), headers=exc.headers)


# How long a client should wait before retrying a write the store refused.
STORE_RETRY_AFTER_S = 30


async def _store_unavailable(request: Request, exc: sqlite3.Error) -> JSONResponse:
    """The SQLite file refused (disk full, read-only, locked past the busy timeout).
    Every write is one transaction, so nothing was changed: say so, and when to retry."""
    log.error("job store error on %s %s: %s: %s", request.method, request.url.path,
              type(exc).__name__, exc)
    return problem_response(
        503, f"the job store cannot take this request now ({exc}); nothing was"
             f" changed: retry later", headers={"Retry-After": str(STORE_RETRY_AFTER_S)})


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s %s", request.method, request.url.path)
    return problem_response(500, f"internal error: {type(exc).__name__}")


# What any route may answer besides its own codes (a route's own entry wins): invalid
# input is a Problem, never FastAPI's default validation body; 503 when the store
# cannot take a write (disk full, read-only file).
COMMON_RESPONSES: dict[int | str, dict[str, Any]] = {
    422: {"model": Problem, "description": "Invalid input: one `field.path: reason` line each"},
    503: {"model": Problem, "description": "The store cannot be written (disk full, read-only)"
                                           " or the service is shutting down; see Retry-After"},
}


def create_app(
    settings: Settings | None = None,
    *,
    job_fn: JobFunction = run_plan_job,
    executor_factory: ExecutorFactory | None = None,
    reporter_factory: ReporterFactory | None = None,
) -> FastAPI:
    """The service. `job_fn`, `executor_factory` and `reporter_factory` are where a
    cluster executor (or a test's fault injection) plugs in; without a factory,
    `settings.executor` chooses (the process pool, or Dask: api/cluster.py)."""
    settings = settings or get_settings()
    if executor_factory is None:
        if settings.executor == "dask":
            from api.cluster import dask_parts

            executor_factory, reporter_factory = dask_parts(
                str(settings.database), settings.dask_address)
        else:
            executor_factory = process_pool_factory

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = JobStore(settings.database)
        failed, queued = store.recover(max_stops=MAX_SERVICE_STOPS)
        if failed:
            log.warning("failed %d jobs left running by the last %d runs", len(failed),
                        MAX_SERVICE_STOPS)
        pool: PlanPool | None = None

        def pool_stats() -> tuple[int, int, int]:
            return (pool.in_flight, pool.capacity, pool.renewals) if pool else (0, 0, 0)

        metrics = Metrics(store, pool_stats)
        events = JobEvents()
        pool = PlanPool(store, workers=settings.workers, queue_size=settings.queue_size,
                        time_limit_s=settings.job_time_limit_s, job_fn=job_fn,
                        executor_factory=executor_factory, reporter_factory=reporter_factory,
                        on_finished=metrics.job_finished, on_job_finished=events.notify)
        pool.start()
        for job_id in queued:
            record = store.get(job_id)
            if record is not None:
                pool.submit(PlanJob(record.id, record.scenario_json, record.algorithm,
                                    record.seed), force=True)
        app.state.store, app.state.pool, app.state.metrics = store, pool, metrics
        app.state.events = events
        try:
            yield
        finally:
            pool.close()
            store.close()

    app = FastAPI(title="gcs-planner", version="0.1.0", description=DESCRIPTION,
                  lifespan=lifespan)
    app.state.settings = settings
    for router in ROUTERS:
        app.include_router(router, responses=COMMON_RESPONSES)
    # the operator page's files (index.html is served at "/" by api.routes.page)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(sqlite3.Error, _store_unavailable)
    app.add_exception_handler(Exception, _unexpected)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes, path_limits={
        path: (settings.max_dem_bytes, "GCS_PLANNER_MAX_DEM_BYTES")
        for path in TERRAIN_UPLOAD_PATHS})
    app.add_middleware(DemStoreMiddleware, terrain_dir=settings.terrain_dir)
    app.add_middleware(HTTPMetricsMiddleware)
    return app
