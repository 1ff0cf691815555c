"""`gcs-planner plan`: plan a scenario and write plan.json, plan.png and the mission files.

Exit status:
- 0: plan written and feasible;
- 2: invalid scenario or arguments (the message names the field and the reason);
  nothing is written;
- 3: plan written but infeasible (the reasons are printed; the files are there to
  inspect, not to fly); or the plan cannot become missions at all (the fleet's time
  windows do not meet and mission.window_gap is "refuse"): nothing written;
- 1: the output directory could not be written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gcs_planner.result import PlanResult
from gcs_planner.scenario import ALGORITHMS, ScenarioError, load_scenario

if TYPE_CHECKING:  # the exporter is imported only when planning
    from mission_export.missions import MissionSet

EXIT_INVALID = 2
EXIT_INFEASIBLE = 3
EXIT_WRITE_FAILED = 1
MAX_SEED = 2**63 - 1  # the scenario schema's limit on planner.seed


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, metavar="SCENARIO.json")
    parser.add_argument("--algorithm", choices=ALGORITHMS, default=None,
                        help="override the scenario's planner.algorithm")
    parser.add_argument("--seed", type=int, default=None,
                        help="override the scenario's planner.seed (>= 0)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="directory for plan.json, plan.png, <uav>.waypoints, <uav>.plan")
    parser.add_argument("--no-plot", action="store_true", help="skip plan.png")


def _fail(message: str, status: int) -> int:
    print(f"gcs-planner plan: {message}", file=sys.stderr)
    return status


def format_summary(result: PlanResult, missions: MissionSet | None = None) -> str:
    """Per UAV: length, window, speed, arrival, clearance; fleet: T*, spread, separation.

    missions: the export, for its holds (loiter after takeoff), timing uncertainty and notes.
    """
    checks = {v.uav_id: v for v in result.verification.uavs}
    lines = [
        f"{result.scenario}: {result.algorithm}, seed {result.seed}, "
        f"{result.iterations} iterations, population {result.population}, "
        f"fleet cost {result.cost:.3f} "
        f"({result.elapsed_s:.2f} s)",
        f"{'UAV':<10} {'length km':>9} {'window s':>15} {'speed m/s':>9} {'arrival s':>9} "
        f"{'clearance m':>11} {'safe m':>6}",
    ]
    for u in result.uavs:
        v = checks.get(u.id)
        clearance = f"{v.min_clearance_m:>11.1f} {v.safe_height_m:>6.0f}" if v else "-"
        window = f"[{u.time_window_s[0]:.0f}, {u.time_window_s[1]:.0f}]"
        lines.append(
            f"{u.id:<10} {u.length_m / 1000:>9.2f} {window:>15} {u.speed_mps:>9.2f} "
            f"{u.arrival_s:>9.1f} {clearance}"
        )
    ver = result.verification
    pair = "-".join(ver.min_separation_pair) if ver.min_separation_pair else "-"
    when = f" at {ver.min_separation_at_s:.0f} s" if ver.min_separation_at_s is not None else ""
    window = (f"[{result.common_window_s[0]:.0f}, {result.common_window_s[1]:.0f}] s"
              if result.common_window_s else "empty")
    separation = (f"min separation {ver.min_separation_m:.0f} m ({pair}{when})"
                  if ver.min_separation_pair is not None else "no other UAV to separate from")
    lines.append(
        f"fleet: T* {result.arrival_time_s:.1f} s (common window {window}), "
        f"arrival spread {ver.arrival_spread_s:.2f} s, {separation}"
    )
    if missions is not None:
        holds = [f"{uid} {s:.0f} s" for uid, s in missions.loiter_s.items() if s > 0]
        if holds:
            lines.append(f"loiter after takeoff to meet T*: {', '.join(holds)}")
        lines.append(f"arrival timing uncertainty (model): +/- "
                     f"{missions.residual_uncertainty_s:.1f} s")
        lines.extend(f"note: {n}" for n in missions.notes)
    if ver.feasible:
        lines.append("feasible (verified on the exported missions)")
    else:
        lines.append("INFEASIBLE (verified on the exported missions):")
        lines.extend(f"  - {reason}" for reason in ver.reasons)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        return _fail(f"--seed must be in [0, {MAX_SEED}], got {args.seed}", EXIT_INVALID)
    if args.out.exists() and not args.out.is_dir():
        return _fail(f"--out {args.out}: exists and is not a directory", EXIT_INVALID)
    # a file on the way (--out notes.txt/run1) is a usage error: say so before planning
    blocking = next((p for p in args.out.absolute().parents if p.exists()), None)
    if blocking is not None and not blocking.is_dir():
        return _fail(f"--out {args.out}: {blocking} is not a directory", EXIT_INVALID)
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        return _fail(f"invalid scenario {args.scenario}:\n{exc}", EXIT_INVALID)

    # the planner and the exporter load only when there is something to plan
    from api.pipeline import run_pipeline, write_outputs
    from mission_export.missions import MissionBuildError

    try:
        output = run_pipeline(scenario, algorithm=args.algorithm, seed=args.seed,
                              plot=not args.no_plot)
    except MissionBuildError as exc:  # e.g. windows that do not meet, window_gap "refuse"
        return _fail(f"the plan cannot be turned into missions: {exc}; nothing written",
                     EXIT_INFEASIBLE)
    try:
        paths = write_outputs(output, args.out)
    except OSError as exc:
        return _fail(f"cannot write {args.out}: {exc}", EXIT_WRITE_FAILED)
    print(format_summary(output.result, output.missions))
    print(f"wrote {len(paths)} files to {args.out}: {_file_list([p.name for p in paths])}")
    if not output.result.verification.feasible:
        reasons = len(output.result.verification.reasons)
        return _fail(f"the plan is infeasible ({reasons} reason(s) above); files written "
                     "for inspection, not for flight", EXIT_INFEASIBLE)
    return 0


# Past this many files the listing names the first ones and counts the rest (a 50-UAV
# fleet writes 101 files: a line of 1,700 characters says nothing more).
LISTED_FILES = 12


def _file_list(names: list[str]) -> str:
    """The written files' names, the first LISTED_FILES and a count of the rest."""
    if len(names) <= LISTED_FILES:
        return ", ".join(names)
    return ", ".join(names[:LISTED_FILES]) + f" and {len(names) - LISTED_FILES} more"
