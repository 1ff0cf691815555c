"""The JSON the operator page draws from, plot.png on demand, history deletion and the
page's own files, over real HTTP with the real pipeline."""

from __future__ import annotations

import json
import re
import tomllib
from fnmatch import fnmatch

import httpx
import numpy as np
import pytest

from api.app import create_app
from api.settings import Settings
from api.store import JobStore
from gcs_planner.scenario import parse_scenario
from gcs_planner.terrain import terrain_for
from tests.api.conftest import (
    CASE1,
    ROOT,
    TOKEN,
    LiveServer,
    fake_scenario,
    small_case1,
    submit,
    wait_for,
)
from tests.api.fake_jobs import fake_plan_job

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings = Settings(database=tmp_path_factory.mktemp("db") / "jobs.sqlite3", workers=1,
                        queue_size=4, token=TOKEN,
                        vehicles={"sitl1": "udpin:127.0.0.1:9", "bench2": "udpout:127.0.0.1:9"},
                        tile_url="/tiles/{z}/{x}/{y}.png", tile_attribution="site tiles")
    with LiveServer(create_app(settings)) as live:
        yield live


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.url, timeout=30) as c:
        yield c


@pytest.fixture(scope="module")
def planned(client):
    """A real (small) Case 1 plan: (job id, scenario submitted)."""
    scenario = small_case1()
    job = submit(client, scenario)
    body = wait_for(client, job, {"done", "failed"})
    assert body["status"] == "done", body["error"]
    return job, scenario


def test_page_and_its_files_are_served(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    assert '<script type="module" src="/static/js/main.js">' in html
    # every file the page names is served, and nothing comes from another host
    for ref in re.findall(r'(?:src|href)="([^"#]+)"', html):
        if ref.startswith("data:"):
            continue
        assert ref.startswith("/static/"), ref
        assert client.get(ref).status_code == 200, ref
    js = client.get("/static/js/main.js")
    assert js.headers["content-type"].startswith(("text/javascript", "application/javascript"))
    for module in re.findall(r'from "\./([a-z_0-9]+\.js)"', js.text):
        assert client.get(f"/static/js/{module}").status_code == 200, module
    assert client.get("/static/vendor/plotly/plotly-gl3d.min.js").status_code == 200
    assert client.get("/static/../api/app.py").status_code == 404


def test_no_page_file_loads_from_another_host():
    static = ROOT / "api" / "static"
    for path in [*static.glob("*.html"), *static.glob("js/*.js"), *static.glob("css/*.css")]:
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"""(src|href)=["']https?://""", text), path
        assert not re.search(r"""(import|fetch)\s*\(?\s*["']https?://""", text), path


def test_vendored_libraries_carry_their_licences():
    vendor = ROOT / "api" / "static" / "vendor"
    readme = (vendor / "README.md").read_text(encoding="utf-8")
    for name, licence in (("leaflet", "LICENSE"), ("plotly", "LICENSE"),
                          ("geographiclib", "LICENSE.txt")):
        assert (vendor / name / licence).stat().st_size > 500, name
        assert f"`{name}/`" in readme
    # pinned: the table names an exact version for each
    assert re.search(r"\| `leaflet` \| 1\.9\.4 \|", readme)


def test_every_page_file_is_package_data():
    """The wheel must carry the page: every file under api/static matches a glob of
    [tool.setuptools.package-data] (relative to the api package)."""
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["api"]
    api = ROOT / "api"
    files = [p for p in (api / "static").rglob("*") if p.is_file()]
    assert files
    for p in files:
        rel = p.relative_to(api).as_posix()
        assert any(fnmatch(rel, g) and rel.count("/") == g.count("/") for g in globs), rel


def test_config_names_vehicles_but_never_their_connections(client):
    body = client.get("/config").json()
    assert body["vehicles"] == ["bench2", "sitl1"]
    assert body["uploads_enabled"] is True
    assert body["tile_url"] == "/tiles/{z}/{x}/{y}.png"
    assert body["tile_attribution"] == "site tiles"
    assert "mp-cgwo" in body["algorithms"] and body["max_wait_s"] == 60
    assert "udpin" not in json.dumps(body) and TOKEN not in json.dumps(body)


@pytest.mark.parametrize("url, reason", [
    ("https://tiles.example/{z}/{x}.png", "missing {y}"),
    ("javascript:alert(1)/{z}/{x}/{y}", "must start with"),
])
def test_tile_url_setting_is_checked(tmp_path, url, reason):
    with pytest.raises(ValueError, match=re.escape(reason)):
        Settings(database=tmp_path / "x.sqlite3", tile_url=url)


def test_terrain_grid_is_the_scenarios_terrain_model(client):
    r = client.post("/terrain/grid", params={"n": 11}, json=CASE1)
    assert r.status_code == 200, r.text
    grid = r.json()
    assert grid["x_km"][0] == 0 and grid["x_km"][-1] == 100 and len(grid["y_km"]) == 11
    z = np.array(grid["z_m"])
    assert z.shape == (11, 11)
    scenario = parse_scenario(CASE1)
    xx, yy = np.meshgrid(grid["x_km"], grid["y_km"])  # rows south to north
    np.testing.assert_allclose(z, terrain_for(scenario).height(xx, yy), atol=0.01)
    assert grid["z_max_m"] == pytest.approx(z.max(), abs=0.01)
    # the highest node is next to Table 1's 300 m peak at (50, 45)
    j, i = np.unravel_index(z.argmax(), z.shape)
    assert grid["x_km"][i] == 50 and grid["y_km"][j] in (40, 50)


def test_terrain_of_an_invalid_scenario_is_422_naming_the_field(client):
    bad = json.loads(json.dumps(CASE1))
    bad["bounds"]["x_km"] = [100, 0]
    r = client.post("/terrain/grid", json=bad)
    assert r.status_code == 422
    assert any(line.startswith("bounds: x_km") for line in r.json()["errors"]), r.json()
    for n in (1, 10_000):
        r = client.post("/terrain/grid", params={"n": n}, json=CASE1)
        assert r.status_code == 422 and r.json()["errors"][0].startswith("query.n"), r.text


def test_job_terrain_scenario_and_paths(client, planned):
    job, scenario = planned
    assert client.get(f"/plan/{job}/scenario").json() == parse_scenario(scenario).model_dump(
        mode="json")
    assert client.get(f"/plan/{job}/terrain", params={"n": 9}).json() == client.post(
        "/terrain/grid", params={"n": 9}, json=scenario).json()
    paths = client.get(f"/plan/{job}/paths").json()
    result = client.get(f"/plan/{job}").json()["result"]
    plan_json = client.get(f"/plan/{job}/plan.json").json()
    assert paths["origin"] == scenario["origin"]
    assert [u["id"] for u in paths["uavs"]] == ["uav1", "uav2", "uav3"]
    for uav, planned_uav, given, mission in zip(paths["uavs"], result["uavs"], scenario["fleet"],
                                                plan_json["missions"]["uavs"], strict=True):
        assert uav["waypoints_km"] == planned_uav["waypoints_km"]
        assert uav["mission"] == mission  # loiter (holds), speed, items of the export
        track = np.array(uav["track_km"])
        # the flown track (of the exported items, so through their lat/lon: to a metre):
        # from the start (on the ground) to the target, takeoff climb included, timed
        np.testing.assert_allclose(track[0][:2], given["start"][:2], atol=1e-3)
        np.testing.assert_allclose(track[-1][:2], given["target"][:2], atol=1e-3)
        assert len(uav["times_s"]) == len(track) and np.all(np.diff(uav["times_s"]) >= 0)
        flown_m = np.sum(np.hypot(np.linalg.norm(np.diff(track[:, :2], axis=0), axis=1) * 1000,
                                  np.diff(track[:, 2])))
        assert flown_m == pytest.approx(mission["length_m"], rel=1e-3)


def test_plot_is_drawn_on_first_request_and_then_stored(client, server, planned):
    job, _ = planned
    store = JobStore(server.app.state.settings.database)
    try:
        assert "plot.png" not in store.file_names(job), "the worker must not draw the plot"
        assert "tracks.json" in store.file_names(job)
        first = client.get(f"/plan/{job}/plot.png")
        assert first.status_code == 200 and first.headers["content-type"] == "image/png"
        assert first.content.startswith(b"\x89PNG")
        assert store.file(job, "plot.png").data == first.content
        assert client.get(f"/plan/{job}/plot.png").content == first.content
    finally:
        store.close()


def _events(client: httpx.Client, job: str) -> list[tuple[str, dict]]:
    out = []
    with client.stream("GET", f"/plan/{job}/events", timeout=60) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        name = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                out.append((name, json.loads(line[6:])))
                if name == "end":
                    break
    return out


def test_events_stream_progress_then_the_end(client):
    job = submit(client, small_case1(iterations=60))
    events = _events(client, job)
    names = [n for n, _ in events]
    assert names[-1] == "end" and events[-1][1]["status"] == "done"
    progress = [d for n, d in events if n == "progress"]
    assert progress and progress[-1]["iteration"] == 60 and progress[-1]["status"] == "done"
    iterations = [d["iteration"] for d in progress]
    assert iterations == sorted(iterations)
    # a finished job answers at once with its final state
    assert _events(client, job)[-1] == ("end", {"status": "done", "error": None})
    assert client.get("/plan/0123/events").status_code == 404


def test_history_delete_removes_a_finished_job_and_its_files(client, server, planned):
    job = submit(client, small_case1())
    wait_for(client, job, {"done"})
    r = client.delete(f"/plan/{job}", params={"purge": "true"})
    assert r.status_code == 200, r.text
    assert r.json()["outcome"].startswith("deleted with its")
    assert client.get(f"/plan/{job}").status_code == 404
    assert client.get(f"/plan/{job}/missions/uav1.waypoints").status_code == 404
    assert job not in [j["id"] for j in client.get("/plan").json()["data"]]
    store = JobStore(server.app.state.settings.database)
    try:
        assert store.file_names(job) == []
    finally:
        store.close()
    assert client.delete(f"/plan/{job}", params={"purge": "true"}).status_code == 404
    # the other job is untouched
    assert client.get(f"/plan/{planned[0]}").json()["status"] == "done"


def test_history_delete_of_a_running_job_is_409_until_cancelled(tmp_path):
    settings = Settings(database=tmp_path / "jobs.sqlite3", workers=1, queue_size=2)
    with LiveServer(create_app(settings, job_fn=fake_plan_job)) as live, \
            httpx.Client(base_url=live.url, timeout=30) as c:
        job = submit(c, fake_scenario("fake-slow", iterations=400))
        wait_for(c, job, {"running"})
        r = c.delete(f"/plan/{job}", params={"purge": "true"})
        assert r.status_code == 409 and "cancel it before deleting" in r.json()["detail"]
        assert c.delete(f"/plan/{job}").json()["status"] == "cancelled"
        assert c.delete(f"/plan/{job}", params={"purge": "true"}).status_code == 200
        assert c.get(f"/plan/{job}").status_code == 404


def test_validate_gives_the_scenario_the_service_plans(client):
    r = client.post("/scenarios/validate", json=CASE1)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body == parse_scenario(CASE1).model_dump(mode="json")
    assert body["limits"] and body["mission"]["vehicle_type"] == "fixed_wing"  # defaults
    bad = json.loads(json.dumps(CASE1))
    bad["fleet"][0]["speed_mps"] = [60, 40]
    r = client.post("/scenarios/validate", json=bad)
    assert r.status_code == 422
    assert r.json()["errors"] == ["fleet.0.speed_mps: vmin 60.0 m/s is greater than vmax 40.0 m/s"]
    # a geodetic start comes back local (what the page's table edits)
    geo = json.loads(json.dumps(CASE1))
    geo["fleet"][0]["start"] = {"lat_deg": CASE1["origin"]["lat_deg"],
                                "lon_deg": CASE1["origin"]["lon_deg"], "alt_m": 0,
                                "alt_ref": "agl"}
    r = client.post("/scenarios/validate", json=geo)
    assert r.status_code == 200, r.text
    start = r.json()["fleet"][0]["start"]
    assert len(start) == 3 and abs(start[0]) < 1e-6 and abs(start[1]) < 1e-6


def test_terrain_grid_of_a_dem_scenario_is_the_dems():
    """The page's relief comes from whatever terrain the scenario has: a DEM too."""
    from api.routes.page import terrain_grid
    from gcs_planner.scenario import load_scenario

    scenario = load_scenario(ROOT / "scenarios" / "fort-worth-dem.json")
    grid = terrain_grid(scenario, 9)
    xx, yy = np.meshgrid(grid.x_km, grid.y_km)
    np.testing.assert_allclose(grid.z_m, terrain_for(scenario).height(xx, yy), atol=0.01)
    assert grid.z_max_m - grid.z_min_m > 5  # real relief, not a flat stand-in
