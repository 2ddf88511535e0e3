"""The linear plant behind the ego and NV plants: ``xdot = A x + B u`` as a continuous-time,
scalar-convertible Drake system (``ToAutoDiffXd()``, ``ToSymbolic()`` work), integrated by Drake's
Simulator.

Ports: input ``u`` (size m, the held command), output ``state`` (size n, the continuous state;
no direct feedthrough).  The state is in the Context: the constructor's ``x0`` is only the default
(what ``CreateDefaultContext()`` holds); set another initial state with :meth:`set_state` on a
context, so a diagram is built once and re-run from many initial states.

One sampling period of a plant with a held command equals the exact zero-order-hold model
(``aimpc_drake.models``) to the integrator's accuracy: largest error 1.1e-11 at a target accuracy
of 1e-10 (``tests/test_models.py`` checks 1e-6), 1.1e-5 with the Simulator's default accuracy
(40 random periods each).  ``run_closed_loop`` and the sweep integrate at
``sim.integrator_accuracy`` (1e-7 by default, ``simulate.make_simulator``).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem


def _checked_state(x0, n: int, state_names: tuple[str, ...]) -> np.ndarray:
    x0 = np.asarray(x0, float).reshape(-1)
    if x0.shape != (n,):
        raise ValueError(f"initial state must have {n} entries {state_names}, got {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"initial state must be finite, got {x0}")
    return x0


@TemplateSystem.define("LinearPlant_")
def LinearPlant_(T):

    class Impl(LeafSystem_[T]):
        """``xdot = A x + B u``; ports ``u`` (m) -> ``state`` (n); default state ``x0``."""

        def _construct(self, A, B, input_name: str, state_names: tuple[str, ...], x0=None,
                       name: str = "linear_plant", converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._A = np.asarray(A, float)
            self._B = np.asarray(B, float)
            n, m = self._B.shape
            self.state_names = tuple(state_names)
            self._input_name = input_name
            self.default_x0 = _checked_state(np.zeros(n) if x0 is None else x0, n,
                                             self.state_names)
            self._u = self.DeclareVectorInputPort(input_name, m)
            state_index = self.DeclareContinuousState(BasicVector_[T](self.default_x0), 0, 0, n)
            self.DeclareStateOutputPort("state", state_index)
            self.set_name(name)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._A, other._B, other._input_name, other.state_names,
                            other.default_x0, other.get_name(), converter=converter)

        def set_state(self, context, x0) -> None:
            """Set this plant's state in ``context`` (its own or the diagram's root context)."""
            x0 = _checked_state(x0, self._A.shape[0], self.state_names)
            self.GetMyMutableContextFromRoot(context).SetContinuousState(x0)

        def get_state(self, context) -> np.ndarray:
            """A copy of this plant's state in ``context`` (its own or the root context)."""
            return self.GetMyContextFromRoot(context).get_continuous_state_vector(
            ).CopyToVector()

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self._u.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(self._A @ x + self._B @ u)

    return Impl


LinearPlant = LinearPlant_[None]


def vehicle_plant(template_name: str, model, state_view, default_name: str,
                  doc: str, scope=None):
    """A scalar-convertible plant template on :class:`LinearPlant_` whose (A, B) come from
    ``model(vehicle)`` (``VehicleParams``); constructor ``(vehicle, x0=None, name=default_name)``,
    input ``u``; ``state_view`` is the ``namedview`` of its state (class attribute ``State``;
    :meth:`named_state` returns the named state of a context).  ``scope``: the module the
    template belongs to."""
    state_names = state_view.get_fields()

    @TemplateSystem.define(template_name, scope=scope)
    def Plant_(T):

        class Impl(LinearPlant_[T]):
            __doc__ = doc
            State = state_view

            def named_state(self, context):
                """This plant's state in ``context`` as a ``State`` view (of a copy)."""
                return state_view(self.get_state(context))

            def _construct(self, vehicle, x0=None, name: str = default_name, converter=None):
                A, B = model(vehicle)
                LinearPlant_[T].__init__(self, A, B, "u", state_names, x0, name,
                                         converter=converter)
                self.vehicle = vehicle

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other.vehicle, other.default_x0, other.get_name(),
                                converter=converter)

        return Impl

    return Plant_
