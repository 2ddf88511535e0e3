"""The ego car's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

import sys

from ..models import EgoState, ego_continuous
from .linear_plant import vehicle_plant

EgoPlant_ = vehicle_plant(
    "EgoPlant_", ego_continuous, EgoState, "ego_plant",
    """Ego car: state [s, v, a, l, r_l] (m, m/s, m/s^2, lane, lane/s), output port
    ``state`` (5, named by ``models.EgoState``); input ``u`` = [u_a (m/s^2), u_l (lane command
    0 or 1)] (``models.EgoCommand``).  Reads ``VehicleParams`` only.""", scope=sys.modules[__name__])

EgoPlant = EgoPlant_[None]
