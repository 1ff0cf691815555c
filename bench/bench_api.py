"""HTTP service throughput against the bare executor, side by side.

    python bench/bench_api.py [--plans 200] [--clients 20] [--workers N] [--iterations K]
                              [--rounds 4] [--executor process|dask|both]

1. bare pool: C client threads, each submitting a Case-1 plan to a ProcessPoolExecutor
   (the same fork-server pool the service uses) and waiting for it, until N plans ran.
2. service: `gcs-planner serve` in a subprocess on 127.0.0.1 (temporary SQLite file);
   C client threads each POST /plan, long-poll GET /plan/{id}?wait_s=30 until done,
   repeat (a 429 is retried after its Retry-After and counted, not an error).

With `--executor dask` (or `both`) the same two modes run on a Dask LocalCluster of
N single-threaded worker processes, which the benchmark starts in a subprocess of its
own (so the scheduler's CPU is counted apart from the clients'): the bare mode submits
the job function straight to the cluster (`Client.submit`), the service runs with
GCS_PLANNER_EXECUTOR=dask and GCS_PLANNER_DASK_ADDRESS set to that cluster. The
cluster runs only during the Dask modes (an idle cluster's heartbeats and monitors
would take CPU from the process-pool modes). With `both`, the Dask service is also
compared with the process-pool service (the cluster's overhead; target >= 0.80).

Both run the same job with the same workers: the shared pipeline (plan, missions,
verification, files) without the figure, which the service draws only when
GET /plan/{id}/plot.png first asks for it (a job's critical path is planning and
export). The machine is shared, so the modes alternate in `--rounds` rounds
(plans/rounds each per round), their order turned round from round to round (a load
that rises or falls during a round favours no mode), and the totals are compared.
Prints plans/s, p50/p99 latency (submit to done seen), errors, the service's
throughput as a fraction of the bare executor's (target >= 0.90, 0 errors), and the
CPU time per plan of each process (from /proc: the service, the planner workers, the
Dask scheduler, nannies and fork servers, the client threads): on a loaded machine the
throughput ratios swing, the CPU a plan costs outside the planner does not.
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


TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
ROLES = ("service", "workers", "scheduler", "support", "bench")


def processes() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU seconds: user + system) of every process in /proc."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # exited meanwhile
            continue
        out[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) * TICK_S)
    return out


class CpuMeter:
    """The CPU time each process of one mode spent while its plans ran, by role:
    `service` (the `gcs-planner serve` process), `workers` (the processes that plan:
    pool workers, Dask workers), `scheduler` (the Dask scheduler's process), `support`
    (nannies, fork servers, resource trackers: the rest of the benchmark's process
    tree) and `bench` (this process: the client threads, and a bare executor's client
    side)."""

    def __init__(self) -> None:
        self.service: int | None = None
        self.scheduler: int | None = None
        self.workers: set[int] = set()
        self.workers_under: int | None = None  # pool workers: grandchildren of this pid
        self.spent = dict.fromkeys(ROLES, 0.0)
        self._before: dict[int, float] = {}

    @staticmethod
    def grandchildren(pid: int) -> set[int]:
        procs = processes()
        children = {p for p, (ppid, _) in procs.items() if ppid == pid}
        return {p for p, (ppid, _) in procs.items() if ppid in children}

    def _tree(self) -> dict[int, float]:
        procs = processes()
        me = os.getpid()
        tree = {}
        for pid, (_, cpu) in procs.items():
            p, hops = pid, 0
            while p not in (me, 0, 1) and p in procs and hops < 16:
                p, hops = procs[p][0], hops + 1
            if p == me:
                tree[pid] = cpu
        return tree

    def _role(self, pid: int) -> str:
        if pid == os.getpid():
            return "bench"
        if pid == self.service:
            return "service"
        if pid == self.scheduler:
            return "scheduler"
        return "workers" if pid in self.workers else "support"

    def begin(self) -> None:
        self._before = self._tree()

    def end(self) -> None:
        if self.workers_under is not None:  # pool workers may start during the run
            self.workers = self.grandchildren(self.workers_under)
        for pid, cpu in self._tree().items():  # a process started meanwhile: all of it
            self.spent[self._role(pid)] += cpu - self._before.get(pid, 0.0)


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


def run_clients(clients: int, plans: int, one_plan, cpu: CpuMeter) -> tuple[float, Tally]:  # noqa: ANN001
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
    cpu.begin()
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    elapsed = time.perf_counter() - t0
    cpu.end()
    return elapsed, tally


def bench_bare(scenario_json: str, workers: int, clients: int, plans: int, cpu: CpuMeter
               ) -> tuple[float, Tally]:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["api.jobs", "api.pipeline"])
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        list(pool.map(bare_job, [scenario_json] * workers))  # warm up: workers started
        cpu.workers_under = os.getpid()  # the fork server's children

        def one_plan(_tally: Tally) -> str | None:
            result_json, size = pool.submit(bare_job, scenario_json).result()
            return None if result_json and size > 0 else "empty output"

        return run_clients(clients, plans, one_plan, cpu)


def bench_dask_bare(scenario_json: str, address: str, clients: int, plans: int,
                    cpu: CpuMeter) -> tuple[float, Tally]:
    from distributed import Client

    with Client(address, set_as_default=False) as client:
        def one_plan(_tally: Tally) -> str | None:
            result_json, size = client.submit(bare_job, scenario_json, pure=False).result()
            return None if result_json and size > 0 else "empty output"

        return run_clients(clients, plans, one_plan, cpu)


def serve_cluster(workers: int) -> None:
    """`--serve-cluster N` (the benchmark's own subprocess): the LocalCluster of N
    single-threaded worker processes the service would start (api.cluster.local_cluster);
    prints its address, runs until stdin closes."""
    from api.cluster import local_cluster

    cluster = local_cluster(workers)  # as the service starts its own: no profiler
    print(cluster.scheduler_address, flush=True)
    sys.stdin.read()
    cluster.close()


class ClusterProcess:
    """A LocalCluster in a subprocess, its workers warmed up (imports done, a plan run)."""

    def __init__(self, workers: int, scenario_json: str) -> None:
        from distributed import Client

        self.proc = subprocess.Popen([sys.executable, __file__, "--serve-cluster", str(workers)],
                                     cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
        self.address = (self.proc.stdout.readline() if self.proc.stdout else "").strip()
        if not self.address.startswith("tcp://"):
            self.close()
            raise SystemExit("the Dask LocalCluster did not start")
        with Client(self.address, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=120)
            addresses = sorted(client.scheduler_info()["workers"])
            client.gather([client.submit(bare_job, scenario_json, pure=False, workers=[w])
                           for w in addresses])
            self.worker_pids = set(client.run(os.getpid).values())

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_service(scenario: dict, workers: int, clients: int, plans: int, db: Path,
                  cpu: CpuMeter, dask_address: str | None = None) -> tuple[float, Tally]:
    port = free_port()
    env = {**os.environ, "GCS_PLANNER_DATABASE": str(db), "GCS_PLANNER_WORKERS": str(workers),
           "GCS_PLANNER_QUEUE_SIZE": str(max(clients, 1)), "GCS_PLANNER_PORT": str(port),
           "GCS_PLANNER_HOST": "127.0.0.1", "GCS_PLANNER_LOG_LEVEL": "warning"}
    if dask_address is not None:
        env.update(GCS_PLANNER_EXECUTOR="dask", GCS_PLANNER_DASK_ADDRESS=dask_address)
    server = subprocess.Popen([sys.executable, "-m", "api", "serve"], cwd=ROOT, env=env)
    cpu.service = server.pid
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
        # Warm up like the bare pool: one plan per worker at once (all workers started).
        for job in [http.post("/plan", json=scenario).json()["id"] for _ in range(workers)]:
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

        if dask_address is None:  # the service's pool workers: children of its fork server
            cpu.workers_under = server.pid
        return run_clients(clients, plans, one_plan, cpu)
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
    parser.add_argument("--serve-cluster", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve_cluster is not None:
        serve_cluster(args.serve_cluster)
        return 0

    scenario = json.loads(args.scenario.read_text(encoding="utf-8"))
    if args.iterations is not None:
        scenario["planner"]["iterations"] = args.iterations
    from gcs_planner.scenario import parse_scenario

    scenario_json = parse_scenario(scenario).model_dump_json()
    print(f"{args.plans} plans of {scenario['name']} ({scenario['planner']['iterations']}"
          f" iterations), {args.clients} clients, {args.workers} workers,"
          f" executor {args.executor}; load average {load()}")
    kinds = {"process": ["process"], "dask": ["dask"], "both": ["process", "dask"]}[args.executor]
    pairs = {"process": ["bare-pool", "service"], "dask": ["bare-dask", "service-dask"]}
    modes = [m for k in kinds for m in pairs[k]]
    parts: dict[str, list[tuple[float, Tally]]] = {m: [] for m in modes}
    meters = {m: CpuMeter() for m in modes}
    per_round = [args.plans // args.rounds + (i < args.plans % args.rounds)
                 for i in range(args.rounds)]
    for i, n in enumerate(per_round):
        # Turn the order round: executors swap every round, bare and service every
        # round with one executor, every other round with both.
        flip = (i // 2 if len(kinds) == 2 else i) % 2
        for kind in (kinds if i % 2 == 0 else kinds[::-1]):
            cluster = ClusterProcess(args.workers, scenario_json) if kind == "dask" else None
            try:
                for mode in (pairs[kind][::-1] if flip else pairs[kind]):
                    meter = meters[mode]
                    if cluster is not None:
                        meter.scheduler, meter.workers = cluster.proc.pid, cluster.worker_pids
                    parts[mode].append(run_mode(mode, scenario, scenario_json, args, n, meter,
                                                cluster.address if cluster else None))
            finally:
                if cluster is not None:
                    cluster.close()
        print(f"round {i + 1}: " + ", ".join(
            f"{m} {n / parts[m][-1][0]:.2f} plans/s" for m in modes)
            + f"; load average {load()}", flush=True)
    merged = {m: merge(p) for m, p in parts.items()}
    print(f"{'mode':<13} {'plans':>6} {'elapsed_s':>9} {'plans/s':>8} {'p50_s':>8} {'p99_s':>8}"
          f" {'errors':>7} {'429s':>6}")
    for m, (elapsed, tally) in merged.items():
        print(row(m, elapsed, tally))
    print("CPU ms per plan while the plans ran (/proc user+system), by process:")
    print(f"{'mode':<13} " + " ".join(f"{r:>9}" for r in ROLES) + f" {'total':>9}")
    for m, meter in meters.items():
        done = max(1, len(merged[m][1].latencies))
        print(f"{m:<13} " + " ".join(f"{1000 * meter.spent[r] / done:>9.1f}" for r in ROLES)
              + f" {1000 * sum(meter.spent.values()) / done:>9.1f}")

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
    print(f"errors: {len(errors)} (target 0); load average at the end {load()}")
    for error in errors[:5]:
        print("  error:", error)
    return 0 if ok else 1


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def run_mode(mode: str, scenario: dict, scenario_json: str, args: argparse.Namespace,
             plans: int, meter: CpuMeter, address: str | None) -> tuple[float, Tally]:
    if mode == "bare-pool":
        return bench_bare(scenario_json, args.workers, args.clients, plans, meter)
    if mode == "bare-dask":
        assert address is not None
        return bench_dask_bare(scenario_json, address, args.clients, plans, meter)
    with tempfile.TemporaryDirectory() as tmp:
        return bench_service(scenario, args.workers, args.clients, plans,
                             Path(tmp) / "bench.sqlite3", meter,
                             dask_address=address if mode == "service-dask" else None)


if __name__ == "__main__":
    sys.exit(main())
