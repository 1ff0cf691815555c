"""The SQLite file on a real full disk (a small tmpfs mounted for the test; it needs
root, and skips with that reason otherwise) and read-only: requests
that must write answer 503 with Retry-After, what is stored stays readable and
unchanged, a job that could not record its progress or result runs again and
finishes once the disk has room, and the file passes `PRAGMA integrity_check`."""

from __future__ import annotations

import errno
import os
import sqlite3
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from tests.api.conftest import fake_scenario, submit, wait_for
from tests.api.fake_jobs import fake_plan_job

pytestmark = pytest.mark.timeout(120)

DISK_BYTES = 4 * 1024 * 1024


@pytest.fixture
def small_disk(tmp_path) -> Path:
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs",
                           str(mount)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs for a real full disk (needs root): "
                    f"{done.stderr.strip()}")
    yield mount
    subprocess.run(["mount", "-o", "remount,rw", str(mount)], capture_output=True)
    subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def fill(disk: Path) -> Path:
    """Write a file until the disk is full (ENOSPC, down to its last 512 bytes)."""
    filler = disk / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        for size in (65536, 512):
            try:
                while True:
                    os.write(fd, b"\0" * size)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC, exc
    finally:
        os.close(fd)
    return filler


def integrity(db: Path) -> list[tuple]:
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return conn.execute("PRAGMA integrity_check").fetchall()
    finally:
        conn.close()


def test_full_disk_answers_503_loses_nothing_and_recovers(small_disk, settings_factory,
                                                          serve):
    db = small_disk / "jobs.sqlite3"
    server = serve(settings_factory(database=db, workers=1), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=20) as client:
        done = submit(client, fake_scenario("fake-slow", iterations=2))
        before = wait_for(client, done, {"done"})
        waypoints = client.get(f"/plan/{done}/missions/uav1.waypoints").content
        # a job running when the disk fills: its progress writes fail
        running = submit(client, fake_scenario("fake-slow", iterations=150))
        wait_for(client, running, {"running"})
        filler = fill(small_disk)

        r = client.post("/plan", json=fake_scenario("fake-slow", iterations=2))
        assert r.status_code == 503, r.text
        assert "full" in r.json()["detail"] and "nothing was changed" in r.json()["detail"]
        assert r.headers["Retry-After"] == "30"
        # what is stored is still served, unchanged
        assert client.get(f"/plan/{done}").json()["result"] == before["result"]
        assert client.get(f"/plan/{done}/missions/uav1.waypoints").content == waypoints
        listed = client.get("/plan")
        assert listed.status_code == 200 and listed.json()["count"] == 2
        time.sleep(4.0)  # the running job has hit the full disk by now
        assert client.get(f"/plan/{running}").json()["status"] in ("queued", "running")

        filler.unlink()  # room again: the job runs again and finishes
        body = wait_for(client, running, {"done"}, timeout_s=60)
        assert body["error"] is None
        after = submit(client, fake_scenario("fake-slow", iterations=2))
        wait_for(client, after, {"done"})
        assert client.get("/plan").json()["count"] == 3  # the refused job was never stored
    assert integrity(db) == [("ok",)]


def test_read_only_store_answers_503_and_keeps_serving_what_it_has(tmp_path,
                                                                   settings_factory, serve):
    # A file system cannot be remounted read-only under a file open for writing, so the
    # read-only store is SQLite's own read-only mode on the real file (fault injection:
    # the service's connection swapped for one opened with mode=ro, which refuses
    # writes with SQLITE_READONLY exactly as a read-only file does).
    db = tmp_path / "jobs.sqlite3"
    server = serve(settings_factory(database=db, workers=1), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=20) as client:
        done = submit(client, fake_scenario("fake-slow", iterations=2))
        before = wait_for(client, done, {"done"})
        store = server.app.state.store
        writable = store._conn
        store._conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, isolation_level=None,
                                      check_same_thread=False)
        try:
            r = client.post("/plan", json=fake_scenario("fake-slow", iterations=2))
            assert r.status_code == 503, r.text
            assert "readonly" in r.json()["detail"]
            assert r.headers["Retry-After"] == "30"
            assert client.get(f"/plan/{done}").json()["result"] == before["result"]
            assert client.get(f"/plan/{done}/missions/uav2.plan").status_code == 200
            assert client.get("/plan").json()["count"] == 1
        finally:
            store._conn.close()
            store._conn = writable
        again = submit(client, fake_scenario("fake-slow", iterations=2))
        wait_for(client, again, {"done"})
        assert client.get("/plan").json()["count"] == 2
    assert integrity(db) == [("ok",)]
