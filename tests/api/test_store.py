"""The SQLite job store: a real file in WAL mode, guarded transitions, recovery."""

from __future__ import annotations

import pytest

from api.store import JobStore, SQLiteJobReporter, connect


@pytest.fixture
def store(tmp_path):
    s = JobStore(tmp_path / "jobs.sqlite3")
    yield s
    s.close()


def new_job(store: JobStore) -> str:
    return store.create(scenario_name="case", scenario_json='{"fleet": []}', algorithm=None,
                        seed=None, total=10).id


def reporter(store: JobStore, job: str, token: str = "t1") -> SQLiteJobReporter:
    """What the pool hands a worker: the job is (re)submitted under `token`."""
    store.assign_submission(job, token)
    return SQLiteJobReporter(str(store.path), job, token)


def test_file_is_in_wal_mode(store):
    conn = connect(store.path)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_worker_claims_reports_and_the_service_completes(store):
    job = new_job(store)
    worker = reporter(store, job)
    assert worker.start(1234)
    assert not worker.start(1234)  # a job is claimed once
    assert worker.progress(4, 10)
    record = store.get(job)
    assert (record.status, record.worker_pid, record.iteration) == ("running", 1234, 4)
    assert store.complete(job, '{"ok": 1}', {"a.waypoints": ("text/plain", b"QGC")})
    record = store.get(job)
    assert record.status == "done" and record.iteration == 10 and record.result_json
    assert store.file(job, "a.waypoints").data == b"QGC"
    assert not worker.progress(5, 10)  # done: the worker is told to stop


def test_cancelled_job_is_never_claimed_and_late_results_are_discarded(store):
    queued, running = new_job(store), new_job(store)
    assert store.cancel(queued) == "queued"
    assert not reporter(store, queued).start(1)
    worker = reporter(store, running)
    assert worker.start(2)
    assert store.cancel(running) == "running"
    assert not worker.progress(3, 10)
    assert not store.complete(running, "{}", {"x": ("a/b", b"1")})
    assert store.get(running).status == "cancelled" and store.file_names(running) == []
    assert store.cancel(running) is None  # already finished


def test_time_limit_failure_wins_over_a_late_result(store):
    job = new_job(store)
    reporter(store, job).start(3)
    assert store.fail(job, "time limit exceeded", only_from=("running",))
    assert not store.complete(job, "{}", {})
    assert store.get(job).error == "time limit exceeded"


def test_recover_requeues_running_and_keeps_queued(tmp_path):
    path = tmp_path / "jobs.sqlite3"
    first = JobStore(path)
    done, running, queued, unlucky = (new_job(first), new_job(first), new_job(first),
                                      new_job(first))
    reporter(first, done).start(1)
    first.complete(done, '{"r": 1}', {"f": ("a/b", b"data")})
    reporter(first, running).start(2)
    first._conn.execute("UPDATE jobs SET service_stops = 2 WHERE id = ?", (unlucky,))
    # re-runs for other reasons (a sibling worker died) do not count as service stops
    first._conn.execute("UPDATE jobs SET attempts = 4 WHERE id = ?", (running,))
    reporter(first, unlucky).start(3)
    first.close()  # no clean stop: as after a crash
    second = JobStore(path)
    failed, requeue = second.recover(max_stops=3)
    assert failed == [unlucky] and requeue == [running, queued]
    again = second.get(running)
    assert (again.status, again.attempts, again.worker_pid, again.started_at) == (
        "queued", 5, None, None)
    assert "the service stopped 3 times" in second.get(unlucky).error
    assert second.get(done).status == "done" and second.file(done, "f").data == b"data"
    assert second.count_by_status() == {"queued": 2, "running": 0, "done": 1, "failed": 1,
                                        "cancelled": 0}
    second.close()


def test_a_store_written_before_service_stops_existed_opens(tmp_path):
    import sqlite3

    path = tmp_path / "old.sqlite3"
    store = JobStore(path)
    job = new_job(store)
    store.close()
    conn = sqlite3.connect(path)
    conn.execute("ALTER TABLE jobs DROP COLUMN service_stops")
    conn.commit()
    conn.close()
    again = JobStore(path)  # the column is added back, the job kept
    assert again.get(job) is not None
    reporter(again, job).start(1)
    again.close()
    failed, queued = JobStore(path).recover(max_stops=3)
    assert failed == [] and queued == [job]


def test_discard_removes_only_a_fresh_refused_job(store):
    fresh, started = new_job(store), new_job(store)
    reporter(store, started).start(1)
    assert not store.discard(started)
    assert store.discard(fresh)
    assert store.get(fresh) is None and store.get(started) is not None


def test_requeue_after_a_pool_break_counts_the_attempt(store):
    job = new_job(store)
    reporter(store, job).start(5)
    assert store.requeue(job, count_attempt=True)
    record = store.get(job)
    assert (record.status, record.attempts, record.worker_pid) == ("queued", 1, None)


def test_a_stale_submission_can_neither_claim_nor_report(store):
    job = new_job(store)
    old = reporter(store, job, "old")
    new = reporter(store, job, "new")  # resubmitted after a pool break
    assert not old.start(1)
    assert new.start(2)
    assert not old.progress(1, 10)
    assert new.progress(1, 10)
    assert store.get(job).worker_pid == 2
