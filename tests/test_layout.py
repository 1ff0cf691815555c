"""Imports go one way: api -> mission_export -> gcs_planner (docs/architecture.md)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# package -> packages of this project it must not import
FORBIDDEN = {
    "gcs_planner": {"api", "mission_export"},
    "mission_export": {"api"},
}
# gcs_planner modules mission_export may use: data types, the terrain model, and the
# MAVLink-free vehicle profiles, timing model and schedule (one schedule for planner and
# export), and the validity checks the export's MissionSet wrappers call.
MISSION_EXPORT_MAY_USE = {"gcs_planner", "gcs_planner.scenario", "gcs_planner.result",
                          "gcs_planner.terrain", "gcs_planner.vehicles", "gcs_planner.timing",
                          "gcs_planner.schedule", "gcs_planner.units",
                          "gcs_planner.validity.takeoff_climb", "gcs_planner.airspace",
                          "gcs_planner.wind"}
# Third-party packages the core may import (docs/architecture.md: numpy, pydantic) ...
CORE_THIRD_PARTY = {"numpy", "pydantic"}
# ... and, in gcs_planner/geo only (the local frame on WGS84 and DEM files), pyproj
# and rasterio: the rest of the core reaches them only through the terrain interface.
GEO_THIRD_PARTY = {"pyproj", "rasterio"}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_packages_import_one_way():
    bad = []
    for package, forbidden in FORBIDDEN.items():
        for path in (ROOT / package).rglob("*.py"):
            for name in imported_modules(path):
                if name.split(".")[0] in forbidden:
                    bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, bad


def test_mission_export_uses_only_core_types():
    bad = []
    for path in (ROOT / "mission_export").rglob("*.py"):
        for name in imported_modules(path):
            if name.split(".")[0] == "gcs_planner" and name not in MISSION_EXPORT_MAY_USE:
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, bad


def test_core_imports_only_numpy_and_pydantic():
    import sys

    stdlib = set(sys.stdlib_module_names)
    bad = []
    for path in (ROOT / "gcs_planner").rglob("*.py"):
        allowed = CORE_THIRD_PARTY | (GEO_THIRD_PARTY if path.parent.name == "geo" else set())
        for name in imported_modules(path):
            top = name.split(".")[0]
            if top not in stdlib and top not in allowed and top != "gcs_planner":
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, bad
