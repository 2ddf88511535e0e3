"""SUMO's own traffic on the main lanes; the ego observes the K nearest target-lane cars.

``SumoTrafficCoSim`` is a discrete-update LeafSystem like
:class:`~aimpc_drake.systems.sumo_cosim.SumoCoSim`, with SUMO driving a whole traffic flow
instead of one NV:

* **Traffic.** One route flow per main lane (``main_up -> merge -> main_down``) of ``flow``
  cars per hour and lane, Poisson arrivals (``period="exp(flow / 3600)"``, so the seed
  ``sumo.seed`` changes the traffic), inserted at the upstream end at their desired speed,
  which is the scenario's NV 1 reference speed (the speed the ego's model assumes).  Every car is
  the NV vType of ``aimpc sumo`` (Krauss or IDM, our car size).  The cars keep their lane
  (SUMO's lane changing is off for them), so a target-lane car is one for its whole pass; a cut-in
  from the left lane is not part of this traffic.  SUMO runs ``sumo.flow_warmup_s`` before the
  ego appears, so the lanes around its start hold traffic in steady state.
* **The ego** is placed every SUMO step exactly as in ``SumoCoSim`` (the zero-order-hold
  prediction of our plant, ``moveToXY``, speed mode 0); SUMO's cars see it as any other car
  (a follower brakes for it once it overlaps their lane, sublane model).
* **Observation: the K slots.**  At every SUMO step, from the cars' positions at its start,
  the K observed cars are the nearest target-lane cars within ``sumo.observe_range_m`` of the
  ego's centre: ``K - K // 2`` ahead of it and ``K // 2`` behind (K = 1: the nearest one),
  listed front to back (the joint MIQP's leader order: each slot follows the one before it).
  A side with fewer cars than its share gets **phantoms**: cars at the ego's speed,
  ``sumo.phantom_distance_m`` (plus 50 m per further phantom) ahead of or behind the ego, past
  the observation range and the horizon's reach, so they bind no row of the MIQP.  The MIQP keeps
  its K (its structure is built once); only the cars in its slots change.
* **Identities.**  ``nv_identity_i`` gives the car in slot i (SUMO's insertion index, >= 0;
  a phantom is -1 - i).  The controller re-fixes a slot's reference position and aiMPC's
  estimator restarts its window when the identity changes (their ``nv_identity`` ports); cv and
  ca use no memory of the NV.

Ports
    inputs  ``ego_state`` (5), ``ego_command`` (2) as ``SumoCoSim``.
    outputs ``nv_state_i`` (3: s, v, a of slot i, linearly interpolated between SUMO steps, one
            car over each step), ``nv_identity_i`` (1) and ``nv_identity`` (K, the slots
            stacked), ``nv_status_i`` (3: status code 6 "sumo", SUMO step wall time [s], the
            slot's car's leader is the ego 0/1), ``sumo_stats`` (``FlowStats``: collisions SUMO
            has reported so far, steps, collisions with the ego, slot changes, cars inserted).
    No direct feedthrough.

One SUMO simulation per process, restarted by each initialization; call :meth:`close` at the
end (writes SUMO's SSM output, the ego's device only).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import LeafSystem

from ..models import ego_continuous, zoh
from ..params import (SUMO_FLOW_MAX_VEH_H, SUMO_NV_MODELS, InitialState, NvDriverParams,
                      RoadParams, Scenario, SumoParams, VehicleParams)
from ..sumo.network import lane_y, network_for
from ._naming import default_name
from ._nv_driver import NV_STATUS_SUMO
from .sumo_cosim import (EGO_ID, NV_ID, additional_xml, ego_vtype_xml, libsumo_module,
                         nv_vtype_xml, sumo_args)

#: Named view of the ``sumo_stats`` output of a traffic run (the first two as ``SumoStats``).
FlowStats = namedview("FlowStats", ("collisions", "steps", "ego_collisions", "slot_changes",
                                    "inserted"))
PHANTOM_SPACING_M = 50.0  # [m] between two phantoms of one side


def check_flow(flow_veh_h) -> float:
    """The flow per lane [veh/h] as a float, or a one-line ``ValueError``: a whole number in
    [1, ``SUMO_FLOW_MAX_VEH_H``]."""
    try:
        f = float(flow_veh_h)
    except (TypeError, ValueError):
        raise ValueError(f"--flow {flow_veh_h!r}: expected a whole number of vehicles per hour "
                         f"and lane in [1, {SUMO_FLOW_MAX_VEH_H}]") from None
    if not (math.isfinite(f) and f == int(f) and 1 <= f <= SUMO_FLOW_MAX_VEH_H):
        raise ValueError(f"--flow {flow_veh_h!r}: expected a whole number of vehicles per hour "
                         f"and lane in [1, {SUMO_FLOW_MAX_VEH_H}] (a Krauss lane carries about "
                         f"{SUMO_FLOW_MAX_VEH_H} veh/h at 16 m/s)")
    return f


def select_slots(s_ego: float, cars: list[tuple[int, float]], K: int, observe_range_m: float
                 ) -> list[int | None]:
    """The cars of the K slots, front to back: from ``cars`` ((identity, centre s) of the
    target-lane cars), the nearest ``K - K // 2`` ahead of ``s_ego`` and ``K // 2`` behind
    (K = 1: the nearest) within ``observe_range_m``; None for a phantom.  Ahead phantoms come
    first (in front), behind phantoms last."""
    near = [(i, s) for i, s in cars if abs(s - s_ego) <= observe_range_m]
    if K == 1:
        if not near:
            return [None]
        return [min(near, key=lambda c: (abs(c[1] - s_ego), c[0]))[0]]
    n_ahead, n_behind = K - K // 2, K // 2
    ahead = sorted((c for c in near if c[1] >= s_ego), key=lambda c: c[1])[:n_ahead]
    behind = sorted((c for c in near if c[1] < s_ego), key=lambda c: -c[1])[:n_behind]
    front = [None] * (n_ahead - len(ahead)) + [i for i, _ in reversed(ahead)]
    back = [i for i, _ in behind] + [None] * (n_behind - len(behind))
    return front + back


def phantom_states(x_ego: np.ndarray, slots: list[int | None], K: int, distance_m: float
                   ) -> dict[int, np.ndarray]:
    """The phantom of each empty slot (index -> [s, v, a]): ahead phantoms at
    ``distance_m`` + 50 m per phantom nearer the ego in front of it, behind phantoms likewise
    behind it, all at the ego's speed (at least 0) with no acceleration."""
    s, v = float(x_ego[0]), max(float(x_ego[1]), 0.0)
    n_ahead = K - K // 2 if K > 1 else 1
    out = {}
    empty_ahead = [j for j in range(min(n_ahead, K)) if slots[j] is None]
    for rank, j in enumerate(reversed(empty_ahead)):   # the nearest-to-ego first
        out[j] = np.array([s + distance_m + PHANTOM_SPACING_M * rank, v, 0.0])
    for rank, j in enumerate(j for j in range(n_ahead, K) if slots[j] is None):
        out[j] = np.array([s - distance_m - PHANTOM_SPACING_M * rank, v, 0.0])
    return out


class SumoTrafficCoSim(LeafSystem):
    """SUMO traffic with K observed target-lane cars (see the module docstring).

    Args:
        vehicle, road, initial, sumo, nv_driver: as for ``SumoCoSim``; the traffic's desired
            speed ``v_ref`` [m/s]; ``flow_veh_h``: cars per hour and main lane; ``n_slots``: K.
        nv_model: SUMO's car-following model of the traffic, ``krauss`` or ``idm``.
        ssm_file: where SUMO's SSM device (on the ego only) writes (None: no device).
        From a Scenario: :meth:`from_scenario` (K = the scenario's NV count).
    """

    def __init__(self, vehicle: VehicleParams, road: RoadParams, initial: InitialState,
                 sumo: SumoParams, nv_driver: NvDriverParams, v_ref: float, flow_veh_h: float,
                 n_slots: int, nv_model: str = "krauss", *, ssm_file: str | Path | None = None,
                 name: str | None = None) -> None:
        super().__init__()
        if nv_model not in SUMO_NV_MODELS:
            raise ValueError(f"--nv-model {nv_model!r}: allowed for sumo "
                             f"{', '.join(SUMO_NV_MODELS)}")
        self.set_name(name or default_name("sumo"))
        self._ls = libsumo_module()
        self._vehicle, self._road, self._initial = vehicle, road, initial
        self._sumo, self._nv_driver, self._v_ref = sumo, nv_driver, float(v_ref)
        self._flow = check_flow(flow_veh_h)
        self._model = nv_model
        self.K = K = int(n_slots)
        self._ssm_file = None if ssm_file is None else str(ssm_file)
        self._h = sumo.step_s
        self._net = network_for(road, initial.ego_s0_m)
        self._s0 = initial.ego_s0_m
        self._running = False
        self._ids: dict[str, int] = {}   # SUMO id -> insertion index (the slot identity)
        self._ego_port = self.DeclareVectorInputPort("ego_state", 5)
        self._cmd_port = self.DeclareVectorInputPort("ego_command", 2)
        self._Ad, self._Bd = zoh(*ego_continuous(vehicle), self._h)
        # [t_prev, K x (s, v, a) at t_prev, K x (s, v, a) at t_prev + h]
        self._slots_index = self.DeclareDiscreteState(self._far_slots(self._x_ego0()))
        self._identity_index = self.DeclareDiscreteState(-1.0 - np.arange(K, dtype=float))
        self._status_index = self.DeclareDiscreteState(
            np.tile([float(NV_STATUS_SUMO), 0.0, 0.0], K))
        self._stats_index = self.DeclareDiscreteState(np.zeros(len(FlowStats._fields)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._h, 0.0, self._step)
        deps = {self.time_ticket(), self.xd_ticket()}
        for i in range(K):
            self.DeclareVectorOutputPort(f"nv_state_{i + 1}", 3,
                                         lambda c, o, i=i: self._calc_nv(c, o, i),
                                         prerequisites_of_calc=deps)
            self.DeclareVectorOutputPort(f"nv_identity_{i + 1}", 1,
                                         lambda c, o, i=i: o.SetFromVector(
                                             c.get_discrete_state(self._identity_index)
                                             .get_value()[i:i + 1]),
                                         prerequisites_of_calc={self.xd_ticket()})
            self.DeclareVectorOutputPort(f"nv_status_{i + 1}", 3,
                                         lambda c, o, i=i: o.SetFromVector(
                                             c.get_discrete_state(self._status_index)
                                             .get_value()[3 * i:3 * i + 3]),
                                         prerequisites_of_calc={self.xd_ticket()})
        self.DeclareStateOutputPort("nv_identity", self._identity_index)
        self.DeclareStateOutputPort("sumo_stats", self._stats_index)

    @property
    def nv_model(self) -> str:
        return self._model

    @property
    def flow_veh_h(self) -> float:
        return self._flow

    @classmethod
    def from_scenario(cls, scenario: Scenario, flow_veh_h: float, nv_model: str = "krauss",
                      **kwargs) -> "SumoTrafficCoSim":
        """The traffic of a Scenario: ``vehicle``, ``road``, ``initial``, ``sumo``,
        ``nv_driver``; desired speed NV 1's reference speed; K = ``scenario.n_nv``."""
        return cls(scenario.vehicle, scenario.road, scenario.initial, scenario.sumo,
                   scenario.nv_driver, scenario.nvs[0].v_ref, flow_veh_h, scenario.n_nv,
                   nv_model, **kwargs)

    def _x_ego0(self) -> np.ndarray:
        ini = self._initial
        return np.array([ini.ego_s0_m, ini.ego_v0_m_s, 0.0, float(self._road.ego_lane0), 0.0])

    def _far_slots(self, x_ego: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Every slot a phantom (before SUMO runs)."""
        slots = [None] * self.K
        far = phantom_states(x_ego, slots, self.K, self._sumo.phantom_distance_m)
        x = np.array([far[j] for j in range(self.K)]).reshape(-1)
        x1 = (np.array([far[j] + np.array([far[j][1] * self._h, 0, 0]) for j in range(self.K)])
              .reshape(-1))
        return np.array([t, *x, *x1])

    # -- SUMO's side ------------------------------------------------------------------------
    def flow_xml(self) -> str:
        """The additional file: the ego's and the traffic's vTypes, the route, one flow per main
        lane (Poisson arrivals, inserted at the desired speed)."""
        veh, sp = self._vehicle, self._sumo
        rate = self._flow / 3600.0
        end = sp.flow_warmup_s + sp.flow_duration_s + 3600.0
        flows = [f'<flow id="f{lane}" type="{NV_ID}" route="r_flow" begin="0" end="{end:g}" '
                 f'period="exp({rate:.9g})" departLane="{lane}" departPos="base" '
                 f'departSpeed="desired"/>' for lane in (0, 1)]
        return additional_xml(ego_vtype_xml(veh),
                              nv_vtype_xml(veh, sp, self._nv_driver, self._model, self._v_ref,
                                           extra=' latAlignment="center"'),
                              '<route id="r_flow" edges="main_up merge main_down"/>', *flows)

    def _start(self, context, state) -> None:
        ls = self._ls
        self.close()
        add = Path(tempfile.mkdtemp(prefix="aimpc_sumo_flow_")) / "flow.add.xml"
        add.write_text(self.flow_xml())
        ls.start([*sumo_args(self._net, self._sumo, self._ssm_file, ssm_vehicles=(EGO_ID,)),
                  "-a", str(add)])
        self._running = True
        self._ids = {}
        stats = FlowStats(np.zeros(len(FlowStats._fields)))
        for _ in range(int(round(self._sumo.flow_warmup_s / self._h))):
            ls.simulation.step()
            self._register(stats)
        ini, L = self._initial, self._vehicle.length_m
        x = 0.5 * L
        edge, pos, lane = ls.simulation.convertRoad(x, lane_y(self._road.ego_lane0, self._road))
        ls.route.add("r_ego", list(ls.simulation.findRoute(edge, "main_down").edges))
        ls.vehicle.add(EGO_ID, "r_ego", typeID=EGO_ID, departLane=str(lane),
                       departPos=f"{pos:.6f}", departSpeed=f"{ini.ego_v0_m_s:.6f}")
        ls.simulation.step()   # inserts the ego: this is our t = 0
        self._register(stats)
        if EGO_ID not in ls.vehicle.getIDList():
            self.close()
            raise ValueError("SUMO refused to insert the ego at the scenario's initial state")
        ls.vehicle.setSpeedMode(EGO_ID, 0)
        ls.vehicle.setLaneChangeMode(EGO_ID, 0)
        stats.collisions, stats.ego_collisions, stats.slot_changes = 0.0, 0.0, 0.0
        stats.steps = 0.0
        x_ego = self._x_ego0()
        slots = self._select(x_ego)
        x_now = self._read(slots, x_ego)
        state.get_mutable_discrete_state(self._slots_index).set_value(
            np.array([context.get_time(), *x_now.reshape(-1), *x_now.reshape(-1)]))
        state.get_mutable_discrete_state(self._identity_index).set_value(self._identity(slots))
        state.get_mutable_discrete_state(self._stats_index).set_value(stats[:])

    def _register(self, stats) -> None:
        """Number the newly inserted cars and switch their lane changing off."""
        for vid in self._ls.simulation.getDepartedIDList():
            if vid != EGO_ID and vid not in self._ids:
                self._ids[vid] = len(self._ids)
                self._ls.vehicle.setLaneChangeMode(vid, 0)
        stats.inserted = float(len(self._ids))

    def _target_cars(self) -> list[tuple[str, float]]:
        """(SUMO id, centre s) of every traffic car in the target lane now."""
        ls, L, w = self._ls, self._vehicle.length_m, self._road.lane_width_m
        out = []
        for vid in ls.vehicle.getIDList():
            if vid == EGO_ID:
                continue
            x, y = ls.vehicle.getPosition(vid)
            if abs(2.5 + y / w - self._road.nv_lane) < 0.5:
                out.append((vid, x - 0.5 * L + self._s0))
        return out

    def _select(self, x_ego: np.ndarray) -> list[str | None]:
        cars = self._target_cars()
        by_index = {self._ids[v]: v for v, _ in cars if v in self._ids}
        picked = select_slots(float(x_ego[0]), [(self._ids[v], s) for v, s in cars
                                               if v in self._ids],
                              self.K, self._sumo.observe_range_m)
        return [None if i is None else by_index[i] for i in picked]

    def _identity(self, slots) -> np.ndarray:
        return np.array([float(self._ids[v]) if v is not None else -1.0 - j
                         for j, v in enumerate(slots)])

    def _read(self, slots, x_ego: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
        """(K, 3) states of the slots' cars now (phantoms from ``x_ego``; a car that left the
        network: ``fallback`` extrapolated one step)."""
        ls, L = self._ls, self._vehicle.length_m
        far = phantom_states(x_ego, slots, self.K, self._sumo.phantom_distance_m)
        present = set(ls.vehicle.getIDList())
        out = np.empty((self.K, 3))
        for j, vid in enumerate(slots):
            if vid is None:
                out[j] = far[j]
            elif vid in present:
                out[j] = [ls.vehicle.getPosition(vid)[0] - 0.5 * L + self._s0,
                          ls.vehicle.getSpeed(vid), ls.vehicle.getAcceleration(vid)]
            else:
                x = fallback[j]
                out[j] = [x[0] + x[1] * self._h, x[1], 0.0]
        return out

    def _step(self, context, state) -> None:
        if not self._running:
            self._start(context, state)
        ls = self._ls
        h, L, K = self._h, self._vehicle.length_m, self.K
        t = context.get_time()
        stats = FlowStats(context.get_discrete_state(self._stats_index).get_value().copy())
        ids_before = context.get_discrete_state(self._identity_index).get_value().copy()
        t0 = time.perf_counter()
        ego = np.asarray(self._ego_port.Eval(context), dtype=float)
        cmd = np.asarray(self._cmd_port.Eval(context), dtype=float)
        ego_ok = bool(np.all(np.isfinite(ego)) and np.all(np.isfinite(cmd)))
        x_ego_now = ego if ego_ok else self._x_ego0()
        slots = self._select(x_ego_now)            # the cars at the start of the step
        x_now = self._read(slots, x_ego_now)
        if ego_ok:
            x1 = self._Ad @ ego + self._Bd @ cmd   # the plant at t + h
            try:
                ls.vehicle.moveToXY(EGO_ID, "", -1, x1[0] - self._s0 + 0.5 * L,
                                    lane_y(x1[3], self._road), 90.0, 1)
                ls.vehicle.setSpeed(EGO_ID, max(0.0, float(x1[1])))
            except ls.TraCIException:
                pass  # SUMO could not map the ego (e.g. off the road): metrics say so
        else:
            x1 = x_ego_now
        ls.simulation.step()
        self._register(stats)
        collisions = ls.simulation.getCollisions()
        stats.collisions += len(collisions)
        stats.ego_collisions += sum(1 for c in collisions if EGO_ID in (c.collider, c.victim))
        stats.steps += 1
        x_next = self._read(slots, x1, fallback=x_now)
        # phantoms move with the ego's speed over the step, as they were placed at its start
        for j, vid in enumerate(slots):
            if vid is None:
                x_next[j] = x_now[j] + np.array([x_now[j][1] * h, 0.0, 0.0])
        status = np.tile([float(NV_STATUS_SUMO), 0.0, 0.0], K)
        present = set(ls.vehicle.getIDList())
        for j, vid in enumerate(slots):
            if vid is not None and vid in present:
                lead = ls.vehicle.getLeader(vid, 200.0)
                status[3 * j + 2] = float(bool(lead) and lead[0] == EGO_ID)
        ids = self._identity(slots)
        stats.slot_changes += float(np.sum(ids != ids_before))
        status[1::3] = time.perf_counter() - t0
        state.get_mutable_discrete_state(self._slots_index).set_value(
            np.array([t, *x_now.reshape(-1), *x_next.reshape(-1)]))
        state.get_mutable_discrete_state(self._identity_index).set_value(ids)
        state.get_mutable_discrete_state(self._status_index).set_value(status)
        state.get_mutable_discrete_state(self._stats_index).set_value(stats[:])

    def _calc_nv(self, context, output, i: int) -> None:
        x = context.get_discrete_state(self._slots_index).get_value()
        K = self.K
        f = min(1.0, max(0.0, (context.get_time() - x[0]) / self._h))
        now, nxt = x[1:1 + 3 * K], x[1 + 3 * K:]
        output.SetFromVector((1.0 - f) * now[3 * i:3 * i + 3] + f * nxt[3 * i:3 * i + 3])

    def close(self) -> None:
        """End SUMO's simulation (writes the SSM file); safe to call twice."""
        if self._running:
            try:
                self._ls.close()
            finally:
                self._running = False
        else:
            try:
                if self._ls.isLoaded():
                    self._ls.close()
            except (AttributeError, self._ls.TraCIException):
                pass
