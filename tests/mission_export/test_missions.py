"""Synchronised missions: item layout, frames, end actions, timing read back from the
files, terrain clearance of the flown polyline, window gaps, bad input."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.scenario import ScenarioError, load_scenario, parse_scenario
from gcs_planner.terrain import TerrainModel
from gcs_planner.vehicles import FIXED_WING, MULTIROTOR
from mission_export import items as mi
from mission_export.files import write_mission_files
from mission_export.missions import (
    MissionBuildError,
    WindowGapError,
    build_missions,
    track_from_items,
)
from mission_export.qgc_plan import read_plan
from mission_export.waypoints import read_waypoints, write_waypoints
from tests.mission_export.hand_paths import hand_paths

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ["paper-case1", "paper-case2", "high-latitude"]


def scenario(name, **mission):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.json")
    if not mission:
        return sc
    data = sc.model_dump(mode="json")
    data["mission"] = {**data["mission"], **mission}
    return parse_scenario(data)


def sample(track_pts, step_m=50.0):
    """Points along a polyline every <= step_m (horizontal)."""
    out = [track_pts[:1]]
    for a, b in zip(track_pts[:-1], track_pts[1:], strict=True):
        n = max(1, int(math.ceil(np.hypot(*(b[:2] - a[:2])) * 1000.0 / step_m)))
        s = np.linspace(0, 1, n + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.vstack(out)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("frame", ["relative", "amsl", "terrain"])
def test_arrivals_from_files_agree_and_track_stays_above_terrain(name, frame, tmp_path):
    sc = scenario(name, altitude_frame=frame)
    paths = hand_paths(sc)
    ms = build_missions(sc, paths)
    terrain = TerrainModel.from_terrain(sc.terrain)
    assert ms.arrival_spread_s < 1e-6
    for m in ms.missions:
        assert m.arrival_s == pytest.approx(ms.arrival_time_s, abs=1e-6)
        path = tmp_path / f"{m.uav_id}.waypoints"
        write_waypoints(path, m.items)
        track, times = track_from_items(sc, m.uav_id, read_waypoints(path))
        assert abs(times.arrival_s - ms.arrival_time_s) < 1.0
        assert abs(times.arrival_s - m.arrival_s) < 1e-6  # the files lose nothing
        np.testing.assert_allclose(track.points_km, m.track.points_km, atol=1e-9)
        pts = sample(m.track.points_km)
        clearance = pts[:, 2] - terrain.height(pts[:, 0], pts[:, 1])
        assert clearance.min() >= -1e-9, (m.uav_id, clearance.min())
        # from the end of the climb to the last waypoint the safe height holds over this
        # hand-made path (the paper's targets at z = 70 m lie below some safe heights)
        uav = next(u for u in sc.fleet if u.id == m.uav_id)
        last_leg_km = np.hypot(*(np.array(paths[uav.id][-2][:2]) - uav.target[:2]))
        cruise = sample(m.track.points_km[m.track.cruise_start_index:])
        cruise = cruise[np.hypot(*(cruise[:, :2] - uav.target[:2]).T) > last_leg_km + 1e-6]
        c = cruise[:, 2] - terrain.height(cruise[:, 0], cruise[:, 1])
        assert c.min() >= uav.safe_height_m - 1e-6
        lo, hi = uav.speed_mps
        assert lo - 1e-9 <= m.ground_speed_mps <= hi + 1e-9


def test_item_layout_fixed_wing_relative():
    sc = scenario("paper-case2")
    paths = hand_paths(sc)
    ms = build_missions(sc, paths)
    terrain = TerrainModel.from_terrain(sc.terrain)
    for m, uav in zip(ms.missions, sc.fleet, strict=True):
        it = m.items
        assert [i.seq for i in it] == list(range(len(it)))
        home = it[0]
        assert (home.frame, home.command) == (mi.FRAME_GLOBAL, mi.CMD_NAV_WAYPOINT)
        ground = float(terrain.height(*uav.start[:2]))
        assert home.z == pytest.approx(sc.origin.alt_amsl_m + max(uav.start[2], ground))
        to = it[1]
        assert (to.command, to.frame, to.param1) == (mi.CMD_NAV_TAKEOFF, 3, 15.0)
        assert math.isnan(to.param4) and to.z == pytest.approx(m.takeoff_alt_m)
        assert to.z >= uav.safe_height_m
        sp = it[2]
        assert (sp.command, sp.frame, sp.param1, sp.param3) == (178, 2, 0.0, -1.0)
        assert sp.param2 == m.speed_mps
        wps = [i for i in it if i.command == mi.CMD_NAV_WAYPOINT][1:]
        assert len(wps) == len(paths[uav.id]) - 1
        assert all(w.frame == mi.FRAME_GLOBAL_RELATIVE_ALT for w in wps)
        # radius = 1 s of the UAV's final ground speed, whole metres (ArduPlane's byte)
        assert wps[-1].param2 == m.acceptance_radius_m == round(wps[-1].param2)
        assert 40.0 <= wps[-1].param2 <= 65.0 and all(w.param2 == 0.0 for w in wps[:-1])
        assert m.track.times_s[-1] - m.arrival_s == pytest.approx(1.0, abs=0.5 / 40.0)
        tgt = uav.target
        assert wps[-1].z == pytest.approx(tgt[2] - (home.z - sc.origin.alt_amsl_m))
        assert it[-1].command == mi.CMD_NAV_LOITER_UNLIM and it[-1].x == wps[-1].x
    # the fleet also passes its target points in step (what verify_tracks reports)
    ends = [m.track.times_s[-1] for m in ms.missions]
    assert max(ends) - min(ends) < 0.05
    # Case 2's start (1, 1, 0) lies 2.2 m under the ground: home on the ground
    assert ms.missions[0].home_alt_amsl_m > sc.origin.alt_amsl_m + 2.0


def test_naive_speeds_would_not_synchronise():
    """The takeoff term matters: v = L / T* (naive) differs from the model's command."""
    sc = scenario("paper-case1")
    ms = build_missions(sc, hand_paths(sc))
    for m in ms.missions:
        naive = m.length_m / ms.arrival_time_s
        assert abs(m.ground_speed_mps - naive) > 0.05


@pytest.mark.parametrize(("action", "command"), [("none", None), ("loiter", 17),
                                                 ("rtl", 20), ("land", 21)])
def test_end_actions(action, command):
    sc = scenario("paper-case1", end_action=action)
    ms = build_missions(sc, hand_paths(sc))
    m = ms.missions[0]
    last = m.items[-1]
    if command is None:
        assert last.command == mi.CMD_NAV_WAYPOINT and last.param2 == m.acceptance_radius_m
    else:
        assert last.command == command
    if action == "land":
        terrain = TerrainModel.from_terrain(sc.terrain)
        tgt = sc.fleet[0].target
        ground_rel = float(terrain.height(*tgt[:2])) - (m.home_alt_amsl_m - sc.origin.alt_amsl_m)
        assert last.z == pytest.approx(ground_rel)
    assert m.arrival_s == pytest.approx(ms.arrival_time_s)


def test_frames_encode_the_same_track():
    tracks = {}
    for frame, code in (("relative", 3), ("amsl", 0), ("terrain", 10)):
        sc = scenario("high-latitude", altitude_frame=frame)
        ms = build_missions(sc, hand_paths(sc))
        m = ms.missions[1]
        assert {i.frame for i in m.items if i.command == mi.CMD_NAV_WAYPOINT} == {0, code}
        tracks[frame] = m
    rel, amsl, ter = tracks["relative"], tracks["amsl"], tracks["terrain"]
    np.testing.assert_allclose(rel.track.points_km, amsl.track.points_km, atol=1e-9)
    # terrain following is sampled every <= 100 m; its item vertices are the same
    assert ter.track.points_km.shape[0] > rel.track.points_km.shape[0]
    step = np.hypot(*np.diff(ter.track.points_km[2:, :2], axis=0).T)
    assert step.max() <= 0.1 + 1e-9
    assert abs(ter.length_m - rel.length_m) / rel.length_m < 0.02


def test_acceptance_radius_setting_is_written_and_timed():
    sc = scenario("paper-case1", acceptance_radius_m=120)
    ms = build_missions(sc, hand_paths(sc))
    for m in ms.missions:
        tgt = [i for i in m.items if i.command == mi.CMD_NAV_WAYPOINT][-1]
        assert tgt.param2 == 120.0
        end_time = m.track.times_s[-1]
        assert end_time - m.arrival_s == pytest.approx(120.0 / (m.ground_speed_mps), rel=0.02)


def multirotor_scenario(window_gap="loiter", slow_last=False):
    sc = scenario("paper-case1")
    data = sc.model_dump(mode="json")
    data["mission"] = {**data["mission"], "vehicle_type": "multirotor",
                       "window_gap": window_gap}
    data["bounds"] = {"x_km": [0, 10], "y_km": [0, 10], "z_m": [0, 500]}
    data["terrain"]["peaks"] = []
    # a copter's clearance: its targets at 30 m lie ~28 m above this terrain
    data["limits"] = {**data["limits"], "min_clearance_m": 15.0}
    data["fleet"] = [
        {"id": "a", "start": [1, 1, 0], "target": [6, 2, 30], "speed_mps": [5, 10],
         "safe_height_m": 20},
        {"id": "b", "start": [1, 3, 0], "target": [5, 7, 30], "speed_mps": [5, 10],
         "safe_height_m": 20},
        {"id": "c", "start": [2, 1, 0], "target": [2.5, 1.5, 30],
         "speed_mps": [5, 6] if slow_last else [5, 10], "safe_height_m": 20},
    ]
    return parse_scenario(data)


def test_multirotor_vertical_takeoff_ground_speed():
    sc = multirotor_scenario()
    ms = build_missions(sc, hand_paths(sc, stations=3))
    assert ms.vehicle_type == "multirotor"
    for m in ms.missions:
        to, sp = m.items[1], m.items[2]
        assert to.command == 22 and to.param1 == 0.0
        assert (to.x, to.y) == (m.items[0].x, m.items[0].y)  # vertical climb above home
        assert sp.param1 == 1.0 and sp.param2 <= 15.0
        assert m.arrival_s == pytest.approx(ms.arrival_time_s)
        np.testing.assert_allclose(m.track.points_km[1, :2], m.track.points_km[0, :2])


def test_window_gap_loiters_the_early_uav(tmp_path):
    sc = multirotor_scenario()
    ms = build_missions(sc, hand_paths(sc, stations=3))
    assert ms.common_window_s is None and ms.notes
    short = ms.mission("c")
    assert short.loiter_s > 0 and ms.loiter_s["c"] == short.loiter_s
    assert ms.loiter_s["b"] == 0.0
    loiter = [i for i in short.items if i.command == mi.CMD_NAV_LOITER_TIME]
    assert len(loiter) == 1 and loiter[0].param1 == short.loiter_s == round(short.loiter_s)
    # about the slowest speed, then a hold of whole seconds (ArduPilot stores integers)
    assert 5.0 <= short.ground_speed_mps < 5.05
    path = tmp_path / "c.waypoints"
    write_waypoints(path, short.items)
    _, times = track_from_items(sc, "c", read_waypoints(path))
    assert times.arrival_s == pytest.approx(ms.arrival_time_s, abs=1e-6)
    assert ms.residual_uncertainty_s >= MULTIROTOR.residual_s


def test_window_gap_refused_with_numbers():
    # such a scenario is refused when read (gcs_planner.admission); the export still
    # refuses paths whose windows do not meet, as here (model_copy skips validation)
    sc = multirotor_scenario()
    sc = sc.model_copy(update={"mission": sc.mission.model_copy(
        update={"window_gap": "refuse"})})
    with pytest.raises(WindowGapError, match=r"time windows do not meet: b arrives no earlier "
                                             r"than \d+\.\d s .*c arrives by \d+\.\d s"):
        build_missions(sc, hand_paths(sc, stations=3))


def test_speed_outside_vehicle_limits_refused():
    # refused when the scenario is read (HTTP 422 / exit 2), with the numbers ...
    with pytest.raises(ScenarioError, match=r"fleet.0.speed_mps \(uav1\) \[40, 60\] m/s: a "
                       r"multirotor is commanded \[0.5, 20\] m/s speed"):
        scenario("paper-case1", vehicle_type="multirotor")
    # ... and by the export too, for a profile of its own
    sc = scenario("paper-case1")
    slow = dataclasses.replace(FIXED_WING, speed_limits_mps=(8.0, 30.0))
    with pytest.raises(MissionBuildError, match=r"outside the fixed_wing limits \[8.0, 30.0\]"):
        build_missions(sc, hand_paths(sc), profile=slow)


def test_bad_paths_refused():
    sc = scenario("paper-case1")
    paths = hand_paths(sc)
    with pytest.raises(MissionBuildError, match=r"missing \['uav3'\]"):
        build_missions(sc, {k: v for k, v in paths.items() if k != "uav3"})
    with pytest.raises(MissionBuildError, match="not in the fleet \\['ghost'\\]"):
        build_missions(sc, {**paths, "ghost": paths["uav1"]})
    bad = dict(paths, uav2=[(15, 1, 0), (20, float("nan"), 100), (98, 92, 70)])
    with pytest.raises(MissionBuildError, match="uav2: path holds NaN"):
        build_missions(sc, bad)
    with pytest.raises(MissionBuildError, match="uav2: path must be"):
        build_missions(sc, dict(paths, uav2=[(15, 1, 0)]))
    close = dict(paths, uav1=[(3, 3, 0), (3.2, 3, 100)] + list(paths["uav1"][2:]))
    with pytest.raises(MissionBuildError, match=r"uav1: the first waypoint is 200 m from the "
                                                r"start; a fixed_wing takeoff to \d+ m needs"):
        build_missions(sc, close)


def test_written_files_both_formats_give_the_arrival(tmp_path):
    from pymavlink import mavwp

    sc = scenario("high-latitude")
    ms = build_missions(sc, hand_paths(sc))
    paths = write_mission_files(tmp_path, ms)
    assert sorted(p.name for p in paths) == sorted(
        f"{u.id}.{ext}" for u in sc.fleet for ext in ("waypoints", "plan"))
    for m in ms.missions:
        for items in (read_waypoints(tmp_path / f"{m.uav_id}.waypoints"),
                      read_plan(tmp_path / f"{m.uav_id}.plan").items):
            _, times = track_from_items(sc, m.uav_id, items)
            assert abs(times.arrival_s - ms.arrival_time_s) < 1.0
            assert [i.command for i in items] == [i.command for i in m.items]
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(tmp_path / f"{m.uav_id}.waypoints")) == len(m.items)
        for item in m.items:
            w = loader.wp(item.seq)
            assert (w.command, w.frame) == (item.command, item.frame)
            assert round(w.x * 1e7) == item.x and round(w.y * 1e7) == item.y


def test_acceptance_radius_above_arduplane_limit_refused():
    sc = scenario("paper-case1", acceptance_radius_m=300)
    with pytest.raises(MissionBuildError, match="acceptance_radius_m: 300"):
        build_missions(sc, hand_paths(sc))


def test_deterministic():
    sc = scenario("paper-case2")
    a, b = build_missions(sc, hand_paths(sc)), build_missions(sc, hand_paths(sc))
    for ma, mb in zip(a.missions, b.missions, strict=True):
        assert ma.items == mb.items or all(
            x.same_as(y, alt_tol_m=0.0) for x, y in zip(ma.items, mb.items, strict=True))
        assert np.array_equal(ma.track.times_s, mb.track.times_s)


def test_direct_path_and_start_in_the_air_noted():
    sc = scenario("paper-case1")
    paths = {u.id: [u.start, u.target] for u in sc.fleet}  # no interior waypoints
    ms = build_missions(sc, paths)
    assert not ms.notes
    for m in ms.missions:
        assert [i.command for i in m.items] == [16, 22, 178, 16, 17]
        assert m.arrival_s == pytest.approx(ms.arrival_time_s)
    paths["uav2"] = [(15, 1, 120.0), (98, 92, 70)]
    ms = build_missions(sc, paths)
    assert any(n.startswith("uav2: the start is 119 m above the terrain") for n in ms.notes)
    assert ms.mission("uav2").home_alt_amsl_m == pytest.approx(sc.origin.alt_amsl_m + 120.0)


def test_yaw_param_per_vehicle_type():
    sc = scenario("paper-case1")
    fw = build_missions(sc, hand_paths(sc)).missions[0].items
    assert all(i.param4 == 0.0 for i in fw if i.command in (16, 17))
    assert math.isnan(fw[1].param4)  # takeoff: NaN, as QGroundControl writes it
    mr = build_missions(multirotor_scenario(), hand_paths(multirotor_scenario(), 3))
    assert all(math.isnan(i.param4) for i in mr.missions[0].items[3:] if i.command == 16)


def test_multirotor_speeds_above_its_top_speed_are_not_promised():
    # the SITL quad flies no faster than 10.2 m/s: a window at 15 m/s would be a promise
    # it cannot keep, so the window stops at the profile's top speed, with a note
    data = multirotor_scenario().model_dump(mode="json")
    for uav in data["fleet"]:
        uav["speed_mps"] = [5, 15]
    sc = parse_scenario(data)
    ms = build_missions(sc, hand_paths(sc, stations=3))
    assert all(m.speed_mps <= MULTIROTOR.top_speed_mps for m in ms.missions)
    assert any(f"above the multirotor's top speed {MULTIROTOR.top_speed_mps:g} m/s are not used"
               in n for n in ms.notes)
