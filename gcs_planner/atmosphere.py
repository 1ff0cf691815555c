"""The ICAO standard atmosphere (ISA) in the troposphere, for equivalent -> true airspeed.

A plane's autopilot holds the equivalent airspeed (EAS) it commands: the pitot measures
the dynamic pressure q = rho V^2 / 2, and EAS = sqrt(2 q / rho0) = TAS sqrt(rho / rho0).
In still air the ground speed is the true airspeed, TAS = EAS sqrt(rho0 / rho(h)).

Below 11 km (ICAO Doc 7488): T = T0 - L h, p = p0 (T / T0)^(g0 / (R L)), so
rho / rho0 = (1 - L h / T0)^(g0 / (R L) - 1), with T0 288.15 K, L 0.0065 K/m,
g0 9.80665 m/s^2, R 287.05287 J/(kg K): exponent 4.25588.
"""

from __future__ import annotations

import numpy as np

T0_K = 288.15
LAPSE_K_PER_M = 0.0065
GRAVITY_MPS2 = 9.80665
R_AIR = 287.05287
# g0 / (R L) - 1: the density exponent of the troposphere
DENSITY_EXPONENT = GRAVITY_MPS2 / (R_AIR * LAPSE_K_PER_M) - 1.0
TROPOPAUSE_M = 11000.0


def density_ratio(alt_amsl_m: np.ndarray | float) -> np.ndarray:
    """rho(h) / rho0 in the ISA troposphere (any shape). Altitudes outside
    [-1000 m, 11000 m] are refused: no UAV this planner serves flies there."""
    h = np.asarray(alt_amsl_m, dtype=np.float64)
    if np.any(h < -1000.0) or np.any(h > TROPOPAUSE_M):
        raise ValueError(f"ISA troposphere only: altitudes must lie in [-1000, "
                         f"{TROPOPAUSE_M:.0f}] m AMSL, got {float(h.min()):.0f}.."
                         f"{float(h.max()):.0f} m")
    return (1.0 - LAPSE_K_PER_M * h / T0_K) ** DENSITY_EXPONENT


def eas_to_tas(alt_amsl_m: np.ndarray | float) -> np.ndarray:
    """TAS / EAS = sqrt(rho0 / rho(h)) (any shape): 1.034 at 700 m, 1.079 at 1560 m."""
    return 1.0 / np.sqrt(density_ratio(alt_amsl_m))
