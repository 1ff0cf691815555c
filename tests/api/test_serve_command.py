"""`gcs-planner serve` as an operator starts it: a subprocess, settings from the
environment and options, a graceful stop that re-queues the running plan."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import httpx
import pytest

from tests.api.conftest import ROOT, small_case1

pytestmark = pytest.mark.timeout(90)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(db, port: int, **env: str) -> subprocess.Popen:
    environ = {**os.environ, "GCS_PLANNER_LOG_LEVEL": "warning", **env}
    return subprocess.Popen([sys.executable, "-m", "api", "serve", "--port", str(port),
                             "--database", str(db), "--workers", "1"],
                            cwd=ROOT, env=environ, stderr=subprocess.PIPE, text=True)


def wait_healthy(url: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 60  # a start takes ~17 s on a machine loaded 10x
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        try:
            if httpx.get(f"{url}/healthz", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise AssertionError("gcs-planner serve did not become healthy")


def stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)
        raise


def test_serve_stops_gracefully_and_the_running_plan_runs_again(tmp_path):
    db = tmp_path / "jobs.sqlite3"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    proc = start(db, port, GCS_PLANNER_QUEUE_SIZE="3")
    try:
        wait_healthy(url, proc)
        assert httpx.get(f"{url}/healthz").json()["capacity"] == 4  # 1 worker + queue 3
        job = httpx.post(f"{url}/plan",
                         json=small_case1(iterations=5000, population=20, waypoints=10)
                         ).json()["id"]
        deadline = time.monotonic() + 30
        while httpx.get(f"{url}/plan/{job}").json()["progress"]["iteration"] == 0:
            assert time.monotonic() < deadline
            time.sleep(0.1)
    finally:
        stop(proc)
    # uvicorn re-raises the SIGTERM after its graceful shutdown; what shows the shutdown
    # ran is the plan being re-queued rather than failed as after a crash.
    assert proc.returncode in (0, -signal.SIGTERM), proc.stderr.read()
    proc = start(db, port)
    try:
        wait_healthy(url, proc)
        body = httpx.get(f"{url}/plan/{job}").json()
        assert body["status"] in ("queued", "running"), body  # re-queued, not failed
        assert httpx.delete(f"{url}/plan/{job}").status_code == 200
    finally:
        stop(proc)


def test_bad_settings_exit_2_naming_the_variable(tmp_path):
    proc = start(tmp_path / "x.sqlite3", free_port(), GCS_PLANNER_TOKEN="short")
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "GCS_PLANNER_TOKEN" in err and "at least 16 characters" in err
