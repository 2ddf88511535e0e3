"""Ego and NV plants: continuous-time LeafSystems integrated by Drake's Simulator.

They implement the paper's linear models (``aimpc_drake.models``) as ``xdot = A x + B u``; the
controllers hold their commands between samples, so one sampling period of a plant equals the
exact zero-order-hold model (tested to 1e-6).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ..models import EGO_STATE_NAMES, NV_STATE_NAMES, ego_continuous, nv_continuous
from ..params import VehicleParams


class _LinearPlant(LeafSystem):
    def __init__(self, A: np.ndarray, B: np.ndarray, x0: np.ndarray, input_name: str,
                 state_names: tuple[str, ...]):
        super().__init__()
        self._A = np.asarray(A, float)
        self._B = np.asarray(B, float)
        n, m = self._B.shape
        x0 = np.asarray(x0, float).reshape(-1)
        if x0.shape != (n,):
            raise ValueError(f"initial state must have {n} entries {state_names}, got {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError(f"initial state must be finite, got {x0}")
        self.state_names = state_names
        self._u = self.DeclareVectorInputPort(input_name, m)
        state_index = self.DeclareContinuousState(BasicVector(x0), 0, 0, n)
        self.DeclareStateOutputPort("state", state_index)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        u = self._u.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self._A @ x + self._B @ u)


class EgoPlant(_LinearPlant):
    """Ego car: state [s, v, a, l, r_l] (m, m/s, m/s^2, lane, lane/s); input "u" = [u_a, u_l]."""

    def __init__(self, vehicle: VehicleParams, x0):
        A, B = ego_continuous(vehicle)
        super().__init__(A, B, x0, "u", EGO_STATE_NAMES)
        self.set_name("ego_plant")


class NvPlant(_LinearPlant):
    """Neighbouring vehicle: state [s, v, a]; input "u" (acceleration command, m/s^2)."""

    def __init__(self, vehicle: VehicleParams, x0):
        A, B = nv_continuous(vehicle)
        super().__init__(A, B, x0, "u", NV_STATE_NAMES)
        self.set_name("nv_plant")
