"""Losing time without detours: hold-aware time cooperation, and the paper's term."""

import json
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.costs.coop import coop_cost
from gcs_planner.objective import OPEN_WINDOW_S, FleetObjective
from gcs_planner.planner import solve
from gcs_planner.scenario import parse_scenario

QA = Path(__file__).resolve().parents[1] / "data" / "qa"


def _zigzag_repro(coop=None):
    doc = json.loads((QA / "repro-zigzag-padding.json").read_text())
    if coop is not None:
        doc["planner"]["coop"] = coop
    return parse_scenario(doc)


def test_open_windows_always_meet_and_a_closed_one_still_counts():
    # two windows open above: no cost, however far apart their earliest arrivals
    lo = np.array([[100.0], [5000.0]])
    hi = lo + OPEN_WINDOW_S
    assert np.all(coop_cost(lo, hi) == 0.0)
    # a closed window ending before the open one starts: the gap costs as printed
    hi_closed = np.array([[200.0], [5000.0 + OPEN_WINDOW_S]])
    assert coop_cost(lo, hi_closed)[0, 0] > 1.0


def test_the_objective_opens_the_windows_of_the_uavs_that_may_hold():
    sc = _zigzag_repro()
    assert sc.planner.coop == "hold-aware"
    obj = FleetObjective.from_scenario(sc)
    assert np.all(obj.hold_s == OPEN_WINDOW_S)
    doc = json.loads(sc.model_dump_json())
    doc["fleet"][1]["max_hold_s"] = 0.0  # "long" may not hold
    doc["mission"]["max_hold_s"] = 2400.0
    obj = FleetObjective.from_scenario(parse_scenario(doc))
    assert obj.hold_s[:, 0].tolist() == [2400.0, 0.0]
    doc["mission"]["window_gap"] = "refuse"
    doc["fleet"][0]["target"] = [80, 90, 70]  # windows that can meet without holds
    assert np.all(FleetObjective.from_scenario(parse_scenario(doc)).hold_s == 0.0)
    paper = FleetObjective.from_scenario(_zigzag_repro("paper"))
    assert np.all(paper.hold_s == 0.0)


def test_a_uav_that_must_lose_time_holds_instead_of_zigzagging():
    # the QA repro: an 18 km UAV and a 130 km one at 50-51 m/s
    plan = solve(_zigzag_repro())
    short, long_ = plan.uavs
    straight_m = 1000.0 * np.hypot(17.0, 7.0)
    assert short.length_m < 1.05 * straight_m  # no padding
    assert short.hold_s == pytest.approx(plan.arrival_time_s - short.length_m / 50.0)
    assert short.arrival_s == pytest.approx(long_.arrival_s)
    assert plan.verification.feasible
    assert plan.verification.arrival_spread_s < 1e-6
    # the paper's term, selectable for Table 4: it lengthens the short path instead
    paper = solve(_zigzag_repro("paper"))
    assert paper.uavs[0].length_m > 3.0 * straight_m


def test_holds_are_deterministic():
    a, b = solve(_zigzag_repro()), solve(_zigzag_repro())
    assert a.model_dump(exclude={"elapsed_s"}) == b.model_dump(exclude={"elapsed_s"})


def test_the_separation_term_sees_a_holding_uav_where_it_holds():
    # under T* the short UAV waits ~2100 s at the end of its takeoff run: its
    # resampled track (equal time steps) stays there for most of the pieces
    sc = _zigzag_repro()
    obj = FleetObjective.from_scenario(sc, waypoints=1)
    path = np.array([[[3, 3, 0], [10, 6, 60], [20, 10, 70]]], dtype=float)
    path = np.concatenate([path, [[[3, 10, 0], [50, 50, 60], [95, 95, 70]]]])[:, None]
    straight = obj.path_costs_of(path)
    obj._t_star[0] = 2500.0  # as coop() sets it from the reference fleet
    held = obj.path_costs_of(path)
    run_m = obj.hold_run_m[0]
    first = np.array([7000.0, 3000.0]) / np.hypot(7000.0, 3000.0)
    end = np.array([3000.0, 3000.0]) + run_m * first
    track = held.track[:2, 0, 0]  # (2, P+1) x, y in m
    at_end = np.all(np.abs(track - end[:, None]) < 1e-6, axis=0)
    # hold 2500 - 18.8 km / 50 m/s = 2124 s of 2500: ~85 % of the time steps
    assert 0.8 < at_end.mean() < 0.9
    # the long UAV (no hold) is unchanged
    np.testing.assert_allclose(held.track[:, 1], straight.track[:, 1])
