"""The operator page in a real browser: Debian's Chromium driven by Playwright against
the service under uvicorn on 127.0.0.1, with the real pipeline and a real MAVLink peer
(MAVSDK's MissionRawServer) to upload to.

The browser is found through GCS_PLANNER_CHROMIUM (default /usr/bin/chromium); without
it, or without Playwright, these tests skip with the reason. Playwright's own browser
download is never used. Screenshots go to out/browser/ (git-ignored). Any console
error fails a test (the one 422 a test provokes on purpose is the only exception).
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import httpx
import pytest

from api.app import create_app
from api.settings import Settings
from tests.api.conftest import ROOT, TOKEN, LiveServer, small_case1, submit, wait_for
from tests.mission_export.mavsdk_vehicle import MavsdkVehicle

pytestmark = [pytest.mark.browser, pytest.mark.timeout(120)]

CHROMIUM = Path(os.environ.get("GCS_PLANNER_CHROMIUM", "/usr/bin/chromium"))
ARTIFACTS = ROOT / "out" / "browser"
# This machine's network is closed: Chromium's background connections (updates, sync,
# QUIC probes) would only fail and log; the GPU is absent (WebGL runs in software).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
WAIT_MS = 60_000

sync_api = pytest.importorskip("playwright.sync_api",
                               reason="Playwright for Python is not installed (test extra)")
if not (CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)):
    pytest.skip(f"no Chromium at {CHROMIUM} (set GCS_PLANNER_CHROMIUM, or apt-get install"
                " chromium)", allow_module_level=True)


@pytest.fixture(scope="module")
def vehicle():
    with MavsdkVehicle() as v:
        yield v


@pytest.fixture(scope="module")
def server(tmp_path_factory, vehicle):
    # "sitl2" answers nothing (a closed port): its upload must fail in words
    settings = Settings(database=tmp_path_factory.mktemp("db") / "jobs.sqlite3", workers=1,
                        queue_size=4, token=TOKEN, upload_timeout_s=4.0,
                        vehicles={"sitl1": vehicle.connection, "sitl2": "udpout:127.0.0.1:9"})
    with LiveServer(create_app(settings)) as live:
        # a running service has its workers started: warm them before anything is timed
        with httpx.Client(base_url=live.url, timeout=30) as client:
            wait_for(client, submit(client, small_case1(iterations=2)), {"done"})
        yield live


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")  # empty user-data-dir
    with sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 800}, accept_downloads=True)
        try:
            yield context
        finally:
            context.close()


class Console:
    """Console errors and uncaught exceptions of a page."""

    def __init__(self, page) -> None:
        self.errors: list[str] = []
        self.allowed: list[re.Pattern] = []
        page.on("console", self._message)
        page.on("pageerror", lambda exc: self.errors.append(f"uncaught: {exc}"))

    def _message(self, msg) -> None:
        if msg.type == "error":
            text = f"{msg.text} ({msg.location.get('url', '')})"
            if not any(p.search(text) for p in self.allowed):
                self.errors.append(text)

    def check(self) -> None:
        assert not self.errors, "console errors:\n" + "\n".join(self.errors)


@pytest.fixture
def page(browser, server):
    page = browser.new_page()
    console = Console(page)
    page.console = console
    yield page
    page.close()
    console.check()


def shot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def open_page(page, server) -> None:
    page.goto(server.url + "/")
    page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)


def load_case1(page) -> None:
    page.select_option("#bundled", "paper-case1")
    page.click("#load-bundled")
    page.wait_for_selector(".terrain-canvas", timeout=WAIT_MS)
    page.wait_for_selector('.leaflet-marker-icon[title="uav3 target"]', timeout=WAIT_MS)


def plan(page) -> str:
    page.click("#tab-run")
    page.click("#run")
    page.wait_for_selector("#uav-table tbody tr", timeout=WAIT_MS)
    return re.fullmatch(r"#plan=([0-9a-f]{32})", page.evaluate("location.hash")).group(1)


def test_case1_plan_inspect_download_upload_and_history(page, server, tmp_path, capsys):
    from pymavlink import mavwp

    t0 = time.perf_counter()
    open_page(page, server)
    t_ready = time.perf_counter()
    load_case1(page)
    t_loaded = time.perf_counter()
    job = plan(page)
    page.wait_for_function("document.querySelectorAll('path.uav-path').length === 3",
                           timeout=WAIT_MS)
    t_paths = time.perf_counter()
    with httpx.Client(base_url=server.url, timeout=30) as client:
        body = client.get(f"/plan/{job}").json()
    with capsys.disabled():  # figures to report, not limits to assert
        print(f"\n[browser] open page -> Case 1 planned, 3 paths on screen: {t_paths - t0:.2f} s"
              f" (page ready {t_ready - t0:.2f} s, Case 1 on the map {t_loaded - t_ready:.2f} s,"
              f" plan and paths {t_paths - t_loaded:.2f} s, of which the worker ran"
              f" {body['finished_at'] - body['started_at']:.2f} s)")
    shot(page, "case1-result")

    # the table against the service's own answer
    with httpx.Client(base_url=server.url, timeout=30) as client:
        result = client.get(f"/plan/{job}").json()["result"]
    rows = page.locator("#uav-table tbody tr:not(.faults)")
    assert rows.count() == 3
    for k, uav in enumerate(result["uavs"]):
        cells = [c.strip() for c in rows.nth(k).locator("th, td").all_inner_texts()]
        assert cells[0] == uav["id"]
        assert float(cells[1]) == pytest.approx(uav["length_m"] / 1000, abs=0.01)
        assert float(cells[3]) == pytest.approx(uav["speed_mps"], abs=0.01)
        assert float(cells[4]) == pytest.approx(uav["arrival_s"], abs=0.1)
        clearance = result["verification"]["uavs"][k]["min_clearance_m"]
        assert float(cells[5]) == pytest.approx(clearance, abs=0.1)
    feasible = result["verification"]["feasible"]
    assert ("Feasible" if feasible else "Not feasible") in page.inner_text("#feasibility")
    assert f"{result['arrival_time_s']:.1f} s" in page.inner_text("#fleet-summary")

    # a .waypoints download that pymavlink's own loader reads
    with page.expect_download() as info:
        page.click('#downloads a[href$="/missions/uav1.waypoints"]')
    saved = tmp_path / "uav1.waypoints"
    info.value.save_as(str(saved))
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(saved))
    assert count == loader.count() and count >= 5
    home = loader.wp(0)  # the start, 3 km from Case 1's origin (Canberra)
    assert home.x == pytest.approx(-35.36, abs=0.1) and home.y == pytest.approx(149.16, abs=0.1)

    # lat/lon under the cursor
    box = page.locator("#map").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    cursor = page.inner_text("#cursor")
    assert re.search(r"\d+\.\d{6}° S, \d+\.\d{6}° E · x [\d.]+ km, y [\d.]+ km · terrain", cursor)

    # the 3-D view and the convergence curves (Plotly, loaded on demand)
    page.click("#tab-3d")
    page.wait_for_selector("#plot3d .gl-container canvas, #plot3d p", timeout=WAIT_MS)
    shot(page, "case1-3d")
    page.click("#tab-conv")
    page.wait_for_function(
        "document.querySelectorAll('#conv-uav .scatterlayer .trace').length === 3",
        timeout=WAIT_MS)
    shot(page, "case1-convergence")
    page.click("#tab-map")

    # upload: uav1 to the MAVSDK vehicle (verified), uav2 to a silent one (fails in words)
    page.click("#tab-upload")
    page.fill("#token", TOKEN)
    page.select_option('select[data-uav="uav1"]', "sitl1")
    page.select_option('select[data-uav="uav2"]', "sitl2")
    page.select_option('select[data-uav="uav3"]', "")
    page.click("#upload")
    first = page.locator("#upload-table tbody tr").nth(0).locator(".upload-result")
    second = page.locator("#upload-table tbody tr").nth(1).locator(".upload-result")
    page.wait_for_function("document.querySelectorAll('#upload-table .upload-result.feasible,"
                           " #upload-table .upload-result.error').length === 2",
                           timeout=WAIT_MS)
    assert first.inner_text().startswith("Verified"), first.inner_text()
    assert second.inner_text().startswith(
        "Failed while waiting for the vehicle's heartbeat: the vehicle sent no heartbeat"), \
        second.inner_text()
    assert "token" not in page.evaluate("location.href") and TOKEN not in page.evaluate(
        "location.href + JSON.stringify(localStorage) + JSON.stringify(sessionStorage)")
    shot(page, "case1-upload")

    # history: the job is listed; delete it
    page.click("#tab-history")
    row = page.locator(f'#history tr[data-job="{job}"]')
    row.wait_for(timeout=WAIT_MS)
    assert row.locator("td").nth(2).inner_text() == "done"
    page.once("dialog", lambda dialog: dialog.accept())
    row.locator("button.delete").click()
    row.wait_for(state="detached", timeout=WAIT_MS)
    with httpx.Client(base_url=server.url, timeout=30) as client:
        assert client.get(f"/plan/{job}").status_code == 404


def test_a_422_is_shown_next_to_its_field(page, server):
    open_page(page, server)
    load_case1(page)
    page.fill('[data-path="fleet.1.speed_mps.0"]', "70")
    page.dispatch_event('[data-path="fleet.1.speed_mps.0"]', "change")
    # the browser logs the refused request itself: that one line is expected
    page.console.allowed.append(re.compile(r"status of 422 .*/plan"))
    page.click("#tab-run")
    page.click("#run")
    slot = page.locator('[data-error-for="fleet.1"]')
    slot.wait_for(timeout=WAIT_MS)
    page.wait_for_function("document.querySelector('[data-error-for=\"fleet.1\"]').textContent"
                           ".length > 0", timeout=WAIT_MS)
    assert re.search(r"speed_mps: vmin 70(\.0)? m/s is greater than vmax 60", slot.inner_text())
    assert page.get_attribute('[data-path="fleet.1.speed_mps.0"]', "aria-invalid") == "true"
    assert page.locator("#pane-scenario").is_visible()  # switched to where the field is
    assert page.locator("#run-errors").inner_text().startswith("The input is invalid")
    shot(page, "error-422")


def test_a_json_file_with_a_geodetic_start_loads_as_local(page, server, tmp_path):
    scenario = json.loads((ROOT / "scenarios" / "paper-case1.json").read_text())
    scenario["name"] = "from-a-file"
    origin = scenario["origin"]
    scenario["fleet"][0]["start"] = {"lat_deg": origin["lat_deg"], "lon_deg": origin["lon_deg"],
                                     "alt_m": 0, "alt_ref": "agl"}
    # airspace, drawn on the map: a no-fly polygon (lon, lat) and a threat cylinder
    scenario["no_fly"] = {"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {"name": "range", "ceiling_m": 900},
        "geometry": {"type": "Polygon", "coordinates": [[
            [149.60, -35.00], [149.65, -35.00], [149.65, -34.95], [149.60, -34.95],
            [149.60, -35.00]]]}}]}
    scenario["threats"] = [{"center": {"lat_deg": -35.2, "lon_deg": 149.3}, "radius_m": 2000,
                            "height_m": 1000}]
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(scenario))
    open_page(page, server)
    page.set_input_files("#scenario-file", str(path))
    page.wait_for_selector('.leaflet-marker-icon[title="uav1 start"]', timeout=WAIT_MS)
    assert page.input_value("#sc-name") == "from-a-file"
    assert page.locator("path.no-fly").count() == 1 and page.locator("path.threat").count() == 1
    # the service made the lat/lon start local: the origin is (0, 0)
    assert abs(float(page.input_value('[data-path="fleet.0.start.0"]'))) < 1e-3
    assert abs(float(page.input_value('[data-path="fleet.0.start.1"]'))) < 1e-3
    # not JSON: said in words, nothing else changes
    bad = tmp_path / "bad.json"
    bad.write_text("{ nope")
    page.set_input_files("#scenario-file", str(bad))
    page.wait_for_function("document.querySelector('#scenario-error').textContent"
                           ".includes('bad.json is not JSON')", timeout=WAIT_MS)
    assert page.input_value("#sc-name") == "from-a-file"


def test_drag_a_start_edits_the_table_and_keys_move_between_tabs(page, server):
    open_page(page, server)
    load_case1(page)
    before = float(page.input_value('[data-path="fleet.0.start.0"]'))
    marker = page.locator('.leaflet-marker-icon[title="uav1 start"]').bounding_box()
    x, y = marker["x"] + marker["width"] / 2, marker["y"] + marker["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 6):
        page.mouse.move(x + 20 * k, y - 10 * k)
    page.mouse.up()
    page.wait_for_function(f"Number(document.querySelector('[data-path=\"fleet.0.start.0\"]')"
                           f".value) > {before + 1}", timeout=WAIT_MS)
    # by keyboard: a focused target moves by 1 % of the bounds per arrow key
    target_y = float(page.input_value('[data-path="fleet.2.target.1"]'))
    page.focus('.leaflet-marker-icon[title="uav3 target"]')
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowDown")  # the marker keeps the focus after the first move
    assert float(page.input_value('[data-path="fleet.2.target.1"]')) == pytest.approx(
        target_y - 2, abs=0.01)
    # add and remove a UAV
    page.click("#add-uav")
    assert page.locator("#fleet tbody tr:not(.err-row)").count() == 4
    page.wait_for_selector('.leaflet-marker-icon[title="uav4 start"]')
    page.click('button[aria-label="remove UAV 4"]')
    assert page.locator("#fleet tbody tr:not(.err-row)").count() == 3
    # the step tabs by keyboard
    page.focus("#tab-scenario")
    page.keyboard.press("ArrowRight")
    assert page.get_attribute("#tab-run", "aria-selected") == "true"
    assert page.evaluate("document.activeElement.id") == "tab-run"
    page.keyboard.press("End")
    assert page.locator("#pane-history").is_visible()


def test_readable_at_tablet_width(page, server):
    page.set_viewport_size({"width": 820, "height": 1180})
    open_page(page, server)
    load_case1(page)
    panel = page.locator("#panel").bounding_box()
    view = page.locator("#map").bounding_box()
    assert panel["width"] >= 780 and view["width"] >= 780  # stacked, not squeezed
    assert view["height"] >= 300
    overflow = page.evaluate("document.documentElement.scrollWidth > window.innerWidth + 1")
    assert not overflow, "the page scrolls sideways at tablet width"
    shot(page, "tablet")



def test_cancel_a_running_plan_and_reopen_a_finished_one(page, server, capsys):
    open_page(page, server)
    load_case1(page)
    page.click("#tab-run")
    page.fill("#iterations", "5000")  # long enough to be cancelled while it runs
    page.click("#run")
    page.wait_for_function("/^Running: iteration [1-9]/.test("
                           "document.querySelector('#run-status').textContent)", timeout=WAIT_MS)
    assert page.is_enabled("#cancel") and not page.is_enabled("#run")
    page.click("#cancel")
    page.wait_for_function("document.querySelector('#run-status').textContent"
                           ".startsWith('Cancelled: stopped')", timeout=WAIT_MS)
    assert page.is_enabled("#run") and not page.is_enabled("#cancel")

    # a finished job opened by its address: its paths and table without planning again
    with httpx.Client(base_url=server.url, timeout=30) as client:
        job = submit(client, small_case1())
        wait_for(client, job, {"done"})
    page.goto("about:blank")  # a fresh load, not a hash change in the same page
    t0 = time.perf_counter()
    page.goto(f"{server.url}/#plan={job}")
    page.wait_for_function("document.querySelectorAll('path.uav-path').length === 3",
                           timeout=WAIT_MS)
    seconds = time.perf_counter() - t0
    with capsys.disabled():
        print(f"\n[browser] open page at #plan=<done job> -> 3 paths on screen: {seconds:.2f} s")
    assert page.locator("#uav-table tbody tr:not(.faults)").count() == 3
    assert page.input_value('[data-path="fleet.2.id"]') == "uav3"  # its scenario, editable


@pytest.fixture
def tiled_server(tmp_path):
    # a "tile server" on the service itself: any PNG it serves will do for the wiring
    settings = Settings(database=tmp_path / "jobs.sqlite3", workers=1, queue_size=2,
                        tile_url="/static/vendor/leaflet/images/layers.png?z={z}&x={x}&y={y}",
                        tile_attribution="test tiles")
    with LiveServer(create_app(settings)) as live:
        yield live


def test_a_configured_tile_layer_is_drawn_under_the_relief(page, tiled_server):
    open_page(page, tiled_server)
    load_case1(page)
    page.wait_for_selector("img.leaflet-tile-loaded", timeout=WAIT_MS)
    # every tile answered (none left loading when the page closes)
    page.wait_for_function("[...document.querySelectorAll('img.leaflet-tile')]"
                           ".every((img) => img.complete)", timeout=WAIT_MS)
    assert "test tiles" in page.inner_text(".leaflet-control-attribution")
    opacity = page.evaluate("getComputedStyle(document.querySelector('.terrain-canvas')).opacity")
    assert float(opacity) < 1  # the relief lets the tiles show through
