"""Crashes of real processes under load: `gcs-planner serve` as a subprocess planning
real (small) scenarios, its worker processes and the service itself killed with
SIGKILL mid-job, three rounds. Nothing finished is lost, nothing stays `running`,
re-queued jobs finish, the SQLite file passes `PRAGMA integrity_check`, and no worker
process outlives its service."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.api.conftest import ROOT, small_case1

pytestmark = pytest.mark.timeout(300)

ROUNDS = 3
JOBS_PER_ROUND = 5


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    """`gcs-planner serve` on a fresh port over the given SQLite file."""

    def __init__(self, db: Path, workers: int = 2) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "GCS_PLANNER_LOG_LEVEL": "warning",
               "GCS_PLANNER_QUEUE_SIZE": "32"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "api", "serve", "--port", str(self.port),
             "--database", str(db), "--workers", str(workers)],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.proc.stderr.read()
            try:
                if httpx.get(f"{self.url}/healthz", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        else:
            raise AssertionError("gcs-planner serve did not become healthy")
        self.client = httpx.Client(base_url=self.url, timeout=60)

    def kill(self) -> None:
        self.client.close()
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)
        self.proc.stderr.close()

    def stop(self) -> None:
        self.client.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(timeout=10)
            self.proc.stderr.close()


def rows(db: Path, sql: str, args: tuple = ()) -> list[tuple]:
    conn = sqlite3.connect(str(db), timeout=10)
    try:
        return conn.execute(sql, args).fetchall()
    finally:
        conn.close()


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_until(predicate, timeout_s: float, what: str):  # noqa: ANN001, ANN202
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def snapshot(service: Service, job_id: str) -> tuple[dict, str]:
    """A done job as the client sees it: its body and a digest of every file."""
    body = service.client.get(f"/plan/{job_id}").json()
    digest = hashlib.sha256()
    for url in [body["links"]["plan_json"], *body["links"]["waypoints"].values(),
                *body["links"]["plans"].values()]:
        r = service.client.get(url)
        assert r.status_code == 200, (url, r.text)
        digest.update(r.content)
    return body["result"], digest.hexdigest()


def test_kill_9_of_workers_and_of_the_service_under_load_loses_nothing(tmp_path):
    db = tmp_path / "jobs.sqlite3"
    scenario = small_case1(iterations=40, population=12, waypoints=6)
    submitted: list[str] = []
    finished: dict[str, tuple[dict, str]] = {}  # done jobs seen, and what they were
    killed_workers: dict[str, int] = {}  # job -> pid killed while running it
    orphans: list[int] = []

    services: list[Service] = []  # stopped at the end whatever happens (no leaked server)
    try:
        run_rounds(db, scenario, submitted, finished, killed_workers, orphans, services)
    finally:
        for started in services:
            if started.proc.poll() is None:
                started.kill()
    check_the_end(db, submitted, finished, killed_workers)


def run_rounds(db, scenario, submitted, finished, killed_workers, orphans,  # noqa: ANN001
               services) -> None:
    for _round in range(ROUNDS):
        service = Service(db)
        services.append(service)
        for job_id in submitted:  # every finished job is still there, unchanged
            if job_id in finished:
                assert snapshot(service, job_id) == finished[job_id], job_id
        for i in range(JOBS_PER_ROUND):
            r = service.client.post("/plan", json=scenario, params={"seed": len(submitted) + i})
            assert r.status_code == 202, r.text
            submitted.append(r.json()["id"])
        # kill -9 the worker of a running job
        job, pid = wait_until(lambda: rows(
            db, "SELECT id, worker_pid FROM jobs WHERE status = 'running'"
                " AND worker_pid IS NOT NULL AND iteration > 0 LIMIT 1"),
            120, "a running job")[0]
        os.kill(pid, signal.SIGKILL)
        killed_workers[job] = pid
        # let some jobs finish, then kill -9 the service while others run
        seen = len(finished)
        wait_until(lambda seen=seen: rows(db, "SELECT COUNT(*) FROM jobs"
                                              " WHERE status = 'done'")[0][0] > seen,
                   120, "a job done")
        wait_until(lambda: rows(db, "SELECT id FROM jobs WHERE status = 'running'"
                                    " AND worker_pid IS NOT NULL"), 120, "a running job")
        for (job_id,) in rows(db, "SELECT id FROM jobs WHERE status = 'done'"):
            if job_id not in finished:
                finished[job_id] = snapshot(service, job_id)
        orphans += [p for (p,) in rows(db, "SELECT worker_pid FROM jobs"
                                           " WHERE status = 'running'")]
        service.kill()
        # the service's workers do not outlive it (they would plan for nobody)
        pids = list(orphans)
        wait_until(lambda pids=pids: not any(alive(p) for p in pids), 10,
                   "orphan workers to exit")



def check_the_end(db, submitted, finished, killed_workers) -> None:  # noqa: ANN001
    service = Service(db)
    try:
        wait_until(lambda: not rows(db, "SELECT id FROM jobs WHERE status IN"
                                        " ('queued', 'running')"), 240, "every job to finish")
        for job_id, result in finished.items():
            assert snapshot(service, job_id) == result, f"finished job {job_id} changed"
        statuses = dict(rows(db, "SELECT id, status FROM jobs"))
        assert set(statuses) == set(submitted)
        for job_id in submitted:
            body = service.client.get(f"/plan/{job_id}").json()
            if job_id in killed_workers and body["status"] == "failed":
                # the job whose worker was killed fails clearly (the others re-run)
                assert f"worker process {killed_workers[job_id]} died (killed by signal" \
                       " SIGKILL)" in body["error"]
            else:
                assert body["status"] == "done", (job_id, body["status"], body.get("attempts"),
                                                  body.get("error"))
        rerun = [j for j in submitted if service.client.get(f"/plan/{j}").json()["attempts"]]
        assert rerun, "no job was re-queued: the kills hit nothing"
        assert rows(db, "PRAGMA integrity_check") == [("ok",)]
    finally:
        service.stop()
