"""50 generated fleets (tests/qa/generated_fleets.py, fixed seeds): every one gives a
feasible plan or is refused when read, with the reason; no turn tighter than the
vehicle's bank limit allows."""

import re

import pytest

from api.pipeline import run_pipeline
from gcs_planner.scenario import ScenarioError, parse_scenario
from tests.qa.generated_fleets import generated_scenario

SEEDS = range(50)
# A refusal names the field (fleet.<i>.<field> or the fleet) and gives a number.
REFUSAL = re.compile(r"^(fleet\.\d+\.\w+ \(\S+\)|fleet:) .*\d")


@pytest.fixture(scope="module")
def outcomes():
    out = {}
    for seed in SEEDS:
        try:
            scenario = parse_scenario(generated_scenario(seed))
        except ScenarioError as exc:
            out[seed] = str(exc)
            continue
        out[seed] = run_pipeline(scenario, plot=False)
    return out


def test_the_generator_is_a_pure_function_of_the_seed():
    assert generated_scenario(7) == generated_scenario(7)
    assert generated_scenario(7) != generated_scenario(8)


def test_every_fleet_plans_feasibly_or_is_refused_with_the_reason(outcomes):
    failed = {}
    for seed, outcome in outcomes.items():
        if isinstance(outcome, str):
            if not all(REFUSAL.match(line) for line in outcome.splitlines()):
                failed[seed] = f"refusal without a field and number: {outcome}"
        elif not outcome.result.verification.feasible:
            failed[seed] = outcome.result.verification.reasons
    assert not failed, failed
    planned = sum(not isinstance(o, str) for o in outcomes.values())
    assert planned >= 40  # the generator makes plannable fleets, mostly


def test_no_turn_is_tighter_than_the_bank_limit_allows(outcomes):
    for seed, outcome in outcomes.items():
        if isinstance(outcome, str):
            continue
        for v in outcome.result.verification.uavs:
            assert v.max_turn_need <= 1.0 + 1e-3, (seed, v.uav_id, v.max_turn_need)
