"""The neighbouring vehicle's plant (see :mod:`aimpc_drake.systems.linear_plant`)."""

from __future__ import annotations

from pydrake.systems.scalar_conversion import TemplateSystem

from ..models import NV_STATE_NAMES, nv_continuous
from ..params import VehicleParams
from .linear_plant import LinearPlant_


@TemplateSystem.define("NvPlant_")
def NvPlant_(T):

    class Impl(LinearPlant_[T]):
        """Neighbouring vehicle: state [s, v, a] (m, m/s, m/s^2), output port ``state`` (3);
        input ``u`` (1: acceleration command, m/s^2).  Reads ``VehicleParams`` only."""

        def _construct(self, vehicle: VehicleParams, x0=None, name: str = "nv_plant",
                       converter=None):
            A, B = nv_continuous(vehicle)
            LinearPlant_[T].__init__(self, A, B, "u", NV_STATE_NAMES, x0, name,
                                     converter=converter)
            self.vehicle = vehicle

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.vehicle, other.default_x0, other.get_name(),
                            converter=converter)

    return Impl


NvPlant = NvPlant_[None]
