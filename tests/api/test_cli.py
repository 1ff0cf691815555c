"""`gcs-planner plan` and `gcs-planner bench`, run in-process through api.cli.main."""

import json
from pathlib import Path

import pytest

from api.cli import main
from api.commands.bench import figure_paths
from api.pipeline import TIMING_FIELDS
from gcs_planner.result import PlanResult

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "paper-case1.json"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def scenario_file(tmp_path, name="scenario.json", **planner):
    """Case 1 with some planner settings changed, written to tmp_path."""
    doc = json.loads(CASE1.read_text())
    doc["planner"].update(planner)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def without_timing(plan_json_bytes):
    doc = json.loads(plan_json_bytes)
    for key in TIMING_FIELDS:
        doc.pop(key)
    return doc


@pytest.fixture(scope="module")
def case1_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("case1") / "out"
    status = main(["plan", str(CASE1), "--out", str(out)])
    return status, out


def test_plan_writes_every_file(case1_out, capsys):
    status, out = case1_out
    assert status == 0
    doc = json.loads((out / "plan.json").read_text())
    result = PlanResult.model_validate({k: v for k, v in doc.items() if k != "missions"})
    ids = [u.id for u in result.uavs]
    assert ids == ["uav1", "uav2", "uav3"]
    assert [m["uav_id"] for m in doc["missions"]["uavs"]] == ids
    for uav_id in ids:
        lines = (out / f"{uav_id}.waypoints").read_text().splitlines()
        assert lines[0] == "QGC WPL 110"
        assert len(lines) > 10
        qgc = json.loads((out / f"{uav_id}.plan").read_text())
        assert qgc["fileType"] == "Plan"
    assert (out / "plan.png").read_bytes().startswith(PNG_SIGNATURE)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["plan.json", "plan.png"] + [f"{i}.waypoints" for i in ids] + [f"{i}.plan" for i in ids])


def test_plan_prints_a_summary(tmp_path, capsys):
    path = scenario_file(tmp_path)  # the paper's settings: the plan must be feasible
    assert main(["plan", str(path), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    text = capsys.readouterr().out
    for uav_id in ("uav1", "uav2", "uav3"):
        assert uav_id in text
    assert "T*" in text and "min separation" in text and "feasible" in text
    assert not (tmp_path / "o" / "plan.png").exists()
    assert (f"wrote 7 files to {tmp_path / 'o'}: plan.json, uav1.waypoints, uav1.plan, "
            "uav2.waypoints") in text


def test_a_long_file_list_is_cut_to_a_count():
    from api.commands.plan import LISTED_FILES, _file_list

    names = ["plan.json"] + [f"u{i:03d}.waypoints" for i in range(50)]
    line = _file_list(names)
    assert line.startswith("plan.json, u000.waypoints, ")
    assert line.endswith(f" and {len(names) - LISTED_FILES} more")
    assert _file_list(names[:3]) == "plan.json, u000.waypoints, u001.waypoints"


def test_same_seed_gives_the_same_files(tmp_path):
    path = scenario_file(tmp_path, iterations=15)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["plan", str(path), "--seed", "7", "--out", str(a), "--no-plot"]) == 0
    assert main(["plan", str(path), "--seed", "7", "--out", str(b), "--no-plot"]) == 0
    assert without_timing((a / "plan.json").read_bytes()) == without_timing(
        (b / "plan.json").read_bytes())
    for name in ("uav1.waypoints", "uav2.waypoints", "uav3.waypoints", "uav1.plan"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    assert json.loads((a / "plan.json").read_text())["seed"] == 7
    # and another seed gives another plan
    c = tmp_path / "c"
    assert main(["plan", str(path), "--seed", "8", "--out", str(c), "--no-plot"]) == 0
    assert without_timing((c / "plan.json").read_bytes()) != without_timing(
        (a / "plan.json").read_bytes())


def test_algorithm_override_is_used(tmp_path):
    path = scenario_file(tmp_path, iterations=10)
    assert main(["plan", str(path), "--algorithm", "pso", "--out", str(tmp_path / "o"),
                 "--no-plot"]) in (0, 3)
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["algorithm"] == "pso"


def bad_scenario(tmp_path, edit):
    doc = json.loads(CASE1.read_text())
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda d: d.update(colour="red"), ["colour", "Extra inputs"]),
    (lambda d: d["fleet"][1].update(start=[50, 45, 0]), ["fleet.1.start", "inside a mountain"]),
    (lambda d: d["fleet"][0].update(speed_mps=[60, 40]), ["fleet.0.speed_mps", "greater"]),
    (lambda d: d["planner"].update(iterations="150"), ["planner.iterations"]),
    (lambda d: d.update(wind={"speed_mps": -1, "from_deg": 90}), ["wind.speed_mps"]),
])
def test_invalid_scenario_exits_2_naming_the_field(tmp_path, capsys, edit, expected):
    out = tmp_path / "out"
    assert main(["plan", str(bad_scenario(tmp_path, edit)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for fragment in expected:
        assert fragment in err
    assert not out.exists()  # nothing half-written


def test_malformed_json_and_missing_file_exit_2(tmp_path, capsys):
    broken = tmp_path / "broken.json"
    broken.write_text('{"version": 1,\n "name": ')
    assert main(["plan", str(broken), "--out", str(tmp_path / "o1")]) == 2
    err = capsys.readouterr().err
    assert "not JSON" in err and "line 2" in err
    assert main(["plan", str(tmp_path / "nope.json"), "--out", str(tmp_path / "o2")]) == 2
    assert "nope.json" in capsys.readouterr().err
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_bad_arguments_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(CASE1), "--algorithm", "aco", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "aco" in capsys.readouterr().err
    assert main(["plan", str(CASE1), "--seed", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "--seed" in capsys.readouterr().err
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["plan", str(CASE1), "--out", str(a_file)]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_bench_writes_specs_json_and_two_figures(tmp_path, capsys):
    path = scenario_file(tmp_path, iterations=12)
    out = tmp_path / "bench.json"
    status = main(["bench", str(path), "--runs", "2", "--algorithms", "mp-cgwo,gwo",
                   "--workers", "2", "--seed", "5", "--json", str(out)])
    assert status == 0
    doc = json.loads(out.read_text())
    assert list(doc["results"]) == ["mp-cgwo", "gwo"]
    for entry in doc["results"].values():
        assert set(entry) >= {"best", "worst", "mean", "std", "time_s", "costs"}
        assert len(entry["costs"]) == 2
        assert entry["best"] == min(entry["costs"]) and entry["worst"] == max(entry["costs"])
        assert entry["seeds"] == [5, 6]
        assert len(entry["mean_convergence"]) == 12
    for png in figure_paths(out):
        assert png.parent == tmp_path
        assert png.read_bytes().startswith(PNG_SIGNATURE)
    captured = capsys.readouterr()
    assert "Best cost" in captured.out and "MP-CGWO" in captured.out and "GWO" in captured.out
    assert captured.err == ""  # stderr is no terminal here: no progress bar


def test_bench_refuses_bad_arguments(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", str(CASE1), "--algorithms", "mp-cgwo,aco", "--json", str(out)]) == 2
    assert "aco" in capsys.readouterr().err
    assert main(["bench", str(CASE1), "--runs", "0", "--json", str(out)]) == 2
    assert "--runs" in capsys.readouterr().err
    assert main(["bench", str(tmp_path / "nope.json"), "--json", str(out)]) == 2
    assert "nope.json" in capsys.readouterr().err
    assert not out.exists()


def test_infeasible_plan_writes_files_prints_reasons_and_exits_3(tmp_path, capsys):
    doc = json.loads(CASE1.read_text())
    doc["planner"]["iterations"] = 10
    # the starts are ~17 km apart: no schedule keeps 50 km between every pair
    doc["limits"] = {"min_separation_m": 50000}
    path = tmp_path / "tight.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "--no-plot"]) == 3
    captured = capsys.readouterr()
    assert "INFEASIBLE" in captured.out and "separation" in captured.out
    assert "infeasible" in captured.err
    plan = json.loads((out / "plan.json").read_text())
    assert plan["verification"]["feasible"] is False
    assert plan["verification"]["reasons"]
    assert (out / "uav1.waypoints").exists()


def test_windows_that_cannot_meet_exit_2_and_write_nothing(tmp_path, capsys):
    doc = json.loads(CASE1.read_text())
    doc["planner"]["iterations"] = 10
    # uav2 needs >= 123 km / 9 m/s = 13700 s; uav1 cannot make a path inside its
    # corridor long enough to take that long at >= 90 m/s, and may not hold
    doc["fleet"][0]["speed_mps"] = [90, 100]
    doc["fleet"][1]["speed_mps"] = [8, 9]
    doc["mission"] = {"window_gap": "refuse"}
    path = tmp_path / "gap.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the time windows cannot meet: uav2 arrives no earlier than" in err
    assert "uav1 no later than" in err and "no hold" in err
    assert not out.exists()


def test_a_single_uav_plan_is_strict_json(tmp_path, capsys):
    doc = json.loads(CASE1.read_text())
    doc["fleet"] = [{"id": "solo", "start": [10, 2, 0], "target": [12, 98, 70],
                     "speed_mps": [8, 18], "safe_height_m": 40}]
    doc["mission"] = {"vehicle_type": "multirotor", "altitude_frame": "amsl"}
    path = tmp_path / "solo.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "--no-plot"]) == 0
    assert "no other UAV" in capsys.readouterr().out
    # no Infinity token: strict parsers (browsers, jq) must read it
    plan = json.loads((out / "plan.json").read_text(),
                      parse_constant=lambda c: pytest.fail(f"{c} in plan.json"))
    # one UAV: no pair was compared (the separation is reported as the bounds' diagonal)
    assert plan["verification"]["min_separation_pair"] is None
    assert json.loads((out / "solo.plan").read_text())["mission"]["vehicleType"] == 2
