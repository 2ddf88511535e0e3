"""The linear plant behind the ego and NV plants: a continuous-time LeafSystem integrated by
Drake's Simulator.

They implement the paper's linear models (``aimpc_drake.models``) as ``xdot = A x + B u``; the
controllers hold their commands between samples, so one sampling period of a plant equals the
exact zero-order-hold model (tested to 1e-6).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class LinearPlant(LeafSystem):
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
