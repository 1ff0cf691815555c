"""Plan jobs on a Dask distributed cluster, behind the pool's `concurrent.futures` seam.

`GCS_PLANNER_EXECUTOR=dask` makes the service submit its jobs to a Dask scheduler
(`GCS_PLANNER_DASK_ADDRESS`, e.g. `tcp://10.0.0.5:8786`) or, without an address, to a
`LocalCluster` of `GCS_PLANNER_WORKERS` single-threaded worker processes started
with the service (for trying it out).

Workers need not share the service's SQLite file. They report through the scheduler:

- `DaskJobReporter` (on the worker) sends `start` and `progress` as Dask events on a
  topic of this service instance (`Worker.log_event`: fire and forget, batched with the
  worker's other messages to the scheduler), and looks up in its own process whether
  the service asked it to stop the job: a job never waits for the scheduler;
- `DaskExecutor` (in the service) subscribes to the topic and applies the messages to
  the store, one thread, in order, with the same guarded updates as the process pool's
  workers (`store.SQLiteJobReporter`); when the store says the job is no longer
  running under that submission (cancelled, over the time limit, resubmitted) it tells
  the worker that sent the message (`Client.run` on that worker: `request_stop`), and
  the worker stops at its next progress report. Every such decision follows a message
  from the worker running the job (a rerun on another worker sends its own `start`),
  so the service always knows whom to tell; until the worker stops, each of its
  reports is answered again.

A job's result travels back as the Dask task's result and is applied after the
messages that came before it. Failures the pool sees (api.pool):

- the worker running the job died: Dask runs the task again on another worker (the
  scheduler's `allowed-failures`, 3 by default; the service counts the attempt and logs
  the worker lost), and past that the job fails with `WorkerLost` naming the worker;
- the scheduler cannot be reached: `submit` raises `ExecutorUnavailable` (a new job is
  answered 503 with Retry-After), the jobs it held go back to queued, and all queued
  jobs are submitted again once the scheduler answers.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import dask
from distributed import Client, LocalCluster, WorkerPlugin, get_worker

from api.jobs import JobOutput, JobReporter, PlanJob
from api.pool import ExecutorLost, ExecutorUnavailable, WorkerLost
from api.store import SQLiteJobReporter, connect

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 5.0  # one attempt to reach the scheduler
RECONNECT_INTERVAL_S = 2.0  # between attempts while it is unreachable
RESULT_THREADS = 4  # results fetched and recorded at once


# On a worker process: the (job id, submission) pairs the service asked to stop. Written
# by `request_stop` on the worker's event loop, read by the job's thread (one dict
# operation each: atomic under the GIL). Bounded: a request that comes after its job
# ended (the job finished meanwhile) is never removed by the job.
_STOP_REQUESTS: dict[tuple[str, str], None] = {}
MAX_STOP_REQUESTS = 4096


def request_stop(job_id: str, submission: str) -> None:
    """Run on a worker by the service (`Client.run`): stop that job at its next report."""
    _STOP_REQUESTS[(job_id, submission)] = None
    while len(_STOP_REQUESTS) > MAX_STOP_REQUESTS:
        _STOP_REQUESTS.pop(next(iter(_STOP_REQUESTS)), None)


def _scheduler_connected(worker: Any) -> bool:
    """Whether the worker's stream to the scheduler is open (a local look-up)."""
    stream = getattr(worker, "batched_stream", None)
    comm = getattr(stream, "comm", None)
    return comm is not None and not comm.closed()


@dataclass(frozen=True)
class DaskJobReporter:
    """The worker side of a job's reports (picklable: names only). Nothing here waits
    for the scheduler: the messages are fire and forget, the stop flag is local."""

    topic: str
    job_id: str
    submission: str

    def _send(self, kind: str, **fields: Any) -> bool:
        """Send one message; False when it cannot reach the scheduler or the service
        asked to stop the job (then the job is not wanted: nobody would take its result)."""
        worker = get_worker()
        if (self.job_id, self.submission) in _STOP_REQUESTS:
            return False
        if not _scheduler_connected(worker):
            log.warning("job %s: cannot reach the Dask scheduler; stopping", self.job_id)
            return False
        worker.log_event(self.topic, {"kind": kind, "job": self.job_id,
                                      "submission": self.submission,
                                      "worker": worker.address, **fields})
        return True

    def start(self, pid: int) -> bool:
        return self._send("start", pid=pid)

    def progress(self, iteration: int, total: int) -> bool:
        return self._send("progress", iteration=iteration, total=total)


@dataclass(frozen=True)
class WorkerResult:
    pid: int
    worker: str
    output: JobOutput | None


def run_on_worker(fn: Callable[[PlanJob, JobReporter], JobOutput | None], job: PlanJob,
                  reporter: JobReporter) -> WorkerResult:
    """What the Dask task runs: the job function, and who ran it (the service claims the
    job with it if the result arrives before the worker's start message)."""
    try:
        output = fn(job, reporter)
    finally:
        _STOP_REQUESTS.pop((job.job_id, job.submission), None)
    return WorkerResult(os.getpid(), get_worker().address, output)


# How the planner's cluster differs from Dask's defaults (measured: docs/service.md):
# - no statistical profiler: it samples the stack of the running task every 10 ms on
#   the worker's event loop (`distributed.worker.profile`, the dashboard's flame
#   graph); a plan is one long task of numpy calls, and the samples take the GIL
#   from it (on a loaded machine a Case-1 plan took twice as long);
# - glibc's malloc left as it is: the nanny sets MALLOC_TRIM_THRESHOLD_=65536 in the
#   worker's environment (`distributed.nanny.pre-spawn-environ`), which also fixes
#   the mmap threshold at 128 KiB, so every large temporary numpy array is mapped
#   and faulted in afresh (14,600 page faults per Case-1 plan instead of 40);
# - the housekeeping of every scheduler, nanny and worker less often: the event
#   loop's tick (20 ms: how a blocked loop is noticed), the system monitor (0.5 s:
#   psutil readings for the dashboard), the memory monitors (0.1 s: the memory
#   limit's checks). An idle 2-worker cluster took 75 ms of CPU per second, 20 with
#   these: CPU the plans get on a small machine.
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.memory.monitor-interval": "1s",
}


def local_cluster(workers: int, *, scheduler_port: int = 0) -> LocalCluster:
    """A LocalCluster of `workers` single-threaded worker processes on 127.0.0.1, set
    up as the planner wants its cluster (CLUSTER_CONFIG), without a dashboard, the
    scheduler's HTTP endpoints (health, metrics) on a free port rather than the
    default 8787."""
    with dask.config.set(CLUSTER_CONFIG):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", scheduler_port=scheduler_port,
                            dashboard_address=None, worker_dashboard_address=None,
                            scheduler_kwargs={"dashboard": False,
                                              "dashboard_address": "127.0.0.1:0"})


class PlanWorkerSetup(WorkerPlugin):
    """Worker plugin, on every worker of the cluster (also those joining later):
    import the planner when a worker joins, not in its first job, stop the worker's
    statistical profiler if it was started with one, and warn when the worker's
    malloc was set up by the nanny's default environment (CLUSTER_CONFIG: that one
    cannot be changed in a running process)."""

    name = "gcs-planner-worker-setup"

    def setup(self, worker: Any) -> None:
        import api.pipeline  # noqa: F401

        # Taken out, not only stopped: a worker starts whatever is left in the table.
        for name in ("profile", "profile-cycle"):
            callback = worker.periodic_callbacks.pop(name, None)
            if callback is not None:
                callback.stop()
        if os.environ.get("MALLOC_TRIM_THRESHOLD_"):  # read by glibc at process start
            log.warning(
                "Dask worker %s runs with MALLOC_TRIM_THRESHOLD_=%s (set by its nanny):"
                " plans take more CPU; start the workers with the Dask setting"
                " distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_: null"
                " (docs/service.md)",
                worker.address, os.environ["MALLOC_TRIM_THRESHOLD_"])


@dataclass
class _Tracked:
    future: Future
    task: Any  # distributed.Future
    worker: str | None = None  # the worker the service last saw start it
    running: bool = False  # the concurrent future was set running


@dataclass
class _Connection:
    client: Any
    cluster: Any = None
    since: float = field(default_factory=time.monotonic)


class DaskExecutor(Executor):
    """`concurrent.futures.Executor` over a Dask client. `submit(fn, job, reporter)`
    with a DaskJobReporter built by `reporter_for` (the pool's reporter factory)."""

    def __init__(self, database: str, *, address: str | None = None, workers: int = 2,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 reconnect_interval_s: float = RECONNECT_INTERVAL_S) -> None:
        self.database = database
        self.address = address
        self.workers = workers
        self.topic = f"gcs-planner-jobs-{uuid.uuid4().hex}"
        self._connect_timeout_s = connect_timeout_s
        self._reconnect_interval_s = reconnect_interval_s
        self._lock = threading.RLock()
        self._tracked: dict[tuple[str, str], _Tracked] = {}
        # Stop requests go out from their own thread: one to a worker that just died
        # may wait for a connect timeout, which must not hold up the reports.
        self._stopper = ThreadPoolExecutor(1, thread_name_prefix="dask-stop")
        self._results = ThreadPoolExecutor(RESULT_THREADS, thread_name_prefix="dask-results")
        self._conn: _Connection | None = None
        self._unavailable_since = time.monotonic()
        self._last_error = "not connected yet"
        self._inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._closed = threading.Event()
        self._handler = threading.Thread(target=self._handle_loop, name="dask-events",
                                         daemon=True)
        self._handler.start()
        self._try_connect()
        self._watcher = threading.Thread(target=self._watch, name="dask-connection",
                                         daemon=True)
        self._watcher.start()

    # -- connection ---------------------------------------------------------------------

    def _try_connect(self) -> bool:
        cluster = None
        try:
            if self.address:
                client = Client(self.address, timeout=self._connect_timeout_s,
                                set_as_default=False)
            else:
                cluster = local_cluster(self.workers)
                client = Client(cluster, set_as_default=False)
            client.subscribe_topic(self.topic, self._on_event)
            client.register_plugin(PlanWorkerSetup())
        except Exception as exc:  # OSError, TimeoutError, a refused handshake
            self._last_error = f"{type(exc).__name__}: {str(exc).strip()[:200]}"
            if cluster is not None:
                cluster.close()
            return False
        with self._lock:
            self._conn = _Connection(client, cluster)
        log.info("connected to the Dask scheduler %s", client.scheduler.address)
        return True

    def _connected(self) -> _Connection | None:
        conn = self._conn
        if conn is None or conn.client.status != "running":
            return None
        return conn

    def _watch(self) -> None:
        while not self._closed.wait(self._reconnect_interval_s):
            with self._lock:
                conn = self._conn
            if conn is not None and conn.client.status in ("closed", "closing", "failed"):
                # The client gave up reconnecting by itself: start a new one.
                log.warning("lost the Dask scheduler %s; reconnecting", self.address)
                with self._lock:
                    self._conn = None
                    self._unavailable_since = time.monotonic()
                    self._last_error = "the connection to the scheduler was lost"
                try:
                    conn.client.close(timeout=1)
                except Exception:
                    pass
            if self._conn is None:
                self._try_connect()

    @property
    def available(self) -> bool:
        return self._connected() is not None

    def unavailable_reason(self) -> str:
        where = self.address or "(local cluster)"
        down = time.monotonic() - self._unavailable_since
        return (f"the Dask scheduler {where} is unreachable (for {down:.0f} s;"
                f" {self._last_error}); queued jobs wait for it")

    # -- Executor -------------------------------------------------------------------------

    def reporter_for(self, job: PlanJob) -> DaskJobReporter:
        return DaskJobReporter(self.topic, job.job_id, job.submission)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        if self._closed.is_set():
            raise RuntimeError("cannot schedule new futures after shutdown")
        conn = self._connected()
        if conn is None:
            raise ExecutorUnavailable(self.unavailable_reason())
        job, reporter = args[0], args[1]
        if not isinstance(reporter, DaskJobReporter):
            raise TypeError("DaskExecutor runs jobs with its own reporter (reporter_for)")
        future: Future = Future()
        try:
            task = conn.client.submit(run_on_worker, fn, job, reporter, pure=False,
                                      key=f"plan-{job.job_id}-{job.submission}")
        except Exception as exc:  # the client went away between the check and the call
            raise ExecutorUnavailable(f"{self.unavailable_reason()}: {exc}") from exc
        key = (job.job_id, job.submission)
        with self._lock:
            self._tracked[key] = _Tracked(future, task)
        future.add_done_callback(lambda f: f.cancelled() and self._cancel_task(task))
        task.add_done_callback(lambda t: self._inbox.put(("done", key)))
        return future

    def _cancel_task(self, task: Any) -> None:
        try:
            task.cancel()
        except Exception:
            pass

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._closed.set()
        self._inbox.put(("close", None))
        self._stopper.shutdown(wait=False, cancel_futures=True)
        self._results.shutdown(wait=False, cancel_futures=True)
        with self._lock:
            conn, self._conn = self._conn, None
            tracked = list(self._tracked.values())
        if cancel_futures:
            for t in tracked:
                t.future.cancel()
        if conn is not None:
            try:
                conn.client.close(timeout=5)
            finally:
                if conn.cluster is not None:
                    conn.cluster.close(timeout=10)

    # -- messages -------------------------------------------------------------------------

    def _on_event(self, event: tuple[float, dict]) -> None:
        self._inbox.put(("event", event[1]))

    def _handle_loop(self) -> None:
        while True:
            kind, payload = self._inbox.get()
            if kind == "close":
                return
            try:
                if kind == "event":
                    self._handle_event(payload)
                else:
                    self._handle_done(payload)
            except Exception:
                log.exception("handling Dask %s %r failed", kind, payload)

    def _stop(self, job_id: str, submission: str, worker: str) -> None:
        """Tell `worker` to stop the job (asynchronously; if the request is lost, the
        worker's next report is answered with another one)."""
        conn = self._connected()
        if conn is None or self._closed.is_set():
            return

        def send() -> None:
            try:
                conn.client.run(request_stop, job_id, submission, workers=[worker])
            except Exception as exc:  # the worker is gone, or the scheduler
                log.warning("could not ask Dask worker %s to stop job %s: %s: %s",
                            worker, job_id, type(exc).__name__, exc)

        try:
            self._stopper.submit(send)
        except RuntimeError:  # shut down meanwhile
            pass

    def _handle_event(self, msg: dict) -> None:
        job_id, submission = msg["job"], msg["submission"]
        reporter = SQLiteJobReporter(self.database, job_id, submission)
        with self._lock:
            tracked = self._tracked.get((job_id, submission))
        if msg["kind"] == "start":
            if tracked is not None and tracked.worker not in (None, msg["worker"]):
                self._rerun(job_id, submission, tracked.worker, msg["worker"])
            if not reporter.start(int(msg["pid"])):
                self._stop(job_id, submission, msg["worker"])
                return
            if tracked is not None:
                tracked.worker = msg["worker"]
                self._set_running(tracked)
        elif msg["kind"] == "progress":
            if not reporter.progress(int(msg["iteration"]), int(msg["total"])):
                self._stop(job_id, submission, msg["worker"])

    def _rerun(self, job_id: str, submission: str, lost: str, new: str) -> None:
        """Dask runs a task again when its worker died: count the attempt, claim anew."""
        log.warning("job %s: Dask worker %s was lost while running it; running again on %s",
                    job_id, lost, new)
        conn = connect(self.database)
        try:
            conn.execute(
                "UPDATE jobs SET status = 'queued', started_at = NULL, worker_pid = NULL,"
                " iteration = 0, attempts = attempts + 1 WHERE id = ? AND status = 'running'"
                " AND submission = ?", (job_id, submission))
        finally:
            conn.close()

    @staticmethod
    def _set_running(tracked: _Tracked) -> None:
        if not tracked.running:
            tracked.running = True
            tracked.future.set_running_or_notify_cancel()

    def _handle_done(self, key: tuple[str, str]) -> None:
        """In order with the messages (a start before it has been applied); the
        result is fetched and recorded by the result threads, so one slow fetch (a
        round trip through a busy scheduler to the worker) or one store write holds up
        neither the other results nor the progress reports."""
        with self._lock:
            tracked = self._tracked.pop(key, None)
        if tracked is None:
            return
        try:
            self._results.submit(self._finish, key, tracked)
        except RuntimeError:  # shut down meanwhile
            pass

    def _finish(self, key: tuple[str, str], tracked: _Tracked) -> None:
        try:
            self._finish_unguarded(key, tracked)
        except Exception:
            log.exception("recording the Dask result of job %s failed", key[0])

    def _finish_unguarded(self, key: tuple[str, str], tracked: _Tracked) -> None:
        task, future = tracked.task, tracked.future
        if future.cancelled():
            return
        if task.status == "cancelled":
            self._set_running(tracked)
            future.set_exception(ExecutorLost(
                "the connection to the Dask scheduler was lost while the job was"
                " queued or running there"))
            return
        exc = task.exception() if task.status == "error" else None
        if exc is None:
            try:
                result: WorkerResult = task.result()
            except Exception as fetch:  # the result could not be fetched
                self._set_running(tracked)
                future.set_exception(ExecutorLost(f"the job's result was lost: {fetch}"))
                return
            if not tracked.running and result.output is not None:
                # The result came before the worker's start message: claim it now.
                SQLiteJobReporter(self.database, *key).start(result.pid)
            self._set_running(tracked)
            future.set_result(result.output)
            return
        self._set_running(tracked)
        if type(exc).__name__ == "KilledWorker":
            last = getattr(getattr(exc, "last_worker", None), "address", "?")
            tries = getattr(exc, "allowed_failures", 0) + 1
            future.set_exception(WorkerLost(
                f"Dask worker {last} died while running this job (the scheduler tried"
                f" {tries} worker{'s' if tries > 1 else ''}: KilledWorker)"))
        else:
            future.set_exception(exc)


def dask_parts(database: str, address: str | None
               ) -> tuple[Callable[[int], Executor], Callable[[PlanJob], JobReporter]]:
    """The pool's executor and reporter factories for a Dask cluster. Each executor the
    pool makes has its own event topic; jobs get reporters for the newest one."""
    current: list[DaskExecutor] = []

    def executor_factory(workers: int) -> Executor:
        executor = DaskExecutor(database, address=address, workers=workers)
        current[:] = [executor]
        return executor

    def reporter_factory(job: PlanJob) -> JobReporter:
        return current[0].reporter_for(job)

    return executor_factory, reporter_factory
