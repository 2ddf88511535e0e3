"""The linear plant behind the ego and NV plants: ``xdot = A x + B u`` with a held command, as a
scalar-convertible Drake LeafSystem in one of two forms (constructor argument ``exact``):

``exact=True``, what the package's closed loops use (``SimParams.exact_plants``, default true):
the exact solution, with no integrator.  The Context holds the state ``x_k`` at the time
``t_k`` of the Simulator's last step start (discrete state ``[x_k, t_k]``); the output at time
t is the flow of the model under the current input,

    state(t) = Phi(t - t_k) x_k + Gamma(t - t_k) u,    (Phi, Gamma)(h) = the zero-order hold
                                                     of (A, B) over h (``models.zoh``),

and an unrestricted update moves ``(x_k, t_k)`` forward: by default at the start of every
Simulator step, which is exact (to round-off) whenever the input is constant between the
Simulator's steps.  That holds when it comes from discrete-update systems, as every controller
and driver of this package is: their state changes only at event times, and every event time
starts a step.  With ``input_period_s = h`` the update is periodic instead (period h, offset
0): exact when the input changes only at multiples of h, as the output of a periodic system of
period h (offset 0) does.  The package's closed loops pass their controllers' and drivers'
periods (``diagram.build_closed_loop``): the Simulator's other steps (the dense loggers') then
read the flow without updating the plant, which saves a Python update per plant and step.  The
``state`` output depends directly on ``u`` (between steps), so a system with direct
feedthrough from ``state`` to ``u`` (a static feedback) closes an algebraic loop, which Drake's
``Build()`` refuses; a controller with continuous state changes ``u`` between steps, which
this form does not see.  Scalar types: float and ``AutoDiffXd``; the flow needs the numeric
step length, so not symbolic.

``exact=False``, the constructor's default (works in any diagram): continuous state ``x`` with
``xdot = A x + B u``, integrated by the Simulator's error-controlled integrator
(``sim.integrator_accuracy`` in the package's closed loops); one sampling period equals the
exact model to the integrator's accuracy (largest error 1.1e-8 at a target accuracy of 1e-7,
1.1e-5 at Drake's default; ``analysis/plant_zoh_accuracy.py``).  No direct feedthrough.
Scalar types: float and ``AutoDiffXd``.

``input_period_s`` applies to the exact form only (the integrated form has no update).

Ports (both forms): input ``u`` (size m, the held command), output ``state`` (size n); the
exact form also has ``flow_start`` (size n_full + 1 + m: the step start ``[x_k, t_k]`` and the
held input), from which :mod:`aimpc_drake.systems.flow_log` computes dense samples.  The
state is in the Context: the constructor's ``x0`` is only the default (what
``CreateDefaultContext()`` holds); set another initial state with :meth:`set_state` on a context,
so a diagram is built once and re-run from many initial states; read it with :meth:`get_state`.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from ..models import zoh
from ._naming import default_name as _default_name

#: Step lengths [s] are rounded to this many decimals before the flow (Phi, Gamma) is computed
#: and memoised: event times come out of Drake as sums of floats, so one period appears as
#: several neighbouring floats; rounding to 1e-12 s changes the state by ~1e-12 |xdot| (round-off)
#: and makes the flow a function of the rounded length alone, whatever was computed before.
FLOW_DECIMALS = 12
_FLOW_MEMO_MAX = 256   # distinct step lengths memoised per plant (a run has a handful)


def _checked_state(x0, n: int, state_names: tuple[str, ...]) -> np.ndarray:
    x0 = np.asarray(x0, float).reshape(-1)
    if x0.shape != (n,):
        raise ValueError(f"initial state must have {n} entries {state_names}, got {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"initial state must be finite, got {x0}")
    return x0


def _value(v) -> float:
    """The float value of a float or an AutoDiffXd."""
    return v.value() if isinstance(v, AutoDiffXd) else float(v)


@TemplateSystem.define("LinearPlant_", T_list=(float, AutoDiffXd))
def LinearPlant_(T):

    class Impl(LeafSystem_[T]):
        """``xdot = A x + B u``; ports ``u`` (m) -> ``state`` (n); default state ``x0``;
        ``exact``: the exact flow between the Simulator's steps, or integrated (default)."""

        def _construct(self, A, B, input_name: str, state_names: tuple[str, ...], x0=None,
                       name: str = "linear_plant", exact: bool = False, lift=None,
                       input_period_s: float | None = None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._A = np.asarray(A, float)
            self._B = np.asarray(B, float)
            n, m = self._B.shape
            self.state_names = tuple(state_names)
            # Hidden trailing states (an actuator's): the ``state`` output and set_state /
            # get_state carry the first len(state_names) entries; ``lift`` (n, n_out) maps a
            # set state to the full one (default: the identity, no hidden state).
            n_out = len(self.state_names)
            self._n, self._n_out, self._float = n, n_out, T is float
            self._lift = np.eye(n, n_out) if lift is None else np.asarray(lift, float)
            self._input_name = input_name
            self.exact = bool(exact)
            if input_period_s is not None and not (
                    np.isfinite(float(input_period_s)) and float(input_period_s) > 0):
                raise ValueError(f"input_period_s = {input_period_s!r}: a period > 0 s, or None")
            self.input_period_s = None if input_period_s is None else float(input_period_s)
            self.default_x0 = _checked_state(np.zeros(n_out) if x0 is None else x0, n_out,
                                             self.state_names)
            self._u = self.DeclareVectorInputPort(input_name, m)
            self._flows: dict[float, tuple[np.ndarray, np.ndarray]] = {}
            full0 = self._lift @ self.default_x0
            if self.exact:
                self._xk = self.DeclareDiscreteState(BasicVector_[T](np.r_[full0, 0.0]))
                self._state_out = self.DeclareVectorOutputPort(
                    "state", n_out, self._calc_state,
                    prerequisites_of_calc={self.time_ticket(), self.xd_ticket(),
                                           self._u.ticket()})
                # [x_k, t_k, u]: the step start and the held input, from which the state at
                # any time of the step follows (:meth:`states_from`); logged at the input's
                # period it gives the dense samples after a run (systems/flow_log.py).
                self.DeclareVectorOutputPort(
                    "flow_start", n + 1 + m, self._calc_flow_start,
                    prerequisites_of_calc={self.xd_ticket(), self._u.ticket()})
                if self.input_period_s is None:
                    self.DeclarePerStepUnrestrictedUpdateEvent(self._to_step_start)
                else:   # the input changes only at multiples of the period
                    self.DeclarePeriodicUnrestrictedUpdateEvent(self.input_period_s, 0.0,
                                                                self._to_step_start)
            else:
                state_index = self.DeclareContinuousState(BasicVector_[T](full0), 0, 0, n)
                if n_out == n:
                    self.DeclareStateOutputPort("state", state_index)
                else:
                    self.DeclareVectorOutputPort(
                        "state", n_out, self._calc_continuous_state,
                        prerequisites_of_calc={self.xc_ticket()})
            self.set_name(name)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._A, other._B, other._input_name, other.state_names,
                            other.default_x0, other.get_name(), other.exact, other._lift,
                            other.input_period_s, converter=converter)

        # -- the exact flow -----------------------------------------------------------------

        def flow(self, h: float) -> tuple[np.ndarray, np.ndarray]:
            """(Phi, Gamma) of the zero-order hold over ``h`` seconds (rounded to
            ``FLOW_DECIMALS``); ``h = 0`` gives (I, 0).  Memoised: a pure function of h."""
            h = round(float(h), FLOW_DECIMALS)
            got = self._flows.get(h)
            if got is None:
                if h == 0.0:
                    got = (np.eye(self._A.shape[0]), np.zeros_like(self._B))
                elif h < 0.0:
                    raise ValueError(f"{self.get_name()}: the context's time is {-h:g} s before "
                                     "the plant's last step start; set the time before "
                                     "set_state")
                else:
                    got = zoh(self._A, self._B, h)
                if len(self._flows) >= _FLOW_MEMO_MAX:
                    self._flows.clear()
                self._flows[h] = got
            return got

        def states_from(self, z, times, u) -> list:
            """The full state at each of ``times`` (floats) from the step start
            ``z = [x_k, t_k]`` under the held input ``u``: the flow's arithmetic, here alone,
            for the ``state`` output and for the samples computed later from logged step
            starts (:mod:`aimpc_drake.systems.flow_log`), so that they agree to the last
            digit."""
            n = self._n
            x, tk = z[:n], float(z[n])
            out = []
            for t in times:
                h = t - tk
                if h == 0.0:
                    out.append(z[:n].copy())
                    continue
                Phi, Gam = self.flow(h)
                out.append(Phi @ x + Gam @ u)
            return out

        def _propagated(self, context):
            if self._float:   # the same arithmetic without AutoDiff's conversions
                z = context.get_discrete_state(self._xk).get_value()
                t = context.get_time()
                if t - float(z[self._n]) == 0.0:   # no flow yet: the input is not read
                    return z[:self._n].copy()
                return self.states_from(z, (t,), self._u.Eval(context))[0]
            z = context.get_discrete_state(self._xk).CopyToVector()
            n = self._A.shape[0]
            x = z[:n]
            h = _value(context.get_time()) - _value(z[n])
            if h == 0.0:
                return x
            Phi, Gam = self.flow(h)
            return Phi @ x + Gam @ self._u.Eval(context)

        def _calc_state(self, context, output):
            output.SetFromVector(self._propagated(context)[: self._n_out])

        def _calc_flow_start(self, context, output):
            z = context.get_discrete_state(self._xk).CopyToVector()
            output.SetFromVector(np.concatenate((z, self._u.Eval(context))))

        def _calc_continuous_state(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetFromVector(x[: len(self.state_names)])

        def _to_step_start(self, context, state):
            # An unrestricted update, like the controllers': Drake computes all unrestricted
            # updates of a step start from the same (pre-update) context, so ``u`` here is the
            # command held over the step that ends now, not the one a controller sets now.
            # (Drake applies discrete updates after the unrestricted ones.)
            if self._float and self._n_out == self._n:
                # The ``state`` output at this time is the same flow, usually cached already
                # (the loggers read it at the end of the step).
                x = self._state_out.Eval(context)
                state.get_mutable_discrete_state().get_mutable_vector(self._xk).SetFromVector(
                    np.concatenate((x, (context.get_time(),))))
                return
            x = self._propagated(context)
            state.get_mutable_discrete_state().get_mutable_vector(self._xk).SetFromVector(
                np.append(x, context.get_time()))

        # -- the state in a Context ---------------------------------------------------------

        def set_state(self, context, x0) -> None:
            """Set this plant's state in ``context`` (its own or the diagram's root context) at
            the context's current time."""
            x0 = self._lift @ _checked_state(x0, len(self.state_names), self.state_names)
            ctx = self.GetMyMutableContextFromRoot(context)
            if self.exact:
                ctx.SetDiscreteState(self._xk, np.r_[x0, _value(ctx.get_time())])
            else:
                ctx.SetContinuousState(x0)

        def get_state(self, context) -> np.ndarray:
            """A copy of this plant's state in ``context`` (its own or the root context) at the
            context's time."""
            ctx = self.GetMyContextFromRoot(context)
            if self.exact:
                return self._propagated(ctx)[: len(self.state_names)]
            return ctx.get_continuous_state_vector().CopyToVector()[: len(self.state_names)]

        def DoCalcTimeDerivatives(self, context, derivatives):
            # Drake asks every leaf of a diagram with continuous state; an exact plant has
            # none (its derivative vector is empty).
            if self.exact:
                return
            x = context.get_continuous_state_vector().CopyToVector()
            u = self._u.Eval(context)
            derivatives.get_mutable_vector().SetFromVector(self._A @ x + self._B @ u)

    return Impl


LinearPlant = LinearPlant_[None]


def vehicle_plant(template_name: str, model, state_view, default_name: str,
                  doc: str, scope=None, lagged_model=None):
    """A scalar-convertible plant template on :class:`LinearPlant_` whose (A, B) come from
    ``model(vehicle)`` (``VehicleParams``); constructor ``(vehicle, x0=None, name=default_name,
    exact=False, actuator_lag_s=0.0, input_period_s=None)``, input ``u``; ``state_view`` is the ``namedview`` of its state (class
    attribute ``State``; :meth:`named_state` returns the named state of a context).  ``scope``:
    the module the template belongs to.  ``lagged_model(vehicle, lag_s)``: (A, B) with a
    hidden actuator state (last) in front of the first input, its initial value the state's
    acceleration (index 2): the constructor's ``actuator_lag_s`` > 0 selects it."""
    state_names = state_view.get_fields()

    @TemplateSystem.define(template_name, T_list=(float, AutoDiffXd), scope=scope)
    def Plant_(T):

        class Impl(LinearPlant_[T]):
            __doc__ = doc
            State = state_view

            def named_state(self, context):
                """This plant's state in ``context`` as a ``State`` view (of a copy)."""
                return state_view(self.get_state(context))

            def _construct(self, vehicle, x0=None, name: str | None = None, exact: bool = False,
                           actuator_lag_s: float = 0.0, input_period_s: float | None = None,
                           converter=None):
                lag = float(actuator_lag_s)
                lift = None
                if lag > 0.0:
                    if lagged_model is None:
                        raise ValueError(f"{template_name}: no actuator lag model")
                    A, B = lagged_model(vehicle, lag)
                    n = len(state_names)
                    lift = np.vstack([np.eye(n), np.eye(n)[2]])  # the actuator at a
                else:
                    A, B = model(vehicle)
                LinearPlant_[T].__init__(self, A, B, "u", state_names, x0,
                                         name or _default_name(default_name), exact, lift,
                                         input_period_s, converter=converter)
                self.vehicle = vehicle
                self.actuator_lag_s = lag

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other.vehicle, other.default_x0, other.get_name(),
                                other.exact, other.actuator_lag_s, other.input_period_s,
                                converter=converter)

        return Impl

    return Plant_
