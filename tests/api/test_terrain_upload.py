"""POST /terrain (alias /terrain/dem): a DEM uploaded once (size-limited, validated,
stored by its hash) and planned over by id, through the real HTTP stack and the worker pool."""

from __future__ import annotations

import json
from pathlib import Path

import httpx

from tests.api.conftest import submit, wait_for

ROOT = Path(__file__).resolve().parents[2]
DEM = ROOT / "scenarios" / "dem" / "fort-worth-3s.tif"
SCENARIO = ROOT / "scenarios" / "fort-worth-dem.json"


def test_a_dem_is_uploaded_once_and_planned_over_by_id(settings_factory, serve, tmp_path):
    store = tmp_path / "dems"
    server = serve(settings_factory(terrain_dir=store, max_dem_bytes=400_000))
    with httpx.Client(base_url=server.url, timeout=30.0) as client:
        r = client.post("/terrain", content=DEM.read_bytes(),
                        headers={"Content-Type": "image/tiff"})
        assert r.status_code == 201, r.text
        dem = r.json()
        assert dem["crs"] == "EPSG:4326" and dem["cells"] == [367, 359]
        assert (store / f"{dem['id']}.tif").read_bytes() == DEM.read_bytes()
        # the same file again (through the older path): the same id, one copy
        again = client.post("/terrain/dem", content=DEM.read_bytes())
        assert again.status_code == 201 and again.json()["id"] == dem["id"]
        assert len(list(store.glob("*.tif"))) == 1
        assert client.get(f"/terrain/{dem['id']}").json()["id"] == dem["id"]
        assert client.get(f"/terrain/dem/{dem['id']}").json()["id"] == dem["id"]
        assert client.get("/terrain/" + "0" * 64).status_code == 404
        # not a raster; too large: refused, nothing stored
        junk = client.post("/terrain", content=b"GIF89a not a DEM" * 10)
        assert junk.status_code == 422 and "not a raster" in junk.text
        for path in ("/terrain", "/terrain/dem"):
            big = client.post(path, content=b"\0" * 400_001)
            assert big.status_code == 413 and "GCS_PLANNER_MAX_DEM_BYTES" in big.text
        assert len(list(store.iterdir())) == 1
        # a scenario by id is planned; by a server path it is refused
        scenario = json.loads(SCENARIO.read_text())
        scenario["terrain"]["dem"] = {"id": dem["id"]}
        scenario["planner"].update(iterations=20, population=8)
        job = wait_for(client, submit(client, scenario), {"done", "failed"}, timeout_s=120)
        assert job["status"] == "done", job
        assert job["result"]["terrain"]["kind"] == "dem"
        scenario["terrain"]["dem"] = {"path": str(DEM)}
        refused = client.post("/plan", json=scenario)
        assert refused.status_code == 422 and "reads DEMs only by id" in refused.text
        scenario["terrain"]["dem"] = {"id": "f" * 64}
        unknown = client.post("/plan", json=scenario)
        assert unknown.status_code == 422 and "no uploaded DEM" in unknown.text
