"""Bad input over real HTTP: every answer is 4xx with the field and the reason, never
500, and nothing stored is lost."""

from __future__ import annotations

import copy
import json

import httpx
import pytest

from api.app import create_app
from api.settings import Settings
from tests.api.conftest import CASE1, TOKEN, LiveServer
from tests.api.fake_jobs import fake_plan_job


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(database=tmp_path_factory.mktemp("db") / "jobs.sqlite3", workers=1,
                        queue_size=4, max_body_bytes=200_000, max_fleet=4, token=TOKEN,
                        vehicles={"sitl1": "udpin:127.0.0.1:14550"})
    with LiveServer(create_app(settings, job_fn=fake_plan_job)) as server:
        with httpx.Client(base_url=server.url, timeout=10) as c:
            yield c


def mutated(path: list, value: object) -> dict:
    scenario = copy.deepcopy(CASE1)
    target = scenario
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return scenario


_DELETE = object()


@pytest.mark.parametrize("path, value, expected", [
    (["fleet", 0, "speed_mps"], [60, 40],
     "fleet.0.speed_mps: vmin 60.0 m/s is greater than vmax 40.0 m/s"),
    (["fleet", 1, "start"], ["3", 3, 0], "fleet.1.start.0: Input should be a valid number"),
    (["fleet", 0, "safe_height_m"], "high", "fleet.0.safe_height_m: Input should be a valid"),
    (["origin", "lat_deg"], 123.0, "origin.lat_deg: Input should be less than or equal to 89"),
    (["planner", "iterations"], 1.5, "planner.iterations: Input should be a valid integer"),
    (["fleet", 0, "colour"], "red", "fleet.0.colour: Extra inputs are not permitted"),
    (["surprise"], 1, "surprise: Extra inputs are not permitted"),
    (["terrain"], _DELETE, "terrain: Field required"),
    (["version"], 2, "version: Input should be 1"),
    (["fleet"], [], "fleet: List should have at least 1 item"),
    (["wind"], {"speed_mps": 5, "from_deg": 400}, "wind.from_deg: Input should be less than"),
    (["wind"], {"speed_mps": 90, "from_deg": 270}, "wind.speed_mps: 90 m/s is above 40 m/s"),
    (["wind"], {"speed_kt": 5, "from_deg": 270}, "wind.speed_kt: Extra inputs"),
])
def test_invalid_scenario_is_422_with_field_and_reason(client, path, value, expected):
    r = client.post("/plan", json=mutated(path, value))
    assert r.status_code == 422, r.text
    body = r.json()
    assert any(line.startswith(expected) for line in body["errors"]), body


def test_fleet_over_the_server_limit_is_422(client):
    scenario = copy.deepcopy(CASE1)
    base = scenario["fleet"][0]
    scenario["fleet"] = [{**base, "id": f"uav{i}", "start": [3, 3 + i, 0]} for i in range(5)]
    r = client.post("/plan", json=scenario)
    assert r.status_code == 422
    assert r.json()["errors"] == [
        "fleet: 5 UAVs; this server plans at most 4 (GCS_PLANNER_MAX_FLEET)"]


def test_huge_fleet_is_refused_without_a_500(client):
    scenario = copy.deepcopy(CASE1)
    scenario["fleet"] = [scenario["fleet"][0]] * 1500  # under the body limit, over any fleet
    r = client.post("/plan", json=scenario)
    assert r.status_code == 422
    assert "fleet: 1500 UAVs; a scenario plans at most 256" in r.json()["errors"][0]


@pytest.mark.parametrize("body, code", [
    (b"{", 400),
    (b'{"version": 1,', 400),
    (b"not json at all", 400),
    (b"[1, 2, 3]", 422),
    (b'"a string"', 422),
    (b"", 422),
    (b"\xff\xfe\x00garbage", 400),
])
def test_malformed_json_is_4xx(client, body, code):
    r = client.post("/plan", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == code, r.text
    assert r.json()["detail"]


def test_absurd_nesting_and_non_finite_numbers_are_4xx(client):
    for body in (b"[" * 50_000 + b"]" * 50_000, b'{"version": 1' + b"1" * 5000 + b"}",
                 json.dumps(CASE1).replace("paper-case1", "caf\u00e9").encode("latin-1")):
        r = client.post("/plan", content=body, headers={"Content-Type": "application/json"})
        assert r.status_code == 400, r.text
        assert r.json()["errors"][0].startswith("body: "), r.json()
    for number in (b"NaN", b"1e999", b"Infinity"):
        body = json.dumps(CASE1).replace('"alt_amsl_m": 584.0', '"alt_amsl_m": X').encode()
        r = client.post("/plan", content=body.replace(b"X", number),
                        headers={"Content-Type": "application/json"})
        assert r.status_code == 422, (number, r.text)
        assert r.json()["errors"][0].startswith("origin.alt_amsl_m:"), r.json()


def test_a_body_that_is_not_json_is_415(client):
    r = client.post("/plan", content=json.dumps(CASE1),
                    headers={"Content-Type": "text/plain"})
    assert r.status_code == 415 and "application/json" in r.json()["detail"]


def test_body_over_the_limit_is_413(client):
    big = json.dumps({**CASE1, "name": "x" * 300_000}).encode()
    r = client.post("/plan", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    assert "GCS_PLANNER_MAX_BODY_BYTES" in r.json()["detail"]


def test_chunked_body_over_the_limit_is_413(client):
    def chunks():
        yield b'{"version": 1, "name": "'
        for _ in range(50):
            yield b"x" * 10_000

    r = client.post("/plan", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413


def test_bad_query_overrides_are_422(client):
    r = client.post("/plan", json=CASE1, params={"algorithm": "simulated-annealing"})
    assert r.status_code == 422 and r.json()["errors"][0].startswith("query.algorithm:")
    r = client.post("/plan", json=CASE1, params={"seed": -1})
    assert r.status_code == 422 and r.json()["errors"][0].startswith("query.seed:")


def test_unknown_job_is_404_everywhere(client):
    for method, path in [("GET", "/plan/nope"), ("DELETE", "/plan/nope"),
                         ("GET", "/plan/nope/plot.png"), ("GET", "/plan/nope/plan.json"),
                         ("GET", "/plan/nope/missions/uav1.waypoints")]:
        r = client.request(method, path)
        assert r.status_code == 404, (method, path, r.text)
        assert "no plan job" in r.json()["detail"]


def test_unknown_uav_and_file_kind_are_404(client, done_job):
    r = client.get(f"/plan/{done_job}/missions/uav9.waypoints")
    assert r.status_code == 404 and "no UAV 'uav9'" in r.json()["detail"]
    r = client.get(f"/plan/{done_job}/missions/uav1.exe")
    assert r.status_code == 404


def test_bad_input_loses_nothing_stored(client, done_job):
    before = client.get(f"/plan/{done_job}").json()
    count = client.get("/plan").json()["count"]
    for body in (b"{", json.dumps(mutated(["fleet", 0, "speed_mps"], [60, 40])).encode()):
        client.post("/plan", content=body, headers={"Content-Type": "application/json"})
    assert client.get(f"/plan/{done_job}").json() == before
    assert client.get("/plan").json()["count"] == count


@pytest.mark.parametrize("name", ["..%2F..%2Fetc%2Fpasswd", "..", "%2e%2e", "a%00b",
                                  "..%5Cwin", ".hidden", "x" * 200])
def test_scenario_name_traversal_is_refused(client, name):
    r = client.get(f"/scenarios/{name}")
    if not r.request.url.path.startswith("/scenarios/"):
        # the client resolved the dot segment ("/scenarios/.." is "/", the operator
        # page): no traversal reached the server
        assert r.headers["content-type"].startswith("text/html")
        return
    assert r.status_code in (404, 422), (name, r.status_code, r.text)


def test_list_filter_validated(client):
    assert client.get("/plan", params={"status": "bogus"}).status_code == 422
    assert client.get("/plan", params={"limit": 0}).status_code == 422
