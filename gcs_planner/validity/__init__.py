"""The one validity checker: "is this plan valid, and why not", one check per concern.

`check_plan(scenario, tracks, *, schedule=None, profile=None, profiles=None)
-> FleetVerification` is the one entry point: the planner (`gcs_planner.planner.solve`),
the pipeline behind the command line and the service (`api.pipeline.run_pipeline`) and
the tests call it;
`gcs_planner.verification.verify_tracks` is it without a schedule or a profile.

A check is a module of this package (OMPL's validity checker as a list of checks):
- `ORDER`: an int, where its reasons stand in the report (lower first);
- `check(view: PlanView) -> Finding`: the reasons it finds and the figures it measures
  (`Finding.uav` / `Finding.fleet`: fields of `UAVVerification` / `FleetVerification`).
Modules are found by name (`pkgutil`): adding a check is adding one file here. A check
that needs the vehicle or the schedule reads `view.profile_of(uav_id)` / `view.schedule`
and finds nothing when they are None (hand-made tracks have neither). A fleet may mix
vehicles (each UAV's `vehicle`): every UAV is checked against its own profile. Modules whose name
starts with "_" are helpers, not checks. docs/architecture.md, "Adding a constraint".
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import ModuleType
from typing import Any

import numpy as np

from gcs_planner.result import FleetVerification, FlightTrack, UAVVerification
from gcs_planner.scenario import UAV, Scenario
from gcs_planner.schedule import FleetSchedule
from gcs_planner.terrain import TerrainCoverageError, TerrainSurface, terrain_for
from gcs_planner.validity._geometry import sample_track
from gcs_planner.vehicles import VehicleProfile


@dataclass(frozen=True)
class Finding:
    """What one check found: reasons (each names the UAV(s) and the numbers), and the
    figures it measured: per UAV id, fields of UAVVerification; for the fleet, fields
    of FleetVerification."""

    reasons: list[str] = field(default_factory=list)
    uav: dict[str, dict[str, Any]] = field(default_factory=dict)
    fleet: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TrackSamples:
    """A track sampled every <= 100 m: samples (S, 3) `[x_km, y_km, z_m]`, position (S,)
    (segment index + fraction), clearance (S,) above the terrain (inf where the terrain
    has no data: `coverage_error` says where)."""

    samples: np.ndarray
    position: np.ndarray
    clearance: np.ndarray
    coverage_error: str | None = None  # the terrain has no data under part of the track


def _ground_where_known(terrain: TerrainSurface, samples: np.ndarray) -> np.ndarray:
    """Terrain height under each sample, NaN where the terrain has none."""
    out = np.full(len(samples), np.nan)
    for i, (x, y) in enumerate(samples[:, :2]):
        try:
            out[i] = float(terrain.height(np.array([x]), np.array([y]))[0])
        except TerrainCoverageError:
            pass
    return out


class PlanView:
    """What every check sees: the scenario, the tracks, and (when known) the schedule
    they come from and the vehicle profiles. Shared work (terrain, samples) is cached.

    profile: one profile for every UAV; profiles: uav id -> its own (a mixed fleet),
    taking precedence over `profile` for the UAVs it names."""

    def __init__(self, scenario: Scenario, tracks: Sequence[FlightTrack], *,
                 schedule: FleetSchedule | None = None,
                 profile: VehicleProfile | None = None,
                 profiles: Mapping[str, VehicleProfile] | None = None) -> None:
        self.scenario = scenario
        self.tracks = list(tracks)
        self.schedule = schedule
        self.profile = profile
        self.profiles: dict[str, VehicleProfile] = dict(profiles or {})
        self.fleet: dict[str, UAV] = {u.id: u for u in scenario.fleet}

    def profile_of(self, uav_id: str) -> VehicleProfile | None:
        """The vehicle profile UAV uav_id is checked against; None: not known."""
        return self.profiles.get(uav_id, self.profile)

    @cached_property
    def terrain(self) -> TerrainSurface:
        return terrain_for(self.scenario)

    @cached_property
    def _samples(self) -> dict[str, TrackSamples]:
        out = {}
        for tr in self.tracks:
            samples, position = sample_track(np.asarray(tr.points_km, dtype=np.float64))
            coverage = None
            try:
                ground = self.terrain.height(samples[:, 0], samples[:, 1])
            except TerrainCoverageError as exc:  # a DEM without data under part of the track
                coverage = f"{tr.uav_id}: {exc}"
                ground = _ground_where_known(self.terrain, samples)
            # no terrain (reported by the clearance check): no clearance to check there
            clearance = np.where(np.isnan(ground), np.inf, samples[:, 2] - ground)
            out[tr.uav_id] = TrackSamples(samples, position, clearance, coverage)
        return out

    def samples(self, track: FlightTrack) -> TrackSamples:
        return self._samples[track.uav_id]


def _discover() -> list[tuple[int, str, Callable[[PlanView], Finding]]]:
    found = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module: ModuleType = importlib.import_module(f"{__name__}.{info.name}")
        found.append((int(module.ORDER), info.name, module.check))
    return sorted(found)


CHECKS: tuple[tuple[int, str, Callable[[PlanView], Finding]], ...] = tuple(_discover())


def _check_tracks(scenario: Scenario, tracks: Sequence[FlightTrack]) -> None:
    if not tracks:
        raise ValueError("verify_tracks: no tracks")
    fleet = {u.id for u in scenario.fleet}
    seen: set[str] = set()
    for tr in tracks:
        if tr.uav_id not in fleet:
            raise ValueError(f"track {tr.uav_id!r} is not a UAV of the scenario "
                             f"(fleet: {', '.join(fleet)})")
        if tr.uav_id in seen:
            raise ValueError(f"track {tr.uav_id!r} given twice")
        seen.add(tr.uav_id)
        pts = np.asarray(tr.points_km)
        times = np.asarray(tr.times_s)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise ValueError(f"track {tr.uav_id}: points_km must be (M, 3), got {pts.shape}")
        if times.shape != (len(pts),):
            raise ValueError(f"track {tr.uav_id}: times_s must be ({len(pts)},), "
                             f"got {times.shape}")
        if not (np.isfinite(pts).all() and np.isfinite(times).all()):
            raise ValueError(f"track {tr.uav_id}: points and times must be finite")
        if np.any(np.diff(times) < 0.0):
            raise ValueError(f"track {tr.uav_id}: times_s must be non-decreasing")
        if not 0 <= tr.cruise_start_index < len(pts):
            raise ValueError(f"track {tr.uav_id}: cruise_start_index "
                             f"{tr.cruise_start_index} is not a vertex index "
                             f"(0..{len(pts) - 1})")


def check_plan(scenario: Scenario, tracks: Sequence[FlightTrack], *,
               schedule: FleetSchedule | None = None,
               profile: VehicleProfile | None = None,
               profiles: Mapping[str, VehicleProfile] | None = None) -> FleetVerification:
    """Run every check on the tracks the fleet will fly. Every track's uav_id must be a
    UAV of the scenario (ValueError otherwise). feasible is True when no check found a
    reason. profile: the vehicle of every UAV; profiles: uav id -> its own vehicle
    (a mixed fleet), over `profile`."""
    _check_tracks(scenario, tracks)
    view = PlanView(scenario, tracks, schedule=schedule, profile=profile, profiles=profiles)
    reasons: list[str] = []
    per_uav: dict[str, dict[str, Any]] = {
        tr.uav_id: {"uav_id": tr.uav_id, "safe_height_m": view.fleet[tr.uav_id].safe_height_m}
        for tr in tracks}
    fleet: dict[str, Any] = {}
    for _order, _name, check in CHECKS:
        finding = check(view)
        reasons.extend(finding.reasons)
        for uid, figures in finding.uav.items():
            per_uav[uid].update(figures)
        fleet.update(finding.fleet)
    return FleetVerification(
        uavs=[UAVVerification(**per_uav[tr.uav_id]) for tr in tracks],
        feasible=not reasons, reasons=reasons, **fleet)
