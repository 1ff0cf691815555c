"""plot.png on demand: drawn on a job's first request for it, then served from the store.

The workers no longer draw the figure (a job's critical path is planning and export;
the operator page draws its own views from JSON). The first `GET /plan/{id}/plot.png`
renders Figures 4 and 5 from what the job stored (its scenario, its result and the
flown tracks of `tracks.json`), stores the PNG beside the job's other files, and every
later request reads it back. One render per job at a time: concurrent first requests
wait for the one rendering instead of drawing the same figure twice.
"""

from __future__ import annotations

import threading

from api.jobs import TRACKS_FILE, media_type
from api.store import JobRecord, JobStore

PLOT_FILE = "plot.png"

_locks: dict[str, threading.Lock] = {}
_locks_guard = threading.Lock()


def _job_lock(job_id: str) -> threading.Lock:
    with _locks_guard:
        return _locks.setdefault(job_id, threading.Lock())


def plot_png(store: JobStore, record: JobRecord) -> bytes:
    """The plot of a `done` job: the stored one, or drawn now and stored."""
    stored = store.file(record.id, PLOT_FILE)
    if stored is not None:
        return stored.data
    lock = _job_lock(record.id)
    try:
        with lock:
            stored = store.file(record.id, PLOT_FILE)  # drawn while we waited
            if stored is not None:
                return stored.data
            data = _render(store, record)
            store.add_file(record.id, PLOT_FILE, media_type(PLOT_FILE), data)
            return data
    finally:
        with _locks_guard:
            if _locks.get(record.id) is lock and not lock.locked():
                del _locks[record.id]


def _render(store: JobStore, record: JobRecord) -> bytes:
    # matplotlib loads in the service process only when a plot is first asked for
    from api.pipeline import tracks_from_json
    from api.plots import plan_png
    from gcs_planner.result import PlanResult
    from gcs_planner.scenario import parse_scenario

    if record.result_json is None:
        raise ValueError(f"plan {record.id} has no result")
    scenario = parse_scenario(record.scenario_json)
    result = PlanResult.model_validate_json(record.result_json)
    tracks_file = store.file(record.id, TRACKS_FILE)
    tracks = tracks_from_json(tracks_file.data) if tracks_file is not None else None
    return plan_png(scenario, result, tracks)
