"""The neighbouring vehicle's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

from ..models import NV_STATE_NAMES, nv_continuous
from ..params import VehicleParams
from .linear_plant import LinearPlant


class NvPlant(LinearPlant):
    """Neighbouring vehicle: state [s, v, a]; input "u" (acceleration command, m/s^2)."""

    def __init__(self, vehicle: VehicleParams, x0):
        A, B = nv_continuous(vehicle)
        super().__init__(A, B, x0, "u", NV_STATE_NAMES)
        self.set_name("nv_plant")
