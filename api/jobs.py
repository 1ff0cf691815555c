"""The job function the worker processes run: one scenario through the pipeline.

A job function takes a `PlanJob` (picklable, self-contained) and a `JobReporter`
(how the worker tells the service it started and how far it got) and returns a
`JobOutput`, or None when the job was cancelled before it started. Everything
crossing the process boundary is plain data, so a cluster executor can run it too.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from gcs_planner.result import PlanResult

os.environ.setdefault("MPLBACKEND", "Agg")  # workers have no display

MEDIA_TYPES: dict[str, str] = {
    ".waypoints": "text/plain; charset=utf-8",  # QGC WPL 110, tab-separated text
    ".plan": "application/json",  # QGroundControl plan
    ".json": "application/json",
    ".png": "image/png",
}
# The service's extra file per job: the flown tracks (api.pipeline.tracks_json).
TRACKS_FILE = "tracks.json"
PROGRESS_INTERVAL_S = 0.2  # at most ~5 progress writes per second per job
SERVICE_WATCH_S = 0.5  # how often a worker process checks that its service is alive


def media_type(name: str) -> str:
    """The media type a stored file is served with (by its suffix)."""
    for suffix, mt in MEDIA_TYPES.items():
        if name.endswith(suffix):
            return mt
    return "application/octet-stream"


def _start_time(pid: int) -> str | None:
    """The process's start time (Linux /proc; None elsewhere): tells a pid reused by
    another process from the one watched."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def watch_service(service_pid: int, interval_s: float = SERVICE_WATCH_S) -> None:
    """Worker process initializer: exit as soon as the service process is gone.

    A service killed with SIGKILL cannot stop its workers, and a process pool's workers
    would otherwise outlive it: idle ones wait on their queue forever, busy ones plan
    to the end for nobody. The fork server they were started from (their parent) is
    left behind the same way, so it is stopped too."""
    started = _start_time(service_pid)

    def alive() -> bool:
        try:
            os.kill(service_pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # a pid reused by a process of another user
            return False
        return started is None or _start_time(service_pid) == started

    def watch() -> None:
        while alive():
            time.sleep(interval_s)
        parent = os.getppid()
        if parent not in (1, service_pid):
            try:
                os.kill(parent, signal.SIGKILL)  # the orphaned fork server
            except OSError:
                pass
        os._exit(70)  # EX_SOFTWARE: nobody is left to report to

    threading.Thread(target=watch, name="watch-service", daemon=True).start()


@dataclass(frozen=True)
class PlanJob:
    """What a worker needs to run one plan."""

    job_id: str
    scenario_json: str
    algorithm: str | None = None
    seed: int | None = None
    submission: str = ""  # set by the pool for each submission (see JobStore.assign_submission)


@dataclass(frozen=True)
class JobOutput:
    """A finished plan: `result_json` is PlanResult as JSON; files name -> (media type, bytes)."""

    result_json: str
    files: dict[str, tuple[str, bytes]]


class JobReporter(Protocol):
    def start(self, pid: int) -> bool:
        """Claim the job; False means it was cancelled and must not run."""

    def progress(self, iteration: int, total: int) -> bool:
        """Record progress; False means the job is no longer wanted: stop."""


JobFunction = Callable[[PlanJob, JobReporter], "JobOutput | None"]


class JobStopped(Exception):  # noqa: N818 - it is not an error: the service asked for it
    """Raised inside the optimizer loop when the service no longer wants the job."""

    def __init__(self, iteration: int, total: int) -> None:
        super().__init__(iteration, total)
        self.iteration = iteration
        self.total = total

    def __str__(self) -> str:
        return f"stopped by the worker at iteration {self.iteration} of {self.total}"


class ThrottledProgress:
    """The `progress(iteration, total)` callback handed to the optimizer: forwards to the
    reporter at most every PROGRESS_INTERVAL_S (and always the last iteration), and
    raises JobStopped when the reporter says the job is no longer running."""

    def __init__(self, reporter: JobReporter, interval_s: float = PROGRESS_INTERVAL_S) -> None:
        self._reporter = reporter
        self._interval_s = interval_s
        self._last = 0.0

    def __call__(self, iteration: int, total: int) -> None:
        now = time.monotonic()
        if iteration < total and now - self._last < self._interval_s:
            return
        self._last = now
        if not self._reporter.progress(iteration, total):
            raise JobStopped(iteration, total)


def run_plan_job(job: PlanJob, reporter: JobReporter) -> JobOutput | None:
    """Plan `job`'s scenario with the shared pipeline (api.pipeline.run_pipeline)."""
    # Imported here: the planner and matplotlib load in the workers (the fork server
    # preloads them), not in the service process, which only routes and stores.
    from api.pipeline import run_pipeline, tracks_json
    from gcs_planner.scenario import parse_scenario

    if not reporter.start(os.getpid()):
        return None
    scenario = parse_scenario(job.scenario_json)
    # No plot here: a job's critical path is planning and export; the figure is drawn
    # on its first request (api.plot_cache) and most jobs are never looked at as PNG.
    output = run_pipeline(scenario, algorithm=job.algorithm, seed=job.seed,
                          progress=ThrottledProgress(reporter), plot=False)
    files = {name: (media_type(name), data) for name, data in output.files.items()}
    files[TRACKS_FILE] = (media_type(TRACKS_FILE), tracks_json(output.missions))
    return JobOutput(result_json=result_json_checked(output.result), files=files)


class NonFiniteResultError(ValueError):
    """The planner's result has infinities or NaN where a number must be."""


def result_json_checked(result: PlanResult) -> str:
    """The result as stored, refused if it would not read back: JSON has no infinity
    or NaN (pydantic writes null), so a cost of inf (no candidate with a finite cost:
    every path infeasible) would be stored as a `done` job whose every read fails."""
    from pydantic import ValidationError

    from gcs_planner.result import PlanResult

    text = result.model_dump_json()
    try:
        PlanResult.model_validate_json(text)
    except ValidationError as exc:
        where = sorted({".".join(str(p) for p in e["loc"]) for e in exc.errors()})
        raise NonFiniteResultError(
            f"the plan has non-finite values (cost {result.cost}; {', '.join(where[:4])}"
            f"{', ...' if len(where) > 4 else ''}): no path with a finite cost was found"
            " for this scenario") from None
    return text
