"""The entry points: one vehicle (`upload_mission`) and a fleet, concurrently (`upload_missions`).

Neither raises for a vehicle's failure: each returns `UploadResult`s.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor

from mission_export.items import MissionItemInt
from mission_export.upload.errors import MissionUploadError
from mission_export.upload.options import UploadOptions, UploadResult
from mission_export.upload.session import VehicleSession


def upload_mission(connection: str, items: Sequence[MissionItemInt], *,
                   options: UploadOptions | None = None,
                   vehicle: str | None = None,
                   fence: Sequence[MissionItemInt] = ()) -> UploadResult:
    """Upload one mission (item 0 = home) to the vehicle on `connection` and
    read it back; then its fence (mission_export.fence items), if any, and read
    that back. Never raises for the vehicle's failure: see the result."""
    options = options or UploadOptions()
    vehicle = vehicle or connection
    started = time.monotonic()
    deadline = started + options.total_timeout_s
    session: VehicleSession | None = None
    verified = False
    fence_verified = False
    error: MissionUploadError | None = None
    try:
        session = VehicleSession.open(connection, vehicle=vehicle, options=options,
                                      deadline=deadline)
        _sent, verified = session.upload(items)
        if fence:
            fence_verified = session.upload_fence(fence)
    except MissionUploadError as exc:
        error = exc
    except Exception as exc:  # a bug must not take the other vehicles down
        error = MissionUploadError(vehicle, "internal", f"{type(exc).__name__}: {exc}",
                                   code="INTERNAL_ERROR")
    finally:
        if session is not None:
            session.close()
    identity = session.identity if session is not None else None
    accepted = session is not None and session.accepted
    sent = session.items_sent if session is not None else 0
    return UploadResult(
        vehicle=vehicle, connection=connection, accepted=accepted, items=sent,
        elapsed_s=time.monotonic() - started, verified=verified,
        autopilot=identity.autopilot_name if identity else None,
        vehicle_type=identity.type_name if identity else None,
        system_id=identity.system_id if identity else None,
        error=str(error) if error else None,
        error_code=error.code if error else None,
        stage=error.stage if error else None,
        warnings=tuple(session.warnings) if session is not None else (),
        fence_items=session.fence_items if session is not None else 0,
        fence_verified=fence_verified)


def upload_missions(missions: Mapping[str, Sequence[MissionItemInt]],
                    connections: Mapping[str, str], *,
                    options: UploadOptions | None = None,
                    fences: Mapping[str, Sequence[MissionItemInt]] | None = None
                    ) -> dict[str, UploadResult]:
    """Upload each vehicle's mission concurrently (one thread and connection
    each). One result per vehicle in `missions`, in its order; a vehicle
    without a connection, or sharing one with another, fails alone."""
    options = options or UploadOptions()
    results: dict[str, UploadResult] = {}
    users: dict[str, str] = {}
    jobs: dict[str, str] = {}
    for vehicle in missions:
        connection = connections.get(vehicle)
        problem = None
        if connection is None:
            problem = ("NO_CONNECTION", f"{vehicle}: connect: NO_CONNECTION: no connection "
                       "configured for this vehicle")
        elif connection.strip() in users:
            problem = ("DUPLICATE_CONNECTION",
                       f"{vehicle}: connect: DUPLICATE_CONNECTION: {connection} is already "
                       f"used by {users[connection.strip()]}")
        if problem is not None:
            results[vehicle] = UploadResult(
                vehicle=vehicle, connection=connection or "", accepted=False, items=0,
                elapsed_s=0.0, verified=False, error=problem[1], error_code=problem[0],
                stage="connect")
            continue
        users[connection.strip()] = vehicle
        jobs[vehicle] = connection
    if jobs:
        with ThreadPoolExecutor(max_workers=len(jobs),
                                thread_name_prefix="mission-upload") as pool:
            futures = {vehicle: pool.submit(upload_mission, connection, missions[vehicle],
                                            options=options, vehicle=vehicle,
                                            fence=(fences or {}).get(vehicle, ()))
                       for vehicle, connection in jobs.items()}
            for vehicle, future in futures.items():
                results[vehicle] = future.result()
    return {vehicle: results[vehicle] for vehicle in missions}
