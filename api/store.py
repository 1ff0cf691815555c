"""SQLite job store: jobs, their progress, results and files, in one file (WAL mode).

Every status change is one guarded UPDATE (`... WHERE status IN (...)`), so a late
result can never overwrite a cancellation or a time-limit failure, and two writers
(the service and a worker process reporting progress) cannot race a job into an
impossible state. Results and files are written in the same transaction as "done".
"""

from __future__ import annotations

import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path

STATUSES: tuple[str, ...] = ("queued", "running", "done", "failed", "cancelled")
FINISHED: frozenset[str] = frozenset({"done", "failed", "cancelled"})
BUSY_TIMEOUT_MS = 10_000

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    status TEXT NOT NULL,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    scenario_name TEXT NOT NULL,
    scenario_json TEXT NOT NULL,
    algorithm TEXT,
    seed INTEGER,
    iteration INTEGER NOT NULL DEFAULT 0,
    total INTEGER NOT NULL,
    worker_pid INTEGER,
    attempts INTEGER NOT NULL DEFAULT 0,
    error TEXT,
    cancel_requested_while TEXT,
    cancel_outcome TEXT,
    result_json TEXT,
    submission TEXT,
    service_stops INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status);
CREATE TABLE IF NOT EXISTS files (
    job_id TEXT NOT NULL REFERENCES jobs (id),
    name TEXT NOT NULL,
    media_type TEXT NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (job_id, name)
);
"""


@dataclass(frozen=True)
class JobRecord:
    """One row of `jobs`; times are Unix seconds."""

    id: str
    status: str
    created_at: float
    started_at: float | None
    finished_at: float | None
    scenario_name: str
    scenario_json: str
    algorithm: str | None
    seed: int | None
    iteration: int
    total: int
    worker_pid: int | None
    attempts: int
    error: str | None
    cancel_requested_while: str | None
    cancel_outcome: str | None
    result_json: str | None
    submission: str | None  # token of the pool submission allowed to claim the job
    service_stops: int = 0  # service stops (kill, crash) while it ran

    @property
    def finished(self) -> bool:
        return self.status in FINISHED


# By name: a file migrated from an older schema has its added columns at the end.
_COLUMNS = ", ".join(f.name for f in fields(JobRecord))


@dataclass(frozen=True)
class StoredFile:
    name: str
    media_type: str
    data: bytes


def connect(path: Path | str) -> sqlite3.Connection:
    """A connection with the pragmas every user of the file needs."""
    conn = sqlite3.connect(str(path), timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None,
                           check_same_thread=False)
    conn.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
    conn.execute("PRAGMA foreign_keys = ON")
    conn.execute("PRAGMA synchronous = NORMAL")  # WAL: durable at checkpoints, never corrupt
    return conn


class JobStore:
    """The service's view of the SQLite file. Thread-safe (one connection, one lock)."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = connect(self.path)
        mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(path) != ":memory:" and mode.lower() != "wal":
            raise RuntimeError(f"{self.path}: cannot switch SQLite to WAL mode (got {mode})")
        self._lock = threading.Lock()
        self._conn.executescript(SCHEMA)  # idempotent; executescript commits by itself
        columns = {row[1] for row in self._conn.execute("PRAGMA table_info(jobs)")}
        if "submission" not in columns:  # files written before the column existed
            self._conn.execute("ALTER TABLE jobs ADD COLUMN submission TEXT")
        if "service_stops" not in columns:
            self._conn.execute(
                "ALTER TABLE jobs ADD COLUMN service_stops INTEGER NOT NULL DEFAULT 0")

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def _one(self, sql: str, args: tuple = ()) -> tuple | None:
        with self._lock:
            return self._conn.execute(sql, args).fetchone()

    # -- creating and reading ------------------------------------------------------

    def create(self, *, scenario_name: str, scenario_json: str, algorithm: str | None,
               seed: int | None, total: int) -> JobRecord:
        job_id = uuid.uuid4().hex
        with self._tx() as c:
            c.execute(
                "INSERT INTO jobs (id, status, created_at, scenario_name, scenario_json,"
                " algorithm, seed, total) VALUES (?, 'queued', ?, ?, ?, ?, ?, ?)",
                (job_id, time.time(), scenario_name, scenario_json, algorithm, seed, total),
            )
        record = self.get(job_id)
        assert record is not None
        return record

    def get(self, job_id: str) -> JobRecord | None:
        with self._lock:
            row = self._conn.execute(f"SELECT {_COLUMNS} FROM jobs WHERE id = ?",
                                     (job_id,)).fetchone()
        return JobRecord(*row) if row else None

    def list_jobs(self, *, limit: int = 50, offset: int = 0,
             status: str | None = None) -> tuple[list[JobRecord], int]:
        """Newest first; the total count of matching jobs."""
        where, args = ("WHERE status = ?", (status,)) if status else ("", ())
        with self._lock:
            rows = self._conn.execute(
                f"SELECT {_COLUMNS} FROM jobs {where}"
                " ORDER BY created_at DESC, id LIMIT ? OFFSET ?",
                (*args, limit, offset),
            ).fetchall()
            count = self._conn.execute(f"SELECT COUNT(*) FROM jobs {where}", args).fetchone()[0]
        return [JobRecord(*r) for r in rows], int(count)

    def ids_with_status(self, *statuses: str) -> list[str]:
        marks = ",".join("?" * len(statuses))
        with self._lock:
            rows = self._conn.execute(
                f"SELECT id FROM jobs WHERE status IN ({marks}) ORDER BY created_at, id",
                statuses,
            ).fetchall()
        return [r[0] for r in rows]

    def count_by_status(self) -> dict[str, int]:
        with self._lock:
            rows = self._conn.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status")
            counts = dict(rows.fetchall())
        return {s: int(counts.get(s, 0)) for s in STATUSES}

    def running_since(self, before: float) -> list[JobRecord]:
        """Running jobs that started before `before` (Unix seconds)."""
        with self._lock:
            rows = self._conn.execute(
                f"SELECT {_COLUMNS} FROM jobs WHERE status = 'running' AND started_at < ?",
                (before,)
            ).fetchall()
        return [JobRecord(*r) for r in rows]

    def file(self, job_id: str, name: str) -> StoredFile | None:
        row = self._one("SELECT name, media_type, data FROM files WHERE job_id = ? AND name = ?",
                        (job_id, name))
        return StoredFile(row[0], row[1], bytes(row[2])) if row else None

    def file_names(self, job_id: str) -> list[str]:
        with self._lock:
            rows = self._conn.execute(
                "SELECT name FROM files WHERE job_id = ? ORDER BY name", (job_id,)
            ).fetchall()
        return [r[0] for r in rows]

    def add_file(self, job_id: str, name: str, media_type: str, data: bytes) -> bool:
        """Store a file rendered after the job finished (the plot, on its first request);
        only for a `done` job, and never over a file already stored (the first one wins:
        files are deterministic). False if nothing was written."""
        with self._tx() as c:
            cur = c.execute(
                "INSERT OR IGNORE INTO files (job_id, name, media_type, data)"
                " SELECT ?, ?, ?, ? WHERE EXISTS"
                " (SELECT 1 FROM jobs WHERE id = ? AND status = 'done')",
                (job_id, name, media_type, sqlite3.Binary(data), job_id),
            )
        return cur.rowcount == 1

    def delete(self, job_id: str) -> int | None:
        """Remove a finished job and its files in one transaction (a history entry the
        operator no longer wants). Returns the number of files removed, or None when the
        job does not exist or is still queued or running (nothing changed)."""
        with self._tx() as c:
            row = c.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is None or row[0] not in FINISHED:
                return None
            files = c.execute("DELETE FROM files WHERE job_id = ?", (job_id,)).rowcount
            c.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
        return int(files)

    def ping(self) -> bool:
        return self._one("SELECT 1") == (1,)

    # -- transitions ----------------------------------------------------------------

    def complete(self, job_id: str, result_json: str,
                 files: Mapping[str, tuple[str, bytes]]) -> bool:
        """running -> done with the result and files (name -> (media type, bytes)), in one
        transaction. False (nothing written) if the job is no longer running."""
        with self._tx() as c:
            cur = c.execute(
                "UPDATE jobs SET status = 'done', finished_at = ?, result_json = ?,"
                " iteration = total, error = NULL WHERE id = ? AND status = 'running'",
                (time.time(), result_json, job_id),
            )
            if cur.rowcount != 1:
                return False
            c.executemany(
                "INSERT OR REPLACE INTO files (job_id, name, media_type, data) VALUES (?,?,?,?)",
                [(job_id, name, mt, sqlite3.Binary(data)) for name, (mt, data) in files.items()],
            )
        return True

    def assign_submission(self, job_id: str, submission: str) -> bool:
        """Before (re)submitting a queued job: only the worker holding this token may
        claim it, so a stale copy still in a broken pool's queue never runs it."""
        with self._tx() as c:
            cur = c.execute(
                "UPDATE jobs SET submission = ? WHERE id = ? AND status = 'queued'",
                (submission, job_id),
            )
        return cur.rowcount == 1

    def discard(self, job_id: str) -> bool:
        """Delete a job that was refused right after it was created (never started, no
        files); anything else is kept."""
        with self._tx() as c:
            cur = c.execute(
                "DELETE FROM jobs WHERE id = ? AND status = 'queued' AND started_at IS NULL"
                " AND NOT EXISTS (SELECT 1 FROM files WHERE job_id = ?)",
                (job_id, job_id),
            )
        return cur.rowcount == 1

    def fail(self, job_id: str, reason: str, *, only_from: tuple[str, ...] = ("queued", "running")
             ) -> bool:
        """-> failed with the reason, if the job is in one of `only_from`."""
        marks = ",".join("?" * len(only_from))
        with self._tx() as c:
            cur = c.execute(
                f"UPDATE jobs SET status = 'failed', finished_at = ?, error = ?"
                f" WHERE id = ? AND status IN ({marks})",
                (time.time(), reason, job_id, *only_from),
            )
        return cur.rowcount == 1

    def cancel(self, job_id: str) -> str | None:
        """queued/running -> cancelled. Returns the status the job had when it was
        cancelled, or None if it was already finished (nothing changed)."""
        with self._tx() as c:
            row = c.execute("SELECT status FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is None or row[0] in FINISHED:
                return None
            outcome = ("never ran: cancelled while queued" if row[0] == "queued"
                       else "stopping: the worker stops at its next optimizer iteration;"
                            " a result that still arrives is discarded")
            c.execute(
                "UPDATE jobs SET status = 'cancelled', finished_at = ?,"
                " cancel_requested_while = ?, cancel_outcome = ? WHERE id = ?",
                (time.time(), row[0], outcome, job_id),
            )
        return str(row[0])

    def note_cancel_outcome(self, job_id: str, outcome: str) -> None:
        with self._tx() as c:
            c.execute(
                "UPDATE jobs SET cancel_outcome = ? WHERE id = ? AND status = 'cancelled'",
                (outcome, job_id),
            )

    def requeue(self, job_id: str, *, count_attempt: bool) -> bool:
        """running/queued -> queued again (after a pool break or a graceful stop)."""
        with self._tx() as c:
            cur = c.execute(
                "UPDATE jobs SET status = 'queued', started_at = NULL, worker_pid = NULL,"
                " iteration = 0, attempts = attempts + ? WHERE id = ?"
                " AND status IN ('queued', 'running')",
                (1 if count_attempt else 0, job_id),
            )
        return cur.rowcount == 1

    def recover(self, *, max_stops: int = 3) -> tuple[list[str], list[str]]:
        """At start: jobs left running by a crash (the service killed, the machine
        down) go back to the queue with one attempt more (a plan is deterministic: the
        rerun gives the same result), unless that makes `max_stops` service stops while
        the job ran (counted apart from its other attempts, e.g. re-runs because a
        sibling worker died): a job that was running at every crash may be what crashes
        the service, and is failed. Returns (failed ids, ids queued now, oldest first)."""
        with self._tx() as c:
            rows = c.execute("SELECT id, service_stops FROM jobs WHERE status = 'running'"
                             " ORDER BY created_at, id").fetchall()
            now = time.time()
            failed = []
            for job_id, stops in rows:
                if stops + 1 >= max_stops:
                    failed.append(job_id)
                    c.execute(
                        "UPDATE jobs SET status = 'failed', finished_at = ?, error = ?,"
                        " service_stops = service_stops + 1 WHERE id = ?",
                        (now, f"the service stopped {stops + 1} times while this job was"
                              " running (killed or crashed); not run again: it may be what"
                              " stops the service", job_id))
                else:
                    c.execute(
                        "UPDATE jobs SET status = 'queued', started_at = NULL,"
                        " worker_pid = NULL, iteration = 0, attempts = attempts + 1,"
                        " service_stops = service_stops + 1 WHERE id = ?", (job_id,))
        return failed, self.ids_with_status("queued")


@dataclass(frozen=True)
class SQLiteJobReporter:
    """What a worker process uses to tell the service about its job, through the same
    SQLite file (picklable: it holds only the path, the job id and the submission token).

    `start` claims the job (queued -> running, with the worker's pid) if it is still
    queued under this submission token, and says whether to run it at all; `progress`
    records the iteration and says whether to go on: it returns False once the job is
    no longer running under this token (cancelled, failed by the time limit, or handed
    to a newer submission), which the job function turns into stopping.
    """

    database: str
    job_id: str
    submission: str

    def start(self, pid: int) -> bool:
        conn = connect(self.database)
        try:
            cur = conn.execute(
                "UPDATE jobs SET status = 'running', started_at = ?, worker_pid = ?,"
                " iteration = 0 WHERE id = ? AND status = 'queued' AND submission = ?",
                (time.time(), pid, self.job_id, self.submission),
            )
            return cur.rowcount == 1
        finally:
            conn.close()

    def progress(self, iteration: int, total: int) -> bool:
        conn = connect(self.database)
        try:
            cur = conn.execute(
                "UPDATE jobs SET iteration = ?, total = ? WHERE id = ? AND status = 'running'"
                " AND submission = ?",
                (iteration, total, self.job_id, self.submission),
            )
            return cur.rowcount == 1
        finally:
            conn.close()
