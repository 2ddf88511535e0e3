"""The ego car's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

from ..models import EGO_STATE_NAMES, ego_continuous
from ..params import VehicleParams
from .linear_plant import LinearPlant


class EgoPlant(LinearPlant):
    """Ego car: state [s, v, a, l, r_l] (m, m/s, m/s^2, lane, lane/s); input "u" = [u_a, u_l]."""

    def __init__(self, vehicle: VehicleParams, x0):
        A, B = ego_continuous(vehicle)
        super().__init__(A, B, x0, "u", EGO_STATE_NAMES)
        self.set_name("ego_plant")
