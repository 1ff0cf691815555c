"""DEM terrain: exact bilinear heights in a projected CRS and in EPSG:4326, coverage and
nodata errors naming where, plans over a DEM clearing it, the bundled real DEM."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from pyproj import CRS

from gcs_planner.geo.frame import LocalFrame
from gcs_planner.objective import FleetObjective
from gcs_planner.planner import solve
from gcs_planner.result import FlightTrack
from gcs_planner.scenario import ScenarioError, load_scenario, parse_scenario
from gcs_planner.terrain import TerrainCoverageError, terrain_for
from gcs_planner.verification import verify_tracks

from .dem_files import (
    SITE_LAT,
    SITE_LON,
    UTM32N,
    dem_scenario,
    lonlat_bilinear,
    site_utm,
    utm_bilinear,
    write_dem,
)

ROOT = Path(__file__).resolve().parents[2]
FORT_WORTH = ROOT / "scenarios" / "fort-worth-dem.json"


def geo(lat, lon, alt, ref="agl"):
    return {"lat_deg": lat, "lon_deg": lon, "alt_m": alt, "alt_ref": ref}


@pytest.fixture(scope="module")
def utm_dem(tmp_path_factory) -> Path:
    """20 km x 20 km of 50 m cells (400 x 400) centred on the site, UTM 32N."""
    e0, n0 = site_utm()
    path = tmp_path_factory.mktemp("dem") / "utm.tif"
    return write_dem(path, UTM32N, e0 - 10_000.0, n0 + 10_000.0, 50.0, 400, 400, utm_bilinear)


@pytest.fixture(scope="module")
def lonlat_dem(tmp_path_factory) -> Path:
    """0.25 x 0.2 degrees of 1 arc-second-ish cells (0.0005 deg), EPSG:4326, int16 heights
    would round: float32 of a surface exact in float32 is not; float64 keeps it exact."""
    path = tmp_path_factory.mktemp("dem") / "lonlat.tif"
    return write_dem(path, CRS.from_epsg(4326), SITE_LON - 0.125, SITE_LAT + 0.1, 0.0005,
                     500, 400, lonlat_bilinear)


def _two_uavs() -> list[dict]:
    return [
        {"id": "a", "start": geo(SITE_LAT - 0.06, SITE_LON - 0.09, 0),
         "target": geo(SITE_LAT + 0.06, SITE_LON + 0.08, 100), "speed_mps": [20, 30],
         "safe_height_m": 50},
        {"id": "b", "start": geo(SITE_LAT + 0.06, SITE_LON - 0.09, 0),
         "target": geo(SITE_LAT - 0.05, SITE_LON + 0.09, 750, "amsl"), "speed_mps": [20, 30],
         "safe_height_m": 50},
    ]


@pytest.mark.parametrize("which", ["utm", "lonlat"])
def test_heights_are_the_known_surface_exactly(which, utm_dem, lonlat_dem):
    path, truth_crs, truth = ((utm_dem, UTM32N, utm_bilinear) if which == "utm"
                              else (lonlat_dem, CRS.from_epsg(4326), lonlat_bilinear))
    sc = parse_scenario(dem_scenario(str(path), _two_uavs()))
    terrain = terrain_for(sc)
    b = sc.bounds
    rng = np.random.default_rng(1)
    # 0.1 km inside the bounds: in the raster's outer half pixel the edge values extend
    # (constant), the known surface does not
    x = rng.uniform(b.x_km[0] + 0.1, b.x_km[1] - 0.1, 2000)
    y = rng.uniform(b.y_km[0] + 0.1, b.y_km[1] - 0.1, 2000)
    o = sc.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    ex, ey = frame.transformer_to(truth_crs).transform(x * 1000.0, y * 1000.0)
    expected = truth(np.asarray(ex), np.asarray(ey)) - o.alt_amsl_m
    # checked and hot-loop samplers: one surface, both exact (bilinear reproduces a
    # bilinear surface; the fitted pixel map is within 1e-4 px)
    assert np.abs(terrain.height(x, y) - expected).max() < 1e-4
    assert np.abs(terrain.height_of_m(x * 1000.0, y * 1000.0) - expected).max() < 1e-4
    assert np.array_equal(terrain.height(x, y), terrain.height_of_m(x * 1000.0, y * 1000.0))


def test_pixel_centres_give_the_stored_values(utm_dem):
    import rasterio

    sc = parse_scenario(dem_scenario(str(utm_dem), _two_uavs()))
    terrain = terrain_for(sc)
    o = sc.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.alt_amsl_m)
    with rasterio.open(utm_dem) as src:
        stored = src.read(1)
        t = src.transform
    rows, cols = np.meshgrid(np.arange(100, 300, 7), np.arange(100, 300, 11), indexing="ij")
    ex, ey = t.c + t.a * (cols + 0.5), t.f + t.e * (rows + 0.5)
    lx, ly = frame.transformer_from(UTM32N).transform(ex.reshape(-1), ey.reshape(-1))
    got = terrain.height(np.asarray(lx) / 1000.0, np.asarray(ly) / 1000.0)
    assert np.abs(got - stored[rows, cols].reshape(-1)).max() < 1e-6


def test_origin_and_bounds_derived_from_the_dem(utm_dem):
    sc = parse_scenario(dem_scenario(str(utm_dem), _two_uavs()))
    # origin: the raster's centre, altitude 0 (z_m is AMSL)
    assert sc.origin.lat_deg == pytest.approx(SITE_LAT, abs=1e-3)
    assert sc.origin.lon_deg == pytest.approx(SITE_LON, abs=1e-3)
    assert sc.origin.alt_amsl_m == 0.0
    # bounds: inside the 20 km x 20 km raster, nearly all of it
    for lo, hi in (sc.bounds.x_km, sc.bounds.y_km):
        assert -10.0 < lo < -9.5 and 9.5 < hi < 10.0
    terrain = terrain_for(sc)
    a = sc.fleet[0]
    # agl: the ground there + alt_m; amsl: alt_m - origin altitude
    assert a.start[2] == pytest.approx(float(terrain.height(*a.start[:2])), abs=1e-9)
    assert a.target[2] == pytest.approx(float(terrain.height(*a.target[:2])) + 100.0, abs=1e-9)
    assert sc.fleet[1].target[2] == 750.0
    assert sc.bounds.z_m[0] <= terrain.min_height_m
    assert sc.bounds.z_m[1] >= terrain.max_height_m + 500.0


def test_a_point_off_the_dem_is_an_error_naming_where(utm_dem):
    sc = parse_scenario(dem_scenario(str(utm_dem), _two_uavs()))
    terrain = terrain_for(sc)
    with pytest.raises(TerrainCoverageError, match=r"x 12\.000 km, y 0\.000 km \(lat 48\.\d+, "
                       r"lon 11\.\d+\) is outside the DEM utm\.tif"):
        terrain.height(np.array([0.0, 12.0]), np.array([0.0, 0.0]))
    # a start off the DEM: refused with the field
    fleet = _two_uavs()
    fleet[0]["start"] = geo(SITE_LAT, SITE_LON - 0.2, 0)
    with pytest.raises(ScenarioError, match=r"fleet\.0\.start: terrain: .* outside the DEM"):
        parse_scenario(dem_scenario(str(utm_dem), fleet))


def test_bounds_beyond_the_dem_are_refused_naming_the_corner(utm_dem):
    data = dem_scenario(str(utm_dem), _two_uavs(),
                        origin={"lat_deg": SITE_LAT, "lon_deg": SITE_LON, "alt_amsl_m": 0.0},
                        bounds={"x_km": [-15, 9], "y_km": [-9, 9], "z_m": [0, 1500]})
    with pytest.raises(ScenarioError, match=r"x -15\.000 km, y -9\.000 km .* is outside the DEM"
                       r" .*bounds x_km \[-15, 9\]"):
        parse_scenario(data)


def test_a_track_across_the_raster_edge_is_refused_with_its_position(utm_dem):
    sc = parse_scenario(dem_scenario(str(utm_dem), _two_uavs()))
    a = sc.fleet[0]
    # from the start east out of the raster (it ends at x ~ +10 km) and back
    pts = np.array([a.start, [a.start[0] + 1, a.start[1], a.start[2] + 100],
                    [11.5, a.start[1], a.start[2] + 100], list(a.target)])
    d = np.linalg.norm(np.diff(pts * [1000, 1000, 1], axis=0), axis=1)
    tr = FlightTrack(uav_id="a", points_km=pts, times_s=np.concatenate([[0], np.cumsum(d) / 25]),
                     cruise_start_index=1)
    v = verify_tracks(sc, [tr])
    assert not v.feasible
    off = [r for r in v.reasons if "outside the DEM" in r]
    # the first sample past the raster's east edge (x ~ 9.8 km here: UTM's grid is
    # turned against the local frame), in local and geodetic coordinates
    import re

    assert off and re.match(r"a: terrain: x 9\.[89]\d\d km, y -?\d+\.\d{3} km \(lat 48\.\d{6}, "
                            r"lon 11\.6\d{5}\) is outside the DEM utm\.tif \(extent lon ", off[0])


def test_nodata_under_the_bounds_is_refused_and_outside_them_ignored(tmp_path):
    e0, n0 = site_utm()
    # a hole of two cells 1 km from the north-west corner of a 10 km raster
    path = write_dem(tmp_path / "holes.tif", UTM32N, e0 - 5000.0, n0 + 5000.0, 100.0, 100, 100,
                     utm_bilinear, holes=[(10, 10), (11, 10)])
    fleet = [{"id": "a", "start": [-2, -2, 500], "target": [2, 2, 600], "speed_mps": [20, 30],
              "safe_height_m": 50}]
    origin = {"lat_deg": SITE_LAT, "lon_deg": SITE_LON, "alt_amsl_m": 0.0}
    whole = {"x_km": [-4.6, 4.6], "y_km": [-4.6, 4.6], "z_m": [0, 1500]}
    with pytest.raises(ScenarioError, match=r"no data \(nodata\) at x -3\.\d+ km, y 4\.\d+ km "
                       r"\(lat 48\.\d+, lon 11\.\d+\), inside the bounds \(2 nodata cells"):
        parse_scenario(dem_scenario(str(path), fleet, origin=origin, bounds=whole))
    inner = {"x_km": [-3.0, 3.0], "y_km": [-3.0, 3.0], "z_m": [0, 1500]}
    sc = parse_scenario(dem_scenario(str(path), fleet, origin=origin, bounds=inner))
    terrain = terrain_for(sc)
    assert np.isfinite(terrain.height(np.array([0.0]), np.array([0.0]))).all()
    hx, hy = LocalFrame(SITE_LAT, SITE_LON).transformer_from(UTM32N).transform(
        e0 - 5000.0 + 1050.0, n0 + 5000.0 - 1050.0)  # the centre of hole (10, 10)
    with pytest.raises(TerrainCoverageError, match="no data"):
        terrain.height(np.array([hx / 1000.0]), np.array([hy / 1000.0]))


def test_dem_input_errors_name_the_field(tmp_path, utm_dem):
    fleet = _two_uavs()
    with pytest.raises(ScenarioError, match=r"terrain\.dem\.path: .*missing\.tif: no such file"):
        parse_scenario(dem_scenario("missing.tif", fleet), base_dir=tmp_path)
    (tmp_path / "junk.tif").write_bytes(b"not a raster")
    with pytest.raises(ScenarioError, match=r"terrain\.dem\.path: .*not a raster"):
        parse_scenario(dem_scenario(str(tmp_path / "junk.tif"), fleet))
    data = dem_scenario(str(utm_dem), fleet)
    data["terrain"]["dem"]["vertical_datum"] = "ellipsoid"
    with pytest.raises(ScenarioError, match=r"terrain\.dem: .*vertical_datum: heights above the "
                       "WGS84 ellipsoid"):
        parse_scenario(data)
    data["terrain"]["dem"] = {"path": str(utm_dem), "colour": "red"}
    with pytest.raises(ScenarioError, match=r"terrain\.dem\.colour: Extra inputs"):
        parse_scenario(data)
    with pytest.raises(ScenarioError, match=r"terrain\.dem\.path: this service reads DEMs only"):
        parse_scenario(dem_scenario(str(utm_dem), fleet), allow_dem_path=False)


def test_a_relative_path_is_relative_to_the_scenario_file(tmp_path, utm_dem):
    shutil.copy(utm_dem, tmp_path / "site.tif")
    (tmp_path / "s.json").write_text(json.dumps(dem_scenario("site.tif", _two_uavs())))
    sc = load_scenario(tmp_path / "s.json")
    assert sc.terrain.dem.path == str((tmp_path / "site.tif").resolve())
    # the validated scenario re-parses anywhere (as the service's workers do)
    assert parse_scenario(sc.model_dump_json()) == sc


def _ridge(e, n):
    """A 250 m ridge running north-south through the site, 1.2 km wide, on a 400 m plain."""
    e0, _ = site_utm()
    return 400.0 + 250.0 * np.exp(-(((e - e0) / 1200.0) ** 2))


def test_the_threat_term_sees_a_ridge_between_the_waypoints(tmp_path):
    e0, n0 = site_utm()
    path = write_dem(tmp_path / "ridge.tif", UTM32N, e0 - 10_000.0, n0 + 10_000.0, 50.0, 400,
                     400, _ridge)
    fleet = [{"id": "a", "start": [-8, 0, 400], "target": [8, 0, 500], "speed_mps": [20, 30],
              "safe_height_m": 50}]
    origin = {"lat_deg": SITE_LAT, "lon_deg": SITE_LON, "alt_amsl_m": 0.0}
    sc = parse_scenario(dem_scenario(str(path), fleet, origin=origin))
    obj = FleetObjective.from_scenario(sc, waypoints=2)
    ground = terrain_for(sc)
    # two waypoints at +-4 km, 50 m above the plain: the segment between them cuts
    # through the ridge; 300 m above the ridge top it clears it
    low = np.array([[[0.0, 0.0, 50.0, 50.0]]])
    high = np.array([[[0.0, 0.0, 350.0, 350.0]]])
    threat_low = obj.path_costs(low).threat[0, 0]
    threat_high = obj.path_costs(high).threat[0, 0]
    assert threat_high == pytest.approx(0.0, abs=0.05)  # only the takeoff segment's foot
    assert threat_low > 50.0
    assert float(ground.height(0.0, 0.0)) == pytest.approx(650.0, abs=0.5)  # the ridge top


def test_a_plan_over_a_dem_clears_it_on_the_flown_polyline(tmp_path):
    e0, n0 = site_utm()
    path = write_dem(tmp_path / "ridge.tif", UTM32N, e0 - 10_000.0, n0 + 10_000.0, 50.0, 400,
                     400, _ridge)
    fleet = [{"id": "a", "start": [-8, -3, 400], "target": [8, 3, 500], "speed_mps": [20, 30],
              "safe_height_m": 50},
             {"id": "b", "start": [-8, 3, 400], "target": [8, -3, 500], "speed_mps": [20, 30],
              "safe_height_m": 50}]
    origin = {"lat_deg": SITE_LAT, "lon_deg": SITE_LON, "alt_amsl_m": 0.0}
    sc = parse_scenario(dem_scenario(str(path), fleet, origin=origin,
                                     planner={"iterations": 60, "population": 16,
                                              "waypoints": 8, "seed": 2}))
    plan = solve(sc)
    assert plan.verification.feasible, plan.verification.reasons
    # independent check: every 10 m of each polyline against the known surface
    frame = LocalFrame(SITE_LAT, SITE_LON, 0.0)
    to_utm = frame.transformer_to(UTM32N)
    for u in plan.uavs:
        pts = np.asarray(u.waypoints_km)
        for p, q in zip(pts[1:-1], pts[2:], strict=False):
            s = np.linspace(0.0, 1.0, int(np.hypot(*(q[:2] - p[:2])) * 100) + 2)[:, None]
            seg = p + s * (q - p)
            ex, ey = to_utm.transform(seg[:, 0] * 1000.0, seg[:, 1] * 1000.0)
            clearance = seg[:, 2] - _ridge(np.asarray(ex), np.asarray(ey))
            assert clearance.min() >= sc.limits.min_clearance_m, (u.id, clearance.min())


@pytest.mark.skipif(not FORT_WORTH.exists(), reason="bundled scenario missing")
def test_the_bundled_fort_worth_fleet_is_planned_and_clears_the_real_dem():
    sc = load_scenario(FORT_WORTH)
    terrain = terrain_for(sc)
    assert terrain.describe()["crs"] == "EPSG:4326"
    assert terrain.describe()["min_height_amsl_m"] == 147.0
    assert terrain.describe()["max_height_amsl_m"] == 298.0
    from api.pipeline import run_pipeline

    out = run_pipeline(sc, plot=False)
    v = out.result.verification
    assert v.feasible, v.reasons
    # 0 samples of the flown polylines below the DEM + the clearance (every 20 m)
    for m in out.missions.missions:
        pts = np.asarray(m.track.points_km)
        i0 = m.track.cruise_start_index
        for p, q in zip(pts[i0:-1], pts[i0 + 1:], strict=False):
            n = int(np.hypot(*(q[:2] - p[:2])) * 50) + 2
            seg = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
            clearance = seg[:, 2] - terrain.height(seg[:, 0], seg[:, 1])
            assert clearance.min() >= sc.limits.min_clearance_m - 1e-6, m.uav_id
