"""CGWO (Algorithm 1): the single-pack GWO (`gwo.GWO`) with chaotic initialisation
(2N logistic points, the best N kept) and chaotic local search around the alpha fleet,
eq. (20)-(21) (`chaos`: the map, the population, the radius schedule)."""

from __future__ import annotations

from gcs_planner.optimizers.gwo import GWO


class CGWO(GWO):
    """Algorithm 1: GWO with chaotic initialisation and chaotic local search."""

    chaotic = True
