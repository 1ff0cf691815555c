"""Service settings from the environment (`GCS_PLANNER_*`), read through `get_settings()`.

Complex values are JSON, as pydantic-settings reads them, e.g.
`GCS_PLANNER_VEHICLES='{"sitl1": "udpin:127.0.0.1:14550"}'`.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from gcs_planner.scenario import MAX_FLEET

VEHICLE_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
BUNDLED_SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _default_workers() -> int:
    """The CPUs this process may run on (a container's limit, not the host's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    """Everything `gcs-planner serve` can be configured with."""

    model_config = SettingsConfigDict(env_prefix="GCS_PLANNER_", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    # Where plans run: a local process pool, or a Dask cluster (api/cluster.py).
    executor: Literal["process", "dask"] = "process"
    # The Dask scheduler, e.g. tcp://10.0.0.5:8786; unset: a LocalCluster of `workers`.
    dask_address: str | None = None
    # Planner worker processes (with a Dask scheduler: the jobs run at once).
    workers: Annotated[int, Field(ge=1, le=256)] = Field(default_factory=_default_workers)
    # Jobs admitted beyond the ones running; more answer 429 with Retry-After.
    queue_size: Annotated[int, Field(ge=0, le=100_000)] = 32
    database: Path = Path("gcs-planner.sqlite3")
    scenarios_dir: Path = BUNDLED_SCENARIOS
    # A job running longer is failed with this reason and its worker process recycled.
    job_time_limit_s: Annotated[float, Field(gt=0.0)] = 900.0
    max_body_bytes: Annotated[int, Field(ge=1024)] = 1_000_000
    # Uploaded DEMs (POST /terrain), by id; and the largest accepted.
    terrain_dir: Path = Path("gcs-planner-terrain")
    max_dem_bytes: Annotated[int, Field(ge=1024)] = 50_000_000
    max_fleet: Annotated[int, Field(ge=1, le=MAX_FLEET)] = 16
    # Vehicle name -> MAVLink connection string; uploads go only to these.
    vehicles: dict[str, str] = {}
    # Bearer token for uploads; unset disables uploads.
    token: SecretStr | None = None
    upload_timeout_s: Annotated[float, Field(gt=0.0, le=600.0)] = 30.0
    log_level: str = "info"
    # XYZ map tiles for the operator page, e.g. "https://tiles.example/{z}/{x}/{y}.png"
    # (a site's own server; the page's base layer is the terrain the server renders).
    tile_url: str | None = None
    tile_attribution: str = ""

    @field_validator("vehicles")
    @classmethod
    def _vehicle_names(cls, v: dict[str, str]) -> dict[str, str]:
        for name, connection in v.items():
            if not re.match(VEHICLE_NAME_PATTERN, name):
                raise ValueError(f"vehicle name {name!r} must match {VEHICLE_NAME_PATTERN}")
            if not connection.strip():
                raise ValueError(f"vehicle {name!r}: empty connection string")
        return v

    @field_validator("tile_url")
    @classmethod
    def _tile_template(cls, v: str | None) -> str | None:
        if v is None or not v.strip():
            return None
        missing = [p for p in ("{z}", "{x}", "{y}") if p not in v]
        if missing:
            raise ValueError(f"tile URL needs the placeholders {{z}}, {{x}}, {{y}}"
                             f" (missing {', '.join(missing)})")
        if not re.match(r"^(https?://|/)", v):
            raise ValueError("tile URL must start with http://, https:// or /")
        return v

    @field_validator("token")
    @classmethod
    def _token_length(cls, v: SecretStr | None) -> SecretStr | None:
        if v is None or v.get_secret_value() == "":
            return None  # an empty token means "not configured", never "anything matches"
        if len(v.get_secret_value()) < 16:
            raise ValueError("token must be at least 16 characters")
        return v


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings of this process, read once from the environment."""
    return Settings()
