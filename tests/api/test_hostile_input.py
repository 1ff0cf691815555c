"""Hostile input over real HTTP: path traversal in every file route, oversized bodies
and arrays, deep JSON, integers past 64 bits and non-finite numbers in every query
parameter of the OpenAPI schema, unicode ids, the upload token (constant-time
comparison, never logged, never echoed) and vehicles only from the server's list.
Every answer is a 4xx Problem naming the field, never a 500, and nothing stored
changes."""

from __future__ import annotations

import copy
import hmac
import json
import logging

import httpx
import pytest

from api.app import create_app
from api.settings import Settings
from gcs_planner.scenario import MAX_FLEET
from tests.api.conftest import CASE1, TOKEN, LiveServer, fake_scenario, submit, wait_for
from tests.api.fake_jobs import fake_plan_job

MAX_BODY = 4_000_000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    settings = Settings(database=tmp_path_factory.mktemp("db") / "jobs.sqlite3", workers=1,
                        queue_size=4, max_body_bytes=MAX_BODY, token=TOKEN,
                        vehicles={"sitl1": "udpin:127.0.0.1:9"})
    with LiveServer(create_app(settings, job_fn=fake_plan_job)) as live:
        yield live


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.url, timeout=60) as c:
        yield c


@pytest.fixture(scope="module")
def done_job(client):
    job = submit(client, fake_scenario("fake-slow", iterations=2))
    wait_for(client, job, {"done"})
    return job


def problem(r: httpx.Response, *codes: int) -> dict:
    assert r.status_code in codes, (r.status_code, r.text[:500])
    body = r.json()
    assert set(body) == {"detail", "errors"}, body
    return body


# -- path traversal ------------------------------------------------------------------
TRAVERSALS = [
    "../../../../etc/passwd", "..%2f..%2f..%2fetc%2fpasswd", "%2e%2e%2f%2e%2e%2fetc%2fpasswd",
    "..%252f..%252fetc%252fpasswd", "....//....//etc/passwd", "..\\..\\etc\\passwd",
    "%00", "uav1.waypoints%00.png", "/etc/passwd", "%2fetc%2fpasswd", "uav1%2f..%2fuav2.plan",
]


@pytest.mark.parametrize("evil", TRAVERSALS)
def test_path_traversal_in_file_routes_never_escapes(client, done_job, evil):
    secret = "root:"
    for url in [f"/plan/{done_job}/missions/{evil}", f"/plan/{evil}/missions/uav1.waypoints",
                f"/plan/{evil}/plot.png", f"/plan/{evil}", f"/scenarios/{evil}",
                f"/static/{evil}", f"/plan/{done_job}/missions/{evil}.waypoints"]:
        r = client.get(url)
        assert r.status_code in (400, 404, 405, 422), (url, r.status_code, r.text[:200])
        assert secret not in r.text and "[tool.ruff]" not in r.text, url


def test_static_files_are_only_the_packaged_ones(client):
    for url in ["/static/../app.py", "/static/..%2fapp.py", "/static/%2e%2e/settings.py",
                "/static/../../pyproject.toml"]:
        r = client.get(url)
        assert r.status_code == 404, (url, r.status_code)
        assert "import" not in r.text


# -- oversized bodies and arrays -------------------------------------------------------
def uav(i: int) -> dict:
    return {"id": f"u{i}", "start": [3, 3, 0], "target": [95, 10, 70],
            "speed_mps": [40, 60], "safe_height_m": 30}


def test_a_10000_uav_fleet_is_refused_naming_the_cap(client):
    scenario = copy.deepcopy(CASE1)
    scenario["fleet"] = [uav(i) for i in range(10_000)]
    assert len(json.dumps(scenario)) < MAX_BODY
    body = problem(client.post("/plan", json=scenario), 422)
    assert any(line.startswith("fleet:") and str(MAX_FLEET) in line for line in body["errors"])
    assert len(body["errors"]) <= 5  # one line about the size, not one per UAV


def test_a_million_waypoints_is_refused(client):
    scenario = copy.deepcopy(CASE1)
    scenario["planner"]["waypoints"] = 10**6
    body = problem(client.post("/plan", json=scenario), 422)
    assert any(line.startswith("planner.waypoints:") for line in body["errors"]), body


def test_a_million_element_array_in_a_point_is_refused(client):
    scenario = copy.deepcopy(CASE1)
    scenario["fleet"][0]["start"] = [1.0] * 1_000_000  # ~4 MB: over the body limit
    problem(client.post("/plan", json=scenario), 413)
    scenario["fleet"][0]["start"] = [1.0] * 300_000  # under it: the schema refuses
    body = problem(client.post("/plan", json=scenario), 422)
    assert any(line.startswith("fleet.0.start") for line in body["errors"]), body
    assert len(body["errors"]) <= 5


@pytest.mark.parametrize("depth", [200, 5_000, 200_000])
def test_deep_json_is_a_clear_4xx(client, depth):
    nested = "[" * depth + "]" * depth
    body = f'{{"version": 1, "name": "deep", "fleet": {nested}}}'
    problem(client.post("/plan", content=body, headers={"Content-Type": "application/json"}),
            400, 413, 422)


def test_a_body_just_over_the_limit_is_413_before_it_is_read(client):
    r = client.post("/plan", content=b"{" + b" " * MAX_BODY + b"}",
                    headers={"Content-Type": "application/json"})
    problem(r, 413)


# -- query parameters: every one in the schema -----------------------------------------
HOSTILE_VALUES = [str(2**64), str(-(2**64)), str(2**63), "1" + "0" * 30, "9" * 5000,
                  "nan", "NaN", "inf", "-inf", "Infinity", "1e309", "-1e309", "0x10", "1_000",
                  "\u0661\u0662", "１２", "", " 1", "1e400"]


def query_parameters(client) -> list[tuple[str, str, str]]:
    """(method, path, name) of every query parameter the OpenAPI schema declares."""
    schema = client.get("/openapi.json").json()
    found = []
    for path, ops in schema["paths"].items():
        for method, op in ops.items():
            for param in op.get("parameters", []):
                if param["in"] == "query":
                    found.append((method, path, param["name"]))
    return found


def test_every_query_parameter_refuses_huge_and_non_finite_numbers(client, done_job):
    params = query_parameters(client)
    assert {name for _m, _p, name in params} >= {"seed", "limit", "offset", "wait_s",
                                                 "status", "algorithm"}
    for method, path, name in params:
        url = path.replace("{job_id}", done_job)
        for value in HOSTILE_VALUES:
            if method == "post":
                r = client.post(url, params={name: value}, json=fake_scenario("fake-slow", 2))
            else:
                r = client.request(method.upper(), url, params={name: value})
            assert r.status_code < 500, (method, url, name, value, r.text[:300])
            if r.status_code == 422:
                assert any(f"query.{name}" in line for line in r.json()["errors"]), r.text


def test_huge_seed_in_the_body_is_refused_by_name(client):
    scenario = copy.deepcopy(CASE1)
    for seed in (2**64, -1, 10**400):
        scenario["planner"]["seed"] = seed
        r = client.post("/plan", content=json.dumps(scenario),
                        headers={"Content-Type": "application/json"})
        body = problem(r, 400, 422)
        if r.status_code == 422:
            assert any(line.startswith("planner.seed") for line in body["errors"]), body


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"])
def test_non_finite_numbers_anywhere_in_the_body_are_refused(client, literal):
    for field in ['"alt_amsl_m"', '"safe_height_m"', '"height_m"']:
        text = json.dumps(CASE1)
        key = field + ": "
        at = text.index(key) + len(key)
        end = min(i for i in (text.find(",", at), text.find("}", at)) if i > 0)
        body = text[:at] + literal + text[end:]
        r = client.post("/plan", content=body, headers={"Content-Type": "application/json"})
        problem(r, 400, 422)


# -- unicode ids -------------------------------------------------------------------------
@pytest.mark.parametrize("uav_id", ["ü1", "uav 1", "uav1\n", "uav\u0000", "\u202euav",
                                    "🛩️", "ﾕｱｳﾞ", "a" * 10_000, "../uav1", "uav1/x"])
def test_unicode_and_path_like_uav_ids_are_refused_by_name(client, uav_id):
    scenario = copy.deepcopy(CASE1)
    scenario["fleet"][0]["id"] = uav_id
    body = problem(client.post("/plan", json=scenario), 422)
    assert any(line.startswith("fleet.0.id") for line in body["errors"]), body


@pytest.mark.parametrize("job_id", ["ü", "%F0%9F%9B%A9", "\u202e", "%00", "a" * 5000])
def test_unicode_job_ids_are_404(client, job_id):
    problem(client.get(f"/plan/{job_id}"), 404)
    problem(client.delete(f"/plan/{job_id}"), 404)


def test_unicode_scenario_names_are_refused(client):
    for name in ["ü", "paper-case1%00", "ｐａｐｅｒ-case1", "%2e%2e%2fpyproject"]:
        problem(client.get(f"/scenarios/{name}"), 404, 422)


# -- upload token and vehicles -------------------------------------------------------
def test_token_is_compared_in_constant_time(client, done_job, monkeypatch):
    calls = []
    real = hmac.compare_digest

    def spy(a, b):  # noqa: ANN202
        calls.append((len(a), len(b)))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", spy)
    r = client.post(f"/plan/{done_job}/upload", json={"vehicles": {"uav1": "sitl1"}},
                    headers={"Authorization": "Bearer " + "x" * 40})
    problem(r, 403)
    assert calls, "the token was not compared with hmac.compare_digest"


def test_token_is_never_logged_nor_echoed(client, done_job, caplog):
    wrong = "wrong-token-" + "z" * 30
    caplog.set_level(logging.DEBUG)
    bodies = []
    for token in (wrong, TOKEN):
        r = client.post(f"/plan/{done_job}/upload",
                        json={"vehicles": {"uav1": "not-configured"}},
                        headers={"Authorization": f"Bearer {token}"})
        bodies.append(r.text)
    r = client.post(f"/plan/{done_job}/upload", json={"vehicles": {"uav1": "sitl1"},
                                                      "token": TOKEN},
                    headers={"Authorization": f"Bearer {TOKEN}"})
    bodies.append(r.text)
    for text in [*bodies, caplog.text, client.get("/metrics").text,
                 client.get("/config").text, client.get("/healthz").text]:
        assert TOKEN not in text and wrong not in text
    assert TOKEN not in repr(Settings(token=TOKEN, database=":memory:"))


@pytest.mark.parametrize("vehicles", [
    {"uav1": "udpout:127.0.0.1:14550"}, {"uav1": "tcp:10.0.0.1:5760"}, {"uav1": "/dev/ttyS0"},
    {"uav1": "sitl1 "}, {"uav1": "SITL1"}, {"uav1": "sitl1\u0000"}, {"uav1": ""},
])
def test_vehicles_only_from_the_servers_list(client, done_job, vehicles):
    r = client.post(f"/plan/{done_job}/upload", json={"vehicles": vehicles},
                    headers={"Authorization": f"Bearer {TOKEN}"})
    body = problem(r, 422)
    assert any("vehicles.uav1" in line for line in body["errors"]), body


def test_a_connection_field_in_the_upload_body_is_refused(client, done_job):
    r = client.post(f"/plan/{done_job}/upload",
                    json={"vehicles": {"uav1": "sitl1"},
                          "connections": {"uav1": "udpout:10.0.0.1:14550"}},
                    headers={"Authorization": f"Bearer {TOKEN}"})
    body = problem(r, 422)
    assert any(line.startswith("connections") for line in body["errors"]), body


def test_hostile_input_lost_nothing(client, done_job):
    r = client.get(f"/plan/{done_job}")
    assert r.status_code == 200 and r.json()["status"] == "done"
    assert client.get(f"/plan/{done_job}/missions/uav1.waypoints").status_code == 200
    assert client.get("/healthz").status_code == 200


# -- what the fuzzer found in a long run ---------------------------------------------------
def test_a_result_with_an_infinite_cost_fails_the_job_instead_of_breaking_its_reads():
    # A fuzzed scenario where no candidate had a finite cost was stored as done with
    # the infinities written as null, and every GET /plan/{id} of it then answered 500.
    from api.jobs import NonFiniteResultError, result_json_checked
    from gcs_planner.result import PlanResult
    from tests.api.fake_jobs import fake_plan_result

    good = fake_plan_result(fake_scenario("fake-slow", 2))
    assert PlanResult.model_validate_json(result_json_checked(good)) == good
    bad = good.model_copy(update={"cost": float("inf"), "convergence": [float("inf")] * 3})
    with pytest.raises(NonFiniteResultError, match=r"non-finite values \(cost inf;"
                                                   r" convergence.0, .*, cost\): no path"):
        result_json_checked(bad)
