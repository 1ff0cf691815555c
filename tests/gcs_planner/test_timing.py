"""The timing model: measured takeoff table, EAS->TAS, acceptance radius, its inverse."""

import math

import numpy as np
import pytest

from gcs_planner.timing import arrival_window, flight_times, speed_for_arrival
from gcs_planner.vehicles import FIXED_WING, MULTIROTOR, profile_for

ROUTE = np.array([[0, 0, 0], [0.346, 0, 50], [5, 0, 50], [5, 5, 150], [10, 5, 150.0]])


def test_takeoff_table_reproduces_sitl_measurements():
    assert FIXED_WING.takeoff(50) == pytest.approx((15.7, 346.0))
    assert FIXED_WING.takeoff(100) == pytest.approx((20.0, 464.0))
    assert FIXED_WING.takeoff(150) == pytest.approx((24.8, 603.0))
    assert FIXED_WING.takeoff(75) == pytest.approx((17.85, 405.0))
    # extrapolated beyond 150 m with the last slope
    assert FIXED_WING.takeoff(200) == pytest.approx((29.6, 742.0))
    assert MULTIROTOR.takeoff(50) == pytest.approx((20.0, 0.0))


def test_tas_ratio_measured_fit():
    assert float(FIXED_WING.tas_ratio_at(700.0)) == pytest.approx(1.07)
    assert float(FIXED_WING.tas_ratio_at(750.0)) == pytest.approx(1.07 * 1.002)
    assert float(MULTIROTOR.tas_ratio_at(3000.0)) == 1.0


def test_flight_times_terms():
    ft = flight_times(ROUTE, cruise_start_index=1, takeoff_alt_m=50.0, speed_mps=20.0,
                      profile=FIXED_WING, origin_alt_amsl_m=650.0, acceptance_radius_m=50.0)
    assert ft.times_s[0] == 0.0 and ft.times_s[1] == pytest.approx(15.7)
    # segment 1: 4654 m at 700 m AMSL: ground speed 1.07 x the command
    g = 20.0 * 1.07
    climb = 20.0 * 1.07 * (1 + 0.002 / 50 * (750 - 700))  # segment 2 climbs 50 -> 150 m
    assert ft.ground_speed_mps[2] == pytest.approx(climb)
    assert ft.ground_speed_mps[1] == pytest.approx(g)
    # the right-angle corner at vertex 2 is flown on its arc, R = (v r)^2 / (g tan 45):
    # 2R - R pi / 2 shorter, half of it on segment 1
    r = 0.5 * (1.07 + climb / 20.0)
    saved_s = 20.0 * r * (2.0 - math.pi / 2) / 9.80665
    assert ft.times_s[2] - ft.times_s[1] == pytest.approx(4654.0 / g - 0.5 * saved_s)
    assert np.all(np.diff(ft.times_s) > 0)
    g_last = 20.0 * 1.07 * (1 + 0.002 / 50 * (800 - 700))
    assert ft.times_s[-1] - ft.arrival_s == pytest.approx(50.0 / g_last)


@pytest.mark.parametrize("profile", [FIXED_WING, MULTIROTOR])
def test_speed_for_arrival_inverts_flight_times(profile):
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=profile,
              origin_alt_amsl_m=100.0, acceptance_radius_m=30.0,
              hold_s=np.array([0, 0, 12.0, 0]))
    for t in (800.0, 1200.0, 2000.0):
        v = speed_for_arrival(ROUTE, t, **kw)
        assert flight_times(ROUTE, speed_mps=v, **kw).arrival_s == pytest.approx(t, abs=1e-9)


def test_window_and_ratio():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=FIXED_WING,
              origin_alt_amsl_m=650.0, acceptance_radius_m=50.0)
    (early, late), ratio = arrival_window(ROUTE, (10.0, 20.0), **kw)
    assert 1.06 < ratio < 1.08
    assert flight_times(ROUTE, speed_mps=20.0 / ratio, **kw).arrival_s == pytest.approx(early)
    assert flight_times(ROUTE, speed_mps=10.0 / ratio, **kw).arrival_s == pytest.approx(late)


def test_multirotor_acceleration_costs_v_over_a():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=MULTIROTOR,
              origin_alt_amsl_m=0.0, acceptance_radius_m=0.0)
    route = np.array([[0, 0, 0], [0, 0, 50], [10, 0, 50.0]])
    ft = flight_times(route, speed_mps=10.0, **kw)
    assert ft.arrival_s == pytest.approx(20.0 + 1000.0 + 10.0 / 2.5)


def test_bad_inputs():
    kw = dict(takeoff_alt_m=50.0, profile=FIXED_WING, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    with pytest.raises(ValueError, match="cruise_start_index"):
        flight_times(ROUTE, cruise_start_index=4, speed_mps=20.0, **kw)
    with pytest.raises(ValueError, match="speed_mps"):
        flight_times(ROUTE, cruise_start_index=1, speed_mps=0.0, **kw)
    with pytest.raises(ValueError, match="before the takeoff"):
        speed_for_arrival(ROUTE, 10.0, cruise_start_index=1, **kw)
    with pytest.raises(ValueError, match="no profile"):
        profile_for("blimp")


def test_corners_are_flown_on_their_arcs():
    # the same route with and without a bank limit: each corner saves
    # v r (2 tan(theta/2) - theta) / (g tan(bank)) seconds, linear in v
    import dataclasses

    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, origin_alt_amsl_m=650.0,
              acceptance_radius_m=50.0)
    point_mass = dataclasses.replace(FIXED_WING, bank_limit_deg=None)
    for v in (15.0, 30.0):
        sharp = flight_times(ROUTE, speed_mps=v, profile=FIXED_WING, **kw).arrival_s
        through = flight_times(ROUTE, speed_mps=v, profile=point_mass, **kw).arrival_s
        # two right angles at ~1.07-1.08 x the command
        assert through - sharp == pytest.approx(2 * v * 1.075 * (2 - math.pi / 2) / 9.80665,
                                                rel=0.01)
    steep = dataclasses.replace(FIXED_WING, bank_limit_deg=60.0)
    t45 = flight_times(ROUTE, speed_mps=20.0, profile=FIXED_WING, **kw).arrival_s
    t60 = flight_times(ROUTE, speed_mps=20.0, profile=steep, **kw).arrival_s
    assert t60 > t45  # a tighter circle cuts less
    # the inverse knows it
    v = speed_for_arrival(ROUTE, 700.0, profile=FIXED_WING, **kw)
    assert flight_times(ROUTE, speed_mps=v, profile=FIXED_WING, **kw).arrival_s == \
        pytest.approx(700.0, abs=1e-9)
