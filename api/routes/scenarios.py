"""/scenarios: the scenario files the server ships with (GCS_PLANNER_SCENARIOS_DIR)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from fastapi import APIRouter

from api.deps import SettingsDep
from api.problems import problem
from api.schemas import Problem, ScenarioList, ScenarioSummary
from gcs_planner.scenario import ScenarioError, parse_scenario

router = APIRouter(prefix="/scenarios", tags=["scenarios"])

# A name is a file stem: letters, digits, '_', '-', '.', never a path.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")


def _path(directory: Path, name: str) -> Path:
    stem = name.removesuffix(".json")
    if not NAME_PATTERN.match(stem) or ".." in stem:
        raise problem(422, "invalid scenario name", [
            f"name: {name[:60]!r} is not a scenario name (letters, digits, '_', '-', '.')"])
    root = directory.resolve()
    path = (root / f"{stem}.json").resolve()
    if path.parent != root or not path.is_file():
        raise problem(404, f"no scenario {stem!r}")
    return path


@router.get("", response_model=ScenarioList, summary="Bundled scenarios")
def list_scenarios(settings: SettingsDep) -> ScenarioList:
    data = []
    root = settings.scenarios_dir
    for path in sorted(root.glob("*.json")) if root.is_dir() else []:
        if not NAME_PATTERN.match(path.stem):
            continue
        try:
            uavs: int | None = len(parse_scenario(path.read_text(encoding="utf-8"),
                                                  base_dir=path.parent).fleet)
            error = None
        except (OSError, UnicodeDecodeError, ScenarioError) as exc:
            uavs, error = None, str(exc).splitlines()[0]
        data.append(ScenarioSummary(name=path.stem, uavs=uavs, error=error,
                                    link=f"/scenarios/{path.stem}"))
    return ScenarioList(data=data, count=len(data))


@router.get("/{name}", summary="One bundled scenario, ready to POST to /plan",
            responses={404: {"model": Problem}, 422: {"model": Problem}})
def get_scenario(name: str, settings: SettingsDep) -> dict[str, Any]:
    path = _path(settings.scenarios_dir, name)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise problem(500, f"bundled scenario {path.stem!r} is unreadable: {exc}") from exc
