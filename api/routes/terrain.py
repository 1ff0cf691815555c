"""/terrain: DEMs uploaded once and referenced by id from scenarios
(`"terrain": {"dem": {"id": ...}}`).

`POST /terrain` (also reachable as `POST /terrain/dem`) takes the raw file (a GeoTIFF or
any raster GDAL reads; at most GCS_PLANNER_MAX_DEM_BYTES), checks it is a DEM the planner
can use (one numeric band, a CRS, >= 2 x 2 cells, an extent that maps to WGS84), stores
it under its SHA-256 (the id: the same file uploaded twice is one DEM) in
GCS_PLANNER_TERRAIN_DIR, and answers 201 with the id and what the file is.
`GET /terrain/{id}` (or `/terrain/dem/{id}`) says what a stored DEM is.
(`POST /terrain/grid` is the page's terrain grid of a scenario: api/routes/page.py.)
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

from fastapi import APIRouter, HTTPException, Request, status
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from api.deps import SettingsDep
from api.schemas import Problem
from gcs_planner.geo.dem import DemError, dem_info

TERRAIN_UPLOAD_PATH = "/terrain"
# the path this upload first had; kept so clients written against it go on working
TERRAIN_UPLOAD_ALIAS = "/terrain/dem"
TERRAIN_UPLOAD_PATHS = (TERRAIN_UPLOAD_PATH, TERRAIN_UPLOAD_ALIAS)
ID_PATTERN = re.compile(r"^[0-9a-f]{64}$")

router = APIRouter(tags=["terrain"])


class DemPublic(BaseModel):
    id: str
    bytes: int
    crs: str
    cells: tuple[int, int]  # width, height
    lon_range: tuple[float, float]
    lat_range: tuple[float, float]
    nodata: float | None
    dtype: str
    use: dict  # how a scenario refers to it


def _public(dem_id: str, path: Path) -> DemPublic:
    from pyproj import CRS

    info = dem_info(path)
    return DemPublic(id=dem_id, bytes=path.stat().st_size,
                     crs=CRS.from_wkt(info.crs_wkt).to_string(),
                     cells=(info.width, info.height), lon_range=info.lon_range,
                     lat_range=info.lat_range, nodata=info.nodata, dtype=info.dtype,
                     use={"terrain": {"dem": {"id": dem_id}}})


def _store(data: bytes, directory: Path) -> tuple[str, Path]:
    """Validate and store the file; (id, path). DemError when it is no usable DEM
    (then nothing is written to `directory`)."""
    dem_id = hashlib.sha256(data).hexdigest()
    final = directory / f"{dem_id}.tif"
    if final.is_file():
        return dem_id, final
    with tempfile.TemporaryDirectory(prefix="gcs-planner-dem-") as scratch:
        probe = Path(scratch) / "upload.tif"
        probe.write_bytes(data)
        dem_info(probe)  # raises DemError naming what is wrong
    directory.mkdir(parents=True, exist_ok=True)
    tmp = directory / f".{dem_id}.tmp-{os.getpid()}"
    try:
        tmp.write_bytes(data)
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)
    return dem_id, final


@router.post(TERRAIN_UPLOAD_ALIAS, status_code=status.HTTP_201_CREATED,
             response_model=DemPublic, include_in_schema=False)
@router.post(TERRAIN_UPLOAD_PATH, status_code=status.HTTP_201_CREATED, response_model=DemPublic,
             summary="Upload a DEM",
             responses={413: {"model": Problem, "description": "Larger than "
                                                              "GCS_PLANNER_MAX_DEM_BYTES"},
                        422: {"model": Problem, "description": "Not a usable DEM"}},
             openapi_extra={"requestBody": {"required": True, "content": {
                 "image/tiff": {"schema": {"type": "string", "format": "binary"}},
                 "application/octet-stream": {"schema": {"type": "string",
                                                         "format": "binary"}}}}})
async def upload_dem(request: Request, settings: SettingsDep) -> DemPublic:
    """The raw DEM file as the body; its id is what scenarios use."""
    data = await request.body()
    if not data:
        raise HTTPException(422, {"detail": "empty body: send the DEM file", "errors": []})
    try:
        dem_id, path = await run_in_threadpool(_store, data, Path(settings.terrain_dir))
    except DemError as exc:
        message = str(exc).split(": ", 1)[-1]
        raise HTTPException(422, {"detail": "not a usable DEM",
                                  "errors": [f"body: {message}"]}) from None
    return _public(dem_id, path)


@router.get(TERRAIN_UPLOAD_ALIAS + "/{dem_id}", response_model=DemPublic,
            include_in_schema=False)
@router.get(TERRAIN_UPLOAD_PATH + "/{dem_id}", response_model=DemPublic, summary="A stored DEM",
            responses={404: {"model": Problem}})
def get_dem(dem_id: str, settings: SettingsDep) -> DemPublic:
    path = Path(settings.terrain_dir) / f"{dem_id}.tif"
    if not ID_PATTERN.match(dem_id) or not path.is_file():
        raise HTTPException(404, {"detail": f"no DEM {dem_id[:64]!r}", "errors": []})
    return _public(dem_id, path)
