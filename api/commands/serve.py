"""`gcs-planner serve`: the HTTP service under uvicorn, configured by GCS_PLANNER_*.

Options given here override the environment for this run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pydantic import ValidationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", help="address to listen on (GCS_PLANNER_HOST)")
    parser.add_argument("--port", type=int, help="TCP port (GCS_PLANNER_PORT)")
    parser.add_argument("--workers", type=int, help="planner worker processes"
                        " (GCS_PLANNER_WORKERS)")
    parser.add_argument("--queue-size", type=int, help="jobs admitted beyond the running"
                        " ones before 429 (GCS_PLANNER_QUEUE_SIZE)")
    parser.add_argument("--database", type=Path, help="SQLite file (GCS_PLANNER_DATABASE)")
    parser.add_argument("--log-level", help="uvicorn log level (GCS_PLANNER_LOG_LEVEL)")


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from api.app import create_app
    from api.settings import Settings

    overrides = {name: getattr(args, name) for name in
                 ("host", "port", "workers", "queue_size", "database", "log_level")
                 if getattr(args, name, None) is not None}
    try:
        settings = Settings(**overrides)
    except ValidationError as exc:
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"])
            print(f"gcs-planner serve: GCS_PLANNER_{field.upper()}: {err['msg']}",
                  file=sys.stderr)
        return 2
    where = ("process pool" if settings.executor == "process" else
             f"Dask {settings.dask_address or 'LocalCluster'}")
    print(f"gcs-planner: serving on http://{settings.host}:{settings.port}"
          f" ({settings.workers} workers, {where}, database {settings.database})",
          file=sys.stderr)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level=settings.log_level.lower())
    return 0
