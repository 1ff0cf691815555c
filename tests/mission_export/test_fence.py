"""Geofence export: the fence of a scenario, its items and .plan section, and upload with
read-back to a real MAVLink peer (MAVSDK's MissionRawServer as the vehicle)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from api.cli import main
from api.pipeline import run_pipeline, write_outputs
from gcs_planner.airspace import airspace_for
from gcs_planner.scenario import load_scenario
from mission_export.fence import (
    CMD_FENCE_CIRCLE_EXCLUSION,
    CMD_FENCE_POLYGON_EXCLUSION,
    CMD_FENCE_POLYGON_INCLUSION,
    MISSION_TYPE_FENCE,
    Fence,
    FenceCircle,
    FenceFormatError,
    FencePolygon,
    fence_for,
    fence_from_items,
    fence_items,
)
from mission_export.geodesy import geodetic_to_local
from mission_export.qgc_plan import parse_plan, read_plan
from mission_export.upload import UploadOptions, upload_mission
from mission_export.upload.session import VehicleSession
from tests.fakes.sample_missions import sample_mission
from tests.mission_export.mavsdk_vehicle import MavsdkVehicle

ROOT = Path(__file__).resolve().parents[2]
AIRSPACE = ROOT / "scenarios" / "fort-worth-airspace.json"
FAST = UploadOptions(heartbeat_timeout_s=4.0, total_timeout_s=15.0)
FENCE = Fence((FencePolygon(True, ((-35.30, 149.10), (-35.30, 149.20), (-35.40, 149.20),
                                  (-35.40, 149.10))),
               FencePolygon(False, ((-35.34, 149.14), (-35.34, 149.16), (-35.36, 149.15)))),
              (FenceCircle(False, -35.38, 149.12, 750.0),))


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    sc = load_scenario(AIRSPACE)
    out = tmp_path_factory.mktemp("airspace")
    output = run_pipeline(sc, plot=False)
    write_outputs(output, out)
    return sc, output, out


def test_the_fence_holds_the_bounds_and_the_zones_not_overflown(planned):
    sc, output, out = planned
    fence = fence_for(sc, [m.track for m in output.missions.missions])
    inclusion = [p for p in fence.polygons if p.inclusion]
    assert len(inclusion) == 1 and len(inclusion[0].vertices) == 32
    # the bounds' corners, grown by 300 m, in local coordinates
    lat, lon = np.array(inclusion[0].vertices).T
    local = geodetic_to_local(sc.origin, lat, lon, np.zeros_like(lat))
    b = sc.bounds
    assert local[:, 0].min() == pytest.approx(b.x_km[0] - 0.3, abs=1e-6)
    assert local[:, 1].max() == pytest.approx(b.y_km[1] + 0.3, abs=1e-6)
    # the stadium TFR (ground to unlimited) is an exclusion polygon, the threat a circle;
    # the airfield shelf (150-450 m AMSL) only if no track flies over or under it
    zones = airspace_for(sc).zones
    assert [p.vertices[0] for p in fence.polygons[1:2]] == [(32.64, -97.36)]
    assert fence.circles == (FenceCircle(False, 32.75, -97.40, 1500.0),)
    shelf = zones[1]
    over = any(shelf.contains_xy(*np.asarray(m.track.points_km)[:, :2].T).any()
               for m in output.missions.missions)
    assert (len(fence.polygons) == 2) == over
    assert bool(fence.notes) == over
    doc = json.loads((out / "plan.json").read_text())
    assert doc["missions"]["fence"]["items"] == len(fence_items(fence))


def test_items_and_plan_section_round_trip(planned):
    items = fence_items(FENCE)
    assert [it.command for it in items] == [CMD_FENCE_POLYGON_INCLUSION] * 4 + [
        CMD_FENCE_POLYGON_EXCLUSION] * 3 + [CMD_FENCE_CIRCLE_EXCLUSION]
    assert all(it.mission_type == MISSION_TYPE_FENCE for it in items)
    assert [it.param1 for it in items] == [4.0] * 4 + [3.0] * 3 + [750.0]
    assert fence_from_items(items) == FENCE
    with pytest.raises(FenceFormatError, match="fence item 4: a polygon of 3 vertices"):
        fence_from_items(items[:5])
    _sc, _output, out = planned
    doc = read_plan(next(out.glob("*.plan")))
    raw = json.loads(next(out.glob("*.plan")).read_text())["geoFence"]
    assert raw["version"] == 2 and raw["polygons"][0]["inclusion"] is True
    assert raw["circles"][0]["circle"]["radius"] == 1500.0
    assert parse_plan(next(out.glob("*.plan")).read_text()).fence == doc.fence
    assert doc.fence.polygons[0].inclusion


def test_mission_and_fence_upload_and_read_back_separately_from_a_mavsdk_vehicle():
    mission = sample_mission(12)
    with MavsdkVehicle() as vehicle:
        result = upload_mission(vehicle.connection, mission, options=FAST, vehicle="uav1",
                                fence=fence_items(FENCE))
        assert result.error is None, result.error
        assert result.verified and result.fence_verified and result.fence_items == 8
        # a second connection reads each store on its own: the fence did not replace the
        # mission, and it is the fence sent
        with VehicleSession.open(vehicle.connection, vehicle="check", options=FAST) as s:
            read_mission = s.read_mission()
            s.mission_type = MISSION_TYPE_FENCE
            read_fence = s.read_mission()
        assert [it.command for it in read_mission] == [it.command for it in mission[1:]]
        assert fence_from_items(read_fence) == fence_from_items(fence_items(FENCE))


def test_the_upload_command_sends_the_plans_geofence(planned, capsys):
    _sc, output, out = planned
    uav = output.missions.missions[0].uav_id
    with MavsdkVehicle() as vehicle:
        code = main(["upload", str(out), "--vehicle", f"{uav}={vehicle.connection}",
                     "--timeout", "20"])
        printed = capsys.readouterr().out
        assert code == 0, printed
        fence = read_plan(out / f"{uav}.plan").fence
        n = len(fence_items(fence))
        assert f"fence {n} items verified" in printed
        with VehicleSession.open(vehicle.connection, vehicle="check", options=FAST) as s:
            s.mission_type = MISSION_TYPE_FENCE
            assert fence_from_items(s.read_mission()) == fence_from_items(fence_items(fence))
        # --no-fence: the mission only
        code = main(["upload", str(out), "--vehicle", f"{uav}={vehicle.connection}",
                     "--timeout", "20", "--no-fence"])
        assert code == 0 and "fence" not in capsys.readouterr().out
