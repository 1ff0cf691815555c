"""Soak: many plans through `gcs-planner serve`, memory and open files measured.

    python bench/soak_api.py [--plans 1000] [--clients 8] [--workers 2] [--warmup 100]
                             [--iterations 20] [--json FILE]

Starts the service as an operator would (a subprocess on an ephemeral 127.0.0.1 port,
a temporary SQLite file), then C clients each submit a small Case-1 plan (the whole
pipeline; `--iterations` sets its size), long-poll it to done, fetch its plan.json and
one mission file, and repeat until N plans ran. The resident memory (VmRSS) and open
file descriptors of the service process, and the summed RSS of its worker processes,
are read from /proc after the first `--warmup` plans and at the end; the figure is the
growth between the two (target < 10 %). Prints the figures; exit status 1 on an error
or a growth of 10 % or more in the service's RSS or fds.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
CASE1 = json.loads((ROOT / "scenarios" / "paper-case1.json").read_text(encoding="utf-8"))
TARGET_GROWTH = 0.10


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def open_fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def descendants(pid: int) -> list[int]:
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                if fields[0] != "Z":
                    parents[int(entry)] = int(fields[1])
            except (OSError, IndexError):
                continue
    found, frontier = [], [pid]
    while frontier:
        current = frontier.pop()
        kids = [p for p, parent in parents.items() if parent == current]
        found += kids
        frontier += kids
    return found


def sample(pid: int, plans: int) -> dict:
    workers = descendants(pid)
    worker_rss = 0
    for p in workers:
        try:
            worker_rss += rss_kb(p)
        except OSError:
            pass
    return {"plans": plans, "service_rss_kb": rss_kb(pid), "service_fds": open_fds(pid),
            "children": len(workers), "children_rss_kb": worker_rss}


def small_case1(iterations: int, seed: int) -> dict:
    scenario = copy.deepcopy(CASE1)
    scenario["planner"].update({"population": 10, "iterations": iterations, "waypoints": 6,
                                "seed": seed})
    return scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=1000)
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="gcs-soak-") as tmp:
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        env = {**os.environ, "GCS_PLANNER_LOG_LEVEL": "warning",
               "GCS_PLANNER_QUEUE_SIZE": str(4 * args.clients)}
        proc = subprocess.Popen(
            [sys.executable, "-m", "api", "serve", "--port", str(port), "--workers",
             str(args.workers), "--database", str(Path(tmp) / "soak.sqlite3")],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while True:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(f"gcs-planner serve did not start: {proc.stderr.read()}")
                try:
                    if httpx.get(f"{url}/healthz", timeout=2).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.1)

            lock = threading.Lock()
            state = {"next": 0, "done": 0, "errors": [], "throttled": 0}
            samples: list[dict] = [sample(proc.pid, 0)]
            sampled_warmup = threading.Event()

            def one_client() -> None:
                with httpx.Client(base_url=url, timeout=120) as client:
                    while True:
                        with lock:
                            if state["next"] >= args.plans:
                                return
                            seed = state["next"]
                            state["next"] += 1
                        try:
                            while True:
                                r = client.post("/plan", json=small_case1(args.iterations, seed))
                                if r.status_code != 429:
                                    break
                                with lock:
                                    state["throttled"] += 1
                                time.sleep(float(r.headers.get("Retry-After", "1")))
                            if r.status_code != 202:
                                raise RuntimeError(f"POST /plan {r.status_code}: {r.text[:200]}")
                            job = r.json()["id"]
                            body = client.get(f"/plan/{job}", params={"wait_s": 30}).json()
                            while body["status"] in ("queued", "running"):
                                body = client.get(f"/plan/{job}", params={"wait_s": 30}).json()
                            if body["status"] != "done":
                                raise RuntimeError(f"plan {job} {body['status']}: {body['error']}")
                            for link in (body["links"]["plan_json"],
                                         body["links"]["waypoints"]["uav1"]):
                                if client.get(link).status_code != 200:
                                    raise RuntimeError(f"GET {link} failed")
                        except (RuntimeError, httpx.HTTPError) as exc:
                            with lock:
                                state["errors"].append(str(exc))
                        with lock:
                            state["done"] += 1
                            if state["done"] == args.warmup and not sampled_warmup.is_set():
                                sampled_warmup.set()
                                samples.append(sample(proc.pid, state["done"]))

            started = time.monotonic()
            threads = [threading.Thread(target=one_client) for _ in range(args.clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            elapsed = time.monotonic() - started
            time.sleep(1.0)  # let the last responses' buffers go
            samples.append(sample(proc.pid, state["done"]))
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
            proc.stderr.close()

    warm, end = samples[1] if len(samples) > 2 else samples[0], samples[-1]
    growth = {key: (end[key] - warm[key]) / warm[key] if warm[key] else 0.0
              for key in ("service_rss_kb", "service_fds", "children_rss_kb")}
    figures = {"plans": state["done"], "clients": args.clients, "workers": args.workers,
               "iterations": args.iterations, "elapsed_s": round(elapsed, 1),
               "plans_per_s": round(state["done"] / elapsed, 2),
               "errors": len(state["errors"]), "first_errors": state["errors"][:5],
               "throttled_429": state["throttled"], "samples": samples,
               "growth_after_warmup": {k: round(v, 4) for k, v in growth.items()}}
    print(json.dumps(figures, indent=2))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2), encoding="utf-8")
    ok = (not state["errors"] and growth["service_rss_kb"] < TARGET_GROWTH
          and growth["service_fds"] < TARGET_GROWTH)
    print(f"{state['done']} plans in {elapsed:.0f} s: service RSS {warm['service_rss_kb']} ->"
          f" {end['service_rss_kb']} kB ({growth['service_rss_kb']:+.1%}), fds"
          f" {warm['service_fds']} -> {end['service_fds']} ({growth['service_fds']:+.1%}),"
          f" workers RSS {warm['children_rss_kb']} -> {end['children_rss_kb']} kB"
          f" ({growth['children_rss_kb']:+.1%}); {len(state['errors'])} errors:"
          f" {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
