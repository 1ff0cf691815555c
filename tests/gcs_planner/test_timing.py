"""The timing model: measured takeoff, ISA EAS->TAS, wind, speed changes, corners, its inverse."""

import math

import numpy as np
import pytest

from gcs_planner.atmosphere import eas_to_tas
from gcs_planner.timing import arrival_window, flight_times, speed_for_arrival
from gcs_planner.vehicles import FIXED_WING, MULTIROTOR, profile_for
from gcs_planner.wind import Wind

ROUTE = np.array([[0, 0, 0], [0.346, 0, 50], [5, 0, 50], [5, 5, 150], [10, 5, 150.0]])
CALM = dict(origin_alt_amsl_m=650.0, acceptance_radius_m=50.0)


def test_takeoff_table_is_interpolated_and_extrapolated():
    t = FIXED_WING.takeoff_table
    assert FIXED_WING.takeoff(t[0].alt_m) == pytest.approx((t[0].time_s, t[0].distance_m))
    mid = 0.5 * (t[0].alt_m + t[1].alt_m)
    assert FIXED_WING.takeoff(mid) == pytest.approx(
        (0.5 * (t[0].time_s + t[1].time_s), 0.5 * (t[0].distance_m + t[1].distance_m)))
    beyond = t[-1].alt_m + (t[-1].alt_m - t[-2].alt_m)
    assert FIXED_WING.takeoff(beyond)[0] == pytest.approx(2 * t[-1].time_s - t[-2].time_s)
    # vertical: the spool-up delay plus the climb
    assert MULTIROTOR.takeoff(50) == pytest.approx(
        (MULTIROTOR.takeoff_delay_s + 50 / MULTIROTOR.climb_rate_mps, 0.0))


def test_tas_ratio_is_the_isa_density_ratio_to_the_profiles_exponent():
    k, c = FIXED_WING.tas_exponent, FIXED_WING.airspeed_scale
    for alt in (0.0, 700.0, 2500.0):
        assert float(FIXED_WING.tas_ratio_at(alt)) == pytest.approx(c * eas_to_tas(alt) ** k)
    assert float(MULTIROTOR.tas_ratio_at(3000.0)) == 1.0


def _no_settle(bank_limit_deg=None):
    """FIXED_WING without the climb-out settling term (and, by default, without term 6:
    its corners flown through the vertices)."""
    from dataclasses import replace
    return replace(FIXED_WING, speed_settle_s=0.0, bank_limit_deg=bank_limit_deg)


def test_flight_times_terms():
    p = _no_settle()
    ft = flight_times(ROUTE, cruise_start_index=1, takeoff_alt_m=50.0, speed_mps=20.0,
                      profile=p, **CALM)
    assert ft.times_s[0] == 0.0 and ft.times_s[1] == pytest.approx(p.takeoff(50.0)[0])
    g = 20.0 * float(p.tas_ratio_at(700.0))  # segment 1: 4654 m at 700 m AMSL
    assert ft.ground_speed_mps[1] == pytest.approx(g)
    assert ft.ground_speed_mps[2] == pytest.approx(20.0 * float(p.tas_ratio_at(750.0)))
    assert ft.times_s[2] - ft.times_s[1] == pytest.approx(4654.0 / g)
    assert np.all(np.diff(ft.times_s) > 0)
    g_last = 20.0 * float(p.tas_ratio_at(800.0))
    assert ft.times_s[-1] - ft.arrival_s == pytest.approx(50.0 / g_last)


def test_climb_out_settling_gains_time_below_the_climb_out_speed():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, **CALM)
    for v in (14.0, 20.0, 30.0):
        with_term = flight_times(ROUTE, speed_mps=v, profile=FIXED_WING, **kw).arrival_s
        without = flight_times(ROUTE, speed_mps=v, profile=_no_settle(FIXED_WING.bank_limit_deg),
                               **kw).arrival_s
        p = FIXED_WING
        assert with_term - without == pytest.approx(
            -p.speed_settle_s * (p.climb_out_speed_mps - v) / v)


@pytest.mark.parametrize("profile", [FIXED_WING, MULTIROTOR])
@pytest.mark.parametrize("wind", [None, Wind(5.0, 270.0), Wind(8.0, 30.0)])
def test_speed_for_arrival_inverts_flight_times(profile, wind):
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=profile,
              origin_alt_amsl_m=100.0, acceptance_radius_m=30.0,
              hold_s=np.array([0, 0, 12.0, 0]), wind=wind)
    for t in (800.0, 1200.0, 2000.0):
        v = speed_for_arrival(ROUTE, t, **kw)
        assert flight_times(ROUTE, speed_mps=v, **kw).arrival_s == pytest.approx(t, abs=1e-9)


def test_wind_changes_a_planes_ground_speed_not_a_multirotors():
    east = np.array([[0, 0, 0], [0.3, 0, 50], [5, 0, 50.0]])
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    tail = Wind(5.0, 270.0)  # from the west: a tail wind flying east
    cross = Wind(5.0, 0.0)  # from the north: all cross wind
    p = _no_settle()
    tas = 20.0 * float(p.tas_ratio_at(50.0))
    calm = flight_times(east, speed_mps=20.0, profile=p, **kw)
    with_tail = flight_times(east, speed_mps=20.0, profile=p, wind=tail, **kw)
    with_cross = flight_times(east, speed_mps=20.0, profile=p, wind=cross, **kw)
    assert calm.ground_speed_mps[1] == pytest.approx(tas)
    assert with_tail.ground_speed_mps[1] == pytest.approx(tas + 5.0)
    assert with_cross.ground_speed_mps[1] == pytest.approx(math.sqrt(tas ** 2 - 25.0))
    copter = flight_times(east, speed_mps=8.0, profile=MULTIROTOR, wind=tail, **kw)
    assert copter.ground_speed_mps[1] == pytest.approx(8.0)


def test_windows_in_wind_still_bracket_the_command():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=FIXED_WING, **CALM,
              wind=Wind(5.0, 90.0))
    (early, late), ratio = arrival_window(ROUTE, (15.0, 25.0), **kw)
    assert early < late
    assert flight_times(ROUTE, speed_mps=25.0 / ratio, **kw).arrival_s == pytest.approx(early)
    v = speed_for_arrival(ROUTE, 0.5 * (early + late), **kw)
    assert 15.0 / ratio < v < 25.0 / ratio


def test_a_wind_too_strong_for_the_speed_is_refused():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=FIXED_WING, **CALM,
              wind=Wind(30.0, 0.0))
    with pytest.raises(ValueError, match="cross wind"):
        flight_times(ROUTE, speed_mps=10.0, **kw)


def test_window_and_ratio():
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=FIXED_WING, **CALM)
    (early, late), ratio = arrival_window(ROUTE, (10.0, 20.0), **kw)
    assert float(FIXED_WING.tas_ratio_at(700)) < ratio < float(FIXED_WING.tas_ratio_at(800))
    assert flight_times(ROUTE, speed_mps=20.0 / ratio, **kw).arrival_s == pytest.approx(early)
    assert flight_times(ROUTE, speed_mps=10.0 / ratio, **kw).arrival_s == pytest.approx(late)


def test_multirotor_start_stop_and_corners():
    p = MULTIROTOR
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, profile=p, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    route = np.array([[0, 0, 0], [0, 0, 50], [1, 0, 50.0]])
    ft = flight_times(route, speed_mps=8.0, **kw)
    assert ft.arrival_s == pytest.approx(p.takeoff(50.0)[0] + 1000.0 / 8.0 + p.start_stop_s
                                         + 8.0 / p.acceleration_mps2)
    corner = np.array([[0, 0, 0], [0, 0, 50], [0.5, 0, 50.0], [0.5, 0.5, 50.0]])
    turned = flight_times(corner, speed_mps=8.0, **kw).arrival_s
    assert turned - ft.arrival_s == pytest.approx(
        p.corner_s_per_rad_mps * (math.pi / 2 - p.corner_free_rad)
        * (8.0 - p.corner_free_speed_mps))
    # a corner within the free angle costs nothing (the S-curve blends it at speed)
    small = math.radians(0.9 * math.degrees(p.corner_free_rad))
    gentle = np.array([[0, 0, 0], [0, 0, 50], [0.5, 0, 50.0],
                       [0.5 + 0.5 * math.cos(small), 0.5 * math.sin(small), 50.0]])
    assert flight_times(gentle, speed_mps=8.0, **kw).arrival_s == pytest.approx(
        ft.arrival_s)
    slow = flight_times(corner, speed_mps=0.5 * p.corner_free_speed_mps, **kw).arrival_s
    straight = flight_times(route, speed_mps=0.5 * p.corner_free_speed_mps, **kw).arrival_s
    assert slow == pytest.approx(straight)  # no loss below the corner-free speed
    for t in (200.0, 300.0, 900.0):  # the inverse across the corner-free speed
        v = speed_for_arrival(corner, t, **kw)
        assert flight_times(corner, speed_mps=v, **kw).arrival_s == pytest.approx(t, abs=1e-9)


def test_a_multirotor_holds_its_horizontal_speed_within_its_vertical_limits():
    """ArduCopter's WPNAV_SPEED is horizontal: a climbing or descending leg takes its
    horizontal length / v, unless the height change then needs more than the vertical
    speed limits (climb_rate_mps up, descent_rate_mps down)."""
    p = MULTIROTOR
    assert p.horizontal_speed and p.descent_rate_mps == 1.5
    kw = dict(cruise_start_index=1, takeoff_alt_m=30.0, profile=p, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    level = np.array([[0, 0, 0], [0, 0, 30], [0.4, 0, 30.0], [0.8, 0, 30.0], [1.2, 0, 30.0],
                      [1.6, 0, 30.0]])
    hilly = level.copy()
    hilly[3, 2] = 80.0  # up 50 m over 400 m, down again: 1.1 m/s at 9 m/s, under both
    t_level = flight_times(level, speed_mps=9.0, **kw)
    t_hilly = flight_times(hilly, speed_mps=9.0, **kw)
    assert t_hilly.arrival_s == pytest.approx(t_level.arrival_s)
    # the speed along the 3-D leg is faster than the command
    assert t_hilly.ground_speed_mps[2] == pytest.approx(9.0 * math.hypot(400.0, 50.0) / 400.0)
    steep = level.copy()
    steep[3, 2] = 180.0  # up 150 m over 400 m: 60 s at 2.5 m/s > 44 s; down 100 s at 1.5
    t_steep = flight_times(steep, speed_mps=9.0, **kw)
    dt = np.diff(t_steep.times_s)
    assert dt[2] == pytest.approx(150.0 / p.climb_rate_mps + 0.0, rel=1e-9)
    assert dt[3] == pytest.approx(150.0 / p.descent_rate_mps, rel=1e-9)
    # the inverse knows which legs fly at their vertical limit at the speed it finds
    for t in (t_steep.arrival_s, t_steep.arrival_s + 30.0, t_steep.arrival_s + 200.0):
        v = speed_for_arrival(steep, t, **kw)
        assert flight_times(steep, speed_mps=v, **kw).arrival_s == pytest.approx(t, abs=1e-9)
    # a profile flying its speed along the 3-D leg (PX4's here) pays the climb's length
    from gcs_planner.vehicles import PX4_MULTIROTOR
    assert not PX4_MULTIROTOR.horizontal_speed
    kw3 = {**kw, "profile": PX4_MULTIROTOR}
    climb = np.diff(flight_times(hilly, speed_mps=9.0, **kw3).times_s)[2]
    assert climb == pytest.approx(math.hypot(400.0, 50.0) / 9.0, rel=1e-9)


def test_bad_inputs():
    kw = dict(takeoff_alt_m=50.0, profile=FIXED_WING, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    with pytest.raises(ValueError, match="cruise_start_index"):
        flight_times(ROUTE, cruise_start_index=4, speed_mps=20.0, **kw)
    with pytest.raises(ValueError, match="speed_mps"):
        flight_times(ROUTE, cruise_start_index=1, speed_mps=0.0, **kw)
    with pytest.raises(ValueError, match="before the takeoff"):
        speed_for_arrival(ROUTE, 5.0, cruise_start_index=1, **kw)
    with pytest.raises(ValueError, match="no profile"):
        profile_for("blimp")


def test_corners_are_flown_on_their_arcs():
    # the same route with and without a bank limit: each corner saves
    # v r (2 tan(theta/2) - theta) / (g tan(bank)) seconds, linear in v
    kw = dict(cruise_start_index=1, takeoff_alt_m=50.0, origin_alt_amsl_m=650.0,
              acceptance_radius_m=50.0)
    banked, through_vertices = _no_settle(45.0), _no_settle(None)
    r = 0.5 * (float(FIXED_WING.tas_ratio_at(700.0)) + float(FIXED_WING.tas_ratio_at(750.0)))
    r2 = 0.5 * (float(FIXED_WING.tas_ratio_at(750.0)) + float(FIXED_WING.tas_ratio_at(800.0)))
    for v in (15.0, 30.0):
        sharp = flight_times(ROUTE, speed_mps=v, profile=banked, **kw).arrival_s
        through = flight_times(ROUTE, speed_mps=v, profile=through_vertices, **kw).arrival_s
        # two right angles
        assert through - sharp == pytest.approx(v * (r + r2) * (2 - math.pi / 2) / 9.80665,
                                                rel=1e-6)
    steep = _no_settle(60.0)
    t45 = flight_times(ROUTE, speed_mps=20.0, profile=banked, **kw).arrival_s
    t60 = flight_times(ROUTE, speed_mps=20.0, profile=steep, **kw).arrival_s
    assert t60 > t45  # a tighter circle cuts less
    for profile in (banked, FIXED_WING):  # the inverse knows it, calm and windy
        for wind in (None, Wind(5.0, 200.0)):
            v = speed_for_arrival(ROUTE, 700.0, profile=profile, wind=wind, **kw)
            assert flight_times(ROUTE, speed_mps=v, profile=profile, wind=wind,
                                **kw).arrival_s == pytest.approx(700.0, abs=1e-9)


def test_px4_corner_speed_cap_is_the_tangent_circle_speed():
    from gcs_planner.vehicles import PX4_MULTIROTOR, px4_corner_speed_mps
    a, r = PX4_MULTIROTOR.corner_cap_accel_mps2, PX4_MULTIROTOR.waypoint_radius_m()
    # a 90 deg turn: the circle of radius r tan(45 deg) = r at lateral acceleration a
    assert px4_corner_speed_mps(math.pi / 2, PX4_MULTIROTOR) == pytest.approx(math.sqrt(a * r))
    # tighter turns are slower, a straight line has no cap, a radius of 2 m caps harder
    caps = [px4_corner_speed_mps(math.radians(d), PX4_MULTIROTOR) for d in (5, 20, 60, 150)]
    assert caps == sorted(caps, reverse=True)
    assert px4_corner_speed_mps(0.0, PX4_MULTIROTOR) == math.inf
    assert px4_corner_speed_mps(math.radians(20), PX4_MULTIROTOR, 2.0) < caps[1]
    assert px4_corner_speed_mps(1.0, MULTIROTOR) == math.inf  # ArduCopter: no such term


def _zigzag(turn_deg, legs=4, leg_km=0.15):
    pts, x, y, heading = [[0, 0, 0], [0, 0, 30]], 0.0, 0.0, 0.0
    for k in range(legs):
        x += leg_km * math.sin(math.radians(heading))
        y += leg_km * math.cos(math.radians(heading))
        pts.append([x, y, 30.0])
        heading += turn_deg * (1 if k % 2 == 0 else -1)
    return np.array(pts)


def test_px4_corner_caps_cost_time_above_the_cap_only():
    from gcs_planner.vehicles import PX4_MULTIROTOR, px4_corner_speed_mps
    kw = dict(cruise_start_index=1, takeoff_alt_m=30.0, profile=PX4_MULTIROTOR,
              origin_alt_amsl_m=488.0, acceptance_radius_m=2.0)
    straight, bent = _zigzag(0.0), _zigzag(40.0)
    cap = px4_corner_speed_mps(math.radians(40.0), PX4_MULTIROTOR)
    k = PX4_MULTIROTOR.corner_cap_s_per_mps
    assert k > 0.0
    length = lambda p: float(np.sum(np.linalg.norm(np.diff(p[1:, :2], axis=0) * 1000, axis=1)))  # noqa: E731
    for v in (0.8 * cap, 1.5 * cap, 2.0 * cap):
        t0 = flight_times(straight, speed_mps=v, **kw).arrival_s
        t1 = flight_times(bent, speed_mps=v, **kw).arrival_s
        lost = 3 * k * max(v - cap, 0.0)  # three corners
        assert t1 - t0 == pytest.approx(lost + (length(bent) - length(straight)) / v, abs=1e-9)
    # the inverse is exact on every piece of the piecewise model
    for v in (0.5 * cap, 1.2 * cap, 2.5 * cap):
        t = flight_times(bent, speed_mps=v, **kw).arrival_s
        assert speed_for_arrival(bent, t, **kw) == pytest.approx(v, rel=1e-9)


def test_px4_corner_caps_inverse_with_caps_of_several_sizes():
    from gcs_planner.vehicles import PX4_MULTIROTOR
    kw = dict(cruise_start_index=1, takeoff_alt_m=30.0, profile=PX4_MULTIROTOR,
              origin_alt_amsl_m=488.0, acceptance_radius_m=2.0)
    pts = np.array([[0, 0, 0], [0, 0, 30], [0, 0.2, 30], [0.05, 0.35, 30], [0.3, 0.4, 35],
                    [0.3, 0.6, 35.0]])
    arrivals = [flight_times(pts, speed_mps=v, **kw).arrival_s for v in np.linspace(1, 12, 45)]
    assert np.all(np.diff(arrivals) < 0)  # faster is earlier over the profile's range
    for v in (1.5, 3.0, 5.5, 8.0, 11.0):
        t = flight_times(pts, speed_mps=v, **kw).arrival_s
        assert speed_for_arrival(pts, t, **kw) == pytest.approx(v, rel=1e-9)


def test_a_mission_at_the_vertical_limit_reports_the_larger_residual():
    from mission_export.missions import build_missions
    from tests.mission_export.test_missions import multirotor_scenario

    p = MULTIROTOR
    kw = dict(cruise_start_index=1, takeoff_alt_m=30.0, profile=p, origin_alt_amsl_m=0.0,
              acceptance_radius_m=0.0)
    level = np.array([[0, 0, 0], [0, 0, 30], [0.4, 0, 30.0], [0.8, 0, 30.0], [1.2, 0, 30.0]])
    steep = level.copy()
    steep[3, 2] = 180.0
    assert not flight_times(level, speed_mps=9.0, **kw).at_vertical_limit
    assert flight_times(steep, speed_mps=9.0, **kw).at_vertical_limit
    assert not flight_times(steep, speed_mps=1.0, **kw).at_vertical_limit  # slow enough
    # through the export: the copters' hand-made paths stay under the limits
    sc = multirotor_scenario()
    gentle = build_missions(sc, {u.id: [list(u.start), [(u.start[0] + u.target[0]) / 2,
                                                        (u.start[1] + u.target[1]) / 2, 30.0],
                                        list(u.target)] for u in sc.fleet})
    assert gentle.residual_uncertainty_s < p.vertical_limit_residual_s
    climbing = build_missions(sc, {u.id: [list(u.start), [(u.start[0] + u.target[0]) / 2,
                                                          (u.start[1] + u.target[1]) / 2,
                                                          300.0], list(u.target)]
                                   for u in sc.fleet})
    assert climbing.residual_uncertainty_s >= p.vertical_limit_residual_s
    # c's short legs are at their vertical limits whatever its speed: its whole-second
    # hold cannot be trimmed by the speed, it arrives less than a second late
    assert 0.0 < climbing.arrival_spread_s < 1.0
