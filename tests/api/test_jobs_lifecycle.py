"""Job life cycle over real HTTP with fault-injection job functions (tests/api/fake_jobs.py):
progress, cancel, full queue, killed worker, time limit, restart."""

from __future__ import annotations

import os
import signal
import time

import httpx

from tests.api.conftest import fake_scenario, stop, submit, wait_for
from tests.api.fake_jobs import fake_plan_job


def test_fake_job_runs_to_done_with_progress(settings_factory, serve):
    server = serve(settings_factory(), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        r = client.post("/plan", json=fake_scenario("fake-slow", iterations=30))
        assert r.status_code == 202
        body = r.json()
        assert r.headers["location"] == f"/plan/{body['id']}"
        assert body["status"] == "queued"
        mid = wait_for(client, body["id"], {"running", "done"},
                       what=lambda b: b["progress"]["iteration"] > 0)
        assert mid["progress"]["total"] == 30
        done = wait_for(client, body["id"], {"done"})
        assert done["progress"] == {"iteration": 30, "total": 30}
        assert done["result"]["verification"]["feasible"] is True
        assert done["started_at"] <= done["finished_at"]
        assert set(done["links"]["waypoints"]) == {"uav1", "uav2", "uav3"}


def test_failing_job_reports_the_reason(settings_factory, serve):
    server = serve(settings_factory(), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        job = submit(client, fake_scenario("fake-error"))
        body = wait_for(client, job, {"failed"})
        assert body["error"] == "ValueError: fake planner failure"
        r = client.get(f"/plan/{job}/missions/uav1.waypoints")
        assert r.status_code == 409 and "failed" in r.json()["detail"]


def test_cancel_queued_job_never_runs(settings_factory, serve):
    server = serve(settings_factory(workers=1, queue_size=4), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        blocker = submit(client, fake_scenario("fake-slow", iterations=200))
        wait_for(client, blocker, {"running"})
        queued = submit(client, fake_scenario("fake-slow", iterations=5))
        r = client.delete(f"/plan/{queued}")
        assert r.status_code == 200, r.text
        assert r.json()["previous_status"] == "queued"
        assert "never ran" in r.json()["outcome"]
        client.delete(f"/plan/{blocker}")
        wait_for(client, blocker, {"cancelled"},
                 what=lambda b: b["cancel"]["outcome"].startswith("stopped"))
        time.sleep(0.3)  # the worker is free: a queued job that still ran would start now
        body = client.get(f"/plan/{queued}").json()
        assert body["status"] == "cancelled" and body["started_at"] is None
        assert body["cancel"] == {"requested_while": "queued",
                                  "outcome": "never ran: cancelled while queued"}


def test_cancel_running_job_stops_the_worker(settings_factory, serve):
    server = serve(settings_factory(workers=1), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        job = submit(client, fake_scenario("fake-slow", iterations=500))
        wait_for(client, job, {"running"}, what=lambda b: b["progress"]["iteration"] > 2)
        r = client.delete(f"/plan/{job}")
        assert r.status_code == 200 and r.json()["previous_status"] == "running"
        body = wait_for(client, job, {"cancelled"},
                        what=lambda b: b["cancel"]["outcome"].startswith("stopped"))
        assert "stopped by the worker at iteration" in body["cancel"]["outcome"]
        assert client.delete(f"/plan/{job}").status_code == 200  # idempotent
        # The single worker is free again: a new job runs to the end.
        after = submit(client, fake_scenario("fake-slow", iterations=3))
        wait_for(client, after, {"done"})
        finished = submit(client, fake_scenario("fake-slow", iterations=1))
        wait_for(client, finished, {"done"})
        r = client.delete(f"/plan/{finished}")
        assert r.status_code == 409 and "already done" in r.json()["detail"]


def test_full_queue_answers_429_with_retry_after(settings_factory, serve):
    server = serve(settings_factory(workers=1, queue_size=1), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        jobs = [submit(client, fake_scenario("fake-slow", iterations=300)) for _ in range(2)]
        r = client.post("/plan", json=fake_scenario("fake-slow"))
        assert r.status_code == 429, r.text
        assert int(r.headers["retry-after"]) >= 1
        assert "queue full" in r.json()["detail"]
        listed = client.get("/plan").json()
        assert listed["count"] == 2  # the refused job left nothing behind
        for job in jobs:
            assert client.delete(f"/plan/{job}").status_code == 200
        deadline = time.monotonic() + 10
        while client.post("/plan", json=fake_scenario("fake-slow", iterations=1)
                          ).status_code != 202:
            assert time.monotonic() < deadline, "capacity never freed after cancelling"
            time.sleep(0.05)


def test_killed_worker_fails_its_job_and_the_service_goes_on(settings_factory, serve):
    server = serve(settings_factory(workers=2), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        victim = submit(client, fake_scenario("fake-slow", iterations=400))
        sibling = submit(client, fake_scenario("fake-slow", iterations=100))
        wait_for(client, victim, {"running"}, what=lambda b: b["progress"]["iteration"] > 0)
        wait_for(client, sibling, {"running"}, what=lambda b: b["progress"]["iteration"] > 0)
        queued = submit(client, fake_scenario("fake-slow", iterations=5))
        pid = server.app.state.store.get(victim).worker_pid
        assert pid and pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        body = wait_for(client, victim, {"failed"})
        assert f"worker process {pid} died (killed by signal SIGKILL)" in body["error"]
        # The sibling's worker was alive: it runs again on the renewed pool and finishes.
        assert wait_for(client, sibling, {"done"})["attempts"] == 1
        # The queued job runs on the renewed pool (a freed old worker may have claimed it
        # just before the old pool went down: then it counts one attempt).
        assert wait_for(client, queued, {"done"})["attempts"] in (0, 1)
        after = submit(client, fake_scenario("fake-slow", iterations=3))
        wait_for(client, after, {"done"})
        assert client.get("/healthz").json()["pool_renewals"] == 1


def test_time_limit_fails_the_job_and_recycles_its_worker(settings_factory, serve):
    server = serve(settings_factory(workers=1, job_time_limit_s=1.0), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        job = submit(client, fake_scenario("fake-hang"))
        wait_for(client, job, {"running"})
        pid = server.app.state.store.get(job).worker_pid
        body = wait_for(client, job, {"failed"}, timeout_s=20)
        assert "time limit exceeded: ran longer than 1 s" in body["error"]
        assert "worker process was recycled" in body["error"]
        deadline = time.monotonic() + 10
        while _alive(pid):
            assert time.monotonic() < deadline, f"worker {pid} still alive"
            time.sleep(0.05)
        after = submit(client, fake_scenario("fake-slow", iterations=3))
        wait_for(client, after, {"done"})


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (killed, not yet reaped by its parent) counts as dead
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_restart_keeps_results_and_reruns_jobs_left_running(settings_factory, serve):
    settings = settings_factory(workers=1)
    first = serve(settings, job_fn=fake_plan_job)
    with httpx.Client(base_url=first.url, timeout=10) as client:
        done = submit(client, fake_scenario("fake-slow", iterations=3))
        before = wait_for(client, done, {"done"})
        waypoints = client.get(f"/plan/{done}/missions/uav2.waypoints").content
        running = submit(client, fake_scenario("fake-slow", iterations=300))
        wait_for(client, running, {"running"})
        queued = submit(client, fake_scenario("fake-slow", iterations=3))
    stop(first)  # a graceful stop re-queues the running job; a crash would leave it
    # "running": make the file look like after a crash.
    with store_file(settings.database) as c:
        c.execute("UPDATE jobs SET status = 'running' WHERE id = ?", (running,))
    second = serve(settings, job_fn=fake_plan_job)
    with httpx.Client(base_url=second.url, timeout=10) as client:
        again = client.get(f"/plan/{done}").json()
        assert again["result"] == before["result"]
        assert client.get(f"/plan/{done}/missions/uav2.waypoints").content == waypoints
        rerun = wait_for(client, running, {"done"}, what=lambda b: b["attempts"] == 1)
        assert rerun["error"] is None
        wait_for(client, queued, {"done"})  # queued at the stop: run after the restart


def store_file(path):
    from contextlib import closing

    from api.store import connect

    return closing(connect(path))


def test_long_poll_answers_when_the_job_finishes(settings_factory, serve):
    import threading

    server = serve(settings_factory(workers=1), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=30) as client:
        job = submit(client, fake_scenario("fake-slow", iterations=20))
        body = client.get(f"/plan/{job}", params={"wait_s": 25}).json()
        assert body["status"] == "done" and body["result"] is not None
        # Not finished within wait_s: the answer is the current state.
        slow = submit(client, fake_scenario("fake-slow", iterations=2000))
        assert client.get(f"/plan/{slow}", params={"wait_s": 0.3}).json()["status"] in (
            "queued", "running")
        # A cancel wakes a waiting request.
        answers: list[dict] = []
        waiter = threading.Thread(target=lambda: answers.append(
            client.get(f"/plan/{slow}", params={"wait_s": 25}).json()))
        waiter.start()
        time.sleep(0.3)
        client.delete(f"/plan/{slow}")
        waiter.join(timeout=20)
        assert answers and answers[0]["status"] == "cancelled"
        assert client.get(f"/plan/{slow}", params={"wait_s": 61}).status_code == 422
