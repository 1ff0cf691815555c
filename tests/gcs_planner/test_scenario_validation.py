"""Invalid scenarios are refused with a message naming the field and the reason."""

import json

import pytest

from gcs_planner.scenario import Limits, ScenarioError, load_scenario, parse_scenario


def refused(data):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    return str(info.value)


def test_paper_cases_are_valid(case1, case2):
    assert len(case1.fleet) == 3 and len(case2.fleet) == 6
    assert case1.limits == Limits()  # the block is optional


def test_unknown_field(case1_dict):
    case1_dict["fleet"][0]["speed_kmh"] = 50
    msg = refused(case1_dict)
    assert "fleet.0.speed_kmh" in msg and "Extra inputs are not permitted" in msg
    case1_dict["fleet"][0].pop("speed_kmh")
    case1_dict["limits"] = {"min_clearance": 30}
    assert "limits.min_clearance" in refused(case1_dict)


def test_start_outside_bounds(case1_dict):
    case1_dict["fleet"][1]["start"] = [-5, 1, 0]
    msg = refused(case1_dict)
    assert "fleet.1.start (uav2)" in msg and "outside bounds" in msg


def test_target_inside_a_mountain(case1_dict):
    # Peak 3 of Table 1: 300 m at (50, 45).
    case1_dict["fleet"][0]["target"] = [50, 45, 100]
    msg = refused(case1_dict)
    assert "fleet.0.target (uav1)" in msg and "below the terrain" in msg
    assert "inside a mountain" in msg


def test_start_just_below_ground_is_taking_off(case1_dict):
    case1_dict["fleet"][0]["start"] = [1, 1, 0]  # eq. (1) puts the ground ~2 m above
    assert parse_scenario(case1_dict).fleet[0].start == (1, 1, 0)


def test_vmin_above_vmax(case1_dict):
    case1_dict["fleet"][2]["speed_mps"] = [60, 40]
    msg = refused(case1_dict)
    assert "fleet.2.speed_mps" in msg and "vmin 60" in msg and "greater than vmax 40" in msg


def test_empty_fleet(case1_dict):
    case1_dict["fleet"] = []
    msg = refused(case1_dict)
    assert msg.startswith("fleet:") and "at least 1 item" in msg


def test_duplicate_ids(case1_dict):
    case1_dict["fleet"][1]["id"] = "uav1"
    msg = refused(case1_dict)
    assert "duplicate UAV id 'uav1'" in msg


def test_nan_and_strings_are_refused(case1_dict):
    case1_dict["fleet"][0]["safe_height_m"] = float("nan")
    msg = refused(case1_dict)
    assert "fleet.0.safe_height_m" in msg and "finite" in msg
    case1_dict["fleet"][0]["safe_height_m"] = "50"
    assert "fleet.0.safe_height_m" in refused(case1_dict)


def test_nan_in_json_text(case1_dict, tmp_path):
    text = json.dumps(case1_dict).replace('"safe_height_m": 50', '"safe_height_m": NaN')
    path = tmp_path / "s.json"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"fleet\.0\.safe_height_m"):
        load_scenario(path)


def test_weights_must_sum_to_one(case1_dict):
    case1_dict["planner"]["weights"]["fuel"] = 0.5
    msg = refused(case1_dict)
    assert "planner.weights" in msg and "sum to 1" in msg and "1.2" in msg


def test_limits_out_of_range(case1_dict):
    case1_dict["limits"] = {"max_climb_deg": 95}
    msg = refused(case1_dict)
    assert "limits.max_climb_deg" in msg and "less than 90" in msg


def test_fleet_of_256_is_valid_and_larger_is_refused_by_its_size(case1_dict):
    uav = case1_dict["fleet"][0]
    case1_dict["fleet"] = [dict(uav, id=f"u{i}") for i in range(256)]
    assert len(parse_scenario(case1_dict).fleet) == 256
    case1_dict["fleet"] = [dict(uav, id=f"u{i}", speed_mps="fast") for i in range(257)]
    msg = refused(case1_dict)
    assert "fleet: 257 UAVs; a scenario plans at most 256" in msg
    assert "speed_mps" not in msg  # refused before each UAV is validated


def test_wind_is_optional_strict_and_checked(case1_dict):
    assert parse_scenario(case1_dict).wind is None
    case1_dict["wind"] = {"speed_mps": 5, "from_deg": 270}
    wind = parse_scenario(case1_dict).wind
    assert (wind.speed_mps, wind.from_deg) == (5.0, 270.0)
    for bad, expected in [
        ({"speed_mps": -2, "from_deg": 0}, "wind.speed_mps: Input should be greater than"),
        ({"speed_mps": 72, "from_deg": 0}, "not km/h or kn"),
        ({"speed_mps": 5, "from_deg": 361}, "wind.from_deg: Input should be less than"),
        ({"speed_mps": "5", "from_deg": 0}, "wind.speed_mps: Input should be a valid number"),
        ({"speed_mps": 5}, "wind.from_deg: Field required"),
        ({"speed_mps": 5, "from_deg": 0, "gust_mps": 3}, "wind.gust_mps: Extra inputs"),
    ]:
        case1_dict["wind"] = bad
        assert expected in refused(case1_dict), bad


def test_wind_the_fleet_cannot_fly_into_is_refused(case1_dict):
    case1_dict["wind"] = {"speed_mps": 30, "from_deg": 90}
    case1_dict["fleet"][2]["speed_mps"] = [20, 30]
    msg = refused(case1_dict)
    assert "fleet.2 (uav3): vmax 30 m/s is not above the wind's 30 m/s" in msg
