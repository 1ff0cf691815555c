"""Airspace: no-fly polygons and threat circles as hard constraints (schema, geometry,
refused starts, the optimizer flying around, the flown-polyline check)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.airspace import airspace_for
from gcs_planner.geo.frame import LocalFrame
from gcs_planner.planner import solve
from gcs_planner.result import FlightTrack
from gcs_planner.scenario import ScenarioError, load_scenario, parse_scenario
from gcs_planner.verification import verify_tracks

ROOT = Path(__file__).resolve().parents[2]
ORIGIN = {"lat_deg": 47.0, "lon_deg": 8.0, "alt_amsl_m": 400.0}
FRAME = LocalFrame(47.0, 8.0, 400.0)
FLAT = {"base": {"a": 0.0, "b": 0.0, "c": 1.0, "d": 0.0, "e": 0.0, "f": 0.0, "g": 0.0},
        "peaks": []}


def lonlat(x_km: float, y_km: float) -> list[float]:
    lon, lat = FRAME.to_lonlat(np.array([x_km]), np.array([y_km]))
    return [float(lon[0]), float(lat[0])]


def box(x0, y0, x1, y1, **props) -> dict:
    ring = [lonlat(x0, y0), lonlat(x1, y0), lonlat(x1, y1), lonlat(x0, y1)]
    return {"type": "Feature", "properties": props or None,
            "geometry": {"type": "Polygon", "coordinates": [ring + [ring[0]]]}}


def scenario(fleet, features=(), threats=(), **extra) -> dict:
    data = {"version": 1, "name": "airspace", "origin": ORIGIN,
            "bounds": {"x_km": [0, 40], "y_km": [0, 40], "z_m": [0, 1000]}, "terrain": FLAT,
            "fleet": copy.deepcopy(list(fleet)),
            "planner": {"population": 16, "iterations": 60, "waypoints": 8, "seed": 0}}
    if features:
        data["no_fly"] = {"type": "FeatureCollection", "features": list(features)}
    if threats:
        data["threats"] = list(threats)
    data.update(extra)
    return data


UAV = {"id": "a", "start": [2, 20, 0], "target": [38, 20, 100], "speed_mps": [40, 60],
       "safe_height_m": 50}


def test_zones_are_validated_with_their_paths():
    bad = box(10, 10, 20, 20)
    bad["geometry"]["coordinates"][0].pop()  # not closed
    with pytest.raises(ScenarioError, match=r"no_fly\.features\.0\.geometry\.Polygon\."
                       r"coordinates: .*must end where it starts"):
        parse_scenario(scenario([UAV], [bad]))
    swapped = box(10, 10, 20, 20)
    swapped["geometry"]["coordinates"][0][1] = [8.0, 147.0]  # a typo: lat 147
    with pytest.raises(ScenarioError, match=r"position \[8.0, 147.0\] is not \[lon, lat\]"):
        parse_scenario(scenario([UAV], [swapped]))
    with pytest.raises(ScenarioError, match=r"floor_m 500.0 must be below ceiling_m 300.0"):
        parse_scenario(scenario([UAV], [box(10, 10, 20, 20, floor_m=500.0, ceiling_m=300.0)]))
    line = box(10, 10, 20, 20)
    line["geometry"] = {"type": "LineString", "coordinates": [[8, 47], [8.1, 47.1]]}
    with pytest.raises(ScenarioError, match=r"no_fly\.features\.0\.geometry"):
        parse_scenario(scenario([UAV], [line]))
    with pytest.raises(ScenarioError, match=r"threats\.0\.radius_m: Input should be greater"):
        parse_scenario(scenario([UAV], threats=[{"center": {"lat_deg": 47, "lon_deg": 8},
                                                  "radius_m": 0, "height_m": 900}]))


def test_polygon_with_a_hole_and_circle_geometry():
    outer = box(10, 10, 30, 30)["geometry"]["coordinates"][0]
    hole = box(15, 15, 25, 25)["geometry"]["coordinates"][0][::-1]
    feature = {"type": "Feature", "properties": {"name": "ring", "ceiling_m": 900.0},
               "geometry": {"type": "Polygon", "coordinates": [outer, hole]}}
    threat = {"center": {"lat_deg": lonlat(5, 35)[1], "lon_deg": lonlat(5, 35)[0]},
              "radius_m": 2000, "height_m": 1400}
    sc = parse_scenario(scenario([UAV], [feature], [threat]))
    air = airspace_for(sc)
    x = np.array([12.0, 20.0, 29.9, 31.0, 5.0, 5.0, 12.0])
    y = np.array([20.0, 20.0, 20.0, 20.0, 36.9, 37.1, 20.0])
    z = np.array([100.0, 100.0, 100.0, 100.0, 900.0, 900.0, 600.0])  # local: AMSL - 400
    assert air.zone_at(x, y, z).tolist() == [0, -1, 0, -1, 1, -1, -1]  # 600 m is above 900 AMSL
    assert air.zones[0].name == "no_fly.features.0 (ring)"
    assert air.zones[1].name == "threats.0" and air.zones[1].ceiling_m == 1000.0
    d = air.zones[0].signed_distance_km(np.array([12.0, 20.0]), np.array([20.0, 20.0]))
    assert d[0] == pytest.approx(2.0, abs=0.01) and d[1] == pytest.approx(-5.0, abs=0.01)


def test_a_start_or_target_inside_a_zone_is_refused():
    with pytest.raises(ScenarioError, match=r"fleet\.0\.start \(a\) \[2.0, 20.0, 0.0\] is inside "
                       r"no_fly\.features\.0 \(home\): a UAV may not start or end"):
        parse_scenario(scenario([UAV], [box(0, 15, 5, 25, name="home")]))
    # below the zone's floor: allowed
    parse_scenario(scenario([UAV], [box(0, 15, 5, 25, floor_m=800.0)]))
    with pytest.raises(ScenarioError, match=r"fleet\.0\.target .* inside threats\.0"):
        parse_scenario(scenario([UAV], threats=[
            {"center": {"lat_deg": lonlat(38, 20)[1], "lon_deg": lonlat(38, 20)[0]},
             "radius_m": 500, "height_m": 3000}]))


def test_a_zone_between_start_and_target_is_flown_around():
    zone = box(15, 14, 25, 26, name="between")
    sc = parse_scenario(scenario([UAV], [zone]))
    plan = solve(sc)
    assert plan.verification.feasible, plan.verification.reasons
    assert plan.verification.uavs[0].airspace_samples_inside == 0
    pts = np.asarray(plan.uavs[0].waypoints_km)
    # it went round: some waypoint beside the zone, none over it
    assert np.any((pts[:, 0] > 15) & (pts[:, 0] < 25) & ((pts[:, 1] < 14) | (pts[:, 1] > 26)))
    # straight through would have been refused by the verification
    d = np.linalg.norm((np.array(UAV["target"]) - UAV["start"]) * [1000, 1000, 1])
    straight = FlightTrack(uav_id="a", points_km=np.array([[2, 20, 0], [3, 20, 100],
                                                           [38, 20, 100]], float),
                           times_s=np.array([0.0, 30.0, 30 + d / 50]), cruise_start_index=1)
    v = verify_tracks(sc, [straight])
    assert not v.feasible and v.uavs[0].airspace_samples_inside > 300
    assert any(r.startswith("a: enters no_fly.features.0 (between) at [15.0") for r in v.reasons)


def test_a_zone_with_a_ceiling_may_be_overflown():
    # ceiling 450 m AMSL = 50 m local: the UAV flies over it at its safe height (100 m)
    sc = parse_scenario(scenario([UAV], [box(15, 5, 25, 35, ceiling_m=450.0)]))
    plan = solve(sc)
    assert plan.verification.feasible, plan.verification.reasons
    assert plan.verification.uavs[0].airspace_samples_inside == 0


def test_generated_fleets_with_zones_added_never_enter_them():
    rng = np.random.default_rng(7)
    inside = []
    for _ in range(3):
        fleet, threats = [], []
        for i in range(3):
            a = rng.uniform(0, 2 * math.pi)
            c = rng.uniform(15, 25, 2)
            s = c + 15 * np.array([math.cos(a), math.sin(a)])
            t = c - 15 * np.array([math.cos(a), math.sin(a)])
            fleet.append({"id": f"u{i}", "start": [*np.round(s, 3), 0],
                          "target": [*np.round(t, 3), 100.0], "speed_mps": [40, 60],
                          "safe_height_m": 50})
            # a threat cylinder on the middle of the line, too high to overfly
            m = (s + t) / 2 + rng.uniform(-1, 1, 2)
            lon, lat = lonlat(*m)
            threats.append({"center": {"lat_deg": lat, "lon_deg": lon},
                            "radius_m": float(rng.uniform(1000, 2500)), "height_m": 5000.0})
        data = scenario(fleet, threats=threats, bounds={"x_km": [-5, 45], "y_km": [-5, 45],
                                                         "z_m": [0, 1000]})
        try:
            sc = parse_scenario(data)
        except ScenarioError:  # a start in another UAV's zone: not this test's case
            continue
        plan = solve(sc)
        inside.extend(u.airspace_samples_inside for u in plan.verification.uavs)
    assert len(inside) >= 6 and sum(inside) == 0  # at least two fleets planned


def test_the_bundled_airspace_scenario_is_flown_clear():
    path = ROOT / "scenarios" / "fort-worth-airspace.json"
    sc = load_scenario(path)
    assert len(airspace_for(sc).zones) == 3
    from api.pipeline import run_pipeline

    out = run_pipeline(sc, plot=False)
    v = out.result.verification
    assert v.feasible, v.reasons
    assert [u.airspace_samples_inside for u in v.uavs] == [0] * len(sc.fleet)
    doc = json.loads(out.files["plan.json"])
    assert doc["origin"]["lat_deg"] == pytest.approx(sc.origin.lat_deg)
    assert len(doc["uavs"][0]["waypoints_geodetic"]) == len(doc["uavs"][0]["waypoints_km"])
