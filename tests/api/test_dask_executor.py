"""The service on a Dask cluster (api/cluster.py): a real LocalCluster of 2 worker
processes on 127.0.0.1, reached through its scheduler address as a remote cluster
would be; jobs, progress, cancel, time limit, a worker killed mid-job, the scheduler
unreachable."""

from __future__ import annotations

import os
import signal
import socket
import time

import httpx
import pytest

from api.store import JobStore
from tests.api.conftest import fake_scenario, small_case1, submit, wait_for
from tests.api.fake_jobs import fake_plan_job

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")


NO_HTTP_DEFAULT_PORT = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}


@pytest.fixture(scope="module")
def cluster():
    # allowed-failures 1: a task whose worker dies is run once more elsewhere; a
    # second death fails it (KilledWorker), so one cluster shows both outcomes.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        # A plain LocalCluster (its workers with Dask's profiler), as a user's cluster
        # would be; the scheduler's HTTP endpoints on a free port, not 8787.
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, worker_dashboard_address=None,
                                     host="127.0.0.1", scheduler_port=0,
                                     scheduler_kwargs=NO_HTTP_DEFAULT_PORT)
    yield c
    c.close()


@pytest.fixture
def dask_settings(settings_factory, cluster):
    def make(**overrides: object):
        return settings_factory(executor="dask", dask_address=cluster.scheduler_address,
                                **overrides)
    return make


def test_plans_run_on_the_cluster_with_progress(dask_settings, serve):
    server = serve(dask_settings())
    with httpx.Client(base_url=server.url, timeout=10) as client:
        real = submit(client, small_case1())
        # long enough to be seen mid-run (100 iterations once finished between two polls)
        slow = submit(client, fake_scenario("fake-slow", iterations=1500))
        seen = wait_for(client, slow, {"running"},
                        what=lambda b: 0 < b["progress"]["iteration"] < 1500)
        assert seen["progress"]["total"] == 1500
        body = wait_for(client, real, {"done"})
        assert body["result"]["algorithm"] == "mp-cgwo"
        assert client.get(f"/plan/{real}/missions/uav1.waypoints").status_code == 200
        wait_for(client, slow, {"done"})
        # The same plan as the local pipeline (deterministic across executors).
        r = client.post("/plan", json=small_case1())
        again = wait_for(client, r.json()["id"], {"done"})
        assert again["result"]["cost"] == body["result"]["cost"]


def test_cancel_stops_the_worker_and_time_limit_fails(dask_settings, serve):
    server = serve(dask_settings(job_time_limit_s=1.5), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        job = submit(client, fake_scenario("fake-slow", iterations=2000))  # ~40 s
        wait_for(client, job, {"running"}, what=lambda b: b["progress"]["iteration"] > 0)
        assert client.delete(f"/plan/{job}").status_code == 200
        body = wait_for(client, job, {"cancelled"},
                        what=lambda b: b["cancel"]["outcome"].startswith("stopped"))
        assert "stopped by the worker at iteration" in body["cancel"]["outcome"]
        over = submit(client, fake_scenario("fake-slow", iterations=2000))
        body = wait_for(client, over, {"failed"}, timeout_s=30)
        assert "time limit exceeded" in body["error"]
        # Both workers free again: two short jobs finish at once.
        short = [submit(client, fake_scenario("fake-slow", iterations=5)) for _ in range(2)]
        for s in short:
            wait_for(client, s, {"done"}, timeout_s=20)


def test_without_an_address_the_service_starts_a_local_cluster(settings_factory, serve):
    server = serve(settings_factory(executor="dask", workers=2), job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        jobs = [submit(client, fake_scenario("fake-slow", iterations=20)) for _ in range(3)]
        pids = {wait_for(client, j, {"done"})["result"]["algorithm"] for j in jobs}
        assert pids == {"fake"}


def _kill_worker_of(client: httpx.Client, store: JobStore, job: str) -> int:
    wait_for(client, job, {"running"}, what=lambda b: b["progress"]["iteration"] > 0)
    pid = store.get(job).worker_pid
    os.kill(pid, signal.SIGKILL)
    return pid


def test_a_killed_worker_reruns_then_fails_its_job(dask_settings, serve, tmp_path):
    settings = dask_settings()
    server = serve(settings, job_fn=fake_plan_job)
    store = JobStore(settings.database)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        job = submit(client, fake_scenario("fake-slow", iterations=150))  # ~3 s
        first = _kill_worker_of(client, store, job)
        # Dask runs it again on the other worker: counted, and it finishes.
        body = wait_for(client, job, {"done"}, timeout_s=40)
        assert body["attempts"] == 1
        assert store.get(job).worker_pid != first
        # Killed twice: past the scheduler's allowed failures, failed with the reason.
        job = submit(client, fake_scenario("fake-slow", iterations=400))
        first = _kill_worker_of(client, store, job)
        wait_for(client, job, {"running"},
                 what=lambda b: b["attempts"] == 1 and b["progress"]["iteration"] > 0)
        _kill_worker_of(client, store, job)
        body = wait_for(client, job, {"failed"}, timeout_s=40)
        assert "Dask worker tcp://127.0.0.1:" in body["error"]
        assert "died while running this job" in body["error"]
        # The cluster (its nannies restarted the workers) keeps planning.
        after = submit(client, fake_scenario("fake-slow", iterations=3))
        wait_for(client, after, {"done"}, timeout_s=40)
    store.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_unreachable_is_503_and_queued_jobs_wait(settings_factory, serve):
    port = _free_port()
    settings = settings_factory(executor="dask", dask_address=f"tcp://127.0.0.1:{port}")
    # A job stored by an earlier run, still queued.
    store = JobStore(settings.database)
    scenario = fake_scenario("fake-slow", iterations=5)
    import json

    record = store.create(scenario_name="fake-slow", scenario_json=json.dumps(scenario),
                          algorithm=None, seed=None, total=5)
    server = serve(settings, job_fn=fake_plan_job)
    with httpx.Client(base_url=server.url, timeout=10) as client:
        r = client.post("/plan", json=scenario)
        assert r.status_code == 503, r.text
        assert int(r.headers["Retry-After"]) >= 1
        assert "Dask scheduler tcp://127.0.0.1:" in r.json()["detail"]
        assert client.get(f"/plan/{record.id}").json()["status"] == "queued"
        assert client.get("/healthz").status_code == 200
        # The scheduler comes up: the queued job runs.
        late = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                        dashboard_address=None, worker_dashboard_address=None,
                                        host="127.0.0.1", scheduler_port=port,
                                        scheduler_kwargs=NO_HTTP_DEFAULT_PORT)
        try:
            wait_for(client, record.id, {"done"}, timeout_s=40)
            job = submit(client, scenario)
            wait_for(client, job, {"done"}, timeout_s=20)
        finally:
            late.close()
        # Gone again: new jobs 503, never 500.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            r = client.post("/plan", json=scenario)
            assert r.status_code in (202, 503), r.text
            if r.status_code == 503:
                break
            time.sleep(0.5)
        assert r.status_code == 503
    store.close()


def test_bench_fans_out_to_the_scheduler_with_the_same_results(cluster, tmp_path):
    import json

    from api.cli import main

    path = tmp_path / "small.json"
    path.write_text(json.dumps(small_case1(iterations=10)))
    costs = {}
    for where in (["--dask", cluster.scheduler_address], ["--workers", "1"]):
        out = tmp_path / f"bench{len(costs)}.json"
        assert main(["bench", str(path), "--runs", "3", "--algorithms", "mp-cgwo,de",
                     "--json", str(out), *where]) == 0
        doc = json.loads(out.read_text())
        costs[where[0]] = {a: r["costs"] for a, r in doc["results"].items()}
    assert costs["--dask"] == costs["--workers"]


def test_bench_names_an_unreachable_scheduler(tmp_path, capsys):
    from api.cli import main

    out = tmp_path / "bench.json"
    status = main(["bench", "scenarios/paper-case1.json", "--runs", "1", "--json", str(out),
                   "--dask", f"tcp://127.0.0.1:{_free_port()}"])
    assert status == 1
    assert "cannot reach the scheduler" in capsys.readouterr().err
    assert not out.exists()


def _reports_while_the_scheduler_stalls(gate: str, out: str) -> None:
    """On a worker: wait for the scheduler to stall (gate file), then time 20 reports."""
    from pathlib import Path

    from api.cluster import DaskJobReporter

    Path(out + ".started").touch()
    deadline = time.monotonic() + 30
    while not Path(gate).exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    reporter = DaskJobReporter("gcs-planner-test-topic", "job-stall", "s1")
    t0 = time.monotonic()
    answers = [reporter.progress(i, 20) for i in range(1, 21)]
    Path(out).write_text(f"{time.monotonic() - t0} {all(answers)}")


def test_a_job_never_waits_for_the_scheduler(cluster, tmp_path):
    """Progress reports are fire and forget and the stop flag is looked up on the worker:
    with the scheduler's event loop stalled for 3 s, 20 reports still take well under
    a second (a round trip to the scheduler per report would wait out the stall)."""
    gate, out = tmp_path / "stalled", tmp_path / "elapsed"

    def stall(path: str) -> None:  # runs on the scheduler's event loop: blocks it
        from pathlib import Path

        Path(path).touch()
        time.sleep(3.0)

    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        task = client.submit(_reports_while_the_scheduler_stalls, str(gate), str(out),
                             pure=False)
        deadline = time.monotonic() + 30
        while not (tmp_path / "elapsed.started").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        client.run_on_scheduler(stall, str(gate))
        task.result(timeout=30)
    elapsed, all_true = out.read_text().split()
    assert all_true == "True"
    assert float(elapsed) < 1.0, f"20 reports took {elapsed} s while the scheduler stalled"


def _answers_on_worker(pairs: list[tuple[str, str]]) -> list[bool]:
    from api.cluster import DaskJobReporter

    return [DaskJobReporter("gcs-planner-test-topic", j, s).progress(1, 2) for j, s in pairs]


def _stop_requested_here(job_id: str, submission: str) -> bool:
    from api.cluster import _STOP_REQUESTS

    return (job_id, submission) in _STOP_REQUESTS


def test_a_stop_request_reaches_only_its_job_on_its_worker(cluster):
    from api.cluster import request_stop, run_on_worker

    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        first, other = sorted(client.scheduler_info()["workers"])
        client.run(request_stop, "job-a", "s2", workers=[first])
        assert client.run(_stop_requested_here, "job-a", "s2", workers=[first])[first]
        pairs = [("job-a", "s2"), ("job-a", "s1"), ("job-b", "s2")]
        # Only that submission of that job is stopped, and only on that worker.
        assert client.submit(_answers_on_worker, pairs, workers=[first],
                             pure=False).result() == [False, True, True]
        assert client.submit(_answers_on_worker, pairs, workers=[other],
                             pure=False).result() == [True, True, True]
        # The request goes with its job: once the job ends the flag is dropped.
        from api.jobs import PlanJob

        def stopped_job(job: PlanJob, reporter) -> bool:  # FAKE job: reports once
            return reporter.progress(1, 2)

        job = PlanJob("job-a", "{}", submission="s2")
        from api.cluster import DaskJobReporter

        reporter = DaskJobReporter("gcs-planner-test-topic", "job-a", "s2")
        result = client.submit(run_on_worker, stopped_job, job, reporter, workers=[first],
                               pure=False).result()
        assert result.output is False
        assert client.run(_stop_requested_here, "job-a", "s2",
                          workers=[first])[first] is False


def _periodic_callbacks(dask_worker) -> list[str]:
    return sorted(dask_worker.periodic_callbacks)


def _environment(dask_worker) -> dict:
    return {"MALLOC_TRIM_THRESHOLD_": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "tick_ms": dask_worker.periodic_callbacks["tick"].callback_time}


def test_the_planner_workers_run_without_the_profiler(cluster, monkeypatch):
    """Dask's statistical profiler (a stack sample of the running plan every 10 ms on
    the worker's event loop) is off on the service's own LocalCluster and is taken out
    of a user's workers when the service (or `gcs-planner bench --dask`) connects."""
    from api.cluster import PlanWorkerSetup, local_cluster

    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        client.register_plugin(PlanWorkerSetup())
        for callbacks in client.run(_periodic_callbacks).values():
            assert "heartbeat" in callbacks
            assert "profile" not in callbacks and "profile-cycle" not in callbacks
    # A nanny writes its pre-spawn environment into its own process too (Dask does so
    # on purpose): the plain clusters of this module left MALLOC_TRIM_THRESHOLD_ here,
    # where a service process would not have it.
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with local_cluster(1) as own, distributed.Client(own, set_as_default=False) as client:
        assert own.scheduler.http_server.port != 8787
        for callbacks in client.run(_periodic_callbacks).values():
            assert "heartbeat" in callbacks and "profile" not in callbacks
        # glibc's malloc as it is (no MALLOC_TRIM_THRESHOLD_ from the nanny), numpy on
        # one thread (the nanny's other settings kept), the housekeeping slowed down.
        for env in client.run(_environment).values():
            assert env == {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1",
                           "tick_ms": 500.0}


def test_the_documented_dask_settings_are_the_services():
    """docs/service.md's gcs-planner.yaml (for `dask scheduler` / `dask worker`) says
    what the service's own LocalCluster runs with."""
    import re
    from pathlib import Path

    import yaml

    from api.cluster import CLUSTER_CONFIG

    text = (Path(__file__).resolve().parents[2] / "docs" / "service.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", text, re.S)
    assert block is not None

    def flat(tree: dict, prefix: str = "") -> dict:
        out = {}
        for key, value in tree.items():
            if isinstance(value, dict):
                out.update(flat(value, f"{prefix}{key}."))
            else:
                out[f"{prefix}{key}"] = value
        return out

    assert flat(yaml.safe_load(block.group(1))) == CLUSTER_CONFIG
