"""QA: scenarios nobody tuned for, through the whole pipeline, the files read back
with pymavlink's own loader and checked against what an autopilot needs."""

import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from api.cli import main
from api.pipeline import run_pipeline, write_outputs
from gcs_planner.scenario import load_scenario
from gcs_planner.terrain import TerrainModel
from mission_export.geodesy import local_to_geodetic

DATA = Path(__file__).resolve().parents[1] / "data" / "qa"
FLYABLE = ["antimeridian-all-directions", "highlat-amsl-land", "multirotor-terrain",
           "single-airborne"]
END_COMMAND = {"none": 16, "loiter": 17, "rtl": 20, "land": 21}
FRAME = {"relative": 3, "amsl": 0, "terrain": 10}


@pytest.fixture(scope="module", params=FLYABLE)
def planned(request, tmp_path_factory):
    scenario = load_scenario(DATA / f"{request.param}.json")
    out = tmp_path_factory.mktemp(request.param)
    output = run_pipeline(scenario, plot=False)
    write_outputs(output, out)
    return scenario, output, out


def _load(path):
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return [loader.wp(i) for i in range(loader.count())]


def test_items_are_what_an_autopilot_needs(planned):
    scenario, _, out = planned
    fixed_wing = scenario.mission.vehicle_type == "fixed_wing"
    for uav in scenario.fleet:
        items = _load(out / f"{uav.id}.waypoints")
        home, takeoff, speed = items[:3]
        assert (home.command, home.frame) == (16, 0)
        assert (takeoff.command, takeoff.frame) == (22, 3)
        assert takeoff.param1 == (15.0 if fixed_wing else 0.0)  # minimum pitch for planes
        assert (speed.command, speed.frame, speed.param1, speed.param3) == (
            178, 2, 0.0 if fixed_wing else 1.0, -1.0)
        assert min(uav.speed_mps) / 1.2 < speed.param2 < max(uav.speed_mps) * 1.2
        assert items[-1].command == END_COMMAND[scenario.mission.end_action]
        assert not {it.frame for it in items} & {5, 6, 11}  # never the *_INT twins
        target = [it for it in items if it.command == 16][-1]
        assert target.frame == FRAME[scenario.mission.altitude_frame]
        assert target.param2 > 0  # acceptance radius set explicitly
        lat, lon, amsl = local_to_geodetic(scenario.origin, np.array([uav.target]))
        assert abs(target.x - lat[0]) < 1.5e-7 and abs(target.y - lon[0]) < 1.5e-7
        if target.frame == 3:
            target_amsl = home.z + target.z
        elif target.frame == 0:
            target_amsl = target.z
        else:
            ground = float(TerrainModel.from_terrain(scenario.terrain).height(*uav.target[:2]))
            target_amsl = scenario.origin.alt_amsl_m + ground + target.z
        assert target_amsl == pytest.approx(amsl[0], abs=0.01)


def test_north_is_latitude_and_east_is_longitude(planned):
    scenario, _, out = planned
    for uav in scenario.fleet:
        items = _load(out / f"{uav.id}.waypoints")
        home, target = items[0], [it for it in items if it.command == 16][-1]
        dx_km, dy_km = np.subtract(uav.target[:2], uav.start[:2])
        dlon = (target.y - home.y + 540.0) % 360.0 - 180.0  # across the antimeridian
        if abs(dy_km) > 5:
            assert np.sign(target.x - home.x) == np.sign(dy_km), uav.id
        if abs(dx_km) > 5:
            assert np.sign(dlon) == np.sign(dx_km), uav.id
        for it in items:
            assert -90 <= it.x <= 90 and -180 <= it.y <= 180


def test_plan_file_matches_the_waypoints_file(planned):
    scenario, _, out = planned
    for uav in scenario.fleet:
        items = _load(out / f"{uav.id}.waypoints")
        qgc = json.loads((out / f"{uav.id}.plan").read_text())["mission"]
        assert qgc["plannedHomePosition"][2] == pytest.approx(items[0].z, abs=1e-6)
        assert [(i["command"], i["frame"]) for i in qgc["items"]] == [
            (it.command, it.frame) for it in items[1:]]


def test_schedule_and_verification_are_consistent(planned):
    _, output, _ = planned
    ver = output.result.verification
    assert ver.arrival_spread_s < 1.0
    assert not any("takeoff climb" in r for r in ver.reasons)


def test_a_launch_up_a_steep_slope_is_refused_at_input(capsys, tmp_path):
    # the start sits on a 600 m peak's flank rising ~19 deg towards the target: no
    # launch bearing the first waypoint can give out-climbs it (exit 2, nothing written)
    out = tmp_path / "o"
    assert main(["plan", str(DATA / "uphill-start.json"), "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "fleet.0.start (uphill)" in err and "faster than a fixed-wing takeoff climbs" in err
    assert not out.exists()


def test_windows_that_cannot_meet_are_refused_at_input_with_the_numbers(capsys, tmp_path):
    out = tmp_path / "o"
    assert main(["plan", str(DATA / "gap-refuse.json"), "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "time windows cannot meet" in err and "short" in err and "long" in err
    assert "125.3 km straight at 51 m/s" in err and 'window_gap "refuse"' in err
    assert not out.exists()


def test_an_airborne_start_warns_of_the_relative_altitudes():
    from mission_export.missions import build_missions

    scenario = load_scenario(DATA / "single-airborne.json")
    path = [[3, 3, 200], [40, 40, 150], [95, 90, 70]]
    (note,) = build_missions(scenario, {"solo": path}).notes
    assert "199 m lower than planned" in note and "amsl" in note  # ground ~1 m
    amsl = scenario.model_copy(update={"mission": scenario.mission.model_copy(
        update={"altitude_frame": "amsl"})})
    assert "lower than planned" not in build_missions(amsl, {"solo": path}).notes[0]
