"""The SITL harness's own parts that need no autopilot: where the binaries are looked
for, instance numbers and ports, processes always stopped, the real upload command."""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

import pytest

from tests.sitl import harness
from tests.sitl.ardupilot import ports_of
from tests.sitl.harness import (
    SitlError,
    SitlProcess,
    claim_slot,
    instance_range,
    missing_binaries,
    run_upload,
    sitl_dir,
)


def test_sitl_dir_setting_default_and_fallback(monkeypatch, tmp_path):
    monkeypatch.setenv(harness.SITL_DIR_ENV, str(tmp_path))
    assert sitl_dir() == tmp_path.resolve()
    monkeypatch.delenv(harness.SITL_DIR_ENV)
    default = (harness.ROOT.parent / "shared" / "sitl").resolve()
    assert sitl_dir() == (default if default.is_dir() else harness.FALLBACK_SITL_DIR)


def test_missing_binaries_names_them_and_the_setting(monkeypatch, tmp_path):
    monkeypatch.setenv(harness.SITL_DIR_ENV, str(tmp_path))
    (tmp_path / "arduplane").write_text("#!/bin/sh\n")
    (tmp_path / "arduplane").chmod(0o755)
    (tmp_path / "arducopter").write_text("not executable")
    reason = missing_binaries(["arduplane", "arducopter"])
    assert reason is not None and "arducopter" in reason and "arduplane," not in reason
    assert harness.SITL_DIR_ENV in reason and str(tmp_path) in reason
    assert missing_binaries(["arduplane"]) is None


def test_instance_range_setting(monkeypatch):
    monkeypatch.setenv(harness.INSTANCES_ENV, "40-42")
    assert instance_range() == range(40, 43)
    monkeypatch.setenv(harness.INSTANCES_ENV, "7")
    assert instance_range() == range(7, 8)
    monkeypatch.setenv(harness.INSTANCES_ENV, "a-b")
    with pytest.raises(ValueError, match="LO-HI"):
        instance_range()


def _free_block() -> int:
    """An instance number above the usual ranges whose ArduPilot ports are free."""
    for n in range(300, 400):
        if all(harness.port_free(p, k) for p, k in ports_of(n)):
            return n
    pytest.skip("no free port block for the slot test")


def test_slots_skip_locked_numbers_and_taken_ports():
    n = _free_block()
    first = claim_slot(ports_of, [n, n + 1, n + 2])
    try:
        assert first.number == n
        second = claim_slot(ports_of, [n, n + 1, n + 2])  # n is locked
        try:
            assert second.number == n + 1
        finally:
            second.release()
        with socket.socket() as busy:  # a port of n + 2 taken by someone else
            busy.bind(("0.0.0.0", ports_of(n + 2)[0][0]))
            busy.listen()
            with pytest.raises(RuntimeError, match="no free SITL instance"):
                claim_slot(ports_of, [n, n + 2])
    finally:
        first.release()
    again = claim_slot(ports_of, [n])  # released: free again
    again.release()


def test_process_is_stopped_and_its_slot_released(tmp_path):
    n = _free_block()
    proc = SitlProcess(lambda wd: ["sleep", "600"], claim_slot(ports_of, [n]), label="sleep")
    workdir = proc.workdir
    assert proc.alive() and workdir.is_dir()
    proc.stop()
    assert not proc.alive() and not workdir.exists()
    claim_slot(ports_of, [n]).release()  # the number is free again
    with SitlProcess(lambda wd: ["sleep", "600"], claim_slot(ports_of, [n]),
                     label="sleep") as inside:
        pid = inside.pid
    time.sleep(0.1)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_process_that_cannot_start_releases_its_slot():
    n = _free_block()
    with pytest.raises(OSError):
        SitlProcess(lambda wd: ["/nonexistent/sitl-binary"], claim_slot(ports_of, [n]),
                    label="missing")
    claim_slot(ports_of, [n]).release()


def test_nothing_listening_is_a_named_error():
    n = _free_block()
    with pytest.raises(SitlError, match="nothing listens"):
        harness.MavLink(f"tcp:127.0.0.1:{ports_of(n)[0][0]}", label="ghost",
                        connect_timeout_s=0.3)


def test_upload_runs_the_real_command(tmp_path: Path):
    done = run_upload(tmp_path / "no-such-dir", {"uav1": "tcp:127.0.0.1:9"}, timeout_s=60)
    assert done.returncode == 2, done
    assert "no-such-dir" in done.stderr
