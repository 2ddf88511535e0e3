"""Common frame of the NV drivers the ego did not model (IDM, aggressive, replay, SUMO).

Each has the ports of :class:`~aimpc_drake.systems.nv_controller.NvQcqpController`, so it wires
into the closed loop in its place:

    inputs  ``nv_state`` (3: s [m], v [m/s], a [m/s^2]) and ``ego_state`` (5: s, v, a, l [lane],
            r_l [lane/s]); with ``leader=True`` also ``leader_state`` (3: the NV ahead in its
            lane, K NVs);
    outputs ``u`` (1: held acceleration command [m/s^2]) and ``nv_status`` (3: status code,
            compute time [s], reacting to the ego 0/1), both from discrete state only.

A periodic unrestricted update every ``period_s`` (offset 0) computes the command with
:meth:`RuleDriver.command`.  Before the first update ``u`` is 0 and ``nv_status`` [code, 0, 0].

Each driver is constructed from the parameter sections it reads (``vehicle``, ``road``,
``nv_driver``, ...) and has ``from_scenario(scenario, **kw)`` that picks them from a
:class:`~aimpc_drake.params.Scenario`; its name is settable (default ``"nv_driver"``).
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import BasicVector, LeafSystem

from ..params import RoadParams, VehicleParams
from ..road import lane_thresholds
from ._naming import default_name

#: ``nv_status[0]`` codes of the drivers (the QCQP controller uses 0-2).
NV_STATUS_RULE = 3      # a closed-form driver model (IDM, aggressive) computed the command
NV_STATUS_REPLAY = 4    # the command tracks the recorded trajectory
NV_STATUS_REPLAY_END = 5  # past the end of the recording: the last speed is held
NV_STATUS_SUMO = 6      # SUMO moved the NV
NV_STATUS_BAD_INPUT = 7  # a measurement was not finite: the last command is held
DRIVER_STATUS_NAMES = {NV_STATUS_RULE: "rule", NV_STATUS_REPLAY: "replay",
                       NV_STATUS_REPLAY_END: "replay_end", NV_STATUS_SUMO: "sumo",
                       NV_STATUS_BAD_INPUT: "bad_input"}


#: Named view of a driver's ``nv_status`` output / state: [code, compute time s, reacting 0/1].
DriverStatus = namedview("DriverStatus", ("code", "compute_time_s", "reacting"))


def ego_in_nv_lane(l: float, vehicle: VehicleParams, road: RoadParams) -> bool:
    """The ego's body overlaps the NV's lane laterally (l > l_in, the metrics' definition)."""
    return bool(l > lane_thresholds(vehicle, road)[0])


class RuleDriver(LeafSystem):
    """Discrete driver with the NV controller's ports; subclasses implement ``command``.

    Args:
        vehicle, road: the NV's model and the road (the ego's lane test); period_s: update
            period [s]; initial_code: ``nv_status[0]`` before the first update; name: the
            system's name (unique in a diagram).
    """

    def __init__(self, vehicle: VehicleParams, road: RoadParams, period_s: float,
                 initial_code: int, *, leader: bool = False, name: str | None = None) -> None:
        super().__init__()
        self.set_name(name or default_name("nv_driver"))
        self._vehicle, self._road = vehicle, road
        self._period = float(period_s)
        self._nv_port = self.DeclareVectorInputPort("nv_state", BasicVector(3))
        self._ego_port = self.DeclareVectorInputPort("ego_state", BasicVector(5))
        # A follower NV (K NVs): the state of the NV ahead of it in its lane.
        self._leader_port = (self.DeclareVectorInputPort("leader_state", BasicVector(3))
                             if leader else None)
        self._leader = None  # this update's finite leader state (read by ``command``)
        self._u_index = self.DeclareDiscreteState(np.zeros(1))
        self._status_index = self.DeclareDiscreteState(np.array([float(initial_code), 0, 0]))
        self._extra_index = self.DeclareDiscreteState(self._initial_extra())
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("u", self._u_index)
        self.DeclareStateOutputPort("nv_status", self._status_index)
        self._declare_nature()

    def _declare_nature(self) -> None:
        """The output ``nv_nature`` (6, as the QCQP controller's ``NvNature``): a driver
        without a switch has no weights and never switches: [NaN x 4, 0, NaN]."""
        index = self.DeclareDiscreteState(np.array([np.nan] * 4 + [0.0, np.nan]))
        self.DeclareStateOutputPort("nv_nature", index)

    @property
    def period_s(self) -> float:
        """The update period [s]: the command ``u`` changes only at its multiples."""
        return self._period

    def _extra_size(self) -> int:
        """Size of the subclass's own discrete state (``extra`` in ``command``)."""
        return 1

    def _initial_extra(self) -> np.ndarray:
        """The initial value of ``extra`` (default zeros of :meth:`_extra_size`)."""
        return np.zeros(max(1, self._extra_size()))

    def command(self, t: float, x_nv: np.ndarray, ego: np.ndarray,
                extra: np.ndarray) -> tuple[float, int, bool]:
        """(acceleration command [m/s^2], status code, reacting to the ego); may update
        ``extra`` (the subclass's discrete state) in place.  The leader NV's state of this
        update (a follower; None otherwise or if not finite) is ``self._leader``."""
        raise NotImplementedError

    def _update(self, context, state) -> None:
        t = context.get_time()
        x_nv = np.asarray(self._nv_port.Eval(context), dtype=float)
        ego = np.asarray(self._ego_port.Eval(context), dtype=float)
        extra_state = state.get_mutable_discrete_state(self._extra_index)
        extra = extra_state.get_value().copy()
        t0 = time.perf_counter()
        self._leader = None
        if self._leader_port is not None:
            lead = np.asarray(self._leader_port.Eval(context), dtype=float)
            self._leader = lead if np.all(np.isfinite(lead)) else None
        if not (np.all(np.isfinite(x_nv)) and np.all(np.isfinite(ego))):
            u_prev = float(context.get_discrete_state(self._u_index).get_value()[0])
            u, code, reacting = u_prev, NV_STATUS_BAD_INPUT, False
        else:
            u, code, reacting = self.command(t, x_nv, ego, extra)
        elapsed = time.perf_counter() - t0
        extra_state.set_value(extra)
        state.get_mutable_discrete_state(self._u_index).set_value([float(u)])
        status = DriverStatus(np.zeros(3))
        status.code, status.compute_time_s, status.reacting = code, elapsed, float(reacting)
        state.get_mutable_discrete_state(self._status_index).set_value(status[:])
