"""Schema fuzzing of the live service with schemathesis, every phase.

    python bench/fuzz_api.py [--max-examples 400] [--seed 0] [--max-time S] [--json FILE]

Starts `gcs-planner serve` as an operator would (a subprocess on an ephemeral
127.0.0.1 port, a temporary SQLite file, an upload token and one configured vehicle
that does not answer), then runs `st run` against its `/openapi.json` with the phases
examples, coverage, fuzzing and stateful (the stateful phase follows the OpenAPI links
of POST /plan's answer) and the checks `not_a_server_error` and
`response_schema_conformance`. `--max-examples` is per operation and phase; the
number of test cases it gives is printed (with the same seed, the same cases).

Prints the cases generated, the failures by kind, any traceback in the server's log
and how the jobs the fuzzer submitted ended; exit status 1 on any failure or server
error. The test suite runs a small fixed-seed share (tests/api/test_schema_fuzz.py);
run it longer for the nightly figure (target: 0 server errors in >= 5,000 cases).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "fuzz-token-0123456789abcdef"
CHECKS = "not_a_server_error,response_schema_conformance"
PHASES = "examples,coverage,fuzzing,stateful"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def schemathesis_cli() -> str:
    st = Path(sys.executable).with_name("st")
    if not st.exists():
        raise SystemExit(f"schemathesis is not installed next to {sys.executable}"
                         " (pip install -e '.[test]')")
    return str(st)


def start_server(workdir: Path, port: int) -> subprocess.Popen:
    env = {
        **os.environ,
        "GCS_PLANNER_TOKEN": TOKEN,
        # A vehicle nobody listens on: uploads the fuzzer reaches end in a per-vehicle
        # timeout, never in a server error.
        "GCS_PLANNER_VEHICLES": json.dumps({"sitl1": f"udpout:127.0.0.1:{free_port()}"}),
        "GCS_PLANNER_UPLOAD_TIMEOUT_S": "2",
        # Valid random scenarios are planned for real; a huge one is cut short.
        "GCS_PLANNER_JOB_TIME_LIMIT_S": "20",
        "GCS_PLANNER_LOG_LEVEL": "warning",
    }
    log = (workdir / "server.log").open("w")
    return subprocess.Popen(
        [sys.executable, "-m", "api", "serve", "--port", str(port), "--workers", "1",
         "--queue-size", "2", "--database", str(workdir / "fuzz.sqlite3")],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)


def wait_healthy(url: str, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"gcs-planner serve exited with {proc.returncode}")
        try:
            if httpx.get(f"{url}/healthz", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise SystemExit("gcs-planner serve did not become healthy")


def stop_server(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


def job_outcomes(database: Path) -> dict[str, int]:
    conn = sqlite3.connect(str(database))
    try:
        return dict(conn.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status"))
    finally:
        conn.close()


def server_tracebacks(log: Path) -> list[str]:
    """Each unhandled error in the server's log: its first line (the request) and the
    end of its traceback (the exception)."""
    text = log.read_text(encoding="utf-8", errors="replace")
    found = []
    for block in text.split("unhandled error")[1:]:
        lines = block.strip().splitlines()
        found.append("\n".join(lines[:1] + ["..."] + lines[-12:]))
    return found


def fuzz(max_examples: int, seed: int, max_time_s: float | None = None,
         workdir: Path | None = None, phases: str = PHASES) -> dict:
    """Run the fuzzer once against a fresh server; the figures as a dict."""
    with tempfile.TemporaryDirectory(prefix="gcs-fuzz-") as tmp:
        work = (workdir or Path(tmp)).resolve()
        work.mkdir(parents=True, exist_ok=True)
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        proc = start_server(work, port)
        try:
            wait_healthy(url, proc)
            report = work / "report.json"
            command = [
                schemathesis_cli(), "run", f"{url}/openapi.json", "--phases", phases,
                "--checks", CHECKS, "--max-examples", str(max_examples), "--seed", str(seed),
                "--header", f"Authorization: Bearer {TOKEN}", "--workers", "1",
                "--request-timeout", "30", "--no-color",
                "--report", "json", "--report-json-path", str(report),
            ]
            if max_time_s:
                command += ["--max-time", str(max_time_s)]
            started = time.monotonic()
            run = subprocess.run(command, cwd=work, capture_output=True, text=True,
                                 timeout=(max_time_s or 3600) * 2 + 60)
            elapsed = time.monotonic() - started
            alive = proc.poll() is None
        finally:
            stop_server(proc)
        data = json.loads(report.read_text(encoding="utf-8"))
        figures = {
            "seed": seed,
            "max_examples": max_examples,
            "elapsed_s": round(elapsed, 1),
            "cases": data["test_cases"]["generated"],
            "cases_with_failures": data["test_cases"]["with_failures"],
            "errored": data["test_cases"]["errored"],
            "failures": {f["code"] + " " + f["title"]: f["count"] for f in data["failures"]},
            "failing_operations": sorted({op for f in data["failures"]
                                          for op in f["operations"]}),
            "errors": data["errors"],
            "phases": {name: p["status"] for name, p in data["phases"].items()
                       if name in phases.split(",")},
            "server_tracebacks": server_tracebacks(work / "server.log"),
            "server_alive_at_end": alive,
            "jobs": job_outcomes(work / "fuzz.sqlite3"),
            "exit_code": run.returncode,
        }
        if run.returncode != 0:
            figures["output_tail"] = run.stdout[-6000:]
        return figures


def failed(figures: dict) -> bool:
    return bool(figures["cases_with_failures"] or figures["errored"] or figures["errors"]
                or figures["server_tracebacks"] or not figures["server_alive_at_end"]
                or figures["exit_code"] != 0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-examples", type=int, default=400,
                        help="test cases per operation and phase (default 400)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=None,
                        help="time budget in s (fuzzing and stateful repeat until spent)")
    parser.add_argument("--phases", default=PHASES, help=f"default {PHASES}")
    parser.add_argument("--keep", type=Path, help="keep the server's log and database here")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    figures = fuzz(args.max_examples, args.seed, args.max_time, workdir=args.keep,
                   phases=args.phases)
    tail = figures.pop("output_tail", None)
    print(json.dumps(figures, indent=2))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2), encoding="utf-8")
    if tail:
        print(tail)
    bad = failed(figures)
    print(f"{figures['cases']} cases in {figures['elapsed_s']} s, seed {figures['seed']}:"
          f" {'FAILED' if bad else 'OK'} ({figures['cases_with_failures']} with failures,"
          f" {len(figures['server_tracebacks'])} server tracebacks)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
