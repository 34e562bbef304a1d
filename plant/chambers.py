"""Chamber thermodynamics (paper eqs 4-5, 13-15), vectorised."""

from __future__ import annotations

from typing import Any

import numpy as np

from .rig import RigGeometry


def pressure_rates(rig: RigGeometry, y: Any, v: Any, p1: Any, p2: Any, q1: Any, q2: Any) -> tuple[Any, Any]:
    """Chamber pressure rates dp1/dt, dp2/dt [Pa/s] (paper eqs 4 and 5).

    y : position [m]; v : velocity [m/s]; p1, p2 : chamber pressures [Pa];
    q1, q2 : mass flows into the chambers [kg/s].
    """
    A, r = rig.piston_area, rig.heat_capacity_ratio
    rRT = r * rig.gas_constant * rig.temperature
    V1, V2 = rig.volumes(np.asarray(y))
    dp1 = -A * r * v * p1 / V1 + rRT * q1 / V1
    dp2 = A * r * v * p2 / V2 + rRT * q2 / V2
    return dp1, dp2

