"""The page's terrain layer samples the one terrain interface: over a DEM it is the DEM."""

from pathlib import Path

import numpy as np

from api.routes.page import terrain_grid
from gcs_planner.scenario import load_scenario
from gcs_planner.terrain import terrain_for

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_terrain_grid_of_a_dem_scenario_is_the_dem():
    sc = load_scenario(SCENARIOS / "fort-worth-dem.json")
    grid = terrain_grid(sc, 21)
    xx, yy = np.meshgrid(grid.x_km, grid.y_km)
    np.testing.assert_allclose(grid.z_m, terrain_for(sc).height(xx, yy), atol=0.01)
    # the real DEM's relief (147-298 m AMSL; the derived origin is at 0 m)
    assert 147.0 <= grid.z_min_m < grid.z_max_m <= 298.0
