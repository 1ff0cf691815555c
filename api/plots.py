"""Figures of a plan and of a benchmark, as PNG bytes (matplotlib, Agg).

- `plan_png`: the paper's Figure 4 (3-D view of the terrain and paths; contour map with
  paths, starts and targets) and Figure 5 (per-UAV and fleet convergence curves) in
  one 2 x 2 figure.
- `convergence_png`: Figure 8, mean convergence curve over runs per algorithm.
- `cost_distribution_png`: Figure 9, distribution of the final costs (box + points).

Figures are built on `matplotlib.figure.Figure` with an Agg canvas, never through
pyplot's global state, so worker threads and processes of the service can render
concurrently. The HTTP service renders `plan_png` per job: it is kept well under a
second (coarse 3-D mesh, a single filled contour).
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gcs_planner.airspace import airspace_for
from gcs_planner.benchmark import BenchmarkResult
from gcs_planner.result import FlightTrack, PlanResult
from gcs_planner.scenario import Scenario
from gcs_planner.terrain import terrain_for

# Grid resolution of the terrain: the 3-D mesh dominates the render time.
SURFACE_GRID = 45
CONTOUR_GRID = 160
DPI = 90


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    # metadata without the matplotlib version/date: the same plan gives the same bytes
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


def _terrain_grid(scenario: Scenario, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, n) meshes of x_km, y_km and terrain height z_m (eq. 3) over the bounds."""
    terrain = terrain_for(scenario)
    x = np.linspace(*scenario.bounds.x_km, n)
    y = np.linspace(*scenario.bounds.y_km, n)
    xx, yy = np.meshgrid(x, y)
    return xx, yy, terrain.height(xx, yy)


def _colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _paths(result: PlanResult, tracks: Sequence[FlightTrack] | None) -> list[np.ndarray]:
    """Per UAV an (M, 3) polyline: the flown track when given, else the planned waypoints."""
    if tracks is not None:
        by_id = {t.uav_id: np.asarray(t.points_km, dtype=np.float64) for t in tracks}
        return [by_id[u.id] for u in result.uavs]
    return [np.asarray(u.waypoints_km, dtype=np.float64) for u in result.uavs]


def _draw_airspace(ax: object, scenario: Scenario) -> None:
    """No-fly polygons and threat circles, hatched red (a zone with a floor or ceiling
    dashed: it can be over- or underflown)."""
    from matplotlib.patches import Circle, Polygon

    for zone in airspace_for(scenario).zones:
        style = {"fill": False, "ec": "red", "lw": 1.4, "hatch": "//",
                 "ls": "-" if zone.full_height or zone.kind == "circle" else "--"}
        if zone.kind == "circle":
            ax.add_patch(Circle(zone.center_km, zone.radius_km, **style))
        else:
            ax.add_patch(Polygon(zone.outline_km, closed=True, **style))


def plan_png(
    scenario: Scenario, result: PlanResult, tracks: Sequence[FlightTrack] | None = None
) -> bytes:
    """Figures 4 and 5 of one plan as a PNG.

    tracks: the polylines the autopilots will fly (drawn instead of the planned
    waypoints when given; the waypoints are marked either way).
    """
    # fixed margins: constrained layout would cost ~40% of the render time
    fig = Figure(figsize=(12, 9.5))
    fig.subplots_adjust(left=0.06, right=0.97, bottom=0.06, top=0.92, wspace=0.22, hspace=0.28)
    colors = _colors(len(result.uavs))
    paths = _paths(result, tracks)
    waypoints = [np.asarray(u.waypoints_km, dtype=np.float64) for u in result.uavs]
    status = "feasible" if result.verification.feasible else "INFEASIBLE"
    fig.suptitle(
        f"{result.scenario}: {result.algorithm}, seed {result.seed}, "
        f"fleet cost {result.cost:.3f}, T* {result.arrival_time_s:.0f} s, {status}"
    )

    # Figure 4(a): three-dimensional cooperative paths
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    xx, yy, zz = _terrain_grid(scenario, SURFACE_GRID)
    ax3.plot_surface(xx, yy, zz, cmap="terrain", linewidth=0, antialiased=False, alpha=0.8,
                     rcount=SURFACE_GRID, ccount=SURFACE_GRID)
    for uav, path, color in zip(result.uavs, paths, colors, strict=True):
        ax3.plot(path[:, 0], path[:, 1], path[:, 2], color=color, lw=2, label=uav.id)
    ax3.set_xlabel("x (km)")
    ax3.set_ylabel("y (km)")
    ax3.set_zlabel("z (m)")
    ax3.set_zlim(scenario.bounds.z_m)
    ax3.set_title("3-D cooperative paths (Fig. 4a)")
    ax3.view_init(elev=35, azim=-120)
    # the legend here: on the contour map it would hide starts on the map's edge
    ax3.legend(loc="upper right", fontsize="small")

    # Figure 4(b): contour map with paths, starts and targets
    ax2 = fig.add_subplot(2, 2, 2)
    xx, yy, zz = _terrain_grid(scenario, CONTOUR_GRID)
    filled = ax2.contourf(xx, yy, zz, levels=14, cmap="terrain")
    ax2.contour(xx, yy, zz, levels=14, colors="k", linewidths=0.3, alpha=0.5)
    fig.colorbar(filled, ax=ax2, label="terrain z (m)", shrink=0.85)
    _draw_airspace(ax2, scenario)
    for uav, path, wps, color in zip(result.uavs, paths, waypoints, colors, strict=True):
        ax2.plot(path[:, 0], path[:, 1], color=color, lw=2, label=uav.id)
        ax2.plot(wps[1:-1, 0], wps[1:-1, 1], "o", color=color, ms=3)
        ax2.plot(wps[0, 0], wps[0, 1], "^", color=color, mec="k", ms=9)
        ax2.plot(wps[-1, 0], wps[-1, 1], "*", color=color, mec="k", ms=13)
    ax2.set_xlim(scenario.bounds.x_km)
    ax2.set_ylim(scenario.bounds.y_km)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x (km)")
    ax2.set_ylabel("y (km)")
    ax2.set_title("Contour map: start ^, target * (Fig. 4b)")

    # Figure 5(a): each UAV's best cost per iteration
    ax_u = fig.add_subplot(2, 2, 3)
    for uav, color in zip(result.uavs, colors, strict=True):
        it = np.arange(1, len(uav.convergence) + 1)
        ax_u.plot(it, uav.convergence, color=color, label=f"{uav.id} ({uav.costs.total:.3f})")
    ax_u.set_xlabel("iteration")
    ax_u.set_ylabel("path cost J (eq. 4)")
    ax_u.set_title("Path cost per UAV (Fig. 5a)")
    ax_u.grid(alpha=0.3)
    ax_u.legend(fontsize="small")

    # Figure 5(b): fleet cost per iteration
    ax_f = fig.add_subplot(2, 2, 4)
    it = np.arange(1, len(result.convergence) + 1)
    ax_f.plot(it, result.convergence, color="k")
    ax_f.set_xlabel("iteration")
    ax_f.set_ylabel("fleet cost (sum of J)")
    ax_f.set_title(f"Fleet path cost (Fig. 5b): {result.cost:.3f}")
    ax_f.grid(alpha=0.3)
    return _png(fig)


def convergence_png(bench: BenchmarkResult) -> bytes:
    """Figure 8: mean fleet cost per iteration over the runs, one curve per algorithm."""
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.add_subplot()
    for (name, res), color in zip(bench.results.items(), _colors(len(bench.results)),
                                  strict=True):
        curve = res.mean_convergence
        ax.plot(np.arange(1, curve.size + 1), curve, color=color,
                label=f"{name} (mean final {res.stats.mean:.3f})")
    runs = max((r.stats.runs for r in bench.results.values()), default=0)
    ax.set_title(f"{bench.scenario}: average path cost convergence ({runs} runs, Fig. 8)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean fleet cost")
    ax.grid(alpha=0.3)
    ax.legend()
    return _png(fig)


def cost_distribution_png(bench: BenchmarkResult) -> bytes:
    """Figure 9: the final fleet cost of every run, per algorithm (box plot + points)."""
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.add_subplot()
    names = list(bench.results)
    costs = [bench.results[n].costs for n in names]
    ax.boxplot(costs, showfliers=False)
    ax.set_xticks(range(1, len(names) + 1), names)
    # deterministic horizontal jitter so that equal costs stay visible
    rng = np.random.default_rng(0)
    for i, (c, color) in enumerate(zip(costs, _colors(len(names)), strict=True), start=1):
        ax.plot(i + rng.uniform(-0.12, 0.12, len(c)), c, "o", color=color, alpha=0.6, ms=4)
    ax.set_title(f"{bench.scenario}: distribution of the minimum path cost (Fig. 9)")
    ax.set_ylabel("final fleet cost")
    ax.grid(alpha=0.3, axis="y")
    return _png(fig)
