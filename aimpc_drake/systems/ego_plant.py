"""The ego car's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

import sys

from ..models import EgoState, ego_continuous, ego_lagged_continuous
from .linear_plant import vehicle_plant

EgoPlant_ = vehicle_plant(
    "EgoPlant_", ego_continuous, EgoState, "ego_plant",
    """Ego car: state [s, v, a, l, r_l] (m, m/s, m/s^2, lane, lane/s), output port
    ``state`` (5, named by ``models.EgoState``); input ``u`` = [u_a (m/s^2), u_l (lane command
    0 or 1)] (``models.EgoCommand``).  Reads ``VehicleParams`` only.  ``actuator_lag_s`` > 0
    puts a first-order lag (time constant actuator_lag_s s, a hidden state) in front of u_a:
    a car that is not the MPC's model (``sim.ego_actuator_lag_s``).""",
    scope=sys.modules[__name__], lagged_model=ego_lagged_continuous)

EgoPlant = EgoPlant_[None]
