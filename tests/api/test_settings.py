"""Settings from GCS_PLANNER_* environment variables."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from api.settings import Settings, get_settings


def test_environment_is_read(monkeypatch, tmp_path):
    monkeypatch.setenv("GCS_PLANNER_PORT", "9123")
    monkeypatch.setenv("GCS_PLANNER_WORKERS", "3")
    monkeypatch.setenv("GCS_PLANNER_DATABASE", str(tmp_path / "x.sqlite3"))
    monkeypatch.setenv("GCS_PLANNER_VEHICLES",
                       '{"sitl1": "udpin:127.0.0.1:14550", "px4": "udp:127.0.0.1:14540"}')
    monkeypatch.setenv("GCS_PLANNER_TOKEN", "a-long-enough-token-1234")
    monkeypatch.setenv("GCS_PLANNER_JOB_TIME_LIMIT_S", "30")
    s = Settings()
    assert (s.port, s.workers, s.job_time_limit_s) == (9123, 3, 30.0)
    assert s.database == tmp_path / "x.sqlite3"
    assert s.vehicles == {"sitl1": "udpin:127.0.0.1:14550", "px4": "udp:127.0.0.1:14540"}
    assert s.token.get_secret_value() == "a-long-enough-token-1234"
    assert "a-long-enough" not in repr(s)


def test_get_settings_is_cached(monkeypatch):
    get_settings.cache_clear()
    monkeypatch.setenv("GCS_PLANNER_PORT", "9001")
    try:
        assert get_settings() is get_settings() and get_settings().port == 9001
    finally:
        get_settings.cache_clear()


def test_empty_token_disables_uploads():
    assert Settings(token="").token is None


@pytest.mark.parametrize("field, value, message", [
    ("token", "short", "at least 16 characters"),
    ("vehicles", {"../x": "udp:1"}, "vehicle name"),
    ("vehicles", {"ok": " "}, "empty connection string"),
    ("workers", 0, "greater than or equal to 1"),
    ("max_fleet", 1000, "less than or equal to 256"),
    ("surprise", 1, "Extra inputs"),
])
def test_bad_settings_are_refused(field, value, message):
    with pytest.raises(ValidationError, match=message):
        Settings(**{field: value})
