"""One schedule and one validity checker (docs/architecture.md, "One schedule, one checker").

- The plan's schedule is the missions' schedule: every exported mission, read back from
  its items (and from its written .waypoints file), arrives when the plan says, at the
  speed and after the hold the plan says.
- The timing model is called from `gcs_planner.schedule` only, and a FleetVerification
  is made by `gcs_planner.validity.check_plan` only; the command line and the service
  both reach feasibility through that call.
"""

import ast
import json
from pathlib import Path

import pytest

import api.pipeline
import gcs_planner.validity
from api.pipeline import run_pipeline
from gcs_planner.scenario import load_scenario, parse_scenario
from mission_export import items as mi
from mission_export.missions import track_from_items
from mission_export.waypoints import read_waypoints

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gcs_planner", "mission_export", "api")
TIMING_MODEL = {"flight_times", "speed_for_arrival", "arrival_window"}


def small(scenario, iterations=8):
    return scenario.model_copy(update={"planner": scenario.planner.model_copy(
        update={"iterations": iterations})})


def gap_scenario():
    """Multirotors whose windows do not meet: the short one holds."""
    doc = json.loads((ROOT / "scenarios" / "paper-case1.json").read_text())
    doc["terrain"]["peaks"] = []
    doc["bounds"] = {"x_km": [0, 10], "y_km": [0, 10], "z_m": [0, 500]}
    doc["mission"] = {"vehicle_type": "multirotor"}
    doc["fleet"] = [
        {"id": "far", "start": [1, 1, 0], "target": [8, 6, 60], "speed_mps": [8, 9],
         "safe_height_m": 30},
        {"id": "near", "start": [1, 5, 0], "target": [2, 6, 60], "speed_mps": [8, 9],
         "safe_height_m": 30},
    ]
    return parse_scenario(doc)


@pytest.mark.parametrize("make", [
    lambda: small(load_scenario(ROOT / "scenarios" / "paper-case1.json")),
    gap_scenario,
], ids=["case1-fixed-wing", "multirotor-hold"])
def test_exported_missions_fly_the_plans_schedule(make, tmp_path):
    scenario = make()
    output = run_pipeline(scenario, plot=False)
    result, missions = output.result, output.missions
    assert result.arrival_time_s == missions.arrival_time_s
    assert result.common_window_s == missions.common_window_s
    for uav in result.uavs:
        mission = missions.mission(uav.id)
        speed = [i for i in mission.items if i.command == mi.CMD_DO_CHANGE_SPEED]
        assert speed[0].param2 == uav.speed_mps  # the command is the plan's, to the bit
        hold = sum(i.param1 for i in mission.items if i.command == mi.CMD_NAV_LOITER_TIME)
        assert hold == mission.loiter_s
        # the items' own timing gives the plan's arrival ...
        _, times = track_from_items(scenario, uav.id, mission.items)
        assert times.arrival_s == pytest.approx(uav.arrival_s, abs=1e-6)
        # ... and so does the file an operator loads (positions at 1e-7 deg)
        path = tmp_path / f"{uav.id}.waypoints"
        path.write_bytes(output.files[f"{uav.id}.waypoints"])
        _, from_file = track_from_items(scenario, uav.id, read_waypoints(path))
        assert from_file.arrival_s == pytest.approx(uav.arrival_s, abs=0.05)
        # the verification judged the tracks those items encode
        assert result.verification.arrival_times_s[uav.id] == pytest.approx(
            float(mission.track.times_s[-1]), abs=1e-9)
    if scenario.mission.vehicle_type == "multirotor":
        assert missions.loiter_s["near"] > 0  # the case meant to hold did
        assert result.verification.arrival_spread_s < 1.0


def _calls(package: str) -> list[tuple[str, str]]:
    found = []
    for path in (ROOT / package).rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(
                    f, ast.Attribute) else None
                if name:
                    found.append((str(path.relative_to(ROOT)), name))
    return found


def test_the_timing_model_is_called_from_the_schedule_only():
    callers = {path for package in PACKAGES for path, name in _calls(package)
               if name in TIMING_MODEL}
    assert callers <= {"gcs_planner/schedule.py", "gcs_planner/timing.py"}, callers


def test_a_verification_is_made_by_check_plan_only():
    makers = {path for package in PACKAGES for path, name in _calls(package)
              if name == "FleetVerification"}
    assert makers == {"gcs_planner/validity/__init__.py"}
    # nobody edits a verdict afterwards (as a model_copy(update={"feasible": ...}) would)
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Dict):
                    keys = {k.value for k in node.keys if isinstance(k, ast.Constant)}
                    assert not keys & {"feasible", "reasons"} or "benchmark" in path.name, (
                        f"{path} builds a verdict by hand")


def test_cli_and_service_reach_feasibility_through_check_plan(monkeypatch, tmp_path):
    """`gcs-planner plan` and the service's job both go through api.pipeline, whose
    verdict is check_plan's."""
    from api.cli import main
    from api.jobs import PlanJob, run_plan_job

    seen = []
    real = gcs_planner.validity.check_plan

    def spy(*args, **kwargs):
        verdict = real(*args, **kwargs)
        seen.append(verdict)
        return verdict

    monkeypatch.setattr(api.pipeline, "check_plan", spy)
    doc = json.loads((ROOT / "scenarios" / "paper-case1.json").read_text())
    doc["planner"]["iterations"] = 3
    scenario_path = tmp_path / "s.json"
    scenario_path.write_text(json.dumps(doc))
    assert main(["plan", str(scenario_path), "--out", str(tmp_path / "out")]) in (0, 3)
    cli_doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert len(seen) == 1 and cli_doc["verification"]["feasible"] == seen[0].feasible

    # the service's job function, as a worker process runs it (here in this process)
    class Reporter:
        def start(self, pid):
            return True

        def progress(self, iteration, total):
            return True

    out = run_plan_job(PlanJob(job_id="j", scenario_json=json.dumps(doc)), Reporter())
    service_doc = json.loads(out.result_json)
    assert len(seen) == 2 and service_doc["verification"]["feasible"] == seen[1].feasible
    assert service_doc["verification"] == cli_doc["verification"]  # same scenario, same seed
