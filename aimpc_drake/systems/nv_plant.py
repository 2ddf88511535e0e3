"""The neighbouring vehicle's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

import sys

from ..models import NvState, nv_continuous
from .linear_plant import vehicle_plant

NvPlant_ = vehicle_plant(
    "NvPlant_", nv_continuous, NvState, "nv_plant",
    """Neighbouring vehicle: state [s, v, a] (m, m/s, m/s^2), output port ``state`` (3,
    named by ``models.NvState``);
    input ``u`` (1: acceleration command, m/s^2).  Reads ``VehicleParams`` only.""",
    scope=sys.modules[__name__])

NvPlant = NvPlant_[None]
