"""ISA equivalent -> true airspeed and the wind triangle."""

import math

import numpy as np
import pytest

from gcs_planner.atmosphere import density_ratio, eas_to_tas
from gcs_planner.wind import Wind, WindError, air_speed_for_ground, ground_speed, wind_components


def test_isa_density_matches_the_standard_table():
    # ICAO standard atmosphere table: sigma at 1000, 2000, 5000 m
    assert float(density_ratio(0.0)) == 1.0
    assert float(density_ratio(1000.0)) == pytest.approx(0.9075, abs=1e-4)
    assert float(density_ratio(2000.0)) == pytest.approx(0.8217, abs=1e-4)
    assert float(density_ratio(5000.0)) == pytest.approx(0.6009, abs=1e-4)
    assert float(eas_to_tas(700.0)) == pytest.approx(1.0345, abs=1e-3)
    with pytest.raises(ValueError, match="troposphere"):
        eas_to_tas(12000.0)


def test_wind_components_follow_meteorology():
    # from 270 (west) blows east: a tail wind for an eastbound track, no cross wind
    along, cross = wind_components(Wind(5.0, 270.0), np.array([[1.0, 0.0], [0.0, 1.0]]))
    assert along == pytest.approx([5.0, 0.0], abs=1e-12)
    assert np.abs(cross) == pytest.approx([0.0, 5.0], abs=1e-12)
    along, _ = wind_components(Wind(5.0, 0.0), np.array([[0.0, 2.0]]))
    assert along == pytest.approx([-5.0])  # from the north: a head wind northbound


def test_ground_speed_and_its_inverse():
    along, cross = np.array([3.0, -4.0]), np.array([4.0, 3.0])
    g = ground_speed(20.0, along, cross)
    assert g == pytest.approx([math.sqrt(400 - 16) + 3, math.sqrt(400 - 9) - 4])
    assert air_speed_for_ground(g, along, cross) == pytest.approx([20.0, 20.0])
    with pytest.raises(WindError, match="cross wind of 25.0"):
        ground_speed(20.0, np.array([0.0]), np.array([25.0]))
    with pytest.raises(WindError, match="no headway"):
        ground_speed(20.0, np.array([-21.0]), np.array([0.0]))
