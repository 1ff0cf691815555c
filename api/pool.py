"""The worker pool: plan jobs on a `concurrent.futures.Executor`, with admission control,
a per-job time limit and recovery from dead workers.

The executor comes from a factory (`workers -> Executor`): a ProcessPoolExecutor by
default, anything with `submit` (a cluster executor) otherwise. What the pool needs
from the executor is only `submit`/`Future`; two things use more when the executor
is a local ProcessPoolExecutor (found through its worker table, `_processes`):

- time limit: the worker process of a job over the limit is killed (its job was failed
  first), so the pool breaks and is renewed: the process is recycled. Elsewhere the
  job is failed and its late result discarded.
- dead worker: when the pool breaks (BrokenExecutor), the job whose worker process is
  dead is failed with the exit code or signal; the jobs of the workers still alive
  (the executor terminates them after this) and the jobs still queued are submitted
  again to a new executor. Without the worker table, running jobs are failed with
  the reason and queued ones resubmitted.

Whether a job runs, and how far it got, is in the store: the worker claims the job
(queued -> running) and reports progress itself (see store.SQLiteJobReporter).

Over 400 lines on purpose: admission, the time limit and the dead-worker recovery act
on the same executor, future table and lock; split, each would reach into the others.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import signal
import sqlite3
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass, replace
from functools import partial

from api.jobs import (
    JobFunction,
    JobOutput,
    JobReporter,
    JobStopped,
    PlanJob,
    run_plan_job,
    watch_service,
)
from api.store import JobStore, SQLiteJobReporter

log = logging.getLogger(__name__)

ExecutorFactory = Callable[[int], Executor]
ReporterFactory = Callable[[PlanJob], JobReporter]
# A pool that breaks before a queued job reaches a worker: the job is resubmitted this
# many times, then failed (workers that cannot even start would loop forever). A job
# whose worker is still alive when the pool breaks is an innocent sibling of the dead
# one (the dead worker's job fails at once): it is always run again.
MAX_ATTEMPTS = 3
# A job left running by this many service stops (kill -9, crash) is failed at the next
# start instead of run again: it may be what stops the service. A plan runs in a worker,
# so it rarely is; an operator restarting a loaded service a few times must not lose
# the plans that happened to run each time.
MAX_SERVICE_STOPS = 5


def process_pool_factory(workers: int) -> Executor:
    """The default executor: worker processes started by a fork server (the service
    process has threads, so plain fork is unsafe; the fork server preloads the job
    modules so a renewed pool starts quickly)."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["api.jobs", "api.pipeline"])
    # Workers exit when the service dies, even by SIGKILL (api.jobs.watch_service).
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                               initializer=watch_service, initargs=(os.getpid(),))


class QueueFull(Exception):  # noqa: N818 - the HTTP layer answers 429 with it
    def __init__(self, in_flight: int, capacity: int, retry_after_s: int) -> None:
        super().__init__(f"{in_flight} jobs queued or running; capacity is {capacity}")
        self.retry_after_s = retry_after_s


class PoolClosed(RuntimeError):
    pass


class ExecutorUnavailable(RuntimeError):
    """Raised by an executor's `submit` while it cannot reach its workers (a cluster
    whose scheduler is down). A new job is refused (503); a job already stored stays
    queued and is submitted again once the executor takes jobs."""


class ExecutorLost(Exception):  # noqa: N818 - an outcome, not a bug
    """A job's future ends with this when the executor lost it without running it to
    the end (a cluster's scheduler connection dropped): the job goes back to queued."""


class WorkerLost(Exception):  # noqa: N818
    """A job's future ends with this when the (remote) worker running it died and the
    executor gave up on it; the message names the worker."""


@dataclass
class _Entry:
    job: PlanJob
    future: Future
    executor: Executor
    generation: int


def describe_exit(exitcode: int | None) -> str:
    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        try:
            return f"killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit status {exitcode}"


def local_workers(executor: Executor) -> dict[int, multiprocessing.process.BaseProcess] | None:
    """pid -> process of a local ProcessPoolExecutor; None for any other executor."""
    if not isinstance(executor, ProcessPoolExecutor):
        return None
    procs = getattr(executor, "_processes", None)
    if not isinstance(procs, dict):
        return None
    try:
        return dict(procs)
    except RuntimeError:  # changed size while copying: the manager thread is adjusting
        time.sleep(0.01)
        return dict(procs)


class PlanPool:
    """Runs PlanJobs on an executor and records the outcome in the store.

    Capacity is `workers + queue_size` jobs in flight (running or waiting); `submit`
    raises QueueFull beyond it. `on_finished(status, duration_s)` is called once per
    job that reaches done or failed here (for metrics); `on_job_finished(job_id)` for
    every job that reaches done, failed or cancelled (to wake long polls).
    """

    def __init__(
        self,
        store: JobStore,
        *,
        workers: int,
        queue_size: int,
        time_limit_s: float,
        job_fn: JobFunction = run_plan_job,
        executor_factory: ExecutorFactory = process_pool_factory,
        reporter_factory: ReporterFactory | None = None,
        on_finished: Callable[[str, float | None], None] | None = None,
        on_job_finished: Callable[[str], None] | None = None,
    ) -> None:
        self.store = store
        self.workers = workers
        self.capacity = workers + queue_size
        self.time_limit_s = time_limit_s
        self._job_fn = job_fn
        self._factory = executor_factory
        self._reporter_factory = reporter_factory or self._sqlite_reporter
        self._on_finished = on_finished or (lambda status, duration: None)
        self._on_job_finished = on_job_finished or (lambda job_id: None)
        self._lock = threading.RLock()
        self._entries: dict[str, _Entry] = {}
        # Stored, queued jobs waiting for an unavailable executor (ExecutorUnavailable).
        self._parked: dict[str, PlanJob] = {}
        # outcomes the store could not take yet (disk full), retried by the monitor
        self._unrecorded: dict[str, Callable[[], None]] = {}
        self._durations: deque[float] = deque(maxlen=50)
        self._executor: Executor | None = None
        self._generation = 0
        self.renewals = 0
        self._closing = False
        self._stop = threading.Event()
        self._monitor: threading.Thread | None = None

    def _sqlite_reporter(self, job: PlanJob) -> JobReporter:
        return SQLiteJobReporter(str(self.store.path), job.job_id, job.submission)

    # -- life cycle -------------------------------------------------------------------

    def start(self) -> None:
        with self._lock:
            self._executor = self._factory(self.workers)
        self._monitor = threading.Thread(target=self._watch_time_limits,
                                         name="plan-time-limit", daemon=True)
        self._monitor.start()

    def close(self) -> None:
        """Stop: jobs running now go back to queued (they run again at the next start),
        local worker processes are terminated, nothing waits for a plan to finish."""
        with self._lock:
            self._closing = True
            entries = list(self._entries.values())
            executor = self._executor
        self._stop.set()
        for entry in entries:
            self.store.requeue(entry.job.job_id, count_attempt=False)
        if executor is not None:
            for proc in (local_workers(executor) or {}).values():
                proc.terminate()
            executor.shutdown(wait=False, cancel_futures=True)
        if self._monitor is not None:
            self._monitor.join(timeout=5)

    # -- admission --------------------------------------------------------------------

    @property
    def in_flight(self) -> int:
        with self._lock:
            return len(self._entries) + len(self._parked)

    @property
    def generation(self) -> int:
        return self._generation

    def retry_after_s(self) -> int:
        """A guess of when capacity frees up: the mean plan duration times the jobs
        ahead, shared by the workers."""
        mean = sum(self._durations) / len(self._durations) if self._durations else 5.0
        ahead = max(1, self.in_flight - self.workers + 1)
        return int(min(600, max(1, math.ceil(mean * ahead / self.workers))))

    def submit(self, job: PlanJob, *, force: bool = False) -> None:
        """Queue a job already stored as queued. `force` skips the capacity check
        (resubmitting stored jobs at start)."""
        with self._lock:
            if self._closing:
                raise PoolClosed("the pool is shutting down")
            in_flight = len(self._entries) + len(self._parked)
            if not force and in_flight >= self.capacity:
                raise QueueFull(in_flight, self.capacity, self.retry_after_s())
            self._submit_locked(job, park=force)

    def _submit_locked(self, job: PlanJob, *, park: bool = True) -> None:
        """Hand a stored queued job to the executor. While the executor is unavailable
        the job is parked (`park`, for jobs the service already accepted) or refused
        with PoolClosed (a new request: 503)."""
        try:
            self._hand_over_locked(job)
        except PoolClosed as exc:
            if not park or not isinstance(exc.__cause__, ExecutorUnavailable):
                raise
            self._parked[job.job_id] = job

    def _record_later(self) -> None:
        """Record the outcomes the store could not take when they came."""
        with self._lock:
            pending = list(self._unrecorded.items())
        for job_id, record in pending:
            try:
                record()
            except sqlite3.Error:
                return  # still not writable
            except Exception:
                log.exception("recording the outcome of job %s failed", job_id)
            with self._lock:
                self._unrecorded.pop(job_id, None)

    def _resubmit_parked(self) -> None:
        with self._lock:
            if self._closing or not self._parked:
                return
            for job_id, job in list(self._parked.items()):
                del self._parked[job_id]
                try:
                    self._submit_locked(job)
                except sqlite3.Error:  # the store still takes no writes: later
                    self._parked[job_id] = job
                    return
                except PoolClosed:
                    log.exception("resubmitting job %s failed", job_id)
                    if self.store.fail(job_id, "the worker pool cannot take jobs"):
                        self._finished(job_id, "failed")
                if job_id in self._parked:
                    return  # still unavailable: try again later

    def _hand_over_locked(self, job: PlanJob) -> None:
        assert self._executor is not None, "start() the pool first"
        job = replace(job, submission=uuid.uuid4().hex)
        if not self.store.assign_submission(job.job_id, job.submission):
            return  # no longer queued (cancelled meanwhile): nothing to run
        reporter = self._reporter_factory(job)
        try:
            try:
                future = self._executor.submit(self._job_fn, job, reporter)
            except BrokenExecutor:
                self._renew_locked(self._generation)
                future = self._executor.submit(self._job_fn, job, reporter)
        except (RuntimeError, OSError) as exc:  # shut down, or cannot start a worker
            raise PoolClosed(f"the worker pool cannot take jobs: {type(exc).__name__}:"
                             f" {str(exc).strip()[:200]}") from exc
        entry = _Entry(job, future, self._executor, self._generation)
        self._entries[job.job_id] = entry
        future.add_done_callback(partial(self._done, entry))

    def _renew_locked(self, broken_generation: int) -> None:
        if broken_generation != self._generation:
            return  # someone renewed it already
        log.warning("worker pool broke (generation %d); starting a new one",
                    broken_generation)
        self._executor = self._factory(self.workers)
        self._generation += 1
        self.renewals += 1

    def cancel(self, job_id: str) -> str | None:
        """Cancel in the store; a job not yet handed to a worker is also taken off the
        executor's queue. Returns the status it had, None if already finished."""
        previous = self.store.cancel(job_id)
        if previous is not None:
            with self._lock:
                entry = self._entries.get(job_id)
            if entry is not None:
                entry.future.cancel()  # False once a worker holds it: it then sees the
                # cancellation in the store (start() or progress()) and stops
            self._on_job_finished(job_id)
        return previous

    # -- outcomes ---------------------------------------------------------------------

    def _forget(self, entry: _Entry) -> None:
        with self._lock:
            if self._entries.get(entry.job.job_id) is entry:
                del self._entries[entry.job.job_id]

    def _finished(self, job_id: str, status: str) -> None:
        record = self.store.get(job_id)
        duration = None
        if record is not None and record.started_at and record.finished_at:
            duration = max(0.0, record.finished_at - record.started_at)
            if status == "done":
                self._durations.append(duration)
        self._on_finished(status, duration)
        self._on_job_finished(job_id)

    def _done(self, entry: _Entry, future: Future) -> None:
        try:
            self._outcome(entry, future)
        except sqlite3.Error as exc:
            # The store cannot be written now (disk full, read-only file): keep the
            # outcome and record it once it can (the monitor retries). A restart before
            # that runs the job again: its row still says queued or running.
            log.warning("cannot record the outcome of job %s yet (%s: %s); will retry",
                        entry.job.job_id, type(exc).__name__, exc)
            with self._lock:
                self._unrecorded[entry.job.job_id] = partial(self._outcome, entry, future)
        except Exception:  # a callback must not die silently: the job would hang
            log.exception("recording the outcome of job %s failed", entry.job.job_id)
            self._forget(entry)
            if self.store.fail(entry.job.job_id, "internal error recording the result"):
                self._finished(entry.job.job_id, "failed")

    def _outcome(self, entry: _Entry, future: Future) -> None:
        job_id = entry.job.job_id
        if self._closing:
            self._forget(entry)
            return
        if future.cancelled():
            self._forget(entry)
            return
        exc = future.exception()
        if isinstance(exc, BrokenExecutor):
            self._broken(entry, exc)
            return
        if isinstance(exc, (ExecutorLost, WorkerLost)):
            self._lost(entry, exc)
            return
        self._forget(entry)
        if exc is None:
            output = future.result()
            if output is None:
                return  # cancelled before it started: never ran
            self._store_output(job_id, output)
        elif isinstance(exc, JobStopped):
            self.store.note_cancel_outcome(job_id, f"stopped: {exc}")
        elif isinstance(exc, sqlite3.Error):
            # The worker could not write the store (disk full, read-only file): the
            # job is not at fault; it runs again once the store takes writes.
            if self.store.requeue(job_id, count_attempt=False):
                with self._lock:
                    self._parked[job_id] = entry.job
        else:
            reason = f"{type(exc).__name__}: {exc}".strip()
            if self.store.fail(job_id, reason):
                self._finished(job_id, "failed")

    def _store_output(self, job_id: str, output: JobOutput) -> None:
        if self.store.complete(job_id, output.result_json, output.files):
            self._finished(job_id, "done")
            return
        record = self.store.get(job_id)
        if record is not None and record.status == "cancelled":
            self.store.note_cancel_outcome(
                job_id, "result discarded: the plan finished after it was cancelled")

    def _broken(self, entry: _Entry, exc: BaseException) -> None:
        job_id = entry.job.job_id
        # The executor calls this before it terminates the workers still alive: a dead
        # worker here is the one that broke the pool.
        workers = local_workers(entry.executor)
        with self._lock:
            if self._entries.get(job_id) is not entry:
                return
            del self._entries[job_id]
            self._renew_locked(entry.generation)
            record = self.store.get(job_id)
            if record is not None and record.submission != entry.job.submission:
                return  # a newer submission of the job owns it
            if record is None or record.finished:
                if record is not None and record.status == "cancelled":
                    self.store.note_cancel_outcome(job_id, "stopped: its worker was recycled")
                return
            if record.status == "queued":
                # Never reached a worker: run it again, but not forever: a pool that
                # breaks before any job starts (workers that cannot even start) would
                # otherwise be renewed in an endless loop.
                if record.attempts + 1 < MAX_ATTEMPTS:
                    if self.store.requeue(job_id, count_attempt=True):
                        self._submit_locked(entry.job)
                    return
                reason = (f"the worker pool broke {record.attempts + 1} times before this"
                          " job could start; are the worker processes able to start?")
                if self.store.fail(job_id, reason):
                    self._finished(job_id, "failed")
                return
            proc = workers.get(record.worker_pid) if workers and record.worker_pid else None
            if proc is not None and proc.exitcode is None:
                # Its worker is alive: an innocent sibling of the dead one (whose own job
                # fails below), never what broke the pool. Run it again, however often
                # other workers die under it (a long plan under load may see several).
                if self.store.requeue(job_id, count_attempt=True):
                    self._submit_locked(entry.job)
                return
            if proc is not None:
                how = describe_exit(proc.exitcode)
                reason = (f"worker process {record.worker_pid} died ({how}) while running"
                          " this job; the worker pool was renewed")
            else:
                reason = (f"the worker pool broke while this job was running"
                          f" ({type(exc).__name__}: {exc}); the pool was renewed")
        if self.store.fail(job_id, reason):
            self._finished(job_id, "failed")

    def _lost(self, entry: _Entry, exc: ExecutorLost | WorkerLost) -> None:
        """A job a (cluster) executor lost: back to queued when its executor lost
        contact or it had not started; failed with the reason when its worker died."""
        job_id = entry.job.job_id
        with self._lock:
            if self._entries.get(job_id) is not entry:
                return
            del self._entries[job_id]
            record = self.store.get(job_id)
            if (record is None or record.finished
                    or record.submission != entry.job.submission):
                return
            if isinstance(exc, ExecutorLost):
                log.warning("job %s goes back to the queue: %s", job_id, exc)
                if self.store.requeue(job_id, count_attempt=False) and not self._closing:
                    self._submit_locked(entry.job)
                return
            if record.status == "queued" and record.attempts + 1 < MAX_ATTEMPTS:
                if self.store.requeue(job_id, count_attempt=True):
                    self._submit_locked(entry.job)
                return
        if self.store.fail(job_id, str(exc)):
            self._finished(job_id, "failed")

    # -- time limit -------------------------------------------------------------------

    def _watch_time_limits(self) -> None:
        interval = min(1.0, max(0.05, self.time_limit_s / 4))
        while not self._stop.wait(interval):
            try:
                self._record_later()
                self.enforce_time_limit()
                self._resubmit_parked()
            except Exception:
                log.exception("time limit check failed")

    def enforce_time_limit(self) -> list[str]:
        """Fail running jobs over the limit and recycle their local worker processes."""
        over = self.store.running_since(time.time() - self.time_limit_s)
        failed = []
        for record in over:
            reason = (f"time limit exceeded: ran longer than {self.time_limit_s:g} s"
                      " (GCS_PLANNER_JOB_TIME_LIMIT_S); its worker process was recycled")
            with self._lock:
                entry = self._entries.get(record.id)
            workers = local_workers(entry.executor) if entry is not None else None
            local = workers is not None and record.worker_pid in workers
            if not local:
                reason = (f"time limit exceeded: ran longer than {self.time_limit_s:g} s"
                          " (GCS_PLANNER_JOB_TIME_LIMIT_S); its result will be discarded")
            if not self.store.fail(record.id, reason, only_from=("running",)):
                continue
            failed.append(record.id)
            self._finished(record.id, "failed")
            if local:
                try:
                    os.kill(record.worker_pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        return failed
