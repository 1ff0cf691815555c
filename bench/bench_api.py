"""HTTP service throughput against the bare process pool, side by side.

    python bench/bench_api.py [--plans 200] [--clients 20] [--workers N] [--iterations K]
                              [--rounds 4] [--executor process|dask|both]

1. bare pool: C client threads, each submitting a Case-1 plan to a ProcessPoolExecutor
   (the same fork-server pool the service uses) and waiting for it, until N plans ran.
2. service: `gcs-planner serve` in a subprocess on 127.0.0.1 (temporary SQLite file);
   C client threads each POST /plan, long-poll GET /plan/{id}?wait_s=30 until done,
   repeat (a 429 is retried after its Retry-After and counted, not an error).

With `--executor dask` (or `both`) the same two modes run on a Dask LocalCluster of
N single-threaded worker processes started by the benchmark: the bare mode submits
the job function straight to the cluster (`Client.submit`), the service runs with
GCS_PLANNER_EXECUTOR=dask and GCS_PLANNER_DASK_ADDRESS set to that cluster. With
`both`, all four modes alternate and the Dask service is also compared with the
process-pool service (the cluster's overhead; target >= 0.80).

Both run the same job with the same workers: the shared pipeline (plan, missions,
verification, files) without the figure, which the service draws only when
GET /plan/{id}/plot.png first asks for it (a job's critical path is planning and
export). The machine is shared, so the two modes alternate in `--rounds`
rounds (plans/rounds each per round) and the totals are compared. Prints plans/s,
p50/p99 latency (submit to done seen), errors, and the service's throughput as a
fraction of the bare pool's (target >= 0.90, 0 errors).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

POLL_S = 0.05  # warm-up polling
# Clients long-poll (GET /plan/{id}?wait_s=): a client polling every 50 ms costs the
# service and the planners CPU on a small machine (measured: 20 such clients held the
# service at ~0.6 of the bare pool on 2 cores); an operator UI should wait instead.
LONG_POLL_S = 30.0
TARGET_RATIO = 0.90
DASK_TARGET_RATIO = 0.80  # the Dask service against the process-pool service


def bare_job(scenario_json: str) -> tuple[str, int]:
    """What a service worker does for a plan, minus the store: the pipeline (no figure:
    the service draws it on demand) and the serialisation of its output back to the
    parent."""
    from api.pipeline import run_pipeline
    from gcs_planner.scenario import parse_scenario

    output = run_pipeline(parse_scenario(scenario_json), plot=False)
    return output.result.model_dump_json(), sum(len(b) for b in output.files.values())


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    k = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[k]


class Tally:
    def __init__(self, plans: int) -> None:
        self.lock = threading.Lock()
        self.left = plans
        self.latencies: list[float] = []
        self.errors: list[str] = []
        self.throttled = 0

    def take(self) -> bool:
        with self.lock:
            if self.left <= 0:
                return False
            self.left -= 1
            return True


def run_clients(clients: int, plans: int, one_plan) -> tuple[float, Tally]:  # noqa: ANN001
    tally = Tally(plans)

    def client() -> None:
        while tally.take():
            start = time.perf_counter()
            try:
                error = one_plan(tally)
            except Exception as exc:  # a benchmark counts failures, it does not stop
                error = f"{type(exc).__name__}: {exc}"
            with tally.lock:
                if error:
                    tally.errors.append(error)
                else:
                    tally.latencies.append(time.perf_counter() - start)

    threads = [threading.Thread(target=client) for _ in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0, tally


def bench_bare(scenario_json: str, workers: int, clients: int, plans: int) -> tuple[float, Tally]:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["api.jobs", "api.pipeline"])
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        list(pool.map(bare_job, [scenario_json] * workers))  # warm up: workers started

        def one_plan(_tally: Tally) -> str | None:
            result_json, size = pool.submit(bare_job, scenario_json).result()
            return None if result_json and size > 0 else "empty output"

        return run_clients(clients, plans, one_plan)


def bench_dask_bare(scenario_json: str, address: str, clients: int, plans: int
                    ) -> tuple[float, Tally]:
    from distributed import Client

    with Client(address, set_as_default=False) as client:
        def one_plan(_tally: Tally) -> str | None:
            result_json, size = client.submit(bare_job, scenario_json, pure=False).result()
            return None if result_json and size > 0 else "empty output"

        return run_clients(clients, plans, one_plan)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_service(scenario: dict, workers: int, clients: int, plans: int,
                  db: Path, dask_address: str | None = None) -> tuple[float, Tally]:
    port = free_port()
    env = {**os.environ, "GCS_PLANNER_DATABASE": str(db), "GCS_PLANNER_WORKERS": str(workers),
           "GCS_PLANNER_QUEUE_SIZE": str(max(clients, 1)), "GCS_PLANNER_PORT": str(port),
           "GCS_PLANNER_HOST": "127.0.0.1", "GCS_PLANNER_LOG_LEVEL": "warning"}
    if dask_address is not None:
        env.update(GCS_PLANNER_EXECUTOR="dask", GCS_PLANNER_DASK_ADDRESS=dask_address)
    server = subprocess.Popen([sys.executable, "-m", "api", "serve"], cwd=ROOT, env=env)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/healthz", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit("the service did not start")
            time.sleep(0.1)
        # Read timeout above the long poll: a parked GET answers after LONG_POLL_S.
        http = httpx.Client(base_url=base, timeout=LONG_POLL_S + 30,
                            limits=httpx.Limits(max_connections=clients + 4))
        for _ in range(workers):  # warm up like the bare pool
            job = http.post("/plan", json=scenario).json()["id"]
            while http.get(f"/plan/{job}").json()["status"] not in ("done", "failed"):
                time.sleep(POLL_S)

        def one_plan(tally: Tally) -> str | None:
            while True:
                r = http.post("/plan", json=scenario)
                if r.status_code != 429:
                    break
                with tally.lock:
                    tally.throttled += 1
                time.sleep(float(r.headers.get("retry-after", "1")))
            if r.status_code != 202:
                return f"POST /plan {r.status_code}: {r.text[:200]}"
            job = r.json()["id"]
            while True:
                body = http.get(f"/plan/{job}", params={"wait_s": LONG_POLL_S})
                if body.status_code != 200:
                    return f"GET /plan/{job} {body.status_code}"
                status = body.json()["status"]
                if status == "done":
                    return None
                if status in ("failed", "cancelled"):
                    return f"job {status}: {body.json()['error']}"

        return run_clients(clients, plans, one_plan)
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()


def merge(parts: list[tuple[float, Tally]]) -> tuple[float, Tally]:
    total = Tally(0)
    for _, t in parts:
        total.latencies += t.latencies
        total.errors += t.errors
        total.throttled += t.throttled
    return sum(elapsed for elapsed, _ in parts), total


def row(name: str, elapsed: float, tally: Tally) -> str:
    done = len(tally.latencies)
    return (f"{name:<13} {done:>6} {elapsed:>9.1f} {done / elapsed:>8.2f}"
            f" {percentile(tally.latencies, 50):>8.2f} {percentile(tally.latencies, 99):>8.2f}"
            f" {len(tally.errors):>7} {tally.throttled:>6}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=200)
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--iterations", type=int, default=None,
                        help="override planner.iterations (default: the scenario's, 150)")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper-case1.json")
    parser.add_argument("--executor", choices=("process", "dask", "both"), default="process")
    args = parser.parse_args()

    scenario = json.loads(args.scenario.read_text(encoding="utf-8"))
    if args.iterations is not None:
        scenario["planner"]["iterations"] = args.iterations
    from gcs_planner.scenario import parse_scenario

    scenario_json = parse_scenario(scenario).model_dump_json()
    print(f"{args.plans} plans of {scenario['name']} ({scenario['planner']['iterations']}"
          f" iterations), {args.clients} clients, {args.workers} workers,"
          f" executor {args.executor}; load average {os.getloadavg()[0]:.1f}")
    cluster = None
    if args.executor != "process":
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, worker_dashboard_address=None,
                               host="127.0.0.1")
        with Client(cluster, set_as_default=False) as warm:  # workers started, imports done
            warm.gather([warm.submit(bare_job, scenario_json, pure=False)
                         for _ in range(args.workers)])
    modes = {"process": ["bare-pool", "service"], "dask": ["bare-dask", "service-dask"],
             "both": ["bare-pool", "service", "bare-dask", "service-dask"]}[args.executor]
    parts: dict[str, list[tuple[float, Tally]]] = {m: [] for m in modes}
    per_round = [args.plans // args.rounds + (i < args.plans % args.rounds)
                 for i in range(args.rounds)]
    try:
        for i, n in enumerate(per_round):
            for mode in modes:
                if mode == "bare-pool":
                    parts[mode].append(bench_bare(scenario_json, args.workers, args.clients, n))
                elif mode == "bare-dask":
                    parts[mode].append(bench_dask_bare(scenario_json, cluster.scheduler_address,
                                                       args.clients, n))
                else:
                    address = cluster.scheduler_address if mode == "service-dask" else None
                    with tempfile.TemporaryDirectory() as tmp:
                        parts[mode].append(bench_service(
                            scenario, args.workers, args.clients, n,
                            Path(tmp) / "bench.sqlite3", dask_address=address))
            print(f"round {i + 1}: " + ", ".join(
                f"{m} {n / parts[m][-1][0]:.2f} plans/s" for m in modes), flush=True)
    finally:
        if cluster is not None:
            cluster.close()
    merged = {m: merge(p) for m, p in parts.items()}
    print(f"{'mode':<13} {'plans':>6} {'elapsed_s':>9} {'plans/s':>8} {'p50_s':>8} {'p99_s':>8}"
          f" {'errors':>7} {'429s':>6}")
    for m, (elapsed, tally) in merged.items():
        print(row(m, elapsed, tally))

    def rate(m: str) -> float:
        elapsed, tally = merged[m]
        return len(tally.latencies) / elapsed

    ok = not any(t.errors for _, t in merged.values())
    checks = []
    if "service" in merged:
        checks.append(("service / bare-pool", rate("service") / rate("bare-pool"), TARGET_RATIO))
    if "service-dask" in merged:
        checks.append(("service-dask / bare-dask", rate("service-dask") / rate("bare-dask"),
                       TARGET_RATIO))
    if "service" in merged and "service-dask" in merged:
        checks.append(("service-dask / service", rate("service-dask") / rate("service"),
                       DASK_TARGET_RATIO))
    for name, ratio, target in checks:
        print(f"{name} throughput: {ratio:.2f} (target >= {target:.2f})")
        ok &= ratio >= target
    errors = [e for _, t in merged.values() for e in t.errors]
    print(f"errors: {len(errors)} (target 0)")
    for error in errors[:5]:
        print("  error:", error)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
