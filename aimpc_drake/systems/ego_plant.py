"""The ego car's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

from pydrake.systems.scalar_conversion import TemplateSystem

from ..models import EGO_STATE_NAMES, ego_continuous
from ..params import VehicleParams
from .linear_plant import LinearPlant_


@TemplateSystem.define("EgoPlant_")
def EgoPlant_(T):

    class Impl(LinearPlant_[T]):
        """Ego car: state [s, v, a, l, r_l] (m, m/s, m/s^2, lane, lane/s), output port
        ``state`` (5); input ``u`` = [u_a (m/s^2), u_l (lane command 0 or 1)].  Reads
        ``VehicleParams`` only."""

        def _construct(self, vehicle: VehicleParams, x0=None, name: str = "ego_plant",
                       converter=None):
            A, B = ego_continuous(vehicle)
            LinearPlant_[T].__init__(self, A, B, "u", EGO_STATE_NAMES, x0, name,
                                     converter=converter)
            self.vehicle = vehicle

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.vehicle, other.default_x0, other.get_name(),
                            converter=converter)

    return Impl


EgoPlant = EgoPlant_[None]
