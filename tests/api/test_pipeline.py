"""run_pipeline: plan -> missions -> verification on the exported tracks -> files."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from api.pipeline import FILE_NAMES_ON_DISK, PlanOutput, run_pipeline, write_outputs
from gcs_planner.scenario import load_scenario
from gcs_planner.verification import verify_tracks

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_SPACING_M = 100.0  # the exported polyline is sampled every <= 100 m (docs/model.md)


@pytest.fixture(scope="module")
def case1():
    return load_scenario(ROOT / "scenarios" / "paper-case1.json")


@pytest.fixture(scope="module")
def output(case1):
    return run_pipeline(case1)


def track_length_m(track):
    p = np.asarray(track.points_km, dtype=np.float64) * [1000.0, 1000.0, 1.0]
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def test_files_for_every_uav(case1, output):
    ids = [u.id for u in case1.fleet]
    expected = {"plan.json", "plot.png"} | {f"{i}.waypoints" for i in ids} | {
        f"{i}.plan" for i in ids}
    assert set(output.files) == expected
    assert [m.uav_id for m in output.missions.missions] == ids
    for uav_id in ids:
        assert output.files[f"{uav_id}.waypoints"].startswith(b"QGC WPL 110")


def test_verification_is_the_one_on_the_exported_tracks(case1, output):
    tracks = [m.track for m in output.missions.missions]
    assert output.result.verification == verify_tracks(case1, tracks)
    for check, mission in zip(output.result.verification.uavs, output.missions.missions,
                              strict=True):
        assert check.uav_id == mission.uav_id
        # sampled every <= 100 m along what the autopilot flies, takeoff included
        assert check.samples >= math.floor(track_length_m(mission.track) / SAMPLE_SPACING_M)
        # the arrival is where the exported track ends (the timing model of the items),
        # not the optimizer's L / v
        assert output.result.verification.arrival_times_s[mission.uav_id] == pytest.approx(
            float(mission.track.times_s[-1]))
    doc = json.loads(output.files["plan.json"])
    assert doc["verification"] == output.result.verification.model_dump(mode="json")


def test_schedule_is_the_exports(output):
    missions = {m.uav_id: m for m in output.missions.missions}
    for uav in output.result.uavs:
        assert uav.speed_mps == pytest.approx(missions[uav.id].speed_mps)
        assert uav.arrival_s == pytest.approx(missions[uav.id].arrival_s)
    assert output.result.arrival_time_s == pytest.approx(output.missions.arrival_time_s)
    section = json.loads(output.files["plan.json"])["missions"]
    assert [u["uav_id"] for u in section["uavs"]] == list(missions)
    for entry in section["uavs"]:
        m = missions[entry["uav_id"]]
        assert entry["speed_mps"] == pytest.approx(m.speed_mps)
        assert entry["items"] == len(m.items)


def test_progress_is_called_once_per_iteration(case1):
    scenario = case1.model_copy(update={"planner": case1.planner.model_copy(
        update={"iterations": 12})})
    calls = []
    out = run_pipeline(scenario, seed=3, progress=lambda i, n: calls.append((i, n)),
                       plot=False)
    assert len(calls) == 12
    assert {n for _, n in calls} == {12}
    assert [i for i, _ in calls] == sorted({i for i, _ in calls})  # increasing, no repeat
    assert "plot.png" not in out.files
    assert out.result.seed == 3 and out.result.iterations == 12


def test_write_outputs_names_the_figure_plan_png(output, tmp_path):
    paths = write_outputs(output, tmp_path / "out")
    names = sorted(p.name for p in paths)
    assert "plan.png" in names and "plot.png" not in names
    assert sorted(os.listdir(tmp_path / "out")) == names  # no temporary files left
    for name, data in output.files.items():
        assert (tmp_path / "out" / FILE_NAMES_ON_DISK.get(name, name)).read_bytes() == data


def test_a_failed_write_leaves_the_earlier_plan(output, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").write_text("earlier plan")
    # a directory where a temporary file must go: that write fails
    (out / f".uav2.plan.tmp-{os.getpid()}").mkdir()
    with pytest.raises(OSError):
        write_outputs(output, out)
    assert (out / "plan.json").read_text() == "earlier plan"
    assert sorted(os.listdir(out)) == sorted(["plan.json", f".uav2.plan.tmp-{os.getpid()}"])


def test_plan_output_is_frozen(output):
    assert isinstance(output, PlanOutput)
    with pytest.raises(AttributeError):
        output.files = {}
