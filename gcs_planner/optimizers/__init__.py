"""Optimizers that plan a whole fleet on a `FleetObjective`.

Update rules are pure functions of arrays and an `np.random.Generator`; the classes
hold the state of a run. Every optimizer is built as `Cls(objective, population,
iterations, rng)` and run with `.run(progress)` -> `OptimizerResult`.
"""

from __future__ import annotations

from gcs_planner.optimizers.base import OptimizerResult
from gcs_planner.optimizers.cgwo import CGWO
from gcs_planner.optimizers.de import DE
from gcs_planner.optimizers.gwo import GWO
from gcs_planner.optimizers.mp_cgwo import MPCGWO
from gcs_planner.optimizers.mp_gwo import MPGWO
from gcs_planner.optimizers.pso import PSO

# "gwo" is the paper's baseline, the original single-pack GWO (sec. 3.1, 4.2), and
# "cgwo" the same pack with chaos (Algorithm 1); "mp-gwo" is MP-CGWO (Algorithm 2)
# without its chaotic parts (an ablation: what the chaos adds).
OPTIMIZERS = {"mp-cgwo": MPCGWO, "cgwo": CGWO, "gwo": GWO, "mp-gwo": MPGWO,
              "pso": PSO, "de": DE}

__all__ = ["CGWO", "DE", "GWO", "MPCGWO", "MPGWO", "OPTIMIZERS", "PSO", "OptimizerResult"]
